"""The linear analysis of a design, end to end: modes, margins, frequency responses, speed sweep,
and its report (``analysis.json``, ``speed_sweep.csv``, PNG figures, ``report.html``).

The stability verdict is the one of the model asked for: the linear (Pade) closed loop's poles
(``Re < 0``), or, with ``model="sampled"``, the eigenvalues of the sampled closed loop's transition
over one period (``|z| < 1``, :func:`~maglevsim.analysis.sampled_closed_loop`). An unstable design
is analysed as far as that means something: its poles are listed and labelled, no margin is
claimed (``margins`` and ``sampled_margins`` are empty), and neither frequency responses nor the
sweep are computed (neither has a steady state).
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from .. import __version__
from ..errors import InputError
from ..html import CSS as _CSS
from ..html import html_table as _html_table
from ..io import atomic_write_text, output_folder, staged
from ..loop import closed_loop
from ..parameters import PARAMETER_SPEC, Parameters
from ..plots import save_figure
from ..units import to_si, to_si_array
from ..texttable import text_table as _table
from .figures import contact_risk_figure, loop_bode, mode_map, sensitivity_figure, sweep_figure, transmissibility_figure
from .frequency import Evaluator
from .loops import LOOPS, loop_transfer
from .margins import LoopMargins, loop_margins
from .modes import Mode, modes
from .sampled import sampled_closed_loop, sampled_margins
from .sweep import SweepPoint, check_sweep, speed_sweep, sweep_table
from .transmissibility import JUMP_PATTERNS, transmissibility

__all__ = ["Analysis", "analyze", "write_report", "summary_table", "DEFAULT_SPEEDS", "FIGURES", "ANALYSIS_MODELS"]

#: Default sweep: 12 speeds from 0.5 to 50 m/s, evenly on a log scale.
DEFAULT_SPEEDS: tuple[float, ...] = tuple(float(v) for v in np.geomspace(0.5, 50.0, 12))
#: Models whose stability and margins :func:`analyze` reports.
ANALYSIS_MODELS: tuple[str, ...] = ("linear", "sampled")
#: Figure files and their captions, in report order.
FIGURES: dict[str, str] = {
    "modes.png": "Closed-loop modes: natural frequency and damping, coloured by the block that moves.",
    "loops_bode.png": "Loop transfers L at each corner (the other three closed) and of the modal loops.",
    "sensitivity.png": "Sensitivity S = 1/(1+L) and complementary sensitivity T of each loop.",
    "transmissibility.png": "Guideway-to-gap and guideway-to-acceleration transmissibility of three jump patterns.",
    "speed_sweep.png": "A joint crossed at speed: gap, acceleration and comfort.",
    "contact_risk.png": "Largest joint height that keeps the clearance margin, against speed.",
}
_CONVENTION = ("L(s) is the loop transfer that closes as 1/(1+L): the signal injected at the break, e, returns "
               "from the controller as -L e (the controller closes u = +G_PD s, docs/model.md).")


@dataclass(frozen=True, eq=False)
class Analysis:
    """Everything the report shows (SI units, frequencies in Hz).

    Parameters
    ----------
    params : Parameters
    stable : bool
        The verdict of ``model``: every pole of the linear closed loop with ``Re < 0``, or every
        eigenvalue of the sampled closed loop's transition with ``|z| < 1``.
    modes : tuple of Mode
        Poles of the linear (Pade) closed loop, labelled.
    margins : tuple of LoopMargins
        Of the linear loops; empty for an unstable design.
    f_hz : ndarray, shape (n_f,), [Hz]
        Grid of the frequency responses.
    loop_response : dict loop -> ndarray, shape (n_f,), complex
        ``L(j 2 pi f)`` of each loop of :data:`~maglevsim.analysis.LOOPS`.
    transmissibility : dict pattern -> {"gap", "acceleration"} -> ndarray, shape (n_f,)
    sweep : tuple of SweepPoint
    height, margin : float, [m]
        Joint height simulated, clearance margin.
    sampled : tuple of LoopMargins
        With ``model="sampled"`` and a stable sampled loop: the margins of the sampled loops at the
        sampling instants, one per loop of :data:`~maglevsim.analysis.LOOPS`.
    sample_rate : float or None, [Hz]
        Rate of the digital controller (``model="sampled"``).
    discretization : str
        PD discretization of the digital controller.
    model : str
        One of :data:`ANALYSIS_MODELS`: whose verdict ``stable`` is.
    sampled_spectral_radius : float or None, [-]
        ``max |z|`` over the eigenvalues of the sampled closed loop's transition (``model="sampled"``).
    """

    params: Parameters
    stable: bool
    modes: tuple[Mode, ...]
    margins: tuple[LoopMargins, ...] = ()
    f_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    loop_response: Mapping[str, np.ndarray] = field(default_factory=dict)
    transmissibility: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)
    sweep: tuple[SweepPoint, ...] = ()
    height: float = 1e-3
    margin: float = 1e-3
    sampled: tuple[LoopMargins, ...] = ()
    sample_rate: float | None = None
    discretization: str = "tustin"
    model: str = "linear"
    sampled_spectral_radius: float | None = None

    @property
    def unstable_modes(self) -> tuple[Mode, ...]:
        """The linear closed loop's poles with ``Re >= 0``."""
        return tuple(m for m in self.modes if not m.stable)

    @property
    def linear_stable(self) -> bool:
        """Whether the linear (Pade) closed loop is stable, whatever ``model``."""
        return not self.unstable_modes

    def to_json(self) -> dict:
        """The content of ``analysis.json``.

        Returns
        -------
        dict
            JSON-ready (no NaN or infinity; unbounded margins are ``None``).
        """
        return {
            "maglevsim_version": __version__,
            "model": self.model,
            "stable": self.stable,
            "loop_convention": _CONVENTION,
            "parameters": self.params.to_mapping(),
            "poles": [m.to_dict() for m in self.modes],
            "margins": [_json_margin(m) for m in self.margins],
            "sampled_margins": [_json_sampled(m, self.sample_rate, self.discretization) for m in self.sampled],
            "sampled_spectral_radius": self.sampled_spectral_radius,
            "speed_sweep": {"height_m": self.height, "margin_m": self.margin, "file": "speed_sweep.csv" if self.sweep else None,
                            "points": len(self.sweep)},
        }


