"""Records of one vehicle estimated together (:mod:`maglevsim.monitoring.smoother.batch`) against each
record estimated alone by :func:`~maglevsim.monitoring.estimate_smoother`: the first record's estimate
is its single estimate; a later record's is its single estimate given the first's calibration (read
back from its ``estimate.json``), chain and rail level; the set-up names the record it came from;
the command line's several records, folder of records and ``--calibration``, and its bad inputs as
one line each."""

from __future__ import annotations

import json

import numpy as np
import pytest

from maglevsim.cli import main
from maglevsim.errors import InputError
from maglevsim.monitoring import SmootherOptions, estimate_smoother
from maglevsim.monitoring.smoother import estimate_records, setup_from_estimate
from maglevsim.parameters import Parameters
from maglevsim.records import Record

V = 20.0
SECONDS = 3.0
OPTIONS = SmootherOptions(anti_aliasing=False, speed_from_lag=False)
CHANNELS = ("g1", "g2", "g3", "g4", "i1", "i2", "i3", "i4", "a1", "a2", "a3", "a4")


@pytest.fixture(scope="module")
def records():
    """Two consecutive 3 s records of the linear model (Table 1) at 20 m/s, one simulation at 20 kHz
    point-sampled at 2 kHz with a seeded generator's white noise, sensor gains 1 % off (the same
    sensors in both): band-limited rails and a joint on each rail every 9 m."""
    from maglevsim.inputs import cosine_step
    from maglevsim.loop import closed_loop
    from maglevsim.simulation import simulate

    p = Parameters.paper()
    fine = 20000.0
    t = np.arange(int(2 * SECONDS * fine)) / fine
    x = V * t
    waves = [(8.0, 2e-4, 0.3), (13.0, 1.5e-4, 1.1), (3.0, 5e-5, 2.0)]
    joints = [("left", 5.0 + 9.0 * k, 4e-4 * (-1) ** k) for k in range(13)] + \
             [("right", 9.5 + 9.0 * k, 3e-4 * (-1) ** k) for k in range(13)]
    h = np.zeros((t.size, 4))
    for k, (rail, shift, lag) in enumerate((("left", 0.0, 0.0), ("left", 0.0, p.l_v), ("right", 0.7, 0.0),
                                            ("right", 0.7, p.l_v))):
        s = x - lag
        h[:, k] = sum(a * np.sin(2 * np.pi * s / L + ph + shift) for L, a, ph in waves)
        h[:, k] += sum(cosine_step(s - xj, hj, 0.02) for r, xj, hj in joints if r == rail)
    res = simulate(closed_loop(p), t, h, outputs=CHANNELS)
    rng = np.random.default_rng(7)
    gains = 1.0 + 0.01 * rng.standard_normal(len(CHANNELS))
    noise = {"g": 1e-6, "i": 5e-3, "a": 1e-2}
    take = slice(0, None, 10)
    y = {c: g * res.y[take, j] + rng.normal(0.0, noise[c[0]], t[take].size)
         for j, (c, g) in enumerate(zip(CHANNELS, gains))}
    n = int(SECONDS * 2000)
    return [Record(t[take][k * n:(k + 1) * n] - t[take][k * n], {c: v[k * n:(k + 1) * n] for c, v in y.items()},
                   V, V * SECONDS * k, f"part{k}") for k in range(2)]


@pytest.fixture(scope="module")
def estimates(records):
    """The two records estimated together, and the first alone."""
    return list(estimate_records(records, options=OPTIONS)), estimate_smoother(records[0], options=OPTIONS)


def _same(a, b):
    """Two estimates' joints and profiles equal."""
    assert [(j.rail, j.x, j.height, j.height_std) for j in a.joints] == \
           [(j.rail, j.x, j.height, j.height_std) for j in b.joints]
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.profile, b.profile)


def test_first_record_is_its_single_estimate(estimates):
    """The batch's first estimate is the first record's estimate alone: its calibration, chain, joints."""
    (first, _), alone = estimates
    _same(first, alone)
    assert first.info["calibration"] == alone.info["calibration"]
    assert len(first.joints) == 13              # every joint of the stretch (7 left, 6 right)


def test_later_record_is_its_estimate_on_the_first_ones_setup(estimates, records):
    """The second record's estimate is its single estimate given the first record's calibration (as its
    estimate.json reports it), chain and rail level; the calibration it names is the first record's."""
    (_, second), alone_first = estimates
    report = json.loads(json.dumps({"method": "model", **alone_first.info}))
    setup = setup_from_estimate(report, options=OPTIONS)
    told = OPTIONS.replace(logger=setup.chain, height_rail_scale=setup.options.height_rail_scale,
                           height_rail_shortest=setup.options.height_rail_shortest)
    _same(second, estimate_smoother(records[1], options=told, calibrate=setup.calibration))
    assert second.info["calibration"] == alone_first.info["calibration"]
    assert second.info["setup"]["calibration_from"] == "part0" and second.info["setup"]["chain_from"] == "part0"
    assert second.info["batch_index"] == 1
    # its joints are the second record's: every one within the record's stretch of track
    assert all(V * SECONDS <= j.x <= 2 * V * SECONDS for j in second.joints) and len(second.joints) >= 12


