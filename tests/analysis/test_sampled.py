"""The sampled-data loop in the analysis: its margins by the one engine, checked against
python-control, a brute-force dense evaluation on the unit circle, the closed loop's eigenvalues
and the continuous loop they converge to; and the stability verdict of ``analyze --model
sampled`` against the spectral radius of a one-period map integrated independently (DOP853)."""

import contextlib
import io
import json
import math
import warnings

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.signal

import maglevsim as ms
from maglevsim.analysis import (LOOPS, analyze, loop_margins, loop_transfer, sampled_closed_loop,
                                sampled_loop_transfer, sampled_margins)
from maglevsim.blocks import amplifier, body, pd_controller, sensor
from maglevsim.cli import main
from maglevsim.system import connect

from fidelity_reference import linear_force, rhs_factory
from undrawn import undrawn_figures


def fit_slope(x, y):
    return np.polyfit(np.log(x), np.log(y), 1)[0]


# ----------------------------------------------------------------------------------------------
# margins at the sampling instants
# ----------------------------------------------------------------------------------------------
def test_sampled_margins_match_python_control_and_eigenvalues(params):
    for loop in ("corner1", "heave"):
        L = sampled_loop_transfer(params, loop, 1820.0)
        m = loop_margins(L, loop=loop)
        Lc = L.to_control()
        # python-control interpolates a frequency grid ('frd' method): agreement to its accuracy
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            gm, pm, _, wpc, wgc, _ = control.stability_margins(Lc, returnall=True, method="frd")
        assert m.phase_margin_deg == pytest.approx(float(np.min(np.abs(pm))), abs=1e-3)
        assert m.gain_crossover_hz == pytest.approx(float(wgc[np.argmin(np.abs(pm))]) / (2 * np.pi), rel=1e-5)
        assert 10 ** (m.gain_margin_upper_db / 20) == pytest.approx(float(np.min(gm[np.asarray(gm) > 1])), rel=1e-5)
        z_c = np.exp(2j * np.pi * m.gain_crossover_hz * L.dt)
        assert abs(complex(np.ravel(Lc(z_c))[0])) == pytest.approx(1.0, abs=1e-12)    # refined
        # the gain margins are where the closed loop's poles leave the unit circle
        for db in (m.gain_margin_upper_db, m.gain_margin_lower_db):
            if db is None:
                continue
            g = 10 ** (db / 20)
            radius = [np.max(np.abs(np.linalg.eigvals(L.A - k * L.B @ L.C))) for k in (0.99 * g, 1.01 * g)]
            inside = [r < 1 for r in radius]
            assert inside[0] != inside[1], (loop, g, radius)
        assert np.max(np.abs(np.linalg.eigvals(L.A - L.B @ L.C))) < 1             # the loop itself is stable
        assert m.delay_margin_s == pytest.approx(math.radians(m.phase_margin_deg) / (2 * np.pi * m.gain_crossover_hz),
                                                 rel=1e-12)
    heave = sampled_margins(params, 1820.0, loop="heave")
    # DC: the critical gain is |K_z| / (K_p K_sense K_i), the stiffness the magnet must be given
    assert 10 ** (heave.gain_margin_lower_db / 20) == pytest.approx(1 / 4.05, rel=0.01)
    assert heave.phase_crossover_hz == 0.0 and heave.open_loop_unstable_poles == 1


def _modal_evaluation(L):
    """An independent evaluation of L(z): the sum of residues / (z - lambda) of the eigen-decomposition."""
    lam, V = np.linalg.eig(L.A)
    res = (L.C @ V)[0] * np.linalg.solve(V, L.B)[:, 0]

    def ev(f_hz):
        z = np.exp(2j * np.pi * np.asarray(f_hz) * L.dt)
        return (res[None, :] / (z[:, None] - lam[None, :])).sum(axis=1) + L.D[0, 0]
    return ev


