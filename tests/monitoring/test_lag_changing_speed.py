"""The front-to-rear lag's speed scale at a changing speed, against records whose answer is known:
the rails made from cosine steps at known positions, the vehicle's motion integrated exactly, the
logger a linear-phase decimation (scipy's ``resample_poly``), the tachometer a known scale off."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.ndimage
import scipy.signal

from maglevsim.inputs import cosine_steps
from maglevsim.monitoring.smoother.error_model import (_band_limited_at, _convolved, _smoothed_speed, _SpeedLines,
                                                     lag_speed_scale)
from maglevsim.records import Record

L_V = 0.5


def accelerating(seed: int, *, scale: float = 1.001, sigma: float = 0.0, kink: float = math.inf,
                 T: float = 9.0) -> tuple[Record, float]:
    """Gaps of one rail's two corners on joints every 2 to 4 m (0.1 to 0.5 mm, 20 mm transitions),
    the vehicle accelerating at 3 m/s^2 from 8 m/s (until ``kink`` [s], then steady), simulated at 20
    kHz and decimated to 2 kHz by a linear-phase filter; the tachometer reads ``v / scale`` plus white
    noise of ``sigma`` [m/s]. Returns the record and its last true distance [m]."""
    rng = np.random.default_rng(seed)
    fine, r = 20000.0, 10
    tf = np.arange(int(T * fine)) / fine
    v = 8.0 + 3.0 * np.minimum(tf, kink)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fine)])
    pos = np.cumsum(rng.uniform(2.0, 4.0, size=int(x[-1] / 2.0) + 2))
    heights = rng.uniform(1e-4, 5e-4, size=pos.size)
    corners = np.column_stack([cosine_steps(x + L_V, pos, heights, 0.02), cosine_steps(x, pos, heights, 0.02)])
    g = scipy.signal.resample_poly(corners, 1, r, axis=0)
    t = tf[::r]
    speed = v[::r] / scale + sigma * rng.standard_normal(t.size)
    return Record(t, {"g1": g[:, 0], "g2": g[:, 1]}, speed, 0.0, "synthetic"), float(x[-1])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lag_finds_the_scale_of_a_noise_free_accelerating_record(seed):
    """8 to 35 m/s over 9 s (190 m), the tachometer 0.1 % low and noise-free: the rear corner reads the
    front one's rail ``l_v`` later, so the scale is exact but for how the channels are read between
    their samples. Found to 1e-5 (a position error of 2 mm at the record's end); read by a straight
    line between samples on their mean step the same records are 0.6 to 1.5e-4 off."""
    rec, distance = accelerating(seed)
    scale, lag = lag_speed_scale(rec, L_V)
    assert abs(scale - 1.001) < 1e-5
    assert abs(scale - 1.001) * distance < 2e-3
    assert lag == pytest.approx(L_V / 1.001, abs=1e-5 * L_V)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lag_finds_the_scale_through_a_change_of_acceleration(seed):
    """The same records with the acceleration stopping at 6 s (3 m/s^2 to 0: a speed averaged over 1 s
    by a straight line is off there by ``3 * 1 / 8 = 0.375`` m/s, 1.4 % of 26 m/s) and the tachometer
    noise-free: still found to 1e-5."""
    rec, _ = accelerating(seed, kink=6.0)
    scale, _ = lag_speed_scale(rec, L_V)
    assert abs(scale - 1.001) < 1e-5


def test_speed_average_follows_a_change_of_acceleration():
    """A tachometer with 0.05 m/s of white noise at 2 kHz on a speed whose acceleration drops from 3
    m/s^2 to 0: the local line over 1 s is off at the kink by the analytic ``delta_a * smooth / 8``
    (the line through ``-delta_a |t| / 2`` over ``|t| <= smooth / 2``: its mean); the average used
    takes the line over 0.1 s there, off by at most ``delta_a * 0.1 / 8`` plus four of its noise's
    standard deviations at the ends (``2 sigma / sqrt(n)``, ``n`` its samples)."""
    rng = np.random.default_rng(7)
    dt, sigma, da = 5e-4, 0.05, 3.0
    t = np.arange(int(8.0 / dt)) * dt
    true = 8.0 + da * np.minimum(t, 4.0)
    speed = true + sigma * rng.standard_normal(t.size)
    at = int(round(4.0 / dt))
    long_only = _smoothed_speed(speed, dt, 1.0, 1.0)
    assert long_only[at] - true[at] == pytest.approx(-da * 1.0 / 8, rel=0.05)
    used = _smoothed_speed(speed, dt, 1.0, 0.1)
    n = int(round(0.1 / dt)) // 2 * 2 + 1
    bound = da * 0.1 / 8 + 4 * 2 * sigma / math.sqrt(n)
    assert np.max(np.abs(used - true)) < bound
    # away from the kink (and the record's ends) the 1 s line is kept: its noise, not the short one's
    far = (np.abs(t - 4.0) > 0.6) & (t > 0.6) & (t < t[-1] - 0.6)
    assert np.std(used[far] - true[far]) < 2 * sigma / math.sqrt(int(round(1.0 / dt)))


def test_speed_lines_of_runs_are_savgol_of_the_run():
    """The local lines of runs of a record from one convolution of the whole record
    (:class:`_SpeedLines`) are scipy's ``savgol_filter`` of each run alone to the last bit: runs
    longer than the 1 s line, shorter ones (the line as long as the run), at a kink of the
    acceleration (the 0.1 s line taken) and anywhere in the record."""
    rng = np.random.default_rng(11)
    dt = 5e-4
    t = np.arange(int(30.0 / dt)) * dt
    speed = 8.0 + 3.0 * np.minimum(t, 12.0) + 0.05 * rng.standard_normal(t.size)
    lines = _SpeedLines(speed, 1.0, 0.1)
    runs = [(0, 2001), (0, 9000), (23000, 1500), (5000, 24000), (t.size - 7000, 7000), (t.size - 300, 300)]
    runs += [(int(rng.integers(0, t.size - 30000)), int(rng.integers(2100, 30000))) for _ in range(6)]
    for lo, n in runs:
        x = speed[lo:lo + n]

        def savgol(w, x=x):
            return scipy.signal.savgol_filter(x, w, 1, mode="interp")
        expected = _smoothed_speed(x, dt, 1.0, 0.1, savgol)
        assert np.array_equal(lines.at(lo).smoothed(n, dt), expected), (lo, n)


def test_convolution_is_scipys_to_the_last_bit():
    """The speed lines' convolution (:func:`_convolved`) is ``scipy.ndimage.convolve1d`` with zeros
    beyond the ends, bit for bit: symmetric weights of 3 to 2001 taps (its own loop, the terms in
    scipy's order) on records shorter and longer than the weights, and uneven weights (scipy itself)."""
    rng = np.random.default_rng(5)
    for n in (7, 150, 4000, 50001):
        x = 20.0 + rng.standard_normal(n)
        for w in (3, 201, 2001):
            c = scipy.signal.savgol_coeffs(w, 1)
            assert np.array_equal(_convolved(x, c), scipy.ndimage.convolve1d(x, c, mode="constant")), (n, w)
        for c in (rng.standard_normal(9), rng.standard_normal(4)):
            assert np.array_equal(_convolved(x, c), scipy.ndimage.convolve1d(x, c, mode="constant")), (n, c.size)


def test_band_limited_reading_between_samples():
    """Sines up to 0.6 of the Nyquist frequency read at points between their samples (a track grid
    of a changing speed): the Lanczos kernel to 1e-3 of their amplitude, a straight line between
    samples 10 times worse at least; at the samples themselves, exact."""
    rng = np.random.default_rng(2)
    n = 4000
    idx = np.arange(n, dtype=float)
    freqs = rng.uniform(0.05, 0.3, size=6)            # cycles per sample (Nyquist 0.5)
    phases = rng.uniform(0, 2 * np.pi, size=6)

    def f(u):
        return np.sum(np.sin(2 * np.pi * freqs[:, None] * u[None, :] + phases[:, None]), axis=0) / 6

    X = np.cumsum(rng.uniform(0.5, 1.5, size=n))      # a non-uniform track position per sample
    u = rng.uniform(100, n - 100, size=2000)           # the points, as fractional sample indices
    grid = np.interp(u, idx, X)
    y = f(idx)
    err = np.max(np.abs(_band_limited_at(grid, X, y) - f(u)))
    err_line = np.max(np.abs(np.interp(grid, X, y) - f(u)))
    assert err < 1e-3
    assert err_line > 10 * err
    assert np.allclose(_band_limited_at(X[100:200], X, y), y[100:200], atol=1e-12)
