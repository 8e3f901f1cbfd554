"""An example estimator for the bench: the gap plus the double-integrated acceleration, band-limited.

Usable both ways (README, "Putting your estimator on the bench")::

    maglevsim estimate rec.csv --speed "20 m/s" --out est --method examples/plugin_estimator.py:estimate
    maglevsim estimate rec.csv --speed "20 m/s" --out est --method-command "python examples/plugin_estimator.py"

The method (the inertial principle, docs/model.md: the rail under corner k is ``h_k = g_k + z_k``
with ``z_k`` the corner's own vertical position, up positive):

1. ``z_k``: the corner's acceleration ``a_k``, its mean removed, integrated twice (trapezoidal);
   a least-squares quadratic in time (the unknown initial position and velocity, a bias) removed.
   Without ``a_k`` the corner is taken as still (``z_k = 0``: the gap alone).
2. ``r_k = g_k + z_k`` onto a uniform grid of guideway positions, where every corner saw the rail
   (the rear corners are ``l_v`` behind the front ones); on each rail the front and the rear
   corner's are averaged.
3. High-passed in space, zero-phase (a 4th-order Butterworth run forward and backward), at the
   wavenumber ``1 / LONGEST``: longer waves are the accelerometers' noise and drift, not the rail.
4. Steps: the difference of the means of two windows of ``WINDOW`` metres either side of each
   point, less the local slope (from the next two windows out) times their distance; a peak of it above ``THRESHOLD`` robust deviations (and above ``MIN_HEIGHT``), at least
   ``MIN_SEPARATION`` from a larger one, is a joint: height the difference, position the peak
   less half the joint's transition ``LENGTH``.

The same arithmetic runs in both modes (:func:`estimate_arrays`, numpy and scipy only); the
program reads the bench's folder with numpy, ``tomllib`` and ``json`` alone, so it needs no
maglevsim, and its files read back to the same floats as the function's tables.
"""

from __future__ import annotations

import json
import os
import sys
import tomllib
from pathlib import Path

import numpy as np
import scipy.signal

__all__ = ["estimate", "estimate_arrays", "main", "LONGEST", "WINDOW", "THRESHOLD", "MIN_HEIGHT",
           "MIN_SEPARATION", "LENGTH"]

#: Longest wavelength kept in the profile [m].
LONGEST = 50.0
#: Averaging window on each side of a step [m].
WINDOW = 0.25
#: Detection threshold, in robust deviations of the step statistic.
THRESHOLD = 8.0
#: Smallest step reported [m].
MIN_HEIGHT = 20e-6
#: Closest two steps on one rail [m].
MIN_SEPARATION = 1.0
#: Transition length of a joint [m] (eq. 19).
LENGTH = 0.02
RAILS = {"left": (1, 2), "right": (3, 4)}


