"""A Dask distributed cluster as the campaign's executor, and the check of its address before anything starts."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import multiprocessing
import os
import select
import shutil
import signal
import stat
import tempfile
import threading
import time
from pathlib import Path
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import CampaignError
from .spec import Campaign
from .store import CampaignStore, write_error
from .worker import Job, Outcome, Table, job_from_campaign, run_batch


__all__ = ["check_scheduler"]

CONNECT_TIMEOUT = 3.0          # seconds to connect to a scheduler, and for it to answer


class _Dask:
    """The workers of a Dask distributed cluster."""

    def __init__(self, job: Job, address: str):
        try:
            import distributed
        except ImportError:                       # pragma: no cover (a dependency)
            raise CampaignError("--scheduler needs the 'distributed' package") from None
        self.distributed = distributed
        self.address = address                   # checked by run_campaign (check_scheduler)
        try:
            self.client = distributed.Client(address, timeout=f"{3 * CONNECT_TIMEOUT:g}s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            _close_failed_client(exc)
            raise CampaignError(f"--scheduler {address}: cannot reach the Dask scheduler ({exc})") from None
        try:
            workers = self.client.scheduler_info(n_workers=-1)["workers"].values()
            self.capacity = max(1, sum(int(w.get("nthreads", 1)) for w in workers))
            self.job = self.client.scatter(job, broadcast=True, hash=False)
        except BaseException:
            self.client.close()
            raise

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
    except (OSError, asyncio.TimeoutError, TimeoutError, ValueError, TypeError) as exc:
        raise fail(f"something listens there but does not answer as a Dask scheduler within "
                   f"{2 * CONNECT_TIMEOUT:g} s ({type(exc).__name__}{': ' + str(exc) if str(exc) else ''})") from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise fail(f"answers, but not as a Dask scheduler (it says it is {reply.get('type') if isinstance(reply, dict) else reply!r})")


# -- the run ----------------------------------------------------------------------------------------
