"""`maglevsim status`: a running campaign watched from another process, its counts checked against the
scenarios in the dataset; after it ends; after it is killed; and its one-line errors.

The running campaign is held still by its own state, not by timing: a ``sitecustomize`` on the
child's path makes the writer wait, right after its ``PAUSE_AT``-th commit (the scenario flushed to
the file, the progress file replaced), until the test creates ``resume``; the test waits for the
``paused`` file that the writer leaves at that point. While it waits, the dataset on disk is exactly
what was committed, which the test reads with HDF5's locking off to count the statuses itself.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from maglevsim.campaign import CampaignStatus, campaign_status
from maglevsim.campaign.status import progress_path, status_text
from maglevsim.cli import main

from test_campaign_netcdf import BASE

CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 12
seed = 11

[vary]
"run.speed" = { uniform = ["5 m/s", "30 m/s"] }
"vehicle.K_p" = { choice = ["7.3 V/V", "7.3 V/V", "1 V/V"] }    # 1 V/V: an unstable loop, a failed scenario
"""
TOTAL = 12
PAUSE_AT = 5

PAUSE = """\
import os, time
_gate = os.environ.get("MAGLEVSIM_TEST_PAUSE")
if _gate:
    import maglevsim.campaign.store as _store
    _commit, _count = _store.CampaignStore.commit, [0]

    def commit(self, outcome):
        _commit(self, outcome)
        _count[0] += 1
        if _count[0] == int(os.environ["MAGLEVSIM_TEST_PAUSE_AT"]):
            open(os.path.join(_gate, "paused"), "w").close()
            while not os.path.exists(os.path.join(_gate, "resume")):
                time.sleep(0.01)

    _store.CampaignStore.commit = commit
"""


def _start(folder: Path, gate: Path) -> subprocess.Popen:
    """The campaign CLI in a child process, to pause after ``PAUSE_AT`` commits."""
    (folder / "base.toml").write_text(BASE)
    (folder / "c.toml").write_text(CAMPAIGN)
    gate.mkdir()
    (gate / "sitecustomize.py").write_text(PAUSE)
    env = dict(os.environ, MAGLEVSIM_TEST_PAUSE=str(gate), MAGLEVSIM_TEST_PAUSE_AT=str(PAUSE_AT),
               PYTHONPATH=os.pathsep.join(p for p in (str(gate), os.environ.get("PYTHONPATH")) if p))
    cmd = [sys.executable, "-m", "maglevsim.cli", "campaign", str(folder / "c.toml"), "--out",
           str(folder / "d.h5"), "--workers", "1"]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def _wait_paused(proc: subprocess.Popen, gate: Path) -> None:
    deadline = time.monotonic() + 300
    while not (gate / "paused").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert (gate / "paused").exists(), f"the campaign ended or stalled before {PAUSE_AT} commits ({proc.poll()})"


def _committed(path: Path) -> dict[str, int]:
    """The statuses in the file itself (read without HDF5's lock: only while the writer is held still)."""
    counts = {"pending": 0, "ok": 0, "failed": 0}
    with h5py.File(path, "r", locking=False) as f:
        for g in f["scenarios"].values():
            counts[g.attrs["status"]] += 1
    return counts


def _status_cli(path: Path, own_process: bool = False) -> dict[str, str]:
    """``maglevsim status``, its lines as a dict: in its own process as a user runs it, or in this one
    (:func:`maglevsim.cli.main`, the function the command calls)."""
    if own_process:
        out = subprocess.run([sys.executable, "-m", "maglevsim.cli", "status", str(path)], capture_output=True,
                             text=True, timeout=120)
        code, stdout, stderr = out.returncode, out.stdout, out.stderr
    else:
        import contextlib
        import io

        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = main(["status", str(path)])
        stdout, stderr = stdout.getvalue(), stderr.getvalue()
    assert code == 0 and stderr == "", stderr
    return dict(line.split(": ", 1) for line in stdout.strip().splitlines())


