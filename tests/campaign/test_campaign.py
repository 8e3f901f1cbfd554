"""Campaigns: draws, bad files, the dataset against run_scenario, resumption after SIGKILL, a lost
worker, a real Dask LocalCluster, failures recorded, scoring."""

import hashlib
import io
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from maglevsim import Parameters, Scenario, StabilityError, closed_loop, run_scenario
from maglevsim.campaign import load_campaign, read_table, read_text, run_campaign, score_campaign
from maglevsim.campaign.worker import draw, job_from_campaign
from maglevsim.cli import main
from maglevsim.errors import CampaignError
from maglevsim._threads import one_blas_thread

BASE = """
[vehicle]
sensor_offset = "0 mm"

[run]
duration = "1 s"
sample_rate = "2 kHz"
speed = "20 m/s"

[guideway.joints]
spacing = "5 m"
height = { normal = ["0 mm", "0.3 mm"] }
seed = 3

[guideway.random]
spectrum = "german-low"
band = ["1 m", "40 m"]
seed = 1

[noise]
gap = "2 um"
current = "10 mA"
acceleration = "0.02 m/s^2"
acceleration_drift = "1e-3 m/s^2/s^0.5"
seed = 5
"""

CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 80
seed = 42
clean = ["z"]

[vary]
"run.speed" = { uniform = ["5 m/s", "30 m/s"] }
"guideway.joints.height.normal.1" = { normal = ["0.3 mm", "0.05 mm"] }
"noise.gap" = { choice = ["1 um", "2 um", "5 um"] }
"vehicle.K_z" = { relative_normal = 0.05 }
"vehicle.sensor_offset" = { choice = ["0 mm", "30 mm"] }
"vehicle.K_p" = { choice = ["7.3 V/V", "7.3 V/V", "7.3 V/V", "1 V/V"] }    # 1 V/V: an unstable loop
"""


def write_campaign(folder, campaign=CAMPAIGN, base=BASE):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(base)
    (folder / "c.toml").write_text(campaign)
    return folder / "c.toml"


def h5_items(path):
    """Every dataset and attribute of a file, by path (``name@attr``), except the creation time;
    object references (of dimension scales) as the names of what they point to.

    One walk of the file: each object's name is kept by its object id as it is visited, and the
    references are turned into names once every object has been seen."""
    raw, ids = {}, {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            ids[hash(obj.id)] = name if name == "/" else "/" + name
            for key, value in obj.attrs.items():
                raw[f"{name}@{key}"] = (key, value, obj.attrs.get_id(key).dtype)
            if isinstance(obj, h5py.Dataset):
                raw[name] = (None, obj[()], obj.dtype)
        visit("/", f)
        f.visititems(visit)

        def named(ref):              # h5py's ``f[ref].name`` searches the file each time
            return ids[hash(h5py.h5r.dereference(ref, f.id))]

        items = {}
        for path_key, (key, value, dtype) in raw.items():
            if key == "DIMENSION_LIST":
                value = np.array([[named(r) for r in refs] for refs in value])
            elif key == "REFERENCE_LIST":
                value = np.array([(named(r), int(d)) for r, d in value])
            elif key is not None:
                value = np.asarray(value)
            items[path_key] = (value, dtype)
    del items["/@created"]
    return items


#: :func:`h5_items` of the files read so far, by (path, size, modification time): the module's
#: reference datasets are compared with many files and read once.
_READ: dict[tuple, dict] = {}


def _items_of(path) -> dict:
    st = os.stat(path)
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _READ:
        _READ[key] = h5_items(path)
    return _READ[key]


def assert_same_dataset(a, b):
    """``a`` and ``b`` (paths, or ``b`` the :func:`h5_items` of one already read) hold the same
    items; ``b``, the reference, read once while its file is unchanged."""
    ia, ib = h5_items(a), (b if isinstance(b, dict) else _items_of(b))
    assert sorted(ia) == sorted(ib)
    for key in ia:
        (va, ta), (vb, tb) = ia[key], ib[key]
        assert ta == tb, key
        np.testing.assert_array_equal(va, vb, err_msg=key)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign run uninterrupted, in this process (one worker)."""
    folder = tmp_path_factory.mktemp("campaign")
    c = write_campaign(folder)
    summary = run_campaign(load_campaign(c), folder / "reference.h5", workers=1)
    return c, folder / "reference.h5", summary


# -- draws --------------------------------------------------------------------------------------------
ALL_KINDS = """
[campaign]
base = "base.toml"
scenarios = 4000
seed = 9

[vary]
"run.speed" = { uniform = ["5 m/s", "30 m/s"] }
"noise.gap" = { normal = ["2 um", "0.5 um"] }
"noise.current" = { lognormal = ["10 mA", 0.3] }
"noise.acceleration" = { choice = ["0.01 m/s^2", "0.02 m/s^2", "50 mm/s^2"] }
"vehicle.K_z" = { relative_normal = 0.05 }
"vehicle.K_i" = { relative_uniform = "10 %" }
"guideway.joints.seed" = { choice = [3] }
"""


