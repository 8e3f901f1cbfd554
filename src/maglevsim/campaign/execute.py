"""Running a campaign: batches of scenarios on local processes or a Dask cluster, committed
one scenario at a time by this process, the dataset's only writer.

Where the scenarios run changes nothing in the dataset: each scenario's draws come from its own
seed (:mod:`~maglevsim.campaign.draws`), and the workers return its tables to be written here.

- ``workers=1``: in this process.
- default, or ``workers=N``: ``N`` worker processes (``concurrent.futures`` on the
  ``forkserver`` start method; default one per core). Their outcomes come back through files
  of a spool folder beside the dataset, and only the files' names through the pool's pipes. The
  folder is this user's alone (mode 0700; one that is not is refused), and the files hold
  raw arrays and JSON (:mod:`~maglevsim.campaign.spool`, read without pickle), so a planted file cannot run code. A
  worker that dies (killed, out of memory) takes its batch with it; the pool is started again
  and the batch redone, up to :data:`RESTARTS` times. Workers end when this process does.
- ``scheduler="tcp://host:8786"``: the workers of an existing Dask distributed cluster
  (``distributed.Client(address)``), which need only maglevsim installed: the job they get holds
  the base scenario and the files it reads. Dask itself reruns the tasks of a lost worker. The
  address is checked first (``tcp|tls|ws|wss://host:port``, the host resolved, the scheduler
  answering within a few seconds). Dask pickles the work: run only on a scheduler you trust.

Before anything is written, the size of the dataset is estimated from the base scenario
(:func:`estimate_size`); a campaign of more than :data:`MAX_SCENARIOS` scenarios, or one that
would not fit on the disk, is refused with the numbers.

Interrupted (Ctrl-C, a kill, workers lost for good), a run leaves every finished scenario in
the file; running the same campaign into the same file again does only the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import shutil
import time
from pathlib import Path
from collections import deque
from dataclasses import dataclass
from typing import Callable


from ..errors import CampaignError
from .spec import Campaign
from .store import CampaignStore
from .local import _Local, _Serial, default_workers, start_forkserver
from .scheduler import _Dask, check_scheduler
from .spool import _clear_spool
from .worker import job_from_campaign, reraise

__all__ = ["run_campaign", "CampaignSummary", "MAX_SCENARIOS", "estimate_size"]

#: ``progress(done, total, failed)``: scenarios done, in all, and failed.
CampaignProgress = Callable[[int, int, int], None]
#: The most scenarios one dataset holds (its index alone is then about a gigabyte).
MAX_SCENARIOS = 1_000_000


@dataclass(frozen=True)
class CampaignSummary:
    """How a run went.

    Parameters
    ----------
    total : int
        Scenarios in the campaign.
    ok, failed : int
        Scenarios in the dataset with each status (this run and earlier ones).
    ran : int
        Scenarios this run committed.
    seconds : float, [s]
        Wall time of this run, from opening the dataset to the last commit.
    failures : tuple of (int, str)
        Index and reason of the scenarios that failed in this run.
    timings : dict stage -> seconds
        CPU time of the workers' stages summed over this run's scenarios
        (:class:`~maglevsim.campaign.worker.Outcome`), and ``commit``: this process's, writing.
    """

    total: int
    ok: int
    failed: int
    ran: int
    seconds: float
    failures: tuple[tuple[int, str], ...] = ()
    timings: dict | None = None

    @property
    def rate_per_minute(self) -> float:
        return 60.0 * self.ran / self.seconds if self.seconds > 0 else math.nan


def _batches(pending: list[int], capacity: int, batch: int | None) -> list[list[int]]:
    if batch is None:
        batch = max(1, min(16, len(pending) // (4 * capacity)))
    return [pending[k:k + batch] for k in range(0, len(pending), batch)]


#: Bytes of one scenario's group in the empty dataset (its header and status), as measured on
#: datasets of this format (tests/test_campaign_faults.py checks the estimate against real files).
GROUP_BYTES = 1_000
#: Bytes of a finished scenario's metadata beside its columns when no sample could be written
#: (HDF5 headers of about 35 objects, chunk indices, the scenario's TOML, drawn values).
SCENARIO_OVERHEAD = 60_000
#: Seconds of the base scenario simulated to measure the compression (at most; the linear truth).
SAMPLE_SECONDS = 2.0
#: The estimate's margin over the sample's bytes (the compression varies between scenarios).
SAMPLE_MARGIN = 1.1


def _raw(scenario, campaign: Campaign, itemsize: dict) -> dict:
    """Bytes of each table's columns before compression, ``itemsize`` per column as the sample's."""
    from .worker import truth_stride

    n = scenario.n_samples
    rate = scenario.noise.logging_rate if scenario.noise is not None else None
    n_log = n if rate is None else int(math.floor(scenario.duration * rate * (1 + 1e-12))) + 1
    n_truth = -(-n // truth_stride(scenario, campaign.truth_rate))
    heights = 4 + (4 if scenario.sensor_offset != 0 else 0)
    clean = (1 + len(campaign.clean)) if campaign.clean else 0
    return {"measured": n_log * itemsize.get("measured", 8 * 14),
            "truth": n_truth * (8 * 3 + heights * itemsize.get("height", 8)), "clean": 8 * clean * n_truth}


_SAMPLES: dict = {}


def _sample(campaign: Campaign) -> tuple[dict, dict, int] | None:
    """The base scenario's first :data:`SAMPLE_SECONDS` on the linear truth, written as a dataset
    writes it (into a temporary file): each table's bytes per byte of raw columns, the bytes per
    sample of the measured columns and of a truth height, and the bytes of the rest of the
    scenario's group (headers, chunk indices, its TOML). None if it cannot run.
    Kept per campaign (the run checks the size more than once)."""
    key = (campaign.campaign_sha256, campaign.base_sha256, campaign.truth_rate, campaign.clean)
    if key not in _SAMPLES:
        if len(_SAMPLES) > 16:
            _SAMPLES.clear()
        _SAMPLES[key] = _measure_sample(campaign)
    return _SAMPLES[key]


def _measure_sample(campaign: Campaign) -> tuple[dict, dict, int] | None:
    import tempfile
    import warnings

    import h5py
    import tomli_w

    from .._threads import one_blas_thread
    from ..io.h5table import write_columns
    from .worker import simulate_scenario

    try:
        base = campaign.base
        sc = base if base.duration <= SAMPLE_SECONDS else base.with_values({"run.duration": f"{SAMPLE_SECONDS} s"})
        with warnings.catch_warnings(), one_blas_thread():      # as the workers build (and cache) the loop
            warnings.simplefilter("ignore")
            tables = simulate_scenario(sc, campaign.clean, model="linear", truth_rate=campaign.truth_rate)
        text = tomli_w.dumps(base.to_dict())
        with tempfile.TemporaryDirectory(prefix="maglevsim-size-") as folder:
            path = Path(folder) / "sample.h5"
            with h5py.File(path, "w") as f:
                pass
            empty = path.stat().st_size
            ratio, data = {}, 0
            with h5py.File(path, "r+") as f:
                g = f.create_group("s")
                g.create_dataset("scenario", data=text, dtype=h5py.string_dtype("utf-8"))
                for name, table in tables.items():
                    tg = g.create_group(name, track_order=True)
                    write_columns(tg, table.names, table.columns, table.units,
                                  dimension="joint" if name == "joints" else "row", compress=name != "joints")
                    if name == "joints":
                        continue
                    stored = sum(tg[c].id.get_storage_size() for c in table.names)
                    ratio[name] = stored / max(1, sum(c.nbytes for c in table.columns))
                    data += stored
            rest = path.stat().st_size - empty - data          # headers, chunk indices, the TOML
        itemsize = {"measured": sum(c.itemsize for c in tables["measured"].columns),
                    "height": tables["truth"].columns[tables["truth"].names.index("h1")].itemsize}
        return ratio, itemsize, rest + 2 * len(text)
    except Exception:                 # the estimate falls back to the raw bytes
        return None


def estimate_size(campaign: Campaign) -> tuple[int, int]:
    """The bytes a campaign's dataset will take: its empty index, and one finished scenario.

    The columns' raw bytes (the measured channels at the logging rate, the 7 (11 with
    ``d_s != 0``) truth columns and the clean outputs at the truth's rate,
    :func:`~maglevsim.campaign.worker.truth_stride`), for the longest record among the base and
    the representative values of ``[vary]`` (run.duration, run.sample_rate, noise.logging_rate
    and vehicle.sensor_offset), times each table's compression measured on the base scenario's
    first :data:`SAMPLE_SECONDS` written as the dataset writes it (on the linear truth: the
    bytes depend on the noise and the guideway, not on the model), with :data:`SAMPLE_MARGIN`;
    if that sample cannot be run, the raw bytes of float64 columns (an upper bound).

    Parameters
    ----------
    campaign : Campaign

    Returns
    -------
    index, per_scenario : int, [byte]
    """
    from .draws import representative_values

    variants = [campaign.base]
    for v in campaign.vary:
        if v.path in ("run.duration", "run.sample_rate", "noise.logging_rate", "vehicle.sensor_offset"):
            for value in representative_values(v.distribution):
                variants.append(campaign.base.with_values({v.path: value}))
    sample = _sample(campaign)
    per = 0.0
    for sc in variants:
        if sample is None:
            raw = _raw(sc, campaign, {})
            per = max(per, sum(raw.values()) + SCENARIO_OVERHEAD)
        else:
            ratio, itemsize, rest = sample
            raw = _raw(sc, campaign, itemsize)
            per = max(per, SAMPLE_MARGIN * (sum(ratio.get(k, 1.0) * b for k, b in raw.items()) + rest))
    return GROUP_BYTES * campaign.scenarios, int(math.ceil(per))


def _size(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def _check_size(campaign: Campaign, out: Path, todo: int, new: bool) -> None:
    """Refuse a campaign too big for one dataset, or for the free space of its disk."""
    index, per = estimate_size(campaign)
    n = campaign.scenarios
    if n > MAX_SCENARIOS:
        raise CampaignError(f"{campaign.path}: campaign.scenarios = {n}: more than {MAX_SCENARIOS} scenarios in one "
                            f"dataset (about {_size(index + n * per)}, its empty index alone {_size(index)}); split it "
                            f"into campaigns of at most {MAX_SCENARIOS} with different seeds, one dataset each")
    need = (index if new else 0) + todo * per
    folder = out.parent if out.parent.exists() else Path(".")
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return
    if need > free:
        raise CampaignError(f"{out}: the campaign needs about {_size(need)} ({todo} scenarios of about {_size(per)}), "
                            f"the disk of {folder} has {_size(free)} free; free space, write to another disk, split "
                            f"the campaign (fewer scenarios each), or record less (a shorter run.duration, a lower "
                            f"noise.logging_rate)")


def run_campaign(campaign: Campaign, out: str | os.PathLike, *, workers: int | None = None,
                 scheduler: str | None = None, batch: int | None = None,
                 progress: CampaignProgress | None = None) -> CampaignSummary:
    """Run (or finish) ``campaign`` into the dataset ``out`` (HDF5; layout in :mod:`~maglevsim.campaign.store`).

    Parameters
    ----------
    campaign : Campaign
    out : path
        Created if missing; an existing dataset of the same campaign is finished (one with
        nothing left to run is only read, and may be read-only).
    workers : int, optional
        Local worker processes (default: one per core; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler to run on instead (checked first:
        :func:`check_scheduler`). Dask pickles the work: use only a scheduler you trust.
    batch : int, optional
        Scenarios per task (default: up to 16, so that every worker gets several tasks).
    progress : callable ``progress(done, total, failed)``, optional
        Called after every commit (and once at the start) with the scenarios done (ok or
        failed, earlier runs included), the total, and how many of them failed.

    Returns
    -------
    CampaignSummary

    Raises
    ------
    CampaignError
        Bad arguments; a dataset of another campaign, being written by another process, or
        damaged; a campaign too big (:func:`estimate_size`); an unreachable scheduler; a failed
        write (a full disk: the finished scenarios are kept).

    Examples
    --------
    Three 2 s runs over one joint, the speed and the joint's height drawn for each, in this
    process (``workers=1``); a second call finds nothing left to run:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from maglevsim.campaign import campaign_from_text, run_campaign
    >>> base = '''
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
    ... '''
    >>> campaign = '''
    ... [campaign]
    ... base = "base.toml"
    ... scenarios = 3
    ... seed = 7
    ... [vary]
    ... "run.speed" = { uniform = ["10 m/s", "20 m/s"] }
    ... "guideway.joint.0.height" = { uniform = ["0.5 mm", "1.5 mm"] }
    ... '''
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     _ = (Path(folder) / "base.toml").write_text(base)
    ...     c = campaign_from_text(campaign, base_dir=folder)
    ...     first = run_campaign(c, Path(folder) / "campaign.h5", workers=1)
    ...     again = run_campaign(c, Path(folder) / "campaign.h5", workers=1)
    >>> first.total, first.ok, first.failed, first.ran
    (3, 3, 0, 3)
    >>> again.ok, again.ran
    (3, 0)
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise CampaignError(f"--workers: expected a number of processes >= 1, got {workers!r}")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise CampaignError(f"batch: expected a number of scenarios >= 1, got {batch!r}")
    start = time.perf_counter()
    out = Path(out)
    spool = out.with_name(f".{out.name}.spool")
    new = not out.exists()
    local = scheduler is None and (workers or default_workers()) > 1
    if new and local:
        start_forkserver()                                # its imports run while the size is checked
    if new:
        _check_size(campaign, out, campaign.scenarios, True)
    if scheduler is not None and new:
        check_scheduler(scheduler)                        # before a file is written
    with CampaignStore(out, campaign) as store:           # holds the file's lock: the only run of it
        pending = store.pending()
        ex = None
        if pending:
            if not new:
                _check_size(campaign, out, len(pending), False)
                if scheduler is not None:
                    check_scheduler(scheduler)
            _clear_spool(spool)                           # the batches of a run that was killed
            job = job_from_campaign(campaign)
            if scheduler is not None:
                ex = _Dask(job, scheduler)
            else:
                n = workers or default_workers()
                ex = _Serial(job) if n == 1 else _Local(job, n, spool)
        tally = _Tally(store, campaign.scenarios, progress)
        if ex is not None:
            _drive(ex, deque(_batches(pending, ex.capacity, batch)), tally.commit, scheduler,
                   lambda batches: store.progress.in_flight(batches, ex.capacity))
        ok, failed = store.count("ok"), store.count("failed")
    return CampaignSummary(campaign.scenarios, ok, failed, tally.ran, time.perf_counter() - start,
                           tuple(tally.failures), tally.timings)


class _Tally:
    """Commits outcomes and keeps count: done, failed, where the time went; reports progress."""

    def __init__(self, store: CampaignStore, total: int, progress: CampaignProgress | None):
        self.store, self.total, self.progress = store, total, progress
        self.done = total - len(store.pending())
        self.failed = store.count("failed")
        self.ran = 0
        self.failures: list[tuple[int, str]] = []
        self.timings: dict = {}
        if progress is not None:
            progress(self.done, total, self.failed)

    def commit(self, outcome) -> None:
        t0 = time.thread_time()
        self.store.commit(outcome)
        self.timings["commit"] = self.timings.get("commit", 0.0) + time.thread_time() - t0
        for k, v in outcome.timings.items():
            self.timings[k] = self.timings.get(k, 0.0) + v
        self.ran += 1
        self.done += 1
        if outcome.status == "failed":
            self.failed += 1
            self.failures.append((outcome.index, outcome.reason))
        if self.progress is not None:
            self.progress(self.done, self.total, self.failed)
        reraise(outcome)


def _drive(ex, queue: deque, commit: Callable, scheduler: str | None,
           flight: Callable[[list], None] | None = None) -> None:
    """Keep ``2 * capacity`` batches in flight and commit their outcomes as they come back.

    A local pool that loses a worker is started again and the batches in flight go back in the
    queue (nothing of theirs was committed); any other failure of a batch stops the run.
    ``flight(batches)`` is told the batches in flight, in the order handed out, before each batch
    is handed to the workers (the progress file's ``in_flight``: :class:`~maglevsim.campaign.status.ProgressFile`).
    """
    inflight: dict = {}
    finished = False
    try:
        while queue or inflight:
            try:
                while queue and len(inflight) < 2 * ex.capacity:
                    b = queue.popleft()
                    if flight is not None:
                        flight([*inflight.values(), b])
                    try:
                        inflight[ex.submit(b)] = b
                    except cf.process.BrokenProcessPool:
                        queue.appendleft(b)
                        raise
                for future in ex.wait(list(inflight)):
                    try:
                        outcomes = future.result()
                    except (cf.process.BrokenProcessPool, CampaignError):
                        raise
                    except Exception as exc:                      # noqa: BLE001
                        raise _infrastructure(exc, scheduler) from None
                    del inflight[future]
                    for o in outcomes:
                        commit(o)
            except cf.process.BrokenProcessPool:
                if not isinstance(ex, _Local):
                    raise
                queue.extendleft(reversed(list(inflight.values())))
                inflight.clear()
                ex.restart()
        finished = True
    finally:
        ex.close(not finished, list(inflight))


def _infrastructure(exc: BaseException, scheduler: str | None) -> CampaignError:
    where = f"on the Dask cluster at {scheduler}" if scheduler else "in a worker process"
    return CampaignError(f"a batch of scenarios could not run {where} ({type(exc).__name__}: {exc}); the finished "
                         f"scenarios are in the dataset: run the same command again to do the rest")
