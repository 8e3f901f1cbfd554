"""Time-domain guideway inputs of the closed loop: the paper's jump (eq. 19) and a joint crossing.

Both are the per-corner irregularity ``h`` [m], shape (N, 4), that :func:`maglevsim.simulate`
takes (positive widens the gap). The jump is the paper's rig input, at one corner; the joint
crossing is a step across one or both rails met by the front corners (1, 3) first and by the
rear ones (2, 4) ``l_v / v`` later (:mod:`maglevsim.geometry`). A crossing of a whole guideway
at varying speed is :func:`maglevsim.motion.corner_inputs`.

Physical arguments may be SI floats, pint Quantities or strings with a unit (``"1 mm"``),
converted once by :func:`maglevsim.units.to_si`; a wrong dimension raises
:class:`~maglevsim.InputError` naming the argument.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .geometry import CORNERS, CORNERS_ON, FRONT, RAILS
from .units import to_si, to_si_array

__all__ = ["jump", "cosine_step", "cosine_steps", "joint_inputs"]


def _si(value: object, kind: str, name: str) -> float:
    return to_si(value, kind, name=name, error=InputError)


def _time(t: object) -> np.ndarray:
    t = to_si_array(t, "time", name="t", error=InputError)
    if t.ndim != 1:
        raise InputError(f"t: expected a 1-D time vector, got shape {t.shape}")
    bad = ~np.isfinite(t)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(f"t: expected finite times, but sample {k} is {float(t[k])}")
    return t


def cosine_step(s: np.ndarray, height: float, length: float) -> np.ndarray:
    """A step of ``height`` with the cosine transition of eq. 19 over ``length``.

    ``height/2 (1 - cos(pi s / length))`` for ``0 <= s <= length``; 0 before, ``height`` after.

    Parameters
    ----------
    s : ndarray, any shape, [m]
        Distance travelled past the start of the step.
    height : float or ndarray broadcastable with ``s``, [m]
    length : float, [m], > 0

    Returns
    -------
    ndarray, shape of ``s`` (broadcast with ``height``), [m]
    """
    s = to_si_array(s, "length", name="s", error=InputError)
    height = to_si_array(height, "length", name="height", error=InputError)
    if height.ndim == 0:
        height = float(height)
    length = _si(length, "length", "length")
    if not length > 0:
        raise InputError(f"length: expected a finite length > 0 m, got {length!r}")
    frac = s / length
    c = np.where(frac >= 1.0, -1.0, 1.0)                  # cos(pi frac) past the step and before it (exact)
    inside = ~((frac <= 0.0) | (frac >= 1.0))              # the transition (and NaN): its cosine
    c[inside] = np.cos(np.pi * frac[inside])
    return 0.5 * height * (1.0 - c)


def jump(t: np.ndarray, corner: int, height: float, start: float, speed: float, length: float = 0.02) -> np.ndarray:
    """The paper's guideway jump at one corner (eq. 19), as the closed loop's input ``h``.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    corner : int, 1..4
    height : float, [m]
        Jump height ``h0``; positive widens the gap.
    start : float, [s]
        Time ``t0`` at which the sensor's leading edge reaches the jump.
    speed : float, [m/s], > 0
        Speed at which the jump passes under the sensor.
    length : float, [m], > 0
        Characteristic length ``lambda`` (the sensor diameter, 20 mm).

    Returns
    -------
    h : ndarray, shape (N, 4), [m]

    Examples
    --------
    A 1 mm jump under corner 2 that reaches the sensor at 0.1 s; at 0.2 m/s its 20 mm cosine
    transition takes 0.1 s:

    >>> import numpy as np
    >>> import maglevsim as ms
    >>> t = np.linspace(0.0, 0.3, 7)
    >>> h = ms.jump(t, corner=2, height=1e-3, start=0.1, speed=0.2)
    >>> h.shape
    (7, 4)
    >>> print(np.round(h * 1e3, 3))                      # mm; one column per corner
    [[0.  0.  0.  0. ]
     [0.  0.  0.  0. ]
     [0.  0.  0.  0. ]
     [0.  0.5 0.  0. ]
     [0.  1.  0.  0. ]
     [0.  1.  0.  0. ]
     [0.  1.  0.  0. ]]
    """
    t = _time(t)
    if isinstance(corner, bool) or corner not in CORNERS:
        raise InputError(f"corner: expected 1, 2, 3 or 4, got {corner!r}")
    height = _si(height, "length", "height")
    start = _si(start, "time", "start")
    speed = _si(speed, "speed", "speed")
    length = _si(length, "length", "length")
    if not speed > 0:
        raise InputError(f"speed: expected a finite speed > 0 m/s, got {speed!r}")
    if not length > 0:
        raise InputError(f"length: expected a finite length > 0 m, got {length!r}")
    h = np.zeros((t.size, 4))
    h[:, corner - 1] = cosine_step(speed * (t - start), height, length)
    return h


def cosine_steps(x: np.ndarray, positions, heights, length: float) -> np.ndarray:
    """The sum of :func:`cosine_step` steps at ``positions`` on an increasing grid, in
    ``O(len(x) + steps x samples per transition)``: each transition evaluated where it is, the
    steps' heights beyond it added by one cumulative sum.

    Parameters
    ----------
    x : ndarray, shape (N,), [m]
        Increasing positions.
    positions, heights : sequences of float, [m]
        Where each step starts, and its height.
    length : float, [m], > 0
        The transition's length (eq. 19).

    Returns
    -------
    ndarray, shape (N,), [m]
    """
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.size)
    beyond = np.zeros(x.size + 1)
    for x0, h in zip(positions, heights):
        lo, hi = np.searchsorted(x, [x0, x0 + length])
        out[lo:hi] += cosine_step(x[lo:hi] - x0, h, length)
        beyond[hi] += h
    return out + np.cumsum(beyond)[:-1]


def joint_inputs(t: np.ndarray, speed: float, height: float, *, rails: str = "both", start: float = 0.0,
                 length: float = 0.02, wheelbase: float = 0.5) -> np.ndarray:
    """Per-corner irregularity of a joint crossed at constant speed.

    The front corners (1, 3) on the rails with the joint meet it at ``start``, the rear ones
    (2, 4) at ``start + wheelbase / speed``, each through the cosine transition of eq. 19.

    Parameters
    ----------
    t : ndarray, shape (N,), [s]
    speed : float, [m/s], > 0
    height : float, [m]
        Step height; positive widens the gap.
    rails : {"left", "right", "both"}
        Rails with the joint (left: corners 1, 2; right: 3, 4).
    start : float, [s]
        When the front corners reach the joint.
    length : float, [m], > 0
        Transition length ``lambda`` of eq. 19.
    wheelbase : float, [m], > 0
        ``l_v``, the distance from the front to the rear magnets.

    Returns
    -------
    h : ndarray, shape (N, 4), [m]
    """
    t = _time(t)
    if rails not in RAILS:
        raise InputError(f"rails: expected one of {', '.join(RAILS)}, got {rails!r}")
    speed = _si(speed, "speed", "speed")
    height = _si(height, "length", "height")
    start = _si(start, "time", "start")
    length = _si(length, "length", "length")
    wheelbase = _si(wheelbase, "length", "wheelbase")
    if not speed > 0:
        raise InputError(f"speed: expected a finite speed > 0 m/s, got {speed!r}")
    if not length > 0:
        raise InputError(f"length: expected a finite length > 0 m, got {length!r}")
    if not wheelbase > 0:
        raise InputError(f"wheelbase: expected a finite length > 0 m, got {wheelbase!r}")
    h = np.zeros((t.size, 4))
    for k in CORNERS_ON[rails]:
        t_k = start if k in FRONT else start + wheelbase / speed
        h[:, k - 1] = cosine_step(speed * (t - t_k), height, length)
    return h
