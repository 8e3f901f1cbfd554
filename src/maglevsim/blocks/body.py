"""The vehicle body: heave, roll and pitch on four magnets (eqs. 4-10, 18).

Corner numbering and signs: :mod:`maglevsim.geometry` (the sketch, and ``W`` of eq. 4).

``z`` up, ``phi`` roll, ``theta`` pitch; corner k moves ``(W q)_k`` up (eq. 4), its clearance
deviation is ``c = -W q`` (eqs. 3, 5), and with the guideway irregularity ``h`` (positive widens
the gap) its effective gap deviation is ``g = c + h``. Magnet force (eq. 2) ``f = K_z g + K_i i``.
"""

from __future__ import annotations

import numpy as np

from ..geometry import kinematic_matrix
from ..parameters import Parameters
from ..system import LinearSystem, series_names

__all__ = ["kinematics", "body"]


def kinematics(p: Parameters) -> np.ndarray:
    """The matrix ``W`` of eq. 4 for the vehicle ``p`` (:func:`maglevsim.geometry.kinematic_matrix`).

    Parameters
    ----------
    p : Parameters
        Its ``w_v`` and ``l_v`` [m] are used.

    Returns
    -------
    W : ndarray, shape (4, 3), [m/m, m/rad, m/rad]
        Corner displacements ``W q`` from ``q = [z, phi, theta]``.
    """
    return kinematic_matrix(p.w_v, p.l_v)


def body(p: Parameters) -> LinearSystem:
    """The rigid body of eqs. 6-10 with the outputs of eqs. 5 and 18.

    Parameters
    ----------
    p : Parameters
        ``m``, ``I_xx``, ``I_yy``, ``w_v``, ``l_v``, ``K_z``, ``K_i``.

    Notes
    -----
    States ``[z, phi, theta, z', phi', theta']`` [m, rad, rad, m/s, rad/s, rad/s].
    Inputs ``h1..h4`` [m] (irregularity under each magnet), ``i1..i4`` [A] (coil currents).
    Outputs ``c1..c4`` [m], ``g1..g4`` [m], ``a1..a4`` [m/s^2] (eq. 18), ``z, phi, theta``.

    ``M q'' = W^T (K_z (-W q + h) + K_i i)``  (eq. 8).
    """
    W = kinematics(p)
    Minv = np.diag([1.0 / p.m, 1.0 / p.I_xx, 1.0 / p.I_yy])
    stiff = -Minv @ W.T @ W * p.K_z            # q'' from q     (eq. 8, first term)
    from_h = Minv @ W.T * p.K_z                # q'' from h     (eq. 8, second term)
    from_i = Minv @ W.T * p.K_i                # q'' from i     (eq. 8, third term)
    Z3, I3 = np.zeros((3, 3)), np.eye(3)
    A = np.block([[Z3, I3], [stiff, Z3]])                      # eq. 10, A_m
    B = np.block([[np.zeros((3, 8))], [from_h, from_i]])       # eq. 10, [B_mh, B_mi]
    Z43, Z44 = np.zeros((4, 3)), np.zeros((4, 4))
    I4 = np.eye(4)
    C = np.vstack([
        np.hstack([-W, Z43]),                # c = -W q           (eqs. 3, 5)
        np.hstack([-W, Z43]),                # g = c + h
        np.hstack([W @ stiff, Z43]),         # a = W q''          (eq. 18)
        np.hstack([I3, Z3]),                 # z, phi, theta
    ])
    D = np.vstack([
        np.hstack([Z44, Z44]),
        np.hstack([I4, Z44]),
        np.hstack([W @ from_h, W @ from_i]),
        np.zeros((3, 8)),
    ])
    outputs = series_names("c") + series_names("g") + series_names("a") + ("z", "phi", "theta")
    units = {**{o: "m" for o in series_names("c") + series_names("g")},
             **{o: "m/s^2" for o in series_names("a")}, "z": "m", "phi": "rad", "theta": "rad"}
    inputs = series_names("h") + series_names("i")
    return LinearSystem(A, B, C, D, inputs, outputs,
                        ("z", "phi", "theta", "z_dot", "phi_dot", "theta_dot"), units,
                        {**{k: "m" for k in series_names("h")}, **{k: "A" for k in series_names("i")}})
