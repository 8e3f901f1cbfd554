"""The analysis end to end: library and command line, a stable and an unstable design."""

import base64
import contextlib
import io
import json
import re

import numpy as np
import pandas as pd
import pytest
import scipy.optimize

from maglevsim import Parameters
from maglevsim.analysis import LOOPS, analyze, loop_margins, loop_transfer, summary_table
from maglevsim.cli import main

PNG = b"\x89PNG\r\n\x1a\n"
MARGIN_KEYS = {"loop", "gain_margin_db", "phase_margin_deg", "gain_crossover_hz", "phase_crossover_hz",
               "delay_margin_s"}


#: What the module's runs printed, by fixture.
PRINTED: dict[str, str] = {}


@pytest.fixture(scope="module")
def stable_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["analyze", "--out", str(out), "--speeds", "2 m/s, 20 m/s", "--height", "0.5 mm",
                     "--margin", "1.5 mm"])
    PRINTED["stable_run"] = printed.getvalue()
    return code, out


def test_stable_report_files(stable_run, params, loop, capsys):
    code, out = stable_run
    assert code == 0
    data = json.loads((out / "analysis.json").read_text())
    assert data["stable"] is True
    poles = data["poles"]
    assert len(poles) == 34 and set(poles[0]) >= {"real", "imag", "freq_hz", "damping", "mode"}
    got = np.array([p["real"] + 1j * p["imag"] for p in poles])
    want = np.linalg.eigvals(loop.A)
    cost = np.abs(got[:, None] - want[None, :]) / np.abs(want)[None, :]
    assert cost[scipy.optimize.linear_sum_assignment(cost)].max() < 1e-9
    assert poles[0]["mode"] == "heave"
    assert [m["loop"] for m in data["margins"]] == list(LOOPS)
    for m in data["margins"]:
        assert set(m) >= MARGIN_KEYS
    heave = loop_margins(loop_transfer(params, "heave"))
    record = data["margins"][LOOPS.index("heave")]
    assert record["phase_margin_deg"] == pytest.approx(heave.phase_margin_deg, rel=1e-12)
    assert record["delay_margin_s"] == pytest.approx(heave.delay_margin_s, rel=1e-12)
    sweep = pd.read_csv(out / "speed_sweep.csv")
    assert len(sweep) == 4 and set(sweep["speed_m_s"]) == {2.0, 20.0} and set(sweep["height_m"]) == {5e-4}
    # the 1.5 mm margin: a joint of the largest height leaves c_0 - 1.5 mm of room
    assert np.all(sweep["max_height_m"] > 0)
    # the headline is the nonlinear digital envelope, the linear figure beside it, with the ratio
    env = data["contact_envelope"]
    assert env["model"] == "sampled-nonlinear" and env["margin_m"] == 1.5e-3 and len(env["points"]) == 8
    for _, row in sweep.iterrows():
        for direction in ("widening", "narrowing"):
            pt = next(p for p in env["points"] if p["case"] == row["case"] and p["joint"] == direction
                      and p["speed_m_s"] == row["speed_m_s"])
            assert row[f"max_height_{direction}_m"] == pytest.approx(pt["max_height_m"], rel=1e-9)
            assert row[f"linear_max_height_{direction}_m"] == pytest.approx(pt["linear_max_height_m"], rel=1e-9)
            assert row[f"ratio_{direction}"] == pytest.approx(row[f"linear_max_height_{direction}_m"]
                                                              / row[f"max_height_{direction}_m"], rel=1e-9)
        assert row["max_height_m"] == min(row["max_height_widening_m"], row["max_height_narrowing_m"])
    assert sweep["linear_not_to_be_used"].any()
    for name in ("modes.png", "loops_bode.png", "sensitivity.png", "transmissibility.png", "speed_sweep.png",
                 "contact_risk.png", "failure_runs.png"):
        assert (out / name).read_bytes()[:8] == PNG


