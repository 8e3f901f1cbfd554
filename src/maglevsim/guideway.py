"""The guideway: two rails, each a surface profile ``r(x)`` [m] along the track coordinate ``x`` [m].

::

    left  rail  (corners 1, 2)   r_left(x)
    right rail  (corners 3, 4)   r_right(x)           x -->  (direction of travel)

A positive ``r`` widens the gap (docs/model.md, "Moving over a guideway"), like the jump ``h`` of
eq. 2: a joint of height ``H > 0`` is a step that widens the gap by ``H`` after it. Under an EMS
vehicle, whose magnets sit below the rail, a rail that moves *down* narrows the gap: its ``r`` is
negative.

A :class:`Guideway` is a sum of components, each a frozen description from which ``r(x)`` is a
pure function of ``x`` (the same ``x`` always gives the same value, whatever else is asked):

- :class:`Joint`: one step with the cosine transition of eq. 19 over ``length``;
- :class:`JointSeries`: regular girder joints, heights drawn from a seeded distribution;
- :class:`Sag`: periodic girder sag, a half sine per span;
- :class:`RandomIrregularity`: a seeded random profile with a given one-sided PSD
  (:mod:`maglevsim.spectra`) over a wavelength band, rails independent or correlated;
- :class:`MeasuredProfile`: a measured ``x, left, right`` table, interpolated linearly.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import InputError
from .geometry import rail_flags
from .inputs import cosine_step
from .units import to_si, to_si_array

__all__ = [
    "Joint", "NormalHeights", "UniformHeights", "FixedHeights", "JointSeries", "Sag", "RandomIrregularity",
    "MeasuredProfile", "Guideway",
]


def _rails(rail: str, what: str) -> tuple[bool, bool]:
    """(left, right) covered by ``rail`` (:data:`maglevsim.geometry.RAILS`); InputError naming ``what.rail``."""
    return rail_flags(rail, f"{what}.rail")


def _length(value: object, name: str) -> float:
    """A length argument [m] (SI float, pint Quantity or ``"20 mm"``) as a float in m."""
    return to_si(value, "length", name=name, error=InputError)


def _lengths(obj: object, what: str, *names: str) -> None:
    """Convert the length fields ``names`` of the frozen ``obj`` to floats in m, in place."""
    for key in names:
        object.__setattr__(obj, key, _length(getattr(obj, key), f"{what}.{key}"))


def _finite(what: str, **values: float) -> None:
    for key, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{what}.{key}: expected a finite number, got {v!r}")


def _is_inf(v: object) -> bool:
    return isinstance(v, float) and math.isinf(v)


def _on_rails(values: np.ndarray, left: bool, right: bool) -> np.ndarray:
    """Stack one rail's values into shape (N, 2) on the rails selected."""
    out = np.zeros(values.shape + (2,))
    if left:
        out[..., 0] = values
    if right:
        out[..., 1] = values
    return out


