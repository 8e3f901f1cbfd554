"""The joints' heights from the corners' kinematics (:mod:`maglevsim.monitoring.smoother.heights`)
against independent references: the cosine transform of the German spectrum integrated
numerically, and records built from analytic motions (the rail a known step on known long waves,
the body any motion, its acceleration differentiated in closed form)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from maglevsim.inputs import cosine_step
from maglevsim.logger import Logger, log_samples
from maglevsim.errors import InputError
from maglevsim.guideway.roughness import RandomIrregularity
from maglevsim.monitoring.smoother.heights import kinematic_heights, rail_covariance
from maglevsim.monitoring.smoother.model import RAIL_SPECTRUM
from maglevsim.spectra import SPECTRUM_PRESETS, GermanSpectrum


@pytest.mark.parametrize("lag", [0.0, 0.1, 0.7, 3.0, 20.0])
def test_rail_covariance_is_the_cosine_transform_of_the_spectrum(lag):
    A, Oc, Or = RAIL_SPECTRUM
    S = GermanSpectrum(A, Oc, Or)
    f = lambda om: float(S(np.array([om]))[0])
    if lag == 0.0:
        numeric = sum(scipy.integrate.quad(f, lo, hi, limit=400)[0] for lo, hi in ((0.0, 0.1), (0.1, 2.0), (2.0, np.inf)))
    else:                      # QAWO and QAWF: the cosine as a weight
        numeric = (sum(scipy.integrate.quad(f, lo, hi, weight="cos", wvar=lag, limit=400)[0]
                       for lo, hi in ((0.0, 0.1), (0.1, 2.0), (2.0, 50.0)))
                   + scipy.integrate.quad(f, 50.0, np.inf, weight="cos", wvar=lag, limlst=100)[0])
    assert rail_covariance(np.array(lag), 2.0) == pytest.approx(2.0 * numeric, rel=1e-6)


@pytest.mark.parametrize("shortest", [0.25, 1.0])
@pytest.mark.parametrize("lag", [0.0, 0.05, 0.3, 1.7])
def test_a_rail_without_short_waves_is_the_cosine_transform_of_its_low_passed_spectrum(lag, shortest):
    """With a shortest wavelength, the covariance is the cosine transform (QUADPACK's, the cosine
    as a weight) of the spectrum times ``1 / (1 + (k / k_c)^8)``."""
    A, Oc, Or = RAIL_SPECTRUM
    kc = 2 * math.pi / shortest
    f = lambda om: A * Oc**2 / ((om**2 + Or**2) * (om**2 + Oc**2)) / (1.0 + (om / kc) ** 8)
    edges = (0.0, 0.1, 2.0, kc, 4 * kc, 60 * kc)
    quad = (dict(limit=400) if lag == 0.0 else dict(weight="cos", wvar=lag, limit=400))
    numeric = sum(scipy.integrate.quad(f, lo, hi, **quad)[0] for lo, hi in zip(edges[:-1], edges[1:]))
    assert rail_covariance(np.array(lag), 0.5, shortest) == pytest.approx(0.5 * numeric, rel=1e-5)



@pytest.mark.parametrize("shortest", [0.25, 1.0])
def test_a_window_of_lags_is_each_lag_s_cosine_transform(shortest):
    """A window's lags (``step`` times the samples' differences: the sums of cosines by the angles'
    sum) against each lag alone (the cosines summed directly, checked above against QUADPACK)."""
    step, n = 0.0127, 301
    k = np.arange(n)
    lags = step * (k[:, None] - k[None, :])
    window = rail_covariance(lags, 0.5, shortest) - rail_covariance(lags, 0.5)        # the part cut
    each = np.array([float(rail_covariance(np.array(step * m), 0.5, shortest) - rail_covariance(np.array(step * m), 0.5))
                     for m in range(n)])
    assert each[0] < 0
    assert window == pytest.approx(each[np.abs(k[:, None] - k[None, :])], rel=0.0, abs=1e-9 * abs(each[0]))


V, DT, T0, LENGTH = 20.0, 5e-4, 1.0, 0.02


def body(t, kind):
    """A corner's displacement [m] and its acceleration [m/s^2] in closed form: after the step at
    ``T0`` a settling whose position and velocity are continuous (a body's, under finite forces)."""
    s = np.clip(t - T0, 0.0, None)
    on = t > T0
    e = np.exp(-80.0 * s)
    if kind == "slow":         # a sway, and the settling of a loop at 12 Hz
        w1, w, d, A = 2 * math.pi * 1.3, 2 * math.pi * 12.0, 30.0, 8e-4
        e = np.exp(-d * s)
        z = 2e-4 * np.sin(w1 * t) + A * (1 - e * (np.cos(w * s) + d / w * np.sin(w * s))) * on
        a = -2e-4 * w1**2 * np.sin(w1 * t) + A * e * (d**2 / w + w) * (w * np.cos(w * s) - d * np.sin(w * s)) * on
        return z, a
    # fast: a 300 Hz ringing (the trapezoid rule at the record's rate, not at 8 times it, gets
    # this height 0.055 % off)
    w, d, B = 2 * math.pi * 300.0, 80.0, 1.5e-6
    z = B * e * (1 - np.cos(w * s)) * on
    a = B * e * (d**2 * (1 - np.cos(w * s)) - 2 * d * w * np.sin(w * s) + w**2 * np.cos(w * s)) * on
    return z, a


def record(height, kind, rng, noise=(2e-6, 0.02), delay=0.0):
    """The gap and acceleration at 2 kHz, through the anti-aliased logger (FIR) from 16 kHz, as a
    real acquisition system records them (the acceleration jumps when the magnet meets the step)."""
    tf = np.arange(0.0, 2.0 + 1e-9, DT / 8)
    x = V * (tf - delay)
    rail = 3e-4 * np.sin(2 * math.pi * x / 17.0) + 1e-4 * np.sin(2 * math.pi * x / 4.3 + 1.0)
    rail = rail + cosine_step(x - V * T0, height, LENGTH)
    z, a = body(tf - delay, kind)
    t = np.arange(0.0, 2.0, DT)
    g, a = log_samples(tf, np.column_stack([rail - z, a]), t, Logger(anti_aliasing="fir"), 1.0 / DT).T
    g = g + noise[0] * rng.standard_normal(t.size)
    a = a + 0.05 + noise[1] * rng.standard_normal(t.size)        # and a bias
    return t, g, a


@pytest.mark.parametrize("kind", ["slow", "fast"])
def test_a_noise_free_height_whatever_the_body_does(kind):
    """The body's motion comes out whatever it is. The rail's model is fixed (the spectrum as it is,
    at its level): with nothing to tell the models apart, a noise-free record's likelihood prefers
    the weakest rail, whose leak of the long waves is the subject of no test here."""
    t, g, a = record(6e-4, kind, np.random.default_rng(0), noise=(0.0, 0.0))
    out = kinematic_heights(t, {1: g}, {1: a}, [("left", T0)], V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                            anti_aliasing=True, rail_scale="auto", rail_shortest=None)
    assert out.used[0] == 1
    assert out.heights[0] == pytest.approx(6e-4, rel=3e-4)
    assert out.starts[0] == pytest.approx(T0, abs=DT / 8)


def test_heights_within_their_stated_errors_over_seeds():
    """40 seeds of the noisy record: the errors' mean is within its standard error of zero and
    the stated standard deviations cover them (95 % intervals in 85 % or more, RMS z in 0.6-1.4)."""
    z, err = [], []
    for seed in range(40):
        t, g, a = record(3e-4, "slow", np.random.default_rng([7, seed]))
        # the rear corner of the same rail meets the step 25 ms later: a second look
        _, gr, ar = record(3e-4, "slow", np.random.default_rng([8, seed]), delay=0.025)
        out = kinematic_heights(t, {1: g, 2: gr}, {1: a, 2: ar}, [("left", T0)], V, 0.025, noise_gap=2e-6,
                                noise_acceleration=0.02)
        assert out.used[0] == 2
        err.append(out.heights[0] - 3e-4)
        z.append(err[-1] / out.stds[0])
    z, err = np.array(z), np.array(err)
    assert abs(err.mean()) < 3 * err.std() / math.sqrt(err.size)
    assert np.mean(np.abs(z) < 1.96) >= 0.85
    assert 0.6 < math.sqrt(np.mean(z**2)) < 1.4


def test_a_gain_error_widens_the_stated_error_and_a_window_off_the_record_or_with_a_lost_sample_is_not_used():
    t, g, a = record(5e-4, "slow", np.random.default_rng(3))
    plain = kinematic_heights(t, {1: g}, {1: a}, [("left", T0)], V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                              anti_aliasing=True)
    gain = kinematic_heights(t, {1: g}, {1: a}, [("left", T0)], V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                             anti_aliasing=True, gain_std={1: 0.01})
    assert gain.stds[0] == pytest.approx(math.hypot(plain.stds[0], 0.01 * plain.heights[0]), rel=1e-9)
    edge = kinematic_heights(t, {1: g}, {1: a}, [("left", t[5])], V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                             anti_aliasing=True)
    assert edge.used[0] == 0 and np.isnan(edge.heights[0])
    a_gap = a.copy()
    a_gap[int(T0 / DT) + 30] = np.nan                             # a sample lost in the window
    lost = kinematic_heights(t, {1: g}, {1: a_gap}, [("left", T0)], V, 0.0, noise_gap=2e-6,
                             noise_acceleration=0.02)
    assert lost.used[0] == 0 and np.isnan(lost.heights[0]) and math.isfinite(lost.chi2)


def _short_waves(scale, shortest, h=0.05):
    """The rail model's short-wave content: the variance of its second difference at ``h`` [m^2]."""
    c = rail_covariance(np.array([0.0, h, 2 * h]), scale, shortest)
    return 6 * c[0] - 8 * c[1] + 2 * c[2]


def test_the_rail_level_is_read_off_the_record():
    """The fit's rail model, chosen by restricted likelihood, follows the rail's short-wave
    content: a rail of long waves only gets one with a shortest wavelength, the same rail with
    waves of 0.5-0.8 m of about the German spectrum's amplitude there (20 um) one with at least 10
    times the short-wave content (a second difference's variance); the heights stay within 4 of
    their stated errors either way."""
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 4.0, DT)
    x = V * t
    starts = [0.5, 1.3, 2.1, 2.9, 3.5]
    smooth = 3e-4 * np.sin(2 * math.pi * x / 17.0)
    rough = smooth + 2e-5 * np.sin(2 * math.pi * x / 0.5) + 1.5e-5 * np.sin(2 * math.pi * x / 0.8 + 1.0)
    chosen = {}
    for name, rail in (("smooth", smooth), ("rough", rough)):
        steps = sum(cosine_step(x - V * s, 4e-4, LENGTH) for s in starts)
        g = rail + steps + 2e-6 * rng.standard_normal(t.size)
        a = 0.05 + 0.02 * rng.standard_normal(t.size)
        out = kinematic_heights(t, {1: g}, {1: a}, [("left", s) for s in starts], V, 0.0, noise_gap=2e-6,
                                noise_acceleration=0.02, anti_aliasing=False)
        assert np.all(np.abs(out.heights - 4e-4) < 4 * out.stds)
        chosen[name] = out
    assert chosen["smooth"].rail_shortest is not None
    assert (_short_waves(chosen["rough"].rail_scale, chosen["rough"].rail_shortest)
            >= 10 * _short_waves(chosen["smooth"].rail_scale, chosen["smooth"].rail_shortest))


