"""Measurement noise: white noise RMS, bias, drift, quantization, logging rate, seeds."""

import math

import numpy as np
import pytest

from maglevsim import Result
from maglevsim.errors import InputError
from maglevsim.logger import Logger
from maglevsim.noise import NoiseModel, measure

N, RATE = 100_001, 10_000.0


def clean(n=N, rate=RATE):
    """A record with slow sines in c, i and a (distinct per corner), and a zero sensor input."""
    t = np.arange(n) / rate
    names = tuple(f"{p}{k}" for p in "cia" for k in range(1, 5))
    y = np.column_stack([(j + 1) * 1e-4 * np.sin(2 * np.pi * (j + 1) * t) for j in range(12)])
    return Result(t, y, names, {}), np.zeros((n, 4))


def errors(m, res, hs):
    ref = np.hstack([np.column_stack([res[f"c{k}"] for k in range(1, 5)]) + hs,
                     np.column_stack([res[f"i{k}"] for k in range(1, 5)]),
                     np.column_stack([res[f"a{k}"] for k in range(1, 5)])])
    return m.y - ref


def test_white_noise_rms_per_channel():
    res, hs = clean()
    m = measure(res, hs, NoiseModel(seed=1, gap=2e-6, current=20e-3, acceleration=0.02))
    assert m.outputs[:4] == ("g1_meas", "g2_meas", "g3_meas", "g4_meas") and m.outputs[-1] == "a4_meas"
    assert m.units["g1_meas"] == "m" and m.units["i2_meas"] == "A" and m.units["a3_meas"] == "m/s^2"
    e = errors(m, res, hs)
    for cols, rms in ((slice(0, 4), 2e-6), (slice(4, 8), 20e-3), (slice(8, 12), 0.02)):
        np.testing.assert_allclose(e[:, cols].std(axis=0), rms, rtol=0.02)      # std error of std: 0.2 %
        assert np.all(np.abs(e[:, cols].mean(axis=0)) < 5 * rms / math.sqrt(N))
    # independent channels, white in time
    c = np.corrcoef(e.T)
    assert np.abs(c - np.eye(12)).max() < 0.02
    lag1 = np.mean(e[1:, 0] * e[:-1, 0]) / np.var(e[:, 0])
    assert abs(lag1) < 0.02


def test_gap_reading_is_the_gap_under_the_sensor():
    res, _ = clean(1001)
    hs = np.random.default_rng(0).normal(0, 1e-4, (1001, 4))
    m = measure(res, hs, NoiseModel(seed=0))
    for k in range(1, 5):
        np.testing.assert_array_equal(m[f"g{k}_meas"], res[f"c{k}"] + hs[:, k - 1])
        np.testing.assert_array_equal(m[f"i{k}_meas"], res[f"i{k}"])


def test_accelerometer_bias_and_random_walk_drift():
    res, hs = clean()
    q, bias = 1e-3, (0.01, -0.02, 0.03, 0.0)
    m = measure(res, hs, NoiseModel(seed=3, acceleration_bias=bias, acceleration_drift=q))
    e = errors(m, res, hs)[:, 8:12]
    np.testing.assert_allclose(e[0], bias, atol=1e-15)                      # the drift starts at 0
    steps = np.diff(e, axis=0) / math.sqrt(1 / RATE)                        # increments ~ N(0, q^2 dt)
    np.testing.assert_allclose(steps.std(axis=0), q, rtol=0.02)
    assert np.abs(errors(m, res, hs)[:, :8]).max() == 0                     # gaps and currents untouched


def test_quantization_rounds_to_the_step():
    res, hs = clean(20_001)
    noisy = NoiseModel(seed=4, gap=2e-6, current=0.02)
    step = {"gap": 1e-6, "current": 5e-3}
    raw = measure(res, hs, noisy)
    q = measure(res, hs, NoiseModel(seed=4, gap=2e-6, current=0.02, quantization=step))
    for cols, s in ((slice(0, 4), 1e-6), (slice(4, 8), 5e-3)):
        k = q.y[:, cols] / s
        np.testing.assert_allclose(k, np.round(k), atol=1e-6)
        assert np.abs(q.y[:, cols] - raw.y[:, cols]).max() <= s / 2 * (1 + 1e-9)
    np.testing.assert_array_equal(q.y[:, 8:], raw.y[:, 8:])                 # no step for accelerations


def test_logging_rate_resamples_the_clean_signals():
    res, hs = clean(10_001)                                                 # 1 s at 10 kHz
    none = Logger("none")                                                   # point samples (maglevsim.logger)
    m = measure(res, hs, NoiseModel(seed=0, logging_rate=2_000.0, logger=none))
    assert m.t.size == 2001 and np.allclose(np.diff(m.t), 5e-4)
    np.testing.assert_allclose(m["i3_meas"], res["i3"][::5], rtol=0, atol=1e-15)
    odd = measure(res, hs, NoiseModel(seed=0, logging_rate=3_000.0, logger=none))   # between samples: linear
    np.testing.assert_allclose(odd["a1_meas"], np.interp(odd.t, res.t, res["a1"]), rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="logging_rate"):
        measure(res, hs, NoiseModel(seed=0, logging_rate=20_000.0))


def test_seeds_reproduce_and_channels_keep_their_noise():
    res, hs = clean(5001)
    a = measure(res, hs, NoiseModel(seed=9, gap=1e-6, current=0.01, acceleration=0.1))
    b = measure(res, hs, NoiseModel(seed=9, gap=1e-6, current=0.01, acceleration=0.1))
    c = measure(res, hs, NoiseModel(seed=10, gap=1e-6, current=0.01, acceleration=0.1))
    np.testing.assert_array_equal(a.y, b.y)
    assert np.abs(a.y - c.y).max() > 1e-7
    # more gap noise does not change the current or acceleration noise
    d = measure(res, hs, NoiseModel(seed=9, gap=5e-6, current=0.01, acceleration=0.1))
    np.testing.assert_array_equal(a.y[:, 4:], d.y[:, 4:])


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(seed=-1), "seed"),
    (dict(seed=0, gap=-1e-6), "gap"),
    (dict(seed=0, acceleration_bias=(1, 2)), "acceleration_bias"),
    (dict(seed=0, quantization={"voltage": 1.0}), "quantization.voltage"),
    (dict(seed=0, logging_rate=0.0), "logging_rate"),
])
def test_bad_noise_models(kwargs, fragment):
    with pytest.raises(InputError, match=fragment):
        NoiseModel(**kwargs)
