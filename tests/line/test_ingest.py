"""Ingestion end to end: passes made with `maglevsim run`, the line command, and the segment values."""

import json
import sqlite3

import numpy as np
import pandas as pd
import pytest
from conftest import PIECE
from undrawn import undrawn_figures

from maglevsim.cli import main
from maglevsim.line import EXAMPLE_LINE, load_line, parse_line
from maglevsim.line.ingest import EstimatedPass, PassMeta, analyse_pass
from maglevsim.line.spec import BANDS
from maglevsim.monitoring import Estimate, StepEstimate
from maglevsim.monitoring.bands import band_filter as ms_band_filter
from maglevsim.monitoring.bands import band_gain

LINE = str(EXAMPLE_LINE)


def test_segments_of_a_known_profile():
    """A sinusoid of amplitude a (wavelength 10 m, in D1) and one of amplitude b (50 m, in D2): each
    segment's RMS in a band is that of the two through the band's gain (whole periods in 25 m and 100 m)."""
    line = parse_line({"line": {"name": "t", "length": "1 km"},
                       "girder": [{"start": f"{20 * k} m", "end": f"{20 * (k + 1)} m"} for k in range(50)]})
    x = np.arange(0.0, 1000.0, 0.05)
    a, b = 0.3e-3, 1.0e-3
    prof = a * np.sin(2 * np.pi * x / 10.0) + b * np.sin(2 * np.pi * x / 50.0)
    joints = tuple(StepEstimate(rail, 20.0 * k, 1e-4, 1e-6, k) for k in range(1, 50) for rail in ("left", "right"))
    est = Estimate("m", joints, x, np.column_stack([prof, prof]), (0.05, 100.0),
                   profile_std=np.full((x.size, 2), 5e-6))
    meta = PassMeta("p", "t", "V", "2026-01-01T00:00:00Z", 0.0, 0, "up", 0.0, 0.0, "")
    res = analyse_pass(line, EstimatedPass(meta, est, (20.0, 20.0, 20.0), 50.0, 0.0))
    s = res.segments
    d1 = s[(s.band == "D1") & (s.rail == "left")]
    d2 = s[(s.band == "D2") & (s.rail == "left")]
    assert len(d1) > 20 and len(d2) >= 6
    # each wave through the band's analytic gain G (the Butterworth edges of maglevsim.monitoring.bands)
    for seg, band in ((d1, (3.0, 25.0)), (d2, (25.0, 70.0))):
        ga, gb = band_gain(np.array([10.0, 50.0]), band, 0.05)
        assert np.allclose(seg["value"], np.hypot(a * ga, b * gb) / np.sqrt(2), rtol=0.01)
    assert np.allclose(d1["value_std"], 5e-6)
    # registration of the exact joints on a regular line (every girder 20 m): the odometer's start decides
    assert res.registration.rms < 1e-6 and abs(res.registration.offset) < 1e-6


def test_segments_are_each_segment_s_mean_squares_nan_where_a_point_is():
    """The segments' values from running sums against each segment's own mean of squares (a mask
    per segment): the same values, and NaN where the profile's error bar is NaN in the segment."""
    line = parse_line({"line": {"name": "t", "length": "1 km"},
                       "girder": [{"start": f"{20 * k} m", "end": f"{20 * (k + 1)} m"} for k in range(50)]})
    rng = np.random.default_rng(6)
    x = np.arange(0.0, 1000.0, 0.05)
    prof = np.column_stack([np.convolve(rng.normal(0, 1e-4, x.size), np.ones(50) / 50, mode="same")
                            for _ in range(2)])
    std = np.full((x.size, 2), 5e-6) * (1 + rng.random((x.size, 2)))
    std[(x > 510) & (x < 515), 1] = np.nan
    joints = tuple(StepEstimate(rail, 20.0 * k, 1e-4, 1e-6, k) for k in range(1, 50) for rail in ("left", "right"))
    est = Estimate("m", joints, x, prof, (0.05, 100.0), profile_std=std)
    meta = PassMeta("p", "t", "V", "2026-01-01T00:00:00Z", 0.0, 0, "up", 0.0, 0.0, "")
    res = analyse_pass(line, EstimatedPass(meta, est, (20.0, 20.0, 20.0), 50.0, 0.0))
    c = res.registration.chainage(x)
    filtered = {band: ms_band_filter(x, prof, BANDS[band]) for band in set(res.segments.band) - {"settlement"}}
    seen_nan = 0
    for row in res.segments.itertuples():
        if row.band == "settlement":                       # a settlement point: tests/line/test_settlement.py
            continue
        r = 0 if row.rail == "left" else 1
        sel = (c >= row.start) & (c < row.end)
        filt = filtered[row.band]                          # the whole profile through the segment's band
        assert row.value == pytest.approx(np.sqrt(np.mean(filt[sel, r] ** 2)), rel=1e-9)
        direct = np.sqrt(np.mean(std[sel, r] ** 2))
        if np.isnan(direct):
            seen_nan += 1
            assert np.isnan(row.value_std)
        else:
            assert row.value_std == pytest.approx(direct, rel=1e-9)
    assert seen_nan >= 2                                   # the D1 and D2 segments holding 510-515 m
    # the settlement points every 6.25 m, 165 m (w + 2 x 70 m) in from the pass's ends, on both rails
    points = res.segments[res.segments["band"] == "settlement"]
    lo, hi = float(c.min()) + 165.0, float(c.max()) - 165.0
    want = 6.25 * np.arange(np.ceil(lo / 6.25), np.floor(hi / 6.25) + 1)
    assert want.size > 90 and sorted(set(points["start"])) == pytest.approx(list(want))
    assert (points.groupby("segment_id").size() == 2).all()


