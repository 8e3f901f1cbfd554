"""Any estimator on the bench: the built-in methods, a Python function, or any program.

A method is named by a text (:func:`resolve_method`):

- ``"model"`` (the full-band smoother on the vehicle calibrated from the record, :mod:`.smoother`),
  ``"calibrated"`` (the same, refusing a record it cannot calibrate from), ``"smoother"`` (the same
  smoother on the vehicle as told), ``"template"`` (the matched-filter step estimator,
  :mod:`.template`), ``"double-integration"`` (:mod:`.baseline`): the built-in estimators
  (:data:`METHODS`);
- ``"package.module:function"`` or ``"path/to/file.py:function"``: a Python callable
  ``function(record, params)`` (:class:`FunctionMethod`), imported where it runs (so a worker
  process, local or remote, imports it itself; a module is looked for on ``sys.path`` with the
  current folder in front, as ``python -m`` has it, for the import only; a file path is taken
  relative to the folder the bench was started in, and resolved before it is handed to a worker);
- a command line (:class:`CommandMethod`): any program, run once per record.

**A function** gets the record (:class:`maglevsim.records.Record`: ``t`` [s], ``channels``
``g1..g4`` [m], ``i1..i4`` [A], ``a1..a4`` [m/s^2] as deviations from the operating point,
``speed`` [m/s] per sample, ``start`` [m]) and the nominal vehicle (:class:`maglevsim.Parameters`,
SI); if it accepts a keyword ``run`` it also gets the run's metadata (the dict of ``run.json``
below). It returns either an :class:`~maglevsim.monitoring.Estimate`, or a dict with

- ``"joints"``: a pandas DataFrame (or a mapping column -> sequence) with columns ``rail``
  (``"left"``, ``"right"`` or ``"both"``: one on each rail), ``x`` [m] (the joint's start in the
  guideway coordinate of the front magnets), ``height`` [m] (positive widens the gap) and
  optionally ``height_std`` [m] (one standard deviation, >= 0); no rows when none were found;
- ``"profile"``: a DataFrame (or mapping) with ``x`` [m] (at least 4 rows, strictly increasing and
  evenly spaced, within 1e-3 of the step: the band scores filter on a uniform grid), ``left`` and
  ``right`` [m] (each rail's profile, relative: its mean is arbitrary) and optionally
  ``left_std``, ``right_std`` [m] (checked, >= 0; not scored);
- optionally ``"band"``: (shortest, longest) wavelength [m] the profile claims (default: two
  grid steps to the profile's length), ``"notes"`` (sequence of str) and ``"info"`` (a dict of
  JSON values, written to ``estimate.json``).

A pair ``(joints, profile)`` is the dict without the optional keys.

**A program** is the command split like a shell would (:func:`shlex.split`, no shell), run in
the bench's working folder with a fresh folder appended as its last argument, and named again by
the environment variable ``MAGLEVSIM_BENCH_DIR``. In the folder it finds

- ``record.csv``: the columns ``t`` [s], the record's channels (``g1..g4`` [m], ``i1..i4`` [A],
  ``a1..a4`` [m/s^2]) and ``speed`` [m/s], SI, numbers with 17 significant digits (a float reads
  back exactly);
- ``params.toml``: the nominal vehicle as a parameter file (``maglevsim params``'s keys), every
  value in its SI unit with 17 significant digits (``K_z = "-215000 N/m"``);
- ``run.json``: ``speed_mps`` (median), ``start_m``, ``samples``, ``sample_rate_hz``,
  ``channels`` (name -> unit), ``source`` (the record's name) and ``noise`` (what it was told of
  the record's white noise, SI: ``gap`` [m], ``current`` [A], ``acceleration`` [m/s^2],
  ``acceleration_drift`` [m/s^2/sqrt(s)]; ``null`` when not told), ``controller_rate_hz``
  (the vehicle's digital controller's rate; ``null`` when not told) and ``speed_tolerance``
  (the tachometer's scale error, one standard deviation, a fraction; ``null`` when not told);

and it writes there ``joints.csv`` and ``profile.csv`` with the columns of the dict above (a
header line, then comma-separated rows) and, optionally, ``estimate.json`` with ``band_m``
``[shortest, longest]`` and ``notes``. It has ``timeout`` seconds (default :data:`DEFAULT_TIMEOUT`).

A plug-in is held to the built-in methods' contract: a record without a speed is refused before
any of its code runs (imported or started), with the line the built-in methods give
(:class:`~maglevsim.errors.RecordError`). What comes back is checked and converted to an
:class:`~maglevsim.monitoring.Estimate` (:func:`check_estimator` runs the same checks on a
function, for its author); every fault (an import that fails, a name that is not callable, an
exception raised, ``sys.exit()`` called or ``KeyboardInterrupt`` raised by the function or its
module, a return of the wrong type, a missing or non-numeric column, a non-zero exit, a timeout,
a missing or unreadable file) raises :class:`PluginError`, one line naming the plug-in, and the
column or file. A Ctrl-C of the user (SIGINT) while a plug-in runs still interrupts, as
``KeyboardInterrupt``.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import inspect
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import shutil
import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from ..errors import MaglevError, RecordError
from ..parameters import PARAMETER_SPEC, Parameters
from ..records import Record
from .baseline import estimate_double_integration
from .results import Estimate, StepEstimate
from .smoother import SmootherOptions, estimate_smoother
from .template import estimate_template

__all__ = ["METHODS", "SMOOTHER_METHODS", "PluginError", "BuiltinMethod", "FunctionMethod", "CommandMethod",
           "resolve_method", "estimate", "check_estimator", "estimate_from_tables", "write_inputs", "read_outputs",
           "run_metadata", "DEFAULT_TIMEOUT", "BENCH_DIR_VARIABLE"]

#: The methods that are the full-band smoother: name -> its ``calibrate``
#: (:func:`~maglevsim.monitoring.estimate_smoother`).
SMOOTHER_METHODS = {"model": "auto", "smoother": "off", "calibrated": "on"}

#: The built-in estimators, by name: each a callable ``f(record, params)`` returning an Estimate
#: labelled with its name.
METHODS = {**{name: functools.partial(estimate_smoother, calibrate=mode) for name, mode in SMOOTHER_METHODS.items()},
           "template": estimate_template, "double-integration": estimate_double_integration}
#: Seconds a program may take per record, unless told otherwise.
DEFAULT_TIMEOUT = 600.0
#: The environment variable that names a program's folder.
BENCH_DIR_VARIABLE = "MAGLEVSIM_BENCH_DIR"
#: Relative tolerance on the evenness of a profile's grid.
PROFILE_UNIFORM = 1e-3


# pandas 3 reads floats back exactly by default; before, only with float_precision="round_trip"
_EXACT = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}


class PluginError(MaglevError, ValueError):
    """A plug-in estimator failed, or gave something the bench cannot score."""


# -- the methods -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BuiltinMethod:
    """One of :data:`METHODS`.

    Parameters
    ----------
    name : str
        A key of :data:`METHODS`.
    """

    name: str

    @property
    def label(self) -> str:
        """The method's name in tables and file names."""
        return self.name

    def __call__(self, record: Record, params: Parameters, run: Mapping | None = None) -> Estimate:
        """Estimate.

        Parameters
        ----------
        record : Record
            The onboard record.
        params : Parameters
            The nominal vehicle.
        run : dict, optional
            The run's metadata: the smoother's methods (``model``, ``smoother``, ``calibrated``)
            read its ``controller_rate_hz`` and ``speed_tolerance``; the others use none of it.

        Returns
        -------
        Estimate
        """
        if self.name in SMOOTHER_METHODS:
            run = run or {}
            told = {"controller_rate": run.get("controller_rate_hz") or None,
                    "speed_tolerance": run.get("speed_tolerance")}
            options = SmootherOptions(**{k: v for k, v in told.items() if v is not None})
            est = estimate_smoother(record, params, options=options, calibrate=SMOOTHER_METHODS[self.name])
        else:
            _require_moving(record, f"the method {self.name}")
            est = METHODS[self.name](record, params)
        return est if est.method == self.name else dataclasses.replace(est, method=self.name)