def test_draws_follow_their_distributions_and_the_documented_seeding(tmp_path):
    c = load_campaign(write_campaign(tmp_path, ALL_KINDS))
    job = job_from_campaign(c)
    n = c.scenarios
    rows = [draw(job, i) for i in range(n)]
    d = pd.DataFrame([r[1] for r in rows])
    se = lambda sd: 4 * sd / math.sqrt(n)                       # noqa: E731 (4 standard errors)
    v = d["run.speed"]
    assert v.between(5, 30).all() and abs(v.mean() - 17.5) < se(25 / math.sqrt(12))
    g = d["noise.gap"]
    assert abs(g.mean() - 2.0) < se(0.5) and abs(g.std() - 0.5) < 0.05 * 0.5
    cur = np.log(d["noise.current"])
    assert abs(cur.mean() - math.log(10.0)) < se(0.3) and abs(cur.std() - 0.3) < 0.05 * 0.3
    share = d["noise.acceleration"].value_counts(normalize=True)
    assert sorted(share.index) == pytest.approx([0.01, 0.02, 0.05])      # in the first option's unit
    assert all(abs(p - 1 / 3) < 4 * math.sqrt(2 / 9 / n) for p in share)
    # relative spreads around Table 1 (the base has no such [vehicle] key): K_z = -215 N/mm
    assert abs(d["vehicle.K_z"].mean() + 215) < se(0.05 * 215) and abs(d["vehicle.K_z"].std() / 215 - 0.05) < 0.003
    k = d["vehicle.K_i"] / Parameters.paper().K_i - 1
    assert k.abs().max() <= 0.1 and abs(k.std() - 0.1 / math.sqrt(3)) < 0.003
    # a seed [vary] names is drawn from its entry; the others are derived, different per scenario
    assert {r[0]["guideway.joints.seed"] for r in rows} == {3}
    noise_seeds = [r[2]["noise.seed"] for r in rows]
    assert c.seed_paths == ("noise.seed", "guideway.random.seed") and len(set(noise_seeds)) > n - 5
    assert all(0 <= s < 2**31 for s in noise_seeds)
    # the recipe of the docs: SeedSequence([seed, index]) spawned in two; the first gives [vary] in order
    i = 1234
    stream = np.random.default_rng(np.random.SeedSequence([9, i]).spawn(2)[0])
    assert d["run.speed"][i] == stream.uniform(5.0, 30.0)
    assert d["noise.gap"][i] == 2.0 + 0.5 * stream.standard_normal()
    assert rows[i][0]["run.speed"] == f"{float(d['run.speed'][i])!r} m/s"      # written with every digit


def test_choice_records_magnitudes_in_the_first_unit(tmp_path):
    c = load_campaign(write_campaign(tmp_path, ALL_KINDS))
    dist = {v.path: v for v in c.vary}["noise.acceleration"]
    assert dist.unit == "m/s^2" and dist.distribution.magnitudes == pytest.approx((0.01, 0.02, 0.05))


def test_parameter_file_of_the_base_is_read_inline(tmp_path):
    (tmp_path / "p.toml").write_text('K_p = "8 V/V"\nm = "1000 kg"\n')
    base = BASE.replace('sensor_offset = "0 mm"', 'sensor_offset = "0 mm"\nparams = "p.toml"')
    camp = CAMPAIGN.replace("scenarios = 80", "scenarios = 2").split("[vary]")[0] + \
        '[vary]\n"vehicle.K_p" = { relative_uniform = 0.01 }\n'
    c = load_campaign(write_campaign(tmp_path, camp, base))
    assert c.base.params == Parameters.from_toml(tmp_path / "p.toml")
    assert c.base.params.I_xx == pytest.approx(1000.0 * Parameters.paper().w_v ** 2 / 12)     # follows m
    (rel,) = c.vary
    assert rel.distribution.base == 8.0 and rel.unit == "V/V"
    changes, drawn, _ = draw(job_from_campaign(c), 0)
    sc = c.base.with_values(changes)
    assert sc.params.K_p == pytest.approx(drawn["vehicle.K_p"]) and sc.params.m == 1000.0


