"""A simulated survey of a line: many passes by a fleet over a guideway that changes with time.

``maglevsim line survey SURVEY.toml --out survey/`` (:func:`run_survey`). The survey file (TOML,
a unit on every quantity; ``src/maglevsim/line/data/tiny_survey.toml`` is a small one)::

    [survey]
    line = "tiny_line.toml"        # the line file, relative to this file
    days = 3                       # days 0 .. days - 1
    passes_per_day = 2
    seed = 7                       # of every draw
    start_date = "2025-03-03"      # day 0 (UTC; default 2025-01-01)
    hours = ["06:00", "22:00"]     # the passes of a day spread evenly over these hours (default)

    [pass]
    start = ["0 m", "400 m"]       # the true start's chainage: uniform on a range, or one value (default the line's start)
    duration = "20 s"              # default: to the line's end
    sample_rate = "10 kHz"         # of the simulation (default 10 kHz)

    [speed]                        # the operating speed: the line's profile (or `cruise`) times `scale`,
    scale = [0.9, 1.0]             #   drawn per pass; acceleration from a station and braking to the next,
    acceleration = "1 m/s^2"       #   `dwell` at every station the pass stops at
    braking = "1 m/s^2"
    dwell = "30 s"
    cruise = "20 m/s"              # only where the line has no [[speed_profile]]

    [fleet]
    vehicles = 4
    params = "vehicle.toml"        # optional; default Table 1
    load = ["0 kg", "15 kg"]       # each pass's load, uniform
    spread = { m = 0.03, f_amp = 0.05, tau_s = 0.1 }   # relative standard deviation across vehicles

    [odometer]                     # each pass's tachometer: (1 + e) (1 + s(t)) v + n
    scale_error = "0.2 %"          # e ~ N(0, scale_error^2), per pass
    slip = "0.05 %"                # s(t): RMS of the slowly varying slip (Ornstein-Uhlenbeck) ...
    slip_time = "10 s"             #   ... and its correlation time
    start_error = "0.5 m"          # the nominal start's error, N(0, start_error^2)
    noise = "0 m/s"                # RMS of the white noise n

    [joints]
    deviation = "0.1 mm"           # true initial step = the line's as-built step + N(0, deviation^2)

    [[change]]                     # the guideway's changes (see below)
    kind = "joint_growth"
    chainage = "412 m"             # the joint nearest (within 1 m) on `rail`, or its `joint = 21`
    rail = "left"
    from_day = 1
    rate = "0.1 mm/day"

    [noise]                        # a scenario's [noise] keys (maglevsim.scenario), without seed:
    gap = "2 um"                   #   each pass draws its own; [noise.logger] gain_error and *_offset
    logging_rate = "2 kHz"         #   are the vehicles' sensor calibration (maglevsim.line.fleet)

    [model]                        # a scenario's [model] keys; default kind sampled-nonlinear
    kind = "linear"

    [roughness]                    # optional: a scenario's [guideway.random] keys, without seed
    spectrum = "german-low"
    band = ["1 m", "80 m"]

Changes (:mod:`.evolution`): ``joint_growth`` (``rate`` per day or week, signed, from
``from_day``), ``settlement`` (``chainage``, ``depth``, ``from_day``, ``days``, ``width`` the
dip's half-width, default 25 m, ``rail`` default both), ``maintenance`` (the joint, ``day``, the new
joint's ``step`` default 0, ``shift`` default 0 m), ``thermal_camber`` (``amplitude``, ``peak`` the
hour of the highest, default "15:00").

The survey is the executor layer of :mod:`maglevsim.campaign` on passes instead of scenarios: the
passes run in this process (``workers=1``), on local worker processes, or on a Dask cluster
(``scheduler=``), and this process, the folder's only writer, commits each pass as it comes back.
Each pass is drawn from its own seed (its index), so where it runs changes nothing.

The folder (the layout the line's ingestion reads)::

    OUT/line.toml                       the line file
    OUT/survey.json                     the survey as specified, its digest; the fleet, the changes
    OUT/passes/<pass_id>/measured.csv   t [s], g1_meas..a4_meas (SI), speed [m/s] (the tachometer)
    OUT/passes/<pass_id>/pass.json      pass_id, line, vehicle, time, day, direction, chainage_start
                                        (the odometer's nominal start) [m], load [kg], format
    OUT/truth/fleet.json                every vehicle's parameters and sensor calibration
    OUT/truth/passes/<pass_id>.json     the true start, odometer scale and slip, the vehicle, the
                                        camber at the pass's hour, the track (t, chainage, speed)
    OUT/truth/days/<day>.csv            joint_id, rail, chainage [m], step [m] that day
    OUT/truth/days/<day>_segments.csv   start [m], rail, band, value [m RMS] of that day's profile
                                        (joints, settlement, roughness; not the camber, which
                                        changes within the day and is in the passes' truth)

A pass's record: its position is ``chainage_start + integral of speed dt``; the truth of its real
chainage is ``truth.chainage_start + integral of speed / ((1 + e)(1 + s(t))) dt`` (less the white
noise), with ``e`` the truth's ``odometer_scale - 1`` and ``s(t)`` its ``slip``, linear between
its knots. A pass's folder is written whole or not at all (a temporary folder renamed), after its
truth file; a rerun into the same folder does only the passes missing, and refuses a folder of
another survey.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import math
import os
import secrets
import shutil
import time
import tomllib
import warnings
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import MaglevError, ScenarioError, SurveyError
from ..io import atomic_write, atomic_write_text
from ..io.textfiles import read_utf8
from ..motion import Motion, SpeedTable
from ..parameters import PARAMETER_SPEC, Parameters
from ..units import parse_quantity, split_quantity
from .spec import Line, LineError, line_to_toml, load_line
from .evolution import (JOINT_LENGTH, GuidewayHistory, JointGrowth, JointState, Maintenance, Settlement,
                        ThermalCamber)
from .fleet import FleetSpec, Vehicle, draw_fleet, draw_load

__all__ = ["Survey", "PassPlan", "SurveySummary", "load_survey", "survey_from_text", "run_survey", "plan_pass",
           "pass_speed", "simulate_pass", "SURVEY_FORMAT", "TINY_SURVEY", "EXAMPLE_SURVEY"]

#: Version of the survey folder's layout (``survey.json`` and ``pass.json``'s ``format``).
SURVEY_FORMAT = 1
_DATA = Path(__file__).parent / "data"
#: The survey for tests and the documentation: a 1 km line, 3 days, 2 passes a day of 20 s, linear truth.
TINY_SURVEY = _DATA / "tiny_survey.toml"
#: A month of operations over the example line.
EXAMPLE_SURVEY = _DATA / "example_survey.toml"

_KEYS = {
    "": ("survey", "pass", "speed", "fleet", "odometer", "joints", "change", "noise", "model", "roughness"),
    "survey": ("line", "days", "passes_per_day", "seed", "start_date", "hours"),
    "pass": ("start", "duration", "sample_rate"),
    "speed": ("scale", "acceleration", "braking", "dwell", "cruise"),
    "fleet": ("vehicles", "params", "load", "spread"),
    "odometer": ("scale_error", "slip", "slip_time", "start_error", "noise"),
    "joints": ("deviation",),
}
_CHANGE_KEYS = {
    "joint_growth": ("kind", "joint", "chainage", "rail", "from_day", "rate"),
    "settlement": ("kind", "chainage", "depth", "from_day", "days", "width", "rail"),
    "maintenance": ("kind", "joint", "chainage", "rail", "day", "step", "shift"),
    "thermal_camber": ("kind", "amplitude", "peak"),
}
_BANDS = {"short": (0.0, 3.0), "D1": (3.0, 25.0), "D2": (25.0, 70.0)}     # maglevsim.monitoring.score.WAVEBANDS
_TRUTH_DX = 0.05                   # grid of the days' true profiles [m]


# -- the survey file ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Survey:
    """A validated survey (SI inside; module docstring).

    Parameters
    ----------
    where : str
        The survey file's name, in messages.
    text : str
        Its text.
    line : Line
    days, passes_per_day, seed : int
    start_date : datetime.date
        Day 0.
    hours : (float, float), [h]
        The operating hours the passes of a day spread over.
    start : (float, float), [m]
        The range of a pass's true start (equal ends: one value).
    duration : float or None, [s]
        None: each pass runs to the line's end.
    sample_rate : float, [Hz]
    speed_scale : (float, float), [1]
    acceleration, braking : float, [m/s^2]
    dwell : float, [s]
    cruise : float or None, [m/s]
    fleet : FleetSpec
    odometer : dict
        ``scale_error``, ``slip`` [1], ``slip_time`` [s], ``start_error`` [m], ``noise`` [m/s].
    deviation : float, [m]
    history : GuidewayHistory
    changes : tuple of dict
        The changes as written (JSON-able), for ``survey.json``.
    template : Scenario
        The vehicle-independent part of every pass's scenario: noise, truth model, roughness.
    segments : dict band -> float, [m]
        The line's segment lengths, of the true band values.
    digest : str
        Of the survey's text, the line file's and the parameter file's.
    """

    where: str
    text: str
    line: Line
    days: int
    passes_per_day: int
    seed: int
    start_date: _dt.date
    hours: tuple[float, float]
    start: tuple[float, float]
    duration: float | None
    sample_rate: float
    speed_scale: tuple[float, float]
    acceleration: float
    braking: float
    dwell: float
    cruise: float | None
    fleet: FleetSpec
    odometer: dict
    deviation: float
    history: GuidewayHistory
    changes: tuple
    template: object
    segments: dict
    digest: str

    @property
    def passes(self) -> int:
        """Passes in the survey: ``days * passes_per_day``."""
        return self.days * self.passes_per_day

    def pass_id(self, index: int) -> str:
        """The id of pass ``index``: ``d<day>-p<k>`` (``d002-p001``).

        Parameters
        ----------
        index : int
            The pass's number in the survey, from 0 (``day * passes_per_day + k``).

        Returns
        -------
        str
        """
        day, k = divmod(index, self.passes_per_day)
        return f"d{day:0{max(3, len(str(self.days - 1)))}d}-p{k:0{max(3, len(str(self.passes_per_day - 1)))}d}"

    def vehicles(self) -> tuple[Vehicle, ...]:
        """The fleet's vehicles (:func:`maglevsim.line.fleet.draw_fleet`)."""
        return draw_fleet(self.fleet, self.seed)


