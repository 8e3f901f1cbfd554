"""Campaign faults made real: two runs on one new dataset, a truncated file, a read-only disk, a
planted spool, bad or silent Dask schedulers, a campaign too big for its disk, a dataset where
everything failed, a full disk (injected, and a real 2 MB tmpfs)."""

import errno
import json
import os
import pickle
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np
import pytest

import maglevsim
from maglevsim.campaign import load_campaign, recover_store, run_campaign, score_campaign
from maglevsim.campaign import execute, store
from maglevsim.campaign import spool as spool_format
from maglevsim.cli import main
from maglevsim.errors import CampaignError

from test_campaign import BASE, assert_same_dataset, write_campaign

pytestmark = pytest.mark.slow          # real processes, signals and file systems: seconds each

# the copy of the package this test process imports (an installed one, or src/ when editable), so that
# the processes a test starts share its compiled kernels' disk cache
SRC = str(Path(maglevsim.__file__).resolve().parents[1])

FAULT_BASE = BASE.replace('duration = "1 s"', 'duration = "0.5 s"')
FAULT_CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 16
seed = 11

[vary]
"run.speed" = { uniform = ["5 m/s", "30 m/s"] }
"noise.gap" = { choice = ["1 um", "2 um"] }
"vehicle.K_p" = { choice = ["7.3 V/V", "7.3 V/V", "7.3 V/V", "1 V/V"] }    # 1 V/V: an unstable loop
"""


@pytest.fixture(scope="module")
def fault_reference(tmp_path_factory):
    """The small campaign run uninterrupted, in this process."""
    folder = tmp_path_factory.mktemp("faults")
    c = write_campaign(folder, FAULT_CAMPAIGN, FAULT_BASE)
    summary = run_campaign(load_campaign(c), folder / "reference.h5", workers=1)
    assert 0 < summary.failed < summary.total
    return c, folder / "reference.h5", summary


def _env(gate: Path | None = None, **extra):
    path = [str(gate)] if gate else []
    path += [SRC] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return dict(os.environ, PYTHONPATH=os.pathsep.join(path), **extra)


def _one_line(err: str, *parts, bar: bool = False):
    """``err`` is one line holding ``parts`` (after the progress bar's, with ``bar``)."""
    assert "Traceback" not in err, err
    if bar:
        err = err.rstrip("\n").rsplit("\n", 1)[-1] + "\n"
        assert err.startswith("maglevsim "), err
    assert err.count("\n") == 1, err
    for part in parts:
        assert part in err, (part, err)


@pytest.fixture(autouse=True)
def _writable_again(tmp_path):
    yield
    for p in [tmp_path, *tmp_path.rglob("*")]:      # so that pytest can remove what a test made read-only
        if p.is_dir() and not p.is_symlink():
            p.chmod(0o755)


# -- 1. two runs on one new dataset ------------------------------------------------------------------------------
# Both processes wait at a file barrier (each touches arrived-PID, then waits for two); then both run the
# same campaign into the same new dataset. Scenarios are held until ``released`` exists, which the test
# creates only once one process has ended: whichever created the dataset cannot finish before the other
# has tried and failed, whatever the timing.
BARRIER = """\
import os, time

_gate = os.environ.get("MAGLEVSIM_TEST_BARRIER")
if _gate:
    open(os.path.join(_gate, f"arrived-{os.getpid()}"), "w").close()
    while sum(n.startswith("arrived-") for n in os.listdir(_gate)) < 2:
        time.sleep(0.005)
    import maglevsim.campaign.worker as _worker
    _run_one = _worker.run_one

    def run_one(job, index):
        while not os.path.exists(os.path.join(_gate, "released")):
            time.sleep(0.01)
        return _run_one(job, index)

    _worker.run_one = run_one
"""


def test_two_runs_started_together_on_a_new_dataset_one_runs_the_other_is_refused(fault_reference, tmp_path):
    c, ref, _ = fault_reference
    gate = tmp_path / "gate"
    gate.mkdir()
    (gate / "sitecustomize.py").write_text(BARRIER)
    out = tmp_path / "both.h5"
    cmd = [sys.executable, "-m", "maglevsim.cli", "campaign", str(c), "--out", str(out), "--workers", "1"]
    env = _env(gate, MAGLEVSIM_TEST_BARRIER=str(gate))
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
             for _ in range(2)]
    deadline = time.monotonic() + 120
    while all(p.poll() is None for p in procs) and time.monotonic() < deadline:
        time.sleep(0.01)
    first = [p for p in procs if p.poll() is not None]
    assert len(first) == 1, "neither run ended before the scenarios were released"
    loser, (winner,) = first[0], [p for p in procs if p is not first[0]]
    _, err = loser.communicate(timeout=10)
    assert loser.returncode == 2
    _one_line(err, f"{out} is being written by another process")
    (gate / "released").touch()
    _, err = winner.communicate(timeout=300)
    assert winner.returncode == 0, err
    assert_same_dataset(out, ref)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["both.h5", "gate"]     # no temporary file left


