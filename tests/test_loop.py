"""The closed loop: statics of docs/model.md, stability and the loop sign, conditioning, and an
independent assembly with python-control's interconnect."""

import control
import numpy as np
import pytest

from maglevsim import OUTPUTS, StabilityError, closed_loop, plant
from maglevsim.blocks import kinematics



def test_names_and_units(loop):
    assert loop.inputs == ("h1", "h2", "h3", "h4")
    assert loop.outputs == OUTPUTS
    assert OUTPUTS[:4] == ("c1", "c2", "c3", "c4") and OUTPUTS[-3:] == ("z", "phi", "theta")
    assert loop.units["c1"] == "m" and loop.units["i3"] == "A" and loop.units["s2"] == "V"
    assert loop.units["a4"] == "m/s^2" and loop.units["phi"] == "rad"
    assert loop.n_states == 34


def test_static_response_least_squares(loop, params):
    """A constant jump settles at the least-squares body fit q = (W^T W)^-1 W^T h (docs/model.md)."""
    G = loop.dcgain()
    W = kinematics(params)
    col = {name: G[loop.outputs.index(name)] for name in loop.outputs}
    c = np.array([col[f"c{k}"] for k in range(1, 5)])
    g = np.array([col[f"g{k}"] for k in range(1, 5)])
    i = np.array([col[f"i{k}"] for k in range(1, 5)])
    P = np.linalg.solve(W.T @ W, W.T)              # least-squares fit of the corner jumps
    assert np.allclose(c, -W @ P, atol=1e-9)
    assert np.allclose(g, np.eye(4) - W @ P, atol=1e-9)
    # unit jump at corner 2
    assert np.allclose(c[:, 1], [-0.25, -0.75, 0.25, -0.25], atol=1e-9)
    assert np.allclose(g[:, 1], [-0.25, 0.25, 0.25, -0.25], atol=1e-9)
    # steady currents K_amp K_p K_sense g: about 2.28 A per mm
    assert np.allclose(i, params.K_amp * params.K_p * params.K_sense * g, rtol=1e-9, atol=1e-6)
    assert abs(i[1, 1]) * 1e-3 == pytest.approx(2.28, abs=0.005)
    # the body takes the fit: z = mean of the jumps
    assert col["z"] == pytest.approx([0.25] * 4)


def test_stable_with_table1_and_unstable_with_literal_sign(loop, params):
    assert loop.is_stable()
    with pytest.raises(StabilityError, match="unstable"):
        closed_loop(params, loop_sign="literal")
    with pytest.warns(RuntimeWarning, match="unstable"):
        lit = closed_loop(params, loop_sign="literal", on_unstable="warn")
    assert np.max(lit.poles().real) > 0


def test_unstable_parameters_are_reported(params):
    with pytest.raises(StabilityError, match=r"pole\(s\) with Re >= 0"):
        closed_loop(params.replace(K_p=0.5))   # too little stiffness against K_z


def test_poles_match_eigvals_and_python_control(loop):
    p = np.sort_complex(loop.poles())
    assert np.allclose(p, np.sort_complex(np.linalg.eigvals(loop.A)))
    assert np.allclose(p, np.sort_complex(loop.to_control().poles()), rtol=1e-8)


def test_conditioning(loop):
    assert np.linalg.cond(loop.A) < 1e7


def test_to_control_carries_names(loop):
    ss = loop.to_control()
    assert [ss.input_labels[k] for k in range(4)] == list(loop.inputs)
    assert list(ss.output_labels) == list(loop.outputs)


