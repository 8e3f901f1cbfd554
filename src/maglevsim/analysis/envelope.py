"""The contact envelope of the nonlinear, digital vehicle: the largest joint a speed allows.

For each speed, rail case (one rail, both rails; :data:`~maglevsim.analysis.SWEEP_CASES`) and
direction (a narrowing or a widening joint), the largest joint height ``|H|`` for which the
``sampled-nonlinear`` vehicle (the digital PD with its hold and exact delay, the force law of
docs/model.md, and the user's current limit, slew limit and landing clearance) keeps the physical
gap ``c_0 + g_k`` of every corner above the clearance ``margin`` while it crosses the joint
(:func:`maglevsim.inputs.joint_inputs`, the cosine transition of eq. 19).

The search, on ``|H|``: heights ``cap / 32, cap / 16, ...`` up to ``cap`` (default ``c_0``) until
one is unsafe, then bisection between the last safe and the first unsafe height until the two are
within ``rtol`` (default 1 %) of each other; the reported envelope is the safe end. (An unsafe
``cap / 32`` is halved until a safe height is found.) A run is unsafe when the gap reaches the
margin (watched continuously by the model's root finding, with ``contact_gap = margin``), when it
reaches the landing clearance, or when the force law's singularity stops it; each run simulates
only the window the joint needs: until the rear magnets have crossed it and ``settle`` slowest
time constants of the linear loop more (:func:`joint_window`).

For the first unsafe height the run is repeated with the user's own landing clearance and the
corner that failed is diagnosed from its data (:mod:`.failure`): the current driven past
``-I_b`` (the force ``(I_b + i)^2`` grows again, so cutting the current pulls the magnet up), the
current limit, the loop's delay (the magnet pulled to the rail by the negative stiffness before
the correction arrives), or plain contact (the rail's step itself made 90 % or more of the gap's
closure; checked first).

Beside the headline: the linear model's envelope (from :func:`~maglevsim.analysis.speed_sweep`),
the linear digital one (the ``sampled`` model, exact, scaled as a linear response), their ratio
and a flag where the linear figure differs by more than :data:`RATIO_LIMIT`; with a current limit,
the envelope without it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from ..fidelity import FidelityResult, ModelOptions, UnphysicalMagnetWarning, magnet_law, simulate_model
from ..inputs import joint_inputs
from ..loop import closed_loop
from ..parameters import Parameters
from ..units import to_si
from .failure import FailureRun, diagnose
from .sweep import SWEEP_CASES, SweepPoint, largest_heights, sweep_speeds

__all__ = ["DIRECTIONS", "RATIO_LIMIT", "EnvelopePoint", "ContactEnvelope", "contact_envelope", "joint_window",
           "envelope_options"]

#: Joint directions and the sign of their height (positive widens the gap).
DIRECTIONS: dict[str, float] = {"narrowing": -1.0, "widening": 1.0}
#: Where linear / nonlinear differs from 1 by more than this factor, the linear figure is not to be used.
RATIO_LIMIT = 1.5
_FIRST = 1.0 / 32.0           # first height of the scan, as a fraction of the cap
_FLOOR = 1e-7                 # [m] below this an unsafe joint is reported as an envelope of 0


@dataclass(frozen=True, eq=False)
class EnvelopePoint:
    """The envelope of one speed, rail case and direction (SI units).

    Parameters
    ----------
    case : str
        A key of :data:`~maglevsim.analysis.SWEEP_CASES`.
    direction : str
        A key of :data:`DIRECTIONS`.
    speed : float, [m/s]
    height : float, [m]
        Largest safe ``|H|`` found (the cap when every height up to it is safe).
    first_unsafe : float, [m]
        Smallest unsafe ``|H|`` found (``inf`` if none up to the cap); within ``rtol`` of ``height``.
    capped : bool
        Every height up to the cap is safe (``height`` is a lower bound).
    event : str
        What stopped the first unsafe run: ``"margin"``, ``"contact"`` (landing clearance) or
        ``"singularity"``; empty if none.
    runs : int
        Simulations of the search.
    linear : float, [m]
        The linear model's envelope (``inf``: the gap never closes).
    digital_linear : float, [m]
        The linear digital model's (``sampled``).
    without_limit : float or None, [m]
        The envelope without the current limit (when one is set).
    failure : FailureRun or None
        The first unsafe run, diagnosed.
    """

    case: str
    direction: str
    speed: float
    height: float
    first_unsafe: float
    capped: bool
    event: str
    runs: int
    linear: float
    digital_linear: float
    without_limit: float | None = None
    failure: FailureRun | None = None

    @property
    def ratio(self) -> float | None:
        """``linear / height`` (``inf`` for an unbounded linear figure); None where both exceed the cap."""
        if self.capped and self.linear >= self.height:
            return None
        return math.inf if self.height == 0 else self.linear / self.height

    @property
    def linear_rejected(self) -> bool:
        """The linear figure differs from this one by more than :data:`RATIO_LIMIT`: not to be used."""
        r = self.ratio
        return r is not None and not (1.0 / RATIO_LIMIT <= r <= RATIO_LIMIT)


@dataclass(frozen=True, eq=False)
class ContactEnvelope:
    """The envelope of every speed, case and direction, with its settings.

    Parameters
    ----------
    points : tuple of EnvelopePoint
        Ordered by case, direction, then speed.
    margin : float, [m]
    options : ModelOptions
        The fidelity options of the vehicle (``contact_gap`` is the landing clearance).
    rtol : float, [-]
        Tolerance of the bisection, relative to the height.
    cap : float, [m]
        Largest height searched.
    settle : float, [s]
        Window after the rear magnets' crossing.
    I_b : float, [A]
        The force law's bias current (the current at ``-I_b`` gives no force).
    load : float, [N]
        The weight per magnet.
    """

    points: tuple[EnvelopePoint, ...]
    margin: float
    options: ModelOptions
    rtol: float
    cap: float
    settle: float
    I_b: float
    load: float

    def point(self, case: str, direction: str, speed: float) -> EnvelopePoint:
        """The point of ``case``, ``direction`` and ``speed`` [m/s] (KeyError if absent).

        Parameters
        ----------
        case : str
        direction : str
        speed : float, [m/s]
        """
        for pt in self.points:
            if pt.case == case and pt.direction == direction and pt.speed == speed:
                return pt
        raise KeyError(f"no envelope point for {case!r}, {direction!r} at {speed!r} m/s")

    @property
    def compared(self) -> bool:
        """Whether the envelope without the current limit was computed."""
        return any(pt.without_limit is not None for pt in self.points)

    def to_json(self) -> dict:
        """The envelope as JSON-ready data (``None`` for non-finite figures)."""
        o = self.options

        def num(x):
            return None if x is None or not math.isfinite(x) else x

        pts = []
        for pt in self.points:
            f = pt.failure
            pts.append({
                "case": pt.case, "joint": pt.direction, "speed_m_s": pt.speed, "max_height_m": pt.height,
                "safe_up_to_search_cap": pt.capped, "first_unsafe_height_m": num(pt.first_unsafe),
                "event": pt.event or None, "runs": pt.runs, "linear_max_height_m": num(pt.linear),
                "digital_linear_max_height_m": num(pt.digital_linear), "ratio_linear_to_nonlinear": num(pt.ratio),
                "linear_not_to_be_used": pt.linear_rejected, "without_current_limit_max_height_m": pt.without_limit,
                "failure": None if f is None else {
                    "height_m": f.height, "corner": f.corner, "stop": f.stop, "stop_gap_m": f.stop_gap,
                    "stop_time_s": f.stop_time, "end": f.end,
                    "end_time_s": f.end_time, "mechanism": f.mechanism, "explanation": f.explanation}})
        return {"model": "sampled-nonlinear", "margin_m": self.margin, "tolerance": self.rtol,
                "search_cap_m": self.cap, "window_after_rear_crossing_s": self.settle, "ratio_limit": RATIO_LIMIT,
                "sample_rate_hz": o.sample_rate, "discretization": o.discretization,
                "current_limit_a": o.current_limit, "slew_limit_a_s": o.slew_limit, "landing_clearance_m": o.contact_gap,
                "bias_current_a": self.I_b, "points": pts}


def envelope_options(sample_rate: float = 1820.0, discretization: str = "tustin", *, current_limit=None,
                     slew_limit=None, landing_clearance=0.0) -> ModelOptions:
    """The fidelity options of the envelope's vehicle, checked (:class:`~maglevsim.InputError`).

    Parameters
    ----------
    sample_rate : float, [Hz]
    discretization : str
    current_limit : float or None, [A]
        Amplifier saturation ``+-I_max``; None for none.
    slew_limit : float or None, [A/s]
    landing_clearance : float or None, [m]
        Physical gap at which the landing skids touch (0: the magnet itself); None: not watched.

    Returns
    -------
    ModelOptions
    """
    values = {"sample_rate": to_si(sample_rate, "frequency", name="sample_rate", error=InputError)}
    for key, value, kind in (("current_limit", current_limit, "current"), ("slew_limit", slew_limit, "current_rate"),
                             ("landing_clearance", landing_clearance, "length")):
        value = None if value is None else to_si(value, kind, name=key, error=InputError)
        if value is not None and not (value >= 0 if key == "landing_clearance" else value > 0):
            raise InputError(f"{key}: expected a value {'>= 0' if key == 'landing_clearance' else '> 0'}, got {value!r}")
        values[key] = value
    if not (values["sample_rate"] > 0 and math.isfinite(values["sample_rate"])):
        raise InputError(f"sample_rate: expected a rate > 0 Hz, got {values['sample_rate']!r}")
    if discretization not in ("tustin", "zoh", "forward", "backward", "matched"):
        raise InputError(f"discretization: expected tustin, zoh, forward, backward or matched, got {discretization!r}")
    return ModelOptions(sample_rate=values["sample_rate"], discretization=discretization,
                        current_limit=values["current_limit"], slew_limit=values["slew_limit"],
                        contact_gap=values["landing_clearance"], on_contact="stop")


def joint_window(p: Parameters, speed: float, length: float, settle: float) -> np.ndarray:
    """Output times of one crossing: to the rear magnets' crossing and ``settle`` more.

    Parameters
    ----------
    p : Parameters
    speed : float, [m/s]
    length : float, [m]
        Transition length ``lambda`` (eq. 19).
    settle : float, [s]

    Returns
    -------
    ndarray, shape (n,), [s]
        Evenly spaced from 0, at ``min(lambda / v / 20, 0.1 ms)`` (the transition in 20 steps).
    """
    dt = min(length / speed / 20.0, 1e-4)
    t_end = (p.l_v + length) / speed + settle
    return np.arange(int(math.ceil(t_end / dt)) + 1) * dt


def _search(test: Callable[[float], FidelityResult], cap: float, rtol: float):
    """Scan up by factors of 2 from ``cap / 32``, then bisect: ``(lo, hi, run at hi, runs)``."""
    runs, h, lo, hi, bad = 0, cap * _FIRST, 0.0, math.inf, None
    while True:
        res = test(h)
        runs += 1
        if not res.stopped:
            lo = h
            if h >= cap:
                return lo, hi, bad, runs
            h = min(2.0 * h, cap)
            continue
        hi, bad = h, res
        break
    while lo == 0.0 and hi > _FLOOR:
        res = test(0.5 * hi)
        runs += 1
        if res.stopped:
            hi, bad = 0.5 * hi, res
        else:
            lo = 0.5 * hi
    while lo > 0.0 and hi - lo > rtol * hi:
        h = 0.5 * (lo + hi)
        res = test(h)
        runs += 1
        if res.stopped:
            hi, bad = h, res
        else:
            lo = h
    return lo, hi, bad, runs


def contact_envelope(p: Parameters | None, speeds: Sequence[float], *, margin: float = 1e-3, length: float = 0.02,
                     cases: Sequence[str] = tuple(SWEEP_CASES), options: ModelOptions | None = None,
                     linear: Sequence[SweepPoint] = (), rtol: float = 0.01, cap: float | None = None,
                     settle: float = 4.0, compare_limit: bool = True,
                     progress: Callable[[int, int], None] | None = None) -> ContactEnvelope:
    """The contact envelope of the ``sampled-nonlinear`` vehicle; see the module docstring.

    Parameters
    ----------
    p : Parameters, optional
        Default Table 1. Its digital loop must be stable at ``options.sample_rate`` (the caller
        checks, :func:`~maglevsim.analysis.sampled_closed_loop`).
    speeds : sequence of float, [m/s], each > 0
        SI floats, quantities or strings with units (:func:`~maglevsim.analysis.sweep_speeds`).
    margin : float, [m], ``0 <= margin < c_0``
        Clearance the physical gap must keep.
    length : float, [m]
        Transition length ``lambda`` (eq. 19).
    cases : sequence of str
        Keys of :data:`~maglevsim.analysis.SWEEP_CASES`.
    options : ModelOptions, optional
        The vehicle's fidelity options (:func:`envelope_options`); default the defaults (1.82 kHz,
        Tustin, no limits, contact at 0 mm).
    linear : sequence of SweepPoint
        The linear sweep of the same speeds, cases and margin, whose envelope is shown beside
        (``nan`` where absent).
    rtol : float, [-], ``0 < rtol < 0.5``
        Bisection tolerance, relative to the height.
    cap : float, [m], optional
        Largest height searched (default ``c_0``).
    settle : float, [-]
        The window after the rear crossing, in slowest time constants of the linear loop.
    compare_limit : bool
        With a current limit, also the envelope without it.
    progress : callable, optional
        ``progress(done, total)`` after each speed.

    Returns
    -------
    ContactEnvelope
    """
    p = p or Parameters.paper()
    speeds = sweep_speeds(speeds)
    margin = to_si(margin, "length", name="margin", error=InputError)
    length = to_si(length, "length", name="length", error=InputError)
    cap = p.c_0 if cap is None else to_si(cap, "length", name="cap", error=InputError)
    if not speeds or not all(v > 0 for v in speeds):
        raise InputError(f"speeds: expected one or more finite speeds > 0 m/s, got {speeds!r}")
    if not 0 <= margin < p.c_0:
        raise InputError(f"margin: expected a clearance margin in [0, c_0) = [0, {p.c_0:g}) m, got {margin!r}")
    if not length > 0:
        raise InputError(f"length: expected a finite transition length > 0 m, got {length!r}")
    if not 0 < rtol < 0.5:
        raise InputError(f"rtol: expected a relative tolerance between 0 and 0.5, got {rtol!r}")
    if not 0 < cap <= 10 * p.c_0:
        raise InputError(f"cap: expected a largest height > 0 and at most 10 c_0, got {cap!r}")
    if not (settle > 0 and math.isfinite(settle)):
        raise InputError(f"settle: expected a number of time constants > 0, got {settle!r}")
    unknown = [c for c in cases if c not in SWEEP_CASES]
    if unknown or not cases:
        raise InputError(f"cases: expected some of {', '.join(SWEEP_CASES)}, got {list(cases)!r}")
    opt = (options or ModelOptions()).replace(on_contact="stop")
    landing = opt.contact_gap
    if landing is not None and not landing < p.c_0:
        raise InputError(f"landing clearance: expected less than c_0 = {p.c_0 * 1e3:g} mm, got {landing * 1e3:g} mm")
    law = magnet_law(p, opt.static_load, gravity=opt.gravity)          # its warning, once
    watch = opt.replace(contact_gap=margin if landing is None else max(margin, landing))
    plain = opt.replace(current_limit=None, slew_limit=None, contact_gap=None)
    slowest = float(np.min(-closed_loop(p).poles().real))
    t_settle = settle / slowest
    lin = {(pt.case, pt.speed): pt for pt in linear}
    room = p.c_0 - margin
    outs = tuple(f"g{k}" for k in range(1, 5))
    points = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnphysicalMagnetWarning)
        for n, v in enumerate(speeds):
            t = joint_window(p, v, length, t_settle)
            for case in cases:
                rails = SWEEP_CASES[case]

                def run(model, o, height, outputs=outs):
                    h = joint_inputs(t, v, height, rails=rails, length=length, wheelbase=p.l_v)
                    return simulate_model(model, p, t, h, options=o, outputs=outputs)

                g = run("sampled", plain, 1e-3).y / 1e-3
                dig = dict(zip(("widening", "narrowing"), largest_heights(float(g.min()), float(g.max()), room)))
                for direction, sign in DIRECTIONS.items():
                    lo, hi, bad, runs = _search(lambda hh: run("sampled-nonlinear", watch, sign * hh), cap, rtol)
                    free = None
                    if compare_limit and opt.current_limit is not None:
                        free = _search(lambda hh: run("sampled-nonlinear", watch.replace(current_limit=None),
                                                      sign * hh), cap, rtol)[0]
                    failure, event = None, ""
                    if bad is not None:
                        ev = bad.events[-1]
                        event = "margin" if ev.kind == "contact" and (landing is None or margin > landing) else ev.kind
                        again = run("sampled-nonlinear", opt, sign * hi, outputs=None)
                        failure = diagnose(p, law, opt, again, ev.corner, event, ev.gap, ev.time, sign * hi, t[-1])
                    ref = lin.get((case, v))
                    linear_h = math.nan if ref is None else (
                        ref.max_height_narrowing if direction == "narrowing" else ref.max_height_widening)
                    points.append(EnvelopePoint(case, direction, v, lo, hi, bad is None, event, runs, linear_h,
                                                dig[direction], free, failure))
            if progress is not None:
                progress(n + 1, len(speeds))
    order = {(c, d): k for k, (c, d) in enumerate((c, d) for c in cases for d in DIRECTIONS)}
    points.sort(key=lambda pt: (order[(pt.case, pt.direction)], speeds.index(pt.speed)))
    return ContactEnvelope(tuple(points), margin, opt, rtol, cap, t_settle, law.I_b, p.m * opt.gravity / 4.0)
