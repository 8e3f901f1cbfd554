"""Random irregularity from a one-sided PSD, the two rails correlated as asked in every realization."""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._threads import one_blas_thread
from ..errors import InputError
from .common import _finite, _rails  # noqa: F401

__all__ = ["RandomIrregularity"]

# -- random irregularity ----------------------------------------------------------------------
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)
_BLOCK = 512        # grid points per block of the random profile's sum
_FADE = 4.0         # the fade between tiles covers at least this many longest wavelengths
_TILE = 16          # a tile is this many fades long
_CHUNK = 64         # blocks whose weights are built at once
_CACHE_BLOCKS = 1024  # grid blocks kept by _GridCache (16 kB each with both realizations: 16 MB at most)


class _GridCache:
    """The random profiles' sums on their grid, by block, shared by every profile of the process.

    A block's values depend only on the profile's realization (its seed, band, waves and
    amplitudes) and the block's index, so a campaign whose scenarios share a guideway (a fixed
    seed, varied vehicles and speeds) sums each block once per process instead of once per
    scenario. Bounded by :data:`_CACHE_BLOCKS` blocks in all, the least recently used dropped
    first; safe to use from several threads.
    """

    def __init__(self, limit: int = _CACHE_BLOCKS):
        self.limit, self.blocks, self.lock = limit, OrderedDict(), threading.Lock()

    def get(self, key: tuple, block: int) -> np.ndarray | None:
        with self.lock:
            value = self.blocks.get((key, block))
            if value is not None:
                self.blocks.move_to_end((key, block))
            return value

    def put(self, key: tuple, block: int, value: np.ndarray) -> None:
        value.flags.writeable = False
        with self.lock:
            self.blocks[(key, block)] = value
            self.blocks.move_to_end((key, block))
            while len(self.blocks) > self.limit:
                self.blocks.popitem(last=False)

    def clear(self) -> None:
        with self.lock:
            self.blocks.clear()


