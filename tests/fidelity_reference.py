"""Independent brute-force implementations of the sampled-data loop and of the continuous loop,
for the fidelity tests.

Written from the paper's equations and docs/model.md directly, in natural units, without the
package's blocks, realizations or stepping: states ``[q (3), q' (3), i (4), i' (4), sf (4)]``
(plus, for the continuous loop, the Pade delay (eq. 13) and the PD (eq. 17) of each corner,
realized from their transfer functions by scipy's ``tf2ss``), integrated with scipy's DOP853 at
tight tolerances between events (output times, samples and command changes), the PD of the
sampled loop discretized from its transfer function with scipy's ``cont2discrete``.
"""

import numpy as np
import scipy.integrate
import scipy.signal


def corner_matrix(p):
    a = 0.5 * p.w_v * np.array([1.0, 1.0, -1.0, -1.0])          # left corners 1, 2
    b = 0.5 * p.l_v * np.array([-1.0, 1.0, -1.0, 1.0])          # rear corners 2, 4
    return np.column_stack([np.ones(4), a, b])


def linear_force(p):
    return lambda g, i: p.K_z * g + p.K_i * i                   # force beyond the static load


def nonlinear_force(p, F_0):
    I_b, G = 2 * F_0 / p.K_i, -2 * F_0 / p.K_z
    return lambda g, i: F_0 * ((I_b + i) / I_b) ** 2 * (G / (G + g)) ** 2 - F_0


def rhs_factory(p, force, t_grid, h, hs):
    W = corner_matrix(p)
    Minv = np.diag([1 / p.m, 1 / p.I_xx, 1 / p.I_yy])
    wa, wf = 2 * np.pi * p.f_amp, 2 * np.pi * p.f_af

    def interp(tt, arr):
        return np.array([np.interp(tt, t_grid, arr[:, k]) for k in range(4)])

    def rhs(tt, x, u):
        q, qd, i, r, sf = x[:3], x[3:6], x[6:10], x[10:14], x[14:18]
        c = -W @ q
        g = c + interp(tt, h)
        qdd = Minv @ W.T @ force(g, i)
        di = wa * r
        dr = wa * (p.K_amp * u - i - 2 * p.zeta_amp * r)
        dsf = wf * (p.K_sense * (c + interp(tt, hs)) - sf)
        return np.concatenate([qd, qdd, di, dr, dsf])

    return rhs, W


def brute_force_sampled(p, t, h, hs=None, *, sample_rate, method="bilinear", force=None, rtol=1e-11,
                        contact_gap=None):
    """Clearances ``c`` (N, 4) and currents ``i`` (N, 4) at the output times ``t``.

    With ``contact_gap`` [m], also the first time a physical gap ``c_0 + c + h`` falls to it
    (solve_ivp events; None if never).
    """
    hs = h if hs is None else hs
    force = force or linear_force(p)
    rhs, W = rhs_factory(p, force, t, h, hs)
    T = 1.0 / sample_rate
    num = [p.K_p * p.tau_D + p.K_D, p.K_p]
    den = [p.tau_D, 1.0]
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss(num, den), T, method=method)
    Ad, Bd, Cd, Dd = (float(np.squeeze(m)) for m in (Ad, Bd, Cd, Dd))
    samples = t[0] + T * np.arange(int(np.floor((t[-1] - t[0]) / T)) + 1)
    changes = samples + p.tau_s
    cuts = np.unique(np.concatenate([t, samples, changes[changes < t[-1]]]))
    cuts = cuts[np.concatenate([[True], np.diff(cuts) > 1e-12])]        # one cut per event time
    x = np.zeros(18)
    xc = np.zeros(4)
    u = np.zeros(4)
    pending = {}
    C = np.empty((t.size, 4))
    I = np.empty((t.size, 4))
    first_contact = None
    events = []
    if contact_gap is not None:
        for k in range(4):
            def ev(tt, x, u, k=k):
                return p.c_0 + (-W @ x[:3])[k] + np.interp(tt, t, h[:, k]) - contact_gap
            ev.direction = -1
            events.append(ev)
    for a, b in zip(cuts, np.append(cuts[1:], cuts[-1])):
        # events at a: sample, command change, output
        for k in np.flatnonzero(np.isclose(samples, a, rtol=0, atol=1e-12)):
            s = x[14:18]
            pending[k] = Cd * xc + Dd * s
            xc = Ad * xc + Bd * s
        for k in np.flatnonzero(np.isclose(changes, a, rtol=0, atol=1e-12)):
            u = pending.pop(k)
        for j in np.flatnonzero(np.isclose(t, a, rtol=0, atol=1e-12)):
            C[j] = -W @ x[:3]
            I[j] = x[6:10]
        if b > a:
            sol = scipy.integrate.solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=1e-14, args=(u,),
                                            events=events or None)
            x = sol.y[:, -1]
            if events and first_contact is None:
                hits = [te[0] for te in sol.t_events if len(te)]
                first_contact = min(hits) if hits else None
    if contact_gap is not None:
        return C, I, first_contact
    return C, I


