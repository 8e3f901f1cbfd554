"""Running a campaign: batches of scenarios on local processes or a Dask cluster, committed
one scenario at a time by this process, the dataset's only writer.

Where the scenarios run changes nothing in the dataset: each scenario's draws come from its own
seed (:mod:`~maglevsim.campaign.draws`), and the workers return its tables to be written here.

- ``workers=1``: in this process.
- default, or ``workers=N``: ``N`` worker processes (``concurrent.futures`` on the
  ``forkserver`` start method; default one per core). Their outcomes come back through files
  of a spool folder beside the dataset, and only the files' names through the pool's pipes. A
  worker that dies (killed, out of memory) takes its batch with it; the pool is started again
  and the batch redone, up to :data:`RESTARTS` times. Workers end when this process does.
- ``scheduler="tcp://host:8786"``: the workers of an existing Dask distributed cluster
  (``distributed.Client(address)``), which need only maglevsim installed: the job they get holds
  the base scenario and the files it reads. Dask itself reruns the tasks of a lost worker.

Interrupted (Ctrl-C, a kill, workers lost for good), a run leaves every finished scenario in
the file; running the same campaign into the same file again does only the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
import pickle
import select
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path
from collections import deque
from dataclasses import dataclass
from typing import Callable

from ..errors import CampaignError
from .spec import Campaign
from .store import CampaignStore
from .worker import Job, job_from_campaign, run_batch

__all__ = ["run_campaign", "CampaignSummary", "RESTARTS", "default_workers", "watch_parent"]

#: How many times a local pool whose worker died is started again before the run gives up.
RESTARTS = 3

#: ``progress(done, total, failed)``: scenarios done, in all, and failed.
CampaignProgress = Callable[[int, int, int], None]


@dataclass(frozen=True)
class CampaignSummary:
    """How a run went.

    Attributes
    ----------
    total : int
        Scenarios in the campaign.
    ok, failed : int
        Scenarios in the dataset with each status (this run and earlier ones).
    ran : int
        Scenarios this run committed.
    seconds : float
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


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                           # not on Linux
        return max(1, os.cpu_count() or 1)


# -- executors ------------------------------------------------------------------------------------
class _Serial:
    """In this process, a batch at a time."""

    capacity = 1

    def __init__(self, job: Job):
        self.job = job

    def submit(self, indices):
        f = cf.Future()
        try:
            f.set_result(run_batch(self.job, indices))
        except Exception as exc:                                  # noqa: BLE001 (handed to the caller)
            f.set_exception(exc)
        return f

    def wait(self, futures):
        return [f for f in futures if f.done()]

    def close(self, cancel: bool, futures=()) -> None:
        pass


_WORKER_JOB: Job | None = None


def watch_parent(pid: int) -> None:
    """End this worker process when process ``pid`` (the one running the campaign) is gone.

    Parameters
    ----------
    pid : int

    A parent killed outright tells its pool nothing, and a pool worker blocks on its task queue
    for ever; this thread waits on the parent (a pidfd on Linux, else a poll each second) and
    exits the worker when it ends. Ctrl-C is left to the parent too.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        os._exit(1)
    except (AttributeError, OSError):
        fd = None

    def wait() -> None:
        if fd is not None:
            select.select([fd], [], [])
        else:
            while True:
                time.sleep(1.0)
                try:
                    os.kill(pid, 0)
                except ProcessLookupError:
                    break
        os._exit(1)

    threading.Thread(target=wait, name="maglevsim-watch-parent", daemon=True).start()


def _init_worker(job: Job, parent: int) -> None:
    global _WORKER_JOB
    _WORKER_JOB = job
    watch_parent(parent)


def _worker_batch(indices, spool: str) -> str:
    """Run a batch and leave its outcomes in a file of ``spool``; return the file's name.

    Only the name goes back through the pool's pipe: a message shorter than ``PIPE_BUF`` is
    written whole or not at all, so a worker killed at any moment cannot leave half a message
    that the pool would wait on for ever (as it would for megabytes of arrays).
    """
    outcomes = run_batch(_WORKER_JOB, indices)
    fd, path = tempfile.mkstemp(dir=spool, prefix=f"batch-{indices[0]}-", suffix=".pickle")
    with os.fdopen(fd, "wb") as f:
        pickle.dump(outcomes, f, protocol=pickle.HIGHEST_PROTOCOL)
    return os.path.basename(path)


class _Local:
    """A pool of worker processes on this machine (forkserver: no inherited HDF5 handles or threads).

    Outcomes come back through files in a spool folder beside the dataset (``.NAME.spool``),
    emptied at the start and removed at the end of a run.
    """

    def __init__(self, job: Job, workers: int, spool: Path):
        self.job, self.capacity, self.spool = job, workers, spool
        self.restarts = 0
        spool.mkdir(parents=True, exist_ok=True)
        self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["maglevsim.campaign.worker"])
        self.pool = cf.ProcessPoolExecutor(self.capacity, mp_context=ctx, initializer=_init_worker,
                                           initargs=(self.job, os.getpid()))

    def submit(self, indices):
        return _Spooled(self.pool.submit(_worker_batch, list(indices), str(self.spool)), self.spool)

    def wait(self, futures):
        done, _ = cf.wait([f.future for f in futures], return_when=cf.FIRST_COMPLETED)
        return [f for f in futures if f.future in done]

    def restart(self) -> None:
        self.restarts += 1
        self.pool.shutdown(wait=False, cancel_futures=True)
        if self.restarts > RESTARTS:
            raise CampaignError(f"worker processes died {self.restarts} times; the finished scenarios are in the "
                                f"dataset: run the same command again to do the rest")
        self._start()

    def close(self, cancel: bool, futures=()) -> None:
        try:
            self.pool.shutdown(wait=True, cancel_futures=cancel)
        finally:
            shutil.rmtree(self.spool, ignore_errors=True)


class _Spooled:
    """A local pool's future whose result is read from (and then removed from) the spool."""

    def __init__(self, future: cf.Future, spool: Path):
        self.future, self.spool = future, spool

    def result(self):
        path = self.spool / self.future.result()
        try:
            with open(path, "rb") as f:
                return pickle.load(f)
        finally:
            path.unlink(missing_ok=True)