def load_survey(path: str | os.PathLike) -> Survey:
    """Read and check a survey file and the line file it names.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Survey

    Raises
    ------
    SurveyError
        One line naming the file and the key.
    """
    path = Path(path)
    text = read_utf8(path, what="survey file", error=SurveyError)
    return survey_from_text(text, base_dir=path.parent, where=str(path))


class _Table:
    """One table of the survey file: unknown keys refused, quantities read with their key in messages."""

    def __init__(self, data: object, path: str, where: str, allowed: tuple[str, ...]):
        self.path, self.where = path, where
        if not isinstance(data, dict):
            raise self.error(path, f"expected a table, got {data!r}")
        self.data = data
        for k in data:
            if k not in allowed:
                raise self.error(self.key(k), f"unknown key; expected one of {', '.join(allowed)}")

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def error(self, key: str, message: str) -> SurveyError:
        return SurveyError(f"{self.where}: {key}: {message}")

    def has(self, k: str) -> bool:
        return k in self.data

    def quantity(self, k: str, kind: str, default=None, *, check=None, expected: str = ""):
        if k not in self.data:
            if default is None:
                raise self.error(self.key(k), "missing; this key is required")
            return default
        v = parse_quantity(self.key(k), self.data[k], kind, error=SurveyError, where=self.where)
        if check is not None and not check(v):
            raise self.error(self.key(k), f"expected {expected}, got {self.data[k]!r}")
        return v

    def ratio(self, k: str, default: float) -> float:
        """A relative quantity: a bare number >= 0 or a percentage (``"0.2 %"``)."""
        if k not in self.data:
            return default
        v = self.data[k]
        q = split_quantity(v) if isinstance(v, str) else None
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            value = float(v)
        elif q is not None and q[1] in ("%", ""):
            value = q[0] / (100.0 if q[1] == "%" else 1.0)
        else:
            raise self.error(self.key(k), f"expected a relative value such as 0.002 or \"0.2 %\", got {v!r}")
        if not (math.isfinite(value) and value >= 0):
            raise self.error(self.key(k), f"expected a relative value >= 0, got {v!r}")
        return value

    def integer(self, k: str, default=None, *, minimum: int = 0) -> int:
        if k not in self.data:
            if default is None:
                raise self.error(self.key(k), "missing; this key is required")
            return default
        v = self.data[k]
        if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
            raise self.error(self.key(k), f"expected a whole number >= {minimum}, got {v!r}")
        return v

    def pair(self, k: str, kind: str, default):
        """One quantity or a ``[low, high]`` range of them."""
        if k not in self.data:
            return default
        v = self.data[k]
        if isinstance(v, list):
            if len(v) != 2:
                raise self.error(self.key(k), f"expected one value or [low, high], got {v!r}")
            lo, hi = (parse_quantity(f"{self.key(k)}.{i}", x, kind, error=SurveyError, where=self.where)
                      for i, x in enumerate(v))
            if hi < lo:
                raise self.error(self.key(k), f"expected [low, high] with low <= high, got {v!r}")
            return lo, hi
        x = parse_quantity(self.key(k), v, kind, error=SurveyError, where=self.where)
        return x, x


