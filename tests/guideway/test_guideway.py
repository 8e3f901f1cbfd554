"""Rail profiles: joints (eq. 19 in space), girder series, sag, measured files, random roughness."""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from maglevsim.errors import InputError
from maglevsim.guideway import (FixedHeights, Guideway, Joint, JointSeries, MeasuredProfile, NormalHeights, RandomIrregularity,
                                Sag, UniformHeights)
from maglevsim.spectra import FRASpectrum, TableSpectrum, spectrum_preset


def eq19(s, h0, lam):
    """Eq. 19 written out: h0/2 (1 - cos(pi s / lambda)) on 0..lambda, 0 before, h0 after."""
    s = np.asarray(s, dtype=float)
    return np.where(s < 0, 0.0, np.where(s > lam, h0, 0.5 * h0 * (1 - np.cos(np.pi * s / lam))))


# -- joints -------------------------------------------------------------------------------------
def test_joint_is_eq19_in_space_on_its_rail_only():
    x = np.linspace(4.9, 5.1, 2001)
    for rail, cols in (("left", [0]), ("right", [1]), ("both", [0, 1])):
        r = Joint(rail, 5.0, 0.5e-3, length=0.03).profile(x)
        assert r.shape == (x.size, 2)
        for c in (0, 1):
            expected = eq19(x - 5.0, 0.5e-3, 0.03) if c in cols else np.zeros_like(x)
            np.testing.assert_allclose(r[:, c], expected, rtol=0, atol=1e-18)


