"""``maglevsim line survey``: simulate a survey of a line into a folder of passes and their truth."""

from __future__ import annotations

import argparse
import signal
import sys

from .common import progress_bar

__all__ = ["add_survey_parser", "cmd_line_survey"]


def add_survey_parser(sub) -> None:
    """Register ``survey`` among the ``maglevsim line`` commands.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands of ``maglevsim line``.
    """
    p = sub.add_parser("survey", help="simulate a survey: passes of a fleet over a line that changes with time",
                       description="Simulates every pass of SURVEY (a fleet over the line it names, the guideway "
                                   "changing from day to day, each pass with its own odometer) and writes each pass "
                                   "whole into OUT/passes/<pass_id>/ (measured.csv, pass.json), with the truth of "
                                   "every day and pass in OUT/truth/. Interrupted, the same command finishes the "
                                   "survey without redoing the passes written.")
    p.add_argument("survey", help="survey file (TOML: [survey] line, days, passes_per_day, seed; [fleet], "
                                  "[[change]], [noise], ...)")
    p.add_argument("--out", required=True, help="the survey folder to write or finish")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core; 1: this process)")
    p.add_argument("--scheduler", help="run on the Dask distributed cluster whose scheduler is at this address "
                                       "(tcp://host:8786)")
    p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                   help="print no progress, notes or warnings (errors are still printed)")
    p.set_defaults(func=cmd_line_survey, out_updates=True)


def cmd_line_survey(args) -> int:
    """``maglevsim line survey``: :func:`maglevsim.line.survey.run_survey`; 130 when interrupted, 1 if a pass failed.

    Parameters
    ----------
    args : argparse.Namespace
        ``survey`` (file), ``out`` (folder), ``workers``, ``scheduler``.
    """
    from ..line.survey import load_survey, run_survey

    survey = load_survey(args.survey)
    print(f"survey {args.survey}: {survey.passes} passes ({survey.days} days of {survey.passes_per_day}) over the "
          f"line {survey.line.name}, into {args.out}", flush=True)
    state = {"interrupted": False}

    def interrupt(signum, frame):
        state["interrupted"] = True             # raised at the next commit, between two passes

    previous = None
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, interrupt)
    try:
        with progress_bar("survey", unit="pass", unit_scale=False, leave=True, skip_finished=True) as bar:
            def progress(*counts) -> None:
                if state["interrupted"]:
                    raise KeyboardInterrupt
                bar(*counts)

            summary = run_survey(survey, args.out, workers=args.workers, scheduler=args.scheduler,
                                 progress=progress)
    except KeyboardInterrupt:
        sys.stderr.write(f"maglevsim line survey: interrupted; the passes written are in {args.out}: run the same "
                         f"command again to do the rest\n")
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    print(f"survey {args.survey}: {summary.done} of {summary.total} passes in {args.out}"
          + (f" ({summary.ran} in {summary.seconds:.1f} s this run)" if summary.ran else ""))
    for pass_id, reason in summary.failures[:5]:
        print(f"failed: pass {pass_id}: {reason}")
    if len(summary.failures) > 5:
        print(f"failed: ... and {len(summary.failures) - 5} more")
    return 1 if summary.failures else 0
