"""The full-band smoother (method ``model``) against independent references: a textbook
time-varying Kalman filter and RTS smoother, scipy's Riccati solver, the closed form of a random
walk in white noise, the empirical error over seeds, the time-domain covariance against the
frequency-domain error spectrum, and a noise-free record of the linear model."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.linalg

from maglevsim.errors import InputError, MaglevError
from maglevsim.cli import main
from maglevsim.monitoring import METHODS, SmootherOptions, estimate_smoother
from maglevsim.monitoring.smoother.kalman import dare, predict, smooth_rows, smoothed_covariance, steady_gains
from maglevsim.monitoring.score import score_bands
from maglevsim.monitoring.smoother.error_model import error_spectrum, lag_speed_scale
from maglevsim.monitoring.smoother.model import smoother_model
from maglevsim.parameters import Parameters
from maglevsim.records import Record


def small_system():
    """A damped oscillator and a slow state, two channels: values chosen so each term shows."""
    F = np.array([[0.95, 0.2, 0.0], [-0.3, 0.9, 0.05], [0.0, 0.0, 0.99]])
    H = np.array([[1.0, 0.0, 0.5], [0.0, 2.0, 0.0]])
    Q = np.diag([0.02, 0.03, 0.005])
    R = np.array([0.3, 0.7])
    return F, H, Q, R


def simulate(F, H, Q, R, N, rng):
    n = F.shape[0]
    x = np.zeros((N, n))
    Lq = np.linalg.cholesky(Q)
    state = rng.normal(size=n) * 0.0
    for k in range(N):
        x[k] = state
        state = F @ state + Lq @ rng.normal(size=n)
    y = x @ H.T + rng.normal(size=(N, H.shape[0])) * np.sqrt(R)
    return x, y


def textbook_rts(F, H, Q, R, y, P0):
    """Time-varying Kalman filter and Rauch-Tung-Striebel smoother, as in the textbooks."""
    N, n = y.shape[0], F.shape[0]
    Rm = np.diag(R)
    xp, Pp, xf, Pf = np.zeros((N, n)), np.zeros((N, n, n)), np.zeros((N, n)), np.zeros((N, n, n))
    x, P = np.zeros(n), P0.copy()
    for k in range(N):
        xp[k], Pp[k] = x, P
        S = H @ P @ H.T + Rm
        K = P @ H.T @ np.linalg.inv(S)
        xf[k] = x + K @ (y[k] - H @ x)
        Pf[k] = (np.eye(n) - K @ H) @ P
        x, P = F @ xf[k], F @ Pf[k] @ F.T + Q
    xs = xf.copy()
    for k in range(N - 2, -1, -1):
        J = Pf[k] @ F.T @ np.linalg.inv(Pp[k + 1])
        xs[k] = xf[k] + J @ (xs[k + 1] - xp[k + 1])
    return xs


def test_dare_matches_scipy():
    F, H, Q, R = small_system()
    P = dare(F, H, Q, np.diag(R))
    ref = scipy.linalg.solve_discrete_are(F.T, H.T, Q, np.diag(R))
    assert np.allclose(P, ref, rtol=1e-10, atol=1e-12)


def test_steady_state_smoother_equals_textbook_rts_after_the_transient():
    F, H, Q, R = small_system()
    rng = np.random.default_rng(7)
    _, y = simulate(F, H, Q, R, 1200, rng)
    gains = steady_gains(F, H, Q, R)
    rows = [0, 1, 2]
    e, xr = predict(gains, H, y, rows)
    xs = smooth_rows(gains, e, xr, rows)
    ref = textbook_rts(F, H, Q, R, y, P0=scipy.linalg.solve_discrete_lyapunov(F, Q))
    mid = slice(700, 900)                  # both transients (start: the filter's, end: the smoother's) have died
    assert np.max(np.abs(xs[mid] - ref[mid])) < 1e-9 * np.max(np.abs(ref))
    assert np.max(np.abs(xs[:5] - ref[:5])) > 1e-6           # and the transient is really there


def test_random_walk_in_white_noise_closed_form():
    """x+ = x + w (q), y = x + v (r): P = (q + sqrt(q^2 + 4 q r)) / 2, and the smoothed variance."""
    for q, r in ((1e-4, 1.0), (0.3, 0.2), (2.0, 5.0)):
        F, H, Q = np.eye(1), np.eye(1), np.array([[q]])
        g = steady_gains(F, H, Q, np.array([r]))
        P = (q + math.sqrt(q * q + 4 * q * r)) / 2
        assert g.P[0, 0] == pytest.approx(P, rel=1e-10)
        Pf = P * r / (P + r)
        J = Pf / P
        Ps = (Pf - J * J * P) / (1 - J * J)            # stationary Ps = Pf + J (Ps - P) J
        assert smoothed_covariance(g, H)[0, 0] == pytest.approx(Ps, rel=1e-8)
    # error bars scale as theory says: for q << r, Ps -> sqrt(q r) / 2, so its deviation as r^(1/4)
    s = [math.sqrt(smoothed_covariance(steady_gains(np.eye(1), np.eye(1), np.array([[1e-8]]), np.array([r])),
                                       np.eye(1))[0, 0]) for r in (1.0, 16.0)]
    assert s[1] / s[0] == pytest.approx(2.0, rel=1e-3)


def test_smoothed_std_covers_the_empirical_error_over_seeds():
    F, H, Q, R = small_system()
    gains = steady_gains(F, H, Q, R)
    Ps = smoothed_covariance(gains, H)
    errs = []
    for seed in range(40):
        x, y = simulate(F, H, Q, R, 500, np.random.default_rng(100 + seed))
        e, xr = predict(gains, H, y, [0, 1, 2])
        xs = smooth_rows(gains, e, xr, [0, 1, 2])
        errs.append(xs[150:350] - x[150:350])
    errs = np.concatenate(errs)
    emp = errs.var(axis=0)
    assert np.allclose(emp, np.diag(Ps), rtol=0.12)          # 40 x 200 correlated samples: ~5 % scatter
    z = errs / np.sqrt(np.diag(Ps))
    inside = np.mean(np.abs(z) < 1.96)
    assert 0.93 < inside < 0.97


def test_error_spectrum_integrates_to_the_smoothed_covariance():
    """Frequency domain (the Wiener smoother's error spectrum) against the time domain (Lyapunov)."""
    p = Parameters.paper()
    chans = ("g1", "g2", "g3", "g4", "a1", "a2", "a3", "a4")
    noise = np.array([2e-6] * 4 + [0.02] * 4)
    model = smoother_model(p, chans, 20.0, 5e-4, noise)
    gains = steady_gains(model.F, model.H, model.Q, model.R)
    Ps = smoothed_covariance(gains, model.H)
    freqs = np.concatenate([np.geomspace(1e-6, 1e-2, 400), np.geomspace(1e-2, 999.999, 3000)[1:]])
    dens = error_spectrum(model, gains, freqs, lag=0.0)
    var = np.trapezoid(dens, freqs, axis=0)
    rr, u = model.rail_rows, model.rail_unit
    for r, (f, b) in enumerate(((0, 1), (2, 3))):
        ref = 0.25 * (u[f] ** 2 * Ps[rr[f], rr[f]] + u[b] ** 2 * Ps[rr[b], rr[b]]
                      + 2 * u[f] * u[b] * Ps[rr[f], rr[b]])
        assert var[r] == pytest.approx(ref, rel=0.02)


def test_lag_recovers_a_tachometer_scale_error():
    rng = np.random.default_rng(3)
    dt, v_true, l_v = 5e-4, 20.0, 0.5
    N = 8000
    spec = np.fft.rfft(rng.normal(size=N))
    f = np.fft.rfftfreq(N, dt)
    spec[f > 400] = 0.0
    front = np.fft.irfft(spec, N)
    rear = np.fft.irfft(spec * np.exp(-2j * np.pi * f * l_v / v_true), N)   # a fractional delay
    t = np.arange(N) * dt
    rec = Record(t, {"g1": front, "g2": rear}, np.full(N, v_true / 1.01), 0.0, "synthetic")
    scale, lag = lag_speed_scale(rec, l_v)
    # the shift in the tachometer's distance is l_v / scale; a fractional delay, found to 1e-5
    assert lag == pytest.approx(l_v / 1.01, rel=1e-5)
    assert scale == pytest.approx(1.01, rel=1e-5)


def test_lag_averages_a_noisy_tachometer_over_the_joints_spacing():
    """Sparse bumps every 0.8 s and a tachometer 1 % low with 0.05 m/s of white noise: the distance
    between the two looks carries the noise's integral over the lag. Averaged over 0.2 s, shorter
    than the bumps' spacing, each of the ``J`` bumps sees its own average of the noise, and the
    scale's RMS error over 12 seeds is the analytic
    ``sqrt(sigma^2 dt / W / J - sigma^2 dt / T) / v`` (the record's own mean taken out, as the
    true scale, ``v T / int v_record``, holds it) within 30 %. Averaged over 1 s (the default),
    longer than the spacing, the bumps share their noise with the record's mean, and the error is
    at most half of that."""
    dt, v_true, l_v, T, sigma = 5e-4, 20.0, 0.5, 8.0, 0.05
    t = np.arange(int(T / dt)) * dt
    centres = v_true * (0.4 + 0.8 * np.arange(10))

    def rail(x):
        return sum(1e-4 * np.exp(-0.5 * ((x - c) / 0.03) ** 2) for c in centres)

    errs = {1.0: [], 0.2: []}
    for seed in range(12):
        rng = np.random.default_rng([5, seed])
        front = rail(v_true * t + l_v) + 1e-8 * rng.standard_normal(t.size)
        rear = rail(v_true * t) + 1e-8 * rng.standard_normal(t.size)
        speed = v_true / 1.01 + sigma * rng.standard_normal(t.size)
        rec = Record(t, {"g1": front, "g2": rear}, speed, 0.0, "synthetic")
        true = v_true * (t[-1] - t[0]) / float(np.trapezoid(speed, t))
        errs[1.0].append(lag_speed_scale(rec, l_v)[0] - true)
        errs[0.2].append(lag_speed_scale(rec, l_v, smooth=0.2)[0] - true)
    rms = {k: math.sqrt(np.mean(np.square(v))) for k, v in errs.items()}
    expected = math.sqrt(sigma**2 * dt / 0.2 / centres.size - sigma**2 * dt / T) / v_true
    assert rms[0.2] == pytest.approx(expected, rel=0.3)
    assert rms[1.0] < 0.5 * rms[0.2]


def test_lag_takes_the_body_out_with_the_accelerations():
    """Gaps that read the rail minus a body motion common to both corners (a heave at 100-200 Hz,
    no lag front to rear): from the gaps alone the lag is pulled off; with the accelerations
    (``a = z''``, rail = gap + z) the rail is recovered and so is the tachometer's scale."""
    rng = np.random.default_rng(11)
    dt, v_true, l_v, N = 5e-4, 20.0, 0.5, 16000
    f = np.fft.rfftfreq(N, dt)
    rail = np.fft.rfft(rng.normal(size=N)) * 1e-6
    rail[f > 600] = 0.0
    body = np.fft.rfft(rng.normal(size=N)) * 2e-5
    body[(f < 100) | (f > 200)] = 0.0
    z = np.fft.irfft(body, N)
    acc = np.fft.irfft(body * -(2 * np.pi * f) ** 2, N)         # z'' exactly
    front = np.fft.irfft(rail, N) - z
    rear = np.fft.irfft(rail * np.exp(-2j * np.pi * f * l_v / v_true), N) - z
    t = np.arange(N) * dt
    speed = np.full(N, v_true / 1.002)                           # the tachometer 0.2 % low
    gaps = Record(t, {"g1": front, "g2": rear}, speed, 0.0, "synthetic")
    both = Record(t, {"g1": front, "g2": rear, "a1": acc, "a2": acc}, speed, 0.0, "synthetic")
    alone, _ = lag_speed_scale(gaps, l_v, longest=0.2)
    kin, _ = lag_speed_scale(both, l_v)
    assert abs(kin - 1.002) < 2e-5                               # the rail's delay, the body taken out
    assert abs(alone - 1.002) > 10 * abs(kin - 1.002)            # the common heave pulls the gaps' lag


@pytest.fixture(scope="module")
def linear_record():
    """A noise-free record of the linear model, Table 1, simulated at 20 kHz and point-sampled at 2 kHz
    (a band-limited rail in D1 and a joint on each rail)."""
    from maglevsim.loop import closed_loop
    from maglevsim.inputs import cosine_step
    from maglevsim.simulation import simulate as run

    p = Parameters.paper()
    v, fine = 20.0, 20000.0
    t = np.arange(int(6.0 * fine)) / fine
    x = v * t
    waves = [(8.0, 2e-4, 0.3), (13.0, 1.5e-4, 1.1), (5.0, 1e-4, 2.0)]

    def rail(s, shift):
        return sum(a * np.sin(2 * np.pi * s / L + ph + shift) for L, a, ph in waves)

    h = np.zeros((t.size, 4))
    for k, (shift, lag, joint, height) in enumerate(((0.0, 0.0, 40.0, 5e-4), (0.0, p.l_v, 40.0, 5e-4),
                                                      (0.7, 0.0, 70.0, -3e-4), (0.7, p.l_v, 70.0, -3e-4))):
        s = x - lag
        h[:, k] = rail(s, shift) + cosine_step(s - joint, height, 0.02)
    chans = ("g1", "g2", "g3", "g4", "i1", "i2", "i3", "i4", "a1", "a2", "a3", "a4")
    res = run(closed_loop(p), t, h, outputs=chans)
    take = slice(0, None, 10)
    rec = Record(t[take], {c: res.y[take, j] for j, c in enumerate(chans)}, v, 0.0, "linear")
    prof = np.column_stack([rail(x, 0.0) + cosine_step(x - 40.0, 5e-4, 0.02),
                            rail(x, 0.7) + cosine_step(x - 70.0, -3e-4, 0.02)])
    return rec, x, prof


def test_noise_free_linear_record_recovers_joints_and_profile(linear_record):
    rec, x, prof = linear_record
    est = estimate_smoother(rec, options=SmootherOptions(anti_aliasing=False, speed_from_lag=False), calibrate="off")
    assert est.method == "smoother"
    got = sorted((j.rail, round(j.x, 1)) for j in est.joints)
    assert got == [("left", 40.0), ("right", 70.0)]
    for j, h in zip(sorted(est.joints, key=lambda j: j.rail), (5e-4, -3e-4)):
        assert j.height == pytest.approx(h, rel=0.01)
        assert abs(j.x - (40.0 if j.rail == "left" else 70.0)) < 0.005
    d1 = {b.rail: b for b in score_bands(est.x, est.profile, x, prof) if b.band == "D1"}
    for rail in ("left", "right"):
        assert d1[rail].relative < 0.03              # the D1 content (150 to 250 um) to within 3 %
    assert est.profile_std.shape == est.profile.shape and np.all(est.profile_std > 0)
    lo, hi = est.band
    assert lo == pytest.approx(2.5 * 20.0 * rec.dt) and hi > 3.0


def test_error_bars_grow_with_the_noise(linear_record):
    rec, _, _ = linear_record
    told = [estimate_smoother(rec, calibrate="off", options=SmootherOptions(
        noise={"gap": k * 2e-6, "current": k * 0.02, "acceleration": k * 0.02}, anti_aliasing=False,
        speed_from_lag=False)).info["band_std_m"]["D1"][0] for k in (1.0, 4.0)]
    # the Wiener error density S_n S_s / (S_n + S_s): linear in the noise's where the noise is far
    # below the rail's prior S_s, slower where the two meet (the random walk's closed form above
    # checks the law itself)
    assert 1.2 < told[1] / told[0] <= 4.0 + 1e-9


def test_methods_registered():
    assert set(METHODS) >= {"model", "smoother", "template", "double-integration"}
    for name, mode in (("model", "auto"), ("smoother", "off"), ("calibrated", "on")):
        assert METHODS[name].func is estimate_smoother and METHODS[name].keywords == {"calibrate": mode}


@pytest.mark.usefixtures("undrawn_figures")
def test_calibrate_on_off_and_a_record_that_cannot_calibrate(linear_record, tmp_path, capsys):
    rec, _, _ = linear_record
    df = pd.DataFrame({"t": rec.t, **rec.channels})
    df.to_csv(tmp_path / "rec.csv", index=False)
    # on: the calibrated vehicle, with standard errors, goes into estimate.json
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "on"), "--speed", "20 m/s",
                 "--calibrate", "on"]) == 0
    meta = json.loads((tmp_path / "on" / "estimate.json").read_text())
    cal = meta["calibration"]
    assert cal["m"]["std"] > 0 and cal["m"]["unit"] == "kg"
    # a record of the linear model: calibrated with the linear law, whose slopes are the told ones
    assert "linear law" in meta["undetermined"]["K_z"] and "K_z" not in cal
    # off: no calibration, and the profile with its error bars
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "off"), "--speed", "20 m/s",
                 "--calibrate", "off"]) == 0
    prof = pd.read_csv(tmp_path / "off" / "profile.csv")
    assert list(prof.columns) == ["x", "left", "right", "left_std", "right_std"]
    meta = json.loads((tmp_path / "off" / "estimate.json").read_text())
    assert meta["method"] == "model" and len(meta["band_m"]) == 2 and "band_std_m" in meta
    assert "calibration" not in meta
    # a record without currents cannot calibrate: --calibrate on is refused in one line
    capsys.readouterr()
    df.drop(columns=[c for c in df.columns if c.startswith("i")]).to_csv(tmp_path / "nocur.csv", index=False)
    assert main(["estimate", str(tmp_path / "nocur.csv"), "--out", str(tmp_path / "n"), "--speed", "20 m/s",
                 "--calibrate", "on"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "current" in err[0] and not (tmp_path / "n").exists()


class FakeCalibration:
    """The agreed duck-typed interface of maglevsim.monitoring.Calibration."""

    def __init__(self, params):
        self.params = params
        self.gains = {"g1": 1.0}
        self.values = {"m": (params.m, 1.0, "kg")}
        self.undetermined = (("I_xx", "no roll excitation"),)

    def corrected(self, record):
        return record


def test_a_calibration_object_is_used(linear_record):
    rec, _, _ = linear_record
    est = estimate_smoother(rec, calibrate=FakeCalibration(Parameters.paper()),
                            options=SmootherOptions(anti_aliasing=False, speed_from_lag=False))
    assert est.info["calibration"]["m"] == {"estimate": 150.0, "std": 1.0, "unit": "kg"}
    assert est.info["undetermined"] == {"I_xx": "no roll excitation"}


@pytest.fixture(scope="module")
def model_estimate(linear_record):
    """The default estimate (method ``model``, calibrate="auto") of the linear record: two tests read it."""
    rec, _, _ = linear_record
    return estimate_smoother(rec)


def test_model_estimates_on_the_calibration_and_report_on_the_vehicle_told(linear_record, model_estimate):
    """The default (calibrate="auto") estimates on the calibrated vehicle and gains, "report" is the
    smoother's estimate with the calibration beside it."""
    rec, _, _ = linear_record
    told = estimate_smoother(rec, calibrate="off")
    report = estimate_smoother(rec, calibrate="report")
    assert [(j.rail, j.x, j.height) for j in report.joints] == [(j.rail, j.x, j.height) for j in told.joints]
    np.testing.assert_array_equal(report.profile, told.profile)
    assert report.info["calibration_applied"] is False and report.info["calibration"]["m"]["std"] > 0
    model = model_estimate
    assert model.info["calibration_applied"] is True
    assert model.info["vehicle"]["m"] == pytest.approx(model.info["calibration"]["m"]["estimate"])
    assert model.info["vehicle"]["m"] != told.info["vehicle"]["m"]
    with pytest.raises(MaglevError, match="calibrate: expected one of auto, on, report, off"):
        estimate_smoother(rec, calibrate="sometimes")


def test_the_calibration_takes_the_force_law_the_accelerations_follow(linear_record, model_estimate):
    """A record of the linear model is calibrated with eq. 2's linear law, a record of the real
    magnet (sampled-nonlinear truth) with the design's nonlinear law: each leaves the other's
    body relation with at least 10 times the unexplained acceleration power."""
    from maglevsim.monitoring.calibration import calibrate
    from maglevsim.monitoring.smoother.estimator import _calibration

    rec, _, _ = linear_record
    lin = _calibration(calibrate, rec, Parameters.paper(), None)
    rec_nl, _ = digital_record()
    nl = _calibration(calibrate, rec_nl, Parameters.paper(), 1820.0)
    assert lin.info["magnet"] == "linear" and nl.info["magnet"] == "nonlinear"
    for cal in (lin, nl):
        assert cal.info["other_law_unexplained"] > 10 * cal.info["body_unexplained"]
    assert any("calibrated with the linear magnet law" in n for n in model_estimate.notes)


def test_a_record_that_ends_at_a_contact_is_estimated_up_to_it(linear_record):
    """A gap farther from its median than half the clearance is past any linearization: the
    estimate stops 50 ms before it, and says so."""
    from maglevsim.monitoring.smoother import linear_stretch

    rec, _, _ = linear_record
    p = Parameters.paper()
    same, note = linear_stretch(rec, p.c_0)
    assert same is rec and note is None
    t = rec.t
    hit = int(np.searchsorted(t, 4.0))
    chans = dict(rec.channels)
    g = chans["g3"].copy()
    g[hit:] -= np.linspace(0.0, 3e-3, t.size - hit)          # closing at 1.5 m/s... to a contact
    chans["g3"] = g
    bad = Record(t, chans, rec.speed, rec.start, "contact")
    first = hit + int(np.argmax(np.abs(g[hit:] - np.median(g)) > 0.5 * p.c_0))
    cut, note = linear_stretch(bad, p.c_0)
    assert cut.t[-1] == pytest.approx(t[first] - 0.05, abs=1.5 * rec.dt)
    assert "linear range" in note and f"{t[first]:.4g} s" in note
    est = estimate_smoother(bad, options=SmootherOptions(anti_aliasing=False), calibrate="off")
    assert any("linear range" in n for n in est.notes)
    assert est.x[-1] <= np.interp(cut.t[-1], t, rec.x_front()) + 1e-9


@functools.lru_cache(maxsize=1)
def digital_record():
    """A 4 s record of the sampled-nonlinear truth (digital PD at 1.82 kHz, the real magnet's force
    law) at 12 m/s, joints of 0.3 to 1 mm every 8 m on each rail, the anti-aliased logger; and the
    joints' true heights by (rail, position)."""
    import tomllib
    from pathlib import Path

    from maglevsim.scenario.model import Scenario
    from maglevsim.scenario.run import run_scenario

    base = tomllib.loads((Path(__file__).resolve().parents[2] / "examples" / "bench_base.toml").read_text())
    base["run"].update(duration="4 s", sample_rate="10 kHz", speed="12 m/s")
    base["guideway"]["joints"] = [{"rail": rail, "spacing": "8 m", "first": first, "seed": seed,
                                   "height": {"uniform": ["0.3 mm", "1 mm"]}}
                                  for rail, first, seed in (("left", "6 m", 3), ("right", "10 m", 4))]
    base["noise"]["logger"] = {"anti_aliasing": "fir"}
    run = run_scenario(Scenario.from_dict(base, where="test"))
    m = run.measured
    rec = Record(m.t, {n[:-5]: m[n] for n in m.outputs if n.endswith("_meas") and n != "speed_meas"}, 12.0, 0.0, "nl")
    true = {(j.rail, round(j.position, 3)): j.height for j in run.joints if 2.0 < j.position < 44.0}
    return rec, true


def test_heights_on_a_nonlinear_digital_vehicle_come_from_the_gaps_early_response():
    """A sampled-nonlinear truth (digital PD at 1.82 kHz, the real magnet's force law) at 12 m/s,
    joints of 0.3 to 1 mm: the loop's response after a step is not the linear model's, but the gaps
    read the step itself in the first milliseconds. The smoother's heights fitted there are within
    2 % of the truth (1.5 % measured); fitted on the whole 60 ms window, 4.6 %. The default, each
    height fitted again on gap plus doubly integrated acceleration (no model of the loop), is within
    1 % (0.35 % measured) and better than either."""
    rec, true = digital_record()
    assert len(true) >= 8
    rel = {}
    for heights, window in (("loop", "auto"), ("loop", None), ("kinematic", "auto")):
        est = estimate_smoother(rec, options=SmootherOptions(joint_window=window, joint_heights=heights),
                                calibrate="off")
        got = {(j.rail, round(j.x / 0.5) * 0.5): j.height for j in est.joints}
        pairs = [(got[key], h) for key, h in true.items() if key in got]
        assert len(pairs) == len(true)
        rel[heights, window] = max(abs(g / h - 1) for g, h in pairs)
    assert rel["loop", "auto"] < 0.02
    assert rel["loop", None] > 2 * rel["loop", "auto"]
    assert rel["kinematic", "auto"] < 0.01
    assert rel["kinematic", "auto"] < 0.5 * rel["loop", "auto"]


@pytest.mark.usefixtures("undrawn_figures")
def test_controller_rate_on_the_command_line(linear_record, tmp_path, capsys):
    rec, _, _ = linear_record
    pd.DataFrame({"t": rec.t, **rec.channels}).to_csv(tmp_path / "rec.csv", index=False)
    for method in ("model", "smoother"):
        out = tmp_path / method
        assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(out), "--speed", "20 m/s", "--method", method,
                     "--controller-rate", "1.82 kHz", "--calibrate" if method == "model" else "--quiet",
                     *(["off"] if method == "model" else [])]) == 0
        meta = json.loads((out / "estimate.json").read_text())
        assert meta["controller_rate_hz"] == pytest.approx(1820.0)
    # the tachometer's tolerance, with its unit, reaches the method and estimate.json
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "tol"), "--speed", "20 m/s",
                 "--calibrate", "off", "--speed-tolerance", "0.02 %"]) == 0
    meta = json.loads((tmp_path / "tol" / "estimate.json").read_text())
    assert meta["speed_tolerance"] == pytest.approx(2e-4, rel=1e-12)
    w = 2e-4 ** 2 / (2e-4 ** 2 + meta["speed_scale_std"] ** 2)
    assert meta["speed_scale_used"] - 1 == pytest.approx(w * (meta["speed_scale"] - 1), rel=1e-9)
    capsys.readouterr()
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "t"), "--speed", "20 m/s",
                 "--method", "template", "--controller-rate", "1.82 kHz"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--controller-rate" in err[0] and not (tmp_path / "t").exists()


