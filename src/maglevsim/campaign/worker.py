"""What a worker does: draw scenario ``i``, simulate it with noise, and hand back its tables.

A worker gets a :class:`Job` (everything it needs, no file of the user's: the base scenario as a
mapping, the files it reads as bytes) and a batch of indices, and returns one :class:`Outcome`
per index. It writes nothing: the parent process is the dataset's only writer. It compresses the
columns as the dataset stores them (:func:`encode_outcome`), so that the writer only stores their
chunks and the compression runs on every worker at once.

The simulation is :func:`maglevsim.run_scenario`'s, made cheap for many short runs: the closed
loop and its exact discretization (:class:`maglevsim.simulation.Stepper`) are kept per parameter
set, step and output selection, only the channels the logger needs (``c``, ``i``, ``a``) and the
requested clean outputs are computed, in one single-threaded pass, and BLAS runs on one thread
(the parallelism is across scenarios).

What a scenario keeps is sized to what its record needs (:func:`stored_tables`): each measured
channel as float32 when float32's rounding, at most ``2^-24`` of the channel's largest value, is
below :data:`FLOAT32_MARGIN` of its noise RMS (white noise and quantization, ``sqrt(s^2 + q^2 /
12)``), and the truth's heights ``h1..h4`` (``hs1..hs4``) as float32 when their rounding is below
:data:`FLOAT32_MARGIN` of the gap sensors' noise RMS (the finest height the record resolves);
times, positions, speeds and clean outputs float64. The truth and the clean outputs are at the
simulation's rate, or with ``[campaign] truth_rate = "logging"`` at the logging rate (every
``M``-th simulation sample when the simulation's rate is ``M`` times the logging rate; the
simulation's rate otherwise). The scores interpolate the truth at the estimate's positions
(:mod:`~maglevsim.campaign.scoring`): a truth at the logging rate scores the short wavelengths
against a coarser truth.
"""

from __future__ import annotations

import atexit
import copy
import dataclasses
import functools
import multiprocessing.util
import os
import shutil
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from .._threads import one_blas_thread
import tomli_w

from ..errors import MaglevError, RangeWarning
from ..io.files import OutputWarning
from ..io.h5table import LEVEL, EncodedColumn, encode_column
from ..loop import closed_loop
from ..motion import CornerInputs, SpeedTable
from ..noise import measure
from ..simulation import Result
from ..scenario import Scenario, path_joints
from ..scenario.run import limits_active, truth_setup
from ..simulation import Stepper
from .._timebase import check_time
from .draws import derived_seeds, draw_value, scenario_streams

__all__ = ["Job", "Table", "Outcome", "job_from_campaign", "run_batch", "run_one", "simulate_scenario", "draw",
           "stored_tables", "truth_stride", "encode_outcome", "FLOAT32_MARGIN"]

_LOGGED = tuple(f"{p}{k}" for p in "cia" for k in range(1, 5))


@dataclass(frozen=True, eq=False)
class Job:
    """A campaign as the workers need it (picklable, self-contained).

    Parameters
    ----------
    mapping : dict
        The base scenario's TOML mapping, vehicle parameters inline.
    base_dir : str
        Folder of the base scenario (where its files are, on the machine that started the run).
    where : str
        The base scenario's name, in messages.
    files : dict str -> bytes
        Files the base reads, by the name it gives them; written out on a worker that cannot
        read them in ``base_dir``.
    seed : int
    vary : tuple of (path, distribution)
    seed_paths : tuple of str
    clean : tuple of str
    digest : str
        Identifies the job (the worker keeps its base scenario by it).
    truth_rate : {"simulation", "logging"}
        The rate of the stored truth and clean outputs (:func:`stored_tables`).
    """

    mapping: dict
    base_dir: str
    where: str
    files: dict
    seed: int
    vary: tuple
    seed_paths: tuple[str, ...]
    clean: tuple[str, ...]
    digest: str
    truth_rate: str = "simulation"