@pytest.mark.slow
def test_status_while_a_campaign_runs_and_after(tmp_path):
    gate = tmp_path / "gate"
    proc = _start(tmp_path, gate)
    try:
        _wait_paused(proc, gate)
        data = tmp_path / "d.h5"
        with pytest.raises(OSError, match="lock"):             # what a user met before: the file is locked
            h5py.File(data, "r")
        committed = _committed(data)
        assert committed["ok"] + committed["failed"] == PAUSE_AT and committed["pending"] == TOTAL - PAUSE_AT
        shown = _status_cli(data, own_process=True)
        assert shown["state"].startswith(f"running (pid {proc.pid} on ")
        assert shown["done"] == f"{PAUSE_AT} of {TOTAL}"
        assert (int(shown["ok"]), int(shown["failed"]), int(shown["pending"])) == (
            committed["ok"], committed["failed"], committed["pending"])
        rate = float(shown["rate"].removesuffix(" scenarios/min"))
        st = campaign_status(data)                              # the library, from this process
        assert st.running and (st.ok, st.failed, st.pending) == (committed["ok"], committed["failed"], 7)
        assert st.rate_per_minute == pytest.approx(rate, rel=1e-2)
        # the rate is this run's commits over its time so far, and the time left the rest at that rate
        assert st.seconds_left == pytest.approx(60 * (TOTAL - PAUSE_AT) / st.rate_per_minute)
        assert shown["time left"] != "-"
        # one process commits in order: the last commit is the highest scenario committed in the file, and the
        # scenarios shown in flight are among the pending ones
        with h5py.File(data, "r", locking=False) as f:
            done = sorted(int(g.attrs["index"]) for g in f["scenarios"].values() if g.attrs["status"] != "pending")
        assert shown["last commit"].startswith(f"scenario {done[-1]} at ") and shown["last commit"].endswith(" ago)")
        assert st.in_flight and not {i for b in st.in_flight for i in b} & set(done)
        assert shown["in flight"].startswith(f"{sum(map(len, st.in_flight))} scenario")
    finally:
        (gate / "resume").touch()
        proc.wait(300)
    assert proc.returncode == 0
    assert not progress_path(tmp_path / "d.h5").exists()       # removed when the run closed the dataset
    with h5py.File(tmp_path / "d.h5", "r") as f:
        statuses = [g.attrs["status"] for g in f["scenarios"].values()]
    shown = _status_cli(tmp_path / "d.h5")
    assert shown["state"] == "finished" and shown["done"] == f"{TOTAL} of {TOTAL}" and shown["pending"] == "0"
    assert (int(shown["ok"]), int(shown["failed"])) == (statuses.count("ok"), statuses.count("failed"))
    assert statuses.count("failed") > 0 and shown["rate"] == "-" and "note" not in shown


@pytest.mark.slow
def test_status_after_the_campaign_was_killed(tmp_path):
    gate = tmp_path / "gate"
    proc = _start(tmp_path, gate)
    try:
        _wait_paused(proc, gate)
        committed = _committed(tmp_path / "d.h5")
        proc.send_signal(signal.SIGKILL)
        proc.wait(60)
    finally:
        (gate / "resume").touch()
    assert progress_path(tmp_path / "d.h5").exists()            # a kill leaves it behind
    st = campaign_status(tmp_path / "d.h5")
    assert not st.running and (st.ok, st.failed, st.pending) == (committed["ok"], committed["failed"], 7)
    assert st.rate_per_minute is None and "stopped without closing it" in st.note and "7 scenarios" in st.note
    shown = _status_cli(tmp_path / "d.h5")
    assert shown["state"] == "not running" and shown["time left"] == "-"


def test_status_text_of_a_running_campaign():
    import datetime

    now = 1_800_000_000.0
    st = CampaignStatus(Path("d.h5"), 100, 37, 3, True, 12.0, 300.0,
                        datetime.datetime.fromtimestamp(now - 4, datetime.timezone.utc), 4242, "node7")
    assert status_text(st, now=now).splitlines() == [
        "dataset: d.h5", "state: running (pid 4242 on node7; last update 4 s ago)", "done: 40 of 100", "ok: 37",
        "failed: 3", "pending: 60", "rate: 12 scenarios/min", "time left: 5 min 00 s"]


