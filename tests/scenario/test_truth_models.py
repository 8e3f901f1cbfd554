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

# Table 1 with its own load has d < 0 (docs/model.md): the warning is expected and not the subject here
pytestmark = pytest.mark.filterwarnings("ignore::maglevsim.fidelity.UnphysicalMagnetWarning")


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


# -- scenarios -----------------------------------------------------------------------------------------
from pathlib import Path  # noqa: E402

import h5py  # noqa: E402

from maglevsim.campaign import campaign_from_text, read_table, run_campaign  # noqa: E402
from maglevsim.fidelity import MODELS, ModelOptions  # noqa: E402
from maglevsim.loop import closed_loop  # noqa: E402
from maglevsim.scenario import Scenario, run_scenario  # noqa: E402
from maglevsim.scenario.schema import KEYS, _MODEL_KINDS  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

FLAT = """
[vehicle]
m = "{m}"
design_mass = "150 kg"

[run]
duration = "0.4 s"
sample_rate = "10 kHz"
speed = "10 m/s"
start = "-1 m"

[[guideway.joint]]
rail = "left"
position = "0 m"
height = "0.3 mm"
"""


def test_the_schema_offers_every_model_and_option():
    assert _MODEL_KINDS == MODELS
    assert set(KEYS["model"]) - {"kind"} == set(ModelOptions.__dataclass_fields__) - {"static_load"}


def test_a_model_table_is_read_with_units_and_its_errors_name_the_key():
    sc = Scenario.from_text(FLAT.format(m="165 kg") + """
[model]
kind = "sampled-nonlinear"
sample_rate = "4 kHz"
discretization = "zoh"
current_limit = "12 A"
slew_limit = "off"
contact_gap = "0.5 mm"
on_contact = "continue"
""")
    assert sc.model == "sampled-nonlinear" and sc.design_mass == 150.0 and sc.params.m == 165.0
    o = sc.model_options
    assert (o.sample_rate, o.discretization, o.current_limit, o.slew_limit, o.contact_gap, o.on_contact) == (
        4000.0, "zoh", 12.0, None, 5e-4, "continue")
    assert o.static_load == pytest.approx(150.0 * G / 4)        # the hardware from the design mass
    bad = [("kind = \"quantum\"", "model.kind"), ("sample_rate = 1820", "model.sample_rate"),
           ("sample_rate = \"1.82 kg\"", "model.sample_rate"), ("sample_rate = \"-1 kHz\"", "model.sample_rate"),
           ("contact_gap = \"5 mm\"", "model.contact_gap"), ("discretization = \"euler\"", "model.discretization"),
           ("static_load = \"300 N\"", "model.static_load"), ("current_limit = \"-2 A\"", "model.current_limit")]
    for line, key in bad:
        with pytest.raises(ms.ScenarioError, match=f"^s.toml: {key}: ") as info:
            Scenario.from_text(FLAT.format(m="150 kg") + "[model]\n" + line + "\n", where="s.toml")
        assert "\n" not in str(info.value)
    with pytest.raises(ms.ScenarioError, match="^s.toml: vehicle.design_mass: "):
        Scenario.from_text(FLAT.format(m="150 kg").replace('design_mass = "150 kg"', 'design_mass = "0 kg"'), where="s.toml")
    with pytest.raises(ms.ScenarioError, match="^s.toml: vehicle.design_mass: "):
        Scenario.from_text(FLAT.format(m="150 kg").replace('design_mass = "150 kg"', 'design_mass = "150 m"'), where="s.toml")


def test_a_scenario_without_design_mass_is_on_design():
    sc = Scenario.from_text(FLAT.format(m="165 kg").replace('design_mass = "150 kg"\n', ""))
    assert sc.design_mass == 165.0 and sc.model == "linear" and sc.model_options is None


def test_run_scenario_simulates_the_scenario_s_model_and_the_option_overrides_it():
    text = FLAT.format(m="165 kg") + '[model]\nkind = "nonlinear"\n'
    sc = Scenario.from_text(text)
    run = run_scenario(sc)
    inp = sc.inputs()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.fidelity.UnphysicalMagnetWarning)
        direct = simulate_model("nonlinear", sc.params, inp.t, inp.h, static_load=DESIGN * G / 4, initial="steady")
    assert run.result.model == "nonlinear"
    np.testing.assert_array_equal(run.result.y, direct.y)
    # before the joint it hangs where the PD loop carries 165 kg on 150 kg magnets
    assert run.result["g1"][0] == pytest.approx(pd_equilibrium(sc.params, DESIGN)[0], rel=1e-9)
    # model= overrides the kind, from rest (the documented behaviour of run --model)
    assert run_scenario(sc, model="sampled").result.model == "sampled"


def test_the_linear_truth_of_an_off_design_vehicle_is_the_loop_at_its_moved_operating_point():
    sc = Scenario.from_text(FLAT.format(m="165 kg"))
    run = run_scenario(sc)
    op = operating_point(sc.params, DESIGN)
    ref = ms.simulate(closed_loop(op.params), sc.time(), sc.inputs().h, hold="foh")
    np.testing.assert_allclose(run.result["c2"], ref["c2"], rtol=0, atol=1e-15)
    on = run_scenario(Scenario.from_text(FLAT.format(m="150 kg"))).result
    # the heavier vehicle is stiffer to the rail (K_z' = 1.1 K_z): its joint transient differs
    assert np.max(np.abs(run.result["c2"] - on["c2"])) > 1e-3 * np.max(np.abs(on["c2"]))