@dataclass(frozen=True)
class FunctionMethod:
    """A Python callable ``module:function`` or ``file.py:function`` (module docstring).

    Parameters
    ----------
    spec : str
        As given (the label).
    target : str
        The module's dotted name, or the file's absolute path.
    function : str
        The callable's name in it (dotted for an attribute of an attribute).
    """

    spec: str
    target: str
    function: str

    @property
    def label(self) -> str:
        """The method's name in tables and file names: the spec as given."""
        return self.spec

    def load(self):
        """The callable, imported.

        Returns
        -------
        callable

        Raises
        ------
        PluginError
            The module or file cannot be imported (its code raised, called ``sys.exit()`` or
            raised ``KeyboardInterrupt``), the name is missing or not callable.
        """
        where = f"plug-in {self.spec}"

        def fault(exc: BaseException) -> str:
            if isinstance(exc, PluginError):                # a file that is not there: said already
                return str(exc)
            if isinstance(exc, (SystemExit, KeyboardInterrupt)):
                return f"{where}: cannot import {self.target} (it {_exit_words(exc)})"
            return (f"{where}: cannot import {self.target} ({type(exc).__name__}: "
                    f"{str(exc).splitlines()[0] if str(exc) else ''})")

        module = _guarded(functools.partial(self._import, where), fault)
        obj = module
        for part in self.function.split("."):
            if not hasattr(obj, part):
                raise PluginError(f"{where}: {self.target} has no attribute {self.function!r}")
            obj = getattr(obj, part)
        if not callable(obj):
            raise PluginError(f"{where}: {self.function} is a {type(obj).__name__}, not a callable")
        return obj

    def _import(self, where: str):
        """The module or the file, imported; with a module's name, the current folder importable."""
        if not self.target.endswith(".py"):
            with _current_folder_importable():
                return importlib.import_module(self.target)
        path = Path(self.target)
        if not path.is_file():
            raise PluginError(f"{where}: {path}: no such file")
        name = f"maglevsim_plugin_{abs(hash(str(path))):x}"
        module = sys.modules.get(name)
        if module is None:
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[name]
                raise
        return module

    def __call__(self, record: Record, params: Parameters, run: Mapping | None = None) -> Estimate:
        """Import the callable, call it, check and convert what it returns.

        Parameters
        ----------
        record : Record
            The onboard record.
        params : Parameters
            The nominal vehicle.
        run : dict, optional
            The run's metadata (:func:`run_metadata`), passed as ``run=`` if the callable takes it.

        Returns
        -------
        Estimate

        Raises
        ------
        RecordError
            A record without a speed, as the built-in methods refuse it, before the plug-in is imported.
        PluginError
            The plug-in fails (:func:`check_estimator`).
        """
        _require_speed(record)
        return _call_checked(self.load(), record, params, run, where=f"plug-in {self.spec}", label=self.spec)


