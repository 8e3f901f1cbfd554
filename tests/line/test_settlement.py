"""The settlement fit against the least-squares property it rests on, and a settling pier told from a
thermal camber and a vehicle's calibration by the line's state."""

import math

import numpy as np
import pandas as pd
import pytest

from maglevsim.line import parse_line
from maglevsim.line.fusion import DAY, line_state
from maglevsim.line.judge import judge
from maglevsim.line.settlement import (
    SETTLEMENT,
    SETTLEMENT_BAND,
    SETTLEMENT_STEP,
    SETTLEMENT_WIDTH,
    settlement_fit,
    settlement_points,
)
from maglevsim.line.store import SurveyStore
from maglevsim.monitoring.bands import band_filter, band_gain

LINE = parse_line({"line": {"name": "t", "length": "1 km"}})


def _dip(x, centre, depth):
    u = (x - centre) / SETTLEMENT_WIDTH
    return np.where(np.abs(u) < 1, -depth * 0.5 * (1 + np.cos(np.pi * u)), 0.0)


def test_points_every_step_from_the_line_start():
    p = settlement_points(100.0, 1100.0)
    assert p[0] == 100.0 and p[-1] == 1100.0
    assert np.allclose(np.diff(p), SETTLEMENT_STEP)


def test_fit_returns_the_depth_of_a_dip_of_its_shape_and_nothing_far_from_it():
    """The fit is linear in the profile, and a dip of the template's shape and width, band-passed
    as the template is, is the template times its depth: fit(roughness + dip) - fit(roughness) is
    the depth at the dip's centre (exactly, but for the band filter's end effects, far from here)
    and 0 beyond the template's reach (w + 70 m)."""
    rng = np.random.default_rng(7)
    x = np.arange(0.0, 1200.0, 0.05)
    rough = np.cumsum(rng.normal(0, 2e-5, (x.size, 2)), axis=0)       # a random walk, mm-scale
    dip = np.column_stack([_dip(x, 600.0, 0.3e-3), _dip(x, 600.0, 0.1e-3)])
    std = np.full((x.size, 2), 20e-6)
    points = settlement_points(0.0, 1200.0)
    trim = SETTLEMENT_BAND[1] + SETTLEMENT_WIDTH
    k0, a0, s0 = settlement_fit(x, band_filter(x, rough, SETTLEMENT_BAND), std, x, points, trim=trim)
    k1, a1, _ = settlement_fit(x, band_filter(x, rough + dip, SETTLEMENT_BAND), std, x, points, trim=trim)
    assert np.array_equal(k0, k1)
    assert points[k0].min() >= trim and points[k0].max() <= 1200.0 - 0.05 - trim
    change = a1 - a0
    at = int(np.flatnonzero(points[k0] == 600.0)[0])
    assert change[at] == pytest.approx([0.3e-3, 0.1e-3], rel=2e-3)
    # the fit rings as the band-pass does: w away -0.6 of the depth; beyond 2 (w + 70 m) under 1 %
    near = np.abs(points[k0] - 600.0) == SETTLEMENT_WIDTH
    assert np.all(change[near] / [0.3e-3, 0.1e-3] < -0.5)
    far = np.abs(points[k0] - 600.0) >= 2 * (SETTLEMENT_WIDTH + SETTLEMENT_BAND[1])
    assert np.abs(change[far]).max() < 0.01 * 0.3e-3
    # the standard deviation: the RMS of a constant profile_std is that constant
    assert np.allclose(s0, 20e-6, rtol=1e-6)
    # registered chainage offset from the grid: the same depths at the shifted points
    k2, a2, _ = settlement_fit(x, band_filter(x, rough + dip, SETTLEMENT_BAND), std, x + 4 * SETTLEMENT_STEP,
                               points, trim=trim)
    assert a2[np.flatnonzero(points[k2] == 625.0)[0]] == pytest.approx(a1[at], rel=1e-9)