def test_joint_default_length_is_the_sensor_diameter():
    assert Joint("left", 0.0, 1e-3).length == 0.02


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(rail="middle", position=0.0, height=1e-3), "rail"),
    (dict(rail="left", position=0.0, height=1e-3, length=0.0), "length"),
    (dict(rail="left", position=math.nan, height=1e-3), "position"),
])
def test_joint_refuses_bad_values(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        Joint(**kwargs)


def test_series_is_the_sum_of_its_listed_joints():
    series = JointSeries(spacing=12.0, height=NormalHeights(0.0, 0.3e-3), seed=3, rail="both")
    x = np.linspace(-5.0, 130.0, 54_001)
    listed = series.joints(-5.0, 130.0)
    assert [j.position for j in listed] == [12.0 * n for n in range(1, 11)]      # first = one spacing
    total = sum(j.profile(x) for j in listed)
    np.testing.assert_allclose(series.profile(x), total, rtol=0, atol=1e-15)
    # the level after the last joint is the sum of the heights
    assert series.profile(np.array([129.0]))[0, 0] == pytest.approx(sum(j.height for j in listed), abs=1e-15)


def test_series_heights_depend_only_on_seed_and_index():
    series = JointSeries(spacing=10.0, height=NormalHeights(0.0, 1e-3), seed=7)
    short = [j.height for j in series.joints(0, 50)]
    long = [j.height for j in series.joints(0, 5000)]
    assert long[:len(short)] == short
    # and the heights follow the distribution: N(0, 1 mm) over 500 joints
    h = np.array(long)
    assert abs(h.mean()) < 4 * 1e-3 / math.sqrt(h.size) and h.std() == pytest.approx(1e-3, rel=0.1)
    other = JointSeries(spacing=10.0, height=NormalHeights(0.0, 1e-3), seed=8)
    assert [j.height for j in other.joints(0, 50)] != short


def test_series_count_rail_and_distributions():
    s = JointSeries(spacing=2.0, height=FixedHeights(1e-3), seed=0, first=0.0, rail="right", count=3)
    r = s.profile(np.array([-1.0, 1.0, 3.0, 5.0, 100.0]))
    np.testing.assert_allclose(r[:, 0], 0.0)
    np.testing.assert_allclose(r[:, 1], [0.0, 1e-3, 2e-3, 3e-3, 3e-3])
    assert len(s.joints(0, 100)) == 3 and len(s.joints()) == 3
    u = JointSeries(spacing=1.0, height=UniformHeights(-2e-3, 1e-3), seed=1)
    h = np.array([j.height for j in u.joints(0, 2000)])
    assert h.min() >= -2e-3 and h.max() <= 1e-3 and h.mean() == pytest.approx(-0.5e-3, abs=1e-4)
    with pytest.raises(InputError, match="finite x_max"):
        u.joints()
    with pytest.raises(InputError, match="length"):
        JointSeries(spacing=0.01, height=FixedHeights(1e-3), seed=0)      # transition longer than a girder


# -- sag ----------------------------------------------------------------------------------------
def test_sag_half_sine_per_span():
    sag = Sag(span=12.0, amplitude=-0.2e-3, first=3.0, rail="left")
    r = sag.profile(np.array([3.0, 9.0, 15.0, 21.0, 6.0, -3.0]))
    np.testing.assert_allclose(r[:, 0], [0, -0.2e-3, 0, -0.2e-3, -0.2e-3 * math.sin(math.pi / 4), -0.2e-3],
                               atol=1e-18)
    np.testing.assert_allclose(r[:, 1], 0.0)


# -- measured -----------------------------------------------------------------------------------
def test_measured_profile_from_csv(tmp_path):
    f = tmp_path / "profile.csv"
    f.write_text("x,left,right\n0,0,1e-3\n1,2e-3,1e-3\n3,0,-1e-3\n")
    m = MeasuredProfile.from_csv(f)
    r = m.profile(np.array([0.0, 0.5, 2.0, 3.0]))
    np.testing.assert_allclose(r, [[0, 1e-3], [1e-3, 1e-3], [1e-3, 0], [0, -1e-3]], atol=1e-18)
    with pytest.raises(InputError, match=r"profile\.csv.*covers 0\.\.3 m"):
        m.profile(np.array([2.0, 3.5]))


@pytest.mark.parametrize("text, fragment", [
    ("x,l,r\n0,0,0\n1,0,0\n", "header"),
    ("x,left,right\n0,0,0\n0,0,0\n", "strictly increasing"),
    ("x,left,right\n0,0,0\n1,a,0\n", "row 3"),
])
def test_measured_profile_bad_files(tmp_path, text, fragment):
    f = tmp_path / "p.csv"
    f.write_text(text)
    with pytest.raises(InputError, match=fragment):
        MeasuredProfile.from_csv(f)


# -- spectra ------------------------------------------------------------------------------------
def test_german_presets_are_the_issue_formula():
    w = np.logspace(-2, 1, 13)
    for name, a_v in (("german-low", 4.032e-7), ("german-high", 1.080e-6)):
        expected = a_v * 0.8246**2 / ((w**2 + 0.0206**2) * (w**2 + 0.8246**2))
        np.testing.assert_allclose(spectrum_preset(name)(w), expected, rtol=1e-14)


def test_fra_class_values_and_units():
    # class 4: A_v = 0.5376 cm^2 rad/m, Omega_c = 0.8245 rad/m, k = 0.25; cm^2 -> m^2 is 1e-4
    w = 0.5
    expected = 0.25 * 0.5376e-4 * 0.8245**2 / (w**2 * (w**2 + 0.8245**2))
    assert spectrum_preset("fra-4")(w) == pytest.approx(expected, rel=1e-14)
    # classes are ordered: class 1 the roughest, class 6 the smoothest
    s = [spectrum_preset(f"fra-{c}")(1.0) for c in range(1, 7)]
    assert all(a > b for a, b in zip(s, s[1:]))
    with pytest.raises(InputError, match="1..6"):
        FRASpectrum.of_class(7)
    with pytest.raises(InputError, match="german-low"):
        spectrum_preset("german-medium")


def test_table_spectrum_log_log():
    t = TableSpectrum((0.1, 10.0), (1e-4, 1e-10))        # S ~ Omega^-3
    w = np.array([0.1, 0.5, 1.0, 3.0, 10.0])
    np.testing.assert_allclose(t(w), 1e-7 * w**-3.0, rtol=1e-12)
    with pytest.raises(InputError, match="outside"):
        t(np.array([20.0]))
    with pytest.raises(InputError, match="not covered"):
        RandomIrregularity(t, (0.1, 80.0), seed=0)      # 0.1 m is 62.8 rad/m, beyond the table


# -- random irregularity ------------------------------------------------------------------------
def german_low(w):
    return 4.032e-7 * 0.8246**2 / ((w**2 + 0.0206**2) * (w**2 + 0.8246**2))


@pytest.fixture(scope="module")
def rough_record():
    rough = RandomIrregularity(spectrum_preset("german-low"), (1.0, 80.0), seed=1, rail="left")
    dx = 0.25
    x = np.arange(2**15) * dx                                # 8.2 km
    return rough, x, dx, rough.profile(x)[:, 0]


def test_random_profile_psd_matches_target_in_octave_bands(rough_record):
    rough, x, dx, r = rough_record
    f, P = scipy.signal.welch(r, fs=1 / dx, nperseg=4096)    # one-sided, m^2/(cycle/m) vs cycle/m
    w, S = 2 * np.pi * f, P / (2 * np.pi)                    # -> rad/m, m^2/(rad/m)
    lo = 2 * np.pi / 80.0
    n_octaves = int(math.floor(math.log2((2 * np.pi / 1.0) / lo)))
    assert n_octaves == 6
    for i in range(n_octaves):
        band = (w >= lo * 2**i) & (w < lo * 2 ** (i + 1))
        assert band.sum() >= 10
        ratio = S[band].mean() / german_low(w[band]).mean()
        assert ratio == pytest.approx(1.0, abs=0.2), f"octave {i}: PSD ratio {ratio:.3f}"


def test_random_profile_variance_is_the_integral_over_the_band(rough_record):
    rough, x, dx, r = rough_record
    integral, _ = scipy.integrate.quad(german_low, 2 * np.pi / 80.0, 2 * np.pi / 1.0, limit=200)
    assert rough.variance == pytest.approx(integral, rel=1e-6)
    assert np.var(r) == pytest.approx(integral, rel=0.06)
    # nothing outside the band: a profile band-limited to 1..80 m has no power at 200 m or 0.5 m
    f, P = scipy.signal.welch(r, fs=1 / dx, nperseg=4096)
    w = 2 * np.pi * f
    inside = P[(w > 0.1) & (w < 6.0)].mean()
    assert P[(w > 9.0) & (w < 12.0)].max() < 1e-6 * inside


def direct_sum(rough, x, which):
    """The documented synthesis summed term by term: r(x) = sum_n w_n(x) s_n(x), in float64 trig."""
    T, D = rough.tiling
    r = np.zeros_like(x)
    for n in range(int(np.floor(x.min() / T)) - 1, int(np.floor(x.max() / T)) + 1):
        wv = rough.tile(n)[which]
        u = (x - n * T) / D
        fade_in = np.sin(np.pi / 2 * np.sin(np.pi / 2 * np.clip(u, 0, 1)) ** 2)
        v = (x - (n + 1) * T) / D
        fade_out = np.cos(np.pi / 2 * np.sin(np.pi / 2 * np.clip(v, 0, 1)) ** 2)
        w = np.where(u < 0, 0.0, np.where(v <= 0, fade_in, np.where(v <= 1, fade_out, 0.0)))
        r += w * (np.cos(np.outer(x - n * T, wv.omega) + wv.phase) @ wv.amplitude)
    return r


def test_random_profile_interpolation_matches_the_direct_sum():
    rough = RandomIrregularity(spectrum_preset("fra-4"), (0.5, 50.0), seed=2, rail="left")
    T, D = rough.tiling
    assert D >= 4 * 50.0 and T == 16 * D
    # across a fade (0 .. D) and the tiles on each side, negative x included
    x = np.random.default_rng(0).uniform(-300.0, D + 300.0, 3000)
    err = np.abs(rough.profile(x)[:, 0] - direct_sum(rough, x, 0)).max()
    assert err < 1e-3 * math.sqrt(rough.variance)
    both = RandomIrregularity(spectrum_preset("fra-4"), (0.5, 50.0), seed=2, correlation=0.6)
    r = both.profile(x)
    np.testing.assert_allclose(r[:, 0], rough.profile(x)[:, 0], rtol=0, atol=1e-12 * math.sqrt(rough.variance))
    expected = 0.6 * direct_sum(both, x, 0) + 0.8 * direct_sum(both, x, 1)
    assert np.abs(r[:, 1] - expected).max() < 1e-3 * math.sqrt(rough.variance)


def test_random_profile_is_a_function_of_x_alone():
    rough = RandomIrregularity(spectrum_preset("german-high"), (1.0, 80.0), seed=4, correlation=0.3)
    T, D = rough.tiling
    a = np.linspace(0.0, 100.0, 5001)
    b = np.linspace(400.0, 450.0, 333)
    c = np.linspace(T - 50.0, T + D + 50.0, 777)           # across the fade from tile 0 to tile 1
    both = rough.profile(np.concatenate([a, b, c]))
    tiny = 1e-14 * math.sqrt(rough.variance)
    np.testing.assert_allclose(both[:a.size], rough.profile(a), rtol=1e-12, atol=tiny)
    np.testing.assert_allclose(both[a.size:a.size + b.size], rough.profile(b), rtol=1e-12, atol=tiny)
    np.testing.assert_allclose(both[a.size + b.size:], rough.profile(c), rtol=1e-12, atol=tiny)
    # the same position asked twice in one call (a front and a rear corner) gives the same value
    twice = rough.profile(np.concatenate([c, c[::-1]]))
    np.testing.assert_array_equal(twice[:c.size], twice[c.size:][::-1])


def test_random_profile_reproducible_from_seed():
    x = np.linspace(0, 500, 4001)
    make = lambda seed: RandomIrregularity(spectrum_preset("german-low"), (1.0, 80.0), seed=seed).profile(x)
    np.testing.assert_array_equal(make(11), make(11))
    diff = np.abs(make(11) - make(12)).max()
    assert diff > 0.5 * math.sqrt(RandomIrregularity(spectrum_preset("german-low"), (1.0, 80.0), seed=11).variance)


@pytest.mark.parametrize("rho", [0.0, 0.6, 1.0])
def test_rail_correlation(rho):
    flat = TableSpectrum((0.5, 7.0), (1e-8, 1e-8))            # white over 1..12 m: many waves of equal weight
    rough = RandomIrregularity(flat, (1.0, 12.0), seed=5, correlation=rho, waves_per_octave=256)
    r = rough.profile(np.arange(0, 8_000, 0.5))
    c = np.corrcoef(r[:, 0], r[:, 1])[0, 1]
    assert c == pytest.approx(rho, abs=0.08)      # sampling spread of the estimate: about 0.03
    assert np.var(r[:, 1]) == pytest.approx(np.var(r[:, 0]), rel=0.1)     # same spectrum on both rails
    if rho == 1.0:
        np.testing.assert_array_equal(r[:, 0], r[:, 1])


def test_random_profile_on_one_rail_and_bad_bands():
    left = RandomIrregularity(spectrum_preset("german-low"), (1.0, 80.0), seed=0, rail="right")
    r = left.profile(np.linspace(0, 10, 11))
    assert np.all(r[:, 0] == 0) and np.any(r[:, 1] != 0)
    with pytest.raises(InputError, match="band"):
        RandomIrregularity(spectrum_preset("german-low"), (80.0, 1.0), seed=0)
    with pytest.raises(InputError, match="correlation"):
        RandomIrregularity(spectrum_preset("german-low"), (1.0, 80.0), seed=0, correlation=1.5)


# -- the guideway -------------------------------------------------------------------------------
def test_guideway_sums_components_and_lists_joints():
    j = Joint("right", 5.0, 1e-3)
    s = JointSeries(spacing=10.0, height=FixedHeights(2e-3), seed=0)
    sag = Sag(10.0, 1e-4)
    g = Guideway((j, s, sag))
    x = np.linspace(0.0, 40.0, 401)
    np.testing.assert_allclose(g.profile(x), j.profile(x) + s.profile(x) + sag.profile(x), rtol=0, atol=0)
    assert [(k.rail, k.position) for k in g.joints(0.0, 30.0)] == [("right", 5.0), ("both", 10.0), ("both", 20.0),
                                                                   ("both", 30.0)]
    with pytest.raises(InputError, match="components"):
        Guideway(("a joint",))


def test_many_single_joints_sum_as_each_joint_s_own_profile():
    """A guideway of hundreds of single joints (a line's, on either rail or both, two transition
    lengths) evaluated at once equals the sum of each joint's own profile, on an increasing grid,
    on positions in any order, and at a transition's two ends."""
    from maglevsim.guideway import Guideway, Joint

    rng = np.random.default_rng(21)
    n = 300
    joints = [Joint(str(rng.choice(["left", "right", "both"])), float(p), float(h), float(length))
              for p, h, length in zip(np.sort(rng.uniform(0.0, 1000.0, n)), rng.normal(0.0, 1e-3, n),
                                      rng.choice([0.02, 0.05], n))]
    g = Guideway(tuple(joints))
    for x in (np.linspace(-5.0, 1005.0, 100001), rng.uniform(-5.0, 1005.0, 20000),
              np.array([joints[7].position + joints[7].length, joints[7].position])):
        each = sum(j.profile(x) for j in joints)
        assert np.allclose(g.profile(x), each, rtol=0.0, atol=1e-15)
