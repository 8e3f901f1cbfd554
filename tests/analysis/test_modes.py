"""Closed-loop modes: poles against numpy's eigenvalues, and labels against the characteristic
polynomial of each corner pattern, written from the paper's transfer functions."""

import numpy as np
import pytest
import scipy.optimize
from numpy.polynomial import Polynomial as Poly

from maglevsim import Parameters, closed_loop
from maglevsim.analysis import modes
from maglevsim.blocks import amplifier, body, pd_controller, sensor
from maglevsim.blocks.sensor import pade3
from maglevsim.loop import OUTPUTS, balance
from maglevsim.system import connect


def _match(a, b):
    """Largest relative distance between two sets of poles, paired one to one."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.size == b.size
    cost = np.abs(a[:, None] - b[None, :]) / np.abs(b)[None, :]
    i, j = scipy.optimize.linear_sum_assignment(cost)
    return cost[i, j].max()


def _pattern_polynomials(p: Parameters, w0: float = 1e3) -> dict[str, np.ndarray]:
    """Roots of each pattern's characteristic polynomial, in s = w0 * sg (for conditioning).

    heave: (m s^2 + 4 K_z) D + 4 K_i N = 0, with G = N / D the amplifier (eq. 11), filter (12),
    Pade delay (13) and PD (17) in series; roll: (I_xx s^2 + w_v^2 K_z) D + w_v^2 K_i N; pitch
    with I_yy, l_v; twist: D = 0 (twist forces do not move the body, so nothing feeds back).
    """
    s = Poly([0.0, w0])
    wa, waf, T = p.w_amp, p.w_af, p.tau_s
    num, den = (np.asarray(c)[::-1] for c in pade3())
    Na, Da = Poly([p.K_amp * wa**2]), wa**2 + 2 * p.zeta_amp * wa * s + s**2
    Nf, Df = Poly([p.K_sense * waf]), waf + s
    Nd, Dd = Poly(num)(T * s), Poly(den)(T * s)
    Npd, Dpd = p.K_p + (p.K_p * p.tau_D + p.K_D) * s, 1 + p.tau_D * s
    N, D = Na * Nf * Nd * Npd, Da * Df * Dd * Dpd
    out = {}
    for name, inertia, arm2 in (("heave", p.m, 4.0), ("roll", p.I_xx, p.w_v**2), ("pitch", p.I_yy, p.l_v**2)):
        out[name] = w0 * ((inertia * s**2 + arm2 * p.K_z) * D + arm2 * p.K_i * N).roots()
    out["twist"] = w0 * D.roots()
    return out


@pytest.fixture(scope="module")
def found(loop):
    return modes(loop)


def test_poles_match_numpy_eigvals(found, loop):
    assert len(found) == loop.n_states == 34
    assert _match([m.pole for m in found], np.linalg.eigvals(loop.A)) < 1e-9


def test_patterns_match_their_characteristic_polynomials(found, params):
    """Each pattern's modes are the roots of that pattern's polynomial: 9 + 9 + 9 + 7 = 34."""
    roots = _pattern_polynomials(params)
    for name, want in roots.items():
        got = [m.pole for m in found if m.pattern == name]
        assert len(got) == len(want), name
        assert _match(got, want) < 1e-7, name
    twist = {m.group for m in found if m.pattern == "twist"}
    assert twist == {"amplifier", "filter", "delay", "controller"}


def test_body_modes_are_labelled_by_what_moves(found, params):
    body_modes = [m for m in found if m.group == "body"]
    assert {m.label for m in body_modes} == {"heave", "roll", "pitch"}
    assert all(m.label == m.pattern for m in body_modes)
    # the slowest pair is the heave mode; roll and pitch coincide with the plate inertias
    # (12 k / m for both, against 4 k / m for heave)
    assert found[0].label == found[1].label == "heave"
    roll = [m.pole for m in found if m.label == "roll"]
    pitch = [m.pole for m in found if m.label == "pitch"]
    assert _match(roll, pitch) < 1e-9
    # block poles are recognized: the twist filter mode is -w_af, the twist controller -1/tau_D
    by_label = {m.label: m for m in found}
    assert by_label["twist filter"].pole == pytest.approx(-params.w_af, rel=1e-9)
    assert by_label["twist controller"].pole == pytest.approx(-1 / params.tau_D, rel=1e-9)
    for m in found:
        assert sum(v for _, v in m.participation) == pytest.approx(1.0, abs=1e-9)
        assert m.freq_hz == pytest.approx(abs(m.pole) / (2 * np.pi))
        assert m.damping == pytest.approx(-m.pole.real / abs(m.pole))


def test_labels_do_not_depend_on_the_realization(found, loop, rng):
    """Rescale the states by random powers of two: same poles, same labels, same participation."""
    d = 2.0 ** rng.integers(-8, 9, loop.n_states)
    other = loop.similarity(np.diag(d))                 # carries state_scale * d
    again = modes(other)
    assert [m.label for m in again] == [m.label for m in found]
    for a, b in zip(again, found):
        assert dict(a.participation) == pytest.approx(dict(b.participation), abs=1e-6)


def test_unlike_corners_fall_back_to_eigenvectors(params):
    """One corner's amplifier differs: no pattern decomposition; labels come from the eigenvectors."""
    p3 = params.replace(f_amp=1300.0)
    blocks = ([body(params)] + [amplifier(p3 if k == 3 else params, k) for k in range(1, 5)]
              + [sensor(params, k) for k in range(1, 5)] + [pd_controller(params, k) for k in range(1, 5)])
    raw = connect(blocks, ("h1", "h2", "h3", "h4"), OUTPUTS, wiring={f"hs{k}": f"h{k}" for k in range(1, 5)})
    sys, _ = balance(raw)
    got = modes(sys)
    assert _match([m.pole for m in got], np.linalg.eigvals(sys.A)) < 1e-9
    assert got[0].label == "heave" and got[0].group == "body"
    labels = {m.label for m in got}
    assert "mixed amplifier" in labels or "twist amplifier" in labels


def test_unstable_design_has_its_unstable_modes(params):
    p = params.replace(K_p=1.5)             # K_p K_sense K_i < |K_z|: too little stiffness
    cl = closed_loop(p, on_unstable="ignore")
    got = modes(p)
    bad = [m for m in got if not m.stable]
    assert len(bad) == int(np.sum(np.linalg.eigvals(cl.A).real >= 0)) > 0
    assert all(m.damping < 0 for m in bad)
    assert {m.pattern for m in bad} <= {"heave", "roll", "pitch"}