def _crossings(f, values):
    """Linear interpolation of the sign changes of ``values`` on the grid ``f``."""
    i = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    t = values[i] / (values[i] - values[i + 1])
    return f[i] + t * (f[i + 1] - f[i])


@pytest.mark.parametrize("loop", ["corner1", "heave", "roll"])
def test_sampled_margins_against_dense_unit_circle(params, loop):
    """Every crossing of L(exp(j 2 pi f T)) on a 2-million-point grid from 1 mHz to Nyquist."""
    fs = 1820.0
    L = sampled_loop_transfer(params, loop, fs)
    m = sampled_margins(params, fs, loop=loop)
    ev = _modal_evaluation(L)
    f = np.concatenate([np.geomspace(1e-3, 10.0, 200_000, endpoint=False), np.linspace(10.0, fs / 2, 1_800_000)])
    Lf = np.concatenate([ev(chunk) for chunk in np.array_split(f, 20)])
    fg = _crossings(f, np.abs(Lf) - 1)
    assert len(m.gain_crossovers_hz) == fg.size == 1
    assert m.gain_crossover_hz == pytest.approx(fg[0], rel=1e-8)
    pm = 180 + np.degrees(np.angle(ev(fg)[0]))
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-7)
    assert m.delay_margin_s == pytest.approx(np.radians(pm) / (2 * np.pi * fg[0]), rel=1e-7)
    # phase crossovers inside (0, Nyquist): on the negative real axis; the critical gains
    fp = _crossings(f, Lf.imag)
    fp = fp[ev(fp).real < 0]
    inside = [x for x in m.phase_crossovers_hz if 0 < x < fs / 2]
    assert fp.size >= 1 and np.allclose(inside, fp, rtol=1e-8)
    k = -1 / ev(fp).real
    ends = [-1 / ev(np.array([x]))[0].real for x in (0.0, fs / 2) if ev(np.array([x]))[0].real < 0]
    k = np.concatenate([k, ends])
    assert m.gain_margin_upper_db == pytest.approx(20 * np.log10(k[k > 1].min()), rel=1e-7)
    below = k[k < 1]
    if below.size:
        assert m.gain_margin_lower_db == pytest.approx(20 * np.log10(below.max()), rel=1e-7)
    else:
        assert m.gain_margin_lower_db is None
    # the disk margin: the peak of |S - 1/2| on the grid, which the engine's refined peak may only exceed
    d = np.abs(1 - Lf) / (2 * np.abs(1 + Lf))
    assert m.disk_margin == pytest.approx(1 / d.max(), rel=1e-6) and m.disk_margin <= 1 / d.max() * (1 + 1e-12)


def continuous_loop_at_u1(p):
    """The paper's loop cut at corner 1's command (other corners closed), by connect()."""
    blocks = ([body(p)] + [amplifier(p, k) for k in range(1, 5)] + [sensor(p, k) for k in range(1, 5)]
              + [pd_controller(p, k) for k in range(2, 5)])
    pd1 = pd_controller(p, 1)
    pd1 = ms.LinearSystem(pd1.A, pd1.B, pd1.C, pd1.D, pd1.inputs, ("v1",), pd1.states)
    wiring = {f"hs{k}": "zero" for k in range(1, 5)}
    wiring.update({f"h{k}": "zero" for k in range(1, 5)})
    sys = connect(blocks + [pd1], ("zero", "u1"), ("v1",), wiring=wiring)
    sys = sys.select(["u1"], ["v1"])
    return control.ss(sys.A, sys.B, -sys.C, -sys.D)


RATES = np.array([1820.0, 8000.0, 40000.0, 200000.0])