@dataclass(frozen=True, eq=False)
class Table:
    """Named 1-D columns with units (one HDF5 group: a dataset per column).

    Parameters
    ----------
    names : tuple of str
        Column names, in order.
    columns : tuple of ndarray, each shape (n_rows,), or EncodedColumn
        An :class:`~maglevsim.io.h5table.EncodedColumn` is a numeric column compressed as the
        dataset stores it (:func:`encode_outcome`).
    units : tuple of str
        Each column's unit (``""`` for none).
    """

    names: tuple[str, ...]
    columns: tuple[np.ndarray, ...]
    units: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class Outcome:
    """One scenario's result.

    Parameters
    ----------
    index : int
    status : {"ok", "failed"}
    reason : str
        Why it failed (one line), or ``""``.
    drawn : dict path -> float or str
        The ``[vary]`` values (magnitudes in each entry's unit, or the option's text).
    seeds : dict path -> int
        The derived seeds.
    scenario : str
        The scenario as simulated, TOML (``""`` if the draw did not make a valid scenario).
    tables : dict name -> Table
        ``measured``, ``truth``, ``joints`` (and ``clean``); empty for a failed scenario.
    timings : dict stage -> seconds
        CPU time of the worker's stages (not stored): ``scenario`` (draw, build, check),
        ``inputs``, ``loop`` (closed loop and stepper), ``simulate``, ``noise``, ``pack``, and
        ``compress`` (:func:`encode_outcome`).
    attributes : dict name -> str or float
        Stored as attributes of the scenario's ``truth`` group: ``truth_model`` (the model that
        simulated it), ``m`` and ``design_mass`` [kg] (the vehicle and its magnets' design point).
    warnings : tuple of (str, str)
        The warnings the scenario raised, each once: its category's name and its message. A
        worker process's own warnings would reach nobody's terminal (or reach it raw); the
        process running the campaign raises them again (:func:`reraise`).
    """

    index: int
    status: str
    reason: str
    drawn: dict
    seeds: dict
    scenario: str
    tables: dict
    timings: dict = field(default_factory=dict)
    attributes: dict = field(default_factory=dict)
    warnings: tuple = ()


# -- the draws --------------------------------------------------------------------------------------
def draw(job: Job, index: int) -> tuple[dict, dict, dict]:
    """Scenario ``index``'s changes to the base (path -> value as in a file), its recorded
    ``[vary]`` values, and its derived seeds.

    Parameters
    ----------
    job : Job
    index : int
        The scenario's index in the campaign, from 0.

    Returns
    -------
    changes : dict
        Dotted path -> value as written in a scenario file.
    drawn : dict
        ``[vary]`` path -> magnitude in its unit, or the option's text.
    seeds : dict
        Seed path -> derived seed.
    """
    rng, seed_rng = scenario_streams(job.seed, index)
    changes, drawn = {}, {}
    for path, dist in job.vary:
        changes[path], drawn[path] = draw_value(dist, rng)
    seeds = derived_seeds(seed_rng, job.seed_paths)
    changes.update(seeds)
    return changes, drawn, seeds


# -- the simulation -----------------------------------------------------------------------------------
@functools.lru_cache(maxsize=32)
def _system(params, separate: bool, dt: float, outputs: tuple[str, ...]):
    """The closed loop's ``A``, ``B`` and its stepper for one parameter set, step and outputs."""
    sys = closed_loop(params, separate_sensor_input=separate)
    return sys.A, sys.B, Stepper.build(sys, dt, "foh", outputs)


_SCRATCH = threading.local()


def _work(size: int) -> np.ndarray:
    """Scratch memory for the stepper, kept per thread (a fresh 6 MB array per run costs its page faults)."""
    work = getattr(_SCRATCH, "work", None)
    if work is None or work.size < size:
        work = _SCRATCH.work = np.empty(size)
    return work


def _speed(scenario: Scenario, t: np.ndarray) -> np.ndarray:
    v = scenario.motion.speed
    return v.speed(t) if isinstance(v, SpeedTable) else np.full(t.shape, float(v))


