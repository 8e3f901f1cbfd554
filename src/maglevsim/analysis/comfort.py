"""Ride comfort: the ISO 2631-1 Wk frequency weighting and the weighted values of a transient.

Wk (ISO 2631-1:1997, Annex A, Table A.2; the same constants in ISO 8041) is the weighting of
vertical (z-axis) whole-body acceleration for health, comfort and perception. It is the product
of four second-order factors, ``p = j 2 pi f``, ``w_i = 2 pi f_i``:

- band-limiting high-pass ``1 / (1 + sqrt(2) w1/p + (w1/p)^2)``, ``f1 = 0.4 Hz``
- band-limiting low-pass ``1 / (1 + sqrt(2) p/w2 + (p/w2)^2)``, ``f2 = 100 Hz``
- acceleration-velocity transition ``(1 + p/w3) / (1 + p/(Q4 w4) + (p/w4)^2)``,
  ``f3 = f4 = 12.5 Hz``, ``Q4 = 0.63``
- upward step ``(1 + p/(Q5 w5) + (p/w5)^2) / (1 + p/(Q6 w6) + (p/w6)^2) (w5/w6)^2``,
  ``f5 = 2.37 Hz``, ``Q5 = 0.91``, ``f6 = 3.35 Hz``, ``Q6 = 0.91``

with gain ``K = 1``. Its magnitude reproduces the standard's Table 3 (Wk factors x 1000 at the
nominal one-third-octave frequencies: 1 Hz 482, 2 Hz 531, 4 Hz 967, 8 Hz 1036, 16 Hz 768, ...)
within one unit of the table's last digit.

A joint crossing is a transient, whose plain r.m.s. depends on how long one averages. ISO
2631-1 (6.3) gives two measures for this case, both computed here: the maximum transient
vibration value ``MTVV = max_t0 sqrt(1/tau int_{t0-tau}^{t0} a_w^2 dt)`` with ``tau = 1 s``
(the running r.m.s. of eq. 2, linear integration), and the vibration dose value
``VDV = (int a_w^4 dt)^(1/4)`` (eq. 5) [m/s^1.75].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..system import LinearSystem, connect

__all__ = ["Weighting", "WK", "weighting_response", "weighting_filter", "running_rms", "mtvv", "vdv"]


@dataclass(frozen=True)
class Weighting:
    """Constants of an ISO 2631-1 / ISO 8041 frequency weighting (frequencies in Hz).

    The weighting is ``K * H_h * H_l * H_t * H_s`` (see :func:`weighting_response`).

    Parameters
    ----------
    f1 : float, [Hz]
        Corner of the second-order Butterworth high-pass ``H_h``.
    f2 : float, [Hz]
        Corner of the second-order Butterworth low-pass ``H_l``.
    f3, f4 : float, [Hz]
        Numerator and denominator frequencies of the acceleration-velocity transition ``H_t``.
    Q4 : float, [-]
        Quality factor of ``H_t``'s denominator.
    f5, f6 : float, [Hz]
        Numerator and denominator frequencies of the upward step ``H_s``.
    Q5, Q6 : float, [-]
        Quality factors of ``H_s``'s numerator and denominator.
    K : float, [-]
        Overall gain.
    """

    f1: float
    f2: float
    f3: float
    f4: float
    Q4: float
    f5: float
    Q5: float
    f6: float
    Q6: float
    K: float = 1.0


#: Wk: vertical acceleration (ISO 2631-1:1997, Table A.2).
WK = Weighting(f1=0.4, f2=100.0, f3=12.5, f4=12.5, Q4=0.63, f5=2.37, Q5=0.91, f6=3.35, Q6=0.91)


def weighting_response(f_hz: np.ndarray, w: Weighting = WK) -> np.ndarray:
    """The weighting ``H(j 2 pi f)`` straight from the definition.

    Parameters
    ----------
    f_hz : ndarray, any shape, [Hz]
    w : Weighting
        Default Wk.

    Returns
    -------
    ndarray, complex, shape of ``f_hz``
    """
    p = 2j * np.pi * np.asarray(f_hz, dtype=float)
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (w.f1, w.f2, w.f3, w.f4, w.f5, w.f6))
    with np.errstate(divide="ignore", invalid="ignore"):
        hh = 1.0 / (1.0 + math.sqrt(2) * w1 / p + (w1 / p) ** 2)
    hh = np.where(p == 0, 0.0, hh)
    hl = 1.0 / (1.0 + math.sqrt(2) * p / w2 + (p / w2) ** 2)
    ht = (1.0 + p / w3) / (1.0 + p / (w.Q4 * w4) + (p / w4) ** 2)
    hs = (1.0 + p / (w.Q5 * w5) + (p / w5) ** 2) / (1.0 + p / (w.Q6 * w6) + (p / w6) ** 2) * (w5 / w6) ** 2
    return w.K * hh * hl * ht * hs


def _section(num: tuple[float, float, float], den: tuple[float, float], w0: float, k: int) -> LinearSystem:
    """``(b2 sg^2 + b1 sg + b0) / (sg^2 + a1 sg + a0)`` in ``sg = s / w0``, realized in ``sg`` then
    time-scaled (``A, B`` times ``w0``) so that its entries are O(w0)."""
    b2, b1, b0 = num
    a1, a0 = den
    A = w0 * np.array([[0.0, 1.0], [-a0, -a1]])
    B = w0 * np.array([[0.0], [1.0]])
    C = np.array([[b0 - b2 * a0, b1 - b2 * a1]])
    D = np.array([[b2]])
    return LinearSystem(A, B, C, D, (f"w{k - 1}",), (f"w{k}",), (f"wk{k}_0", f"wk{k}_1"))


def weighting_filter(w: Weighting = WK, *, input: str = "az", output: str = "aw") -> LinearSystem:
    """The weighting as an 8-state :class:`LinearSystem` from ``input`` to ``output`` [m/s^2].

    Each factor is one well-scaled second-order section (see the module docstring); for a factor
    whose corner is infinite (other weightings) use the definition, not this filter.

    Parameters
    ----------
    w : Weighting
        Default Wk.
    input, output : str
        Signal names of the filter's input and output.

    Returns
    -------
    LinearSystem
    """
    if not all(math.isfinite(f) and f > 0 for f in (w.f1, w.f2, w.f3, w.f4, w.f5, w.f6)):
        raise InputError("weighting_filter: every corner frequency must be finite and > 0")
    w1, w2, w3, w4, w5, w6 = (2 * np.pi * f for f in (w.f1, w.f2, w.f3, w.f4, w.f5, w.f6))
    r = math.sqrt(2)
    sections = [
        _section((1.0, 0.0, 0.0), (r, 1.0), w1, 1),                                 # high-pass, sg = s/w1
        _section((0.0, 0.0, 1.0), (r, 1.0), w2, 2),                                 # low-pass, sg = s/w2
        _section((0.0, w4 / w3, 1.0), (1.0 / w.Q4, 1.0), w4, 3),                    # a-v transition, sg = s/w4
        _section((1.0, w5 / (w.Q5 * w6), (w5 / w6) ** 2), (1.0 / w.Q6, 1.0), w6, 4),  # upward step, sg = s/w6
    ]
    sys = connect(sections, ("w0",), ("w4",), name="frequency weighting")
    return LinearSystem(sys.A, sys.B, w.K * sys.C, w.K * sys.D, (input,), (output,), sys.states,
                        {output: "m/s^2"}, {input: "m/s^2"}, sys.state_scale)


def _check(t: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    if t.ndim != 1 or a.shape != t.shape or t.size < 2 or np.any(np.diff(t) <= 0):
        raise InputError(f"t, a: expected increasing times and values of the same 1-D shape, got {t.shape} and {a.shape}")
    return t, a


def running_rms(t: np.ndarray, a: np.ndarray, tau: float = 1.0) -> np.ndarray:
    """Running r.m.s. with linear integration over ``tau`` [s] (ISO 2631-1, eq. 2).

    ``a`` is taken as zero before ``t[0]`` (a record that starts at rest). Trapezoidal rule on
    the given (possibly uneven) samples.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    a : ndarray, shape (N,), [m/s^2] (or any unit)
    tau : float, [s]
        Integration time.

    Returns
    -------
    ndarray, shape (N,), [unit of a]
    """
    t, a = _check(t, a)
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] ** 2 + a[:-1] ** 2) * np.diff(t))])
    before = np.interp(t - tau, t, energy, left=0.0)
    return np.sqrt(np.maximum(energy - before, 0.0) / tau)


def mtvv(t: np.ndarray, a: np.ndarray, tau: float = 1.0) -> float:
    """Maximum transient vibration value: the largest running r.m.s. (ISO 2631-1, eq. 3).

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    a : ndarray, shape (N,), [m/s^2]
    tau : float, [s]

    Returns
    -------
    float, [m/s^2]
    """
    return float(np.max(running_rms(t, a, tau)))


def vdv(t: np.ndarray, a: np.ndarray) -> float:
    """Vibration dose value ``(int a^4 dt)^(1/4)`` (ISO 2631-1, eq. 5).

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    a : ndarray, shape (N,), [m/s^2]

    Returns
    -------
    float, [m/s^1.75]
    """
    t, a = _check(t, a)
    return float(np.sum(0.5 * (a[1:] ** 4 + a[:-1] ** 4) * np.diff(t)) ** 0.25)
