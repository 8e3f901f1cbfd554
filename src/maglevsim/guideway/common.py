"""Helpers shared by the guideway components: rails, lengths, finiteness."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..geometry import rail_flags
from ..units import to_si

__all__ = []


def _rails(rail: str, what: str) -> tuple[bool, bool]:
    """(left, right) covered by ``rail`` (:data:`maglevsim.geometry.RAILS`); InputError naming ``what.rail``."""
    return rail_flags(rail, f"{what}.rail")


def _length(value: object, name: str) -> float:
    """A length argument [m] (SI float, pint Quantity or ``"20 mm"``) as a float in m."""
    return to_si(value, "length", name=name, error=InputError)


def _lengths(obj: object, what: str, *names: str) -> None:
    """Convert the length fields ``names`` of the frozen ``obj`` to floats in m, in place."""
    for key in names:
        object.__setattr__(obj, key, _length(getattr(obj, key), f"{what}.{key}"))


def _finite(what: str, **values: float) -> None:
    for key, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{what}.{key}: expected a finite number, got {v!r}")


def _is_inf(v: object) -> bool:
    return isinstance(v, float) and math.isinf(v)


def _on_rails(values: np.ndarray, left: bool, right: bool) -> np.ndarray:
    """Stack one rail's values into shape (N, 2) on the rails selected."""
    out = np.zeros(values.shape + (2,))
    if left:
        out[..., 0] = values
    if right:
        out[..., 1] = values
    return out


# -- joints -----------------------------------------------------------------------------------
