"""Crossing a rail joint at a range of speeds: gaps, accelerations, comfort, and the contact risk.

A joint is a step of height ``H`` on a rail (positive widens the gap, docs/model.md) with the cosine
transition of eq. 19 over ``lambda`` (the sensor diameter, 20 mm). Travelling at ``v``, the
front corners (1, 3) meet it at ``t0`` and the rear corners (2, 4) at ``t0 + l_v / v``
(``docs/model.md``, "Moving over a guideway"). The per-corner inputs are those of
:func:`maglevsim.inputs.joint_inputs`: a single joint at constant speed, the special case of
:func:`maglevsim.motion.corner_inputs` that needs no guideway object.

For every speed the exact simulation (:func:`maglevsim.simulate`) of the closed loop, with the
ISO 2631-1 Wk filter on the body's vertical acceleration ``z'' = mean(a_k)``, gives:

- the peak gap deviation ``max |g_k|`` and the smallest physical gap ``c_0 + min g_k``;
- the peak corner acceleration ``max |a_k|`` (eq. 18);
- the Wk-weighted MTVV (1 s running r.m.s.) and VDV of ``z''`` (see :mod:`.comfort`);
- the largest joint height that keeps the physical gap above a clearance margin. The model is
  linear, so the response to a joint of height ``eta`` is ``eta / H`` times the simulated one:
  with ``r = g / H``, a widening joint (``eta > 0``) keeps ``c_0 + eta min r >= margin`` for
  ``eta <= (c_0 - margin) / (-min r)``, a narrowing one (``eta < 0``) for
  ``|eta| <= (c_0 - margin) / max r``. ``inf`` where the gap never closes.

The record runs in two parts: the crossing at a step small enough for the transition
(``lambda / v / 40``, at most 0.1 ms) until the vehicle has settled (ten times the slowest
closed-loop time constant), then the weighting filter's slow tail, continued exactly from the
final state, at 0.5 ms for 5 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from ..errors import InputError
from ..inputs import joint_inputs
from ..io import atomic_write_text
from ..loop import closed_loop
from ..parameters import Parameters
from ..simulation import simulate
from ..system import LinearSystem, connect, series_names
from ..units import to_si, to_si_array
from .comfort import mtvv, vdv, weighting_filter

if TYPE_CHECKING:
    from .envelope import ContactEnvelope

__all__ = ["SWEEP_CASES", "SweepPoint", "speed_sweep", "sweep_speeds", "check_sweep", "sweep_table", "write_sweep_csv",
           "largest_heights"]

#: Cases of the sweep: name -> rails with the joint.
SWEEP_CASES: dict[str, str] = {"one rail": "left", "both rails": "both"}

_CSV_COLUMNS = ("case", "speed_m_s", "height_m", "peak_gap_deviation_m", "min_gap_m", "peak_acceleration_m_s2",
                "wk_mtvv_m_s2", "wk_vdv_m_s1_75", "max_height_m", "max_height_widening_m", "max_height_narrowing_m")


@dataclass(frozen=True)
class SweepPoint:
    """One joint crossing (SI units).

    Parameters
    ----------
    case : str
        A key of :data:`SWEEP_CASES`.
    speed : float, [m/s]
    height : float, [m]
        Simulated joint height (positive widens the gap).
    peak_gap_deviation : float, [m]
        ``max |g_k|`` over corners and time.
    min_gap : float, [m]
        Smallest physical gap ``c_0 + min g_k``.
    peak_acceleration : float, [m/s^2]
        ``max |a_k|``.
    wk_mtvv : float, [m/s^2]
        Wk-weighted maximum 1 s running r.m.s. of the body's vertical acceleration.
    wk_vdv : float, [m/s^1.75]
    max_height_widening, max_height_narrowing : float, [m]
        Largest joint of either sign that keeps the gap above the margin (``inf``: any).
    max_height : float, [m]
        The smaller of the two.
    """

    case: str
    speed: float
    height: float
    peak_gap_deviation: float
    min_gap: float
    peak_acceleration: float
    wk_mtvv: float
    wk_vdv: float
    max_height_widening: float
    max_height_narrowing: float
    max_height: float

    def row(self) -> tuple:
        """The point in the column order of :func:`sweep_table`."""
        return (self.case, self.speed, self.height, self.peak_gap_deviation, self.min_gap, self.peak_acceleration,
                self.wk_mtvv, self.wk_vdv, self.max_height, self.max_height_widening, self.max_height_narrowing)


def _sweep_system(loop: LinearSystem) -> LinearSystem:
    """Closed loop with ``az = mean(a_k)`` (= z'') and its Wk-weighted ``aw``."""
    mean = LinearSystem(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((1, 0)), np.full((1, 4), 0.25),
                        series_names("a"), ("az",), (), {"az": "m/s^2"})
    outs = series_names("g") + series_names("a") + ("az", "aw")
    return connect([loop, mean, weighting_filter()], series_names("h"), outs, name="sweep system")


def largest_heights(r_min: float, r_max: float, room: float) -> tuple[float, float]:
    """Largest widening and narrowing joint of a linear response (module docstring).

    Parameters
    ----------
    r_min, r_max : float, [m/m]
        Smallest and largest gap deviation per unit joint height (a widening joint's response).
    room : float, [m]
        ``c_0 - margin``.

    Returns
    -------
    widening, narrowing : float, [m]
        ``inf`` where the gap never closes.
    """
    widening = room / -r_min if r_min < 0 else math.inf
    narrowing = room / r_max if r_max > 0 else math.inf
    return widening, narrowing


def sweep_speeds(speeds: object) -> list[float]:
    """Speeds of a sweep as floats in m/s.

    Parameters
    ----------
    speeds : sequence of (float, str or pint.Quantity), or a pint Quantity array, [m/s]
        Each an SI float, a quantity or a string with its unit (``"36 km/h"``).

    Returns
    -------
    list of float, [m/s]
    """
    if hasattr(speeds, "magnitude") or isinstance(speeds, str):
        values = np.atleast_1d(to_si_array(speeds, "speed", name="speeds", error=InputError))
        return [float(v) for v in values.ravel()]
    try:
        items = list(speeds)
    except TypeError:
        raise InputError(f"speeds: expected a sequence of speeds [m/s], got {speeds!r}") from None
    return [to_si(v, "speed", name=f"speeds[{i}]", error=InputError) for i, v in enumerate(items)]


def check_sweep(p: Parameters, speeds: Sequence[float], height: float, margin: float, length: float = 0.02,
                cases: Sequence[str] = tuple(SWEEP_CASES)) -> list[float]:
    """Validate the settings of :func:`speed_sweep`; returns the speeds as floats.

    Parameters
    ----------
    p : Parameters
    speeds : sequence of float, [m/s]
        As :func:`sweep_speeds` takes them.
    height : float, [m]
    margin : float, [m]
    length : float, [m]
    cases : sequence of str

    Returns
    -------
    list of float, [m/s]
    """
    speeds = sweep_speeds(speeds)
    height = to_si(height, "length", name="height", error=InputError)
    margin = to_si(margin, "length", name="margin", error=InputError)
    length = to_si(length, "length", name="length", error=InputError)
    if not speeds or not all(v > 0 for v in speeds):
        raise InputError(f"speeds: expected one or more finite speeds > 0 m/s, got {speeds!r}")
    if not height != 0:
        raise InputError(f"height: expected a finite non-zero joint height [m], got {height!r}")
    if not 0 <= margin < p.c_0:
        raise InputError(f"margin: expected a clearance margin in [0, c_0) = [0, {p.c_0:g}) m, got {margin!r}")
    if not length > 0:
        raise InputError(f"length: expected a finite transition length > 0 m, got {length!r}")
    unknown = [c for c in cases if c not in SWEEP_CASES]
    if unknown or not cases:
        raise InputError(f"cases: expected some of {', '.join(SWEEP_CASES)}, got {list(cases)!r}")
    return speeds


def speed_sweep(p: Parameters | None, speeds: Sequence[float], *, height: float = 1e-3, margin: float = 1e-3,
                length: float = 0.02, cases: Sequence[str] = tuple(SWEEP_CASES),
                progress: Callable[[int, int], None] | None = None) -> tuple[SweepPoint, ...]:
    """Simulate a joint crossed at each speed, for each case; see the module docstring.

    Parameters
    ----------
    p : Parameters, optional
        Default Table 1. The closed loop must be stable (:class:`~maglevsim.StabilityError`).
    speeds : sequence of float, [m/s], each > 0
        SI floats, pint Quantities or strings with a unit (:func:`sweep_speeds`); likewise the
        lengths below.
    height : float, [m], non-zero
        Joint height simulated (positive widens the gap).
    margin : float, [m], ``0 <= margin < c_0``
        Clearance the physical gap must keep.
    length : float, [m]
        Transition length ``lambda`` (eq. 19).
    cases : sequence of str
        Keys of :data:`SWEEP_CASES`.
    progress : callable, optional
        Called as ``progress(done, total)`` after each speed.

    Returns
    -------
    tuple of SweepPoint
        Ordered by case, then speed.
    """
    p = p or Parameters.paper()
    speeds = check_sweep(p, speeds, height, margin, length, cases)
    height = to_si(height, "length", name="height", error=InputError)
    margin = to_si(margin, "length", name="margin", error=InputError)
    length = to_si(length, "length", name="length", error=InputError)
    loop = closed_loop(p)
    sys = _sweep_system(loop)
    slowest = float(np.min(-loop.poles().real))
    settle = 10.0 / slowest
    names = sys.outputs
    gi = [names.index(f"g{k}") for k in range(1, 5)]
    ai = [names.index(f"a{k}") for k in range(1, 5)]
    wi = names.index("aw")
    results: dict[tuple[str, float], SweepPoint] = {}
    for n, v in enumerate(speeds):
        dt = min(length / v / 40.0, 1e-4)
        t_end = p.l_v / v + length / v + settle
        t1 = np.arange(int(math.ceil(t_end / dt)) + 1) * dt
        h1 = np.stack([joint_inputs(t1, v, height, rails=SWEEP_CASES[c], length=length, wheelbase=p.l_v)
                       for c in cases])
        r1 = simulate(sys, t1, h1, hold="foh")
        dt2 = 5e-4
        t2 = t1[-1] + np.arange(int(5.0 / dt2) + 1) * dt2
        h2 = np.broadcast_to(h1[:, -1:, :], (len(cases), t2.size, 4)).copy()
        r2 = simulate(sys, t2, h2, hold="foh", x0=r1.x_final)
        for b, c in enumerate(cases):
            y = np.concatenate([r1.y[b], r2.y[b, 1:]])
            t = np.concatenate([t1, t2[1:]])
            g, a, aw = y[:, gi], y[:, ai], y[:, wi]
            r = g / height
            wid, nar = largest_heights(float(r.min()), float(r.max()), p.c_0 - margin)
            results[(c, v)] = SweepPoint(
                case=c, speed=v, height=height, peak_gap_deviation=float(np.abs(g).max()),
                min_gap=float(p.c_0 + g.min()), peak_acceleration=float(np.abs(a).max()),
                wk_mtvv=mtvv(t, aw), wk_vdv=vdv(t, aw), max_height_widening=wid, max_height_narrowing=nar,
                max_height=min(wid, nar))
        if progress is not None:
            progress(n + 1, len(speeds))
    return tuple(results[(c, v)] for c in cases for v in speeds)


_ENVELOPE_COLUMNS = ("linear_max_height_m", "linear_max_height_widening_m", "linear_max_height_narrowing_m",
                     "ratio_widening", "ratio_narrowing", "linear_not_to_be_used",
                     "first_unsafe_widening_m", "first_unsafe_narrowing_m", "event_widening", "event_narrowing",
                     "mechanism_widening", "mechanism_narrowing", "safe_up_to_cap_widening", "safe_up_to_cap_narrowing",
                     "digital_linear_max_height_widening_m", "digital_linear_max_height_narrowing_m")
_LIMIT_COLUMNS = ("no_current_limit_max_height_widening_m", "no_current_limit_max_height_narrowing_m")


def _cell(x) -> str:
    if isinstance(x, str):
        return x
    if isinstance(x, bool):
        return "true" if x else "false"
    if x is None:
        return ""
    return f"{x:.10g}"


def sweep_table(points: Sequence[SweepPoint], envelope: "ContactEnvelope | None" = None) -> str:
    """The sweep as CSV text: a header of SI-unit column names, then one row per crossing.

    Without ``envelope``, ``max_height*`` are the linear model's figures. With it, they are the
    contact envelope of the nonlinear digital vehicle (the headline), and the linear ones follow
    as ``linear_max_height*``, with the ratios ``linear / nonlinear``, the flag
    ``linear_not_to_be_used`` (a ratio beyond :data:`~maglevsim.analysis.RATIO_LIMIT` in either
    direction), the first unsafe heights, what stopped those runs, the mechanisms, and the linear
    digital (``sampled``) envelope; with a current limit, the envelope without it.

    Parameters
    ----------
    points : sequence of SweepPoint
    envelope : ContactEnvelope, optional
        Of the same speeds and cases (:func:`~maglevsim.analysis.contact_envelope`).

    Returns
    -------
    str
    """
    columns = _CSV_COLUMNS + ((_ENVELOPE_COLUMNS + (_LIMIT_COLUMNS if envelope.compared else ()))
                              if envelope is not None else ())
    lines = [",".join(columns)]
    for pt in points:
        row = list(pt.row())
        if envelope is not None:
            wid = envelope.point(pt.case, "widening", pt.speed)
            nar = envelope.point(pt.case, "narrowing", pt.speed)
            both = (wid, nar)
            row[8:11] = [min(wid.height, nar.height), wid.height, nar.height]
            row += [pt.max_height, pt.max_height_widening, pt.max_height_narrowing,
                    *(e.ratio for e in both), wid.linear_rejected or nar.linear_rejected,
                    *(e.first_unsafe for e in both), *(f"{e.event} then {e.failure.end}" if e.failure else "" for e in both),
                    *(e.failure.mechanism if e.failure else "" for e in both), *(e.capped for e in both),
                    *(e.digital_linear for e in both)]
            if envelope.compared:
                row += [e.without_limit for e in both]
        lines.append(",".join([row[0]] + [_cell(x) for x in row[1:]]))
    return "\n".join(lines) + "\n"


def write_sweep_csv(points: Sequence[SweepPoint], path, envelope: "ContactEnvelope | None" = None) -> None:
    """Write :func:`sweep_table` to ``path`` atomically.

    Parameters
    ----------
    points : sequence of SweepPoint
    path : str or os.PathLike
    envelope : ContactEnvelope, optional
    """
    atomic_write_text(path, sweep_table(points, envelope))
