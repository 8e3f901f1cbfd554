"""An hour of record as one-minute files of one vehicle: each file estimated alone, or all together.

Run: ``python benchmarks/estimate_files.py`` (``--files N`` one-minute records, default 6;
``--seconds`` each file's length; ``--dir`` a folder to keep the records in, a record already there
used again; ``--no-cli`` the in-process timings only).

The records: ``examples/bench_base.toml`` (sampled-nonlinear truth, the anti-aliased FIR logger at
2 kHz with 1 % sensor gain errors and offsets, a tachometer 0.2 % off, German low-disturbance
rails, joints every 12.007 / 13.492 m of 0.1-1 mm) at 20 m/s, one vehicle drawn once within 10 %
of nominal (mass, amplifier bandwidth), the files consecutive stretches of one guideway (file
``k`` starts at ``k`` minutes of track). Every file has the same noise seed, so the same sensors'
gains and offsets (the logger draws them from it) and the same tachometer.

Timed, every path told only the nominal vehicle and the logger of ``run.json`` (``linear-phase``):

- **alone** (the peer): each file by :func:`maglevsim.monitoring.estimate_smoother`, as
  ``maglevsim estimate FILE`` runs it (its own calibration, chain, rail level);
- **batch**: all files by :func:`maglevsim.monitoring.smoother.estimate_records` (the set-up on the
  first file, every other on it);
- with the command line (unless ``--no-cli``): ``maglevsim estimate FILE --out DIR`` per file, each a
  process, against one ``maglevsim estimate FILE ... --out DIR`` (start-up, reading, the files and
  figures written).

Printed: minutes per hour of record of each, and the two paths' agreement per file (joints
matched within 0.1 m, their heights' RMS and largest difference, the profiles' RMS difference)
and against the truth (recall, precision, heights' RMS error); the load average.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import tomli_w

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SPEED = 20.0


def scenario(k: int, seconds: float) -> dict:
    """File ``k``'s scenario: one vehicle (drawn once), the guideway's ``k``-th stretch."""
    rng = np.random.default_rng([3200, 0])
    m, f_amp = 150.0 * float(rng.uniform(0.9, 1.1)), 1500.0 * float(rng.uniform(0.9, 1.1))
    base = tomllib.loads((EXAMPLES / "bench_base.toml").read_text())
    base["vehicle"].update(m=f"{m:.6g} kg", f_amp=f"{f_amp:.6g} Hz")
    base["run"].update(duration=f"{seconds:g} s", speed=f"{SPEED:g} m/s", start=f"{k * seconds * SPEED:g} m")
    for joints, spacing in zip(base["guideway"]["joints"], ("12.007 m", "13.492 m")):
        joints["spacing"] = spacing
    base["guideway"]["random"]["seed"] = 100 + k
    return base


def records(folder: Path, n: int, seconds: float) -> list[Path]:
    """The ``n`` records (``maglevsim run`` of each scenario, made if missing)."""
    from maglevsim.io.run_files import write_run
    from maglevsim.scenario import Scenario, run_scenario

    out = []
    for k in range(n):
        case = folder / f"file{k:03d}"
        if not (case / "truth" / "measured.csv").is_file():
            case.mkdir(parents=True, exist_ok=True)
            (case / "scenario.toml").write_text(tomli_w.dumps(scenario(k, seconds)))
            write_run(run_scenario(Scenario.from_toml(case / "scenario.toml")), case / "truth", plots=False)
        out.append(case / "truth" / "measured.csv")
    return out


def agreement(alone, batch, truth: Path, window: tuple[float, float]) -> dict:
    """The two estimates of one file against each other and against the truth's joints within ``window``
    [m] (the stretch both magnets of a rail saw)."""
    from maglevsim.monitoring.score import match_joints, read_joints, score_joints

    frame = lambda est: pd.DataFrame({"rail": [j.rail for j in est.joints], "x": [j.x for j in est.joints],  # noqa: E731
                                      "height": [j.height for j in est.joints]})
    a, b = frame(alone), frame(batch)
    pairs = match_joints(a, b, 0.1)
    dh = np.array([a.height[i] - b.height[j] for i, j in pairs])
    grid = alone.x[(alone.x >= batch.x[0]) & (alone.x <= batch.x[-1])]
    dp = np.column_stack([np.interp(grid, batch.x, batch.profile[:, r]) - np.interp(grid, alone.x, alone.profile[:, r])
                          for r in range(2)])
    dp -= np.median(dp, axis=0)                  # a profile's level is arbitrary
    true = read_joints(truth / "joints.csv")
    row = {"joints_alone": len(a), "joints_batch": len(b), "matched": len(pairs),
           "height_rms_diff_um": float(np.sqrt(np.mean(dh ** 2))) * 1e6 if dh.size else np.nan,
           "height_max_diff_um": float(np.max(np.abs(dh))) * 1e6 if dh.size else np.nan,
           "profile_rms_diff_um": float(np.sqrt(np.mean(dp ** 2))) * 1e6}
    for name, est in (("alone", a), ("batch", b)):
        _, _, _, recall, _, h_rmse, _, _, _ = score_joints(true, est, 0.1, window)
        row[f"recall_{name}"], row[f"height_um_{name}"] = recall, (h_rmse if h_rmse is not None else np.nan) * 1e6
    return row


def in_process(files: list[Path], seconds: float) -> tuple[dict, list, list]:
    """Seconds of the two paths in this process (the kernels loaded first), and their estimates (each
    record's start its stretch's, as ``--start`` gives it)."""
    from maglevsim.monitoring import SmootherOptions, estimate_smoother
    from maglevsim.monitoring.smoother import estimate_records
    from maglevsim.records import Record, load_record

    told = SmootherOptions(logger="linear-phase")
    recs = [load_record(f) for f in files]
    recs = [Record(r.t, r.channels, r.speed, k * seconds * SPEED, r.source) for k, r in enumerate(recs)]
    t0 = time.perf_counter()
    estimate_smoother(_head(recs[0], 2.0),
                      options=told, calibrate="off")
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    alone = [estimate_smoother(r, options=told) for r in recs]
    t_alone = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch = list(estimate_records(recs, options=told))
    t_batch = time.perf_counter() - t0
    return {"warm_up": warm, "alone": t_alone, "batch": t_batch}, alone, batch


def _head(record, seconds: float):
    from maglevsim.records import Record

    n = int(seconds / record.dt)
    return Record(record.t[:n], {c: v[:n] for c, v in record.channels.items()}, record.speed[:n], record.start,
                  record.source)


def command_line(files: list[Path], folder: Path) -> dict:
    """Seconds of ``maglevsim estimate`` per file (a process each) and of one process for all."""
    exe = [sys.executable, "-m", "maglevsim", "-q", "estimate"]
    t0 = time.perf_counter()
    for k, f in enumerate(files):
        subprocess.run(exe + [str(f), "--out", str(folder / f"alone{k:03d}")], check=True, capture_output=True)
    t_alone = time.perf_counter() - t0
    t0 = time.perf_counter()
    subprocess.run(exe + [str(f) for f in files] + ["--out", str(folder / "batch")], check=True, capture_output=True)
    return {"alone": t_alone, "batch": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=6, help="one-minute records (default 6)")
    ap.add_argument("--seconds", type=float, default=60.0, help="each record's length [s] (default 60)")
    ap.add_argument("--dir", help="a folder to keep the records in (default a temporary one)")
    ap.add_argument("--no-cli", action="store_true", help="only the in-process timings")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    print(f"load average at start {'/'.join(f'{x:.1f}' for x in os.getloadavg())}; {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.dir) if args.dir else Path(tmp)
        t0 = time.perf_counter()
        files = records(folder / "records", args.files, args.seconds)
        print(f"{len(files)} records of {args.seconds:g} s ready in {time.perf_counter() - t0:.1f} s")
        hours = len(files) * args.seconds / 3600.0
        times, alone, batch = in_process(files, args.seconds)
        from maglevsim.parameters import Parameters

        l_v = Parameters.paper().l_v
        windows = [(k * args.seconds * SPEED, (k + 1) * args.seconds * SPEED - l_v) for k in range(len(files))]
        rows = pd.DataFrame([agreement(a, b, f.parent, w) for a, b, f, w in zip(alone, batch, files, windows)])
        cli = None if args.no_cli else command_line(files, Path(tmp))
    per_hour = lambda s: s / 60.0 / hours  # noqa: E731
    with pd.option_context("display.width", 200, "display.float_format", "{:.3g}".format):
        print(rows.to_string())
    print(f"in process (kernels loaded first, {times['warm_up']:.2f} s): alone {per_hour(times['alone']):.2f} min per "
          f"hour of record, batch {per_hour(times['batch']):.2f} ({times['alone'] / times['batch']:.2f}x)")
    if cli is not None:
        print(f"command line (a process per file / one for all; files and figures written): alone "
              f"{per_hour(cli['alone']):.2f} min per hour, batch {per_hour(cli['batch']):.2f} "
              f"({cli['alone'] / cli['batch']:.2f}x)")
    print(f"joints: {int(rows.matched.sum())} matched of {int(rows.joints_alone.sum())} alone / "
          f"{int(rows.joints_batch.sum())} batch; heights' RMS difference "
          f"{np.sqrt(np.mean(rows.height_rms_diff_um ** 2)):.3g} um (largest {rows.height_max_diff_um.max():.3g}); "
          f"profiles' {np.sqrt(np.mean(rows.profile_rms_diff_um ** 2)):.3g} um RMS")
    print(f"against the truth: recall alone {rows.recall_alone.min():.3f} / batch {rows.recall_batch.min():.3f} "
          f"(worst file); heights {np.sqrt(np.mean(rows.height_um_alone ** 2)):.3g} / "
          f"{np.sqrt(np.mean(rows.height_um_batch ** 2)):.3g} um RMS")
    print(f"load average at end {'/'.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
