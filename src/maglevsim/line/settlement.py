"""A settling pier sought as a dip in the D2 band: the signed measure that a waveband's RMS is not.

A pier that settles lowers the guideway over about one span on each side of it: the dip
``r(x) = -a (1 + cos(pi (x - x_k) / w)) / 2`` for ``|x - x_k| < w`` (:mod:`.evolution`'s
settlement, ``w`` :data:`SETTLEMENT_WIDTH`). Its depth ``a`` adds little to a segment's D2 RMS
(0.1 mm on a D2 roughness of 1.5 mm RMS changes the RMS by under 10 um), but the D2 profile
itself moves by its shape. So each pass's D2 profile ``g`` (the profile band-passed to 25-70 m by
:func:`maglevsim.monitoring.bands.band_filter`) is fitted, at points ``x_k`` every
:data:`SETTLEMENT_STEP` along the line, with the band-passed dip ``phi`` (the same filter applied
to the dip of unit depth) by least squares:

    a_k = - sum_i phi(x_i - x_k) g(x_i) / sum_i phi(x_i)^2,

positive downward, one correlation over the pass. ``a_k`` holds the settlement's D2 part (a dip of
the assumed shape exactly; about three quarters of a dip's depth reach the D2 band of an estimate)
plus a constant, the guideway's own roughness projected on ``phi``, which change detection takes
as the reference. Its standard deviation is the RMS of the estimate's ``profile_std`` over
``|x - x_k| < w``. The two rails' values are averaged in the line's state (a pier carries both
rails, and the rails' estimation errors are nearly independent: the mean's noise is about
``1 / sqrt(2)`` of one rail's), and a change of that mean is a settlement (or a heave) at ``x_k``.

The fit rings as the band-pass does: a dip at ``x_k`` moves the fits one point either side by
about -0.8 of its depth and two points away by 0.4 (under 1 % beyond ``2 (w + 70 m)``). So a dip
alarms a cluster of points, the one at the dip first (its response is the strongest), its
neighbours later as "rising": the alarms of a cluster are one (:mod:`.judge`).
"""

from __future__ import annotations

import numpy as np

from ..monitoring.bands import band_filter
from .spec import BANDS

__all__ = ["SETTLEMENT", "SETTLEMENT_BAND", "SETTLEMENT_STEP", "SETTLEMENT_TRIM", "SETTLEMENT_WIDTH",
           "settlement_fit", "settlement_points"]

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
#: Spacing of the points fitted [m], half the width: a dip between two points is fitted at
#: least 0.9 of its depth by the nearer one.
SETTLEMENT_STEP = 12.5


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


def _template(h: float) -> np.ndarray:
    """The band-passed dip of unit depth on a grid of spacing ``h`` [m], over ``|u| <= w + 70 m``."""
    w, longest = SETTLEMENT_WIDTH, SETTLEMENT_BAND[1]
    half = int(np.ceil(4 * (w + longest) / h))
    u = h * np.arange(-half, half + 1)
    dip = np.where(np.abs(u) < w, 0.5 * (1.0 + np.cos(np.pi * u / w)), 0.0)
    phi = band_filter(u, dip, SETTLEMENT_BAND)
    return phi[np.abs(u) <= w + longest]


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
    phi = _template(h)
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
        fit = -np.correlate(gs[:, r], phi, mode="same") / float(phi @ phi)
        a[:, r] = np.interp(points[keep], cs[order], fit[order])
        if std is not None:
            var = np.convolve(np.asarray(std, dtype=float)[::m, r] ** 2, box, mode="same")
            s[:, r] = np.sqrt(np.interp(points[keep], cs[order], var[order]))
    return keep, a, s
