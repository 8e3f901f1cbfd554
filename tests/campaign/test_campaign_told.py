"""``score-campaign --params scenario`` tells each estimator the vehicle its scenario's truth model
ran with, off the magnets' design point included (the moved operating point), and the mismatch of
``--params base`` is measured against that vehicle. Checked against the scenario's own model
building (:func:`maglevsim.scenario.run.truth_setup` of the stored scenario) and the analytic
linearization of the design-load magnet, ``K_z m / m_d`` and ``K_i sqrt(m / m_d)``."""

import json
import math

import h5py
import pytest

from maglevsim import Parameters, Scenario
from maglevsim.campaign import read_text, score_campaign
from maglevsim.campaign.store import scenario_name
from maglevsim.cli import main
from maglevsim.scenario.run import truth_setup

BASE = """
[vehicle]
m = "150 kg"
design_mass = "150 kg"

[model]
kind = "sampled"

[run]
duration = "1.5 s"
sample_rate = "2 kHz"
speed = "15 m/s"

[[guideway.joint]]
rail = "left"
position = "8 m"
height = "0.5 mm"

[noise]
gap = "1 um"
current = "5 mA"
acceleration = "0.01 m/s^2"
seed = 1
"""
CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 4
seed = 3

[vary]
"vehicle.m" = { relative_uniform = "10 %" }
"model.kind" = { choice = ["linear", "sampled", "sampled-nonlinear"] }
"""
PLUGIN = '''
import dataclasses
import json
from pathlib import Path

from maglevsim.monitoring import estimate_double_integration

OUT = Path(__file__).with_name("seen")


def estimate(record, params):
    """The baseline; the vehicle it was told written to seen/<record source>.json."""
    OUT.mkdir(exist_ok=True)
    (OUT / (record.source.replace(" ", "_") + ".json")).write_text(json.dumps(dataclasses.asdict(params)))
    return estimate_double_integration(record, params)
'''


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("told")
    (root / "base.toml").write_text(BASE)
    (root / "c.toml").write_text(CAMPAIGN)
    (root / "plugin.py").write_text(PLUGIN)
    assert main(["campaign", str(root / "c.toml"), "--out", str(root / "d.h5"), "--workers", "1"]) == 0
    return root / "d.h5"


def stored(dataset):
    """Each scenario's stored TOML text, by index."""
    with h5py.File(dataset) as f:
        n = int(f.attrs["scenarios"])
        return {i: read_text(f["scenarios"][scenario_name(i, n)]["scenario"]) for i in range(n)}


def told(dataset, params, **kw):
    seen = dataset.with_name("seen")
    for p in seen.glob("*.json") if seen.exists() else ():
        p.unlink()
    scores = score_campaign(dataset, f"{dataset.with_name('plugin.py')}:estimate", params=params, workers=1, **kw)
    given = {int(p.stem.split("_")[1]): json.loads(p.read_text()) for p in seen.glob("*.json")}
    return scores.per_scenario.set_index("index"), given


def test_told_the_scenarios_vehicle_is_what_its_truth_model_ran_with(dataset):
    per, given = told(dataset, "scenario")
    texts = stored(dataset)
    assert set(given) == set(texts) and set(per.index) == set(texts)
    kinds = set()
    for i, text in texts.items():
        sc = Scenario.from_text(text)
        kind, params, _ = truth_setup(sc)                       # the scenario's own model building
        kinds.add(kind)
        m, m_d = sc.params.m, sc.design_mass
        assert m_d == 150.0 and abs(m / m_d - 1) > 1e-3        # every vehicle off its design point
        got = Parameters(**given[i])
        # the linearization of the design-load magnet at the current that carries m
        assert got.K_z == pytest.approx(-215e3 * m / m_d, rel=1e-12)
        assert got.K_i == pytest.approx(95.4 * math.sqrt(m / m_d), rel=1e-12)
        assert got.m == m and got.f_amp == sc.params.f_amp
        if kind in ("linear", "sampled"):
            assert got == params                                 # exactly what the truth simulation took
        else:
            # the nonlinear magnet of the design load; its linearization is the linear models' one
            assert params.K_z == -215e3 and params.m == m
            assert got == truth_setup(sc, "linear")[1]
        row = per.loc[i]
        assert row["told"] == "scenario" and row["mismatch"] == 0 and row["truth_model"] == kind
        assert row["case"] == ("inverse crime" if kind == "linear" else "realistic")
    assert len(kinds) >= 2


def test_told_the_base_the_mismatch_is_against_the_moved_operating_point(dataset):
    per, given = told(dataset, "base")
    for i, text in stored(dataset).items():
        sc = Scenario.from_text(text)
        r = sc.params.m / sc.design_mass
        assert Parameters(**given[i]) == Parameters.paper()
        # told Table 1: K_z off by 1 / r - 1, K_i by 1 / sqrt(r) - 1, m by 1 / r - 1
        keys = {k.split()[0]: float(k.split()[1]) for k in per.loc[i, "mismatch_keys"].split("; ")}   # "K_z -6.2 %"
        assert keys["K_z"] == pytest.approx(100 * (1 / r - 1), rel=2e-3)
        assert keys["K_i"] == pytest.approx(100 * (1 / math.sqrt(r) - 1), rel=2e-3)
        assert keys["m"] == pytest.approx(100 * (1 / r - 1), rel=2e-3)
        assert per.loc[i, "mismatch"] == pytest.approx(abs(1 / r - 1), rel=1e-9)
        assert per.loc[i, "case"] == "realistic"


def test_the_tachometers_stated_tolerance_is_told_not_its_drawn_error():
    """A scenario's ``[noise.logger]`` ``speed_gain_error`` (the standard deviation its tachometer's
    error is drawn with) is what the estimators are told, in SI, whatever its unit; without a
    tachometer, nothing."""
    from maglevsim.campaign.scoring import _speed_tolerance

    assert _speed_tolerance({"noise": {"logger": {"speed_gain_error": "0.01 %"}}}) == pytest.approx(1e-4, rel=1e-12)
    assert _speed_tolerance({"noise": {"logger": {"speed_gain_error": 2e-3}}}) == 2e-3
    assert _speed_tolerance({"noise": {"logger": {"anti_aliasing": "fir"}}}) is None
    assert _speed_tolerance({"noise": {"gap": "2 um"}}) is None and _speed_tolerance({}) is None