@pytest.mark.usefixtures("undrawn_figures")
def test_joint_heights_on_the_command_line(tmp_path, capsys):
    """On the sampled-nonlinear record (anti-aliased logger), both ways of fitting the heights
    recover the joints, the kinematic one within 1 % and the model's within 2 % (as the test above
    measures), and the option is refused, in one line, for a method without it."""
    rec, true = digital_record()
    pd.DataFrame({"t": rec.t, **rec.channels}).to_csv(tmp_path / "rec.csv", index=False)
    worst = {}
    for kind in ("kinematic", "loop"):
        out = tmp_path / kind
        assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(out), "--speed", "12 m/s", "--quiet",
                     "--calibrate", "off", "--joint-heights", kind]) == 0
        joints = pd.read_csv(out / "joints.csv")
        got = {(r, round(x / 0.5) * 0.5): h for r, x, h in zip(joints.rail, joints.x, joints.height)}
        assert all(key in got for key in true)
        worst[kind] = max(abs(got[key] / h - 1) for key, h in true.items())
        meta = json.loads((out / "estimate.json").read_text())
        assert ("kinematic_heights" in meta) == (kind == "kinematic")
    assert worst["kinematic"] < 0.01 and worst["loop"] < 0.02
    capsys.readouterr()
    assert main(["estimate", str(tmp_path / "rec.csv"), "--out", str(tmp_path / "t"), "--speed", "12 m/s",
                 "--method", "template", "--joint-heights", "loop"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--joint-heights" in err[0] and not (tmp_path / "t").exists()


def test_the_front_to_rear_lag_corrects_a_tachometer_scale_error():
    """A noise-free linear record with joints every 5 m on both rails, its speed 0.3 % low (a
    tachometer's scale error): by default the lag of the rear gaps behind the front ones gives the
    true scale (its standard error from four parts of the record far below the error), and the
    joints land where they are; told not to, they land 0.3 % short.

    Told the tachometer's own error, the scale applied is the two combined by inverse variance:
    told the lag's standard error, half of the lag's correction; told 0, none; a negative or a
    length is refused by name."""
    from maglevsim.inputs import cosine_step
    from maglevsim.loop import closed_loop
    from maglevsim.simulation import simulate as run

    p = Parameters.paper()
    v, fine = 20.0, 20000.0
    t = np.arange(int(5.0 * fine)) / fine
    x = v * t
    rng = np.random.default_rng(8)
    joints = {r: [(x0, rng.uniform(2e-4, 5e-4)) for x0 in np.arange(3.0 + r, 95.0, 5.0)] for r in (0, 1)}
    h = np.zeros((t.size, 4))
    for k, (r, lag) in enumerate(((0, 0.0), (0, p.l_v), (1, 0.0), (1, p.l_v))):
        h[:, k] = sum(cosine_step(x - lag - x0, H, 0.02) for x0, H in joints[r])
    chans = ("g1", "g2", "g3", "g4", "i1", "i2", "i3", "i4", "a1", "a2", "a3", "a4")
    res = run(closed_loop(p), t, h, outputs=chans)
    take = slice(0, None, 10)
    slow = Record(t[take], {c: res.y[take, j] for j, c in enumerate(chans)}, np.full(t[take].size, v / 1.003), 0.0,
                  "slow tachometer")
    plain = SmootherOptions(anti_aliasing=False)
    fixed = estimate_smoother(slow, options=plain, calibrate="off")
    raw = estimate_smoother(slow, options=plain.replace(speed_from_lag=False), calibrate="off")
    assert fixed.info["speed_scale"] == pytest.approx(1.003, rel=2e-5) and fixed.info["speed_scale_applied"]
    assert fixed.info["speed_scale_std"] < 1e-4
    true = sorted(x0 for r in joints.values() for x0, _ in r if 1.0 < x0 < 90.0)
    for est, scale in ((fixed, 1.0), (raw, 1.003)):
        xs = sorted(j.x for j in est.joints if 1.0 < j.x * scale < 90.0)
        assert len(xs) == len(true)
        assert np.max(np.abs(np.array(xs) * scale - np.array(true))) < 2e-3
    assert fixed.info["speed_scale_used"] == fixed.info["speed_scale"] and fixed.info["speed_tolerance"] is None
    sd = fixed.info["speed_scale_std"]
    half = estimate_smoother(slow, options=plain.replace(speed_tolerance=f"{100 * float(sd)!r} %"), calibrate="off")
    assert half.info["speed_scale_used"] - 1 == pytest.approx((half.info["speed_scale"] - 1) / 2, rel=1e-9)
    assert half.info["speed_scale_used_std"] == pytest.approx(sd / math.sqrt(2), rel=1e-9)
    kept = estimate_smoother(slow, options=plain.replace(speed_tolerance=0.0), calibrate="off")
    assert kept.info["speed_scale_used"] == 1.0 and not kept.info["speed_scale_applied"]
    assert [j.x for j in kept.joints] == [j.x for j in raw.joints]
    for bad in (-1e-4, "2 m"):
        with pytest.raises(InputError, match="speed_tolerance"):
            estimate_smoother(slow, options=plain.replace(speed_tolerance=bad), calibrate="off")
    # a bench's run metadata tells the built-in methods the same (run.json's speed_tolerance)
    from maglevsim.monitoring import resolve_method
    from maglevsim.monitoring.plugins import run_metadata

    run = run_metadata(slow, speed_tolerance=0.0)
    assert run["speed_tolerance"] == 0.0 and run_metadata(slow)["speed_tolerance"] is None
    told = resolve_method("smoother")(slow, Parameters.paper(), run)
    assert told.info["speed_tolerance"] == 0.0 and told.info["speed_scale_used"] == 1.0


def test_the_band_errors_of_many_longest_waves_at_once_are_each_band_s():
    """``band_std_longest`` (every band ``(shortest, L)`` in one array operation) against
    ``band_std`` of each band in turn, and growing with ``L`` (the estimator's band search takes
    the longest ``L`` within tolerance)."""
    from maglevsim.monitoring.smoother.error_model import band_std, band_std_longest

    rng = np.random.default_rng(3)
    for v, dx in ((20.0, 0.01), (3.0, 0.0015)):
        freqs = np.geomspace(v / 800.0, 999.0, 400)
        dens = np.abs(rng.normal(size=(400, 2))) * 1e-12 / freqs[:, None] ** 2
        short = 2.5 * v / 2000.0
        longest = (v / freqs[::-1])[v / freqs[::-1] > 2 * short]
        each = np.array([band_std(freqs, dens, v, (short, L), dx) for L in longest])
        assert np.allclose(band_std_longest(freqs, dens, v, short, longest, dx), each, rtol=1e-13, atol=0.0)
        assert np.all(np.diff(each, axis=0) >= 0.0)
