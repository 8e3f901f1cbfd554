"""The steady-state Kalman filter and fixed-interval smoother of a time-invariant model.

For ``x[k+1] = F x[k] + w``, ``y[k] = H x[k] + v`` (``w ~ N(0, Q)``, ``v ~ N(0, diag R)``), the
a-priori covariance ``P`` solves the discrete algebraic Riccati equation (``scipy.linalg.
solve_discrete_are(F^T, H^T, Q, R)``), the gain is ``K = P H^T S^-1`` with ``S = H P H^T + R``,
and the predictor runs (one matrix-vector product a step; compiled with numba)::

    e[k]   = y[k] - H x-[k]                         innovation, white with covariance S
    x-[k+1] = F x-[k] + F K e[k]

The smoother is the Bryson-Frazier (adjoint) form of the Rauch-Tung-Striebel smoother, which
needs only the innovations (so an hour of record does not store every state)::

    lam[k] = H^T S^-1 e[k] + Phi^T lam[k+1],   Phi = F (I - K H),   lam[N] = 0
    xs[k]  = x-[k] + P lam[k]

A record whose speed changes is filtered with the gains *scheduled*: the record cut into
segments, each with the steady gains of the model at its speed, the state carried from one to
the next in physical units (the models' states are the same, scaled differently:
:func:`predict_scheduled`, :func:`smooth_scheduled`); within a segment the filter is the steady
one, at a seam it keeps what it knew.

Its steady-state covariance is ``Ps = P - P L P`` with ``L = H^T S^-1 H + Phi^T L Phi`` (a discrete
Lyapunov equation). Near the record's ends the gains are those of the middle (the smoother's
transient is not modelled; the estimator trims it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..._jit import njit
from ..._pieces import Progress, pieces

__all__ = ["SteadyGains", "dare", "steady_gains", "predict", "smooth_rows", "smoothed_covariance",
           "predict_scheduled", "smooth_scheduled", "innovation_chi2"]


@dataclass(frozen=True, eq=False)
class SteadyGains:
    """The steady state of the filter and the smoother.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        A-priori error covariance.
    K : ndarray, shape (n, n_y)
        Filter gain.
    S : ndarray, shape (n_y, n_y)
        Innovation covariance.
    Phi : ndarray, shape (n, n)
        ``F (I - K H)``, the predictor's transition.
    FK : ndarray, shape (n, n_y)
        ``F K``.
    HS : ndarray, shape (n, n_y)
        ``H^T S^-1``.
    """

    P: np.ndarray
    K: np.ndarray
    S: np.ndarray
    Phi: np.ndarray
    FK: np.ndarray
    HS: np.ndarray


def dare(F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray, *, tol: float = 1e-13,
         max_iter: int = 200) -> np.ndarray:
    """The filter's Riccati equation ``P = F P (I + H^T R^-1 H P)^-1 F^T + Q`` by doubling.

    Structured doubling (SDA): ``A0 = F^T``, ``G0 = H^T R^-1 H``, ``X0 = Q``, then
    ``W = I + G X``, ``A' = A W^-1 A``, ``G' = G + A W^-1 G A^T``, ``X' = X + A^T X W^-1 A``; ``X -> P``.

    Parameters
    ----------
    F : ndarray, shape (n, n)
    H : ndarray, shape (n_y, n)
    Q : ndarray, shape (n, n)
    R : ndarray, shape (n_y, n_y)
    tol : float
        Relative change of ``X`` at which to stop.
    max_iter : int

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric, positive semi-definite.

    Raises
    ------
    numpy.linalg.LinAlgError
        No convergence (the model is not detectable).
    """
    n = F.shape[0]
    A = F.T.copy()
    G = H.T @ np.linalg.solve(R, H)
    X = Q.copy()
    I = np.eye(n)
    last = np.inf
    for _ in range(max_iter):
        W = I + G @ X
        WA = np.linalg.solve(W, A)
        WG = np.linalg.solve(W, G)
        X_new = X + A.T @ X @ WA
        G = G + A @ WG @ A.T
        A = A @ WA
        X_new = 0.5 * (X_new + X_new.T)
        G = 0.5 * (G + G.T)
        change, scale = np.max(np.abs(X_new - X)), max(1.0, np.max(np.abs(X_new)))
        if change <= tol * scale:
            return X_new
        # converged to the rounding floor: A_k -> 0 quadratically, then X changes only by the
        # rounding of the products (above tol for an ill-conditioned W), and no longer shrinks
        if np.max(np.abs(A)) <= 1e-12 or (change <= 1e-8 * scale and change >= 0.5 * last):
            return X_new
        last = change
        X = X_new
    raise np.linalg.LinAlgError("the Riccati equation did not converge: the model is not detectable")


def steady_gains(F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> SteadyGains:
    """Solve the Riccati equation once (module docstring).

    Parameters
    ----------
    F : ndarray, shape (n, n)
    H : ndarray, shape (n_y, n)
    Q : ndarray, shape (n, n)
    R : ndarray, shape (n_y,) or (n_y, n_y)
        Measurement noise variances (a vector: independent channels).

    Returns
    -------
    SteadyGains
    """
    R = np.diag(R) if np.ndim(R) == 1 else np.asarray(R)
    P = dare(F, H, Q, R)
    S = H @ P @ H.T + R
    S = 0.5 * (S + S.T)
    K = np.linalg.solve(S, H @ P).T
    Phi = F @ (np.eye(F.shape[0]) - K @ H)
    HS = np.linalg.solve(S, H).T
    if np.max(np.abs(np.linalg.eigvals(Phi))) >= 1.0:
        raise np.linalg.LinAlgError("the steady-state predictor is not stable: the Riccati solution is inaccurate "
                                    "(noise levels too small for the model's precision?)")
    return SteadyGains(P, K, S, Phi, F @ K, HS)


@njit(cache=True)
def _accumulate(b, M, v, first):
    """``b[i] (+)= sum_j M[j, i] v[j]``, each ``b[i]``'s terms added one by one in the order of ``j``
    (from 0 where ``first``), four rows of ``M`` at a time: ``b`` is loaded and stored once per four
    terms, each element's sum the same as one term at a time."""
    n, m = b.size, M.shape[0]
    m4 = m - m % 4
    if first:
        for i in range(n):
            b[i] = 0.0
    for j in range(0, m4, 4):
        v0, v1, v2, v3 = v[j], v[j + 1], v[j + 2], v[j + 3]
        r0, r1, r2, r3 = M[j], M[j + 1], M[j + 2], M[j + 3]
        for i in range(n):
            b[i] = (((b[i] + r0[i] * v0) + r1[i] * v1) + r2[i] * v2) + r3[i] * v3
    for j in range(m4, m):
        vj = v[j]
        rj = M[j]
        for i in range(n):
            b[i] += rj[i] * vj