def _json_margin(m: LoopMargins) -> dict:
    d = m.to_dict()
    for key, value in d.items():
        if isinstance(value, float) and not math.isfinite(value):
            d[key] = None
        elif isinstance(value, list):
            d[key] = [v if math.isfinite(v) else None for v in value]
    return d


def _json_sampled(m: LoopMargins, rate: float | None, method: str) -> dict:
    """One sampled loop's margins: the fields of a continuous loop's, with the controller's rate."""
    return {**_json_margin(m), "sample_rate_hz": rate, "discretization": method}


def analyze(p: Parameters | None = None, *, speeds: Sequence[float] = DEFAULT_SPEEDS, height: float = 1e-3,
            margin: float = 1e-3, sweep: bool = True, f_hz: np.ndarray | None = None,
            progress: Callable[[int, int], None] | None = None, model: str = "linear",
            sample_rate: float = 1820.0, discretization: str = "tustin") -> Analysis:
    """Analyse a design: stability, modes, margins, frequency responses and (optionally) the speed sweep.

    Parameters
    ----------
    p : Parameters, optional
        Default Table 1.
    speeds : sequence of float, shape (n_v,), [m/s]
        Speeds of the sweep (floats in SI, quantities or strings with units).
    height : float, [m]
        Joint height of the sweep (positive widens the gap).
    margin : float, [m]
        Clearance margin for the contact-risk chart.
    sweep : bool
        Run the speed sweep.
    f_hz : ndarray, shape (n_f,), [Hz], optional
        Frequency grid of the plotted responses; default 0.1 Hz to 20 kHz, 600 points.
    progress : callable, optional
        ``progress(done, total)`` after each speed of the sweep.
    model : {"linear", "sampled"}
        Whose stability is judged. ``"sampled"``: the sampled-data loop (the PD discretized at
        ``sample_rate`` by ``discretization``, a zero-order hold and the exact delay ``tau_s``),
        stable when its closed loop's transition has every eigenvalue inside the unit circle;
        then its margins at the sampling instants are added (:func:`~maglevsim.analysis.sampled_margins`).
    sample_rate : float, [Hz]
        Rate of the digital controller (``model="sampled"``).
    discretization : str
        PD discretization (``model="sampled"``): ``tustin``, ``zoh``, ``forward``, ``backward``
        or ``matched``.

    Returns
    -------
    Analysis
    """
    p = p or Parameters.paper()
    if model not in ANALYSIS_MODELS:
        raise InputError(f"model: expected one of {', '.join(ANALYSIS_MODELS)}, got {model!r}")
    height = to_si(height, "length", name="height", error=InputError)
    margin = to_si(margin, "length", name="margin", error=InputError)
    sample_rate = to_si(sample_rate, "frequency", name="sample_rate", error=InputError)
    if sweep:
        speeds = check_sweep(p, to_si_array(speeds, "speed", name="speeds", error=InputError), height, margin)
    loop = closed_loop(p, on_unstable="ignore")
    found = tuple(modes(loop))
    linear_stable = loop.is_stable()
    radius = None
    if model == "sampled":
        radius = float(np.max(np.abs(sampled_closed_loop(p, sample_rate, discretization).poles())))
        stable = radius < 1.0
    else:
        stable = linear_stable
    sampled = ()
    if model == "sampled" and stable:
        sampled = tuple(sampled_margins(p, sample_rate, discretization, loop=name) for name in LOOPS)
    settings = dict(height=height, margin=margin, sampled=sampled, model=model, discretization=discretization,
                    sample_rate=sample_rate if model == "sampled" else None, sampled_spectral_radius=radius)
    if not (stable and linear_stable):
        return Analysis(p, stable, found, **settings)
    f = np.geomspace(0.1, 2e4, 600) if f_hz is None else np.asarray(f_hz, dtype=float)
    margins, responses = [], {}
    for name in LOOPS:
        L = loop_transfer(p, name)
        margins.append(loop_margins(L, loop=name))
        responses[name] = Evaluator(L).siso(2 * np.pi * f)
    trans = {k: transmissibility(loop, f, k) for k in JUMP_PATTERNS}
    points = speed_sweep(p, speeds, height=height, margin=margin, progress=progress) if sweep else ()
    return Analysis(p, True, found, tuple(margins), f, responses, trans, points, **settings)


