"""The established baseline: inertial displacement from double-integrated acceleration, drift
held down by high-pass filtering, added to the measured gap, and a step detector on the result.

Per corner k (MODEL.md: ``g = c + h`` and ``c = -z_k``, so the rail is ``h = g + z_k``)::

    v_k = HP(int a_k dt),   z_k = HP(int v_k dt),   r_k = g_k + z_k

with ``HP`` a first-order high-pass at ``f_hp`` (default 0.1 Hz; causal, as on a vehicle) after each trapezoidal
integration: the usual guard against the drift that double integration makes of every offset.
It cannot remove the transient an accelerometer bias starts at the beginning of the record, nor
the wandering of a slow drift: they pass into ``r``, which is this method's weakness (and the
paper's motivation). Steps are found on ``r_k`` as the difference of the means of two windows
of ``window`` metres on either side (a guard of the transition length between them), less the
local slope of the rail taken from two further windows (so long waves do not read as steps), above
``threshold`` robust deviations, at least ``min_separation`` apart; each position is refined to
where ``r`` crosses the middle of the two levels (less half the transition length, to give the
joint's start). The front and rear corners of a rail see the
same step ``l_v`` apart; their estimates are averaged.

The profile is ``r`` of the front corners against position; it holds wavelengths from two
samples up to about ``v / (2 f_hp)``.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.ndimage
import scipy.signal

from ..parameters import Parameters
from ..geometry import RAIL_CORNERS
from ..records import Record
from .estimate import Estimate, StepEstimate, onboard, robust_std

__all__ = ["estimate_double_integration", "inertial_displacement"]


def _highpass(x: np.ndarray, f_hp: float, fs: float) -> np.ndarray:
    b, a = scipy.signal.butter(1, f_hp, btype="highpass", fs=fs)
    return scipy.signal.lfilter(b, a, x)


def _integrate(x: np.ndarray, dt: float) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * dt)])


def inertial_displacement(a: np.ndarray, dt: float, f_hp: float = 0.1) -> np.ndarray:
    """Double integration with a high-pass after each integration: ``a`` [m/s^2] -> ``z`` [m]."""
    fs = 1.0 / dt
    v = _highpass(_integrate(a, dt), f_hp, fs)
    return _highpass(_integrate(v, dt), f_hp, fs)


def _corner_steps(r: np.ndarray, t: np.ndarray, x: np.ndarray, speed: float, dt: float, window: float,
                  guard: float, threshold: float, min_separation: float):
    """Steps of one corner's rail estimate ``r``: (t, x, height, deviation) each."""
    n_w = max(2, int(round(window / (speed * dt))))
    n_g = max(1, int(math.ceil(guard / (speed * dt))) + 1)
    c = np.concatenate([[0.0], np.cumsum(r)])
    N = r.size
    n = np.arange(2 * n_w + n_g, N - 2 * n_w - n_g)
    if n.size == 0:
        return []

    def mean(a, b):                              # mean of r[n + a : n + b]
        return (c[n + b] - c[n + a]) / (b - a)

    m1, m2 = mean(-n_g - 2 * n_w + 1, -n_g - n_w + 1), mean(-n_g - n_w + 1, -n_g + 1)
    m3, m4 = mean(n_g, n_g + n_w), mean(n_g + n_w, n_g + 2 * n_w)
    slope = 0.5 * ((m2 - m1) + (m4 - m3)) / n_w  # the rail's local slope, per sample
    before, after = m2, m3
    D = (m3 - m2) - slope * (2 * n_g + n_w - 1)  # the jump between two lines of that slope
    sd = robust_std(D) or 1e-30
    z = np.abs(D) / sd
    sep = max(1, int(round(min_separation / (speed * dt))))
    peaks = np.flatnonzero((z >= threshold) & (z == scipy.ndimage.maximum_filter1d(z, size=2 * sep + 1)))
    out = []
    for k in peaks:
        i = n[k]
        lo_level, hi_level = before[k], after[k]
        mid = 0.5 * (lo_level + hi_level)
        seg = r[i - n_g: i + n_g + 1] - mid
        cross = np.flatnonzero(np.sign(seg[:-1]) != np.sign(seg[1:]))
        if cross.size:
            j = cross[np.argmin(np.abs(cross - n_g))]
            frac = seg[j] / (seg[j] - seg[j + 1]) if seg[j] != seg[j + 1] else 0.5
            tc = t[i - n_g + j] + frac * dt
        else:
            tc = t[i]
        out.append((tc, float(np.interp(tc, t, x)), float(D[k]), sd))
    return out