def test_a_rail_without_short_waves_gives_more_precise_heights():
    """A rail of the German spectrum's waves from 1 to 80 m only (as the bench's), 12 joints,
    two corners, the noise of a good installation: the fit that reads the rail's shortest wavelength
    off the record finds it within a factor of 2 of 1 m, and its heights' RMS error is at most
    0.8 of the fit's that takes the spectrum down to the sensors' resolution. Both stay within
    their stated errors (RMS z below 1.4)."""
    rail = RandomIrregularity(SPECTRUM_PRESETS["german-low"], (1.0, 80.0), seed=5, rail="left")
    rng = np.random.default_rng(21)
    lag = 0.5 / V
    tf = np.arange(0.0, 8.0 + 1e-9, DT / 8)
    starts = 0.4 + 0.6 * np.arange(12)
    heights = 1e-4 + 8e-4 * rng.random(12)
    t = np.arange(0.0, 8.0, DT)
    gaps, accs = {}, {}
    for corner, delay in ((1, 0.0), (2, lag)):
        x = V * (tf - delay)
        r = rail.profile(x)[:, 0] + sum(cosine_step(x - V * s, h, LENGTH) for s, h in zip(starts, heights))
        z = 1e-4 * np.sin(2 * math.pi * 1.1 * tf + corner)
        a = -1e-4 * (2 * math.pi * 1.1) ** 2 * np.sin(2 * math.pi * 1.1 * tf + corner)
        g, a = log_samples(tf, np.column_stack([r - z, a]), t, Logger(anti_aliasing="fir"), 1.0 / DT).T
        gaps[corner] = g + 2e-6 * rng.standard_normal(t.size)
        accs[corner] = a + 0.05 + 0.02 * rng.standard_normal(t.size)
    fits = {sh: kinematic_heights(t, gaps, accs, [("left", s) for s in starts], V, lag, noise_gap=2e-6,
                                  noise_acceleration=0.02, rail_shortest=sh) for sh in ("auto", None)}
    assert 0.5 <= fits["auto"].rail_shortest <= 2.0
    rms = {sh: math.sqrt(np.mean((f.heights - heights) ** 2)) for sh, f in fits.items()}
    assert rms["auto"] <= 0.8 * rms[None]
    for f in fits.values():
        assert math.sqrt(np.mean(((f.heights - heights) / f.stds) ** 2)) < 1.4


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, "short", True])
def test_a_shortest_wavelength_must_be_a_length(bad):
    t, g, a = record(3e-4, "slow", np.random.default_rng(0))
    with pytest.raises(InputError, match="rail_shortest"):
        kinematic_heights(t, {1: g}, {1: a}, [("left", T0)], V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                          rail_shortest=bad)