# -- text ----------------------------------------------------------------------------------------
def _num(x: float | None, fmt: str, none: str = "-") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return none
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return format(x, fmt)


def _mode_rows(found: Sequence[Mode]) -> list[tuple[str, ...]]:
    rows = []
    for m in found:
        if m.pole.imag < 0:
            continue
        pole = f"{m.pole.real:.4g} +- {m.pole.imag:.4g}j" if m.pole.imag > 0 else f"{m.pole.real:.4g}"
        share = ", ".join(f"{g} {v:.0%}" for g, v in m.participation if v >= 0.05)
        rows.append((_num(m.freq_hz, ".4g"), _num(m.damping, ".4f"), pole, m.label, share))
    return rows


def _margin_rows(margins: Sequence[LoopMargins]) -> list[tuple[str, ...]]:
    return [(m.loop, _num(m.gain_margin_upper_db, ".2f", "inf"), _num(m.gain_margin_lower_db, ".2f", "-inf"),
             _num(m.phase_margin_deg, ".2f", "inf"), _num(m.gain_crossover_hz, ".2f"),
             _num(m.phase_crossover_hz, ".2f"), _num(None if m.delay_margin_s is None else 1e3 * m.delay_margin_s, ".3f", "inf"),
             _num(m.disk_margin, ".3f"), _num(m.disk_gain_margin_db, ".2f", "inf"), _num(m.disk_phase_margin_deg, ".2f"))
            for m in margins]


def _sweep_rows(points: Sequence[SweepPoint]) -> list[tuple[str, ...]]:
    return [(pt.case, _num(pt.speed, ".3g"), _num(1e3 * pt.peak_gap_deviation, ".3f"), _num(1e3 * pt.min_gap, ".3f"),
             _num(pt.peak_acceleration, ".3g"), _num(pt.wk_mtvv, ".3g"), _num(pt.wk_vdv, ".3g"),
             _num(1e3 * pt.max_height, ".3g")) for pt in points]


_MODE_HEAD = ("f [Hz]", "damping", "pole [rad/s]", "mode", "participation")
_MARGIN_HEAD = ("loop", "GM+ [dB]", "GM- [dB]", "PM [deg]", "f_gc [Hz]", "f_pc [Hz]", "DM [ms]", "disk alpha",
                "disk GM [dB]", "disk PM [deg]")
_SWEEP_HEAD = ("case", "v [m/s]", "max|g| [mm]", "min gap [mm]", "max|a| [m/s^2]", "Wk MTVV [m/s^2]",
               "Wk VDV [m/s^1.75]", "max joint [mm]")


def _linear_verdict(a: Analysis) -> str:
    n = len(a.modes)
    if a.linear_stable:
        slowest = min(-m.pole.real for m in a.modes)
        return f"STABLE: {n} poles, slowest decay rate {slowest:.4g} 1/s"
    return f"UNSTABLE: {len(a.unstable_modes)} of {n} poles with Re >= 0"


_NOTHING_CLAIMED = "no margins claimed, no frequency responses or speed sweep"


