"""The current-mode amplifier of one magnet (eq. 11).

``i/u = K_amp w_a^2 / (s^2 + 2 zeta_amp w_a s + w_a^2)``, ``w_a = 2 pi f_amp``.

Realization in natural units (for conditioning): states ``[i, i'/w_a]``, both in amperes, so
every entry of ``A`` is of the order of ``w_a``::

    d/dt [i, r] = w_a [[0, 1], [-1, -2 zeta]] [i, r] + [0, w_a K_amp] u
"""

from __future__ import annotations

import numpy as np

from ..parameters import Parameters
from ..system import LinearSystem

__all__ = ["amplifier"]


def amplifier(p: Parameters, corner: int) -> LinearSystem:
    """Amplifier of corner ``corner`` (1..4): input ``u<k>`` [V], output ``i<k>`` [A].

    Parameters
    ----------
    p : Parameters
        Its ``K_amp`` [A/V], ``f_amp`` [Hz] and ``zeta_amp`` [-] are used.
    corner : int
        Corner number 1..4; names the signals ``u<k>``, ``i<k>`` and the states.

    Returns
    -------
    LinearSystem
        States ``i<k>`` [A] and ``i<k>_rate`` [A/s].
    """
    w, z = p.w_amp, p.zeta_amp
    A = w * np.array([[0.0, 1.0], [-1.0, -2.0 * z]])
    B = np.array([[0.0], [w * p.K_amp]])
    C = np.array([[1.0, 0.0]])
    D = np.zeros((1, 1))
    k = corner
    return LinearSystem(A, B, C, D, (f"u{k}",), (f"i{k}",), (f"i{k}", f"i{k}_rate"),
                        {f"i{k}": "A"}, {f"u{k}": "V"})
