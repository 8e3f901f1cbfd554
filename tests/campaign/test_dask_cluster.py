"""A campaign on a real Dask cluster (``dask scheduler`` and ``dask worker`` processes on loopback)
that loses every worker it started with, and one that loses its scheduler.

The trigger is the dataset's own state: ``run_campaign``'s progress callback, called after each
commit with the count of committed scenarios, kills the workers (and waits for them to be gone)
before the next commit; no sleeps, no parsed output.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import maglevsim
from maglevsim.campaign import load_campaign, run_campaign
from maglevsim.errors import CampaignError

pytestmark = pytest.mark.slow

# the copy of the package this test process imports (an installed one, or src/ when editable), so that
# the processes a test starts share its compiled kernels' disk cache
SRC = str(Path(maglevsim.__file__).resolve().parents[1])

BASE = """
[run]
duration = "0.5 s"
sample_rate = "2 kHz"
speed = "20 m/s"

[guideway.joints]
spacing = "5 m"
height = { normal = ["0 mm", "0.3 mm"] }
seed = 3

[noise]
gap = "2 um"
current = "10 mA"
acceleration = "0.02 m/s^2"
seed = 5
"""

CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 16
seed = 11
clean = ["z"]

[vary]
"run.speed" = { uniform = ["5 m/s", "30 m/s"] }
"vehicle.K_z" = { relative_normal = 0.05 }
"noise.gap" = { choice = ["1 um", "2 um", "5 um"] }
"""

TIMEOUT = 120.0          # seconds any one step may take on a loaded machine


def _dask() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe)] if exe.exists() else [shutil.which("dask") or "dask"]


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env["OMP_NUM_THREADS"] = env["OPENBLAS_NUM_THREADS"] = "1"
    return env


class Cluster:
    """A scheduler and its workers as processes of their own; every one ended by ``close``."""

    def __init__(self, folder: Path):
        self.folder, self.procs, self.workers = folder, [], []
        file = folder / "scheduler.json"
        self.scheduler = self._start([*_dask(), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                      "--scheduler-file", str(file)], "scheduler")
        deadline = time.monotonic() + TIMEOUT
        while True:                             # the file is written once the scheduler listens
            try:
                self.address = json.loads(file.read_text())["address"]
                break
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                if self.scheduler.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"dask scheduler did not start: {(folder / 'scheduler.log').read_text()}")
                time.sleep(0.05)

    def _start(self, argv, name):
        log = open(self.folder / f"{name}.log", "wb")
        proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=_env(), cwd=self.folder,
                                start_new_session=True)
        log.close()
        self.procs.append(proc)
        return proc

    def add_workers(self, n: int) -> None:
        """Start ``n`` workers (one thread each, no nanny) and wait until the scheduler has them all."""
        from distributed import Client

        for _ in range(n):
            k = len(self.workers)
            self.workers.append(self._start([*_dask(), "worker", self.address, "--nthreads", "1", "--no-nanny",
                                             "--no-dashboard", "--name", f"w{k}", "--death-timeout", "60"], f"w{k}"))
        with Client(self.address, timeout=f"{TIMEOUT:g}s", set_as_default=False) as c:
            c.wait_for_workers(sum(p.poll() is None for p in self.workers), timeout=TIMEOUT)

    def kill(self, procs) -> None:
        """SIGKILL these processes and wait until each is gone."""
        for p in procs:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGKILL)
        for p in procs:
            p.wait(timeout=TIMEOUT)

    def close(self) -> None:
        self.kill(self.procs)


