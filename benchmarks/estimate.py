"""Benchmark of guideway-monitoring estimators on the realistic bench, beside the inverse crime.

Run: ``python benchmarks/estimate.py`` (``--quick``: 20 and 30 m/s, two scenarios each, 200 m;
``--methods model,double-integration,my_module:estimate`` any method specs ``maglevsim estimate
--method`` accepts, default every built-in method; ``--method-command CMD`` a program;
``--scenarios N``, ``--length``, ``--workers``, ``--dir`` to keep the datasets; ``--profile
accelerate`` or ``brake``: the speed changing over the run, :func:`speed_profile`; ``--tachometer
S``: the tachometer's scale error drawn with the relative standard deviation ``S`` and told as its
tolerance: ``0`` no scale error, told so; ``none`` no scale error and no tolerance told).

The bench, per speed (12, 20 and 30 m/s; one campaign each, so the figures are per speed): the
example bench's base scenario (``examples/bench_base.toml``) over ``--length`` metres of guideway,

- **truth**: the ``sampled-nonlinear`` model (the digital controller at 1.82 kHz with Tustin
  discretization, the nonlinear magnet, a stop at contact), simulated at 10 kHz;
- **the vehicle**, drawn around nominal per scenario: mass and amplifier bandwidth within 10 %
  (``relative_uniform``), the sampling delay uniform on 0.03-0.2 ms (nominal 0.05 ms), on magnets
  made for the nominal 150 kg (``design_mass``): a drawn mass is a vehicle off its magnets'
  design point, whose operating point moves;
- **the guideway**: girder joints on each rail, every 10 to 15 m (a spacing drawn per rail and
  scenario), heights uniform on 0.1-1 mm (0.1-0.5 mm at 30 m/s), and the German low-disturbance
  long waves (1-80 m) on both rails, correlated 0.5;
- **the record**: the noise of the default installation (gap 2 um, current 20 mA,
  acceleration 0.02 m/s^2 white and a 0.05 m/s^2 bias per accelerometer), logged at 2 kHz
  through the anti-aliased logger (linear-phase FIR, delay compensated) with the example bench's
  calibration errors (1 % gains, offsets) and a tachometer (0.01 % scale error, 0.05 m/s noise): the
  estimator gets the measured speed, the truth keeps the real one. The sensors' gains are drawn per
  scenario: a record's heights carry its own draw of their common factor, which no relation of the
  record determines, so the heights of one record are one draw of that floor (printed per scenario,
  median and largest, below the table).

Each method is scored three ways, with the scoring of ``maglevsim score-campaign``
(:func:`maglevsim.campaign.score_campaign_methods`, :mod:`maglevsim.monitoring.score`):

- ``honest``: the realistic records above, the estimator told only the nominal vehicle (Table 1)
  and its digital controller's rate (1.82 kHz, a design value: the model-based methods then
  model the sampled-data loop; :func:`maglevsim.campaign.scoring` tells it for every sampled
  truth), and the tachometer's stated tolerance (0.01 %, the standard deviation its error is
  drawn with, not the drawn error: the model-based methods weigh the front-to-rear lag's
  scale against it);
- ``told true vehicle``: the same records, the estimator told each scenario's drawn vehicle as its
  truth model ran with it (``params="scenario"``: the moved operating point included); for
  ``smoother`` that is its bound on this bench (what a perfect calibration of the vehicle would
  give), and the bound the per-scenario ratios of the self-calibrating ``model`` and
  ``calibrated`` use too (those, told it, take it as the magnets' design point, which it is not,
  and they also correct the sensors' gains, which the bound is not told: they can beat it);
- ``inverse crime``: the same campaign with the linear Table 1 model as the truth and the nominal
  vehicle (the ``[model]`` table and the vehicle draws removed; same guideway, noise, logger and
  seeds), the estimator told that vehicle: the records are the model-based estimator's own model.

Figures per speed and method: joints (recall, precision, height RMS error [um], position RMS
error [mm], and below the table the largest position error over the scenarios; matched within 0.1 m, over the stretch both magnets of a rail saw), the profile error RMS per waveband (short < 3 m, D1 3-25 m,
D2 25-70 m) per rail [um] and as a percentage of that rail's own content in the band (pooled
over the scenarios: the RMS of the errors over the RMS of the contents), and the method's run
time per hour of record [min] (wall clock, with ``--workers`` scoring processes on the machine's
cores, shared with whatever else runs: the load average is printed). Beside them, the
accelerometer-noise bound of the inertial principle per waveband (BENCHMARKS.md, "The
accelerometer-noise bound"), with the score's band filter gain, for the rigid body fitted to the four
accelerometers (``p = 3/4``).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SPEEDS = (12.0, 20.0, 30.0)
CASES = ("honest", "told true vehicle", "inverse crime")
#: Methods that calibrate the vehicle from the record: their bound is ``smoother`` told the true vehicle.
CALIBRATING = ("model", "calibrated")
BANDS = (("short", "short"), ("D1", "d1"), ("D2", "d2"))
RAILS = ("left", "right")
#: The noise of the default installation (a good one: a calibrated accelerometer's bias).
NOISE = {"gap": "2 um", "current": "20 mA", "acceleration": "0.02 m/s^2", "acceleration_bias": "0.05 m/s^2"}
LOG_RATE, ACC_RMS = 2000.0, 0.02
SIM_RATE = "10 kHz"
#: The tachometer's scale error (relative standard deviation): a calibrated odometer. The example
#: bench's 0.2 % puts a joint 0.4 m from where it is after 200 m, beyond any matching tolerance;
#: positions are then the odometer's figure, not the estimator's.
TACHOMETER_SCALE = 1e-4
#: The campaign's draws: the shared ones first (the linear twin draws the same values for them).
SHARED_VARY = {
    "guideway.joints.0.spacing": '{ uniform = ["10 m", "15 m"] }',
    "guideway.joints.1.spacing": '{ uniform = ["10 m", "15 m"] }',
    "guideway.joints.1.first": '{ uniform = ["5 m", "15 m"] }',
}
VEHICLE_VARY = {
    "vehicle.m": '{ relative_uniform = "10 %" }',          # the load: off the magnets' design point
    "vehicle.f_amp": '{ relative_uniform = "10 %" }',      # amplifier bandwidth
    "vehicle.tau_s": '{ uniform = ["0.03 ms", "0.2 ms"] }',  # uncertain delay
}


def machine() -> str:
    cpu = "unknown cpu"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{platform.node()}: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def logger_table(text: str | None) -> dict:
    """``[noise.logger]``'s filter keys for an acquisition chain's text (:func:`maglevsim.acquisition.parse_chain`)."""
    from maglevsim.acquisition import AnalogLowPass, LinearPhase, SampleHold, parse_chain

    if text is None:
        return {}
    chain = parse_chain(text, name="--logger")
    if isinstance(chain, AnalogLowPass):
        return {"anti_aliasing": chain.family, "order": chain.order, "corner": f"{chain.corner:.17g} Hz"}
    if isinstance(chain, LinearPhase):
        return {"anti_aliasing": "fir", "compensated": chain.compensated}
    if isinstance(chain, SampleHold):
        return {"anti_aliasing": "hold"}
    raise SystemExit(f"--logger: {text!r} is not a chain the bench draws (linear-phase, butterworth, bessel, hold)")


#: The speed profiles the bench runs (``--profile``): at the speed; accelerating evenly from
#: :data:`ACCELERATE_FROM` to it over the length; braking evenly from it to a stop at the length's end,
#: then standing for a second.
PROFILES = ("constant", "accelerate", "brake")
ACCELERATE_FROM = 5.0


def speed_profile(speed: float, length: float, profile: str = "constant") -> tuple[float, object]:
    """The run's duration [s] and its ``run.speed`` (a quantity, or a table of ``[time, speed]``)."""
    if profile == "constant":
        return length / speed + 1.0, f"{speed:g} m/s"
    if profile == "accelerate":
        T = 2.0 * length / (ACCELERATE_FROM + speed)
        return T + 1.0, [["0 s", f"{ACCELERATE_FROM:g} m/s"], [f"{T:.6g} s", f"{speed:g} m/s"],
                         [f"{T + 1.0:.6g} s", f"{speed:g} m/s"]]
    if profile == "brake":
        T = 2.0 * length / speed
        return T + 1.0, [["0 s", f"{speed:g} m/s"], [f"{T:.6g} s", "0 m/s"], [f"{T + 1.0:.6g} s", "0 m/s"]]
    raise SystemExit(f"--profile: expected one of {', '.join(PROFILES)}, got {profile!r}")