def test_files_of_the_base_reach_workers_that_cannot_read_them(tmp_path):
    """A worker elsewhere (no access to the base's folder) gets the measured profile in the job."""
    import dataclasses

    from maglevsim.campaign.worker import run_one

    x = np.linspace(-50.0, 200.0, 2501)
    np.savetxt(tmp_path / "profile.csv", np.column_stack([x, 1e-4 * np.sin(x), 1e-4 * np.cos(x)]), delimiter=",",
               header="x,left,right", comments="")
    base = BASE.split("[guideway.joints]")[0] + '[guideway.measured]\nfile = "profile.csv"\n\n[noise]' + \
        BASE.split("[noise]")[1]
    camp = HEAD + '[vary]\n"run.speed" = { uniform = ["5 m/s", "30 m/s"] }\n'
    job = job_from_campaign(load_campaign(write_campaign(tmp_path, camp, base)))
    here = run_one(job, 1)
    away = run_one(dataclasses.replace(job, base_dir=str(tmp_path / "elsewhere"), digest="away"), 1)
    assert here.status == away.status == "ok" and here.scenario == away.scenario
    for name in ("measured", "truth"):
        for a, b in zip(here.tables[name].columns, away.tables[name].columns):
            np.testing.assert_array_equal(a, b)
    h1 = here.tables["truth"].columns[1]
    assert np.abs(h1).max() > 5e-5                               # the profile is in the inputs


# -- bad campaign files --------------------------------------------------------------------------------------
HEAD = '[campaign]\nbase = "base.toml"\nscenarios = 3\nseed = 1\n'
BAD = [
    (HEAD + '[vary]\n"run.sped" = { uniform = ["5 m/s", "30 m/s"] }\n', 'vary."run.sped"', "unknown key"),
    (HEAD + '[vary]\n"vehicle.K_zz" = { uniform = ["-210 N/mm", "-200 N/mm"] }\n', 'vary."vehicle.K_zz"',
     "unknown key"),
    (HEAD + '[vary]\n"jump.0.height" = { normal = ["1 mm", "0.1 mm"] }\n', 'vary."jump.0.height"', "jump.0"),
    (HEAD + '[vary]\n"run.speed" = { uniform = [5, 30] }\n', 'vary."run.speed"', "has no units"),
    (HEAD + '[vary]\n"noise.gap" = { choice = [1, 2] }\n', 'vary."noise.gap"', "has no units"),
    (HEAD + '[vary]\n"noise.gap" = { uniform = ["1 m/s", "2 m/s"] }\n', 'vary."noise.gap"', "wrong dimension"),
    (HEAD + '[vary]\n"run.speed" = { uniform = ["5 m/s", "3 m"] }\n', 'vary."run.speed"', "does not convert"),
    (HEAD + '[vary]\n"run.speed" = { normal = ["5 m/s", "-1 m/s"] }\n', 'vary."run.speed"', "standard deviation"),
    (HEAD + '[vary]\n"run.speed" = { gaussian = ["5 m/s", "1 m/s"] }\n', 'vary."run.speed"', "one distribution"),
    (HEAD + '[vary]\n"noise.current" = { relative_normal = -0.1 }\n', 'vary."noise.current"', "spread >= 0"),
    (HEAD + '[vary]\n"noise.logging_rate" = { relative_normal = 0.1 }\n', 'vary."noise.logging_rate"', "has none"),
    (HEAD + '[vary]\n"guideway.measured.file" = { choice = ["a.csv"] }\n', 'vary."guideway.measured.file"',
     "file names"),
    (HEAD.replace("scenarios = 3", "scenarios = -3"), "campaign.scenarios", ">= 1, got -3"),
    (HEAD.replace("seed = 1\n", ""), "campaign.seed", "missing"),
    (HEAD.replace('"base.toml"', '"nope.toml"'), "campaign.base", "cannot read"),
    (HEAD + "workers = 3\n", "campaign.workers", "unknown key"),
    (HEAD + "[vary\n", "not valid TOML", ""),
]


