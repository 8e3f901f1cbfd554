"""Commands of Monte-Carlo campaigns: ``campaign`` (run one into a dataset) and ``score-campaign``."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from .common import CliError, load_params, positive, progress_bar

__all__ = ["cmd_campaign", "cmd_score_campaign"]


def cmd_campaign(args) -> int:
    """``maglevsim campaign``: run (or finish) a campaign into one HDF5 dataset; 130 when interrupted.

    Parameters
    ----------
    args : argparse.Namespace
        ``campaign`` (file), ``out`` (dataset), ``workers``, ``scheduler``.
    """
    from ..campaign import load_campaign, run_campaign

    if Path(args.out).is_dir():
        raise CliError(f"--out: {args.out} is a folder; expected the campaign dataset's file name (HDF5)")
    campaign = load_campaign(args.campaign)
    state = {"interrupted": False}

    def interrupt(signum, frame):
        # remembered as well as raised: a KeyboardInterrupt raised inside a finalizer (an h5py handle
        # collected mid-commit) is swallowed by Python, so the next commit's callback raises it again
        state["interrupted"] = True
        raise KeyboardInterrupt

    previous = None
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, interrupt)
    try:
        with progress_bar("campaign", unit="scenario", unit_scale=False, leave=True, skip_finished=True,
                          smoothing=0.1) as bar:
            def progress(*counts) -> None:
                if state["interrupted"]:
                    raise KeyboardInterrupt
                bar(*counts)

            summary = run_campaign(campaign, args.out, workers=args.workers, scheduler=args.scheduler,
                                   progress=progress)
    except KeyboardInterrupt:
        sys.stderr.write(f"maglevsim campaign: interrupted; the finished scenarios are in {args.out}: run the same "
                         f"command again to do the rest\n")
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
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


def _score_view(df) -> str:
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
    """``maglevsim score-campaign``: score an estimator over every scenario of a dataset.

    Parameters
    ----------
    args : argparse.Namespace
        ``dataset``, ``method``, ``out``, ``params`` (``base``, ``scenario`` or a file),
        ``tolerance`` (a length with unit, or None), ``bins``, ``workers``.
    """
    from ..campaign import score_campaign
    from ..io import atomic_write_text

    tol = positive("--tolerance", "length", args.tolerance) if args.tolerance is not None else 0.1
    params = args.params if args.params in ("base", "scenario") else load_params(args.params)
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
