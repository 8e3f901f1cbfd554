"""A Dask distributed cluster as the campaign's executor, and the check of its address before anything starts.

The job (the base scenario and the files it reads, :class:`~maglevsim.campaign.worker.Job`)
goes to the cluster once, as the result of a task of its own (``client.submit`` of the job
itself), and every batch depends on that task. The scheduler keeps the task's recipe, so when
every worker that held the job is gone (killed, restarted, scaled down), the job is made again
on a worker that has joined since: it is never data only the first workers had (as
``client.scatter(..., broadcast=True)`` would make it: a cluster that lost them could not go on).
Any failure of the cluster (a task cancelled, a worker that died too often) ends the run with
one line, a :class:`~maglevsim.errors.CampaignError`; while the cluster is in use, the handlers
Dask gives its own loggers are silenced (their reconnection tracebacks would bury that line),
and restored at the end.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import time
import uuid

from ..errors import CampaignError
from .worker import Job, run_batch

__all__ = ["check_scheduler", "CONNECT_TIMEOUT"]

#: Seconds to connect to a scheduler, and again for it to answer as one.
CONNECT_TIMEOUT = 1.0
#: Seconds between two looks at the batches in flight and the client (:meth:`_Dask.wait`).
WAIT_POLL = 0.02


def _the_job(job: Job) -> Job:
    """The task whose result is the job: its recipe (the job itself) stays with the scheduler."""
    return job


class _Dask:
    """The workers of a Dask distributed cluster, present and to come (``capacity`` follows them)."""

    def __init__(self, job: Job, address: str):
        try:
            import distributed
        except ImportError:                       # pragma: no cover (a dependency)
            raise CampaignError("--scheduler needs the 'distributed' package") from None
        self.distributed = distributed
        self.address = address                   # checked by run_campaign (check_scheduler)
        self._restore = _silence(logging.getLogger("distributed"))
        try:
            self.client = distributed.Client(address, timeout=f"{5 * CONNECT_TIMEOUT:g}s", set_as_default=False)
        except Exception as exc:                                  # noqa: BLE001 (any failure: one line)
            _close_failed_client(exc)
            self._restore()
            raise CampaignError(f"--scheduler {address}: cannot reach the Dask scheduler ({_why(exc)})") from None
        self._threads, self._asked = 1, -float("inf")
        try:
            self.capacity                                            # noqa: B018 (the first count)
            self.job = self.client.submit(_the_job, job, pure=False, key=f"maglevsim-job-{uuid.uuid4().hex}")
        except BaseException as exc:
            self.client.close()
            self._restore()
            if isinstance(exc, Exception):
                raise self._error(exc) from None
            raise

    @property
    def capacity(self) -> int:
        """Threads of the workers there now (at least 1), asked again at most once a second:
        a cluster that grows (an adaptive one starting from none) gets more batches in flight."""
        now = time.monotonic()
        if now - self._asked >= 1.0:
            self._asked = now
            try:
                self._threads = max(1, sum(int(n) for n in self.client.nthreads().values()))
            except Exception:                                     # noqa: BLE001 (wait() reports a lost cluster)
                pass
        return self._threads

    def _error(self, exc: BaseException) -> CampaignError:
        return CampaignError(f"--scheduler {self.address}: the Dask cluster failed ({_why(exc)}); the finished "
                             f"scenarios are in the dataset: run the same command again to do the rest")

    def submit(self, indices):
        try:
            return _DaskFuture(self.client.submit(run_batch, self.job, list(indices), pure=False), self)
        except Exception as exc:                                  # noqa: BLE001 (a closed client, ...)
            raise self._error(exc) from None

    def wait(self, futures):
        """The futures done, when at least one is (done, failed or cancelled: each one's
        :meth:`_DaskFuture.result` tells).

        distributed cancels the futures it holds when the client loses the scheduler, but a batch
        submitted as the client starts to reconnect can escape that (its state is made in this
        thread as the client's loop clears them in its own), and nothing would ever complete it.
        The wait therefore looks at the futures and at the client every :data:`WAIT_POLL` seconds,
        and ends the run once the client has closed (after its reconnection time)."""
        try:
            while True:
                done = {f.future for f in futures if f.future.done()}
                if done:
                    break
                if self.client.status in ("closing", "closed", "failed"):
                    raise ConnectionError(f"the client lost the scheduler and is {self.client.status}")
                time.sleep(WAIT_POLL)
        except Exception as exc:                                  # noqa: BLE001 (a client that failed, ...)
            raise self._error(exc) from None
        return [f for f in futures if f.future in done]

    def close(self, cancel: bool, futures=()) -> None:
        try:
            if cancel and futures:
                self.client.cancel([f.future for f in futures])
            self.client.cancel([self.job])
        except Exception:                                        # noqa: BLE001 (closing anyway)
            pass
        finally:
            try:
                self.client.close()
            finally:
                self._restore()


def _silence(logger: logging.Logger):
    """Silence ``logger``'s own handlers; return the callable that gives them back their levels."""
    saved = [(h, h.level) for h in logger.handlers]
    for h, _ in saved:
        h.setLevel(logging.CRITICAL + 1)

    def restore() -> None:
        for h, level in saved:
            h.setLevel(level)
    return restore


class _DaskFuture:
    """A batch's Dask future whose failure is one line naming the cluster."""

    def __init__(self, future, ex: _Dask):
        self.future, self.ex = future, ex

    def result(self):
        try:
            return self.future.result()
        except (CampaignError, cf.process.BrokenProcessPool):
            raise
        except Exception as exc:                                  # noqa: BLE001 (KilledWorker, cancelled, ...)
            raise self.ex._error(exc) from None


def _why(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if len(text) > 200:
        text = text[:200] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _close_failed_client(exc: BaseException) -> None:
    """Close the half-made ``Client`` a failed constructor leaves (else its ``__del__`` prints at exit)."""
    import distributed

    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, distributed.Client):
            try:
                obj.close()
            except Exception:                          # noqa: BLE001 (it never started)
                pass
            return
        tb = tb.tb_next


_SCHEMES = ("tcp", "tls", "ws", "wss")


def check_scheduler(address: str) -> None:
    """Check a Dask scheduler's address before connecting, failing within seconds with one line.

    The address must be ``scheme://host:port`` (scheme ``tcp``, ``tls``, ``ws`` or ``wss``; a bare
    ``host:port`` is ``tcp``; ``inproc://`` addresses are this process's own) with a host that
    resolves and a port in 1-65535; something must accept a connection there within
    :data:`CONNECT_TIMEOUT` seconds, and for ``tcp``, answer as a Dask scheduler.

    Parameters
    ----------
    address : str

    Raises
    ------
    CampaignError
        Naming ``--scheduler``, the address, and what is wrong.
    """
    import socket
    from urllib.parse import urlsplit

    def fail(why: str) -> CampaignError:
        return CampaignError(f"--scheduler {address}: {why}")

    if not isinstance(address, str) or not address.strip():
        raise fail("expected the address of a Dask scheduler, such as tcp://host:8786")
    if address.startswith("inproc://"):
        return
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in _SCHEMES:
        raise fail(f"unknown protocol {parts.scheme!r}; expected tcp://host:port (or tls://, ws://, wss://)")
    try:
        port = parts.port
    except ValueError:
        port = -1
    host = parts.hostname
    if not host or any(c.isspace() for c in parts.netloc) or parts.path not in ("", "/") or parts.query:
        raise fail("expected scheme://host:port, such as tcp://10.0.0.5:8786")
    if port is None or not 1 <= port <= 65535:
        raise fail("expected a port number 1-65535 after the host, such as tcp://10.0.0.5:8786")
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise fail(f"unknown host {host!r} ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        why = "no answer" if isinstance(exc, TimeoutError) else (exc.strerror or str(exc))
        raise fail(f"cannot reach the Dask scheduler ({why} within {CONNECT_TIMEOUT:g} s)") from None
    if parts.scheme == "tcp":
        _identify(address if "://" in address else f"tcp://{address}", fail)


def _identify(address: str, fail) -> None:
    """Ask what listens at ``address``: a Dask scheduler answers ``identity`` with ``type = Scheduler``."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=CONNECT_TIMEOUT)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(ask(), 2 * CONNECT_TIMEOUT))
    except Exception as exc:                  # noqa: BLE001 (a closed socket, garbage, a huge frame length, ...)
        raise fail(f"something listens there but does not answer as a Dask scheduler within "
                   f"{2 * CONNECT_TIMEOUT:g} s ({_why(exc)})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise fail(f"answers, but not as a Dask scheduler (it says it is {reply.get('type') if isinstance(reply, dict) else reply!r})")
