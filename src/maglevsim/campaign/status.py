"""Watching a campaign: how far a dataset is, read safely while a run writes it.

While a run writes its dataset, HDF5's lock keeps every other process out of the file (h5py and
``h5ls`` fail with "unable to lock file"), and a reader that turns locking off sees the file as
it was at some earlier flush, or half-way through one ("addr overflow"). HDF5's single-writer
mode (SWMR) does not fit either: it forbids new objects once it starts, and every commit makes
a scenario's tables. So the run keeps a small progress file beside the dataset::

    .DATASET.h5.progress.json   {"format": "maglevsim campaign progress", "pid", "host",
                                 "process_start", "started", "updated" (Unix time [s]),
                                 "total", "ok", "failed", "ok_at_start", "failed_at_start",
                                 "last_commit": {"index", "status", "time"} or null,
                                 "in_flight" (batches of scenario indices), "workers"}

written whole under a temporary name and renamed over the old one (:func:`maglevsim.io.atomic_write_text`)
when the run opens the dataset, when it hands a batch to its workers and after every commit (once
the scenario is in the file), and removed when the run closes it. A reader sees the state of the
last write, never half a file.

:func:`campaign_status` reads the progress file while its run is alive, and otherwise the dataset
itself (read-only, briefly: a finished, interrupted or killed run). Alive means: on this host, a
process with the file's ``pid`` exists and it is the process that wrote the file, not a later one
given the same number (its start, ``process_start``: the boot's id and the start time in clock
ticks of ``/proc/PID/stat``, is the one recorded). Every field of the file is checked for its type
before it is used: a file of wrong types is a :class:`~maglevsim.errors.CampaignError` naming the
file and the key.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import secrets
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import CampaignError, MaglevError
from ..io import atomic_write_text, staged

__all__ = ["CampaignStatus", "campaign_status", "status_text", "ProgressFile", "progress_path", "process_start",
           "PROGRESS_FORMAT"]

PROGRESS_FORMAT = "maglevsim campaign progress"


def process_start(pid: int) -> str | None:
    """When process ``pid`` started, as ``"BOOT_ID:TICKS"``; None where ``/proc`` does not tell (not Linux, no such process).

    ``TICKS`` is field 22 of ``/proc/PID/stat`` (the start in clock ticks after boot), ``BOOT_ID``
    the kernel's ``/proc/sys/kernel/random/boot_id``: together they tell a process from a later
    one given the same number, also after a reboot.

    Parameters
    ----------
    pid : int

    Returns
    -------
    str or None
    """
    try:
        stat = Path(f"/proc/{int(pid)}/stat").read_text(encoding="ascii", errors="replace")
        boot = Path("/proc/sys/kernel/random/boot_id").read_text(encoding="ascii").strip()
    except (OSError, ValueError):
        return None
    fields = stat[stat.rfind(")") + 2:].split()       # after "pid (comm) ": the command may hold spaces
    if len(fields) < 20 or not fields[19].isdigit():
        return None
    return f"{boot}:{fields[19]}"


def progress_path(dataset: str | os.PathLike) -> Path:
    """The progress file of ``dataset``: ``.NAME.progress.json`` beside it.

    Parameters
    ----------
    dataset : str or os.PathLike
        The campaign dataset.

    Returns
    -------
    Path
    """
    dataset = Path(dataset)
    return dataset.with_name(f".{dataset.name}.progress.json")


class ProgressFile:
    """The progress file of one run, kept by the dataset's writer (:class:`~maglevsim.campaign.store.CampaignStore`).

    Written at once, then whenever the run hands batches to its workers (:meth:`in_flight`) and
    after every commit (:meth:`committed`); :meth:`close` removes it. Best effort: a write that
    fails (a full disk) does not stop the campaign, the file then shows its last update.

    Parameters
    ----------
    dataset : str or os.PathLike
        The campaign dataset, open for writing by this process.
    total : int
        Scenarios in the campaign.
    ok, failed : int
        Scenarios already in the dataset with each status when the run starts.
    """

    def __init__(self, dataset: str | os.PathLike, total: int, ok: int, failed: int):
        self.path = progress_path(dataset)
        now = time.time()
        self.record = {"format": PROGRESS_FORMAT, "dataset": Path(dataset).name, "pid": os.getpid(),
                       "host": socket.gethostname(), "process_start": process_start(os.getpid()),
                       "started": now, "updated": now, "total": int(total), "ok": int(ok), "failed": int(failed),
                       "ok_at_start": int(ok), "failed_at_start": int(failed), "last_commit": None,
                       "in_flight": [], "workers": None}
        self._write()

    def in_flight(self, batches, workers: int) -> None:
        """Record the batches handed to the workers and not yet committed, and rewrite the file.

        Parameters
        ----------
        batches : iterable of iterable of int
            Scenario indices of each batch, in the order they were handed out.
        workers : int
            Batches that run at once (worker processes, or a Dask cluster's threads).
        """
        self.record["in_flight"] = [[int(i) for i in b] for b in batches]
        self.record["workers"] = int(workers)
        self.record["updated"] = time.time()
        self._write()

    def committed(self, status: str, index: int | None = None) -> None:
        """Count one more scenario committed with ``status`` and rewrite the file.

        Parameters
        ----------
        status : {"ok", "failed"}
        index : int, optional
            The scenario: recorded as the last commit, and no longer in flight.
        """
        now = time.time()
        self.record[status] += 1
        self.record["updated"] = now
        if index is not None:
            self.record["last_commit"] = {"index": int(index), "status": status, "time": now}
            flight = [[i for i in b if i != index] for b in self.record["in_flight"]]
            self.record["in_flight"] = [b for b in flight if b]
        self._write()

    _tmp: Path | None = None

    def _write(self) -> None:
        """Replace the file atomically: the first time by :func:`maglevsim.io.atomic_write_text` (which
        checks the target and removes what killed runs left), then through one temporary file of its
        own (written, then renamed over the file: a commit pays one open and one rename)."""
        text = json.dumps(self.record) + "\n"
        try:
            if self._tmp is None:
                atomic_write_text(self.path, text)
                target = staged(self.path)
                self._target = target
                self._tmp = target.with_name(f".{target.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
                return
            with open(self._tmp, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(self._tmp, self._target)
        except (OSError, MaglevError):
            if self._tmp is not None:
                try:
                    self._tmp.unlink(missing_ok=True)
                except OSError:
                    pass

    def close(self) -> None:
        """Remove the file (the run is over)."""
        try:
            self.path.unlink(missing_ok=True)
            if self._tmp is not None:
                self._tmp.unlink(missing_ok=True)
        except OSError:
            pass

    @staticmethod
    def remove_stale(dataset: str | os.PathLike) -> None:
        """Remove the progress file of a run that was killed (call only while holding the dataset's lock).

        Parameters
        ----------
        dataset : str or os.PathLike
            The campaign dataset.
        """
        try:
            progress_path(dataset).unlink(missing_ok=True)
        except OSError:
            pass


@dataclass(frozen=True)
class CampaignStatus:
    """How far a campaign dataset is.

    Parameters
    ----------
    path : Path
        The dataset.
    total : int
        Scenarios in the campaign.
    ok, failed : int
        Scenarios committed with each status.
    running : bool
        A run is writing the dataset now.
    rate_per_minute : float or None, [1/min]
        Scenarios committed per minute by the running run, from its start to its last commit
        (None when not running, or before its first commit).
    seconds_left : float or None, [s]
        Estimated time to finish, ``pending / rate`` (None without a rate).
    updated : datetime.datetime or None
        When the running run last committed (or started), UTC.
    pid : int or None
        The running run's process.
    host : str or None
        The machine it runs on.
    note : str
        What else to know (a run that stopped without finishing), or ``""``.
    last_commit : datetime.datetime or None
        When the running run last committed a scenario, UTC (None: not running, or no commit yet).
    last_index : int or None
        The scenario it last committed.
    in_flight : tuple of tuple of int, or None
        The batches the running run has handed to its workers and not yet committed, each its
        scenario indices (None: not running, or a progress file that does not record them).
    workers : int or None
        Batches the running run runs at once.
    """

    path: Path
    total: int
    ok: int
    failed: int
    running: bool
    rate_per_minute: float | None = None
    seconds_left: float | None = None
    updated: datetime.datetime | None = None
    pid: int | None = None
    host: str | None = None
    note: str = ""
    last_commit: datetime.datetime | None = None
    last_index: int | None = None
    in_flight: tuple[tuple[int, ...], ...] | None = None
    workers: int | None = None

    @property
    def done(self) -> int:
        """Scenarios committed (ok or failed)."""
        return self.ok + self.failed

    @property
    def pending(self) -> int:
        """Scenarios still to run."""
        return self.total - self.done


def _read_progress(path: Path) -> dict | None:
    """The progress file's record, checked field by field; None if there is none (or it is not one).

    Raises
    ------
    CampaignError
        A progress file (its ``format``) whose fields are missing or of the wrong type: one line
        naming the file and the key.
    """
    file = progress_path(path)
    try:
        record = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("format") != PROGRESS_FORMAT:
        return None
    _check_record(file, path, record)
    return record


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_time(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0


def _check_record(file: Path, dataset: Path, r: dict) -> None:
    """Every field of a progress file of the right ``format``, by type and range (see the module's docstring)."""
    def fail(key: str, expected: str, value=None, missing: bool = False):
        got = "nothing (no such key)" if missing else _shown(value)
        return CampaignError(f"{file}: key {key!r}: expected {expected}, got {got}; not a progress file as "
                             f"maglevsim writes it: if no run is writing {dataset.name}, remove it")

    required = {"pid": (lambda v: _is_int(v) and v > 0, "a process id (a whole number > 0)"),
                "host": (lambda v: isinstance(v, str) and v != "", "a host name (text)"),
                "started": (_is_time, "a Unix time in seconds (a number >= 0)"),
                "updated": (_is_time, "a Unix time in seconds (a number >= 0)"),
                "total": (lambda v: _is_int(v) and v >= 0, "a number of scenarios (a whole number >= 0)")}
    for key in ("ok", "failed", "ok_at_start", "failed_at_start"):
        required[key] = (lambda v: _is_int(v) and 0 <= v <= r["total"],
                         f"a number of scenarios from 0 to the total, {r.get('total')}")
    for key, (good, expected) in required.items():
        if key not in r:
            raise fail(key, expected, missing=True)
        if not good(r[key]):
            raise fail(key, expected, r[key])
    if r["ok"] + r["failed"] > r["total"]:
        raise fail("failed", f"at most total - ok = {r['total'] - r['ok']} scenarios", r["failed"])
    for key in ("ok", "failed"):
        if r[f"{key}_at_start"] > r[key]:
            raise fail(f"{key}_at_start", f"at most {key} = {r[key]} scenarios", r[f"{key}_at_start"])
    if "dataset" in r and not isinstance(r["dataset"], str):
        raise fail("dataset", "the dataset's file name (text)", r["dataset"])
    if r.get("process_start") is not None and not isinstance(r["process_start"], str):
        raise fail("process_start", "the process's start (text \"BOOT_ID:TICKS\") or null", r["process_start"])
    if r.get("workers") is not None and not (_is_int(r["workers"]) and r["workers"] >= 1):
        raise fail("workers", "a number of workers (a whole number >= 1) or null", r["workers"])
    def index(v) -> bool:
        return _is_int(v) and 0 <= v < r["total"]

    flight = r.get("in_flight", [])
    if not (isinstance(flight, list) and all(isinstance(b, list) and all(index(i) for i in b) for b in flight)):
        raise fail("in_flight", f"a list of batches, each a list of scenario indices from 0 to {r['total'] - 1}",
                   flight)
    last = r.get("last_commit")
    if last is not None:
        if not isinstance(last, dict):
            raise fail("last_commit", "a table of index, status and time, or null", last)
        for key, good, expected in (("index", index, f"a scenario index from 0 to {r['total'] - 1}"),
                                    ("status", lambda v: v in ("ok", "failed"), '"ok" or "failed"'),
                                    ("time", _is_time, "a Unix time in seconds (a number >= 0)")):
            if key not in last:
                raise fail(f"last_commit.{key}", expected, missing=True)
            if not good(last[key]):
                raise fail(f"last_commit.{key}", expected, last[key])


def _shown(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _alive_here(record: dict) -> bool:
    """Whether the progress file's run is a live process of this machine: the process that wrote it.

    A process of the file's ``pid`` that started at another time than the recorded
    ``process_start`` is a later process given the same number: the run is gone.
    """
    if record["host"] != socket.gethostname():
        return False
    pid = record["pid"]
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OverflowError:
        return False
    except OSError:                    # PermissionError: another user's process, checked below
        pass
    recorded = record.get("process_start")
    if recorded is None:
        return True                    # a writer where /proc does not tell: the pid's existence is all we know
    now = process_start(pid)
    return now is None or now == recorded


def _from_progress(path: Path, r: dict) -> CampaignStatus:
    ok, failed, total = r["ok"], r["failed"], r["total"]
    ran = ok + failed - r["ok_at_start"] - r["failed_at_start"]
    last = r.get("last_commit")
    until = float(last["time"]) if last is not None else float(r["updated"])
    elapsed = until - float(r["started"])
    rate = 60.0 * ran / elapsed if ran > 0 and elapsed > 0 else None
    pending = total - ok - failed
    left = 0.0 if pending == 0 else (60.0 * pending / rate if rate else None)
    utc = datetime.timezone.utc
    updated = datetime.datetime.fromtimestamp(float(r["updated"]), utc)
    flight = tuple(tuple(b) for b in r["in_flight"]) if "in_flight" in r else None
    return CampaignStatus(path, total, ok, failed, True, rate, left, updated, r["pid"], r["host"],
                          last_commit=datetime.datetime.fromtimestamp(until, utc) if last is not None else None,
                          last_index=last["index"] if last is not None else None,
                          in_flight=flight, workers=r.get("workers"))


def _from_dataset(path: Path) -> tuple[int, int, int]:
    """``(total, ok, failed)`` read from the dataset itself (read-only)."""
    from .store import _status, check_format, open_dataset, scenario_name

    with open_dataset(path, "r") as f:
        check_format(f, path)
        total = int(f.attrs["scenarios"])
        scenarios = f["scenarios"]
        status = [_status(scenarios[scenario_name(i, total)]) if scenario_name(i, total) in scenarios else None
                  for i in range(total)]
    return total, status.count("ok"), status.count("failed")


def campaign_status(path: str | os.PathLike) -> CampaignStatus:
    """How far the campaign dataset ``path`` is, also while a run writes it.

    While the run is alive, its progress file is read (see the module's docstring); else the
    dataset itself, read-only. A run on another machine cannot be told alive from here: its
    progress file is read if the dataset is locked. The dataset is open for no longer than it
    takes to read the statuses (a run started on it in that moment is told that it is being
    written by another process).

    Parameters
    ----------
    path : str or os.PathLike
        The campaign dataset (HDF5) written by ``maglevsim campaign``.

    Returns
    -------
    CampaignStatus

    Raises
    ------
    CampaignError
        No such dataset; not a campaign dataset; being written by a process that keeps no
        progress file (a maglevsim before it had one).
    """
    path = Path(path)
    if path.is_dir():
        raise CampaignError(f"{path}: is a folder; expected a campaign dataset (the HDF5 file of --out)")
    if not path.exists():
        raise CampaignError(f"{path}: no such campaign dataset")
    record = _read_progress(path)
    if record is not None and _alive_here(record):
        return _from_progress(path, record)
    try:
        total, ok, failed = _from_dataset(path)
    except CampaignError as exc:
        if "being written by another process" not in str(exc):
            raise
        record = _read_progress(path)            # the run may have started meanwhile, or run elsewhere
        if record is not None:
            return _from_progress(path, record)
        raise CampaignError(f"{path}: is being written by a process that keeps no progress file (a maglevsim "
                            f"before 'maglevsim status'); its status can be read once it ends") from None
    note = ""
    pending = total - ok - failed
    if record is not None:
        last = record.get("last_commit")
        when = datetime.datetime.fromtimestamp(float(last["time"] if last else record["updated"]),
                                               datetime.timezone.utc)
        reused = (record["host"] == socket.gethostname() and record.get("process_start") is not None
                  and process_start(record["pid"]) not in (None, record["process_start"]))
        note = (f"the run that wrote it (pid {record['pid']} on {record['host']}, last commit "
                f"{when.isoformat(timespec='seconds')}) stopped without closing it (killed?)"
                + (f"; pid {record['pid']} is now another process" if reused else ""))
    if pending:
        note = (note + "; " if note else "") + f"{pending} scenarios still to run: run the campaign again to do them"
    return CampaignStatus(path, total, ok, failed, False, note=note)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    if seconds < 86400:
        return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"
    return f"{seconds // 86400} d {seconds % 86400 // 3600:02d} h"


def status_text(st: CampaignStatus, now: float | None = None) -> str:
    """The status as lines ``key: value``, as ``maglevsim status`` prints it.

    Parameters
    ----------
    st : CampaignStatus
    now : float, optional, [s]
        The present, in Unix time (for how long ago the last commit was; default: the clock).

    Returns
    -------
    str
        ``dataset``, ``state``, ``done``, ``ok``, ``failed``, ``pending``, ``rate`` (scenarios
        per minute, or ``-``), ``time left`` (or ``-``); for a running run whose progress file
        records them, ``last commit`` (the scenario, its status, when and how long ago) and
        ``in flight`` (the batches handed to the workers and not yet committed); and ``note`` if
        there is one.
    """
    now = time.time() if now is None else now
    if st.running:
        ago = max(0.0, now - st.updated.timestamp()) if st.updated is not None else math.nan
        state = f"running (pid {st.pid} on {st.host}; last update {_duration(ago)} ago)"
    else:
        state = "finished" if st.pending == 0 else "not running"
    lines = [f"dataset: {st.path}", f"state: {state}", f"done: {st.done} of {st.total}", f"ok: {st.ok}",
             f"failed: {st.failed}", f"pending: {st.pending}",
             f"rate: {f'{st.rate_per_minute:.3g} scenarios/min' if st.rate_per_minute else '-'}",
             f"time left: {'-' if st.seconds_left is None else _duration(st.seconds_left)}"]
    if st.running and st.in_flight is not None:
        if st.last_commit is None:
            lines.append("last commit: none yet by this run")
        else:
            stamp = st.last_commit.isoformat(timespec="seconds").replace("+00:00", "Z")
            lines.append(f"last commit: scenario {st.last_index} at {stamp} "
                         f"({_duration(max(0.0, now - st.last_commit.timestamp()))} ago)")
        lines.append(f"in flight: {_flight_text(st.in_flight, st.workers)}")
    if st.note:
        lines.append(f"note: {st.note}")
    return "\n".join(lines)


def _ranges(indices) -> str:
    """``[4, 5, 6, 9]`` as ``"4-6, 9"``."""
    parts, run = [], []
    for i in indices:
        if run and i == run[-1] + 1:
            run.append(i)
            continue
        if run:
            parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else f"{run[0]}")
        run = [i]
    if run:
        parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else f"{run[0]}")
    return ", ".join(parts)


#: Batches ``status`` lists by their scenarios; more are counted.
SHOWN_BATCHES = 6


def _flight_text(batches: tuple[tuple[int, ...], ...], workers: int | None) -> str:
    """``"5 scenarios in 3 batches for 2 workers: 5 | 6-7 | 8-9"``, or ``"none"``."""
    if not batches:
        return "none"
    n = sum(len(b) for b in batches)
    head = (f"{n} scenario{'s' if n != 1 else ''} in {len(batches)} batch{'es' if len(batches) != 1 else ''}"
            + (f" for {workers} worker{'s' if workers != 1 else ''}" if workers else ""))
    shown = " | ".join(_ranges(b) for b in batches[:SHOWN_BATCHES])
    more = f" | and {len(batches) - SHOWN_BATCHES} more" if len(batches) > SHOWN_BATCHES else ""
    return f"{head}: {shown}{more}"
