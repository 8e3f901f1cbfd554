"""Benchmark of maglevsim.identification.identify against a plain least-squares fit of the same problem.

Run: ``python benchmarks/identify.py`` (``--quick``: the short rig case only). Two synthetic records
from known, perturbed parameters plus seeded noise, six free quantities (I_xx, I_yy, K_z and the jump's
height, start and speed):

  (a) the tests' rig case: 0.6 s at 2 kHz, jump at 0.2 s (1,201 samples x 12 channels);
  (b) the paper's run: 5 s at 10 kHz, jump at 2.5 s (50,001 samples x 12 channels).

The peer is what one would write with the scenario API alone: ``scipy.optimize.least_squares`` with its
default 2-point Jacobian, on the same centred, noise-weighted residual, each evaluation a
``Scenario.with_values`` and ``run_scenario``. It prints the wall time of each, their ratio, and the
largest difference of the two estimates in units of identify's standard error.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import scipy.optimize

from maglevsim.identification import identify, noise_level
from maglevsim.records import Record
from maglevsim.scenario import Scenario, run_scenario
from maglevsim.validation import model_signals

CASES = {
    "rig 0.6 s at 2 kHz": ("0.6 s", "2 kHz", "0.2 s", "0.203 s"),
    "paper 5 s at 10 kHz": ("5 s", "10 kHz", "2.5 s", "2.503 s"),
}
FREE = {"vehicle.I_xx": ("kg*m^2", 0.6), "vehicle.I_yy": ("kg*m^2", 2.8), "vehicle.K_z": ("N/mm", -230.0),
        "jump.0.height": ("mm", 1.2), "jump.0.start": ("s", None), "jump.0.speed": ("m/s", 0.25)}


def scenario(duration, rate, start):
    return Scenario.from_text(f"""
[run]
duration = "{duration}"
sample_rate = "{rate}"
[[jump]]
corner = 2
height = "1 mm"
start = "{start}"
speed = "0.2 m/s"
[noise]
seed = 7
gap = "2 um"
current = "20 mA"
acceleration = "0.05 m/s^2"
""")


def peer(rec: Record, nominal: Scenario, x0: np.ndarray):
    """least_squares with a 2-point Jacobian; every evaluation through with_values and run_scenario."""
    names = list(rec.names)
    Y = np.column_stack([rec.channels[n] for n in names])
    sigma = np.array([noise_level(Y[:, c]) for c in range(len(names))])

    def residual(x):
        sc = nominal.with_values({p: f"{float(v)!r} {FREE[p][0]}" for p, v in zip(FREE, x)})
        sim = model_signals(run_scenario(sc), names)
        E = Y - np.column_stack([sim[n] for n in names])
        return ((E - E.mean(axis=0)) / sigma).ravel()

    sol = scipy.optimize.least_squares(residual, x0, x_scale=np.abs(x0), method="trf")
    return dict(zip(FREE, sol.x)), sol.nfev + sol.njev * len(FREE)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    for label, (duration, rate, start, true_start) in CASES.items():
        if args.quick and "paper" in label:
            continue
        nominal = scenario(duration, rate, start)
        truth = nominal.with_values({**{p: f"{v} {u}" for p, (u, v) in FREE.items() if v is not None},
                                     "jump.0.start": true_start})
        m = run_scenario(truth).measured
        rec = Record(m.t, {n[:2]: m[n] for n in m.outputs})
        free = [p.removeprefix("vehicle.") for p in FREE]
        identify(rec, nominal, free)                                    # warm up (numba compile)
        t0 = time.perf_counter()
        ident = identify(rec, nominal, free)
        t_id = time.perf_counter() - t0
        t0 = time.perf_counter()
        x0 = np.array([0.5, 3.125, -215.0, 1.0, float(start.split()[0]), 0.2])   # nominal, in FREE's units
        est, evals = peer(rec, nominal, x0)
        t_peer = time.perf_counter() - t0
        scale = {"vehicle.K_z": 1e3, "jump.0.height": 1e-3}
        worst = max(abs(est[p] * scale.get(p, 1.0) - ident[p.removeprefix("vehicle.")].value)
                    / ident[p.removeprefix("vehicle.")].std for p in FREE)
        print(f"\n{label}: {rec.t.size} samples x {len(rec.names)} channels, {len(free)} free quantities")
        for e in ident.estimates:
            print(f"  {e.name:14s} {e.quantity.show(e.value):>16s} +- {e.quantity.show(e.std):>16s}   "
                  f"95 %: [{e.quantity.show(e.ci95[0])}, {e.quantity.show(e.ci95[1])}]")
        print(f"  identify: {t_id:.2f} s ({ident.simulations} simulations);  peer: {t_peer:.2f} s ({evals} "
              f"simulations);  peer / identify = {t_peer / t_id:.1f}")
        print(f"  largest difference of the estimates: {worst:.3f} standard errors")


if __name__ == "__main__":
    main()
