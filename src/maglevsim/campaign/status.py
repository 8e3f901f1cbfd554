"""Watching a campaign: how far a dataset is, read safely while a run writes it.

While a run writes its dataset, HDF5's lock keeps every other process out of the file (h5py and
``h5ls`` fail with "unable to lock file"), and a reader that turns locking off sees the file as
it was at some earlier flush, or half-way through one ("addr overflow"). HDF5's single-writer
mode (SWMR) does not fit either: it forbids new objects once it starts, and every commit makes
a scenario's tables. So the run keeps a small progress file beside the dataset::

    .DATASET.h5.progress.json   {"format": "maglevsim campaign progress", "pid", "host",
                                 "started", "updated" (Unix time [s]), "total", "ok", "failed",
                                 "ok_at_start", "failed_at_start"}

written whole under a temporary name and renamed over the old one (:func:`maglevsim.io.atomic_write_text`)
when the run opens the dataset and after every commit (once the scenario is in the file), and
removed when the run closes it. A reader sees the counts of the last commit, never half a file.

:func:`campaign_status` reads the progress file while its run is alive (same host: its process exists),
and otherwise the dataset itself (read-only, briefly: a finished, interrupted or killed run).
"""

from __future__ import annotations

import datetime
import json
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import CampaignError, MaglevError
from ..io import atomic_write_text

__all__ = ["CampaignStatus", "campaign_status", "status_text", "ProgressFile", "progress_path", "PROGRESS_FORMAT"]

PROGRESS_FORMAT = "maglevsim campaign progress"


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

    Written at once, then after every commit; :meth:`close` removes it. Best effort: a write
    that fails (a full disk) does not stop the campaign, the file then shows its last update.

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
        self.record = {"format": PROGRESS_FORMAT, "dataset": Path(dataset).name, "pid": os.getpid(),
                       "host": socket.gethostname(), "started": time.time(), "updated": time.time(),
                       "total": int(total), "ok": int(ok), "failed": int(failed),
                       "ok_at_start": int(ok), "failed_at_start": int(failed)}
        self._write()

    def committed(self, status: str) -> None:
        """Count one more scenario committed with ``status`` and rewrite the file.

        Parameters
        ----------
        status : {"ok", "failed"}
        """
        self.record[status] += 1
        self.record["updated"] = time.time()
        self._write()

    def _write(self) -> None:
        try:
            atomic_write_text(self.path, json.dumps(self.record) + "\n")
        except (OSError, MaglevError):
            pass

    def close(self) -> None:
        """Remove the file (the run is over)."""
        try:
            self.path.unlink(missing_ok=True)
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

    @property
    def done(self) -> int:
        """Scenarios committed (ok or failed)."""
        return self.ok + self.failed

    @property
    def pending(self) -> int:
        """Scenarios still to run."""
        return self.total - self.done


def _read_progress(path: Path) -> dict | None:
    """The progress file's record, or None if there is none (or it is not one)."""
    try:
        record = json.loads(progress_path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    keys = ("pid", "host", "started", "updated", "total", "ok", "failed", "ok_at_start", "failed_at_start")
    if not isinstance(record, dict) or record.get("format") != PROGRESS_FORMAT or any(k not in record for k in keys):
        return None
    return record


def _alive_here(record: dict) -> bool:
    """Whether the progress file's run is a live process of this machine."""
    if record["host"] != socket.gethostname():
        return False
    try:
        os.kill(int(record["pid"]), 0)
    except ProcessLookupError:
        return False
    except OSError:                    # PermissionError: another user's process
        return True
    return True


def _from_progress(path: Path, r: dict) -> CampaignStatus:
    ok, failed, total = int(r["ok"]), int(r["failed"]), int(r["total"])
    ran = ok + failed - int(r["ok_at_start"]) - int(r["failed_at_start"])
    elapsed = float(r["updated"]) - float(r["started"])
    rate = 60.0 * ran / elapsed if ran > 0 and elapsed > 0 else None
    pending = total - ok - failed
    left = 0.0 if pending == 0 else (60.0 * pending / rate if rate else None)
    updated = datetime.datetime.fromtimestamp(float(r["updated"]), datetime.timezone.utc)
    return CampaignStatus(path, total, ok, failed, True, rate, left, updated, int(r["pid"]), str(r["host"]))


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
        when = datetime.datetime.fromtimestamp(float(record["updated"]), datetime.timezone.utc)
        note = (f"the run that wrote it (pid {record['pid']} on {record['host']}, last commit "
                f"{when.isoformat(timespec='seconds')}) stopped without closing it (killed?)")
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
        per minute, or ``-``), ``time left`` (or ``-``), and ``note`` if there is one.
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
    if st.note:
        lines.append(f"note: {st.note}")
    return "\n".join(lines)
