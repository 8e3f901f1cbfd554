"""Step templates: the closed loop's response, on every onboard channel, to a unit joint step.

A joint of height 1 on the left rail reaches the front magnet (corner 1) at ``s = 0`` and the rear
magnet (corner 2) ``l_v / v`` later, with the cosine transition of eq. 19 over ``length``; a
sensor mounted ``d_s`` ahead of its magnet sees it ``d_s / v`` earlier. The template is that
response, simulated exactly on a grid ``oversample`` times finer than the record's and
interpolated by cubic splines, so that a step may sit anywhere between two samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline

from ..errors import InputError
from ._loops import vehicle_loop
from ..geometry import RAIL_CORNERS
from ..inputs import cosine_step
from ..parameters import Parameters
from ..simulation import simulate
from ..units import to_si

__all__ = ["StepTemplate", "step_template", "step_response"]


@dataclass(frozen=True, eq=False)
class StepTemplate:
    """The response to a unit step on one rail, per channel.

    Parameters
    ----------
    rail : str
    channels : tuple of str
    s : ndarray, shape (L,), [s]
        Time relative to the front magnet meeting the step, from ``-pre`` to ``post``.
    values : ndarray, shape (L, n_channels), [m/m, A/m, (m/s^2)/m]
    spline, dspline : callable
        Cubic interpolant of ``values`` over ``s``, and its derivative.
    """

    rail: str
    channels: tuple[str, ...]
    s: np.ndarray
    values: np.ndarray
    spline: object
    dspline: object

    @property
    def pre(self) -> float:
        """Length of the window before the front magnet meets the step [s]."""
        return float(-self.s[0])

    @property
    def post(self) -> float:
        """Length of the window after it [s]."""
        return float(self.s[-1])

    def derivative(self, s: np.ndarray) -> np.ndarray:
        """d/ds of the template; zero outside the window.

        Parameters
        ----------
        s : ndarray, shape (n,), [s]
            Times relative to the front magnet meeting the step.

        Returns
        -------
        ndarray, shape (n, n_channels), [channel units per metre of step, per second]
        """
        s = np.asarray(s, dtype=float)
        d = self.dspline(np.clip(s, self.s[0], self.s[-1]))
        d[(s < self.s[0]) | (s > self.s[-1])] = 0.0
        return d

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """Template at times ``s``; zero before the window, its last value after.

        Parameters
        ----------
        s : ndarray, shape (n,), [s]
            Times relative to the front magnet meeting the step (any).

        Returns
        -------
        ndarray, shape (n, n_channels), [channel units per metre of step]
        """
        s = np.asarray(s, dtype=float)
        out = self.spline(np.clip(s, self.s[0], self.s[-1]))
        out[s < self.s[0]] = 0.0
        return out


def step_template(params: Parameters, rail: str, speed: float, dt: float, channels: tuple[str, ...], *,
                  oversample: int = 16, pre: float = 0.02, post: float = 0.35, sensor_offset: float = 0.0,
                  length: float = 0.02) -> StepTemplate:
    """Simulate the unit-step template of ``rail`` (module docstring) for a record.

    Parameters
    ----------
    params : Parameters
        The vehicle.
    rail : str
        ``"left"`` (corners 1, 2) or ``"right"`` (corners 3, 4).
    speed : float, [m/s]
        Speed at which the step is crossed (> 0).
    dt : float, [s]
        The record's step.
    channels : tuple of str
        Record channel names (``g<k>`` is the gap sensor's reading ``c_k + hs_k``, ``i<k>``,
        ``a<k>``).
    oversample : int
        The template's grid is ``oversample`` times finer than ``dt``.
    pre, post : float, [s]
        Window before and after the front magnet meets the step (``pre`` is widened to cover a
        sensor offset).
    sensor_offset : float, [m]
        Gap sensors mounted this far ahead of their magnets.
    length : float, [m]
        Transition length of the joint (eq. 19).

    Returns
    -------
    StepTemplate
    """
    s, values = step_response(params, rail, speed, dt, channels, oversample=oversample, pre=pre, post=post,
                              sensor_offset=sensor_offset, length=length)
    spline = make_interp_spline(s, values, k=3)
    return StepTemplate(rail, tuple(channels), s, values, spline, spline.derivative())


def step_response(params: Parameters, rail: str, speed: float, dt: float, channels: tuple[str, ...], *,
                  oversample: int = 16, pre: float = 0.02, post: float = 0.35, sensor_offset: float = 0.0,
                  length: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """The samples of :func:`step_template` on its fine grid, without its splines (for a caller
    that interpolates them itself, linearly).

    Parameters
    ----------
    params : Parameters
        The vehicle.
    rail : str
        ``"left"`` (corners 1, 2) or ``"right"`` (corners 3, 4).
    speed : float, [m/s]
        Speed at which the step is crossed (> 0).
    dt : float, [s]
        The record's step.
    channels : tuple of str
        Record channel names, as :func:`step_template`.
    oversample : int
        The grid is ``oversample`` times finer than ``dt``.
    pre, post : float, [s]
        Window before and after the front magnet meets the step.
    sensor_offset : float, [m]
        Gap sensors mounted this far ahead of their magnets.
    length : float, [m]
        Transition length of the joint (eq. 19).

    Returns
    -------
    s : ndarray, shape (L,), [s]
        Time relative to the front magnet meeting the step.
    values : ndarray, shape (L, n_channels), [m/m, A/m, (m/s^2)/m]
    """
    speed = to_si(speed, "speed", name="speed", error=InputError)
    dt = to_si(dt, "time", name="dt", error=InputError)
    pre = to_si(pre, "time", name="pre", error=InputError)
    post = to_si(post, "time", name="post", error=InputError)
    sensor_offset = to_si(sensor_offset, "length", name="sensor_offset", error=InputError)
    length = to_si(length, "length", name="length", error=InputError)
    if not (speed > 0 and dt > 0):
        raise InputError(f"speed, dt: expected > 0, got {speed!r} m/s and {dt!r} s")
    if rail not in RAIL_CORNERS:
        raise InputError(f"rail: expected one of {', '.join(RAIL_CORNERS)}, got {rail!r}")
    pre = max(pre, 2 * abs(sensor_offset) / speed + 4 * dt)
    dtf = dt / oversample
    n_pre = int(np.ceil(pre / dtf))
    s = (np.arange(n_pre + int(np.ceil(post / dtf)) + 1) - n_pre) * dtf
    front, rear = RAIL_CORNERS[rail]
    separate = sensor_offset != 0.0
    loop = vehicle_loop(params, separate)
    h = np.zeros((s.size, 4))
    h[:, front - 1] = cosine_step(speed * s, 1.0, length)
    h[:, rear - 1] = cosine_step(speed * s - params.l_v, 1.0, length)
    if separate:
        hs = np.zeros_like(h)
        hs[:, front - 1] = cosine_step(speed * s + sensor_offset, 1.0, length)
        hs[:, rear - 1] = cosine_step(speed * s + sensor_offset - params.l_v, 1.0, length)
        u = np.hstack([h, hs])
    else:
        hs, u = h, h
    outputs = tuple(f"c{ch[1]}" if ch[0] == "g" else ch for ch in channels)
    res = simulate(loop, s - s[0], u, outputs=outputs)
    values = res.y.copy()
    for j, ch in enumerate(channels):
        if ch[0] == "g":                     # the sensor reads the gap under it: c + hs
            values[:, j] += hs[:, int(ch[1]) - 1]
    return s, values