def test_sampled_margins_converge_to_continuous(params):
    """The sampled loop's margins tend to the paper's loop's (python-control on its frequency
    response), the phase error falling as 1 / rate (the hold's T/2 delay)."""
    Lc = continuous_loop_at_u1(params)
    w = np.geomspace(1.0, 1e5, 20000)
    resp = control.frequency_response(Lc, w)
    gm_c, pm_c, *_ = control.stability_margins((resp.magnitude, np.degrees(resp.phase), w))
    margins = [sampled_margins(params, fs, loop="corner1") for fs in RATES]
    pm_err = np.array([pm_c - m.phase_margin_deg for m in margins])
    assert np.all(pm_err > 0) and np.all(np.diff(pm_err) < 0)
    assert fit_slope(RATES, pm_err) == pytest.approx(-1.0, abs=0.1)
    assert pm_err[-1] < 0.1                                  # deg
    assert 10 ** (margins[-1].gain_margin_upper_db / 20) == pytest.approx(gm_c, rel=0.01)
    assert pm_err[0] > 5                                     # at the rig's 1.82 kHz the hold costs > 5 deg


@pytest.mark.parametrize("loop", ["heave", "roll"])
def test_sampled_margins_converge_to_the_engines_continuous_ones(params, loop):
    """Every margin of the modal loops tends to the continuous loop's as the rate grows. To first
    order in T the hold is a delay T/2, which turns the phase and leaves the magnitude: the phase
    and delay margins and the upper gain margin (at a phase crossover) converge as 1 / rate, the
    gain crossover frequency as 1 / rate^2; the DC gain margin, where the hold and the delay do
    nothing, is equal at every rate."""
    cont = loop_margins(loop_transfer(params, loop), loop=loop)
    margins = [sampled_margins(params, fs, loop=loop) for fs in RATES]
    orders = {"phase_margin_deg": 1, "delay_margin_s": 1, "gain_margin_upper_db": 1, "gain_crossover_hz": 2}
    for key, order in orders.items():
        err = np.array([abs(getattr(m, key) - getattr(cont, key)) for m in margins])
        assert np.all(np.diff(err) < 0), (key, err)
        # the order on the asymptotic rates (at 1.82 kHz the roll's crossover has not reached it)
        assert fit_slope(RATES[1:], err[1:]) == pytest.approx(-order, abs=0.15), (key, err)
        assert err[-1] < 1e-2 * abs(getattr(cont, key)), (key, err)
    for m in margins:
        assert m.gain_margin_lower_db == pytest.approx(cont.gain_margin_lower_db, rel=1e-9)


# ----------------------------------------------------------------------------------------------
# the stability verdict of the sampled model
# ----------------------------------------------------------------------------------------------
def one_period_map(p, fs):
    """The sampled loop's transition over one period, integrated by DOP853 from each basis vector.

    State at a sampling instant (just before the sample): the natural plant states of
    ``fidelity_reference`` (18), the PD's (4, Tustin by scipy from its transfer function) and the
    command still held (4). Requires ``tau_s < 1 / fs``.
    """
    T = 1.0 / fs
    assert p.tau_s < T
    zero = np.zeros((2, 4))
    rhs, _ = rhs_factory(p, linear_force(p), np.array([0.0, T]), zero, zero)
    num, den = [p.K_p * p.tau_D + p.K_D, p.K_p], [p.tau_D, 1.0]
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss(num, den), T, method="bilinear")
    Ad, Bd, Cd, Dd = (float(np.squeeze(v)) for v in (Ad, Bd, Cd, Dd))
    n = 18 + 4 + 4
    M = np.empty((n, n))
    for j in range(n):
        state = np.eye(n)[j]
        x, xc, u_old = state[:18], state[18:22], state[22:]
        s = x[14:18]                                   # the filter output, sampled
        u_new = Cd * xc + Dd * s
        xc_next = Ad * xc + Bd * s
        for a, b, u in ((0.0, p.tau_s, u_old), (p.tau_s, T, u_new)):
            x = scipy.integrate.solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-14, args=(u,)).y[:, -1]
        M[:, j] = np.concatenate([x, xc_next, u_new])
    return M