# -- joints -----------------------------------------------------------------------------------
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
@dataclass(frozen=True)
class Sag:
    """Periodic girder sag: ``r(x) = amplitude |sin(pi (x - first) / span)|``.

    A half sine over each span between supports at ``first + n span``; ``amplitude`` is ``r`` at
    midspan (so a girder sagging down under magnets below the rail has ``amplitude < 0``).

    Parameters
    ----------
    span : float, [m], > 0
    amplitude : float, [m]
    first : float, [m]
        Position of a support.
    rail : {"left", "right", "both"}
    """

    span: float
    amplitude: float
    first: float = 0.0
    rail: str = "both"

    def __post_init__(self) -> None:
        _rails(self.rail, "sag")
        _lengths(self, "sag", "span", "amplitude", "first")
        _finite("sag", span=self.span, amplitude=self.amplitude, first=self.first)
        if not self.span > 0:
            raise InputError(f"sag.span: expected > 0 m, got {self.span!r}")

    def profile(self, x: np.ndarray) -> np.ndarray:
        """The sag on its rails.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        r = self.amplitude * np.abs(np.sin(np.pi * (x - self.first) / self.span))
        return _on_rails(r, *_rails(self.rail, "sag"))


# -- random irregularity ----------------------------------------------------------------------
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)


_BLOCK = 512        # grid points per block of the random profile's sum
_FADE = 4.0         # the fade between tiles covers at least this many longest wavelengths
_TILE = 16          # a tile is this many fades long
_CHUNK = 64         # blocks whose weights are built at once


@dataclass(frozen=True)
class _Waves:
    """One realization of one tile: ``s(x) = sum_k a_k cos(Omega_k (x - origin) + phi_k)``."""

    origin: float           # [m], the tile's start
    omega: np.ndarray       # (K,) [rad/m]
    amplitude: np.ndarray   # (K,) [m]
    phase: np.ndarray       # (K,) [rad]


def _fade(u: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The power-complementary fade on ``0 <= u <= 1`` of a fade ``length`` [m] long.

    ``in = sin(pi/2 sin^2(pi u/2))``, ``out = cos(pi/2 sin^2(pi u/2))``: ``in^2 + out^2 = 1``, and
    both have zero slope at ``u = 0`` and ``u = 1`` (so the profile's slope stays continuous).
    Returns ``in, out`` and their derivatives along ``x`` [1/m].
    """
    p = 0.5 * np.pi * np.sin(0.5 * np.pi * u) ** 2
    dp = 0.25 * np.pi**2 * np.sin(np.pi * u) / length
    s, c = np.sin(p), np.cos(p)
    return s, c, c * dp, -s * dp