def test_setup_from_an_estimate_without_calibration_is_refused(records):
    """An estimate made without a calibration gives no set-up: one line naming the file."""
    est = estimate_smoother(records[0], options=OPTIONS, calibrate="off")
    with pytest.raises(InputError, match="old.json: holds no calibration"):
        setup_from_estimate({"method": "smoother", **est.info}, source="old.json")


# -- the command line -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def files(records, tmp_path_factory):
    """The records as CSV files (t, the channels; the speed given on the command line)."""
    folder = tmp_path_factory.mktemp("records")
    paths = []
    for r in records:
        path = folder / f"{r.source}.csv"
        np.savetxt(path, np.column_stack([r.t] + [r.channels[c] for c in CHANNELS]), delimiter=",",
                   header=",".join(("t",) + CHANNELS), comments="", fmt="%.10g")
        paths.append(path)
    return paths


def _run(capsys, *args):
    code = main(["estimate", *map(str, args), "--speed", "20 m/s", "--logger", "hold"])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def batch_dir(files, tmp_path_factory):
    out = tmp_path_factory.mktemp("batch") / "est"
    assert main(["-q", "estimate", *map(str, files), "--out", str(out), "--speed", "20 m/s", "--logger", "hold"]) == 0
    return out


def test_cli_writes_a_folder_per_record(batch_dir, files):
    """Several records: one estimate folder per record, each naming the first record as its set-up's
    source, and batch.json listing them."""
    for name in ("part0", "part1"):
        assert {"estimate.json", "joints.csv", "profile.csv", "estimate.png", "manifest.json"} <= \
               {p.name for p in (batch_dir / name).iterdir()}
    meta = json.loads((batch_dir / "part1" / "estimate.json").read_text())
    assert meta["setup"]["calibration_from"] == str(files[0])
    first = json.loads((batch_dir / "part0" / "estimate.json").read_text())
    assert meta["calibration"] == first["calibration"]
    batch = json.loads((batch_dir / "batch.json").read_text())
    assert [r["folder"] for r in batch["records"]] == ["part0", "part1"]


@pytest.mark.usefixtures("undrawn_figures")
def test_cli_calibration_file_gives_the_batch_estimate(batch_dir, files, tmp_path, capsys):
    """``--calibration`` of the first record's estimate.json: the second record alone is estimated as the
    batch estimated it."""
    out = tmp_path / "again"
    code, text, err = _run(capsys, files[1], "--out", out, "--calibration", batch_dir / "part0" / "estimate.json")
    assert code == 0, err
    assert (out / "joints.csv").read_text() == (batch_dir / "part1" / "joints.csv").read_text()
    assert (out / "profile.csv").read_text() == (batch_dir / "part1" / "profile.csv").read_text()


def test_cli_folder_of_records(files, tmp_path, capsys):
    """A folder of records is its record files, by name; one without any is one line."""
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = _run(capsys, empty, "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1 and "no record files" in err


@pytest.mark.parametrize("extra, expected", [
    (("--method", "template"), "only for --method model, smoother or calibrated"),
    (("--start", "5 m"), "--start: only for one record"),
    (("--chunk", "1 s"), "--chunk: only for one record"),
    (("--calibration", "missing.json"), "--calibration"),
    (("--calibrate", "off", "--calibration", "PART0"), "--calibrate: not with --calibration"),
])
def test_cli_bad_input_is_one_line(files, batch_dir, tmp_path, capsys, extra, expected):
    """Every bad combination of several records: exit code 2 and one line on stderr naming the option."""
    extra = tuple(str(batch_dir / "part0" / "estimate.json") if e == "PART0" else e for e in extra)
    code, _, err = _run(capsys, *files, "--out", tmp_path / "o", *extra)
    assert code == 2 and err.count("\n") == 1 and expected in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.usefixtures("undrawn_figures")
def test_cli_calibration_without_one_is_one_line(files, tmp_path, capsys):
    """``--calibration`` of an estimate made without a calibration: one line naming the file."""
    plain = tmp_path / "plain"
    assert main(["-q", "estimate", str(files[0]), "--out", str(plain), "--speed", "20 m/s", "--calibrate", "off",
                 "--logger", "hold"]) == 0
    code, _, err = _run(capsys, files[1], "--out", tmp_path / "o", "--calibration", plain / "estimate.json")
    assert code == 2 and err.count("\n") == 1 and "holds no calibration" in err and "plain" in err


@pytest.mark.usefixtures("undrawn_figures")
def test_cli_bad_record_in_a_batch(files, tmp_path, capsys):
    """A record that cannot be estimated is one line naming it; the others are written; code 2."""
    bad = tmp_path / "short.csv"
    bad.write_text("t,g1,g2\n0,0,0\n0.0005,0,0\n0.001,0,0\n")
    out = tmp_path / "o"
    code, _, err = _run(capsys, files[0], bad, "--out", out)
    assert code == 2 and err.count("\n") == 1 and str(bad) in err
    assert (out / "part0" / "estimate.json").is_file() and not (out / "short").exists()
    assert json.loads((out / "batch.json").read_text())["records"][1]["error"]


def test_cli_output_over_an_input_is_refused(files, tmp_path, capsys):
    """``--out`` the input's folder's record file: refused before any work, one line."""
    code, _, err = _run(capsys, *files, "--out", files[1])
    assert code == 2 and err.count("\n") == 1
