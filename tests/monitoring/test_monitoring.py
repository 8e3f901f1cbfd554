"""Guideway monitoring: the model-based estimator and the double-integration baseline on
records simulated from known joints; scoring; the command line."""

import json

import numpy as np
import pandas as pd
import pytest

import maglevsim as ms
from maglevsim import RecordError
from maglevsim.cli import main
from maglevsim.inputs import cosine_step
from maglevsim.monitoring import Record, estimate_double_integration, estimate_template
from maglevsim.monitoring.score import match_joints, score_joints

TRUTH = [("left", 5.3, 0.5e-3), ("right", 5.3, -0.3e-3), ("left", 17.77, 0.2e-3), ("right", 30.1, 1e-3),
         ("left", 42.0, -0.8e-3)]
NOISE = {"g": 2e-6, "i": 0.02, "a": 0.02}


def simulate_record(joints, *, speed=20.0, duration=3.0, rate=2000, oversample=16, noise=0.0, bias=0.0, seed=0,
                    channels="gia"):
    """A record logged at ``rate`` from a simulation ``oversample`` times finer (point samples)."""
    p = ms.Parameters.paper()
    tf = np.arange(int(duration * rate * oversample) + 1) / (rate * oversample)
    xf = speed * tf
    h = np.zeros((tf.size, 4))
    for rail, x, H in joints:
        front, rear = (0, 1) if rail == "left" else (2, 3)
        h[:, front] += cosine_step(xf - x, H, 0.02)
        h[:, rear] += cosine_step(xf - p.l_v - x, H, 0.02)
    names = [f"{q}{k}" for q in channels for k in range(1, 5)]
    res = ms.simulate(ms.closed_loop(p), tf, h, outputs=names)
    rng = np.random.default_rng(seed)
    ch = {}
    for n in names:
        y = res[n][::oversample].copy()
        y += rng.normal(0.0, NOISE[n[0]] * noise, y.size)
        if n[0] == "a":
            y += bias
        ch[n] = y
    return Record(tf[::oversample], ch, speed, 0.0)


def _by_rail(est):
    return {rail: [(j.x, j.height) for j in est.joints_on(rail)] for rail in ("left", "right")}


def test_noise_free_record_gives_the_true_steps():
    est = estimate_template(simulate_record(TRUTH))
    found = _by_rail(est)
    for rail in ("left", "right"):
        true = sorted((x, H) for r, x, H in TRUTH if r == rail)
        assert len(found[rail]) == len(true)
        for (x, H), (xt, Ht) in zip(found[rail], true):
            assert x == pytest.approx(xt, abs=1e-6)          # micrometres
            assert H == pytest.approx(Ht, rel=1e-6)          # to the simulation's precision


def test_noisy_record_heights_within_their_deviation():
    est = estimate_template(simulate_record(TRUTH, noise=1.0, bias=0.05, seed=4))
    df_t = pd.DataFrame(TRUTH, columns=["rail", "x", "height"])
    df_e = pd.DataFrame([(j.rail, j.x, j.height, j.height_std) for j in est.joints],
                        columns=["rail", "x", "height", "height_std"])
    pairs = match_joints(df_t, df_e, 0.02)
    assert len(pairs) == len(TRUTH) == len(df_e)
    z = [(df_e.height[e] - df_t.height[t]) / df_e.height_std[e] for t, e in pairs]
    assert np.max(np.abs(z)) < 5                              # errors consistent with the reported deviation
    assert max(df_e.height_std) < 2e-6


def test_a_constant_bias_hurts_neither_the_model_nor_the_offline_baseline():
    truth = [("left", 3.0 + 12 * k, 0.5e-3) for k in range(4)]
    err = {}
    for bias in (0.0, 1.0):
        rec = simulate_record(truth, noise=1.0, bias=bias, seed=1, duration=3.0)
        for name, f in (("template", estimate_template), ("baseline", estimate_double_integration)):
            est = f(rec)
            df_e = pd.DataFrame([(j.rail, j.x, j.height) for j in est.joints], columns=["rail", "x", "height"])
            res = score_joints(pd.DataFrame(truth, columns=["rail", "x", "height"]), df_e, 0.1)
            err[name, bias] = res[5]                          # height RMS error
    assert err["baseline", 1.0] == pytest.approx(err["baseline", 0.0], rel=0.05)   # the mean removed offline
    assert err["template", 1.0] == pytest.approx(err["template", 0.0], rel=0.05)
    assert err["template", 0.0] < err["baseline", 0.0] / 5


