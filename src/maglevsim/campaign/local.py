"""The local executors of a campaign: this process, or a pool of worker processes on this machine.

- :class:`_Serial` (``workers=1``): the batches run in this process.
- :class:`_Local` (``workers=N``): ``N`` worker processes (``concurrent.futures`` on the
  ``forkserver`` start method). Their outcomes come back through files of a spool folder beside
  the dataset (:mod:`.spool`), and only the files' names through the pool's pipes. A worker that
  dies takes its batch with it; the pool is started again and the batch redone, up to
  :data:`RESTARTS` times. Workers end when the process running the campaign does
  (:func:`watch_parent`).

The driver that hands them batches and commits the outcomes is :mod:`.execute`; the Dask
executor is :mod:`.scheduler`.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import multiprocessing.forkserver
import os
import select
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path

from ..errors import CampaignError
from .spool import make_spool, read_outcomes, write_outcomes
from .store import write_error
from .worker import Job, run_batch

__all__ = ["RESTARTS", "PRELOAD", "default_workers", "start_forkserver", "watch_parent"]

#: How many times a local pool whose worker died is started again before the run gives up.
RESTARTS = 3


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

#: The modules the forkserver imports once, for every worker it forks (:mod:`maglevsim.campaign._forkserver`).
PRELOAD = ["maglevsim.campaign._forkserver"]


def start_forkserver() -> None:
    """Start the forkserver the local workers are forked from, if it is not running.

    It imports :data:`PRELOAD` in its own process, in the background: a run that calls this
    first checks the campaign's size and creates its dataset meanwhile, and its first workers are
    forked from a server that is ready (or nearly). Best effort: a forkserver that cannot start
    here is started (or fails) when the pool forks its first worker.
    """
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    try:
        multiprocessing.forkserver.ensure_running()
    except (OSError, ValueError):
        pass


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
    fd, path = tempfile.mkstemp(dir=spool, prefix=f"batch-{indices[0]}-", suffix=".spool")
    try:
        with os.fdopen(fd, "wb") as f:
            write_outcomes(f, outcomes)
    except OSError as exc:
        Path(path).unlink(missing_ok=True)
        raise write_error(spool, exc) from None
    return os.path.basename(path)


class _Local:
    """A pool of worker processes on this machine (forkserver: no inherited HDF5 handles or threads).

    Outcomes come back through files in a spool folder beside the dataset (``.NAME.spool``),
    private to this user (:func:`make_spool`), emptied at the start and removed at the end of a run.
    """

    def __init__(self, job: Job, workers: int, spool: Path):
        self.job, self.capacity, self.spool = job, workers, spool
        self.restarts = 0
        make_spool(spool)
        self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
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
        name = self.future.result()
        if os.path.basename(name) != name or not name.startswith("batch-"):
            raise CampaignError(f"{self.spool}: a worker named the file {name!r}, not one of its batches")
        path = self.spool / name
        try:
            return read_outcomes(path)
        finally:
            path.unlink(missing_ok=True)