def test_a_settling_pier_is_alarmed_and_a_camber_and_a_calibration_are_not(tmp_path):
    """Settlement points every 6.25 m over 1 km, 100 passes of two vehicles 3 % apart in gain (30 joints
    give each pass's factor), each point's value its roughness projection (up to 5 mm) plus a daily camber of 40 um and noise of
    60 um per rail; the point at 500 m settles 0.5 mm over 30 days from day 5, on both rails. Only
    points near it are alarmed, as settling (the depth grows), after day 5; the line's state holds
    the two rails' mean."""
    rng = np.random.default_rng(12)
    store = SurveyStore.create(tmp_path / "s", "t")
    points = settlement_points(0.0, 1000.0)
    base = rng.uniform(-5e-3, 5e-3, (points.size, 2))
    response = np.clip(1 - np.abs(points - 500.0) / SETTLEMENT_WIDTH, 0, None)   # the fit's reach, roughly
    steps = rng.uniform(0.2e-3, 0.8e-3, 31)       # the joints that give each pass's factor per rail
    gains = {"A": 1.03, "B": 0.97}
    t0 = 1.767e9
    for p in range(100):
        t = t0 + p * DAY / 4 + rng.uniform(0, 3600)
        day = int((t - t0) // DAY)
        veh = "A" if p % 2 else "B"
        depth = 0.5e-3 * min(1.0, max(0.0, (t - t0 - 5 * DAY) / (30 * DAY)))
        camber = 40e-6 * math.cos(2 * math.pi * (t % DAY) / DAY)
        value = gains[veh] * (base + depth * response[:, None] + camber) + rng.normal(0, 60e-6, base.shape)
        segs = pd.DataFrame([(k, rail, SETTLEMENT, points[k], points[k], value[k, r], 60e-6)
                             for k in range(points.size) for r, rail in enumerate(("left", "right"))],
                            columns=["segment_id", "rail", "band", "start", "end", "value", "value_std"])
        joints = pd.DataFrame([(j, rail, 30.0 * j, 30.0 * j, gains[veh] * steps[j] + rng.normal(0, 2e-6), 2e-6, 1e-3)
                               for j in range(1, 31) for rail in ("left", "right")],
                              columns=["joint_id", "rail", "chainage", "x", "step", "step_std", "x_std"])
        store.add_pass({"pass_id": f"p{p:03d}", "line": "t", "vehicle": veh, "time": "x", "t": t, "day": day,
                        "speed_min": 25.0, "speed_mean": 27.0, "speed_max": 30.0, "method": "model", "scale": 1.0,
                        "registration_rms": 1e-3, "registration_worst": 2e-3, "joints_detected": 60,
                        "joints_matched": 60, "joints_missed": 0, "quality": "good"}, joints, segs)
    state = line_state(store, LINE)            # the default false-alarm rate, 1e-5 per pass and item
    sp = state[state["quantity"] == SETTLEMENT]
    assert set(sp["rail"]) == {"both"} and len(sp) == points.size
    # the state is the rails' mean: each point's first state within the noise of the truth's mean
    first = sp.sort_values("item_id")["first"].to_numpy()
    assert np.abs(first - base.mean(axis=1)).max() < 60e-6
    alarmed = sp[sp["change"]]
    assert len(alarmed) >= 1
    assert (np.abs(alarmed["chainage"] - 500.0) < SETTLEMENT_WIDTH).all()
    # each point's ramp starts within two days of the truth's (the start is estimated from noisy passes)
    assert (alarmed["change_since_day"] >= 3).all()
    # one alarm, at the dip's centre, settling; the camber and the calibration raise none
    _, alarms = judge(state, LINE)
    mine = alarms[alarms["quantity"] == SETTLEMENT]
    assert len(mine) == 1 and mine["chainage"].iloc[0] == 500.0 and mine["since_day"].iloc[0] >= 5
    assert "settling" in mine["message"].iloc[0] and "both rails" in mine["message"].iloc[0]
    # the report draws the alarm's history: each pass's mean of the two rails
    from maglevsim.line.report import write_report

    files = write_report(store, LINE, tmp_path / "report", max_figures=50)
    page = files["report"].read_text(encoding="utf-8")
    assert "settlement point" in page and "settling" in page


def test_one_alarm_per_dip_and_a_point_folded_into_one_does_not_fold_another():
    """Points alarmed at 500, 590 and 680 m in that order: 590 m is within w + 70 m of 500 m and
    folds into it; 680 m is 180 m from 500 m, another dip, and keeps its alarm though 590 m (folded)
    is within reach of it."""
    from maglevsim.line.judge import _one_per_dip

    c = np.array([500.0, 590.0, 680.0])
    state = pd.DataFrame({"quantity": SETTLEMENT, "item_id": [40, 47, 54], "chainage": c,
                          "change_alarm_t": [1.0, 2.0, 3.0], "value": np.nan, "first": np.nan, "value_std": np.nan})
    alarms = pd.DataFrame({"kind": "segment", "item_id": [54, 40, 47], "rail": "both", "quantity": SETTLEMENT,
                           "level": "change", "chainage": [680.0, 500.0, 590.0], "message": "m"})
    kept = _one_per_dip(alarms, state)
    assert sorted(kept["chainage"]) == [500.0, 680.0]
    assert kept.set_index("item_id").loc[40, "message"].endswith("1 neighbouring points within 95 m alarmed too")


def test_response_is_the_fit_of_a_dip_at_each_offset():
    """``settlement_response`` (the template's autocorrelation) against the fit itself: a band-passed
    dip at 600 m + u, fitted at the points; the fit at 600 m is ``rho(u)`` of the depth, and the
    ringing is at two and four points (25 and 50 m), not at one."""
    from maglevsim.line.settlement import settlement_response

    x = np.arange(0.0, 1200.0, 0.25)
    points = settlement_points(0.0, 1200.0)
    trim = SETTLEMENT_BAND[1] + SETTLEMENT_WIDTH
    at = None
    for u in (0.0, 5.0, 12.5, 25.0, 37.5, 50.0, 70.0):
        g = band_filter(x, _dip(x, 600.0 + u, 1e-3)[:, None].repeat(2, axis=1), SETTLEMENT_BAND)
        k, a, _ = settlement_fit(x, g, None, x, points, trim=trim)
        at = int(np.flatnonzero(points[k] == 600.0)[0])
        assert a[at, 0] / 1e-3 == pytest.approx(float(settlement_response(u)), abs=2e-3)
    # the response's spectrum is the template's |Phi(k)|^2 k^4 (module docstring): never negative, and
    # nothing at k = 0, so the response integrates to zero; half a step off it is at least 0.885
    u = np.arange(-400.0, 400.0, 0.25)
    rho = settlement_response(u)
    assert rho.max() == pytest.approx(1.0) and abs(rho.sum()) < 1e-3 * np.abs(rho).sum()
    spectrum = np.fft.rfft(np.fft.ifftshift(rho)).real
    assert spectrum.min() > -1e-3 * spectrum.max()          # but for the template's ends
    assert settlement_response(SETTLEMENT_STEP / 2) >= 0.885


def test_the_fit_has_the_least_squares_noise_for_a_doubly_integrated_error():
    """A D2 profile error of spectral density ``k^-4`` (white noise integrated twice, band-passed):
    the fit with the template ``psi`` (the fourth derivative of the band-passed dip ``phi``) and
    the fit with the dip itself scatter as least squares says, and the first by about a tenth less."""
    from maglevsim.line.settlement import _template

    h = 0.25
    x = np.arange(0.0, 40_000.0, h)
    phi, psi = _template(h)
    points = settlement_points(0.0, 40_000.0)[::32]                 # 200 m apart: nearly independent
    trim = SETTLEMENT_BAND[1] + SETTLEMENT_WIDTH
    fits, plain = [], []
    for seed in range(3):
        e = np.cumsum(np.cumsum(np.random.default_rng(seed).normal(size=x.size))) * h ** 2
        g = band_filter(x, np.column_stack([e, e]), SETTLEMENT_BAND)
        k, a, _ = settlement_fit(x, g, None, x, points, trim=trim)
        fits.append(a[:, 0])
        full = -np.correlate(g[:, 0], phi, mode="same") / float(phi @ phi)       # the dip as template
        plain.append(np.interp(points[k], x, full))
    ratio = np.std(np.concatenate(fits)) / np.std(np.concatenate(plain))
    # least squares: a template w's fit has the variance int |W|^2 S / (int W Phi*)^2, S the error's
    # density, here the band filter's analytic gain squared over k^4
    n = 1 << 16
    kk = np.fft.rfftfreq(n, h)[1:]
    with np.errstate(divide="ignore"):
        S = band_gain(1.0 / kk, SETTLEMENT_BAND, h) ** 2 / kk ** 4
    Phi, Psi = np.fft.rfft(phi, n)[1:], np.fft.rfft(psi, n)[1:]
    var_psi = np.sum(np.abs(Psi) ** 2 * S) / np.sum((Psi * np.conj(Phi)).real) ** 2
    var_phi = np.sum(np.abs(Phi) ** 2 * S) / np.sum(np.abs(Phi) ** 2) ** 2
    theory = float(np.sqrt(var_psi / var_phi))
    assert ratio == pytest.approx(theory, rel=0.06) and ratio < 0.95


def test_matched_depth_has_the_noise_of_its_theory_and_recovers_a_dip():
    """Fits at 9 neighbouring points with a known covariance along the line (the response's own
    correlation plus an independent part, as a profile error white in the band plus each fit's own):
    the generalized least-squares depth of a dip 5 m from the centre recovers its depth, its scatter
    over 20,000 passes is its stated standard deviation ``1 / sqrt(r^T C^-1 r)`` (computed here from
    the covariance directly), below the centre point's own noise over its response, and the
    covariance estimated from the passes (``lag_covariance``) gives the same; a pass missing the
    points on one side still gets the depth, with a larger standard deviation."""
    from maglevsim.line.settlement import lag_covariance, matched_depth, settlement_response

    rng = np.random.default_rng(5)
    K, sigma, depth, off = 4, 60e-6, 0.2e-3, 5.0
    lag = np.arange(2 * K + 1)
    cov = sigma ** 2 * (0.7 * settlement_response(SETTLEMENT_STEP * lag) + 0.3 * (lag == 0))
    j = np.arange(-K, K + 1)
    C = cov[np.abs(j[:, None] - j[None, :])]
    r = settlement_response(SETTLEMENT_STEP * j - off)
    theory = 1.0 / math.sqrt(r @ np.linalg.solve(C, r))
    n = 20000
    e = rng.multivariate_normal(np.zeros(j.size), C, size=n)
    a, s = matched_depth(depth * r + e, cov, offset=off)
    assert np.allclose(s, theory)
    assert abs(a.mean() - depth) < 4 * theory / math.sqrt(n)
    assert a.std() == pytest.approx(theory, rel=0.03)
    # the single point: its noise over its response to the dip
    assert theory < 0.9 * sigma / settlement_response(off)
    est = lag_covariance(e, 2 * K)
    assert np.allclose(est, cov, atol=0.03 * sigma ** 2)
    a2, s2 = matched_depth(depth * r + e, est, offset=off)
    assert a2.std() == pytest.approx(theory, rel=0.04)
    y = depth * r + e
    y[:, :3] = np.nan
    a3, s3 = matched_depth(y, cov, offset=off)
    assert (s3 > theory).all() and abs(a3.mean() - depth) < 4 * s3[0] / math.sqrt(n)
    assert a3.std() == pytest.approx(s3[0], rel=0.03)


def test_a_dips_alarm_is_placed_at_the_dip_when_a_rising_neighbour_alarms_first():
    """A dip 0.1 mm deep at 600 m: each point's change since its reference is the fit's response
    there (plus 5 um of noise). The point 18.75 m away, which sees -0.8 of it, alarms first as
    "rising", the dip's own point a day later: the one alarm left is at 600 m, settling, and says
    where the detector first alarmed."""
    from maglevsim.line.judge import _one_per_dip
    from maglevsim.line.settlement import settlement_response

    points = settlement_points(300.0, 900.0)
    ids = np.arange(points.size)
    change = 1e-4 * settlement_response(points - 600.0) + np.random.default_rng(3).normal(0, 5e-6, points.size)
    at = {581.25: 1.0, 600.0: 2.0}
    state = pd.DataFrame({"quantity": SETTLEMENT, "item_id": ids, "chainage": points, "first": 1e-3,
                          "value": 1e-3 + change, "value_std": 1e-5,
                          "change_alarm_t": [at.get(float(p), np.nan) for p in points]})
    alarmed = [int(np.flatnonzero(points == p)[0]) for p in at]
    alarms = pd.DataFrame({"kind": "segment", "item_id": alarmed, "rail": "both", "quantity": SETTLEMENT,
                           "level": "change", "chainage": list(at), "since_day": 5, "value": 0.0,
                           "value_std": 0.0, "message": ["rising", "settling"]})
    kept = _one_per_dip(alarms, state)
    assert len(kept) == 1 and kept["chainage"].iloc[0] == 600.0
    assert kept["item_id"].iloc[0] == int(np.flatnonzero(points == 600.0)[0])
    message = kept["message"].iloc[0]
    assert ": settling:" in message and "first alarmed at 581.250 m" in message
    assert message.endswith("1 neighbouring points within 95 m alarmed too")


def test_a_dips_alarm_stays_at_its_only_alarmed_point():
    """The same dip where only its own point has alarmed and the passes cover the line only from
    25 m before it: the alarm stays at the point that alarmed, though with this draw of the noise
    the point 18.75 m before it, not alarmed, fits the changes better."""
    from maglevsim.line.judge import _one_per_dip
    from maglevsim.line.settlement import settlement_response

    points = settlement_points(575.0, 900.0)
    change = 1e-4 * settlement_response(points - 600.0) + np.random.default_rng(6).normal(0, 30e-6, points.size)
    state = pd.DataFrame({"quantity": SETTLEMENT, "item_id": np.arange(points.size), "chainage": points,
                          "first": 0.0, "value": change, "value_std": 1e-5,
                          "change_alarm_t": np.where(points == 600.0, 1.0, np.nan)})
    k = int(np.flatnonzero(points == 600.0)[0])
    alarms = pd.DataFrame({"kind": "segment", "item_id": [k], "rail": "both", "quantity": SETTLEMENT,
                           "level": "change", "chainage": [600.0], "since_day": 5, "value": 0.0, "value_std": 0.0,
                           "message": ["settlement point: settling"]})
    kept = _one_per_dip(alarms, state)
    assert len(kept) == 1 and kept["chainage"].iloc[0] == 600.0 and kept["message"].iloc[0] == "settlement point: settling"


def test_a_joints_change_seen_by_a_settlement_point_is_the_joints_alarm():
    """A joint levelled on day 20 at 2994.68 m and a settlement point 11.6 m from it alarmed as
    settling since day 20: one alarm, the joint's, which says the point saw it; a settlement point
    30 m from the joint (beyond w), or 12 m from it but since day 14, keeps its own alarm."""
    from maglevsim.line.judge import _joints_seen_in_d2

    def alarms(rows):
        return pd.DataFrame([{"kind": k, "item_id": i, "rail": r, "quantity": q, "level": "change", "chainage": c,
                              "since_day": d, "message": m} for k, i, r, q, c, d, m in rows])

    joint = ("joint", 162, "left", "joint_step", 2994.68, 20, "joint 162: no longer seen since day 20")
    kept = _joints_seen_in_d2(alarms([joint, ("segment", 481, "both", SETTLEMENT, 3006.25, 20, "settling")]))
    assert len(kept) == 1 and kept["kind"].iloc[0] == "joint"
    assert kept["message"].iloc[0].endswith("the settlement point at 3006.250 m saw it in the D2 band (changed since day 20)")
    for far in (("segment", 483, "both", SETTLEMENT, 3025.0, 20, "settling"),
                ("segment", 481, "both", SETTLEMENT, 3006.25, 14, "settling")):
        kept = _joints_seen_in_d2(alarms([joint, far]))
        assert len(kept) == 2 and kept["message"].iloc[0] == joint[-1]
