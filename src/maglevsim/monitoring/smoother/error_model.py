"""The full-band smoother's error model and its speed check.

- :func:`error_spectrum`: the one-sided spectral density of each rail's fused profile error, from
  the Wiener smoother of the model (the steady-state smoother's, in the middle of a record):
  with the model's noise ``w`` (covariance ``Q = L L^T``) and ``v`` (``R``) and the transfers
  ``T_r(z) = E (z I - F)^-1 L`` (the corners' rails) and ``T_y(z) = H (z I - F)^-1 L`` (the
  channels), ``S_e = T_r T_r^H - T_r T_y^H (T_y T_y^H + R)^-1 T_y T_r^H``, then the front and rear
  corners combined as the profile is (``(e_f(t) + e_r(t + l_v / v)) / 2``).
- :func:`band_std`: its RMS within a waveband, weighted by the band filter the scores use (:mod:`maglevsim.monitoring.bands`).
- :func:`lag_speed_scale`: the tachometer's scale from the front-to-rear lag of the gaps;
  :func:`piecewise_speed_scale`: the same per window of a long record, weighed against the
  tachometer's tolerance and slip, with the position error it leaves.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.ndimage
import scipy.signal

from ..._jit import njit
from ...geometry import RAIL_CORNERS
from ...records import Record
from ..bands import band_gain

__all__ = ["error_spectrum", "band_std", "band_std_longest", "lag_speed_scale", "lag_speed_scale_std", "SpeedScale", "piecewise_speed_scale"]


def error_spectrum(model, gains, freqs: np.ndarray, lag: float) -> np.ndarray:
    """One-sided spectral density [m^2/Hz] of each rail's fused profile error (module docstring, 4).

    Parameters
    ----------
    model : SmootherModel
    gains : SteadyGains
    freqs : ndarray, shape (n_f,), [Hz]
        Below the record's Nyquist frequency.
    lag : float, [s]
        ``l_v / v``: the rear corner meets a point this much later.

    Returns
    -------
    ndarray, shape (n_f, 2)
        Left and right rail.
    """
    F, H = model.F, model.H
    n = F.shape[0]
    w, V = np.linalg.eigh(model.Q)
    Lq = V * np.sqrt(np.maximum(w, 0.0))
    E = np.zeros((4, n))
    E[np.arange(4), model.rail_rows] = model.rail_unit
    # (z I - F)^-1 = X diag(1 / (z - lam)) X^-1, all frequencies at once
    lam, X = np.linalg.eig(F)
    XiL = np.linalg.solve(X, Lq)
    EX, HX = E @ X, H @ X
    z = np.exp(2j * math.pi * np.asarray(freqs, dtype=float) * model.dt)
    d = 1.0 / (z[:, None] - lam[None, :])                                   # (n_f, n)
    # rails and channels from the noise: (E X) diag(d_f) (X^-1 Lq) at every frequency, one batched product
    T = (np.concatenate([EX, HX])[None, :, :] * d[:, None, :]) @ XiL       # (n_f, 4 + n_y, n)
    TE, TH = T[:, :4], T[:, 4:]
    Syy = TH @ np.conj(np.swapaxes(TH, 1, 2)) + np.diag(model.R)[None]
    Sry = TE @ np.conj(np.swapaxes(TH, 1, 2))
    Srr = TE @ np.conj(np.swapaxes(TE, 1, 2))
    Se = Srr - Sry @ np.linalg.solve(Syy, np.conj(np.swapaxes(Sry, 1, 2)))
    out = np.empty((z.size, 2))
    u = np.stack([np.full(z.size, 0.5), 0.5 * np.exp(2j * math.pi * freqs * lag)], axis=1)   # (n_f, 2)
    for r, (front, rear) in enumerate(RAIL_CORNERS.values()):
        blk = Se[:, [front - 1, rear - 1]][:, :, [front - 1, rear - 1]]
        out[:, r] = 2.0 * model.dt * np.real(np.einsum("fi,fij,fj->f", np.conj(u), blk, u))
    return out


def band_std(freqs: np.ndarray, density: np.ndarray, speed: float, band: tuple[float, float], dx: float) -> np.ndarray:
    """RMS [m] of an error of one-sided density ``density`` within a waveband (the scores' band filter).

    Parameters
    ----------
    freqs : ndarray, shape (n_f,), [Hz]
    density : ndarray, shape (n_f, 2), [m^2/Hz]
    speed : float, [m/s]
    band : (float, float), [m]
    dx : float, [m]
        The profile's grid step.

    Returns
    -------
    ndarray, shape (2,)
    """
    g = band_gain(speed / freqs, band, dx) ** 2
    return np.sqrt(np.trapezoid(density * g[:, None], freqs, axis=0))


def band_std_longest(freqs: np.ndarray, density: np.ndarray, speed: float, shortest: float, longest: np.ndarray,
                     dx: float) -> np.ndarray:
    """:func:`band_std` of the bands ``(shortest, L)`` for every ``L`` of ``longest`` at once.

    Parameters
    ----------
    freqs : ndarray, shape (n_f,), [Hz]
    density : ndarray, shape (n_f, 2), [m^2/Hz]
    speed : float, [m/s]
    shortest : float, [m]
    longest : ndarray, shape (n_L,), [m]
    dx : float, [m]

    Returns
    -------
    ndarray, shape (n_L, 2)
    """
    wavelength = speed / np.asarray(freqs, dtype=float)
    low = band_gain(wavelength, (shortest, math.inf), dx)
    fs = 1.0 / dx
    r = np.tan(np.pi / (wavelength * fs))[None, :] / np.tan(np.pi / (np.asarray(longest, dtype=float)[:, None] * fs))
    with np.errstate(divide="ignore", over="ignore"):
        g = low[None, :] / (1 + r ** (-2.0 * 4))
    return np.sqrt(np.trapezoid(density[None, :, :] * (g ** 2)[:, :, None], freqs, axis=1))


#: Samples a side of the Lanczos kernel :func:`lag_speed_scale` reads a channel between its samples with.
LANCZOS = 16


def _smoothed_speed(speed: np.ndarray, dt: float, smooth: float, short: float, line=None) -> np.ndarray:
    """The speed averaged over ``smooth`` seconds by a local line, and over ``short`` where the two
    differ by more than the short one's noise allows (:func:`lag_speed_scale`); ``line(width)`` (default
    Savitzky-Golay's of ``speed``, ``interp`` mode) is the local line of ``width`` samples."""
    n = speed.size
    if line is None:
        def line(w):
            return scipy.signal.savgol_filter(speed, w, 1, mode="interp")
    width = min(int(round(smooth / dt)) // 2 * 2 + 1, (n - 1) // 2 * 2 + 1)
    if width <= 2:
        return speed
    out = line(width)
    ws = min(int(round(short / dt)) // 2 * 2 + 1, width)
    if ws > 2 and ws < width:
        near = line(ws)
        d2 = np.diff(speed, 2)
        sigma = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
        far = np.abs(out - near) > 4.0 * 2.0 * sigma / math.sqrt(ws)
        out = np.where(far, near, out)
    return out


class _SpeedLines:
    """:func:`_smoothed_speed` of runs of one record's samples, from one convolution of the whole
    record per width.

    Savitzky-Golay's local line in ``interp`` mode is the convolution with its coefficients, but for
    the half width at each end, where it is the line fitted to the first (last) ``width`` samples. A
    run's line is then the record's convolution within it, and the fits at its own ends
    (:func:`scipy.signal.savgol_filter`'s own edge fit): the same numbers as
    ``savgol_filter`` on the run, at the cost of the fits alone (a window of the piecewise scale and
    its parts, :func:`piecewise_speed_scale`, would otherwise convolve the record twice).

    Parameters
    ----------
    speed : ndarray, shape (N,), [m/s]
        The whole record's speed.
    smooth, short : float, [s]
        :func:`lag_speed_scale`'s ``smooth`` and ``smooth_short``.
    offset : int
        The first sample of the run this object reads (:meth:`at`).
    """

    def __init__(self, speed: np.ndarray, smooth: float, short: float, offset: int = 0, _cache: dict | None = None):
        self.speed, self.smooth, self.short, self.offset = speed, smooth, short, offset
        self._cache = {} if _cache is None else _cache

    def at(self, lo: int) -> "_SpeedLines":
        """The same lines, for runs starting ``lo`` samples later."""
        return _SpeedLines(self.speed, self.smooth, self.short, self.offset + lo, self._cache)

    def smoothed(self, n: int, dt: float) -> np.ndarray:
        """:func:`_smoothed_speed` of the run of ``n`` samples (of mean step ``dt`` [s]) from :attr:`offset`."""
        lo, hi = self.offset, self.offset + n
        x = self.speed[lo:hi]

        free = {int(round(s / dt)) // 2 * 2 + 1 for s in (self.smooth, self.short)}

        def line(width):
            if width not in free:           # a run shorter than the line: as short to filter alone
                return scipy.signal.savgol_filter(x, width, 1, mode="interp")
            conv = self._cache.get(width)
            if conv is None:
                conv = self._cache[width] = _convolved(self.speed, scipy.signal.savgol_coeffs(width, 1))
            return _fit_edges(x, width, conv[lo:hi])
        return _smoothed_speed(x, dt, self.smooth, self.short, line)


def _convolved(x: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.convolve1d(x, weights, mode="constant")`` of an odd, symmetric ``weights``:
    the same numbers, from a loop that runs over blocks of outputs (vectorized) rather than over
    each output's taps (:func:`_symmetric_convolution`); any other ``weights`` by scipy itself.

    Parameters
    ----------
    x : ndarray, shape (N,)
    weights : ndarray, shape (w,)

    Returns
    -------
    ndarray, shape (N,)
    """
    x = np.ascontiguousarray(x, dtype=float)
    w = np.asarray(weights, dtype=float)[::-1]           # convolve1d correlates with the weights reversed
    half = w.size // 2
    # scipy's own test of symmetry, which selects the loop whose order of sums this reproduces
    if w.size % 2 == 0 or np.any(np.abs(w[half + 1:] - w[:half][::-1]) > np.finfo(float).eps):
        return scipy.ndimage.convolve1d(x, weights, mode="constant")
    return _symmetric_convolution(x, np.ascontiguousarray(w), np.empty_like(x))


@njit(cache=True)
def _symmetric_convolution(x, w, out, block=1024):
    """``out[c] = x[c] w[h] + sum_(k = h .. 1) (x[c - k] + x[c + k]) w[h - k]`` (``h`` the half
    width, ``x`` zero beyond its ends), the terms added from the outermost pair in: the order of
    :func:`scipy.ndimage.correlate1d`'s loop for symmetric weights, so the same numbers to the last
    bit; here each pair of taps runs over a block of outputs at once."""
    N = x.size
    h = w.size // 2
    xp = np.zeros(N + 2 * h)
    xp[h:h + N] = x
    centre = w[h]
    for b0 in range(0, N, block):
        n = min(block, N - b0)
        o = out[b0:b0 + n]
        mid = xp[b0 + h:b0 + h + n]
        for i in range(n):
            o[i] = mid[i] * centre
        for k in range(h, 0, -1):
            wk = w[h - k]
            lo = xp[b0 + h - k:b0 + h - k + n]
            hi = xp[b0 + h + k:b0 + h + k + n]
            for i in range(n):
                o[i] += (lo[i] + hi[i]) * wk
    return out


def _fit_edges(x: np.ndarray, width: int, y: np.ndarray) -> np.ndarray:
    """``y`` (the convolution of ``x`` with the local line's coefficients of ``width`` samples) with
    its first and last ``width // 2`` values the lines fitted to ``x``'s ends: ``savgol_filter(x,
    width, 1, mode="interp")``. Each end's line as scipy fits it (a least-squares fit on the
    normalized Vandermonde matrix, ``scipy.linalg.lstsq``, evaluated by Horner's rule), the same
    numbers; the matrix, the same for every run, made once (:func:`_edge_design`)."""
    n, half = x.size, width // 2
    lhs, scale, cond = _edge_design(width)
    y = np.array(y, dtype=float)
    for w0, i0, i1 in ((0, 0, half), (n - width, n - half, n)):
        c = scipy.linalg.lstsq(lhs, x[w0:w0 + width, None], cond=cond)[0]
        c = (c.T / scale).T
        u = np.arange(i0 - w0, i1 - w0, dtype=float).reshape(-1, 1)
        v = np.zeros_like(u)
        for k in range(c.shape[0]):
            v = v * u + c[k, ...]
        y[i0:i1] = v[:, 0]
    return y


@functools.lru_cache(maxsize=8)
def _edge_design(width: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The edge fit's design (scipy's polynomial fit of order 1 on ``width`` samples): the
    Vandermonde matrix of ``0 .. width - 1`` with its columns normalized, their norms and the
    least-squares cutoff ``width * eps``."""
    t = np.arange(0, width, dtype=float)
    lhs = t[:, None] ** np.flip(np.arange(2, dtype=float))[None, :]
    scale = np.sqrt(np.sum(lhs * lhs, axis=0))
    lhs /= scale
    for a in (lhs, scale):
        a.setflags(write=False)
    return lhs, scale, width * np.finfo(float).eps


def _band_limited_at(grid: np.ndarray, X: np.ndarray, y: np.ndarray, half: int = LANCZOS,
                     block: int = 1 << 13) -> np.ndarray:
    """``y`` (one value, or one row of channels, per sample) at the points ``grid`` of the
    non-decreasing ``X`` (one per sample), interpolated in the sample index with a Lanczos kernel
    of ``half`` samples a side (normalized to sum to 1; exact at the samples).

    The kernel ``sinc(d) sinc(d / half)`` at ``d = f - o`` (``f`` the fractional index, ``o`` the
    taps' integer offsets) from two sines and a cosine per point: ``sin(pi (f - o)) = (-1)^o sin(pi
    f)`` and ``sin(pi (f - o) / half)`` by the angles' difference.

    Returns
    -------
    ndarray, shape ``(grid.size,) + y.shape[1:]``
    """
    y = np.asarray(y, dtype=float)
    u = np.interp(grid, X, np.arange(X.size, dtype=float))
    offsets = np.arange(-half + 1, half + 1)
    sign = np.where(offsets % 2 == 0, 1.0, -1.0)
    c_o, s_o = np.cos(np.pi * offsets / half), np.sin(np.pi * offsets / half)
    out = np.empty((grid.size,) + y.shape[1:])
    for b0 in range(0, grid.size, block):
        ub = u[b0:b0 + block]
        k0 = np.floor(ub)
        f = ub - k0
        d = f[:, None] - offsets[None, :]
        num = (np.sin(np.pi * f)[:, None] * sign[None, :]) * (np.sin(np.pi * f / half)[:, None] * c_o[None, :]
                                                              - np.cos(np.pi * f / half)[:, None] * s_o[None, :])
        with np.errstate(divide="ignore", invalid="ignore"):
            kern = np.where(np.abs(d) < 1e-9, 1.0, num * half / (np.pi**2 * d * d))
        kern /= kern.sum(axis=1, keepdims=True)
        idx = np.clip(k0.astype(np.int64)[:, None] + offsets[None, :], 0, y.shape[0] - 1)
        out[b0:b0 + block] = np.einsum("ij,ij...->i...", kern, y[idx])
    return out


def lag_speed_scale(record: Record, l_v: float, *, shortest: float = 0.02,
                    longest: float | None = None, smooth: float = 1.0, smooth_short: float = 0.1,
                    taper: float = 0.1, lines: _SpeedLines | None = None) -> tuple[float, float]:
    """The tachometer's scale from the distance the rear gap sensors lag the front ones.

    The rear corner of a rail reads what the front one read ``l_v`` earlier in the track: in the
    record's own distance ``X = int v_record dt`` (the tachometer's), the rear rail is the front one
    shifted by ``D = l_v / scale`` with ``scale = v_true / v_record``. The rail under each corner
    is its gap plus, where the corner has an accelerometer, the acceleration integrated twice
    (``y_k = g_k + z_k``, eq. 18; in the track coordinate ``d^2 z / dX^2 = a / v^2`` at each
    sample's own speed, the term in ``dv/dt`` dropped: it is ``v' z' / (v z'')``, about 1e-3 of
    it at 1 m/s^2, then in the wavenumber domain ``A(k) / -k^2``), so the body's response, which
    differs front to rear, is taken out; with gaps alone it stays in and the band stops at 10 cm.
    Both corners' first differences are put on a uniform grid of ``X`` (a Tukey taper, ``taper``
    of the record at its ends: every joint counts alike); their cross-spectrum ``C(k) = R(k)
    F(k)^*`` is ``|F|^2 e^{-i k D}``. ``D`` maximizes the band-limited cross-correlation ``rho(D)
    = Re sum_k C(k) e^{i k D}`` over the wavelengths ``[shortest, longest]``: first on the grid,
    then by Newton's method (``rho'`` and ``rho''`` in closed form; the interpolation is exact for
    the band). This works with a varying speed.

    At a changing speed the grid of ``X`` is not the record's samples: each channel is read at
    the grid's points by band-limited interpolation in the sample index (:func:`_band_limited_at`,
    a Lanczos kernel of :data:`LANCZOS` samples a side). A straight line between two samples
    would misplace the joints' edges, which fill the logger's band at speed, by a fraction of a
    sample that differs front to rear. The grid's step
    is that of the slowest tenth of the samples moving (faster ones are read between their
    samples; slower ones, more than 2 % slower than the mean, would alias the joints' edges onto a
    coarser grid), and the band stops at 2.5 steps of the fastest samples (above it their
    logger's transition band). On a noise-free record accelerating from 8 to 35 m/s the scale is
    then found to 1e-6 (0.6 to 1.5e-4 off on the samples' mean step with a straight line between
    samples). At one speed (within 2 %) the grid is the samples, to the tachometer's noise, and
    they are read by a straight line: both corners alike, and cheaper.

    The gap plus the double-integrated acceleration takes the body's response out (from the gaps
    alone it biases the scale). The tachometer's white noise enters through the distance between
    the two looks, its integral over the lag ``l_v / v``; averaged over less than the joints'
    spacing, each joint would see its own, so the speed is averaged over ``smooth`` (1 s; a
    local line, Savitzky-Golay, exact for a steady acceleration and at the ends). Where the
    acceleration changes (a ramp's end), that line is off by up to ``|Delta a| smooth / 8`` (0.16
    m/s for 1.25 m/s^2 over 1 s, 5e-3 of 30 m/s); there, where it differs from the line over
    ``smooth_short`` by more than four of that one's standard deviations at the ends
    (``8 sigma / sqrt(n)`` for ``n`` samples and the tachometer's white noise ``sigma`` from its
    second differences), the short line is taken. On 30 records per speed of
    the realistic bench (the tachometer 1.1e-4 RMS off) the scale's RMS error is 0.20e-4 at
    12 m/s, 0.28e-4 at 20 m/s and 0.66e-4 at 30 m/s. At 30 m/s what is left is the gaps' noise: on a noise-free record of the same
    bench the error is 0.05e-4, and the Cramer-Rao bound of the 2 um gap noise on the band's
    slopes is 0.49e-4.

    Parameters
    ----------
    record : Record
        With ``g1, g2`` and/or ``g3, g4`` (and ``a1..a4``, optional) and a speed.
    l_v : float, [m]
        Front-to-rear distance of the magnets (and of their gap sensors).
    shortest, longest : float, [m]
        The wavelengths used (at least 2.5 grid steps); ``longest`` by default 0.2 m with the
        accelerations, 0.1 m without (where the gap alone reads the rail).
    smooth : float, [s]
        The record's speed is averaged over this (a local straight line, Savitzky-Golay) before it
        is integrated: its white noise would otherwise jitter the distance between the two looks.
        Longer than the joints' spacing, the joints share their noise's average.
    smooth_short : float, [s]
        The shorter average taken where the acceleration changes within ``smooth``.
    taper : float, [1]
        The Tukey window's tapered fraction.
    lines : _SpeedLines, optional
        The smoothed speed from a longer record this one is a run of, starting at ``lines.offset``
        (the same numbers, :class:`_SpeedLines`; its ``smooth`` and ``smooth_short`` taken).

    Returns
    -------
    scale : float
        ``v_true / v_record`` (1 when no rail has both gaps).
    lag : float, [m]
        The shift ``D`` found in the record's distance (NaN without one).
    """
    if lines is not None:
        speed = lines.smoothed(record.t.size, record.dt)
    else:
        speed = _smoothed_speed(np.asarray(record.speed, dtype=float) * np.ones(record.t.size), record.dt, smooth,
                                smooth_short)
    X = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(record.t))])
    X = np.maximum.accumulate(X)                    # a smoothed speed a hair below 0 at a standstill
    if X[-1] <= 4 * l_v:
        return 1.0, math.nan
    pairs = [(f, r) for f, r in RAIL_CORNERS.values() if f"g{f}" in record.channels and f"g{r}" in record.channels]
    if not pairs:
        return 1.0, math.nan
    kinematic = all(f"a{c}" in record.channels for pair in pairs for c in pair)
    if longest is None:
        longest = 0.2 if kinematic else 0.1
    # the grid: the samples' mean step; at a changing speed the step of the slowest tenth of the record
    # moving (at most eight times finer), so that the slower samples are not aliased onto it; the band
    # within what the fastest samples resolve (2.5 steps a wave, as at one speed)
    dx = float(X[-1] / (X.size - 1))
    v_mid = float(np.median(speed[speed > 0]))         # the median while moving (X[-1] > 4 l_v: it moves)
    moving = speed[speed > 0.25 * v_mid]
    slow = float(np.percentile(moving, 10)) * record.dt if moving.size else dx
    if slow < dx / 1.02:
        dx = max(slow, dx / 8)
    grid = np.arange(0.0, X[-1], dx)
    n = scipy.fft.next_fast_len(grid.size, real=True)   # zero-padded: the cross-correlation is unchanged
    k = 2 * np.pi * np.fft.rfftfreq(n, dx)
    fastest = 2.5 * float(np.max(speed)) * record.dt
    band = (k >= 2 * np.pi / longest) & (k <= 2 * np.pi / max(shortest, 2.5 * dx, fastest))
    if not band.any():
        return 1.0, math.nan
    w = scipy.signal.windows.tukey(grid.size - 1, taper)
    if kinematic:
        # the acceleration integrated twice in X (d^2/dX^2 = (1 / v^2) d^2/dt^2 at each sample's speed,
        # floored at a quarter of the median while moving: a standstill spans no track), then
        # first-differenced as the gaps are
        twice = np.zeros(k.size, dtype=complex)
        twice[1:] = (1.0 - np.exp(-1j * k[1:] * dx)) / -(k[1:] ** 2)
        v2 = np.maximum(speed, 0.25 * v_mid) ** 2
    # every channel read on the grid at once (one kernel for all); at one speed (within 2 %) the grid
    # is the samples, to the tachometer's noise, and a straight line between them reads both corners alike
    names = [f"g{c}" for pair in pairs for c in pair] + ([f"a{c}" for pair in pairs for c in pair] if kinematic else [])
    columns = []
    for name in names:
        y = np.asarray(record.channels[name], dtype=float)
        columns.append((y - y.mean()) / v2 if name[0] == "a" else y)
    if float(np.min(speed)) > 0 and float(np.max(speed)) <= 1.02 * float(np.min(speed)):
        on_grid = {name: np.interp(grid, X, y) for name, y in zip(names, columns)}
    else:
        on_grid = dict(zip(names, _band_limited_at(grid, X, np.column_stack(columns)).T))
    C = np.zeros(k.size, dtype=complex)
    for front, rear in pairs:
        spectra = []
        for c in (front, rear):
            y = np.fft.rfft(np.diff(on_grid[f"g{c}"]) * w, n)
            if kinematic:
                a = on_grid[f"a{c}"][1:]
                y = y + twice * np.fft.rfft((a - a.mean()) * w, n)
            spectra.append(y)
        C += spectra[1] * np.conj(spectra[0])
    Cb, kb = C[band], k[band]

    def rho(D):
        e = Cb * np.exp(1j * kb * D)
        return np.real(e.sum()), np.real((1j * kb * e).sum()), np.real((-kb**2 * e).sum())

    # the best shift on a grid of dx / 4 within 30 % of l_v (rho there is the inverse FFT of the
    # band's cross-spectrum, padded four times), then Newton on the band-limited correlation
    padded = np.zeros(2 * n + 1, dtype=complex)
    padded[:k.size][band] = Cb
    corr = np.fft.irfft(padded, 4 * n)
    lo, hi = int(math.ceil(0.7 * l_v / (dx / 4))), int(math.floor(1.3 * l_v / (dx / 4)))
    D = (lo + int(np.argmax(corr[lo:hi + 1]))) * dx / 4
    for _ in range(20):
        _, d1, d2 = rho(D)
        if not d2 < 0:
            break
        step = -d1 / d2
        D += float(np.clip(step, -dx, dx))
        if abs(step) < 1e-9 * l_v:
            break
    return l_v / D, D


def lag_speed_scale_std(record: Record, l_v: float, parts: int = 8, *,
                        lines: _SpeedLines | None = None) -> tuple[float, float]:
    """:func:`lag_speed_scale` on the whole record, and its standard error from ``parts``
    consecutive parts of it of equal track (the spread of their scales over ``sqrt(parts)``). Eight parts by
    default: from four, the spread itself is so uncertain (three degrees of freedom) that on the
    bench's 30 m/s records 9 % of the errors exceeded 3 stated errors, against 3 % from eight.

    Parameters
    ----------
    record : Record
    l_v : float, [m]
    parts : int, >= 2
    lines : _SpeedLines, optional
        The smoothed speed of a longer record this one is a run of (:func:`lag_speed_scale`).

    Returns
    -------
    scale : float
        ``v_true / v_record`` (1 when no rail has both gaps).
    std : float
        Its standard error (inf when the parts give fewer than two scales).
    """
    scale, lag = lag_speed_scale(record, l_v, lines=lines)
    if not math.isfinite(lag):
        return 1.0, math.inf
    # parts of equal track (of equal time at a constant speed; at a changing speed a part near a stop
    # would hold a few metres, and its scale the noise of a few joints)
    X = record.x_front()
    edges = np.searchsorted(X, np.linspace(X[0], X[-1], parts + 1))
    edges[0], edges[-1] = 0, record.t.size
    scales = []
    for k in range(parts):
        lo, hi = int(edges[k]), int(edges[k + 1])
        if hi - lo < 2:
            continue
        speed = record.speed[lo:hi] if np.ndim(record.speed) else record.speed
        part = Record(record.t[lo:hi], {c: v[lo:hi] for c, v in record.channels.items()}, speed, record.start,
                      record.source)
        sc, lg = lag_speed_scale(part, l_v, lines=lines.at(lo) if lines is not None else None)
        if math.isfinite(lg):
            scales.append(sc)
    if len(scales) < 2:
        return scale, math.inf
    return scale, float(np.std(scales, ddof=1) / math.sqrt(len(scales)))


@dataclass(frozen=True, eq=False)
class SpeedScale:
    """The tachometer's scale along a record, estimated per window of track against its tolerance.

    Parameters
    ----------
    t : ndarray, shape (W + 1,), [s]
        The windows' bounds in time.
    X : ndarray, shape (W + 1,), [m]
        The same in the tachometer's distance from the record's start.
    measured, measured_std : ndarray, shape (W,)
        Each window's lag scale (:func:`lag_speed_scale_std` on the window; NaN, inf: none).
    used : ndarray, shape (W,)
        The scale applied in each window (posterior mean).
    covariance : ndarray, shape (W, W)
        Its error covariance.
    """

    t: np.ndarray
    X: np.ndarray
    measured: np.ndarray
    measured_std: np.ndarray
    used: np.ndarray
    covariance: np.ndarray

    def scale(self, t: np.ndarray) -> np.ndarray:
        """The scale applied at times ``t`` (constant in each window).

        Parameters
        ----------
        t : ndarray, shape (N,), [s]

        Returns
        -------
        ndarray, shape (N,)
        """
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.used.size - 1)
        return self.used[k]

    def position_std(self, X: np.ndarray) -> np.ndarray:
        """One standard deviation [m] of the position error the scale's error makes at ``X``.

        The error at ``X`` in window ``k`` is ``sum_(w<k) L_w e_w + (X - X_k) e_k`` (``L_w`` the
        windows' lengths, ``e`` the scales' errors): its variance from :attr:`covariance`.

        Parameters
        ----------
        X : ndarray, shape (n,), [m]
            The tachometer's distance from the record's start.

        Returns
        -------
        ndarray, shape (n,), [m]
        """
        X = np.asarray(X, dtype=float)
        lengths = np.diff(self.X)
        k = np.clip(np.searchsorted(self.X, X, side="right") - 1, 0, lengths.size - 1)
        A = np.where(np.arange(lengths.size)[None, :] < k[:, None], lengths[None, :], 0.0)
        A[np.arange(X.size), k] = X - self.X[k]
        return np.sqrt(np.maximum(np.einsum("nw,wv,nv->n", A, self.covariance, A), 0.0))

    def windows(self) -> list[dict]:
        """The windows as plain numbers (``estimate.json``'s ``speed_scale_windows``)."""
        sd = np.sqrt(np.maximum(np.diag(self.covariance), 0.0))
        return [{"t_s": [float(self.t[w]), float(self.t[w + 1])], "distance_m": [float(self.X[w]), float(self.X[w + 1])],
                 "lag_scale": float(self.measured[w]) if math.isfinite(self.measured[w]) else None,
                 "lag_scale_std": float(self.measured_std[w]) if math.isfinite(self.measured_std[w]) else None,
                 "used": float(self.used[w]), "used_std": float(sd[w])} for w in range(self.used.size)]


def piecewise_speed_scale(record: Record, l_v: float, tolerance: float | None, *, window: float = 200.0,
                          slip: float = 0.0, limit: float = 0.05) -> SpeedScale:
    """The tachometer's scale along a record: per window of track, weighed against its tolerance.

    The record is cut into windows of about ``window`` metres of the tachometer's distance (the
    last one at least half a window); each window's front-to-rear lag gives its scale ``m_w`` and
    standard error ``sigma_w`` (:func:`lag_speed_scale_std`; a window without one, or more than
    ``limit`` from 1, measures nothing). The scales' errors ``e_w = s_w - 1`` have the prior of a
    tachometer: a constant scale error of standard deviation ``tolerance`` (None: not told, taken
    as ``limit``) plus its slip, a random walk of ``slip`` per window; the scales applied are the
    posterior means ``1 + P_(:,M) (P_MM + diag sigma^2)^-1 (m - 1)`` and their covariance
    ``P - P_(:,M) (P_MM + diag sigma^2)^-1 P_(M,:)`` (``M`` the measuring windows). A tolerance of
    0 and no slip keep the tachometer as it is (covariance 0).

    Parameters
    ----------
    record : Record
        With a speed, and the gaps of at least one rail's two corners.
    l_v : float, [m]
    tolerance : float or None, [1]
        The tachometer's scale error, one standard deviation.
    window : float, [m]
    slip : float, [1]
        The tachometer's scale's random walk: one standard deviation of its change per window.
    limit : float, [1]
        The largest scale error a window's lag may show.

    Returns
    -------
    SpeedScale
    """
    t = record.t
    X = record.x_front() - record.start
    n_w = max(1, int(math.floor(X[-1] / window + 0.5)))
    bounds_x = np.linspace(0.0, X[-1], n_w + 1)
    idx = np.clip(np.searchsorted(X, bounds_x), 0, t.size - 1)
    idx[-1] = t.size - 1
    measured, measured_std = np.full(n_w, math.nan), np.full(n_w, math.inf)
    # the speed's local lines of every window and its parts from one convolution of the record
    lines = _SpeedLines(np.asarray(record.speed, dtype=float) * np.ones(t.size), 1.0, 0.1)
    for w in range(n_w):
        lo, hi = int(idx[w]), int(idx[w + 1]) + 1
        speed = record.speed[lo:hi]
        part = Record(t[lo:hi], {c: v[lo:hi] for c, v in record.channels.items()}, speed, record.start, record.source)
        s, sd = lag_speed_scale_std(part, l_v, lines=lines.at(lo))
        if math.isfinite(sd) and abs(s - 1.0) < limit:
            measured[w], measured_std[w] = s, sd
    tol = limit if tolerance is None else float(tolerance)
    centre = 0.5 * (bounds_x[1:] + bounds_x[:-1]) / window
    P = tol ** 2 * np.ones((n_w, n_w)) + slip ** 2 * np.minimum(centre[:, None], centre[None, :])
    M = np.flatnonzero(np.isfinite(measured_std))
    used, cov = np.ones(n_w), P.copy()
    if M.size and np.any(P > 0):
        G = np.linalg.solve(P[np.ix_(M, M)] + np.diag(measured_std[M] ** 2), P[M, :]).T     # (W, |M|)
        used = 1.0 + G @ (measured[M] - 1.0)
        cov = P - G @ P[M, :]
        cov = 0.5 * (cov + cov.T)
    return SpeedScale(t[idx].astype(float), bounds_x, measured, measured_std, used, cov)