def brute_force_continuous(p, t, h, hs=None, *, force=None, rtol=1e-11):
    """The paper's continuous loop: clearances ``c``, currents ``i`` and corner accelerations
    ``a = W q''`` (each (N, 4)) at the output times ``t``, from rest.

    The linear blocks are assembled here into one matrix (natural units: states ``q, q', i,
    i'/w_a, sf, delay (3 per corner), PD (1 per corner)``); the magnet force is ``force(g, i)``.
    """
    hs = h if hs is None else hs
    force = force or linear_force(p)
    W = corner_matrix(p)
    Minv = np.diag([1 / p.m, 1 / p.I_xx, 1 / p.I_yy])
    wa, wf = 2 * np.pi * p.f_amp, 2 * np.pi * p.f_af
    T = p.tau_s
    # the Pade delay (eq. 13) in the scaled variable x = s T (well conditioned), then back to s
    Ad, Bd, Cd, Dd = scipy.signal.tf2ss([-1.0, 12.0, -60.0, 120.0], [1.0, 12.0, 60.0, 120.0])
    Ad, Bd = Ad / T, Bd / T
    Ac, Bc, Cc, Dc = (np.atleast_2d(m) for m in scipy.signal.tf2ss([p.K_p * p.tau_D + p.K_D, p.K_p], [p.tau_D, 1.0]))
    nd = Ad.shape[0]
    I4 = np.eye(4)
    # state layout
    sl = {"q": slice(0, 3), "qd": slice(3, 6), "i": slice(6, 10), "r": slice(10, 14), "sf": slice(14, 18)}
    o_d, o_c = 18, 18 + 4 * nd
    n = o_c + 4
    A = np.zeros((n, n))
    Bs = np.zeros((n, 4))                                    # the sensor irregularity hs
    A[sl["q"], sl["qd"]] = np.eye(3)
    A[sl["i"], sl["r"]] = wa * I4
    A[sl["r"], sl["i"]] = -wa * I4
    A[sl["r"], sl["r"]] = -2 * p.zeta_amp * wa * I4
    A[sl["sf"], sl["q"]] = -wf * p.K_sense * W
    A[sl["sf"], sl["sf"]] = -wf * I4
    Bs[sl["sf"]] = wf * p.K_sense * I4
    for k in range(4):
        d = slice(o_d + nd * k, o_d + nd * (k + 1))
        A[d, d] = Ad
        A[d, 14 + k] = Bd[:, 0]
        # sig_k = Cd xd + Dd sf_k; u_k = Cc xc_k + Dc sig_k; PD state xc' = Ac xc + Bc sig
        A[o_c + k, d] = Bc[0, 0] * Cd[0]
        A[o_c + k, 14 + k] += Bc[0, 0] * Dd[0, 0]
        A[o_c + k, o_c + k] = Ac[0, 0]
        A[10 + k, d] += wa * p.K_amp * Dc[0, 0] * Cd[0]
        A[10 + k, 14 + k] += wa * p.K_amp * Dc[0, 0] * Dd[0, 0]
        A[10 + k, o_c + k] += wa * p.K_amp * Cc[0, 0]
    F = Minv @ W.T

    def rhs(tt, x, a, b, ha, hb):
        frac = (tt - a) / (b - a)
        hm = ha[0] + frac * (hb[0] - ha[0])
        hsn = ha[1] + frac * (hb[1] - ha[1])
        dx = A @ x + Bs @ hsn
        dx[3:6] += F @ force(-W @ x[:3] + hm, x[6:10])
        return dx

    x = np.zeros(n)
    Cout, Iout, Aout = np.empty((t.size, 4)), np.empty((t.size, 4)), np.empty((t.size, 4))
    for j in range(t.size):
        Cout[j], Iout[j] = -W @ x[:3], x[6:10]
        Aout[j] = W @ (F @ force(-W @ x[:3] + h[j], x[6:10]))
        if j + 1 < t.size:
            sol = scipy.integrate.solve_ivp(rhs, (t[j], t[j + 1]), x, method="DOP853", rtol=rtol, atol=1e-20,
                                            args=(t[j], t[j + 1], (h[j], hs[j]), (h[j + 1], hs[j + 1])))
            x = sol.y[:, -1]
    return Cout, Iout, Aout
