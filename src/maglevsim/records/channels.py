"""The names a record's signals go by, their kinds and SI units, and the corners of each rail.

==============  ========  =============================================================
name            unit      signal
==============  ========  =============================================================
``t``           s         time, strictly increasing (need not be evenly spaced)
``g1..g4``      m         gap sensor readings (effective gap deviation under each sensor)
``i1..i4``      A         coil currents (deviation from the bias)
``a1..a4``      m/s^2     corner accelerometers (eq. 18)
``speed``       m/s       vehicle speed (for guideway monitoring), optional
==============  ========  =============================================================
"""

from __future__ import annotations

from ..units import DIMENSIONS

__all__ = ["CHANNELS", "CHANNEL_KINDS", "unit_of"]

#: Signal channels a record may carry (besides ``t`` and ``speed``).
CHANNELS: tuple[str, ...] = tuple(f"{p}{k}" for p in "gia" for k in range(1, 5))
#: Kind (:data:`maglevsim.units.DIMENSIONS`) of every name a record or a mapping may use.
CHANNEL_KINDS: dict[str, str] = {"t": "time", "speed": "speed",
                                 **{f"g{k}": "length" for k in range(1, 5)},
                                 **{f"i{k}": "current" for k in range(1, 5)},
                                 **{f"a{k}": "acceleration" for k in range(1, 5)}}


def unit_of(name: str) -> str:
    """The SI unit of a record's signal.

    Parameters
    ----------
    name : str
        ``t``, ``speed`` or one of :data:`CHANNELS`.

    Returns
    -------
    str
        ``"s"``, ``"m/s"``, ``"m"``, ``"A"`` or ``"m/s^2"``.
    """
    return DIMENSIONS[CHANNEL_KINDS[name]]
