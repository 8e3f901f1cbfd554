"""The ``line`` command: a line's survey store made, passes ingested, its state, its report, and a
learned joint registry accepted into the line file (:mod:`maglevsim.line`)."""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

from .common import CliError

from .line_survey import add_survey_parser

__all__ = ["add_line_parser", "cmd_line"]

_QUIET = "print no progress, notes or warnings (errors are still printed)"


def add_line_parser(sub) -> None:
    """Register ``maglevsim line`` and its subcommands.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The commands of the ``maglevsim`` parser.
    """
    p = sub.add_parser("line", help="guideway monitoring of a line: passes registered, fused, judged (create, "
                                    "ingest, state, report, accept-joints)",
                       description="A line (a line file, TOML: docs/manual/line.md) and its survey store (SQLite): "
                                   "passes ingested (estimated, registered to the chainage by their joints), each "
                                   "joint's and segment's state fused over passes, changes detected, limits judged.")
    lsub = p.add_subparsers(dest="line_command", metavar="SUBCOMMAND", required=True)

    def common(q, store=True):
        q.add_argument("line", help="the line file (TOML with units)")
        if store:
            q.add_argument("--store", required=True, help="the survey store: a folder holding survey.sqlite, or "
                                                          "the .sqlite file")
        q.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help=_QUIET)

    q = lsub.add_parser("create", help="check a line file and create its empty survey store")
    common(q)
    q.set_defaults(func=cmd_line)

    q = lsub.add_parser("ingest", help="ingest a pass, a folder of passes or a survey (resumable: passes in the "
                                       "store are skipped)")
    common(q)
    q.add_argument("passes", help="a pass folder (measured.csv, pass.json), a folder of them, or a survey folder")
    q.add_argument("--method", default="model", help="the estimator (default model; any of `maglevsim estimate "
                                                     "--method`)")
    q.add_argument("--params", help="the nominal vehicle's parameter file (default Table 1)")
    q.add_argument("--scheduler", help="estimate on the Dask cluster whose scheduler is at this address "
                                       "(tcp://host:8786); registration and writes stay here")
    q.set_defaults(func=cmd_line)

    for name, text in (("state", "print the line's state: classes, changes and alarms"),
                       ("report", "write the HTML report and the state as CSV and JSON")):
        q = lsub.add_parser(name, help=text)
        common(q)
        q.add_argument("--confidence", type=float, default=0.95, help="an alarm's least probability of being "
                                                                        "beyond its limit (default 0.95)")
        q.add_argument("--window", type=float, default=14.0, help="days of recent passes fused (default 14)")
        q.add_argument("--arl", type=float, default=1e5, help="the change detector's in-control average run "
                                                               "length in passes: its false-alarm rate is 1/ARL "
                                                               "per pass of each joint or segment (default 1e5)")
        q.add_argument("--arl-days", type=float, default=None,
                       help="the change detectors' in-control run length in days of one item instead of --arl: "
                            "1/ARL false alarms per item-day at any number of passes a day (25000: 4e-5)")
        if name == "report":
            q.add_argument("--out", required=True, help="folder of report.html, state.csv, state.json, alarms.csv")
        q.set_defaults(func=cmd_line)

    q = lsub.add_parser("accept-joints", help="write the joint registry the passes learned into the line file")
    common(q)
    q.add_argument("--to", help="write the line file here instead of replacing LINE")
    q.add_argument("--min-share", type=float, default=0.5, help="least share of the passes over a landmark that "
                                                                 "saw it (default 0.5)")
    q.set_defaults(func=cmd_line)
    add_survey_parser(lsub)


def cmd_line(args) -> int:
    """``maglevsim line SUBCOMMAND``: thin over :mod:`maglevsim.line`.

    Parameters
    ----------
    args : argparse.Namespace
    """
    from ..line import load_line
    from ..line.store import SurveyStore

    line = load_line(args.line)
    sc = args.line_command
    if sc == "create":
        with SurveyStore.create(args.store, line.name) as store:
            j = line.joints
            print(f"line {line.name}: {line.length / 1e3:g} km, {j['joint_id'].nunique()} joints "
                  f"({len(j)} joint-rails), {len(line.stations)} stations, "
                  f"{len({q for q, _ in line.limits})} quantities limited")
            print(f"created {store.path}")
        return 0
    with SurveyStore.open(args.store, line=line.name) as store:
        if sc == "ingest":
            return _ingest(args, line, store)
        if sc == "state":
            return _state(args, line, store)
        if sc == "report":
            from ..line.report import write_report

            _check_detectors(args)
            paths = write_report(store, line, args.out, confidence=args.confidence, window=args.window, arl=args.arl,
                                 arl_days=args.arl_days)
            print(f"wrote {', '.join(str(p) for p in paths.values())}")
            return 0
        if sc == "accept-joints":
            return _accept(args, line, store)
    raise CliError(f"line: unknown subcommand {sc!r}")      # pragma: no cover (argparse refuses it)


def _check_confidence(c: float) -> None:
    if not 0.5 <= c < 1:
        raise CliError(f"--confidence: expected a probability in [0.5, 1), got {c!r}")


def _check_detectors(args) -> None:
    """--confidence, --window, --arl and --arl-days within their ranges."""
    _check_confidence(args.confidence)
    if not (math.isfinite(args.window) and args.window > 0):
        raise CliError(f"--window: expected a positive number of days, got {args.window!r}")
    if not (math.isfinite(args.arl) and args.arl > 1):
        raise CliError(f"--arl: expected more than 1 pass, got {args.arl!r}")
    if args.arl_days is not None and not (math.isfinite(args.arl_days) and args.arl_days >= 1):
        raise CliError(f"--arl-days: expected at least 1 day, got {args.arl_days!r}")


