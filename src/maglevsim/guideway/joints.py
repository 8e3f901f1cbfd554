"""Joints: one step (the cosine transition of eq. 19, in space) and regular series of them with drawn heights."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..inputs import cosine_step
from ..units import to_si, to_si_array
from .common import _finite, _is_inf, _lengths, _on_rails, _rails  # noqa: F401

__all__ = ["Joint", "NormalHeights", "UniformHeights", "FixedHeights", "JointSeries"]


@dataclass(frozen=True)
class Joint:
    """A step of ``height`` at ``position`` with the cosine transition of eq. 19 over ``length``.

    ``r(x) = height/2 (1 - cos(pi (x - position) / length))`` for ``0 <= x - position <= length``;
    0 before and ``height`` after.

    Lengths are SI floats [m], pint Quantities or strings with a unit (``"0.5 mm"``), converted
    once here.

    Parameters
    ----------
    rail : {"left", "right", "both"}
    position : float, [m]
    height : float, [m]
    length : float, [m], > 0
        Transition length; default the sensor diameter, 20 mm.
    """

    rail: str
    position: float
    height: float
    length: float = 0.02

    def __post_init__(self) -> None:
        _rails(self.rail, "joint")
        _lengths(self, "joint", "position", "height", "length")
        _finite("joint", position=self.position, height=self.height, length=self.length)
        if not self.length > 0:
            raise InputError(f"joint.length: expected > 0 m, got {self.length!r}")

    def profile(self, x: np.ndarray) -> np.ndarray:
        """The step on its rails.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
            Columns left and right rail.
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        return _on_rails(cosine_step(x - self.position, self.height, self.length), *_rails(self.rail, "joint"))


_DRAW_DOC = """Heights of ``n`` joints, drawn from ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
        n : int, >= 0

        Returns
        -------
        ndarray, shape (n,), [m]
        """


@dataclass(frozen=True)
class NormalHeights:
    """Joint heights from a normal distribution.

    Parameters
    ----------
    mean : float, [m]
    std : float, [m], >= 0
        Standard deviation.
    """

    mean: float
    std: float

    def __post_init__(self) -> None:
        _lengths(self, "normal", "mean", "std")
        if self.std < 0:
            raise InputError(f"normal.std: expected a standard deviation >= 0, got {self.std!r}")

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.normal(self.mean, self.std, n)

    draw.__doc__ = _DRAW_DOC


@dataclass(frozen=True)
class UniformHeights:
    """Joint heights uniform on ``[low, high]``.

    Parameters
    ----------
    low, high : float, [m], low <= high
    """

    low: float
    high: float

    def __post_init__(self) -> None:
        _lengths(self, "uniform", "low", "high")
        if self.high < self.low:
            raise InputError(f"uniform: expected low <= high, got [{self.low!r}, {self.high!r}]")

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(self.low, self.high, n)

    draw.__doc__ = _DRAW_DOC


@dataclass(frozen=True)
class FixedHeights:
    """Every joint of the same height.

    Parameters
    ----------
    value : float, [m]
    """

    value: float

    def __post_init__(self) -> None:
        _lengths(self, "fixed", "value")

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return np.full(n, float(self.value))

    draw.__doc__ = _DRAW_DOC


_HEIGHTS = (NormalHeights, UniformHeights, FixedHeights)