@pytest.mark.parametrize("level, quality", [(0.25, "good"), (0.6, "poor")])
def test_a_pass_missing_the_level_joints_is_good_one_missing_most_is_poor(level, quality):
    """Joints level to within the detection floor are missed by every pass: a pass that misses a
    quarter of the registry's joints in its span is good, one that misses most of them is not."""
    line = parse_line({"line": {"name": "t", "length": "1 km"},
                       "girder": [{"start": f"{20 * k} m", "end": f"{20 * (k + 1)} m"} for k in range(50)]})
    rng = np.random.default_rng(4)
    seen = [k for k in range(1, 50) if rng.random() >= level]
    x = np.arange(0.0, 1000.0, 0.05)
    joints = tuple(StepEstimate(rail, 20.0 * k, 1e-4, 1e-6, k) for k in seen for rail in ("left", "right"))
    est = Estimate("m", joints, x, np.zeros((x.size, 2)), (0.05, 100.0), profile_std=np.full((x.size, 2), 5e-6))
    meta = PassMeta("p", "t", "V", "2026-01-01T00:00:00Z", 0.0, 0, "up", 0.0, 0.0, "")
    row = analyse_pass(line, EstimatedPass(meta, est, (20.0, 20.0, 20.0), 50.0, 0.0)).row
    assert row["joints_matched"] == 2 * len(seen) and row["registration_rms"] < 1e-6
    assert row["quality"] == quality


