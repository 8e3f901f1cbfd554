"""What every command shares: its error, quantities with units, the parameter file, warnings
shown as notes, and the one progress bar (tqdm on stderr).

The library stays silent: its long-running functions take a ``progress(done, total)`` callback
and only the command line passes one (:func:`progress_bar`); its warnings are printed here, as
one-line notes and warnings (:func:`warnings_as_lines`). The bar is drawn only on a terminal (a
log file of stderr gets no carriage returns); ``--quiet`` (:func:`quiet`) drops the bar and the
notes and warnings, never an error.
"""

from __future__ import annotations

import contextvars
import sys
import warnings
from contextlib import contextmanager
from typing import Callable, Iterator, TextIO

from ..errors import MaglevError, RangeWarning
from ..ranges import HEIGHT_MAX, SPEED_MAX

__all__ = ["CliError", "quantity", "quantity_list", "speed", "height", "positive", "load_params", "names",
           "warnings_as_lines", "check_out_folder", "progress_bar", "quiet", "is_terminal", "command_paths"]

_QUIET: contextvars.ContextVar[bool] = contextvars.ContextVar("maglevsim_cli_quiet", default=False)


@contextmanager
def quiet(on: bool = True) -> Iterator[None]:
    """Inside the block, no progress bar and no notes or warnings are printed (``--quiet``).

    Parameters
    ----------
    on : bool
        Quiet (True) or not (False: the block prints as usual).
    """
    token = _QUIET.set(bool(on))
    try:
        yield
    finally:
        _QUIET.reset(token)


def is_terminal(stream: TextIO | None) -> bool:
    """True if ``stream`` is open on a terminal (``isatty``); False for a file, a pipe, a closed stream.

    Parameters
    ----------
    stream : file-like or None
    """
    try:
        return stream is not None and not stream.closed and bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


class CliError(MaglevError):
    """A bad command-line value (the message names the option)."""


def quantity(option: str, kind: str) -> Callable[[str], float]:
    """A parser of one option's value: text with a unit to an SI float.

    Parameters
    ----------
    option : str
        The option's name (``"--speed"``), put in front of error messages.
    kind : str
        The physical kind expected (``"speed"``, ``"length"``, ...; :mod:`maglevsim.units`).

    Returns
    -------
    callable ``parse(text) -> float``
        Raises :class:`CliError` for a bare number, an unknown unit or a wrong dimension.
    """
    def parse(text: str) -> float:
        from ..units import parse_quantity

        return parse_quantity(option, text, kind, error=CliError)
    return parse


def quantity_list(option: str, text: str) -> list[str]:
    """The items of an option's comma-separated list of quantities (a decimal comma refused).

    Parameters
    ----------
    option : str
        The option's name, put in front of error messages.
    text : str
        ``"1 m/s,2 m/s"``.

    Returns
    -------
    list of str
        The items, each still text with its unit.
    """
    from ..units import QuantitySyntaxError, split_quantities

    try:
        return split_quantities(text)
    except QuantitySyntaxError as exc:
        raise CliError(f"{option}: {exc}") from None


def speed(option: str, text: str) -> float:
    """A speed option's value [m/s], refused outside ``0 < v <= SPEED_MAX`` (:mod:`maglevsim.ranges`).

    Parameters
    ----------
    option : str
        The option's name, put in front of error messages.
    text : str
        The value with its unit (``"20 m/s"``).
    """
    from ..units import parse_quantity

    v = parse_quantity(option, text, "speed", error=CliError)
    if not 0 < v <= SPEED_MAX:
        raise CliError(f"{option}: expected a speed > 0 and at most {SPEED_MAX:g} m/s (faster than any maglev), "
                       f"got {text!r}")
    return v


def height(option: str, text: str) -> float:
    """A joint or jump height option's value [m], refused above ``HEIGHT_MAX`` (:mod:`maglevsim.ranges`).

    Parameters
    ----------
    option : str
        The option's name, put in front of error messages.
    text : str
        The value with its unit (``"1 mm"``).
    """
    from ..units import parse_quantity

    v = parse_quantity(option, text, "length", error=CliError)
    if not abs(v) <= HEIGHT_MAX:
        raise CliError(f"{option}: expected a height of at most {HEIGHT_MAX * 1e3:g} mm in size (the nominal gap is "
                       f"a few mm), got {text!r}")
    return v