_GRID = _GridCache()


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
    ``tests/guideway/test_rail_correlation.py``). One sum of ``K`` cosines for the whole track, with the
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
    ``x`` (to rounding), not on what else is asked. The grid's sums are kept by the process in
    blocks of 512 points (at most 1024 blocks, the least recently used dropped first), so the
    passes of a survey over one line, or the scenarios of a campaign that keep one roughness seed,
    sum each block once per process.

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

    def _tables(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A tile's tables of ``exp(i Omega_k dx m)``, ``m = 32 a + c`` (``a < 16``, ``c < 32``).

        Returns ``coarse``, shape (16, K), complex: ``exp(i Omega dx 32 a)``; and ``fine``, shape
        (2K, 32), real: the real and then the imaginary parts of ``exp(i Omega dx c)``, by column ``c``.
        """
        dx = self.grid_step
        coarse = np.exp(1j * np.outer(np.arange(0, _BLOCK, 32) * dx, omega))     # (16, K)
        fine = np.exp(1j * np.outer(np.arange(32) * dx, omega))                   # (32, K)
        return coarse, np.ascontiguousarray(np.concatenate([fine.real, fine.imag], axis=1).T)

    @cached_property
    def _key(self) -> tuple:
        """What a block of the grid depends on: the seed, the band and the waves' bins and amplitudes."""
        edges, amplitude = self._bins
        return self.seed, self.band, edges.tobytes(), amplitude.tobytes()

    def _sum_on_grid(self, j0: int, n: int, both: bool) -> np.ndarray:
        """``r, r'`` of A (and of B if ``both``) at the grid points ``x = (j0 + i) dx``, i < n.

        Returns an array of shape (1 or 2, n, 2): realization A (and B), then ``r`` [m] and
        ``r'`` [m/m]. Blocks summed before in this process (by any profile with the same
        :attr:`_key`) are taken from the process's cache; the others are summed by
        :meth:`_sum_blocks`, which gives a block the same values whatever the query.
        """
        b_first, b_last = j0 // _BLOCK, (j0 + n - 1) // _BLOCK
        n_real = 2 if both else 1
        key = (*self._key, n_real)
        blocks = [_GRID.get(key, b) for b in range(b_first, b_last + 1)]
        missing = [b_first + i for i, v in enumerate(blocks) if v is None]
        if missing:
            fresh = self._sum_blocks(missing[0], missing[-1], n_real)
            for i in range(fresh.shape[1]):
                b = missing[0] + i
                _GRID.put(key, b, fresh[:, i].copy())             # its own memory, freed when dropped
                blocks[b - b_first] = fresh[:, i]
        out = (fresh if len(missing) == len(blocks) else np.stack(blocks, axis=1)).reshape(n_real, -1, 2)
        first = b_first * _BLOCK
        return out[:, j0 - first:j0 - first + n]

    def _sum_blocks(self, b_first: int, b_last: int, n_real: int) -> np.ndarray:
        """``r, r'`` of the first ``n_real`` realizations on the grid blocks ``b_first..b_last``.

        Returns an array of shape (n_real, b_last - b_first + 1, B, 2). The blocks of ``B = 512``
        points are aligned on multiples of ``B`` (so a grid point is always computed the same way,
        whatever the query); every block lies within one tile, or within the fade of two. A tile's
        realization on a block: with ``p_k = exp(i (Omega_k (x_0 - nT) + phi_k))`` at the block's
        first point, ``w_k = a_k p_k`` and ``w'_k = a_k Omega_k p_k``, at its point ``m = 32 a + c``
        ``s = Re sum_k w_k C_ak F_ck`` and ``s' = -Im sum_k w'_k C_ak F_ck`` (``C``, ``F``: the
        tile's coarse and fine tables, :meth:`_tables`), that is one real matrix product
        ``[[Re U, -Im U], [-Im V, -Re V]] @ [Re F, Im F]^T`` of the blocks' ``U = w C`` and
        ``V = w' C`` rows (32 per block, on one BLAS thread, so that the sums are the same in any
        process) against the tile's 32 columns; then the
        fade's weights, ``r = w s`` and ``r' = w' s + w s'``.
        """
        dx, nd = self.grid_step, self._fade_blocks
        nt = _TILE * nd
        out = np.zeros((n_real, b_last - b_first + 1, _BLOCK, 2))
        u = (np.arange(nd * _BLOCK) / (nd * _BLOCK)).reshape(nd, _BLOCK)
        w_in, w_out, d_in, d_out = _fade(u, self.tiling[1])                    # (nd, B) each
        # tile t covers the blocks t nt .. (t + 1) nt + nd - 1
        for t in range(-((nd - 1 - b_first) // nt) - 1, b_last // nt + 1):
            lo, hi = max(b_first, t * nt), min(b_last, (t + 1) * nt + nd - 1)
            if lo > hi:
                continue
            for r, wv in enumerate(self.tile(t)[:n_real]):
                coarse, fine = self._tables(wv.omega)
                k = wv.omega.size
                for c0 in range(lo, hi + 1, _CHUNK):
                    m = np.arange(c0, min(c0 + _CHUNK, hi + 1)) - t * nt             # block index in the tile
                    start = np.exp(1j * (np.outer(m * (_BLOCK * dx), wv.omega) + wv.phase))   # (nb, K)
                    u = (wv.amplitude * start)[:, None, :] * coarse                    # (nb, 16, K)
                    v = ((wv.amplitude * wv.omega) * start)[:, None, :] * coarse
                    rows = np.empty((m.size, 2, 16, 2 * k))
                    rows[:, 0, :, :k], rows[:, 0, :, k:] = u.real, -u.imag
                    rows[:, 1, :, :k], rows[:, 1, :, k:] = -v.imag, -v.real
                    with one_blas_thread():                  # the same sums whatever the BLAS threads
                        part = rows.reshape(-1, 2 * k) @ fine
                    part = part.reshape(m.size, 2, _BLOCK).transpose(0, 2, 1)
                    for sel, g, dg, i in ((m < nd, w_in, d_in, m), (m >= nt, w_out, d_out, m - nt)):
                        if np.any(sel):
                            s = part[sel, :, 0]
                            part[sel, :, 1] = dg[i[sel]] * s + g[i[sel]] * part[sel, :, 1]
                            part[sel, :, 0] = g[i[sel]] * s
                    out[r, m + t * nt - b_first] += part
        return out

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