def _integrated(a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Position from acceleration: twice trapezoidal, less a least-squares quadratic in time."""
    a = a - a.mean()
    dt = np.diff(t)
    v = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)])
    z = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    tau = (t - t[0]) / max(t[-1] - t[0], 1e-12)
    basis = np.column_stack([np.ones_like(tau), tau, tau**2])
    coef, *_ = np.linalg.lstsq(basis, z, rcond=None)
    return z - basis @ coef


def estimate_arrays(t: np.ndarray, channels: dict, speed: np.ndarray, start: float, l_v: float) -> dict:
    """The estimate from plain arrays (module docstring).

    Parameters
    ----------
    t : ndarray, shape (n,), [s]
        Evenly spaced times.
    channels : dict name -> ndarray, shape (n,)
        ``g1..g4`` [m] (each rail needs its front gap ``g1`` / ``g3``) and any of ``a1..a4`` [m/s^2].
    speed : ndarray, shape (n,), [m/s]
    start : float, [m]
        Position of the front magnets at ``t[0]``.
    l_v : float, [m]
        Front to rear magnets.

    Returns
    -------
    dict
        ``joints`` (``rail, x, height`` lists [m]), ``profile`` (``x, left, right`` arrays [m]),
        ``band`` (shortest, longest) [m] and ``notes``.
    """
    x_front = start + np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    n = t.size
    # where every corner with a gap sensor saw the rail: the rear ones l_v behind the front ones
    rear = any(f"g{k}" in channels for _, k in RAILS.values())
    grid = np.linspace(x_front[0], x_front[-1] - (l_v if rear else 0.0), n)
    dx = grid[1] - grid[0]
    sos = scipy.signal.butter(4, 1.0 / LONGEST, btype="highpass", fs=1.0 / dx, output="sos")
    w = max(2, int(round(WINDOW / dx)))
    guard = max(1, int(round(LENGTH / dx)))
    joints = {"rail": [], "x": [], "height": []}
    profile = {"x": grid}
    notes = []
    for rail, corners in RAILS.items():
        looks, seen = [], []
        for k, shift in zip(corners, (0.0, l_v)):
            if f"g{k}" not in channels:
                continue
            if f"a{k}" in channels:
                r = channels[f"g{k}"] + _integrated(channels[f"a{k}"], t)
            else:
                r = channels[f"g{k}"]
                notes.append(f"corner {k}: no accelerometer, the gap alone")
            xs = x_front - shift                              # where corner k is on the rail
            looks.append(np.interp(grid, xs, r))
            seen.append((grid >= xs[0]) & (grid <= xs[-1]))
        if not looks:
            raise ValueError(f"{rail} rail: no gap channel (expected g{corners[0]} or g{corners[1]})")
        stack = np.array(looks)
        count = np.sum(seen, axis=0)
        r = np.where(count > 0, np.sum(stack * np.array(seen), axis=0) / np.maximum(count, 1), stack[0])
        r = scipy.signal.sosfiltfilt(sos, r - r.mean())
        profile[rail] = r
        # the step statistic: mean after less mean before, a guard of the transition between
        c = np.concatenate([[0.0], np.cumsum(r)])
        stat = np.zeros(n)
        idx = np.arange(2 * w + guard, n - 2 * w - guard)

        def mean(a, b):                                   # mean of r[i + a : i + b] for every i of idx
            return (c[idx + b] - c[idx + a]) / (b - a)

        after, before = mean(guard, guard + w), mean(-guard - w, -guard)
        # the local slope from the next windows out on each side, so long waves do not read as steps
        slope = 0.5 * ((mean(guard + w, guard + 2 * w) - after) + (before - mean(-guard - 2 * w, -guard - w))) / w
        stat[idx] = after - before - slope * (2 * guard + w)
        sigma = 1.4826 * np.median(np.abs(stat[idx] - np.median(stat[idx])))
        level = max(THRESHOLD * sigma, MIN_HEIGHT)
        sep = max(1, int(round(MIN_SEPARATION / dx)))
        peaks, _ = scipy.signal.find_peaks(np.abs(stat), height=level, distance=sep)
        for p in peaks:
            joints["rail"].append(rail)
            joints["x"].append(float(grid[p] - 0.5 * LENGTH))
            joints["height"].append(float(stat[p]))
    return {"joints": joints, "profile": profile, "band": (2.0 * dx, LONGEST), "notes": notes}


def estimate(record, params):
    """The bench's function interface: ``--method examples/plugin_estimator.py:estimate``.

    Parameters
    ----------
    record : maglevsim.records.Record
        Evenly spaced, with a speed.
    params : maglevsim.Parameters
        The nominal vehicle (its ``l_v``).

    Returns
    -------
    dict
        ``joints`` and ``profile`` tables (pandas DataFrames), ``band`` and ``notes``.
    """
    import pandas as pd

    out = estimate_arrays(record.t, dict(record.channels), record.speed, record.start, params.l_v)
    return {**out, "joints": pd.DataFrame(out["joints"]), "profile": pd.DataFrame(out["profile"])}


def main(argv: list[str] | None = None) -> int:
    """The bench's program interface: ``--method-command "python examples/plugin_estimator.py"``.

    Parameters
    ----------
    argv : list of str, optional
        The folder as the last argument (else ``$MAGLEVSIM_BENCH_DIR``).

    Returns
    -------
    int
        0.
    """
    argv = sys.argv[1:] if argv is None else argv
    folder = Path(argv[-1] if argv else os.environ["MAGLEVSIM_BENCH_DIR"])
    with open(folder / "record.csv", encoding="utf-8") as f:
        names = f.readline().strip().split(",")
        data = np.loadtxt(f, delimiter=",", ndmin=2)
    cols = dict(zip(names, data.T))
    params = tomllib.loads((folder / "params.toml").read_text(encoding="utf-8"))
    l_v = float(params["l_v"].split()[0])                   # the bench writes SI: "0.5 m"
    run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
    channels = {k: v for k, v in cols.items() if k not in ("t", "speed")}
    out = estimate_arrays(cols["t"], channels, cols["speed"], float(run["start_m"]), l_v)
    j, p = out["joints"], out["profile"]
    lines = ["rail,x,height"] + [f"{r},{x!r},{h!r}" for r, x, h in zip(j["rail"], j["x"], j["height"])]
    (folder / "joints.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    table = np.column_stack([p["x"], p["left"], p["right"]])
    np.savetxt(folder / "profile.csv", table, delimiter=",", header="x,left,right", comments="", fmt="%.17g")
    (folder / "estimate.json").write_text(json.dumps({"band_m": list(out["band"]), "notes": out["notes"]}) + "\n",
                                          encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