def _ingest(args, line, store) -> int:
    from ..line.ingest import ingest_folder, ingest_pass, pass_folders
    from .common import load_params

    params = load_params(args.params)
    folders = pass_folders(args.passes)
    if not folders:
        raise CliError(f"PASSES: {args.passes}: no pass folder (a folder with pass.json) in it")
    quiet = getattr(args, "quiet", False)
    if len(folders) == 1 and Path(args.passes) == folders[0]:
        res = ingest_pass(store, line, folders[0], method=args.method, params=params)
        r = res.registration
        print(f"{res.row['pass_id']}: ingested: {r.matched} of {len(r.matches)} joints matched, registration "
              f"{r.rms * 1e3:.2f} mm RMS ({r.worst * 1e3:.2f} mm worst), scale {r.scale:.5f}, "
              f"{len(res.segments)} segment values")
        return 0

    def progress(k, n, pid, status):
        if not quiet:
            print(f"[{k}/{n}] {pid}: {status}", flush=True)

    summary = ingest_folder(store, line, args.passes, method=args.method, params=params, scheduler=args.scheduler,
                            progress=progress)
    for folder, why in summary.refused:
        sys.stderr.write(f"maglevsim line: refused: {why.replace(chr(10), ' ')}\n")
    print(f"{len(summary.ingested)} passes ingested, {len(summary.skipped)} in the store already, "
          f"{len(summary.refused)} refused; the store has {len(store.pass_ids())} passes")
    return 1 if summary.refused else 0


def _state(args, line, store) -> int:
    from ..line.judge import assess

    _check_detectors(args)
    state, alarms = assess(store, line, confidence=args.confidence, window=args.window, arl=args.arl,
                           arl_days=args.arl_days)
    if state.empty:
        print(f"line {line.name}: no passes in the store")
        return 0
    n_pass = len(store.pass_ids())
    print(f"line {line.name}: {n_pass} passes; {int((state['kind'] == 'joint').sum())} joint-rails, "
          f"{int((state['kind'] == 'segment').sum())} segment-rails")
    counts = state.groupby(["kind", "class"]).size()
    for (kind, cls), n in counts.items():
        print(f"  {kind:8s} {cls:13s} {int(n)}")
    print(f"{len(alarms)} alarm(s) at {args.confidence:g} confidence:")
    for a in alarms.itertuples():
        print(f"  [{a.level}] {a.message}")
    return 0


def _accept(args, line, store) -> int:
    import dataclasses

    import numpy as np
    import pandas as pd

    from ..io import atomic_write_text
    from ..line.spec import Girder, line_to_toml, parse_line

    if len(line.joints):
        raise CliError(f"LINE: {args.line}: the line has a joint registry (girders) already")
    land = store.landmarks()
    if land.empty:
        raise CliError(f"--store: {store.path}: no learned joints: ingest passes over the line first")
    keep = land[land["passes"] >= args.min_share * land["covered"]]
    by_rail = {rail: np.sort(keep.loc[keep["rail"] == rail, "chainage"].to_numpy(float)) for rail in ("left", "right")}
    left, right = by_rail["left"], by_rail["right"]
    # a joint on both rails (within 5 cm) at one chainage, so it has one id
    if left.size and right.size:
        k = np.clip(np.searchsorted(right, left), 1, right.size - 1) if right.size > 1 else np.zeros(left.size, int)
        k = np.where(np.abs(right[k - 1] - left) < np.abs(right[k] - left), k - 1, k) if right.size > 1 else k
        pair = np.abs(right[k] - left) < 0.05
        mid = np.round((left[pair] + right[k[pair]]) / 2, 4)
        left = left.copy()
        right = right.copy()
        left[pair] = mid
        right[k[pair]] = mid
    girders = []
    for rail, c in (("left", np.round(left, 4)), ("right", np.round(right, 4))):
        girders += [Girder(float(a), float(b), rail) for a, b in itertools.pairwise(c)]
    lo = min(g.start for g in girders)
    hi = max(g.end for g in girders)
    if lo < line.chainage_start or hi > line.chainage_end:
        raise CliError(f"--store: the learned joints span [{lo:.3f} m, {hi:.3f} m], beyond the line "
                       f"[{line.chainage_start:g} m, {line.chainage_end:g} m]")
    girders.sort(key=lambda g: (g.start, g.rail))
    new_line = dataclasses.replace(line, girders=tuple(girders))
    text = line_to_toml(new_line)
    import tomllib

    reread = parse_line(tomllib.loads(text), where="accepted line")       # the file as it will read back
    target = Path(args.to) if args.to else Path(args.line)
    # the stored joints take the new registry's ids: each landmark's nearest joint of its rail
    reg = reread.joints
    rows = []
    for lm in land.itertuples():
        r = reg[reg["rail"] == lm.rail]
        if len(r):
            k = int(np.argmin(np.abs(r["chainage"].to_numpy() - lm.chainage)))
            if abs(r["chainage"].iloc[k] - lm.chainage) < 0.5:
                rows.append((lm.joint_id, int(r["joint_id"].iloc[k]), lm.rail))
    atomic_write_text(target, text)
    store.remap_joints(pd.DataFrame(rows, columns=["old", "new", "rail"]))
    print(f"accepted {reg['joint_id'].nunique()} joints ({len(keep)} of {len(land)} landmarks seen in at least "
          f"{args.min_share:.0%} of the passes over them) into {target}")
    return 0
