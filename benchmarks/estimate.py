"""Benchmark of the guideway-monitoring estimators over a grid of noise levels, step heights and
speeds, each case a scenario file run through the simulator, then estimated and scored.

Run: ``python benchmarks/estimate.py`` (``--quick`` for a smaller grid). Each case is 300 m of
guideway with a joint every 10 to 15 m on each rail (drawn independently per rail), step heights
uniform in the case's range with a random sign, simulated at 32 kHz (fine enough for a 20 mm transition at 30 m/s)
and logged at 2 kHz with the
case's noise (the "good installation" of the issue times a factor: gap 2 um, current 20 mA,
acceleration 0.02 m/s^2 RMS, plus a 0.05 m/s^2 bias per accelerometer and a slow drift). Rough
cases add the German low-disturbance spectrum (1 m to 80 m). Matches within 0.1 m.
Prints one table: recall, precision, height RMS error, position RMS error, profile RMS error in
the method's claimed band, and the estimator's run time per hour of record.
"""

from __future__ import annotations

import argparse
import itertools
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

LENGTH = 300.0


def scenario_text(speed: float, heights: tuple[float, float], noise: float, rough: bool, seed: int) -> str:
    rng = np.random.default_rng(seed)
    lines = ["[run]", f'duration = "{LENGTH / speed + 0.5:.6g} s"', 'sample_rate = "32 kHz"', f'speed = "{speed:g} m/s"',
             'start = "-2 m"', ""]
    for rail in ("left", "right"):
        x = rng.uniform(2.0, 8.0)
        while x < LENGTH - 3:
            h = rng.uniform(*heights) * rng.choice([-1.0, 1.0])
            lines += ["[[guideway.joint]]", f'rail = "{rail}"', f'position = "{x:.4f} m"', f'height = "{h * 1e3:.5f} mm"', ""]
            x += rng.uniform(10.0, 15.0)
    if rough:
        lines += ["[guideway.random]", 'spectrum = "german-low"', 'band = ["1 m", "80 m"]', f"seed = {seed + 1}", ""]
    lines += ["[noise]", f'gap = "{2 * noise:g} um"', f'current = "{20 * noise:g} mA"',
              f'acceleration = "{0.02 * noise:g} m/s^2"', 'acceleration_bias = "0.05 m/s^2"',
              'acceleration_drift = "1e-3 m/s^2/s^0.5"', 'logging_rate = "2 kHz"', f"seed = {seed + 2}", ""]
    return "\n".join(lines)


def run_case(workdir: Path, name: str, text: str) -> list[dict]:
    from maglevsim.monitoring import METHODS
    from maglevsim.records import load_record
    from maglevsim.monitoring.score import score_dir
    from maglevsim.output import write_run
    from maglevsim.scenario import Scenario, run_scenario

    case = workdir / name
    case.mkdir(parents=True)
    (case / "scenario.toml").write_text(text)
    sc = Scenario.from_toml(case / "scenario.toml")
    write_run(run_scenario(sc), case / "truth", plots=False)
    measured = case / "truth" / ("measured.csv" if (case / "truth" / "measured.csv").exists() else "signals.csv")
    rec = load_record(measured, speed=sc.motion.speed, start=sc.motion.start)
    rows = []
    for method, f in METHODS.items():
        t0 = time.perf_counter()
        est = f(rec, sc.params)
        elapsed = time.perf_counter() - t0
        est.write(case / method)
        s = score_dir(case / method, case / "truth", 0.1).to_dict()
        rows.append({"method": method, "min_per_hour": elapsed / (rec.t[-1] - rec.t[0]) * 60, **s})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    speeds = (10.0, 30.0) if args.quick else (10.0, 20.0, 30.0)
    heights = {"0.1-1 mm": (0.1e-3, 1e-3)} if args.quick else {"0.1-0.3 mm": (0.1e-3, 0.3e-3),
                                                                "0.3-1 mm": (0.3e-3, 1e-3)}
    noises = (1.0,) if args.quick else (0.5, 1.0, 2.0)
    cases = [(v, hk, n, False) for v, hk, n in itertools.product(speeds, heights, noises)]
    cases += [(v, list(heights)[-1], 1.0, True) for v in speeds]
    rows = []
    with tempfile.TemporaryDirectory(dir=os.environ.get("BENCH_DIR")) as tmp:
        for k, (v, hk, n, rough) in enumerate(cases):
            name = f"v{v:g}_h{hk}_n{n:g}{'_rough' if rough else ''}".replace(" ", "")
            for r in run_case(Path(tmp), name, scenario_text(v, heights[hk], n, rough, seed=100 + k)):
                rows.append({"speed": v, "heights": hk, "noise": n, "rough": rough, **r})
    df = pd.DataFrame(rows)
    df["height_rmse_um"] = df["height_rmse"] * 1e6
    df["position_rmse_mm"] = df["position_rmse"] * 1e3
    df["profile_rmse_um"] = df["profile_rmse"] * 1e6
    cols = ["method", "speed", "heights", "noise", "rough", "n_true", "recall", "precision", "height_rmse_um",
            "position_rmse_mm", "profile_rmse_um", "min_per_hour"]
    with pd.option_context("display.width", 200, "display.max_rows", 200, "display.float_format", "{:.3g}".format):
        print(df[cols].sort_values(["method", "rough", "speed", "heights", "noise"]).to_string(index=False))
        agg = df.groupby(["method", "rough"]).agg(recall=("recall", "min"), precision=("precision", "min"),
                                                   height_rmse_um=("height_rmse_um", "max"),
                                                   position_rmse_mm=("position_rmse_mm", "max"),
                                                   min_per_hour=("min_per_hour", "max"))
        print("\nworst case per method (min recall/precision, max errors and run time):")
        print(agg.to_string())
    m = df[(df.method == "model") & ~df.rough]
    b = df[(df.method == "double-integration") & ~df.rough]
    print(f"\nmodel vs baseline height RMS error (smooth rails): worst model {m.height_rmse_um.max():.3g} um, "
          f"best baseline {b.height_rmse_um.min():.3g} um, ratio of medians "
          f"{b.height_rmse_um.median() / m.height_rmse_um.median():.0f}x")


if __name__ == "__main__":
    main()
