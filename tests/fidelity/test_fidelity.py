"""Fidelity models: each checked against an independent reference.

References used: analytic results (the magnet's linearization, the discretization formulas, a
contact time predicted from the input alone, the static equilibrium by a direct root-find),
independent implementations (brute-force sampled and continuous loops in ``fidelity_reference.py``
with scipy's DOP853, scipy's ``lsim``, closed-loop eigenvalues, the
exact linear simulator) and convergence laws (sampling rate, jump height, sub-step: the order of
the compiled stepping measured).
"""

import functools
import math
import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.optimize
import scipy.signal

import maglevsim as ms
from maglevsim import InputError, ParameterError
from maglevsim.fidelity import (MODELS, ModelOptions, UnphysicalMagnetWarning, discrete_pd, discrete_plant,
                                magnet_law, simulate_model)
from maglevsim.system import series_names

from fidelity_reference import brute_force_continuous, brute_force_sampled, corner_matrix, nonlinear_force


@pytest.fixture(autouse=True)
def _quiet_magnet():
    # Table 1 with the default load has d < 0: the warning is tested on its own below
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnphysicalMagnetWarning)
        yield


def fit_slope(x, y):
    return np.polyfit(np.log(x), np.log(y), 1)[0]


# ----------------------------------------------------------------------------------------------
# the magnet
# ----------------------------------------------------------------------------------------------
def test_magnet_law_linearizes_to_table1(params):
    law = magnet_law(params, warn=False)
    # docs/model.md's numbers
    assert law.F_0 == pytest.approx(150 * 9.81 / 4)
    assert law.I_b == pytest.approx(7.71, abs=5e-3)
    assert law.gap_eq == pytest.approx(3.42e-3, abs=5e-6)
    # central differences of the force law at the operating point give eq. 2's constants
    dg, di = 1e-7, 1e-4
    assert (law.force(dg, 0) - law.force(-dg, 0)) / (2 * dg) == pytest.approx(params.K_z, rel=1e-6)
    assert (law.force(0, di) - law.force(0, -di)) / (2 * di) == pytest.approx(params.K_i, rel=1e-6)
    assert law.force(0.0, 0.0) == pytest.approx(law.F_0)
    f, fg, fi = law.partials(np.array([0.3e-3]), np.array([1.2]))
    assert fg[0] == pytest.approx((law.force(0.3e-3 + dg, 1.2) - law.force(0.3e-3 - dg, 1.2)) / (2 * dg), rel=1e-6)
    assert fi[0] == pytest.approx((law.force(0.3e-3, 1.2 + di) - law.force(0.3e-3, 1.2 - di)) / (2 * di), rel=1e-6)
    # another load keeps K_z and K_i
    heavy = magnet_law(params, 500.0, warn=False)
    assert heavy.K_z == pytest.approx(params.K_z) and heavy.K_i == pytest.approx(params.K_i)


def test_magnet_plausibility_warnings(params):
    with pytest.warns(UnphysicalMagnetWarning, match="singular at a physical gap of 0.578 mm"):
        magnet_law(params)                                   # Table 1: d = -0.578 mm
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnphysicalMagnetWarning)
        law = magnet_law(params, 450.0)                      # d = +0.19 mm: plausible, silent
    assert 0 < law.d < 10 * params.c_0
    with pytest.warns(UnphysicalMagnetWarning, match="implausibly long"):
        magnet_law(params, 5000.0)                           # d = 42.5 mm > 10 c_0
    with pytest.raises(ParameterError, match="static_load"):
        magnet_law(params, -1.0)


