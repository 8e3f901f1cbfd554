"""Measurement noise for virtual testing: what a logger would record of a clean simulation.

Channels measured, per corner k = 1..4:

- ``g<k>_meas`` [m]: the gap sensor's reading, the gap under the sensor ``c_k + hs_k``
  (equal to the effective gap ``g_k`` when the sensor sits over its magnet, ``d_s = 0``);
- ``i<k>_meas`` [A]: the coil current ``i_k``;
- ``a<k>_meas`` [m/s^2]: the corner accelerometer ``a_k`` (eq. 18).

The logger (:class:`maglevsim.logger.Logger`, :attr:`NoiseModel.logger`) applies each sensor's
calibration (gain ``1 + e`` and offset ``o``), filters the clean signals against aliasing and
samples them at ``logging_rate`` (by default a linear-phase FIR with its delay compensated; no
resampling when no rate is given; :mod:`maglevsim.logger`), then adds::

    y_meas = (1 + e) AA[y] + o + n           white noise, RMS gap / current / acceleration
    a_meas = a + n + b + d(t)                accelerometers: bias b and a slow drift d
    d(t_0) = 0,  d(t_j) - d(t_{j-1}) ~ N(0, q^2 (t_j - t_{j-1}))     (a random walk, q [m/s^2/sqrt(s)])

and finally rounds every channel to its quantization step (``step * round(y / step)``).

Given the true speed and a logger with a tachometer, the record has ``speed_meas`` [m/s] too:
``(1 + e_v) v`` sampled like the other channels, plus white noise of RMS ``logger.speed_noise``,
never below zero (a tachometer reads a speed: a vehicle standing reads 0).

Every noise draw comes from one ``numpy.random.default_rng(seed)``, always in the same order and
size (gap noise, current noise, acceleration noise, drift increments, each of shape (n, 4), then
the tachometer's noise of shape (n,)), so that changing one RMS never changes the noise of another
channel; the calibration comes from its own generator (:func:`maglevsim.logger.draw_calibration`).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .errors import InputError
from .logger import Logger, draw_calibration, log_samples
from .simulation import Result
from .units import to_si, to_si_array

__all__ = ["NoiseModel", "measure", "MEASURED_UNITS"]

_GROUPS = ("gap", "current", "acceleration")
#: The clean outputs a record's channels are made of, in the order of :meth:`NoiseModel.channels`.
_CLEAN = tuple(f"{p}{k}" for p in "cia" for k in range(1, 5))
_PREFIX = {"gap": "g", "current": "i", "acceleration": "a"}
#: Unit of each measured channel group.
MEASURED_UNITS = {"gap": "m", "current": "A", "acceleration": "m/s^2"}


#: Kind (:data:`maglevsim.units.DIMENSIONS`) of each channel group's noise and quantization step.
_KIND = {"gap": "length", "current": "current", "acceleration": "acceleration"}


def _nonneg(key: str, v: object, kind: str) -> float:
    """``v`` (SI float, pint Quantity or string with a unit) as a finite SI float >= 0."""
    value = to_si(v, kind, name=f"noise.{key}", error=InputError)
    if value < 0:
        raise InputError(f"noise.{key}: expected a finite value >= 0, got {v!r}")
    return value


@dataclass(frozen=True)
class NoiseModel:
    """Measurement noise, all seeded.

    Parameters
    ----------
    seed : int, >= 0
    gap : float, [m]
        RMS of the white noise on the gap readings.
    current : float, [A]
        RMS of the white noise on the currents.
    acceleration : float, [m/s^2]
        RMS of the white noise on the accelerometers.
    acceleration_bias : float or tuple of 4 floats, [m/s^2]
        Constant offset of the accelerometers (one value for all, or one per corner).
    acceleration_drift : float, [m/s^2/sqrt(s)]
        Random-walk intensity ``q`` of the accelerometer drift: its RMS after ``t`` seconds is
        ``q sqrt(t)``.
    quantization : mapping group -> float, [m], [A], [m/s^2]
        Step per group (``"gap"``, ``"current"``, ``"acceleration"``); 0 or missing: none.
    logging_rate : float or None, [Hz]
        Samples per second of the logger; None: the simulation's rate.
    logger : Logger
        Anti-aliasing filter and calibration errors (default: the FIR filter, no calibration error).

    Notes
    -----
    Every quantity may be an SI float, a pint Quantity or a string with its unit (``"2 um"``,
    ``"1 kHz"``), converted here; a wrong dimension raises :class:`~maglevsim.InputError`.
    """

    seed: int
    gap: float = 0.0
    current: float = 0.0
    acceleration: float = 0.0
    acceleration_bias: float | tuple[float, float, float, float] = 0.0
    acceleration_drift: float = 0.0
    quantization: Mapping[str, float] = field(default_factory=dict)
    logging_rate: float | None = None
    logger: Logger = field(default_factory=Logger)

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"noise.seed: expected an integer >= 0, got {self.seed!r}")
        for key in _GROUPS:
            object.__setattr__(self, key, _nonneg(key, getattr(self, key), _KIND[key]))
        object.__setattr__(self, "acceleration_drift",
                           _nonneg("acceleration_drift", self.acceleration_drift, "acceleration_random_walk"))
        bias = self.acceleration_bias
        if hasattr(bias, "magnitude") and np.ndim(bias.magnitude) == 1:
            bias = list(to_si_array(bias, "acceleration", name="noise.acceleration_bias", error=InputError))
        if isinstance(bias, (list, tuple, np.ndarray)):
            if len(bias) != 4:
                raise InputError(f"noise.acceleration_bias: expected one value or 4 (corners 1..4), got {len(bias)}")
            vals = tuple(to_si(b, "acceleration", name=f"noise.acceleration_bias[{k}]", error=InputError)
                         for k, b in enumerate(bias))
        else:
            vals = (to_si(bias, "acceleration", name="noise.acceleration_bias", error=InputError),) * 4
        object.__setattr__(self, "acceleration_bias", vals)
        q = dict(self.quantization)
        for key, step in q.items():
            if key not in _GROUPS:
                raise InputError(f"noise.quantization.{key}: unknown channel group; expected one of {', '.join(_GROUPS)}")
            q[key] = _nonneg(f"quantization.{key}", step, _KIND[key])
        object.__setattr__(self, "quantization", q)
        if self.logging_rate is not None:
            r = to_si(self.logging_rate, "frequency", name="noise.logging_rate", error=InputError)
            if r <= 0:
                raise InputError(f"noise.logging_rate: expected a rate > 0 Hz, got {self.logging_rate!r}")
            object.__setattr__(self, "logging_rate", r)
        if not isinstance(self.logger, Logger):
            raise InputError(f"noise.logger: expected a maglevsim.logger.Logger, got {type(self.logger).__name__}")

    @staticmethod
    def channels() -> tuple[str, ...]:
        """Names of the measured channels: ``g1_meas..g4_meas, i1_meas.., a1_meas..``.

        Returns
        -------
        tuple of str, length 12
        """
        return tuple(f"{_PREFIX[g]}{k}_meas" for g in _GROUPS for k in range(1, 5))

    def logging_times(self, t: np.ndarray) -> np.ndarray:
        """The logger's sample times within ``t[0]..t[-1]``: ``t`` itself if no rate is given.

        Parameters
        ----------
        t : ndarray, shape (N,), [s]
            The simulation's times.

        Returns
        -------
        ndarray, shape (n,), [s]
        """
        t = to_si_array(t, "time", name="t", error=InputError)
        if self.logging_rate is None:
            return t
        span = t[-1] - t[0]
        n = int(math.floor(span * self.logging_rate * (1 + 1e-12))) + 1
        return t[0] + np.arange(n) / self.logging_rate


#: Largest scratch buffer of normal draws kept per thread [float64 values] (32 MB): a record's noise
#: up to 262,144 logged samples reuses it, a longer one draws into fresh memory.
_SCRATCH_MAX = 1 << 22
_SCRATCH = threading.local()


def _normal_draws(rng: np.random.Generator, n: int) -> np.ndarray:
    """``4 n 4`` standard normal draws of ``rng``, shape (4, n, 4), in the order of four ``standard_normal((n, 4))``.

    Drawn into one buffer kept per thread (up to :data:`_SCRATCH_MAX` values): the same numbers as
    four fresh arrays, without a fresh array's page faults at every record. Valid until the next call.
    """
    size = 16 * n
    if size > _SCRATCH_MAX:
        return rng.standard_normal((4, n, 4))
    buf = getattr(_SCRATCH, "normal", None)
    if buf is None or buf.size < size:
        buf = _SCRATCH.normal = np.empty(max(size, 1 << 16))
    out = buf[:size].reshape(4, n, 4)
    rng.standard_normal(out=out)
    return out


def measure(result: Result, hs: np.ndarray, noise: NoiseModel, *, speed: np.ndarray | None = None) -> Result:
    """The logged, noisy channels of a clean closed-loop result.

    Parameters
    ----------
    result : Result
        A single record with ``c1..c4``, ``i1..i4``, ``a1..a4``.
    hs : ndarray, shape (N, 4), [m]
        Irregularity under the gap sensors (``h`` when ``d_s = 0``).
    noise : NoiseModel
    speed : ndarray, shape (N,), [m/s], optional
        The true speed; with a tachometer in ``noise.logger``, the record has ``speed_meas``.

    Returns
    -------
    Result
        ``t`` at the logging rate; channels :meth:`NoiseModel.channels` (and ``speed_meas``), SI units.
    """
    t = result.t
    hs = np.asarray(hs, dtype=float)
    if hs.shape != (t.size, 4):
        raise InputError(f"hs: expected shape {(t.size, 4)}, got {hs.shape}")
    if noise.logging_rate is not None and t.size > 1:
        rate = (t.size - 1) / (t[-1] - t[0])
        if noise.logging_rate > rate * (1 + 1e-9):
            raise InputError(f"noise.logging_rate: expected at most the simulation's rate {rate:g} Hz, "
                             f"got {noise.logging_rate:g} Hz")
    logger = noise.logger
    tach = speed is not None and logger.tachometer
    if tach:
        speed = np.asarray(speed, dtype=float)
        if speed.shape != t.shape:
            raise InputError(f"speed: expected shape {t.shape}, got {speed.shape}")
    cal = draw_calibration(noise.seed, logger)
    m = 13 if tach else 12
    clean = np.empty((t.size, m))                  # [c + hs, i, a] (1 + e) + o, then the tachometer's (1 + e_v) v
    if result.y.ndim == 2 and all(name in result.outputs for name in _CLEAN):
        order = [result.outputs.index(name) for name in _CLEAN]
        clean[:, :12] = result.y[:, :12] if order == list(range(12)) else result.y[:, order]
        clean[:, :4] += hs                         # c + hs, whole rows at a time
    else:
        for k in range(4):
            np.add(result[f"c{k + 1}"], hs[:, k], out=clean[:, k])
            clean[:, 4 + k] = result[f"i{k + 1}"]
            clean[:, 8 + k] = result[f"a{k + 1}"]
    clean[:, :12] *= cal.gain[None, :]
    clean[:, :12] += cal.offset[None, :]
    if tach:
        np.multiply(cal.speed_gain, speed, out=clean[:, 12])
    tl = noise.logging_times(t)
    n = tl.size
    logged = log_samples(t, clean, tl, logger, noise.logging_rate)
    rng = np.random.default_rng(noise.seed)
    draws = _normal_draws(rng, n)                  # the stream of four (n, 4) draws, in their order
    white = {g: draws[j] for j, g in enumerate(_GROUPS)}
    steps = draws[3]
    y = np.empty((n, m))
    for j, g in enumerate(_GROUPS):
        np.multiply(getattr(noise, g), white[g], out=y[:, 4 * j:4 * j + 4])
    y[:, :12] += logged[:, :12]                    # each channel's noise plus its logged signal, whole rows at a time
    for j, g in enumerate(_GROUPS):
        block = y[:, 4 * j:4 * j + 4]
        if g == "acceleration":
            block += np.asarray(noise.acceleration_bias)[None, :]
            if noise.acceleration_drift > 0 and n > 1:
                dt = np.diff(tl)[:, None]
                block[1:] += np.cumsum(noise.acceleration_drift * np.sqrt(dt) * steps[1:], axis=0)
        step = noise.quantization.get(g, 0.0)
        if step > 0:
            block[...] = step * np.round(block / step)
    names = NoiseModel.channels()
    units = {name: MEASURED_UNITS[g] for g in _GROUPS for name in names if name.startswith(_PREFIX[g])}
    if tach:
        # a tachometer reads a speed, never below zero (a vehicle standing reads 0)
        y[:, 12] = np.maximum(logged[:, 12] + (logger.speed_noise or 0.0) * rng.standard_normal(n), 0.0)
        names += ("speed_meas",)
        units["speed_meas"] = "m/s"
    return Result(tl, y, names, units)
