"""The vehicle's motion over the guideway, and the per-corner inputs it produces.

docs/model.md, "Moving over a guideway"::

    x_f(t) = x_0 + integral_0^t v dt          front magnets (corners 1, 3)
    x_f(t) - l_v                              rear magnets (corners 2, 4)
    magnet k sees   h_k(t)  = r_rail(k)(x_k(t))
    its gap sensor  hs_k(t) = r_rail(k)(x_k(t) + d_s)      (d_s ahead of the magnet)

The paper's rig input, a jump at one corner in time (eq. 19, :class:`Jump`), is added on top of
both, as the paper's sensor and magnet both see the sheet.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import InputError
from .geometry import CORNER_BEHIND, CORNER_RAIL_INDEX
from .guideway import Guideway
from .inputs import jump
from .units import to_si, to_si_array

__all__ = ["SpeedTable", "Motion", "Jump", "CornerInputs", "corner_inputs"]


def _array(value: object, kind: str, name: str) -> np.ndarray:
    """A 1-D array of ``kind`` in SI: SI numbers, a pint Quantity array, or quantities one by one."""
    if hasattr(value, "magnitude") or isinstance(value, (str, np.ndarray)):
        return np.atleast_1d(to_si_array(value, kind, name=name, error=InputError))
    try:
        items = list(value)
    except TypeError:
        raise InputError(f"{name}: expected a sequence of values, got {value!r}") from None
    if all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in items):
        return np.array(items, dtype=float)
    return np.array([to_si(v, kind, name=f"{name}[{i}]", error=InputError) for i, v in enumerate(items)], dtype=float)


@dataclass(frozen=True)
class SpeedTable:
    """A speed-time table: ``v`` linear between the points, constant before the first and after the last.

    Parameters
    ----------
    t : tuple of float, [s], strictly increasing
    v : tuple of float, [m/s], >= 0

    Notes
    -----
    Each may be given as SI numbers, a pint Quantity array, or a sequence of quantities or
    strings with units (``("0 s", "2 s")``, ``("0 km/h", "36 km/h")``).
    """

    t: tuple[float, ...]
    v: tuple[float, ...]

    def __post_init__(self) -> None:
        t, v = _array(self.t, "time", "speed table.t"), _array(self.v, "speed", "speed table.v")
        if t.ndim != 1 or t.shape != v.shape or t.size < 1:
            raise InputError(f"speed table: expected at least one (t, v) pair, got {t.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise InputError("speed table: expected finite values")
        if np.any(np.diff(t) <= 0):
            raise InputError("speed table: expected strictly increasing times")
        if np.any(v < 0):
            raise InputError("speed table: expected speeds >= 0 (the vehicle travels toward its front)")
        object.__setattr__(self, "t", tuple(float(a) for a in t))
        object.__setattr__(self, "v", tuple(float(a) for a in v))

    def speed(self, t: np.ndarray) -> np.ndarray:
        """The speed at times ``t``.

        Parameters
        ----------
        t : ndarray, any shape, [s]

        Returns
        -------
        v : ndarray, shape of ``t``, [m/s]
        """
        return np.interp(to_si_array(t, "time", name="t", error=InputError), self.t, self.v)

    def _antiderivative(self, t: np.ndarray) -> np.ndarray:
        tk, vk = np.asarray(self.t), np.asarray(self.v)
        Fk = np.concatenate([[0.0], np.cumsum(0.5 * (vk[1:] + vk[:-1]) * np.diff(tk))])
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 1)
        dt = t - tk[i]
        slope = np.zeros(tk.size)
        if tk.size > 1:
            slope[:-1] = np.diff(vk) / np.diff(tk)
        before = t < tk[0]
        dt = np.where(before, t - tk[0], dt)
        a = np.where(before, 0.0, slope[i])
        return Fk[i] + vk[i] * dt + 0.5 * a * dt * dt

    def distance(self, t: np.ndarray) -> np.ndarray:
        """``integral_0^t v dt``, exact for the piecewise-linear ``v``.

        Parameters
        ----------
        t : ndarray, any shape, [s]

        Returns
        -------
        ndarray, shape of ``t``, [m]
        """
        t = to_si_array(t, "time", name="t", error=InputError)
        return self._antiderivative(t) - self._antiderivative(np.array(0.0))


@dataclass(frozen=True)
class Motion:
    """Constant speed or a speed table; the front magnets at ``start`` at ``t = 0``.

    Parameters
    ----------
    speed : float [m/s] (>= 0) or SpeedTable
    start : float, [m]

    Notes
    -----
    ``speed`` and ``start`` may be SI floats, pint Quantities or strings with a unit
    (``"36 km/h"``).
    """

    speed: float | SpeedTable = 0.0
    start: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.speed, SpeedTable):
            speed = to_si(self.speed, "speed", name="speed", error=InputError)
            if speed < 0:
                raise InputError(f"speed: expected a finite speed >= 0 m/s or a SpeedTable, got {self.speed!r}")
            object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "start", to_si(self.start, "length", name="start", error=InputError))

    def x_front(self, t: np.ndarray) -> np.ndarray:
        """Position of the front magnets ``x_f(t)``.

        Parameters
        ----------
        t : ndarray, any shape, [s]

        Returns
        -------
        ndarray, shape of ``t``, [m]
        """
        t = to_si_array(t, "time", name="t", error=InputError)
        if isinstance(self.speed, SpeedTable):
            return self.start + self.speed.distance(t)
        return self.start + self.speed * t


@dataclass(frozen=True)
class Jump:
    """The paper's rig input: a jump at one corner in time (eq. 19; :func:`maglevsim.jump`).

    Parameters
    ----------
    corner : int, 1..4
    height : float, [m]
    start : float, [s]
    speed : float, [m/s], > 0
        Speed at which the jump passes under the sensor.
    length : float, [m]

    Notes
    -----
    The quantities may be SI floats, pint Quantities or strings with a unit, converted here.
    """

    corner: int
    height: float
    start: float
    speed: float
    length: float = 0.02

    def __post_init__(self) -> None:
        for key, kind in (("height", "length"), ("start", "time"), ("speed", "speed"), ("length", "length")):
            object.__setattr__(self, key, to_si(getattr(self, key), kind, name=f"jump.{key}", error=InputError))
        jump(np.zeros(1), self.corner, self.height, self.start, self.speed, self.length)   # the checks of jump

    def inputs(self, t: np.ndarray) -> np.ndarray:
        """``h`` of this jump alone.

        Parameters
        ----------
        t : ndarray, shape (N,), [s]

        Returns
        -------
        h : ndarray, shape (N, 4), [m]
        """
        return jump(t, self.corner, self.height, self.start, self.speed, self.length)


@dataclass(frozen=True, eq=False)
class CornerInputs:
    """Per-corner irregularity inputs of a run, the ground truth beside the signals.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    x_front : ndarray, shape (N,), [m]
    h : ndarray, shape (N, 4), [m]
        Under the magnets.
    hs : ndarray, shape (N, 4), [m]
        Under the gap sensors (equal to ``h`` when ``d_s = 0``).
    """

    t: np.ndarray
    x_front: np.ndarray
    h: np.ndarray
    hs: np.ndarray

    @property
    def separate(self) -> bool:
        """True if the sensors see something other than the magnets."""
        return not np.array_equal(self.h, self.hs)

    def corner_positions(self, l_v: float) -> np.ndarray:
        """``x_k(t)`` of the magnets.

        Parameters
        ----------
        l_v : float, [m]
            Distance from the front to the rear magnets.

        Returns
        -------
        ndarray, shape (N, 4), [m]
        """
        l_v = to_si(l_v, "length", name="l_v", error=InputError)
        return self.x_front[:, None] - l_v * np.asarray(CORNER_BEHIND, dtype=float)[None, :]


def corner_inputs(guideway: Guideway, motion: Motion, t: np.ndarray, l_v: float, sensor_offset: float = 0.0,
                  jumps: Sequence[Jump] = ()) -> CornerInputs:
    """The magnet and sensor inputs of a vehicle moving over ``guideway``.

    Parameters
    ----------
    guideway : Guideway
    motion : Motion
    t : ndarray, shape (N,), [s]
    l_v : float, [m]
        Distance from the front to the rear magnets (Table 1).
    sensor_offset : float, [m]
        ``d_s``: each gap sensor sits this far ahead of its magnet.
    jumps : sequence of Jump
        Time-domain jumps added to both ``h`` and ``hs``.

    Returns
    -------
    CornerInputs
        ``h[:, k-1] = r_rail(k)(x_k)``, ``hs[:, k-1] = r_rail(k)(x_k + d_s)``, plus the jumps.
    """
    t = to_si_array(t, "time", name="t", error=InputError)
    if t.ndim != 1:
        raise InputError(f"t: expected a 1-D time vector, got shape {t.shape}")
    l_v = to_si(l_v, "length", name="l_v", error=InputError)
    sensor_offset = to_si(sensor_offset, "length", name="sensor_offset", error=InputError)
    if not l_v > 0:
        raise InputError(f"l_v: expected a length > 0 m, got {l_v!r}")
    xf = motion.x_front(t)
    n = t.size
    front, rear = xf, xf - l_v
    separate = sensor_offset != 0.0
    if guideway.components:
        points = [front, rear] + ([front + sensor_offset, rear + sensor_offset] if separate else [])
        r = guideway.profile(np.concatenate(points))
        parts = [r[i * n:(i + 1) * n] for i in range(len(points))]
        # corner k: its rail's column, at the front or the rear position (maglevsim.geometry)
        h = np.column_stack([parts[b][:, r] for b, r in zip(CORNER_BEHIND, CORNER_RAIL_INDEX)])
        hs = (np.column_stack([parts[2 + b][:, r] for b, r in zip(CORNER_BEHIND, CORNER_RAIL_INDEX)])
              if separate else h.copy())
    else:
        h, hs = np.zeros((n, 4)), np.zeros((n, 4))
    for j in jumps:
        hj = j.inputs(t)
        h = h + hj
        hs = hs + hj
    return CornerInputs(t, xf, h, hs)