def test_a_dataset_created_under_a_running_campaign_is_not_replaced(fault_reference, tmp_path, monkeypatch):
    """The exclusive creation itself: a name taken while the skeleton was written is left alone."""
    c, _, _ = fault_reference
    campaign = load_campaign(c)
    out = tmp_path / "taken.h5"
    real = store._write_skeleton

    def slow(f, camp):                       # another run creates the dataset meanwhile
        real(f, camp)
        with h5py.File(out, "w") as g:
            real(g, camp)
            g.attrs["marker"] = 1

    monkeypatch.setattr(store, "_write_skeleton", slow)
    with store.CampaignStore(out, campaign) as st:
        assert st.pending() == list(range(16))
    monkeypatch.undo()
    with h5py.File(out, "r") as f:
        assert f.attrs["marker"] == 1          # the other's file, opened, not overwritten
    assert [p.name for p in tmp_path.iterdir()] == ["taken.h5"]


# -- 2. a truncated dataset ----------------------------------------------------------------------------------------
def test_truncated_dataset_is_named_as_such_and_its_finished_scenarios_recovered(fault_reference, tmp_path, capsys):
    c, ref, summary = fault_reference
    cut = tmp_path / "cut.h5"
    data = ref.read_bytes()
    cut.write_bytes(data[:int(0.6 * len(data))])               # a copy cut short
    with pytest.raises(CampaignError) as info:
        run_campaign(load_campaign(c), cut, workers=1)
    message = str(info.value)
    assert "truncated" in message and str(cut) in message and "another process" not in message
    assert "recover_store" in message and "\n" not in message
    with pytest.raises(CampaignError, match="truncated"):
        score_campaign(cut, "model", workers=1)
    assert main(["score-campaign", str(cut), "--method", "model"]) == 2
    _one_line(capsys.readouterr().err, str(cut), "truncated")
    # the recovery: what is whole is kept, the rest redone, and the result is the uninterrupted run's
    new = tmp_path / "new.h5"
    kept, lost = recover_store(cut, new)
    assert 0 < kept < summary.total and kept + lost <= summary.total
    assert cut.read_bytes() == data[:int(0.6 * len(data))]      # the damaged file is left as it was
    again = run_campaign(load_campaign(c), new, workers=1)
    assert again.ran == summary.total - kept
    assert_same_dataset(new, ref)


def test_not_a_campaign_dataset_gets_one_line(fault_reference, tmp_path, capsys):
    c, ref, _ = fault_reference
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all" * 100)
    for call in (lambda: run_campaign(load_campaign(c), junk, workers=1), lambda: score_campaign(junk, "model")):
        with pytest.raises(CampaignError, match="not an HDF5 file"):
            call()
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(CampaignError, match="not a maglevsim campaign dataset"):
        score_campaign(other, "model")
    future = tmp_path / "future.h5"
    shutil.copyfile(ref, future)
    with h5py.File(future, "r+") as f:
        f.attrs["format_version"] = np.int64(4)
    for call in (lambda: run_campaign(load_campaign(c), future, workers=1), lambda: score_campaign(future, "model")):
        with pytest.raises(CampaignError, match="format 4, this maglevsim reads formats 1, 2, 3 and writes format 3"):
            call()
    assert main(["score-campaign", str(future), "--method", "model"]) == 2
    _one_line(capsys.readouterr().err, str(future), "format 3")


