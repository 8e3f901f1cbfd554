"""Nothing silently wrong: the exact sample grid, the physical ranges, the memory check up front,
the range warnings, and a closed standard output.

The refusals themselves (one line, naming the file and key) are the corpus's
(tests/test_bad_input_corpus.py); here are the numbers behind them.
"""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import maglevsim
from maglevsim import OUTPUTS, RangeWarning, Scenario, ScenarioError, run_scenario
from maglevsim.cli import main
from maglevsim.ranges import (HEIGHT_MAX, SENSOR_OFFSET_MAX, SPEED_MAX, check_memory, format_bytes, memory_limit)
from maglevsim.scenario.run import run_bytes
from maglevsim._timebase import sample_count, sample_times

# the copy of the package this test process imports (an installed one, or src/ when editable), so that
# the processes a test starts share its compiled kernels' disk cache
SRC = str(Path(maglevsim.__file__).resolve().parents[1])


def run_text(duration="1 s", rate="1 kHz", speed="0 m/s", extra=""):
    return f'[run]\nduration = "{duration}"\nsample_rate = "{rate}"\nspeed = "{speed}"\n' + extra


# -- the sample grid keeps the exact rate -----------------------------------------------------------
@pytest.mark.parametrize("rate, duration, n", [(3.7, 1.0, 4), (3.7, 2.0, 8), (1234.567, 1.0, 1235), (10.0, 0.3, 4),
                                               (10_000.0, 5.0, 50_001)])
def test_the_grid_steps_by_one_over_the_rate(rate, duration, n):
    # n by hand: the samples k / rate at or before the duration (0.3 s at 10 Hz ends at 0.3 s exactly)
    t = sample_times(duration, rate)
    assert sample_count(duration, rate) == n == t.size
    k = np.arange(n)
    assert np.all(np.abs(t * rate - k) <= 1e-12 * np.maximum(k, 1))          # t_k = k / rate
    np.testing.assert_allclose(np.diff(t), 1.0 / rate, rtol=0, atol=4 * np.spacing(duration))
    assert t[0] == 0.0 and t[-1] <= duration * (1 + 1e-12) and t[-1] + 1.0 / rate > duration


@pytest.mark.parametrize("rate", ["3.7 Hz", "1234.567 Hz"])
def test_a_run_writes_samples_one_over_the_rate_apart(tmp_path, rate, capsys):
    # the rounded grid of before: 3.7 Hz gave samples 0.25 s apart, 1234.567 Hz gave 1 / 1235 s
    f = tmp_path / "s.toml"
    f.write_text(run_text("2 s", rate))
    assert main(["run", str(f), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    t = pd.read_csv(tmp_path / "out" / "signals.csv", comment="#")["t"].to_numpy()
    f_hz = float(rate.split()[0])
    np.testing.assert_allclose(np.diff(t), 1.0 / f_hz, rtol=1e-6)      # the CSV keeps 10 digits
    assert t.size == int(np.floor(2.0 * f_hz)) + 1


# -- physical ranges: the limits themselves -----------------------------------------------------------
@pytest.mark.parametrize("text, ok", [
    (run_text(speed=f"{SPEED_MAX:g} m/s"), True),
    (run_text(speed=f"{SPEED_MAX * 1.001:g} m/s"), False),
    (run_text(speed="0 m/s"), True),
    (run_text(extra=f'[vehicle]\nsensor_offset = "{SENSOR_OFFSET_MAX:g} m"\n'), True),
    (run_text(extra=f'[vehicle]\nsensor_offset = "{-SENSOR_OFFSET_MAX * 1.01:g} m"\n'), False),
    (run_text(rate="10 MHz", duration="1 ms"), True),
    (run_text(rate="10.1 MHz", duration="1 ms"), False),
    (run_text(extra=f'[[jump]]\ncorner = 1\nheight = "{HEIGHT_MAX * 1e3:g} mm"\nstart = "0.1 s"\nspeed = "1 m/s"\n'),
     True),
    (run_text(extra=f'[[jump]]\ncorner = 1\nheight = "{-HEIGHT_MAX * 1.01e3:g} mm"\nstart = "0.1 s"\n'
                    'speed = "1 m/s"\n'), False),
    (run_text(extra='[[jump]]\ncorner = 1\nheight = "1 mm"\nstart = "1 s"\nspeed = "1 m/s"\n'), True),  # last sample
    (run_text(extra='[[jump]]\ncorner = 1\nheight = "1 mm"\nstart = "1.001 s"\nspeed = "1 m/s"\n'), False),
    # 1 s at 20 m/s: the front magnets end at x = 20 m; a joint there is met, one beyond is not
    (run_text(speed="20 m/s", extra='[[guideway.joint]]\nrail = "left"\nposition = "20 m"\nheight = "1 mm"\n'), True),
    (run_text(speed="20 m/s", extra='[[guideway.joint]]\nrail = "left"\nposition = "20.01 m"\nheight = "1 mm"\n'),
     False),
])
def test_the_limits_are_where_ranges_says(text, ok):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RangeWarning)
        if ok:
            Scenario.from_text(text)
        else:
            with pytest.raises(ScenarioError):
                Scenario.from_text(text)


def test_a_joint_past_the_end_names_the_key_and_the_end():
    text = run_text(speed="20 m/s", extra='[[guideway.joint]]\nrail = "left"\nposition = "1 km"\nheight = "1 mm"\n')
    with pytest.raises(ScenarioError, match=r"s\.toml: guideway\.joint\.0\.position: .*ends at x = 20 m"):
        Scenario.from_text(text, where="s.toml")
    text = run_text(extra='[[jump]]\ncorner = 2\nheight = "1 mm"\nstart = "5 s"\nspeed = "0.2 m/s"\n')
    with pytest.raises(ScenarioError, match=r"jump\.0\.start: 5 s is after the run's end at 1 s"):
        Scenario.from_text(text)


# -- warnings: possible, but outside the linear model ------------------------------------------------------
def test_a_step_taller_than_the_gap_is_warned_not_refused(params):
    text = run_text(extra='[[jump]]\ncorner = 2\nheight = "5 mm"\nstart = "0.1 s"\nspeed = "0.2 m/s"\n')
    with pytest.warns(RangeWarning, match=r"jump\.0\.height: a height of 5 mm is larger than the nominal gap "
                                          r"c_0 = 4 mm"):
        Scenario.from_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RangeWarning)
        Scenario.from_text(text.replace('"5 mm"', '"4 mm"'))             # c_0 itself: no warning