def _hour(text: object, key: str, fail) -> float:
    if not isinstance(text, str):
        raise fail(key, f"expected a time of day such as \"06:30\", got {text!r}")
    try:
        t = _dt.time.fromisoformat(text)
    except ValueError:
        raise fail(key, f"expected a time of day such as \"06:30\", got {text!r}") from None
    return t.hour + t.minute / 60.0 + t.second / 3600.0


def survey_from_text(text: str, *, base_dir: str | os.PathLike = ".", where: str = "survey") -> Survey:
    """Check survey TOML text; the line file and the fleet's parameter file are relative to ``base_dir``.

    Parameters
    ----------
    text : str
    base_dir : str or os.PathLike
    where : str
        Name of the source, at the head of error messages.

    Returns
    -------
    Survey

    Raises
    ------
    SurveyError
        Not valid TOML, or a wrong key or value (the message names it).
    """
    base_dir = Path(base_dir)

    def fail(key: str, message: str) -> SurveyError:
        return SurveyError(f"{where}: {key}: {message}")

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SurveyError(f"{where}: not valid TOML ({exc})") from None
    _Table(data, "", where, _KEYS[""])               # the top level's unknown keys refused

    def table(name: str) -> _Table:
        return _Table(data.get(name, {}), name, where, _KEYS[name])

    if "survey" not in data:
        raise fail("survey", "missing; a survey file needs [survey] with line, days, passes_per_day and seed")
    s = table("survey")
    line_name = s.data.get("line")
    if not isinstance(line_name, str):
        raise fail("survey.line", f"expected the name of a line file, got {line_name!r}")
    try:
        line = load_line(base_dir / line_name)
    except LineError as exc:
        raise fail("survey.line", str(exc)) from None
    days = s.integer("days", minimum=1)
    per_day = s.integer("passes_per_day", minimum=1)
    seed = s.integer("seed")
    if seed >= 2 ** 63:
        raise fail("survey.seed", f"expected an integer from 0 to 2^63 - 1, got {seed!r}")
    try:
        start_date = _dt.date.fromisoformat(str(s.data.get("start_date", "2025-01-01")))
    except ValueError:
        raise fail("survey.start_date", f"expected a date such as \"2025-03-03\", got {s.data['start_date']!r}") from None
    hours = s.data.get("hours", ["06:00", "22:00"])
    if not (isinstance(hours, list) and len(hours) == 2):
        raise fail("survey.hours", f"expected [first, last] times of day, got {hours!r}")
    hours = (_hour(hours[0], "survey.hours.0", fail), _hour(hours[1], "survey.hours.1", fail))
    if not hours[0] < hours[1]:
        raise fail("survey.hours", "expected the first hour before the last")

    p = table("pass")
    lo_line, hi_line = line.chainage_start, line.chainage_end
    start = p.pair("start", "length", (lo_line, lo_line))
    if start[0] < lo_line or start[1] > hi_line - 1.0:
        raise fail("pass.start", f"expected chainages on the line, from {lo_line:g} m to 1 m before its end at "
                                 f"{hi_line:g} m, got {p.data['start']!r}")
    duration = p.quantity("duration", "time", math.inf, check=lambda v: v > 0, expected="a duration > 0 s")
    duration = None if math.isinf(duration) else duration
    rate = p.quantity("sample_rate", "frequency", 10_000.0, check=lambda v: v > 0, expected="a rate > 0 Hz")

    sp = table("speed")
    scale = sp.data.get("scale", [1.0, 1.0])
    if isinstance(scale, (int, float)) and not isinstance(scale, bool):
        scale = [scale, scale]
    if not (isinstance(scale, list) and len(scale) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                                 for v in scale) and 0 < scale[0] <= scale[1]):
        raise fail("speed.scale", f"expected a factor > 0 or [low, high] factors of the operating speed, got {scale!r}")
    positive = dict(check=lambda v: v > 0, expected="> 0")
    accel = sp.quantity("acceleration", "acceleration", 1.0, **positive)
    brake = sp.quantity("braking", "acceleration", 1.0, **positive)
    dwell = sp.quantity("dwell", "time", 30.0, check=lambda v: v >= 0, expected=">= 0 s")
    cruise = sp.quantity("cruise", "speed", -1.0, **positive) if sp.has("cruise") else None
    if line.speed.size == 0 and cruise is None:
        raise fail("speed.cruise", f"missing; the line {line.name} has no [[speed_profile]], so the survey needs the "
                                   f"cruise speed")

    f = table("fleet")
    base = Parameters.paper()
    params_file = None
    if f.has("params"):
        params_file = base_dir / str(f.data["params"])
        try:
            base = Parameters.from_toml(params_file)
        except MaglevError as exc:
            raise fail("fleet.params", str(exc)) from None
    spread = f.data.get("spread", {})
    if not isinstance(spread, dict):
        raise fail("fleet.spread", f"expected a table of parameter = relative spread, got {spread!r}")
    spreads = []
    for k in spread:
        if k not in PARAMETER_SPEC:
            raise fail(f"fleet.spread.{k}", f"unknown parameter; expected any of {', '.join(PARAMETER_SPEC)}")
        spreads.append((k, _Table(spread, "fleet.spread", where, tuple(spread)).ratio(k, 0.0)))
    load = f.pair("load", "mass", (0.0, 0.0))
    if load[0] < 0:
        raise fail("fleet.load", f"expected loads >= 0 kg, got {f.data['load']!r}")

    o = table("odometer")
    odometer = {"scale_error": o.ratio("scale_error", 0.002), "slip": o.ratio("slip", 0.0005),
                "slip_time": o.quantity("slip_time", "time", 10.0, **positive),
                "start_error": o.quantity("start_error", "length", 0.5, check=lambda v: v >= 0, expected=">= 0 m"),
                "noise": o.quantity("noise", "speed", 0.0, check=lambda v: v >= 0, expected=">= 0 m/s")}
    deviation = table("joints").quantity("deviation", "length", 0.1e-3, check=lambda v: v >= 0, expected=">= 0 m")

    template, gain_error, offsets = _template(data, rate, where, fail)
    fleet = FleetSpec(f.integer("vehicles", minimum=1), base, tuple(spreads), load, gain_error, offsets)

    segments = dict(line.segments)

    initial = _initial_joints(line, deviation, seed)
    history, changes = _changes(data.get("change", []), line, initial, days, where, fail)
    digest = hashlib.sha256(text.encode("utf-8"))
    digest.update(b"\0line\0" + line_to_toml(line).encode("utf-8"))
    if params_file is not None:
        digest.update(b"\0params\0" + params_file.read_bytes())
    return Survey(where, text, line, days, per_day, seed, start_date, hours, start, duration, rate,
                  (float(scale[0]), float(scale[1])), accel, brake, dwell, cruise, fleet, odometer, deviation, history,
                  changes, template, segments, digest.hexdigest())