@dataclass(frozen=True)
class JointSeries:
    """Regular girder joints at ``first + n spacing``, ``n = 0, 1, ...`` (``count`` of them, or no end).

    Joint ``n`` has the height ``height.draw(default_rng(seed), n + 1)[n]``: the heights are drawn in
    order from one seeded generator, so the height of a joint depends only on the seed and ``n``,
    never on how far the vehicle travels. Each joint is a step (:class:`Joint`): the rail's level
    after joint ``n`` is the sum of the heights of joints ``0..n`` (for independent heights, a
    random walk of girder levels).

    Parameters
    ----------
    spacing : float, [m], > 0
        Girder length.
    height : NormalHeights, UniformHeights or FixedHeights, [m]
    seed : int, >= 0
    first : float, [m], optional
        Position of joint 0; default ``spacing`` (the vehicle starts on girder 0).
    rail : {"left", "right", "both"}
        ``"both"``: one height for the two rails (a girder carries both).
    length : float, [m], 0 < length <= spacing
    count : int, optional
        Number of joints; default no end.
    """

    spacing: float
    height: NormalHeights | UniformHeights | FixedHeights
    seed: int
    first: float | None = None
    rail: str = "both"
    length: float = 0.02
    count: int | None = None

    def __post_init__(self) -> None:
        _rails(self.rail, "joints")
        _lengths(self, "joints", "spacing", "length", *(("first",) if self.first is not None else ()))
        _finite("joints", spacing=self.spacing, length=self.length)
        if not self.spacing > 0:
            raise InputError(f"joints.spacing: expected > 0 m, got {self.spacing!r}")
        if not 0 < self.length <= self.spacing:
            raise InputError(f"joints.length: expected 0 < length <= spacing ({self.spacing:g} m), got {self.length!r}")
        if not isinstance(self.height, _HEIGHTS):
            raise InputError(f"joints.height: expected NormalHeights, UniformHeights or FixedHeights, "
                             f"got {self.height!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"joints.seed: expected an integer >= 0, got {self.seed!r}")
        if self.count is not None and (isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 0):
            raise InputError(f"joints.count: expected an integer >= 0, got {self.count!r}")
        if self.first is None:
            object.__setattr__(self, "first", float(self.spacing))
        _finite("joints", first=self.first)

    def heights(self, n: int) -> np.ndarray:
        """Heights of the first joints.

        Parameters
        ----------
        n : int
            Number of joints (``0..n-1``).

        Returns
        -------
        ndarray, shape (n,), [m]
        """
        return self.height.draw(np.random.default_rng(self.seed), max(int(n), 0))

    def _index_range(self, x_min: float, x_max: float) -> range:
        lo = max(0, math.ceil((x_min - self.first) / self.spacing - 1e-9))
        hi = math.floor((x_max - self.first) / self.spacing + 1e-9)
        if self.count is not None:
            hi = min(hi, self.count - 1)
        return range(lo, hi + 1)

    def joints(self, x_min: float = -math.inf, x_max: float = math.inf) -> list[Joint]:
        """The explicit joints with ``x_min <= position <= x_max``.

        Parameters
        ----------
        x_min : float, [m]
        x_max : float, [m]
            Finite unless the series has a ``count``.

        Returns
        -------
        list of Joint
        """
        x_min = to_si(x_min, "length", name="x_min", error=InputError) if not _is_inf(x_min) else x_min
        x_max = to_si(x_max, "length", name="x_max", error=InputError) if not _is_inf(x_max) else x_max
        if not math.isfinite(x_max) and self.count is None:
            raise InputError("joints: an endless series needs a finite x_max to list its joints")
        idx = self._index_range(x_min if math.isfinite(x_min) else self.first, x_max if math.isfinite(x_max)
                                else self.first + self.spacing * self.count)
        if not idx:
            return []
        h = self.heights(idx.stop)
        return [Joint(self.rail, self.first + n * self.spacing, float(h[n]), self.length) for n in idx]

    def profile(self, x: np.ndarray) -> np.ndarray:
        """The rail levels of the series.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        n = np.floor((x - self.first) / self.spacing).astype(np.int64)
        last = int(n.max()) if n.size else -1
        if self.count is not None:
            last = min(last, self.count - 1)
            n = np.minimum(n, self.count - 1)
        r = np.zeros(x.shape)
        if last >= 0:
            h = self.heights(last + 1)
            level = np.concatenate([[0.0], np.cumsum(h)])       # level before joint n: level[n]
            on = n >= 0
            nn = n[on]
            r[on] = level[nn] + cosine_step(x[on] - (self.first + nn * self.spacing), h[nn], self.length)
        return _on_rails(r, *_rails(self.rail, "joints"))


# -- sag --------------------------------------------------------------------------------------