@pytest.mark.parametrize("fs, stable", [(10.0, False), (1820.0, True)])
def test_sampled_verdict_is_the_spectral_radius(params, fs, stable):
    radius = np.max(np.abs(np.linalg.eigvals(one_period_map(params, fs))))
    assert (radius < 1) == stable
    assert np.max(np.abs(sampled_closed_loop(params, fs).poles())) == pytest.approx(radius, rel=1e-6)
    a = analyze(params, sweep=False, model="sampled", sample_rate=fs)
    assert a.stable == stable and a.linear_stable
    assert a.sampled_spectral_radius == pytest.approx(radius, rel=1e-6)
    if not stable:
        # no margins of an unstable loop (the engine would report a phase margin near -90 deg)
        assert a.sampled == () and a.margins == () and a.sweep == ()
        assert sampled_margins(params, fs).phase_margin_deg < -80
    else:
        assert [m.loop for m in a.sampled] == list(LOOPS) and len(a.margins) == len(LOOPS)


@pytest.fixture(scope="module")
def sampled_cli(tmp_path_factory):
    """``analyze --no-sweep --model sampled --sample-rate RATE``, run once per rate for the module's
    tests: ``run(rate)`` gives (exit code, output folder, what it printed). The report's figures are
    made but not drawn (tests/undrawn.py): these tests read the JSON, the HTML and the printout
    (tests/analysis/test_analyze.py checks the drawn figures)."""
    runs = {}

    def run(rate):
        if rate not in runs:
            out = tmp_path_factory.mktemp("sampled")
            printed = io.StringIO()
            with undrawn_figures(), contextlib.redirect_stdout(printed):
                code = main(["analyze", "--out", str(out), "--no-sweep", "--model", "sampled", "--sample-rate", rate])
            runs[rate] = code, out, printed.getvalue()
        return runs[rate]
    return run


@pytest.mark.parametrize("rate, code", [("10 Hz", 1), ("1.82 kHz", 0)])
def test_analyze_cli_sampled_verdict(sampled_cli, rate, code):
    got, out, printed = sampled_cli(rate)
    assert got == code
    data = json.loads((out / "analysis.json").read_text())
    assert data["model"] == "sampled" and data["stable"] is (code == 0)
    assert (data["sampled_spectral_radius"] < 1) is (code == 0)
    if code:
        assert printed.startswith("sampled closed loop UNSTABLE") and "Margins" not in printed
        assert data["margins"] == [] and data["sampled_margins"] == []
        assert "no stability margins are claimed" in (out / "report.html").read_text()
    else:
        assert printed.startswith("sampled closed loop STABLE")


@pytest.mark.slow
def test_analyze_with_the_sampled_model(sampled_cli):
    """`analyze --model sampled` reports the digital loop's margins at the sampling instants, the
    same record as a continuous loop's; they equal the library's, and approach the continuous
    loop's as the rate rises."""
    code, out, _ = sampled_cli("1.82 kHz")
    assert code == 0
    data = json.loads((out / "analysis.json").read_text())
    rows = {r["loop"]: r for r in data["sampled_margins"]}
    assert set(rows) == set(LOOPS)
    assert set(rows["corner1"]) == set(data["margins"][0]) | {"sample_rate_hz", "discretization"}
    ref = sampled_margins(None, 1820.0, "tustin", loop="corner1")
    assert rows["corner1"]["phase_margin_deg"] == pytest.approx(ref.phase_margin_deg, rel=1e-12)
    assert rows["corner1"]["delay_margin_s"] == pytest.approx(ref.delay_margin_s, rel=1e-12)
    assert rows["corner1"]["sample_rate_hz"] == 1820.0
    cont = {r["loop"]: r for r in data["margins"]}
    # the hold and the sampling cost phase: less margin than the continuous (Pade) loop
    assert rows["corner1"]["phase_margin_deg"] < cont["corner1"]["phase_margin_deg"]
    assert "sampling instants" in (out / "report.html").read_text()