# ----------------------------------------------------------------------------------------------
# options
# ----------------------------------------------------------------------------------------------
def test_options_from_mapping_with_units():
    opt = ModelOptions.from_mapping({"sample_rate": "1.82 kHz", "current_limit": "5 A", "slew_limit": "2e4 A/s",
                                     "contact_gap": "0.5 mm", "on_contact": "continue", "static_load": "0.4 kN",
                                     "max_step": "off"})
    assert opt.sample_rate == pytest.approx(1820.0) and opt.current_limit == 5.0 and opt.slew_limit == 2e4
    assert opt.contact_gap == pytest.approx(5e-4) and opt.static_load == pytest.approx(400.0)
    assert opt.max_step is None and opt.on_contact == "continue"
    with pytest.raises(ParameterError, match="sample_rate.*wrong dimension"):
        ModelOptions.from_mapping({"sample_rate": "3 mm"})
    with pytest.raises(ParameterError, match="colour: unknown model option"):
        ModelOptions.from_mapping({"colour": "red"})
    with pytest.raises(ParameterError, match="discretization: expected one of tustin"):
        ModelOptions(discretization="bilinear")
    with pytest.raises(ParameterError, match="contact_gap: expected less than the nominal gap"):
        simulate_model("linear", None, np.linspace(0, 0.01, 11), np.zeros((11, 4)), contact_gap=5e-3)
    with pytest.raises(InputError, match="model: expected one of linear"):
        simulate_model("exact", None, np.linspace(0, 0.01, 11), np.zeros((11, 4)))
    with pytest.raises(InputError, match=r"h: expected shape \(N, 4\)"):
        simulate_model("sampled", None, np.linspace(0, 0.01, 11), np.zeros((10, 4)))


# ----------------------------------------------------------------------------------------------
# the digital controller
# ----------------------------------------------------------------------------------------------
def G_pd(p, s):
    return p.K_p + p.K_D * s / (p.tau_D * s + 1)


@pytest.mark.parametrize("method, s_of_z", [
    ("tustin", lambda z, T: 2 / T * (z - 1) / (z + 1)),
    ("forward", lambda z, T: (z - 1) / T),
    ("backward", lambda z, T: (z - 1) / (z * T)),
])
def test_pd_discretizations_are_the_substitutions(params, method, s_of_z):
    pd = discrete_pd(params, 1820.0, method)
    f = np.array([1.0, 50.0, 300.0, 800.0])
    z = np.exp(2j * np.pi * f * pd.dt)
    assert np.allclose(pd.freqresp(f), G_pd(params, s_of_z(z, pd.dt)), rtol=1e-12)


def test_pd_zoh_and_matched(params):
    T = 1 / 1820.0
    pd = discrete_pd(params, 1820.0, "zoh")
    # zoh: the step response at the samples is the continuous one, K_p + K_D/tau_D exp(-t/tau_D)
    x, y = 0.0, []
    for _ in range(6):
        y.append(pd.c * x + pd.d)
        x = pd.a * x + pd.b
    k = np.arange(6)
    assert np.allclose(y, params.K_p + params.K_D / params.tau_D * np.exp(-k * T / params.tau_D), rtol=1e-12)
    m = discrete_pd(params, 1820.0, "matched")
    # pole and zero mapped by exp(sT), DC gain kept
    assert m.a == pytest.approx(math.exp(-T / params.tau_D))
    s_zero = -params.K_p / (params.K_p * params.tau_D + params.K_D)
    assert abs(m.freqresp(np.array([0.0]))[0] - params.K_p) < 1e-12
    zero = m.a - m.c * m.b / m.d                             # root of d (z - a) + c b
    assert zero == pytest.approx(math.exp(s_zero * T))


# ----------------------------------------------------------------------------------------------
# the sampled loop
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("fs", [1820.0, 1823.7])           # a simple ratio to the output rate, and not
def test_sampled_matches_brute_force(params, fs):
    t = np.arange(0, 0.03, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.002, 1.0) + ms.jump(t, 3, -0.5e-3, 0.006, 2.0)
    res = simulate_model("sampled", params, t, h, sample_rate=fs)
    C, I = brute_force_sampled(params, t, h, sample_rate=fs)
    assert np.max(np.abs(res.y[:, :4] - C)) < 1e-9 * np.max(np.abs(C))
    assert np.max(np.abs(res["i2"] - I[:, 1])) < 1e-9 * np.max(np.abs(I))
    assert res.outputs == ms.OUTPUTS and res.units["i2"] == "A" and res.model == "sampled"
    # the command is held: piecewise constant, changing tau_s after each sample
    u = res["u2"]
    changes = t[1:][np.abs(np.diff(u)) > 0]
    T = 1 / fs
    phase = (changes - params.tau_s) / T - np.floor((changes - params.tau_s) / T)
    assert np.all(phase < 1e-4 / T + 1e-9)                   # each change in the output step after t_k + tau_s