def test_report_html_is_self_contained(stable_run):
    _, out = stable_run
    text = (out / "report.html").read_text()
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == 7
    assert all(base64.b64decode(img)[:8] == PNG for img in images)
    assert not re.search(r'(src|href)="(?!data:)', text)          # nothing loaded from elsewhere
    assert "STABLE" in text and "1/(1+L)" in text
    assert "Contact envelope of the nonlinear digital vehicle" in text and "NOT TO BE USED" in text
    assert "current past -I_b" in text and "first unsafe" in text


def test_unstable_design_claims_no_margins(tmp_path, capsys):
    params_file = tmp_path / "weak.toml"
    Parameters.paper().replace(K_p=1.5).to_toml(params_file)
    out = tmp_path / "out"
    code = main(["analyze", "--out", str(out), "--params", str(params_file)])
    assert code == 1
    data = json.loads((out / "analysis.json").read_text())
    assert data["stable"] is False and data["margins"] == []
    unstable = [p for p in data["poles"] if p["real"] >= 0]
    assert len(unstable) == 3
    assert not (out / "speed_sweep.csv").exists()
    html = (out / "report.html").read_text()
    assert "UNSTABLE" in html and "no stability margins are claimed" in html
    printed = capsys.readouterr().out
    assert "UNSTABLE" in printed and "Margins" not in printed


def test_library_unstable(params):
    a = analyze(params.replace(K_p=1.5), sweep=False)
    assert not a.stable and a.margins == () and a.sweep == ()
    assert len(a.unstable_modes) == 3
    assert "UNSTABLE" in summary_table(a)


