"""Why a crossing fails: the failing corner's gap, current and force, and the mechanism read from
them (:func:`diagnose`), for the first unsafe run of the contact envelope (:mod:`.envelope`).

The mechanisms, checked in this order at the corner that reached the margin first:

- plain contact: the rail's step itself made :data:`PLAIN_SHARE` or more of the gap's closure at
  the margin (``g = c + h``: the rail's part is ``-h``, the magnet's ``-c``);
- the current driven past ``-I_b``: the force of docs/model.md grows with ``(I_b + i)^2``, so
  below ``-I_b`` cutting the current pulls the magnet up;
- the current limit: the current reached ``+-I_max``;
- the delay: otherwise, the magnet pulled to the rail by the negative stiffness before the
  loop's correction arrived.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fidelity import FidelityResult, MagnetLaw, ModelOptions
from ..parameters import Parameters

__all__ = ["MECHANISMS", "PLAIN_SHARE", "FailureRun", "diagnose"]

#: Mechanisms of a failure, as diagnosed from the run (:func:`contact_envelope`).
MECHANISMS: dict[str, str] = {
    "current past -I_b": "the controller drove the coil current below -I_b, where the force (I_b + i)^2 grows "
                         "again: cutting the current pulled the magnet to the rail",
    "current limit": "the amplifier was at its current limit: the controller could not change the force further",
    "delay": "the magnet was pulled toward the rail (negative stiffness) before the loop's correction arrived "
             "(sampling, hold, delay tau_s, amplifier)",
    "plain contact": "the rail's step itself made 90 % or more of the gap's closure: the joint is about as large "
                     "as the room, whatever the loop does",
}
#: The rail's share of the gap's closure at the margin from which a failure is plain contact.
PLAIN_SHARE = 0.9


@dataclass(frozen=True, eq=False)
class FailureRun:
    """The run at the first unsafe height, repeated with the user's landing clearance (SI units).

    Parameters
    ----------
    height : float, [m]
        The joint (signed: positive widens the gap).
    corner : int, 1..4
        The corner that stopped the search's run (its gap at the margin, at the landing
        clearance, or at the force law's singularity).
    stop : {"margin", "contact", "singularity"}
        What stopped the search's run.
    stop_gap : float, [m]
        The physical gap at which it stopped (the threshold crossed).
    stop_time : float, [s]
        When (the front magnets meet the joint at 0).
    end : {"singularity", "contact", "recovered"}
        What ended the repeated run: the force law's singularity, contact at the landing
        clearance, or nothing (the gap came back above the margin within the window).
    end_time : float, [s]
        When it ended (the window's end if ``recovered``).
    mechanism : str
        A key of :data:`MECHANISMS`.
    explanation : str
        One line with the figures behind ``mechanism``.
    t : ndarray, shape (n,), [s]
    gap : ndarray, shape (n,), [m]
        Physical gap ``c_0 + g`` of ``corner``.
    current : ndarray, shape (n,), [A]
        Its coil current (deviation from ``I_b``, as delivered).
    force : ndarray, shape (n,), [N]
        Its magnet's force, by the law of docs/model.md.
    """

    height: float
    corner: int
    stop: str
    stop_gap: float
    stop_time: float
    end: str
    end_time: float
    mechanism: str
    explanation: str
    t: np.ndarray
    gap: np.ndarray
    current: np.ndarray
    force: np.ndarray


def diagnose(p: Parameters, law: MagnetLaw, opt: ModelOptions, res: FidelityResult, corner: int, stop: str,
             stop_gap: float, stop_time: float, height: float, t_end: float) -> FailureRun:
    """The failing corner's gap, current and force, and the mechanism read from them.

    Parameters
    ----------
    p : Parameters
    law : MagnetLaw
        The force law of the run.
    opt : ModelOptions
        The run's options (its ``current_limit``).
    res : FidelityResult
        The run, with the channels ``c``, ``g`` and ``i`` of ``corner``.
    corner : int, 1..4
        The corner that stopped the search's run.
    stop : {"margin", "contact", "singularity"}
        What stopped it.
    stop_gap : float, [m]
        The physical gap of that threshold.
    stop_time : float, [s]
        When it stopped.
    height : float, [m]
        The joint (signed).
    t_end : float, [s]
        End of the window (the end of a run that was not stopped).

    Returns
    -------
    FailureRun
    """
    t, g, i, c = res.t, res[f"g{corner}"], res[f"i{corner}"], res[f"c{corner}"]
    gap = p.c_0 + g
    force = law.force(g, i)
    if res.stopped and res.events:
        end, end_time = res.events[-1].kind, res.events[-1].time
        span = t.size
    else:
        end, end_time = "recovered", t_end
        span = int(np.argmin(gap)) + 1
    below = np.flatnonzero(gap[:span] <= stop_gap)
    j_m = int(below[0]) if below.size else span - 1
    i_s, I_b, lim = i[:span], law.I_b, opt.current_limit
    where = {"margin": "the margin", "contact": "the landing clearance", "singularity": "the force law's singularity"}
    at = f"corner {corner}: gap at {where.get(stop, stop)} ({1e3 * stop_gap:.3g} mm) at t = {1e3 * stop_time:.2f} ms"
    closure = -g[j_m]
    rail = -(g[j_m] - c[j_m])                     # the guideway's part of the closure, -h
    share = rail / closure if closure > 0 else 0.0
    parts = (f"of the {1e3 * closure:.2f} mm the gap closed, the rail's step made {1e3 * rail:.2f} mm and the "
             f"magnet's motion {1e3 * (closure - rail):.2f} mm")
    if share >= PLAIN_SHARE:
        mech, why = "plain contact", f"{at}; {parts}"
    elif i_s.min() < -I_b:
        j = int(np.flatnonzero(i_s < -I_b)[0])
        mech = "current past -I_b"
        why = (f"{at}; the current fell below -I_b = {-I_b:.2f} A at {1e3 * t[j]:.2f} ms, was {i[j_m]:.2f} A at "
               f"{1e3 * stop_gap:.3g} mm, where the force was {force[j_m]:.0f} N (static load {law.F_0:.0f} N)")
    elif lim is not None and np.abs(i_s).max() >= lim * (1.0 - 1e-6):
        j = int(np.flatnonzero(np.abs(i_s) >= lim * (1.0 - 1e-6))[0])
        mech = "current limit"
        why = f"{at}; the current was at the limit {np.sign(i_s[j]) * lim:+.2f} A from {1e3 * t[j]:.2f} ms; {parts}"
    else:
        mech, why = "delay", f"{at}; {parts}; lowest current {i_s.min():.2f} A"
    return FailureRun(height, corner, stop, stop_gap, stop_time, end, end_time, mech, why, t, gap, i, force)