# -- 3. a finished dataset on a read-only disk ------------------------------------------------------------------------
@contextmanager
def read_only_view(folder: Path):
    """``folder`` bind-mounted read-only (a real read-only file system), or a skip saying why not."""
    view = Path(tempfile.mkdtemp(prefix="maglevsim-ro-"))
    try:
        r = subprocess.run(["mount", "--bind", str(folder), str(view)], capture_output=True, text=True)
        if r.returncode:
            pytest.skip(f"cannot bind-mount here ({r.stderr.strip()}); the read-only code path is tested as "
                        f"another user instead")
        try:
            r = subprocess.run(["mount", "-o", "remount,ro,bind", str(view)], capture_output=True, text=True)
            assert r.returncode == 0, r.stderr
            with pytest.raises(OSError) as info:
                (view / "probe").write_text("x")
            assert info.value.errno == errno.EROFS
            yield view
        finally:
            subprocess.run(["umount", str(view)], check=True)
    finally:
        view.rmdir()


def test_finished_dataset_on_a_read_only_mount_is_reported_complete(fault_reference, tmp_path):
    c, ref, summary = fault_reference
    folder = tmp_path / "disk"
    folder.mkdir()
    shutil.copyfile(ref, folder / "d.h5")
    shutil.copyfile(ref, folder / "half.h5")
    with h5py.File(folder / "half.h5", "r+") as f:
        f["scenarios/000002"].attrs.modify("status", b"pending")
    with read_only_view(folder) as view:
        done = run_campaign(load_campaign(c), view / "d.h5", workers=2)
        assert (done.ran, done.ok, done.failed) == (0, summary.ok, summary.failed)
        done = run_campaign(load_campaign(c), view / "d.h5", scheduler="tcp://127.0.0.1:9")   # nothing to run on it
        assert (done.ran, done.ok, done.failed) == (0, summary.ok, summary.failed)
        scores = score_campaign(view / "d.h5", "double-integration", workers=1)
        assert len(scores.per_scenario) == summary.ok
        with pytest.raises(CampaignError) as info:
            run_campaign(load_campaign(c), view / "half.h5", workers=1)
        message = str(info.value)
        assert "read-only file system" in message and "1 of its 16 scenarios are still to run" in message
        assert not (view / ".d.h5.spool").exists()


def test_finished_dataset_read_only_by_permissions_is_reported_complete(fault_reference, tmp_path, monkeypatch):
    """Files 0444 in a folder 0555. Root ignores those modes (and the interpreter here is not readable by
    another user to run as one), so as root this checks that only read-only opens happen and that
    nothing in the folder changes; the read-only mount test above makes the write fail for real."""
    c, ref, summary = fault_reference
    folder = tmp_path / "c"
    shutil.copytree(c.parent, folder, ignore=shutil.ignore_patterns("*.h5"))
    shutil.copyfile(ref, folder / "d.h5")
    shutil.copyfile(ref, folder / "half.h5")
    with h5py.File(folder / "half.h5", "r+") as f:
        f["scenarios/000002"].attrs.modify("status", b"pending")
    for p in folder.iterdir():
        p.chmod(0o444)
    folder.chmod(0o555)
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in folder.iterdir()}
    modes = []
    real = store.h5py.File

    def spy(path, mode, *args, **kwargs):
        modes.append(mode)
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(store.h5py, "File", spy)
    try:
        done = run_campaign(load_campaign(folder / "c.toml"), folder / "d.h5", workers=2)
        assert (done.ran, done.ok, done.failed) == (0, summary.ok, summary.failed)
        assert len(score_campaign(folder / "d.h5", "double-integration", workers=1).per_scenario) == summary.ok
        assert modes == ["r", "r"]
        if os.getuid() != 0:
            with pytest.raises(CampaignError, match=r"permission denied.*1 of its 16 scenarios are still to run"):
                run_campaign(load_campaign(folder / "c.toml"), folder / "half.h5", workers=1)
        after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in folder.iterdir()}
        assert after == before                            # nothing written, nothing replaced, nothing added
    finally:
        folder.chmod(0o755)