def test_cli_run_uses_the_scenario_s_model(tmp_path, capsys):
    from maglevsim.cli import main

    (tmp_path / "s.toml").write_text(FLAT.format(m="165 kg") + '[model]\nkind = "sampled"\n')
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    assert "model sampled" in capsys.readouterr().out
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "p"), "--no-plots", "--model",
                 "nonlinear"]) == 0
    assert "model nonlinear" in capsys.readouterr().out


# -- campaigns ----------------------------------------------------------------------------------------
def _example_campaign(tmp_path, scenarios, extra_vary=""):
    text = (EXAMPLES / "bench_campaign.toml").read_text()
    text = text.replace("scenarios = 200", f"scenarios = {scenarios}\nclean = [\"g1\", \"i3\"]")
    text = text.replace('base = "bench_base.toml"', f'base = "{EXAMPLES / "bench_base.toml"}"')
    return campaign_from_text(text + extra_vary, base_dir=tmp_path, where="bench_campaign.toml")


def _check_scenario_used_its_model(g, kind_drawn=None):
    sc = Scenario.from_text(g["scenario"][()].decode())
    drawn = dict(g["drawn"].attrs)
    kind = kind_drawn or "sampled-nonlinear"
    truth = g["truth"].attrs
    assert truth["truth_model"] == kind == sc.model          # format 2: str attributes
    assert truth["m"] == pytest.approx(float(drawn["vehicle.m"])) == sc.params.m
    assert truth["design_mass"] == 150.0
    # the stored clean outputs are simulate_model of that kind, mass and design load, independently wired
    inp = sc.inputs()
    params = sc.params if kind.endswith("nonlinear") else operating_point(sc.params, DESIGN).params
    opt = ModelOptions(sample_rate=sc.model_options.sample_rate, contact_gap=0.0, static_load=DESIGN * G / 4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ms.fidelity.UnphysicalMagnetWarning)
        ref = simulate_model(kind, params, inp.t, inp.h, options=opt, initial="steady", outputs=("g1", "i3"))
    clean = read_table(g["clean"])
    np.testing.assert_allclose(clean["g1"], ref["g1"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(clean["i3"], ref["i3"], rtol=0, atol=1e-9)
    return sc


def test_the_example_campaign_draws_vehicles_and_simulates_each_with_its_model_and_mass(tmp_path):
    campaign = _example_campaign(tmp_path, 3)
    summary = run_campaign(campaign, tmp_path / "d.h5", workers=1)
    assert summary.ran == 3 and summary.failed == 0
    masses = []
    with h5py.File(tmp_path / "d.h5") as f:
        for g in f["scenarios"].values():
            sc = _check_scenario_used_its_model(g)
            drawn = dict(g["drawn"].attrs)
            assert 135.0 <= sc.params.m <= 165.0 and sc.params.m != 150.0        # off its design point
            assert sc.params.f_amp == pytest.approx(float(drawn["vehicle.f_amp"]))
            assert sc.params.tau_s == pytest.approx(float(drawn["vehicle.tau_s"]) * 1e-3)
            assert sc.noise.logger.gain_error == pytest.approx(float(drawn["noise.logger.gain_error"]))
            assert "speed_meas" in g["measured"]                                # the tachometer
            masses.append(sc.params.m)
    assert len(set(masses)) == 3


def test_a_campaign_can_draw_the_model_and_its_settings(tmp_path):
    vary = ('"model.kind" = { choice = ["linear", "sampled", "sampled-nonlinear"] }\n'
            '"model.sample_rate" = { uniform = ["1.5 kHz", "4 kHz"] }\n'
            '"vehicle.I_xx" = { uniform = ["0.45 kg m^2", "0.55 kg m^2"] }\n')
    campaign = _example_campaign(tmp_path, 4, vary)
    summary = run_campaign(campaign, tmp_path / "d.h5", workers=1)
    assert summary.ran == 4 and summary.failed == 0
    with h5py.File(tmp_path / "d.h5") as f:
        for g in f["scenarios"].values():
            drawn = dict(g["drawn"].attrs)
            kind = drawn["model.kind"].decode() if isinstance(drawn["model.kind"], bytes) else str(drawn["model.kind"])
            if kind == "linear":
                sc = Scenario.from_text(g["scenario"][()].decode())
                assert g["truth"].attrs["truth_model"] == "linear"
                op = operating_point(sc.params, DESIGN)
                ref = ms.simulate(closed_loop(op.params), sc.time(), sc.inputs().h, hold="foh",
                                  x0=np.linalg.solve(closed_loop(op.params).A,
                                                     -closed_loop(op.params).B @ sc.inputs().h[0]))
                np.testing.assert_allclose(read_table(g["clean"])["g1"], ref["g1"], rtol=0, atol=1e-12)
            else:
                sc = _check_scenario_used_its_model(g, kind)
                assert sc.model_options.sample_rate == pytest.approx(float(drawn["model.sample_rate"]) * 1e3)
            assert sc.params.I_xx == pytest.approx(float(drawn["vehicle.I_xx"]))
