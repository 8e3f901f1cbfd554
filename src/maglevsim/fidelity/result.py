"""The result of a fidelity model: a :class:`~maglevsim.Result` that also names its model and
carries its contact events and solver figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from ..simulation import Result
from .limits import ContactEvent

__all__ = ["FidelityResult", "events_table"]


@dataclass(frozen=True, eq=False)
class FidelityResult(Result):
    """Outputs of one model run, the same channels and units as the linear closed loop.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    y : ndarray, shape (N, p)
        The selected outputs, SI units.
    outputs : tuple of str, length p
    units : dict str -> str
    x_final : ndarray, shape (n,), or None
        State at ``t[-1]``, as in :class:`~maglevsim.simulation.result.Result`.
    model : str
        ``"linear"``, ``"sampled"``, ``"nonlinear"`` or ``"sampled-nonlinear"``.
    events : tuple of ContactEvent
        Contacts (time, corner) in time order. A run stopped at a contact ends at the last output
        time before it (``stopped`` is true); ``events[-1].time`` is the contact itself.
    stopped : bool
    info : dict
        Solver figures (method, tolerances, steps, evaluations).
    """

    model: str = "linear"
    events: tuple[ContactEvent, ...] = ()
    stopped: bool = False
    info: Mapping[str, object] = field(default_factory=dict)


def events_table(events) -> str:
    """A few lines listing contact events (or "no contact").

    Parameters
    ----------
    events : sequence of ContactEvent

    Returns
    -------
    str
        One line per event: time [s], corner, kind and gap [mm], under a header.
    """
    if not events:
        return "no contact"
    lines = [f"{'time [s]':>12}  corner  {'kind':<12}  gap [mm]"]
    for ev in events:
        lines.append(f"{ev.time:>12.6f}  {ev.corner:>6}  {ev.kind:<12}  {ev.gap * 1e3:.4g}")
    return "\n".join(lines)
