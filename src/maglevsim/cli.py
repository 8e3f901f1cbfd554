"""The command line: parse, call the library, write or print. Errors become one line and exit 2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import MaglevError
from .units import parse_quantity

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str):  # noqa: D401
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


class CliError(MaglevError):
    """A bad command-line value."""


def _quantity(option: str, kind: str):
    def parse(text: str) -> float:
        return parse_quantity(option, text, kind, error=CliError)
    return parse


def _load_params(path: str | None):
    from .parameters import Parameters

    return Parameters.from_toml(path) if path else Parameters.paper()


def cmd_paper(args) -> int:
    from .paper import summary_table
    from .plots import corner_figure, save_figure
    from .scenario import paper_scenario, run_scenario

    speed = _quantity("--speed", "speed")(args.speed) if args.speed is not None else 0.2
    height = _quantity("--height", "length")(args.height) if args.height is not None else 1e-3
    if speed <= 0:
        raise CliError(f"--speed: expected a speed > 0, got {args.speed!r}")
    if args.params:
        _load_params(args.params)          # a bad parameter file is reported as such
    scenario = paper_scenario(params=args.params, height=height, speed=speed)
    start = scenario.jumps[0].start
    note = f"{height * 1e3:g} mm jump at corner 2, t0 = {start:g} s, {speed:g} m/s (assumed speed)"
    if args.model == "linear":
        result = run_scenario(scenario).result
    else:
        from .fidelity import events_table
        from .fidelity.commands import notes
        from .paper import PaperRun, paper_run

        with notes(args.command):
            result = paper_run(scenario.params, PaperRun(speed=speed, height=height), model=args.model)
        note += f", model {args.model}"
        print(f"contact: {events_table(result.events)}")
    out = Path(args.out)
    result.to_csv(out / "paper.csv")
    save_figure(corner_figure(result, "c", scale=1e3, unit="mm", title=f"Clearances (Fig. 6): {note}"),
                out / "clearances.png")
    save_figure(corner_figure(result, "i", unit="A", title=f"Coil currents (Fig. 7): {note}"), out / "currents.png")
    print(f"paper run: {note}")
    print(summary_table(result))
    print(f"wrote {out / 'paper.csv'}, {out / 'clearances.png'}, {out / 'currents.png'}")
    return 0


def _speeds(text: str) -> list[float]:
    """``"0.5 m/s:50 m/s:12"`` (12 speeds, log-spaced) or ``"1 m/s, 5 m/s, 20 m/s"``."""
    import numpy as np

    parse = _quantity("--speeds", "speed")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise CliError(f"--speeds: expected 'FIRST:LAST:COUNT' such as '0.5 m/s:50 m/s:12', got {text!r}")
        first, last = parse(parts[0]), parse(parts[1])
        try:
            count = int(parts[2])
        except ValueError:
            raise CliError(f"--speeds: expected a whole number of speeds after the second ':', got {parts[2]!r}") from None
        if not (first > 0 and last > 0 and count >= 1):
            raise CliError(f"--speeds: expected speeds > 0 and a count >= 1, got {text!r}")
        return [float(v) for v in np.geomspace(first, last, count)]
    speeds = [parse(part) for part in text.split(",") if part.strip()]
    if not speeds or min(speeds) <= 0:
        raise CliError(f"--speeds: expected one or more speeds > 0, got {text!r}")
    return speeds


def cmd_analyze(args) -> int:
    from .analysis import DEFAULT_SPEEDS, analyze, summary_table, write_report

    params = _load_params(args.params)
    height = _quantity("--height", "length")(args.height)
    margin = _quantity("--margin", "length")(args.margin)
    speeds = _speeds(args.speeds) if args.speeds is not None else list(DEFAULT_SPEEDS)
    if height == 0:
        raise CliError(f"--height: expected a non-zero joint height, got {args.height!r}")
    if not 0 <= margin < params.c_0:
        raise CliError(f"--margin: expected a clearance margin from 0 up to c_0 = {params.c_0 * 1e3:g} mm, "
                       f"got {args.margin!r}")
    rate = _quantity("--sample-rate", "frequency")(args.sample_rate) if args.sample_rate else 1820.0
    if rate <= 0:
        raise CliError(f"--sample-rate: expected a rate > 0, got {args.sample_rate!r}")
    analysis = analyze(params, speeds=speeds, height=height, margin=margin, sweep=not args.no_sweep,
                       model=args.model, sample_rate=rate, discretization=args.discretization)
    paths = write_report(analysis, Path(args.out))
    print(summary_table(analysis))
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0 if analysis.stable else 1

#: Runs with more samples than this show a progress bar (on stderr).
PROGRESS_SAMPLES = 200_000


def cmd_run(args) -> int:
    from .output import write_run
    from .scenario import Scenario, run_scenario

    scenario = Scenario.from_toml(args.scenario)
    n = scenario.n_samples
    bar = None
    if n > PROGRESS_SAMPLES:
        from tqdm import tqdm

        bar = tqdm(total=n, unit="sample", unit_scale=True, file=sys.stderr, desc="simulating")
    try:
        if args.model == "linear":
            run = run_scenario(scenario, progress=None if bar is None else lambda done, total: bar.update(done - bar.n))
        else:
            from .fidelity import events_table
            from .fidelity.commands import notes

            with notes(args.command):
                run = run_scenario(scenario, model=args.model)
            print(f"model {args.model}; contact: {events_table(run.result.events)}")
    finally:
        if bar is not None:
            bar.close()
    written = write_run(run, args.out, format=args.format, plots=not args.no_plots)
    x = run.inputs.x_front
    print(f"ran {args.scenario}: {scenario.duration:g} s at {scenario.sample_rate:g} Hz ({n} samples), front magnets "
          f"from x = {x[0]:g} m to {x[-1]:g} m, {len(run.joints)} joint(s)"
          + (", with measurement noise" if run.measured is not None else ""))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_scenario(args) -> int:
    from .scenario import EXAMPLE, PAPER

    sys.stdout.write(PAPER if args.paper else EXAMPLE)
    return 0

def cmd_compare_models(args) -> int:
    from .fidelity.commands import compare_models_command

    return compare_models_command(args)


def cmd_params(args) -> int:
    from .parameters import Parameters

    Parameters.paper().to_toml(args.out)
    print(f"wrote {args.out}")
    return 0


def cmd_estimate(args) -> int:
    from .monitoring import METHODS
    from .records import load_record
    from .plots import estimate_figure, save_figure

    params = _load_params(args.params)
    speed = _quantity("--speed", "speed")(args.speed) if args.speed is not None else None
    x0 = _quantity("--start", "length")(args.start) if args.start is not None else 0.0
    if speed is not None and speed <= 0:
        raise CliError(f"--speed: expected a speed > 0, got {args.speed!r}")
    record = load_record(args.measured, args.map, speed=speed, start=x0)
    estimate = METHODS[args.method](record, params)
    out = Path(args.out)
    estimate.write(out)
    save_figure(estimate_figure(record, estimate), out / "estimate.png")
    lo, hi = estimate.band
    print(f"{args.method}: {len(estimate.joints)} steps ({len(estimate.joints_on('left'))} left, "
          f"{len(estimate.joints_on('right'))} right) from {', '.join(estimate.channels)}")
    print(f"profile: wavelengths {lo:.3g} m to {hi:.3g} m" + (" plus the steps" if args.method == "model" else ""))
    for note in estimate.notes:
        print(f"note: {note}")
    print(f"wrote {out / 'joints.csv'}, {out / 'profile.csv'}, {out / 'estimate.json'}, {out / 'estimate.png'}")
    return 0


def cmd_score(args) -> int:
    from .monitoring.score import score_dir, write_score

    tol = _quantity("--tolerance", "length")(args.tolerance) if args.tolerance else 0.1
    score = score_dir(args.dir, args.truth, tol)
    write_score(score, Path(args.dir) / "score.json")
    d = score.to_dict()
    fmt = lambda v, s=1.0, u="": "n/a" if v is None else f"{v * s:.4g}{u}"  # noqa: E731
    print(f"joints: {d['n_true']} true, {d['n_detected']} detected, {d['n_matched']} matched within {tol:g} m")
    print(f"recall {fmt(d['recall'], 100, ' %')}, precision {fmt(d['precision'], 100, ' %')}")
    print(f"height error: RMS {fmt(d['height_rmse'], 1e6, ' um')}, max {fmt(d['height_max_error'], 1e6, ' um')}")
    print(f"position error: RMS {fmt(d['position_rmse'], 1e3, ' mm')}, max {fmt(d['position_max_error'], 1e3, ' mm')}")
    print(f"profile error over the claimed band: RMS {fmt(d['profile_rmse'], 1e6, ' um')}")
    print(f"wrote {Path(args.dir) / 'score.json'}")
    return 0


def _names(option: str, text: str | None) -> list[str] | None:
    """A comma (or space) separated list of names, or None."""
    if text is None:
        return None
    names = [n for n in text.replace(",", " ").split() if n]
    if not names:
        raise CliError(f"{option}: expected one or more names separated by commas, got {text!r}")
    return names


def _bounds(items: list[str] | None) -> dict[str, tuple[str | None, str | None]]:
    """``NAME=LOWER:UPPER`` (either side may be empty) -> {name: (lower, upper)}."""
    out = {}
    for item in items or []:
        name, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        if not (eq and colon and name.strip()):
            raise CliError(f"--bounds: expected NAME=LOWER:UPPER such as 'K_z=-300 N/mm:-100 N/mm', got {item!r}")
        out[name.strip()] = (lo.strip() or None, hi.strip() or None)
    return out


def cmd_validate(args) -> int:
    from .records import load_record
    from .scenario import Scenario
    from .validation import validate, validation_summary, write_validation

    scenario = Scenario.from_toml(args.scenario)
    record = load_record(args.measured, args.map)
    max_shift = _quantity("--max-shift", "time")(args.max_shift) if args.max_shift is not None else None
    if max_shift is not None and max_shift < 0:
        raise CliError(f"--max-shift: expected a time >= 0 s, got {args.max_shift!r}")
    v = validate(record, scenario, channels=_names("--channels", args.channels), shift=not args.no_shift,
                 max_shift=max_shift, offsets=args.offsets)
    written = write_validation(v, args.out)
    print(validation_summary(v))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_identify(args) -> int:
    import warnings

    from .identification import IdentifiabilityWarning, identification_summary, identify, write_identification
    from .records import load_record
    from .scenario import Scenario

    scenario = Scenario.from_toml(args.scenario)
    record = load_record(args.measured, args.map)
    free = _names("--free", args.free)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IdentifiabilityWarning)     # printed below, once, from the result
        ident = identify(record, scenario, free, bounds=_bounds(args.bounds),
                         channels=_names("--channels", args.channels))
    written = write_identification(ident, args.out)
    print(identification_summary(ident))
    for note in ident.notes:
        print(f"note: {note}")
    for text in ident.warnings:
        sys.stderr.write(f"maglevsim identify: warning: {text}\n")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def cmd_campaign(args) -> int:
    from tqdm import tqdm

    from .campaign import load_campaign, run_campaign

    campaign = load_campaign(args.campaign)
    state: dict = {"bar": None}

    def progress(done: int, total: int, failed: int) -> None:
        bar = state["bar"]
        if bar is None:
            if done == total:
                return
            bar = state["bar"] = tqdm(total=total, initial=done, unit="scenario", desc="campaign", file=sys.stderr,
                                      dynamic_ncols=True, smoothing=0.1)
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(done - bar.n)

    def close_bar() -> None:
        if state["bar"] is not None:
            state["bar"].close()
            state["bar"] = None

    try:
        summary = run_campaign(campaign, args.out, workers=args.workers, scheduler=args.scheduler, progress=progress)
    except KeyboardInterrupt:
        close_bar()
        sys.stderr.write(f"maglevsim campaign: interrupted; the finished scenarios are in {args.out}: run the same "
                         f"command again to do the rest\n")
        return 130
    finally:
        close_bar()
    where = f"the Dask cluster at {args.scheduler}" if args.scheduler else "this machine"
    print(f"campaign {args.campaign}: {summary.ok + summary.failed} of {summary.total} scenarios in {args.out} "
          f"({summary.ok} ok, {summary.failed} failed)")
    if summary.ran:
        print(f"this run: {summary.ran} scenarios in {summary.seconds:.1f} s on {where} "
              f"({summary.rate_per_minute:.0f} per minute)")
    for index, reason in summary.failures[:5]:
        print(f"failed: scenario {index}: {reason}")
    if len(summary.failures) > 5:
        print(f"failed: ... and {len(summary.failures) - 5} more (their reasons are in the dataset)")
    return 0


def _score_view(df):
    """A score table for the terminal: %, um and mm instead of SI."""
    view = df.copy()
    for col, scale, unit in (("recall", 100, "%"), ("precision", 100, "%"), ("height_rmse_m", 1e6, "um"),
                             ("height_max_error_m", 1e6, "um"), ("position_rmse_m", 1e3, "mm"),
                             ("position_max_error_m", 1e3, "mm"), ("profile_rmse_m", 1e6, "um")):
        if col in view:
            view[f"{col.removesuffix('_m')} [{unit}]"] = view.pop(col) * scale
    if "error" in view:
        view["error"] = view.pop("error")
    return view.drop(columns=[c for c in ("low", "high") if c in view]).to_string(index=False, float_format="%.4g")


def cmd_score_campaign(args) -> int:
    from .campaign import score_campaign
    from .io import atomic_write_text
    from .progress import progress_bar

    tol = _quantity("--tolerance", "length")(args.tolerance) if args.tolerance else 0.1
    params = args.params if args.params in ("base", "scenario") else _load_params(args.params)
    with progress_bar("scoring", unit="scenario", min_total=2, unit_scale=False) as bar:
        scores = score_campaign(args.dataset, args.method, params=params, tolerance=tol, bins=args.bins,
                                workers=args.workers, progress=bar)
    data = Path(args.dataset)
    out = Path(args.out) if args.out else data.with_name(f"{data.stem}.{args.method}.csv")
    bins_out = out.with_name(f"{out.stem}_by_quantity.csv")
    atomic_write_text(out, scores.per_scenario.to_csv(index=False))
    atomic_write_text(bins_out, scores.by_quantity.to_csv(index=False))
    per = scores.per_scenario
    print(f"{args.method}: {len(per)} scenarios scored ({scores.skipped} failed or not run), "
          f"steps matched within {tol:g} m")
    if len(per) <= 40:
        print(_score_view(per))
    else:
        print(f"(the {len(per)} rows per scenario are in {out})")
    print()
    print(_score_view(scores.by_quantity))
    print(f"wrote {out}, {bins_out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="maglevsim", description="Suspension dynamics of EMS maglev vehicles (Park et al. 3-DOF model).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("paper", help="the paper's validation run (Figs. 6 and 7)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--params", help="parameter file (TOML with units); default Table 1")
    p.add_argument("--speed", help="speed of the jump under the sensor, with unit (default '0.2 m/s')")
    p.add_argument("--height", help="jump height, with unit (default '1 mm')")
    p.add_argument("--model", default="linear", choices=("linear", "sampled", "nonlinear", "sampled-nonlinear"),
                   help="model to simulate (default linear, the paper's)")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("estimate", help="estimate joint steps and rail profiles from an onboard record")
    p.add_argument("measured", help="record: CSV with t and any of g1..g4, i1..i4, a1..a4 (SI units)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--params", help="parameter file of the vehicle; default Table 1")
    p.add_argument("--speed", help="vehicle speed with unit, if the record has no 'speed' column")
    p.add_argument("--start", help="position of the front magnets at the first sample, with unit (default '0 m')")
    p.add_argument("--method", choices=["model", "double-integration"], default="model")
    p.add_argument("--map", help="mapping file (TOML) for other column names or .mat records")
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser("score", help="score an estimate against a scenario's ground truth")
    p.add_argument("dir", help="folder written by 'maglevsim estimate'")
    p.add_argument("--truth", required=True, help="folder with the ground truth joints.csv (and truth.csv)")
    p.add_argument("--tolerance", help="largest position difference of a match, with unit (default '0.1 m')")
    p.set_defaults(func=cmd_score)

    p = sub.add_parser("analyze", help="linear analysis report: modes, margins, transmissibility, speed sweep",
                       description="Writes OUT/analysis.json, OUT/speed_sweep.csv, PNG figures and OUT/report.html. "
                                   "Exit code 0 for a stable design, 1 for an unstable one (the report is still "
                                   "written), 2 for bad input.")
    p.add_argument("--out", default="analysis", help="output folder (default 'analysis')")
    p.add_argument("--params", help="parameter file (TOML with units); default Table 1")
    p.add_argument("--height", default="1 mm", help="joint height of the speed sweep, positive widens the gap "
                                                    "(default '1 mm')")
    p.add_argument("--speeds", help="speeds of the sweep: 'FIRST:LAST:COUNT' (log-spaced) or a comma list, with "
                                    "units (default '0.5 m/s:50 m/s:12')")
    p.add_argument("--margin", default="1 mm", help="clearance the physical gap must keep (default '1 mm')")
    p.add_argument("--no-sweep", action="store_true", help="skip the speed sweep")
    p.add_argument("--model", choices=("linear", "sampled"), default="linear",
                   help="'sampled' adds the margins of the digital loop at the sampling instants")
    p.add_argument("--sample-rate", dest="sample_rate", help="controller rate of --model sampled (default '1.82 kHz')")
    p.add_argument("--discretization", choices=("tustin", "zoh", "forward", "backward", "matched"), default="tustin",
                   help="PD discretization of --model sampled (default tustin)")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("run", help="run a scenario file: signals, ground truth, joints, figures")
    p.add_argument("scenario", help="scenario file (TOML with units; see `maglevsim scenario --example`)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--format", choices=("auto", "csv", "h5"), default="auto",
                   help="signals and truth as CSV or HDF5; auto: HDF5 above 1,000,000 samples")
    p.add_argument("--no-plots", action="store_true", help="skip time.png and position.png")
    p.add_argument("--model", default="linear", choices=("linear", "sampled", "nonlinear", "sampled-nonlinear"),
                   help="model to simulate (default linear); the others start from rest and record contacts")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scenario", help="print a commented scenario file")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--example", action="store_true", help="an example with every kind of input")
    which.add_argument("--paper", action="store_true", help="the paper's run, as `maglevsim paper` does it")
    p.set_defaults(func=cmd_scenario)

    p = sub.add_parser("compare-models", help="the paper's run and a joint at speed under every model; "
                                              "the magnet's linearization error")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--params", help="parameter file (TOML with units); default Table 1, or the scenario's")
    p.add_argument("--scenario", help="scenario file whose inputs replace the default joint case")
    p.add_argument("--models", help="comma-separated models (default linear,sampled,nonlinear,sampled-nonlinear)")
    p.add_argument("--sample-rate", dest="sample_rate", help="digital controller rate, with unit (default '1.82 kHz')")
    p.add_argument("--discretization", choices=("tustin", "zoh", "forward", "backward", "matched"),
                   help="PD discretization (default tustin)")
    p.add_argument("--static-load", dest="static_load", help="static load per magnet, with unit (default m g / 4)")
    p.add_argument("--current-limit", dest="current_limit", help="amplifier saturation, with unit (default none)")
    p.add_argument("--contact-gap", dest="contact_gap", help="physical gap at contact, with unit (default '0 mm')")
    p.add_argument("--on-contact", dest="on_contact", choices=("stop", "continue"), help="default stop")
    p.add_argument("--joint-speed", dest="joint_speed", help="speed over the joint, with unit (default '10 m/s')")
    p.add_argument("--joint-height", dest="joint_height", help="joint step height, with unit (default '1 mm')")
    p.add_argument("--heights", help="jump heights of the linearization sweep, comma-separated with units "
                                     "(default 0.1 to 2 mm), or 'off'")
    p.set_defaults(func=cmd_compare_models)

    p = sub.add_parser("validate", help="compare a measured record with its scenario's simulation: fit, errors, "
                                         "time shift, overlay figures and an HTML report")
    p.add_argument("measured", help="record: CSV, .mat (v5 or v7.3) or HDF5; without --map the columns t, g1..g4, "
                                    "i1..i4, a1..a4 in SI units")
    p.add_argument("--scenario", required=True, help="scenario file of the run the record was made in")
    p.add_argument("--map", help="mapping file (TOML): which column is which signal, its unit, scale and offset")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--channels", help="channels to compare, comma separated (default: all in the record)")
    p.add_argument("--max-shift", help="largest time shift searched, with unit (default: a tenth of the run)")
    p.add_argument("--no-shift", action="store_true", help="compare without a time shift")
    p.add_argument("--offsets", choices=("mean", "initial", "none"), default="mean",
                   help="static offset removed from each channel: the mean difference over the record (default), "
                        "over its quiet start before the first jump, or none")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("identify", help="fit parameters or scenario quantities to a measured record by least squares")
    p.add_argument("measured", help="record: CSV, .mat (v5 or v7.3) or HDF5 (see validate)")
    p.add_argument("--scenario", required=True, help="scenario file of the run; its values are the initial guesses")
    p.add_argument("--free", required=True, help="quantities to fit, comma separated: parameters (K_z, I_xx, ...) or "
                                                 "dotted paths into the scenario (jump.0.height, jump.0.start, ...)")
    p.add_argument("--map", help="mapping file (TOML) for other column names, units or .mat records")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--bounds", action="append", metavar="NAME=LOWER:UPPER",
                   help="bounds of a free quantity with units, e.g. 'K_z=-300 N/mm:-100 N/mm' (a side may be empty); "
                        "repeat for several")
    p.add_argument("--channels", help="channels to fit, comma separated (default: all in the record)")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("campaign", help="run a Monte-Carlo campaign of scenarios into one HDF5 dataset",
                       description="Draws every scenario of CAMPAIGN from its own seed, simulates it with noise and "
                                   "commits it to DATASET (one group per scenario). Interrupted, the same command "
                                   "finishes the campaign without redoing finished scenarios.")
    p.add_argument("campaign", help="campaign file (TOML: [campaign] base, scenarios, seed; [vary] distributions)")
    p.add_argument("--out", required=True, help="dataset to write or finish (HDF5)")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core; 1: this process)")
    p.add_argument("--scheduler", help="run on the Dask distributed cluster whose scheduler is at this address "
                                       "(tcp://host:8786)")
    p.set_defaults(func=cmd_campaign)

    p = sub.add_parser("score-campaign", help="score a monitoring estimator over every scenario of a campaign dataset")
    p.add_argument("dataset", help="campaign dataset (HDF5) written by 'maglevsim campaign'")
    p.add_argument("--method", choices=["model", "double-integration"], required=True)
    p.add_argument("--out", help="table per scenario (CSV; default DATASET.METHOD.csv); the table by drawn "
                                 "quantity goes beside it, named *_by_quantity.csv")
    p.add_argument("--params", default="base", help="vehicle the estimator assumes: 'base' (the base scenario's, "
                                                     "default), 'scenario' (each scenario's own) or a parameter file")
    p.add_argument("--tolerance", help="largest position difference of a match, with unit (default '0.1 m')")
    p.add_argument("--bins", type=int, default=5, help="bins per numeric drawn quantity (default 5)")
    p.add_argument("--workers", type=int, help="processes (default: one per core)")
    p.set_defaults(func=cmd_score_campaign)

    p = sub.add_parser("params", help="write the Table 1 parameter file as a template")
    p.add_argument("--out", required=True, help="file to write")
    p.set_defaults(func=cmd_params)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (MaglevError, OSError) as exc:
        text = str(exc).replace("\n", " ")
        sys.stderr.write(f"maglevsim {args.command}: error: {text}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"maglevsim {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
