"""The fidelity models through scenario files: `run --model` and `compare-models --scenario`."""

import numpy as np
import pandas as pd
import pytest

from maglevsim.cli import main
from maglevsim.fidelity import simulate_model
from maglevsim.scenario import PAPER, Scenario, run_scenario

SHORT = """
[run]
duration = "0.4 s"
sample_rate = "5 kHz"
speed = "10 m/s"
start = "-0.5 m"

[[guideway.joint]]
rail = "both"
position = "0.5 m"
height = "0.8 mm"
"""


@pytest.mark.slow
def test_run_scenario_model_equals_simulate_model_on_its_inputs():
    sc = Scenario.from_text(SHORT)
    run = run_scenario(sc, model="sampled")
    inp = sc.inputs()
    direct = simulate_model("sampled", sc.params, inp.t, inp.h)
    assert np.array_equal(run.result.y, direct.y)
    # and the sampled loop is close to, not equal to, the linear one
    lin = run_scenario(sc).result
    peak = np.max(np.abs(lin["c1"]))
    diff = np.max(np.abs(run.result["c1"] - lin["c1"]))
    assert 1e-6 * peak < diff < 0.2 * peak


@pytest.mark.slow
def test_paper_and_run_agree_under_a_model(tmp_path, undrawn_figures):
    (tmp_path / "paper.toml").write_text(PAPER)
    assert main(["run", str(tmp_path / "paper.toml"), "--out", str(tmp_path / "r"), "--model", "nonlinear",
                 "--no-plots"]) == 0
    assert main(["paper", "--out", str(tmp_path / "p"), "--model", "nonlinear"]) == 0
    a = pd.read_csv(tmp_path / "r" / "signals.csv")
    b = pd.read_csv(tmp_path / "p" / "paper.csv")
    # one path: `paper --model M` is `run --model M` of the paper scenario, sample for sample
    assert list(a.columns) == list(b.columns)
    np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())


@pytest.mark.slow
def test_compare_models_with_a_scenario(tmp_path):
    (tmp_path / "s.toml").write_text(SHORT)
    assert main(["compare-models", "--scenario", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--models", "linear,sampled", "--heights", "off"]) == 0
    rows = pd.read_csv(tmp_path / "o" / "comparison.csv")
    assert set(rows["case"]) == {"paper", "scenario"}
    assert (tmp_path / "o" / "scenario_clearances.png").exists()


def test_run_rejects_an_unknown_model(tmp_path, capsys):
    (tmp_path / "s.toml").write_text(SHORT)
    with pytest.raises(SystemExit) as info:
        main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--model", "quantum"])
    assert info.value.code == 2
    assert "--model" in capsys.readouterr().err


def test_compare_models_runs_a_vehicle_off_its_design_point_as_run_does(tmp_path, undrawn_figures):
    """compare-models --scenario of a vehicle 10 % heavier than its magnets' design: each model's
    peak and final clearance and current are those `run --model M` gives for that scenario, and
    differ from the on-design vehicle's (the design mass is not dropped)."""
    heavy = SHORT + '\n[vehicle]\nm = "165 kg"\ndesign_mass = "150 kg"\n'
    (tmp_path / "s.toml").write_text(heavy)
    models = ("linear", "nonlinear")
    assert main(["compare-models", "--scenario", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                 "--models", ",".join(models), "--heights", "off"]) == 0
    rows = pd.read_csv(tmp_path / "o" / "comparison.csv")
    rows = rows[rows["case"] == "scenario"].set_index(["model", "channel"])
    sc = Scenario.from_toml(tmp_path / "s.toml")
    on_design = Scenario.from_text(SHORT + '\n[vehicle]\nm = "165 kg"\n')
    for model in models:
        run = run_scenario(sc, model=model).result
        other = run_scenario(on_design, model=model).result
        for prefix, scale in (("c", 1e3), ("i", 1.0)):
            for k in range(1, 5):
                name = f"{prefix}{k}"
                y = run[name]
                j = int(np.argmax(np.abs(y)))
                np.testing.assert_allclose(rows.loc[(model, name), "peak"], scale * y[j], rtol=1e-9, atol=1e-12)
                np.testing.assert_allclose(rows.loc[(model, name), "final"], scale * y[-1], rtol=1e-9, atol=1e-12)
        # the moved operating point (K_z, K_i; the nonlinear magnet's static load) is not the
        # on-design vehicle's: the currents differ by more than the models' accuracy
        assert np.max(np.abs(run["i1"] - other["i1"])) > 1e-4 * np.max(np.abs(other["i1"]))


def test_the_true_vehicle_is_resolved_in_one_place():
    """maglevsim.scenario.true_vehicle: on the design point the scenario's parameters; a vehicle 10 %
    heavier than its magnets' design at the moved operating point, ``K_z m / m_design`` and
    ``K_i sqrt(m / m_design)`` (docs/model.md), whatever the model; the linear truth runs with it,
    and the scoring of a record and of a campaign read the same vehicle."""
    import tomllib

    from maglevsim.campaign.scoring import scenario_vehicle
    from maglevsim.monitoring import score
    from maglevsim.scenario import true_vehicle
    from maglevsim.scenario.run import truth_setup

    on_design = Scenario.from_text(SHORT + '\n[vehicle]\nm = "165 kg"\n')
    assert true_vehicle(on_design) is on_design.params
    text = SHORT + '\n[vehicle]\nm = "165 kg"\ndesign_mass = "150 kg"\n'
    heavy = Scenario.from_text(text)
    p, moved = heavy.params, true_vehicle(heavy)
    assert moved.K_z == pytest.approx(p.K_z * 165 / 150, rel=1e-12)
    assert moved.K_i == pytest.approx(p.K_i * np.sqrt(165 / 150), rel=1e-12)
    for model in ("linear", "sampled", "nonlinear", "sampled-nonlinear"):
        assert true_vehicle(heavy, model) == moved
    assert truth_setup(heavy, "linear")[1] == moved and truth_setup(heavy, "nonlinear")[1] is p
    assert score.true_vehicle is true_vehicle
    assert scenario_vehicle(tomllib.loads(text)) == moved
