"""`maglevsim run` and `maglevsim scenario`: files, formats, the paper's run, one-line errors."""

import h5py
import numpy as np
import pandas as pd
import pytest

from maglevsim import OUTPUTS
from maglevsim.cli import main
from maglevsim.scenario import EXAMPLE, Scenario

from test_scenario import BAD, SHORT

PNG = b"\x89PNG\r\n\x1a\n"


def write(tmp_path, text, name="s.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.mark.slow
def test_example_prints_parses_and_runs(tmp_path, capsys):
    assert main(["scenario", "--example"]) == 0
    text = capsys.readouterr().out
    assert text == EXAMPLE and "[[jump]]" in text and "[guideway.random]" in text
    f = write(tmp_path, text)
    Scenario.from_toml(f)
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out)]) == 0
    assert "17 joint(s)" in capsys.readouterr().out
    sig = pd.read_csv(out / "signals.csv")
    meas = [f"{p}{k}_meas" for p in "gia" for k in range(1, 5)]
    assert list(sig.columns) == ["t", *OUTPUTS, *meas]
    assert len(sig) == 100_001 and sig["t"].iloc[-1] == pytest.approx(10.0)
    truth = pd.read_csv(out / "truth.csv")
    assert list(truth.columns) == ["t", "h1", "h2", "h3", "h4", "x_front"]           # d_s = 0: no hs columns
    np.testing.assert_allclose(truth["x_front"], 20.0 * truth["t"], rtol=1e-9, atol=1e-12)
    # the effective gap is the clearance plus the input (docs/model.md), from the two files
    np.testing.assert_allclose(sig["g2"], sig["c2"] + truth["h2"], rtol=0, atol=3e-12)   # 10 digits in CSV
    joints = pd.read_csv(out / "joints.csv")
    assert list(joints.columns) == ["rail", "x", "height"]
    # the explicit joint at 5 m, then one every 12 m up to the 200 m travelled
    assert joints["x"].tolist() == [5.0] + [12.0 * n for n in range(1, 17)]
    assert joints["rail"].tolist() == ["left"] + ["both"] * 16
    assert joints["height"].iloc[0] == pytest.approx(0.5e-3)
    for name in ("time.png", "position.png"):
        assert (out / name).read_bytes()[:8] == PNG


def test_paper_command_and_run_of_the_paper_scenario_agree(tmp_path, capsys, undrawn_figures):
    assert main(["scenario", "--paper"]) == 0
    f = write(tmp_path, capsys.readouterr().out, "paper.toml")
    assert main(["run", str(f), "--out", str(tmp_path / "run"), "--no-plots"]) == 0
    assert main(["paper", "--out", str(tmp_path / "paper")]) == 0
    a = pd.read_csv(tmp_path / "paper" / "paper.csv")
    b = pd.read_csv(tmp_path / "run" / "signals.csv")
    assert list(a.columns) == list(b.columns)
    np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())
    assert a["c2"].iloc[-1] == pytest.approx(-0.75e-3, rel=1e-5)          # docs/model.md statics
    assert not (tmp_path / "run" / "time.png").exists()


def test_hdf5_format_holds_the_same_tables(tmp_path):
    f = write(tmp_path, SHORT.replace("[run]", '[vehicle]\nsensor_offset = "40 mm"\n[run]')
              + '[noise]\nseed = 1\ngap = "1 um"\n')
    assert main(["run", str(f), "--out", str(tmp_path / "csv"), "--no-plots"]) == 0
    assert main(["run", str(f), "--out", str(tmp_path / "h5"), "--no-plots", "--format", "h5"]) == 0
    for stem in ("signals", "truth"):
        df = pd.read_csv(tmp_path / "csv" / f"{stem}.csv")
        with h5py.File(tmp_path / "h5" / f"{stem}.h5", "r") as h:
            assert list(h.attrs["columns"]) == list(df.columns)
            for col in df.columns:
                np.testing.assert_allclose(h[col][...], df[col].to_numpy(), rtol=1e-9, atol=1e-300)
            if stem == "signals":
                assert h["i1"].attrs["units"] == "A" and h["g1_meas"].attrs["units"] == "m"
    truth = pd.read_csv(tmp_path / "csv" / "truth.csv")
    assert list(truth.columns) == ["t", "h1", "h2", "h3", "h4", "hs1", "hs2", "hs3", "hs4", "x_front"]
    assert (tmp_path / "h5" / "joints.csv").exists() and not (tmp_path / "h5" / "signals.csv").exists()


def test_logging_rate_writes_measured_csv(tmp_path):
    f = write(tmp_path, SHORT + '[noise]\nseed = 1\ncurrent = "10 mA"\nlogging_rate = "500 Hz"\n'
                        '[noise.logger]\nanti_aliasing = "none"\n')         # point samples: the noise alone
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    sig = pd.read_csv(tmp_path / "o" / "signals.csv")
    meas = pd.read_csv(tmp_path / "o" / "measured.csv")
    assert "i1_meas" not in sig.columns and meas.columns[0] == "t" and "i1_meas" in meas.columns
    assert len(meas) == 201 and np.allclose(np.diff(meas["t"]), 2e-3)
    err = meas["i1_meas"].to_numpy() - sig["i1"].to_numpy()[::4]
    assert np.std(err) == pytest.approx(0.01, rel=0.25)


def test_progress_bar_on_stderr_for_long_runs(tmp_path, capsys, monkeypatch):
    import io
    import sys

    import maglevsim.cli.runs as runs

    class Terminal(io.StringIO):                 # the bar is drawn on a terminal only (tests/cli/test_cli_conventions.py)
        def isatty(self):
            return True

    monkeypatch.setattr(runs, "PROGRESS_SAMPLES", 100)
    f = write(tmp_path, SHORT)
    monkeypatch.setattr(sys, "stderr", Terminal())
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-plots"]) == 0
    assert "simulating" in sys.stderr.getvalue() and "simulating" not in capsys.readouterr().out
    monkeypatch.setattr(sys, "stderr", Terminal())
    assert main(["run", str(f), "--out", str(tmp_path / "o2"), "--no-plots", "--quiet"]) == 0
    assert sys.stderr.getvalue() == ""


@pytest.mark.parametrize("text, key, fragment", BAD[:6] + BAD[-2:])
def test_bad_scenario_files_one_line_exit_2_nothing_written(tmp_path, capsys, text, key, fragment):
    f = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("maglevsim run: error: ") and key in err and fragment in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("args, fragment", [
    (["run", "/no/such/scenario.toml", "--out", "X"], "cannot read scenario file"),
    (["run", "S", "--out", "X", "--format", "xlsx"], "invalid choice"),
    (["scenario"], "one of the arguments"),
])
def test_command_line_errors_without_traceback(tmp_path, args, fragment, capsys):
    s = write(tmp_path, '[run]\nduration = "-1 s"\nsample_rate = "1 kHz"\n')
    args = [a.replace("X", str(tmp_path / "o")).replace("S", str(s)) if len(a) == 1 else a for a in args]
    capsys.readouterr()
    try:                                          # in this process: a traceback would fail the test here
        code = main(args)
    except SystemExit as exc:                     # argparse's errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and fragment in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