def simulate_scenario(scenario: Scenario, clean: tuple[str, ...] = (), timings: dict | None = None, *,
                      model: str | None = None, truth_rate: str | None = None) -> dict:
    """The tables of one scenario with noise: ``measured``, ``truth``, ``joints`` (and ``clean``).

    The same signals as :func:`maglevsim.run_scenario` (the scenario's truth model,
    :func:`maglevsim.scenario.run.truth_setup`, from the steady state of the inputs at ``t = 0``;
    the noise of ``scenario.noise``). The linear model without limits is the closed loop, exact
    for the first-order hold, by a cached stepper (contact is not watched); the others are
    :func:`maglevsim.fidelity.simulate_model`'s compiled stepping with the scenario's settings,
    from the model's equilibrium at the first input sample; a run that stops at a contact keeps
    its record and truth up to it.

    Parameters
    ----------
    scenario : Scenario
    clean : tuple of str
        Clean outputs to store too (:data:`maglevsim.OUTPUTS`).
    timings : dict, optional
        Filled with the CPU seconds of the stages (``inputs``, ``loop``, ``simulate``, ``noise``,
        ``pack``).
    model : {"linear", "sampled", "nonlinear", "sampled-nonlinear"}, optional
        Overrides the scenario's ``[model] kind``.

    Parameters
    ----------
    scenario : Scenario
    clean : tuple of str
        Output names (``g1``, ...) to store noise-free as the ``clean`` table; none when empty.
    timings : dict or None
        When given, CPU seconds of the stages are added to it (``inputs``, ``loop``,
        ``simulate``, ``noise``, ``pack``).
    model : str
        ``"linear"``, or a model name of :func:`maglevsim.fidelity.simulate_model`.
    truth_rate : {"simulation", "logging"} or None
        None: every table as simulated (float64, the truth at the simulation's rate); else the
        tables as a campaign stores them (:func:`stored_tables`).

    Returns
    -------
    dict name -> Table
        ``measured``: ``t`` [s] at the logging rate and ``g1_meas..a4_meas`` (SI);
        ``truth``: ``t``, ``h1..h4`` [m] (``hs1..hs4`` when the sensors see other points),
        ``x_front`` [m], ``speed`` [m/s]; ``joints``: ``rail``, ``x``, ``height``, ``length`` [m];
        ``clean``: ``t`` and the outputs ``clean``.
    """
    clock = time.thread_time              # CPU time of this thread: stages of a loaded machine still add up
    t0 = clock()
    inputs = scenario.inputs()
    t1 = clock()
    t, dt = check_time(inputs.t, uniform=True)
    outputs = tuple(dict.fromkeys(_LOGGED + tuple(clean)))
    kind, params, opt = truth_setup(scenario, model)
    if kind == "linear" and not limits_active(opt):
        A, B, stepper = _system(params, inputs.separate, dt, outputs)
        u = np.hstack([inputs.h, inputs.hs]) if inputs.separate else inputs.h
        if not np.all(np.isfinite(u)):
            raise MaglevError(f"{scenario.where}: the guideway gives non-finite inputs")
        x0 = np.linalg.solve(A, -B @ u[0]) if np.any(u[0] != 0) else None
        t2 = clock()
        y, _ = stepper.advance(stepper.initial(x0), u, work=_work(stepper.work_size(u.shape[0])))
        result = Result(t, y, outputs, stepper.units)
    else:
        from ..fidelity import simulate_model

        t2 = clock()
        result = simulate_model(kind, params, t, inputs.h, inputs.hs if inputs.separate else None,
                                options=opt, outputs=outputs, initial="steady")
        y = result.y
        if result.t.size < t.size:                  # stopped at a contact: the truth to the same end
            m = result.t.size
            t = t[:m]
            inputs = CornerInputs(inputs.t[:m], inputs.x_front[:m], inputs.h[:m], inputs.hs[:m])
    t3 = clock()
    meas = measure(result, inputs.hs, scenario.noise, speed=_speed(scenario, inputs.t))
    t4 = clock()
    joints = path_joints(scenario, inputs)
    tables = {
        "measured": Table(("t",) + meas.outputs, (meas.t,) + tuple(np.ascontiguousarray(meas.y.T)),
                          ("s",) + tuple(meas.units[k] for k in meas.outputs)),
        "truth": _truth(scenario, inputs),
        "joints": Table(("rail", "x", "height", "length"),
                        (np.array([j.rail for j in joints], dtype="S5"), np.array([j.position for j in joints]),
                         np.array([j.height for j in joints]), np.array([j.length for j in joints])),
                        ("", "m", "m", "m")),
    }
    if clean:
        k = [outputs.index(name) for name in clean]
        tables["clean"] = Table(("t",) + tuple(clean), (t,) + tuple(np.ascontiguousarray(y[:, k].T)),
                                ("s",) + tuple(result.units[name] for name in clean))
    if truth_rate is not None:
        tables = stored_tables(tables, scenario, truth_rate)
    if timings is not None:
        timings.update(inputs=t1 - t0, loop=t2 - t1, simulate=t3 - t2, noise=t4 - t3, pack=clock() - t4)
    return tables


