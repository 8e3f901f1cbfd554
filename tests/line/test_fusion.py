"""Fusion against analytic results, CUSUM's false-alarm rate against its stated rate, and a change
told from a vehicle's calibration and a thermal camber."""

import math

import numpy as np
import pandas as pd
import pytest

from maglevsim.line import parse_line
from maglevsim.line.fusion import (
    DAY,
    cusum,
    cusum_arl,
    cusum_threshold,
    fuse,
    line_state,
    pass_factors,
    self_starting_t,
    trend,
)
from maglevsim.line.store import SurveyStore


def test_fuse_inverse_variance():
    # weights 1, 1/4, 1/16: mean 1.75 / 1.3125, std 1 / sqrt(1.3125); chi^2 / 2 = 1/3 < 1: no inflation
    f = fuse([1.0, 2.0, 4.0], [1.0, 2.0, 4.0], huber=None)
    assert f.value == pytest.approx(1.75 / 1.3125, rel=1e-12)
    assert f.std == pytest.approx(1 / math.sqrt(1.3125), rel=1e-12)
    # Huber leaves consistent data alone (every |r| < 1.345)
    assert fuse([1.0, 2.0, 4.0], [1.0, 2.0, 4.0]).value == pytest.approx(f.value, rel=1e-9)


def test_fuse_robust_to_a_bad_pass():
    rng = np.random.default_rng(11)
    y = rng.normal(0.0, 1.0, 20)
    bad = np.append(y, 100.0)
    plain = fuse(bad, np.ones(21), huber=None)
    robust = fuse(bad, np.ones(21))
    assert plain.value > 4
    assert abs(robust.value - y.mean()) < 0.15


def test_trend_against_polyfit():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 20 * DAY, 60))
    s = rng.uniform(0.5, 2.0, 60)
    y = 3.0 + 0.25 * (t - t.max()) / DAY + rng.normal(0, s)
    tr = trend(t, y, s)
    coef, cov = np.polyfit((t - t.max()) / DAY, y, 1, w=1 / s, cov="unscaled")
    assert tr.slope == pytest.approx(coef[0], rel=1e-9)
    assert tr.level == pytest.approx(coef[1], rel=1e-9)
    assert tr.slope_std == pytest.approx(math.sqrt(cov[0, 0]) * tr.birge, rel=1e-6)
    assert abs(tr.slope - 0.25) < 4 * tr.slope_std


@pytest.mark.parametrize("k, arl", [(0.5, 200.0), (0.75, 400.0)])
def test_cusum_false_alarm_rate(k, arl):
    h = cusum_threshold(arl, k)
    assert cusum_arl(h, k) == pytest.approx(arl, rel=1e-9)
    rng = np.random.default_rng(2024)
    z = rng.normal(size=400_000)
    runs, pos = [], 0
    while pos < z.size - 10 * arl:
        c = cusum(z[pos:pos + int(10 * arl)], k=k, h=h)
        assert c.alarm >= 0
        runs.append(c.alarm + 1)
        pos += c.alarm + 1
    # about 1000 runs: the mean run length within 15 % of the stated ARL (3 % standard error, and
    # Siegmund's approximation within a few per cent at these k, h)
    assert len(runs) > 500
    assert np.mean(runs) == pytest.approx(arl, rel=0.15)


def test_self_starting_t_against_its_definition():
    """The third value's departure by hand: two values before it, one degree of freedom."""
    from scipy.stats import norm
    from scipy.stats import t as student

    y, s = np.array([1.0, 3.0, 6.0, 2.0]), np.array([1.0, 2.0, 1.0, 0.5])
    z = self_starting_t(y, s)
    w = 1 / s[:2] ** 2
    m = np.sum(w * y[:2]) / np.sum(w)
    beta2 = np.sum(w * (y[:2] - m) ** 2) / 1
    t2 = (y[2] - m) / math.sqrt(beta2 * (s[2] ** 2 + 1 / np.sum(w)))
    assert z[:2].tolist() == [0.0, 0.0]
    assert z[2] == pytest.approx(norm.ppf(student.cdf(t2, 1)), rel=1e-12)