def _verdict(a: Analysis) -> str:
    if a.model == "sampled":
        word = "STABLE" if a.stable else "UNSTABLE"
        line = (f"sampled closed loop {word} at {a.sample_rate:g} Hz ({a.discretization}): spectral radius "
                f"{a.sampled_spectral_radius:.6g} of the transition over one period (stable below 1)")
        line += f"; linear (Pade) closed loop {_linear_verdict(a)}"
        if not a.stable:
            return f"{line}; {_NOTHING_CLAIMED}"
        if not a.linear_stable:
            return f"{line}; no margins of the linear loops, frequency responses or speed sweep"
        return line
    line = f"closed loop {_linear_verdict(a)}"
    return line if a.stable else f"{line}; {_NOTHING_CLAIMED}"


def _sampled_caption(a: Analysis) -> str:
    return (f"Margins of the sampled loop at the sampling instants ({a.sample_rate:g} Hz, {a.discretization}, "
            "zero-order hold, exact delay tau_s; DM = PM / crossover):")


def summary_table(a: Analysis) -> str:
    """The terminal summary: verdict, modes, margins and the sweep.

    Parameters
    ----------
    a : Analysis

    Returns
    -------
    str
        Lines of text, no trailing newline.
    """
    parts = [_verdict(a), "", "Modes (complex pairs once):", _table(_MODE_HEAD, _mode_rows(a.modes))]
    if a.margins:
        parts += ["", "Margins (closed loop = 1/(1+L); GM+/GM- the stable gain range, DM delay margin):",
                  _table(_MARGIN_HEAD, _margin_rows(a.margins))]
    if a.sampled:
        parts += ["", _sampled_caption(a), _table(_MARGIN_HEAD, _margin_rows(a.sampled))]
    if a.sweep:
        parts += ["", f"Speed sweep: joint of {1e3 * a.height:g} mm (positive widens the gap), clearance margin "
                  f"{1e3 * a.margin:g} mm; max joint = largest height of either sign that keeps it:",
                  _table(_SWEEP_HEAD, _sweep_rows(a.sweep))]
    return "\n".join(parts)


# -- files ---------------------------------------------------------------------------------------
def _figures(a: Analysis) -> dict[str, object]:
    figs: dict[str, object] = {"modes.png": mode_map(a.modes)}
    if a.loop_response:
        figs["loops_bode.png"] = loop_bode(a.f_hz, a.loop_response, a.margins)
        figs["sensitivity.png"] = sensitivity_figure(a.f_hz, a.loop_response)
        figs["transmissibility.png"] = transmissibility_figure(a.f_hz, a.transmissibility)
    if a.sweep:
        figs["speed_sweep.png"] = sweep_figure(a.sweep, a.params.c_0, a.margin)
        figs["contact_risk.png"] = contact_risk_figure(a.sweep, a.margin)
    return figs