#: A measured channel (a truth height) is stored as float32 when float32's rounding (at most ``2^-24``
#: of its largest value) is below this fraction of its noise RMS (the gap sensors' noise RMS).
FLOAT32_MARGIN = 1e-3


def _noise_rms(scenario: Scenario, name: str) -> float:
    """The RMS of the noise of measured channel ``name`` [its unit]: white noise and quantization."""
    noise = scenario.noise
    if name == "speed_meas":
        return noise.logger.speed_noise or 0.0
    group = {"g": "gap", "i": "current", "a": "acceleration"}.get(name[:1])
    if group is None:
        return 0.0
    step = noise.quantization.get(group, 0.0)
    return float(np.hypot(getattr(noise, group), step / np.sqrt(12.0)))


def truth_stride(scenario: Scenario, truth_rate: str) -> int:
    """Every how many simulation samples the stored truth keeps one.

    ``M`` when ``truth_rate`` is ``"logging"`` and the simulation's rate is ``M`` times the
    scenario's logging rate (the logging instants are then simulation samples); else 1.

    Parameters
    ----------
    scenario : Scenario
    truth_rate : {"simulation", "logging"}

    Returns
    -------
    int, >= 1
    """
    rate = scenario.noise.logging_rate if scenario.noise is not None else None
    if truth_rate != "logging" or rate is None:
        return 1
    ratio = scenario.sample_rate / rate
    m = round(ratio)
    return m if m >= 1 and abs(ratio - m) <= 1e-9 * ratio else 1


def stored_tables(tables: dict, scenario: Scenario, truth_rate: str = "simulation") -> dict:
    """The tables of :func:`simulate_scenario` as a campaign stores them (module docstring).

    Parameters
    ----------
    tables : dict name -> Table
        ``measured``, ``truth``, ``joints`` (and ``clean``), float64, the truth at the
        simulation's rate.
    scenario : Scenario
        The scenario simulated (its noise and logging rate).
    truth_rate : {"simulation", "logging"}

    Returns
    -------
    dict name -> Table
        ``truth`` and ``clean`` every :func:`truth_stride` samples; measured channels and the
        truth's heights float32 where :data:`FLOAT32_MARGIN` allows.
    """
    out = dict(tables)
    m = truth_stride(scenario, truth_rate)
    if m > 1:
        for name in ("truth", "clean"):
            if name in out:
                t = out[name]
                out[name] = Table(t.names, tuple(np.ascontiguousarray(c[::m]) for c in t.columns), t.units)
    meas = out["measured"]
    cols = []
    for name, c in zip(meas.names, meas.columns):
        if name != "t" and c.size and np.all(np.isfinite(c)):
            if 2.0 ** -24 * float(np.abs(c).max()) < FLOAT32_MARGIN * _noise_rms(scenario, name):
                c = c.astype(np.float32)
        cols.append(c)
    out["measured"] = Table(meas.names, tuple(cols), meas.units)
    truth = out["truth"]
    cols = []
    for name, c in zip(truth.names, truth.columns):
        if name[:1] == "h" and c.size and np.all(np.isfinite(c)):
            if 2.0 ** -24 * float(np.abs(c).max()) < FLOAT32_MARGIN * _noise_rms(scenario, "g"):
                c = c.astype(np.float32)
        cols.append(c)
    out["truth"] = Table(truth.names, tuple(cols), truth.units)
    return out


def _truth(scenario: Scenario, inputs) -> Table:
    names, cols = ["t"], [inputs.t]
    names += [f"h{k}" for k in range(1, 5)]
    cols += list(np.ascontiguousarray(inputs.h.T))
    if inputs.separate:
        names += [f"hs{k}" for k in range(1, 5)]
        cols += list(np.ascontiguousarray(inputs.hs.T))
    names += ["x_front", "speed"]
    cols += [inputs.x_front, _speed(scenario, inputs.t)]
    units = ["s"] + ["m"] * (len(names) - 2) + ["m/s"]
    return Table(tuple(names), tuple(cols), tuple(units))


