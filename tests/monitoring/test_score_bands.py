"""Profile scores by waveband (EN 13848 D1, D2 and the short waves): the band filter against its
analytic specification, Parseval, and a known error found in its band only."""

import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.fft
import scipy.signal

from maglevsim.monitoring.score import WAVEBANDS, Score, band_filter, band_gain, score_bands, score_dir, write_score

DX = 0.05
X = np.arange(12_000) * DX                        # 600 m at 5 cm
N = X.size
BANDS = {name: (lo, hi) for name, lo, hi in WAVEBANDS}


def rms(y):
    return float(np.sqrt(np.mean(y ** 2)))


def band_of(lam):
    return next((name for name, (lo, hi) in BANDS.items() if lo <= lam < hi), None)


def test_band_gain_is_the_squared_butterworth_response():
    """The analytic G of each band against scipy's own frequency response of the two Butterworths
    (each run twice: |H|^2), and the complementary edges: G_lp + G_hp = 1, 1/2 at the edge."""
    lam = np.exp(np.linspace(np.log(0.15), np.log(500.0), 400))
    fs = 1 / DX
    for name, (lo, hi) in BANDS.items():
        h = np.ones(lam.size)
        for kind, edge in (("highpass", hi), ("lowpass", lo)):
            if edge > 0:
                sos = scipy.signal.butter(4, 1 / edge, btype=kind, fs=fs, output="sos")
                h = h * np.abs(scipy.signal.sosfreqz(sos, worN=1 / lam, fs=fs)[1]) ** 2
        np.testing.assert_allclose(band_gain(lam, (lo, hi), DX), h, rtol=1e-6, atol=1e-12)
    for edge in (3.0, 25.0, 70.0):
        g_lp = band_gain(lam, (edge, math.inf), DX)
        g_hp = band_gain(lam, (0.0, edge), DX)
        np.testing.assert_allclose(g_lp + g_hp, 1.0, rtol=1e-12)
        assert band_gain(np.array([edge]), (0.0, edge), DX)[0] == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("lam", [0.4, 1.0, 2.2, 3.0, 4.0, 8.3, 14.0, 25.0, 37.0, 55.0, 90.0, 300.0])
def test_band_filter_response_to_sinusoids_is_the_analytic_gain(lam):
    """A sinusoid comes out in phase, scaled by G(lambda), away from the record's ends (1.5 times the
    band's longest wavelength)."""
    y = np.sin(2 * np.pi * X / lam + 0.7)
    for name, band in BANDS.items():
        inner = (X > 1.5 * band[1]) & (X < X[-1] - 1.5 * band[1])
        out = band_filter(X, y, band)
        g = float(band_gain(np.array([lam]), band, DX)[0])
        assert rms((out - g * y)[inner]) < 0.01
        if name == band_of(lam) and not any(abs(math.log(lam / e)) < math.log(1.5) for e in (3.0, 25.0, 70.0)):
            assert g > 0.97                                      # well inside: passed
        elif name != band_of(lam) and not any(abs(math.log(lam / e)) < math.log(1.5) for e in (3.0, 25.0, 70.0)):
            assert g < 0.04                                      # well outside: stopped


def broadband(seed=0, n_waves=400):
    """A profile of many sinusoids, random wavelengths from 0.2 m to 150 m (log-uniform; none within
    25 % of a band edge, where a finite record's bands overlap) with amplitudes growing as lambda
    (a rail-like spectrum); returns it, its wavelengths, amplitudes and phases."""
    rng = np.random.default_rng(seed)
    lam = np.exp(rng.uniform(np.log(0.2), np.log(150.0), 4 * n_waves))
    edges = np.array([3.0, 25.0, 70.0])
    lam = lam[np.all(np.abs(np.log(lam[:, None] / edges)) > np.log(1.25), axis=1)][:n_waves]
    amp = 1e-5 * (lam / 10.0) * rng.uniform(0.5, 1.5, lam.size)
    phase = rng.uniform(0, 2 * np.pi, lam.size)
    y = (amp * np.sin(2 * np.pi * X[:, None] / lam + phase)).sum(axis=1)
    return y, lam, amp, phase


def test_parseval_bands_add_up_to_the_whole():
    """The three bands and the waves longer than D2 rebuild a broadband profile; each band is the sum
    of the generating waves weighted by G (no filter), and the bands' powers add up to the profile's
    power less the cross terms of neighbouring bands, which the overlaps of G predict."""
    y, lam, amp, phase = broadband()
    allbands = {**BANDS, "long": (70.0, math.inf)}
    parts = {name: band_filter(X, y, band) for name, band in allbands.items()}
    assert rms(sum(parts.values()) - y) < 1e-3 * rms(y)
    inner = (X > 105.0) & (X < X[-1] - 105.0)
    waves = np.sin(2 * np.pi * X[inner, None] / lam + phase)
    own = {k: waves @ (amp * band_gain(lam, band, DX)) for k, band in allbands.items()}
    for name in allbands:
        assert rms(parts[name][inner] - own[name]) < 0.02 * rms(own[name])
    power = {k: np.mean(v[inner] ** 2) for k, v in parts.items()}
    total = np.mean(y[inner] ** 2)
    names = list(allbands)
    cross = sum(2 * np.mean(own[a] * own[b]) for i, a in enumerate(names) for b in names[i + 1:])
    assert 0 < cross < 0.05 * total                                    # the overlaps are small ...
    assert abs(total - sum(power.values()) - cross) < 0.005 * total    # ... and account for the difference
    # the cross terms of the bands sit in their overlaps: waves far from every edge have none
    far = np.all(np.abs(np.log(lam[:, None] / np.array([3.0, 25.0, 70.0]))) > np.log(3.0), axis=1)
    g = np.array([band_gain(lam[far], band, DX) for band in allbands.values()])
    np.testing.assert_allclose((g ** 2).sum(axis=0), 1.0, atol=2e-3)


