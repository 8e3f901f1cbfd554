"""The guideway: two rails, each a surface profile ``r(x)`` [m] along the track coordinate ``x`` [m].

::

    left  rail  (corners 1, 2)   r_left(x)
    right rail  (corners 3, 4)   r_right(x)           x -->  (direction of travel)

A positive ``r`` widens the gap (docs/model.md, "Moving over a guideway"), like the jump ``h`` of
eq. 2: a joint of height ``H > 0`` is a step that widens the gap by ``H`` after it. Under an EMS
vehicle, whose magnets sit below the rail, a rail that moves *down* narrows the gap: its ``r`` is
negative.

A :class:`Guideway` is a sum of components, each a frozen description from which ``r(x)`` is a
pure function of ``x`` (the same ``x`` always gives the same value, whatever else is asked):

- :class:`Joint`: one step with the cosine transition of eq. 19 over ``length``;
- :class:`JointSeries`: regular girder joints, heights drawn from a seeded distribution;
- :class:`Sag`: periodic girder sag, a half sine per span;
- :class:`RandomIrregularity`: a seeded random profile with a given one-sided PSD
  (:mod:`maglevsim.spectra`) over a wavelength band, rails independent or correlated;
- :class:`MeasuredProfile`: a measured ``x, left, right`` table, interpolated linearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..units import to_si, to_si_array
from .common import _is_inf
from .joints import FixedHeights, Joint, JointSeries, NormalHeights, UniformHeights
from .measured import MeasuredProfile
from .roughness import RandomIrregularity
from .sag import Sag

__all__ = [
    "Joint", "NormalHeights", "UniformHeights", "FixedHeights", "JointSeries", "Sag", "RandomIrregularity",
    "MeasuredProfile", "Guideway",
]


_COMPONENTS = (Joint, JointSeries, Sag, RandomIrregularity, MeasuredProfile)


@dataclass(frozen=True)
class Guideway:
    """Two rails, the sum of ``components``.

    Parameters
    ----------
    components : tuple of Joint, JointSeries, Sag, RandomIrregularity, MeasuredProfile
    """

    components: tuple = field(default_factory=tuple)

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        for c in comps:
            if not isinstance(c, _COMPONENTS):
                raise InputError(f"guideway: expected components of type {', '.join(t.__name__ for t in _COMPONENTS)}, "
                                 f"got {type(c).__name__}")
        object.__setattr__(self, "components", comps)

    def profile(self, x: np.ndarray) -> np.ndarray:
        """Both rails at ``x``.

        Parameters
        ----------
        x : ndarray, shape (N,), [m]

        Returns
        -------
        r : ndarray, shape (N, 2), [m]
            Column 0 the left rail (corners 1, 2), column 1 the right rail (corners 3, 4).
        """
        x = to_si_array(x, "length", name="x", error=InputError)
        if x.ndim != 1:
            raise InputError(f"x: expected a 1-D array of positions, got shape {x.shape}")
        r = np.zeros((x.size, 2))
        run: list[Joint] = []                   # consecutive single joints, summed at once
        for c in self.components + (None,):
            if isinstance(c, Joint):
                run.append(c)
                continue
            if run:
                r += _steps_profile(x, run) if len(run) > 1 else run[0].profile(x)
                run = []
            if c is not None:
                r += c.profile(x)
        return r

    def joints(self, x_min: float = -math.inf, x_max: float = math.inf) -> list[Joint]:
        """Every joint with ``x_min <= position <= x_max``, explicit and from series, by position.

        Parameters
        ----------
        x_min, x_max : float, [m]

        Returns
        -------
        list of Joint
        """
        x_min = to_si(x_min, "length", name="x_min", error=InputError) if not _is_inf(x_min) else x_min
        x_max = to_si(x_max, "length", name="x_max", error=InputError) if not _is_inf(x_max) else x_max
        out: list[Joint] = []
        for c in self.components:
            if isinstance(c, Joint):
                if x_min <= c.position <= x_max:
                    out.append(c)
            elif isinstance(c, JointSeries):
                out.extend(c.joints(x_min, x_max))
        return sorted(out, key=lambda j: (j.position, j.rail))


def _steps_profile(x: np.ndarray, steps: list[Joint]) -> np.ndarray:
    """The sum of single joints' profiles, shape (N, 2) [m], in ``O(N + J log N)``: each transition
    evaluated where it is, the heights beyond it by one cumulative sum (:func:`maglevsim.inputs.cosine_steps`),
    not every joint over every sample (a line of 1,000 joints under a pass of 10^6 samples)."""
    from ..inputs import cosine_steps

    order = None if x.size < 2 or bool(np.all(np.diff(x) >= 0)) else np.argsort(x, kind="stable")
    xs = x if order is None else x[order]
    out = np.zeros((x.size, 2))
    for r, rail in enumerate(("left", "right")):
        mine = [j for j in steps if j.rail in (rail, "both")]
        for length in sorted({j.length for j in mine}):
            same = [j for j in mine if j.length == length]
            out[:, r] += cosine_steps(xs, [j.position for j in same], [j.height for j in same], length)
    if order is not None:
        unsorted = np.empty_like(out)
        unsorted[order] = out
        out = unsorted
    return out
