"""Onboard records for guideway monitoring: time, gap/current/acceleration channels, speed.

A record is what a monitoring vehicle logs: ``t`` [s] and any of ``g1..g4`` [m] (gap sensor
readings: the effective gap deviation under each sensor), ``i1..i4`` [A] (coil currents) and
``a1..a4`` [m/s^2] (corner accelerometers), all noisy. The speed comes from a ``speed`` column
[m/s] or is given as one number; the front magnets are at ``x = x0`` at ``t[0]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import RecordError
from ..geometry import RAIL_CORNERS

__all__ = ["Record", "read_record", "CHANNELS", "RAIL_CORNERS"]

#: Channel names a record may carry.
CHANNELS: tuple[str, ...] = tuple(f"{p}{k}" for p in "gia" for k in range(1, 5))


@dataclass(frozen=True, eq=False)
class Record:
    """A validated onboard record.

    Attributes
    ----------
    t : ndarray, shape (N,), [s]
        Evenly spaced, increasing.
    channels : dict str -> ndarray (N,)
        Subset of :data:`CHANNELS`, SI units.
    speed : ndarray, shape (N,), [m/s]
        Vehicle speed, > 0.
    x0 : float, [m]
        Guideway coordinate of the front magnets at ``t[0]``.
    """

    t: np.ndarray
    channels: Mapping[str, np.ndarray]
    speed: np.ndarray
    x0: float = 0.0
    source: str = field(default="record")

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        where = self.source
        if t.ndim != 1 or t.size < 16:
            raise RecordError(f"{where}: t: expected a time column of at least 16 samples, got {t.size}")
        if not np.all(np.isfinite(t)):
            raise RecordError(f"{where}: t: expected finite times")
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise RecordError(f"{where}: t: time must increase, but t[{k + 1}] = {t[k + 1]:.9g} s follows "
                              f"t[{k}] = {t[k]:.9g} s")
        step = (t[-1] - t[0]) / (t.size - 1)
        if np.max(np.abs(dt - step)) > 1e-3 * step:
            raise RecordError(f"{where}: t: expected evenly spaced samples (step {step:.6g} s); resample the record first")
        chans = {}
        for name, values in self.channels.items():
            if name not in CHANNELS:
                raise RecordError(f"{where}: {name}: unknown channel; expected any of {', '.join(CHANNELS)}")
            v = np.asarray(values, dtype=float)
            if v.shape != t.shape:
                raise RecordError(f"{where}: {name}: expected {t.size} samples, got {v.shape}")
            if not np.all(np.isfinite(v)):
                raise RecordError(f"{where}: {name}: expected finite values (found NaN or infinity); "
                                  f"mask or interpolate gaps first")
            chans[name] = v
        if not chans:
            raise RecordError(f"{where}: no usable channel: expected any of {', '.join(CHANNELS)}")
        speed = np.broadcast_to(np.asarray(self.speed, dtype=float), t.shape).copy()
        if not np.all(np.isfinite(speed)) or np.any(speed <= 0):
            raise RecordError(f"{where}: speed: expected a finite speed > 0 m/s at every sample")
        if not math.isfinite(self.x0):
            raise RecordError(f"{where}: x0: expected a finite position")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "speed", speed)

    @property
    def dt(self) -> float:
        """Sample step [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    def x_front(self) -> np.ndarray:
        """Guideway coordinate of the front magnets at each sample [m] (trapezoidal ``int v dt``)."""
        inc = 0.5 * (self.speed[1:] + self.speed[:-1]) * np.diff(self.t)
        return self.x0 + np.concatenate([[0.0], np.cumsum(inc)])

    def has(self, *names: str) -> bool:
        return all(n in self.channels for n in names)


def read_record(path: str | Path, *, speed: float | None = None, x0: float = 0.0,
                mapping: str | Path | None = None) -> Record:
    """Read a record from CSV (header row of names, SI units; ``#`` comment lines allowed).

    Columns ``t`` and any of :data:`CHANNELS` (``g1_meas``-style names of a scenario's
    ``signals.csv`` are understood too); the speed from ``speed`` or the ``speed`` argument.
    Other files (``.mat``) and other column names go through a mapping file, when
    :mod:`maglevsim.records` is available.
    """
    path = Path(path)
    if mapping is not None or path.suffix.lower() == ".mat":
        try:
            from ..records import read_measured  # noqa: WPS433 (optional: the validation module)
        except ImportError:
            raise RecordError(f"{path}: reading .mat files and mapping files needs maglevsim.records") from None
        table = read_measured(path, mapping)
        cols = {k: np.asarray(v, dtype=float) for k, v in table.items()}
    else:
        import pandas as pd

        try:
            df = pd.read_csv(path, comment="#")
        except FileNotFoundError:
            raise RecordError(f"{path}: no such file") from None
        except (OSError, ValueError) as exc:
            raise RecordError(f"{path}: cannot read as CSV ({exc})") from None
        cols = {}
        for c in df.columns:
            name = str(c).strip()
            try:
                cols[name] = df[c].to_numpy(dtype=float)
            except (TypeError, ValueError):
                raise RecordError(f"{path}: column {name}: expected numbers") from None
    if "t" not in cols:
        raise RecordError(f"{path}: no time column 't'")
    channels = {}
    for name in CHANNELS:
        for alias in (name, f"{name}_meas"):
            if alias in cols:
                channels[name] = cols[alias]
    # prefer the measured channels of a scenario's signals.csv over the clean ones
    for name in CHANNELS:
        if f"{name}_meas" in cols:
            channels[name] = cols[f"{name}_meas"]
    if "speed" in cols:
        v = cols["speed"]
    elif speed is not None:
        v = float(speed)
    else:
        raise RecordError(f"{path}: no speed: give --speed or a 'speed' column [m/s]")
    return Record(cols["t"], channels, v, x0, source=str(path))