def test_a_linear_gap_past_c0_is_warned_with_its_time(params):
    # a jump of -6 mm crossed at 20 m/s (a 1 ms ramp): the effective gap deviation g_k = c_k + h_k
    # of corner 2 reaches about -6 mm, past -c_0: the physical gap c_0 + g_k would be closed
    text = run_text("0.5 s", "10 kHz", extra='[[jump]]\ncorner = 2\nheight = "-6 mm"\nstart = "0.1 s"\n'
                                            'speed = "20 m/s"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RangeWarning)
        s = Scenario.from_text(text)
    with pytest.warns(RangeWarning) as caught:
        run = run_scenario(s)
    g = np.stack([run.result[f"g{k}"] for k in range(1, 5)], axis=1)
    first = int(np.argmax((g <= -params.c_0).any(axis=1)))              # the first sample past -c_0, by hand
    assert first > 0 and run.result.t[first] >= 0.1
    (w,) = [w for w in caught if "passes -c_0" in str(w.message)]
    assert f"t = {run.result.t[first]:.6g} s" in str(w.message) and "--model nonlinear" in str(w.message)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RangeWarning)
        run_scenario(Scenario.from_text(text.replace('"-6 mm"', '"-1 mm"')))    # -1 mm: no warning


def test_the_command_line_prints_a_warning_as_one_line(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(run_text("0.5 s", "10 kHz", extra='[[jump]]\ncorner = 2\nheight = "-6 mm"\nstart = "0.1 s"\n'
                                                  'speed = "20 m/s"\n'))
    assert main(["run", str(f), "--out", str(tmp_path / "out"), "--no-plots"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert err and all(line.startswith("maglevsim run: warning: ") for line in err)
    assert any("larger than the nominal gap" in line for line in err)
    assert any("the physical gap would be closed" in line for line in err)


# -- memory, checked before anything is allocated ----------------------------------------------------------
def test_run_bytes_counts_every_array_of_a_run():
    s = Scenario.from_text(run_text("1 s", "1 kHz"))
    per_sample = 2 + 2 * 4 + 8 + len(OUTPUTS) + 12           # t, x; h, hs; the loop's input; outputs; measured
    assert run_bytes(s) == 8 * 1001 * per_sample


def test_a_run_larger_than_the_limit_is_refused_before_it_starts():
    s = Scenario.from_text(run_text("1e5 s", "100 kHz"), where="s.toml")   # 1e10 samples: 4.6 TB
    with pytest.raises(ScenarioError, match=r"s\.toml: run\.duration: would hold 4\.\d+ TB in memory.*"
                                            r"shorten the run or lower the rate"):
        run_scenario(s)
    small = Scenario.from_text(run_text("1 s", "1 kHz"))
    with pytest.raises(ScenarioError, match="would hold 456 kB in memory, more than the limit of 100 kB"):
        run_scenario(small, memory_limit=1e5)                                # a faked small limit
    assert run_scenario(small, memory_limit=run_bytes(small)).result.t.size == 1001


def test_check_memory_and_the_limit():
    with pytest.raises(ValueError, match=r"k: would hold 75 GB in memory, more than the limit of 8 GB.*do less"):
        check_memory(75e9, key="k", advice="do less", error=ValueError, limit=8e9)
    check_memory(8e9, key="k", advice="", error=ValueError, limit=8e9)
    assert format_bytes(512e6) == "512 MB" and format_bytes(12) == "12 B"
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert 0 < memory_limit() <= 0.25 * total * 1.0001                  # a quarter of at most the machine


# -- a closed standard output ----------------------------------------------------------------------------
def _env():
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


def test_a_closed_pipe_ends_quietly_with_exit_0():
    # as `maglevsim scenario --example | head -0`: the reader has gone before the first write
    r, w = os.pipe()
    os.close(r)
    try:
        proc = subprocess.run([sys.executable, "-m", "maglevsim.cli", "scenario", "--example"], stdout=w,
                              stderr=subprocess.PIPE, env=_env(), timeout=120)
    finally:
        os.close(w)
    assert proc.returncode == 0 and proc.stderr == b""


def test_a_pipe_closed_after_the_first_line_by_head():
    proc = subprocess.run(f"'{sys.executable}' -m maglevsim.cli scenario --example | head -1", shell=True,
                          capture_output=True, env=_env(), timeout=120)
    assert proc.returncode == 0 and proc.stderr == b"" and proc.stdout.count(b"\n") == 1


def test_a_closed_stdout_is_one_line_and_exit_1():
    proc = subprocess.run(f"'{sys.executable}' -m maglevsim.cli scenario --example >&-", shell=True,
                          capture_output=True, env=_env(), timeout=120)
    lines = proc.stderr.decode().splitlines()
    assert proc.returncode == 1 and lines == ["maglevsim scenario: error: standard output is closed"]
