"""A settling pier sought as a dip in the D2 band: the signed measure that a waveband's RMS is not.

A pier that settles lowers the guideway over about one span on each side of it: the dip
``r(x) = -a (1 + cos(pi (x - x_k) / w)) / 2`` for ``|x - x_k| < w`` (:mod:`.evolution`'s
settlement, ``w`` :data:`SETTLEMENT_WIDTH`). Its depth ``a`` adds little to a segment's D2 RMS
(0.1 mm on a D2 roughness of 1.5 mm RMS changes the RMS by under 10 um), but the D2 profile
itself moves by its shape. So each pass's D2 profile ``g`` (the profile band-passed to 25-70 m by
:func:`maglevsim.monitoring.bands.band_filter`) is fitted, at points ``x_k`` every
:data:`SETTLEMENT_STEP` along the line, against the band-passed dip ``phi`` (the same filter
applied to the dip of unit depth) by least squares weighted for the estimate's error:

    a_k = - sum_i psi(x_i - x_k) g(x_i) / sum_i psi(x_i) phi(x_i),    psi = d^4 phi / dx^4,

positive downward, one correlation over the pass. A D2 profile's error is the accelerometers'
noise integrated twice (at 25-70 m the vehicle follows the guideway and only the accelerations
say where it is: ``docs/guide/monitoring-smoother.md``): its spectral density falls as ``k^-4``
with the wavenumber ``k``, and the least-squares fit against an error of density ``S(k)`` weights
the dip's spectrum ``Phi(k)`` by ``1 / S(k)``: ``Phi(k) k^4``, the fourth derivative (the dip
itself, ``psi = phi``, is the fit for an error white in the band). On the line-survey bench
(``benchmarks/line_survey.py``, 96 passes of a settlement's stretch) a point's noise per pass is
50.8 um with ``psi`` against 63.5 um with ``phi`` (54.9 um with the second derivative; points
every 12.5 m; 49-51 um at :data:`SETTLEMENT_STEP`). ``a_k``
holds the settlement's D2 part (a dip of the assumed shape exactly; about three quarters of a
dip's depth reach the D2 band of an estimate) plus a constant, the guideway's own roughness
projected on ``psi``, which change detection takes as the reference. Its standard deviation is the
RMS of the estimate's ``profile_std`` over ``|x - x_k| < w`` (a relative weight: the change
detector estimates the errors' scale itself). The two rails' values are averaged in the line's
state (a pier carries both rails, and the rails' estimation errors are nearly independent: the
mean's noise is about ``1 / sqrt(2)`` of one rail's), and a change of that mean is a settlement
(or a heave) at ``x_k``.

The fit rings as the band-pass does: a dip ``u`` from a point moves the point's fit by
``rho(u)`` of its depth (:func:`settlement_response`, the template's correlation with the
band-passed dip): 0.89 at 3.125 m (half a step, the farthest a dip lies from a point), 0.58 at
6.25 m, -0.82 at 20 m, +0.43 at 41 m, under 1 % beyond ``2 (w + 70 m)``. So a dip alarms a
cluster of points, those near it as "settling", those 15 to 25 m away as "rising": the alarms of a
cluster are one, placed where the cluster's changes fit the response best (:mod:`.judge`).

**Neighbouring points.** The fits' errors are correlated along the line (about as the fit's
response is), so a combination of neighbouring points could measure a dip's depth with less
noise than its own point. The generalized least-squares depth over ``2 K + 1`` neighbouring points
(:func:`matched_depth`, the errors' covariance by lag :func:`lag_covariance`) is the measure of
that; the line-survey benchmark prints it (with the covariance of half the passes applied to the
other half) beside a point's own fit.
"""

from __future__ import annotations

import functools

import numpy as np

from ..monitoring.bands import band_filter
from .spec import BANDS

__all__ = ["SETTLEMENT", "SETTLEMENT_BAND", "SETTLEMENT_STEP", "SETTLEMENT_TRIM", "SETTLEMENT_WIDTH",
           "lag_covariance", "matched_depth", "settlement_fit", "settlement_points", "settlement_response"]

