"""The contact envelope of the nonlinear digital vehicle, checked against an independent brute force.

The reference below is written here from docs/model.md and the paper's equations, in natural units,
with none of the package's blocks, realizations, stepping or contact watch: states
``[q (3), q' (3), i (4), i'/w_a (4), sf (4)]``, the force law
``F_0 ((I_b + i)/I_b)^2 (G / (G + g))^2`` with ``I_b = 2 F_0 / K_i``, ``G = -2 F_0 / K_z``, the joint's
cosine step (eq. 19) evaluated exactly inside the right-hand side, the PD (eq. 17) discretized by
scipy's ``cont2discrete`` (bilinear), sampled every ``1 / f_s`` and held from ``t_k + tau_s`` (an
exact delay), integrated by scipy's DOP853 at rtol 1e-10 between those events; the margin is found by
solve_ivp's event location.
"""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

from maglevsim.analysis import (SWEEP_CASES, contact_envelope, envelope_options, speed_sweep)
from maglevsim.analysis.envelope import joint_window
from maglevsim.errors import InputError, MaglevError
from maglevsim.fidelity import simulate_model
from maglevsim.inputs import joint_inputs

pytestmark = pytest.mark.filterwarnings("ignore::maglevsim.fidelity.UnphysicalMagnetWarning")

FRONT = (1, 3)


def brute_force_joint(p, speed, height, rails, margin, t_end, *, sample_rate=1820.0, length=0.02, rtol=1e-10):
    """The nonlinear digital loop over a joint: (first time a physical gap reaches ``margin`` or None,
    that corner, the times, gaps (n, 4) and currents (n, 4) at the samples)."""
    a = 0.5 * p.w_v * np.array([1.0, 1.0, -1.0, -1.0])
    b = 0.5 * p.l_v * np.array([-1.0, 1.0, -1.0, 1.0])
    W = np.column_stack([np.ones(4), a, b])
    Minv = np.diag([1 / p.m, 1 / p.I_xx, 1 / p.I_yy])
    wa, wf = 2 * np.pi * p.f_amp, 2 * np.pi * p.f_af
    F_0 = p.m * 9.81 / 4
    I_b, G = 2 * F_0 / p.K_i, -2 * F_0 / p.K_z
    corners = {"left": (1, 2), "right": (3, 4), "both": (1, 2, 3, 4)}[rails]
    start = np.array([0.0 if k in FRONT else p.l_v / speed for k in range(1, 5)])
    on = np.array([k in corners for k in range(1, 5)], dtype=float)
    # the constant factors of the right-hand side, formed once (the same products, in the same order)
    minus_W, Minv_WT, step = -W, Minv @ W.T, on * 0.5 * height
    K_amp, two_zeta, K_sense = p.K_amp, 2 * p.zeta_amp, p.K_sense

    def rail(tt):
        s = np.minimum(np.maximum(speed * (tt - start) / length, 0.0), 1.0)
        return step * (1 - np.cos(np.pi * s))

    def rhs(tt, x, u):
        q, qd, i, r, sf = x[:3], x[3:6], x[6:10], x[10:14], x[14:18]
        g = minus_W @ q + rail(tt)
        f = F_0 * ((I_b + i) / I_b) ** 2 * (G / (G + g)) ** 2 - F_0
        return np.concatenate([qd, Minv_WT @ f, wa * r, wa * (K_amp * u - i - two_zeta * r), wf * (K_sense * g - sf)])

    def gap(tt, x, k):
        return p.c_0 + (minus_W @ x[:3])[k] + rail(tt)[k] - margin

    events = []
    for k in range(4):
        ev = (lambda tt, x, u, k=k: gap(tt, x, k))
        ev.terminal, ev.direction = True, -1
        events.append(ev)
    T = 1.0 / sample_rate
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(
        scipy.signal.tf2ss([p.K_p * p.tau_D + p.K_D, p.K_p], [p.tau_D, 1.0]), T, method="bilinear")
    Ad, Bd, Cd, Dd = (float(np.squeeze(m)) for m in (Ad, Bd, Cd, Dd))
    x, xc, u, pending = np.zeros(18), np.zeros(4), np.zeros(4), []
    times, gaps, currents = [], [], []
    k = 0
    tt = 0.0
    while tt < t_end:
        t_k = k * T
        s = x[14:18]                           # the sample at t_k (the filter's output)
        pending.append((t_k + p.tau_s, Cd * xc + Dd * s))
        xc = Ad * xc + Bd * s
        times.append(tt)
        gaps.append(p.c_0 - W @ x[:3] + rail(tt))
        currents.append(x[6:10].copy())
        cuts = sorted({t_k + T} | {tc for tc, _ in pending if t_k < tc < t_k + T})
        for t_next in cuts:
            while pending and pending[0][0] <= tt + 1e-15:
                u = pending.pop(0)[1]
            sol = scipy.integrate.solve_ivp(rhs, (tt, t_next), x, method="DOP853", rtol=rtol, atol=1e-13,
                                            args=(u,), events=events)
            x, tt = sol.y[:, -1], sol.t[-1]
            hits = [(te[0], j + 1) for j, te in enumerate(sol.t_events) if len(te)]
            if hits:
                t_hit, corner = min(hits)
                return t_hit, corner, np.array(times), np.array(gaps), np.array(currents)
        k += 1
    return None, None, np.array(times), np.array(gaps), np.array(currents)