# -- a batch ----------------------------------------------------------------------------------------------
_BASES: dict[str, Scenario] = {}


def _base(job: Job) -> Scenario:
    base = _BASES.get(job.digest)
    if base is None:
        base = _BASES[job.digest] = Scenario.from_dict(job.mapping, base_dir=_files_dir(job), where=job.where)
    return base


def _files_dir(job: Job) -> str:
    """``job.base_dir`` if the base's files are there as they were; else a private copy of them."""
    here = Path(job.base_dir)
    if all((here / n).is_file() and (here / n).read_bytes() == b for n, b in job.files.items()):
        return job.base_dir
    root = tempfile.mkdtemp(prefix="maglevsim-campaign-")
    atexit.register(shutil.rmtree, root, ignore_errors=True)                      # a Dask worker's exit
    multiprocessing.util.Finalize(None, shutil.rmtree, args=(root,), kwargs={"ignore_errors": True},
                                  exitpriority=10)                              # a pool worker's exit
    tmp = Path(root) / "base"
    for name, content in job.files.items():
        target = (tmp / name).resolve()
        if not target.is_relative_to(tmp.resolve()):
            raise MaglevError(f"{job.where}: a worker on another machine cannot place the file {name!r}; "
                              f"name it relative to the scenario file, inside its folder")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(content)
    return str(tmp)


def run_one(job: Job, index: int) -> Outcome:
    """Draw, build and simulate scenario ``index``; a failure is returned, not raised.

    Parameters
    ----------
    job : Job
    index : int
        The scenario's index in the campaign, from 0.

    Returns
    -------
    Outcome
        ``status`` ``"ok"``, or ``"failed"`` with the error as ``reason``.
    """
    timings: dict = {}
    start = time.thread_time()
    changes, drawn, seeds = draw(job, index)
    text = ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            scenario = _base(job).with_values(changes)
            text = tomli_w.dumps(scenario.to_dict())
            timings["scenario"] = time.thread_time() - start
            tables = simulate_scenario(scenario, job.clean, timings, truth_rate=job.truth_rate)
            attributes = {"truth_model": scenario.model, "m": scenario.params.m, "design_mass": scenario.design_mass}
            failure = None
        except MaglevError as exc:
            failure = str(exc).replace("\n", " ")
        except Exception as exc:            # a failing scenario must not stop the campaign
            failure = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    said = tuple(dict.fromkeys((w.category.__name__, str(w.message)) for w in caught))
    if failure is not None:
        return Outcome(index, "failed", failure, drawn, seeds, text, {}, timings, warnings=said)
    return Outcome(index, "ok", "", drawn, seeds, text, tables, timings, attributes, said)


def _warnings() -> dict:
    """The warnings a scenario may raise, by name (:func:`reraise`); any other is raised as a UserWarning.
    Imported here, in the process that raises them again: a worker needs none of their modules."""
    from ..fidelity.magnet import UnphysicalMagnetWarning
    from ..identification.judgement import IdentifiabilityWarning

    return {w.__name__: w for w in (RangeWarning, UnphysicalMagnetWarning, IdentifiabilityWarning, OutputWarning)}


def reraise(outcome: Outcome) -> None:
    """Raise again, in this process, the warnings ``outcome``'s scenario raised in its worker.

    Parameters
    ----------
    outcome : Outcome
    """
    if outcome.warnings:
        known = _warnings()
        for name, message in outcome.warnings:
            warnings.warn(message, known.get(name, UserWarning), stacklevel=2)


def _numeric(column) -> bool:
    """Whether ``column`` is an array the dataset compresses: numeric, at least one sample."""
    return not isinstance(column, EncodedColumn) and column.size > 0 and column.dtype.kind in "biuf"


#: The deflate level of the truth's float32 heights (:func:`encode_outcome`): smooth, the largest
#: columns of a scenario, 4 % smaller at ISA-L's level 3 than at :data:`~maglevsim.io.h5table.LEVEL`
#: for 2 ms of CPU a 10 s scenario at 10 kHz; every other column at ``LEVEL``.
HEIGHTS_LEVEL = 3


