"""Exact discretization of a linear system for a zero- or first-order input hold (Van Loan).

::

    expm([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]) = [[Phi, Ga, Gb], ...]
    zoh:  x[k+1] = Phi x[k] + Ga u[k]
    foh:  x[k+1] = Phi x[k] + (Ga - Gb) u[k] + Gb u[k+1]

and the plain recurrence over it (:func:`propagate_reference`), the reference the fast paths are
checked against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import InputError
from ..system import LinearSystem
from ..units import to_si

__all__ = ["Discrete", "discretize", "propagate_reference"]


@dataclass(frozen=True, eq=False)
class Discrete:
    """Exact discretization ``x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]`` (G1 = 0 for zoh).

    Parameters
    ----------
    Phi : ndarray, shape (n, n)
    G0, G1 : ndarray, shape (n, m)
    dt : float, [s]
    hold : str
    """

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    dt: float
    hold: str


def discretize(sys: LinearSystem, dt: float, hold: str = "foh") -> Discrete:
    """Exact discretization of ``sys`` over ``dt`` for a zero- or first-order input hold.

    Parameters
    ----------
    sys : LinearSystem
    dt : float, [s], >= 0
        Step; an SI float, a pint Quantity or a string with its unit (``"0.1 ms"``). ``dt = 0``
        gives the identity, for propagating to a point inside a step.
    hold : {"foh", "zoh"}

    Returns
    -------
    Discrete
    """
    dt = to_si(dt, "time", name="dt", error=InputError)
    if hold not in ("zoh", "foh"):
        raise InputError(f"hold: expected 'zoh' or 'foh', got {hold!r}")
    if not (np.isfinite(dt) and dt >= 0):
        raise InputError(f"dt: expected a finite step >= 0 s, got {dt!r}")
    n, m = sys.B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = sys.A * dt
    M[:n, n:n + m] = sys.B * dt
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi, Ga, Gb = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    if hold == "zoh":
        return Discrete(Phi, Ga, np.zeros_like(Ga), dt, hold)
    return Discrete(Phi, Ga - Gb, Gb, dt, hold)


def propagate_reference(d: Discrete, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """States ``x[0..N-1]`` by the plain recurrence (a Python loop: the reference path).

    Parameters
    ----------
    d : Discrete
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, m)

    Returns
    -------
    X : ndarray, shape (N, n)
    """
    N = u.shape[0]
    X = np.empty((N, x0.size))
    x = x0.copy()
    f0 = u @ d.G0.T
    f1 = u @ d.G1.T
    X[0] = x
    for k in range(N - 1):
        x = d.Phi @ x + f0[k] + f1[k + 1]
        X[k + 1] = x
    return X