def base_scenario(speed: float, length: float, logger: str | None = None, sim_rate: str = SIM_RATE,
                  profile: str = "constant", tachometer: float | None = TACHOMETER_SCALE) -> dict:
    """The realistic base at ``speed``: examples/bench_base.toml with the bench's guideway and noise
    (and the acquisition chain ``logger``, default the bench's FIR; the speed ``profile``; the
    tachometer's scale error's standard deviation ``tachometer``, told to the estimator as its
    tolerance: 0 no scale error, told so; None no scale error and no tolerance told)."""
    base = tomllib.loads((EXAMPLES / "bench_base.toml").read_text())
    duration, run_speed = speed_profile(speed, length, profile)
    base["run"].update(duration=f"{duration:.6g} s", sample_rate=sim_rate, speed=run_speed, start="0 m")
    high = "0.5 mm" if speed >= 30.0 else "1 mm"
    base["guideway"]["joints"] = [
        {"rail": rail, "spacing": "12 m", "first": first, "height": {"uniform": ["0.1 mm", high]}, "seed": seed}
        for rail, first, seed in (("left", "12 m", 3), ("right", "10 m", 4))]
    noise = base["noise"]
    for key in ("acceleration_drift",):
        noise.pop(key, None)
    noise.update(NOISE, logging_rate=f"{LOG_RATE:g} Hz")
    if tachometer is None:
        noise["logger"].pop("speed_gain_error", None)
    else:
        noise["logger"]["speed_gain_error"] = tachometer
    noise["logger"].update(logger_table(logger))
    return base