class _Dask:
    """The workers of a Dask distributed cluster."""

    def __init__(self, job: Job, address: str):
        try:
            import distributed
        except ImportError:                       # pragma: no cover (a dependency)
            raise CampaignError("--scheduler needs the 'distributed' package") from None
        self.distributed = distributed
        _reachable(address)
        try:
            self.client = distributed.Client(address, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(f"--scheduler {address}: cannot reach the Dask scheduler ({exc})") from None
        self.address = address
        workers = self.client.scheduler_info(n_workers=-1)["workers"].values()
        self.capacity = max(1, sum(int(w.get("nthreads", 1)) for w in workers))
        self.job = self.client.scatter(job, broadcast=True, hash=False)

    def submit(self, indices):
        return self.client.submit(run_batch, self.job, list(indices), pure=False)

    def wait(self, futures):
        with self.client.as_current():
            done, _ = self.distributed.wait(futures, return_when="FIRST_COMPLETED")
        return list(done)

    def close(self, cancel: bool, futures=()) -> None:
        try:
            if cancel and futures:
                self.client.cancel(list(futures))
        finally:
            self.client.close()


def _reachable(address: str) -> None:
    """Fail at once, with one line, if nothing listens at a ``tcp://host:port`` address."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme != "tcp" or parts.port is None:
        return                                  # other protocols: let distributed judge
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=10).close()
    except OSError as exc:
        raise CampaignError(f"--scheduler {address}: cannot reach the Dask scheduler "
                            f"({exc.strerror or exc})") from None


# -- the run ----------------------------------------------------------------------------------------
def _batches(pending: list[int], capacity: int, batch: int | None) -> list[list[int]]:
    if batch is None:
        batch = max(1, min(16, len(pending) // (4 * capacity)))
    return [pending[k:k + batch] for k in range(0, len(pending), batch)]


def run_campaign(campaign: Campaign, out: str | os.PathLike, *, workers: int | None = None,
                 scheduler: str | None = None, batch: int | None = None,
                 progress: CampaignProgress | None = None) -> CampaignSummary:
    """Run (or finish) ``campaign`` into the dataset ``out`` (HDF5; layout in :mod:`~maglevsim.campaign.store`).

    Parameters
    ----------
    campaign : Campaign
    out : path
        Created if missing; an existing dataset of the same campaign is finished.
    workers : int, optional
        Local worker processes (default: one per core; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask distributed scheduler to run on instead.
    batch : int, optional
        Scenarios per task (default: up to 16, so that every worker gets several tasks).
    progress : callable ``progress(done, total, failed)``, optional
        Called after every commit (and once at the start) with the scenarios done (ok or
        failed, earlier runs included), the total, and how many of them failed.

    Returns
    -------
    CampaignSummary
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise CampaignError(f"--workers: expected a number of processes >= 1, got {workers!r}")
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise CampaignError(f"batch: expected a number of scenarios >= 1, got {batch!r}")
    start = time.perf_counter()
    out = Path(out)
    spool = out.with_name(f".{out.name}.spool")
    with CampaignStore(out, campaign) as store:           # holds the file's lock: the only run of it
        shutil.rmtree(spool, ignore_errors=True)          # the batches of a run that was killed
        pending = store.pending()
        ex = None
        if pending:
            job = job_from_campaign(campaign)
            if scheduler is not None:
                ex = _Dask(job, scheduler)
            else:
                n = workers or default_workers()
                ex = _Serial(job) if n == 1 else _Local(job, n, spool)
        tally = _Tally(store, campaign.scenarios, progress)
        if ex is not None:
            _drive(ex, deque(_batches(pending, ex.capacity, batch)), tally.commit, scheduler)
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


def _drive(ex, queue: deque, commit: Callable, scheduler: str | None) -> None:
    """Keep ``2 * capacity`` batches in flight and commit their outcomes as they come back.

    A local pool that loses a worker is started again and the batches in flight go back in the
    queue (nothing of theirs was committed); any other failure of a batch stops the run.
    """
    inflight: dict = {}
    finished = False
    try:
        while queue or inflight:
            try:
                while queue and len(inflight) < 2 * ex.capacity:
                    b = queue.popleft()
                    try:
                        inflight[ex.submit(b)] = b
                    except cf.process.BrokenProcessPool:
                        queue.appendleft(b)
                        raise
                for future in ex.wait(list(inflight)):
                    try:
                        outcomes = future.result()
                    except cf.process.BrokenProcessPool:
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
