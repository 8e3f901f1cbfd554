"""What every command shares: its error, quantities with units, the parameter file, warnings
shown as notes, and the one progress bar (tqdm on stderr).

The library stays silent: its long-running functions take a ``progress(done, total)`` callback
and only the command line passes one (:func:`progress_bar`); its warnings are printed here, as
one-line notes (:class:`notes`).
"""

from __future__ import annotations

import sys
import warnings
from contextlib import contextmanager
from typing import Callable, Iterator, TextIO

from ..errors import MaglevError
from ..units import parse_quantity

__all__ = ["CliError", "quantity", "load_params", "names", "notes", "progress_bar"]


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
        return parse_quantity(option, text, kind, error=CliError)
    return parse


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


class notes:
    """Print the library's warnings (an unphysical magnet, ...) as one-line notes on stderr.

    A context manager: the warnings raised inside are caught, and each distinct message is
    written once on exit as ``maglevsim COMMAND: note: ...``.

    Parameters
    ----------
    command : str
        The command's name, put in front of each note.
    """

    def __init__(self, command: str):
        self.command = command

    def __enter__(self):
        self._cm = warnings.catch_warnings(record=True)
        self._caught = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        seen = set()
        for w in self._caught:
            text = str(w.message).replace("\n", " ")
            if text not in seen:
                seen.add(text)
                sys.stderr.write(f"maglevsim {self.command}: note: {text}\n")
        return False


@contextmanager
def progress_bar(desc: str, *, unit: str = "sample", min_total: int = 0, unit_scale: bool = True,
                 leave: bool = False, skip_finished: bool = False, smoothing: float = 0.3,
                 stream: TextIO | None = None) -> Iterator[Callable[..., None]]:
    """A ``progress(done, total[, failed])`` callback drawing a tqdm bar on stderr.

    The bar appears at the first call with ``total >= min_total`` (so short runs print nothing)
    and is closed on exit. ``done`` is cumulative; ``failed``, when given, is shown beside the bar.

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
    stream : file-like, optional
        Where the bar is drawn; default ``sys.stderr``.
    """
    from tqdm import tqdm

    state: dict = {"bar": None}

    def update(done: int, total: int, failed: int | None = None) -> None:
        bar = state["bar"]
        if bar is None:
            if total < min_total or (skip_finished and done >= total):
                return
            bar = state["bar"] = tqdm(total=total, desc=desc, unit=unit, unit_scale=unit_scale,
                                      initial=done, file=stream or sys.stderr, dynamic_ncols=True, leave=leave,
                                      smoothing=smoothing)
        if failed is not None:
            bar.set_postfix(failed=failed, refresh=False)
        bar.update(done - bar.n)

    try:
        yield update
    finally:
        if state["bar"] is not None:
            state["bar"].close()
