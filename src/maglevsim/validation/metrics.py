"""The metrics of a comparison of a record with a simulation: fit, errors, offsets, time shift.

Channel by channel (``g1..g4`` [m], ``i1..i4`` [A], ``a1..a4`` [m/s^2]), after the offset is
removed::

    offset        o_k = mean(y_k - y_sim,k), the static offset of a sensor: over the whole record
                  (``"mean"``), over its quiet start (``"initial"``), or none
    fit           100 (1 - ||y - y_sim|| / ||y - mean(y)||)  [%]   (MATLAB's ``compare``)
    rms error     sqrt(mean((y - y_sim)^2))
    peak error    max |y - y_sim|
    final error   mean(y - y_sim) over the last ``final_window`` of the compared span

The time shift ``tau``, with ``y(t) ~ y_sim(t - tau)`` (positive when the record lags the
simulation): coarse, the peak of the summed normalized cross-correlation of the channels;
refined to a fraction of a sample by minimizing the least-squares misfit over the sample on
either side of the peak. Missing samples (NaN) are masked out of every sum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import scipy.optimize
import scipy.signal

from ..errors import InputError, RecordError
from ..records import unit_of
from ..units import to_si

__all__ = ["OFFSETS", "ChannelFit", "fit_percent", "channel_fit", "estimate_time_shift", "shifted"]

#: Ways of removing the static offsets.
OFFSETS = ("mean", "initial", "none")


def shifted(t_sim: np.ndarray, y_sim: np.ndarray, t: np.ndarray, shift: float) -> np.ndarray:
    """``y_sim(t - shift)``, NaN outside the simulated span (to a rounding tolerance).

    Parameters
    ----------
    t_sim : ndarray, shape (N,), [s]
        The simulation's times, increasing.
    y_sim : ndarray, shape (N,)
        A simulated channel.
    t : ndarray, shape (n,), [s]
        The record's times.
    shift : float, [s]
        The time shift ``tau`` (the record lags by it).

    Returns
    -------
    ndarray, shape (n,)
        Linear interpolation; NaN outside ``[t_sim[0], t_sim[-1]]``.
    """
    tq = t - shift
    eps = 1e-9 * (t_sim[-1] - t_sim[0])
    tq = np.where((tq < t_sim[0]) & (tq > t_sim[0] - eps), t_sim[0], tq)
    tq = np.where((tq > t_sim[-1]) & (tq < t_sim[-1] + eps), t_sim[-1], tq)
    return np.interp(tq, t_sim, y_sim, left=np.nan, right=np.nan)


def fit_percent(y: np.ndarray, y_sim: np.ndarray, mask: np.ndarray | None = None) -> float:
    """``100 (1 - ||y - y_sim|| / ||y - mean(y)||)`` over the samples in ``mask`` (MATLAB's ``compare``).

    100 is a perfect fit; 0 is no better than the mean of the record; it can be negative.

    Parameters
    ----------
    y : ndarray, shape (n,)
        The record's channel.
    y_sim : ndarray, shape (n,)
        The simulated channel on the same times (same unit).
    mask : ndarray of bool, shape (n,), optional
        Samples to compare; default those where both are finite.

    Returns
    -------
    float, [%]
        NaN if the record is constant over the mask.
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

    Parameters
    ----------
    name, unit : str
    fit_percent : float, [%]
    rms_error, peak_error, final_error : float, [unit]
        After the offset is removed; ``final_error`` the mean error over the final window.
    offset : float, [unit]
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
        """The fields but ``name`` as a JSON-ready dict, non-finite floats as ``None``."""
        d = {k: getattr(self, k) for k in ("unit", "fit_percent", "rms_error", "peak_error", "final_error", "offset",
                                           "samples", "masked")}
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def channel_fit(name: str, y: np.ndarray, y_sim: np.ndarray, *, offsets: str = "mean",
                final_window: float = 0.1, initial: np.ndarray | None = None) -> tuple[ChannelFit, np.ndarray]:
    """Metrics of one channel, and the record with its offset removed (NaN where masked).

    Parameters
    ----------
    name : str
        The channel (``g1`` ... ``a4``): its unit.
    y, y_sim : ndarray, shape (n,), [SI unit of the channel]
        Record and simulation on the same times; NaN where missing.
    offsets : {"mean", "initial", "none"}
        The offset: the mean difference over all samples, over those in ``initial``, or none.
    final_window : float
        Fraction of the compared samples, at the end, that the final error averages over.
    initial : ndarray of bool, shape (n,), optional
        The quiet start of the record, for ``offsets="initial"``.

    Returns
    -------
    fit : ChannelFit
        The metrics.
    measured : ndarray, shape (n,)
        The record less its offset, NaN where masked.
    """
    if offsets not in OFFSETS:
        raise InputError(f"offsets: expected one of {', '.join(OFFSETS)}, got {offsets!r}")
    if not 0 < final_window <= 1:
        raise InputError(f"final_window: expected a fraction in (0, 1], got {final_window!r}")
    mask = np.isfinite(y) & np.isfinite(y_sim)
    unit = unit_of(name)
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
    measured : dict name -> ndarray, shape (n,)
        The record's channels on ``t``, NaN where missing.
    t_sim : ndarray, shape (N,), [s]
        The simulation's times.
    simulated : dict name -> ndarray, shape (N,)
        The simulated channels (every name of ``measured``).
    max_shift : float, str or pint Quantity, [s]
        Largest shift searched, either way.

    Returns
    -------
    float, [s]
        ``tau``, to a small fraction of a sample step.
    """
    dt = float((t[-1] - t[0]) / (t.size - 1))
    max_shift = to_si(max_shift, "time", name="max_shift", error=InputError)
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
            s = shifted(t_sim, simulated[n], t, tau)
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
