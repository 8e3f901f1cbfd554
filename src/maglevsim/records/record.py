"""The one record type, and the one loader: a measured or onboard record, checked, SI units.

A record is a time vector and signals (:mod:`maglevsim.records.channels`: ``g1..g4`` [m],
``i1..i4`` [A], ``a1..a4`` [m/s^2]), deviations from the operating point, with the vehicle's
speed [m/s] and the guideway position of its front magnets at ``t[0]`` where they are known
(guideway monitoring needs them; validation and identification do not).

Reading a file (:func:`load_record`): without a mapping, the columns (CSV header names,
``.mat`` variables, HDF5 datasets) with exactly the project's names are read as they are;
``g1_meas``-style names (the noisy channels of a scenario's ``signals.csv``) are preferred over
plain ``g1`` when both are present. With a mapping (:mod:`maglevsim.records.mapping`) every
channel comes from where the mapping says, converted to SI. File formats:
:mod:`maglevsim.records.stores`.

Bad records
-----------
Every problem raises :class:`~maglevsim.errors.RecordError` with one line naming the file and
the key: a time that is not finite, goes backwards or repeats (:func:`maglevsim._timebase.check_time`);
a channel or variable missing; a unit that does not fit the signal; lengths that disagree; a
run of more than ``max_nan_run`` missing samples (NaN or infinite) in a channel; complex values.
When a file is read, its values are checked against what a record can be (:mod:`maglevsim.ranges`):
a gap deviation over 100 mm, a current over 1 MA, an acceleration over 10^7 m/s^2 or a speed
over ``SPEED_MAX`` is a unit or scale mistake; a time column must be in seconds, and whole numbers
a step of 1 apart (sample numbers) or a rate beyond any logger (``SAMPLE_RATE_MAX``) are refused
with the mapping's fix. A time column whose steps are uneven only by its printing (a logger's
``%.10g``: 1e-8 s past 10 s) is read as the uniform grid ``t0 + k / rate`` it was printed from,
the rate fitted to the column (:func:`maglevsim._timebase.printed_grid`), and the precision
assumed kept in :attr:`Record.timebase`; uneven or missing samples beyond the printing stay as
they are, and a consumer that needs evenly spaced samples refuses them. Shorter runs of missing samples stay NaN in the record and are masked out
of every fit (:attr:`Record.mask`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..errors import RecordError
from .._timebase import TimeGrid, check_time, printed_grid
from ..ranges import ACCELERATION_MAX, CURRENT_MAX, HEIGHT_MAX, SAMPLE_RATE_MAX, SPEED_MAX
from ..units import to_si, to_si_array
from .channels import CHANNEL_KINDS, CHANNELS, unit_of
from .mapping import ChannelSource, RecordMap, as_map
from .stores import open_store, read_vector

__all__ = ["Record", "load_record", "read_measured"]


@dataclass(frozen=True, eq=False)
class Record:
    """A checked record, SI units.

    Parameters
    ----------
    t : array_like, shape (N,), [s]
        Finite and strictly increasing (need not be evenly spaced).
    channels : dict name -> array_like, shape (N,)
        Any of :data:`~maglevsim.records.channels.CHANNELS`, SI (``g`` [m], ``i`` [A],
        ``a`` [m/s^2]); NaN or infinite where a sample is missing (stored as NaN).
    speed : float, str, pint Quantity or array_like of shape (N,), [m/s], optional
        Vehicle speed, >= 0 at every sample (0: standing); a scalar is held over the record. None:
        not known.
    start : float, str or pint Quantity, [m]
        Guideway coordinate of the front magnets at ``t[0]``.
    source : str
        The file, for messages.
    timebase : TimeGrid, optional
        Set by :func:`load_record` when the file's time column was uneven only by its printing
        and ``t`` is the uniform grid it was printed from (:func:`maglevsim._timebase.printed_grid`):
        the grid's rate and the printed precision assumed. None: ``t`` as given.

    Attributes
    ----------
    mask : dict name -> ndarray of bool, shape (N,)
        True where a channel's sample is present (not NaN).
    """

    t: np.ndarray
    channels: Mapping[str, np.ndarray]
    speed: np.ndarray | None = None
    start: float = 0.0
    source: str = "record"
    timebase: TimeGrid | None = None
    mask: Mapping[str, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        where = self.source
        t, _ = check_time(self.t, error=RecordError, where=where)
        chans = {}
        for name, values in self.channels.items():
            if name not in CHANNELS:
                raise RecordError(f"{where}: {name}: unknown channel; expected any of {', '.join(CHANNELS)}")
            v = np.array(to_si_array(values, CHANNEL_KINDS[name], name=name, error=RecordError), dtype=float)
            if v.shape != t.shape:
                raise RecordError(f"{where}: {name}: expected {t.size} samples like t, got shape {v.shape}")
            v[~np.isfinite(v)] = np.nan
            chans[name] = v
        if not chans:
            raise RecordError(f"{where}: no usable channel: expected any of {', '.join(CHANNELS)}")
        speed = None
        if self.speed is not None:
            if np.ndim(self.speed) == 0 or isinstance(self.speed, str):
                s = to_si(self.speed, "speed", name="speed", error=RecordError, where=where)
                speed = np.full(t.shape, s)
            else:
                speed = np.asarray(to_si_array(self.speed, "speed", name="speed", error=RecordError), dtype=float)
                if speed.shape != t.shape:
                    raise RecordError(f"{where}: speed: expected {t.size} samples like t, got shape {speed.shape}")
            if not np.all(np.isfinite(speed)) or np.any(speed < 0) or not np.any(speed > 0):
                raise RecordError(f"{where}: speed: expected a finite speed >= 0 m/s at every sample (0: standing), "
                                  f"> 0 somewhere")

        start = to_si(self.start, "length", name="start", error=RecordError, where=where)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "mask", {n: np.isfinite(v) for n, v in chans.items()})

    @property
    def names(self) -> tuple[str, ...]:
        """Signal channels present, in the order of :data:`~maglevsim.records.channels.CHANNELS`."""
        return tuple(n for n in CHANNELS if n in self.channels)

    @property
    def units(self) -> dict[str, str]:
        """SI unit of ``t``, every channel and (if known) ``speed``."""
        names = ["t", *self.names] + (["speed"] if self.speed is not None else [])
        return {n: unit_of(n) for n in names}

    @property
    def dt(self) -> float:
        """Mean sample step [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    def valid(self, name: str) -> np.ndarray:
        """Mask of the present samples of one channel.

        Parameters
        ----------
        name : str
            A channel of the record.

        Returns
        -------
        ndarray of bool, shape (N,)
            True where the sample is present (not NaN).
        """
        return self.mask[name]

    def select(self, channels: Sequence[str] | None = None) -> list[str]:
        """The channels to use: all of the record's, or the named ones, checked.

        Parameters
        ----------
        channels : sequence of str, optional
            Names from :data:`~maglevsim.records.channels.CHANNELS`; None: every channel of the record.

        Returns
        -------
        list of str

        Raises
        ------
        RecordError
            An unknown name, one the record does not carry, or an empty selection.
        """
        if channels is None:
            return list(self.names)
        names = list(channels)
        for n in names:
            if n not in CHANNELS:
                raise RecordError(f"{self.source}: {n}: unknown channel; expected any of {', '.join(CHANNELS)}")
            if n not in self.channels:
                raise RecordError(f"{self.source}: {n}: channel missing from the record (it has "
                                  f"{', '.join(self.names)})")
        if not names:
            raise RecordError(f"{self.source}: no channel to compare")
        return names

    def has(self, *names: str) -> bool:
        """True if the record carries every one of the channels.

        Parameters
        ----------
        *names : str
            Channel names.

        Returns
        -------
        bool
        """
        return all(n in self.channels for n in names)

    def x_front(self) -> np.ndarray:
        """Guideway coordinate of the front magnets at each sample (trapezoidal ``start + int v dt``).

        Returns
        -------
        ndarray, shape (N,), [m]

        Raises
        ------
        RecordError
            If the record has no speed.
        """
        speed = self._speed()
        inc = 0.5 * (speed[1:] + speed[:-1]) * np.diff(self.t)
        return self.start + np.concatenate([[0.0], np.cumsum(inc)])

    def _speed(self) -> np.ndarray:
        if self.speed is None:
            raise RecordError(f"{self.source}: no speed: give --speed or a 'speed' column [m/s]")
        return self.speed

    def require(self, *, uniform: bool | float = False, min_samples: int = 2, complete: bool = False,
                speed: bool = False) -> "Record":
        """The record itself, if it has what a consumer needs; else a one-line error.

        Parameters
        ----------
        uniform : bool or float
            Evenly spaced samples (see :func:`maglevsim._timebase.check_time`).
        min_samples : int
            Fewest samples.
        complete : bool
            No missing sample in any channel.
        speed : bool
            A known speed.

        Returns
        -------
        Record
            ``self``.

        Raises
        ------
        RecordError
            Naming the record and what it lacks.
        """
        check_time(self.t, error=RecordError, uniform=uniform, min_samples=min_samples, where=self.source)
        if complete:
            for name in self.names:
                if not self.mask[name].all():
                    raise RecordError(f"{self.source}: {name}: expected finite values (found NaN or infinity); "
                                      f"mask or interpolate gaps first")
        if speed:
            self._speed()
        return self

    def to_dict(self) -> dict[str, np.ndarray]:
        """The record as arrays.

        Returns
        -------
        dict name -> ndarray, shape (N,)
            ``{"t": t, name: values, ..., "speed": speed}`` (speed only if known), SI, NaN where missing.
        """
        out = {"t": self.t, **self.channels}
        if self.speed is not None:
            out["speed"] = self.speed
        return out


def _longest_missing_run(v: np.ndarray) -> tuple[int, int]:
    """(length, start index) of the longest run of non-finite samples."""
    bad = ~np.isfinite(v)
    if not bad.any():
        return 0, 0
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(stops - starts))
    return int(stops[k] - starts[k]), int(starts[k])