@pytest.mark.parametrize("args, fragment", [
    (["--margin", "5 mm"], "--margin"),
    (["--speeds", "fast"], "--speeds"),
    (["--speeds", "1 m/s:2 m/s"], "--speeds"),
    (["--speeds", "1 m/s:2 m/s:x"], "--speeds"),
    (["--height", "0 mm"], "--height"),
    (["--height", "1 kg"], "--height"),
    (["--current-limit", "0 A"], "--current-limit"),
    (["--current-limit", "-2 A"], "--current-limit"),
    (["--current-limit", "5 kg"], "--current-limit"),
    (["--current-limit", "five"], "--current-limit"),
    (["--slew-limit", "0 A/s"], "--slew-limit"),
    (["--slew-limit", "3 A"], "--slew-limit"),
    (["--landing-clearance", "4 mm"], "--landing-clearance"),
    (["--landing-clearance", "-1 mm"], "--landing-clearance"),
    (["--landing-clearance", "1 s"], "--landing-clearance"),
    (["--envelope-tolerance", "0"], "--envelope-tolerance"),
    (["--envelope-tolerance", "60 %"], "--envelope-tolerance"),
    (["--envelope-tolerance", "abc"], "--envelope-tolerance"),
])
def test_bad_options_are_one_line(tmp_path, capsys, args, fragment):
    out = tmp_path / "o"
    assert main(["analyze", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_issue_case_from_the_command_line(tmp_path, capsys, undrawn_figures):
    """As a new user would: 30 m/s, a current limit; the 1 mm narrowing joint on both rails is
    reported unsafe, the linear 3 mm not to be used, and the current limit's effect shown."""
    out = tmp_path / "o"
    code = main(["analyze", "--out", str(out), "--speeds", "30 m/s", "--current-limit", "5 A"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "NOT TO BE USED" in printed and "no current limit [mm]" in printed
    data = json.loads((out / "analysis.json").read_text())
    env = data["contact_envelope"]
    assert env["current_limit_a"] == 5.0
    pt = next(p for p in env["points"] if p["case"] == "both rails" and p["joint"] == "narrowing")
    assert pt["without_current_limit_max_height_m"] < 1e-3 < pt["linear_max_height_m"]
    assert pt["max_height_m"] > pt["without_current_limit_max_height_m"]          # the limit moves it
    sweep = pd.read_csv(out / "speed_sweep.csv")
    row = sweep[sweep["case"] == "both rails"].iloc[0]
    assert row["no_current_limit_max_height_narrowing_m"] < 1e-3
    assert row["linear_max_height_narrowing_m"] == pytest.approx(3e-3, rel=0.01)


def test_no_envelope_keeps_the_linear_table(tmp_path, undrawn_figures):
    out = tmp_path / "o"
    assert main(["analyze", "--out", str(out), "--speeds", "5 m/s", "--no-envelope"]) == 0
    sweep = pd.read_csv(out / "speed_sweep.csv")
    assert "linear_max_height_m" not in sweep.columns and np.all(sweep["max_height_m"] > 2e-3)
    assert json.loads((out / "analysis.json").read_text())["contact_envelope"] is None
    assert not (out / "failure_runs.png").exists()


def _summary_checks(printed: str, sweep: pd.DataFrame, max_lines: int) -> None:
    """The printed summary against the CSV: its headline is the smallest nonlinear envelope, its
    count of points where the linear figure is not to be used and its mechanisms' counts are the
    CSV's; it is short and within 100 columns."""
    lines = printed.rstrip("\n").split("\n")
    assert len(lines) <= max_lines, len(lines)
    assert max(len(line) for line in lines) <= 100
    text = " ".join(line.strip() for line in lines)
    safe = min(sweep["max_height_m"])
    assert f"joints up to {1e3 * safe:.3g} mm are safe at every speed" in text
    ratios = np.concatenate([sweep["ratio_widening"], sweep["ratio_narrowing"]]).astype(float)
    ratios = ratios[np.isfinite(ratios)]
    bad = int(np.sum((ratios > 1.5) | (ratios < 1 / 1.5)))
    assert text.count("NOT TO BE USED") == 1
    assert f"NOT TO BE USED at {bad} of {2 * len(sweep)} points" in text
    mechanisms = pd.concat([sweep["mechanism_widening"], sweep["mechanism_narrowing"]]).dropna()
    mechanisms = mechanisms[mechanisms != ""]
    for mech, count in mechanisms.value_counts().items():
        assert f"first unsafe run: {mech} ({count} of {2 * len(sweep)} points)" in text
    assert text.count("first unsafe run: ") == mechanisms.nunique()


def test_the_summary_is_short_and_its_figures_are_the_files(stable_run):
    _, out = stable_run
    _summary_checks(PRINTED["stable_run"], pd.read_csv(out / "speed_sweep.csv"), 25)


def test_the_report_groups_the_mechanisms(stable_run):
    """One bullet per mechanism outside the folded details, the full table of points inside them."""
    _, out = stable_run
    text = (out / "report.html").read_text()
    sweep = pd.read_csv(out / "speed_sweep.csv")
    mechanisms = pd.concat([sweep["mechanism_widening"], sweep["mechanism_narrowing"]]).dropna()
    mechanisms = mechanisms[mechanisms != ""]
    open_part = re.sub(r"<details>.*?</details>", "", text, flags=re.DOTALL)
    assert open_part.count("<li>") == mechanisms.nunique()
    assert text.count("NOT TO BE USED") == 1
    folded = re.findall(r"<details>.*?</details>", text, flags=re.DOTALL)
    assert sum(f.count("<tr>") for f in folded[:1]) == 1 + 2 * len(sweep)        # the heading and every point


@pytest.mark.slow
def test_the_papers_design_prints_a_short_summary(tmp_path, capsys, undrawn_figures):
    """``maglevsim analyze`` as the tutorial runs it, with the paper's design and every default."""
    assert main(["analyze", "--out", str(tmp_path / "a")]) == 0
    _summary_checks(capsys.readouterr().out, pd.read_csv(tmp_path / "a" / "speed_sweep.csv"), 24)
