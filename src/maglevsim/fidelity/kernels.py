"""Compiled inner loop of the fidelity models' exponential stepping (numba). Private: called by
:mod:`maglevsim.fidelity.stepping`.

The state is kept in complex modal coordinates ``xi`` (one mode of each complex-conjugate pair,
and the real modes), ``x = Re(Vh xi)``, so that the linear part ``x' = A x + B w`` advances by one
multiplier per mode over any length ``l``::

    xi(a + l) = exp(lam l) xi(a) + l p1(lam l) beta(a) + l^2 p2(lam l) beta'

    p1(z) = (e^z - 1) / z,   p2(z) = (e^z - 1 - z) / z^2

for a drive ``beta(a + r) = beta(a) + r beta'`` that is linear over the piece (the guideway
inputs on a first-order hold, the held command, and the remainder ``n`` interpolated linearly
over the step: ``beta = U (B_w w + B_u u + E n)``). That is exact for the linear model and, with
the remainder predicted by linear extrapolation and corrected once at the step's end (PECE), the
second-order exponential trapezoidal rule for ``n``.

The sampled models' events (a sample of the filter outputs at ``t0 + k T``, a command change at
``t0 + k T + tau``) cut the step into pieces whose exponentials are computed on the spot; steps
without an event use the multipliers precomputed for the regular sub-step ``h``.

Gap thresholds (contact, singularity) are checked at the end of every step; on a crossing the
loop returns with everything needed to replay the step to any point inside it
(:func:`replay_state`), so that the caller can locate the crossing and then resume or stop.
"""

from __future__ import annotations

import cmath

import numba
import numpy as np

__all__ = ["phi_functions", "run_steps", "replay_state", "local_values"]

#: Below this ``|lam l|`` the p-functions are summed as their Taylor series (no cancellation).
_SERIES = 0.5


@numba.njit(cache=True, nogil=True)
def _phi(z):
    """``(e^z, p1(z), p2(z))`` for a complex ``z``, accurate near 0."""
    if abs(z) < _SERIES:
        # p1 = sum z^k / (k+1)!, p2 = sum z^k / (k+2)!
        term1 = 1.0 + 0.0j
        term2 = 0.5 + 0.0j
        p1 = term1
        p2 = term2
        for k in range(1, 18):
            term1 = term1 * z / (k + 1)
            term2 = term2 * z / (k + 2)
            p1 += term1
            p2 += term2
        e = 1.0 + z * p1
        return e, p1, p2
    e = cmath.exp(z)
    p1 = (e - 1.0) / z
    p2 = (p1 - 1.0) / z
    return e, p1, p2


@numba.njit(cache=True)
def phi_functions(lam, length):
    """``(exp(lam l), l p1(lam l), l^2 p2(lam l))`` per mode, shape (nm,) each (complex)."""
    nm = lam.size
    mu = np.empty(nm, np.complex128)
    c1 = np.empty(nm, np.complex128)
    c2 = np.empty(nm, np.complex128)
    for q in range(nm):
        e, p1, p2 = _phi(lam[q] * length)
        mu[q] = e
        c1[q] = length * p1
        c2[q] = length * length * p2
    return mu, c1, c2


@numba.njit(cache=True, nogil=True)
def _piece(xi, lam, length, beta, dbeta):
    """In place: ``xi`` over a piece of ``length`` with drive ``beta + r dbeta`` (exponentials on the spot)."""
    for q in range(xi.size):
        e, p1, p2 = _phi(lam[q] * length)
        xi[q] = e * xi[q] + length * p1 * beta[q] + length * length * p2 * dbeta[q]


@numba.njit(cache=True, nogil=True)
def _local(loc, rows, Lm, xi, Lw, w, Lwd, wd, Lu, u):
    """``loc[r] = Re(Lm[r] xi) + Lw[r] w + Lwd[r] wd + Lu[r] u`` for the rows asked."""
    nm = xi.size
    for a in range(rows.size):
        r = rows[a]
        acc = 0.0
        for q in range(nm):
            acc += Lm[r, q].real * xi[q].real - Lm[r, q].imag * xi[q].imag
        for c in range(w.size):
            acc += Lw[r, c] * w[c] + Lwd[r, c] * wd[c]
        for c in range(u.size):
            acc += Lu[r, c] * u[c]
        loc[r] = acc


