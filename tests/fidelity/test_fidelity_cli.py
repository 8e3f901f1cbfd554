"""The fidelity commands end to end: compare-models and paper --model."""

import numpy as np
import pandas as pd
import pytest

from maglevsim.cli import main


@pytest.mark.slow
def test_compare_models_command(tmp_path, capsys, params):
    out = tmp_path / "cmp"
    code = main(["compare-models", "--out", str(out), "--models", "linear,sampled", "--heights", "0.5 mm,1 mm"])
    assert code == 0
    captured = capsys.readouterr()
    # the nonlinear magnet of the sweep warns about Table 1's equivalent gap: one note, no traceback
    assert "note: static load" in captured.err and "Traceback" not in captured.err
    for name in ("paper_clearances.png", "paper_currents.png", "joint_clearances.png", "joint_currents.png",
                 "linearization.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = pd.read_csv(out / "comparison.csv")
    assert set(table["model"]) == {"linear", "sampled"} and set(table["case"]) == {"paper", "joint"}
    row = table[(table.case == "paper") & (table.model == "sampled") & (table.channel == "c2")].iloc[0]
    assert row["final"] == pytest.approx(-0.75, rel=1e-6)      # docs/model.md statics, in mm
    assert row["unit"] == "mm" and abs(row["d_peak"]) < 1e-3
    lin = table[table.model == "linear"]
    assert np.all(lin["d_peak"] == 0) and np.all(lin["d_final"] == 0)
    # the joint settles at the step: clearances -1 mm (the body follows both rails), currents 0
    joint = table[(table.case == "joint") & (table.model == "linear")].set_index("channel")
    assert joint.loc["c1", "final"] == pytest.approx(-1.0, rel=1e-6) and abs(joint.loc["i1", "final"]) < 1e-4
    sweep = pd.read_csv(out / "linearization.csv")
    assert list(sweep["height_mm"]) == [0.5, 1.0]
    # the error in % of the peak grows like the height (the absolute one like its square)
    assert sweep["error_pct"][1] / sweep["error_pct"][0] == pytest.approx(2.0, rel=0.1)
    assert "linearization error" in captured.out and "sampled" in captured.out


@pytest.mark.slow
def test_paper_with_a_model(tmp_path, params):
    assert main(["paper", "--out", str(tmp_path), "--model", "sampled"]) == 0
    df = pd.read_csv(tmp_path / "paper.csv")
    assert df["t"].iloc[-1] == pytest.approx(5.0)
    assert df["c2"].iloc[-1] == pytest.approx(-0.75e-3, rel=1e-6)
    assert df["i2"].iloc[-1] == pytest.approx(params.K_p * params.K_sense * 0.25e-3, rel=1e-6)


@pytest.mark.parametrize("args, fragment", [
    (["compare-models", "--out", "X", "--models", "linear,exact"], "--models"),
    (["compare-models", "--out", "X", "--heights", "1 kg"], "--heights"),
    (["compare-models", "--out", "X", "--sample-rate", "2 mm"], "--sample-rate"),
    (["compare-models", "--out", "X", "--contact-gap", "5 mm"], "contact_gap"),
    (["paper", "--out", "X", "--model", "exact"], "invalid choice"),
])
def test_fidelity_command_errors_are_one_line(tmp_path, capsys, args, fragment):
    args = [a.replace("X", str(tmp_path / "o")) for a in args]
    try:
        code = main(args)
    except SystemExit as exc:                                 # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