@pytest.fixture(scope="module")
def env30(params):
    """The envelope at 30 m/s, both rails, with its linear sweep."""
    lin = speed_sweep(params, [30.0], cases=("both rails",))
    return contact_envelope(params, [30.0], cases=("both rails",), linear=lin)


def test_the_issue_case_is_unsafe(params, env30):
    """1 mm narrowing on both rails at 30 m/s: the linear model allows 3 mm, the vehicle not 1 mm."""
    pt = env30.point("both rails", "narrowing", 30.0)
    assert pt.linear == pytest.approx(3e-3, rel=0.01)
    assert pt.height < pt.first_unsafe <= 1e-3
    assert pt.first_unsafe <= pt.height * (1 + env30.rtol)
    assert pt.linear_rejected and pt.ratio > 3
    f = pt.failure
    assert f.mechanism == "current past -I_b" and f.end == "singularity"
    # the failing corner's current is below -I_b before its gap reaches the margin
    j = np.flatnonzero(f.gap <= env30.margin)[0]
    assert f.current[:j].min() < -env30.I_b
    # and the package's own 1 mm run stops at the force law's singularity
    t = joint_window(params, 30.0, 0.02, env30.settle)
    res = simulate_model("sampled-nonlinear", params, t, joint_inputs(t, 30.0, -1e-3, rails="both"))
    assert res.stopped and res.events[-1].kind == "singularity"


@pytest.mark.slow
@pytest.mark.parametrize("case, direction, speed", [("both rails", "narrowing", 30.0),
                                                    ("one rail", "widening", 5.0)])
def test_envelope_against_the_brute_force(params, case, direction, speed):
    """Just below the envelope the brute force stays above the margin; just above it reaches it."""
    env = contact_envelope(params, [speed], cases=(case,), linear=speed_sweep(params, [speed], cases=(case,)))
    pt = env.point(case, direction, speed)
    sign = -1.0 if direction == "narrowing" else 1.0
    t_end = joint_window(params, speed, 0.02, env.settle)[-1]
    rails = SWEEP_CASES[case]
    below = brute_force_joint(params, speed, sign * pt.height * 0.98, rails, env.margin, t_end)
    above = brute_force_joint(params, speed, sign * pt.first_unsafe * 1.02, rails, env.margin, t_end)
    assert below[0] is None
    assert above[0] is not None and above[1] == pt.failure.corner
    # the package at the same height reaches the margin at the same time, at the same corner
    t = joint_window(params, speed, 0.02, env.settle)
    h = joint_inputs(t, speed, sign * pt.first_unsafe * 1.02, rails=rails)
    res = simulate_model("sampled-nonlinear", params, t, h, contact_gap=env.margin)
    assert res.events[-1].corner == above[1]
    assert res.events[-1].time == pytest.approx(above[0], abs=1e-4)
    # the current of the failing corner has passed -I_b before the margin, as diagnosed
    _, _, times, _, currents = above
    assert currents[:, above[1] - 1].min() < -env.I_b


def test_brute_force_at_1_mm_reaches_the_margin(params):
    t_end = joint_window(params, 30.0, 0.02, 0.13)[-1]
    hit, corner, times, gaps, currents = brute_force_joint(params, 30.0, -1e-3, "both", 1e-3, t_end)
    assert hit is not None and hit < 0.05
    assert currents.min() < -2 * params.K_i ** -1 * params.m * 9.81 / 4       # past -I_b


def test_small_room_recovers_the_linear_digital_envelope(params):
    """As the room c_0 - margin (and so the envelope height) goes to zero, the nonlinear envelope
    tends to the linear digital one, the error shrinking in proportion to the room (first order),
    down to the bisection's tolerance."""
    rooms = (4e-4, 2e-4, 1e-4, 5e-5)
    errors = {"narrowing": [], "widening": []}
    for room in rooms:
        env = contact_envelope(params, [10.0], cases=("both rails",), margin=params.c_0 - room, rtol=1e-3)
        for direction, err in errors.items():
            pt = env.point("both rails", direction, 10.0)
            err.append(abs(pt.height / pt.digital_linear - 1))
    for err in errors.values():
        assert all(b < a for a, b in zip(err, err[1:]))
    wid = errors["widening"]
    assert all(1.5 < a / b < 2.5 for a, b in zip(wid, wid[1:]))             # halves with the room
    assert errors["narrowing"][-1] < 2e-3 and wid[-1] < 0.07


