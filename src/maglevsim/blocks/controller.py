"""The PD controller of one magnet (eq. 17).

``G_PD(s) = K_p + K_D s / (tau_D s + 1)``; its gain rises from ``K_p`` at DC to
``K_p + K_D / tau_D`` at high frequency.

Loop sign (docs/model.md): the paper writes ``-u/y = G_PD``; with the sensor output growing with the gap
and ``K_i > 0``, the stable loop is ``u = +G_PD s``. ``sign=-1`` gives the literal reading.

Realization: one state ``x`` [V], the sensor signal low-passed by ``1/(tau_D s + 1)``::

    tau_D x' = -x + s,    u = sign ((K_p + K_D/tau_D) s - (K_D/tau_D) x)
"""

from __future__ import annotations

import numpy as np

from ..parameters import Parameters
from ..system import LinearSystem

__all__ = ["pd_controller"]


def pd_controller(p: Parameters, corner: int, sign: float = 1.0) -> LinearSystem:
    """PD controller of corner ``corner``: input ``s<k>`` [V], output ``u<k>`` [V].

    Parameters
    ----------
    p : Parameters
        Its ``K_p`` [V/V], ``K_D`` [V s/V] and ``tau_D`` [s] are used.
    corner : int
        Corner number 1..4; names the signals ``s<k>``, ``u<k>`` and the state ``pd<k>``.
    sign : float, [-]
        Multiplies the output: ``+1`` closes ``u = +G_PD s`` (the model's sign), ``-1`` the
        printed ``u = -G_PD s``.

    Returns
    -------
    LinearSystem
        One state, the derivative filter's.
    """
    k, tau = corner, p.tau_D
    A = np.array([[-1.0 / tau]])
    B = np.array([[1.0 / tau]])
    C = np.array([[-sign * p.K_D / tau]])
    D = np.array([[sign * (p.K_p + p.K_D / tau)]])
    return LinearSystem(A, B, C, D, (f"s{k}",), (f"u{k}",), (f"pd{k}",), {f"u{k}": "V"}, {f"s{k}": "V"})
