"""The double-integration baseline: the inertial principle near its accelerometer-noise bound, and
the bound itself against a direct integral and ESTIMATION.md's figures."""

import math

import numpy as np
import pytest
import scipy.integrate

import maglevsim as ms
from maglevsim.blocks.body import kinematics
from maglevsim.monitoring import Record, estimate_double_integration
from maglevsim.monitoring.baseline import inertial_noise, longest_wavelength, noise_floor
from maglevsim.monitoring.score import WAVEBANDS, band_gain, score_bands

N_DEFAULT = 0.02 / math.sqrt(2000 / 2)                    # 0.02 m/s^2 white at 2 kHz, one-sided density
BANDS = {name: (lo, hi) for name, lo, hi in WAVEBANDS}


def test_noise_bound_is_the_integral_of_the_double_integrated_spectrum():
    """s^2 = int p S_a(f) / (2 pi f)^4 df over [v / L2, v / L1], S_a = N^2 + 2 q^2 / (2 pi f)^2."""
    for v, band, q, p in ((20.0, (3.0, 25.0), 0.0, 1.0), (12.0, (25.0, 70.0), 1e-3, 0.75), (30.0, (0.5, 3.0), 2e-3, 1.0)):
        def psd(f):
            return p * (N_DEFAULT ** 2 + 2 * q ** 2 / (2 * np.pi * f) ** 2) / (2 * np.pi * f) ** 4
        ref = math.sqrt(scipy.integrate.quad(psd, v / band[1], v / band[0], epsrel=1e-10)[0])
        assert inertial_noise(N_DEFAULT, v, band, drift=q, projection=p) == pytest.approx(ref, rel=1e-8)


def test_noise_bound_matches_estimation_md():
    """ESTIMATION.md: D1 with 0.02 m/s^2 at 2 kHz: about 13 um at 20 m/s, 28 um at 12 m/s (its 9 um at
    30 m/s is a slip: the bound falls as v^(-3/2), 13 (20/30)^1.5 = 7.0 um)."""
    for v, um in ((20.0, 13.0), (12.0, 28.0), (30.0, 13.0 * (20 / 30) ** 1.5)):
        assert inertial_noise(N_DEFAULT, v, (3.0, 25.0)) * 1e6 == pytest.approx(um, rel=0.05)
    # the long end of a band grows as f1^(-3/2)
    assert inertial_noise(N_DEFAULT, 20.0, (0.0, 70.0)) / inertial_noise(N_DEFAULT, 20.0, (0.0, 25.0)) == \
        pytest.approx((70 / 25) ** 1.5, rel=1e-12)


def test_longest_wavelength_inverts_the_bound():
    for v, tol, q in ((20.0, 1e-4, 0.0), (12.0, 5e-5, 0.0), (30.0, 1e-4, 1e-3)):
        lam = longest_wavelength(N_DEFAULT, v, tol, shortest=0.02, drift=q, projection=0.75)
        assert inertial_noise(N_DEFAULT, v, (0.02, lam), drift=q, projection=0.75) == pytest.approx(tol, rel=1e-8)
    # the closed form without drift: f1 = (p N^2 / (3 (2 pi)^4 tol^2))^(1/3)
    f1 = (0.75 * N_DEFAULT ** 2 / (3 * (2 * math.pi) ** 4 * 1e-4 ** 2)) ** (1 / 3)
    assert longest_wavelength(N_DEFAULT, 20.0, 1e-4, projection=0.75) == pytest.approx(20.0 / f1, rel=1e-6)


def synthetic_record(seed, speed=20.0, rate=2000.0, duration=40.0, sigma_a=0.02, sigma_g=2e-6):
    """A record of the inertial principle's own world: the body moves (smooth heave, roll and pitch),
    the corners' accelerometers read ``W q''`` plus white noise, the gap sensors ``h - W q`` plus white
    noise; the rails have D1 and D2 waves and shorter roughness. Returns the record, the same record
    without its noise (the same rails and motion), and the truth's grid and profiles."""
    rng = np.random.default_rng(seed)
    p = ms.Parameters.paper()
    W = kinematics(p)
    t = np.arange(int(duration * rate) + 1) / rate
    x = speed * t
    q = np.zeros((t.size, 3))
    qdd = np.zeros((t.size, 3))
    for j, scale in enumerate((1e-3, 5e-3, 2e-3)):              # [m], [rad], [rad]
        for f in rng.uniform(0.3, 8.0, 6):
            ph = rng.uniform(0, 2 * np.pi)
            q[:, j] += scale / 6 * np.sin(2 * np.pi * f * t + ph)
            qdd[:, j] -= scale / 6 * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t + ph)
    lam = np.exp(rng.uniform(np.log(0.3), np.log(150.0), (40, 2)))
    amp = 3e-5 * lam ** 0.8
    phase = rng.uniform(0, 2 * np.pi, (40, 2))

    def rail(xx, r):
        return (amp[:, r] * np.sin(2 * np.pi * xx[:, None] / lam[:, r] + phase[:, r])).sum(axis=1)

    corner_x = np.column_stack([x, x - p.l_v, x, x - p.l_v])     # corners 1, 2 left; 3, 4 right
    h = np.column_stack([rail(corner_x[:, k], 0 if k < 2 else 1) for k in range(4)])
    z = q @ W.T
    a = qdd @ W.T
    g = h - z

    def record(a, g):
        return Record(t, {**{f"g{k + 1}": g[:, k] for k in range(4)}, **{f"a{k + 1}": a[:, k] for k in range(4)}},
                      speed)
    # the noise drawn last: the rails and the motion do not depend on it
    noisy = record(a + sigma_a * rng.standard_normal((t.size, 4)), g + sigma_g * rng.standard_normal((t.size, 4)))
    truth_x = np.arange(-5.0, x[-1] + 5.0, 0.01)
    truth = np.column_stack([rail(truth_x, 0), rail(truth_x, 1)])
    return noisy, record(a, g), truth_x, truth