def estimate_double_integration(record: Record, params: Parameters | None = None, *, f_hp: float = 0.1,
                                window: float = 0.25, threshold: float = 8.0, min_separation: float = 1.0,
                                match: float = 0.1, length: float = 0.02) -> Estimate:
    """The baseline estimator (module docstring).

    Parameters
    ----------
    record : Record
        Needs ``g<k>`` and ``a<k>`` of a corner to use it.
    f_hp : float, [Hz]
        High-pass corner after each integration.
    window : float, [m]
        Averaging window on each side of a step.
    threshold : float
        Detection threshold in robust deviations of the step statistic.
    min_separation : float, [m]
    match : float, [m]
        Front and rear detections closer than this (after the ``l_v`` shift) are one step.
    """
    started = time.perf_counter()
    onboard(record)
    p = params or Parameters.paper()
    t, dt = record.t, record.dt
    x_front = record.x_front()
    v = float(np.median(record.speed))
    notes, used = [], []
    r_front = {}
    joints = []
    for rail, corners in RAIL_CORNERS.items():
        found = []
        for k, offset in zip(corners, (0.0, p.l_v)):
            if not record.has(f"g{k}", f"a{k}"):
                notes.append(f"corner {k}: needs g{k} and a{k}; not used")
                continue
            used += [f"g{k}", f"a{k}"]
            r = record.channels[f"g{k}"] + inertial_displacement(record.channels[f"a{k}"], dt, f_hp)
            if offset == 0.0:
                r_front[rail] = r
            # the middle of the cosine transition is lambda/2 past the joint's start
            found.append(_corner_steps(r, t, x_front - offset - 0.5 * length, v, dt, window, length, threshold,
                                       min_separation))
        if not found:
            notes.append(f"{rail} rail: no corner with both a gap and an acceleration channel: not estimated")
            continue
        # merge the corners' detections of the same step
        merged: list[list] = []
        for det in found:
            for tc, x, H, sd in det:
                for m in merged:
                    if abs(m[1] - x) < match:
                        m[4].append((tc, x, H, sd))
                        break
                else:
                    merged.append([tc, x, H, sd, [(tc, x, H, sd)]])
        for m in merged:
            group = m[4]
            Hs = np.array([g[2] for g in group])
            sds = np.array([g[3] for g in group])
            joints.append(StepEstimate(rail, float(np.mean([g[1] for g in group])), float(np.mean(Hs)),
                                       float(np.sqrt(np.sum(sds**2)) / len(group)), float(min(g[0] for g in group))))
    joints.sort(key=lambda j: (j.rail, j.x))
    dx = v * dt
    xg = np.arange(x_front[0], x_front[-1], dx)
    prof = np.zeros((xg.size, 2))
    for r_i, rail in enumerate(RAIL_CORNERS):
        if rail in r_front:
            prof[:, r_i] = np.interp(xg, x_front, r_front[rail])
        else:
            notes.append(f"{rail} rail profile: needs the front corner's gap and acceleration; left at zero")
    band = (2 * float(np.max(record.speed)) * dt, float(np.min(record.speed)) / (2 * f_hp))
    info = {"runtime_s": time.perf_counter() - started}
    return Estimate("double-integration", tuple(joints), xg, prof, band, tuple(notes), tuple(dict.fromkeys(used)), info)