@numba.njit(cache=True)
def local_values(rows, Lm, xi, Lw, w, Lwd, wd, Lu, u):
    """The local variables ``[g, g', i, i']`` (16,) at one state (rows not asked are zero)."""
    loc = np.zeros(16)
    _local(loc, rows, Lm, xi, Lw, w, Lwd, wd, Lu, u)
    return loc


@numba.njit(cache=True, nogil=True)
def _remainder(loc, prm, n):
    """The remainder ``n = [df_1..4, dr_1..4]`` of :mod:`~maglevsim.fidelity.limits` at ``loc``.

    ``prm = [has_law, F_0, I_b, gap_eq, K_z, K_i, I_max, S_max, penalty, contact_gap, k_c, c_c, c_0]``
    (``I_max``, ``S_max`` infinite when off).
    """
    has_law = prm[0] != 0.0
    F0, Ib, Geq, Kz, Ki = prm[1], prm[2], prm[3], prm[4], prm[5]
    Imax, Smax = prm[6], prm[7]
    pen = prm[8] != 0.0
    cgap, kc, cc, c0 = prm[9], prm[10], prm[11], prm[12]
    for k in range(4):
        g = loc[k]
        gd = loc[4 + k]
        i = loc[8 + k]
        ip = loc[12 + k]
        idel = i
        if idel > Imax:
            idel = Imax
        elif idel < -Imax:
            idel = -Imax
        if has_law:
            a = (Ib + idel) / Ib
            den = Geq + g
            if den < 1e-3 * Geq:              # past the singularity (a run stops well before it)
                den = 1e-3 * Geq
            b = Geq / den
            df = F0 * a * a * b * b - F0 - Kz * g - Ki * i
        else:
            df = Ki * (idel - i)
        if pen:
            p = cgap - (c0 + g)
            push = kc * p - cc * gd
            if p > 0.0 and push > 0.0:
                df -= push
        ipa = ip
        if ipa > Smax:
            ipa = Smax
        elif ipa < -Smax:
            ipa = -Smax
        if (i >= Imax and ip > 0.0) or (i <= -Imax and ip < 0.0):
            ipa = 0.0
        n[k] = df
        n[4 + k] = ipa - ip


@numba.njit(cache=True, nogil=True)
def _inject(out, UE, n, r_act):
    for q in range(out.size):
        acc = 0.0 + 0.0j
        for c in range(r_act):
            acc += UE[q, c] * n[c]
        out[q] = acc


@numba.njit(cache=True, nogil=True)
def _project(out, U, v):
    for q in range(out.size):
        acc = 0.0 + 0.0j
        for c in range(v.size):
            acc += U[q, c] * v[c]
        out[q] = acc


