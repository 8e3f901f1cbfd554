"""The ISO 2631-1 Wk weighting against the standard's table, and MTVV / VDV against closed forms."""

import math

import numpy as np
import pytest

from maglevsim import simulate
from maglevsim.analysis import mtvv, running_rms, vdv, weighting_filter, weighting_response

# ISO 2631-1:1997, Table 3 (principal frequency weightings in one-third octaves), column Wk,
# factors x 1000, at the nominal one-third-octave frequencies 0.5 .. 80 Hz.
ISO_2631_TABLE3_WK = {
    0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531, 2.5: 631, 3.15: 804, 4.0: 967,
    5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902, 16.0: 768, 20.0: 636, 25.0: 513, 31.5: 405,
    40.0: 314, 50.0: 246, 63.0: 186, 80.0: 132,
}


def test_wk_filter_matches_iso_table():
    """The 8-state filter used in the sweep, evaluated by python-control, within one unit of the
    table's last digit (the table is printed to 3 digits; e.g. 16 Hz gives 0.7687 against 768)."""
    f = np.array(list(ISO_2631_TABLE3_WK))
    table = np.array(list(ISO_2631_TABLE3_WK.values())) / 1000.0
    H = np.ravel(weighting_filter().to_control()(2j * np.pi * f))
    assert np.max(np.abs(np.abs(H) - table)) < 0.001
    assert np.allclose(H, weighting_response(f), rtol=1e-12)


def test_wk_limits():
    """Band-limited: zero at DC and at infinity; the upward step is (f5/f6)^2 = 0.5 below it."""
    assert abs(weighting_response(np.array([0.0]))[0]) == 0.0
    assert abs(weighting_response(np.array([1e6]))[0]) < 1e-7
    # between the high-pass (0.4 Hz) and the step (2.37 Hz) the weight approaches (2.37/3.35)^2
    assert abs(weighting_response(np.array([1.2]))[0]) == pytest.approx((2.37 / 3.35) ** 2, rel=0.05)


def test_weighted_sine_in_the_time_domain():
    """A 4 Hz sine through the filter, simulated exactly: steady amplitude ratio = table's 0.967."""
    t = np.arange(0, 20, 1e-3)
    a = np.sin(2 * np.pi * 4.0 * t)
    res = simulate(weighting_filter(), t, a[:, None], hold="foh")
    tail = res["aw"][t > 15]
    assert np.max(np.abs(tail)) == pytest.approx(0.967, abs=0.001)


def test_running_rms_mtvv_and_vdv_of_a_sine():
    """Sine of amplitude A: running r.m.s. A / sqrt(2) once the window is full; VDV (3 T / 8)^(1/4) A."""
    A, T = 2.0, 6.0
    t = np.linspace(0, T, 600_001)
    a = A * np.sin(2 * np.pi * 5.0 * t)
    r = running_rms(t, a, tau=1.0)
    assert np.allclose(r[t >= 1.0], A / math.sqrt(2), rtol=1e-6)
    assert mtvv(t, a) == pytest.approx(A / math.sqrt(2), rel=1e-6)
    assert vdv(t, a) == pytest.approx((3 * T / 8) ** 0.25 * A, rel=1e-6)


def test_short_pulse_mtvv_is_its_energy_over_one_second():
    """A pulse shorter than the window: MTVV = sqrt(int a^2 dt / 1 s)."""
    t = np.linspace(0, 3, 300_001)
    a = np.where((t > 0.5) & (t < 0.7), 3.0, 0.0)
    assert mtvv(t, a) == pytest.approx(math.sqrt(9.0 * 0.2), rel=1e-4)