def _template(data: dict, rate: float, where: str, fail):
    """The scenario every pass starts from: [noise], [model] and [roughness] checked as a scenario's."""
    from ..scenario import Scenario

    if "noise" not in data:
        raise fail("noise", "missing; a survey records the measured channels (add [noise] with gap, current, "
                            "acceleration RMS and logging_rate, as in a scenario)")
    noise = dict(data["noise"]) if isinstance(data["noise"], dict) else data["noise"]
    if isinstance(noise, dict):
        if "seed" in noise:
            raise fail("noise.seed", "each pass draws its own noise seed from survey.seed; remove it")
        logger = noise.get("logger", {})
        for k in ("speed_gain_error", "speed_noise"):
            if isinstance(logger, dict) and k in logger:
                raise fail(f"noise.logger.{k}", "a survey's tachometer is its [odometer] (scale_error, slip, noise)")
        noise["seed"] = 0
    mapping = {"run": {"duration": "1 s", "sample_rate": f"{rate!r} Hz"}, "noise": noise,
               "model": data.get("model", {"kind": "sampled-nonlinear"})}
    if isinstance(mapping["model"], dict) and "kind" not in mapping["model"]:
        mapping["model"] = {**mapping["model"], "kind": "sampled-nonlinear"}
    if "roughness" in data:
        r = data["roughness"]
        if isinstance(r, dict) and "seed" in r:
            raise fail("roughness.seed", "the line's roughness is drawn from survey.seed; remove it")
        mapping["guideway"] = {"random": {**r, "seed": 0} if isinstance(r, dict) else r}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = Scenario.from_dict(mapping, where=where)
    except ScenarioError as exc:
        text = str(exc).replace("guideway.random", "roughness")
        raise SurveyError(text) from None
    logger = sc.noise.logger
    gain_error, offsets = logger.gain_error, (logger.gap_offset, logger.current_offset, logger.acceleration_offset)
    quiet = dataclasses.replace(logger, gain_error=0.0, gap_offset=0.0, current_offset=0.0, acceleration_offset=0.0)
    noise = dataclasses.replace(sc.noise, logger=quiet)
    rough = sc.guideway.components
    if rough:
        seed = int(np.random.default_rng([int(data["survey"]["seed"]), 3]).integers(2 ** 63 - 1))
        rough = (dataclasses.replace(rough[0], seed=seed),)
    template = dataclasses.replace(sc, noise=noise, guideway=sc.guideway.__class__(rough))
    return template, gain_error, offsets


def _initial_joints(line: Line, deviation: float, seed: int) -> JointState:
    rng = np.random.default_rng([seed, 0])
    j = line.joints.sort_values(["rail", "chainage"], kind="stable")       # by rail, then chainage
    step = j["as_built_step"].to_numpy(float) + deviation * rng.standard_normal(len(j))
    return JointState(j["joint_id"].to_numpy(), j["rail"].to_numpy(), j["chainage"].to_numpy(float), step)


def _which_joint(c: _Table, line: Line) -> tuple[int, str]:
    """The joint a change names on its ``rail``: ``joint = 21``, or the nearest to ``chainage`` (within 1 m)."""
    rail = c.data.get("rail")
    if rail not in ("left", "right"):
        raise c.error(c.key("rail"), f"expected left or right, the rail of the joint, got {rail!r}")
    on = list(line.joints.query("rail == @rail").itertuples(index=False))
    if c.has("joint"):
        j = c.data["joint"]
        if not any(x.joint_id == j for x in on):
            raise c.error(c.key("joint"), f"no joint {j!r} on the {rail} rail of the line {line.name}")
        return j, rail
    x = c.quantity("chainage", "length")
    near = min(on, key=lambda j: abs(j.chainage - x), default=None)
    if near is None or abs(near.chainage - x) > 1.0:
        raise c.error(c.key("chainage"), f"no joint of the {rail} rail within 1 m of {x:g} m")
    return near.joint_id, rail


def _rate_per_day(c: _Table, k: str) -> float:
    """``rate`` [m/day]: a length per day or per week (``"0.1 mm/week"``)."""
    v = c.data.get(k)
    q = split_quantity(v) if isinstance(v, str) else None
    for unit, days in (("/day", 1.0), ("/week", 7.0), ("/d", 1.0)):
        if q is not None and q[1].replace(" ", "").endswith(unit):
            length = parse_quantity(c.key(k), f"{q[0]!r} {q[1].replace(' ', '')[:-len(unit)]}", "length",
                                    error=SurveyError, where=c.where)
            return length / days
    raise c.error(c.key(k), f"expected a length per day or per week such as \"0.1 mm/week\", got {v!r}")