def test_right_rail_step_is_not_reported_on_the_left():
    est = estimate_template(simulate_record([("right", 10.0, 1e-3)], noise=1.0, seed=2))
    assert est.joints_on("left") == []
    (j,) = est.joints_on("right")
    assert j.x == pytest.approx(10.0, abs=0.005) and j.height == pytest.approx(1e-3, abs=5e-6)


def test_missing_channels_still_work_and_say_so():
    rec = simulate_record(TRUTH[:2], noise=1.0, seed=3, channels="i")
    est = estimate_template(rec)
    assert {j.rail for j in est.joints} == {"left", "right"}
    assert any("no gap channels" in n for n in est.notes)
    assert any("profile holds the steps only" in n for n in est.notes)
    full = simulate_record(TRUTH[:2], noise=1.0, seed=3)
    left_only = Record(full.t, {k: v for k, v in full.channels.items() if k in ("g1", "g2")}, full.speed)
    est = estimate_template(left_only)
    assert any("right rail: no channel" in n for n in est.notes)
    assert est.joints_on("right") == [] and len(est.joints_on("left")) == 1
    base = estimate_double_integration(Record(full.t, {"g1": full.channels["g1"]}, full.speed))
    assert base.joints == () and any("needs g1 and a1" in n for n in base.notes)


def test_bad_records():
    t = np.arange(100) * 5e-4
    with pytest.raises(RecordError, match="no usable channel"):
        Record(t, {}, 20.0)
    with pytest.raises(RecordError, match="time must increase"):
        Record(np.r_[t[:50], t[49], t[51:]], {"g1": np.zeros(100)}, 20.0)
    with pytest.raises(RecordError, match="speed"):
        Record(t, {"g1": np.zeros(100)}, 0.0)
    with pytest.raises(RecordError, match="unknown channel"):
        Record(t, {"q1": np.zeros(100)}, 20.0)


def test_matching_and_scores_by_hand():
    true = pd.DataFrame({"rail": ["left", "left", "right"], "x": [1.0, 13.0, 1.0], "height": [1e-3, -5e-4, 2e-4]})
    est = pd.DataFrame({"rail": ["left", "left", "right", "left"], "x": [1.01, 13.05, 9.0, 1.08],
                        "height": [1.1e-3, -5e-4, 2e-4, 1e-3]})
    pairs = match_joints(true, est, 0.1)
    assert sorted(pairs) == [(0, 0), (1, 1)]                 # closest first; right at 9 m no match
    n_t, n_e, n_m, rec, prec, h_rmse, h_max, x_rmse, x_max = score_joints(true, est, 0.1)
    assert (n_t, n_e, n_m) == (3, 4, 2)
    assert rec == pytest.approx(2 / 3) and prec == pytest.approx(0.5)
    assert h_rmse == pytest.approx(np.sqrt((1e-4**2 + 0) / 2))
    assert x_max == pytest.approx(0.05)


def test_estimate_and_score_commands(tmp_path):
    rec = simulate_record(TRUTH, noise=1.0, seed=5)
    df = pd.DataFrame({"t": rec.t, **rec.channels})
    df.to_csv(tmp_path / "rec.csv", index=False)
    truth = tmp_path / "truth"
    truth.mkdir()
    pd.DataFrame(TRUTH, columns=["rail", "x", "height"]).to_csv(truth / "joints.csv", index=False)
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "est"), "--speed", "20 m/s",
                 "--method", "template"]) == 0          # the matched-filter method on its own model
    joints = pd.read_csv(tmp_path / "est" / "joints.csv")
    assert list(joints.columns) == ["rail", "x", "height", "height_std"] and len(joints) == len(TRUTH)
    assert main(["score", str(tmp_path / "est"), "--truth", str(truth)]) == 0
    score = json.loads((tmp_path / "est" / "score.json").read_text())
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert score["height_rmse"] < 1e-6 and score["position_rmse"] < 1e-3
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "b"), "--speed", "20 m/s",
                 "--method", "double-integration"]) == 0
    assert (tmp_path / "b" / "estimate.png").exists()


