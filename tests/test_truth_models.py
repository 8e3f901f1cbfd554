"""Truth models: a vehicle off its magnets' design point, the models named in scenarios and campaigns.

References: the force law of docs/model.md solved by a root-finder and differentiated by finite
differences in the test (independent of ``operating_point``), and the PD loop's DC balance
``f(g, K_amp K_p K_sense g) = m g / 4`` solved the same way.
"""

import warnings

import numpy as np
import pytest
import scipy.optimize

import maglevsim as ms
from maglevsim.fidelity import operating_point, pd_equilibrium, simulate_model

G = 9.81
DESIGN = 150.0


def force(p, design_mass, g, i):
    """docs/model.md's law, written here from its definition: hardware from F_0 = m_design g / 4."""
    F0 = design_mass * G / 4
    I_b, gap = 2 * F0 / p.K_i, -2 * F0 / p.K_z
    return F0 * ((I_b + i) / I_b) ** 2 * (gap / (gap + g)) ** 2


@pytest.mark.parametrize("mass", [135.0, 150.0, 165.0, 180.0])
def test_operating_point_against_a_root_find_and_finite_differences(mass):
    p = ms.Parameters.paper().replace(m=mass)
    op = operating_point(p, DESIGN)
    L = mass * G / 4
    i_0 = scipy.optimize.brentq(lambda i: force(p, DESIGN, 0.0, i) - L, -5.0, 5.0, xtol=1e-14)
    assert op.current == pytest.approx(i_0, abs=1e-10)
    assert op.load == pytest.approx(L) and op.design_load == pytest.approx(DESIGN * G / 4)
    dg, di = 1e-8, 1e-5                 # central differences: errors O(d^2), far below the tolerances
    K_z = (force(p, DESIGN, dg, i_0) - force(p, DESIGN, -dg, i_0)) / (2 * dg)
    K_i = (force(p, DESIGN, 0.0, i_0 + di) - force(p, DESIGN, 0.0, i_0 - di)) / (2 * di)
    assert op.params.K_z == pytest.approx(K_z, rel=1e-7)
    assert op.params.K_i == pytest.approx(K_i, rel=1e-7)
    assert op.params.m == mass and op.params.K_p == p.K_p


def test_on_design_the_operating_point_is_the_paper_s():
    p = ms.Parameters.paper()
    op = operating_point(p)
    assert op.current == 0.0 and op.params is p
    assert pd_equilibrium(p) == (0.0, 0.0)


def test_operating_point_refuses_a_bad_design_mass():
    with pytest.raises(ms.ParameterError, match="design_mass"):
        operating_point(ms.Parameters.paper(), -1.0)


@pytest.mark.parametrize("model", ["nonlinear", "sampled-nonlinear"])
def test_a_ten_percent_heavier_vehicle_settles_where_the_pd_loop_balances_its_weight(model):
    p = ms.Parameters.paper().replace(m=1.1 * DESIGN)
    L = p.m * G / 4
    # the magnet alone: at the nominal gap the current i_0 carries the weight
    i_0 = operating_point(p, DESIGN).current
    assert force(p, DESIGN, 0.0, i_0) == pytest.approx(L, rel=1e-12)
    # the loop: no integrator, i = K_amp K_p K_sense g at DC, so it hangs at g* with f(g*, K_c g*) = L
    K_c = p.K_amp * p.K_p * p.K_sense
    g_star = scipy.optimize.brentq(lambda g: force(p, DESIGN, g, K_c * g) - L, 0.0, 1e-3, xtol=1e-16)
    assert pd_equilibrium(p, DESIGN) == pytest.approx((g_star, K_c * g_star), rel=1e-9)
    # the linear estimate (K_z + K_c K_i) g = L - F_0 is within 2 % of it: about 56 um for 10 %
    assert g_star == pytest.approx((L - DESIGN * G / 4) / (p.K_z + K_c * p.K_i), rel=0.02)
    t = np.arange(0.0, 0.6, 1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.fidelity.UnphysicalMagnetWarning)
        res = simulate_model(model, p, t, np.zeros((t.size, 4)), static_load=DESIGN * G / 4,
                             outputs=("g1", "g2", "g3", "g4", "i1", "i2", "i3", "i4"))
    y = res.y
    assert np.all(y[0, :4] == 0)                         # from rest at the nominal gap: it sags
    np.testing.assert_allclose(y[-1, :4], g_star, rtol=1e-5)
    np.testing.assert_allclose(y[-1, 4:], K_c * g_star, rtol=1e-5)
    # on design the same run stays at rest: the weight is the design load
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.fidelity.UnphysicalMagnetWarning)
        on = simulate_model(model, p, t, np.zeros((t.size, 4)), outputs=("g1",))
    assert np.max(np.abs(on.y)) < 1e-15