def settling(t, start):
    """A corner's displacement per unit step met at ``start`` and its acceleration, in closed form:
    a loop at 12 Hz that takes the body onto the step (position and velocity continuous)."""
    s = np.clip(t - start, 0.0, None)
    on = t > start
    w, d = 2 * math.pi * 12.0, 30.0
    e = np.exp(-d * s)
    z = (1 - e * (np.cos(w * s) + d / w * np.sin(w * s))) * on
    a = e * (d**2 / w + w) * (w * np.cos(w * s) - d * np.sin(w * s)) * on
    return z, a


def factor_record(factor, rng, heights, noise=(2e-6, 0.02)):
    """Joints every 0.4 s on a long wave, the body swaying and settling onto each
    (:func:`settling`), the gap logged ``1 + factor`` times too large, through the anti-aliased
    logger from 16 kHz."""
    starts = 0.3 + 0.4 * np.arange(len(heights))
    tf = np.arange(0.0, starts[-1] + 0.4 + 1e-9, DT / 8)
    x = V * tf
    rail = 3e-4 * np.sin(2 * math.pi * x / 17.0)
    z = 2e-4 * np.sin(2 * math.pi * 1.3 * tf)
    a = -2e-4 * (2 * math.pi * 1.3)**2 * np.sin(2 * math.pi * 1.3 * tf)
    for h, s in zip(heights, starts):
        rail = rail + cosine_step(x - V * s, h, LENGTH)
        zs, as_ = settling(tf, s)
        z, a = z + h * zs, a + h * as_
    t = np.arange(0.0, tf[-1], DT)
    g, a = log_samples(tf, np.column_stack([(1.0 + factor) * (rail - z), a]), t, Logger(anti_aliasing="fir"),
                       1.0 / DT).T
    g = g + noise[0] * rng.standard_normal(t.size)
    a = a + 0.05 + noise[1] * rng.standard_normal(t.size)
    return t, g, a, starts