def test_self_starting_t_is_standard_normal_at_any_scale():
    """Values whose error bars are 0.07 of the stated ones (a segment's stated error bars are a
    multiple of its scatter): the departures are standard normal and uncorrelated, and a CUSUM of
    them alarms as often as one of true standard normal draws with the same threshold."""
    rng = np.random.default_rng(11)
    n, series, h = 60, 3000, cusum_threshold(300.0, 0.5)
    zs, alarms, ref = [], 0, 0
    for _ in range(series):
        s = rng.uniform(0.5, 2.0, n)
        z = self_starting_t(0.3 + 0.07 * s * rng.normal(size=n), s)[5:]
        zs.append(z)
        alarms += cusum(z, h=h).alarm >= 0
        ref += cusum(rng.normal(size=z.size), h=h).alarm >= 0
    z = np.concatenate(zs)
    assert abs(z.mean()) < 4 / math.sqrt(z.size) and z.var() == pytest.approx(1.0, abs=0.02)
    assert abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.01
    p = (alarms + ref) / (2 * series)
    assert abs(alarms - ref) / series < 4 * math.sqrt(2 * p * (1 - p) / series)


def test_pass_factors_recover_gains():
    rng = np.random.default_rng(8)
    steps = rng.uniform(0.1e-3, 1e-3, 40) * rng.choice([-1, 1], 40)
    g = rng.normal(0, 0.02, 12)
    rows = [(f"p{p}", j, "left", (1 + g[p]) * steps[j] + rng.normal(0, 1e-6), 1e-6)
            for p in range(12) for j in range(40)]
    joints = pd.DataFrame(rows, columns=["pass_id", "joint_id", "rail", "step", "step_std"])
    passes = pd.DataFrame({"pass_id": [f"p{p}" for p in range(12)], "vehicle": ["V"] * 12})
    f = pass_factors(joints, passes)
    got = f["factor"].to_numpy()
    # relative to the median pass (the reference of each joint is its median over passes)
    truth = (1 + g) / np.median(1 + g)
    assert np.abs(got / np.median(got) - truth / np.median(truth)).max() < 5e-3


def test_pass_factors_are_each_rail_s():
    """Each rail's gap sensors have their own gains: a vehicle 0.7 % high on the left and 0.7 % low on
    the right is corrected on each rail, not by one factor between them (which would leave 0.7 % on
    both rails' steps, a change of a large joint by its passes' error bars)."""
    rng = np.random.default_rng(9)
    steps = rng.uniform(0.1e-3, 1e-3, 40) * rng.choice([-1, 1], 40)
    gain = {("A", "left"): 1.007, ("A", "right"): 0.993, ("B", "left"): 0.998, ("B", "right"): 1.004}
    rows, vehicles = [], []
    for p in range(16):
        veh = "AB"[p % 2]
        vehicles.append(veh)
        for rail in ("left", "right"):
            rows += [(f"p{p}", j, rail, gain[veh, rail] * steps[j] + rng.normal(0, 1e-7), 1e-7) for j in range(40)]
    joints = pd.DataFrame(rows, columns=["pass_id", "joint_id", "rail", "step", "step_std"])
    passes = pd.DataFrame({"pass_id": [f"p{p}" for p in range(16)], "vehicle": vehicles})
    f = pass_factors(joints, passes)
    assert len(f) == 32 and set(f["rail"]) == {"left", "right"}
    for rail in ("left", "right"):
        mine = f[f["rail"] == rail].set_index("pass_id")["factor"]
        truth = np.array([gain[v, rail] for v in vehicles])
        truth = truth / np.median(truth)                        # each joint's reference: its median pass
        assert np.abs(mine[[f"p{p}" for p in range(16)]].to_numpy() / np.median(mine) - truth).max() < 5e-4


LINE = parse_line({"line": {"name": "t", "length": "1 km"},
                   "girder": [{"start": f"{20 * k} m", "end": f"{20 * (k + 1)} m"} for k in range(30)]})


