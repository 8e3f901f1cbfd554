"""Closed-loop modes: every pole with its frequency, damping, and a label for what moves.

The label comes from the mode itself, never from its index:

- **which block** moves, from the participation factors (Perez-Arriaga, Verghese and Schweppe,
  "Selective modal analysis", IEEE Trans. PAS-101(9), 1982): with right and left eigenvectors
  ``r``, ``l`` (``l^H r = 1``), state ``j`` takes the share ``|conj(l_j) r_j|`` (normalized to
  sum 1) of the mode. These shares do not change under a diagonal rescaling of the states, so
  they are the same in the balanced realization and in natural units. Shares are summed over
  the block groups: ``body`` (z, phi, theta and their rates), ``amplifier`` (``i<k>``,
  ``i<k>_rate``), ``filter`` (``sf<k>``), ``delay`` (``delay<k>_<j>``), ``controller`` (``pd<k>``).
- **which corner pattern**: heave ``[1, 1, 1, 1]``, roll ``[1, 1, -1, -1]``, pitch
  ``[-1, 1, -1, 1]`` (the columns of W, eq. 4) or twist ``[1, -1, -1, 1]`` (orthogonal to them,
  it does not move the body). The four corners have identical blocks, so in the coordinates
  that take every per-corner state onto these four patterns (the body states are already
  z, phi, theta) the closed loop's ``A`` is block diagonal: one block per pattern. This is
  checked entry by entry; then each block's eigenvalues are that pattern's modes, which also
  settles equal frequencies (with the plate inertias roll and pitch coincide exactly) that a
  plain eigen-decomposition would mix. If the check fails (corners not alike), the pattern is
  read from the right eigenvector's per-corner states of the dominant block instead, and is
  ``"mixed"`` when no pattern holds 90 % of it.

A mode dominated by the body is labelled with its pattern alone (``"heave"``, ``"roll"``,
``"pitch"``); any other by pattern and block (``"twist amplifier"``, ``"heave delay"``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..geometry import CORNER_PATTERNS
from ..loop import closed_loop
from ..parameters import Parameters
from ..system import LinearSystem

__all__ = ["Mode", "modes", "GROUPS", "state_group"]

#: Block groups of the closed loop's states.
GROUPS: tuple[str, ...] = ("body", "amplifier", "filter", "delay", "controller", "other")

_BODY_PATTERN = {"z": "heave", "phi": "roll", "theta": "pitch"}
_RULES = [
    (re.compile(r"^(z|phi|theta)(_dot)?$"), "body"),
    (re.compile(r"^i([1-4])(_rate)?$"), "amplifier"),
    (re.compile(r"^sf([1-4])$"), "filter"),
    (re.compile(r"^delay([1-4])(_\d+)$"), "delay"),
    (re.compile(r"^pd([1-4])$"), "controller"),
]
_PATTERN_NAMES = tuple(CORNER_PATTERNS)
_P4 = np.array([CORNER_PATTERNS[k] for k in _PATTERN_NAMES], dtype=float) / 2.0   # orthonormal rows


@dataclass(frozen=True)
class Mode:
    """One closed-loop pole and what moves in it.

    Parameters
    ----------
    pole : complex, [rad/s]
    freq_hz : float, [Hz]
        Natural frequency ``|pole| / 2 pi``.
    damping : float, [-]
        ``-Re(pole) / |pole|`` (negative for an unstable mode; NaN for a pole at 0).
    label : str
        ``"heave"``, ``"roll"``, ``"pitch"`` for a body mode, else ``"<pattern> <group>"``.
    group : str
        Block with the largest participation, one of :data:`GROUPS`.
    pattern : str
        ``"heave"``, ``"roll"``, ``"pitch"``, ``"twist"``, or ``"mixed"``.
    participation : tuple of (str, float)
        Share of each block group, largest first; the shares sum to 1.
    """

    pole: complex
    freq_hz: float
    damping: float
    label: str
    group: str
    pattern: str
    participation: tuple[tuple[str, float], ...]

    @property
    def stable(self) -> bool:
        return self.pole.real < 0

    def to_dict(self) -> dict:
        """``{real, imag, freq_hz, damping, mode, group, pattern, participation}`` for JSON."""
        return {"real": float(self.pole.real), "imag": float(self.pole.imag), "freq_hz": float(self.freq_hz),
                "damping": None if math.isnan(self.damping) else float(self.damping), "mode": self.label,
                "group": self.group, "pattern": self.pattern,
                "participation": {g: round(float(v), 6) for g, v in self.participation}}


def state_group(name: str) -> tuple[str, int | None, str]:
    """``(group, corner, kind)`` of a closed-loop state name (``"i3_rate"`` -> amplifier, 3, ``"_rate"``).

    ``kind`` names the state within its block (the same for all four corners); body states
    return their coordinate (``"z"``, ``"phi"``, ``"theta"``) and rate suffix.

    Parameters
    ----------
    name : str
    """
    for rule, group in _RULES:
        m = rule.match(name)
        if m:
            if group == "body":
                return group, None, m.group(1) + (m.group(2) or "")
            return group, int(m.group(1)), (m.group(2) or "") if m.lastindex and m.lastindex > 1 else ""
    return "other", None, name


def _participation(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues, right eigenvectors and participation shares (columns sum to 1) of ``A``."""
    B, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    lam, vl, vr = scipy.linalg.eig(B, left=True, right=True)
    share = np.abs(np.conj(vl) * vr)
    share /= share.sum(axis=0, keepdims=True)
    return lam, vr * scale[:, None], share            # vr in the coordinates of A