def campaign_text(base_file: str, n: int, seed: int, vehicle: bool) -> str:
    vary = {**SHARED_VARY, **(VEHICLE_VARY if vehicle else {})}
    lines = ["[campaign]", f'base = "{base_file}"', f"scenarios = {n}", f"seed = {seed}", "", "[vary]"]
    lines += [f'"{path}" = {dist}' for path, dist in vary.items()]
    return "\n".join(lines) + "\n"


def noise_bound(speed: float, band: tuple[float, float], p: float = 0.75) -> float:
    """RMS [m] of white accelerometer noise (ACC_RMS at LOG_RATE) double-integrated, in ``band``
    through the score's band filter: ``p N^2 / (2 pi f)^4 G(v / f)^2`` integrated over f."""
    from maglevsim.monitoring.bands import band_gain

    f = np.geomspace(1e-3, LOG_RATE / 2, 200_000)
    density = p * ACC_RMS**2 / (LOG_RATE / 2) / (2 * np.pi * f) ** 4
    g = band_gain(speed / f, band, 1e-3)
    return float(np.sqrt(np.trapezoid(density * g**2, f)))


def run_datasets(folder: Path, speed: float, n: int, length: float, workers: int, logger: str | None = None,
                 sim_rate: str = SIM_RATE, twin: bool = True, profile: str = "constant",
                 tachometer: float | None = TACHOMETER_SCALE) -> tuple[Path, Path | None, dict]:
    """The realistic campaign and its linear twin at ``speed``: their datasets and what ran."""
    from maglevsim.campaign import load_campaign, run_campaign

    folder.mkdir(parents=True, exist_ok=True)
    base = base_scenario(speed, length, logger, sim_rate, profile, tachometer)
    (folder / "bench_base.toml").write_text(tomli_w.dumps(base))
    twin = {k: v for k, v in base.items() if k != "model"}
    (folder / "linear_base.toml").write_text(tomli_w.dumps(twin))
    seed = 1400 + int(speed)
    info = {}
    paths = []
    for name, vehicle in (("bench", True), ("linear", False))[:2 if twin else 1]:
        (folder / f"{name}.toml").write_text(campaign_text(f"{name}_base.toml", n, seed, vehicle))
        out = folder / f"{name}.h5"
        start = time.perf_counter()
        summary = run_campaign(load_campaign(folder / f"{name}.toml"), out, workers=workers)
        info[name] = (summary.ok, summary.failed, time.perf_counter() - start, summary.failures[:3])
        paths.append(out)
    return paths[0], (paths[1] if twin else None), info