#: Largest value in absolute value of each kind of channel [SI] (:mod:`maglevsim.ranges`).
_LIMITS = {"length": (HEIGHT_MAX, "m", "a gap deviation"), "current": (CURRENT_MAX, "A", "a coil current"),
           "acceleration": (ACCELERATION_MAX, "m/s^2", "an acceleration"), "speed": (SPEED_MAX, "m/s", "a speed")}


def _check_range(where: str, name: str, v: np.ndarray, t: np.ndarray) -> None:
    """Refuse a channel with a value no sensor of its kind reads (a unit or scale mistake)."""
    limit, unit, what = _LIMITS[CHANNEL_KINDS[name]]
    with np.errstate(invalid="ignore"):
        over = np.isfinite(v) & (np.abs(v) > limit)       # NaN and inf are missing samples, masked
    if over.any():
        k = int(np.argmax(over))
        raise RecordError(f"{where}: {name}: {v[k]:.6g} {unit} at t = {t[k]:.6g} s is larger than {what} can be "
                          f"(at most {limit:g} {unit} in size); check the column's unit or scale")


def _check_seconds(where: str, t: np.ndarray) -> None:
    """Refuse a time column that reads as sample numbers, or at a rate no logger runs at."""
    steps = np.diff(t)
    if t.size >= 3 and np.all(t == np.round(t)) and np.all(steps == 1.0):
        raise RecordError(f"{where}: t: the times are {t[0]:g}, {t[1]:g}, {t[2]:g}, ... (whole numbers a step of 1 "
                          f"apart): sample numbers, not seconds; give the time in seconds, its unit (mapping: [time] "
                          f"unit = \"ms\") or the logging rate ([time] rate = \"2 kHz\")")
    rate = (t.size - 1) / (t[-1] - t[0])
    if rate > SAMPLE_RATE_MAX:
        raise RecordError(f"{where}: t: {rate:.6g} samples per second is faster than any logger (at most "
                          f"{SAMPLE_RATE_MAX:g} Hz); is the time in seconds? (mapping: [time] unit = \"ms\")")


