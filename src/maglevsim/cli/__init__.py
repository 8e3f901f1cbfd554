"""The command line: parse, call the library, write or print. Errors become one line and exit 2.

One module per group of commands: :mod:`.model` (paper, params, analyze, compare-models),
:mod:`.runs` (run, scenario), :mod:`.records` (validate, identify), :mod:`.monitoring`
(estimate, score), :mod:`.campaign` (campaign, score-campaign, status); :mod:`.common` holds what they
share. The library never imports this package (tests/test_cli.py checks it).

``maglevsim --version`` prints the installed version; ``--quiet`` (``-q``, before or after the
command) drops progress bars, notes and warnings, never an error. Progress bars are drawn only
when stderr is a terminal.
"""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import MaglevError
from .campaign import cmd_campaign, cmd_score_campaign, cmd_status
from .common import CliError, command_paths, quiet, warnings_as_lines
from .export import add_export_parser
from .line import add_line_parser
from .model import cmd_analyze, cmd_compare_models, cmd_paper, cmd_params
from .monitoring import cmd_estimate, cmd_score
from .records import cmd_identify, cmd_validate
from .runs import cmd_run, cmd_scenario

__all__ = ["main", "build_parser", "CliError", "version"]


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str):  # noqa: D401
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


class _Version(argparse.Action):
    """``--version``: argparse's version action, with the version read when asked (reading the installed
    package's metadata costs a tenth of a second that every other command would pay)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"maglevsim {version()}\n", sys.stdout)
        parser.exit()


def _add_fidelity(p: argparse.ArgumentParser, *, choices: tuple[str, ...], **kwargs) -> None:
    """``--fidelity`` (the model a run is simulated with), and ``--model``, its hidden alias."""
    p.add_argument("--fidelity", dest="model", choices=choices, **kwargs)
    p.add_argument("--model", dest="model", choices=choices, default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def build_parser() -> argparse.ArgumentParser:
    """The ``maglevsim`` argument parser: every command, its options and its handler (``func``)."""
    parser = _Parser(prog="maglevsim", description="Suspension dynamics of EMS maglev vehicles (Park et al. 3-DOF model).")
    parser.add_argument("--version", action=_Version)
    parser.add_argument("-q", "--quiet", action="store_true", help=_QUIET_HELP)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("paper", help="the paper's validation run (Figs. 6 and 7)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--params", help="parameter file (TOML with units); default Table 1")
    p.add_argument("--speed", help="speed of the jump under the sensor, with unit (default '0.2 m/s')")
    p.add_argument("--height", help="jump height, with unit (default '1 mm')")
    _add_fidelity(p, default="linear", choices=("linear", "sampled", "nonlinear", "sampled-nonlinear"),
                  help="model to simulate (default linear, the paper's)")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser("estimate", help="estimate joint steps and rail profiles from an onboard record")
    p.add_argument("measured", help="record: CSV with t and any of g1..g4, i1..i4, a1..a4 (SI units); or a folder "
                                    "of records (.csv, .h5, .mat) of one vehicle")
    p.add_argument("more", nargs="*", metavar="MORE",
                   help="more records of the same vehicle (methods model, smoother, calibrated): estimated together, "
                        "the calibration and the acquisition chain from the first, one folder per record under --out")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--params", help="parameter file of the vehicle; default Table 1")
    p.add_argument("--speed", help="vehicle speed with unit, if the record has no 'speed' column")
    p.add_argument("--start", help="position of the front magnets at the first sample, with unit (default '0 m')")
    p.add_argument("--method", help="model (default: the full-band smoother on the vehicle and sensor gains "
                                    "calibrated from the record), smoother (the same without the calibration, on "
                                    "the vehicle told), calibrated (model, refusing a record it cannot calibrate "
                                    "from), template, "
                                    "double-integration, or a "
                                    "plug-in: module:function or "
                                    "path/file.py:function (docs: tutorials, your estimator on the bench)")
    p.add_argument("--method-command", dest="method_command", help="a program as the estimator: it gets a folder "
                                                                   "(record.csv, params.toml, run.json) as its last "
                                                                   "argument and writes joints.csv, profile.csv there")
    p.add_argument("--method-timeout", dest="method_timeout", help="time a --method-command may take per record, "
                                                                   "with unit (default '10 min')")
    p.add_argument("--map", help="mapping file (TOML) for other column names or .mat records")
    p.add_argument("--calibrate", choices=("auto", "on", "report", "off"), default=None,
                   help="method model: 'auto' (default) calibrates the vehicle and the sensors' gains from the "
                        "record where it allows it and estimates on them (on the vehicle told, with a note, where "
                        "it cannot); 'on' the same, refusing a record it cannot calibrate from; 'report' reports "
                        "the calibration and estimates on the vehicle told; 'off' does not calibrate")
    p.add_argument("--controller-rate", dest="controller_rate",
                   help="methods model, smoother, calibrated: the digital controller's rate with unit (the "
                        "profile's model is then the sampled-data loop)")
    p.add_argument("--joint-heights", dest="joint_heights", choices=("kinematic", "loop"), default=None,
                   type=lambda text: "loop" if text == "model" else text,
                   help="method model: 'kinematic' (default) fits each joint's height on its rail's gaps plus "
                        "the accelerations integrated twice, with no model of the loop; 'loop' keeps the "
                        "smoother's fit of the loop's response")
    p.add_argument("--speed-tolerance", dest="speed_tolerance",
                   help="methods model, smoother, calibrated: the tachometer's scale error, one standard "
                        "deviation ('1e-4', '0.01 %%'); the speed's scale is then the front-to-rear lag's and the tachometer's weighted by their "
                        "errors ('0': keep the tachometer). Default: the lag's scale")
    p.add_argument("--logger", help="method model: the record's acquisition chain with units "
                                    "('butterworth 4 700 Hz', 'bessel 2 1.2 kHz', 'linear-phase', 'linear-phase 3 ms', "
                                    "'hold', 'coefficients b0 b1 / a0 a1 at 2 kHz', 'auto'); default run.json's "
                                    "beside the record, else identified from the record")
    p.add_argument("--calibration", help="method model: a previous estimate.json whose calibration, acquisition "
                                         "chain and rail level the records are estimated on (none made again)")
    p.add_argument("--chunk", help="methods model, smoother, calibrated: a record longer than 1.5 times this "
                                   "length of record (with unit, default '5 min') is estimated in chunks of it, "
                                   "in bounded memory with a progress bar; 'off': the whole record at once")
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser("score", help="score an estimate against a scenario's ground truth")
    p.add_argument("dir", help="folder written by 'maglevsim estimate'")
    p.add_argument("--truth", required=True, help="folder with the ground truth joints.csv (and truth.csv)")
    p.add_argument("--tolerance", help="largest position difference of a match, with unit (default '0.1 m')")
    p.add_argument("--scenario", help="the scenario file the truth was run from: its truth model and its vehicle "
                                      "(without it the score says the truth is not stated)")
    _add_fidelity(p, choices=("linear", "sampled", "nonlinear", "sampled-nonlinear"),
                  help="the model the truth was run with, if 'run --fidelity' overrode the scenario's")
    p.add_argument("--params", help="the parameter file the estimator was given (as to 'estimate'); default Table 1")
    p.set_defaults(func=cmd_score)

    p = sub.add_parser("analyze", help="analysis report: modes, margins, transmissibility, speed sweep and the "
                                       "contact envelope of the nonlinear digital vehicle",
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
    _add_fidelity(p, choices=("linear", "sampled"), default="linear",
                  help="'sampled': the digital loop's stability verdict and margins at the sampling instants")
    p.add_argument("--sample-rate", dest="sample_rate", help="controller rate of --fidelity sampled and of the contact "
                                                             "envelope's digital vehicle (default '1.82 kHz')")
    p.add_argument("--discretization", choices=("tustin", "zoh", "forward", "backward", "matched"), default="tustin",
                   help="PD discretization of --fidelity sampled and of the envelope's vehicle (default tustin)")
    p.add_argument("--current-limit", dest="current_limit", help="envelope: amplifier saturation, with unit, or 'off' "
                                                                 "(default off); the envelope without it is shown too")
    p.add_argument("--slew-limit", dest="slew_limit", help="envelope: amplifier slew limit, with unit (default off)")
    p.add_argument("--landing-clearance", dest="landing_clearance",
                   help="envelope: physical gap at which the landing skids touch, with unit, or 'off' (default '0 mm')")
    p.add_argument("--envelope-tolerance", dest="envelope_tolerance",
                   help="envelope: bisection tolerance relative to the height, e.g. '1 %%' or 0.01 (default 1 %%)")
    p.add_argument("--no-envelope", dest="no_envelope", action="store_true",
                   help="skip the contact envelope (the sweep's max joint is then the linear model's)")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("run", help="run a scenario file: signals, ground truth, joints, figures")
    p.add_argument("scenario", help="scenario file (TOML with units; see `maglevsim scenario --example`)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--format", choices=("auto", "csv", "h5"), default="auto",
                   help="signals and truth as CSV or HDF5; auto: HDF5 above 1,000,000 samples")
    p.add_argument("--no-plots", action="store_true", help="skip time.png and position.png")
    _add_fidelity(p, default=None, choices=("linear", "sampled", "nonlinear", "sampled-nonlinear"),
                  help="model to simulate (default the scenario's [model] kind, else linear); given here, the "
                       "others start from rest and record contacts")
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

    p = sub.add_parser("status", help="how far a campaign dataset is (done, failed, pending, rate, time left), "
                                      "also while a campaign writes it")
    p.add_argument("dataset", help="campaign dataset (HDF5) written by 'maglevsim campaign'")
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("score-campaign", help="score a monitoring estimator over every scenario of a campaign dataset")
    p.add_argument("dataset", help="campaign dataset (HDF5) written by 'maglevsim campaign'")
    p.add_argument("--method", action="append", help="model (default), double-integration, module:function or "
                                                     "path/file.py:function; repeat it or give a comma list for "
                                                     "several methods side by side")
    p.add_argument("--method-command", dest="method_command", action="append",
                   help="a program as an estimator (see estimate); may be repeated")
    p.add_argument("--method-timeout", dest="method_timeout", help="time a --method-command may take per scenario, "
                                                                   "with unit (default '10 min')")
    p.add_argument("--out", help="table per scenario (CSV; default DATASET.METHOD.csv, DATASET.methods.csv for "
                                 "several); the table by drawn quantity goes beside it, named *_by_quantity.csv, "
                                 "and the HTML report, named *.html")
    p.add_argument("--params", default="base", help="vehicle the estimator assumes: 'base' (the base scenario's, "
                                                     "default), 'scenario' (each scenario's own) or a parameter file")
    p.add_argument("--tolerance", help="largest position difference of a match, with unit (default '0.1 m')")
    p.add_argument("--bins", type=int, default=5, help="bins per numeric drawn quantity (default 5)")
    p.add_argument("--workers", type=int, help="processes (default: one per core)")
    p.set_defaults(func=cmd_score_campaign)

    p = sub.add_parser("params", help="write the Table 1 parameter file as a template")
    p.add_argument("--out", required=True, help="file to write")
    p.set_defaults(func=cmd_params)
    add_export_parser(sub)
    add_line_parser(sub)
    _add_quiet(sub)                                   # keep last: every command gets --quiet
    return parser


_QUIET_HELP = "print no progress bar, notes or warnings (errors are still printed)"


def _add_quiet(sub: argparse._SubParsersAction) -> None:
    """``-q/--quiet`` on every command (SUPPRESS: a subcommand's default does not undo ``maglevsim -q CMD``)."""
    for command in sub.choices.values():
        if not any("--quiet" in a.option_strings for a in command._actions):
            command.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help=_QUIET_HELP)


