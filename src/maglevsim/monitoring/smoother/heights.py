"""The joints' heights from each corner's kinematics: the gap plus the body's motion is the rail.

Whatever the vehicle, its magnets, amplifier and controller, a corner's effective gap is the rail
less the corner's displacement, ``g_k = h_k - z_k`` (docs/model.md: ``g = c + h``, ``c = -W q``),
and its accelerometer reads ``a_k = z_k''`` (eq. 18). So ``y_k = g_k + z_k`` with ``z_k`` the
acceleration integrated twice is the rail under corner k, whatever the loop did: no model of the
dynamics enters, only the sensors' gains. The smoother's steps (:mod:`.joints`) fit the
loop's response, which on a real vehicle is not the model's (the nonlinear magnet, the digital
controller, a mass off the design point); their heights carry that misfit (3 to 30 um on the
realistic bench). Here each joint's height is fitted again on ``y_k``, at the front and at the rear
corner of its rail, by generalized least squares over a window of ``window`` metres each side::

    y = P beta + H s(t - tau) + e,    e ~ N(0, C_rail + sigma_g^2 I + sigma_a^2 D D^T)

- ``s``: the unit step of eq. 19's cosine transition (``length``) at the speed, through the
  logger's anti-aliasing FIR where the record is anti-aliased; its start ``tau`` refined on a grid
  of ``1 / oversample`` of a sample within ``search`` samples of the smoother's.
- ``P``: a quadratic in time, the double integral's unknown start (position, velocity) and the
  accelerometer's bias.
- ``C_rail``: the rail's smooth part, a Gaussian process with the smoother's rail spectrum
  (:data:`.model.RAIL_SPECTRUM`, times ``rail_scale``; by default the level of
  :data:`RAIL_SCALES` whose fit has the highest restricted likelihood over all the record's
  windows, since the rail's short waves are the rail's own and the prior's level is no measurement
  of them): in space
  ``C(xi) = A_v Omega_c^2 pi / (2 (Omega_c^2 - Omega_r^2)) (exp(-Omega_r xi) / Omega_r - exp(-Omega_c xi) / Omega_c)``,
  the cosine transform of the one-sided spectrum. The spectrum's ``k^-4`` tail would have the rail
  carry waves down to the sensors' resolution; a rail may have none below a metre (the bench's
  rails stop at 1 m), and a prior that has them shares each step's height with waves that are not
  there. So the level is chosen together with the rail's shortest wavelength, of
  :data:`RAIL_SHORTEST` (a low-pass on the spectrum, :func:`rail_covariance`), by the same
  likelihood (on the realistic bench at 20 m/s the heights' noise-driven error is 0.7 um).
- ``D``: the double integration (cumulative trapezoids), so ``sigma_a^2 D D^T`` is the
  accelerometer's white noise in ``y``; ``sigma_g`` the gap's. ``z_k`` itself is integrated at 8 times
  the record's rate after band-limited interpolation: at the record's rate the trapezoid rule loses
  the accelerations' content near the logger's passband, which biased every height by +0.35 %.

The height's variance is the GLS one, scaled by the windows' reduced chi-square where above 1.
The front and rear windows see the same rail, so their rail parts are taken as fully correlated and
only the sensors' noise averages down. With a calibration, the gap gain's standard error adds
``(H sd_gain)^2``: the gains' common factor, which the calibration cannot determine
(:mod:`maglevsim.monitoring.calibration`), is the floor of every height. The joints' transients measure that factor
for the gaps against the accelerometers (:func:`gap_factor`), pooled and per corner; given the
priors the calibration holds both kinds' common factors to (``common_std``) and its shift of the
accelerometers' (``acceleration_gain``), the gaps are corrected by the pooled factor's expected
share plus each corner's deviation from it (shrunk by the corners' spread), the accelerations by
the rest of the pooled factor, so that gap and ``z`` agree on one scale, and the heights fitted
again.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.signal

from ...errors import InputError
from ...geometry import RAIL_CORNERS
from ...inputs import cosine_step
from .joints import through_chain
from .model import RAIL_SPECTRUM

__all__ = ["rail_covariance", "KinematicHeights", "kinematic_heights", "gap_factor", "RAIL_SCALES", "RAIL_SHORTEST",
           "Whitened"]

#: The rail levels (factors on :data:`.model.RAIL_SPECTRUM`'s) the fit chooses among.
RAIL_SCALES = (1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0)

#: The rail's shortest wavelengths [m] the fit chooses among (None: the spectrum as it is, down to
#: the sensors' resolution).
RAIL_SHORTEST = (None, 0.25, 0.5, 1.0, 2.0)


def rail_covariance(lag: np.ndarray, scale: float = 1.0, shortest: float | None = None) -> np.ndarray:
    """Covariance of the rail's profile at space lags ``lag`` (module docstring).

    With ``shortest``, the spectrum is the rail spectrum times the low-pass
    ``1 / (1 + (k / k_c)^8)``, ``k_c = 2 pi / shortest``: a rail with no waves much shorter than
    ``shortest``. Its covariance is the closed form less the cosine transform of the spectrum's
    part above the cut, ``S(k) (k / k_c)^8 / (1 + (k / k_c)^8)``, integrated numerically (trapezoids
    up to ``40 k_c``; that part is negligible at the lowest wavenumbers, where the closed form
    holds the spectrum's peak).

    Parameters
    ----------
    lag : ndarray, any shape, [m]
    scale : float
        Factor on the spectrum's level ``A_v``.
    shortest : float or None, [m], > 0
        The rail's shortest wavelength; None: the spectrum as it is.

    Returns
    -------
    ndarray, shape of ``lag``, [m^2]
    """
    A, Oc, Or = RAIL_SPECTRUM
    xi = np.abs(np.asarray(lag, dtype=float))
    k = scale * A * Oc**2 * math.pi / (2.0 * (Oc**2 - Or**2))
    full = k * (np.exp(-Or * xi) / Or - np.exp(-Oc * xi) / Oc)
    if shortest is None:
        return full
    kc = 2.0 * math.pi / float(shortest)
    w = np.linspace(0.0, 40.0 * kc, 20001)
    r = (w / kc) ** 8
    above = scale * A * Oc**2 / ((w**2 + Or**2) * (w**2 + Oc**2)) * r / (1.0 + r)
    weights = np.full(w.size, w[1] - w[0])
    weights[[0, -1]] *= 0.5
    lags, where = np.unique(xi, return_inverse=True)
    return full - _cosine_sums(lags, w, above * weights)[where].reshape(xi.shape)


def _cosine_sums(lags: np.ndarray, w: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``sum_j a_j cos(lags_i w_j)`` for every lag (increasing, >= 0).

    Lags on a grid from zero, ``lags_m = m s`` (a window's samples), by the angles' sum: with ``m =
    q B + r``, ``cos(m s w) = Re(exp(i q B s w) exp(i r s w))``, one complex matrix product of ``B ~
    sqrt(m_max)`` rows by ``B``, the rows the powers of ``exp(i s w)`` and ``exp(i B s w)`` (at most
    ``B`` products each: equal to the direct sum to rounding) instead of ``m_max`` rows of cosines.
    """
    M = lags.size
    if M > 16 and lags[0] == 0.0 and np.array_equal(lags, lags[1] * np.arange(M)):
        B = int(math.ceil(math.sqrt(M)))
        Q = -(-M // B)
        s = float(lags[1])

        def powers(z, n):
            out = np.empty((n, z.size), dtype=complex)
            out[0] = 1.0
            if n > 1:
                out[1:] = np.cumprod(np.broadcast_to(z, (n - 1, z.size)), axis=0)
            return out

        outer = powers(np.exp(1j * (s * B) * w), Q) * a
        inner = powers(np.exp(1j * s * w), B)
        return (outer @ inner.T).real.ravel()[:M]
    return np.cos(np.outer(lags, w)) @ a


#: Samples beyond each end of a window that the band-limited upsampling of the accelerations reads,
#: and its factor: the trapezoid rule at the record's rate loses the accelerations' content near its
#: passband (at 0.4 of the rate its gain is 0.41), which biased the heights by 0.35 %.
_PAD, _UP = 20, 8


def _integrated(a: np.ndarray, lo, n: int, dt: float) -> np.ndarray:
    """``a`` integrated twice over the ``n`` samples from ``lo`` (from zero at ``lo``), at ``_UP``
    times the rate after band-limited interpolation (``scipy.signal.resample_poly``), read at the
    record's samples: shape (n,); ``lo`` a sequence of starts, every window at once, shape (n, len(lo)).

    The interpolation, the two cumulative trapezoids and the reading are linear and the same for
    every window: one matrix (:func:`_integration_operator`) applied to the window's samples and
    ``_PAD`` beyond each end (equal to the steps applied one after the other to rounding)."""
    many = np.ndim(lo) > 0
    starts = np.atleast_1d(lo)
    seg = np.stack([a[s - _PAD:s + n + _PAD] for s in starts], axis=1)
    out = _integration_operator(n, float(dt)) @ seg
    return out if many else out[:, 0]


@functools.lru_cache(maxsize=8)
def _integration_operator(n: int, dt: float) -> np.ndarray:
    """The matrix of :func:`_integrated` for windows of ``n`` samples, shape (n, n + 2 _PAD): each
    unit sample of the padded window upsampled ``_UP`` times (``scipy.signal.resample_poly``, its
    default FIR), integrated twice by cumulative trapezoids from zero at the window's
    first sample, and read at the record's samples."""
    width = n + 2 * _PAD
    af = scipy.signal.resample_poly(np.eye(width), _UP, 1, axis=0)[_PAD * _UP:(n - 1 + _PAD) * _UP + 1]
    dtf = dt / _UP
    zero = np.zeros((1, width))
    vel = np.concatenate([zero, np.cumsum(0.5 * (af[1:] + af[:-1]) * dtf, axis=0)])
    out = np.ascontiguousarray(np.concatenate([zero, np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dtf, axis=0)])[::_UP])
    out.setflags(write=False)
    return out


def _double_integral(n: int, dt: float) -> np.ndarray:
    """The matrix of two cumulative trapezoids from the first sample, shape (n, n)."""
    T = np.tril(np.full((n, n), dt))
    T[:, 0] -= 0.5 * dt
    T -= np.diag(np.full(n, 0.5 * dt))
    T[0, :] = 0.0
    return T @ T


@dataclass(frozen=True, eq=False)
class _Whitening:
    """A window's covariance ``C`` factored, and the quadratic in time whitened: what every step
    shape of one rail level shares (the shapes differ with the acquisition chain, not ``C``)."""

    L: np.ndarray            # Cholesky factor of C (lower)
    Q: np.ndarray            # orthonormal basis of the whitened quadratic
    logdet: float            # log det C + log det of the whitened quadratic's normal matrix
    C_rail: np.ndarray       # the rail's part of C

    def whiten(self, y: np.ndarray) -> np.ndarray:
        """``y`` (n or (n, k)) whitened, the quadratic projected out."""
        yw = scipy.linalg.solve_triangular(self.L, y, lower=True)
        yw -= self.Q @ (self.Q.T @ yw)
        return yw


@dataclass(frozen=True, eq=False)
class _Window:
    """One window length's whitened regressors, for every candidate start of the step."""

    white: _Whitening
    shapes: np.ndarray       # (n_cand, n) whitened step shapes, the quadratic projected out
    norms: np.ndarray        # (n_cand,) their squared norms
    offsets: np.ndarray      # (n_cand,) step start minus the window's centre sample [samples]
    D: np.ndarray            # double integration

    @property
    def L(self) -> np.ndarray:
        return self.white.L

    @property
    def Q(self) -> np.ndarray:
        return self.white.Q

    @property
    def logdet(self) -> float:
        return self.white.logdet

    @functools.cached_property
    def rail_var(self) -> np.ndarray:
        """(n_cand,) the rail part of each estimate's variance, ``w C_rail w^T`` with the GLS weights
        ``w`` (``h = w y``); computed where asked (a fit that compares rail levels needs it for one)."""
        W = scipy.linalg.solve_triangular(self.L.T, (self.shapes / self.norms[:, None]).T, lower=False).T
        return np.einsum("ci,ij,cj->c", W, self.white.C_rail, W)


@dataclass(frozen=True, eq=False)
class _Shapes:
    """What a window of ``2 n_side + 1`` samples needs besides the covariance."""

    D: np.ndarray            # double integration
    DDt: np.ndarray          # D D^T
    P: np.ndarray            # the quadratic in time, (n, 3)
    S: np.ndarray            # (n_cand, n) the step's shapes, through the logger's FIR
    offsets: np.ndarray      # (n_cand,) step start minus the window's centre sample [samples]


@functools.lru_cache(maxsize=4)
def _integration(n_side: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A window's double integration ``D``, ``D D^T`` and the quadratic in time (shape (n, 3)):
    the same for every speed whose window has ``n_side`` samples a side (a slow record's pieces
    all have :func:`kinematic_heights`'s ``max_samples``)."""
    n = 2 * n_side + 1
    tt = (np.arange(n) - n_side) / n_side
    D = _double_integral(n, dt)
    out = (D, D @ D.T, np.column_stack([np.ones(n), tt, tt**2]))
    for a in out:
        a.setflags(write=False)
    return out


@functools.lru_cache(maxsize=4)               # a call uses two window lengths at most
def _shapes(n_side: int, dt: float, speed: float, length: float, anti_aliasing: bool, oversample: int,
            search: float, chain=None) -> _Shapes:
    n = 2 * n_side + 1
    k = np.arange(n) - n_side
    D, DDt, P = _integration(n_side, dt)
    # the step's shape on a fine grid, through the logger's FIR
    dtf = dt / oversample
    u = np.arange(-(n_side + 8) * oversample, (n_side + 8) * oversample + 1) * dtf
    fine = cosine_step(speed * u, 1.0, length)
    fine = through_chain(fine[:, None], dtf, dt, chain, anti_aliasing)[:, 0]
    reach = int(math.ceil(search + 1.0))
    offsets = np.arange(-reach * oversample, reach * oversample + 1) / oversample
    S = np.stack([np.interp(k - off, u / dt, fine) for off in offsets])
    out = _Shapes(D, DDt, P, S, offsets)
    for a in (out.D, out.DDt, out.P, out.S, out.offsets):
        a.setflags(write=False)             # shared by every call of the same window (the cache)
    return out


@functools.lru_cache(maxsize=8)               # a call uses each shortest wavelength in turn
def _unit_covariance(n_side: int, step: float, shortest: float | None) -> np.ndarray:
    """:func:`rail_covariance` at level 1 between the samples of a window, ``step`` [m] apart."""
    k = np.arange(2 * n_side + 1)
    out = rail_covariance(step * (k[:, None] - k[None, :]), 1.0, shortest)
    out.setflags(write=False)
    return out


def _whitening(shapes: _Shapes, sig_g: float, sig_a: float, C_rail: np.ndarray) -> _Whitening:
    """The covariance of a window of :func:`_shapes` (the rail's ``C_rail``, the gap's and the
    integrated acceleration's noise) factored, the quadratic whitened."""
    C = C_rail + sig_g**2 * np.eye(C_rail.shape[0]) + sig_a**2 * shapes.DDt
    L = scipy.linalg.cholesky(C, lower=True)
    Q, Rp = np.linalg.qr(scipy.linalg.solve_triangular(L, shapes.P, lower=True))
    logdet = 2.0 * float(np.sum(np.log(np.diag(L))) + np.sum(np.log(np.abs(np.diag(Rp)))))
    return _Whitening(L, Q, logdet, C_rail)


class Whitened:
    """The joints' looks whitened at each rail level, shared by the fits that read the same looks
    (the acquisition chain's, :func:`~.chain_fit.identify_chain`, and the heights',
    :func:`kinematic_heights`): a level's covariance and whitening depend on the window, the noise
    and the level alone (not on the chain or the step's candidates), so each is made once.

    Used for looks equal to those it was first given (:meth:`get` compares them); other looks start
    it afresh."""

    def __init__(self) -> None:
        self._Y: np.ndarray | None = None
        self._levels: dict = {}

    def get(self, key: tuple, Y: np.ndarray, shapes: _Shapes, sig_g: float, sig_a: float,
            C_rail: np.ndarray) -> tuple[_Whitening, np.ndarray]:
        """The ``(whitening, whitened looks)`` of a rail level for the looks' stack, made once
        (:func:`_whitening` of the window, the noise and the level's ``C_rail``).

        Parameters
        ----------
        key : tuple
            The level: ``(n_side, step, scale, shortest, noise_gap, noise_acceleration)``.
        Y : ndarray, shape (n, n_looks)
            The looks' stack (:func:`_stack`).
        shapes : _Shapes
            The window's step shapes (:func:`_shapes`).
        sig_g, sig_a : float
            The gaps' and accelerations' noise RMS [m, m/s^2].
        C_rail : ndarray, shape (n, n), [m^2]
            The level's rail covariance over the window. These last four are read the first time
            the level is asked for.

        Returns
        -------
        (_Whitening, ndarray of shape (n, n_looks))
        """
        if Y is not self._Y:
            if self._Y is None or self._Y.shape != Y.shape or not np.array_equal(self._Y, Y):
                self._levels = {}
            self._Y = Y
        if key not in self._levels:
            white = _whitening(shapes, sig_g, sig_a, C_rail)
            self._levels[key] = (white, white.whiten(Y))
        return self._levels[key]


def _window(shapes: _Shapes, sig_g: float, sig_a: float, C_rail: np.ndarray,
            white: _Whitening | None = None) -> _Window:
    """The window of :func:`_shapes`, the rail's covariance ``C_rail`` over it (``white``: its
    :func:`_whitening`, already made for another chain's shapes of the same window)."""
    white = white if white is not None else _whitening(shapes, sig_g, sig_a, C_rail)
    Sw = white.whiten(shapes.S.T).T
    norms = np.sum(Sw * Sw, axis=1)
    return _Window(white, Sw, norms, shapes.offsets, shapes.D)


def _lags(lag, n: int) -> np.ndarray:
    """``lag`` [s] (one for every joint, or one each) as one per joint."""
    return np.broadcast_to(np.asarray(lag, dtype=float), (n,))


def _looks(t: np.ndarray, gaps: dict, accelerations: dict, joints, lag, n_side: int) -> list:
    """Every usable window of ``2 n_side + 1`` samples: (joint, corner index, centre sample, the
    smoother's start less it [samples], ``y = gap + z``, the gap)."""
    dt = float(t[1] - t[0])
    lags = _lags(lag, len(joints))
    windows = []
    for j, (rail, tau) in enumerate(joints):
        for c, (corner, when) in enumerate(zip(RAIL_CORNERS[rail], (tau, tau + lags[j]))):
            if corner not in gaps or corner not in accelerations:
                continue
            m = int(round((when - t[0]) / dt))
            if m - n_side - _PAD < 0 or m + n_side + _PAD >= t.size:
                continue                              # the window leaves the record
            windows.append((j, c, m, (when - t[0]) / dt - m, corner))
    # each corner's windows integrated together, in blocks (their memory bounded)
    z = [None] * len(windows)
    n = 2 * n_side + 1
    for corner in {w[4] for w in windows}:
        mine = [i for i, w in enumerate(windows) if w[4] == corner]
        for b0 in range(0, len(mine), 256):
            block = mine[b0:b0 + 256]
            Z = _integrated(accelerations[corner], [windows[i][2] - n_side for i in block], n, dt)
            for k, i in enumerate(block):
                z[i] = Z[:, k]
    looks = []
    for (j, c, m, centre, corner), zk in zip(windows, z):
        g = gaps[corner][m - n_side:m + n_side + 1]
        y = g + zk
        if not np.all(np.isfinite(y)):
            continue                                  # a gap in the record
        looks.append((j, c, m, centre, y, g))
    return looks


def _stack(looks: list) -> np.ndarray:
    """The looks' ``y`` as the columns of one array, shape (n, n_looks)."""
    return np.column_stack([look[4] for look in looks])


def _fit(win: _Window, looks: list, search: float, Yw: np.ndarray | None = None,
         Y: np.ndarray | None = None) -> tuple[Sequence, float]:
    """Each look's step: (joint, corner index, centre, candidate, height, residual), and the
    restricted log-likelihood of them all (``Yw``: the looks already whitened by ``win.white``; ``Y``:
    the looks' :func:`_stack`, shared by the fits of every rail level)."""
    if not looks:
        return [], 0.0
    if Yw is None:
        Yw = win.white.whiten(_stack(looks) if Y is None else Y)
    proj = win.shapes @ Yw                                  # (candidates, looks)
    crit = proj**2 / win.norms[:, None]
    centres = np.array([look[3] for look in looks])
    crit[np.abs(win.offsets[:, None] - centres[None, :]) > search] = -np.inf
    best = np.argmax(crit, axis=0)
    cols = np.arange(len(looks))
    resid = np.sum(Yw * Yw, axis=0) - crit[best, cols]
    heights = proj[best, cols] / win.norms[best]
    # the restricted (REML) log-likelihood of the looks, the quadratic and the step fixed effects
    loglik = -0.5 * float(np.sum(win.logdet + np.log(win.norms[best]) + resid))
    return _Steps(looks, best, heights, resid), loglik


class _Steps(Sequence):
    """:func:`_fit`'s steps, a look's ``(joint, corner index, centre, candidate, height, residual)``,
    made into tuples where they are read (a fit that compares rail levels or chains reads the
    likelihood and the residuals alone)."""

    def __init__(self, looks: list, best: np.ndarray, heights: np.ndarray, resid: np.ndarray) -> None:
        self.looks, self.best, self.heights, self.resid = looks, best, heights, resid

    @functools.cached_property
    def _rows(self) -> list:
        return [(j, c, m, q, h, r) for (j, c, m, *_), q, h, r in
                zip(self.looks, self.best.tolist(), self.heights.tolist(), self.resid.tolist())]

    def __len__(self) -> int:
        return len(self.looks)

    def __getitem__(self, i):
        return self._rows[i]


def gap_factor(win: _Window, looks: list, steps: dict, corners: list, by_corner: bool = False) -> tuple:
    """The gaps' common gain factor against the accelerometers, from the joints' transients.

    With the gap read ``(1 + kappa)`` times too large, the rail under the corner reads
    ``y = gap + z = h + kappa gap``; after a step of height ``H`` the gap is ``H (s - b)``, ``b``
    the body's displacement at the corner per unit step, so
    ``y = (1 + kappa) H s - kappa H b + rail + noise``. Fitted with the step and ``b`` as
    regressors (the quadratic and the rail's covariance as in :func:`kinematic_heights`), each
    look gives ``-kappa H`` with its GLS variance; they are pooled by inverse variance.

    ``b`` is not the model's (the vehicle is not the one told: on the realistic bench the model's
    response made ``kappa`` 30 % too large at 20 m/s) but the record's: the body's displacement
    ``z = y - gap`` of the corner's other joints, each aligned on its step and weighted by its
    height (``b = sum H_i z_i / sum H_i^2``). The look's own ``z`` is left out of its ``b``, so the
    regressor carries none of the look's own noise and rail (the measured gap as the regressor
    did: its short waves are the rail's, and ``kappa`` came out 0.6-0.9 % high).

    Parameters
    ----------
    win : _Window
    looks : list
        :func:`_looks` of the window.
    steps : dict (joint, corner index) -> (candidate, height)
        Each look's step, from the heights' fit.
    corners : list of int
        Each look's corner.
    by_corner : bool
        Also return each corner's own factor, its looks pooled alone.

    Returns
    -------
    kappa, std : float, [1]
        NaN where no corner has three joints besides the one fitted.
    per_corner : dict corner -> (kappa, std), only with ``by_corner``
        The corners with three joints besides each one fitted.
    """
    n = looks[0][4].size if looks else 0
    grid = np.arange(n, dtype=float)
    use = [(look, steps[look[:2]]) for look in looks if look[:2] in steps]
    corners = np.array([k for look, k in zip(looks, corners) if look[:2] in steps])
    hs = np.array([h for _, (_, h) in use])
    zal = np.array([np.interp(grid + win.offsets[q], grid, look[4] - look[5]) for look, (q, _) in use])
    # per corner, the height-weighted sum of the aligned displacements; a look's template is that
    # less its own
    total = {k: (hs[corners == k] @ zal[corners == k], float(hs[corners == k] @ hs[corners == k]),
                 int(np.sum(corners == k))) for k in set(corners.tolist())}
    num, den = {}, {}
    chis = []
    for i, ((j, c, m, centre, y, g), (q, h)) in enumerate(use):
        k = int(corners[i])
        zsum, hsum, count = total[k]
        if count - 1 < 3:
            continue
        b = np.interp(grid - win.offsets[q], grid, (zsum - h * zal[i]) / (hsum - h * h))
        bw = win.white.whiten(b)
        yw = win.white.whiten(y)
        sw = win.shapes[q]
        normal = np.array([[sw @ sw, sw @ bw], [sw @ bw, bw @ bw]])
        inv = np.linalg.inv(normal)
        beta = inv @ np.array([sw @ yw, bw @ yw])
        chis.append(float(yw @ yw - beta @ (normal @ beta)) / (n - 5))
        num[k] = num.get(k, 0.0) - beta[1] * h / inv[1, 1]
        den[k] = den.get(k, 0.0) + h * h / inv[1, 1]
    inflate = max(1.0, float(np.mean(chis))) if chis else 1.0
    total_den = sum(den.values())
    if not total_den > 0:
        return (math.nan, math.nan, {}) if by_corner else (math.nan, math.nan)
    pooled = (sum(num.values()) / total_den, math.sqrt(inflate / total_den))
    if not by_corner:
        return pooled
    return pooled + ({k: (num[k] / den[k], math.sqrt(inflate / den[k])) for k in sorted(den)},)


@dataclass(frozen=True)
class KinematicHeights:
    """Heights from the corners' kinematics, per joint (NaN where no corner could be used).

    Parameters
    ----------
    heights, stds : ndarray, shape (n_joints,), [m]
    starts : ndarray, shape (n_joints,), [s]
        When the front magnet met each step (the front window's refined start; the smoother's
        where only the rear corner was used).
    chi2 : float
        The windows' pooled reduced chi-square (the stds are scaled by its root where above 1).
    used : ndarray of int, shape (n_joints,)
        Corners used per joint (0, 1 or 2).
    rail_scale : float
        The rail spectrum's level the fit used (``"auto"``: the one of highest likelihood).
    rail_shortest : float or None, [m]
        The rail's shortest wavelength the fit used (None: none).
    gap_factor, gap_factor_std : float, [1]
        The gaps' common gain factor against the accelerometers as the joints measured it
        (:func:`gap_factor`; NaN where not measured), and its standard error.
    gap_correction, gap_correction_std : float, [1]
        The gaps' common correction (the expected share of ``gap_factor``; 0 where none), and the
        common factor's standard error after it (NaN where none).
    corner_factors : dict corner -> (float, float), [1]
        Each corner's gap factor against its own accelerometer, and its standard error
        (:func:`gap_factor` per corner; empty where not measured).
    corner_corrections : dict corner -> float, [1]
        What each corner's gap was divided by, less 1: the common correction plus the corner's
        deviation from the pooled factor, shrunk (empty where none).
    acceleration_correction : float, [1]
        What the accelerations were divided by, less 1: the common correction less the pooled
        factor (0 where none).
    """

    heights: np.ndarray
    stds: np.ndarray
    starts: np.ndarray
    chi2: float
    used: np.ndarray
    rail_scale: float = 1.0
    gap_factor: float = math.nan
    gap_factor_std: float = math.nan
    gap_correction: float = 0.0
    gap_correction_std: float = math.nan
    rail_shortest: float | None = None
    corner_factors: dict = field(default_factory=dict)
    corner_corrections: dict = field(default_factory=dict)
    acceleration_correction: float = 0.0


def kinematic_heights(t: np.ndarray, gaps: dict, accelerations: dict, joints, speed: float, lag, *,
                      noise_gap: float, noise_acceleration: float, window: float = 0.6, max_samples: int = 200,
                      rail_scale: float | str = "auto", rail_shortest: float | str | None = "auto",
                      length: float = 0.02, anti_aliasing: bool = True,
                      oversample: int = 8, search: float = 1.5, gain_std: dict | None = None,
                      common_std: tuple[float, float] | None = None, acceleration_gain: float = 0.0,
                      factor_window: float = 0.05, chain=None, whitened: Whitened | None = None) -> KinematicHeights:
    """Each joint's height from ``gap + double-integrated acceleration`` at its rail's corners.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
        Evenly sampled times of the record.
    gaps, accelerations : dict corner (1..4) -> ndarray, shape (N,), [m], [m/s^2]
        The gain-corrected channels; a corner missing from either is not used.
    joints : sequence of (rail, start)
        Each joint's rail and when the front magnet met it [s].
    speed : float, [m/s]
        The speed the step's shape and the rail's covariance are taken at.
    lag : float or ndarray, shape (n_joints,), [s]
        When the rear magnet meets a step after the front one (``l_v / v`` at a constant speed), for
        every joint or for each.
    noise_gap, noise_acceleration : float, [m], [m/s^2]
        White noise RMS per sample of a gap and an acceleration channel.
    window : float, [m]
        Half the window, in the track coordinate.
    max_samples : int
        At most this many samples each side of a joint (a slow record's window is cut to it).
    rail_scale : float or "auto"
        Factor on the rail spectrum's level; ``"auto"``: the one of :data:`RAIL_SCALES` whose fit
        has the highest restricted likelihood over all the windows (the rail's own short-wave
        level, read off the record).
    rail_shortest : float, None or "auto", [m]
        The rail's shortest wavelength (:func:`rail_covariance`); None: none, the spectrum as it
        is; ``"auto"``: the one of :data:`RAIL_SHORTEST` chosen with the level, by the same
        likelihood. A rail without short waves is then not taken to have them: the step's height is
        not shared with short waves that are not there.
    length : float, [m]
        The joints' transition length (eq. 19).
    anti_aliasing : bool
        The record is from an anti-aliased logger (the step shape passes its FIR).
    oversample : int
        Candidate starts per sample.
    search : float
        Candidate starts within this many samples of the given one.
    gain_std : dict corner -> float, [1], optional
        The standard error of each gap gain (a calibration's): adds ``(height x sd)^2``.
    common_std : (float, float), [1], optional
        The standard errors of the gaps' and of the accelerometers' common gain factors (a
        calibration's). Given, the gaps' factor against the accelerometers is measured on the
        joints' transients (:func:`gap_factor`), pooled (``kappa``) and per corner (``kappa_k``),
        and the record corrected:

        - the gaps' common correction is ``c = (kappa - a_c) sg^2 / (sg^2 + sa^2 + sd_kappa^2)``,
          the gaps' factor's expectation given the measured difference of the two kinds, ``a_c``
          the ``acceleration_gain`` the accelerations were already divided by; its standard error
          then replaces ``gain_std``'s;
        - each corner's gap is divided by ``1 + c + v_k (kappa_k - kappa)``, with
          ``v_k = s^2 / (s^2 + sd_k^2)`` and ``s^2`` the corners' deviations' variance less their
          noise's (zero with one corner). The corner's differences are put on its gap: after the
          calibration the accelerometers' relative gains are the better known (the rigid body's
          relation fixes them: 0.04-0.09 % on the realistic bench, the gaps' 0.2 %);
        - the accelerations are divided by ``1 + c - kappa``: gap and ``z`` then agree on one scale.
          Corrected on the gaps alone, the body's displacement in the window weighed the two
          kinds' errors differently (on the realistic bench 1.2 and -0.2 times the heights at
          20 m/s).
    acceleration_gain : float, [1]
        The log of the common gain the accelerations were divided by (a calibration's mean over
        the corners), undone in the common correction: with ``common_std`` the priors of both
        kinds' common factors, the split of the measured difference is the priors', whatever the
        calibration did to the accelerometers' common (it is fixed only through the force law's
        scale).
    factor_window : float, [s]
        Half the window of :func:`gap_factor`, in time: the body's response to a step takes its
        time, whatever the speed.
    chain : maglevsim.acquisition.Chain, optional
        The record's acquisition chain: the step's shape passes it
        (:func:`~maglevsim.monitoring.smoother.joints.through_chain`); None: ``anti_aliasing``.
    whitened : Whitened, optional
        The looks' whitening at each rail level, shared with the chain's fit of the same looks.

    Returns
    -------
    KinematicHeights
    """
    if not (rail_shortest is None or rail_shortest == "auto"
            or (isinstance(rail_shortest, (int, float)) and not isinstance(rail_shortest, bool)
                and math.isfinite(rail_shortest) and rail_shortest > 0)):
        raise InputError(f"rail_shortest: expected a wavelength > 0 m, None or 'auto', got {rail_shortest!r}")
    dt = float(t[1] - t[0])
    n_side = int(min(max_samples, max(8, round(window / (speed * dt)))))
    n = 2 * n_side + 1
    # every usable window's signal, gap plus the acceleration integrated twice
    looks = _looks(t, gaps, accelerations, joints, lag, n_side)

    def window_of(scale, shortest, sides):
        return _window(_shapes(sides, dt, float(speed), float(length), bool(anti_aliasing), int(oversample),
                               float(search), chain),
                       noise_gap, noise_acceleration, scale * _unit_covariance(sides, float(speed * dt), shortest))

    scales = RAIL_SCALES if rail_scale == "auto" else (float(rail_scale),)
    shortests = RAIL_SHORTEST if rail_shortest == "auto" else (rail_shortest,)
    models = [(sc, sh) for sh in shortests for sc in scales]
    if len(models) > 1 and looks:
        Y = _stack(looks)
        whitened = whitened if whitened is not None else Whitened()
        shapes = _shapes(n_side, dt, float(speed), float(length), bool(anti_aliasing), int(oversample),
                         float(search), chain)
        fits = []
        for sc, sh in models:
            C_rail = sc * _unit_covariance(n_side, float(speed * dt), sh)
            white, Yw = whitened.get((n_side, float(speed * dt), sc, sh, noise_gap, noise_acceleration), Y,
                                     shapes, noise_gap, noise_acceleration, C_rail)
            w = _window(shapes, noise_gap, noise_acceleration, C_rail, white)
            fits.append((w,) + _fit(w, looks, search, Yw=Yw))
        best = int(np.argmax([f[2] for f in fits]))
        win, out, _ = fits[best]
    else:
        best = models.index((1.0, None)) if (1.0, None) in models else 0
        win = window_of(*models[best], n_side)
        out, _ = _fit(win, looks, search)
    scale, shortest = models[best]
    factor = factor_sd = math.nan
    correction, correction_sd = 0.0, math.nan
    per_corner, gap_corr, rel_var, acc_corr = {}, {}, {}, 0.0
    if common_std is not None and out:
        f_side = int(min(max_samples, max(8, round(factor_window / dt))))
        f_win = win if f_side == n_side else window_of(scale, shortest, f_side)
        f_looks = looks if f_side == n_side else _looks(t, gaps, accelerations, joints, lag, f_side)
        steps = {(j, c): (q, h) for j, c, m, q, h, _ in out}
        factor, factor_sd, per_corner = gap_factor(f_win, f_looks, steps,
                                                   [RAIL_CORNERS[joints[j][0]][c] for j, c, *_ in f_looks],
                                                   by_corner=True)
        if math.isfinite(factor):
            sg, sa = common_std
            total = sg**2 + sa**2 + factor_sd**2
            # the gaps against the accelerometers as logged: the calibration's common on these undone
            correction = (factor - acceleration_gain) * sg**2 / total
            correction_sd = math.sqrt(sg**2 * (sa**2 + factor_sd**2) / total)
            # each corner's gap against its own accelerometer: its deviation from the pooled factor,
            # shrunk by the corners' spread (their deviations' variance less their noise's: the
            # method of moments)
            dev = {k: kk - factor for k, (kk, _) in per_corner.items()}
            noise = {k: sd**2 for k, (_, sd) in per_corner.items()}
            spread = (max(0.0, float(sum(d**2 for d in dev.values()) / (len(dev) - 1) - np.mean(list(noise.values()))))
                      if len(dev) > 1 else 0.0)
            # a corner without a factor of its own (fewer than four joints) takes the common one
            shrink = {k: spread / (spread + noise[k]) if spread > 0 else 0.0 for k in dev}
            gap_corr = {k: correction + shrink.get(k, 0.0) * dev.get(k, 0.0) for k in gaps}
            rel_var = {k: shrink[k] * noise[k] for k in dev}
            # the accelerometers carry the rest of the difference: gap and z then agree on one scale,
            # whose error is the correction's (so that the body's displacement in the window does not
            # weigh the two kinds' errors differently)
            acc_corr = correction - factor
            looks = [(j, c, m, centre,
                      g / (1.0 + gap_corr[RAIL_CORNERS[joints[j][0]][c]]) + (y - g) / (1.0 + acc_corr),
                      g / (1.0 + gap_corr[RAIL_CORNERS[joints[j][0]][c]]))
                     for j, c, m, centre, y, g in looks]
            out, _ = _fit(win, looks, search)
    lags = _lags(lag, len(joints))
    est = np.full((len(joints), 2), np.nan)
    var = np.full((len(joints), 2, 2), np.nan)       # (rail part, noise part) per corner
    start = np.full((len(joints), 2), np.nan)
    chis = []
    for j, c, m, q, h, resid in out:
        est[j, c] = h
        var[j, c] = (win.rail_var[q], max(0.0, 1.0 / win.norms[q] - win.rail_var[q]))
        start[j, c] = t[0] + (m + win.offsets[q]) * dt - (lags[j] if c else 0.0)
        chis.append(resid / (n - 4))
    chi2 = float(np.mean(chis)) if chis else 1.0
    inflate = max(1.0, chi2)
    used = np.sum(np.isfinite(est), axis=1)
    heights = np.full(len(joints), np.nan)
    stds = np.full(len(joints), np.nan)
    starts = np.full(len(joints), np.nan)
    for j, (rail, tau) in enumerate(joints):
        ok = np.isfinite(est[j])
        if not ok.any():
            continue
        heights[j] = float(np.mean(est[j, ok]))
        # the rail part common to both windows, the sensors' noise independent
        v = np.mean(np.sqrt(var[j, ok, 0]))**2 + np.sum(var[j, ok, 1]) / ok.sum()**2
        v *= inflate
        if math.isfinite(correction_sd):
            rel = float(np.mean([rel_var.get(k, 0.0) for k, o in zip(RAIL_CORNERS[rail], ok) if o]))
            v += heights[j]**2 * (correction_sd**2 + rel)
        elif gain_std:
            sds = [gain_std[k] for k, o in zip(RAIL_CORNERS[rail], ok) if o and k in gain_std]
            if sds:
                v += (heights[j] * float(np.mean(sds)))**2
        stds[j] = math.sqrt(v)
        starts[j] = start[j, 0] if ok[0] else tau
    return KinematicHeights(heights, stds, starts, chi2, used, scale, factor, factor_sd, correction, correction_sd,
                            shortest, per_corner, gap_corr, acc_corr)
