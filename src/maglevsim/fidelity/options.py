"""Settings of the higher-fidelity models: sampling, the magnet's static load, limits, solver.

One frozen :class:`ModelOptions` carries every setting; the models read what they need and ignore
the rest, so a caller can switch model by name without changing its settings. From a file or a
command line, :meth:`ModelOptions.from_mapping` reads quantities with their units::

    sample_rate = "1.82 kHz"      # digital controller (sampled models)
    discretization = "tustin"     # PD controller: tustin, zoh, forward, backward, matched
    static_load = "367.875 N"     # F_0 per magnet (nonlinear magnet); default m g / 4
    current_limit = "10 A"        # amplifier saturation +-I_max; "off" for none (default)
    slew_limit = "20000 A/s"      # amplifier slew limit; "off" for none (default)
    contact_gap = "0 mm"          # physical gap at which contact happens; "off": no check
    on_contact = "stop"           # stop | continue (penalty contact)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Mapping

from ..errors import ParameterError
from ..units import parse_quantity, to_si

__all__ = ["MODELS", "DISCRETIZATIONS", "ModelOptions", "OPTION_SPEC"]

#: Model names, in order of fidelity. ``sampled-nonlinear`` combines both refinements.
MODELS: tuple[str, ...] = ("linear", "sampled", "nonlinear", "sampled-nonlinear")

#: PD discretizations offered for the sampled models.
DISCRETIZATIONS: tuple[str, ...] = ("tustin", "zoh", "forward", "backward", "matched")

#: key -> (kind for :func:`maglevsim.units.parse_quantity` or "choice", unit, description).
OPTION_SPEC: dict[str, tuple[str, str, str]] = {
    "sample_rate": ("frequency", "Hz", "sampling rate of the digital controller (sampled models)"),
    "discretization": ("choice", "", "PD discretization: " + ", ".join(DISCRETIZATIONS)),
    "static_load": ("force", "N", "static load per magnet F_0 (nonlinear magnet); default m g / 4"),
    "gravity": ("acceleration", "m/s^2", "gravity for the default static load"),
    "current_limit": ("current", "A", "amplifier current saturation +-I_max; off by default"),
    "slew_limit": ("current_rate", "A/s", "amplifier slew-rate limit |di/dt|; off by default"),
    "contact_gap": ("length", "m", "physical gap c_0 + g at which contact happens (0, or a landing clearance)"),
    "on_contact": ("choice", "", "what happens at contact: stop | continue"),
    "contact_stiffness": ("stiffness", "N/m", "penalty stiffness of the contact (on_contact = continue)"),
    "contact_damping_ratio": ("dimensionless", "", "penalty damping, fraction of critical for m/4"),
    "solver": ("choice", "", "stiff integrator of the continuous nonlinear model: Radau | BDF"),
    "rtol": ("dimensionless", "", "relative tolerance of the stiff integrator"),
    "atol": ("dimensionless", "", "absolute tolerance, as a fraction of each state's natural scale"),
    "max_step": ("time", "s", "largest integrator step (continuous) or sub-step (sampled stepping)"),
}

_CHOICES = {
    "discretization": DISCRETIZATIONS,
    "on_contact": ("stop", "continue"),
    "solver": ("Radau", "BDF"),
}
_OPTIONAL = ("static_load", "current_limit", "slew_limit", "contact_gap", "max_step")


@dataclass(frozen=True)
class ModelOptions:
    """Every setting of the fidelity models (SI units; frequencies in Hz).

    Each quantity may be given as an SI float, a pint Quantity or a string with its unit
    (``sample_rate="1.82 kHz"``), converted once here (kind from :data:`OPTION_SPEC`); a wrong
    dimension raises :class:`~maglevsim.ParameterError` naming the key.

    Parameters
    ----------
    sample_rate : float, [Hz]
        The digital controller's rate; the rig's is 1.82 kHz (docs/model.md).
    discretization : str
        How the PD controller (eq. 17) becomes a difference equation: ``"tustin"`` (bilinear,
        default), ``"zoh"``, ``"forward"`` or ``"backward"`` Euler, ``"matched"`` pole-zero.
    static_load : float or None, [N]
        ``F_0``, the static load per magnet of the nonlinear force law; None gives ``m g / 4``.
    gravity : float, [m/s^2]
    current_limit : float or None, [A]
        Amplifier saturation: the coil current stays within ``+-current_limit`` (a hard stop on
        the amplifier's current state, :mod:`~maglevsim.fidelity.limits`).
    slew_limit : float or None, [A/s]
        Amplifier slew limit on ``|di/dt|``.
    contact_gap : float or None, [m]
        Contact happens when the physical gap ``c_0 + g_k`` of a corner falls to this value (0: the
        magnet touches the rail; a positive value: a landing skid or wear plate touches first).
        None switches contact detection off.
    on_contact : {"stop", "continue"}
        ``"stop"`` ends the record at the first contact; ``"continue"`` goes on with a penalty
        contact (a one-sided spring and damper acting at the corner while the gap is below
        ``contact_gap``).
    contact_stiffness : float, [N/m]
        Penalty spring (default 1e8 N/m: 12 um of penetration under the 1.2 kN a Table 1 magnet
        pulls at zero gap).
    contact_damping_ratio : float, [-]
        Penalty damper as a fraction of critical damping of a quarter of the body's mass.
    solver : {"Radau", "BDF"}
    rtol : float
        Relative tolerance of the stiff integrator (default 1e-8).
    atol : float
        Absolute tolerance per state, as a fraction of the state's natural scale (``c_0`` for
        positions, ``c_0 / (w_v/2)`` and ``c_0 / (l_v/2)`` for angles, 100/s times those for
        rates, ``|K_z| c_0 / K_i`` for currents, ``K_sense c_0`` for voltages); default 1e-8.
    max_step : float or None, [s]
        Largest step of the stiff integrator (default: 10 output steps, so that it cannot step
        over a guideway feature); for the sampled models, the largest sub-step of the nonlinear
        stepping (default: the pieces between sampling events and output times).
    """

    sample_rate: float = 1820.0
    discretization: str = "tustin"
    static_load: float | None = None
    gravity: float = 9.81
    current_limit: float | None = None
    slew_limit: float | None = None
    contact_gap: float | None = 0.0
    on_contact: str = "stop"
    contact_stiffness: float = 1e8
    contact_damping_ratio: float = 0.5
    solver: str = "Radau"
    rtol: float = 1e-8
    atol: float = 1e-8
    max_step: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _CHOICES:
                if v not in _CHOICES[f.name]:
                    raise ParameterError(f"{f.name}: expected one of {', '.join(_CHOICES[f.name])}, got {v!r}")
                continue
            if v is None and f.name in _OPTIONAL:
                continue
            object.__setattr__(self, f.name, to_si(v, OPTION_SPEC[f.name][0], name=f.name, error=ParameterError))
        checks = [
            ("sample_rate", lambda v: v > 0, "> 0 Hz"),
            ("static_load", lambda v: v is None or v > 0, "> 0 N (the magnets carry the vehicle)"),
            ("gravity", lambda v: v > 0, "> 0"),
            ("current_limit", lambda v: v is None or v > 0, "> 0 A"),
            ("slew_limit", lambda v: v is None or v > 0, "> 0 A/s"),
            ("contact_gap", lambda v: v is None or v >= 0, ">= 0 m"),
            ("contact_stiffness", lambda v: v > 0, "> 0 N/m"),
            ("contact_damping_ratio", lambda v: v >= 0, ">= 0"),
            ("rtol", lambda v: 0 < v < 1, "between 0 and 1"),
            ("atol", lambda v: v > 0, "> 0"),
            ("max_step", lambda v: v is None or v > 0, "> 0 s"),
        ]
        for key, ok, expected in checks:
            if not ok(getattr(self, key)):
                raise ParameterError(f"{key}: expected {expected}, got {getattr(self, key)!r}")

    def replace(self, **changes) -> "ModelOptions":
        """A copy with some settings changed; an unknown key raises ParameterError.

        Parameters
        ----------
        **changes : float, str, pint.Quantity or None
            Key of :data:`OPTION_SPEC` -> new value (an SI float, a quantity or a string with
            its unit; a name for the choices; None to switch an optional limit off).

        Returns
        -------
        ModelOptions
        """
        unknown = sorted(set(changes) - set(OPTION_SPEC))
        if unknown:
            raise ParameterError(f"{unknown[0]}: unknown model option; expected one of {', '.join(OPTION_SPEC)}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str = "", base: "ModelOptions | None" = None) -> "ModelOptions":
        """Options from a mapping of key -> quantity string (``"1.82 kHz"``, ``"10 A"``, ``"off"``).

        Keys not given keep ``base`` (the defaults). Nothing is half-read: the first bad key raises
        :class:`~maglevsim.ParameterError` naming it.

        Parameters
        ----------
        data : mapping str -> str
            Key of :data:`OPTION_SPEC` -> quantity with its unit, a choice, or ``"off"``.
        where : str
            File name put in front of error messages.
        base : ModelOptions, optional
            Values of the keys not given; default the defaults.

        Returns
        -------
        ModelOptions
        """
        prefix = f"{where}: " if where else ""
        values: dict = {}
        for key, raw in data.items():
            if key not in OPTION_SPEC:
                raise ParameterError(f"{prefix}{key}: unknown model option; expected one of {', '.join(OPTION_SPEC)}")
            kind = OPTION_SPEC[key][0]
            if kind == "choice":
                values[key] = raw
            elif key in _OPTIONAL and isinstance(raw, str) and raw.strip().lower() in ("off", "none"):
                values[key] = None
            else:
                values[key] = parse_quantity(key, raw, kind, error=ParameterError, where=where)
        try:
            return dataclasses.replace(base or cls(), **values)
        except ParameterError as exc:
            raise ParameterError(f"{prefix}{exc}") from None