def version() -> str:
    """The installed maglevsim's version (``importlib.metadata``), or the source tree's when not installed."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("maglevsim")
    except PackageNotFoundError:
        from .. import __version__

        return __version__


#: The commands whose --out is a file (the others' is a folder).
_FILE_OUTPUTS = {"params": "file", "score-campaign": "file", "campaign": "file", "export": "file"}


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``maglevsim``; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The command's code (0 done; ``analyze``: 1 for an unstable design), 2 for bad input (one
        line on stderr, no traceback), 130 when interrupted. Bad options exit 2 from argparse.
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    _refuse_unknown_options(parser, argv)
    args = parser.parse_args(argv)
    try:
        from ..io import check_paths

        check_paths(*command_paths(args))                # before any work: no special file read, no input overwritten
        if getattr(args, "out", None) is not None:       # never onto a device or a foreign tree
            from ..io import check_target

            check_target(args.out, _FILE_OUTPUTS.get(args.command, "folder"), "--out",
                         new_folder=args.command == "campaign", update=getattr(args, "out_updates", False))
            if args.command == "campaign":
                _check_dataset(args.out)
        if sys.stdout is None:                      # started with stdout closed: `maglevsim ... >&-`
            sys.stderr.write(f"maglevsim {args.command}: error: standard output is closed\n")
            return 1
        with quiet(args.quiet), warnings_as_lines(args.command):
            code = args.func(args)
        sys.stdout.flush()                          # a closed pipe fails here, not at exit
        if code == 130:
            _prompt_exit()
        return code
    except BrokenPipeError:
        return _closed_stdout()
    except (MaglevError, OSError) as exc:
        text = str(exc).replace("\n", " ")
        sys.stderr.write(f"maglevsim {args.command}: error: {text}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"maglevsim {args.command}: interrupted\n")
        _prompt_exit()
        return 130


def _prompt_exit() -> None:
    """Leave the objects alive at an interrupt to the process's end, out of the interpreter's final
    garbage collections (``gc.freeze``): over the objects of numba, scipy and h5py those take seconds
    on a loaded machine, and Ctrl-C is to end a command at once. Files are closed as usual."""
    import gc

    gc.freeze()


def _check_dataset(path: str) -> None:
    """An existing ``campaign --out`` must be an HDF5 file (a dataset to finish), never another file to overwrite."""
    import h5py

    if os.path.isfile(path) and not h5py.is_hdf5(path):
        what = "is an empty file" if os.path.getsize(path) == 0 else "exists and is not an HDF5 file"
        raise CliError(f"--out {path}: {what}, not a campaign dataset to finish; name a new file, or the dataset "
                       f"of this campaign to finish it")


def _refuse_unknown_options(parser: argparse.ArgumentParser, argv: list[str]) -> None:
    """An unknown ``--option`` of a command is reported before its missing required arguments.

    argparse names the missing required options first (``the following arguments are required:
    --out``), which hides a misspelt one; this names the unknown option instead.
    """
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    while argv and argv[0] in ("-q", "--quiet"):                  # the options before the command
        argv = argv[1:]
    if sub is None or not argv or argv[0] not in sub.choices:
        return
    command = sub.choices[argv[0]]
    if any(isinstance(a, argparse._SubParsersAction) for a in command._actions):   # a command of subcommands
        return _refuse_unknown_options(command, argv[1:])
    known = [o for action in command._actions for o in action.option_strings]
    for token in argv[1:]:
        if token == "--":
            return
        if token.startswith("--"):
            name = token.partition("=")[0]
            if name not in known and not any(o.startswith(name) for o in known):
                command.error(f"unrecognized arguments: {token}")


def _closed_stdout() -> int:
    """A closed standard output (``maglevsim scenario --example | head -1``): quietly, exit 0.

    As the shell's own tools do with a pipe whose reader has gone, nothing more is written;
    stdout is pointed at /dev/null so Python's own flush at exit does not fail a second time.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
    return 0