@njit(cache=True)
def _predict(PhiT, FKT, HT, y, rows, k0, k1, x, xn, e, xr):
    """Samples ``k0 .. k1 - 1`` of the predictor into ``e``, ``xr``; ``x`` (n,) carries ``x-[k0]``
    in and ``x-[k1]`` out (``xn`` scratch). The matrices are given transposed (``Phi^T``, ``(F K)^T``,
    ``H^T``): the inner loops run over a row of the result, contiguous (vectorized), each element's
    sum in the order of the matrix-vector product's own (:func:`_accumulate`)."""
    ny = y.shape[1]
    n = PhiT.shape[0]
    a, b = x, xn
    for k in range(k0, k1):
        ek, yk = e[k], y[k]
        for i in range(ny):
            ek[i] = yk[i]
        for j in range(n):
            aj = a[j]
            hj = HT[j]
            for i in range(ny):
                ek[i] -= hj[i] * aj
        for i in range(rows.size):
            xr[k, i] = a[rows[i]]
        _accumulate(b, PhiT, a, True)
        _accumulate(b, FKT, yk, False)
        a, b = b, a
    if (k1 - k0) % 2 == 1:
        x[:] = xn


@njit(cache=True)
def _adjoint(Phi, HST, ProwsT, e, xr, k0, k1, lam, ln, out):
    """Samples ``k1 - 1`` down to ``k0`` of the adjoint pass into ``out``; ``lam`` (n,) carries the
    adjoint state in and out (``ln`` scratch). The matrices are given transposed (``Phi`` for the
    product with ``Phi^T``, ``(H^T S^-1)^T``, ``P[rows]^T``), as :func:`_predict`'s."""
    n = Phi.shape[0]
    m = ProwsT.shape[1]
    a, b = lam, ln
    for k in range(k1 - 1, k0 - 1, -1):
        _accumulate(b, Phi, a, True)
        _accumulate(b, HST, e[k], False)
        a, b = b, a
        ok = out[k]
        for i in range(m):
            ok[i] = xr[k, i]
        for j in range(n):
            aj = a[j]
            pj = ProwsT[j]
            for i in range(m):
                ok[i] += pj[i] * aj
    if (k1 - k0) % 2 == 1:
        lam[:] = ln