def _changes(raw: object, line: Line, initial: JointState, days: int, where: str, fail):
    if not isinstance(raw, list):
        raise fail("change", "expected [[change]] tables")
    growth, settle, maint, camber, written = [], [], [], None, []
    for i, item in enumerate(raw):
        path = f"change.{i}"
        kind = item.get("kind") if isinstance(item, dict) else None
        if kind not in _CHANGE_KEYS:
            raise fail(f"{path}.kind", f"expected one of {', '.join(_CHANGE_KEYS)}, got {kind!r}")
        c = _Table(item, path, where, _CHANGE_KEYS[kind])
        if kind == "joint_growth":
            growth.append(JointGrowth(*_which_joint(c, line), c.integer("from_day"), _rate_per_day(c, "rate")))
        elif kind == "settlement":
            rail = c.data.get("rail", "both")
            if rail not in ("left", "right", "both"):
                raise c.error(c.key("rail"), f"expected left, right or both, got {rail!r}")
            x = c.quantity("chainage", "length")
            if not line.chainage_start <= x <= line.chainage_end:
                raise c.error(c.key("chainage"), f"{x:g} m is not on the line")
            settle.append(Settlement(x, c.quantity("depth", "length"), c.integer("from_day"),
                                     c.quantity("days", "dimensionless", check=lambda v: v > 0, expected="days > 0"),
                                     c.quantity("width", "length", 25.0, check=lambda v: v > 0, expected="> 0 m"),
                                     rail))
        elif kind == "maintenance":
            maint.append(Maintenance(*_which_joint(c, line), c.integer("day"), c.quantity("step", "length", 0.0),
                                     c.quantity("shift", "length", 0.0)))
        else:
            if camber is not None:
                raise fail(path, "a second thermal_camber; the survey has one")
            camber = ThermalCamber(c.quantity("amplitude", "length", check=lambda v: v >= 0, expected=">= 0 m"),
                                   _hour(item.get("peak", "15:00"), f"{path}.peak", fail))
        written.append(dict(item))
    return GuidewayHistory(initial, tuple(growth), tuple(settle), tuple(maint), camber), tuple(written)


# -- one pass ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PassPlan:
    """Everything drawn for one pass (from ``numpy.random.default_rng([seed, 2, index])``).

    Parameters
    ----------
    index : int
    pass_id : str
    day : int
    hour : float, [h]
    time : str
        ISO 8601 UTC.
    vehicle : int
        Index in the fleet.
    load : float, [kg]
    start : float, [m]
        The true chainage of the front magnets at ``t = 0``.
    start_nominal : float, [m]
        The odometer's.
    speed_scale : float, [1]
    odometer_scale : float, [1]
        ``1 + e``.
    slip_dt : float, [s]
        Spacing of the slip's knots.
    slip : tuple of float, [1]
        The slip at ``0, slip_dt, 2 slip_dt, ...``, linear between.
    noise_seed : int
    """

    index: int
    pass_id: str
    day: int
    hour: float
    time: str
    vehicle: int
    load: float
    start: float
    start_nominal: float
    speed_scale: float
    odometer_scale: float
    slip_dt: float
    slip: tuple[float, ...]
    noise_seed: int

    def slip_at(self, t: np.ndarray) -> np.ndarray:
        """The slip ``s(t)`` at times ``t``: linear between the knots.

        Parameters
        ----------
        t : ndarray, [s]
            Times since the pass's start.

        Returns
        -------
        ndarray, [1]
        """
        knots = self.slip_dt * np.arange(len(self.slip))
        return np.interp(np.asarray(t, dtype=float), knots, np.asarray(self.slip))


def plan_pass(survey: Survey, index: int) -> PassPlan:
    """The draws of pass ``index`` (:class:`PassPlan`).

    The passes of a day are spread evenly over ``survey.hours`` (the ``k``-th at
    ``first + (k + u) (last - first) / passes_per_day``, ``u`` uniform on ``[0.25, 0.75]``).

    Parameters
    ----------
    survey : Survey
    index : int, 0 .. survey.passes - 1

    Returns
    -------
    PassPlan
    """
    rng = np.random.default_rng([survey.seed, 2, index])
    day, k = divmod(index, survey.passes_per_day)
    first, last = survey.hours
    hour = first + (k + rng.uniform(0.25, 0.75)) * (last - first) / survey.passes_per_day
    when = _dt.datetime.combine(survey.start_date, _dt.time(), tzinfo=_dt.timezone.utc) + _dt.timedelta(days=day,
                                                                                                         hours=hour)
    vehicle = int(rng.integers(survey.fleet.vehicles))
    load = draw_load(survey.fleet, rng)
    start = float(rng.uniform(*survey.start)) if survey.start[1] > survey.start[0] else survey.start[0]
    odo = survey.odometer
    start_nominal = start + odo["start_error"] * float(rng.standard_normal())
    scale = float(rng.uniform(*survey.speed_scale))
    e = odo["scale_error"] * float(rng.standard_normal())
    # the slip: an Ornstein-Uhlenbeck process of RMS `slip`, correlation time `slip_time`, at knots
    tau = odo["slip_time"]
    dt = min(1.0, tau / 4.0)
    horizon = survey.duration if survey.duration is not None else _time_to_end(survey, start, scale)
    n = int(math.ceil(horizon / dt)) + 2
    rho = math.exp(-dt / tau)
    z = rng.standard_normal(n)
    slip = np.empty(n)
    slip[0] = odo["slip"] * z[0]
    for i in range(1, n):
        slip[i] = rho * slip[i - 1] + odo["slip"] * math.sqrt(1 - rho * rho) * z[i]
    noise_seed = int(rng.integers(2 ** 63 - 1))
    return PassPlan(index, survey.pass_id(index), day, hour, when.isoformat().replace("+00:00", "Z"), vehicle, load,
                    start, start_nominal, scale, 1.0 + e, dt, tuple(float(v) for v in slip), noise_seed)


