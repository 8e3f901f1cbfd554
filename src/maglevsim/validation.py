"""Validation of the model against a measured record: one time base, offsets, time shift, fit.

The comparison, channel by channel (``g1..g4`` [m], ``i1..i4`` [A], ``a1..a4`` [m/s^2])::

    time base     the record's samples within the scenario's [0, duration] (an uneven record is
                  first resampled, linearly, onto an even grid at its mean rate)
    time shift    tau, with y(t) ~ y_sim(t - tau): positive when the record lags the simulation.
                  Coarse: the peak of the summed normalized cross-correlation of the channels;
                  refined to a fraction of a sample by minimizing the least-squares misfit over
                  the sample on either side of the peak
    offset        o_k = mean(y_k - y_sim,k), the static offset of a sensor, removed: over the whole
                  record (``"mean"``, the default) or over its quiet start (``"initial"``: before
                  the scenario's first jump, or the first tenth of the run if it has none)
    fit           100 (1 - ||y - y_sim|| / ||y - mean(y)||)  [%]   (MATLAB's ``compare``)
    rms error     sqrt(mean((y - y_sim)^2))
    peak error    max |y - y_sim|
    final error   mean(y - y_sim) over the last ``final_window`` of the compared span

after the offset is removed. Missing samples (NaN in the record, :mod:`maglevsim.records`)
and samples whose shifted simulation time falls outside the run are masked out of every sum.

The simulated gap channel is what the gap sensor reads, ``c_k + hs_k`` (the effective gap
``g_k`` when the sensor sits over its magnet), as :mod:`maglevsim.noise` logs it.
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import scipy.optimize
import scipy.signal

from . import __version__
from .errors import InputError, RecordError
from .io import atomic_write_text
from .records import CHANNEL_KINDS, CHANNELS, Record
from .result import Result
from .scenario import Scenario, ScenarioRun, run_scenario
from .units import DIMENSIONS

__all__ = ["ChannelFit", "Validation", "TimeBase", "time_base", "model_signals", "fit_percent", "channel_fit",
           "estimate_time_shift", "validate", "write_validation", "validation_summary", "FIGURES", "OFFSETS"]

#: Ways of removing the static offsets.
OFFSETS = ("mean", "initial", "none")
#: Figures of the validation report: file -> (channel prefix, plotted unit, scale from SI, caption).
FIGURES: dict[str, tuple[str, str, float, str]] = {
    "gaps.png": ("g", "mm", 1e3, "Gap sensor readings, simulated and measured (the layout of Fig. 6)."),
    "currents.png": ("i", "A", 1.0, "Coil currents, simulated and measured (the layout of Fig. 7)."),
    "accelerations.png": ("a", "m/s^2", 1.0, "Corner accelerations, simulated and measured."),
}


# -- signals ----------------------------------------------------------------------------------------
def model_signals(run: ScenarioRun, names: Sequence[str] = CHANNELS) -> dict[str, np.ndarray]:
    """The record channels the model predicts, on the scenario's time grid.

    Returns
    -------
    dict name -> ndarray, shape (N,)
        ``g<k>`` the gap sensor's reading ``c_k + hs_k`` [m], ``i<k>`` [A], ``a<k>`` [m/s^2].
    """
    out = {}
    for name in names:
        k = int(name[1])
        if name[0] == "g":
            out[name] = run.result[f"c{k}"] + run.inputs.hs[:, k - 1]
        else:
            out[name] = np.asarray(run.result[name])
    return out


def _resample(t_src: np.ndarray, v: np.ndarray, t_new: np.ndarray) -> np.ndarray:
    """Linear interpolation that keeps missing samples missing (NaN where a neighbour is NaN)."""
    valid = np.isfinite(v)
    out = np.interp(t_new, t_src, np.where(valid, v, 0.0))
    weight = np.interp(t_new, t_src, valid.astype(float))
    out[weight < 1.0 - 1e-9] = np.nan
    return out


@dataclass(frozen=True, eq=False)
class TimeBase:
    """The record on the time base of the comparison.

    Attributes
    ----------
    t : ndarray, shape (n,), [s]
        Within ``[0, duration]`` of the scenario.
    data : dict name -> ndarray, shape (n,)
        The record's channels on ``t``, SI, NaN where missing.
    resampled : bool
        True if the record was interpolated (it was not evenly spaced).
    """

    t: np.ndarray
    data: Mapping[str, np.ndarray]
    resampled: bool

    @property
    def dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


def time_base(record: Record, duration: float, names: Sequence[str] | None = None) -> TimeBase:
    """The record's samples within the scenario's ``[0, duration]``, on one even time base.

    Raises
    ------
    RecordError
        If the record does not cover the scenario (to within one of its sample steps), or has
        fewer than 16 samples in it.
    """
    t = record.t
    names = list(record.names if names is None else names)
    step = float(np.median(np.diff(t)))
    tol = step * (1 + 1e-6)
    if t[0] > tol or t[-1] < duration - tol:
        raise RecordError(f"{record.source}: the record covers t = {t[0]:.6g} s to {t[-1]:.6g} s, shorter than the "
                          f"scenario (0 s to {duration:.6g} s)")
    eps = 1e-9 * max(duration, step)
    inside = (t >= -eps) & (t <= duration + eps)
    ti = t[inside]
    if ti.size < 16:
        raise RecordError(f"{record.source}: only {ti.size} samples within the scenario's 0 s to {duration:.6g} s; "
                          f"expected at least 16")
    dti = np.diff(ti)
    mean = (ti[-1] - ti[0]) / (ti.size - 1)
    if np.max(np.abs(dti - mean)) <= 1e-3 * mean:
        return TimeBase(ti, {n: record.channels[n][inside] for n in names}, False)
    n = int(math.floor((ti[-1] - ti[0]) / mean + 1e-9)) + 1
    tn = ti[0] + mean * np.arange(n)
    return TimeBase(tn, {k: _resample(t, record.channels[k], tn) for k in names}, True)


def _shifted(t_sim: np.ndarray, y_sim: np.ndarray, t: np.ndarray, shift: float) -> np.ndarray:
    """``y_sim(t - shift)``, NaN outside the simulated span (to a rounding tolerance)."""
    tq = t - shift
    eps = 1e-9 * (t_sim[-1] - t_sim[0])
    tq = np.where((tq < t_sim[0]) & (tq > t_sim[0] - eps), t_sim[0], tq)
    tq = np.where((tq > t_sim[-1]) & (tq < t_sim[-1] + eps), t_sim[-1], tq)
    return np.interp(tq, t_sim, y_sim, left=np.nan, right=np.nan)


# -- metrics ------------------------------------------------------------------------------------------
def fit_percent(y: np.ndarray, y_sim: np.ndarray, mask: np.ndarray | None = None) -> float:
    """``100 (1 - ||y - y_sim|| / ||y - mean(y)||)`` over the samples in ``mask`` (MATLAB's ``compare``).

    100 is a perfect fit; 0 is no better than the mean of the record; it can be negative.
    """
    y, y_sim = np.asarray(y, dtype=float), np.asarray(y_sim, dtype=float)
    m = np.isfinite(y) & np.isfinite(y_sim) if mask is None else mask
    yv, sv = y[m], y_sim[m]
    den = np.linalg.norm(yv - yv.mean()) if yv.size else 0.0
    if den == 0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(yv - sv) / den))


@dataclass(frozen=True)
class ChannelFit:
    """How one channel fits (SI units of the channel).

    Attributes
    ----------
    name, unit : str
    fit_percent : float, [%]
    rms_error, peak_error, final_error : float
        After the offset is removed; ``final_error`` the mean error over the final window.
    offset : float
        Static offset removed from the record (record minus simulation, mean).
    samples, masked : int
        Samples compared, and samples left out (missing, or outside the shifted run).
    """

    name: str
    unit: str
    fit_percent: float
    rms_error: float
    peak_error: float
    final_error: float
    offset: float
    samples: int
    masked: int

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("unit", "fit_percent", "rms_error", "peak_error", "final_error", "offset",
                                           "samples", "masked")}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def channel_fit(name: str, y: np.ndarray, y_sim: np.ndarray, *, offsets: str = "mean",
                final_window: float = 0.1, initial: np.ndarray | None = None) -> tuple[ChannelFit, np.ndarray]:
    """Metrics of one channel, and the record with its offset removed (NaN where masked).

    Parameters
    ----------
    y, y_sim : ndarray, shape (n,)
        Record and simulation on the same times; NaN where missing.
    offsets : {"mean", "initial", "none"}
        The offset: the mean difference over all samples, over those in ``initial``, or none.
    final_window : float
        Fraction of the compared samples, at the end, that the final error averages over.
    initial : ndarray of bool, shape (n,), optional
        The quiet start of the record, for ``offsets="initial"``.
    """
    if offsets not in OFFSETS:
        raise InputError(f"offsets: expected one of {', '.join(OFFSETS)}, got {offsets!r}")
    if not 0 < final_window <= 1:
        raise InputError(f"final_window: expected a fraction in (0, 1], got {final_window!r}")
    mask = np.isfinite(y) & np.isfinite(y_sim)
    unit = DIMENSIONS[CHANNEL_KINDS[name]]
    n = int(mask.sum())
    if n < 2:
        raise RecordError(f"{name}: fewer than 2 samples to compare (the rest are missing or outside the run)")
    if offsets == "initial":
        quiet = mask & (initial if initial is not None else np.zeros_like(mask))
        if not quiet.any():
            raise RecordError(f"{name}: offsets = 'initial': no sample to compare before the first event")
        offset = float(np.mean(y[quiet] - y_sim[quiet]))
    else:
        offset = float(np.mean(y[mask] - y_sim[mask])) if offsets == "mean" else 0.0
    yc = np.where(mask, y - offset, np.nan)
    err = yc[mask] - y_sim[mask]
    tail = err[-max(1, int(round(final_window * n))):]
    fit = ChannelFit(name, unit, fit_percent(yc, y_sim, mask), float(np.sqrt(np.mean(err ** 2))),
                     float(np.max(np.abs(err))), float(np.mean(tail)), offset, n, int(y.size - n))
    return fit, yc


# -- time shift ------------------------------------------------------------------------------------------
def _ncc(y: np.ndarray, s: np.ndarray, max_lag: int) -> np.ndarray:
    """Normalized cross-correlation of ``y`` with ``s`` shifted by each lag in ``-max_lag..max_lag``.

    ``s`` is continued beyond its ends by its end values (the run's steady states), each window
    of it is centred and normalized, so the exact case ``y[n] = s[n - lag]`` gives 1 at ``lag``.
    """
    n = y.size
    valid = np.isfinite(y)
    yc = np.where(valid, y - np.mean(y[valid]), 0.0)
    ny = np.linalg.norm(yc)
    ext = np.concatenate([np.full(max_lag, s[0]), s, np.full(max_lag, s[-1])])
    ext = ext - np.mean(s)
    # inner products <y, s_lag> with s_lag[i] = ext[max_lag + i - lag], lags -max_lag..max_lag
    full = scipy.signal.correlate(ext, yc, mode="valid", method="fft")      # index j: sum_i ext[i + j] yc[i]
    inner = full[::-1]                                                      # lag = max_lag - j
    c1 = np.concatenate([[0.0], np.cumsum(ext)])
    c2 = np.concatenate([[0.0], np.cumsum(ext * ext)])
    j = np.arange(2 * max_lag + 1)[::-1]
    s1, s2 = c1[j + n] - c1[j], c2[j + n] - c2[j]
    ns = np.sqrt(np.maximum(s2 - s1 * s1 / n, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = inner / (ny * ns)
    return np.where(np.isfinite(r), r, 0.0)


def estimate_time_shift(t: np.ndarray, measured: Mapping[str, np.ndarray], t_sim: np.ndarray,
                        simulated: Mapping[str, np.ndarray], max_shift: float) -> float:
    """Time shift ``tau`` [s] with ``measured(t) ~ simulated(t - tau)`` (record late: tau > 0).

    Parameters
    ----------
    t : ndarray, shape (n,), [s]
        Even time base of the record.
    measured : dict name -> ndarray (n,)
    t_sim : ndarray, shape (N,), [s]
    simulated : dict name -> ndarray (N,)
    max_shift : float, [s]
        Largest shift searched, either way.
    """
    dt = float((t[-1] - t[0]) / (t.size - 1))
    max_lag = int(min(max(1, math.floor(max_shift / dt)), t.size - 2))
    names = [n for n in measured if np.nanstd(measured[n]) > 0 and np.std(simulated[n]) > 0]
    if not names:
        return 0.0
    score = np.zeros(2 * max_lag + 1)
    for n in names:
        score += _ncc(measured[n], np.interp(t, t_sim, simulated[n]), max_lag)
    lag = int(np.argmax(score)) - max_lag
    scales = {n: np.nanstd(measured[n]) for n in names}

    def cost(tau: float) -> float:
        total = 0.0
        for n in names:
            s = _shifted(t_sim, simulated[n], t, tau)
            m = np.isfinite(s) & np.isfinite(measured[n])
            if m.sum() < 2:
                return math.inf
            e = measured[n][m] - s[m]
            total += np.mean((e - e.mean()) ** 2) / scales[n] ** 2
        return total

    lo, hi = (lag - 1) * dt, (lag + 1) * dt
    res = scipy.optimize.minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                                         options={"xatol": 1e-4 * dt})
    return float(res.x) if cost(res.x) <= cost(lag * dt) else lag * dt


# -- the validation --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Validation:
    """A record laid over its scenario's simulation.

    Attributes
    ----------
    source, scenario : str
        The record and the scenario (file names).
    time_shift : float, [s]
        ``tau``: the record lags the simulation by this much.
    t : ndarray, shape (n,), [s]
        The time base.
    measured : dict name -> ndarray (n,)
        The record with its offset removed, NaN where masked.
    simulated : dict name -> ndarray (n,)
        The simulation at ``t - tau``, NaN outside the run.
    fits : dict name -> ChannelFit
    resampled : bool
    offsets : str
    """

    source: str
    scenario: str
    time_shift: float
    t: np.ndarray
    measured: Mapping[str, np.ndarray]
    simulated: Mapping[str, np.ndarray]
    fits: Mapping[str, ChannelFit]
    resampled: bool
    offsets: str

    def to_json(self) -> dict:
        """The content of ``validation.json``."""
        return {
            "maglevsim_version": __version__,
            "record": self.source,
            "scenario": self.scenario,
            "time_shift_s": self.time_shift,
            "time_shift_convention": "record(t) = simulation(t - time_shift_s): positive when the record lags",
            "time_base": {"start_s": float(self.t[0]), "stop_s": float(self.t[-1]), "samples": int(self.t.size),
                          "rate_hz": float((self.t.size - 1) / (self.t[-1] - self.t[0])), "resampled": self.resampled},
            "offsets": self.offsets,
            "fit_definition": "100 (1 - ||y - y_sim|| / ||y - mean(y)||), after the offset is removed",
            "channels": {n: f.to_dict() for n, f in self.fits.items()},
        }


def validate(record: Record, scenario: Scenario, *, channels: Sequence[str] | None = None,
             shift: bool = True, max_shift: float | None = None, offsets: str = "mean",
             final_window: float = 0.1, run: ScenarioRun | None = None) -> Validation:
    """Compare a measured record with the simulation of its scenario.

    Parameters
    ----------
    record : Record
    scenario : Scenario
    channels : sequence of str, optional
        Channels to compare; default every signal channel of the record.
    shift : bool
        Estimate the time shift (else 0).
    max_shift : float, [s], optional
        Largest shift searched; default a tenth of the scenario's duration.
    offsets : {"mean", "initial", "none"}
        Static offsets: the mean difference over the record, over its quiet start (before the
        scenario's first jump, or the first tenth of the run without one), or none.
    final_window : float
        Fraction of the samples, at the end, over which the final error is averaged.
    run : ScenarioRun, optional
        The scenario's simulation, if it has been run already.

    Returns
    -------
    Validation
    """
    names = _channels(record, channels)
    base = time_base(record, scenario.duration, names)
    run = run if run is not None else run_scenario(scenario)
    t_sim = run.result.t
    sim = model_signals(run, names)
    if max_shift is None:
        max_shift = 0.1 * scenario.duration
    if not (max_shift >= 0 and math.isfinite(max_shift)):
        raise InputError(f"max_shift: expected a time >= 0 s, got {max_shift!r}")
    tau = estimate_time_shift(base.t, base.data, t_sim, sim, max_shift) if shift and max_shift > 0 else 0.0
    quiet_until = min(j.start for j in scenario.jumps) if scenario.jumps else 0.1 * scenario.duration
    initial = base.t - tau < quiet_until
    fits, measured, simulated = {}, {}, {}
    for n in names:
        s = _shifted(t_sim, sim[n], base.t, tau)
        try:
            fits[n], measured[n] = channel_fit(n, base.data[n], s, offsets=offsets, final_window=final_window,
                                               initial=initial)
        except RecordError as exc:
            raise RecordError(f"{record.source}: {exc}") from None
        simulated[n] = s
    return Validation(record.source, scenario.where, tau, base.t, measured, simulated, fits, base.resampled, offsets)


def _channels(record: Record, channels: Sequence[str] | None) -> list[str]:
    if channels is None:
        return list(record.names)
    names = list(channels)
    for n in names:
        if n not in CHANNELS:
            raise RecordError(f"{record.source}: {n}: unknown channel; expected any of {', '.join(CHANNELS)}")
        if n not in record.channels:
            raise RecordError(f"{record.source}: {n}: channel missing from the record (it has "
                              f"{', '.join(record.names)})")
    if not names:
        raise RecordError(f"{record.source}: no channel to compare")
    return names


# -- text and files -----------------------------------------------------------------------------------------
_HEAD = ("channel", "fit [%]", "RMS error", "peak error", "final error", "offset", "unit")
_DISPLAY = {"m": ("mm", 1e3), "A": ("A", 1.0), "m/s^2": ("m/s^2", 1.0)}


def _rows(v: Validation) -> list[tuple[str, ...]]:
    rows = []
    for n, f in v.fits.items():
        unit, k = _DISPLAY[f.unit]
        fmt = lambda x: f"{k * x:.4g}"  # noqa: E731
        rows.append((n, "n/a" if not math.isfinite(f.fit_percent) else f"{f.fit_percent:.2f}", fmt(f.rms_error),
                     fmt(f.peak_error), fmt(f.final_error), fmt(f.offset), unit))
    return rows


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
    return "\n".join([line(head), "-" * (sum(widths) + 2 * (len(widths) - 1))] + [line(r) for r in rows])


def validation_summary(v: Validation) -> str:
    """The terminal summary: time shift and the table of channels."""
    return "\n".join([f"record {v.source} against scenario {v.scenario}: time shift {1e3 * v.time_shift:.4g} ms "
                      f"(record late when positive), offsets removed: {v.offsets}", _table(_HEAD, _rows(v))])


def _figures(v: Validation) -> dict[str, object]:
    from .plots import corner_figure

    figs = {}
    for name, (prefix, unit, scale, _) in FIGURES.items():
        if not any(f"{prefix}{k}" in v.fits for k in range(1, 5)):
            continue
        names = tuple(f"{prefix}{k}" for k in range(1, 5))
        nan = np.full(v.t.size, np.nan)
        sim = Result(v.t, np.column_stack([v.simulated.get(n, nan) for n in names]), names)
        meas = Result(v.t, np.column_stack([v.measured.get(n, nan) for n in names]), names)
        title = (f"{Path(v.source).name} against {Path(v.scenario).name}: shift {1e3 * v.time_shift:.3g} ms; fit "
                 + ", ".join(f"{n} {v.fits[n].fit_percent:.1f} %" for n in names if n in v.fits))
        figs[name] = corner_figure(sim, prefix, scale=scale, unit=unit, title=title, overlays={"measured": meas})
    return figs


_CSS = ("body{font-family:sans-serif;max-width:1000px;margin:2em auto;line-height:1.45;color:#222}"
        "table{border-collapse:collapse;font-size:0.9em;margin:0.8em 0}td,th{border:1px solid #ccc;padding:2px 6px;"
        "text-align:right}td:first-child,th:first-child{text-align:left}img{max-width:100%}"
        "figcaption{font-size:0.9em;color:#555}code{background:#f3f3f3;padding:0 3px}")


def _html(v: Validation, images: Mapping[str, bytes]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in _HEAD)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in _rows(v))
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>maglevsim validation</title>"
             f"<style>{_CSS}</style></head><body>",
             "<h1>Model against measured record</h1>",
             f"<p>Record <code>{html.escape(v.source)}</code>, scenario <code>{html.escape(v.scenario)}</code>. "
             f"Time base: {v.t.size} samples from {v.t[0]:.6g} s to {v.t[-1]:.6g} s"
             f"{' (resampled: the record was not evenly spaced)' if v.resampled else ''}. "
             f"Time shift {1e3 * v.time_shift:.4g} ms (positive: the record lags the simulation), from the "
             "peak of the channels' normalized cross-correlation, refined by least squares. "
             f"Static offsets removed: {html.escape(v.offsets)}.</p>",
             "<p>Fit = 100 (1 - ||y - y<sub>sim</sub>|| / ||y - mean(y)||) as MATLAB's <code>compare</code>; "
             "errors after the offset is removed; final error: the mean error over the last tenth of the record. "
             "Missing samples are left out.</p>",
             f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"]
    for name, data in images.items():
        b64 = base64.b64encode(data).decode("ascii")
        parts.append(f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{b64}">'
                     f"<figcaption>{html.escape(FIGURES[name][3])}</figcaption></figure>")
    parts.append(f"<p style='color:#888;font-size:0.8em'>maglevsim {__version__}</p></body></html>")
    return "\n".join(parts)


def write_validation(v: Validation, out: str | Path) -> list[Path]:
    """Write ``validation.json``, the overlay figures and ``report.html`` into ``out``, each atomically."""
    from .plots import save_figure

    out = Path(out)
    text = json.dumps(v.to_json(), indent=2, allow_nan=False) + "\n"
    figs = _figures(v)
    written, images = [], {}
    for name, fig in figs.items():
        save_figure(fig, out / name)
        images[name] = (out / name).read_bytes()
        written.append(out / name)
    atomic_write_text(out / "validation.json", text)
    atomic_write_text(out / "report.html", _html(v, images))
    return written + [out / "validation.json", out / "report.html"]
