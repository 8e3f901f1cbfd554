"""Speed sweep: the joint inputs, the linear contact-risk heights, and the sweep's numbers against
an independent run (one uniform record, scipy's lsim for the Wk filter from its definition)."""

import math

import numpy as np
import pandas as pd
import pytest
import scipy.signal

from maglevsim import InputError, closed_loop, simulate
from maglevsim.analysis import WK, mtvv, speed_sweep, write_sweep_csv
from maglevsim.inputs import joint_inputs


def test_joint_inputs_front_then_rear(params):
    v, H, lam = 2.0, 1e-3, 0.02
    t = np.arange(0, 0.5, 1e-4)
    h = joint_inputs(t, v, H, rails="left", start=0.1, length=lam, wheelbase=params.l_v)
    assert np.all(h[:, 2:] == 0)                           # the right rail has no joint
    front, rear = 0.1, 0.1 + params.l_v / v
    for k, t0 in ((0, front), (1, rear)):
        assert np.all(h[t < t0, k] == 0) and np.allclose(h[t > t0 + lam / v, k], H)
        mid = np.argmin(np.abs(t - (t0 + lam / (2 * v))))  # halfway through the cosine (eq. 19)
        assert h[mid, k] == pytest.approx(H / 2, rel=1e-9)
    both = joint_inputs(t, v, H, rails="both", start=0.1, length=lam, wheelbase=params.l_v)
    assert np.array_equal(both[:, 0], both[:, 2]) and np.array_equal(both[:, 1], both[:, 3])
    with pytest.raises(InputError, match="rails"):
        joint_inputs(t, v, H, rails="middle")


@pytest.fixture(scope="module")
def sweep5(params):
    return speed_sweep(params, [5.0], height=1e-3, margin=1e-3)


def test_largest_heights_put_the_gap_on_the_margin(params, sweep5):
    """The model is linear: a joint of the reported largest height just touches the clearance margin."""
    margin = 1e-3
    for pt in sweep5:
        case = (pt.case,)
        wid = speed_sweep(params, [5.0], height=pt.max_height_widening, margin=margin, cases=case)[0]
        nar = speed_sweep(params, [5.0], height=-pt.max_height_narrowing, margin=margin, cases=case)[0]
        assert wid.min_gap == pytest.approx(margin, rel=1e-9)
        assert nar.min_gap == pytest.approx(margin, rel=1e-9)
        assert pt.max_height == min(pt.max_height_widening, pt.max_height_narrowing)


def _wk_tf():
    """Wk as one transfer function, multiplied out from the four factors of the definition."""
    w = [2 * np.pi * f for f in (WK.f1, WK.f2, WK.f3, WK.f4, WK.f5, WK.f6)]
    r2 = math.sqrt(2)
    factors = [([1, 0, 0], [1, r2 * w[0], w[0] ** 2]),                       # high-pass
               ([w[1] ** 2], [1, r2 * w[1], w[1] ** 2]),                    # low-pass
               ([w[3] ** 2 / w[2], w[3] ** 2], [1, w[3] / WK.Q4, w[3] ** 2]),  # a-v transition
               ([1, w[4] / WK.Q5, w[4] ** 2], [1, w[5] / WK.Q6, w[5] ** 2])]   # upward step
    # (the upward step's factor (w5/w6)^2 cancels against the monic form's w6^2 / w5^2)
    num, den = np.array([1.0]), np.array([1.0])
    for b, a in factors:
        num, den = np.polymul(num, b), np.polymul(den, a)
    return scipy.signal.lti(num, den)


def test_sweep_against_an_independent_run(params, sweep5):
    """One uniform 8 s record at 0.1 ms; z'' = mean(a_k); Wk by scipy's lsim from the definition."""
    v = 5.0
    loop = closed_loop(params)
    t = np.arange(0, 8.0, 1e-4)
    for pt in sweep5:
        rails = "left" if pt.case == "one rail" else "both"
        res = simulate(loop, t, joint_inputs(t, v, 1e-3, rails=rails, wheelbase=params.l_v),
                       outputs=[f"g{k}" for k in range(1, 5)] + [f"a{k}" for k in range(1, 5)] + ["z"])
        g, a = res.y[:, :4], res.y[:, 4:8]
        assert pt.peak_gap_deviation == pytest.approx(np.abs(g).max(), rel=1e-6)
        assert pt.min_gap == pytest.approx(params.c_0 + g.min(), rel=1e-9)
        assert pt.peak_acceleration == pytest.approx(np.abs(a).max(), rel=1e-6)
        az = a.mean(axis=1)
        # z'' really is the mean of the corner accelerations: twice-differentiated heave
        zdd = np.gradient(np.gradient(res["z"], t), t)
        assert np.max(np.abs(zdd[100:-100] - az[100:-100])) < 2e-3 * np.abs(az).max()
        _, aw, _ = scipy.signal.lsim(_wk_tf(), az, t)
        assert pt.wk_mtvv == pytest.approx(mtvv(t, aw), rel=2e-3)


def test_fast_crossing_gap_takes_the_whole_joint(params):
    """At 100 m/s the body cannot follow during the 0.2 ms transition: the front gap opens by H."""
    pt = speed_sweep(params, [100.0], height=1e-3, cases=("one rail",))[0]
    assert pt.peak_gap_deviation == pytest.approx(1e-3, rel=0.01)
    assert pt.max_height_narrowing == pytest.approx(params.c_0 - 1e-3, rel=0.01)


def test_csv(tmp_path, sweep5):
    write_sweep_csv(sweep5, tmp_path / "s.csv")
    df = pd.read_csv(tmp_path / "s.csv")
    assert list(df["case"]) == ["one rail", "both rails"]
    assert df["speed_m_s"].tolist() == [5.0, 5.0]
    assert df["min_gap_m"].tolist() == pytest.approx([pt.min_gap for pt in sweep5], rel=1e-9)
    assert df["wk_mtvv_m_s2"].tolist() == pytest.approx([pt.wk_mtvv for pt in sweep5], rel=1e-9)


@pytest.mark.parametrize("kwargs, key", [({"speeds": [-1.0]}, "speeds"), ({"height": 0.0}, "height"),
                                         ({"margin": 5e-3}, "margin"), ({"cases": ("three rails",)}, "cases")])
def test_bad_settings(params, kwargs, key):
    settings = {"speeds": [5.0], **kwargs}
    with pytest.raises(InputError, match=key):
        speed_sweep(params, **settings)