def encode_outcome(outcome: Outcome) -> Outcome:
    """``outcome`` with the columns the dataset compresses already compressed, as it stores them.

    Every numeric column of at least one sample of every table but ``joints``
    (:func:`maglevsim.io.h5table.encode_column`: the chunks of HDF5's shuffle and deflate
    filters), the truth's float32 heights at :data:`HEIGHTS_LEVEL`, the others at
    :data:`~maglevsim.io.h5table.LEVEL`; the CPU seconds it took added to ``timings["compress"]``.

    Parameters
    ----------
    outcome : Outcome

    Returns
    -------
    Outcome
    """
    if not outcome.tables:
        return outcome
    start = time.thread_time()
    tables = {}
    for name, table in outcome.tables.items():
        if name != "joints":
            table = Table(table.names, tuple(
                encode_column(c, HEIGHTS_LEVEL if name == "truth" and c.dtype == np.float32 else LEVEL)
                if _numeric(c) else c for c in table.columns), table.units)
        tables[name] = table
    timings = dict(outcome.timings)
    timings["compress"] = timings.get("compress", 0.0) + time.thread_time() - start
    return dataclasses.replace(outcome, tables=tables, timings=timings)


#: What a worker process asks of glibc's allocator when its environment fixes the trim threshold
#: (``MALLOC_TRIM_THRESHOLD_``, which a Dask nanny sets to 64 kB for its worker): glibc then stops
#: adapting its mmap threshold, every array above 128 kB is fresh pages from the kernel and every free
#: above 64 kB gives its pages back, so that a scenario's arrays cost their page faults at every run
#: (about twice the CPU of the inputs and the noise). The worker keeps arrays up to 32 MB (glibc's own
#: adaptive limit) on its heap, and its heap's top up to 64 MB. A local pool's worker asks the same:
#: glibc's adaptive threshold still leaves it a part of those page faults (the linear campaign's
#: inputs and noise cost about 1.4x what they cost with the settings).
_MALLOPT = ((-3, 32 << 20), (-1, 64 << 20))        # M_MMAP_THRESHOLD, M_TRIM_THRESHOLD [bytes]
_ALLOCATOR: list = []


def _tune_allocator() -> None:
    """Apply :data:`_MALLOPT` once per process (glibc only) in a worker: a process that a parent
    started (a local pool's, a Dask nanny's), or one whose ``MALLOC_TRIM_THRESHOLD_`` is set; never
    in the user's own process (``run_campaign(workers=1)``)."""
    if _ALLOCATOR or ("MALLOC_TRIM_THRESHOLD_" not in os.environ and multiprocessing.parent_process() is None):
        return
    _ALLOCATOR.append(True)
    try:
        import ctypes

        libc = ctypes.CDLL(None)
        for option, value in _MALLOPT:
            libc.mallopt(option, value)
    except (OSError, AttributeError):            # not glibc: nothing to tune
        pass


def run_batch(job: Job, indices) -> list[Outcome]:
    """Scenarios ``indices`` of ``job``, one after the other, with BLAS on one thread.

    Parameters
    ----------
    job : Job
        Or any picklable job with a method ``run_one(index) -> Outcome`` (a line survey's passes).
    indices : iterable of int
        Scenario indices.

    Returns
    -------
    list of Outcome
        In the order of ``indices``; a :class:`Job`'s with its columns compressed as the dataset
        stores them (:func:`encode_outcome`), a job of its own's as it returns them.
    """
    own = getattr(job, "run_one", None)                  # a job of its own: a line survey's
    _tune_allocator()
    with one_blas_thread():
        if own is not None:
            return [own(int(i)) for i in indices]
        return [encode_outcome(run_one(job, int(i))) for i in indices]


def job_from_campaign(campaign) -> Job:
    """The :class:`Job` of a :class:`~maglevsim.campaign.spec.Campaign`.

    Parameters
    ----------
    campaign : Campaign

    Returns
    -------
    Job
    """
    base = campaign.base
    vary = tuple((v.path, v.distribution) for v in campaign.vary)
    return Job(copy.deepcopy(base.to_dict()), str(base.base_dir), base.where, dict(campaign.files), campaign.seed,
               vary, campaign.seed_paths, campaign.clean, campaign.campaign_sha256 + campaign.base_sha256,
               campaign.truth_rate)
