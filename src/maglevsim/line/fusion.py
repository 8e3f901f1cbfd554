"""Each joint's and segment's state fused over passes, its trend, and a change detector.

**The pass's common factor on each rail.** A vehicle's sensor gains and calibration scale every
joint of a rail in a pass alike: ``y_prj = (1 + g_pr) s_rj + e_prj`` (each rail's gap sensors
have their own gains, so the two rails' factors differ by up to the sensors' calibration, about
1 %). :func:`pass_factors` estimates ``g_pr`` for each pass and rail as the robust fused mean over
the rail's joints of ``y_prj / s_rj - 1`` (``s_rj`` each joint's median over passes; only joints
with ``|s_rj|`` at least ``10`` of their passes' standard deviations count), and a pass's rail
with fewer than ``min_joints`` such joints takes its vehicle's median on that rail. Dividing by
``1 + g_pr`` removes the vehicle's calibration from the joints' histories, and a change of one
joint moves no robust mean; the factor's own uncertainty is added to each value's error bar
(``sigma^2 = (sigma_prj / f_pr)^2 + (y_prj sigma_f / f_pr)^2``). A pass's profile has a factor
of its own on each rail (:func:`profile_factors`, the same robust mean over the rail's
:data:`FACTOR_BAND` segments), which divides its segment values and settlement points.

**Fusion** (:func:`fuse`): the inverse-variance weighted mean of the passes, ``mu = sum w_i y_i /
sum w_i``, ``w_i = 1 / sigma_i^2``, made robust by Huber's weights (``w_i`` times
``min(1, c / |r_i|)`` for the standardized residual ``r_i = (y_i - mu) / sigma_i``, ``c = 1.345``,
iterated): a bad pass counts as one at ``c`` standard deviations. Its standard deviation is
``1 / sqrt(sum w_i)``, times the Birge ratio ``sqrt(chi^2 / (n - 1))`` when the passes scatter more
than their error bars say. A pass without an error bar (NULL) gets the passes' robust scatter.

**A segment's standard deviation.** A segment's ``value_std`` (the RMS over the segment of the
estimate's pointwise ``profile_std``) is the error of the profile at every wavelength the
estimate claims, not that of a band's RMS: on the line-survey bench 96 um against a D1 value's
error of 6-9 um. So a segment's error bars are scaled by the Birge ratio below 1 too (the passes'
own scatter, from :data:`SCATTER_DOF` degrees of freedom on; :func:`birge_ratio`), and its
state's standard deviation is ``sqrt(sigma_fit^2 + sigma_sys^2)``: the fit's, which falls as
``1 / sqrt(n)``, and the estimator's systematic error of the segment, common to every pass
(:data:`SYSTEMATIC`, which no number of passes averages away). A joint's ``step_std`` matches its
passes' errors (a z-score RMS of 0.9-1.1 on the bench) and its Birge ratio stays at least 1; its
state's standard deviation adds the joint's systematic error in the same way.

**Trend** (:func:`trend`): weighted least squares of ``y = a + b (t - t_last) [+ c cos(2 pi tau)
+ d sin(2 pi tau)]`` over the last ``window`` days, ``tau`` the time of day in days: the periodic
terms (on D2 segments and settlement points) hold a girder's daily thermal camber, which is no
change. A settlement point (:mod:`.settlement`) is one item on rail ``both``: each pass's mean of
the two rails' fitted depths, the factors removed first. ``b`` is the
trend per day and ``a`` the state at the last pass, each with its standard deviation from the
fit's covariance (scaled by the Birge ratio as above).

**Change detection** of a joint or a band's segment (:func:`cusum`): a two-sided CUSUM of the standardized one-step-ahead
departures ``z_i`` of each pass from the weighted mean of the passes before it
(:func:`self_starting_t`; the periodic term removed first; the passes' error bars taken as known
up to a common factor, which the passes before each one estimate, so each ``z_i`` is standard
normal under no change whatever the factor), from the fifth pass on:
``S+_i = max(0, S+_{i-1} + z_i - k)``, ``S-_i = max(0, S-_{i-1} - z_i - k)``, an alarm when
either exceeds ``h``. For Gaussian ``z`` its in-control average run length (ARL, in passes) is,
by Siegmund's approximation for each side (Siegmund 1985, eq. 2.56; Montgomery, *Statistical
Quality Control*, eq. 9.20), ``ARL_1 = (exp(2 k b) - 2 k b - 1) / (2 k^2)``, ``b = h + 1.166``,
and ``1 / ARL = 2 / ARL_1`` for the two sides: :func:`cusum_threshold` solves it for ``h`` from a
target ARL. The stated false-alarm rate is ``1 / ARL`` per pass of each joint or segment. The
change's start is the last pass where the alarming side was zero.

**A settlement point's change** (:func:`ramp_glr`): a settling pier deepens its dip steadily,
and a CUSUM tuned to a step is slow on a ramp; the point is tested by a generalized likelihood
ratio for a ramp from an unknown pass against the level before it, the daily camber terms and
the errors' scale estimated under both hypotheses. Its threshold (:func:`glr_threshold`) is
simulated under the null (:func:`glr_calibrate`, seeded) for each number of passes a day: the
statistic's null distribution depends on it (more passes, more starts tested; consecutive
statistics more alike), so each density has its own (:data:`GLR_THRESHOLDS`): for 4 10^-3 false
alarms per point-day, F = 13.45 at 4 passes a day and 15.4 at 12.

**False alarms per day.** Both detectors are set for ``1 / ARL`` false alarms per pass of an
item, which is ``k / ARL`` per item-day at ``k`` passes a day: at the default ARL of 10^5
passes, 4 10^-5 per item-day at 4 passes a day and 1.2 10^-4 at 12. :func:`line_state`'s
``arl_days`` sets the ARL in days instead (``arl_days k`` passes at the line's ``k`` passes a
day), which holds the rate per item-day whatever the traffic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from .._jit import njit
from .settlement import SETTLEMENT

__all__ = [
    "BIRGE_FLOOR",
    "COVER_MARGIN",
    "DAY",
    "FACTOR_BAND",
    "GLR_CLIP",
    "GLR_THRESHOLDS",
    "GLR_WINDOW",
    "HUBER_C",
    "SCATTER_DOF",
    "SYSTEMATIC",
    "VANISH_PASSES",
    "VANISH_RATE",
    "Cusum",
    "Fused",
    "Glr",
    "Trend",
    "birge_ratio",
    "cusum",
    "cusum_arl",
    "cusum_threshold",
    "first_alarm_rate",
    "fuse",
    "glr_calibrate",
    "glr_null",
    "glr_threshold",
    "line_state",
    "pass_factors",
    "profile_factors",
    "ramp_glr",
    "self_starting",
    "self_starting_t",
    "trend",
]

#: Huber's tuning constant (95 % efficiency at the Gaussian).
HUBER_C = 1.345
#: Seconds in a day.
DAY = 86400.0
#: Passes in a row over a joint that no longer see it (after it was seen by at least
#: :data:`VANISH_RATE` of the passes over it) before it is reported gone: levelled below the
#: detection floor, or renewed by maintenance.
VANISH_PASSES = 4
VANISH_RATE = 0.9
#: Degrees of freedom from which a segment's error bars are scaled to its passes' scatter
#: (:func:`birge_ratio`), and the least ratio.
SCATTER_DOF = 10
BIRGE_FLOOR = 0.01
#: The estimator's systematic error of a band's segment RMS [m], common to every pass over the
#: segment (so no number of passes averages it away): the standard deviation added in quadrature
#: to a segment's fused standard deviation. Measured against the truth on the line-survey bench
#: (``benchmarks/line_survey.py``, the realistic vehicle, sampled-nonlinear truth, a fleet of
#: six): the mean over 96 passes of each segment's error, 4.4-4.8 um RMS over the D1 segments and
#: 3-6 um over the D2 segments of two stretches of the example line; no figure is measured for
#: the short waves (the model method does not claim them), D1's is taken. A joint's step has one
#: too (the rail's shape about the joint against the step the estimator fits, and the fleet's
#: common gain, which no pass's factor sees): on the same bench the fused steps of the joints that
#: did not change are 0.33 um RMS off the truth (+0.13 um on average) after up to 56 passes.
SYSTEMATIC = {"short": 4.5e-6, "D1": 4.5e-6, "D2": 4.5e-6, "joint_step": 0.3e-6}
#: The band whose segments give each pass's profile factor (:func:`profile_factors`): the girders'
#: daily thermal camber, whose wavelength is twice a girder's (24-50 m), lies in D2, not here.
FACTOR_BAND = "D1"
#: A pass covers a joint this far [m] inside the first and last joint it registered (a joint at a
#: record's very end is left out by the smoother's trim).
COVER_MARGIN = 10.0


@dataclass(frozen=True)
class Fused:
    """A fused value.

    Parameters
    ----------
    value, std : float
        The fused value and its standard deviation, in the values' unit.
    n : int
        Values fused.
    birge : float
        The Birge ratio the standard deviation is inflated by (>= 1).
    weights : ndarray, shape (n,)
        Huber's factor of each value's weight (1: full weight).
    """

    value: float
    std: float
    n: int
    birge: float
    weights: np.ndarray


def birge_ratio(chi2: float, dof: int, *, deflate: bool = False) -> float:
    """The Birge ratio ``sqrt(chi^2 / dof)`` a fit's error bars are scaled by.

    At least 1 (the error bars are widened where the values scatter more than they say, never
    narrowed), unless ``deflate`` and ``dof >=`` :data:`SCATTER_DOF`: then the ratio itself, down to
    :data:`BIRGE_FLOOR`, so that error bars that overstate the passes' scatter are brought to it
    (a segment's ``value_std``, the RMS of the estimate's pointwise ``profile_std``, is its error at
    every wavelength the estimate claims, several times the error of a band's RMS). With ``dof``
    degrees of freedom the ratio's own relative standard deviation is about ``1 / sqrt(2 dof)``
    (under 16 % from :data:`SCATTER_DOF` on).

    Parameters
    ----------
    chi2 : float
        The weighted sum of squared residuals.
    dof : int
        Its degrees of freedom.
    deflate : bool

    Returns
    -------
    float
    """
    if dof <= 0 or not math.isfinite(chi2):
        return 1.0
    ratio = math.sqrt(max(chi2, 0.0) / dof)
    if deflate and dof >= SCATTER_DOF:
        return max(BIRGE_FLOOR, ratio)
    return max(1.0, ratio)


def _fill_std(y: np.ndarray, s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=float).copy()
    bad = ~np.isfinite(s) | (s <= 0)
    if bad.any():
        scatter = 1.4826 * np.median(np.abs(y - np.median(y))) if y.size > 2 else np.nan
        if not np.isfinite(scatter) or scatter <= 0:
            good = s[~bad]
            scatter = np.median(good) if good.size else max(abs(float(np.median(y))) * 0.1, 1e-12)
        s[bad] = scatter
    return s


def fuse(values, stds, *, huber: float | None = HUBER_C, iterations: int = 20, deflate: bool = False) -> Fused:
    """Robust inverse-variance weighted mean (module docstring).

    Parameters
    ----------
    values : array_like, shape (n,)
    stds : array_like, shape (n,)
        Each value's standard deviation (NaN: unknown).
    huber : float or None
        Huber's constant; None: the plain weighted mean.
    iterations : int
    deflate : bool
        Scale the error bars by the Birge ratio below 1 too, where the passes scatter less than
        they say (:func:`birge_ratio`).

    Returns
    -------
    Fused
    """
    y = np.asarray(values, dtype=float)
    if y.size == 0:
        return Fused(float("nan"), float("nan"), 0, float("nan"), np.zeros(0))
    s = _fill_std(y, stds)
    w0 = 1.0 / s ** 2
    mu = float(np.median(y))
    h = np.ones_like(y)
    for _ in range(iterations if huber else 1):
        w = w0 * h
        mu_new = float(np.sum(w * y) / np.sum(w))
        if huber:
            r = np.abs(y - mu_new) / s
            h = np.minimum(1.0, huber / np.maximum(r, 1e-300))
        if abs(mu_new - mu) <= 1e-12 * max(1.0, abs(mu)):
            mu = mu_new
            break
        mu = mu_new
    w = w0 * h
    mu = float(np.sum(w * y) / np.sum(w))
    std = 1.0 / math.sqrt(np.sum(w))
    n = y.size
    birge = 1.0
    if n > 1:
        birge = birge_ratio(float(np.sum(w * (y - mu) ** 2)), n - 1, deflate=deflate)
    return Fused(mu, std * birge, n, birge, h)


@dataclass(frozen=True)
class Trend:
    """A weighted least-squares trend.

    Parameters
    ----------
    level, level_std : float
        The fit's value at the last pass (periodic terms left out), the unit of the values.
    slope, slope_std : float
        Per day.
    amplitude : float
        Of the daily periodic term (0 without it).
    n : int
        Values fitted.
    birge : float
        The Birge ratio the covariance is scaled by (>= 1).
    coef : ndarray, shape (2,) or (4,)
        ``a, b [, c, d]`` of the model (module docstring).
    """

    level: float
    level_std: float
    slope: float
    slope_std: float
    amplitude: float
    n: int
    birge: float
    coef: np.ndarray


def _design(t, t_ref, periodic: bool):
    d = (t - t_ref) / DAY
    cols = [np.ones_like(d), d]
    if periodic:
        tau = (t % DAY) / DAY
        cols += [np.cos(2 * np.pi * tau), np.sin(2 * np.pi * tau)]
    return np.column_stack(cols)


def trend(t, values, stds, *, periodic: bool = False, deflate: bool = False) -> Trend:
    """Weighted least-squares trend (module docstring).

    Parameters
    ----------
    t : array_like, shape (n,), [s]
    values, stds : array_like, shape (n,)
    periodic : bool
        Add the daily periodic terms.
    deflate : bool
        Of :func:`birge_ratio`.

    Returns
    -------
    Trend
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(values, dtype=float)
    s = _fill_std(y, stds)
    p = 4 if periodic else 2
    if y.size < p + 1 or np.ptp(t) < 1e-9:
        f = fuse(y, s, deflate=deflate)
        return Trend(f.value, f.std, 0.0, float("inf"), 0.0, y.size, f.birge, np.array([f.value, 0.0]))
    A = _design(t, t.max(), periodic)
    w = 1.0 / s ** 2
    Aw = A * w[:, None]
    cov = np.linalg.pinv(A.T @ Aw)
    coef = cov @ (Aw.T @ y)
    res = y - A @ coef
    chi2 = float(np.sum(w * res ** 2))
    birge = birge_ratio(chi2, y.size - p, deflate=deflate)
    cov = cov * birge ** 2
    amp = float(math.hypot(coef[2], coef[3])) if periodic else 0.0
    return Trend(float(coef[0]), float(math.sqrt(cov[0, 0])), float(coef[1]), float(math.sqrt(cov[1, 1])), amp,
                 y.size, birge, coef)


def cusum_arl(h: float, k: float) -> float:
    """Siegmund's in-control ARL [passes] of the two-sided CUSUM (module docstring).

    Parameters
    ----------
    h : float
        Threshold [standard deviations].
    k : float
        Reference value [standard deviations].
    """
    b = h + 1.166
    one = (math.exp(2 * k * b) - 2 * k * b - 1) / (2 * k * k)
    return one / 2.0


def cusum_threshold(arl: float, k: float = 0.5) -> float:
    """The threshold ``h`` whose two-sided in-control ARL is ``arl`` passes (module docstring).

    Parameters
    ----------
    arl : float
        Target in-control average run length [passes].
    k : float
        Reference value [standard deviations].
    """
    if arl <= 1:
        raise ValueError(f"arl: expected more than 1 pass, got {arl!r}")
    return float(brentq(lambda h: cusum_arl(h, k) - arl, 1e-6, 200.0))


@dataclass(frozen=True)
class Cusum:
    """A CUSUM run.

    Parameters
    ----------
    alarm : int
        Index of the first alarm, or -1.
    start : int
        Index where the alarming side last left zero (the change's start), or -1.
    side : int
        +1 (a rise), -1 (a fall) or 0 (no alarm).
    upper, lower : ndarray, shape (n,)
        The statistics ``S+`` and ``S-``.
    """

    alarm: int
    start: int
    side: int
    upper: np.ndarray
    lower: np.ndarray


def cusum(z, *, k: float = 0.5, h: float | None = None, arl: float = 1e5) -> Cusum:
    """Two-sided CUSUM of standardized values ``z`` (module docstring).

    Parameters
    ----------
    z : array_like, shape (n,)
        Standardized departures from the reference.
    k : float
        Reference value (half the shift, in standard deviations, it is tuned to).
    h : float, optional
        Threshold; default from ``arl`` (:func:`cusum_threshold`).
    arl : float
        Target in-control average run length [passes].

    Returns
    -------
    Cusum
    """
    z = np.asarray(z, dtype=float)
    h = cusum_threshold(arl, k) if h is None else h
    up, lo, alarm, start, side = _cusum_kernel(z, float(k), float(h))
    return Cusum(int(alarm), int(start), int(side), up, lo)


@njit(cache=True)
def _cusum_kernel(z, k, h):
    n = z.size
    up = np.zeros(n)
    lo = np.zeros(n)
    su = 0.0
    sl = 0.0
    last_u = -1
    last_l = -1
    alarm, start, side = -1, -1, 0
    for i in range(n):
        su = max(0.0, su + z[i] - k)
        sl = max(0.0, sl - z[i] - k)
        if su == 0.0:
            last_u = i
        if sl == 0.0:
            last_l = i
        up[i] = su
        lo[i] = sl
        if alarm < 0 and (su > h or sl > h):
            alarm = i
            if su > h:
                side = 1
                start = last_u + 1
            else:
                side = -1
                start = last_l + 1
    return up, lo, alarm, start, side


def self_starting(y, s) -> np.ndarray:
    """Standardized one-step-ahead departures: ``z_i = (y_i - m_{i-1}) / sqrt(s_i^2 + v_{i-1})``.

    ``m_{i-1}`` is the inverse-variance weighted mean of the values before ``i`` and ``v_{i-1} = 1 /
    sum w_j`` its variance, so for values of one mean and the standard deviations ``s`` the
    ``z_i`` are independent standard normal, with no reference period whose own error would bias
    every later departure (a self-starting CUSUM, Hawkins 1987). ``z_0 = 0``.

    Parameters
    ----------
    y, s : array_like, shape (n,)

    Returns
    -------
    ndarray, shape (n,)
    """
    y = np.asarray(y, dtype=float)
    s = np.asarray(s, dtype=float)
    w = 1.0 / s ** 2
    z = np.zeros(y.size)
    if y.size > 1:
        sw, _, m = _before(y, w)
        z[1:] = (y[1:] - m) / np.sqrt(s[1:] ** 2 + 1.0 / sw)
    return z


def _before(y: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each value from the second on, over the values before it: ``sum w``, ``sum w y`` and
    the weighted mean (shape (n - 1,) each)."""
    sw, swy = np.cumsum(w)[:-1], np.cumsum(w * y)[:-1]
    return sw, swy, swy / sw


def self_starting_t(y, s) -> np.ndarray:
    """One-step-ahead departures standardized by the scale the values before each one give.

    The values are ``y_i ~ N(mu, beta^2 s_i^2)`` with the standard deviations ``s`` known up to a
    common factor ``beta`` (a segment's error bars are a multiple of its passes' scatter). With
    ``m``, ``v`` the weighted mean of the values before ``i`` and its variance (``w_j = 1 / s_j^2``,
    as in :func:`self_starting`) and ``beta_hat^2 = sum_j w_j (y_j - m)^2 / (i - 1)`` over those
    ``i`` values, ``T_i = (y_i - m) / (beta_hat sqrt(s_i^2 + v))`` is Student's t with ``i - 1``
    degrees of freedom, independent of the earlier ``T`` (Hawkins 1987, the self-starting CUSUM
    of unknown variance); ``z_i`` is the standard normal value of the same tail probability. So the
    ``z_i`` are independent standard normal for any ``beta``, without a reference period whose
    scale would stand for all later passes. ``z_0 = z_1 = 0``.

    Parameters
    ----------
    y, s : array_like, shape (n,)

    Returns
    -------
    ndarray, shape (n,)
    """
    from scipy.stats import norm
    from scipy.stats import t as student

    y = np.asarray(y, dtype=float)
    s = np.asarray(s, dtype=float)
    z = np.zeros(y.size)
    if y.size < 3:
        return z
    w = 1.0 / s ** 2
    d = y - np.median(y)                             # centred: the sums of squares keep their digits
    sw, swd, m = _before(d, w)
    q = np.maximum(np.cumsum(w * d * d)[:-1] - swd * m, 0.0)     # sum_j w_j (d_j - m)^2 over the values before
    dof = np.arange(y.size - 1, dtype=float)         # i - 1 for the value i = 1 .. n - 1
    i = np.arange(2, y.size)
    scale = np.sqrt(q[1:] / dof[1:])
    with np.errstate(divide="ignore", invalid="ignore"):
        tt = (d[i] - m[1:]) / (scale * np.sqrt(s[i] ** 2 + 1.0 / sw[1:]))
    tail = student.sf(np.abs(tt), dof[1:])
    z[2:] = np.where(np.isfinite(tt), np.sign(tt) * norm.isf(tail), 0.0)
    return z


#: Days of passes the ramp GLR looks back over (:func:`ramp_glr`): a settlement of about a month
#: and the level before it.
GLR_WINDOW = 30.0
#: Passes before a ramp's start, and after it, the GLR asks for (:func:`ramp_glr`).
GLR_BEFORE = 8
GLR_AFTER = 4
#: A pass's departure from the no-change fit beyond this many robust standard deviations is pulled
#: in to it before the ramp GLR (:func:`ramp_glr`'s ``clip``).
GLR_CLIP = 2.5


@dataclass(frozen=True)
class Glr:
    """A ramp GLR run (:func:`ramp_glr`).

    Parameters
    ----------
    alarm : int
        Index of the first pass whose statistic exceeds the threshold, or -1.
    start : int
        Index of the pass the alarming ramp starts at (its origin ``t_j``), or -1.
    side : int
        +1 (a rising value), -1 (a falling one) or 0 (no alarm).
    statistic : ndarray, shape (n,)
        ``F_n``, the largest over the starts of the ramp's F statistic at each pass (0 where too
        few passes).
    threshold : float
        The threshold on ``F_n``.
    """

    alarm: int
    start: int
    side: int
    statistic: np.ndarray
    threshold: float


@njit(cache=True)
def _glr_kernel(t, y, w, periodic, window, before, after):
    n = t.size
    p = 3 if periodic else 1
    stat = np.zeros(n)
    start = np.full(n, -1)
    side = np.zeros(n)
    X = np.ones((n, p))
    swx = np.zeros(p)
    swtx = np.zeros(p)
    ux = np.zeros(p)
    if periodic:
        for i in range(n):
            tau = t[i] - np.floor(t[i])
            X[i, 1] = np.cos(2 * np.pi * tau)
            X[i, 2] = np.sin(2 * np.pi * tau)
    lo = 0
    for e in range(n):
        while t[lo] <= t[e] - window:
            lo += 1
        m = e - lo + 1
        if m < before + after + p + 2:
            continue
        G = np.zeros((p, p))
        b = np.zeros(p)
        yy = 0.0
        for i in range(lo, e + 1):
            for a in range(p):
                b[a] += w[i] * X[i, a] * y[i]
                for c in range(p):
                    G[a, c] += w[i] * X[i, a] * X[i, c]
            yy += w[i] * y[i] * y[i]
        Gi = np.linalg.inv(G)
        beta = Gi @ b
        chi0 = yy - b @ beta
        dof = m - p - 1
        sw = 0.0
        swt = 0.0
        swtt = 0.0
        swy = 0.0
        swty = 0.0
        swx[:] = 0.0
        swtx[:] = 0.0
        best = 0.0
        for j in range(e - 1, lo + before - 2, -1):
            i = j + 1                                   # the sums run over the passes after j
            ti = t[i] - t[e]
            sw += w[i]
            swt += w[i] * ti
            swtt += w[i] * ti * ti
            swy += w[i] * y[i]
            swty += w[i] * ti * y[i]
            for a in range(p):
                swx[a] += w[i] * X[i, a]
                swtx[a] += w[i] * ti * X[i, a]
            if e - j < after:
                continue
            tj = t[j] - t[e]
            for a in range(p):
                ux[a] = swtx[a] - tj * swx[a]
            uu = swtt - 2 * tj * swt + tj * tj * sw
            ur = swty - tj * swy
            q = uu
            for a in range(p):
                ur -= ux[a] * beta[a]
                g = 0.0
                for c in range(p):
                    g += Gi[a, c] * ux[c]
                q -= ux[a] * g
            if q <= 1e-12 * uu:
                continue
            num = ur * ur / q
            chi1 = chi0 - num
            if chi1 <= 0:
                continue
            f = num / (chi1 / dof)
            if f > best:
                best = f
                start[e] = j
                side[e] = 1.0 if ur > 0 else -1.0
        stat[e] = best
    return stat, start, side


def ramp_glr(t, y, s, *, periodic: bool = True, threshold: float | None = None, arl: float = 1e5,
             per_day: float | None = None, window: float = GLR_WINDOW, clip: float | None = GLR_CLIP) -> Glr:
    """A generalized likelihood ratio test for a ramp starting at an unknown pass.

    Over the passes of the last ``window`` days before each pass ``n`` (times ``t_i`` [day]), the
    values ``y_i`` with weights ``1 / s_i^2`` are fitted by weighted least squares under

    - H0: ``y_i = a + c cos(2 pi tau_i) + d sin(2 pi tau_i) + e_i`` (the level and the daily
      thermal camber, ``tau`` the time of day; without ``periodic`` the level alone), and
    - H1(j): H0 ``+ b (t_i - t_j)_+``, a ramp from pass ``j`` on (at least :data:`GLR_BEFORE` passes
      of the window up to ``j``, :data:`GLR_AFTER` after it),

    each with the common scale of the errors unknown. The statistic of a start ``j`` is the
    ramp's F ratio ``F_j = (chi^2_0 - chi^2_1(j)) / (chi^2_1(j) / (m - p - 1))`` (``m`` passes in
    the window, ``p`` the terms of H0): for Gaussian errors and a known ``j`` it is ``F(1, m - p -
    1)``, whatever the error bars' scale (which only weights the passes against each other). The
    GLR over the unknown start is ``F_n = max_j F_j``, and an alarm is raised at the first pass
    with ``F_n`` above the threshold (:func:`glr_threshold`). The fit is by running sums over the
    passes after each ``j``, ``O(m)`` per pass.

    With ``clip``, each pass's departure from the H0 fit over all the passes given, in units of its
    ``s_i``, is first pulled in to ``clip`` times their robust standard deviation (1.4826 times the
    median absolute departure; winsorized): with as few as :data:`GLR_AFTER` passes after a start,
    one pass 3.3 standard deviations off (a settlement point beside a joint of a 0.2 mm step on the
    line-survey bench, in two surveys) would otherwise raise a ramp. A slow ramp's departures stay
    within it until long after the alarm. Under Gaussian errors it lowers the rate of first alarms
    to 0.8-0.85 of the unclipped statistic's (3,000 null histories of 60 days at 4 passes a day, F
    above 13.45 and above 20): the thresholds, simulated without it, are slightly conservative.

    For a ramp of slope ``b`` over ``k`` passes a day with errors of standard deviation
    ``sigma``, ``F`` at the true start grows as the noncentrality ``lambda = (b / sigma)^2 S``,
    ``S = sum (t_i - t_j)_+^2 - (sum (t_i - t_j)_+)^2 / m`` (the ramp regressor's part the level
    does not absorb): with ``n_0`` passes before the start and ``d`` days after it,
    ``S ~ k d^3 / 3 - (k d^2 / 2)^2 / (n_0 + k d)``.

    Parameters
    ----------
    t : array_like, shape (n,), [s]
        In increasing order.
    y, s : array_like, shape (n,)
        The values and their standard deviations (relative weights; any common scale).
    periodic : bool
        Hold the daily periodic terms in both hypotheses.
    threshold : float, optional
        On ``F_n``; default :func:`glr_threshold` of ``arl`` and ``per_day``.
    arl : float
        The in-control average run length [passes] the default threshold is set for: a false
        alarm rate of ``1 / arl`` per pass, ``per_day / arl`` per day.
    per_day : float, optional
        Passes a day the default threshold is set for; default the passes given over the days
        they fall on.
    window : float, [day]
    clip : float or None
        Robust standard deviations a pass's departure is winsorized to; None: none.

    Returns
    -------
    Glr
    """
    t = np.asarray(t, dtype=float) / DAY
    y = np.asarray(y, dtype=float)
    w = 1.0 / np.asarray(s, dtype=float) ** 2
    if clip is not None and t.size > 3:
        y = _winsorized(t, y, w, periodic, clip)
    if per_day is None:
        per_day = t.size / max(1, np.unique(np.floor(t)).size)
    h = glr_threshold(arl, per_day) if threshold is None else float(threshold)
    if t.size == 0:
        return Glr(-1, -1, 0, np.zeros(0), h)
    scale = float(np.max(np.abs(y - np.median(y)))) or 1.0
    stat, start, side = _glr_kernel(t, (y - np.median(y)) / scale, w / np.mean(w), periodic, float(window),
                                    GLR_BEFORE, GLR_AFTER)
    over = np.flatnonzero(stat > h)
    if over.size == 0:
        return Glr(-1, -1, 0, stat, h)
    a = int(over[0])
    return Glr(a, int(start[a]), int(side[a]), stat, h)


def _winsorized(t: np.ndarray, y: np.ndarray, w: np.ndarray, periodic: bool, clip: float) -> np.ndarray:
    """``y`` with its departures from the weighted no-change fit (a level, and with ``periodic`` the
    daily terms; ``t`` [day]) beyond ``clip`` robust standard deviations of the standardized
    departures pulled in to them (:func:`ramp_glr`)."""
    tau = t % 1.0
    A = np.column_stack([np.ones_like(t), np.cos(2 * np.pi * tau), np.sin(2 * np.pi * tau)] if periodic
                        else [np.ones_like(t)])
    r = np.sqrt(w)
    fit = A @ np.linalg.lstsq(A * r[:, None], y * r, rcond=None)[0]
    z = (y - fit) * r
    sigma = 1.4826 * float(np.median(np.abs(z)))
    if not sigma > 0:
        return y
    return fit + np.clip(z, -clip * sigma, clip * sigma) / r


def _null_times(rng, n: int, per_day: int) -> np.ndarray:
    """The pass times [day] of a null history (:func:`glr_null`): one uniform draw per pass."""
    k = np.arange(n) % per_day
    hours = 6.0 + 16.0 * (k + rng.uniform(size=n)) / per_day
    return np.arange(n) // per_day + hours / 24.0


def glr_null(series: int, days: int, *, per_day: int = 4, seed: int = 20260101, periodic: bool = True,
             window: float = GLR_WINDOW) -> np.ndarray:
    """The ramp GLR's statistic ``F_n`` on ``series`` null histories (module docstring).

    Each history is ``days`` days of ``per_day`` passes, the ``k``-th of a day at a uniformly random
    time within the ``k``-th of ``per_day`` equal parts of 06:00-22:00 (the example survey's
    schedule), its values independent standard normal (the statistic does not depend on the
    level, the camber or the errors' scale), drawn from ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    series, days, per_day : int
    seed : int
    periodic : bool
    window : float, [day]

    Returns
    -------
    ndarray, shape (series, days * per_day)
    """
    rng = np.random.default_rng(seed)
    n = days * per_day
    out = np.empty((series, n))
    for r in range(series):
        t = _null_times(rng, n, per_day)
        y = rng.normal(size=n)
        out[r] = _glr_kernel(t, y, np.ones(n), periodic, float(window), GLR_BEFORE, GLR_AFTER)[0]
    return out


def glr_calibrate(arl_days, *, per_day: int, series: int = 20000, days: int = 60, seed: int = 20260101,
                  grid: float = 0.05, periodic: bool = True,
                  window: float = GLR_WINDOW) -> tuple[dict[float, float], dict[float, int]]:
    """The ramp GLR's thresholds for false-alarm rates per item-day, at ``per_day`` passes a day.

    The histories of :func:`glr_null` (the same draws, one history at a time, so that memory does
    not grow with ``series``); for each ``A`` of ``arl_days`` the least threshold on a grid of
    ``grid`` for which the histories' first alarms per day observed until them (per pass,
    :func:`first_alarm_rate`, times ``per_day``) are at most ``1 / A``. Its cost grows as
    ``series days per_day^2``: at 12 passes a day about 10 ms of one core per history of 60 days.

    Parameters
    ----------
    arl_days : sequence of float
        In-control average run lengths [days of one item].
    per_day, series, days, seed : int
    grid : float
        The thresholds' resolution on ``F_n``.
    periodic : bool
    window : float, [day]

    Returns
    -------
    (dict, dict)
        ``{A: threshold}``, and ``{A: count}`` the histories alarmed at each threshold (the
        rate's relative standard error is about ``1 / sqrt(count)``).
    """
    rng = np.random.default_rng(seed)
    n = days * per_day
    levels = np.arange(1.0, 200.0, grid)
    hits = np.zeros(levels.size)
    passes = np.zeros(levels.size)
    for _ in range(series):
        t = _null_times(rng, n, per_day)
        y = rng.normal(size=n)
        stat = _glr_kernel(t, y, np.ones(n), periodic, float(window), GLR_BEFORE, GLR_AFTER)[0]
        first = np.searchsorted(np.maximum.accumulate(stat), levels, side="right")   # first pass above
        hit = first < n
        hits += hit
        passes += np.where(hit, first + 1, n)
    per_day_rate = hits / passes * per_day
    thresholds, counts = {}, {}
    for a in arl_days:
        ok = np.flatnonzero(per_day_rate <= 1.0 / a)
        i = int(ok[0]) if ok.size else levels.size - 1
        thresholds[float(a)] = round(float(levels[i]), 10)
        counts[float(a)] = int(hits[i])
    return thresholds, counts


#: The ramp GLR's threshold on ``F_n`` (:func:`glr_threshold`) for each number of passes a day and
#: each in-control ARL [days of one item]: :func:`glr_calibrate` of 20,000 histories of 60 days
#: (the default ``seed``; at 48 passes a day 3,000), each threshold the least on a grid of 0.05 for
#: which the histories' first alarms per day observed until them are at most ``1 / ARL``. At 4
#: passes a day the ARLs of 250, 2,500 and 25,000 days are those of 10^3, 10^4 and 10^5 passes.
#: Up to 24 a day 4,132 to 4,382, 462 to 472 and 46 or 47 histories alarmed at the three: the last
#: threshold's rate is known to about 15 %, about 0.5 on ``F_n`` (28.2 to 29.95 over 1 to 24 a
#: day); at 48 a day 620, 70 and 7 (the last within about 1.3). At the two higher rates the
#: threshold grows with the passes a day (more starts tested a day), by 1 to 1.6 on ``F_n`` per
#: doubling from 8 a day on.
GLR_THRESHOLDS = {
    1: {250.0: 10.5, 2500.0: 18.75, 25000.0: 29.1},
    2: {250.0: 12.1, 2500.0: 19.3, 25000.0: 28.95},
    4: {250.0: 13.45, 2500.0: 20.25, 25000.0: 29.0},
    8: {250.0: 14.65, 2500.0: 20.75, 25000.0: 29.1},
    12: {250.0: 15.4, 2500.0: 21.2, 25000.0: 28.2},
    16: {250.0: 15.9, 2500.0: 21.6, 25000.0: 28.25},
    24: {250.0: 16.7, 2500.0: 22.25, 25000.0: 29.95},
    48: {250.0: 18.05, 2500.0: 23.85, 25000.0: 31.75},
}


def glr_threshold(arl: float, per_day: float = 4.0) -> float:
    """The ramp GLR's threshold on ``F_n`` for a false-alarm rate of ``1 / arl`` per pass at
    ``per_day`` passes a day (``per_day / arl`` per day).

    At each number of passes a day of :data:`GLR_THRESHOLDS`, log-linear in the ARL in days
    (``arl / per_day``) between its simulated points (outside them, extrapolated from the two
    nearest); between those numbers, linear in ``log(per_day)``; below the least and above the
    greatest (48 a day), the threshold of that one: not simulated there, and above 48 a day likely
    low (the threshold grows with the passes a day), so the rate there may exceed ``1 / arl``.

    Parameters
    ----------
    arl : float
        [passes], greater than 1.
    per_day : float
        Passes a day, positive.

    Returns
    -------
    float
    """
    if not arl > 1:
        raise ValueError(f"arl: expected more than 1 pass, got {arl!r}")
    if not per_day > 0:
        raise ValueError(f"per_day: expected a positive number of passes a day, got {per_day!r}")
    lx = math.log10(arl / per_day)

    def at(k: int) -> float:
        table = GLR_THRESHOLDS[k]
        keys = np.array(sorted(table))
        vals = np.array([table[a] for a in keys])
        x = np.log10(keys)
        i = int(np.clip(np.searchsorted(x, lx) - 1, 0, x.size - 2))
        return float(vals[i] + (vals[i + 1] - vals[i]) * (lx - x[i]) / (x[i + 1] - x[i]))

    ks = sorted(GLR_THRESHOLDS)
    if per_day <= ks[0]:
        return at(ks[0])
    if per_day >= ks[-1]:
        return at(ks[-1])
    j = int(np.searchsorted(ks, per_day)) - 1
    lo, hi = ks[j], ks[j + 1]
    u = (math.log(per_day) - math.log(lo)) / (math.log(hi) - math.log(lo))
    return (1 - u) * at(lo) + u * at(hi)


def first_alarm_rate(stat: np.ndarray, threshold: float) -> float:
    """The false-alarm rate per pass of simulated null histories: their first alarms above
    ``threshold`` per pass observed until them (a history without an alarm counts all its passes).

    Parameters
    ----------
    stat : ndarray, shape (n_series, n_passes)
        Each history's statistic after each pass (as :func:`ramp_glr`'s ``statistic``).
    threshold : float
        The alarm threshold on ``stat``.

    Returns
    -------
    float
        First alarms per pass [1 / pass].
    """
    over = stat > threshold
    hit = over.any(axis=1)
    first = np.where(hit, np.argmax(over, axis=1) + 1, stat.shape[1])
    return float(hit.sum() / first.sum())


def pass_factors(joints: pd.DataFrame, passes: pd.DataFrame, *, min_joints: int = 10,
                 significance: float = 10.0) -> pd.DataFrame:
    """Each pass's common factor ``1 + g_pr`` on each rail's joint steps (module docstring).

    Parameters
    ----------
    joints : DataFrame
        ``pass_id``, ``joint_id``, ``rail``, ``step``, ``step_std``.
    passes : DataFrame
        ``pass_id``, ``vehicle``.
    min_joints : int
        Fewest joints of a pass's rail that give its factor (else its vehicle's median on the rail).
    significance : float
        A joint counts where ``|s_rj|`` is at least this many of its passes' median ``step_std``.

    Returns
    -------
    DataFrame
        One row per pass and rail: ``pass_id``, ``rail``, ``factor`` (``1 + g_pr``),
        ``factor_std``, ``joints`` (how many joints gave it).
    """
    j = joints[joints["joint_id"] >= 0]
    ref = j.groupby(["joint_id", "rail"]).agg(ref=("step", "median"), sd=("step_std", "median")).reset_index()
    j = j.merge(ref, on=["joint_id", "rail"])
    j = j[np.abs(j["ref"]) >= significance * j["sd"].fillna(0.0)]
    j = j.assign(ratio=j["step"] / j["ref"] - 1.0, ratio_std=j["step_std"].fillna(j["sd"]) / np.abs(j["ref"]))
    rows = []
    for (pid, rail), g in j.groupby(["pass_id", "rail"]):
        f = fuse(g["ratio"].to_numpy(float), g["ratio_std"].to_numpy(float))
        rows.append((pid, rail, f.value, f.std, len(g)))
    per = pd.DataFrame(rows, columns=["pass_id", "rail", "g", "g_std", "joints"])
    return _factors(per, passes, sorted(set(joints["rail"])) or ["left", "right"], "joints", min_joints)


def _factors(per: pd.DataFrame, passes: pd.DataFrame, rails: list[str], count: str, least: int) -> pd.DataFrame:
    """Each pass's factor ``1 + g`` on each rail from ``per`` (``pass_id``, ``rail``, ``g``,
    ``g_std`` and the number ``count`` of items that gave it): a pass's rail with fewer than
    ``least`` items takes its vehicle's median ``g`` on the rail (and their standard deviation), 0
    where none."""
    out = passes[["pass_id", "vehicle"]].merge(pd.DataFrame({"rail": rails}), how="cross")
    out = out.merge(per, on=["pass_id", "rail"], how="left")
    out[count] = out[count].fillna(0).astype(int)
    ok = out[count] >= least
    by_vehicle = out[ok].groupby(["vehicle", "rail"])["g"]
    key = list(zip(out["vehicle"], out["rail"]))
    veh, vstd = by_vehicle.median().to_dict(), by_vehicle.std().to_dict()
    g = np.where(ok, out["g"], [veh.get(k, 0.0) for k in key])
    gs = np.where(ok, out["g_std"], [vstd.get(k, 0.0) for k in key])
    out["factor"] = 1.0 + np.nan_to_num(g.astype(float))
    out["factor_std"] = np.nan_to_num(gs.astype(float))
    return out[["pass_id", "rail", "factor", "factor_std", count]]


def profile_factors(segments: pd.DataFrame, passes: pd.DataFrame, *, band: str = FACTOR_BAND,
                    min_segments: int = 10) -> pd.DataFrame:
    """Each pass's common factor ``1 + h_pr`` on each rail's profile (module docstring).

    The robust fused mean over the pass's ``band`` segments on the rail of ``v_prs / v_rs - 1``
    (``v_rs`` each segment's median over passes), with the passes' own scatter as the error bars;
    a pass's rail with fewer than ``min_segments`` segments takes its vehicle's median on the rail
    (1 where none). A pass's profile is scaled by its own factor, not by its joint steps' (on the
    line-survey bench the two correlate at about -0.5 over the passes, and dividing the segments by
    the joints' factor raises the D1 values' error of a pass from 9 to 12 um RMS; by this factor it
    falls to 6 um).

    Parameters
    ----------
    segments : DataFrame
        ``pass_id``, ``segment_id``, ``rail``, ``band``, ``value``.
    passes : DataFrame
        ``pass_id``, ``vehicle``.
    band : str
    min_segments : int

    Returns
    -------
    DataFrame
        One row per pass and rail: ``pass_id``, ``rail``, ``factor``, ``factor_std``, ``segments``.
    """
    s = segments[segments["band"] == band]
    ref = s.groupby(["segment_id", "rail"])["value"].transform("median")
    ok = ref.to_numpy(float) > 0
    s = s[ok].assign(ratio=s["value"].to_numpy(float)[ok] / ref.to_numpy(float)[ok] - 1.0)
    rows = []
    for (pid, rail), g in s.groupby(["pass_id", "rail"]):
        f = fuse(g["ratio"].to_numpy(float), np.full(len(g), np.nan))
        rows.append((pid, rail, f.value, f.std, len(g)))
    per = pd.DataFrame(rows, columns=["pass_id", "rail", "g", "g_std", "segments"])
    return _factors(per, passes, ["left", "right"], "segments", min_segments)


def _item_state(t, day, y, s, pass_ids, *, window, reference, arl, k, periodic, t_now, deflate=False,
                systematic=0.0, detector="cusum", pooled=None, per_day=None):
    """One item's state (:func:`line_state`). ``deflate``: the error bars scaled to the passes'
    scatter (:func:`birge_ratio`); ``pooled``: the ratio they are scaled by first where the item has
    fewer than :data:`SCATTER_DOF` + 1 passes (its band's pooled Birge ratio); ``systematic``: added
    in quadrature to the state's standard deviation (:data:`SYSTEMATIC`); ``detector``:
    ``"cusum"`` or ``"glr"`` (:func:`ramp_glr`, its threshold for ``per_day`` passes a day)."""
    order = np.argsort(t)
    t, day, y, s, pass_ids = t[order], day[order], y[order], s[order], pass_ids[order]
    s = _fill_std(y, s)
    if pooled is not None and t.size <= SCATTER_DOF:
        s = s * pooled
    recent = t >= t_now - window * DAY
    if recent.sum() < 2:
        recent = np.zeros(t.size, dtype=bool)
        recent[-min(t.size, 2):] = True
    f = fuse(y[recent], s[recent], deflate=deflate)
    tr = trend(t[recent], y[recent], s[recent], periodic=periodic, deflate=deflate)
    nref = min(reference, t.size)
    f0 = fuse(y[:nref], s[:nref], deflate=deflate)
    periodic_part = np.zeros(t.size)
    if periodic and t.size >= 8:
        tall = trend(t, y, s, periodic=True)
        tau = (t % DAY) / DAY
        periodic_part = tall.coef[2] * np.cos(2 * np.pi * tau) + tall.coef[3] * np.sin(2 * np.pi * tau)
        f0 = fuse(y[:nref] - periodic_part[:nref], s[:nref], deflate=deflate)
    if detector == "glr":
        g = ramp_glr(t, y, s, periodic=periodic, arl=arl, per_day=per_day)
        change = g.alarm >= 0
        since, alarm_at, side = g.start, g.alarm, g.side
    else:
        z = self_starting_t(y - periodic_part, s)
        start = min(5, t.size)
        c = cusum(z[start:], k=k, arl=arl) if t.size > start else None
        change = c is not None and c.alarm >= 0
        since, alarm_at, side = (start + c.start, start + c.alarm, c.side) if change else (-1, -1, 0)
    significant = abs(tr.slope) > 3 * tr.slope_std if np.isfinite(tr.slope_std) else False
    value, value_std = (tr.level, tr.level_std) if significant else (f.value, f.std)
    return {
        "n_passes": int(t.size), "n_recent": int(recent.sum()), "value": value,
        "value_std": math.hypot(value_std, systematic), "fused": f.value, "fused_std": math.hypot(f.std, systematic),
        "slope": tr.slope, "slope_std": tr.slope_std,
        "camber": tr.amplitude, "first": f0.value, "first_std": f0.std,
        "change": bool(change), "change_side": int(side) if change else 0,
        "change_since_day": int(day[since]) if change else -1,
        "change_since_t": float(t[since]) if change else float("nan"),
        "change_alarm_t": float(t[alarm_at]) if change else float("nan"),
        "last_t": float(t[-1]), "passes": ",".join(pass_ids[recent]), "vanished": False,
    }


def _rails_mean(segments: pd.DataFrame, band: str) -> pd.DataFrame:
    """The rows of ``band`` replaced by the mean of the two rails' values of each pass and point
    (rail ``both``; the standard deviation ``sqrt(s_l^2 + s_r^2) / 2``), where a pass has both."""
    mine = segments["band"] == band
    if not mine.any():
        return segments
    rows = segments[mine]
    cols = ["pass_id", "segment_id"]
    left = rows[rows["rail"] == "left"]
    right = rows[rows["rail"] == "right"][[*cols, "value", "value_std"]]
    both = left.merge(right, on=cols, how="inner", suffixes=("", "_r"))
    both = both.assign(rail="both", value=0.5 * (both["value"] + both["value_r"]),
                       value_std=0.5 * np.hypot(both["value_std"], both["value_std_r"]))[segments.columns]
    return pd.concat([segments[~mine], both], ignore_index=True)


def _vanished(st: dict, seen: np.ndarray, span: tuple, chainage: float, floor: float) -> None:
    """Mark a joint's state gone (``vanished``, a change towards 0) where the last
    :data:`VANISH_PASSES` or more passes over it all missed it, after the passes before saw it at
    least :data:`VANISH_RATE` of the time with a step of at least two detection floors: its step
    is now below the floor (``value`` 0, ``value_std`` the floor), since the first pass that missed it.
    ``span``: each pass's first and last registered chainage, time and day, in time order."""
    lo, hi, t_all, day_all = span
    over = (lo + COVER_MARGIN <= chainage) & (hi - COVER_MARGIN >= chainage)
    t_over, day_over = t_all[over].astype(float), day_all[over]
    last = float(np.max(seen))
    after = t_over > last
    before = np.count_nonzero(t_over <= last)
    if (np.count_nonzero(after) < VANISH_PASSES or seen.size < VANISH_RATE * max(before, 1)
            or abs(st["fused"]) < 2.0 * floor):
        return
    first = int(np.argmax(after))
    st.update(vanished=True, change=True, change_side=-int(np.sign(st["fused"])), value=0.0, value_std=floor,
              change_since_day=int(day_over[first]), change_since_t=float(t_over[first]),
              change_alarm_t=float(t_over[first + VANISH_PASSES - 1]), slope=float("nan"),
              slope_std=float("nan"))


def line_state(store, line, *, window: float = 14.0, reference: int = 20, arl: float = 1e5, k: float = 0.5,
               correct_passes: bool = True, arl_days: float | None = None) -> pd.DataFrame:
    """The state of every joint and segment of the line (module docstring).

    Parameters
    ----------
    store : maglevsim.line.store.SurveyStore
    line : maglevsim.line.Line
    window : float, [day]
        The recent passes fused, and the trend's window.
    reference : int
        Passes that make the first state.
    arl : float
        The change detectors' in-control ARL [passes of one item] (the CUSUM's and the ramp GLR's):
        their false-alarm rate is ``1 / arl`` per pass of each joint, segment or settlement point,
        so ``k / arl`` per item-day at the line's ``k`` passes a day (the store's passes over the
        days they ran on; the ramp GLR's threshold is the one for ``k`` passes a day).
    k : float
        The CUSUM's reference value [standard deviations].
    correct_passes : bool
        Remove each pass's common factor on each rail: the joints' (:func:`pass_factors`) from the
        joint steps, the profile's (:func:`profile_factors`) from the segment values and the
        settlement points.
    arl_days : float, optional
        The in-control ARL in days of one item instead of ``arl``: the detectors' ARL in passes
        is ``arl_days k``, a false-alarm rate of ``1 / arl_days`` per item-day whatever the
        traffic.

    Returns
    -------
    DataFrame
        One row per joint or segment and rail: ``kind`` (``joint``/``segment``), ``item_id``,
        ``rail``, ``quantity`` (``joint_step`` or the band), ``chainage`` [m] (a segment's start),
        ``end`` [m], and the columns of the state: ``value``, ``value_std`` (the state at the last
        pass), ``fused``, ``fused_std``, ``slope``, ``slope_std`` [per day], ``camber``, ``first``,
        ``first_std``, ``change``, ``change_side``, ``change_since_day``, ``change_since_t`` [s],
        ``change_alarm_t`` [s], ``n_passes``, ``n_recent``, ``last_t`` [s], ``passes``,
        ``vanished`` (a joint the last passes over it no longer see: its step below the detection
        floor, a change towards 0; ``value`` 0 and ``value_std`` the floor).
    """
    passes = store.passes()
    joints = store.joints()
    segments = store.segments()
    rows = []
    if passes.empty:
        return pd.DataFrame(rows)
    t_now = float(passes["t"].max())
    per_day = len(passes) / max(1, passes["day"].nunique())
    if arl_days is not None:
        arl = arl_days * per_day
    factors = pass_factors(joints, passes) if correct_passes and len(joints) else None
    reg = line.joints if len(line.joints) else store.landmarks()
    where = {(int(a), b): float(c) for a, b, c in zip(reg["joint_id"], reg["rail"], reg["chainage"])}

    def per_rail(table):
        """Each row's pass-and-rail factor and its standard deviation (1 and 0 where none)."""
        if factors is None:
            return np.ones(len(table)), np.zeros(len(table))
        m = table[["pass_id", "rail"]].merge(factors[["pass_id", "rail", "factor", "factor_std"]],
                                             on=["pass_id", "rail"], how="left")
        return m["factor"].fillna(1.0).to_numpy(float), m["factor_std"].fillna(0.0).to_numpy(float)

    if len(joints):
        # each pass's registered span, and the detection floor: the smallest steps passes report
        span = joints.groupby("pass_id")["chainage"].agg(["min", "max"])
        span = span.join(passes.set_index("pass_id")[["t", "day"]], how="inner").sort_values("t")
        span = tuple(span[k].to_numpy() for k in ("min", "max", "t", "day"))
        floor = float(np.percentile(np.abs(joints["step"].to_numpy(float)), 1))
        f, fs = per_rail(joints)
        step = joints["step"].to_numpy(float) / f
        joints = joints.assign(step=step, step_std=np.hypot(joints["step_std"] / np.abs(f), step * fs))
        for (jid, rail), g in joints.groupby(["joint_id", "rail"], sort=True):
            st = _item_state(g["t"].to_numpy(float), g["day"].to_numpy(), g["step"].to_numpy(float),
                             g["step_std"].to_numpy(float), g["pass_id"].to_numpy(str), window=window,
                             reference=reference, arl=arl, k=k, periodic=False, t_now=t_now,
                             systematic=SYSTEMATIC["joint_step"])
            c = where.get((int(jid), rail), float(g["chainage"].median()))
            _vanished(st, g["t"].to_numpy(float), span, c, floor)
            rows.append({"kind": "joint", "item_id": int(jid), "rail": rail, "quantity": "joint_step",
                         "chainage": c, "end": c, **st})
    if len(segments):
        if correct_passes:
            pf = profile_factors(segments, passes)
            m = segments[["pass_id", "rail"]].merge(pf[["pass_id", "rail", "factor", "factor_std"]],
                                                    on=["pass_id", "rail"], how="left")
            f, fs = m["factor"].fillna(1.0).to_numpy(float), m["factor_std"].fillna(0.0).to_numpy(float)
        else:
            f, fs = np.ones(len(segments)), np.zeros(len(segments))
        value = segments["value"].to_numpy(float) / np.abs(f)
        segments = segments.assign(value=value, value_std=np.hypot(segments["value_std"] / np.abs(f), value * fs))
        segments = _rails_mean(segments, SETTLEMENT)
        # each band's Birge ratio pooled over its segments with enough passes, for those with few
        chi2 = {}
        for (band, sid, rail), g in segments.groupby(["band", "segment_id", "rail"], sort=True):
            y, sd = g["value"].to_numpy(float), _fill_std(g["value"].to_numpy(float), g["value_std"].to_numpy(float))
            if y.size > SCATTER_DOF:
                fg = fuse(y, sd, deflate=True)
                c = chi2.setdefault(band, [0.0, 0])
                c[0] += fg.birge ** 2 * (y.size - 1)
                c[1] += y.size - 1
        pooled = {b: max(BIRGE_FLOOR, math.sqrt(c / d)) for b, (c, d) in chi2.items() if d}
        for (band, sid, rail), g in segments.groupby(["band", "segment_id", "rail"], sort=True):
            point = band == SETTLEMENT
            st = _item_state(g["t"].to_numpy(float), g["day"].to_numpy(), g["value"].to_numpy(float),
                             g["value_std"].to_numpy(float), g["pass_id"].to_numpy(str), window=window,
                             reference=reference, arl=arl, k=k, periodic=band in ("D2", SETTLEMENT),
                             t_now=t_now, deflate=True, systematic=0.0 if point else SYSTEMATIC.get(band, 0.0),
                             detector="glr" if point else "cusum", pooled=pooled.get(band), per_day=per_day)
            rows.append({"kind": "segment", "item_id": int(sid), "rail": rail, "quantity": band,
                         "chainage": float(g["start"].iloc[0]), "end": float(g["end"].iloc[0]), **st})
    return pd.DataFrame(rows)