@pytest.mark.parametrize("args, fragment", [
    (["estimate", "REC", "--out", "O"], "no speed"),
    (["estimate", "NOPE", "--out", "O", "--speed", "20 m/s"], "no such file"),
    (["estimate", "REC", "--out", "O", "--speed", "20"], "--speed"),
])
def test_estimate_errors_are_one_line(tmp_path, capsys, args, fragment):
    t = np.arange(200) * 5e-4
    pd.DataFrame({"t": t, "g1": np.zeros(200)}).to_csv(tmp_path / "rec.csv", index=False)
    args = [a.replace("REC", str(tmp_path / "rec.csv")).replace("NOPE", str(tmp_path / "nope.csv"))
            .replace("O", str(tmp_path / "o")) if a != "--out" else a for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_score_window_leaves_out_joints_the_record_did_not_see_with_both_magnets():
    true = pd.DataFrame(TRUTH, columns=["rail", "x", "height"])
    # the last true joint (42 m) lies past the window: not a miss; a detection past it not a false one
    est = pd.DataFrame([t for t in TRUTH[:-1]] + [("left", 44.0, 1e-3)], columns=["rail", "x", "height"])
    n_t, n_e, n_m, recall, precision, *_ = score_joints(true, est, 0.1, window=(0.0, 41.5))
    assert (n_t, n_e, n_m, recall, precision) == (4, 4, 4, 1.0, 1.0)
    # without the window the same estimate misses one and reports one that is not there
    n_t, n_e, n_m, recall, precision, *_ = score_joints(true, est, 0.1)
    assert (n_t, n_e, n_m) == (5, 5, 4) and recall == pytest.approx(0.8)


def test_score_dir_windows_the_joints_with_l_v(tmp_path):
    """maglevsim score: told l_v, a joint the front magnets meet in the record's last l_v is left out."""
    import warnings

    from maglevsim.monitoring.score import score_dir

    truth, est = tmp_path / "truth", tmp_path / "est"
    truth.mkdir()
    est.mkdir()
    pd.DataFrame({"t": [0.0, 1.0], "x_front": [0.0, 20.0]}).to_csv(truth / "truth.csv", index=False)
    pd.DataFrame({"rail": ["left", "left"], "x": [10.0, 19.8], "height": [1e-3, 1e-3]}).to_csv(truth / "joints.csv",
                                                                                              index=False)
    pd.DataFrame({"rail": ["left"], "x": [10.0], "height": [1e-3]}).to_csv(est / "joints.csv", index=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                     # folders written by hand: no manifest
        told = score_dir(est, truth, l_v=0.5)
        blind = score_dir(est, truth)
    assert (told.n_true, told.recall) == (1, 1.0)
    assert (blind.n_true, blind.recall) == (2, 0.5)


def test_the_summary_gives_the_profile_error_along_the_record(tmp_path, capsys):
    """``estimate``'s summary line of the profile's error: one figure per rail where it is the same
    along the record; the median and the range where it changes (a slow stretch's error is larger),
    never the first point's alone."""
    from types import SimpleNamespace

    from maglevsim.cli.monitoring import _summary
    from maglevsim.monitoring import Estimate

    x = np.linspace(0.0, 10.0, 11)
    even = Estimate("model", (), x, np.zeros((11, 2)), (0.05, 20.0), profile_std=np.full((11, 2), 4e-5))
    _summary(SimpleNamespace(label="model"), even, tmp_path)
    assert "profile error (1 sd, in that band): left 40 um, right 40 um\n" in capsys.readouterr().out
    std = np.column_stack([np.r_[6.6e-4, np.full(10, 3e-5)], np.r_[2e-4, np.full(10, 3.4e-5)]])
    varying = Estimate("model", (), x, np.zeros((11, 2)), (0.05, 20.0), profile_std=std)
    _summary(SimpleNamespace(label="model"), varying, tmp_path)
    assert ("profile error (1 sd, in that band): left 30 um (median; 30 to 660 along the record), "
            "right 34 um (median; 34 to 200 along the record)") in capsys.readouterr().out
