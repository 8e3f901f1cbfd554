"""Plug-in estimators on the bench: the example as a function and as a program (the same result,
scored against the scenario's known joints), the files a program is given, an Estimate passed
through unchanged, and every failure as one line naming the plug-in and the column or file."""

import json
import os
import re
import shlex
import signal
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import maglevsim as ms
from maglevsim.cli import main
from maglevsim.monitoring import PluginError, resolve_method
from maglevsim.monitoring.plugins import _EXACT, BENCH_DIR_VARIABLE, CommandMethod, FunctionMethod
from maglevsim.records import load_record

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "plugin_estimator.py"
PY = shlex.quote(sys.executable)

SCENARIO = """
[run]
duration = "2 s"
sample_rate = "2 kHz"
speed = "20 m/s"

[[guideway.joint]]
rail = "left"
position = "15 m"
height = "1 mm"

[[guideway.joint]]
rail = "right"
position = "25 m"
height = "-0.5 mm"

[noise]
gap = "2 um"
current = "10 mA"
acceleration = "0.02 m/s^2"
seed = 4
"""
TRUE_JOINTS = [("left", 15.0, 1e-3), ("right", 25.0, -0.5e-3)]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A scenario run with two known joints (signals.csv, joints.csv, truth.csv)."""
    root = tmp_path_factory.mktemp("plugin_run")
    (root / "s.toml").write_text(SCENARIO)
    assert main(["run", str(root / "s.toml"), "--out", str(root / "run"), "--no-plots"]) == 0
    return root / "run"


def estimate(run, out, *method):
    return main(["estimate", str(run / "signals.csv"), "--speed", "20 m/s", "--out", str(out), *method])


@pytest.fixture(scope="module")
def both_ways(run, tmp_path_factory):
    root = tmp_path_factory.mktemp("plugin_est")
    assert estimate(run, root / "function", "--method", f"{EXAMPLE}:estimate") == 0
    assert estimate(run, root / "command", "--method-command", f"{PY} {shlex.quote(str(EXAMPLE))}") == 0
    return root / "function", root / "command"


def test_the_example_gives_the_same_estimate_as_a_function_and_as_a_program(both_ways):
    function, command = both_ways
    for name in ("joints.csv", "profile.csv"):
        assert (function / name).read_bytes() == (command / name).read_bytes(), name
    a, b = pd.read_csv(function / "profile.csv"), pd.read_csv(command / "profile.csv")
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    meta = [json.loads((d / "estimate.json").read_text()) for d in both_ways]
    # the program's estimate.json read back: two steps of the grid over 40 m less l_v (4001 points), 50 m
    assert meta[0]["band_m"] == meta[1]["band_m"] == [pytest.approx(2 * (40 - 0.5) / 4000, rel=1e-9), 50.0]
    assert (function / "estimate.png").exists() and (command / "estimate.png").exists()


def test_the_example_finds_the_scenarios_joints_and_score_reads_its_folder(both_ways, run):
    for folder in both_ways:
        assert main(["score", str(folder), "--truth", str(run)]) == 0
        score = json.loads((folder / "score.json").read_text())
        assert score["n_true"] == 2 and score["recall"] == 1.0 and score["precision"] == 1.0
        # the heights within 3 % of the drawn ones, the starts within the 20 mm joint's length
        joints = pd.read_csv(folder / "joints.csv").sort_values("x")
        for (rail, x, h), (_, row) in zip(TRUE_JOINTS, joints.iterrows()):
            assert row["rail"] == rail and abs(row["x"] - x) <= 0.021 and abs(row["height"] - h) < 0.03 * abs(h)
        # the band scores: a rail profile within the waves below 3 m to a few um (the joints' steps)
        short = [b for b in score["bands"] if b["band"] == "short"]
        assert len(short) == 2 and all(b["rmse"] < 0.1 * b["truth_rms"] for b in short)


@pytest.mark.usefixtures("undrawn_figures")
def test_an_estimate_returned_by_a_plugin_is_written_as_the_built_in_method_writes_it(run, tmp_path):
    (tmp_path / "wrap.py").write_text(textwrap.dedent("""
        from maglevsim.monitoring import estimate_double_integration

        def baseline(record, params):
            return estimate_double_integration(record, params)
    """))
    assert estimate(run, tmp_path / "builtin", "--method", "double-integration") == 0
    assert estimate(run, tmp_path / "plugin", "--method", f"{tmp_path / 'wrap.py'}:baseline") == 0
    for name in ("joints.csv", "profile.csv"):
        assert (tmp_path / "builtin" / name).read_bytes() == (tmp_path / "plugin" / name).read_bytes()


COPY = """
import json, os, shutil, sys
dest, folder = sys.argv[1], sys.argv[-1]
shutil.copytree(folder, dest)
json.dump({"argv_folder": folder, "env_folder": os.environ["MAGLEVSIM_BENCH_DIR"]}, open(dest + "/where.json", "w"))
open(os.path.join(folder, "joints.csv"), "w").write("rail,x,height\\nboth,3.5,2e-4\\n")
open(os.path.join(folder, "profile.csv"), "w").write("x,left,right\\n0,0,0\\n0.5,1e-6,2e-6\\n1,0,0\\n1.5,0,0\\n2,0,0\\n")
"""


def test_a_program_gets_the_record_the_vehicle_and_the_run_exactly(run, tmp_path):
    (tmp_path / "copy.py").write_text(COPY)
    record = load_record(run / "signals.csv", speed="20 m/s", start="0 m")
    params = ms.Parameters.paper().replace(m="153.123456789 kg", K_z="-211.987654321 N/mm")
    method = resolve_method(command=f"{PY} {tmp_path / 'copy.py'} {tmp_path / 'seen'}")
    est = method(record, params)
    seen = tmp_path / "seen"
    where = json.loads((seen / "where.json").read_text())
    assert where["argv_folder"] == where["env_folder"] and not Path(where["argv_folder"]).exists()   # cleaned up
    table = pd.read_csv(seen / "record.csv", **_EXACT)
    assert list(table.columns) == ["t", *record.names, "speed"]
    np.testing.assert_array_equal(table["t"], record.t)
    for name in record.names:
        np.testing.assert_array_equal(table[name], record.channels[name])
    np.testing.assert_array_equal(table["speed"], np.full(record.t.size, 20.0))
    assert ms.Parameters.from_toml(seen / "params.toml") == params           # every value back exactly
    meta = json.loads((seen / "run.json").read_text())
    assert meta["speed_mps"] == 20.0 and meta["start_m"] == 0.0 and meta["samples"] == record.t.size
    assert meta["sample_rate_hz"] == pytest.approx(2000.0) and meta["noise"] is None and meta["speed_tolerance"] is None
    assert meta["channels"]["g1"] == "m" and meta["channels"]["a1"] == "m/s^2" and meta["channels"]["i1"] == "A"
    # a joint on both rails is one on each; the time is when the front magnets reached it (3.5 m / 20 m/s)
    assert [(j.rail, j.x, j.height) for j in est.joints] == [("left", 3.5, 2e-4), ("right", 3.5, 2e-4)]
    assert est.joints[0].t == pytest.approx(3.5 / 20.0, abs=1e-9)
    assert est.band == (1.0, 2.0)                  # without estimate.json: two grid steps to the grid's length
    assert BENCH_DIR_VARIABLE == "MAGLEVSIM_BENCH_DIR"


def test_a_function_that_takes_run_is_told_the_run(run, tmp_path):
    (tmp_path / "told.py").write_text(textwrap.dedent("""
        import numpy as np
        SEEN = []
        def f(record, params, run):
            SEEN.append(run)
            x = np.linspace(0.0, 10.0, 11)
            return {"joints": {"rail": [], "x": [], "height": []},
                    "profile": {"x": x, "left": 0 * x, "right": 0 * x}, "band": (2.0, 10.0)}
    """))
    method = resolve_method(f"{tmp_path / 'told.py'}:f")
    record = load_record(run / "signals.csv", speed="20 m/s")
    est = method(record, ms.Parameters.paper(), {"noise": {"gap": 2e-6}, "speed_mps": 20.0})
    assert est.joints == () and est.band == (2.0, 10.0)
    module = sys.modules[next(k for k in sys.modules if k.startswith("maglevsim_plugin_")
                              and getattr(sys.modules[k], "SEEN", None))]
    assert module.SEEN[-1]["noise"] == {"gap": 2e-6}


def test_methods_are_picklable_for_workers():
    import pickle

    for m in (resolve_method("model"), resolve_method(f"{EXAMPLE}:estimate"), resolve_method(command="prog x")):
        assert pickle.loads(pickle.dumps(m)) == m
    assert isinstance(resolve_method(f"{EXAMPLE}:estimate"), FunctionMethod)
    assert isinstance(resolve_method(command="prog"), CommandMethod)


# -- every failure: one line naming the plug-in and the column or file ----------------------------------------
def _function(body):
    return "import numpy as np\nX = np.linspace(0.0, 10.0, 11)\n" + textwrap.dedent(body)


GOOD_PROFILE = '{"x": X, "left": 0 * X, "right": 0 * X}'
FUNCTIONS = {
    "import-error": ("import no_such_module_for_the_bench\ndef f(r, p): pass\n", ("cannot import", "no_such_module")),
    "syntax-error": ("def f(r, p) return 1\n", ("cannot import", "SyntaxError")),
    "missing-name": ("def g(r, p): pass\n", ("no attribute", "'f'")),
    "not-callable": ("f = 3\n", ("not a callable",)),
    "returns-a-number": ("def f(r, p): return 42\n", ("returned a int", "'joints'")),
    "raises": ("def f(r, p): raise RuntimeError('boom')\n", ("raised RuntimeError", "boom")),
    "no-height": (f"def f(r, p): return {{'joints': {{'rail': ['left'], 'x': [1.0]}}, 'profile': {GOOD_PROFILE}}}\n",
                  ("joints", "'height'")),
    "text-x": (f"def f(r, p): return {{'joints': {{'rail': ['left'], 'x': ['one'], 'height': [1e-3]}}, "
               f"'profile': {GOOD_PROFILE}}}\n", ("joints", "'x'", "numbers")),
    "bad-rail": (f"def f(r, p): return {{'joints': {{'rail': ['middle'], 'x': [1.0], 'height': [1e-3]}}, "
                 f"'profile': {GOOD_PROFILE}}}\n", ("'rail'", "middle")),
    "nan-height": (f"def f(r, p): return {{'joints': {{'rail': ['left'], 'x': [1.0], 'height': [float('nan')]}}, "
                   f"'profile': {GOOD_PROFILE}}}\n", ("'height'", "finite")),
    "no-right": ("def f(r, p): return {'joints': {'rail': [], 'x': [], 'height': []}, "
                 "'profile': {'x': X, 'left': X}}\n", ("profile", "'right'")),
    "uneven-grid": ("def f(r, p): return {'joints': {'rail': [], 'x': [], 'height': []}, "
                    "'profile': {'x': X ** 2, 'left': X, 'right': X}}\n", ("profile", "'x'", "evenly")),
    "negative-std": ("def f(r, p): return {'joints': {'rail': ['left'], 'x': [1.0], 'height': [1e-3], "
                     f"'height_std': [-1.0]}}, 'profile': {GOOD_PROFILE}}}\n", ("'height_std'", ">= 0")),
    "bad-band": (f"def f(r, p): return {{'joints': {{'rail': [], 'x': [], 'height': []}}, 'profile': {GOOD_PROFILE}, "
                 "'band': (5.0, 1.0)}\n", ("band", "0 < shortest < longest")),
}


@pytest.mark.parametrize("tag", list(FUNCTIONS))
def test_a_bad_function_plugin_is_one_line(tag, run, tmp_path, capsys):
    body, words = FUNCTIONS[tag]
    (tmp_path / "bad.py").write_text(_function(body))
    spec = f"{tmp_path / 'bad.py'}:f"
    assert estimate(run, tmp_path / "out", "--method", spec) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert spec in err, err                                                    # the plug-in is named
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "out").exists()


PROFILE = "x,left,right\\n0,0,0\\n0.5,0,0\\n1,0,0\\n1.5,0,0\\n"
JOINTS = "rail,x,height\\nleft,0.5,1e-3\\n"
PROGRAMS = {
    "exit-code": ("import sys\nsys.stderr.write('bad things\\n'); sys.exit(3)\n", ("exit code 3", "bad things")),
    "times-out": ("import threading\nthreading.Event().wait()\n", ("--method-timeout 1 s",)),
    "no-profile": (f"import sys\nopen(sys.argv[-1] + '/joints.csv', 'w').write('{JOINTS}')\n",
                   ("wrote no profile.csv",)),
    "no-joints": (f"import sys\nopen(sys.argv[-1] + '/profile.csv', 'w').write('{PROFILE}')\n",
                  ("wrote no joints.csv",)),
    "malformed-csv": (f"import sys\nd = sys.argv[-1]\nopen(d + '/joints.csv', 'w').write('{JOINTS}')\n"
                      "open(d + '/profile.csv', 'w').write('x,left,right\\n0,0\\n1,2,3,4,5\\n')\n",
                      ("profile.csv", "not a CSV table")),
    "empty-csv": (f"import sys\nd = sys.argv[-1]\nopen(d + '/joints.csv', 'w').write('')\n"
                  f"open(d + '/profile.csv', 'w').write('{PROFILE}')\n", ("joints.csv", "empty file")),
    "missing-column": (f"import sys\nd = sys.argv[-1]\nopen(d + '/joints.csv', 'w').write('rail,x\\nleft,1\\n')\n"
                       f"open(d + '/profile.csv', 'w').write('{PROFILE}')\n", ("joints.csv", "'height'")),
    "bad-json": (f"import sys\nd = sys.argv[-1]\nopen(d + '/joints.csv', 'w').write('{JOINTS}')\n"
                 f"open(d + '/profile.csv', 'w').write('{PROFILE}')\nopen(d + '/estimate.json', 'w').write('{{')\n",
                 ("estimate.json", "not JSON")),
}


@pytest.mark.parametrize("tag", list(PROGRAMS))
def test_a_bad_program_is_one_line(tag, run, tmp_path, capsys):
    body, words = PROGRAMS[tag]
    (tmp_path / "prog.py").write_text(body)
    command = f"{PY} {tmp_path / 'prog.py'}"
    assert estimate(run, tmp_path / "out", "--method-command", command, "--method-timeout", "1 s") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert command in err, err                                                 # the command is named
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, words", [
    (["--method", "magic"], ("--method", "module:function")),
    (["--method", "no_such_module_for_the_bench:f"], ("cannot import", "no_such_module_for_the_bench")),
    (["--method", "/no/such/file.py:f"], ("--method", "no such file")),
    (["--method", "model", "--method-command", "prog"], ("--method-command", "not both")),
    (["--method-command", "/no/such/program"], ("cannot start", "/no/such/program")),
    (["--method-command", "prog", "--method-timeout", "0 s"], ("--method-timeout",)),
    (["--method-command", "prog", "--method-timeout", "5 m"], ("--method-timeout",)),
    (["--method-command", "'unclosed"], ("--method-command", "cannot split")),
])
def test_bad_method_options_are_one_line(args, words, run, tmp_path, capsys):
    assert estimate(run, tmp_path / "out", *args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "out").exists()


def test_resolve_method_refuses_what_it_cannot_run():
    with pytest.raises(PluginError, match="--method"):
        resolve_method("not-a-module:f")
    with pytest.raises(PluginError, match="not a Python name"):
        resolve_method("os:1x")
    with pytest.raises(PluginError, match="--method-command"):
        resolve_method(command="  ")


# -- the built-in methods' contract: a speed, an exit or an interruption, the current folder ------------------
NO_SPEED = "signals.csv: no speed: give --speed or a 'speed' column [m/s]"
MARK = "import pathlib\npathlib.Path(__file__).with_name('ran').write_text('x')\n"
FLAT = ("import numpy as np\nX = np.linspace(0.0, 10.0, 11)\n"
        "def good(r, p):\n    return {'joints': {'rail': [], 'x': [], 'height': []}, "
        "'profile': {'x': X, 'left': 0 * X, 'right': 0 * X}}\n")


@pytest.fixture
def bare_path(monkeypatch, tmp_path):
    """The current folder ``tmp_path`` and off ``sys.path`` (as under the installed ``maglevsim`` script)."""
    monkeypatch.chdir(tmp_path)
    here = {"", ".", str(tmp_path)}
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in here])
    return tmp_path


def _one_line(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def _without_speed(run, out, *method):
    return main(["estimate", str(run / "signals.csv"), "--out", str(out), *method])


def test_the_built_in_methods_refuse_a_record_without_a_speed(run, tmp_path, capsys):
    # the line every plug-in is held to below: the record named, --speed asked for
    for name in ("template", "double-integration", "model"):
        assert _without_speed(run, tmp_path / "out", "--method", name) == 2
        assert _one_line(capsys) == f"maglevsim estimate: error: {run / NO_SPEED}"


@pytest.mark.parametrize("form", ["file", "module", "command"])
def test_a_plugin_is_refused_a_record_without_a_speed_before_its_code_runs(form, run, bare_path, capsys):
    (bare_path / "speedless_plugin.py").write_text(MARK + FLAT)
    method = {"file": ["--method", f"{bare_path / 'speedless_plugin.py'}:good"],
              "module": ["--method", "speedless_plugin:good"],
              "command": ["--method-command", f"{PY} {bare_path / 'speedless_plugin.py'}"]}[form]
    assert _without_speed(run, bare_path / "out", *method) == 2
    assert _one_line(capsys) == f"maglevsim estimate: error: {run / NO_SPEED}"
    assert not (bare_path / "ran").exists() and not (bare_path / "out").exists()
    assert "speedless_plugin" not in sys.modules


def test_the_api_refuses_a_plugin_a_record_without_a_speed_as_it_refuses_the_built_in_methods(run, bare_path):
    from maglevsim.errors import RecordError

    (bare_path / "speedless_api.py").write_text(MARK + FLAT)
    record = load_record(run / "signals.csv")
    assert record.speed is None
    with pytest.raises(RecordError) as builtin:
        ms.monitoring.estimate(record, method="template")
    said = str(builtin.value)
    assert said == str(run / NO_SPEED)
    called = []
    for method in (f"{bare_path / 'speedless_api.py'}:good", "speedless_api:good", lambda r, p: called.append(r)):
        with pytest.raises(RecordError) as refused:
            ms.monitoring.estimate(record, method=method)
        assert str(refused.value) == said
    for method in (resolve_method(command=f"{PY} {bare_path / 'speedless_api.py'}"),
                   resolve_method("speedless_api:good")):
        with pytest.raises(RecordError) as refused:
            method(record, ms.Parameters.paper())
        assert str(refused.value) == said
    for function in ("speedless_api:good", lambda r, p: called.append(r)):
        with pytest.raises(RecordError) as refused:
            ms.monitoring.check_estimator(function, record)
        assert str(refused.value) == said
    assert not called and not (bare_path / "ran").exists() and "speedless_api" not in sys.modules


EXITS = {
    "exit-3": ("def f(r, p):\n    import sys\n    sys.exit(3)\n", "called sys.exit(3)"),
    "exit-0": ("def f(r, p):\n    import sys\n    sys.exit(0)\n", "called sys.exit(0)"),
    "exit-none": ("def f(r, p):\n    raise SystemExit\n", "called sys.exit()"),
    "exit-text": ("def f(r, p):\n    import sys\n    sys.exit('giving up')\n", "called sys.exit('giving up')"),
    "keyboard-interrupt": ("def f(r, p):\n    raise KeyboardInterrupt\n", "raised KeyboardInterrupt"),
    "exit-on-import": ("import sys\nsys.exit(4)\ndef f(r, p): pass\n", "(it called sys.exit(4))"),
    "interrupt-on-import": ("raise KeyboardInterrupt\ndef f(r, p): pass\n", "(it raised KeyboardInterrupt)"),
}


@pytest.mark.parametrize("form", ["file", "module"])
@pytest.mark.parametrize("tag", list(EXITS))
def test_a_plugin_that_exits_or_interrupts_itself_has_failed_in_one_line(tag, form, run, bare_path, capsys):
    body, words = EXITS[tag]
    module = f"exits_{tag.replace('-', '_')}_{form}"
    (bare_path / f"{module}.py").write_text(body)
    spec = f"{bare_path / module}.py:f" if form == "file" else f"{module}:f"
    try:
        assert estimate(run, bare_path / "out", "--method", spec) == 2
    finally:
        sys.modules.pop(module, None)
    err = _one_line(capsys)
    where = f"maglevsim estimate: error: plug-in {spec}"
    assert err.startswith(where) and err.endswith(words), err
    if "import" in tag:
        assert err == f"{where}: cannot import {bare_path / module}.py {words}" if form == "file" \
            else err == f"{where}: cannot import {module} {words}"
    else:
        assert err == f"{where} {words}"
    assert not (bare_path / "out").exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler          # the handler put back


@pytest.mark.parametrize("tag", list(EXITS))
def test_the_api_and_check_estimator_say_an_exit_as_the_plugins_failure(tag, bare_path):
    body, words = EXITS[tag]
    module = f"api_{tag.replace('-', '_')}"
    (bare_path / f"{module}.py").write_text(body)
    record = ms.monitoring.plugins.example_record()
    try:
        for call in (lambda: ms.monitoring.estimate(record, method=f"{module}:f"),
                     lambda: ms.monitoring.check_estimator(f"{module}:f", record),
                     lambda: ms.monitoring.check_estimator(f"{bare_path / module}.py:f", record)):
            with pytest.raises(PluginError) as failed:
                call()
            assert str(failed.value).startswith("plug-in ") and str(failed.value).endswith(words)
            assert "\n" not in str(failed.value)
    finally:
        sys.modules.pop(module, None)
    if "import" not in tag:
        namespace = {}
        exec(body, namespace)                                      # noqa: S102 - the plug-in defined here
        with pytest.raises(PluginError, match=f"^plug-in f {re.escape(words)}$"):
            ms.monitoring.check_estimator(namespace["f"], record)
        with pytest.raises(PluginError, match=f"^plug-in f {re.escape(words)}$"):
            ms.monitoring.estimate(record, method=namespace["f"])


def test_a_keyboard_interrupt_raised_in_a_worker_thread_is_the_plugins_own(bare_path):
    import concurrent.futures

    def f(r, p):
        raise KeyboardInterrupt

    record = ms.monitoring.plugins.example_record()
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        failed = pool.submit(lambda: pytest.raises(PluginError, ms.monitoring.estimate, record, method=f)).result()
    assert str(failed.value).endswith("plug-in test_a_keyboard_interrupt_raised_in_a_worker_thread_is_the_plugins_own"
                                      ".<locals>.f raised KeyboardInterrupt")


CTRL_C = """
import os, signal, time
import numpy as np
X = np.linspace(0.0, 10.0, 11)