HEIGHTS = np.array([4e-4, -6e-4, 8e-4, 5e-4, -7e-4, 6e-4, 9e-4, -5e-4, 7e-4, 6e-4])


def test_the_gaps_common_factor_from_the_joints_transients():
    """A gap read 1 % large: the factor measured against the accelerometer (whose gain is right)
    is 1 % within three of its errors on every seed. Told the gaps' factor uncertain and the
    accelerometer's exact, the heights come back within three of their errors of the steps; not
    corrected, their errors are more than three of theirs RMS."""
    for seed in range(4):
        t, g, a, starts = factor_record(0.01, np.random.default_rng(seed), HEIGHTS)
        joints = [("left", s) for s in starts]
        kw = dict(noise_gap=2e-6, noise_acceleration=0.02)
        fixed = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, common_std=(0.01, 1e-5), **kw)
        assert abs(fixed.gap_factor - 0.01) < 3 * fixed.gap_factor_std
        # the gaps' expected factor given the difference: nearly all of it, the accelerometer exact
        w = 1e-4 / (1e-4 + 1e-10 + fixed.gap_factor_std**2)
        assert fixed.gap_correction == pytest.approx(w * fixed.gap_factor, rel=1e-9)
        assert np.all(np.abs(fixed.heights - HEIGHTS) < 3 * fixed.stds)
        plain = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, **kw)
        assert math.isnan(plain.gap_factor) and plain.gap_correction == 0.0
        assert np.sqrt(np.mean(((plain.heights - HEIGHTS) / plain.stds)**2)) > 3