def _html(a: Analysis, images: Mapping[str, bytes]) -> str:
    def fig(name: str) -> str:
        if name not in images:
            return ""
        data = base64.b64encode(images[name]).decode("ascii")
        return (f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(FIGURES[name])}</figcaption></figure>")

    params = [(k, v, PARAMETER_SPEC[k][2]) for k, v in a.params.to_mapping().items()]
    s = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>maglevsim analysis</title><style>{_CSS}</style>"
         "</head><body>",
         "<h1>Linear analysis of a maglev suspension design</h1>",
         f"<p class='verdict {'ok' if a.stable and a.linear_stable else 'bad'}'>{html.escape(_verdict(a))}</p>",
         "<h2>1. Design</h2>", _html_table(("parameter", "value", "meaning"), params),
         "<h2>2. Modes</h2>",
         "<p>Every closed-loop pole (complex pairs once). The label comes from the mode itself: the block with the "
         "largest participation factor, and the corner pattern (heave, roll, pitch, or the twist "
         "<code>[1,-1,-1,1]</code> that does not move the body).</p>",
         _html_table(_MODE_HEAD, _mode_rows(a.modes)), fig("modes.png")]
    if not (a.stable and a.linear_stable):
        bad = []
        if a.unstable_modes:
            bad.append("unstable poles of the linear closed loop: " + ", ".join(
                f"{m.pole.real:.4g}{m.pole.imag:+.4g}j [rad/s] ({m.label})" for m in a.unstable_modes))
        if a.model == "sampled" and not a.stable:
            bad.append(f"the sampled closed loop at {a.sample_rate:g} Hz has an eigenvalue of modulus "
                       f"{a.sampled_spectral_radius:.6g} (outside the unit circle)")
        why = "; ".join(bad)
        s.append("<p><b>The design is unstable: no stability margins are claimed</b>, and no frequency responses or "
                 "speed sweep are shown (an unstable loop has no steady state). "
                 + html.escape(why[:1].upper() + why[1:]) + ".</p>")
        if a.sampled:                       # the sampled loop is stable, the linear one is not
            s += [f"<p>{html.escape(_sampled_caption(a))}</p>", _html_table(_MARGIN_HEAD, _margin_rows(a.sampled))]
    else:
        s += ["<h2>3. Stability margins</h2>",
              f"<p>{html.escape(_CONVENTION)} Corner loops: one corner's control input broken, the other three closed. "
              "Modal loops: all four inputs broken and seen through the corner patterns <code>u = V mu</code>, "
              "<code>nu = V^-1 v</code> with <code>V = [W, t]</code>, the other modal channels closed (they do not "
              "couple; the twist loop is identically zero and has no margin to report).</p>",
              "<p>GM+ / GM-: the stable range of loop-gain factors (GM- is a minimum gain for an open-loop unstable "
              "loop); PM: phase margin at the gain crossover f_gc; f_pc: phase crossover of the gain margin closer to "
              "0 dB (0 Hz: the crossing at DC); DM: delay margin, the smallest added delay that puts a pole on the "
              "imaginary axis; disk: the balanced disk margin alpha = 1/max|S - 1/2| (Seiler, Packard and Gahinet "
              "2020) with the gain and phase variations it covers simultaneously. All from the frequency response "
              "with the crossings refined to machine precision.</p>",
              _html_table(_MARGIN_HEAD, _margin_rows(a.margins)),
              *([f"<p>The sampled-data loop at the sampling instants: the PD discretized at {a.sample_rate:g} Hz "
                 f"({html.escape(a.discretization)}), a zero-order hold and the exact delay tau_s in place of the "
                 "Pade approximant, broken as the loops above; margins by the same engine, from its frequency "
                 "response on the unit circle up to Nyquist (DM: phase margin over crossover frequency).</p>",
                 _html_table(_MARGIN_HEAD, _margin_rows(a.sampled))] if a.sampled else []),
              fig("loops_bode.png"), fig("sensitivity.png"),
              "<h2>4. Transmissibility</h2>",
              "<p>Jump patterns on the corners (1 left front, 2 left rear, 3 right front, 4 right rear): in-phase "
              "<code>[1,1,1,1]</code>, roll-like (left +, right -) <code>[1,1,-1,-1]</code>, pitch-like (front +, "
              "rear -) <code>[1,-1,1,-1]</code>; the gap and corner accelerations are read through the same "
              "pattern.</p>", fig("transmissibility.png")]
        if a.sweep:
            s += ["<h2>5. Crossing a joint at speed</h2>",
                  f"<p>A joint of {1e3 * a.height:g} mm (positive widens the gap) with the cosine transition of eq. 19 "
                  "over 20 mm, on the left rail only (one rail) or on both; the front corners meet it first, the rear "
                  f"ones l_v/v later. Clearance margin {1e3 * a.margin:g} mm. Wk: ISO 2631-1 weighting of the body's "
                  "vertical acceleration; MTVV the largest 1 s running r.m.s., VDV the fourth-power dose. "
                  "max joint: largest joint of either sign that keeps the physical gap above the margin "
                  "(the model is linear, so the gap scales with the height).</p>",
                  _html_table(_SWEEP_HEAD, _sweep_rows(a.sweep)), fig("speed_sweep.png"), fig("contact_risk.png")]
    s.append(f"<p style='color:#888;font-size:0.8em'>maglevsim {__version__}; linear model of docs/model.md.</p>"
             "</body></html>")
    return "\n".join(s)


def write_report(a: Analysis, out: str | Path) -> list[Path]:
    """Write ``analysis.json``, ``speed_sweep.csv`` (if swept), the PNG figures and ``report.html``.

    The folder is written as one, with its ``manifest.json`` (:func:`maglevsim.io.output_folder`).

    Parameters
    ----------
    a : Analysis
    out : str or Path
        Folder: new, empty or a previous output folder (replaced).

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out)
    written = []
    images: dict[str, bytes] = {}
    with output_folder(out, "analyze"):
        for name, figure in _figures(a).items():
            path = out / name
            save_figure(figure, path)
            images[name] = staged(path).read_bytes()
            written.append(path)
        if a.sweep:
            atomic_write_text(out / "speed_sweep.csv", sweep_table(a.sweep))
            written.append(out / "speed_sweep.csv")
        atomic_write_text(out / "analysis.json", json.dumps(a.to_json(), indent=2, allow_nan=False) + "\n")
        written.append(out / "analysis.json")
        atomic_write_text(out / "report.html", _html(a, images))
        written.append(out / "report.html")
    return written