def predict(gains: SteadyGains, H: np.ndarray, y: np.ndarray, rows, *, progress: Progress | None = None,
            chunk: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Run the steady-state predictor from ``x-[0] = 0``.

    The compiled loop runs in pieces of about :data:`maglevsim._pieces.PIECE_SECONDS` (the state
    carried between them: the result does not depend on the cuts), between which Ctrl-C is
    honoured and ``progress`` is called.

    Parameters
    ----------
    gains : SteadyGains
    H : ndarray, shape (n_y, n)
    y : ndarray, shape (N, n_y)
        The channels (in the model's units).
    rows : sequence of int
        The states kept.
    progress : callable ``progress(done, total)``, optional
        Called after every piece with the samples done and ``N``.
    chunk : int, optional
        Samples per piece, fixed (default: sized to the time a piece takes).

    Returns
    -------
    e : ndarray, shape (N, n_y)
        Innovations.
    x_rows : ndarray, shape (N, len(rows))
        The kept states of ``x-[k]``.
    """
    rows = np.asarray(rows, dtype=np.int64)
    PhiT, FKT, HT = (np.ascontiguousarray(a.T) for a in (gains.Phi, gains.FK, H))
    y = np.ascontiguousarray(y, dtype=float)
    N, n = y.shape[0], PhiT.shape[0]
    e, xr = np.empty((N, y.shape[1])), np.empty((N, rows.size))
    x, xn = np.zeros(n), np.zeros(n)
    for k0, k1 in pieces(N, first=4096, size=chunk):
        _predict(PhiT, FKT, HT, y, rows, k0, k1, x, xn, e, xr)
        if progress is not None:
            progress(k1, N)
    return e, xr


def smooth_rows(gains: SteadyGains, e: np.ndarray, x_rows: np.ndarray, rows, *, progress: Progress | None = None,
                chunk: int | None = None) -> np.ndarray:
    """The smoothed states ``rows`` from the predictor's innovations (module docstring).

    Runs backwards in pieces, as :func:`predict` runs forwards.

    Parameters
    ----------
    gains : SteadyGains
    e : ndarray, shape (N, n_y)
        Innovations of :func:`predict`.
    x_rows : ndarray, shape (N, len(rows))
        Its a-priori states ``rows``.
    rows : sequence of int
    progress : callable ``progress(done, total)``, optional
        Called after every piece with the samples done (from the end) and ``N``.
    chunk : int, optional
        Samples per piece, fixed (default: sized to the time a piece takes).

    Returns
    -------
    ndarray, shape (N, len(rows))
    """
    rows = np.asarray(rows, dtype=np.int64)
    Phi, HST, ProwsT = (np.ascontiguousarray(a) for a in (gains.Phi, gains.HS.T, gains.P[rows].T))
    e, xr = np.ascontiguousarray(e), np.ascontiguousarray(x_rows)
    N, n = e.shape[0], Phi.shape[0]
    out = np.empty_like(xr)
    lam, ln = np.zeros(n), np.zeros(n)
    for d0, d1 in pieces(N, first=4096, size=chunk):        # counted from the end
        _adjoint(Phi, HST, ProwsT, e, xr, N - d1, N - d0, lam, ln, out)
        if progress is not None:
            progress(d1, N)
    return out


def innovation_chi2(e: np.ndarray, s_inv: np.ndarray, block: int = 1 << 15) -> float:
    """The innovations' reduced chi-square: ``e[k] S^-1 e[k]^T`` averaged over the samples, over ``n_y``
    (1 where the model holds).

    Parameters
    ----------
    e : ndarray, shape (N, n_y)
        Innovations.
    s_inv : ndarray, shape (n_y, n_y)
        The inverse of their covariance ``S``.
    block : int
        Rows at a time.

    Returns
    -------
    float
    """
    # by blocks of rows: no array of the record's size besides the row sums (each row's the same numbers)
    rows = np.empty(e.shape[0])
    for k0 in range(0, e.shape[0], block):
        q = e[k0:k0 + block] @ s_inv
        q *= e[k0:k0 + block]
        rows[k0:k0 + block] = np.sum(q, axis=1)
    return float(np.mean(rows)) / e.shape[1]


def smoothed_covariance(gains: SteadyGains, H: np.ndarray) -> np.ndarray:
    """The smoother's steady-state error covariance ``Ps = P - P L P`` (module docstring).

    Parameters
    ----------
    gains : SteadyGains
    H : ndarray, shape (n_y, n)

    Returns
    -------
    ndarray, shape (n, n)
    """
    L = scipy.linalg.solve_discrete_lyapunov(gains.Phi.T, H.T @ gains.HS.T)
    Ps = gains.P - gains.P @ L @ gains.P
    return 0.5 * (Ps + Ps.T)


def predict_scheduled(segments, y: np.ndarray, rows) -> tuple[np.ndarray, np.ndarray]:
    """The predictor with its gains scheduled by segment (module docstring), from ``x-[0] = 0``.

    Parameters
    ----------
    segments : sequence of (k0, k1, gains, H, scale)
        Samples ``k0 .. k1 - 1`` (contiguous, in order, covering ``y``) run with the
        :class:`SteadyGains` ``gains`` of a model whose channels are ``H`` (n_y, n) and whose
        state is the physical one over ``scale`` (n,) (:class:`~.model.SmootherModel`'s
        ``state_scale``).
    y : ndarray, shape (N, n_y)
    rows : sequence of int

    Returns
    -------
    e : ndarray, shape (N, n_y)
        Innovations.
    x_rows : ndarray, shape (N, len(rows))
        The kept states of ``x-[k]``, each in its segment's scaling.
    """
    rows = np.asarray(rows, dtype=np.int64)
    y = np.ascontiguousarray(y, dtype=float)
    N = y.shape[0]
    n = segments[0][2].Phi.shape[0]
    e, xr = np.empty((N, y.shape[1])), np.empty((N, rows.size))
    x, xn = np.zeros(n), np.zeros(n)
    last = None
    for k0, k1, gains, H, scale in segments:
        if last is not None:
            x *= last / scale                          # the state, physical, in this segment's scaling
        PhiT, FKT, HT = (np.ascontiguousarray(a.T) for a in (gains.Phi, gains.FK, H))
        for a0, a1 in pieces(k1 - k0, first=4096):
            _predict(PhiT, FKT, HT, y, rows, k0 + a0, k0 + a1, x, xn, e, xr)
        last = scale
    return e, xr


def smooth_scheduled(segments, e: np.ndarray, x_rows: np.ndarray, rows) -> np.ndarray:
    """The smoothed states ``rows``, physical, with the gains scheduled as in :func:`predict_scheduled`.

    Parameters
    ----------
    segments : sequence of (k0, k1, gains, H, scale)
        As :func:`predict_scheduled`'s.
    e : ndarray, shape (N, n_y)
    x_rows : ndarray, shape (N, len(rows))
        :func:`predict_scheduled`'s.
    rows : sequence of int

    Returns
    -------
    ndarray, shape (N, len(rows))
        ``x_s[k, rows] * scale[rows]`` of each sample's segment.
    """
    rows = np.asarray(rows, dtype=np.int64)
    e, xr = np.ascontiguousarray(e), np.ascontiguousarray(x_rows)
    n = segments[0][2].Phi.shape[0]
    out = np.empty_like(xr)
    lam, ln = np.zeros(n), np.zeros(n)
    later = None
    for k0, k1, gains, H, scale in reversed(segments):
        if later is not None:
            lam *= scale / later                       # lam^T x is the same in either scaling
        Phi, HST, ProwsT = (np.ascontiguousarray(a) for a in (gains.Phi, gains.HS.T, gains.P[rows].T))
        for d0, d1 in pieces(k1 - k0, first=4096):
            _adjoint(Phi, HST, ProwsT, e, xr, k1 - d1, k1 - d0, lam, ln, out)
        out[k0:k1] *= scale[rows][None, :]
        later = scale
    return out