def test_status_errors_are_one_line(tmp_path, capsys):
    assert main(["status", str(tmp_path / "none.h5")]) == 2
    assert capsys.readouterr().err.strip() == f"maglevsim status: error: {tmp_path / 'none.h5'}: no such campaign dataset"
    (tmp_path / "x.h5").write_bytes(b"not hdf5")
    assert main(["status", str(tmp_path / "x.h5")]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err


def test_status_of_a_dataset_locked_by_a_writer_without_progress_file(tmp_path):
    """A process that holds the dataset open for writing and keeps no progress file (an older maglevsim)."""
    path = tmp_path / "d.h5"
    with h5py.File(path, "w") as f:
        f["x"] = 1
    holder = subprocess.Popen([sys.executable, "-c", "import h5py, sys\nf = h5py.File(sys.argv[1], 'r+')\n"
                               "print('open', flush=True)\nsys.stdin.read()", str(path)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "open\n"
        with pytest.raises(Exception, match="being written by a process that keeps no progress file"):
            campaign_status(path)
    finally:
        holder.stdin.close()
        holder.wait(60)


# -- what the run is doing: its last commit and the batches in flight, from its own state --------------------
def test_the_last_commit_and_the_batches_in_flight_follow_the_run(tmp_path, monkeypatch):
    """At every commit (the run's progress callback, in this process), ``status`` shows the batches handed out
    and not yet committed, and the scenario last committed with its time: both checked against what the run
    did, recorded here by wrapping the executor's ``submit`` and the store's ``commit`` (no timing involved)."""
    import datetime
    import time as clock

    from maglevsim.campaign import load_campaign, run_campaign
    from maglevsim.campaign.local import _Serial
    from maglevsim.campaign.store import CampaignStore

    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "c.toml").write_text(CAMPAIGN.replace("scenarios = 12", "scenarios = 7"))
    submitted, committed = [], []
    submit, commit = _Serial.submit, CampaignStore.commit

    def recording_submit(self, indices):
        submitted.append(list(indices))
        return submit(self, indices)

    def recording_commit(self, outcome):
        before = clock.time()
        commit(self, outcome)
        committed.append((outcome.index, before, clock.time()))

    monkeypatch.setattr(_Serial, "submit", recording_submit)
    monkeypatch.setattr(CampaignStore, "commit", recording_commit)
    seen = []

    def watch(done, total, failed):
        st = campaign_status(tmp_path / "d.h5")
        assert st.running and st.done == done == len(committed) and st.failed == failed and st.workers in (None, 1)
        gone = {i for i, _, _ in committed}
        expected = [tuple(i for i in b if i not in gone) for b in submitted]
        assert st.in_flight == tuple(b for b in expected if b)
        text = dict(line.split(": ", 1) for line in status_text(st).splitlines())
        if not committed:
            assert st.last_commit is None and text["last commit"] == "none yet by this run"
        else:
            index, before, after = committed[-1]
            assert st.last_index == index and text["last commit"].startswith(f"scenario {index} at ")
            assert before - 1e-5 <= st.last_commit.timestamp() <= after + 1e-5
            assert st.last_commit.tzinfo == datetime.timezone.utc
        seen.append(st.in_flight)

    summary = run_campaign(load_campaign(tmp_path / "c.toml"), tmp_path / "d.h5", workers=1, batch=2, progress=watch)
    assert summary.ran == 7 and len(seen) == 8
    assert submitted == [[0, 1], [2, 3], [4, 5], [6]]
    assert seen[0] == () and seen[1] == ((1,), (2, 3)) and seen[-1] == ()      # two batches handed out at once


def test_status_text_shows_the_last_commit_and_the_batches_in_flight():
    import datetime

    now = 1_800_000_000.0
    utc = datetime.timezone.utc
    st = CampaignStatus(Path("d.h5"), 100, 37, 3, True, 12.0, 300.0, datetime.datetime.fromtimestamp(now - 4, utc),
                        4242, "node7", last_commit=datetime.datetime.fromtimestamp(now - 11, utc), last_index=39,
                        in_flight=((40, 41, 42), (43, 44), (46,), (47, 48), (49, 50), (51, 52), (53, 55)), workers=4)
    lines = status_text(st, now=now).splitlines()
    assert lines[:8] == ["dataset: d.h5", "state: running (pid 4242 on node7; last update 4 s ago)", "done: 40 of 100",
                         "ok: 37", "failed: 3", "pending: 60", "rate: 12 scenarios/min", "time left: 5 min 00 s"]
    stamp = datetime.datetime.fromtimestamp(now - 11, utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    assert lines[8:] == [f"last commit: scenario 39 at {stamp} (11 s ago)",
                         ("in flight: 14 scenarios in 7 batches for 4 workers: 40-42 | 43-44 | 46 | 47-48 | 49-50 | "
                          "51-52 | and 1 more")]
    idle = CampaignStatus(Path("d.h5"), 10, 0, 0, True, None, None, datetime.datetime.fromtimestamp(now, utc), 1,
                          "h", in_flight=(), workers=2)
    assert status_text(idle, now=now).splitlines()[-2:] == ["last commit: none yet by this run", "in flight: none"]


# -- a pid given to another process ---------------------------------------------------------------------------
def _progress(pid, start, total=12, ok=5, failed=1) -> dict:
    import socket

    return {"format": "maglevsim campaign progress", "dataset": "d.h5", "pid": pid, "host": socket.gethostname(),
            "process_start": start, "started": 1_700_000_000.0, "updated": 1_700_000_060.0, "total": total,
            "ok": ok, "failed": failed, "ok_at_start": 0, "failed_at_start": 0,
            "last_commit": {"index": 0, "status": "ok", "time": 1_700_000_060.0}, "in_flight": [[total - 1]],
            "workers": 2}


def test_a_pid_reused_by_another_process_is_not_the_run(tmp_path):
    """A progress file left by a killed run whose pid now belongs to a live process (here: this test's own,
    with another start recorded) is not trusted: the dataset is read, and the note says why."""
    import json

    from maglevsim.campaign import load_campaign, run_campaign
    from maglevsim.campaign.status import process_start

    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "c.toml").write_text(CAMPAIGN.replace("scenarios = 12", "scenarios = 3"))
    run_campaign(load_campaign(tmp_path / "c.toml"), tmp_path / "d.h5", workers=1)
    me = process_start(os.getpid())
    assert me is not None and me.count(":") == 1
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        other = process_start(child.pid)                 # a later process: same boot, a later start
        assert other is not None and other.split(":")[0] == me.split(":")[0]
        assert int(other.split(":")[1]) >= int(me.split(":")[1]) and other != me
    finally:
        child.stdin.close()
        child.wait(60)
    progress = progress_path(tmp_path / "d.h5")
    progress.write_text(json.dumps(_progress(os.getpid(), me.split(":")[0] + ":1", total=3, ok=1, failed=0)))
    st = campaign_status(tmp_path / "d.h5")
    assert not st.running and st.done == 3 and st.in_flight is None
    assert f"pid {os.getpid()} is now another process" in st.note
    assert _status_cli(tmp_path / "d.h5")["state"] == "finished"
    progress.write_text(json.dumps(_progress(os.getpid(), me, total=3, ok=1, failed=0)))   # the writer itself
    st = campaign_status(tmp_path / "d.h5")
    assert st.running and (st.ok, st.failed, st.pid) == (1, 0, os.getpid()) and st.in_flight == ((2,),)


# -- a progress file of wrong types ---------------------------------------------------------------------------
BAD_FIELDS = [("pid", "4242"), ("pid", True), ("pid", -3), ("pid", 1.5), ("host", 7), ("started", "yesterday"),
              ("updated", None), ("updated", float("inf")), ("total", "12"), ("ok", 2.0), ("failed", [1]),
              ("ok", 13), ("ok_at_start", -1), ("failed_at_start", 9), ("process_start", 12), ("workers", 0),
              ("workers", "2"), ("in_flight", "6-7"), ("in_flight", [[6, "7"]]), ("in_flight", [[6, 12]]), ("last_commit", {"index": 12, "status": "ok", "time": 1.0}),
              ("last_commit", "5"), ("last_commit", {"index": 5, "status": "ok"}),
              ("last_commit", {"index": 5, "status": "done", "time": 1.0}), ("dataset", 3)]


@pytest.mark.parametrize("key, value", BAD_FIELDS, ids=[f"{k}={v!r}" for k, v in BAD_FIELDS])
def test_a_progress_file_of_wrong_types_is_one_line_naming_the_file_and_key(tmp_path, capsys, key, value):
    import json

    (tmp_path / "d.h5").write_bytes(b"")                 # the progress file is read before the dataset
    record = _progress(os.getpid(), None)
    if key == "failed_at_start":
        record["failed"] = 1
    if key == "updated" and value == float("inf"):
        text = json.dumps(record).replace('"updated": 1700000060.0', '"updated": Infinity')
    else:
        record[key] = value
        text = json.dumps(record)
    progress_path(tmp_path / "d.h5").write_text(text)
    assert main(["status", str(tmp_path / "d.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    name = key if key != "last_commit" or not isinstance(value, dict) else "last_commit."
    assert str(progress_path(tmp_path / "d.h5")) in err and f"key '{name}" in err, err


def test_a_progress_file_missing_a_key_names_it(tmp_path, capsys):
    import json

    (tmp_path / "d.h5").write_bytes(b"")
    record = _progress(os.getpid(), None)
    del record["ok_at_start"]
    progress_path(tmp_path / "d.h5").write_text(json.dumps(record))
    assert main(["status", str(tmp_path / "d.h5")]) == 2
    assert "key 'ok_at_start': expected a number of scenarios from 0 to the total, 12, got nothing" in \
        capsys.readouterr().err
