"""frequency_response() and bode_plot() for any input-output pair, against python-control's
frequency_response, scipy.signal.freqresp / dfreqresp and an analytic first-order system."""

import control
import matplotlib.figure
import numpy as np
import pytest
import scipy.signal as sg

from maglevsim import Parameters, closed_loop
from maglevsim.analysis import frequency_grid, frequency_response, loop_transfer
from maglevsim.errors import InputError
from maglevsim.plots import bode_plot

F = np.array([0.01, 0.3, 1.0, 4.7, 12.0, 30.0, 110.0, 900.0])      # [Hz]


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(b).max()


def random_stable(rng, n, m, p):
    A = rng.normal(size=(n, n))
    A -= (np.linalg.eigvals(A).real.max() + 0.5) * np.eye(n)
    return A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))


def test_first_order_lag_is_one_over_j_w_plus_a():
    a = 2 * np.pi * 5.0                                              # corner at 5 Hz
    H = frequency_response(sg.lti([a], [1, a]), 0, 0, F)
    np.testing.assert_allclose(H, a / (2j * np.pi * F + a), rtol=1e-12)
    assert abs(abs(frequency_response(control.tf([a], [1, a]), 0, 0, 5.0)) - 2 ** -0.5) < 1e-12


@pytest.mark.parametrize("seed", [1, 2])
def test_every_pair_of_a_random_system_matches_python_control(seed):
    rng = np.random.default_rng(seed)
    A, B, C, D = random_stable(rng, 8, 2, 3)
    sys = control.ss(A, B, C, D, inputs=["a", "b"], outputs=["p", "q", "r"])
    ref = control.frequency_response(sys, 2 * np.pi * F, squeeze=False).complex      # (outputs, inputs, f)
    for i, name_in in enumerate(("a", "b")):
        for o, name_out in enumerate(("p", "q", "r")):
            assert rel(frequency_response(sys, name_in, name_out, F), ref[o, i]) < 1e-9
            assert rel(frequency_response(sg.StateSpace(A, B, C, D), i, o, F), ref[o, i]) < 1e-9
    _, H = sg.freqresp(sg.StateSpace(A, B[:, :1], C[1:2], D[1:2, :1]), w=2 * np.pi * F)
    assert rel(frequency_response(sys, "a", "q", F), H) < 1e-9


def test_pairs_of_the_34_state_loop_match_python_control():
    p = Parameters.paper()
    cl = closed_loop(p)
    sys = control.ss(cl.A, cl.B, cl.C, cl.D, inputs=list(cl.inputs), outputs=list(cl.outputs))
    ref = control.frequency_response(sys, 2 * np.pi * F, squeeze=False).complex
    for name_in, name_out in (("h1", "g1"), ("h2", "g4"), ("h3", "i3"), ("h4", "a1"), ("h1", "z")):
        expected = ref[cl.outputs.index(name_out), cl.inputs.index(name_in)]
        assert rel(frequency_response(cl, name_in, name_out, F), expected) < 1e-9
    L = loop_transfer(p, "corner1")
    Ls = control.ss(L.A, L.B, L.C, L.D)
    assert rel(frequency_response(L, 0, 0, F), control.frequency_response(Ls, 2 * np.pi * F).complex) < 1e-9


def test_a_discrete_system_is_evaluated_on_the_unit_circle():
    rng = np.random.default_rng(3)
    A, B, C, D = random_stable(rng, 5, 1, 2)
    dt = 1e-3
    sysd = control.c2d(control.ss(A, B, C, D), dt)
    f = np.array([0.1, 10.0, 100.0, 499.0])                         # below the Nyquist frequency, 500 Hz
    ref = control.frequency_response(sysd, 2 * np.pi * f, squeeze=False).complex
    assert rel(frequency_response(sysd, 0, 1, f), ref[1, 0]) < 1e-9
    assert rel(frequency_response(sysd, 0, 0, f), ref[0, 0]) < 1e-9
    # scipy evaluates a polynomial form (ss2tf): accurate for a low order, such as this resonance at 20 Hz
    z = np.exp(2j * np.pi * 20 * dt * np.array([1, -1]) - 0.05)
    num, den = [0.3, 0.1], np.real(np.poly(z))
    _, H = sg.dfreqresp(sg.dlti(num, den, dt=dt), w=2 * np.pi * f * dt)
    assert rel(frequency_response(sg.dlti(num, den, dt=dt), 0, 0, f), H) < 1e-9
    assert frequency_grid(sysd)[-1] == 0.5 / dt


def test_bode_plot_draws_the_response_in_hz_and_db():
    cl = closed_loop(Parameters.paper())
    sys = control.ss(cl.A, cl.B, cl.C, cl.D, inputs=list(cl.inputs), outputs=list(cl.outputs))
    fig = bode_plot(sys, "h2", "g2", F)
    assert isinstance(fig, matplotlib.figure.Figure)
    mag_ax, ph_ax = fig.axes
    assert mag_ax.get_xscale() == "log" and "Hz" in ph_ax.get_xlabel() and "dB" in mag_ax.get_ylabel()
    ref = control.frequency_response(sys, 2 * np.pi * F, squeeze=False).complex[cl.outputs.index("g2"), 1]
    x, y = mag_ax.lines[0].get_data()
    np.testing.assert_array_equal(x, F)
    np.testing.assert_allclose(y, 20 * np.log10(np.abs(ref)), rtol=0, atol=1e-8)
    _, phase = ph_ax.lines[0].get_data()
    np.testing.assert_allclose(np.cos(np.radians(phase)), np.cos(np.angle(ref)), atol=1e-8)
    default = bode_plot(cl, "h1", "g1")                              # the loop's own grid, and its units
    assert "m/m" in default.axes[0].get_ylabel() and default.axes[0].lines[0].get_xdata().size > 100


def test_unknown_channels_are_named():
    cl = closed_loop(Parameters.paper())
    with pytest.raises(InputError, match=r"input 'h5': not an input of this system; expected one of h1, h2, h3, h4"):
        frequency_response(cl, "h5", "g1", F)
    with pytest.raises(InputError, match=r"output: index 99 out of range"):
        frequency_response(cl, "h1", 99, F)