#: The quantity's name in the store's ``segments.band`` and the state's ``quantity``.
SETTLEMENT = "settlement"
#: The band the dip is fitted in, shortest and longest wavelength [m] (EN 13848's D2).
SETTLEMENT_BAND = BANDS["D2"]
#: Half-width ``w`` of the dip fitted [m]: a pier's settlement trough over about a span each side.
SETTLEMENT_WIDTH = 25.0
#: A point is fitted this far [m] inside a pass's ends (``w`` plus two longest waves): nearer the
#: ends a pass's D2 profile scatters about twice as much as inside (the smoother's and the band
#: filter's ends), more than its ``profile_std`` says.
SETTLEMENT_TRIM = SETTLEMENT_WIDTH + 2 * SETTLEMENT_BAND[1]
#: Spacing of the points fitted [m], a quarter of the width: a dip between two points is fitted
#: by the nearer one at least 0.89 of its depth (:func:`settlement_response` at half a step).
SETTLEMENT_STEP = 6.25


def settlement_points(chainage_start: float, chainage_end: float) -> np.ndarray:
    """The fitted points' chainages [m]: every :data:`SETTLEMENT_STEP` from the line's start.

    Parameters
    ----------
    chainage_start, chainage_end : float, [m]
        The line's first and last chainage.

    Returns
    -------
    ndarray, shape (n,), [m]
    """
    n = int(np.floor((chainage_end - chainage_start) / SETTLEMENT_STEP + 1e-9)) + 1
    return chainage_start + SETTLEMENT_STEP * np.arange(n)