@pytest.mark.parametrize("model", ["sampled", "sampled-nonlinear"])
def test_sampled_long_record_settles_to_the_statics(params, model):
    """10 s after a jump the sampled loop rests where docs/model.md's statics put it (the body takes
    the least-squares fit, c = -W (W^T W)^-1 W^T h); an open-loop mode of the plant (+131/s) must
    not grow in the modal coordinates over the record."""
    t = np.arange(0, 10.0 + 1e-9, 1e-3)
    H = 0.1e-3
    h = ms.jump(t, 2, H, 0.5, 1.0)
    res = simulate_model(model, params, t, h, outputs=series_names("c"))
    assert np.all(np.isfinite(res.y))
    c_static = H * np.array([-0.25, -0.75, 0.25, -0.25])
    tol = 1e-9 * H if model == "sampled" else 2e-3 * H            # the magnet's square law moves it
    assert np.allclose(res.y[-1], c_static, rtol=0, atol=tol)


def test_sampled_separate_sensor_input_and_delay_longer_than_a_period(params):
    p = params.replace(tau_s=0.8e-3)                          # 1.46 sampling periods
    t = np.arange(0, 0.02, 1e-4)
    h = ms.jump(t, 1, 0.5e-3, 0.002, 1.0)
    hs = ms.jump(t, 1, 0.5e-3, 0.004, 1.0)
    res = simulate_model("sampled", p, t, h, hs)
    C, _ = brute_force_sampled(p, t, h, hs, sample_rate=1820.0)
    assert np.max(np.abs(res.y[:, :4] - C)) < 1e-9 * np.max(np.abs(C))


def test_sampled_converges_to_continuous(params):
    """As the rate rises and tau_s falls, the sampled loop tends to the paper's loop (first order)."""
    t = np.arange(0, 0.12, 1 / 32000)
    h = ms.jump(t, 2, 1e-3, 0.005, 1.0)
    rates = np.array([2000.0, 4000.0, 8000.0, 16000.0])
    errs = []
    for fs in rates:
        p = params.replace(tau_s=0.1e-3 * 2000 / fs)
        lin = simulate_model("linear", p, t, h, outputs=["c2", "i2"])
        smp = simulate_model("sampled", p, t, h, outputs=["c2", "i2"], sample_rate=fs)
        errs.append(np.max(np.abs(smp["c2"] - lin["c2"])) / np.max(np.abs(lin["c2"])))
    errs = np.array(errs)
    assert np.all(np.diff(errs) < 0)
    assert fit_slope(rates, errs) == pytest.approx(-1.0, abs=0.15)
    assert errs[-1] < 3e-3


def test_sampled_nonlinear_stepping_converges_to_brute_force(params):
    """The compiled stepping of the sampled loop with the nonlinear magnet against the brute force:
    small at the default sub-step, and second order as the sub-step shrinks (slope measured)."""
    t = np.arange(0, 0.03, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.002, 1.0)
    law = magnet_law(params, warn=False)
    C, _ = brute_force_sampled(params, t, h, sample_rate=1820.0, force=nonlinear_force(params, law.F_0))
    default = simulate_model("sampled-nonlinear", params, t, h)
    assert default.info["method"] == "exponential"
    assert np.max(np.abs(default.y[:, :4] - C)) < 1e-5 * np.max(np.abs(C))     # the reference: 1.7e-5
    steps = np.array([2.5e-5, 1.25e-5, 6.25e-6, 3.125e-6])
    errs = []
    for sub in steps:
        res = simulate_model("sampled-nonlinear", params, t, h, max_step=sub)
        errs.append(np.max(np.abs(res.y[:, :4] - C)) / np.max(np.abs(C)))
    assert np.all(np.diff(errs) < 0)
    assert fit_slope(steps, np.array(errs)) == pytest.approx(2.0, abs=0.3)


