"""The state-space model of the full-band smoother: the closed loop augmented with the rails.

The closed loop of :func:`maglevsim.loop.closed_loop` (34 states, inputs the four corners'
irregularities ``h_k``; docs/model.md) is driven by, and its record corrupted by, stochastic
processes, each a few states (continuous time; ``w`` white, two-sided intensity ``q``)::

    rail under corner k       r_k'' = -(a + b) r_k' - a b r_k + w_r     h_k = r_k
    body disturbance          d_j'  = -d_j / tau_d + w_d                M q'' = W^T f + M d
    accelerometer bias        b_k'  = -b_k / tau_b + w_b                a_k (measured) = (W q'')_k + b_k

The rail process has exactly the German spectrum of :mod:`maglevsim.spectra` (a product of two
first-order poles): at speed ``v`` the space spectrum ``S(Omega) = A_v Omega_c^2 / ((Omega^2 +
Omega_r^2)(Omega^2 + Omega_c^2))`` (one-sided in ``Omega`` [rad/m]) is, in time, that of ``w_r /
((s + a)(s + b))`` with ``a = v Omega_r``, ``b = v Omega_c`` and ``q_r = pi A_v Omega_c^2 v^3``.
``scale`` multiplies ``A_v`` (a prior on the rail's level, not a claim about it). The body
disturbance ``d`` [m/s^2, rad/s^2] takes up what the force model ``f = K_z g + K_i i`` does not
explain (the nonlinear magnet, a wrong mass, the digital controller's hold): with a large
``sigma_d`` the body's motion comes from the accelerometers (the inertial principle); with a small
one the magnet forces from gaps and currents add to them. ``b`` is the accelerometers' bias and
drift. The rear corners are driven independently of the front ones: the smoother estimates the
four corner inputs and the estimator fuses each rail's front and rear estimates afterwards in the
track coordinate (:mod:`.estimator`).

The record is the logger's output of these channels (:mod:`maglevsim.acquisition`): with an
analog chain ``H(s)`` told (``chain``), every channel passes its own copy of the chain's states
(``x_c' = A_c x_c + B_c y_k``, ``y_k (measured) = C_c x_c + D_c y_k + v``), appended after the
processes' states, so that the model's step is the chain's too (``expm`` of the whole). A
linear-phase chain whose delay is compensated, a sample-and-hold and a digital filter add no state
(the first two pass the model's band unchanged; a digital filter's effect there is its delay).

The loop's states are taken to their input-normal balanced realization (with the irregularity
inputs at 1 mm, the disturbance at ``sigma_d`` and the channels over their noise), which keeps the
Riccati equation well conditioned at any noise level. The model is sampled exactly at the record's step (``expm`` of the augmented matrix; the process
noise by Van Loan's method) and every added state is scaled to unit stationary variance (a diagonal
similarity; the Riccati equation then works on numbers of order one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ...blocks.body import kinematics
from ...errors import InputError
from .._loops import vehicle_loop
from ...parameters import Parameters
from ...simulation.discrete import held_input_exponential, noise_covariance_exponential

__all__ = ["SmootherModel", "smoother_model", "augment", "with_chain", "RAIL_SPECTRUM"]

#: German low-disturbance spectrum constants (:mod:`maglevsim.spectra`): A_v [m^2 rad/m], Omega_c, Omega_r [rad/m].
RAIL_SPECTRUM = (4.032e-7, 0.8246, 0.0206)


@dataclass(frozen=True, eq=False)
class SmootherModel:
    """A sampled linear Gauss-Markov model ``x+ = F x + w``, ``y = H x + v``, states scaled.

    Parameters
    ----------
    F : ndarray, shape (n, n)
        Transition over one record step.
    Q : ndarray, shape (n, n)
        Covariance of ``w``.
    H : ndarray, shape (n_y, n)
        Channels from the state.
    R : ndarray, shape (n_y,)
        Variances of the channels' white noise [channel unit^2].
    channels : tuple of str
        The rows of ``H``.
    rail_rows : ndarray of int, shape (4,)
        The states of ``r_1 .. r_4``.
    rail_unit : ndarray, shape (4,), [m]
        ``r_k = rail_unit[k] * x[rail_rows[k]]``.
    dt : float, [s]
    speed : float, [m/s]
    state_scale : ndarray, shape (n,), optional
        Every state's scale: the model's state is ``x / state_scale`` (unit stationary variance of
        the added states); models of one vehicle at two speeds have the same states, scaled
        differently (:func:`~maglevsim.monitoring.smoother.kalman.predict_scheduled`).
    """

    F: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    R: np.ndarray
    channels: tuple[str, ...]
    rail_rows: np.ndarray
    rail_unit: np.ndarray
    dt: float
    speed: float
    state_scale: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of states."""
        return self.F.shape[0]


