"""The smoother on records whose speed changes: the pieces' plan and the joints of a vehicle
accelerating, and of one braking to a stop."""

import math

import numpy as np
import pytest

import maglevsim as ms
from maglevsim.errors import RecordError
from maglevsim.monitoring import estimate
from maglevsim.monitoring.plugins import resolve_method
from maglevsim.monitoring.score import score_bands, score_profile
from maglevsim.monitoring.smoother.varying import plan_pieces, smoothed_speed, varying_speed
from maglevsim.records import Record


def test_a_speed_ramp_is_cut_into_pieces_within_the_band_as_many_as_the_ratio_allows():
    dt, band = 1e-3, 0.02
    t = np.arange(0.0, 20.0, dt)
    v = 5.0 + 1.25 * t                                       # 5 -> 30 m/s
    x = 5.0 * t + 0.625 * t ** 2
    pieces, still = plan_pieces(x, v, band, 2.0, 4.0)
    ratio = (1 + band) / (1 - band)
    assert still == []
    # the cores tile the record, each within the band's ratio
    assert pieces[0][1] == 0 and pieces[-1][2] == t.size
    assert all(a[2] == b[1] for a, b in zip(pieces, pieces[1:]))
    for w0, c0, c1, w1, vc in pieces:
        assert v[c0:c1].max() <= ratio * v[c0:c1].min() + 1e-12
        assert w0 <= c0 < c1 <= w1
        assert x[c0] - x[w0] <= 4.0 + 1.0 * dt * 30 and (w0 == 0 or x[c0] - x[w0] >= 4.0 - dt * 30)
    # a geometric ramp of speeds: log(30 / 5) / log(ratio) pieces (the last one partial)
    assert len(pieces) == math.ceil(math.log(v[-1] / v[0]) / math.log(ratio))


def test_a_vehicle_standing_still_is_a_stretch_not_estimated():
    dt = 1e-3
    t = np.arange(0.0, 10.0, dt)
    v = np.clip(20.0 - 4.0 * t, 0.0, None)                  # stops at 5 s
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    pieces, still = plan_pieces(x, v, 0.02, 2.0, 4.0)
    (s0, s1), = still
    assert t[s0] == pytest.approx(4.5, abs=2 * dt) and s1 == t.size
    assert all(c1 <= s0 and w1 <= s0 for _, _, c1, w1, _ in pieces)


def test_a_constant_speed_with_tachometer_noise_is_one_piece():
    rng = np.random.default_rng(3)
    v = 12.0 + 0.05 * rng.standard_normal(20_000)
    assert not varying_speed(v, 5e-4, 0.02)
    assert varying_speed(np.linspace(12.0, 13.0, 20_000), 5e-4, 0.02)
    assert smoothed_speed(v, 5e-4).std() < 3 * 0.05 / math.sqrt(1000)     # the mean of 0.5 s of samples


def _run(speed_table: str, duration: float):
    sc = ms.Scenario.from_text(f"""
[run]
duration = "{duration} s"
sample_rate = "2 kHz"
speed = {speed_table}
[[guideway.joints]]
rail = "left"
spacing = "4 m"
first = "3 m"
height = {{ uniform = ["0.3 mm", "1 mm"] }}
seed = 1
[[guideway.joints]]
rail = "right"
spacing = "4 m"
first = "5 m"
height = {{ uniform = ["0.3 mm", "1 mm"] }}
seed = 2
[noise]
gap = "1 um"
current = "5 mA"
acceleration = "0.01 m/s^2"
seed = 4
""")
    run = ms.run_scenario(sc)
    m = run.measured
    x_true = np.interp(m.t, run.inputs.t, run.inputs.x_front)
    speed = np.maximum(np.gradient(x_true, m.t), 0.0)          # the speed exact
    record = Record(m.t, {n.removesuffix("_meas"): m[n] for n in m.outputs}, speed=speed)
    return record, run.joints, run


def _matched(est, joints):
    out = []
    for rail, xj, hj in joints:
        near = [j for j in est.joints if j.rail == rail and abs(j.x - xj) < 0.1]
        out.append((near[0].x - xj, near[0].height - hj) if near else None)
    return out


def test_the_joints_of_a_vehicle_accelerating_from_8_to_13_m_s_are_found_at_their_places():
    """Ideal case (the linear Table 1 loop, the vehicle as told, the speed exact): every joint found,
    and nothing else, its height within micrometres (the smoother at one speed is off by a hundred
    and more on such a record, and misses a third of its joints)."""
    record, joints, run = _run('[["0 s", "8 m/s"], ["2 s", "13 m/s"]]', 2.0)
    lo, hi = 1.0, record.x_front()[-1] - 1.0
    true = [(j.rail, j.position, j.height) for j in joints if lo < j.position < hi]
    est = estimate(record, method="smoother", options={"speed_tolerance": 0})
    assert est.info["speed_pieces"]["count"] >= 10
    pairs = _matched(est, true)
    assert all(p is not None for p in pairs) and sum(lo < j.x < hi for j in est.joints) == len(pairs)
    dx, dh = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    assert np.sqrt(np.mean(dh ** 2)) < 10e-6 and np.abs(dx).max() < 0.01
    # the profile, one pass of the smoother at the scheduled speeds: the rail's steps to about a tenth
    # of their short-wave content (8 and 10 % on this record), its error bars not below what it gets
    tr = run.inputs
    rails = np.column_stack([tr.h[:, 0], tr.h[:, 2]])
    short = [b for b in score_bands(est.x, est.profile, tr.x_front, rails) if b.band == "short"]
    assert all(b.relative < 0.15 for b in short)
    claimed = score_profile(est.x, est.profile, tr.x_front, rails, est.band)
    assert claimed <= 2 * float(np.median(est.profile_std))


def test_a_record_braking_to_a_stop_is_estimated_where_the_vehicle_moves_and_other_methods_refuse_it():
    record, joints, _ = _run('[["0 s", "12 m/s"], ["2 s", "0 m/s"], ["2.5 s", "0 m/s"]]', 2.5)
    x_stop = record.x_front()[-1]
    est = estimate(record, method="smoother", options={"speed_tolerance": 0, "speed_band": 0.05})
    (lo, hi), = est.info["speed_pieces"]["not_estimated_m"]
    assert hi == pytest.approx(x_stop, abs=1e-6) and x_stop - lo == pytest.approx(2.0 ** 2 / (2 * 12 / 2.0), rel=0.05)
    true = [(j.rail, j.position, j.height) for j in joints if 1.0 < j.position < lo - 1.0]
    pairs = _matched(est, true)
    assert all(p is not None for p in pairs)
    assert np.sqrt(np.mean(np.array([p[1] for p in pairs]) ** 2)) < 10e-6
    with pytest.raises(RecordError, match="the speed is 0 in places"):
        estimate(record, method="template")
    with pytest.raises(RecordError, match="the speed is 0 in places"):
        resolve_method("double-integration")(record, ms.Parameters.paper())
