"""Each block against its analytic transfer function."""

import numpy as np
import pytest

from maglevsim.blocks import amplifier, anti_aliasing_filter, body, kinematics, pd_controller, sampling_delay, sensor


def test_kinematics_of_W(params):
    W = kinematics(params)
    # a pure heave moves every corner by the same amount
    assert np.allclose(W @ [1e-3, 0, 0], 1e-3)
    # positive roll lifts the left corners (1, 2) by w_v/2 * phi and lowers the right ones
    assert np.allclose(W @ [0, 0.01, 0], 0.01 * 0.1 * np.array([1, 1, -1, -1]))
    # positive pitch lifts the rear corners (2, 4)
    assert np.allclose(W @ [0, 0, 0.01], 0.01 * 0.25 * np.array([-1, 1, -1, 1]))
    # the twist pattern is orthogonal to every rigid-body motion
    assert np.allclose(np.array([1, -1, -1, 1]) @ W, 0)


def test_body_static_force_balance(params):
    """With the currents that hold it, the body's acceleration is M^-1 W^T f of eq. 6."""
    b = body(params)
    W = kinematics(params)
    q = np.array([1e-4, 2e-3, -1e-3])
    h = np.array([1e-4, -2e-4, 3e-4, 5e-5])
    i = np.array([0.3, -0.2, 0.5, 0.1])
    x = np.concatenate([q, np.zeros(3)])
    xdot = b.A @ x + b.B @ np.concatenate([h, i])
    f = params.K_z * (-W @ q + h) + params.K_i * i
    qdd = np.array([f.sum() / params.m, (W[:, 1] * f).sum() / params.I_xx, (W[:, 2] * f).sum() / params.I_yy])
    assert np.allclose(xdot[3:], qdd)
    y = b.C @ x + b.D @ np.concatenate([h, i])
    out = dict(zip(b.outputs, y))
    assert np.allclose([out[f"c{k}"] for k in range(1, 5)], -W @ q)
    assert np.allclose([out[f"g{k}"] for k in range(1, 5)], -W @ q + h)
    assert np.allclose([out[f"a{k}"] for k in range(1, 5)], W @ qdd)      # eq. 18


def test_body_open_loop_unstable(params):
    # eigenvalues +-sqrt(-K_z * sum of squared lever arms / inertia) for heave, roll, pitch
    p = np.sort(np.linalg.eigvals(body(params).A).real)
    k = -params.K_z
    rates = np.sqrt([4 * k / params.m, k * 4 * (params.w_v / 2) ** 2 / params.I_xx,
                     k * 4 * (params.l_v / 2) ** 2 / params.I_yy])
    assert np.allclose(p, np.sort(np.concatenate([rates, -rates])), rtol=1e-9)


def _tf(sys, f_hz):
    return sys.freqresp(np.atleast_1d(f_hz))[:, 0, 0]


def test_amplifier_dc_gain_and_corner(params):
    a = amplifier(params, 1)
    assert a.dcgain()[0, 0] == pytest.approx(params.K_amp)
    # at w = w_a the second-order low pass is K / (2 j zeta)
    assert _tf(a, params.f_amp)[0] == pytest.approx(params.K_amp / (2j * params.zeta_amp))
    w = 2 * np.pi * 321.0
    wa = params.w_amp
    expected = params.K_amp * wa**2 / ((1j * w) ** 2 + 2 * params.zeta_amp * wa * 1j * w + wa**2)
    assert _tf(a, 321.0)[0] == pytest.approx(expected)


def test_filter_dc_gain_and_corner(params):
    f = anti_aliasing_filter(params, 2)
    assert f.dcgain()[0, 0] == pytest.approx(params.K_sense)
    assert f.dcgain()[0, 1] == pytest.approx(params.K_sense)
    g = f.freqresp([params.f_af])[0, 0, 0]
    assert abs(g) == pytest.approx(params.K_sense / np.sqrt(2))
    assert np.angle(g) == pytest.approx(-np.pi / 4)


def test_delay_is_all_pass_with_linear_phase(params):
    d = sampling_delay(params, 3)
    f = np.logspace(0, 5, 60)
    g = d.freqresp(f)[:, 0, 0]
    assert np.allclose(np.abs(g), 1.0, atol=1e-12)
    w = 2 * np.pi * f
    low = w * params.tau_s < 0.5
    # 3rd-order Pade: phase error O((w tau)^7)
    assert np.allclose(np.unwrap(np.angle(g))[low], -w[low] * params.tau_s, atol=1e-5)
    assert d.dcgain()[0, 0] == pytest.approx(1.0)
    # the printed eq. 13 (24 tau s^2 for 24 tau^2 s^2) is far from all-pass at 1000 rad/s
    T, s = params.tau_s, 1000j
    literal = (24 * T * s**2 + 240) / (T**3 * s**3 + 12 * T**2 * s**2 + 60 * T * s + 120) - 1
    assert abs(literal) > 5


def test_pd_high_frequency_gain(params):
    c = pd_controller(params, 4)
    assert c.dcgain()[0, 0] == pytest.approx(params.K_p)
    g_hf = _tf(c, 1e7)[0]
    assert g_hf.real == pytest.approx(params.K_p + params.K_D / params.tau_D, rel=1e-6)
    w = 2 * np.pi * 100.0
    assert _tf(c, 100.0)[0] == pytest.approx(params.K_p + params.K_D * 1j * w / (params.tau_D * 1j * w + 1))


def test_sensor_is_filter_times_delay(params):
    s = sensor(params, 1)
    f = np.array([3.0, 90.0, 700.0, 4000.0])
    w = 2 * np.pi * f
    T = params.tau_s * 1j * w
    pade = (120 - 60 * T + 12 * T**2 - T**3) / (120 + 60 * T + 12 * T**2 + T**3)
    expected = params.K_sense * params.w_af / (1j * w + params.w_af) * pade
    assert np.allclose(s.freqresp(f)[:, 0, 0], expected, rtol=1e-10)