def test_line_command_end_to_end(passes, tmp_path, capsys):
    store = tmp_path / "store"
    assert main(["line", "create", LINE, "--store", str(store)]) == 0
    survey = passes / "survey"
    assert main(["line", "ingest", LINE, str(survey), "--store", str(store), "--method", "template"]) == 0
    db = sqlite3.connect(store / "survey.sqlite")
    p = pd.read_sql_query("SELECT * FROM passes ORDER BY t", db)
    assert list(p.pass_id) == ["p1", "p2"]
    assert (p.registration_rms < 5e-3).all()
    # the odometer's start errors (+1.3 m, -0.8 m) are gone: the joints' registered chainage is the truth's
    line = load_line(EXAMPLE_LINE)
    truth = line.joints.set_index(["joint_id", "rail"])["chainage"]
    j = pd.read_sql_query("SELECT * FROM joints WHERE joint_id >= 0", db)
    err = j.chainage.to_numpy() - truth.loc[list(zip(j.joint_id, j.rail))].to_numpy()
    assert np.sqrt(np.mean(err ** 2)) < 5e-3
    inside = line.joints[(line.joints.chainage > PIECE[0] + 5) & (line.joints.chainage < PIECE[1] - 5)]
    assert j[j.pass_id == "p1"].joint_id.nunique() >= 0.9 * inside.joint_id.nunique()
    # resumable: the same folder again ingests nothing
    capsys.readouterr()
    assert main(["line", "ingest", LINE, str(survey), "--store", str(store), "--method", "template"]) == 0
    assert "0 passes ingested, 2 in the store already" in capsys.readouterr().out
    # a duplicate pass, and another line's pass: one line, exit 2, the store untouched
    before = (store / "survey.sqlite").stat().st_size, db.execute("SELECT count(*) FROM joints").fetchone()[0]
    assert main(["line", "ingest", LINE, str(survey / "passes" / "p1"), "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert "duplicate pass" in err and err.count("\n") == 1
    assert main(["line", "ingest", LINE, str(passes / "other" / "q1"), "--store", str(store)]) == 2
    assert "of line 'other'" in capsys.readouterr().err
    assert db.execute("SELECT count(*) FROM joints").fetchone()[0] == before[1]
    # state and report
    assert main(["line", "state", LINE, "--store", str(store)]) == 0
    assert "line example: 2 passes" in capsys.readouterr().out
    out = tmp_path / "report"
    # the report's figures made but not drawn (tests/undrawn.py): this test reads the page's text (the
    # report of test_settlement.py draws its map and an alarm's history)
    with undrawn_figures():
        assert main(["line", "report", LINE, "--store", str(store), "--out", str(out)]) == 0
    html = (out / "report.html").read_text()
    assert "<h2>Map</h2>" in html and "p1" in html and "p2" in html
    state = json.loads((out / "state.json").read_text())
    assert state["line"] == "example" and len(state["items"]) >= 20
    # the detectors' run length in days: A days at the store's k passes a day is A k passes
    k = len(p) / p.day.nunique()
    capsys.readouterr()
    assert main(["line", "state", LINE, "--store", str(store), "--arl-days", "400"]) == 0
    by_days = capsys.readouterr().out
    assert main(["line", "state", LINE, "--store", str(store), "--arl", f"{400 * k:g}"]) == 0
    assert capsys.readouterr().out == by_days
    for option, value in (("--arl-days", "0.5"), ("--arl", "1"), ("--window", "0")):
        assert main(["line", "state", LINE, "--store", str(store), option, value]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and option in err
    # the user's own SQL: one joint's history
    rows = db.execute("SELECT pass_id, step FROM joints WHERE joint_id = ? AND rail = 'left' ORDER BY t",
                      (int(j.joint_id.iloc[0]),)).fetchall()
    assert [r[0] for r in rows] == ["p1", "p2"]


def test_learned_registry_accepted(passes, tmp_path, capsys):
    """A line without girders: the passes' joints become landmarks, accept-joints writes them as girders."""
    src = load_line(EXAMPLE_LINE)
    text = EXAMPLE_LINE.read_text()
    bare = text[:text.index("[[girder]]")]
    line_file = tmp_path / "bare.toml"
    line_file.write_text(bare)
    store = tmp_path / "store"
    assert main(["line", "create", str(line_file), "--store", str(store)]) == 0
    assert main(["line", "ingest", str(line_file), str(passes / "survey"), "--store", str(store),
                 "--method", "template"]) == 0
    capsys.readouterr()
    assert main(["line", "accept-joints", str(line_file), "--store", str(store), "--to",
                 str(tmp_path / "accepted.toml")]) == 0
    learned = load_line(tmp_path / "accepted.toml")
    # the learned joints sit where the true ones are, up to the two odometers' mean start error (+0.25 m)
    # and their scale errors: relative to each other within millimetres
    lj = learned.joints
    tj = src.joints
    left = np.sort(lj[lj.rail == "left"].chainage.to_numpy())
    truth = tj[(tj.rail == "left") & (tj.chainage > left[0] - 1) & (tj.chainage < left[-1] + 1)].chainage.to_numpy()
    # every true joint learned (and at most two spurious detections the template method repeats in both passes)
    assert truth.size <= left.size <= truth.size + 2
    got = left[np.abs(left[:, None] - truth[None, :] - 0.25).argmin(axis=0)]
    b, a = np.polyfit(truth, got, 1)
    assert abs(a + b * 2150 - 2150) < 1.5
    assert np.abs(got - (a + b * truth)).max() < 0.02
    # the stored joints now carry the accepted line's ids
    db = sqlite3.connect(store / "survey.sqlite")
    ids = {r[0] for r in db.execute("SELECT DISTINCT joint_id FROM joints WHERE joint_id >= 0")}
    assert ids <= set(lj.joint_id)


def test_ingest_on_a_dask_cluster_as_locally(passes, tmp_path):
    """The estimation on a Dask cluster's worker, the writes here: the same rows as ingested locally."""
    import distributed

    from maglevsim.line.ingest import ingest_folder
    from maglevsim.line.store import SurveyStore

    line = load_line(EXAMPLE_LINE)
    one = tmp_path / "one" / "passes"
    one.mkdir(parents=True)
    src = passes / "survey" / "passes" / "p1"
    (one / "p1").mkdir()
    (one / "p1" / "pass.json").write_bytes((src / "pass.json").read_bytes())
    # the first 3 s of p1's record (its header and 6001 rows at 2 kHz, four joints a rail): the same
    # rows from the worker as from here is a property of any record, not of a long one
    rows = (src / "measured.csv").read_text().splitlines(keepends=True)
    (one / "p1" / "measured.csv").write_text("".join(rows[:6002]))
    with (distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c,
          SurveyStore.create(tmp_path / "dask", line.name) as store):
        s = ingest_folder(store, line, one.parent, method="template", scheduler=c.scheduler_address)
        assert s.ingested == ("p1",) and not s.refused
        remote = store.joints()
    with SurveyStore.create(tmp_path / "local", line.name) as store:
        ingest_folder(store, line, one.parent, method="template")
        local = store.joints()
    cols = ["joint_id", "rail", "chainage", "x", "step", "step_std"]
    assert len(local) >= 8 and (local.joint_id >= 0).all()
    pd.testing.assert_frame_equal(remote[cols], local[cols])