def test_sampled_reference_method_agrees(params):
    """The previous stepping (cached Van Loan exponentials) stays selectable, and the linear sampled
    loop is exact by both."""
    t = np.arange(0, 0.02, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.002, 1.0)
    fast = simulate_model("sampled", params, t, h, sample_rate=1823.7)
    ref = simulate_model("sampled", params, t, h, sample_rate=1823.7, method="reference")
    assert "matrix_exponentials" in ref.info and fast.info["method"] == "exponential"
    assert np.max(np.abs(fast.y - ref.y) / np.max(np.abs(ref.y), axis=0)) < 1e-9
    with pytest.raises(InputError, match="method: expected one of exponential, reference"):
        simulate_model("sampled", params, t, h, method="rk4")


def test_linear_loop_through_the_stepping_is_exact(params):
    """With a current limit never reached, the linear model runs through the compiled stepping of
    the continuous loop (remainder identically zero): it must give the exact solution."""
    t = np.arange(0, 0.05, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.005, 1.0)
    exact = ms.simulate(ms.closed_loop(params), t, h)
    res = simulate_model("linear", params, t, h, current_limit=1e6)
    assert res.info["method"] == "exponential"
    assert np.max(np.abs(res.y - exact.y) / np.max(np.abs(exact.y), axis=0)) < 1e-10


@functools.lru_cache(maxsize=None)
def _continuous_case(height):
    """A jump at corner 2 passing at 4 m/s (a 5 ms transition), 15 ms: the brute force's c, i, a."""
    p = ms.Parameters.paper()
    t = np.arange(0, 0.015, 1e-4)
    h = ms.jump(t, 2, height, 0.002, 4.0)
    law = magnet_law(p, warn=False)
    return t, h, brute_force_continuous(p, t, h, force=nonlinear_force(p, law.F_0), rtol=1e-10)


def _errors(res, refs):
    out = []
    for prefix, R in zip("cia", refs):
        cols = [res.outputs.index(f"{prefix}{k}") for k in range(1, 5)]
        out.append(np.max(np.abs(res.y[:, cols] - R)) / np.max(np.abs(R)))
    return np.array(out)


def test_nonlinear_stepping_converges_to_dop853(params):
    """The continuous loop with the nonlinear magnet against the independent DOP853 loop: the
    clearances, currents and accelerations converge at second order in the sub-step."""
    t, h, refs = _continuous_case(1e-3)
    steps = np.array([1e-4, 5e-5, 2.5e-5])
    errs = np.array([_errors(simulate_model("nonlinear", params, t, h, max_step=st), refs) for st in steps])
    for k in range(3):
        assert fit_slope(steps, errs[:, k]) == pytest.approx(2.0, abs=0.15)
    assert np.all(errs[-1] < 5e-6)


def test_nonlinear_small_jump_has_no_floor(params):
    """The linear part is exact and the error a fraction of the remainder's effect, so a jump 100
    times smaller is simulated at least 30 times more accurately relative to its signals (a
    tolerance set on the states' scales would give a floor instead)."""
    t, h_big, refs_big = _continuous_case(1e-3)
    _, h_small, refs_small = _continuous_case(1e-5)
    big = _errors(simulate_model("nonlinear", params, t, h_big), refs_big)
    small = _errors(simulate_model("nonlinear", params, t, h_small), refs_small)
    assert np.all(small < 1e-6)
    assert np.all(small < big / 30)