def band_bound(density, speed, band, dx, projection, gap_sigma=2e-6):
    """The noise in the score's band, with the band filter's gain G:
    ``int (p N^2 / (2 pi f)^4 + sigma_g^2 / (fs / 2)) G^2 df`` up to the record's Nyquist ``fs / 2``."""
    nyquist = 0.5 * speed / dx

    def psd(f):
        g2 = band_gain(np.array([speed / f]), band, dx)[0] ** 2
        return (projection * density ** 2 / (2 * np.pi * f) ** 4 + gap_sigma ** 2 / nyquist) * g2
    lo = speed / (4 * band[1])
    hi = nyquist if band[0] == 0 else min(4 * speed / band[0], nyquist)
    return math.sqrt(scipy.integrate.quad(psd, lo, hi, limit=400, epsrel=1e-8)[0])


def test_baseline_reaches_the_accelerometer_noise_bound_on_a_synthetic_record():
    """Per rail and seed, the noise in the baseline's profile (its estimate from the noisy record less
    its estimate from the same record without noise) against the analytic bound of each band (the
    band's gain, the rigid-body projection p = 3/4, the densities of the record's accelerometer and
    gap noise): within a factor 1.5, and so is the whole error against the truth in D1 and the short
    waves, where the noise-free record is exact (to 1e-3 of the rail's content); in D2 the high-pass
    at lambda_max takes a part of the rail off too. The noise density it estimates from the record:
    within 10 %."""
    noise_ratio = {name: [] for name in BANDS}
    error_ratio = {"short": [], "D1": []}
    bounds = None
    for seed in range(3):
        rec, clean, tx, truth = synthetic_record(seed)                 # clean: the same rails and motion
        est = estimate_double_integration(rec)
        density = est.info["acceleration_noise"]
        assert density == pytest.approx(N_DEFAULT, rel=0.1)
        assert est.band[1] > 100.0                                  # 0.1 mm tolerance at 20 m/s: ~108 m
        ref = estimate_double_integration(clean, acceleration_noise=density)     # the same lambda_max
        dx = est.x[1] - est.x[0]
        bounds = bounds or {name: band_bound(N_DEFAULT, 20.0, band, dx, 0.75) for name, band in BANDS.items()}
        for b in score_bands(est.x, est.profile, ref.x, ref.profile):
            noise_ratio[b.band].append(b.rmse / bounds[b.band])
        for b in score_bands(est.x, est.profile, tx, truth):
            if b.band in error_ratio:
                error_ratio[b.band].append(b.rmse / bounds[b.band])
        for b in score_bands(ref.x, ref.profile, tx, truth):
            if b.band in error_ratio:
                assert b.relative < 1e-3                # (the linear interpolation of the truth's grid)
    for name, r in (*noise_ratio.items(), *error_ratio.items()):
        assert 1 / 1.5 < min(r) and max(r) < 1.5, (name, r)
        assert 0.8 < np.exp(np.mean(np.log(r))) < 1.25, (name, r)     # on average, closer


def test_noise_floor_of_white_noise_and_of_an_anti_aliased_record():
    rng = np.random.default_rng(4)
    a = 0.02 * rng.standard_normal((60_000, 4))
    assert noise_floor(a, 1 / 2000.0) == pytest.approx(N_DEFAULT, rel=0.1)
    # a strong low-frequency signal on top: the floor still finds the noise
    t = np.arange(60_000) / 2000.0
    a += 5.0 * np.sin(2 * np.pi * 3.0 * t)[:, None] + 0.5 * np.sin(2 * np.pi * 80.0 * t)[:, None]
    assert noise_floor(a, 1 / 2000.0) == pytest.approx(N_DEFAULT, rel=0.1)


REALISTIC = """
[run]
duration = "20 s"
sample_rate = "10 kHz"
speed = "20 m/s"
[guideway.joints]
spacing = "12 m"
height = { normal = ["0 mm", "0.3 mm"] }
seed = 3
[guideway.random]
spectrum = "german-low"
band = ["0.5 m", "120 m"]
seed = 1
correlation = 0.5
[noise]
seed = 5
gap = "2 um"
current = "20 mA"
acceleration = "0.02 m/s^2"
logging_rate = "2 kHz"
"""


def test_baseline_near_the_bound_on_a_closed_loop_record_with_the_default_logger():
    """The closed loop over joints and rough rails at 20 m/s, logged by the default logger (FIR) at
    2 kHz with 0.02 m/s^2 on the accelerometers: D1 error per rail within a factor 1.5 of the bound."""
    import tomllib

    run = ms.run_scenario(ms.Scenario.from_dict(tomllib.loads(REALISTIC)))
    m = run.measured
    rec = Record(m.t, {n[:-5]: m[n] for n in m.outputs if n.endswith("_meas")}, 20.0, float(run.inputs.x_front[0]))
    est = estimate_double_integration(rec)
    assert est.info["acceleration_noise"] == pytest.approx(N_DEFAULT, rel=0.1)
    truth = np.column_stack([run.inputs.h[:, 0], run.inputs.h[:, 2]])
    dx = est.x[1] - est.x[0]
    for b in score_bands(est.x, est.profile, run.inputs.x_front, truth):
        if b.band == "D1":
            bound = band_bound(N_DEFAULT, 20.0, (3.0, 25.0), dx, 0.75)
            assert 1 / 1.5 < b.rmse / bound < 1.5
            assert b.relative < 0.03                        # of a rail with ~0.9 mm RMS in D1