def _operating_speed(survey: Survey, s: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """The speed along ``s`` (acceleration from the last stop, braking to the next), and the stops."""
    line = survey.line
    stops = sorted({st.chainage for st in line.stations}
                   | {float(c) for c, v in zip(line.speed_chainage, line.speed) if v == 0})
    points = [(float(c), float(v)) for c, v in zip(line.speed_chainage, line.speed) if v > 0]
    if points:
        c, v = np.array(points).T
        limit = np.interp(s, c, v)
    else:
        limit = np.full(s.shape, survey.cruise)
    limit = scale * limit
    stops_a = np.array(stops, dtype=float)
    v = limit.copy()
    if stops_a.size:
        i = np.searchsorted(stops_a, s, side="right") - 1          # the last stop at or behind s
        behind = np.where(i >= 0, s - stops_a[np.clip(i, 0, None)], np.inf)
        j = np.searchsorted(stops_a, s, side="left")               # the next stop at or ahead of s
        ahead = np.where(j < stops_a.size, stops_a[np.clip(j, None, stops_a.size - 1)] - s, np.inf)
        v = np.minimum(v, np.sqrt(2 * survey.acceleration * behind))
        v = np.minimum(v, np.sqrt(2 * survey.braking * ahead))
    return v, stops_a


def pass_speed(survey: Survey, start: float, scale: float, duration: float | None) -> SpeedTable:
    """The true speed of a pass from ``start``: a speed-time table.

    Along the chainage ``s`` (a grid of 0.5 m and the stations), the speed is the line's operating
    speed times ``scale``, at most ``sqrt(2 a (s - s_stop))`` after a stop and
    ``sqrt(2 b (s_stop - s))`` before the next (``a``, ``b`` the survey's acceleration and braking:
    the speed is then linear in time, as the table is); at a stop ahead of the start the vehicle
    stands for the survey's ``dwell``. Each step of the grid takes ``2 ds / (v_i + v_{i+1})``, so the
    table's distance is the chainage exactly at its knots. The pass ends after ``duration``
    seconds, or at the line's end.

    Parameters
    ----------
    survey : Survey
    start : float, [m]
    scale : float, [1]
    duration : float or None, [s]

    Returns
    -------
    SpeedTable
    """
    end = survey.line.chainage_end
    grid = np.arange(start, end, 0.5)
    _, stops = _operating_speed(survey, grid, scale)
    s = np.unique(np.concatenate([grid, stops[(stops > start) & (stops < end)], [end]]))
    v, _ = _operating_speed(survey, s, scale)
    v = np.maximum(v, 0.0)
    ts, vs = [0.0], [float(v[0])]
    t = 0.0
    stop_set = set(float(c) for c in stops)
    for i in range(1, s.size):
        mean = 0.5 * (v[i - 1] + v[i])
        if mean <= 0:
            raise SurveyError(f"{survey.where}: the pass from {start:g} m stands still at {s[i]:g} m: check "
                              f"the line's speed profile and stations")
        t += (s[i] - s[i - 1]) / mean
        ts.append(t)
        vs.append(float(v[i]))
        if float(s[i]) in stop_set and v[i] == 0 and i < s.size - 1 and survey.dwell > 0:
            t += survey.dwell
            ts.append(t)
            vs.append(0.0)
        if duration is not None and t >= duration:
            break
    ts_a, vs_a = np.array(ts), np.array(vs)
    if duration is not None and ts_a[-1] > duration:
        v_end = float(np.interp(duration, ts_a, vs_a))
        keep = ts_a < duration
        ts_a, vs_a = np.append(ts_a[keep], duration), np.append(vs_a[keep], v_end)
    return SpeedTable(tuple(ts_a), tuple(vs_a))


def _time_to_end(survey: Survey, start: float, scale: float) -> float:
    return pass_speed(survey, start, scale, None).t[-1]


@dataclass(frozen=True, eq=False)
class PassRun:
    """A simulated pass: its record and its truth.

    Parameters
    ----------
    plan : PassPlan
    record : (tuple of str, ndarray)
        The column names of ``measured.csv`` and its table, shape (n, 14), SI.
    info : dict
        ``pass.json``.
    truth : dict
        ``truth/passes/<pass_id>.json``.
    """

    plan: PassPlan
    record: tuple
    info: dict
    truth: dict


def simulate_pass(survey: Survey, index: int, vehicles: tuple[Vehicle, ...] | None = None,
                  timings: dict | None = None) -> PassRun:
    """Simulate pass ``index``: its guideway that day and hour, its vehicle, its odometer.

    Parameters
    ----------
    survey : Survey
    index : int
    vehicles : tuple of Vehicle, optional
        The fleet (default drawn again: :meth:`Survey.vehicles`).
    timings : dict, optional
        Filled with the CPU seconds of the stages (:func:`maglevsim.campaign.worker.simulate_scenario`).

    Returns
    -------
    PassRun
    """
    from ..campaign.worker import simulate_scenario

    plan = plan_pass(survey, index)
    vehicles = survey.vehicles() if vehicles is None else vehicles
    vehicle = vehicles[plan.vehicle]
    table = pass_speed(survey, plan.start, plan.speed_scale, survey.duration)
    duration = table.t[-1]
    motion = Motion(table, plan.start)
    base = vehicle.params
    mass = base.m + plan.load
    params = base.replace(m=mass, I_xx=base.I_xx * mass / base.m, I_yy=base.I_yy * mass / base.m)
    end = float(motion.x_front(np.array([duration]))[0])
    lo, hi = plan.start - params.l_v - 2.0, end + abs(survey.template.sensor_offset) + 2.0
    guideway = survey.history.guideway(plan.day, plan.hour, lo, hi)
    if survey.template.guideway.components:
        guideway = guideway.__class__(guideway.components + survey.template.guideway.components)
    sc = survey.template
    options = sc.model_options.replace(static_load=None) if sc.model_options is not None else None
    design = survey.fleet.base.m                    # the magnets of every vehicle: made for the nominal mass
    scenario = dataclasses.replace(sc, params=params, design_mass=design, duration=duration, motion=motion,
                                   guideway=guideway, noise=dataclasses.replace(sc.noise, seed=plan.noise_seed),
                                   model_options=options, where=f"{survey.where}: pass {plan.pass_id}")
    tables = simulate_scenario(scenario, (), timings)
    m = tables["measured"]
    t = m.columns[0]
    y = np.column_stack(m.columns[1:13]) * vehicle.gain[None, :] + vehicle.offset[None, :]
    v = table.speed(t)
    rng = np.random.default_rng([survey.seed, 4, index])
    tach = plan.odometer_scale * (1.0 + plan.slip_at(t)) * v + survey.odometer["noise"] * rng.standard_normal(t.size)
    tach = np.maximum(tach, 0.0)       # a tachometer reads a speed, never below zero (standing at a station: 0)
    names = ("t",) + m.names[1:13] + ("speed",)
    record = np.column_stack([t, y, tach])
    info = {"pass_id": plan.pass_id, "line": survey.line.name, "vehicle": vehicle.vehicle_id, "time": plan.time,
            "day": plan.day, "direction": "up", "chainage_start": plan.start_nominal, "load": plan.load,
            "format": SURVEY_FORMAT}
    track_t = np.unique(np.append(np.arange(0.0, duration, 0.1), duration))
    camber = survey.history.camber
    truth = {"pass_id": plan.pass_id, "day": plan.day, "hour": plan.hour, "time": plan.time,
             "chainage_start": plan.start, "chainage_start_nominal": plan.start_nominal,
             "odometer_scale": plan.odometer_scale, "slip": {"dt": plan.slip_dt, "value": list(plan.slip)},
             "tachometer_noise": survey.odometer["noise"], "speed_scale": plan.speed_scale, "duration": duration,
             "load": plan.load, "truth_model": scenario.model, **vehicle.to_dict(),
             "pass_parameters": {k: float(getattr(params, k)) for k in PARAMETER_SPEC}, "design_mass": design,
             "thermal_camber": float(camber.at(plan.hour)) if camber is not None else 0.0,
             "joint_length": JOINT_LENGTH,
             "track": {"t": [float(x) for x in track_t],
                       "chainage": [float(x) for x in motion.x_front(track_t)],
                       "speed": [float(x) for x in table.speed(track_t)]}}
    return PassRun(plan, (names, record), info, truth)


# -- the workers' job ---------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SurveyJob:
    """A survey as the campaign's executors hand it to their workers (picklable).

    Parameters
    ----------
    survey : Survey
    """

    survey: Survey

    def run_one(self, index: int):
        """Pass ``index`` as a campaign :class:`~maglevsim.campaign.worker.Outcome` (a failure returned, not raised).

        Its ``measured`` table is the record; its attributes ``info`` and ``truth`` the JSON of
        ``pass.json`` and of the pass's truth.
        """
        from ..campaign.worker import Outcome, Table

        timings: dict = {}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                run = simulate_pass(self.survey, index, self._vehicles(), timings)
                failure = None
            except MaglevError as exc:
                failure = str(exc).replace("\n", " ")
            except Exception as exc:                  # a failing pass must not stop the survey
                failure = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        said = tuple(dict.fromkeys((w.category.__name__, str(w.message)) for w in caught))
        if failure is not None:
            return Outcome(index, "failed", failure, {}, {}, "", {}, timings, warnings=said)
        names, rec = run.record
        table = Table(tuple(names), tuple(np.ascontiguousarray(rec.T)), ("s",) + ("",) * (len(names) - 1))
        return Outcome(index, "ok", "", {}, {}, "", {"measured": table}, timings,
                       {"info": json.dumps(run.info), "truth": json.dumps(run.truth)}, said)

    def _vehicles(self) -> tuple[Vehicle, ...]:
        cached = _FLEETS.get(self.survey.digest)
        if cached is None:
            cached = _FLEETS[self.survey.digest] = self.survey.vehicles()
        return cached


_FLEETS: dict[str, tuple] = {}


# -- the folder ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SurveySummary:
    """How a run of a survey went.

    Parameters
    ----------
    total : int
        Passes in the survey.
    done : int
        Passes in the folder (this run and earlier ones).
    ran : int
        Passes this run wrote.
    seconds : float, [s]
    failures : tuple of (str, str)
        Pass id and reason of the passes that failed in this run (not written; a rerun tries them again).
    """

    total: int
    done: int
    ran: int
    seconds: float
    failures: tuple[tuple[str, str], ...] = ()


def _write_csv(path: Path, names, rows: np.ndarray, fmt="%.10g") -> None:
    atomic_write(path, lambda p: np.savetxt(p, rows, delimiter=",", header=",".join(names), comments="", fmt=fmt))


def _survey_json(survey: Survey) -> dict:
    f = survey.fleet
    return {"format": SURVEY_FORMAT, "survey": survey.where, "sha256": survey.digest, "line": survey.line.name,
            "days": survey.days, "passes_per_day": survey.passes_per_day, "passes": survey.passes,
            "seed": survey.seed, "start_date": survey.start_date.isoformat(), "hours": list(survey.hours),
            "pass": {"start": list(survey.start), "duration": survey.duration, "sample_rate": survey.sample_rate},
            "speed": {"scale": list(survey.speed_scale), "acceleration": survey.acceleration,
                      "braking": survey.braking, "dwell": survey.dwell, "cruise": survey.cruise},
            "fleet": {"vehicles": f.vehicles, "spread": dict(f.spread), "load": list(f.load),
                      "gain_error": f.gain_error, "offsets": list(f.offsets)},
            "odometer": dict(survey.odometer), "joint_deviation": survey.deviation,
            "truth_model": survey.template.model, "changes": list(survey.changes), "segments": dict(survey.segments),
            "text": survey.text}


def _open_folder(survey: Survey, out: Path) -> None:
    """Create the folder, or check that it is this survey's (refusing any other)."""
    meta = out / "survey.json"
    if out.exists():
        if not out.is_dir():
            raise SurveyError(f"{out}: exists and is not a folder; name a new folder or this survey's")
        if meta.is_file():
            try:
                digest = json.loads(meta.read_text(encoding="utf-8")).get("sha256")
            except (OSError, ValueError, AttributeError):
                digest = None
            if digest != survey.digest:
                raise SurveyError(f"{out}: holds another survey (its survey.json is not of {survey.where} and its line "
                                  f"file as they are); name a new folder")
            return
        if any(out.iterdir()):
            raise SurveyError(f"{out}: exists, is not empty and is not a survey folder; name a new or empty folder")
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "line.toml", line_to_toml(survey.line))
    atomic_write_text(out / "truth" / "fleet.json",
                      json.dumps([v.to_dict() for v in survey.vehicles()], indent=1) + "\n")
    atomic_write_text(meta, json.dumps(_survey_json(survey), indent=1) + "\n")      # last: the folder is ours