def _van_loan(A: np.ndarray, G: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``F = expm(A dt)``, ``Q = int_0^dt expm(A s) G G^T expm(A^T s) ds`` (Van Loan, 1978;
    :func:`maglevsim.simulation.noise_covariance_exponential`)."""
    return noise_covariance_exponential(A, G, dt)


def _held(A: np.ndarray, G: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``F = expm(A dt)`` and ``Q = Gam Gam^T / dt``, ``Gam = int_0^dt expm(A s) ds G``: the white noise
    held over each step (its mean over the step, variance ``1 / dt``).

    ``Q`` has exactly the rank of ``G``: the noise enters through its own inputs only. The exact
    covariance (:func:`_van_loan`) also holds the parts of the state's increment that the noise's
    variation within a step makes (rank ``n``, of relative size ``(dt / tau)^2`` for a process of
    time constant ``tau``). An anti-aliased logger does not see those (its samples are means, not
    point values), and in the model they are an increment of the body's velocity that no
    accelerometer sample explains: kept, they cost the inertial principle a factor of 10 at 1 Hz.
    """
    F, Gam = held_input_exponential(A, G, dt, "zoh")
    return F, Gam @ Gam.T / dt


def _input_normal(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The similarity ``x = T x_b`` to the input-normal balanced realization (controllability Gramian
    ``I``, observability Gramian ``Sigma^2``; square-root method): every state of the loop then
    carries a comparable share of the signals, whatever its physical scale."""
    def factor(W):
        w, V = np.linalg.eigh(0.5 * (W + W.T))
        return V * np.sqrt(np.maximum(w, 1e-300 * max(w.max(), 1.0)))

    Lc = factor(scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T))
    Lo = factor(scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C))
    U, sv, Vt = np.linalg.svd(Lo.T @ Lc)
    return Lc @ Vt.T


def with_chain(A: np.ndarray, G: np.ndarray, H: np.ndarray, chain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A continuous model ``x' = A x + G w``, ``y = H x`` with every channel through the analog
    ``chain`` (module docstring): the chain's states of channel ``j`` appended in order.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    G : ndarray, shape (n, m)
    H : ndarray, shape (n_y, n)
    chain : maglevsim.acquisition.Chain or None
        None, or a chain without a state space (:meth:`~maglevsim.acquisition.Chain.continuous`):
        the model as it is.

    Returns
    -------
    A, G, H : ndarray, shapes (n + n_y n_c, n + n_y n_c), (n + n_y n_c, m), (n_y, n + n_y n_c)
    """
    ss = chain.continuous() if chain is not None else None
    if ss is None:
        return A, G, H
    Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(x, dtype=float)) for x in ss)
    n, ny, nc = A.shape[0], H.shape[0], Ac.shape[0]
    N = n + ny * nc
    Aa = np.zeros((N, N))
    Aa[:n, :n] = A
    Ha = np.zeros((ny, N))
    for j in range(ny):
        sl = slice(n + j * nc, n + (j + 1) * nc)
        Aa[sl, sl] = Ac
        Aa[sl, :n] = Bc @ H[j:j + 1]
        Ha[j, sl] = Cc[0]
        Ha[j, :n] = Dc[0, 0] * H[j]
    Ga = np.zeros((N, G.shape[1]))
    Ga[:n] = G
    return Aa, Ga, Ha