def score_all(real: Path, linear: Path | None, methods: list, workers: int, cases=CASES) -> dict:
    """``{(case, method label): (the pooled row, scenarios the method gave nothing for)}``."""
    from maglevsim.campaign import score_campaign_methods

    out = {}
    for case, path, params in (("honest", real, "base"), ("told true vehicle", real, "scenario"),
                               ("inverse crime", linear, "base")):
        if case not in cases:
            continue
        for s in score_campaign_methods(path, methods, params=params, workers=workers):
            row = s.by_quantity[s.by_quantity["quantity"] == "all"].iloc[0].to_dict()
            row["per_scenario"] = s.per_scenario.set_index("index")[["d1_rmse_m", "height_rmse_m",
                                                                      "position_max_error_m", "error"]]
            row["cases"] = sorted(set(s.per_scenario["case"]))
            row["failed"] = int((s.per_scenario["error"] != "").sum())
            row["skipped"] = s.skipped
            out[case, s.method] = row
    return out


def fmt(v: float, scale: float = 1.0, digits: int = 3) -> str:
    """``v * scale`` to ``digits`` significant digits (whole numbers from ``10^digits`` on)."""
    if v is None or not math.isfinite(v):
        return "n/a"
    x = v * scale
    return f"{x:.0f}" if abs(x) >= 10**digits else f"{x:.{digits}g}"


def table(speed: float, rows: dict, labels: list[str]) -> str:
    head = (f"{'method':<26} {'case':<18} {'recall':>6} {'prec.':>6} {'h RMS um':>8} {'x RMS mm':>8} "
            f"{'min/h':>6} | " + " ".join(f"{b + ' ' + r[0].upper():>13}" for b, _ in BANDS for r in RAILS))
    lines = [head, "-" * len(head)]
    for label in labels:
        for case in CASES:
            r = rows.get((case, label))
            if r is None:
                continue
            cells = []
            for _, col in BANDS:
                for rail in RAILS:
                    e, rel = r[f"{col}_{rail}_rmse_m"], r[f"{col}_{rail}_relative"]
                    cells.append(f"{fmt(e, 1e6) + ' (' + fmt(rel, 100, 2) + '%)':>13}")
            note = f"  [{r['failed']} gave nothing]" if r["failed"] else ""
            lines.append(f"{label[-26:]:<26} {case:<18} {fmt(r['recall'], 100):>6} {fmt(r['precision'], 100):>6} "
                         f"{fmt(r['height_rmse_m'], 1e6):>8} {fmt(r['position_rmse_m'], 1e3):>8} "
                         f"{fmt(r['estimate_min_per_hour']):>6} | " + " ".join(cells) + note)
    return "\n".join(lines)


def worst_positions(rows: dict, labels: list[str]) -> str:
    """The largest joint position error over the scenarios [mm], per method, for each case scored."""
    lines = [f"largest position error [mm], {' / '.join(c for c in CASES if any((c, m) in rows for m in labels))}:"]
    for label in labels:
        cells = [fmt(float(rows[case, label]["per_scenario"]["position_max_error_m"].max()), 1e3)
                 for case in CASES if (case, label) in rows]
        if cells:
            lines.append(f"  {label[-26:]:<26} " + " / ".join(cells))
    return "\n".join(lines)