def test_change_told_from_calibration_and_camber(tmp_path):
    """30 joints, two vehicles 3 % apart in gain, D2 segments with a 40 um daily camber; joint 7 on the left
    rail grows by 0.1 mm a week from day 10: it alone is alarmed, after day 10."""
    rng = np.random.default_rng(5)
    store = SurveyStore.create(tmp_path / "s", "t")
    steps = rng.uniform(0.2e-3, 0.8e-3, 31)
    t0 = 1.767e9
    gains = {"A": 1.03, "B": 0.97}
    for p in range(120):
        t = t0 + p * DAY / 4 + rng.uniform(0, 3600)
        day = int((t - t0) // DAY)
        veh = "A" if p % 2 else "B"
        gain = gains[veh] * (1 + rng.normal(0, 0.003))
        rows = []
        for j in range(1, 31):
            for rail in ("left", "right"):
                s = steps[j]
                if j == 7 and rail == "left" and day >= 10:
                    s += 0.1e-3 * (t - t0 - 10 * DAY) / (7 * DAY)
                rows.append((j, rail, 20.0 * (j - 1), 20.0 * (j - 1), gain * s + rng.normal(0, 2e-6), 2e-6, 1e-3))
        joints = pd.DataFrame(rows, columns=["joint_id", "rail", "chainage", "x", "step", "step_std", "x_std"])
        camber = 40e-6 * math.cos(2 * math.pi * (t % DAY) / DAY)
        segs = pd.DataFrame([(k, rail, "D2", 100.0 * k, 100.0 * (k + 1),
                              gain * (300e-6 + camber) + rng.normal(0, 5e-6), 5e-6)
                             for k in range(1, 8) for rail in ("left", "right")],
                            columns=["segment_id", "rail", "band", "start", "end", "value", "value_std"])
        store.add_pass({"pass_id": f"p{p:03d}", "line": "t", "vehicle": veh, "time": "x", "t": t, "day": day},
                       joints, segs)
    state = line_state(store, LINE, arl=1e4)
    # 4 passes a day: an ARL of 2,500 days is one of 10^4 passes
    pd.testing.assert_frame_equal(line_state(store, LINE, arl_days=2500.0), state)
    alarmed = state[state["change"]]
    assert list(zip(alarmed["kind"], alarmed["item_id"], alarmed["rail"])) == [("joint", 7, "left")]
    row = alarmed.iloc[0]
    assert 10 <= row["change_since_day"] <= 13
    # the fused steps, the calibration removed, close to the truth relative to the fleet's mean gain
    other = state[(state["kind"] == "joint") & ~state["change"]]
    truth = steps[other["item_id"].to_numpy()]
    assert np.abs(other["fused"].to_numpy() / truth - np.median(other["fused"].to_numpy() / truth)).max() < 0.01
    d2 = state[state["quantity"] == "D2"]
    assert (d2["camber"] > 20e-6).all()


def test_a_joint_no_longer_seen_is_reported_gone_and_one_seen_now_and_then_is_not(tmp_path):
    """Joint 5 is renewed level on day 10: the passes over it after that detect nothing there (its
    step below the detection floor), so its state is 0 within the floor and a change since day 10,
    not its last detected step kept silently. Joint 9, near the floor, is detected by half the passes
    at random: a few misses in a row are no change. Nothing else changes."""
    from maglevsim.line.judge import judge

    rng = np.random.default_rng(12)
    store = SurveyStore.create(tmp_path / "s", "t")
    steps = rng.uniform(0.2e-3, 0.8e-3, 31)
    steps[9] = 3e-5
    t0 = 1.767e9
    for p in range(60):
        t = t0 + p * DAY / 3
        day = int((t - t0) // DAY)
        rows = []
        for j in range(1, 31):
            if (j == 5 and day >= 10) or (j == 9 and rng.random() < 0.5):
                continue                                        # missed: below the detection floor
            for rail in ("left", "right"):
                rows.append((j, rail, 20.0 * (j - 1), 20.0 * (j - 1), steps[j] + rng.normal(0, 2e-6), 2e-6, 1e-3))
        joints = pd.DataFrame(rows, columns=["joint_id", "rail", "chainage", "x", "step", "step_std", "x_std"])
        store.add_pass({"pass_id": f"p{p:03d}", "line": "t", "vehicle": "V", "time": "x", "t": t, "day": day},
                       joints, joints.iloc[:0][[]].assign(segment_id=[], rail=[], band=[], start=[], end=[],
                                                          value=[], value_std=[]))
    state = line_state(store, LINE, arl=1e4)
    gone = state[state["vanished"].astype(bool)]
    assert sorted(zip(gone["item_id"], gone["rail"])) == [(5, "left"), (5, "right")]
    assert (gone["value"] == 0.0).all() and (gone["change_since_day"] == 10).all()
    assert (gone["value_std"] < 0.1e-3).all()                   # the floor: the smallest steps the passes report
    assert list(state[state["change"]]["item_id"].unique()) == [5]
    _, alarms = judge(state, LINE)
    mine = alarms[alarms["level"] == "change"]
    assert len(mine) == 2 and mine["message"].str.contains("no longer seen since day 10").all()


def _segment_store(tmp_path, rng, *, passes=60, segments=60, noise=8e-6, stated=100e-6):
    """D1 segments of a 1.5 km line: each a true RMS, the estimator's systematic error of the segment
    (drawn once, of :data:`SYSTEMATIC`'s size) and each pass's gain on each rail (1 % RMS) and its
    own noise of ``noise`` RMS, the passes' stated ``value_std`` ``stated`` (many times the noise)."""
    from maglevsim.line.fusion import SYSTEMATIC

    store = SurveyStore.create(tmp_path / "s", "t")
    truth = rng.uniform(0.3e-3, 1.2e-3, (segments, 2))
    bias = rng.normal(0.0, SYSTEMATIC["D1"], (segments, 2))
    t0 = 1.767e9
    for p in range(passes):
        t = t0 + p * DAY / 4 + rng.uniform(0, 3600)
        gain = 1 + rng.normal(0, 0.01, 2)
        rows = [(k, rail, "D1", 25.0 * k, 25.0 * (k + 1),
                 gain[r] * (truth[k, r] + bias[k, r]) + rng.normal(0, noise), stated)
                for k in range(segments) for r, rail in enumerate(("left", "right"))]
        segs = pd.DataFrame(rows, columns=["segment_id", "rail", "band", "start", "end", "value", "value_std"])
        joints = pd.DataFrame(columns=["joint_id", "rail", "chainage", "x", "step", "step_std", "x_std"])
        store.add_pass({"pass_id": f"p{p:03d}", "line": "t", "vehicle": "V", "time": "x", "t": t,
                        "day": int((t - t0) // DAY)}, joints, segs)
    return store, truth


def test_segment_state_standard_deviation_is_honest(tmp_path):
    """Passes that state 100 um for values good to 8 um: the state's standard deviation follows the
    passes' scatter and the estimator's systematic error, so the states' errors against the truth
    (relative to the fleet's median gain) over their standard deviations have an RMS near 1, and
    no change is alarmed."""
    rng = np.random.default_rng(33)
    store, truth = _segment_store(tmp_path, rng)
    state = line_state(store, LINE, arl=1e4)
    d1 = state[state["quantity"] == "D1"].sort_values(["item_id", "rail"])
    want = truth[d1["item_id"].to_numpy(), (d1["rail"] == "right").to_numpy().astype(int)]
    err = d1["value"].to_numpy() - want * np.median(d1["value"].to_numpy() / want)
    z = err / d1["value_std"].to_numpy()
    # 120 states: the RMS of z within about 3 of its standard errors (1 / sqrt(240) = 6.5 %) of 1
    assert len(z) == 120 and 0.8 < math.sqrt(np.mean(z ** 2)) < 1.2
    assert (d1["value_std"] < 10e-6).all()
    assert not state["change"].any()


def test_ramp_glr_false_alarm_rate():
    """Null histories drawn with another seed than the threshold's: the first alarms per pass at
    the threshold of an ARL of 1000 passes are about 1 / 1000 (72 expected; 12 % standard error)."""
    from maglevsim.line.fusion import first_alarm_rate, glr_null, glr_threshold

    stat = glr_null(300, 60, seed=7)
    rate = first_alarm_rate(stat, glr_threshold(1e3))
    assert 0.6e-3 < rate < 1.35e-3


@pytest.mark.parametrize("per_day", [2, 12])
def test_ramp_glr_false_alarm_rate_per_day(per_day):
    """At ``per_day`` passes a day, null histories drawn with another seed than the thresholds':
    the first alarms per day at the threshold of an ARL of 250 days (250 ``per_day`` passes) are
    about 1 / 250 (300 histories of 60 days: 72 expected; 12 % standard error)."""
    from maglevsim.line.fusion import first_alarm_rate, glr_null, glr_threshold

    stat = glr_null(300, 60, per_day=per_day, seed=7)
    rate = first_alarm_rate(stat, glr_threshold(250.0 * per_day, per_day)) * per_day
    assert 0.6 / 250 < rate < 1.35 / 250


def test_glr_calibrate_is_the_least_threshold_holding_the_rate():
    """glr_calibrate's threshold against the rate counted on glr_null's statistic of the same
    draws: at most 1 / A per day at the threshold, more than that one grid step below it."""
    from maglevsim.line.fusion import first_alarm_rate, glr_calibrate, glr_null

    thresholds, alarms = glr_calibrate([40.0], per_day=3, series=40, days=30, seed=5)
    h = thresholds[40.0]
    stat = glr_null(40, 30, per_day=3, seed=5)
    assert first_alarm_rate(stat, h) * 3 <= 1 / 40 < first_alarm_rate(stat, h - 0.05) * 3
    assert alarms[40.0] == int((stat > h).any(axis=1).sum())


def test_ramp_glr_detects_a_ramp_when_theory_says():
    """A ramp of 0.25 noise standard deviations a day from day 5 (20 passes before it), 4 passes a
    day, the level and the camber unknown: the noncentrality of the ramp's F at its true start,
    lambda(d) = (b / sigma)^2 (k d^3 / 3 - (k d^2 / 2)^2 / (n_0 + k d)), reaches the threshold at
    d*; the median first alarm falls within a day of d* (a little earlier: the GLR takes the best
    start), the ramp's start is found near day 5, and its side is a rise."""
    from maglevsim.line.fusion import glr_threshold, ramp_glr

    b, k, n0 = 0.25, 4, 20
    h = glr_threshold(1e5)
    d = np.linspace(0.5, 30, 3000)
    lam = b ** 2 * (k * d ** 3 / 3 - (k * d ** 2 / 2) ** 2 / (n0 + k * d))
    d_star = float(d[np.argmax(lam >= h)])
    rng = np.random.default_rng(41)
    delays, starts = [], []
    for _ in range(60):
        n = 30 * k
        t = (np.arange(n) // k + (6 + 16 * (np.arange(n) % k + rng.uniform(size=n)) / k) / 24) * DAY
        y = 3.0 + 0.4 * np.cos(2 * np.pi * (t % DAY) / DAY) + b * np.maximum(t / DAY - 5.0, 0) + rng.normal(size=n)
        g = ramp_glr(t, y, np.ones(n))
        assert g.alarm >= 0 and g.side == 1
        delays.append(t[g.alarm] / DAY - 5.0)
        starts.append(t[g.start] / DAY)
    assert d_star - 1.0 < np.median(delays) < d_star + 0.5
    assert abs(np.median(starts) - 5.0) < 1.5


def test_ramp_glr_winsorized_holds_its_rate_and_ignores_two_far_passes():
    """The winsorized GLR (``clip``, the default) on glr_null's draws of another seed than the
    threshold's: its first alarms per pass at the threshold of an ARL of 1000 passes are fewer than
    the unclipped statistic's on the same draws, and at least 0.6 of them (about 0.8 simulated).
    Two passes 4.5 standard deviations off among the last four of 12 days raise the unclipped
    GLR's ramp (F 34.6 above 29.0 at an ARL of 10^5) and not the winsorized one's."""
    from maglevsim.line.fusion import _null_times, first_alarm_rate, glr_null, glr_threshold, ramp_glr

    h = glr_threshold(1e3)
    plain = first_alarm_rate(glr_null(300, 60, seed=7), h)
    rng = np.random.default_rng(7)
    stats = []
    for _ in range(300):                          # glr_null's draws, in its order
        t = _null_times(rng, 240, 4)
        y = rng.normal(size=240)
        stats.append(ramp_glr(t * DAY, y, np.ones(240), threshold=h).statistic)
    clipped = first_alarm_rate(np.array(stats), h)
    assert 0.6 * plain <= clipped < plain
    rng = np.random.default_rng(1)
    t = _null_times(rng, 48, 4) * DAY
    y = rng.normal(size=48)
    y[[-4, -2]] += 4.5
    assert ramp_glr(t, y, np.ones(48), clip=None).alarm >= 0
    assert ramp_glr(t, y, np.ones(48)).alarm < 0