def augment(p: Parameters, A_loop: np.ndarray, B_rail: np.ndarray, B_dist: np.ndarray, C: np.ndarray,
            D_rail: np.ndarray, channels, speed: float, *, rail_scale: float, sigma_d: float, tau_d: float,
            drift: float, tau_b: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """A loop (continuous) augmented with the processes of the module docstring.

    States ``[loop (n_l), r_1, r_1', ..., r_4, r_4' (8), d (3), b (4)]``.

    Parameters
    ----------
    p : Parameters
        The vehicle's geometry (``w_v``, ``l_v``).
    A_loop : ndarray, shape (n_l, n_l)
    B_rail : ndarray, shape (n_l, 4)
        The loop's response to the corners' rails.
    B_dist : ndarray, shape (n_l, 3)
        Where the body disturbance (heave [m/s^2], roll, pitch [rad/s^2]) enters.
    C : ndarray, shape (n_y, n_l)
        The channels from the loop's states.
    D_rail : ndarray, shape (n_y, 4)
        The channels' feedthrough from the rails.
    channels : sequence of str
    speed : float, [m/s]
    rail_scale : float
        Factor on the rail spectrum's level (:func:`smoother_model`).
    sigma_d : float, [m/s^2]
        RMS of the body disturbance.
    tau_d : float, [s]
        Its correlation time.
    drift : float, [m/s^2/sqrt(s)]
        Random-walk intensity of an accelerometer's bias.
    tau_b : float, [s]
        The bias's correlation time.

    Returns
    -------
    A : ndarray, shape (n, n)
    G : ndarray, shape (n, 11)
        The white noise's inputs (rails, disturbance, biases; unit intensity).
    H : ndarray, shape (n_y, n)
    ir : int
        The first rail state (``r_k`` at ``ir + 2 (k - 1)``; ``d`` at ``ir + 8``, ``b`` at ``ir + 11``).
    """
    nl = A_loop.shape[0]
    W = kinematics(p)
    A_v, Om_c, Om_r = RAIL_SPECTRUM
    a, b = speed * Om_r, speed * Om_c
    q_r = math.pi * A_v * rail_scale * Om_c ** 2 * speed ** 3
    arm = np.array([1.0, 2.0 / p.w_v, 2.0 / p.l_v])
    n = nl + 8 + 3 + 4
    ir, idd, ib = nl, nl + 8, nl + 11
    A = np.zeros((n, n))
    G = np.zeros((n, 4 + 3 + 4))
    A[:nl, :nl] = A_loop
    for k in range(4):
        r, rd = ir + 2 * k, ir + 2 * k + 1
        A[:nl, r] = B_rail[:, k]
        A[r, rd] = 1.0
        A[rd, r], A[rd, rd] = -a * b, -(a + b)
        G[rd, k] = math.sqrt(q_r)
    for j in range(3):
        A[:nl, idd + j] = B_dist[:, j]
        A[idd + j, idd + j] = -1.0 / tau_d
        G[idd + j, 4 + j] = sigma_d * arm[j] * math.sqrt(2.0 / tau_d)
    for k in range(4):
        A[ib + k, ib + k] = -1.0 / tau_b
        G[ib + k, 7 + k] = drift
    H = np.zeros((len(channels), n))
    H[:, :nl] = C
    for k in range(4):
        H[:, ir + 2 * k] = D_rail[:, k]
    for row, name in enumerate(channels):
        if name[0] == "a":
            k = int(name[1]) - 1
            H[row, idd:idd + 3] = W[k]
            H[row, ib + k] = 1.0
    return A, G, H, ir


def smoother_model(p: Parameters, channels, speed: float, dt: float, noise: np.ndarray, *,
                   rail_scale: float = 1.0, sigma_d: float = 0.3, tau_d: float = 0.02,
                   drift: float = 1e-3, tau_b: float = 1000.0, extra_delay: float = 0.0,
                   noise_sampling: str = "held", chain=None) -> SmootherModel:
    """The augmented model (module docstring), sampled at ``dt``.

    Parameters
    ----------
    p : Parameters
        The vehicle (its linearization at the operating point).
    channels : sequence of str
        Record channels, each ``g1..g4`` [m], ``i1..i4`` [A] or ``a1..a4`` [m/s^2].
    speed : float, [m/s]
    dt : float, [s]
        The record's step.
    noise : ndarray, shape (n_y,)
        White noise RMS of each channel, in its unit.
    rail_scale : float
        Factor on the rail spectrum's level ``A_v``.
    sigma_d : float, [m/s^2]
        Stationary RMS of the body disturbance (heave; roll and pitch: over the half track and
        half length).
    tau_d : float, [s]
        Its correlation time.
    drift : float, [m/s^2/sqrt(s)]
        Random-walk intensity of an accelerometer's bias (its constant part: the channel's mean
        is removed before).
    tau_b : float, [s]
        The bias's correlation time (long: a random walk over a record).
    extra_delay : float, [s]
        Added to the sensor's delay ``tau_s`` (a digital controller's hold: half its period).
    noise_sampling : {"held", "exact"}
        The process noise over a step: held constant (:func:`_held`, the default) or the exact
        covariance of continuous white noise (:func:`_van_loan`).
    chain : maglevsim.acquisition.Chain, optional
        The record's acquisition chain: an analog one's states are part of the model
        (:func:`with_chain`); None, or another kind: none.

    Returns
    -------
    SmootherModel
    """
    if not speed > 0:
        raise InputError(f"speed: expected > 0 m/s, got {speed!r}")
    pl = p.replace(tau_s=p.tau_s + extra_delay) if extra_delay else p
    loop = vehicle_loop(pl)
    rows = loop.output_index(channels)
    C, D = loop.C[rows], loop.D[rows]
    nl = loop.n_states
    vel = [loop.states.index(s) for s in ("z_dot", "phi_dot", "theta_dot")]
    arm = np.array([1.0, 2.0 / p.w_v, 2.0 / p.l_v])           # roll, pitch: a corner's acceleration / arm
    Bd = np.zeros((nl, 3))
    for j in range(3):
        Bd[vel[j], j] = 1.0 / loop.state_scale[vel[j]]
    T = _input_normal(loop.A, np.hstack([loop.B * 1e-3, Bd * sigma_d * arm]), C / np.asarray(noise)[:, None])
    Ti = np.linalg.inv(T)
    A, G, H, ir = augment(p, Ti @ loop.A @ T, Ti @ loop.B, Ti @ Bd, C @ T, D, channels, speed,
                          rail_scale=rail_scale, sigma_d=sigma_d, tau_d=tau_d, drift=drift, tau_b=tau_b)
    A, G, H = with_chain(A, G, H, chain)
    n = A.shape[0]
    # unit stationary variance of every added state: x = S x_s (the loop's own are balanced already;
    # some of them, the delay's, hold almost nothing)
    P = scipy.linalg.solve_continuous_lyapunov(A, -G @ G.T)
    s = np.ones(n)
    s[nl:] = np.sqrt(np.diag(P)[nl:])
    A_s = A / s[:, None] * s[None, :]
    G_s = G / s[:, None]
    H_s = H * s[None, :]
    if noise_sampling not in ("held", "exact"):
        raise InputError(f"noise_sampling: expected 'held' or 'exact', got {noise_sampling!r}")
    F, Q = (_held if noise_sampling == "held" else _van_loan)(A_s, G_s, dt)
    rail_rows = np.array([ir + 2 * k for k in range(4)])
    R = np.asarray(noise, dtype=float) ** 2
    return SmootherModel(F, Q, H_s, R, tuple(channels), rail_rows, s[rail_rows], float(dt), float(speed), s)