def per_scenario_heights(rows: dict, labels: list[str]) -> str:
    """Each scenario's height RMS error [um], median and largest over the scenarios, per method,
    for each case scored: one scenario's figure is one draw of its sensors' gains."""
    lines = [f"height RMS error per scenario [um], median (largest), "
             f"{' / '.join(c for c in CASES if any((c, m) in rows for m in labels))}:"]
    for label in labels:
        cells = []
        for case in CASES:
            if (case, label) in rows:
                h = rows[case, label]["per_scenario"]["height_rmse_m"].dropna()
                cells.append(f"{fmt(float(h.median()), 1e6)} ({fmt(float(h.max()), 1e6)})" if h.size else "n/a")
        if cells:
            lines.append(f"  {label[-26:]:<26} " + " / ".join(cells))
    return "\n".join(lines)


def main(argv=None) -> int:
    from maglevsim.monitoring.plugins import METHODS, resolve_method

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 and 30 m/s, 2 scenarios each, 200 m")
    ap.add_argument("--methods", default=",".join(METHODS),
                    help=f"comma list of method specs (default {','.join(METHODS)}): built-in names, "
                         f"module:function, path/file.py:function")
    ap.add_argument("--method-command", action="append", default=[], help="a program as a method (repeatable)")
    ap.add_argument("--scenarios", type=int, help="scenarios per speed (default 4; --quick 2)")
    ap.add_argument("--length", type=float, help="guideway length per scenario [m] (default 300; --quick 200)")
    ap.add_argument("--speeds", help="comma list of speeds [m/s] (default 12,20,30; --quick 20,30)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--dir", help="keep the datasets in this folder (default a temporary one)")
    ap.add_argument("--logger", help="the records' acquisition chain, as 'maglevsim estimate --logger' reads it "
                                     "('butterworth 4 700 Hz'; default the bench's linear-phase FIR)")
    ap.add_argument("--sim-rate", default=SIM_RATE, help=f"the simulation's rate (default {SIM_RATE})")
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma list of {', '.join(CASES)}")
    ap.add_argument("--profile", default="constant", choices=PROFILES,
                    help=f"the speed over the run: constant, accelerate (from {ACCELERATE_FROM:g} m/s to the speed "
                         f"over the length), brake (from the speed to a stop at the length's end)")
    ap.add_argument("--tachometer", default=f"{TACHOMETER_SCALE:g}",
                    help=f"the tachometer's scale error, its relative standard deviation, told as its tolerance "
                         f"(default {TACHOMETER_SCALE:g}; 0: no scale error, told so; none: no scale error, no "
                         f"tolerance told)")
    args = ap.parse_args(argv)
    tachometer = None if args.tachometer.strip().lower() == "none" else float(args.tachometer)
    n = args.scenarios or (2 if args.quick else 4)
    length = args.length or (200.0 if args.quick else 300.0)
    speeds = tuple(float(v) for v in args.speeds.split(",")) if args.speeds else ((20.0, 30.0) if args.quick
                                                                                else SPEEDS)
    specs = [m.strip() for m in args.methods.split(",") if m.strip()]
    methods = [resolve_method(m) for m in specs] + [resolve_method(command=c) for c in args.method_command]
    labels = [m.label for m in methods]
    print(machine())
    tach = "no scale error, no tolerance told" if tachometer is None else f"{tachometer:g}"
    print(f"load average before: {load()}; {n} scenarios of {length:g} m per speed ({args.profile}), "
          f"{args.workers} workers; tachometer {tach}; methods: {', '.join(labels)}")
    print("honest: sampled-nonlinear truth, vehicle drawn around nominal (m, f_amp within 10 %, tau_s 0.03-0.2 ms, "
          "magnets of 150 kg), anti-aliased logger with calibration errors and a tachometer, estimator told Table 1, "
          "the controller's rate and the tachometer's stated tolerance")
    print("told true vehicle: the same records, the estimator told each scenario's vehicle (moved operating point)")
    print("inverse crime: linear Table 1 truth, nominal vehicle, same guideway, noise and logger, told Table 1")
    print("profile: error RMS [um] (percentage of the rail's own content in the band); L, R: left, right rail")
    keep = Path(args.dir) if args.dir else None
    tmp = None if keep else tempfile.TemporaryDirectory(prefix="maglevsim-estimate-", dir=os.environ.get("BENCH_DIR"))
    root = keep or Path(tmp.name)
    summary = []
    try:
        for v in speeds:
            folder = root / f"v{v:g}"
            t0 = time.perf_counter()
            cases = tuple(c.strip() for c in args.cases.split(","))
            real, linear, info = run_datasets(folder, v, n, length, args.workers, args.logger, args.sim_rate,
                                              twin="inverse crime" in cases, profile=args.profile,
                                              tachometer=tachometer)
            t1 = time.perf_counter()
            rows = score_all(real, linear, methods, args.workers, cases)
            t2 = time.perf_counter()
            print(f"\n== {v:g} m/s: joints of 0.1-{0.5 if v >= 30 else 1:g} mm; simulated in {t1 - t0:.0f} s, "
                  f"scored in {t2 - t1:.0f} s; load average {load()}")
            for name, (ok, failed, _, reasons) in info.items():
                if failed:
                    print(f"   {name} campaign: {failed} of {ok + failed} scenarios failed: "
                          + "; ".join(f"{i}: {r}" for i, r in reasons))
            print(table(v, rows, labels))
            print(worst_positions(rows, labels))
            print(per_scenario_heights(rows, labels))
            bound = {b: noise_bound(v, lim) for b, lim in (("D1", (3.0, 25.0)), ("D2", (25.0, 70.0)))}
            print(f"accelerometer-noise bound (p = 3/4, with the score filter's gain): D1 {bound['D1'] * 1e6:.3g} um, "
                  f"D2 {bound['D2'] * 1e6:.3g} um")
            summary.append((v, rows, bound))
    finally:
        if tmp is not None:
            tmp.cleanup()
    print("\nper scenario, honest: D1 below double-integration's in k of n scenarios; D1 honest / told true vehicle "
          "(the bound; for model and calibrated: smoother told the true vehicle, not told the sensors' gains): "
          "median and largest ratio")
    base = next((m for m in labels if m == "double-integration"), None)
    for v, rows, _ in summary:
        for label in labels:
            h, b = rows.get(("honest", label)), rows.get(("told true vehicle", label))
            if label in CALIBRATING and ("told true vehicle", "smoother") in rows:
                # the bound of a self-calibrating method is the smoother told the true vehicle (the
                # calibration, told it, would take it as the magnets' design point)
                b = rows["told true vehicle", "smoother"]
            if h is None or label == base:
                continue
            d = h["per_scenario"]["d1_rmse_m"]
            cells = []
            if base and ("honest", base) in rows:
                ref = rows["honest", base]["per_scenario"]["d1_rmse_m"].reindex(d.index)
                ok = d.notna() & ref.notna()
                cells.append(f"below baseline in {int((d[ok] < ref[ok]).sum())} of {int(ok.sum())}")
            if b is not None:
                ratio = (d / b["per_scenario"]["d1_rmse_m"].reindex(d.index)).dropna()
                if ratio.size:
                    cells.append(f"honest / bound median {ratio.median():.3f}, largest {ratio.max():.3f}")
            print(f"  {v:>4g} m/s {label[-26:]:<26} " + "; ".join(cells))
    print("\nsummary: D1 error RMS over both rails [um] and height RMS error [um], honest / told true vehicle / "
          "inverse crime")
    for v, rows, bound in summary:
        for label in labels:
            cells = []
            for case in CASES:
                r = rows.get((case, label))
                cells.append("n/a" if r is None else f"{fmt(r['d1_rmse_m'], 1e6)} / {fmt(r['height_rmse_m'], 1e6)}")
            print(f"  {v:>4g} m/s {label[-26:]:<26} " + "   ".join(f"{c:>15}" for c in cells)
                  + f"   (D1 noise bound {bound['D1'] * 1e6:.3g} um)")
    print(f"load average after: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