def test_gap_per_unit_height_converges_to_the_linear_model(params):
    """g / H of the nonlinear digital vehicle tends to the linear digital one's as H -> 0 (first
    order), and that one to the linear model's as the sample rate grows."""
    v, t = 10.0, joint_window(params, 10.0, 0.02, 0.13)
    unit = joint_inputs(t, v, 1.0, rails="both")
    ref = simulate_model("sampled", params, t, unit * 1e-3, outputs=("g1",)).y[:, 0] / 1e-3
    diffs = []
    for H in (1e-4, 5e-5, 2.5e-5):
        g = simulate_model("sampled-nonlinear", params, t, unit * -H, outputs=("g1",)).y[:, 0] / -H
        diffs.append(np.abs(g - ref).max() / np.abs(ref).max())
    assert diffs[0] / diffs[1] == pytest.approx(2.0, rel=0.1) and diffs[1] / diffs[2] == pytest.approx(2.0, rel=0.1)
    assert diffs[2] < 0.015
    lin = simulate_model("linear", params, t, unit * 1e-3, outputs=("g1",)).y[:, 0] / 1e-3
    gaps = [np.abs(simulate_model("sampled", params, t, unit * 1e-3, outputs=("g1",), sample_rate=f).y[:, 0] / 1e-3
                   - lin).max() / np.abs(lin).max() for f in (1820.0, 7280.0, 29120.0)]
    assert gaps[0] / gaps[1] == pytest.approx(4.0, rel=0.2) and gaps[1] / gaps[2] == pytest.approx(4.0, rel=0.2)
    assert gaps[2] < 0.006


def test_a_longer_window_changes_nothing(params, env30):
    longer = contact_envelope(params, [30.0], cases=("both rails",), settle=8.0)
    for direction in ("narrowing", "widening"):
        a, b = env30.point("both rails", direction, 30.0), longer.point("both rails", direction, 30.0)
        assert a.height == b.height and a.first_unsafe == b.first_unsafe


def test_current_limit_moves_the_envelope(params, env30):
    """A limit below I_b keeps the current from passing -I_b: the narrowing envelope grows, and the
    failure is no longer the force law's reversal; a limit never reached changes nothing."""
    free = env30.point("both rails", "narrowing", 30.0)
    lim = contact_envelope(params, [30.0], cases=("both rails",), options=envelope_options(current_limit=5.0))
    pt = lim.point("both rails", "narrowing", 30.0)
    assert pt.height > 1.5 * free.height
    assert pt.without_limit == free.height                    # the comparison run is the free vehicle
    assert pt.failure.mechanism != "current past -I_b"
    assert np.abs(pt.failure.current).max() <= 5.0 * (1 + 1e-9)
    big = contact_envelope(params, [30.0], cases=("both rails",), options=envelope_options(current_limit=1000.0),
                           compare_limit=False)
    assert big.point("both rails", "narrowing", 30.0).height == free.height


def test_json_and_ratio(env30):
    data = env30.to_json()
    assert data["model"] == "sampled-nonlinear" and data["tolerance"] == 0.01 and len(data["points"]) == 2
    nar = next(d for d in data["points"] if d["joint"] == "narrowing")
    assert nar["ratio_linear_to_nonlinear"] == pytest.approx(nar["linear_max_height_m"] / nar["max_height_m"])
    assert nar["linear_not_to_be_used"] is True and nar["failure"]["mechanism"] == "current past -I_b"


@pytest.mark.parametrize("kwargs, key", [
    (dict(rtol=0.0), "rtol"), (dict(rtol=0.7), "rtol"), (dict(margin=5e-3), "margin"),
    (dict(speeds=[-1.0]), "speeds"), (dict(cap=0.0), "cap"), (dict(settle=0.0), "settle"),
    (dict(cases=("three rails",)), "cases"), (dict(margin="1 kg"), "margin"),
])
def test_bad_settings(params, kwargs, key):
    args = dict(speeds=[10.0])
    args.update(kwargs)
    with pytest.raises(InputError, match=key) as exc:
        contact_envelope(params, args.pop("speeds"), **args)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("kwargs, key", [
    (dict(current_limit=0.0), "current_limit"), (dict(current_limit="5 kg"), "current_limit"),
    (dict(slew_limit=-1.0), "slew_limit"), (dict(landing_clearance=-1e-3), "landing_clearance"),
    (dict(sample_rate=0.0), "sample_rate"), (dict(discretization="euler"), "discretization"),
])
def test_bad_options(kwargs, key):
    with pytest.raises(MaglevError, match=key) as exc:
        envelope_options(**kwargs)
    assert "\n" not in str(exc.value)


def test_cap_reported_as_a_bound(params):
    env = contact_envelope(params, [0.5], cases=("both rails",), cap=1e-3)
    pt = env.point("both rails", "narrowing", 0.5)
    assert pt.capped and pt.height == 1e-3 and math.isinf(pt.first_unsafe) and pt.failure is None