def day_profile(survey: Survey, day: int, dx: float = _TRUTH_DX) -> tuple[np.ndarray, np.ndarray]:
    """The true profile of the whole line on ``day``, without the camber: joints, settlement, roughness.

    Parameters
    ----------
    survey : Survey
    day : int
    dx : float, [m]

    Returns
    -------
    x : ndarray, shape (n,), [m]
    r : ndarray, shape (n, 2), [m]; columns the left and right rail
    """
    line = survey.line
    x = line.chainage_start + dx * np.arange(int(round(line.length / dx)) + 1)
    r = survey.history.joint_profile(day, x) + survey.history.settlement(day, x)
    for c in survey.template.guideway.components:
        r = r + c.profile(x)
    return x, r


def _write_day(survey: Survey, out: Path, day: int) -> None:
    from ..monitoring.bands import band_filter

    folder = out / "truth" / "days"
    name = f"{day:03d}"
    state = survey.history.joints(day)
    rows = np.column_stack([[str(int(v)) for v in state.joint_id], state.rail, [f"{v:.10g}" for v in state.chainage],
                            [f"{v:.10g}" for v in state.step]])
    _write_csv(folder / f"{name}.csv", ("joint_id", "rail", "chainage", "step"), rows, fmt="%s")
    x, r = day_profile(survey, day)
    seg = []
    for band, (shortest, longest) in _BANDS.items():
        y = band_filter(x, r, (shortest, longest))
        length = survey.segments[band]
        k = np.floor((x - x[0]) / length).astype(int)
        for start in range(int(k.max()) + (1 if (x[-1] - x[0]) % length > 1e-9 else 0)):
            inside = k == start
            if inside.sum() < 2:
                continue
            for c, rail in enumerate(("left", "right")):
                seg.append((f"{x[0] + start * length:.10g}", rail, band,
                            f"{float(np.sqrt(np.mean(y[inside, c] ** 2))):.10g}"))
    _write_csv(folder / f"{name}_segments.csv", ("start", "rail", "band", "value"), np.array(seg, dtype=str),
               fmt="%s")


