"""Scenario files: validation with one-line errors naming the key, dotted-path changes, runs."""

import numpy as np
import pytest

from maglevsim import Parameters, closed_loop, jump, simulate
from maglevsim.errors import ScenarioError
from maglevsim.guideway import FixedHeights, JointSeries, NormalHeights, RandomIrregularity
from maglevsim.scenario import EXAMPLE, PAPER, Scenario, paper_scenario, run_scenario

SHORT = """
[run]
duration = "0.4 s"
sample_rate = "2 kHz"
speed = "20 m/s"
start = "0 m"
[[guideway.joint]]
rail = "left"
position = "3 m"
height = "0.5 mm"
"""


def scenario(text=SHORT, **kw):
    return Scenario.from_text(text, **kw)


# -- reading ------------------------------------------------------------------------------------
def test_example_reads_in_si_units():
    s = scenario(EXAMPLE)
    assert (s.duration, s.sample_rate, s.n_samples) == (10.0, 10_000.0, 100_001)
    assert s.motion.speed == 20.0 and s.motion.start == 0.0 and s.sensor_offset == 0.0
    kinds = [type(c).__name__ for c in s.guideway.components]
    assert kinds == ["Joint", "JointSeries", "Sag", "RandomIrregularity"]
    series = s.guideway.components[1]
    assert series.spacing == 12.0 and series.height == NormalHeights(0.0, 0.3e-3) and series.seed == 3
    rough = s.guideway.components[3]
    assert rough.band == (1.0, 80.0) and rough.spectrum.name == "german-low" and rough.correlation == 0.5
    (j,) = s.jumps
    assert (j.corner, j.height, j.start, j.speed, j.length) == (2, 1e-3, 2.5, 0.2, 0.02)
    assert s.noise.gap == pytest.approx(2e-6) and s.noise.current == pytest.approx(0.02)
    assert s.noise.acceleration_drift == pytest.approx(1e-3) and s.noise.quantization["gap"] == pytest.approx(1e-7)


def test_defaults_paper_vehicle_standing_still():
    s = scenario('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n')
    assert s.params == Parameters.paper() and s.motion.speed == 0.0 and s.noise is None
    assert s.guideway.components == () and s.jumps == ()


def test_vehicle_params_file_relative_to_the_scenario_and_inline_override(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "p.toml").write_text('K_p = "8 V/V"\nm = "160 kg"\n')
    f = tmp_path / "sub" / "s.toml"
    f.write_text('[vehicle]\nparams = "p.toml"\nm = "170 kg"\nsensor_offset = "30 mm"\n'
                 '[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n')
    s = Scenario.from_toml(f)
    assert s.params.K_p == 8.0 and s.params.m == 170.0 and s.sensor_offset == pytest.approx(0.03)
    assert s.params.I_xx == pytest.approx(170.0 * 0.2**2 / 12)        # plate inertia follows m


def test_speed_table_and_spectrum_table():
    s = scenario(SHORT.replace('speed = "20 m/s"', 'speed = [["0 s", "0 m/s"], ["0.2 s", "10 m/s"]]')
                 + '[guideway.random]\nspectrum = { table = [["0.05 rad/m", "1e-5 m^2/(rad/m)"], '
                   '["1 cycle/m", "1e-9 m^2/(cycle/m)"]] }\nband = ["1 m", "100 m"]\nseed = 2\n')
    assert s.motion.x_front(np.array([0.2, 0.4])).tolist() == pytest.approx([1.0, 3.0])
    table = s.guideway.components[1].spectrum
    assert table.omega == pytest.approx((0.05, 2 * np.pi)) and table.S[1] == pytest.approx(1e-9 / (2 * np.pi))