@pytest.mark.parametrize("text, entry, expected", BAD)
def test_bad_campaign_files_get_one_line_naming_the_entry(tmp_path, capsys, text, entry, expected):
    c = write_campaign(tmp_path, text)
    with pytest.raises(CampaignError) as info:
        load_campaign(c)
    message = str(info.value)
    assert entry in message and expected in message and "\n" not in message
    assert message.startswith(str(c))
    assert main(["campaign", str(c), "--out", str(tmp_path / "d.h5")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and entry in err and "Traceback" not in err
    assert not (tmp_path / "d.h5").exists()                    # checked before anything is written


def test_vary_as_nested_tables_is_the_same_as_quoted_paths(tmp_path):
    speed = '{ uniform = ["5 m/s", "9 m/s"] }\n'
    quoted = load_campaign(write_campaign(tmp_path / "a", HEAD + '[vary]\n"run.speed" = ' + speed))
    nested = load_campaign(write_campaign(tmp_path / "b", HEAD + "[vary.run]\nspeed = " + speed))
    assert quoted.vary == nested.vary and quoted.vary[0].text == 'uniform = ["5 m/s", "9 m/s"]'
    with pytest.raises(CampaignError, match='vary."run.speed": given twice'):
        load_campaign(write_campaign(tmp_path / "c", HEAD + '[vary]\n"run.speed" = { uniform = ["5 m/s", "9 m/s"] }\n'
                                                         'run.speed = { uniform = ["5 m/s", "9 m/s"] }\n'))


def test_base_without_noise_is_refused(tmp_path):
    c = write_campaign(tmp_path, HEAD, BASE.split("[noise]")[0])
    with pytest.raises(CampaignError, match=r"campaign\.base: .*has no \[noise\] table"):
        load_campaign(c)


# -- the dataset ---------------------------------------------------------------------------------------

def test_dataset_holds_what_run_scenario_gives(reference):
    """Each stored scenario, rebuilt from its stored TOML and run by run_scenario (the package's
    reference path, simulate()), gives the stored measured channels, inputs and joints. Both with
    one BLAS thread, as the campaign's workers run (maglevsim.campaign.worker.run_batch): with
    more, BLAS's products round differently in the last bit."""
    c, path, _ = reference
    checked = set()
    with h5py.File(path, "r") as f:
        for i in range(12):
            g = f["scenarios"][f"{i:06d}"]
            if read_text(g.attrs["status"]) != "ok":
                continue
            sc = Scenario.from_text(read_text(g["scenario"]), base_dir=c.parent)
            with one_blas_thread():
                run = run_scenario(sc)
            meas, truth, joints = read_table(g["measured"]), read_table(g["truth"]), read_table(g["joints"])
            for k, name in enumerate(run.measured.outputs):
                ref = run.measured.y[:, k]
                if g["measured"][name].dtype == np.float32:          # as stored (read_table gives float64)
                    # float32 only where its rounding (2^-24 of the largest value) is far below the noise
                    rms = {"g": sc.noise.gap, "i": sc.noise.current, "a": sc.noise.acceleration}[name[0]]
                    assert 2.0 ** -24 * np.abs(ref).max() < 1e-3 * rms, name
                    np.testing.assert_allclose(meas[name], ref, rtol=2.0 ** -24, atol=1e-10 * np.abs(ref).max())
                    checked.add("float32")
                else:
                    np.testing.assert_allclose(meas[name], ref, rtol=0, atol=1e-10 * np.abs(ref).max())
            np.testing.assert_array_equal(meas["t"], run.measured.t)
            # the heights float32 where their rounding (2^-24 of the largest) is far below the gap noise
            h_single = g["truth"]["h1"].dtype == np.float32
            h_rtol = 2.0 ** -24 if h_single else 0.0
            if h_single:
                assert 2.0 ** -24 * np.abs(run.inputs.h).max() < 1e-3 * sc.noise.gap
                checked.add("float32 truth")
            np.testing.assert_allclose(truth["h1"], run.inputs.h[:, 0], rtol=h_rtol, atol=0)
            np.testing.assert_array_equal(truth["x_front"], run.inputs.x_front)
            np.testing.assert_allclose(truth["speed"], sc.motion.speed)
            if run.inputs.separate:
                np.testing.assert_allclose(truth["hs3"], run.inputs.hs[:, 2], rtol=h_rtol, atol=0)
                checked.add("separate")
            else:
                assert "hs1" not in truth
                checked.add("same")
            z = run.result["z"]
            np.testing.assert_allclose(read_table(g["clean"])["z"], z, atol=1e-10 * np.abs(z).max())
            assert list(joints["x"]) == [j.position for j in run.joints]
            assert list(joints["rail"]) == [j.rail for j in run.joints]
            drawn = g["drawn"].attrs
            assert sc.motion.speed == pytest.approx(drawn["run.speed"]) and sc.noise.seed == drawn["noise.seed"]
            assert sc.params.K_z == pytest.approx(drawn["vehicle.K_z"] * 1e3)      # N/mm -> N/m
    assert checked == {"separate", "same", "float32", "float32 truth"}


def test_failing_scenario_is_recorded_and_the_campaign_goes_on(reference):
    c, path, summary = reference
    assert summary.ran == 80 and summary.ok + summary.failed == 80 and 5 < summary.failed < 40
    with h5py.File(path, "r") as f:
        for index, reason in summary.failures:
            g = f["scenarios"][f"{index:06d}"]
            assert read_text(g.attrs["status"]) == "failed" and read_text(g["reason"]) == reason
            assert g["drawn"].attrs["vehicle.K_p"] == 1.0 and "measured" not in g
            params = Scenario.from_text(read_text(g["scenario"]), base_dir=c.parent).params
            with pytest.raises(StabilityError) as info:               # the same verdict, independently
                closed_loop(params)
            assert str(info.value) in reason
        ok = [i for i in range(80) if read_text(f["scenarios"][f"{i:06d}"].attrs["status"]) == "ok"]
        assert all(f["scenarios"][f"{i:06d}"]["drawn"].attrs["vehicle.K_p"] == 7.3 for i in ok)


#: The attributes of HDF5's dimension scales (H5DS; how netCDF-4 names dimensions), outside the one-string rule.
DIMENSION_SCALE_ATTRIBUTES = {"CLASS", "NAME", "DIMENSION_LIST", "REFERENCE_LIST"}


def test_layout_uses_one_string_type_and_numbers(reference):
    _, path, _ = reference
    kinds = set()
    with h5py.File(path, "r") as f:
        def check(dtype, where):
            info = h5py.check_string_dtype(dtype)
            assert dtype.kind in "fiu" or (info is not None and info.length is None and info.encoding == "utf-8"), where
            kinds.add(dtype.kind)

        def visit(name, obj):
            for key in obj.attrs:
                if key not in DIMENSION_SCALE_ATTRIBUTES:
                    check(obj.attrs.get_id(key).dtype, f"{name}@{key}")
            if isinstance(obj, h5py.Dataset):
                check(obj.dtype, name)
        visit("/", f)
        f.visititems(visit)
        assert f.attrs["format"] == "maglevsim campaign" and int(f.attrs["scenarios"]) == 80      # str, as read
        assert f["scenarios/000000"].attrs["status"] in ("ok", "failed")
        assert read_text(f["campaign_toml"]) == CAMPAIGN and read_text(f["base_toml"]) == BASE
        df = pd.DataFrame(read_table(f["scenarios/000000/measured"]))
        assert list(df.columns) == ["t"] + [f"{p}{k}_meas" for p in "gia" for k in range(1, 5)] and len(df) == 2001
        assert f["scenarios/000000/measured/g1_meas"].attrs["units"] == "m"
        assert list(f.attrs["vary_units"]) == ["m/s", "mm", "um", "N/mm", "mm", "V/V"]
    assert kinds == {"f", "i", "O"}


# -- resuming ---------------------------------------------------------------------------------------------
# The interrupts are triggered off the campaign's own state, not off timing or parsed output: a
# ``sitecustomize`` put on the child's path (a) touches ``reached`` once the parent has committed
# ``SIGNAL_AFTER`` scenarios in this run, and (b) holds every worker at scenario ``BLOCK_FROM`` and
# beyond until ``released`` exists, so the campaign cannot finish before the signal lands.
GATE = """\
import os, time
_gate = os.environ.get("MAGLEVSIM_TEST_GATE")
if _gate:
    import maglevsim.campaign.store as _store
    import maglevsim.campaign.worker as _worker
    _block, _after = int(os.environ["MAGLEVSIM_TEST_BLOCK_FROM"]), int(os.environ["MAGLEVSIM_TEST_SIGNAL_AFTER"])
    _run_one, _commit, _count = _worker.run_one, _store.CampaignStore.commit, [0]

    def run_one(job, index):
        while index >= _block and not os.path.exists(os.path.join(_gate, "released")):
            time.sleep(0.01)
        return _run_one(job, index)

    def commit(self, outcome):
        _commit(self, outcome)
        _count[0] += 1
        if _count[0] == _after:
            open(os.path.join(_gate, "reached"), "w").close()

    _worker.run_one, _store.CampaignStore.commit = run_one, commit
"""


def _interrupt(cmd, gate: Path, *, after: int, block_from: int, sig: int):
    """Start the CLI, send it ``sig`` once it has committed ``after`` scenarios in this run.

    Workers are held at scenario ``block_from`` and beyond, so the run cannot end first. Returns its
    exit code, its stderr, and the processes it had started."""
    import psutil

    gate.mkdir()
    (gate / "sitecustomize.py").write_text(GATE)
    env = dict(os.environ, MAGLEVSIM_TEST_GATE=str(gate), MAGLEVSIM_TEST_BLOCK_FROM=str(block_from),
               MAGLEVSIM_TEST_SIGNAL_AFTER=str(after),
               PYTHONPATH=os.pathsep.join(p for p in (str(gate), os.environ.get("PYTHONPATH")) if p))
    # a child inherits an ignored SIGINT through exec (and Python then installs no handler): earlier
    # tests in this process may leave it ignored, so the child starts with the default, as in a shell
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    err = []
    reader = threading.Thread(target=lambda: err.append(proc.stderr.read()), daemon=True)
    reader.start()
    deadline = time.monotonic() + 300
    while not (gate / "reached").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert (gate / "reached").exists(), f"the campaign stopped or stalled before {after} commits"
    helpers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(sig)
    (gate / "released").touch()
    proc.wait(120)
    reader.join(10)
    return proc.returncode, b"".join(err).decode(), helpers


def _done(path, n=80):
    with h5py.File(path, "r") as f:                           # readable as it was left
        status = [read_text(f["scenarios"][f"{i:06d}"].attrs["status"]) for i in range(n)]
    return n - status.count("pending")


BIG = 60


@pytest.fixture(scope="module")
def big_reference(tmp_path_factory):
    """A larger campaign of shorter scenarios run uninterrupted, in this process (one worker)."""
    folder = tmp_path_factory.mktemp("big")
    c = write_campaign(folder, CAMPAIGN.replace("scenarios = 80", f"scenarios = {BIG}"),
                       BASE.replace('duration = "1 s"', 'duration = "0.2 s"'))
    run_campaign(load_campaign(c), folder / "reference.h5", workers=1)
    return c, folder / "reference.h5"


@pytest.mark.slow
def test_campaign_interrupted_then_killed_then_rerun_gives_the_same_dataset(big_reference, tmp_path):
    import psutil

    c, ref_path = big_reference
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "maglevsim.cli", "campaign", str(c), "--out", str(out), "--workers", "2"]
    # Ctrl-C after 5 commits, workers held from scenario 25: a clean stop, one line, no traceback
    code, err, helpers = _interrupt(cmd, tmp_path / "gate1", after=5, block_from=25, sig=signal.SIGINT)
    assert code == 130 and "Traceback" not in err, (code, err[-600:])
    assert err.strip().splitlines()[-1] == (f"maglevsim campaign: interrupted; the finished scenarios are in {out}: "
                                           f"run the same command again to do the rest")
    first = _done(out, BIG)
    assert 5 <= first < BIG
    # SIGKILL of the rerun after 5 more commits, workers held from scenario 45; its workers end with it
    code, err, helpers = _interrupt(cmd, tmp_path / "gate2", after=5, block_from=45, sig=signal.SIGKILL)
    assert code == -signal.SIGKILL
    gone, alive = psutil.wait_procs(helpers, timeout=15)
    assert len(helpers) >= 3 and not alive
    second = _done(out, BIG)
    assert first + 5 <= second < BIG
    # the third run does the rest, nothing twice, and the dataset is the uninterrupted run's
    assert (tmp_path / ".killed.h5.spool").is_dir()          # the killed run's, emptied by the next
    summary = run_campaign(load_campaign(c), out, workers=1)
    assert summary.ran == BIG - second
    assert_same_dataset(out, ref_path)
    assert not (tmp_path / ".killed.h5.spool").exists()


def test_half_written_scenario_is_cleared_and_redone(reference, tmp_path):
    """A kill between a commit's data and its status leaves the group pending with some children."""
    c, ref_path, _ = reference
    out = tmp_path / "half.h5"
    out.write_bytes(ref_path.read_bytes())
    with h5py.File(out, "r+") as f:
        g = f["scenarios/000003"]
        g.attrs.modify("status", b"pending")
        del g["truth"]
    summary = run_campaign(load_campaign(c), out, workers=1)
    assert summary.ran == 1
    assert_same_dataset(out, ref_path)


class _Recorder(io.RawIOBase):
    """A file in memory for h5py's file-object driver that logs every write and truncation."""

    def __init__(self, data: bytes):
        self.buf, self.pos, self.log = bytearray(data), 0, []

    def readable(self):
        return True

    def writable(self):
        return True

    def seekable(self):
        return True

    def readinto(self, b):
        n = max(0, min(len(b), len(self.buf) - self.pos))
        b[:n] = self.buf[self.pos:self.pos + n]
        self.pos += n
        return n

    def write(self, b):
        self.log.append(("write", self.pos, bytes(b)))
        _apply(self.buf, self.log[-1])
        self.pos += len(b)
        return len(b)

    def seek(self, offset, whence=0):
        self.pos = (offset, self.pos + offset, len(self.buf) + offset)[whence]
        return self.pos

    def tell(self):
        return self.pos

    def truncate(self, size=None):
        self.log.append(("truncate", self.pos if size is None else size, b""))
        _apply(self.buf, self.log[-1])
        return self.log[-1][1]


def _apply(buf: bytearray, entry) -> None:
    kind, offset, data = entry
    end = offset + len(data)
    if kind == "truncate":
        del buf[offset:]
        end = offset
    if len(buf) < end:
        buf.extend(b"\0" * (end - len(buf)))
    buf[offset:end] = data


@pytest.mark.slow
def test_a_kill_after_any_write_of_a_commit_leaves_a_file_the_next_run_finishes(tmp_path, monkeypatch):
    """Every state a kill can leave the file in: the opening, the commit of one scenario and the
    closing are recorded write by write (through h5py's file-object driver; HDF5's metadata cache
    issues the same writes in the same order whatever the driver), and the file as it is after
    each prefix of those writes is resumed (once per distinct file: a write can leave the bytes as
    they were): each one opens, finishes, and equals the uninterrupted run's. Among them are files
    where the group's index points past the file's end, and where the status does not read (its
    string in the global heap and its reference out of step).
    Most prefixes resume to byte-identical files; each distinct one is compared item by item."""
    from maglevsim.campaign import local, store
    from maglevsim.campaign.worker import run_batch

    def run_one(job, i):                                 # as the workers run it: one BLAS thread
        return run_batch(job, [i])[0]

    camp = '[campaign]\nbase = "base.toml"\nscenarios = 3\nseed = 4\n' \
           '[vary]\n"run.speed" = { uniform = ["5 m/s", "30 m/s"] }\n'
    c = load_campaign(write_campaign(tmp_path, camp, BASE.replace('duration = "1 s"', 'duration = "0.2 s"')))
    ref = tmp_path / "ref.h5"
    run_campaign(c, ref, workers=1)
    job = job_from_campaign(c)
    start = tmp_path / "start.h5"
    with store.CampaignStore(start, c) as st:
        st.commit(run_one(job, 0))
    base = start.read_bytes()
    rec = _Recorder(base)
    real = h5py.File
    monkeypatch.setattr(store.h5py, "File", lambda path, mode: real(rec, mode))
    with store.CampaignStore(start, c) as st:
        st.commit(run_one(job, 1))
    monkeypatch.undo()
    assert len(rec.log) > 20
    ref_items = h5_items(ref)                            # read once, compared with every resumed file
    # each resume runs scenarios 1 and 2 in this process (workers=1): each is simulated by the first
    # resume that runs it, and its outcome committed by every later one (the writing is what is tested)
    outcomes = {}

    def run_batch_once(job, indices):
        key = (job.digest, tuple(indices))
        if key not in outcomes:
            outcomes[key] = run_batch(job, indices)
        return outcomes[key]

    monkeypatch.setattr(local, "run_batch", run_batch_once)
    kinds, finished, resumed = set(), set(), set()
    image = bytearray(base)
    for k in range(len(rec.log) + 1):
        if k:
            _apply(image, rec.log[k - 1])                # the file after the first k writes
        state = hashlib.sha256(image).digest()
        if state in resumed:                             # a write that left the file as it was: resumed already
            continue
        resumed.add(state)
        path = tmp_path / f"kill{k}.h5"
        path.write_bytes(bytes(image))
        with h5py.File(path, "r") as f:                   # readable as the kill left it
            g = f["scenarios/000001"]
            try:
                status = read_text(g.attrs["status"])
            except OSError as exc:                        # the status's heap string and its reference out of step
                assert "heap" in str(exc)
                status = "unreadable status"
            try:
                kinds.add(f"{status}, {'with' if len(g) else 'no'} children")
            except RuntimeError as exc:
                assert "addr overflow" in str(exc)
                kinds.add(f"{status}, unreadable index")
            assert read_text(f["scenarios/000000"].attrs["status"]) == "ok"
        summary = run_campaign(c, path, workers=1)
        assert summary.ran == (1 if status == "ok" else 2)
        digest = hashlib.sha256(path.read_bytes()).digest()
        if digest not in finished:                       # a file byte-equal to one checked holds its items
            assert_same_dataset(path, ref_items)
            finished.add(digest)
        path.unlink()
    assert {"pending, no children", "pending, unreadable index", "pending, with children", "ok, with children",
            "unreadable status, with children"} <= kinds


@pytest.mark.slow
def test_lost_worker_process_is_replaced(reference, tmp_path):
    import psutil

    c, ref_path, _ = reference
    killed = []

    def progress(done, total, failed):
        if done >= 5 and not killed:
            me = psutil.Process()
            workers = [p for p in me.children(recursive=True) if p.parent().pid != me.pid]
            workers[0].send_signal(signal.SIGKILL)
            killed.append(workers[0].pid)

    out = tmp_path / "lost.h5"
    summary = run_campaign(load_campaign(c), out, workers=2, batch=2, progress=progress)
    assert killed and summary.ran == 80
    assert_same_dataset(out, ref_path)


def test_changed_campaign_or_base_is_refused(reference, tmp_path):
    c, ref_path, _ = reference
    out = tmp_path / "d.h5"
    out.write_bytes(ref_path.read_bytes())
    other = write_campaign(tmp_path / "other", CAMPAIGN.replace("seed = 42", "seed = 43"))
    with pytest.raises(CampaignError, match="another campaign file"):
        run_campaign(load_campaign(other), out)
    (tmp_path / "other" / "c.toml").write_text(CAMPAIGN)
    (tmp_path / "other" / "base.toml").write_text(BASE.replace('"2 um"', '"3 um"'))
    with pytest.raises(CampaignError, match="another base scenario"):
        run_campaign(load_campaign(other), out)


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_dataset(reference, tmp_path):
    from distributed import LocalCluster

    c, ref_path, _ = reference
    out = tmp_path / "dask.h5"
    # workers as threads of this process: tests/campaign/test_dask_cluster.py runs the same job on
    # `dask scheduler` and `dask worker` processes
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        summary = run_campaign(load_campaign(c), out, scheduler=cluster.scheduler_address)
    assert summary.ran == 80
    assert_same_dataset(out, ref_path)


def test_unreachable_scheduler_is_one_line(reference, tmp_path, capsys):
    c, _, _ = reference
    assert main(["campaign", str(c), "--out", str(tmp_path / "d.h5"), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler tcp://127.0.0.1:9" in err


# -- scoring -------------------------------------------------------------------------------------------------
SCORE_BASE = """
[run]
duration = "3 s"
sample_rate = "2 kHz"
speed = "15 m/s"

[[guideway.joint]]
rail = "left"
position = "20 m"
height = "1 mm"

[noise]
gap = "1 um"
current = "5 mA"
acceleration = "0.01 m/s^2"
seed = 1
"""
SCORE_CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 4
seed = 7

[vary]
"run.speed" = { uniform = ["10 m/s", "20 m/s"] }
"guideway.joint.0.height" = { uniform = ["0.5 mm", "1.5 mm"] }
"guideway.joint.0.position" = { uniform = ["10 m", "25 m"] }
"noise.gap" = { choice = ["1 um", "2 um"] }
"""


@pytest.mark.slow
def test_score_campaign_finds_the_drawn_joints(tmp_path, capsys):
    c = write_campaign(tmp_path, SCORE_CAMPAIGN, SCORE_BASE)
    data = tmp_path / "d.h5"
    assert main(["campaign", str(c), "--out", str(data), "--workers", "1"]) == 0
    # the records are the linear Table 1 model's: the smoother told Table 1 inverts exactly that
    # (the calibrating `model` fits a real magnet's force law, which these records do not follow);
    # scored in this process: test_campaign_report.py scores on a pool of worker processes
    assert main(["score-campaign", str(data), "--method", "smoother", "--workers", "1",
                 "--out", str(tmp_path / "s.csv")]) == 0
    out = capsys.readouterr().out
    assert "smoother: 4 scenarios scored" in out and "noise.gap [um]" in out
    per = pd.read_csv(tmp_path / "s.csv")
    bins = pd.read_csv(tmp_path / "s_by_quantity.csv")
    assert len(per) == 4 and (per["n_true"] == 1).all() and (per["recall"] == 1.0).all()
    # the one step of each scenario, at its drawn position and height, is found (the truth is known)
    assert (per["height_max_error_m"] < 0.05 * per["guideway.joint.0.height [mm]"] * 1e-3).all()
    assert (per["position_max_error_m"] < 0.02).all()
    # pooled over every scenario, and each scenario in exactly one bin of each quantity
    everything = bins[bins["quantity"] == "all"].iloc[0]
    assert everything["recall"] == per["n_matched"].sum() / per["n_true"].sum()
    assert everything["height_rmse_m"] == pytest.approx(np.sqrt(np.mean(per["height_rmse_m"] ** 2)))
    for q, rows in bins[bins["quantity"] != "all"].groupby("quantity"):
        assert rows["scenarios"].sum() == 4, q
    assert set(bins.loc[bins["quantity"] == "noise.gap [um]", "bin"].astype(float)) <= {1.0, 2.0}


def test_score_campaign_skips_failed_scenarios(reference):
    _, path, summary = reference
    scores = score_campaign(path, "double-integration", bins=3, workers=1)
    assert scores.skipped == summary.failed and len(scores.per_scenario) == summary.ok
    # the true joints scored are those both magnets of a rail saw: the stored joints between the
    # front magnets' first position and the rear magnets' last
    l_v = Parameters.paper().l_v
    with h5py.File(path, "r") as f:
        for _, row in scores.per_scenario.iterrows():
            g = f["scenarios"][f"{int(row['index']):06d}"]
            x, joints = read_table(g["truth"])["x_front"], read_table(g["joints"])
            inside = (joints["x"] >= x[0]) & (joints["x"] <= x[-1] - l_v)
            assert row["n_true"] == 2 * inside.sum() - (joints["rail"][inside] != "both").sum()
    assert (scores.per_scenario["n_true"] > 0).any()
    speed_bins = scores.by_quantity[scores.by_quantity["quantity"] == "run.speed [m/s]"]
    assert len(speed_bins) == 3 and speed_bins["scenarios"].sum() == summary.ok
