"""Girder sag: a half sine over each span."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..units import to_si_array
from .common import _finite, _lengths, _on_rails, _rails  # noqa: F401

__all__ = ["Sag"]


@dataclass(frozen=True)
class Sag:
    """Periodic girder sag: ``r(x) = amplitude |sin(pi (x - first) / span)|``.

    A half sine over each span between supports at ``first + n span``; ``amplitude`` is ``r`` at
    midspan (so a girder sagging down under magnets below the rail has ``amplitude < 0``).

    Parameters
    ----------
    span : float, [m], > 0
    amplitude : float, [m]
    first : float, [m]
        Position of a support.
    rail : {"left", "right", "both"}
    """

    span: float
    amplitude: float
    first: float = 0.0
    rail: str = "both"

    def __post_init__(self) -> None:
        _rails(self.rail, "sag")
        _lengths(self, "sag", "span", "amplitude", "first")
        _finite("sag", span=self.span, amplitude=self.amplitude, first=self.first)
        if not self.span > 0:
            raise InputError(f"sag.span: expected > 0 m, got {self.span!r}")

    def profile(self, x: np.ndarray) -> np.ndarray:
        """The sag on its rails.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        r = self.amplitude * np.abs(np.sin(np.pi * (x - self.first) / self.span))
        return _on_rails(r, *_rails(self.rail, "sag"))