# -- bad files: one line naming the key ---------------------------------------------------------
BAD = [
    # the common mistakes: a misspelt key, a missing unit, a value out of range, a bad choice
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\nsped = "1 m/s"\n', "run.sped", "unknown key"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[noise]\nseed = 1\ngap_rms = "1 um"\n', "noise.gap_rms",
     "unknown key"),
    ('[run]\nduration = 10\nsample_rate = "1 kHz"\n', "run.duration", "missing unit"),
    ('[run]\nduration = "-1 s"\nsample_rate = "1 kHz"\n', "run.duration", "> 0"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[[guideway.joint]]\nrail = "middle"\nposition = "1 m"\n'
     'height = "1 mm"\n', "guideway.joint.0.rail", "'left' | 'right' | 'both'"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[guideway.random]\nspectrum = "german-low"\n'
     'band = ["80 m", "1 m"]\nseed = 1\n', "guideway.random.band", "shortest < longest"),
    # and others
    ('[run]\nduration = "1 kg"\nsample_rate = "1 kHz"\n', "run.duration", "wrong dimension"),
    ('[run]\nsample_rate = "1 kHz"\n', "run.duration", "missing"),
    ('[vehicle]\nK_z = "215 N/mm"\n[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n', "vehicle.K_z", "< 0"),
    ('[vehicle]\nparams = "nowhere.toml"\n[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n', "vehicle.params",
     "cannot read"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\nspeed = "-3 m/s"\n', "run.speed", ">= 0"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[guideway.random]\nspectrum = "german-mid"\n'
     'band = ["1 m", "80 m"]\nseed = 1\n', "guideway.random.spectrum", "german-low"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[guideway.random]\nspectrum = "fra-3"\n'
     'band = ["1 m", "80 m"]\n', "guideway.random.seed", "missing"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[guideway.random]\nband = ["1 m", "80 m"]\nseed = 1\n'
     'spectrum = { table = [["0.1 1/m", "1e-6 m^3"], ["1 rad/m", "1e-8 m^2/(rad/m)"]] }\n',
     "guideway.random.spectrum.table.0.0", "ambiguous unit"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[guideway.joints]\nspacing = "12 m"\nseed = 1\n'
     'height = { gauss = ["0 mm", "1 mm"] }\n', "guideway.joints.height", "normal"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[[jump]]\ncorner = 5\nheight = "1 mm"\nstart = "0 s"\n'
     'speed = "1 m/s"\n', "jump.0.corner", "1, 2, 3, 4"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[noise]\nseed = 1\nlogging_rate = "2 kHz"\n',
     "noise.logging_rate", "at most run.sample_rate"),
    ('[run]\nduration = "1 s"\nsample_rate = "1 kHz"\n[guideway.measured]\nfile = "none.csv"\n',
     "guideway.measured.file", "cannot read"),
    ('[run\nduration = "1 s"\n', "not valid TOML", "line"),
]


@pytest.mark.parametrize("text, key, fragment", BAD)
def test_bad_scenarios_one_line_naming_the_key(tmp_path, text, key, fragment):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_text(text, base_dir=tmp_path, where="bad.toml")
    msg = str(info.value)
    assert msg.startswith("bad.toml: ") and key in msg and fragment in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize("rate, logger, warns", [("2 kHz", "", True), ("10 kHz", "", False),
                                                   ("2 kHz", '[noise.logger]\nanti_aliasing = "none"\n', False)])
def test_a_fir_logger_at_the_simulation_s_own_rate_is_noted(rate, logger, warns):
    """The FIR logger (the default) at ``run.sample_rate`` filters nothing: the record would be the
    simulation's point samples, so loading says so, naming both keys; a faster simulation, or a
    logger asked for point samples, is not noted."""
    import warnings

    text = (f'[run]\nduration = "1 s"\nsample_rate = "{rate}"\n[noise]\nseed = 1\nlogging_rate = "2 kHz"\n'
            + logger)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Scenario.from_text(text, where="s.toml")
    notes = [str(w.message) for w in caught if "logging_rate" in str(w.message)]
    if warns:
        assert len(notes) == 1 and notes[0].startswith("s.toml: noise.logging_rate") and "run.sample_rate" in notes[0]
        assert "\n" not in notes[0]
    else:
        assert notes == []


# -- dotted paths ---------------------------------------------------------------------------------
def test_with_values_replaces_dotted_paths_and_validates():
    s = scenario(EXAMPLE)
    t = s.with_values({"run.speed": "30 m/s", "jump.0.height": "1.2 mm", "vehicle.K_z": "-200 N/mm",
                       "noise.gap": "5 um", "guideway.joints.height": "0.5 mm", "guideway.joint.0.rail": "right"})
    assert t.motion.speed == 30.0 and t.jumps[0].height == pytest.approx(1.2e-3)
    assert t.params.K_z == pytest.approx(-200e3) and t.noise.gap == pytest.approx(5e-6)
    assert t.guideway.components[1].height == FixedHeights(0.5e-3) and t.guideway.components[0].rail == "right"
    assert t.value("run.speed") == "30 m/s" and t.value("jump.0.height") == "1.2 mm"
    # the original is untouched
    assert s.motion.speed == 20.0 and s.value("jump.0.height") == "1 mm" and s.params.K_z == -215e3
    # missing tables are made
    u = scenario(SHORT).with_values({"noise.seed": 4, "noise.current": "1 mA"})
    assert u.noise.current == pytest.approx(1e-3)
    with pytest.raises(ScenarioError, match=r"run\.speed: .*>= 0"):
        s.with_values({"run.speed": "-1 m/s"})
    with pytest.raises(ScenarioError, match=r"jump\.3: no entry 3"):
        s.with_values({"jump.3.height": "1 mm"})
    with pytest.raises(ScenarioError, match=r"run\.sped: unknown key"):
        s.with_values({"run.sped": "1 m/s"})