@numba.njit(cache=True, nogil=True)
def run_steps(S, m, h, t0, dt,
              lam, mu, c1, c2,
              Uw, Uu, UE, r_act,
              Lm, Lw, Lwd, Lu, rows, n_iter,
              Wg, Wd, prm,
              sampled, T, tau, eps, Ls, Lsw, pd, Q,
              th, below,
              xi, bn, bn_prev, n_a, u, xc, pending, ints,
              Zout, Uout, Nout,
              rep_xi, rep_beta, rep_dbeta, rep_off, rep_du, rep_int, rep_gap):
    """Steps ``ints[0] .. S - 1`` of length ``h`` (``m`` per output step ``dt``), in place.

    Carry (read and written): ``xi`` (nm,) complex state; ``bn``, ``bn_prev`` (nm,) the projected
    remainder at this and the previous step's end; ``n_a`` (8,) the remainder; ``u`` (4,) the
    command; ``xc`` (4,) the controller's states; ``pending`` (Q, 4) commands waiting for their
    change; ``ints = [step, started, post_pending, have_prev, next_sample, next_change]``.

    Outputs at output ``j``: ``Zout[j] = [Re xi, Im xi]``, ``Uout[j] = u``, ``Nout[j] = n``.

    Returns 0 when done, 1 when a gap threshold was crossed in the step ``ints[0]`` (its output not
    yet recorded; ``rep_gap`` the four physical gaps at its end; ``rep_*`` hold the step's start, drive, slope and command changes for
    :func:`replay_state`; call again to go on).
    """
    nm = xi.size
    mw = Wg.shape[1]
    loc = np.zeros(16)
    n1 = np.zeros(8)
    w_a = np.empty(mw)
    w_b = np.empty(mw)
    wd = np.empty(mw)
    bu = np.empty(nm, np.complex128)
    bw = np.empty(nm, np.complex128)
    bwd = np.empty(nm, np.complex128)
    beta = np.empty(nm, np.complex128)
    dbeta = np.empty(nm, np.complex128)
    beta_a = np.empty(nm, np.complex128)
    bn1 = np.empty(nm, np.complex128)
    bnp = np.empty(nm, np.complex128)
    xi_a = np.empty(nm, np.complex128)
    sv = np.empty(4)
    du = np.empty(4)
    nth = th.size
    _project(bu, Uu, u)
    s = ints[0]
    if ints[1] == 0:
        # the start: the remainder at rest, events at t0, output 0
        for c in range(mw):
            w_a[c] = Wg[0, c]
            wd[c] = Wd[0, c]
        if r_act > 0:
            _local(loc, rows, Lm, xi, Lw, w_a, Lwd, wd, Lu, u)
            _remainder(loc, prm, n_a)
            _inject(bn, UE, n_a, r_act)
        if sampled:
            while True:
                ts = t0 + ints[4] * T
                tc = t0 + ints[5] * T + tau
                if min(ts, tc) > t0 + eps:
                    break
                if ts <= tc + eps:
                    _local(loc, rows, Lm, xi, Lw, w_a, Lwd, wd, Lu, u)
                    for k in range(4):
                        acc = 0.0
                        for q in range(nm):
                            acc += Ls[k, q].real * xi[q].real - Ls[k, q].imag * xi[q].imag
                        for c in range(mw):
                            acc += Lsw[k, c] * w_a[c]
                        pending[ints[4] % Q, k] = pd[2] * xc[k] + pd[3] * acc
                        xc[k] = pd[0] * xc[k] + pd[1] * acc
                    ints[4] += 1
                else:
                    for k in range(4):
                        u[k] = pending[ints[5] % Q, k]
                    _project(bu, Uu, u)
                    ints[5] += 1
        for q in range(nm):
            Zout[0, q] = xi[q].real
            Zout[0, nm + q] = xi[q].imag
        for k in range(4):
            Uout[0, k] = u[k]
        for c in range(8):
            Nout[0, c] = n_a[c]
        ints[1] = 1
    while s < S:
        j = s // m
        i = s - j * m
        if ints[2] == 0:
            tau_a = t0 + j * dt + i * h
            tau_b = tau_a + h
            for c in range(mw):
                wd[c] = Wd[j, c]
                w_a[c] = Wg[j, c] + (i * h) * wd[c]
                w_b[c] = w_a[c] + h * wd[c]
            _project(bw, Uw, w_a)
            _project(bwd, Uw, wd)
            for q in range(nm):
                beta[q] = bw[q] + bu[q] + bn[q]
                beta_a[q] = beta[q]
                xi_a[q] = xi[q]
                if r_act > 0 and ints[3] != 0:
                    bnp[q] = 2.0 * bn[q] - bn_prev[q]
                else:
                    bnp[q] = bn[q]
                dbeta[q] = bwd[q] + (bnp[q] - bn[q]) / h
            nch = 0
            regular = True
            if sampled:
                ts = t0 + ints[4] * T
                tc = t0 + ints[5] * T + tau
                regular = min(ts, tc) > tau_b + eps
            if regular:
                for q in range(nm):
                    xi[q] = mu[q] * xi[q] + c1[q] * beta[q] + c2[q] * dbeta[q]
            else:
                a = 0.0
                while True:
                    ts = t0 + ints[4] * T
                    tc = t0 + ints[5] * T + tau
                    nxt = min(ts, tc)
                    if nxt > tau_b + eps:
                        break
                    off = nxt - tau_a
                    if off > h:
                        off = h
                    if off < a:
                        off = a
                    if off > a:
                        _piece(xi, lam, off - a, beta, dbeta)
                        for q in range(nm):
                            beta[q] += (off - a) * dbeta[q]
                        a = off
                    if ts <= tc + eps:
                        for k in range(4):
                            acc = 0.0
                            for q in range(nm):
                                acc += Ls[k, q].real * xi[q].real - Ls[k, q].imag * xi[q].imag
                            for c in range(mw):
                                acc += Lsw[k, c] * (w_a[c] + a * wd[c])
                            sv[k] = acc
                        for k in range(4):
                            pending[ints[4] % Q, k] = pd[2] * xc[k] + pd[3] * sv[k]
                            xc[k] = pd[0] * xc[k] + pd[1] * sv[k]
                        ints[4] += 1
                    else:
                        for k in range(4):
                            du[k] = pending[ints[5] % Q, k] - u[k]
                            u[k] = pending[ints[5] % Q, k]
                        _project(bw, Uu, du)
                        for q in range(nm):
                            beta[q] += bw[q]
                            bu[q] += bw[q]
                        if nch < rep_off.size:
                            rep_off[nch] = a
                            for k in range(4):
                                rep_du[nch, k] = du[k]
                        nch += 1
                        ints[5] += 1
                if h > a:
                    _piece(xi, lam, h - a, beta, dbeta)
            if r_act > 0:
                # PECE: the remainder at the predicted end, the correction of its slope, once more
                for it in range(n_iter):
                    _local(loc, rows, Lm, xi, Lw, w_b, Lwd, wd, Lu, u)
                    _remainder(loc, prm, n1)
                    _inject(bn1, UE, n1, r_act)
                    for q in range(nm):
                        corr = bn1[q] - bnp[q]
                        xi[q] += (c2[q] / h) * corr
                        dbeta[q] += corr / h
                        bnp[q] = bn1[q]
                _local(loc, rows, Lm, xi, Lw, w_b, Lwd, wd, Lu, u)
                _remainder(loc, prm, n_a)
                for q in range(nm):
                    bn_prev[q] = bn[q]
                _inject(bn, UE, n_a, r_act)
                ints[3] = 1
            elif nth > 0:
                _local(loc, rows, Lm, xi, Lw, w_b, Lwd, wd, Lu, u)
            if nth > 0:
                hit = False
                for a_ in range(nth):
                    for k in range(4):
                        now = 1 if prm[12] + loc[k] <= th[a_] else 0
                        if now != below[a_, k]:
                            hit = True
                if hit:
                    for q in range(nm):
                        rep_xi[q] = xi_a[q]
                        rep_beta[q] = beta_a[q]
                        rep_dbeta[q] = dbeta[q]
                    rep_int[0] = min(nch, rep_off.size)
                    for k in range(4):
                        rep_gap[k] = prm[12] + loc[k]
                    ints[0] = s
                    ints[2] = 1
                    return 1
        ints[2] = 0
        if i == m - 1:
            jo = j + 1
            for q in range(nm):
                Zout[jo, q] = xi[q].real
                Zout[jo, nm + q] = xi[q].imag
            for k in range(4):
                Uout[jo, k] = u[k]
            for c in range(8):
                Nout[jo, c] = n_a[c]
        s += 1
        ints[0] = s
    return 0


@numba.njit(cache=True)
def replay_state(sigma, lam, xi_a, beta_a, dbeta, nch, off, du, Uu):
    """The state ``sigma`` [s] into the step :func:`run_steps` stopped at (its ``rep_*`` buffers)."""
    xi = xi_a.copy()
    beta = beta_a.copy()
    bjump = np.empty(xi.size, np.complex128)
    a = 0.0
    for c in range(nch):
        if off[c] >= sigma:
            break
        if off[c] > a:
            _piece(xi, lam, off[c] - a, beta, dbeta)
            for q in range(xi.size):
                beta[q] += (off[c] - a) * dbeta[q]
            a = off[c]
        _project(bjump, Uu, du[c])
        for q in range(xi.size):
            beta[q] += bjump[q]
    if sigma > a:
        _piece(xi, lam, sigma - a, beta, dbeta)
    return xi