def _dip_band_passed(h: float, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The grid ``u`` [m] of spacing ``h`` over ``|u| <= reach`` and the band-passed dip of unit depth on it."""
    w = SETTLEMENT_WIDTH
    half = int(np.ceil(reach / h))
    u = h * np.arange(-half, half + 1)
    dip = np.where(np.abs(u) < w, 0.5 * (1.0 + np.cos(np.pi * u / w)), 0.0)
    return u, band_filter(u, dip, SETTLEMENT_BAND)


def _template(h: float) -> tuple[np.ndarray, np.ndarray]:
    """The band-passed dip ``phi`` and the template ``psi = d^4 phi / du^4`` (module docstring) on a
    grid of spacing ``h`` [m], each over ``|u| <= w + 70 m``."""
    w, longest = SETTLEMENT_WIDTH, SETTLEMENT_BAND[1]
    u, phi = _dip_band_passed(h, 4 * (w + longest))
    psi = phi
    for _ in range(2):                        # two second differences: the fourth derivative
        psi = np.convolve(psi, [1.0, -2.0, 1.0], mode="same") / h ** 2
    keep = np.abs(u) <= w + longest
    return phi[keep], psi[keep]


def settlement_fit(x: np.ndarray, g: np.ndarray, std: np.ndarray | None, chainage: np.ndarray,
                   points: np.ndarray, *, trim: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The dip's depth at each point a pass covers (module docstring).

    Parameters
    ----------
    x : ndarray, shape (n,), [m]
        The estimate's uniform grid (its own position).
    g : ndarray, shape (n, 2), [m]
        The profile band-passed to :data:`SETTLEMENT_BAND` on ``x``, the left and right rail.
    std : ndarray, shape (n, 2), [m], or None
        The estimate's ``profile_std``.
    chainage : ndarray, shape (n,), [m]
        The registered chainage of each point of ``x``.
    points : ndarray, shape (p,), [m]
        :func:`settlement_points`.
    trim : float, [m]
        A point is fitted where it lies at least this far inside the pass's chainage.

    Returns
    -------
    (ndarray, ndarray, ndarray)
        The indices into ``points`` fitted, shape (q,); the depth ``a_k`` [m], shape (q, 2), positive
        downward; its standard deviation [m], shape (q, 2) (NaN without ``std``).
    """
    x = np.asarray(x, dtype=float)
    dx = (x[-1] - x[0]) / (x.size - 1)
    m = max(1, int(round(0.25 / dx)))              # the D2 band is smooth on a 0.25 m grid
    h = m * dx
    xs, gs, cs = x[::m], np.asarray(g, dtype=float)[::m], np.asarray(chainage, dtype=float)[::m]
    phi, psi = _template(h)
    lo, hi = float(np.min(cs)), float(np.max(cs))
    keep = np.flatnonzero((points >= lo + trim) & (points <= hi - trim))
    empty = np.zeros((0, 2))
    if keep.size == 0 or xs.size < phi.size:
        return keep, empty, empty
    order = np.argsort(cs, kind="stable")
    a = np.empty((keep.size, 2))
    s = np.full((keep.size, 2), np.nan)
    box = np.ones(max(1, int(round(2 * SETTLEMENT_WIDTH / h))))
    box /= box.size
    for r in range(2):
        fit = -np.correlate(gs[:, r], psi, mode="same") / float(phi @ psi)
        a[:, r] = np.interp(points[keep], cs[order], fit[order])
        if std is not None:
            var = np.convolve(np.asarray(std, dtype=float)[::m, r] ** 2, box, mode="same")
            s[:, r] = np.sqrt(np.interp(points[keep], cs[order], var[order]))
    return keep, a, s


def settlement_response(u) -> np.ndarray:
    """The fit's response ``rho(u)`` at a point to a dip of unit depth ``u`` from it (module docstring).

    Parameters
    ----------
    u : float or array_like, [m]

    Returns
    -------
    ndarray, the shape of ``u``
    """
    v, ac = _response_table()
    return np.interp(np.abs(np.asarray(u, dtype=float)), v, ac, right=0.0)


@functools.cache
def _response_table() -> tuple[np.ndarray, np.ndarray]:
    """The offsets [m] on a 0.25 m grid and :func:`settlement_response` there, made once."""
    h, w, longest = 0.25, SETTLEMENT_WIDTH, SETTLEMENT_BAND[1]
    phi, psi = _template(h)
    v, dip = _dip_band_passed(h, 8 * (w + longest))
    return v, np.correlate(dip, psi, mode="same") / float(phi @ psi)     # the fit of the band-passed dip


def lag_covariance(residuals: np.ndarray, lags: int) -> np.ndarray:
    """The fits' error covariance by lag along the line, from passes' residuals.

    Parameters
    ----------
    residuals : ndarray, shape (passes, points), [m]
        Each pass's fits at consecutive points less each point's own mean (and any daily term);
        NaN where a pass has no fit.
    lags : int
        The largest lag [points].

    Returns
    -------
    ndarray, shape (lags + 1,), [m^2]
        ``c_l``, the mean over the pairs of points ``l`` apart that a pass has both of of their
        product (the errors taken stationary along the line).
    """
    r = np.asarray(residuals, dtype=float)
    out = np.full(lags + 1, np.nan)
    for lag in range(min(lags, r.shape[1] - 1) + 1):
        prod = r[:, lag:] * r[:, :r.shape[1] - lag]
        if np.isfinite(prod).any():
            out[lag] = float(np.nanmean(prod))
    return out


def matched_depth(values: np.ndarray, cov: np.ndarray, *, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The generalized least-squares depth of a dip from ``2 K + 1`` neighbouring points' fits.

    The fits ``y_j`` at the points ``j = -K..K`` about a centre point are ``y = a r + c + e``: ``r_j =
    rho(j s - offset)`` (:func:`settlement_response`, ``s`` :data:`SETTLEMENT_STEP`) the response
    to a dip of depth ``a`` at ``offset`` from the centre, ``c`` the roughness's own fits (each
    pass's values less the points' reference: pass ``values`` that are departures from each point's
    reference), ``e`` of covariance ``C_jl = cov[|j - l|]``. Then ``a = r^T C^-1 y / (r^T C^-1 r)``
    with standard deviation ``1 / sqrt(r^T C^-1 r)``, over the points a pass has.

    Parameters
    ----------
    values : ndarray, shape (passes, 2 K + 1), [m]
        NaN where a pass has no fit.
    cov : ndarray, shape (>= 2 K + 1,), [m^2]
        :func:`lag_covariance`.
    offset : float, [m]
        Of the dip from the centre point.

    Returns
    -------
    (ndarray, ndarray)
        The depth and its standard deviation, each shape (passes,) [m] (NaN where a pass has none
        of the points).
    """
    y = np.atleast_2d(np.asarray(values, dtype=float))
    n = y.shape[1]
    half = (n - 1) // 2
    j = np.arange(n) - half
    r = settlement_response(j * SETTLEMENT_STEP - offset)
    C = np.asarray(cov, dtype=float)[np.abs(j[:, None] - j[None, :])]
    depth = np.full(y.shape[0], np.nan)
    std = np.full(y.shape[0], np.nan)
    have = np.isfinite(y)
    for pattern in np.unique(have, axis=0):
        if not pattern.any():
            continue
        rows = np.all(have == pattern, axis=1)
        w = np.linalg.solve(C[np.ix_(pattern, pattern)], r[pattern])
        info = float(r[pattern] @ w)
        depth[rows] = y[np.ix_(rows, pattern)] @ w / info
        std[rows] = 1.0 / np.sqrt(info)
    return depth, std