# -- runs -----------------------------------------------------------------------------------------
def test_paper_scenario_is_the_paper_run(params):
    """The paper's run (1 mm under corner 2 from 2.5 s, 5 s at 10 kHz), built by hand with eq. 19's
    jump and simulated from the operating point, is what the scenario file gives."""
    s = scenario(PAPER)
    run = run_scenario(s)
    t = np.arange(50_001) / 10_000.0            # t_k = k / rate, the exact 10 kHz grid
    ref = simulate(closed_loop(params), t, jump(t, 2, 1e-3, 2.5, 0.2, 0.02), hold="foh")
    np.testing.assert_array_equal(run.result.t, t)
    np.testing.assert_array_equal(run.result.y, ref.y)
    np.testing.assert_array_equal(run_scenario(paper_scenario()).result.y, ref.y)
    assert run.measured is None and run.joints == () and not run.inputs.separate
    # changes are dotted-path values of the same file
    changed = paper_scenario(height=0.5e-3, speed=1.0)
    assert changed.to_dict() == s.with_values({"jump.0.height": "0.0005 m", "jump.0.speed": "1.0 m/s"}).to_dict()
    (j,) = changed.jumps
    assert (j.corner, j.height, j.start, j.speed) == (2, 0.5e-3, 2.5, 1.0)


def test_run_starts_in_the_steady_state_of_its_input(params):
    """A vehicle standing on a rail already 1 mm off its nominal level under every corner stays at rest,
    at the statics of docs/model.md: the body follows the rail (c = -h), the effective gap is 0."""
    s = scenario('[run]\nduration = "0.2 s"\nsample_rate = "1 kHz"\n'
                 '[[guideway.joint]]\nrail = "both"\nposition = "-5 m"\nheight = "1 mm"\n')
    run = run_scenario(s)
    np.testing.assert_allclose(run.inputs.h, 1e-3)
    for k in range(1, 5):
        np.testing.assert_allclose(run.result[f"c{k}"], -1e-3, rtol=1e-9)
        np.testing.assert_allclose(run.result[f"g{k}"], 0.0, atol=1e-12)
        np.testing.assert_allclose(run.result[f"a{k}"], 0.0, atol=1e-7)
    np.testing.assert_allclose(run.result["z"], 1e-3, rtol=1e-9)