def f(r, p):
    os.kill(os.getpid(), signal.SIGINT)         # the user's Ctrl-C, while the plug-in runs
    time.sleep(30)

def swallows(r, p):
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(30)
    except KeyboardInterrupt:
        pass
    return {'joints': {'rail': [], 'x': [], 'height': []}, 'profile': {'x': X, 'left': 0 * X, 'right': 0 * X}}

def noted(r, p):
    os.kill(os.getpid(), signal.SIGINT)
    return {'joints': {'rail': [], 'x': [], 'height': []}, 'profile': {'x': X, 'left': 0 * X, 'right': 0 * X}}

def exits(r, p):
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(30)
    except KeyboardInterrupt:
        raise SystemExit(1)
"""


@pytest.mark.parametrize("function", ["f", "swallows", "exits"])
def test_a_ctrl_c_of_the_user_while_a_plugin_runs_interrupts_the_command(function, run, tmp_path, capsys):
    (tmp_path / "ctrl_c.py").write_text(CTRL_C)
    spec = f"{tmp_path / 'ctrl_c.py'}:{function}"
    assert estimate(run, tmp_path / "out", "--method", spec) == 130
    assert _one_line(capsys) == "maglevsim estimate: interrupted"
    assert not (tmp_path / "out").exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    record = load_record(run / "signals.csv", speed="20 m/s")
    with pytest.raises(KeyboardInterrupt):
        ms.monitoring.estimate(record, method=spec)


def test_a_handler_of_the_callers_own_hears_the_ctrl_c_and_decides(tmp_path):
    (tmp_path / "ctrl_c_noted.py").write_text(CTRL_C)
    record = ms.monitoring.plugins.example_record()
    noted = []
    def mine(signum, frame):
        noted.append(signum)

    previous = signal.signal(signal.SIGINT, mine)
    try:
        est = ms.monitoring.estimate(record, method=f"{tmp_path / 'ctrl_c_noted.py'}:noted")
        assert signal.getsignal(signal.SIGINT) is mine                         # put back
    finally:
        signal.signal(signal.SIGINT, previous)
    assert noted == [signal.SIGINT] and est.joints == ()


@pytest.mark.usefixtures("undrawn_figures")
def test_a_module_in_the_current_folder_is_importable_for_the_import_only(run, bare_path, capsys):
    (bare_path / "here_estimator.py").write_text(FLAT)
    path_before = list(sys.path)
    try:
        assert estimate(run, bare_path / "out", "--method", "here_estimator:good") == 0
        assert sys.path == path_before
        assert (bare_path / "out" / "joints.csv").is_file()
        assert "here_estimator:good: 0 steps" in capsys.readouterr().out
        assert ms.monitoring.check_estimator("here_estimator:good").joints == ()
        assert sys.path == path_before
    finally:
        sys.modules.pop("here_estimator", None)
    # a folder elsewhere is not searched: a module there is not found, and said so
    other = bare_path / "elsewhere"
    other.mkdir()
    (other / "far_estimator.py").write_text(FLAT)
    assert estimate(run, bare_path / "out2", "--method", "far_estimator:good") == 2
    assert "cannot import far_estimator (ModuleNotFoundError" in _one_line(capsys)


def test_the_installed_command_imports_a_module_of_the_current_folder(run, tmp_path):
    import shutil
    import subprocess

    script = Path(sys.executable).with_name("maglevsim")
    if not script.is_file():
        script = shutil.which("maglevsim")
    assert script, "the maglevsim script is installed with the package"
    (tmp_path / "folder_estimator.py").write_text(FLAT)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([str(script), "estimate", str(run / "signals.csv"), "--speed", "20 m/s", "--out", "out",
                           "--method", "folder_estimator:good"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "profile.csv").is_file()
