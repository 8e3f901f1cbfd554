"""The paper's validation run as plain numbers: a 1 mm jump under corner 2 at 2.5 s (Figs. 6, 7).

The run itself is one scenario, the data file ``maglevsim/scenario/data/paper.toml``
(:func:`maglevsim.scenario.paper_scenario`); ``maglevsim paper`` runs it with
:func:`~maglevsim.scenario.run_scenario`, under any model. :class:`PaperRun` holds the same
numbers, read from that file, for code that builds its own inputs with
:func:`maglevsim.inputs.jump` (:mod:`maglevsim.fidelity.compare`'s linearization sweep).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scenario import paper_scenario
from .timebase import sample_times

__all__ = ["PaperRun"]

_PAPER = paper_scenario()


@dataclass(frozen=True)
class PaperRun:
    """The jump and the record of the paper's run (SI units); defaults from ``paper.toml``.

    Parameters
    ----------
    corner : int
        The corner under which the jump is (1..4).
    height : float, [m]
    start : float, [s]
        When the transition starts.
    speed : float, [m/s]
        Of the jump under the sensor.
    length : float, [m]
        Of the cosine transition (eq. 19).
    duration : float, [s]
    sample_rate : float, [Hz]
    """

    corner: int = _PAPER.jumps[0].corner
    height: float = _PAPER.jumps[0].height
    start: float = _PAPER.jumps[0].start
    speed: float = _PAPER.jumps[0].speed
    length: float = _PAPER.jumps[0].length
    duration: float = _PAPER.duration
    sample_rate: float = _PAPER.sample_rate

    def time(self) -> np.ndarray:
        """The record's times, shape (N,), [s]: as :meth:`maglevsim.scenario.Scenario.time`."""
        return sample_times(self.duration, self.sample_rate)