# ----------------------------------------------------------------------------------------------
# the plant at the sampling instants (its margins: test_analysis_sampled.py)
# ----------------------------------------------------------------------------------------------
def test_discrete_plant_pulse_response_brute_force(params):
    """A unit command at t_0 acts on [tau_s, T + tau_s): the samples of s, by solve_ivp."""
    fs = 1820.0
    G = discrete_plant(params, fs)
    T = 1 / fs
    plant = ms.fidelity.sampled_plant(params).select(series_names("u"), series_names("s"))

    def rhs(t, x, u):
        return plant.A @ x + plant.B @ u
    x = np.zeros(plant.n_states)
    cuts = [(0.0, params.tau_s, np.zeros(4)), (params.tau_s, T + params.tau_s, np.eye(4)[0])]
    cuts += [(T + params.tau_s + k * T, T + params.tau_s + (k + 1) * T, np.zeros(4)) for k in range(8)]
    samples = {}
    for a, b, u in cuts:
        ts = [k * T for k in range(12) if a <= k * T < b]
        sol = scipy.integrate.solve_ivp(rhs, (a, b), x, args=(u,), method="DOP853", rtol=1e-12, atol=1e-16,
                                        dense_output=True)
        for tk in ts:
            samples[round(tk / T)] = plant.C @ sol.sol(tk)
        x = sol.y[:, -1]
    xg = np.zeros(G.A.shape[0])
    for k in range(9):
        s_model = G.C @ xg
        assert np.allclose(s_model, samples[k], rtol=1e-8, atol=1e-10 * np.max(np.abs(samples[5]))), k
        xg = G.A @ xg + G.B @ (np.eye(4)[0] if k == 0 else np.zeros(4))


# ----------------------------------------------------------------------------------------------
# the nonlinear magnet
# ----------------------------------------------------------------------------------------------
def test_nonlinear_tends_to_linear_with_square_law(params):
    t = np.arange(0, 0.25, 2e-4)
    heights = np.array([0.05e-3, 0.1e-3, 0.2e-3, 0.4e-3])
    errs = []
    for H in heights:
        h = ms.jump(t, 2, H, 0.01, 0.2)
        lin = simulate_model("linear", params, t, h, outputs=series_names("c"))
        nl = simulate_model("nonlinear", params, t, h, outputs=series_names("c"))
        errs.append(np.max(np.abs(nl.y - lin.y)))
    errs = np.array(errs)
    assert fit_slope(heights, errs) == pytest.approx(2.0, abs=0.1)
    assert errs[0] / (0.05e-3) < 2e-3                        # a fraction of a percent of the jump


def test_radau_and_bdf_agree(params):
    """Two stiff integrators of scipy on the nonlinear loop, at the stated tolerances."""
    t = np.arange(0, 0.1, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.005, 1.0)
    radau = simulate_model("nonlinear", params, t, h, outputs=series_names("c"), method="reference")
    bdf = simulate_model("nonlinear", params, t, h, outputs=series_names("c"), solver="BDF", method="reference")
    assert radau.info["solver"] == "Radau" and bdf.info["solver"] == "BDF"
    assert np.max(np.abs(radau.y - bdf.y)) < 1e-6 * np.max(np.abs(radau.y))


def static_root(p, law, h):
    """Direct root-find of the force balance W^T (f(g, i) - F_0) = 0 with i = K_amp K_p K_sense g."""
    W = corner_matrix(p)
    force = nonlinear_force(p, law.F_0)

    def balance(q):
        g = -W @ q + h
        return W.T @ force(g, p.K_amp * p.K_p * p.K_sense * g)
    q = scipy.optimize.root(balance, np.linalg.lstsq(W, h, rcond=None)[0], tol=1e-14).x
    return -W @ q