def _pattern_basis(states: tuple[str, ...]) -> tuple[np.ndarray, list[str | None], list[str]] | None:
    """Orthogonal ``T`` (x = T xi) onto corner patterns, each column's pattern and group.

    ``None`` if some state has no pattern (an unknown state, or a block missing at some corner).
    """
    n = len(states)
    info = [state_group(s) for s in states]
    T = np.zeros((n, n))
    patterns: list[str | None] = []
    groups: list[str] = []
    col = 0
    seen: dict[tuple[str, str], dict[int, int]] = {}
    for j, (group, corner, kind) in enumerate(info):
        if group == "body":
            T[j, col] = 1.0
            patterns.append(_BODY_PATTERN[kind.replace("_dot", "")])
            groups.append(group)
            col += 1
        elif group == "other":
            return None
        else:
            seen.setdefault((group, kind), {})[corner] = j
    for (group, _), corners in seen.items():
        if sorted(corners) != [1, 2, 3, 4]:
            return None
        for row, name in zip(_P4, _PATTERN_NAMES):
            for k, j in corners.items():
                T[j, col] = row[k - 1]
            patterns.append(name)
            groups.append(group)
            col += 1
    return T, patterns, groups


def _make_mode(lam: complex, shares: dict[str, float], pattern: str) -> Mode:
    order = sorted(((g, float(v)) for g, v in shares.items() if v > 0), key=lambda gv: -gv[1])
    group = order[0][0]
    label = pattern if group == "body" and pattern != "mixed" else f"{pattern} {group}".strip()
    mag = abs(lam)
    damping = -lam.real / mag if mag > 0 else math.nan
    return Mode(complex(lam), mag / (2 * math.pi), damping, label, group, pattern, tuple(order))


def _modes_by_pattern(A_nat: np.ndarray, basis) -> list[Mode] | None:
    T, patterns, groups = basis
    Ax = T.T @ A_nat @ T
    # an entry coupling two patterns must vanish against its row's and column's largest entries
    # (the geometric mean of the two does not change under a diagonal rescaling of the states)
    mag = np.abs(Ax)
    bound = np.sqrt(mag.max(axis=1)[:, None] * mag.max(axis=0)[None, :])
    pat = np.array(patterns)
    off = pat[:, None] != pat[None, :]
    if np.any(mag[off] > 1e-9 * bound[off]):
        return None
    out = []
    for name in _PATTERN_NAMES:
        idx = np.flatnonzero(pat == name)
        if idx.size == 0:
            continue
        lam, _, share = _participation(Ax[np.ix_(idx, idx)])
        g = [groups[i] for i in idx]
        for i, li in enumerate(lam):
            shares: dict[str, float] = {}
            for gj, sj in zip(g, share[:, i]):
                shares[gj] = shares.get(gj, 0.0) + sj
            out.append(_make_mode(li, shares, name))
    return out


def _modes_general(A: np.ndarray, states: tuple[str, ...], scale: np.ndarray) -> list[Mode]:
    lam, vr, share = _participation(A)
    info = [state_group(s) for s in states]
    out = []
    for i, li in enumerate(lam):
        shares: dict[str, float] = {}
        for (g, _, _), sj in zip(info, share[:, i]):
            shares[g] = shares.get(g, 0.0) + sj
        top = max(shares, key=shares.get)
        r = scale * vr[:, i]                                     # natural units
        energy = np.zeros(4)
        if top == "body":
            for (g, _, kind), sj in zip(info, share[:, i]):
                if g == "body":
                    energy[_PATTERN_NAMES.index(_BODY_PATTERN[kind.replace("_dot", "")])] += sj
        elif top != "other":
            kinds: dict[str, np.ndarray] = {}
            for j, (g, corner, kind) in enumerate(info):
                if g == top:
                    kinds.setdefault(kind, np.zeros(4, dtype=complex))[corner - 1] = r[j]
            for vec in kinds.values():
                energy += np.abs(_P4 @ vec) ** 2
        pattern = _PATTERN_NAMES[int(np.argmax(energy))] if energy.sum() > 0 and \
            energy.max() >= 0.9 * energy.sum() else "mixed"
        out.append(_make_mode(li, shares, pattern))
    return out


def modes(system: Parameters | LinearSystem | None = None) -> list[Mode]:
    """Every pole of the closed loop, labelled from its participation, sorted by frequency.

    Parameters
    ----------
    system : Parameters or LinearSystem, optional
        Parameters (default Table 1) to build :func:`~maglevsim.closed_loop` from (an unstable
        design is analysed, not refused), or a closed loop already built; its ``state_scale``
        gives the natural units of its states.

    Returns
    -------
    list of Mode
        ``n_states`` modes (complex pairs both listed), by frequency then imaginary part.
    """
    if system is None or isinstance(system, Parameters):
        system = closed_loop(system or Parameters.paper(), on_unstable="ignore")
    scale = system.state_scale
    A_nat = (scale[:, None] * system.A) / scale[None, :]
    basis = _pattern_basis(system.states)
    found = _modes_by_pattern(A_nat, basis) if basis is not None else None
    if found is None:
        found = _modes_general(system.A, system.states, scale)
    order = {name: i for i, name in enumerate(_PATTERN_NAMES + ("mixed",))}
    return sorted(found, key=lambda m: (float(f"{m.freq_hz:.9g}"), order[m.pattern], m.pole.imag))