@pytest.mark.parametrize("lam, band", [(1.3, "short"), (11.0, "D1"), (42.0, "D2")])
def test_known_error_shows_only_in_its_band(lam, band):
    truth, *_ = broadband(1)
    eps = 20e-6
    est = truth + eps * np.sin(2 * np.pi * X / lam + 0.2)
    prof_true = np.column_stack([truth, -truth])
    prof_est = np.column_stack([est, -truth])              # the error on the left rail only
    scores = {(b.rail, b.band): b for b in score_bands(X, prof_est, X, prof_true)}
    for name in BANDS:
        left, right = scores["left", name], scores["right", name]
        assert right.rmse < 1e-12
        assert left.truth_rms == pytest.approx(right.truth_rms, rel=1e-12) and left.truth_rms > 0
        g = float(band_gain(np.array([lam]), BANDS[name], DX)[0])
        assert left.rmse == pytest.approx(g * eps / math.sqrt(2), abs=0.01 * eps)
        if name == band:
            assert left.rmse > 0.95 * eps / math.sqrt(2)
            assert left.relative == pytest.approx(left.rmse / left.truth_rms, rel=1e-12)
        else:
            assert left.rmse < 0.03 * eps


def test_score_dir_states_the_truth_model_the_vehicle_and_the_mismatch(tmp_path):
    truth, *_ = broadband(2)
    est_dir, truth_dir = tmp_path / "est", tmp_path / "truth"
    est_dir.mkdir()
    truth_dir.mkdir()
    pd.DataFrame({"rail": ["left"], "x": [5.0], "height": [1e-3]}).to_csv(truth_dir / "joints.csv", index=False)
    pd.DataFrame({"rail": ["left"], "x": [5.01], "height": [1e-3]}).to_csv(est_dir / "joints.csv", index=False)
    pd.DataFrame({"x_front": X, "h1": truth, "h3": 0.5 * truth}).to_csv(truth_dir / "truth.csv", index=False)
    pd.DataFrame({"x": X, "left": truth + 1e-5 * np.sin(2 * np.pi * X / 10.0), "right": 0.5 * truth}).to_csv(
        est_dir / "profile.csv", index=False)
    (est_dir / "estimate.json").write_text(json.dumps({"band_m": [0.1, 50.0]}))
    default = score_dir(est_dir, truth_dir)
    assert (default.truth_model, default.vehicle, default.mismatch) == ("linear", "Table 1", 0)
    told = score_dir(est_dir, truth_dir, truth_model="sampled-nonlinear", vehicle="params.toml", mismatch=0.1)
    assert (told.truth_model, told.vehicle, told.mismatch) == ("sampled-nonlinear", "params.toml", 0.1)
    assert told.band("left", "D1").rmse == pytest.approx(1e-5 / math.sqrt(2), rel=0.02)
    assert told.band("right", "D1").rmse < 1e-12
    write_score(told, tmp_path / "score.json")
    d = json.loads((tmp_path / "score.json").read_text())
    assert d["truth_model"] == "sampled-nonlinear" and d["vehicle"] == "params.toml" and d["mismatch"] == 0.1
    assert {(b["rail"], b["band"]) for b in d["bands"]} == {(r, b) for r in ("left", "right") for b in BANDS}
    assert isinstance(told, Score)


SCORED_SCENARIO = """
[vehicle]
m = "160 kg"
design_mass = "150 kg"

[run]
duration = "3 s"
sample_rate = "2 kHz"
speed = "15 m/s"

[[guideway.joint]]
rail = "left"
position = "20 m"
height = "0.5 mm"

[noise]
gap = "1 um"
current = "5 mA"
acceleration = "0.01 m/s^2"
logging_rate = "1 kHz"
seed = 1
"""


