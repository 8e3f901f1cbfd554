"""The full-band smoother's error model and its speed check.

- :func:`error_spectrum`: the one-sided spectral density of each rail's fused profile error, from
  the Wiener smoother of the model (the steady-state smoother's, in the middle of a record):
  with the model's noise ``w`` (covariance ``Q = L L^T``) and ``v`` (``R``) and the transfers
  ``T_r(z) = E (z I - F)^-1 L`` (the corners' rails) and ``T_y(z) = H (z I - F)^-1 L`` (the
  channels), ``S_e = T_r T_r^H - T_r T_y^H (T_y T_y^H + R)^-1 T_y T_r^H``, then the front and rear
  corners combined as the profile is (``(e_f(t) + e_r(t + l_v / v)) / 2``).
- :func:`band_std`: its RMS within a waveband, weighted by the score's band filter.
- :func:`lag_speed_scale`: the tachometer's scale from the front-to-rear lag of the gaps.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import RAIL_CORNERS
from ..records import Record
from .score import band_gain

__all__ = ["error_spectrum", "band_std", "lag_speed_scale"]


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
    TE = np.einsum("rn,fn,nm->frm", EX, d, XiL)                            # rails from the noise
    TH = np.einsum("yn,fn,nm->fym", HX, d, XiL)                            # channels from the noise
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
    """RMS [m] of an error of one-sided density ``density`` within a waveband (the score's filter).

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


def lag_speed_scale(record: Record, l_v: float) -> tuple[float, float]:
    """The tachometer's scale from the time the rear gap sensors lag the front ones.

    The rear corner of a rail reads what the front one read ``l_v / v`` earlier: the peak of the
    cross-correlation of the two gaps' first differences (the short waves and the joints, which
    the body does not follow), refined by a parabola through its three highest samples, gives the
    true ``v``; over the rails with both gaps, the median.

    Parameters
    ----------
    record : Record
        With ``g1, g2`` and/or ``g3, g4`` and a speed.
    l_v : float, [m]
        Front-to-rear distance of the magnets.

    Returns
    -------
    scale : float
        ``v_true / v_record`` (1 when no rail has both gaps).
    lag : float, [s]
        The lag found (NaN without one).
    """
    v = float(np.median(record.speed))
    dt = record.dt
    n0 = l_v / (v * dt)
    lags = []
    for front, rear in RAIL_CORNERS.values():
        f, r = f"g{front}", f"g{rear}"
        if f not in record.channels or r not in record.channels:
            continue
        a = np.diff(record.channels[f])
        b = np.diff(record.channels[r])
        lo, hi = max(1, int(0.7 * n0)), int(1.3 * n0) + 2
        if hi + 2 >= a.size:
            continue
        c = np.array([np.dot(a[:a.size - k], b[k:]) for k in range(lo - 1, hi + 2)])
        k = int(np.argmax(c[1:-1])) + 1
        den = c[k - 1] - 2 * c[k] + c[k + 1]
        frac = 0.5 * (c[k - 1] - c[k + 1]) / den if den < 0 else 0.0
        lags.append((lo - 1 + k + frac) * dt)
    if not lags:
        return 1.0, math.nan
    lag = float(np.median(lags))
    return l_v / (lag * v), lag