def positive(option: str, kind: str, text: str, *, zero: bool = False) -> float:
    """An option's quantity [SI], refused unless > 0 (or >= 0 with ``zero``).

    Parameters
    ----------
    option : str
        The option's name, put in front of error messages.
    kind : str
        The physical kind expected (:mod:`maglevsim.units`).
    text : str
        The value with its unit.
    zero : bool
        Accept 0.
    """
    from ..units import parse_quantity

    v = parse_quantity(option, text, kind, error=CliError)
    if not (v >= 0 if zero else v > 0):
        raise CliError(f"{option}: expected a value {'>= 0' if zero else '> 0'}, got {text!r}")
    return v


def check_out_folder(option: str, path: str) -> None:
    """Refuse an output folder that exists and is not a folder (a file, /dev/null).

    Parameters
    ----------
    option : str
        The option's name (``"--out"``).
    path : str
        The folder the command would write.
    """
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CliError(f"{option}: {path} exists and is not a folder; expected an output folder")


def load_params(path: str | None):
    """The vehicle's parameters: a parameter file, or Table 1 without one.

    Parameters
    ----------
    path : str or None
        Parameter file (TOML with units), or None for :meth:`Parameters.paper`.

    Returns
    -------
    Parameters
    """
    from ..parameters import Parameters

    from pathlib import Path

    if path and Path(path).is_dir():
        raise CliError(f"--params: {path} is a folder; expected a parameter file (TOML)")
    return Parameters.from_toml(path) if path else Parameters.paper()


def names(option: str, text: str | None) -> list[str] | None:
    """A comma (or space) separated list of names, or None.

    Parameters
    ----------
    option : str
        The option's name, put in front of error messages.
    text : str or None
        The option's value; None when it was not given.
    """
    if text is None:
        return None
    out = [n for n in text.replace(",", " ").split() if n]
    if not out:
        raise CliError(f"{option}: expected one or more names separated by commas, got {text!r}")
    return out


