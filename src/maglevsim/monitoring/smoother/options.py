"""Settings of the full-band smoother (:func:`maglevsim.monitoring.estimate_smoother`).

One frozen :class:`SmootherOptions` carries every setting. Each quantity may be given as an SI
float, a pint Quantity or a string with its unit; from a file or a command line,
:meth:`SmootherOptions.from_mapping` reads quantities with their units::

    controller_rate = "1.82 kHz"      # the vehicle's digital controller
    speed_tolerance = "0.01 %"        # the tachometer's scale error, one standard deviation
    min_height = "1 um"               # smaller steps are not reported
    joint_window = "auto"             # or a time ("2 ms"), or "off" for the whole fit window
    joint_heights = "kinematic"       # or "loop"
    noise = {gap = "2 um", current = "20 mA", acceleration = "0.02 m/s^2"}
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Mapping

from ...errors import InputError
from ...units import to_si

__all__ = ["SmootherOptions", "OPTION_SPEC", "JOINT_HEIGHTS", "NOISE_GROUPS"]

#: How the joints' heights are fitted: on the corners' kinematics (gap plus the acceleration
#: integrated twice, :mod:`.heights`), or by the smoother's model of the loop's response.
JOINT_HEIGHTS: tuple[str, ...] = ("kinematic", "loop")

#: The channel groups of ``noise``: group -> (channel kind, kind for :func:`maglevsim.units.to_si`).
NOISE_GROUPS: dict[str, tuple[str, str]] = {"gap": ("g", "length"), "current": ("i", "current"),
                                            "acceleration": ("a", "acceleration")}

#: key -> (kind for :func:`maglevsim.units.to_si`, or "int", "bool", "text", "choice", "noise";
#: unit; description).
OPTION_SPEC: dict[str, tuple[str, str, str]] = {
    "controller_rate": ("frequency", "Hz", "the vehicle's digital controller's rate; none: a continuous controller"),
    "noise": ("noise", "", "white-noise RMS per channel group (gap, current, acceleration); none: from the record"),
    "threshold": ("dimensionless", "", "joint detection and significance threshold, standard deviations"),
    "min_height": ("length", "m", "smaller steps are not reported"),
    "min_separation": ("length", "m", "two steps on one rail closer than this are one"),
    "rail_scale": ("dimensionless", "", "factor on the rail spectrum's level"),
    "sigma_d": ("acceleration", "m/s^2", "RMS of the body disturbance"),
    "tau_d": ("time", "s", "correlation time of the body disturbance"),
    "drift": ("acceleration_random_walk", "m/s^2.5", "random-walk intensity of the accelerometers' bias"),
    "tolerance": ("length", "m", "the profile's error at the claimed band's longest wave"),
    "anti_aliasing": ("bool", "", "the record is from an anti-aliased logger"),
    "oversample": ("int", "", "phases per sample of a joint's position"),
    "length": ("length", "m", "joint transition length (eq. 19)"),
    "trim": ("time", "s", "left out of the profile at each end of the record"),
    "passes": ("int", "", "rounds of joint detection"),
    "joint_channels": ("text", "", "channel kinds the joints are found and fitted on (g, i, a)"),
    "speed_from_lag": ("bool", "", "correct the record's speed by the front-to-rear lag"),
    "speed_tolerance": ("dimensionless", "", "the tachometer's scale error, one standard deviation; none: not told"),
    "speed_window": ("length", "m", "a record at least twice this long has its speed scale estimated per window"),
    "speed_slip": ("dimensionless", "", "the tachometer's scale's random walk, one standard deviation per window"),
    "speed_band": ("dimensionless", "", "a record whose speed strays more than this from its median is estimated in "
                                        "pieces of nearly constant speed"),
    "min_speed": ("speed", "m/s", "below this speed the record is not estimated (the vehicle stopping, standing)"),
    "cross_talk": ("dimensionless", "", "a step smaller than this fraction of one on the other rail nearby is dropped"),
    "cross_talk_distance": ("length", "m", "how near that other step is"),
    "joint_window": ("time", "s", "a joint's height fitted on this time after each magnet meets it; auto; none"),
    "joint_heights": ("choice", "", "how the joints' heights are fitted: " + ", ".join(JOINT_HEIGHTS)),
    "height_window": ("length", "m", "half the kinematic fit's window, in the track coordinate"),
    "height_rail_scale": ("dimensionless", "", "the kinematic fit's rail level; auto"),
    "height_rail_shortest": ("length", "m", "the kinematic fit's rail's shortest wavelength; auto; none"),
    "calibration_span": ("time", "s", "the calibration reads the record's first this many seconds; none: all"),
    "logger": ("chain", "", "the record's acquisition chain ('butterworth 4 700 Hz', 'linear-phase', "
                            "'linear-phase 3 ms', 'hold'); auto: identified from the record"),
}

#: Keys that may be None ("off" or "none" in a mapping).
_OPTIONAL = ("controller_rate", "noise", "speed_tolerance", "joint_window", "height_rail_shortest", "calibration_span")
#: Keys that may be "auto".
_AUTO = ("joint_window", "height_rail_scale", "height_rail_shortest", "logger")


@dataclass(frozen=True)
class SmootherOptions:
    """Every setting of the full-band smoother (SI units; frequencies in Hz).

    Each quantity may be given as an SI float, a pint Quantity or a string with its unit
    (``controller_rate="1.82 kHz"``), converted once here (kind from :data:`OPTION_SPEC`); a
    wrong dimension or value raises :class:`~maglevsim.errors.InputError` naming the key.

    Parameters
    ----------
    controller_rate : float or None, [Hz]
        The rate of a digital controller: the profile's model is the sampled-data loop at its
        sampling instants (:mod:`maglevsim.monitoring.smoother.sampled`; the record resampled to
        that rate, which must be a ratio of integers up to 1000 of the record's); the joints'
        model adds its hold's half period to the loop's delay. Also the calibration's.
    noise : dict or None
        White-noise RMS per channel group: ``gap`` [m], ``current`` [A], ``acceleration``
        [m/s^2]; None: from the record (:func:`maglevsim.monitoring.smoother.noise_levels`); at
        least :data:`maglevsim.monitoring.smoother.NOISE_FLOOR`.
    threshold : float
        Joint detection and significance threshold, in standard deviations of the height.
    min_height : float, [m]
        Smaller steps are not reported.
    min_separation : float, [m]
        Two steps on one rail closer than this are taken as one (more than the vehicle's ``l_v``).
    rail_scale : float
        Factor on the rail spectrum's level
        (:func:`~maglevsim.monitoring.smoother.model.smoother_model`).
    sigma_d : float, [m/s^2]
        RMS of the body disturbance: what the force model is trusted to within.
    tau_d : float, [s]
        Its correlation time.
    drift : float, [m/s^2/sqrt(s)]
        Random-walk intensity of the accelerometers' bias.
    tolerance : float, [m]
        The claimed band's longest wave: where the profile's error from the short end reaches this.
    anti_aliasing : bool
        The record is from an anti-aliased logger (the step templates pass its FIR).
    oversample : int
        Phases per sample of a joint's position.
    length : float, [m]
        Joint transition length (eq. 19).
    trim : float, [s]
        Left out of the profile at each end of the record (the smoother's transient; at most a
        fifth of the record). Records shorter than 0.4 s are refused.
    passes : int
        Rounds of joint detection.
    joint_channels : str
        The channel kinds (``"g"``, ``"i"``, ``"a"``) the joints are found and fitted on.
    speed_from_lag : bool
        Correct the record's speed by the front-to-rear lag
        (:func:`~maglevsim.monitoring.smoother.error_model.lag_speed_scale`: a tachometer's scale
        error, within 5 %), weighted against the tachometer by ``speed_tolerance``.
    speed_tolerance : float or None, [1]
        The tachometer's scale error, one standard deviation (``1e-4``, ``"0.01 %"``). Given, the
        scale applied is the lag's and the tachometer's combined by their variances,
        ``1 + (s - 1) t^2 / (t^2 + sd^2)`` (``s``, ``sd``: the lag's scale and its standard error,
        :func:`~maglevsim.monitoring.smoother.error_model.lag_speed_scale_std`); 0 keeps the
        tachometer. None: the lag's scale itself, the tachometer taken as knowing nothing the lag
        does not. The joints' position error this leaves (``x_std``) is the scale's standard
        error times the distance from the record's start.
    speed_window : float, [m]
        A record at least twice this long has its speed's scale estimated per window of about
        this much track
        (:func:`~maglevsim.monitoring.smoother.error_model.piecewise_speed_scale`): each
        window's lag scale, weighed against ``speed_tolerance`` (the tachometer's constant scale
        error) and ``speed_slip`` (its random walk from window to window); the joints' position
        error (``x_std``) grows with the distance as the windows' scales' errors add up.
    speed_slip : float, [1]
        The tachometer's scale's random walk along a long record (slip, wear): one standard
        deviation of its change from one ``speed_window`` to the next. 0: a constant scale error.
    speed_band : float, [1]
        A record whose speed (smoothed over :data:`~maglevsim.monitoring.smoother.varying.SMOOTH`)
        strays more than this fraction from its median is estimated in pieces (the vehicle
        accelerating, braking, stopping: :mod:`~maglevsim.monitoring.smoother.varying`): each piece's
        speed within ``speed_band`` of its own median, each estimated with the models at its speed.
    min_speed : float, [m/s]
        Where the vehicle is slower than this (stopping, standing at a station), the record is not
        estimated: its joints are not looked for and the profile has no points there
        (``estimate.json``'s ``speed_pieces`` says where).
    cross_talk : float
        A step smaller than this fraction of one on the other rail within ``cross_talk_distance``
        is dropped (the other's response leaking through the body where the vehicle differs).
    cross_talk_distance : float, [m]
    joint_window : float, "auto" or None, [s]
        Fit a joint's height on the first ``joint_window`` seconds after each magnet meets it
        (:func:`~maglevsim.monitoring.smoother.joints.innovation_templates`'s ``early``; found
        and timed on the whole window): there the gaps read the step whatever the vehicle, before
        the loop's response (nonlinear and digital on a real vehicle) grows. ``"auto"``: the
        transition ``length / v`` plus 0.5 ms plus twice the acquisition chain's delay (a causal
        analog low-pass delays and spreads the step's rise). None: the whole fit window.
    joint_heights : {"kinematic", "loop"}
        ``"kinematic"``: each joint's height fitted again on its rail's corners, gap plus the
        acceleration integrated twice (:mod:`maglevsim.monitoring.smoother.heights`: no model of
        the loop, only the sensors), where the record has both at a corner; ``"loop"``: the
        smoother's fit of the loop's response.
    height_window : float, [m]
        Half the kinematic fit's window, in the track coordinate.
    height_rail_scale : float or "auto"
        The kinematic fit's rail level (factor on the rail spectrum's); ``"auto"``: the level of
        highest likelihood over the record's windows
        (:func:`~maglevsim.monitoring.smoother.heights.kinematic_heights`).
    height_rail_shortest : float, None or "auto", [m]
        The kinematic fit's rail's shortest wavelength (None: none); ``"auto"``: chosen with the
        level, by the same likelihood.
    calibration_span : float or None, [s]
        The calibration reads the record's first ``calibration_span`` seconds (the vehicle a run
        carries does not change within it, and the calibration's cost grows with the record);
        None: all of it.
    logger : str, Chain or "auto"
        The record's acquisition chain (:mod:`maglevsim.acquisition`: its text, ``"butterworth 4
        700 Hz"``, or a chain); its analog states are part of the model, the joints' templates
        pass it, a linear-phase delay is taken out of the record's start. ``"auto"``: identified
        from the joints' transients (:mod:`~maglevsim.monitoring.smoother.chain_fit`); a chain told
        whose transients another fits much better is a warning in the estimate's notes.
    """

    controller_rate: float | None = None
    noise: Mapping[str, float] | None = None
    threshold: float = 8.0
    min_height: float = 1e-6
    min_separation: float = 1.0
    rail_scale: float = 1.0
    sigma_d: float = 0.3
    tau_d: float = 0.2
    drift: float = 1e-3
    tolerance: float = 1e-4
    anti_aliasing: bool = True
    oversample: int = 16
    length: float = 0.02
    trim: float = 0.25
    passes: int = 3
    joint_channels: str = "g"
    speed_from_lag: bool = True
    speed_tolerance: float | None = None
    speed_window: float = 200.0
    speed_slip: float = 0.0
    speed_band: float = 0.02
    min_speed: float = 2.0
    cross_talk: float = 0.05
    cross_talk_distance: float = 3.0
    joint_window: float | str | None = "auto"
    joint_heights: str = "kinematic"
    height_window: float = 0.6
    height_rail_scale: float | str = "auto"
    height_rail_shortest: float | str | None = "auto"
    calibration_span: float | None = 60.0
    logger: object = "auto"

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            kind = OPTION_SPEC[f.name][0]
            if v is None and f.name in _OPTIONAL:
                continue
            if v == "auto" and f.name in _AUTO:
                continue
            if kind == "chain":
                from ...acquisition import chain_from_mapping

                object.__setattr__(self, f.name, chain_from_mapping(v))
            elif kind == "choice":
                if v not in JOINT_HEIGHTS:
                    raise InputError(f"{f.name}: expected one of {', '.join(JOINT_HEIGHTS)}, got {v!r}")
            elif kind == "bool":
                if not isinstance(v, bool):
                    raise InputError(f"{f.name}: expected true or false, got {v!r}")
            elif kind == "int":
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise InputError(f"{f.name}: expected a whole number >= 1, got {v!r}")
            elif kind == "text":
                if not isinstance(v, str) or not v or set(v) - set("gia"):
                    raise InputError(f"{f.name}: expected channel kinds among g, i, a (for example 'g'), got {v!r}")
            elif kind == "noise":
                if not isinstance(v, Mapping) or set(v) - set(NOISE_GROUPS) or not v:
                    raise InputError(f"noise: expected a mapping of {', '.join(NOISE_GROUPS)} to quantities, got {v!r}")
                object.__setattr__(self, f.name, {g: to_si(x, NOISE_GROUPS[g][1], name=f"noise.{g}", error=InputError)
                                                  for g, x in v.items()})
            else:
                object.__setattr__(self, f.name, to_si(v, kind, name=f.name, error=InputError))
        tol = self.speed_tolerance
        if tol is not None and not tol >= 0:
            raise InputError(f"speed_tolerance: expected the tachometer's scale error >= 0 (for example 1e-4), "
                             f"got {tol!r}")
        window = self.joint_window
        if window not in (None, "auto") and not window > 0:
            raise InputError(f"joint_window: expected a time > 0 s, 'auto' or None, got {window!r}")
        for key in ("controller_rate", "min_separation", "tolerance", "length", "height_window",
                    "cross_talk_distance", "calibration_span", "speed_window", "speed_band", "min_speed"):
            value = getattr(self, key)
            if value is not None and not value > 0:
                raise InputError(f"{key}: expected a value > 0, got {value!r}")
        for key in ("threshold", "min_height", "rail_scale", "sigma_d", "tau_d", "drift", "trim", "cross_talk",
                    "speed_slip"):
            if not getattr(self, key) >= 0:
                raise InputError(f"{key}: expected a value >= 0, got {getattr(self, key)!r}")

    def replace(self, **changes) -> "SmootherOptions":
        """A copy with some settings changed; an unknown key raises InputError.

        Parameters
        ----------
        **changes : float, str, pint.Quantity or None
            Key of :data:`OPTION_SPEC` -> new value (an SI float, a quantity or a string with its
            unit; a word for the choices; None to switch an optional setting off).

        Returns
        -------
        SmootherOptions
        """
        unknown = sorted(set(changes) - set(OPTION_SPEC))
        if unknown:
            raise InputError(f"{unknown[0]}: unknown smoother option; expected one of {', '.join(OPTION_SPEC)}")
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mapping(cls, data: Mapping, *, where: str = "", base: "SmootherOptions | None" = None) -> "SmootherOptions":
        """Options from a mapping of key -> quantity string (``"1.82 kHz"``, ``"1 um"``, ``"off"``).

        Keys not given keep ``base`` (the defaults). Nothing is half-read: the first bad key raises
        :class:`~maglevsim.errors.InputError` naming it. Quantities with a dimension need their
        unit; the dimensionless ones may be bare numbers; ``"off"`` or ``"none"`` switches an
        optional setting off.

        Parameters
        ----------
        data : mapping str -> str, number, bool or mapping
            Key of :data:`OPTION_SPEC` -> its value.
        where : str
            File name put in front of error messages.
        base : SmootherOptions, optional
            Values of the keys not given; default the defaults.

        Returns
        -------
        SmootherOptions
        """
        from ...units import parse_quantity

        prefix = f"{where}: " if where else ""
        values: dict = {}
        for key, raw in data.items():
            if key not in OPTION_SPEC:
                raise InputError(f"{prefix}{key}: unknown smoother option; expected one of {', '.join(OPTION_SPEC)}")
            kind = OPTION_SPEC[key][0]
            if key in _OPTIONAL and isinstance(raw, str) and raw.strip().lower() in ("off", "none"):
                values[key] = None
            elif key in _AUTO and isinstance(raw, str) and raw.strip().lower() == "auto":
                values[key] = "auto"
            elif kind == "noise" and isinstance(raw, Mapping):
                values[key] = {g: parse_quantity(f"noise.{g}", x, NOISE_GROUPS[g][1], error=InputError, where=where)
                               if g in NOISE_GROUPS else x for g, x in raw.items()}
            elif kind in ("choice", "bool", "int", "text", "noise", "chain"):
                values[key] = raw
            else:
                values[key] = parse_quantity(key, raw, kind, error=InputError, where=where)
        try:
            return dataclasses.replace(base or cls(), **values)
        except InputError as exc:
            raise InputError(f"{prefix}{exc}") from None