@dataclass(frozen=True)
class CommandMethod:
    """Any program (module docstring).

    Parameters
    ----------
    command : str
        The command line, as given (the label).
    timeout : float, [s]
        Per record.
    """

    command: str
    timeout: float = DEFAULT_TIMEOUT

    @property
    def label(self) -> str:
        """The method's name in tables and file names: the command as given."""
        return self.command

    def __call__(self, record: Record, params: Parameters, run: Mapping | None = None) -> Estimate:
        """Write the inputs into a fresh folder, run the program, read and check its outputs.

        Parameters
        ----------
        record : Record
            The onboard record.
        params : Parameters
            The nominal vehicle.
        run : dict, optional
            The run's metadata (default :func:`run_metadata` of the record).

        Returns
        -------
        Estimate

        Raises
        ------
        RecordError
            A record without a speed, as the built-in methods refuse it, before the program starts.
        PluginError
            The program fails, or leaves what cannot be scored (module docstring).
        """
        _require_speed(record)
        where = f"--method-command {self.command!r}"
        argv = shlex.split(self.command)
        folder = Path(tempfile.mkdtemp(prefix="maglevsim-bench-"))
        try:
            write_inputs(folder, record, params, run)
            env = {**os.environ, BENCH_DIR_VARIABLE: str(folder)}
            try:
                # a session of its own, so that a timeout ends the program and whatever it started
                proc = subprocess.Popen([*argv, str(folder)], env=env, stdin=subprocess.DEVNULL,
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
            except OSError as exc:
                raise PluginError(f"{where}: cannot start {argv[0]!r} ({exc.strerror or exc})") from None
            try:
                _, stderr = proc.communicate(timeout=self.timeout)
            except subprocess.TimeoutExpired:
                _end(proc)
                raise PluginError(f"{where}: no result within --method-timeout {self.timeout:g} s (killed)") from None
            except BaseException:
                _end(proc)
                raise
            if proc.returncode != 0:
                last = [ln for ln in stderr.decode("utf-8", "replace").splitlines() if ln.strip()]
                tail = f": {last[-1].strip()}" if last else ""
                raise PluginError(f"{where}: exit code {proc.returncode}{tail}")
            return read_outputs(folder, record, method=self.command, where=where)
        finally:
            shutil.rmtree(folder, ignore_errors=True)


def _end(proc: subprocess.Popen) -> None:
    """Kill a program's process group (it was started in a session of its own) and reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.communicate()


def resolve_method(spec: str | None = None, *, command: str | None = None,
                   timeout: float = DEFAULT_TIMEOUT) -> BuiltinMethod | FunctionMethod | CommandMethod:
    """The method a text names (module docstring).

    Parameters
    ----------
    spec : str, optional
        A key of :data:`METHODS`, ``"module:function"`` or ``"path/file.py:function"``.
    command : str, optional
        A command line instead (not both).
    timeout : float, [s]
        Of a command, per record (> 0).

    Returns
    -------
    BuiltinMethod, FunctionMethod or CommandMethod
        Picklable: a worker process runs it as it is.

    Raises
    ------
    PluginError
        Naming ``--method`` or ``--method-command`` and what was expected.
    """
    if command is not None:
        if spec is not None:
            raise PluginError("--method-command: give it or --method, not both")
        if not command.strip():
            raise PluginError("--method-command: expected a command line, got an empty one")
        try:
            shlex.split(command)
        except ValueError as exc:
            raise PluginError(f"--method-command: cannot split {command!r} ({exc})") from None
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0 \
                or not math.isfinite(timeout):
            raise PluginError(f"--method-timeout: expected a duration > 0, got {timeout!r}")
        return CommandMethod(command, float(timeout))
    spec = "model" if spec is None else spec
    if spec in METHODS:
        return BuiltinMethod(spec)
    target, colon, function = spec.rpartition(":")
    if not colon or not target or not function:
        raise PluginError(f"--method: expected {', '.join(METHODS)}, module:function or path/file.py:function, "
                          f"got {spec!r}")
    if target.endswith(".py"):
        path = Path(target).expanduser()
        if not path.is_file():
            raise PluginError(f"--method {spec}: {target}: no such file")
        target = str(path.resolve())
    elif not all(part.isidentifier() for part in target.split(".")):
        raise PluginError(f"--method {spec}: {target!r} is neither a module's dotted name nor a .py file")
    if not all(part.isidentifier() for part in function.split(".")):
        raise PluginError(f"--method {spec}: {function!r} is not a Python name")
    return FunctionMethod(spec, target, function)


def _call_checked(fn, record: Record, params: Parameters, run: Mapping | None, *, where: str, label: str) -> Estimate:
    """Call a plug-in function and check and convert what it returns (module docstring)."""
    kwargs = {}
    if _accepts_run(fn):
        kwargs["run"] = dict(run) if run is not None else run_metadata(record)

    def fault(exc: BaseException) -> str:
        if isinstance(exc, (SystemExit, KeyboardInterrupt)):
            return f"{where} {_exit_words(exc)}"
        if isinstance(exc, MaglevError):
            return f"{where}: {str(exc).splitlines()[0]}"
        return f"{where}: raised {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"

    out = _guarded(lambda: fn(record, params, **kwargs), fault)
    if isinstance(out, Estimate):
        return _checked_estimate(out, where)
    if isinstance(out, tuple) and len(out) == 2:
        out = {"joints": out[0], "profile": out[1]}
    if not isinstance(out, Mapping) or not {"joints", "profile"} <= set(out):
        raise PluginError(f"{where}: returned a {type(out).__name__}; expected an Estimate, a dict "
                          f"with 'joints' and 'profile' tables, or a pair (joints, profile)")
    return estimate_from_tables(out["joints"], out["profile"], record, method=label, band=out.get("band"),
                                notes=out.get("notes", ()), info=out.get("info"), where=where)


def _require_speed(record: Record) -> None:
    """A plug-in's record has a speed, as the built-in methods require (:func:`~.results.onboard`):
    refused with the same line before any of the plug-in's code runs."""
    record.require(speed=True)
    _require_moving(record, "a plug-in")


def _require_moving(record: Record, method: str) -> None:
    """Only the smoother's methods estimate a record whose vehicle stands still in places (in pieces,
    :mod:`.smoother.varying`); the others, and plug-ins, take a moving vehicle: refused in one line."""
    if record.speed is not None and np.any(record.speed <= 0):
        raise RecordError(f"{record.source or 'record'}: the speed is 0 in places (the vehicle standing); "
                          f"{method} takes a moving vehicle: use the method model")


def _exit_words(exc: BaseException) -> str:
    """What a plug-in did, for its one line: ``called sys.exit(3)``, ``raised KeyboardInterrupt``."""
    if isinstance(exc, SystemExit):
        return "called sys.exit()" if exc.code is None else f"called sys.exit({exc.code!r})"
    return f"raised {type(exc).__name__}"


def _guarded(call, fault):
    """``call()``, with whatever the plug-in's code raises made its :class:`PluginError`.

    An exception (``SystemExit`` and ``KeyboardInterrupt`` included: a plug-in that exits or
    interrupts itself has failed, it has not finished) becomes ``PluginError(fault(exc))``. A
    Ctrl-C of the user still interrupts: while the plug-in runs, SIGINT goes through a handler that
    notes it and then does what the handler in place does (Python's default raises
    KeyboardInterrupt), and once it has arrived the call's end (any exception, or a result after a
    plug-in swallowed the interruption) is a KeyboardInterrupt under Python's handler, and what the
    call raised (or returned) under a handler of the caller's own. A KeyboardInterrupt outside the main
    thread is the plug-in's own (Python delivers signals to the main thread only).

    Parameters
    ----------
    call : callable
        Runs the plug-in's code; its result returned.
    fault : callable
        ``fault(exc) -> str``, the one line of a plug-in's exception.
    """
    arrived = []
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.getsignal(signal.SIGINT)      # None: a handler not set from Python, left alone

        def noted(signum, frame):
            arrived.append(signum)
            if callable(previous):
                previous(signum, frame)
            elif previous == signal.SIG_DFL:
                raise KeyboardInterrupt

        try:
            if previous is not None:
                signal.signal(signal.SIGINT, noted)
        except ValueError:                          # not the main interpreter
            previous = None
    interrupts = previous is signal.default_int_handler or previous == signal.SIG_DFL
    try:
        try:
            out = call()
        except BaseException as exc:
            if arrived:
                if interrupts and not isinstance(exc, KeyboardInterrupt):
                    raise KeyboardInterrupt from None   # the plug-in made the user's Ctrl-C something else
                raise
            if not isinstance(exc, (Exception, SystemExit, KeyboardInterrupt)):
                raise                               # GeneratorExit and the like: not a plug-in's fault
            raise PluginError(fault(exc)) from None
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if arrived and interrupts:
        raise KeyboardInterrupt                     # the plug-in swallowed the user's Ctrl-C
    return out


@contextlib.contextmanager
def _current_folder_importable():
    """The current folder first on ``sys.path`` while a ``module:function`` is imported, as
    ``python -m`` has it, unless it is on the path already; taken off again after the import."""
    try:
        cwd = os.getcwd()
    except OSError:                                 # a folder since removed
        cwd = None
    if cwd is None or any(os.path.abspath(entry or os.curdir) == cwd for entry in sys.path
                          if isinstance(entry, str)):
        yield
        return
    sys.path.insert(0, cwd)
    importlib.invalidate_caches()                   # a module written since the folder was last listed
    try:
        yield
    finally:
        try:
            sys.path.remove(cwd)
        except ValueError:
            pass


def _accepts_run(fn) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return "run" in sig.parameters or any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


# -- what a method is given ---------------------------------------------------------------------------------
def run_metadata(record: Record, noise: Mapping[str, float] | None = None, controller_rate: float | None = None,
                 speed_tolerance: float | None = None) -> dict:
    """The run's metadata a plug-in is told (``run.json``, module docstring).

    Parameters
    ----------
    record : Record
        With a speed.
    noise : dict, optional
        White noise RMS per channel group, SI (``gap`` [m], ``current`` [A], ``acceleration``
        [m/s^2], ``acceleration_drift`` [m/s^2/sqrt(s)]); None: not told.
    controller_rate : float, [Hz], optional
        The vehicle's digital controller's rate (``controller_rate_hz``); None: not told (a
        continuous controller, or unknown).
    speed_tolerance : float, [1], optional
        The tachometer's scale error, one standard deviation (``speed_tolerance``); None: not told.

    Returns
    -------
    dict
    """
    speed = record.speed
    return {"speed_mps": float(np.median(speed)) if speed is not None else None, "start_m": float(record.start),
            "samples": int(record.t.size), "sample_rate_hz": 1.0 / record.dt,
            "channels": {n: u for n, u in record.units.items() if n not in ("t",)}, "source": record.source,
            "noise": None if noise is None else {k: float(v) for k, v in noise.items()},
            "controller_rate_hz": None if controller_rate is None else float(controller_rate),
            "speed_tolerance": None if speed_tolerance is None else float(speed_tolerance)}


def write_inputs(folder: str | os.PathLike, record: Record, params: Parameters, run: Mapping | None = None) -> None:
    """``record.csv``, ``params.toml`` and ``run.json`` in ``folder`` (module docstring).

    Parameters
    ----------
    folder : path
        An existing folder.
    record : Record
        With a speed.
    params : Parameters
        The nominal vehicle.
    run : dict, optional
        The metadata (default :func:`run_metadata` of the record, noise not told).
    """
    folder = Path(folder)
    names = ["t", *record.names, "speed"]
    speed = record.speed if record.speed is not None else np.full(record.t.shape, np.nan)
    table = np.column_stack([record.t, *(record.channels[n] for n in record.names), speed])
    np.savetxt(folder / "record.csv", table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    lines = ["# the nominal vehicle, every value in its SI unit (maglevsim parameter file)"]
    for key, (kind, unit, _) in PARAMETER_SPEC.items():
        si = {"mm": "m", "N/mm": "N/m", "ms": "s", "V/V": "", "V*s/V": "s"}.get(unit, unit)
        value = repr(float(getattr(params, key)))
        lines.append(f'{key} = "{value} {si}"' if si else f'{key} = "{value}"')
    (folder / "params.toml").write_text("\n".join(lines) + "\n", encoding="utf-8")
    meta = dict(run) if run is not None else run_metadata(record)
    (folder / "run.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")


# -- what a method gives back -------------------------------------------------------------------------------
def read_outputs(folder: str | os.PathLike, record: Record, *, method: str, where: str) -> Estimate:
    """The :class:`Estimate` a program left in ``folder`` (``joints.csv``, ``profile.csv``,
    optionally ``estimate.json``).

    Parameters
    ----------
    folder : path
    record : Record
        The record it was given (for the joints' times).
    method : str
        The method's label.
    where : str
        The plug-in, for messages.

    Returns
    -------
    Estimate
    """
    folder = Path(folder)
    tables = {}
    for name in ("joints.csv", "profile.csv"):
        path = folder / name
        if not path.is_file():
            raise PluginError(f"{where}: wrote no {name}")
        try:
            tables[name] = pd.read_csv(path, skipinitialspace=True, **_EXACT)
        except pd.errors.EmptyDataError:
            raise PluginError(f"{where}: {name}: empty file; expected a header line") from None
        except (ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
            raise PluginError(f"{where}: {name}: not a CSV table ({str(exc).splitlines()[0]})") from None
    band, notes = None, ()
    meta_path = folder / "estimate.json"
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise PluginError(f"{where}: estimate.json: not JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise PluginError(f"{where}: estimate.json: expected an object with band_m and notes")
        band, notes = meta.get("band_m"), meta.get("notes", ())
    return estimate_from_tables(tables["joints.csv"], tables["profile.csv"], record, method=method, band=band,
                                notes=notes, where=where, files=("joints.csv", "profile.csv", "estimate.json"))


def _column(df: pd.DataFrame, col: str, where: str, table: str, *, required: bool = True) -> np.ndarray | None:
    if col not in df.columns:
        if not required:
            return None
        raise PluginError(f"{where}: {table}: missing column {col!r} (has {', '.join(map(str, df.columns)) or 'none'})")
    try:
        v = pd.to_numeric(df[col], errors="raise").to_numpy(dtype=float)
    except (ValueError, TypeError):
        raise PluginError(f"{where}: {table}: column {col!r}: expected numbers") from None
    if not np.all(np.isfinite(v)):
        raise PluginError(f"{where}: {table}: column {col!r}: expected finite numbers (found NaN or infinity)")
    return v


def _table(obj, where: str, table: str) -> pd.DataFrame:
    if isinstance(obj, pd.DataFrame):
        return obj
    if isinstance(obj, Mapping):
        try:
            return pd.DataFrame({k: np.atleast_1d(np.asarray(v)) for k, v in obj.items()})
        except ValueError as exc:
            raise PluginError(f"{where}: {table}: columns of different lengths ({exc})") from None
    raise PluginError(f"{where}: {table}: expected a pandas DataFrame or a mapping column -> values, "
                      f"got a {type(obj).__name__}")


def estimate_from_tables(joints, profile, record: Record, *, method: str, band=None, notes=(), info=None,
                         where: str = "", files: tuple[str, str, str] = ("joints", "profile", "band")) -> Estimate:
    """Check a plug-in's joints and profile tables (module docstring) and make an Estimate.

    Parameters
    ----------
    joints : DataFrame or mapping column -> sequence
        ``rail, x, height[, height_std]`` (SI).
    profile : DataFrame or mapping column -> sequence
        ``x, left, right[, left_std, right_std]`` (SI).
    record : Record
        The record estimated (the joints' times from its positions).
    method : str
        The method's label.
    band : (float, float), [m], optional
        Shortest and longest wavelength of the profile; default two grid steps to its length.
    notes : sequence of str
    info : dict, optional
        JSON values for ``estimate.json``.
    where : str
        The plug-in, for messages.
    files : (str, str, str)
        How messages name the joints, the profile and the band.

    Returns
    -------
    Estimate
    """
    tj, tp, tb = files
    j = _table(joints, where, tj)
    p = _table(profile, where, tp)
    x = _column(j, "x", where, tj)
    height = _column(j, "height", where, tj)
    std = _column(j, "height_std", where, tj, required=False) if len(j) else None
    if "rail" not in j.columns:
        raise PluginError(f"{where}: {tj}: missing column 'rail' (has {', '.join(map(str, j.columns)) or 'none'})")
    rails = j["rail"].astype(str).str.strip().to_numpy() if len(j) else np.array([], dtype=str)
    bad = sorted(set(rails) - {"left", "right", "both"})
    if bad:
        raise PluginError(f"{where}: {tj}: column 'rail': expected left, right or both, got {bad[0]!r}")
    if std is not None and np.any(std < 0):
        raise PluginError(f"{where}: {tj}: column 'height_std': expected values >= 0")
    std = np.full(x.shape, math.nan) if std is None else std
    px = _column(p, "x", where, tp)
    prof = np.column_stack([_column(p, c, where, tp) for c in ("left", "right")])
    for c in ("left_std", "right_std"):
        s = _column(p, c, where, tp, required=False)
        if s is not None and np.any(s < 0):
            raise PluginError(f"{where}: {tp}: column {c!r}: expected values >= 0")
    if px.size < 4:
        raise PluginError(f"{where}: {tp}: expected at least 4 rows (a profile), got {px.size}")
    step = np.diff(px)
    if np.any(step <= 0):
        raise PluginError(f"{where}: {tp}: column 'x': expected strictly increasing positions")
    dx = (px[-1] - px[0]) / (px.size - 1)
    if np.max(np.abs(step - dx)) > PROFILE_UNIFORM * dx:
        raise PluginError(f"{where}: {tp}: column 'x': expected evenly spaced positions (a uniform grid, within "
                          f"{PROFILE_UNIFORM:g} of the step)")
    if band is None:
        band = (2.0 * dx, float(px[-1] - px[0]))
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise PluginError(f"{where}: {tb}: expected (shortest, longest) wavelengths in m, got {band!r}") from None
    if not (0 < lo < hi):
        raise PluginError(f"{where}: {tb}: expected 0 < shortest < longest, got ({lo!r}, {hi!r})")
    if isinstance(notes, str) or not all(isinstance(n, str) for n in notes):
        raise PluginError(f"{where}: notes: expected a list of texts")
    if info is not None and not isinstance(info, Mapping):
        raise PluginError(f"{where}: info: expected a dict")
    x_front = record.x_front() if record.speed is not None else None
    steps = []
    for r, xi, hi_, si in zip(rails, x, height, std):
        t = float(np.interp(xi, x_front, record.t)) if x_front is not None else math.nan
        for rail in (("left", "right") if r == "both" else (r,)):
            steps.append(StepEstimate(rail, float(xi), float(hi_), float(si), t))
    steps.sort(key=lambda s: (s.rail, s.x))
    return Estimate(method, tuple(steps), px, prof, (lo, hi), tuple(notes), tuple(record.names), dict(info or {}))


def _checked_estimate(est: Estimate, where: str) -> Estimate:
    """An Estimate a plug-in made, checked like the tables are."""
    x = np.asarray(est.x, dtype=float)
    prof = np.asarray(est.profile, dtype=float)
    if prof.shape != (x.size, 2):
        raise PluginError(f"{where}: Estimate.profile: expected shape ({x.size}, 2) like x, got {prof.shape}")
    joints = {"rail": [s.rail for s in est.joints], "x": [s.x for s in est.joints],
              "height": [s.height for s in est.joints], "height_std": [s.height_std for s in est.joints]}
    j = pd.DataFrame(joints)
    if len(j) and not np.all(np.isfinite(j["height_std"].to_numpy(dtype=float))):
        j = j.drop(columns="height_std")
    checked_x = _column(pd.DataFrame({"x": x}), "x", where, "Estimate.x")
    if checked_x.size < 2 or np.any(np.diff(checked_x) <= 0):
        raise PluginError(f"{where}: Estimate.x: expected at least 2 strictly increasing positions")
    _column(pd.DataFrame({"left": prof[:, 0], "right": prof[:, 1]}), "left", where, "Estimate.profile")
    _column(pd.DataFrame({"left": prof[:, 0], "right": prof[:, 1]}), "right", where, "Estimate.profile")
    _column(j, "x", where, "Estimate.joints") if len(j) else None
    _column(j, "height", where, "Estimate.joints") if len(j) else None
    bad = sorted(set(j["rail"]) - {"left", "right"}) if len(j) else []
    if bad:
        raise PluginError(f"{where}: Estimate.joints: rail: expected left or right, got {bad[0]!r}")
    return est


# -- the one entry point, and the check of a plug-in ---------------------------------------------------------
def estimate(record: Record, params: Parameters | None = None, method="model", options=None) -> Estimate:
    """Joints and rail profiles from an onboard record, by any method.

    Parameters
    ----------
    record : Record
        The onboard record (:func:`maglevsim.records.load_record`): its channels, speed and start.
    params : Parameters, optional
        The vehicle told (default Table 1).
    method : str or callable
        A key of :data:`METHODS` (default ``"model"``, the full-band smoother on the vehicle
        calibrated from the record), ``"module:function"`` or ``"path/file.py:function"``
        (:func:`resolve_method`), or a plug-in function itself (module docstring).
    options : SmootherOptions, mapping or None
        The method's settings: for ``model``, ``calibrated`` and ``smoother``, a
        :class:`~maglevsim.monitoring.SmootherOptions` or a mapping it is read from (with units);
        for ``template`` and ``double-integration``, a mapping of keywords of
        :func:`~maglevsim.monitoring.estimate_template` or
        :func:`~maglevsim.monitoring.estimate_double_integration`; for a plug-in, the run's
        metadata it is told (``run``, default :func:`run_metadata` of the record).

    Returns
    -------
    Estimate
        Its ``method`` the method's name (a plug-in's: as given).

    Raises
    ------
    PluginError
        A method that is not known, or a plug-in that fails or gives what cannot be scored.
    RecordError
        A record the method cannot estimate from.

    Examples
    --------
    A 1 mm step in the left rail at 15 m, crossed at 15 m/s (2 s at 2 kHz, simulated with noise),
    estimated by the matched filter (the default method ``model`` also calibrates the vehicle from
    the record, and takes longer):

    >>> import maglevsim as ms
    >>> from maglevsim.records import Record
    >>> sc = ms.Scenario.from_text('''
    ... [run]
    ... duration = "2 s"
    ... sample_rate = "2 kHz"
    ... speed = "15 m/s"
    ... [[guideway.joint]]
    ... rail = "left"
    ... position = "15 m"
    ... height = "1 mm"
    ... [noise]
    ... gap = "1 um"
    ... current = "5 mA"
    ... acceleration = "0.01 m/s^2"
    ... seed = 1
    ... ''')
    >>> run = ms.run_scenario(sc)
    >>> m = run.measured
    >>> record = Record(m.t, {n.removesuffix("_meas"): m[n] for n in m.outputs}, speed="15 m/s")
    >>> est = ms.monitoring.estimate(record, method="template")
    >>> est.method
    'template'
    >>> for j in est.joints:
    ...     print(f"{j.rail} {j.x:.3f} m {j.height * 1e3:.3f} mm")
    left 15.000 m 0.989 mm
    right 15.469 m -0.001 mm
    """
    p = params or Parameters.paper()
    if callable(method):
        name = getattr(method, "__qualname__", type(method).__name__)
        _require_speed(record)
        return _call_checked(method, record, p, options, where=f"plug-in {name}", label=name)
    m = resolve_method(method)
    if isinstance(m, BuiltinMethod):
        if m.name in SMOOTHER_METHODS:
            est = estimate_smoother(record, p, options=options, calibrate=SMOOTHER_METHODS[m.name])
        else:
            if options is not None and not isinstance(options, Mapping):
                raise PluginError(f"options: the method {m.name} takes a mapping of keywords, got a "
                                  f"{type(options).__name__}")
            _require_moving(record, f"the method {m.name}")
            est = METHODS[m.name](record, p, **dict(options or {}))
        return est if est.method == m.name else dataclasses.replace(est, method=m.name)
    return m(record, p, options)


def example_record(seed: int = 0) -> Record:
    """A short onboard record to try an estimator on: 3 s of the linear model (Table 1) at 20 m/s,
    logged at 2 kHz from a simulation 8 times finer, every channel (``g1..g4``, ``i1..i4``,
    ``a1..a4``) with white noise of 2 um, 20 mA and 0.02 m/s^2, and a 0.5 mm joint on the left
    rail at 20 m and a -0.3 mm one on the right at 35 m (eq. 19, 20 mm long).

    Parameters
    ----------
    seed : int
        Of the noise's generator.

    Returns
    -------
    Record
    """
    from ..inputs import cosine_step
    from ..loop import closed_loop
    from ..simulation import simulate

    p = Parameters.paper()
    fine, step, v = 16000.0, 8, 20.0
    t = np.arange(int(3.0 * fine) + 1) / fine
    x = v * t
    h = np.zeros((t.size, 4))
    for k, (x0, height, lag) in enumerate(((20.0, 5e-4, 0.0), (20.0, 5e-4, p.l_v), (35.0, -3e-4, 0.0),
                                           (35.0, -3e-4, p.l_v))):
        h[:, k] = cosine_step(x - lag - x0, height, 0.02)
    names = [f"{q}{k}" for q in "gia" for k in range(1, 5)]
    res = simulate(closed_loop(p), t, h, outputs=names)
    rng = np.random.default_rng(seed)
    noise = {"g": 2e-6, "i": 0.02, "a": 0.02}
    channels = {n: res[n][::step] + rng.normal(0.0, noise[n[0]], t[::step].size) for n in names}
    return Record(t[::step], channels, v, 0.0, "example")


def check_estimator(function, record: Record | None = None, params: Parameters | None = None, *,
                    run: Mapping | None = None) -> Estimate:
    """Run a plug-in estimator once and check it as the bench does (module docstring).

    The checks every bench run makes of a function: the record has a speed (refused before the
    function is imported, with the built-in methods' line), it imports (for a ``"module:function"``,
    the current folder importable, or a ``"file.py:function"``), is callable, takes
    ``(record, params)`` (and ``run=`` if it says so), runs without raising, calling ``sys.exit()``
    or raising ``KeyboardInterrupt``, and returns an :class:`Estimate`, a dict of ``joints`` and ``profile``
    tables or a pair of them whose columns, values and grid the scores can use.

    Parameters
    ----------
    function : callable or str
        The estimator, or its ``"module:function"`` / ``"path/file.py:function"``.
    record : Record, optional
        What to run it on (default :func:`example_record`).
    params : Parameters, optional
        The vehicle told (default Table 1).
    run : mapping, optional
        The run's metadata it is told (default :func:`run_metadata` of the record).

    Returns
    -------
    Estimate
        What the bench makes of its result.

    Raises
    ------
    RecordError
        A record without a speed.
    PluginError
        One line naming the fault: the import, the name, the signature, an exception it raised
        (``plug-in SPEC raised KeyboardInterrupt``), an exit (``plug-in SPEC called sys.exit(3)``),
        the type it returned, a missing or non-numeric column, a profile grid that is not uniform,
        a band that is not ``0 < shortest < longest``.
    """
    if record is not None:
        _require_speed(record)
    if isinstance(function, str):
        m = resolve_method(function)
        if not isinstance(m, FunctionMethod):
            raise PluginError(f"check_estimator: {function!r} is a built-in method; expected a plug-in")
        fn, where, label = m.load(), f"plug-in {m.spec}", m.spec
    else:
        name = getattr(function, "__qualname__", type(function).__name__)
        fn, where, label = function, f"plug-in {name}", name
        if not callable(fn):
            raise PluginError(f"{where}: a {type(fn).__name__}, not a callable")
    record = example_record() if record is None else record
    params = params or Parameters.paper()
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        sig = None
    if sig is not None:
        try:
            sig.bind(record, params, **({"run": {}} if _accepts_run(fn) else {}))
        except TypeError as exc:
            raise PluginError(f"{where}: cannot be called as function(record, params) ({exc})") from None
    return _call_checked(fn, record, params, run, where=where, label=label)