@contextmanager
def warnings_as_lines(command: str) -> Iterator[None]:
    """Print the library's warnings as one line each on stderr, when the command finishes.

    A :class:`~maglevsim.errors.RangeWarning` (outside the linear model's validity) as
    ``maglevsim COMMAND: warning: ...``, any other (an unphysical magnet, an identifiability
    note, ...) as ``maglevsim COMMAND: note: ...``; each distinct message once. A command that
    fails prints only its error; a quiet one (:func:`quiet`) none of them.

    Parameters
    ----------
    command : str
        The command's name, put in front of each warning.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    if _QUIET.get():
        return
    seen = set()
    for w in caught:
        text = str(w.message).replace("\n", " ")
        kind = "warning" if issubclass(w.category, RangeWarning) else "note"
        if (kind, text) not in seen:
            seen.add((kind, text))
            sys.stderr.write(f"maglevsim {command}: {kind}: {text}\n")


def _size(stream: TextIO) -> tuple[int, int]:
    """Columns and lines of the terminal ``stream`` is on; ``(0, 0)`` when it does not say."""
    import os

    try:
        size = os.get_terminal_size(stream.fileno())
        return (size.columns, size.lines) if size.columns and size.lines else (0, 0)
    except (AttributeError, ValueError, OSError):
        return (0, 0)


@contextmanager
def progress_bar(desc: str, *, unit: str = "sample", min_total: int = 0, unit_scale: bool = True,
                 leave: bool = False, skip_finished: bool = False, smoothing: float = 0.3,
                 delay: float = 0.0, stream: TextIO | None = None) -> Iterator[Callable[..., None]]:
    """A ``progress(done, total[, failed])`` callback drawing a tqdm bar on stderr.

    The bar appears at the first call with ``total >= min_total`` (so short runs print nothing)
    and is closed on exit. ``done`` is cumulative; ``failed``, when given, is shown beside the bar.
    Nothing is drawn when the stream is not a terminal (:func:`is_terminal`: a file or a pipe,
    where the bar's carriage returns would pile up) or inside :func:`quiet`.

    Parameters
    ----------
    desc : str
        Label in front of the bar.
    unit : str
        What is counted (``"sample"``, ``"scenario"``).
    min_total : int
        The smallest total that shows a bar.
    unit_scale : bool
        Counts as ``2.00k`` rather than ``2000``.
    leave : bool
        Leave the finished bar on the terminal.
    skip_finished : bool
        No bar when the first call already reports ``done == total`` (a resumed job with
        nothing left to do).
    smoothing : float
        tqdm's rate smoothing: 0 the average rate, 1 the latest.
    delay : float, [s]
        The bar is drawn only once this long has passed since its first call (a run that ends
        sooner prints nothing).
    stream : file-like, optional
        Where the bar is drawn; default ``sys.stderr``.
    """
    from tqdm import tqdm

    state: dict = {"bar": None}
    stream = stream or sys.stderr
    if _QUIET.get() or not is_terminal(stream):
        yield lambda done, total, failed=None: None
        return
    drawn = _LastCharacter(stream)

    def update(done: int, total: int, failed: int | None = None) -> None:
        bar = state["bar"]
        if bar is None:
            if total < min_total or (skip_finished and done >= total):
                return
            sized = _size(stream) > (0, 0)           # a terminal that reports no size (0 x 0): 80 x 24
            bar = state["bar"] = tqdm(total=total, desc=desc, unit=unit, unit_scale=unit_scale,
                                      initial=done, file=drawn, dynamic_ncols=sized, ncols=None if sized else 80,
                                      nrows=None if sized else 24, leave=leave, smoothing=smoothing, delay=delay)
        if failed is not None:
            bar.set_postfix(failed=failed, refresh=False)
        bar.update(done - bar.n)

    try:
        yield update
    finally:
        if state["bar"] is not None:
            state["bar"].close()
        # an interrupt raised while tqdm draws (after its text, before it notes the time drawn, or
        # inside its constructor) makes its close believe nothing was drawn: end the bar's line here
        if drawn.last not in ("", "\n", "\r"):
            drawn.write("\n")
            drawn.flush()


class _LastCharacter:
    """A text stream passing everything to ``stream``, keeping the last character written (``last``).

    ``last`` is set before the text is passed on, so that a KeyboardInterrupt raised as the write
    returns (the usual moment: a user's Ctrl-C answers the bar just drawn) still counts the text.
    """

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self.last = ""

    def write(self, text: str) -> int:
        if text:                        # noted first: the interrupt lands as the terminal's write returns
            self.last = text[-1]
        return self._stream.write(text)

    def flush(self) -> None:
        self._stream.flush()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _plugin_files(methods) -> list[str]:
    """The files of ``--method path/file.py:function`` plug-ins (a list of values, each possibly a comma list)."""
    if isinstance(methods, str):
        methods = [methods]
    files = []
    for text in methods or []:
        for m in text.split(","):
            path, colon, _ = m.strip().rpartition(":")
            if colon and path.endswith(".py"):
                files.append(path)
    return files


def command_paths(args) -> tuple[list, list]:
    """What a command reads and what it writes, from its arguments (:func:`maglevsim.io.check_paths`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``command`` and the command's options).

    Returns
    -------
    (list of Input, list of Output)
        The files and folders named on the command line; the outputs a command derives itself
        (``score-campaign``'s tables) are checked by the command.
    """
    from ..io import Input, Output

    get = lambda name: getattr(args, name, None)  # noqa: E731
    cmd = args.command
    ins = [Input("--params", get("params"), what="parameter file (TOML)")]
    if cmd == "score-campaign" and get("params") in ("base", "scenario"):
        ins = []
    ins += [Input("--method", f, what="plug-in file (Python)") for f in _plugin_files(get("method"))]
    if cmd in ("run", "compare-models", "validate", "identify", "score"):
        ins.append(Input("SCENARIO" if cmd == "run" else "--scenario", get("scenario"), what="scenario file (TOML)"))
    if cmd in ("estimate", "validate", "identify"):
        ins += [Input("MEASURED", get("measured"), kind="any" if cmd == "estimate" else "file",
                      what="record file (CSV, .mat or HDF5)"),
                Input("--map", get("map"), what="mapping file (TOML)")]
    if cmd == "estimate":
        ins += [Input("MORE", f, what="record file (CSV, .mat or HDF5)") for f in get("more") or ()]
        ins.append(Input("--calibration", get("calibration"), what="estimate file (estimate.json)"))
    if cmd == "campaign":
        ins.append(Input("CAMPAIGN", get("campaign"), what="campaign file (TOML)"))
    if cmd in ("status", "score-campaign"):
        ins.append(Input("DATASET", get("dataset"), what="campaign dataset (HDF5)"))
    if cmd == "export":
        ins.append(Input("SOURCE", get("source"), kind="any", what="run's output folder or campaign dataset"))
    if cmd == "score":
        ins.append(Input("--truth", get("truth"), kind="folder", what="folder with the ground truth"))
    kind = "file" if cmd in ("params", "score-campaign", "campaign", "export") else "folder"
    outs = [Output("--out", get("out"), kind)]
    if cmd == "score":
        outs = [Output("DIR", get("dir"), "folder", update=True, same="{label} {path}: is the estimate folder itself (an estimate "
                                                         "scored against itself); give the run folder with the "
                                                         "scenario's ground truth")]
    return ins, outs