def test_the_score_command_states_the_truth_model_the_vehicle_told_and_the_mismatch(tmp_path, capsys):
    """A vehicle of 160 kg on magnets of 150 kg, the estimator told Table 1: by hand, K_z and m
    are off by 150 / 160 - 1 = -6.25 %, K_i by sqrt(150 / 160) - 1 = -3.18 %; told the moved
    vehicle (written here from the analytic linearization), nothing differs."""
    from maglevsim.cli import main

    (tmp_path / "s.toml").write_text(SCORED_SCENARIO)
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "truth"), "--no-plots"]) == 0
    assert main(["estimate", str(tmp_path / "truth" / "measured.csv"), "--out", str(tmp_path / "est"),
                 "--speed", "15 m/s", "--method", "double-integration"]) == 0
    capsys.readouterr()

    def scored(*extra):
        assert main(["score", str(tmp_path / "est"), "--truth", str(tmp_path / "truth"), *extra]) == 0
        return json.loads((tmp_path / "est" / "score.json").read_text()), capsys.readouterr().out

    d, out = scored("--scenario", str(tmp_path / "s.toml"))
    assert d["truth_model"] == "linear" and d["vehicle"] == "Table 1"
    assert d["mismatch"] == pytest.approx(1 - 150 / 160, rel=1e-12)
    keys = {k.split()[0]: float(k.split()[1]) for k in d["mismatch_keys"].split("; ")}
    assert keys["K_z"] == pytest.approx(-6.25) and keys["m"] == pytest.approx(-6.25)
    assert keys["K_i"] == pytest.approx(100 * (math.sqrt(150 / 160) - 1), abs=5e-3)
    assert "truth model: linear; estimator told: Table 1; vehicle mismatch: 6.25 % at most (" in out
    assert "inverse crime" not in out and "profile error by waveband, left rail: short" in out

    moved = tmp_path / "moved.toml"
    moved.write_text(f'm = "160 kg"\nK_z = "{-215e3 * 160 / 150!r} N/m"\nK_i = "{95.4 * math.sqrt(160 / 150)!r} N/A"\n')
    d, out = scored("--scenario", str(tmp_path / "s.toml"), "--params", str(moved), "--model", "sampled")
    assert d["truth_model"] == "sampled" and d["vehicle"] == str(moved)
    assert d["mismatch"] == 0 and d["mismatch_keys"] == ""
    assert "truth model: sampled; estimator told: " in out and "vehicle mismatch: none" in out

    d, out = scored()
    assert d["truth_model"] == "not stated" and d["mismatch"] == "not stated" and d["vehicle"] == "Table 1"
    assert "vehicle mismatch: not stated (give --scenario" in out
    d, out = scored("--model", "linear")
    assert d["truth_model"] == "linear" and d["mismatch"] == "not stated"

    (tmp_path / "on.toml").write_text(SCORED_SCENARIO.replace('m = "160 kg"', 'm = "150 kg"'))
    d, out = scored("--scenario", str(tmp_path / "on.toml"))
    assert d["mismatch"] == 0 and "vehicle mismatch: none - the inverse crime" in out
    assert main(["score", str(tmp_path / "est"), "--truth", str(tmp_path / "truth"), "--scenario",
                 str(tmp_path)]) == 2
    assert "--scenario" in capsys.readouterr().err


@pytest.mark.parametrize("length", [47.0, 109.0, 250.0])
def test_waves_far_longer_than_the_band_do_not_show_at_the_ends(length):
    """An error of a straight line and of a wave 400 m long (a drift beyond D2, millimetres over a
    short record) has no content in D1 or the short waves: a line has none, and ``G(400 m) < 1e-9``.

    The line comes out as nothing, to rounding. Of the wave only what its ends do to the filter
    shows: the reflection keeps the profile's value and slope there, not its curvature, which
    flips, a jump of ``2 A (2 pi / 400 m)^2``; through D1's high-pass (25 m) that is at most about
    ``2 A (25 / 400)^2 = 39 um`` at the ends, and it has died out to 1 um a band's length in. Through
    the even extension alone (the cosine series of the profile itself), the slope's kink at the
    ends leaked several microns into the scored interior."""
    x = np.arange(0.0, length, DX)
    wave = 5e-3 * np.sin(2 * np.pi * x / 400.0 + 0.9)
    line = 2e-3 + 3e-5 * x
    est = np.column_stack([wave, line])
    truth = np.zeros_like(est)
    assert float(band_gain(np.array([400.0]), BANDS["D1"], DX)[0]) < 1e-9
    for name in ("short", "D1"):
        hi = BANDS[name][1]
        out = band_filter(x, est, BANDS[name])
        assert np.max(np.abs(out[:, 1])) < 1e-15
        assert np.max(np.abs(out[:, 0])) < 2 * 5e-3 * (hi / 400.0) ** 2
        inner = (x > x[0] + hi) & (x < x[-1] - hi)
        if inner.any():
            assert np.max(np.abs(out[inner, 0])) < 1e-6
            scores = {(b.rail, b.band): b for b in score_bands(x, est, x, truth)}
            assert scores["right", name].rmse < 1e-15 and scores["left", name].rmse < 1e-6
    # the same wave through the even extension alone: microns in D1's scored interior
    n = x.size
    g = band_gain(2 * n * DX / np.maximum(np.arange(n), 1), BANDS["D1"], DX)
    g[0] = 0.0
    even = scipy.fft.idct(scipy.fft.dct(wave, type=2, norm="ortho") * g, type=2, norm="ortho")
    inner = (x > x[0] + 25.0) & (x < x[-1] - 25.0)
    assert np.max(np.abs(even)) > 5e-5
    if inner.any():
        assert np.max(np.abs(even[inner])) > 5e-6