def test_the_gaps_common_factor_without_noise():
    """Noise-free, the factor comes back within 0.25 % of the truth (most likely the double
    integration's error at the step: with the acceleration point-sampled instead of through the
    logger's filter, jumping within a sample, it is 1.2 %), and, told the gaps' factor within 5 %, the
    corrected heights within 0.3 %;
    with no corner of three other joints, it is not measured."""
    for factor in (0.0, -0.02):
        t, g, a, starts = factor_record(factor, np.random.default_rng(0), HEIGHTS, noise=(0.0, 0.0))
        joints = [("left", s) for s in starts]
        out = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                                common_std=(0.05, 1e-5))
        assert abs(out.gap_factor - factor) < 2.5e-3
        assert np.all(np.abs(out.heights / HEIGHTS - 1.0) < 3e-3)
    few = kinematic_heights(t, {1: g}, {1: a}, joints[:3], V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                            common_std=(0.05, 1e-5))
    assert math.isnan(few.gap_factor) and few.gap_correction == 0.0 and math.isnan(few.gap_correction_std)


def test_each_corners_gap_factor_against_its_own_accelerometer():
    """The front corners of the two rails, their gaps read 1.5 % and 0.5 % large (accelerometers
    right): each corner's own factor comes back within three of its errors of the truth on every
    seed, and each gap is corrected by its own (the common share of the pooled factor plus the
    corner's deviation, shrunk by its noise). One correction for both would leave the rails'
    heights 1 % apart (6 um on a 0.6 mm step); corrected per corner they agree within 0.4 %, and
    come back within three of their errors."""
    truth = {1: 0.015, 3: 0.005}
    for seed in range(3):
        recs = {k: factor_record(f, np.random.default_rng([seed, k]), HEIGHTS) for k, f in truth.items()}
        starts = recs[1][3]
        t = recs[1][0]
        joints = [("left", s) for s in starts] + [("right", s) for s in starts]
        gaps, accs = {k: r[1] for k, r in recs.items()}, {k: r[2] for k, r in recs.items()}
        out = kinematic_heights(t, gaps, accs, joints, V, 0.0, noise_gap=2e-6, noise_acceleration=0.02,
                                common_std=(0.01, 1e-5))
        assert set(out.corner_factors) == {1, 3}
        for k, (kk, sd) in out.corner_factors.items():
            assert abs(kk - truth[k]) < 3 * sd
        assert abs(out.acceleration_correction) < 1e-3
        truth_h = np.concatenate([HEIGHTS, HEIGHTS])
        assert np.all(np.abs(out.heights - truth_h) < 3 * out.stds)
        rel = out.heights / truth_h - 1.0
        assert abs(np.mean(rel[:HEIGHTS.size]) - np.mean(rel[HEIGHTS.size:])) < 4e-3
    # a corner alone has no other to compare with: its gap takes the pooled correction
    one = kinematic_heights(t, {1: gaps[1]}, {1: accs[1]}, joints[:HEIGHTS.size], V, 0.0, noise_gap=2e-6,
                            noise_acceleration=0.02, common_std=(0.01, 1e-5))
    assert one.corner_corrections[1] == pytest.approx(one.gap_correction)