def _independent_loop(p):
    """The same loop from transfer functions, joined with python-control's interconnect."""
    s = control.tf("s")
    W = kinematics(p)
    M = np.diag([p.m, p.I_xx, p.I_yy])
    Minv = np.linalg.inv(M)
    Kz, Ki = p.K_z, p.K_i
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ W.T @ W * Kz, np.zeros((3, 3))]])
    B = np.block([[np.zeros((3, 8))], [Minv @ W.T * Kz, Minv @ W.T * Ki]])
    C = np.vstack([-W @ np.eye(3, 6)])
    D = np.zeros((4, 8))
    veh = control.ss(A, B, C, D, inputs=[f"h{k}" for k in range(1, 5)] + [f"i{k}" for k in range(1, 5)],
                     outputs=[f"c{k}" for k in range(1, 5)], name="vehicle")
    wa, waf, T = 2 * np.pi * p.f_amp, 2 * np.pi * p.f_af, p.tau_s
    amp = control.tf2ss(p.K_amp * wa**2 / (s**2 + 2 * p.zeta_amp * wa * s + wa**2))
    af = control.tf(p.K_sense * waf, [1, waf])
    pade = control.tf([-T**3, 12 * T**2, -60 * T, 120], [T**3, 12 * T**2, 60 * T, 120])
    pd = control.tf2ss(p.K_p + p.K_D * s / (p.tau_D * s + 1))
    sysl = [veh]
    for k in range(1, 5):
        sysl.append(control.ss(amp, inputs=f"u{k}", outputs=f"i{k}", name=f"amp{k}"))
        sysl.append(control.summing_junction(inputs=[f"c{k}", f"h{k}"], output=f"e{k}", name=f"sum{k}"))
        sysl.append(control.ss(control.tf2ss(af * pade), inputs=f"e{k}", outputs=f"s{k}", name=f"sens{k}"))
        sysl.append(control.ss(pd, inputs=f"s{k}", outputs=f"u{k}", name=f"pd{k}"))
    return control.interconnect(sysl, inplist=[f"h{k}" for k in range(1, 5)],
                                outlist=[f"c{k}" for k in range(1, 5)] + [f"i{k}" for k in range(1, 5)])


def test_against_python_control_interconnect(loop, params):
    ref = _independent_loop(params)
    f = np.logspace(-1, 4, 40)
    ours = loop.select(outputs=[f"c{k}" for k in range(1, 5)] + [f"i{k}" for k in range(1, 5)]).freqresp(f)
    theirs = np.moveaxis(ref.frequency_response(2 * np.pi * f).complex, -1, 0)
    scale = np.max(np.abs(theirs), axis=0)
    assert np.max(np.abs(ours - theirs) / scale) < 1e-7


def test_plant_has_control_inputs(params):
    P = plant(params)
    assert P.inputs == ("h1", "h2", "h3", "h4", "u1", "u2", "u3", "u4")
    assert "s1" in P.outputs and "u1" not in P.outputs
    assert P.n_states == 30
    # open loop: the body's unstable heave pole
    assert np.max(P.poles().real) > 0


def test_separate_sensor_inputs(params):
    sep = closed_loop(params, separate_sensor_input=True)
    assert sep.inputs == ("h1", "h2", "h3", "h4", "hs1", "hs2", "hs3", "hs4")
    joint = closed_loop(params)
    # feeding the same signal to magnet and sensor gives the joint-input system
    G_sep = sep.dcgain()
    assert np.allclose(G_sep[:, :4] + G_sep[:, 4:], joint.dcgain(), atol=1e-9)
    # a sensor-only irregularity: force balance W^T ((K_z + K_i K) c + K_i K hs) = 0 with
    # K = K_amp K_p K_sense gives c = -K_i K / (K_z + K_i K) W (W^T W)^-1 W^T hs
    W = kinematics(params)
    K = params.K_i * params.K_amp * params.K_p * params.K_sense
    c_expected = -K / (params.K_z + K) * W @ np.linalg.solve(W.T @ W, W.T)
    c = np.array([G_sep[sep.outputs.index(f"c{k}"), 4:] for k in range(1, 5)])
    assert np.allclose(c, c_expected, atol=1e-9)
    # the magnet sees nothing, so its effective gap is its clearance
    g = np.array([G_sep[sep.outputs.index(f"g{k}"), 4:] for k in range(1, 5)])
    assert np.allclose(g, c, atol=1e-12)
