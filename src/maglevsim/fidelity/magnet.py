"""A nonlinear magnet consistent with Table 1 (MODEL.md, "A nonlinear magnet").

The force of one magnet at effective gap deviation ``g`` [m] and coil current ``i`` [A]::

    f(g, i) = F_0 ((I_b + i) / I_b)^2 ((c_0 + d) / (c_0 + d + g))^2

    F_0        static load per magnet (default m g / 4)
    I_b        = 2 F_0 / K_i    the permanent magnets' equivalent bias current
    c_0 + d    = -2 F_0 / K_z   the equivalent gap: the air gap plus the rest of the
                                 magnetic circuit (iron, permanent magnet), as a length of air

Its linearization at ``g = i = 0`` is eq. 2: ``df/dg = -2 F_0 / (c_0 + d) = K_z`` and
``df/di = 2 F_0 / I_b = K_i``. With Table 1, ``I_b = 7.71 A`` and ``c_0 + d = 3.42 mm``.

Plausibility of ``d`` (the checks of :func:`magnet_law`):

- ``c_0 + d <= 0`` is impossible (it would need ``F_0 <= 0`` or ``K_z >= 0``): an error.
- ``d < 0``: the equivalent gap is shorter than the air gap, which no series reluctance gives,
  and the law is singular (infinite force) at the physical gap ``-d > 0``, before the magnet
  touches the rail. Table 1 with the default load is such a case (``d = -0.58 mm``): a warning
  (:class:`UnphysicalMagnetWarning`), and a run that closes a gap that far stops there.
- ``d > 10 c_0``: implausible (the rest of the circuit would be ten air gaps long; the magnet
  would hardly feel its gap): a warning.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..parameters import Parameters

__all__ = ["MagnetLaw", "magnet_law", "UnphysicalMagnetWarning", "PLAUSIBLE_D_OVER_C0"]

#: Largest plausible ``d / c_0``.
PLAUSIBLE_D_OVER_C0 = 10.0


class UnphysicalMagnetWarning(UserWarning):
    """The load and Table 1 imply an equivalent gap that no real magnetic circuit has."""


@dataclass(frozen=True)
class MagnetLaw:
    """The force law of one magnet (module docstring).

    Parameters
    ----------
    F_0 : float, [N]
        Static load per magnet, balanced at ``g = i = 0``.
    I_b : float, [A]
        Equivalent bias current ``2 F_0 / K_i``.
    gap_eq : float, [m]
        Equivalent gap ``c_0 + d = -2 F_0 / K_z``.
    c_0 : float, [m]
        Nominal air gap.
    """

    F_0: float
    I_b: float
    gap_eq: float
    c_0: float

    @property
    def d(self) -> float:
        """The circuit's extra equivalent length ``d`` [m] (negative with Table 1)."""
        return self.gap_eq - self.c_0

    @property
    def singular_gap(self) -> float:
        """Physical gap ``c_0 + g`` [m] at which the law is singular (``-d``; <= 0 if never reached)."""
        return -self.d

    @property
    def K_z(self) -> float:
        """Linearized stiffness ``-2 F_0 / (c_0 + d)`` [N/m]."""
        return -2.0 * self.F_0 / self.gap_eq

    @property
    def K_i(self) -> float:
        """Linearized actuator constant ``2 F_0 / I_b`` [N/A]."""
        return 2.0 * self.F_0 / self.I_b

    def force(self, g: np.ndarray, i: np.ndarray) -> np.ndarray:
        """Total force [N] (upward, attractive) at gap deviation ``g`` [m] and current ``i`` [A].

        Parameters
        ----------
        g : ndarray, [m]
            Gap deviation from ``gap_eq`` (positive widens the gap).
        i : ndarray, [A]
            Current deviation from ``I_b``; broadcast with ``g``.

        Returns
        -------
        ndarray, broadcast shape of ``g`` and ``i``, [N]
        """
        a = (self.I_b + np.asarray(i, dtype=float)) / self.I_b
        b = self.gap_eq / (self.gap_eq + np.asarray(g, dtype=float))
        return self.F_0 * a * a * b * b

    def partials(self, g: np.ndarray, i: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(f, df/dg, df/di)`` [N, N/m, N/A] at ``(g, i)``.

        Parameters
        ----------
        g : ndarray, [m]
            Gap deviation from ``gap_eq``.
        i : ndarray, [A]
            Current deviation from ``I_b``; broadcast with ``g``.

        Returns
        -------
        f : ndarray, [N]
        df_dg : ndarray, [N/m]
        df_di : ndarray, [N/A]
        """
        g = np.asarray(g, dtype=float)
        i = np.asarray(i, dtype=float)
        a = (self.I_b + i) / self.I_b
        b = self.gap_eq / (self.gap_eq + g)
        f = self.F_0 * a * a * b * b
        return f, -2.0 * f / (self.gap_eq + g), 2.0 * self.F_0 * a * b * b / self.I_b


def magnet_law(p: Parameters, static_load: float | None = None, *, gravity: float = 9.81,
               warn: bool = True) -> MagnetLaw:
    """The force law of MODEL.md for parameters ``p`` and a static load per magnet.

    Parameters
    ----------
    p : Parameters
        Gives ``K_z``, ``K_i``, ``c_0`` and ``m``.
    static_load : float, [N], optional
        ``F_0``; default ``m g / 4`` (the vehicle shared by four magnets).
    gravity : float, [m/s^2]
    warn : bool
        Emit :class:`UnphysicalMagnetWarning` where ``d < 0`` or ``d > 10 c_0``.

    Raises
    ------
    ParameterError
        If ``F_0 <= 0`` or the equivalent gap ``c_0 + d`` is not positive.
    """
    F_0 = p.m * gravity / 4.0 if static_load is None else float(static_load)
    if not (np.isfinite(F_0) and F_0 > 0):
        raise ParameterError(f"static_load: expected a load > 0 N per magnet, got {F_0!r}")
    gap_eq = -2.0 * F_0 / p.K_z
    if not gap_eq > 0:
        raise ParameterError(f"static_load: the equivalent gap c_0 + d = -2 F_0 / K_z = {gap_eq:.4g} m must be > 0")
    law = MagnetLaw(F_0=F_0, I_b=2.0 * F_0 / p.K_i, gap_eq=gap_eq, c_0=p.c_0)
    if warn:
        d = law.d
        if d < 0:
            warnings.warn(
                f"static load {F_0:.4g} N with K_z = {p.K_z * 1e-3:.4g} N/mm gives an equivalent gap c_0 + d = "
                f"{gap_eq * 1e3:.3f} mm shorter than c_0 = {p.c_0 * 1e3:.3f} mm (d = {d * 1e3:.3f} mm < 0): the force "
                f"law is singular at a physical gap of {-d * 1e3:.3f} mm, before the magnet touches the rail",
                UnphysicalMagnetWarning, stacklevel=2)
        elif d > PLAUSIBLE_D_OVER_C0 * p.c_0:
            warnings.warn(
                f"static load {F_0:.4g} N with K_z = {p.K_z * 1e-3:.4g} N/mm gives d = {d * 1e3:.3f} mm, more than "
                f"{PLAUSIBLE_D_OVER_C0:g} c_0: an implausibly long magnetic circuit", UnphysicalMagnetWarning,
                stacklevel=2)
    return law