def test_progress_runs_in_exact_chunks():
    """A run in several chunks, each continuing from the last state of the one before, gives the run
    in one chunk. The vehicle starts in the steady state over a rail already 1 mm off its level
    (x0 != 0, state carried from the first chunk on) and crosses a joint in the third chunk; the
    progress reports are the chunks' ends, their steps sum to the samples."""
    s = scenario(SHORT.replace('"0.4 s"', '"2 s"').replace('position = "3 m"', 'position = "15 m"')
                 + '[[guideway.joint]]\nrail = "both"\nposition = "-5 m"\nheight = "1 mm"\n')
    n, chunk = s.n_samples, 700
    assert n == 4001
    whole = run_scenario(s, chunk=n)
    assert np.abs(whole.result["c1"][0] + 1e-3) < 1e-12          # started at rest at the statics, c = -h
    calls = []
    chunked = run_scenario(s, lambda done, total: calls.append((done, total)), chunk=chunk)
    assert [c[1] for c in calls] == [n] * len(calls)
    done = [0] + [c[0] for c in calls]
    steps = np.diff(done)
    assert len(calls) == -(-n // chunk) == 6 and steps.sum() == n
    assert list(steps) == [chunk] * 5 + [n - 5 * chunk]
    scale = np.abs(whole.result.y).max(axis=0)                            # rounding only
    assert np.all(np.abs(chunked.result.y - whole.result.y) <= 1e-9 * scale)
    # the state to rounding: each chunk's drive is one matrix product, which BLAS may round by an ulp
    # otherwise in a matrix of another height, and x = T z carries that at about 1e-16 of the
    # largest state (about 82 here) into every one
    np.testing.assert_allclose(chunked.result.x_final, whole.result.x_final, rtol=1e-9,
                               atol=1e-15 * np.abs(whole.result.x_final).max())
    # the joint at 15 m (reached at 0.75 s, sample 1500, the third chunk) moves the clearance
    assert np.abs(whole.result["c1"][1600:] - whole.result["c1"][0]).max() > 1e-4


def test_scenarios_reproducible_from_their_seeds():
    text = EXAMPLE.replace('"10 s"', '"1 s"').replace('"10 kHz"', '"1 kHz"').replace('"2.5 s"', '"0.5 s"')
    a, b = run_scenario(scenario(text)), run_scenario(scenario(text))
    np.testing.assert_array_equal(a.inputs.h, b.inputs.h)
    np.testing.assert_array_equal(a.result.y, b.result.y)
    np.testing.assert_array_equal(a.measured.y, b.measured.y)
    c = run_scenario(scenario(text).with_values({"guideway.random.seed": 2}))
    d = run_scenario(scenario(text).with_values({"noise.seed": 6}))
    assert np.abs(c.inputs.h - a.inputs.h).max() > 1e-5
    np.testing.assert_array_equal(d.result.y, a.result.y)
    assert np.abs(d.measured.y - a.measured.y).max() > 1e-7
    e = run_scenario(scenario(text).with_values({"guideway.joints.seed": 4}))
    assert [j.height for j in e.joints] != [j.height for j in a.joints]


def test_run_lists_the_joints_it_passes():
    s = scenario(EXAMPLE.replace('"10 s"', '"1 s"').replace('"10 kHz"', '"1 kHz"').replace('"2.5 s"', '"0.5 s"'))
    run = run_scenario(s)                 # front from 0 to 20 m, rear from -0.5 m
    assert [(j.rail, j.position) for j in run.joints] == [("left", 5.0), ("both", 12.0)]
    series = s.guideway.components[1]
    assert isinstance(series, JointSeries) and run.joints[1].height == series.heights(1)[0]
    assert isinstance(s.guideway.components[3], RandomIrregularity)


def test_sensor_offset_runs_the_separate_loop(params):
    s = scenario(SHORT.replace("[run]", '[vehicle]\nsensor_offset = "50 mm"\n[run]'))
    run = run_scenario(s)
    assert run.inputs.separate
    lead = round(0.05 / 20 * 2000)                                     # 2.5 ms = 5 samples at 2 kHz
    np.testing.assert_allclose(run.inputs.hs[:-lead], run.inputs.h[lead:], atol=1e-15)
    # the loop saw hs: the voltage moves before the magnet reaches the joint at 3 m / 20 m/s
    t = run.result.t
    first = t[np.flatnonzero(np.abs(run.result["u1"]) > 1e-9)[0]]
    assert first == pytest.approx((3.0 - 0.05) / 20, abs=5e-4) and first < 3.0 / 20 - 1e-3


def test_shipped_scenarios_are_package_data():
    """The example and the paper's run are data files inside the package, which the wheel carries
    whole (a non-editable ``pip install``, as the README's commands make, is what this test then
    imports), and they are the text the package reads."""
    from pathlib import Path

    import maglevsim.scenario as pkg

    data = Path(pkg.__file__).parent / "data"
    files = sorted(p.name for p in data.iterdir() if p.is_file())
    assert files == ["example.toml", "paper.toml"]
    assert (data / "example.toml").read_text(encoding="utf-8") == EXAMPLE
    assert (data / "paper.toml").read_text(encoding="utf-8") == PAPER
    assert scenario(PAPER).jumps[0].height == 1e-3 and scenario(EXAMPLE).n_samples == 100_001


@pytest.mark.parametrize("model", [None, "nonlinear"])
def test_run_computes_only_the_outputs_asked_and_what_the_logger_needs(model):
    """``outputs``: those first, then the gaps and the logged channels; each equal (to rounding) to
    the run of every output, and the record the logger makes of them the same."""
    sc = Scenario.from_text(EXAMPLE).with_values({"run.duration": "1 s", "run.sample_rate": "5 kHz",
                                                  "jump.0.start": "0.3 s"})
    every = run_scenario(sc, model=model)
    few = run_scenario(sc, model=model, outputs=["z", "g2"])
    logged = [f"{p}{k}" for p in "cia" for k in range(1, 5)]
    assert few.result.outputs == ("z", "g2", "g1", "g3", "g4", *logged)
    for name in few.result.outputs:
        ref = every.result[name]
        assert np.max(np.abs(few.result[name] - ref)) <= 1e-12 * np.max(np.abs(ref))
    assert few.measured.outputs == every.measured.outputs
    peak = np.max(np.abs(every.measured.y), axis=0)
    assert np.all(np.max(np.abs(few.measured.y - every.measured.y), axis=0) <= 1e-12 * peak)