def _write_pass(out: Path, outcome) -> None:
    """The pass's truth, then its folder, written whole under a temporary name and renamed."""
    info, truth = json.loads(outcome.attributes["info"]), outcome.attributes["truth"]
    pid = info["pass_id"]
    atomic_write_text(out / "truth" / "passes" / f"{pid}.json", truth + "\n")
    passes = out / "passes"
    passes.mkdir(exist_ok=True)
    tmp = passes / f".{pid}.{os.getpid()}-{secrets.token_hex(4)}.tmp"
    tmp.mkdir()
    try:
        table = outcome.tables["measured"]
        np.savetxt(tmp / "measured.csv", np.column_stack(table.columns), delimiter=",", header=",".join(table.names),
                   comments="", fmt="%.10g")
        (tmp / "pass.json").write_text(json.dumps(info, indent=1) + "\n", encoding="utf-8")
        target = passes / pid
        if target.exists():                                 # a pass folder without its pass.json: redone
            shutil.rmtree(target)
        os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def pending_passes(survey: Survey, out: str | os.PathLike) -> list[int]:
    """The passes of ``survey`` not yet in the folder ``out`` (a pass is there with its ``pass.json``).

    Parameters
    ----------
    survey : Survey
    out : path

    Returns
    -------
    list of int
    """
    out = Path(out)
    return [i for i in range(survey.passes) if not (out / "passes" / survey.pass_id(i) / "pass.json").is_file()]


def run_survey(survey: Survey, out: str | os.PathLike, *, workers: int | None = None, scheduler: str | None = None,
               batch: int | None = None, progress: Callable[[int, int, int], None] | None = None) -> SurveySummary:
    """Simulate (or finish) ``survey`` into the folder ``out`` (module docstring).

    Parameters
    ----------
    survey : Survey
    out : path
        Created if missing; a folder of the same survey is finished.
    workers : int, optional
        Local worker processes (default: one per core; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler to run on instead (checked first). Dask pickles
        the work: use only a scheduler you trust.
    batch : int, optional
        Passes per task (default: up to 4, so that every worker gets several).
    progress : callable ``progress(done, total, failed)``, optional
        Called once at the start and after every pass.

    Returns
    -------
    SurveySummary

    Raises
    ------
    SurveyError
        A folder of another survey, or one that is not a survey's.
    CampaignError
        Bad ``workers``, an unreachable scheduler, a cluster that failed (the finished passes are kept).

    Examples
    --------
    The tiny survey shipped with the package (3 days, 2 passes a day), in this process; a second
    call finds nothing left to do:

    >>> import tempfile
    >>> from maglevsim.line.survey import TINY_SURVEY, load_survey, run_survey
    >>> survey = load_survey(TINY_SURVEY)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     first = run_survey(survey, folder + "/survey", workers=1)
    ...     again = run_survey(survey, folder + "/survey", workers=1)
    >>> first.total, first.done, first.ran, again.ran
    (6, 6, 6, 0)
    """
    import fcntl

    from ..campaign.execute import _drive
    from ..campaign.local import _Local, _Serial, default_workers
    from ..campaign.scheduler import _Dask, check_scheduler
    from ..campaign.spool import _clear_spool
    from ..campaign.worker import reraise
    from ..errors import CampaignError

    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise CampaignError(f"--workers: expected a number of processes >= 1, got {workers!r}")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise CampaignError(f"batch: expected a number of passes >= 1, got {batch!r}")
    started = time.perf_counter()
    out = Path(out)
    if scheduler is not None:
        check_scheduler(scheduler)                          # before anything is written
    _open_folder(survey, out)
    with open(out / ".lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SurveyError(f"{out}: another process is writing this survey; wait for it to end") from None
        for day in range(survey.days):
            folder = out / "truth" / "days"
            if not ((folder / f"{day:03d}.csv").is_file() and (folder / f"{day:03d}_segments.csv").is_file()):
                _write_day(survey, out, day)
        pending = pending_passes(survey, out)
        state = {"done": survey.passes - len(pending), "ran": 0}
        failures: list[tuple[str, str]] = []
        if progress is not None:
            progress(state["done"], survey.passes, 0)

        def commit(outcome) -> None:
            if outcome.status == "ok":
                _write_pass(out, outcome)
                state["done"] += 1
                state["ran"] += 1
            else:
                failures.append((survey.pass_id(outcome.index), outcome.reason))
            if progress is not None:
                progress(state["done"] + len(failures), survey.passes, len(failures))
            reraise(outcome)

        if pending:
            spool = out / ".spool"
            _clear_spool(spool)
            job = SurveyJob(survey)
            if scheduler is not None:
                ex = _Dask(job, scheduler)
            else:
                n = workers or default_workers()
                ex = _Serial(job) if n == 1 else _Local(job, n, spool)
            size = batch or max(1, min(4, len(pending) // (4 * ex.capacity)))
            _drive(ex, deque(pending[k:k + size] for k in range(0, len(pending), size)), commit, scheduler)
    return SurveySummary(survey.passes, state["done"], state["ran"], time.perf_counter() - started, tuple(failures))