def write_campaign(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    (folder / "c.toml").write_text(CAMPAIGN)
    return folder / "c.toml"


def scenario_values(path) -> dict:
    """Every dataset and attribute under ``/scenarios`` (each scenario's values), by path; the
    object references of the dimension scales as the paths they point to."""
    items = {}
    with h5py.File(path, "r") as f:
        names = {hash(f.id): "/"}
        f.visititems(lambda name, obj: names.__setitem__(hash(obj.id), "/" + name))

        def named(key, value):
            if key == "DIMENSION_LIST":
                return np.array([[names[hash(f[r].id)] for r in refs] for refs in value])
            if key == "REFERENCE_LIST":
                return np.array([(names[hash(f[r].id)], int(d)) for r, d in value])
            return np.asarray(value)

        def visit(name, obj):
            for key, value in obj.attrs.items():
                items[f"{name}@{key}"] = named(key, value)
            if isinstance(obj, h5py.Dataset):
                items[name] = obj[()]
        f.visititems(visit)
    return {k: v for k, v in items.items() if not k.endswith("@created")}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The campaign run in this process, and its scenario_values (read once, compared by every test)."""
    folder = tmp_path_factory.mktemp("dask-local")
    c = write_campaign(folder)
    run_campaign(load_campaign(c), folder / "local.h5", workers=1)
    return c, scenario_values(folder / "local.h5")


def test_campaign_survives_losing_every_worker_it_started_with(local_run, tmp_path):
    c, local = local_run
    cluster = Cluster(tmp_path)
    try:
        cluster.add_workers(2)
        first = list(cluster.workers)
        seen = []

        def progress(done, total, failed):
            seen.append(done)
            if done == 3 and all(p.poll() is None for p in first):
                cluster.kill(first)                   # every worker the job was first sent to
                cluster.add_workers(1)                # one that never saw it does all the rest

        summary = run_campaign(load_campaign(c), tmp_path / "dask.h5", scheduler=cluster.address, batch=1,
                               progress=progress)
        assert all(p.poll() is not None for p in first), "the workers were never killed"
        assert 3 in seen and seen[-1] == 16
        assert summary.ran == 16 and summary.ok + summary.failed == 16
        a, b = scenario_values(tmp_path / "dask.h5"), local
        assert sorted(a) == sorted(b) and len(a) > 16 * 10
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    finally:
        cluster.close()


def test_a_cluster_with_no_worker_yet_runs_the_campaign_on_the_workers_that_join(local_run, tmp_path):
    """An adaptive cluster starts with none: the job waits on the scheduler for the first worker."""
    c, local = local_run
    cluster = Cluster(tmp_path)
    try:
        def progress(done, total, failed):
            if done == 0 and not cluster.workers:             # called once before any batch is sent
                cluster.add_workers(2)

        summary = run_campaign(load_campaign(c), tmp_path / "late.h5", scheduler=cluster.address, batch=2,
                               progress=progress)
        assert summary.ran == 16 and len(cluster.workers) == 2
        a, b = scenario_values(tmp_path / "late.h5"), local
        assert sorted(a) == sorted(b)
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    finally:
        cluster.close()


def test_a_lost_scheduler_ends_the_campaign_with_one_line(local_run, tmp_path, capfd):
    """One CampaignError line, and nothing printed meanwhile (Dask's reconnection tracebacks are silenced)."""
    c, local = local_run
    cluster = Cluster(tmp_path)
    try:
        cluster.add_workers(1)

        def progress(done, total, failed):
            if done == 2:
                cluster.kill([cluster.scheduler])

        with pytest.raises(CampaignError) as info:
            run_campaign(load_campaign(c), tmp_path / "d.h5", scheduler=cluster.address, batch=1, progress=progress)
        message = str(info.value)
        assert capfd.readouterr().err == ""
        assert "\n" not in message and message.startswith(f"--scheduler {cluster.address}: ")
        assert "run the same command again" in message
        rest = run_campaign(load_campaign(c), tmp_path / "d.h5", workers=1)    # what was committed is kept
        assert 2 <= 16 - rest.ran < 16
        a, b = scenario_values(tmp_path / "d.h5"), local
        assert sorted(a) == sorted(b)
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    finally:
        cluster.close()


def test_a_batch_the_client_lost_track_of_ends_in_one_line_when_the_scheduler_is_gone(tmp_path):
    """distributed cancels the futures of a lost scheduler, but a batch submitted as the client
    starts to reconnect can escape that (its state is made in the caller's thread as the client's
    loop clears them), and nothing would ever complete it. Made here by taking a pending batch's
    state out of the client's books: with the scheduler killed, the wait still ends in the one-line
    CampaignError once the client has given up reconnecting."""
    import threading

    from maglevsim.campaign.scheduler import _Dask
    from maglevsim.campaign.worker import job_from_campaign

    cluster = Cluster(tmp_path)                  # no worker: the batch stays pending
    try:
        c = write_campaign(tmp_path / "c")
        ex = _Dask(job_from_campaign(load_campaign(c)), cluster.address)
        try:
            batch = ex.submit([0])
            ex.client.futures.pop(batch.future.key)          # the race's outcome: a state no one completes
            cluster.kill([cluster.scheduler])
            ended: list = []

            def wait():
                try:
                    ex.wait([batch])
                except BaseException as exc:                 # noqa: BLE001 - looked at below
                    ended.append(exc)
            waiting = threading.Thread(target=wait, daemon=True)
            waiting.start()
            waiting.join(TIMEOUT)
            assert not waiting.is_alive(), f"the wait did not end within {TIMEOUT:g} s of the scheduler's loss"
            assert len(ended) == 1 and isinstance(ended[0], CampaignError), ended
            message = str(ended[0])
            assert "\n" not in message and message.startswith(f"--scheduler {cluster.address}: the Dask cluster failed")
            assert "run the same command again" in message
        finally:
            ex.close(cancel=True)
    finally:
        cluster.close()
