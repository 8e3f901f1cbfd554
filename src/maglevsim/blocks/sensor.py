"""The gap sensor of one corner: anti-aliasing filter (eq. 12), then sampling delay (eq. 13).

The sensor sees the effective gap under it, ``c_k + hs_k`` (``hs_k`` the irregularity under the
sensor; the paper's case is ``hs_k = h_k``), and its output is ``s_k`` [V] (eq. 14).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..parameters import Parameters
from ..system import LinearSystem, connect

__all__ = ["anti_aliasing_filter", "sampling_delay", "sensor", "pade3"]


def anti_aliasing_filter(p: Parameters, corner: int) -> LinearSystem:
    """``K_sense w_af / (s + w_af)`` on ``c<k> + hs<k>`` (eq. 12); output ``sf<k>`` [V].

    State: the filtered voltage itself [V].

    Parameters
    ----------
    p : Parameters
        Its ``K_sense`` [V/m] and ``f_af`` [Hz] are used.
    corner : int
        Corner number 1..4; names the inputs ``c<k>``, ``hs<k>`` [m] and the output.
    """
    k, w = corner, p.w_af
    A = np.array([[-w]])
    B = np.array([[w * p.K_sense, w * p.K_sense]])
    C = np.array([[1.0]])
    D = np.zeros((1, 2))
    return LinearSystem(A, B, C, D, (f"c{k}", f"hs{k}"), (f"sf{k}",), (f"sf{k}",), {f"sf{k}": "V"},
                        {f"c{k}": "m", f"hs{k}": "m"})


def pade3() -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the 3rd-order Pade approximant of ``exp(-p)``.

    ``(120 - 60 p + 12 p^2 - p^3) / (120 + 60 p + 12 p^2 + p^3)`` (eq. 13 with docs/model.md's
    correction: the printed ``24 tau_s s^2`` is ``24 tau_s^2 s^2``). Coefficients highest power first.
    """
    return np.array([-1.0, 12.0, -60.0, 120.0]), np.array([1.0, 12.0, 60.0, 120.0])


def sampling_delay(p: Parameters, corner: int) -> LinearSystem:
    """The all-pass Pade delay ``exp(-tau_s s)`` (eq. 13 corrected); ``sf<k>`` -> ``s<k>`` [V].

    Realization: the controllable form of ``G(p) = -1 + (24 p^2 + 240) / (p^3 + 12 p^2 + 60 p + 120)``
    in the normalized variable ``p = tau_s s``, diagonally balanced (scipy ``matrix_balance``
    of ``[[A, B], [C, D]]``) so that its entries are O(10), then divided by ``tau_s``. The companion
    form in ``s`` would carry ``120 / tau_s^3 ~ 1e15`` and ruin the closed loop's conditioning.

    Parameters
    ----------
    p : Parameters
        Its ``tau_s`` [s] is used.
    corner : int
        Corner number 1..4; names the input ``sf<k>``, the output ``s<k>`` and the three states.
    """
    k, T = corner, p.tau_s
    Ac = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-120.0, -60.0, -12.0]])
    Bc = np.array([[0.0], [0.0], [1.0]])
    Cc = np.array([[240.0, 0.0, 24.0]])
    Dc = np.array([[-1.0]])
    big = np.block([[Ac, Bc], [Cc, Dc]])
    _, (scale, _) = scipy.linalg.matrix_balance(big, permute=False, separate=True)
    sx, su = scale[:3], scale[3]
    S = np.diag(sx)
    Si = np.diag(1.0 / sx)
    A = Si @ Ac @ S / T
    B = Si @ Bc * su / T
    C = Cc @ S / su
    D = Dc
    return LinearSystem(A, B, C, D, (f"sf{k}",), (f"s{k}",), tuple(f"delay{k}_{j}" for j in range(3)),
                        {f"s{k}": "V"}, {f"sf{k}": "V"})


def sensor(p: Parameters, corner: int) -> LinearSystem:
    """Filter then delay (eq. 14): inputs ``c<k>, hs<k>`` [m], output ``s<k>`` [V].

    Parameters
    ----------
    p : Parameters
        Its ``K_sense``, ``f_af`` and ``tau_s`` are used.
    corner : int
        Corner number 1..4.
    """
    k = corner
    key = (p.K_sense, p.f_af, p.tau_s, k)
    block = _SENSORS.get(key)
    if block is None:
        block = connect([anti_aliasing_filter(p, k), sampling_delay(p, k)], (f"c{k}", f"hs{k}"), (f"s{k}",),
                        name=f"sensor {k}")
        if len(_SENSORS) >= 256:
            _SENSORS.clear()
        _SENSORS[key] = block
    return block


#: The sensors built so far, by ``(K_sense, f_af, tau_s, corner)`` (a :class:`LinearSystem` is
#: read-only): a campaign that varies other parameters builds every closed loop with the same four.
_SENSORS: dict = {}