def test_the_accelerometers_share_of_the_factor_is_taken_out_of_the_accelerations():
    """Noise-free, the gap right and the accelerometer reading 3 % large, told the gaps exact and
    the accelerometer uncertain: the factor (-3 %) is the accelerometer's, so the accelerations are
    divided by 1.03 and every height comes back within 0.1 %. Not corrected, the body's
    displacement in the window carries part of the accelerometer's 3 % into every height: more
    than 0.15 % (0.23 % on this record's settling)."""
    t, g, a, starts = factor_record(0.0, np.random.default_rng(0), HEIGHTS, noise=(0.0, 0.0))
    a = (a - 0.05) * 1.03 + 0.05
    joints = [("left", s) for s in starts]
    kw = dict(noise_gap=2e-6, noise_acceleration=0.02)
    out = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, common_std=(1e-5, 0.05), **kw)
    assert abs(out.gap_factor - (1 / 1.03 - 1)) < 2.5e-3
    assert abs(out.gap_correction) < 1e-5
    assert out.acceleration_correction == pytest.approx(out.gap_correction - out.gap_factor)
    assert np.all(np.abs(out.heights / HEIGHTS - 1.0) < 1e-3)
    plain = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, **kw)
    assert np.all(np.abs(plain.heights / HEIGHTS - 1.0) > 1.5e-3)


def test_the_calibrations_shift_of_the_accelerometers_is_undone_in_the_split():
    """Noise-free, gap and accelerometer right, but the accelerations divided by 1.02 (a
    calibration that moved the accelerometers' common by 2 %): the factor measured is +2 %, all
    of it the calibration's. Told that shift (``acceleration_gain``), the split of the rest by the
    priors leaves the gaps uncorrected and puts the 2 % back on the accelerations: every height
    within 0.1 %. Not told, the gaps take their prior's share of the 2 % (0.67 % with priors of
    0.35 and 0.5 %) and the heights are more than 0.3 % off."""
    t, g, a, starts = factor_record(0.0, np.random.default_rng(0), HEIGHTS, noise=(0.0, 0.0))
    a = (a - 0.05) / 1.02 + 0.05
    joints = [("left", s) for s in starts]
    kw = dict(noise_gap=2e-6, noise_acceleration=0.02, common_std=(0.0035, 0.005))
    told = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, acceleration_gain=math.log(1.02), **kw)
    assert abs(told.gap_factor - 0.02) < 2.5e-3
    assert abs(told.gap_correction) < 1.5e-3
    assert np.all(np.abs(told.heights / HEIGHTS - 1.0) < 1e-3)
    blind = kinematic_heights(t, {1: g}, {1: a}, joints, V, 0.0, **kw)
    assert blind.gap_correction == pytest.approx(blind.gap_factor * 0.0035**2 / (0.0035**2 + 0.005**2 + blind.gap_factor_std**2))
    assert np.all(np.abs(blind.heights / HEIGHTS - 1.0) > 3e-3)


def test_a_corner_with_too_few_joints_for_its_own_factor_takes_the_common_one():
    """Two corners of the left rail with factors of their own (gaps 1.5 % and 0.5 % large) and a
    corner of the right rail that met three joints only, too few for a factor of its own: that
    corner takes the common correction, and its heights come back within three of their errors."""
    t, g1, a1, starts = factor_record(0.015, np.random.default_rng([0, 1]), HEIGHTS)
    _, g2, a2, _ = factor_record(0.005, np.random.default_rng([0, 2]), HEIGHTS)
    _, g3, a3, _ = factor_record(0.01, np.random.default_rng([0, 3]), HEIGHTS)
    joints = [("left", s) for s in starts] + [("right", s) for s in starts[:3]]
    out = kinematic_heights(t, {1: g1, 2: g2, 3: g3}, {1: a1, 2: a2, 3: a3}, joints, V, 0.0,
                            noise_gap=2e-6, noise_acceleration=0.02, common_std=(0.01, 1e-5))
    assert set(out.corner_factors) == {1, 2}
    assert out.corner_corrections[3] == pytest.approx(out.gap_correction)
    truth = np.concatenate([HEIGHTS, HEIGHTS[:3]])
    assert np.all(np.abs(out.heights - truth) < 3 * out.stds)
