"""A nonlinear magnet consistent with Table 1 (docs/model.md, "A nonlinear magnet").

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

A vehicle off its design point (docs/model.md, "A vehicle off its design point"): the hardware
(``I_b``, ``c_0 + d``) is fixed by the design load ``F_0 = m_design g / 4`` and the design point's
``K_z``, ``K_i``; a vehicle of mass ``m`` puts ``L = m g / 4`` on each magnet. At the nominal gap
the current that carries it solves ``F_0 ((I_b + i_0) / I_b)^2 = L``::

    i_0 = I_b (sqrt(L / F_0) - 1),   K_i' = 2 L / (I_b + i_0) = K_i sqrt(L / F_0),
                                     K_z' = -2 L / (c_0 + d)  = K_z L / F_0

(:func:`operating_point`). The paper's PD loop has no integrator: it cannot hold the nominal gap
with ``i_0``. At DC its current is ``i = K_c g`` with ``K_c = K_amp K_p K_sense`` (the sensor, the
delay and the PD at ``s = 0``), so the vehicle settles where ``f(g, K_c g) = L``; with
``r = sqrt(L / F_0)`` and ``G = c_0 + d`` the square roots of both sides give
``(I_b + K_c g) G = r I_b (G + g)``, a linear equation::

    g* = I_b G (r - 1) / (K_c G - r I_b),    i* = K_c g*

(:func:`pd_equilibrium`): a heavier vehicle hangs lower (``g* > 0``, a wider gap) with more current.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..parameters import Parameters

__all__ = ["MagnetLaw", "magnet_law", "UnphysicalMagnetWarning", "PLAUSIBLE_D_OVER_C0", "OperatingPoint",
           "operating_point", "pd_equilibrium"]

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
    """The force law of docs/model.md for parameters ``p`` and the magnets' design load.

    The law is the hardware: it is fixed by the design load ``F_0`` and the design point's
    ``K_z``, ``K_i``. The weight the magnets carry is the vehicle's own (``p.m``): a
    ``static_load`` other than ``p.m g / 4`` is a vehicle off its design point (module docstring).

    Parameters
    ----------
    p : Parameters
        Gives ``K_z``, ``K_i`` (linearization at the design point), ``c_0`` and ``m``.
    static_load : float, [N], optional
        ``F_0``, the design load per magnet; default ``m g / 4`` (the vehicle on its design point).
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


@dataclass(frozen=True)
class OperatingPoint:
    """A vehicle's operating point at the nominal gap, with the magnets of its design load.

    Parameters
    ----------
    params : Parameters
        The vehicle with ``K_z``, ``K_i`` linearized at this point (the rest as given).
    current : float, [A]
        ``i_0``, the coil current that carries the vehicle at the nominal gap (0 on design).
    design_load : float, [N]
        ``F_0 = m_design g / 4``, what the magnets were made for.
    load : float, [N]
        ``m g / 4``, what each magnet carries.
    """

    params: Parameters
    current: float
    design_load: float
    load: float


def _design_law(params: Parameters, design_mass: float | None, gravity: float) -> tuple[MagnetLaw, float]:
    if design_mass is not None and not (np.isfinite(design_mass) and design_mass > 0):
        raise ParameterError(f"design_mass: expected a mass > 0 kg, got {design_mass!r}")
    F_0 = None if design_mass is None else float(design_mass) * gravity / 4.0
    return magnet_law(params, F_0, gravity=gravity, warn=False), params.m * gravity / 4.0


def operating_point(params: Parameters, design_mass: float | None = None, *, gravity: float = 9.81) -> OperatingPoint:
    """The operating point of a vehicle of mass ``params.m`` on magnets made for ``design_mass``.

    The equilibrium current ``i_0`` at the nominal gap and the linearization there (module
    docstring; docs/model.md, "A vehicle off its design point")::

        F_0 ((I_b + i_0) / I_b)^2 = m g / 4,   K_i' = 2 (m g / 4) / (I_b + i_0),   K_z' = -2 (m g / 4) / (c_0 + d)

    Parameters
    ----------
    params : Parameters
        The vehicle: its mass ``m`` (what it carries), and ``K_z``, ``K_i`` of the design point.
    design_mass : float, [kg], optional
        The mass the magnets were designed for (``F_0 = design_mass g / 4``); default ``params.m``
        (on design: the point is ``g = i = 0`` and ``params`` come back unchanged).
    gravity : float, [m/s^2]

    Returns
    -------
    OperatingPoint

    Raises
    ------
    ParameterError
        A design mass that is not > 0.
    """
    law, L = _design_law(params, design_mass, gravity)
    r = np.sqrt(L / law.F_0)
    i_0 = law.I_b * (r - 1.0)
    moved = params if design_mass is None or L == law.F_0 else params.replace(
        K_z=-2.0 * L / law.gap_eq, K_i=2.0 * L / (law.I_b + i_0))
    return OperatingPoint(moved, float(i_0), law.F_0, L)


def pd_equilibrium(params: Parameters, design_mass: float | None = None, *,
                   gravity: float = 9.81) -> tuple[float, float]:
    """Where the paper's PD loop holds the nonlinear magnet: gap deviation and current at rest.

    The loop has no integrator: at DC the current is ``i = K_amp K_p K_sense g``, and the weight
    ``m g / 4`` is carried at the gap ``g*`` with ``f(g*, i*) = m g / 4`` (module docstring).

    Parameters
    ----------
    params : Parameters
        The vehicle (its mass, the design point's ``K_z``, ``K_i``, the loop's gains).
    design_mass : float, [kg], optional
        The magnets' design mass; default ``params.m`` (then ``g* = i* = 0``).
    gravity : float, [m/s^2]

    Returns
    -------
    g : float, [m]
        Gap deviation from ``c_0`` (positive: wider) of each corner.
    i : float, [A]
        Coil current of each corner.
    """
    law, L = _design_law(params, design_mass, gravity)
    K_c = params.K_amp * params.K_p * params.K_sense
    r, G = np.sqrt(L / law.F_0), law.gap_eq
    g = law.I_b * G * (r - 1.0) / (K_c * G - r * law.I_b)
    return float(g), float(K_c * g)
