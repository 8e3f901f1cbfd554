"""The vehicle's geometry: corner numbering, rails, front and rear, and the matrix ``W`` (eq. 4).

Corner numbering and signs (``docs/model.md``, "Coordinates and signs"), seen from above, the
vehicle travelling to the right::

                 rear                      front
     left  rail   2 (a=+w/2, b=+l/2) ----- 1 (a=+w/2, b=-l/2)      -> direction of travel
                  |                        |
     right rail   4 (a=-w/2, b=+l/2) ----- 3 (a=-w/2, b=-l/2)

Row ``k`` of ``W`` is ``[1, a_k, b_k]``: ``a > 0`` is the left side, ``b > 0`` the rear. The left
rail carries corners 1 (front) and 2 (rear), the right rail corners 3 (front) and 4 (rear). The
front magnets (1, 3) meet a guideway feature at ``x``; the rear ones (2, 4) ``l_v`` later.

This module is the one home of these maps: every other module imports them from here.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = [
    "CORNERS", "RAILS", "RAIL_CORNERS", "CORNERS_ON", "CORNER_RAIL", "CORNER_RAIL_INDEX", "FRONT", "REAR",
    "CORNER_BEHIND", "CORNER_NAMES", "CORNER_PATTERNS", "corner_offsets", "kinematic_matrix", "rail_flags",
    "on_rail",
]

#: Corner numbers, in the order of the rows of ``W`` and of every per-corner column (``h1..h4``).
CORNERS: tuple[int, ...] = (1, 2, 3, 4)
#: Where a guideway feature lies: one rail, or ``"both"`` (the two rails alike).
RAILS: tuple[str, ...] = ("left", "right", "both")
#: The (front, rear) corner of each rail; the rails in the column order of a profile (left, right).
RAIL_CORNERS: dict[str, tuple[int, int]] = {"left": (1, 2), "right": (3, 4)}
#: Corners under each choice of :data:`RAILS`.
CORNERS_ON: dict[str, tuple[int, ...]] = {"left": (1, 2), "right": (3, 4), "both": (1, 2, 3, 4)}
#: Rail of each corner.
CORNER_RAIL: dict[int, str] = {1: "left", 2: "left", 3: "right", 4: "right"}
#: Rail column (0 left, 1 right) of corners 1..4, in a profile of shape (N, 2).
CORNER_RAIL_INDEX: tuple[int, ...] = (0, 0, 1, 1)
#: Front corners (they meet a feature first) and rear corners (``l_v`` behind).
FRONT: tuple[int, ...] = (1, 3)
REAR: tuple[int, ...] = (2, 4)
#: 1 for the corners ``l_v`` behind the front magnets, 0 for the front ones; corners 1..4.
CORNER_BEHIND: tuple[int, ...] = (0, 1, 0, 1)
#: Where each corner sits.
CORNER_NAMES: dict[int, str] = {1: "left front", 2: "left rear", 3: "right front", 4: "right rear"}
#: Sign pattern of each modal channel over corners 1..4: the signs of the columns of ``W``
#: (roll lifts the left corners 1, 2; pitch lifts the rear corners 2, 4), and the twist.
CORNER_PATTERNS: dict[str, tuple[int, int, int, int]] = {
    "heave": (1, 1, 1, 1),
    "roll": (1, 1, -1, -1),
    "pitch": (-1, 1, -1, 1),
    "twist": (1, -1, -1, 1),
}


def corner_offsets(w_v: float, l_v: float) -> tuple[np.ndarray, np.ndarray]:
    """Lateral and longitudinal offsets ``a_k``, ``b_k`` of the corners (eq. 4).

    Parameters
    ----------
    w_v : float, [m]
        Width between the left and right magnets.
    l_v : float, [m]
        Length between the front and rear magnets.

    Returns
    -------
    a : ndarray, shape (4,), [m]
        ``[+w_v/2, +w_v/2, -w_v/2, -w_v/2]`` (left positive).
    b : ndarray, shape (4,), [m]
        ``[-l_v/2, +l_v/2, -l_v/2, +l_v/2]`` (rear positive).
    """
    a = 0.5 * float(w_v) * np.array([1.0, 1.0, -1.0, -1.0])
    b = 0.5 * float(l_v) * np.array([-1.0, 1.0, -1.0, 1.0])
    return a, b


def kinematic_matrix(w_v: float, l_v: float) -> np.ndarray:
    """The matrix ``W`` of eq. 4: corner displacements ``W q`` from ``q = [z, phi, theta]``.

    Parameters
    ----------
    w_v : float, [m]
        Width between the left and right magnets.
    l_v : float, [m]
        Length between the front and rear magnets.

    Returns
    -------
    W : ndarray, shape (4, 3), [m/m, m/rad, m/rad]
        Row ``k - 1`` is ``[1, a_k, b_k]`` (:func:`corner_offsets`).
    """
    a, b = corner_offsets(w_v, l_v)
    return np.column_stack([np.ones(4), a, b])


def rail_flags(rail: str, what: str = "rail") -> tuple[bool, bool]:
    """Whether ``rail`` (one of :data:`RAILS`) covers the left and the right rail.

    Parameters
    ----------
    rail : {"left", "right", "both"}
    what : str
        Name of the argument, for the error message (``"joint.rail"``).

    Returns
    -------
    left, right : bool

    Raises
    ------
    InputError
        For any other value.
    """
    if rail not in RAILS:
        raise InputError(f"{what}: expected 'left', 'right' or 'both', got {rail!r}")
    return rail in ("left", "both"), rail in ("right", "both")


def on_rail(feature_rail: str, rail: str) -> bool:
    """True if a feature on ``feature_rail`` (one of :data:`RAILS`) lies on the rail ``rail``.

    Parameters
    ----------
    feature_rail : {"left", "right", "both"}
    rail : {"left", "right"}
    """
    return feature_rail in (rail, "both")