def load_record(path: str | os.PathLike, mapping: RecordMap | Mapping | str | os.PathLike | None = None, *,
                speed: object = None, start: object = 0.0, max_nan_run: int | None = None) -> Record:
    """Read and check a record: the one loader of every measured or onboard record.

    Parameters
    ----------
    path : str or path
        CSV, ``.mat`` (v5 or v7.3) or HDF5 file.
    mapping : path, dict, RecordMap or None
        The mapping file (:mod:`maglevsim.records.mapping`); None: the project's own names, SI.
    speed : float, str or pint Quantity, [m/s], optional
        Vehicle speed if the file has no ``speed`` column (a column wins).
    start : float, str or pint Quantity, [m]
        Guideway coordinate of the front magnets at the first sample.
    max_nan_run : int, optional
        Longest run of missing samples (NaN or infinite) a channel may have; shorter runs are
        kept as NaN and masked out of fits. Default: 1 % of the record's samples (at least 1).

    Returns
    -------
    Record

    Raises
    ------
    RecordError
        One line naming the file and key (see the module docstring).

    Examples
    --------
    A logger's CSV in its own names and units (time in ms, the gap in mm about the nominal
    4 mm), read through a mapping (:mod:`maglevsim.records.mapping`; here a dict, usually a
    TOML file):

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from maglevsim.records import load_record
    >>> mapping = {"time": {"column": "time_ms", "unit": "ms"},
    ...            "channels": {"g1": {"column": "gap_fl", "unit": "mm", "offset": "4 mm"},
    ...                         "a1": "acc_fl"}}
    >>> log = '''time_ms,gap_fl,acc_fl
    ... 0,4.000,0.00
    ... 1,4.012,0.03
    ... 2,4.031,-0.02
    ... 3,4.025,0.01
    ... '''
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "log.csv"
    ...     _ = path.write_text(log)
    ...     rec = load_record(path, mapping, speed="20 m/s")
    >>> rec.names, rec.t, rec.units["g1"]
    (('g1', 'a1'), array([0.   , 0.001, 0.002, 0.003]), 'm')
    >>> print(np.round(rec.channels["g1"] * 1e6, 3))     # um
    [ 0. 12. 31. 25.]

    A bad record is one line naming the file and the key:

    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "bad.csv"
    ...     _ = path.write_text(log.replace("2,4.031", "1,4.031"))
    ...     load_record(path, mapping)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
        ...
    maglevsim.errors.RecordError: ...bad.csv: t: time repeats at sample 2: t[2] = 0.001 s after t[1] = 0.001 s; ...
    """
    path = Path(path)
    rmap = as_map(mapping)
    store = open_store(path, rmap.csv)
    try:
        t = rmap.time.convert(read_vector(store, rmap.time, rmap.where))
        raw: dict[str, np.ndarray] = {}
        if rmap.default:
            names = set(map(str, store.names()))
            for name in CHANNELS + ("speed",):
                for alias in (f"{name}_meas", name):       # the measured channel before the clean one
                    if alias in names:
                        raw[name] = read_vector(store, ChannelSource(name, alias, key=alias), "")
                        break
            if not any(n in raw for n in CHANNELS):
                raise RecordError(f"{path}: no channel named {', '.join(CHANNELS)} (SI units); "
                                  f"for other names or units give a mapping file (--map)")
        else:
            for src in rmap.channels:
                raw[src.name] = src.convert(read_vector(store, src, rmap.where))
    finally:
        store.close()
    where = str(path)
    t, _ = check_time(t, error=RecordError, where=where)
    _check_seconds(where, t)
    timebase = None
    try:
        check_time(t, error=RecordError, uniform=True, where=where)
    except RecordError:                     # uneven: by its printing alone, it is a uniform grid
        timebase = printed_grid(t)
        if timebase is not None:
            t = timebase.times(t.size)
    limit = max(1, int(round(0.01 * t.size))) if max_nan_run is None else int(max_nan_run)
    for name, v in raw.items():
        if v.size != t.size:
            raise RecordError(f"{where}: {name}: {v.size} samples, but the time vector has {t.size}")
        run, first = _longest_missing_run(v)
        if run > limit:
            raise RecordError(f"{where}: {name}: {run} missing (NaN) samples in a row from t = {t[first]:.6g} s; "
                              f"at most {limit} are masked (max_nan_run)")
    for name, v in raw.items():
        _check_range(where, name, v, t)
    v = raw.pop("speed", None)
    if v is None and speed is not None:
        v = to_si(speed, "speed", name="speed", error=RecordError, where=where)
    return Record(t, raw, v, start, source=where, timebase=timebase)


def read_measured(path: str | os.PathLike, mapping: RecordMap | Mapping | str | os.PathLike | None = None
                  ) -> dict[str, np.ndarray]:
    """A record file as arrays (:func:`load_record`, then :meth:`Record.to_dict`).

    Parameters
    ----------
    path : str or path
        CSV, ``.mat`` (v5 or v7.3) or HDF5 file.
    mapping : path, dict, RecordMap or None
        The mapping file; None: the project's own names, SI.

    Returns
    -------
    dict name -> ndarray, shape (N,)
        ``{"t": ..., "g1": ..., ...}``: 1-D float arrays, SI, NaN where missing.
    """
    return load_record(path, mapping).to_dict()
