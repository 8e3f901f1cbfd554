"""The full-band smoother's model of a digital controller: the sampled-data loop at its sampling instants.

Where the record comes from a digital controller (the PD of eq. 17 discretized, a zero-order
hold, the delay ``tau_s``; :mod:`maglevsim.fidelity.digital`), the smoother's model is that loop
seen at the controller's sampling instants ``t_k = k T`` rather than the continuous loop with a
Pade delay (:mod:`.model`). The continuous part (:func:`~maglevsim.fidelity.sampled_plant`:
amplifiers, body, anti-aliasing filters) is augmented with the same stochastic processes as the
continuous model (each corner's rail with the German spectrum's shape, the body disturbance, the
accelerometers' bias; :func:`.model.smoother_model`), the gap sensor over its magnet
(``hs_k = h_k``). Over one period the augmented state moves exactly (``expm``), the command held
from ``t_k + tau_s`` (``tau_s = d T + e``: the command of ``d + 1`` samples ago until ``t_k + e``,
that of ``d`` samples ago after it, as :func:`~maglevsim.fidelity.discrete_plant`), the process
noise held over the period (:func:`.model._held`); the controller reads the filter's
output at ``t_k`` and its command is computed at once (:func:`~maglevsim.fidelity.discrete_pd`).
The record's channels are read at the sampling instants: the estimator resamples the record to
the controller's rate (the anti-aliased logger's pass band is below the controller's Nyquist
frequency), and the controller's sampling phase, a constant shift of the instants against the
record's clock, is part of the delay.

Every state is then scaled to unit stationary variance (the discrete Lyapunov equation of the
closed loop: a diagonal similarity; the Riccati equation then works on numbers of order one).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.signal

from ..._jit import njit
from ...errors import InputError
from ...fidelity.digital import discrete_pd, held_command, sampled_plant
from ...parameters import Parameters
from ...system import series_names
from .model import SmootherModel, augment

__all__ = ["resampled", "sampled_smoother_model"]


def sampled_smoother_model(p: Parameters, channels, speed: float, rate: float, noise: np.ndarray, *,
                           rail_scale: float = 1.0, sigma_d: float = 0.3, tau_d: float = 0.2,
                           drift: float = 1e-3, tau_b: float = 1000.0, method: str = "tustin") -> SmootherModel:
    """The augmented sampled-data loop (module docstring), one step per controller period.

    Parameters
    ----------
    p : Parameters
        The vehicle (its linearization at the operating point; ``tau_s`` the delay from the
        sample to the command).
    channels : sequence of str
        Record channels, each ``g1..g4`` [m], ``i1..i4`` [A] or ``a1..a4`` [m/s^2].
    speed : float, [m/s]
    rate : float, [Hz]
        The digital controller's rate: the model's step is ``1 / rate``.
    noise : ndarray, shape (n_y,)
        White noise RMS of each channel at the controller's rate, in its unit.
    rail_scale : float
        Factor on the rail spectrum's level (as :func:`~maglevsim.monitoring.smoother.model.smoother_model`).
    sigma_d : float, [m/s^2]
        RMS of the body disturbance.
    tau_d : float, [s]
        Its correlation time.
    drift : float, [m/s^2/sqrt(s)]
        Random-walk intensity of an accelerometer's bias.
    tau_b : float, [s]
        The bias's correlation time.
    method : str
        The PD's discretization (:func:`~maglevsim.fidelity.discrete_pd`).

    Returns
    -------
    SmootherModel
        ``dt = 1 / rate``.
    """
    from .model import _held

    if not speed > 0:
        raise InputError(f"speed: expected > 0 m/s, got {speed!r}")
    if not (rate > 0 and math.isfinite(rate)):
        raise InputError(f"controller_rate: expected a rate > 0 Hz, got {rate!r}")
    T = 1.0 / rate
    plant = sampled_plant(p)
    n_p = plant.A.shape[0]
    col = {name: j for j, name in enumerate(plant.inputs)}
    B_r = np.column_stack([plant.B[:, col[f"h{k}"]] + plant.B[:, col[f"hs{k}"]] for k in range(1, 5)])
    B_u = plant.B[:, [col[u] for u in series_names("u")]]
    rows_ch = [plant.outputs.index(c) for c in channels]
    rows_s = [plant.outputs.index(s) for s in series_names("s")]
    D_r = np.column_stack([plant.D[:, col[f"h{k}"]] + plant.D[:, col[f"hs{k}"]] for k in range(1, 5)])
    if np.any(plant.D[:, [col[u] for u in series_names("u")]] != 0):
        raise InputError("sampled plant: a channel must not feed through from the command")
    vel = [plant.states.index(s) for s in ("z_dot", "phi_dot", "theta_dot")]
    B_dist = np.zeros((n_p, 3))
    B_dist[vel, [0, 1, 2]] = 1.0
    # -- the continuous augmented plant: [plant, rails (r, r'), disturbance, bias] -------------------
    A, G, H_ch, ir = augment(p, plant.A, B_r, B_dist, plant.C[rows_ch], D_r[rows_ch], channels, speed,
                             rail_scale=rail_scale, sigma_d=sigma_d, tau_d=tau_d, drift=drift, tau_b=tau_b)
    n_a = A.shape[0]
    Bu = np.vstack([B_u, np.zeros((n_a - n_p, 4))])
    C_s = np.zeros((4, n_a))
    C_s[:, :n_p] = plant.C[rows_s]
    C_s[:, ir:ir + 8:2] = D_r[rows_s]
    # -- one period: the held command with the delay, the held noise ------------------------------------
    Phi, B_old, B_new, d = held_command(A, Bu, T, p.tau_s)
    _, Qa = _held(A, G, T)
    # -- the closed loop: [augmented plant, registers u[k-1..k-d-1], controller] -----------------------
    pd = discrete_pd(p, rate, method)
    n_reg = 4 * (d + 1)
    n = n_a + n_reg + 4
    reg = lambda j: slice(n_a + 4 * j, n_a + 4 * (j + 1))     # noqa: E731  register u[k-1-j]
    ic = slice(n_a + n_reg, n)
    U = np.zeros((4, n))                                         # u[k] = c x_c + d s[k], s = C_s x
    U[:, :n_a] = pd.d * C_s
    U[:, ic] = pd.c * np.eye(4)
    F = np.zeros((n, n))
    F[:n_a, :n_a] = Phi
    F[:n_a, reg(d)] += B_old
    if d == 0:
        F[:n_a] += B_new @ U
    else:
        F[:n_a, reg(d - 1)] += B_new
    F[reg(0)] = U
    for j in range(1, d + 1):
        F[reg(j), reg(j - 1)] = np.eye(4)
    F[ic, :n_a] = pd.b * C_s
    F[ic, ic] = pd.a * np.eye(4)
    Q = np.zeros((n, n))
    Q[:n_a, :n_a] = Qa
    H = np.zeros((len(channels), n))
    H[:, :n_a] = H_ch
    if np.max(np.abs(np.linalg.eigvals(F))) >= 1.0:
        raise InputError("the sampled-data loop of this vehicle and controller rate is not stable")
    # -- every state to unit stationary variance -----------------------------------------------------
    P = scipy.linalg.solve_discrete_lyapunov(F, Q)
    s = np.sqrt(np.maximum(np.diag(P), 1e-30 * max(np.max(np.diag(P)), 1e-300)))
    F_s = F / s[:, None] * s[None, :]
    Q_s = Q / s[:, None] / s[None, :]
    H_s = H * s[None, :]
    rail_rows = np.array([ir + 2 * k for k in range(4)])
    R = np.asarray(noise, dtype=float) ** 2
    return SmootherModel(F_s, 0.5 * (Q_s + Q_s.T), H_s, R, tuple(channels), rail_rows, s[rail_rows], T, float(speed),
                         s)


def resampled(y: np.ndarray, up: int, down: int) -> np.ndarray:
    """The record at ``up / down`` times its rate: ``scipy.signal.resample_poly(y, up, down, axis=0)``
    (its default FIR, a Kaiser window of beta 5 and ``10 max(up, down)`` taps a side at the upsampled
    rate; zeros beyond the ends), the same numbers from the same polyphase loop run over a sample's
    channels at once (a row of ``y``, contiguous) rather than a channel at a time (:func:`_polyphase`).

    Parameters
    ----------
    y : ndarray, shape (N, n_y)
    up, down : int, >= 1

    Returns
    -------
    ndarray, shape (ceil(N up / down), n_y)
    """
    g = math.gcd(int(up), int(down))
    up, down = int(up) // g, int(down) // g
    y = np.ascontiguousarray(y, dtype=float)
    if up == down == 1:
        return y.copy()
    n_in = y.shape[0]
    n_out = -(-n_in * up // down)
    half = 10 * max(up, down)
    h = scipy.signal.firwin(2 * half + 1, 1.0 / max(up, down), window=("kaiser", 5.0)) * up
    # resample_poly's padding of the filter: the output's samples at its centre
    pre = down - half % down
    remove = (half + pre) // down
    post = 0
    while _output_length(h.size + pre + post, n_in, up, down) < n_out + remove:
        post += 1
    h = np.concatenate([np.zeros(pre), h, np.zeros(post)])
    # each phase's taps, reversed (upfirdn's arrangement): phase q holds h[q], h[q + up], ... flipped
    flipped = np.ascontiguousarray(np.concatenate([h, np.zeros(-h.size % up)]).reshape(-1, up).T[:, ::-1].ravel())
    out = np.zeros((_output_length(h.size, n_in, up, down), y.shape[1]))
    _polyphase(y, flipped, up, down, out)
    return out[remove:remove + n_out]


def _output_length(n_h: int, n_in: int, up: int, down: int) -> int:
    """Samples of the upsampled, filtered and downsampled signal (``scipy.signal.upfirdn``'s)."""
    return ((n_in - 1) * up + n_h - 1) // down + 1


@njit(cache=True)
def _polyphase(x, flipped, up, down, out):
    """``out`` (zeros, shape (n_out, n_y)) ``+=`` the input ``x`` (shape (N, n_y)) upsampled by ``up``,
    filtered by the taps of ``flipped`` (:func:`resampled`'s arrangement) and downsampled by ``down``:
    for each output, the taps in the order of ``scipy.signal.upfirdn``'s loop (the input's samples
    ascending), every channel of a sample at once; beyond the input's end, zeros."""
    N, m = x.shape
    n_out = out.shape[0]
    per_phase = flipped.size // up
    t = 0
    k = 0                      # the input's sample
    j = 0                      # the output's
    while j < n_out:
        h = t * per_phase
        first = k - per_phase + 1
        if first < 0:
            h -= first
            first = 0
        o = out[j]
        for i in range(first, min(k + 1, N)):
            tap = flipped[h]
            row = x[i]
            for c in range(m):
                o[c] = o[c] + row[c] * tap
            h += 1
        j += 1
        t += down
        k += t // up
        t = t % up
    return out