# -- 4. the spool ----------------------------------------------------------------------------------------------------
class _Evil:
    """Unpickled, it creates the file ``marker``: proof that a planted pickle ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_spool_folder_another_user_could_write_is_refused(fault_reference, tmp_path):
    c, _, _ = fault_reference
    camp = load_campaign(c)
    out = tmp_path / "d.h5"
    spool = tmp_path / ".d.h5.spool"
    spool.mkdir()
    spool.chmod(0o777)
    with pytest.raises(CampaignError) as info:
        run_campaign(camp, out, workers=2)
    message = str(info.value)
    assert str(spool) in message and "mode 0777" in message and "\n" not in message
    spool.rmdir()
    spool.symlink_to(tmp_path)
    with pytest.raises(CampaignError, match="symbolic link"):
        run_campaign(camp, out, workers=2)
    spool.unlink()
    if os.getuid() == 0:                                 # a folder of another user's, private to them
        spool.mkdir(mode=0o700)
        os.chown(spool, 65534, 65534)
        with pytest.raises(CampaignError, match="belongs to user id 65534"):
            run_campaign(camp, out, workers=2)
        spool.rmdir()
    with h5py.File(out, "r") as f:                     # the dataset was made, nothing ran
        assert {store.read_text(g.attrs["status"]) for g in f["scenarios"].values()} == {"pending"}


def test_planted_pickles_are_never_loaded(fault_reference, tmp_path):
    c, ref, _ = fault_reference
    marker = tmp_path / "code-ran"
    pickled = tmp_path / "batch-0-evil.npz"
    pickled.write_bytes(pickle.dumps([_Evil(marker)]))
    with pytest.raises(CampaignError, match="not a batch of outcomes"):
        spool_format.read_outcomes(pickled)
    in_npz = tmp_path / "batch-1-evil.npz"
    meta = json.dumps([{"index": 0, "status": "ok", "reason": "", "drawn": {}, "seeds": {}, "scenario": "",
                        "tables": {"measured": {"names": ["t"], "units": ["s"]}}, "timings": {}}])
    with open(in_npz, "wb") as f:                       # an object array: numpy pickles it into the file
        np.savez(f, meta=np.frombuffer(meta.encode(), dtype=np.uint8),
                 **{"0.measured.0": np.array([_Evil(marker)], dtype=object)})
    with pytest.raises(CampaignError, match="not a batch of outcomes"):
        spool_format.read_outcomes(in_npz)
    assert not marker.exists()
    pickle.loads(pickled.read_bytes())                   # the check above can fail: unpickled, it runs
    assert marker.exists()
    marker.unlink()
    # a spool of ours, left with planted files: the run empties it, reads only its workers' files
    spool = tmp_path / ".d.h5.spool"
    spool.mkdir(mode=0o700)
    for name in ("batch-0-aaaa.npz", "batch-0-bbbb.pickle"):
        shutil.copyfile(pickled, spool / name)
    shutil.copyfile(in_npz, spool / "batch-4-cccc.npz")
    summary = run_campaign(load_campaign(c), tmp_path / "d.h5", workers=2, batch=2)
    assert summary.ran == 16 and not marker.exists() and not spool.exists()
    assert_same_dataset(tmp_path / "d.h5", ref)


def test_outcomes_round_trip_through_the_spool_format(fault_reference, tmp_path):
    from maglevsim.campaign.worker import job_from_campaign, run_one

    c, _, _ = fault_reference
    job = job_from_campaign(load_campaign(c))
    outcomes = [run_one(job, i) for i in range(4)]
    assert {o.status for o in outcomes} == {"ok", "failed"}
    with open(tmp_path / "b.npz", "wb") as f:
        spool_format.write_outcomes(f, outcomes)
    back = spool_format.read_outcomes(tmp_path / "b.npz")
    for a, b in zip(outcomes, back):
        assert (a.index, a.status, a.reason, a.drawn, a.seeds, a.scenario) == \
            (b.index, b.status, b.reason, b.drawn, b.seeds, b.scenario)
        assert a.tables.keys() == b.tables.keys()
        for name in a.tables:
            ta, tb = a.tables[name], b.tables[name]
            assert (ta.names, ta.units) == (tb.names, tb.units)
            for x, y in zip(ta.columns, tb.columns):
                assert x.dtype == y.dtype
                np.testing.assert_array_equal(x, y)


# -- 5. schedulers ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("address, expected", [
    ("not a url", "expected scheme://host:port"),
    ("ftp://127.0.0.1:8786", "unknown protocol 'ftp'"),
    ("tcp://127.0.0.1", "expected a port number"),
    ("tcp://127.0.0.1:99999", "expected a port number"),
    ("tcp://127.0.0.1:port", "expected a port number"),
    ("tcp://no-such-host.invalid:8786", "unknown host 'no-such-host.invalid'"),
    ("tcp://127.0.0.1:9", "cannot reach the Dask scheduler"),
])
def test_bad_scheduler_address_fails_at_once_with_one_line(fault_reference, tmp_path, address, expected):
    c, _, _ = fault_reference
    start = time.monotonic()
    with pytest.raises(CampaignError) as info:
        run_campaign(load_campaign(c), tmp_path / "d.h5", scheduler=address)
    assert time.monotonic() - start < 10
    message = str(info.value)
    assert message.startswith(f"--scheduler {address}: ") and expected in message and "\n" not in message
    assert not (tmp_path / "d.h5").exists()                  # checked before the dataset is made


@pytest.mark.parametrize("address", ["not a url", "SILENT"])
def test_scheduler_errors_end_the_command_cleanly(fault_reference, tmp_path, address):
    """The whole command, to its exit: one line, exit code 2, no traceback (none from Client.__del__)."""
    c, _, _ = fault_reference
    silent = None
    if address == "SILENT":                                   # accepts connections, never answers
        silent = socket.socket()
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        conns = []
        threading.Thread(target=lambda: conns.append(silent.accept()), daemon=True).start()
    start = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "maglevsim.cli", "campaign", str(c), "--out", str(tmp_path / "d.h5"),
                        "--scheduler", address], capture_output=True, text=True, env=_env(), timeout=60)
    assert time.monotonic() - start < 30                     # startup included; 40 s and more before
    assert r.returncode == 2
    _one_line(r.stderr, f"--scheduler {address}")
    if silent is not None:
        assert "does not answer as a Dask scheduler" in r.stderr
        silent.close()


# -- 6. size ---------------------------------------------------------------------------------------------------------------
def test_a_campaign_too_big_for_one_dataset_is_refused_before_anything_is_written(tmp_path):
    c = load_campaign(write_campaign(tmp_path, FAULT_CAMPAIGN.replace("scenarios = 16", "scenarios = 100000000"),
                                     FAULT_BASE))
    start = time.monotonic()
    with pytest.raises(CampaignError) as info:
        run_campaign(c, tmp_path / "d.h5")
    assert time.monotonic() - start < 10
    message = str(info.value)
    assert "campaign.scenarios = 100000000" in message and "split it" in message and "TB" in message
    assert not (tmp_path / "d.h5").exists() and len(list(tmp_path.iterdir())) == 2


def test_size_estimate_bounds_the_real_dataset(tmp_path):
    """The estimate against real files: above the real size, and within 25 % of it."""
    camp = FAULT_CAMPAIGN.replace('"vehicle.K_p" = { choice = ["7.3 V/V", "7.3 V/V", "7.3 V/V", "1 V/V"] }', "")
    for duration, logging in (("0.5 s", None), ("2 s", "500 Hz")):
        base = FAULT_BASE.replace('"0.5 s"', f'"{duration}"')
        if logging:
            base = base.replace("seed = 5", f'seed = 5\nlogging_rate = "{logging}"')
        folder = tmp_path / duration.replace(" ", "")
        c = load_campaign(write_campaign(folder, camp, base))
        run_campaign(c, folder / "d.h5", workers=1)
        index, per = execute.estimate_size(c)
        real = (folder / "d.h5").stat().st_size
        estimate = index + c.scenarios * per
        assert real <= estimate <= 1.25 * real, (duration, real, estimate)


@contextmanager
def small_disk(size: str):
    """A real tmpfs of ``size``, or a skip saying why it could not be mounted."""
    folder = Path(tempfile.mkdtemp(prefix="maglevsim-disk-"))
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True,
                       text=True)
    if r.returncode:
        folder.rmdir()
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}); the injected ENOSPC test covers "
                    f"the code path")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)
        folder.rmdir()


def test_a_campaign_bigger_than_the_free_space_is_refused_with_both_numbers(fault_reference):
    """A real 1 MB tmpfs, and a campaign of about 2.5 MB."""
    c, _, _ = fault_reference
    with small_disk("1m") as disk:
        with pytest.raises(CampaignError) as info:
            run_campaign(load_campaign(c), disk / "d.h5", workers=1)
        message = str(info.value)
        assert f"the disk of {disk} has 1.05 MB free" in message and "needs about" in message
        assert not list(disk.iterdir())


# -- 7. scoring a dataset where everything failed ----------------------------------------------------------------------
def test_scoring_a_dataset_where_every_scenario_failed_says_so(tmp_path, capsys):
    camp = FAULT_CAMPAIGN.replace("scenarios = 16", "scenarios = 5").replace(
        '{ choice = ["7.3 V/V", "7.3 V/V", "7.3 V/V", "1 V/V"] }', '{ choice = ["1 V/V"] }')
    c = load_campaign(write_campaign(tmp_path, camp, FAULT_BASE))
    out = tmp_path / "d.h5"
    summary = run_campaign(c, out, workers=1)
    assert summary.failed == 5
    with pytest.raises(CampaignError) as info:
        score_campaign(out, "model", workers=1)
    message = str(info.value)
    reason = summary.failures[0][1]
    assert "no scenario succeeded" in message and "5 failed" in message and f"scenario 0: {reason}" in message
    assert main(["score-campaign", str(out), "--method", "model"]) == 2
    _one_line(capsys.readouterr().err, "no scenario succeeded")
    assert not list(tmp_path.glob("*.csv"))
    empty = tmp_path / "e.h5"
    store.create_store(empty, c)
    with pytest.raises(CampaignError, match="no scenario has run yet"):
        score_campaign(empty, "model")


# -- 8. a full disk -------------------------------------------------------------------------------------------------------------
def test_injected_enospc_names_the_dataset_and_the_run_resumes(fault_reference, tmp_path, monkeypatch, capsys):
    c, ref, _ = fault_reference
    out = tmp_path / "d.h5"
    real = h5py.File.flush
    calls = []

    def flush(self):
        calls.append(1)
        if len(calls) == 9:                               # inside the fifth commit, its data written
            raise OSError(errno.ENOSPC, "Can't write data (file write failed: errno = 28, error message = "
                                        "'No space left on device')")
        return real(self)

    monkeypatch.setattr(h5py.File, "flush", flush)
    assert main(["campaign", str(c), "--out", str(out), "--workers", "1"]) == 2
    monkeypatch.undo()
    _one_line(capsys.readouterr().err, f"{out}: cannot write (the disk is full", "the finished scenarios are kept", bar=True)
    with h5py.File(out, "r") as f:
        status = [store.read_text(f["scenarios"][f"{i:06d}"].attrs["status"]) for i in range(16)]
    assert status.count("pending") == 12
    summary = run_campaign(load_campaign(c), out, workers=1)
    assert summary.ran == 12
    assert_same_dataset(out, ref)


def test_a_real_full_disk_names_the_dataset_and_the_run_resumes(fault_reference, monkeypatch):
    """A real 5 MB tmpfs: the commits stop, before HDF5 writes into a full disk (it does not recover
    from a write that fails half-way), with the margin of CampaignStore.MARGIN kept free."""
    c, ref, summary = fault_reference
    assert 1.5e6 < ref.stat().st_size and store.CampaignStore.MARGIN == 4 << 20
    with small_disk("5m") as disk:
        out = disk / "d.h5"
        # past the up-front check (it would refuse this campaign), to reach the disk filling up
        monkeypatch.setattr(execute, "_check_size", lambda *args: None)
        with pytest.raises(CampaignError) as info:
            run_campaign(load_campaign(c), out, workers=2, batch=1)
        message = str(info.value)
        assert message.startswith(f"{out}: cannot write (the disk is full") and "finished scenarios are kept" in message
        # stopped near the margin: within a few scenarios' bytes of it (a scenario here is ~100 kB; HDF5's
        # free-space reuse makes the last step vary, so five of them, not one)
        per_scenario = ref.stat().st_size / summary.total
        assert shutil.disk_usage(disk).free < store.CampaignStore.MARGIN + max(300_000, 5 * per_scenario)
        subprocess.run(["mount", "-o", "remount,size=20m", str(disk)], check=True)
        again = run_campaign(load_campaign(c), out, workers=1)
        assert 0 < again.ran < summary.total
        assert_same_dataset(out, ref)
        assert sorted(p.name for p in disk.iterdir()) == ["d.h5"]
