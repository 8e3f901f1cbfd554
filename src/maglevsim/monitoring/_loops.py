"""The closed loop of a vehicle, built once per vehicle for the estimators.

A record of changing speed is estimated in pieces (:mod:`.smoother.varying`), each building its
models and step templates from the same vehicle: :func:`maglevsim.loop.closed_loop` (the blocks
connected and balanced, a few milliseconds) would otherwise be built again for every piece, rail
and model. The loop's matrices are read-only (:class:`maglevsim.system.LinearSystem`), so one
copy serves every caller.
"""

from __future__ import annotations

import functools

from ..loop import closed_loop
from ..parameters import Parameters
from ..system import LinearSystem

__all__ = ["vehicle_loop"]


@functools.lru_cache(maxsize=16)
def vehicle_loop(p: Parameters, separate_sensor_input: bool = False) -> LinearSystem:
    """:func:`maglevsim.loop.closed_loop` of ``p``, kept for the next call with an equal vehicle.

    Parameters
    ----------
    p : Parameters
    separate_sensor_input : bool
        As :func:`~maglevsim.loop.closed_loop`'s.

    Returns
    -------
    LinearSystem
        Shared between the calls: not to be changed (its matrices and ``state_scale`` are read-only).
    """
    loop = closed_loop(p, separate_sensor_input=separate_sensor_input)
    loop.state_scale.setflags(write=False)
    return loop