@dataclass(frozen=True)
class RandomIrregularity:
    """A seeded random profile whose one-sided PSD is ``spectrum`` over a wavelength band.

    Synthesis: independent tiles of the random-phase sum of cosines (Shinozuka and Jan 1972),
    cross-faded. In tile ``n``, a realization is::

        s_n(x) = sum_k a_k cos(Omega_nk (x - n T) + phi_nk),   a_k = sqrt(2 integral_{bin k} S dOmega)

    The band ``[2 pi / L_max, 2 pi / L_min]`` is cut into ``K`` bins evenly spaced in
    ``log Omega`` (``waves_per_octave`` per octave); ``Omega_nk`` is drawn uniformly inside bin k
    and ``phi_nk`` uniformly on ``[0, 2 pi)``, afresh for every tile and every realization. Each
    ``s_n`` has the variance ``sum a_k^2 / 2`` = the integral of ``S`` over the band, and its PSD
    averaged over a bin is ``S``. The profile is::

        r(x) = sum_n w_n(x) s_n(x),   sum_n w_n(x)^2 = 1

    Tile ``n`` starts at ``n T`` and reaches ``(n + 1) T + D``; over ``n T .. n T + D`` it fades
    in as tile ``n - 1`` fades out (weights ``sin`` and ``cos`` of ``pi/2 sin^2(pi u / 2)``,
    ``u = (x - n T) / D``, power-complementary with zero slope at both ends). ``D`` is at least
    four longest wavelengths and ``T = 16 D`` (both whole blocks of the evaluation grid). As the
    tiles are independent, the number of independent waves in any band grows with the length
    of the profile: its statistics (variance, PSD, the correlation and coherence between rails)
    converge in every realization as the profile grows, as a Gaussian process's do (the spread
    of the realized correlation over seeds is Bartlett's, falling like ``L^-1/2``: see
    ``tests/test_rail_correlation.py``). One sum of ``K`` cosines for the whole track, with the
    two rails' waves at the same wavenumbers, does not: its realized correlation is a fixed
    random number however long the profile, and its coherence tends to 1 wherever the bins are
    finer than the analysis's resolution. The amplitudes are fixed, not random: every tile has
    the exact variance, and the profile is Gaussian through the sum of many waves.

    Tile ``n``'s draws come from ``default_rng(SeedSequence([seed, m]))`` (``m = 2 n`` for
    ``n >= 0``, ``-2 n - 1`` below) in a fixed order: bin positions A, phases A, bin positions B,
    phases B.

    Rails: with ``rail = "both"`` the left rail is realization A and the right rail
    ``rho A + sqrt(1 - rho^2) B`` (``rho = correlation``; B is independent of A, with its own
    wavenumbers and phases, and the same spectrum), so the rails have the same PSD and, at every
    wavelength, the correlation coefficient ``rho`` (magnitude-squared coherence ``rho^2``).
    ``rail = "left"`` or ``"right"`` puts A on that rail alone.

    Evaluation: ``r`` and ``r'`` are summed exactly on the grid ``x = j L_min / 8`` (``j``
    integer) covering the query, and interpolated by cubic Hermite polynomials between grid
    points (relative error below 1e-3 at the shortest wavelength, far less at longer ones). The
    interpolant on each grid interval depends only on its two ends, so ``r(x)`` depends only on
    ``x`` (to rounding), not on what else is asked.

    Parameters
    ----------
    spectrum : callable ``S(Omega)``, [m^2/(rad/m)] of [rad/m]
        A :mod:`maglevsim.spectra` spectrum (a preset or a table).
    band : (float, float), [m]
        Shortest and longest wavelength, ``0 < L_min < L_max``.
    seed : int, >= 0
    correlation : float, [-1, 1]
    rail : {"left", "right", "both"}
    waves_per_octave : int, >= 1
        Waves per octave in each tile and realization.
    """

    spectrum: object
    band: tuple[float, float]
    seed: int
    correlation: float = 0.0
    rail: str = "both"
    waves_per_octave: int = 64

    def __post_init__(self) -> None:
        _rails(self.rail, "random")
        try:
            lo, hi = (float(v) for v in self.band)
        except (TypeError, ValueError):
            raise InputError(f"random.band: expected (shortest, longest) wavelength in m, got {self.band!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise InputError(f"random.band: expected 0 < shortest < longest wavelength, got ({lo!r}, {hi!r}) m")
        object.__setattr__(self, "band", (lo, hi))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"random.seed: expected an integer >= 0, got {self.seed!r}")
        _finite("random", correlation=self.correlation)
        if not -1.0 <= self.correlation <= 1.0:
            raise InputError(f"random.correlation: expected a number in [-1, 1], got {self.correlation!r}")
        if isinstance(self.waves_per_octave, bool) or not isinstance(self.waves_per_octave, int) \
                or self.waves_per_octave < 1:
            raise InputError(f"random.waves_per_octave: expected an integer >= 1, got {self.waves_per_octave!r}")
        if not callable(self.spectrum):
            raise InputError(f"random.spectrum: expected a spectrum S(Omega), got {self.spectrum!r}")
        check = getattr(self.spectrum, "check_band", None)
        if check is not None:
            check(*self.omega_band)

    @property
    def omega_band(self) -> tuple[float, float]:
        """``(Omega_min, Omega_max)`` [rad/m] of the band."""
        return 2 * math.pi / self.band[1], 2 * math.pi / self.band[0]

    @property
    def grid_step(self) -> float:
        """Step of the evaluation grid [m]: an eighth of the shortest wavelength."""
        return self.band[0] / 8.0

    @property
    def _fade_blocks(self) -> int:
        return max(1, math.ceil(_FADE * self.band[1] / (_BLOCK * self.grid_step)))

    @property
    def tiling(self) -> tuple[float, float]:
        """``(T, D)`` [m]: the spacing of the tiles and the length of the fade between two."""
        block = _BLOCK * self.grid_step
        return _TILE * self._fade_blocks * block, self._fade_blocks * block

    @cached_property
    def _bins(self) -> tuple[np.ndarray, np.ndarray]:
        """Edges of the ``K`` bins, shape (K + 1,) [rad/m], and the amplitudes ``a_k``, shape (K,) [m]."""
        w_lo, w_hi = self.omega_band
        k = max(1, math.ceil(self.waves_per_octave * math.log2(w_hi / w_lo)))
        edges = w_lo * (w_hi / w_lo) ** (np.arange(k + 1) / k)
        half = 0.5 * np.diff(edges)
        mid = 0.5 * (edges[:-1] + edges[1:])
        nodes = mid[:, None] + half[:, None] * _GAUSS_X[None, :]
        power = half * (np.asarray(self.spectrum(nodes), dtype=float) @ _GAUSS_W)   # integral of S over each bin
        if not np.all(np.isfinite(power)) or np.any(power < 0):
            raise InputError("random.spectrum: S(Omega) must be finite and >= 0 over the band")
        return edges, np.sqrt(2.0 * power)

    def tile(self, n: int) -> tuple[_Waves, _Waves]:
        """Realizations A and B of tile ``n``.

        Parameters
        ----------
        n : int
            Tile index; tile ``n`` starts at ``x = n T`` (:attr:`tiling`), ``n < 0`` included.

        Returns
        -------
        (A, B) : tuple of two _Waves
            Each with ``origin = n T`` [m] and ``omega`` [rad/m], ``amplitude`` [m], ``phase`` [rad],
            shape (K,) each: ``s_n(x) = sum_k amplitude_k cos(omega_k (x - origin) + phase_k)``.
        """
        n = int(n)
        edges, amplitude = self._bins
        k = amplitude.size
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 2 * n if n >= 0 else -2 * n - 1]))
        out = []
        for _ in range(2):
            omega = edges[:-1] + rng.random(k) * np.diff(edges)
            out.append(_Waves(n * self.tiling[0], omega, amplitude, rng.uniform(0.0, 2 * math.pi, k)))
        return out[0], out[1]

    @property
    def variance(self) -> float:
        """Variance of each rail's profile [m^2]: ``sum a_k^2 / 2``, the integral of S over the band."""
        return float(0.5 * np.sum(self._bins[1] ** 2))

    def _turn(self, omega: np.ndarray) -> np.ndarray:
        """``cos, sin(Omega_k dx m)`` for ``m < 512``, interleaved by ``k``: shape (512, 2K), shared by a tile's blocks.

        Row ``32 a + b`` is the product of the exact ``exp(i Omega dx 32 a)`` and ``exp(i Omega dx b)``
        (one rounding more than ``exp`` itself, for a tenth of its cost), read as real pairs.
        """
        dx = self.grid_step
        coarse = np.exp(1j * np.outer(np.arange(0, _BLOCK, 32) * dx, omega))     # (16, K)
        fine = np.exp(1j * np.outer(np.arange(32) * dx, omega))                   # (32, K)
        return (coarse[:, None, :] * fine[None, :, :]).reshape(_BLOCK, -1).view(float)

    def _sum_on_grid(self, j0: int, n: int, both: bool) -> np.ndarray:
        """``r, r'`` of A (and of B if ``both``) at the grid points ``x = (j0 + i) dx``, i < n.

        Returns an array of shape (1 or 2, n, 2): realization A (and B), then ``r`` [m] and
        ``r'`` [m/m]. In blocks of ``B = 512`` points aligned on multiples of ``B`` (so a grid point
        is always computed the same way, whatever the query); every block lies within one tile, or
        within the fade of two. A tile's realization on a block: ``exp(i (Omega (x - nT) + phi))``
        at the block's first point ``p_k`` times the tile's table ``exp(i Omega dx m)``, m < B,
        shared by the tile's blocks; with ``w_k = a_k p_k`` and ``w'_k = a_k Omega_k p_k``,
        ``s = Re(table w)`` and ``s' = -Im(table w')``: one real matrix product
        ``[cos, sin] @ [[Re w, -Im w'], [-Im w, -Re w']]`` per block (of two columns: a product
        that stays on one thread), then the fade's weights, ``r = w s`` and ``r' = w' s + w s'``.
        """
        dx, nd = self.grid_step, self._fade_blocks
        nt = _TILE * nd
        b_first, b_last = j0 // _BLOCK, (j0 + n - 1) // _BLOCK                 # blocks, inclusive
        n_real = 2 if both else 1
        out = np.zeros((n_real, b_last - b_first + 1, _BLOCK, 2))
        u = (np.arange(nd * _BLOCK) / (nd * _BLOCK)).reshape(nd, _BLOCK)
        w_in, w_out, d_in, d_out = _fade(u, self.tiling[1])                    # (nd, B) each
        # tile t covers the blocks t nt .. (t + 1) nt + nd - 1
        for t in range(-((nd - 1 - b_first) // nt) - 1, b_last // nt + 1):
            lo, hi = max(b_first, t * nt), min(b_last, (t + 1) * nt + nd - 1)
            if lo > hi:
                continue
            for r, wv in enumerate(self.tile(t)[:n_real]):
                turn = self._turn(wv.omega)
                for c0 in range(lo, hi + 1, _CHUNK):
                    m = np.arange(c0, min(c0 + _CHUNK, hi + 1)) - t * nt             # block index in the tile
                    start = np.exp(1j * (np.outer(m * (_BLOCK * dx), wv.omega) + wv.phase))   # (nb, K)
                    w, wd = wv.amplitude * start, (wv.amplitude * wv.omega) * start
                    weights = np.empty((m.size, wv.omega.size, 2, 2))
                    weights[:, :, 0, 0], weights[:, :, 1, 0] = w.real, -w.imag
                    weights[:, :, 0, 1], weights[:, :, 1, 1] = -wd.imag, -wd.real
                    part = np.matmul(turn, weights.reshape(m.size, -1, 2))             # (nb, B, 2)
                    for sel, g, dg, i in ((m < nd, w_in, d_in, m), (m >= nt, w_out, d_out, m - nt)):
                        if np.any(sel):
                            s = part[sel, :, 0]
                            part[sel, :, 1] = dg[i[sel]] * s + g[i[sel]] * part[sel, :, 1]
                            part[sel, :, 0] = g[i[sel]] * s
                    out[r, m + t * nt - b_first] += part
        first = b_first * _BLOCK
        return out.reshape(n_real, -1, 2)[:, j0 - first:j0 - first + n]

    def _realizations(self, x: np.ndarray, both: bool) -> np.ndarray:
        """A (and B if ``both``) at ``x``: shape (N, 1) or (N, 2) [m], Hermite-interpolated on the grid."""
        dx = self.grid_step
        u = x / dx
        j = np.floor(u)
        t = u - j
        j0 = int(j.min())
        g = self._sum_on_grid(j0, int(j.max()) - j0 + 2, both)
        i = (j - j0).astype(np.int64)
        t2, t3 = t * t, t * t * t
        h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, (t3 - 2 * t2 + t) * dx, -2 * t3 + 3 * t2, (t3 - t2) * dx
        return np.stack([h00 * f[i, 0] + h10 * f[i, 1] + h01 * f[i + 1, 0] + h11 * f[i + 1, 1] for f in g], axis=-1)

    def profile(self, x: np.ndarray) -> np.ndarray:
        """``r(x)``: ndarray, shape (N, 2) [m].

        Parameters
        ----------
        x : ndarray, shape (N,) (any shape), [m]
            Positions along the guideway.

        Returns
        -------
        ndarray, shape x.shape + (2,), [m]
            The irregularity of the left and right rail (zero on a rail it does not act on).
        """
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape + (2,))
        if x.size == 0:
            return out
        if not np.all(np.isfinite(x)):
            raise InputError("random: expected finite positions x")
        rho = self.correlation
        both = self.rail == "both" and abs(rho) < 1.0
        ab = self._realizations(x.ravel(), both)
        a = ab[:, 0].reshape(x.shape)
        if self.rail == "left":
            out[..., 0] = a
        elif self.rail == "right":
            out[..., 1] = a
        else:
            out[..., 0] = a
            right = rho * a
            if both:
                right = right + math.sqrt(1.0 - rho * rho) * ab[:, 1].reshape(x.shape)
            out[..., 1] = right
        return out


# -- measured ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MeasuredProfile:
    """A measured profile: a table ``x, left, right`` [m], interpolated linearly; not extrapolated.

    Parameters
    ----------
    x : ndarray, shape (n,), [m], strictly increasing
    left, right : ndarray, shape (n,), [m]
    source : str
        File name, for messages.
    """

    x: np.ndarray
    left: np.ndarray
    right: np.ndarray
    source: str = "measured profile"

    def __post_init__(self) -> None:
        arrays = [np.array(to_si_array(getattr(self, k), "length", name=f"{self.source}: {k}", error=InputError),
                           dtype=float) for k in ("x", "left", "right")]
        x, left, right = arrays
        if x.ndim != 1 or x.size < 2 or left.shape != x.shape or right.shape != x.shape:
            raise InputError(f"{self.source}: expected columns x, left, right of equal length >= 2")
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise InputError(f"{self.source}: expected finite numbers")
        if np.any(np.diff(x) <= 0):
            k = int(np.argmax(np.diff(x) <= 0))
            raise InputError(f"{self.source}: expected x strictly increasing, but row {k + 2} has x = {x[k + 1]!r} "
                             f"after {x[k]!r}")
        for name, a in zip(("x", "left", "right"), arrays):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> "MeasuredProfile":
        """Read a CSV with the header ``x,left,right`` and values in metres.

        Parameters
        ----------
        path : str or os.PathLike
        """
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise InputError(f"{path}: cannot read measured profile ({exc.strerror or exc})") from None
        if not rows or [c.strip() for c in rows[0]] != ["x", "left", "right"]:
            got = ",".join(rows[0]) if rows else "an empty file"
            raise InputError(f"{path}: expected the header 'x,left,right' (metres), got {got!r}")
        data = []
        for k, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != 3:
                raise InputError(f"{path}: row {k}: expected 3 values x,left,right, got {len(row)}")
            try:
                data.append([float(c) for c in row])
            except ValueError:
                raise InputError(f"{path}: row {k}: expected numbers in metres, got {','.join(row)!r}") from None
        a = np.array(data, dtype=float).reshape(-1, 3)
        return cls(a[:, 0], a[:, 1], a[:, 2], source=str(path))

    def profile(self, x: np.ndarray) -> np.ndarray:
        """The table interpolated linearly.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]
            Every position within the table.

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        if x.size and (x.min() < self.x[0] or x.max() > self.x[-1]):
            raise InputError(f"{self.source}: the run needs the profile on {x.min():.6g}..{x.max():.6g} m, "
                             f"but the file covers {self.x[0]:.6g}..{self.x[-1]:.6g} m")
        return np.stack([np.interp(x, self.x, self.left), np.interp(x, self.x, self.right)], axis=-1)


# -- the guideway -----------------------------------------------------------------------------
_COMPONENTS = (Joint, JointSeries, Sag, RandomIrregularity, MeasuredProfile)


@dataclass(frozen=True)
class Guideway:
    """Two rails, the sum of ``components``.

    Parameters
    ----------
    components : tuple of Joint, JointSeries, Sag, RandomIrregularity, MeasuredProfile
    """

    components: tuple = field(default_factory=tuple)

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        for c in comps:
            if not isinstance(c, _COMPONENTS):
                raise InputError(f"guideway: expected components of type {', '.join(t.__name__ for t in _COMPONENTS)}, "
                                 f"got {type(c).__name__}")
        object.__setattr__(self, "components", comps)

    def profile(self, x: np.ndarray) -> np.ndarray:
        """Both rails at ``x``.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
            Column 0 the left rail (corners 1, 2), column 1 the right rail (corners 3, 4).
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        if x.ndim != 1:
            raise InputError(f"x: expected a 1-D array of positions, got shape {x.shape}")
        r = np.zeros((x.size, 2))
        for c in self.components:
            r += c.profile(x)
        return r

    def joints(self, x_min: float = -math.inf, x_max: float = math.inf) -> list[Joint]:
        """Every joint with ``x_min <= position <= x_max``, explicit and from series, by position.

        Parameters
        ----------
        x_min, x_max : float, [m]

        Returns
        -------
        list of Joint
        """
        x_min = to_si(x_min, "length", name="x_min", error=InputError) if not _is_inf(x_min) else x_min
        x_max = to_si(x_max, "length", name="x_max", error=InputError) if not _is_inf(x_max) else x_max
        out: list[Joint] = []
        for c in self.components:
            if isinstance(c, Joint):
                if x_min <= c.position <= x_max:
                    out.append(c)
            elif isinstance(c, JointSeries):
                out.extend(c.joints(x_min, x_max))
        return sorted(out, key=lambda j: (j.position, j.rail))
