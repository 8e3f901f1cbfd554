"""Checks of the simulator's inputs: an evenly spaced time vector, and input arrays of the right shape."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..system import LinearSystem
from ..units import to_si_array

__all__ = ["check_time", "check_inputs", "check_finite"]


def check_time(t: np.ndarray) -> tuple[np.ndarray, float]:
    """``t`` as a float array and its step; it must be 1-D, finite, increasing, evenly spaced.

    Parameters
    ----------
    t : ndarray, shape (N,), [s], N >= 2
        Numbers in s or a pint Quantity array.

    Returns
    -------
    t : ndarray, shape (N,), [s]
    dt : float, [s]
    """
    t = to_si_array(t, "time", name="t", error=InputError)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"t: expected a 1-D time vector of at least 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError("t: expected finite times, found NaN or infinity")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0:
        raise InputError("t: expected increasing times")
    steps = np.diff(t)
    if np.max(np.abs(steps - dt)) > 1e-6 * dt + 1e-12 * max(abs(t[0]), abs(t[-1])):
        k = int(np.argmax(np.abs(steps - dt)))
        raise InputError(f"t: expected evenly spaced samples (step {dt:.6g} s), but t[{k + 1}] - t[{k}] = {steps[k]:.6g} s")
    return t, float(dt)


def check_inputs(sys: LinearSystem, t: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``h`` as float, shape (N, m) or (B, N, m) exactly; nothing is broadcast.

    Parameters
    ----------
    sys : LinearSystem
        Its ``m`` inputs.
    t : ndarray, shape (N,), [s]
    h : ndarray, shape (N, m) or (B, N, m)

    Returns
    -------
    ndarray of float, the shape of ``h``
    """
    h = np.asarray(h, dtype=float)
    m, N = len(sys.inputs), t.size
    ok = (h.ndim == 2 and h.shape == (N, m)) or (h.ndim == 3 and h.shape[1:] == (N, m))
    if not ok:
        raise InputError(f"h: expected shape (N, {m}) = {(N, m)} or (B, {N}, {m}) for inputs "
                         f"{', '.join(sys.inputs)}, got {h.shape}")
    check_finite("h", h)
    return h


def check_finite(name: str, a: np.ndarray) -> None:
    """Raise :class:`~maglevsim.InputError` naming ``name`` and the first non-finite entry of ``a``.

    Parameters
    ----------
    name : str
    a : ndarray, any shape
    """
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise InputError(f"{name}: expected finite values, found {a[tuple(bad)]} at index {tuple(int(i) for i in bad)}")