@pytest.mark.parametrize("model", ["nonlinear", "sampled-nonlinear"])
def test_nonlinear_static_equilibrium(params, model):
    H = np.array([0.0, 1.5e-3, 0.0, -0.5e-3])
    t = np.arange(0, 0.6, 2e-4)
    h = np.zeros((t.size, 4))
    for k in range(4):
        h += ms.jump(t, k + 1, H[k], 0.002, 1.0)
    res = simulate_model(model, params, t, h, outputs=series_names("c"), max_step=5e-3)
    c_ref = static_root(params, magnet_law(params, warn=False), H)
    c_lin = -corner_matrix(params) @ np.linalg.lstsq(corner_matrix(params), H, rcond=None)[0]
    assert np.max(np.abs(c_ref - c_lin)) > 1e-5              # the nonlinearity shows
    assert np.allclose(res.y[-1], c_ref, rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------------------------
# contact and limits
# ----------------------------------------------------------------------------------------------
def foh_crossing(t, h, level):
    j = np.flatnonzero(h <= level)[0]
    return t[j - 1] + (level - h[j - 1]) / (h[j] - h[j - 1]) * (t[j] - t[j - 1])


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("contact_gap", [0.0, 1e-3])
def test_contact_time_from_a_rail_that_rises_fast(params, model, contact_gap):
    """A 5 mm rise of the rail under corner 1 in 0.2 ms: the body cannot move in that time, so
    contact is when the input alone brings c_0 + h to the threshold (to ~1e-8 s)."""
    t = np.arange(0, 0.003, 1e-4)
    h = ms.jump(t, 1, -5e-3, 0.001, 100.0)
    res = simulate_model(model, params, t, h, contact_gap=contact_gap)
    ev = res.events[-1]
    if model.endswith("nonlinear") and contact_gap == 0.0:
        assert ev.kind == "singularity"                      # Table 1's d < 0: the law blows up first
    else:
        assert ev.kind == "contact" and ev.gap == contact_gap
    assert ev.corner == 1 and res.stopped
    assert ev.time == pytest.approx(foh_crossing(t, h[:, 0], ev.gap - params.c_0), abs=2e-7)
    assert res.t[-1] < ev.time <= res.t[-1] + 1e-4          # the record ends before the contact


@pytest.mark.parametrize("model", ["linear", "sampled"])
def test_contact_time_in_a_dynamic_case_against_lsim(params, model):
    """The paper's jump lifts corners 1 and 4 toward the rail; with a landing clearance just under
    their smallest gap, contact comes during the transient. Reference: scipy's lsim on a 50x finer
    grid (linear model) or the brute force's solve_ivp events (sampled)."""
    t = np.arange(0, 0.08, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.005, 1.0)
    free = simulate_model(model, params, t, h, contact_gap=None)
    gap_min = params.c_0 + free["g1"].min()
    landing = gap_min + 0.02e-3
    res = simulate_model(model, params, t, h, contact_gap=landing)
    ev = res.events[0]
    if model == "linear":
        fine = np.arange(0, 0.08, 2e-6)
        loop = ms.closed_loop(params).select(outputs=["g1", "g4"])
        h_fine = np.column_stack([np.interp(fine, t, h[:, k]) for k in range(4)])    # the same input
        _, y, _ = scipy.signal.lsim((loop.A, loop.B, loop.C, loop.D), h_fine, fine)
        t_ref = min(foh_crossing(fine, params.c_0 + y[:, k], landing) for k in (0, 1))
    else:
        # the record up to the free run's smallest g1, and one output step more: g1 reaches the
        # landing clearance before it, and the brute force's first contact does not depend on
        # what comes later
        n = int(np.argmin(free["g1"])) + 2
        t_ref = brute_force_sampled(params, t[:n], h[:n], sample_rate=1820.0, contact_gap=landing)[2]
    assert ev.corner in (1, 4) and ev.kind == "contact"
    assert ev.time == pytest.approx(t_ref, abs=2e-7)
    assert res.stopped and res.t[-1] < ev.time


@pytest.mark.parametrize("model", ["linear", "sampled"])
def test_contact_continue_with_penalty(params, model):
    """The rail under corner 1 rises 4.5 mm in 1 ms: the magnet strikes it, the penalty contact
    throws it back and the loop recovers. The events bracket the samples where the gap is closed."""
    t = np.arange(0, 0.01, 1e-4)
    h = ms.jump(t, 1, -4.5e-3, 0.001, 20.0)
    res = simulate_model(model, params, t, h, contact_gap=0.0, on_contact="continue")
    assert not res.stopped and res.t[-1] == pytest.approx(t[-1])
    first, second = res.events[0], res.events[1]
    assert (first.kind, first.corner, second.kind, second.corner) == ("contact", 1, "release", 1)
    gap = params.c_0 + res["g1"]
    inside = (res.t > first.time) & (res.t < second.time)
    assert inside.sum() >= 2
    assert np.all(gap[inside] < 1e-12) and np.all(gap[~inside & (res.t < 0.005)] > -1e-12)


def test_contact_penalty_against_brute_force(params):
    """The same strike, the sampled loop against the brute force with the penalty spring of
    MODEL-independent code (undamped: contact_damping_ratio = 0)."""
    t = np.arange(0, 0.006, 1e-4)
    h = ms.jump(t, 1, -4.5e-3, 0.001, 20.0)
    k_c = 1e8

    def force(g, i):
        return params.K_z * g + params.K_i * i - k_c * np.maximum(0.0, -(params.c_0 + g))
    C, _ = brute_force_sampled(params, t, h, sample_rate=1820.0, force=force, rtol=1e-10)
    res = simulate_model("sampled", params, t, h, contact_gap=0.0, on_contact="continue", contact_stiffness=k_c,
                         contact_damping_ratio=0.0, max_step=1e-5)
    assert np.min(params.c_0 + C[:, 0] + h[:, 0]) < -1e-4          # it does strike
    assert np.max(np.abs(res.y[:, :4] - C)) < 1e-3 * np.max(np.abs(C))


@pytest.mark.parametrize("model", ["linear", "sampled", "nonlinear"])
def test_current_saturation_clips_at_the_limit(params, model):
    t = np.arange(0, 0.1, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.005, 1.0)
    free = simulate_model(model, params, t, h, outputs=series_names("i"), contact_gap=None)
    limit = 0.6 * np.max(np.abs(free.y))
    res = simulate_model(model, params, t, h, outputs=series_names("i"), contact_gap=None, current_limit=limit)
    assert np.max(np.abs(res.y)) <= limit * (1 + 1e-12)
    held = np.abs(res.y) >= limit * (1 - 1e-9)
    assert held.sum() > 20                                    # it stays at the limit for a while
    first = np.argmax(np.any(np.abs(free.y) > limit, axis=1))
    # up to then the run is the free one (to the stiff integrator's accuracy, ~3e-6 on currents)
    assert np.max(np.abs(res.y[:first] - free.y[:first])) < 2e-5 * limit


def test_slew_limit(params):
    t = np.arange(0, 0.05, 1e-4)
    h = ms.jump(t, 2, 1e-3, 0.005, 1.0)
    free = simulate_model("linear", params, t, h, outputs=["i2"], contact_gap=None)
    rate = np.max(np.abs(np.diff(free["i2"]))) / 1e-4
    res = simulate_model("linear", params, t, h, outputs=["i2"], contact_gap=None, slew_limit=0.5 * rate)
    slope = np.abs(np.diff(res["i2"])) / 1e-4
    assert np.max(slope) <= 0.5 * rate * (1 + 1e-4)
    assert np.sum(slope > 0.5 * rate * (1 - 1e-4)) > 10          # it rides the limit for a while


# ----------------------------------------------------------------------------------------------
# the models side by side
# ----------------------------------------------------------------------------------------------
def test_every_model_gives_the_same_channels(params):
    t = np.arange(0, 0.02, 1e-4)
    h = ms.jump(t, 2, 0.2e-3, 0.002, 1.0)
    ref = ms.simulate(ms.closed_loop(params), t, h)
    for model in MODELS:
        res = simulate_model(model, params, t, h)
        assert res.outputs == ms.OUTPUTS and res.units == ref.units and res.y.shape == ref.y.shape
        assert res.model == model and res.events == ()
        # small jump: every model is close to the paper's (within the sampling's and the magnet's effect)
        assert np.max(np.abs(res["c2"] - ref["c2"])) < 0.05 * np.max(np.abs(ref["c2"]))
    lin = simulate_model("linear", params, t, h)
    assert np.array_equal(lin.y, ref.y)
