"""The survey simulation (maglevsim.line.survey): the tiny survey's records against its truth files.

The checks read the folder as the line's ingestion would: a joint's step is found in the gap
record, at the chainage the record's own speed column gives once the pass's odometer error (its
truth file: start, scale, slip) is undone, and compared with the day's truth; the growing joint
and the camber against the laws the survey file states.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from maglevsim.cli import main
from maglevsim.line.spec import load_line
from maglevsim.line.survey import TINY_SURVEY, load_survey, run_survey, survey_from_text


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("survey") / "tiny"
    survey = load_survey(TINY_SURVEY)
    summary = run_survey(survey, out, workers=1)
    return survey, out, summary


def _day(out: Path, day: int) -> dict:
    with open(out / "truth" / "days" / f"{day:03d}.csv", newline="") as f:
        return {(int(r["joint_id"]), r["rail"]): (float(r["chainage"]), float(r["step"])) for r in csv.DictReader(f)}


def _columns(path: Path) -> dict:
    """A record's columns by the names in its header line."""
    with open(path) as f:
        names = f.readline().strip().split(",")
    return dict(zip(names, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2).T))


def _cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])


def test_tiny_survey_writes_the_layout(tiny):
    survey, out, summary = tiny
    assert (summary.total, summary.done, summary.ran, summary.failures) == (6, 6, 6, ())
    for i in range(6):
        pid = survey.pass_id(i)
        info = json.loads((out / "passes" / pid / "pass.json").read_text())
        assert set(info) == {"pass_id", "line", "vehicle", "time", "day", "direction", "chainage_start", "load",
                             "format"}
        assert info["day"] == i // 2 and info["time"].endswith("Z") and info["line"] == "tiny"
        assert (out / "truth" / "passes" / f"{pid}.json").is_file()
    header = (out / "passes" / survey.pass_id(0) / "measured.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t" and header[-1] == "speed" and "g1_meas" in header and len(header) == 14
    written = load_line(out / "line.toml")                   # the line the survey ran on, as a line file
    assert (written.name, written.length, written.chainage_start) == (survey.line.name, survey.line.length,
                                                                     survey.line.chainage_start)
    assert written.joints.equals(survey.line.joints) and written.stations == survey.line.stations
    for d in range(3):
        assert (out / "truth" / "days" / f"{d:03d}_segments.csv").is_file()


def test_joints_in_the_record_are_where_the_truth_says(tiny):
    """The front-left gap sensor's step at each large left joint, at the chainage of the record's
    speed integrated with the odometer's error undone, within 5 mm of the truth's."""
    survey, out, _ = tiny
    errors, odometer_off = [], []
    for i in range(6):
        pid = survey.pass_id(i)
        truth = json.loads((out / "truth" / "passes" / f"{pid}.json").read_text())
        info = json.loads((out / "passes" / pid / "pass.json").read_text())
        rec = _columns(out / "passes" / pid / "measured.csv")
        t, v, g1 = rec["t"], rec["speed"], rec["g1_meas"]
        knots = truth["slip"]["dt"] * np.arange(len(truth["slip"]["value"]))
        slip = np.interp(t, knots, truth["slip"]["value"])
        x_true = truth["chainage_start"] + _cumtrapz(v / (truth["odometer_scale"] * (1 + slip)), t)
        x_odometer = info["chainage_start"] + _cumtrapz(v, t)
        for (jid, rail), (chainage, step) in _day(out, info["day"]).items():
            mid = chainage + truth["joint_length"] / 2
            if rail != "left" or abs(step) < 0.2e-3 or not x_true[0] + 1 < mid < x_true[-1] - 1:
                continue
            near = np.flatnonzero(np.abs(x_true - mid) < 0.15)
            k = near[np.argmax(np.abs(np.diff(g1[near[0]:near[-1] + 2])))] if near.size else None
            if k is None or k < 10 or k > t.size - 12:
                continue
            before, after = np.median(g1[k - 5:k - 2]), np.median(g1[k + 3:k + 6])
            assert abs((after - before) - step) < 0.3 * abs(step)       # the step is the truth's (less the loop's
                                                                        # response within a few ms)
            level = 0.5 * (before + after)
            j = k - 3 + int(np.argmax(np.sign(g1[k - 3:k + 4] - level) != np.sign(g1[k - 3] - level))) - 1
            tc = t[j] + (level - g1[j]) / (g1[j + 1] - g1[j]) * (t[j + 1] - t[j])
            errors.append(float(np.interp(tc, t, x_true)) - mid)
            odometer_off.append(float(np.interp(tc, t, x_odometer)) - mid)
    assert len(errors) >= 10
    assert np.max(np.abs(errors)) < 5e-3
    assert np.max(np.abs(odometer_off)) > 0.05            # the odometer alone is decimetres off: undoing it matters


def test_a_growing_joint_follows_its_law_and_a_replaced_joint_its_new_step(tiny):
    """tiny_survey.toml: joint at 159.7 m (left) grows 0.7 mm/week from day 1; the right joint at
    203.1 m is replaced by one with no step on day 2."""
    survey, out, _ = tiny
    days = [_day(out, d) for d in range(3)]
    grow = next(k for k, (c, _) in days[0].items() if k[1] == "left" and abs(c - 159.7) < 1e-6)
    fixed = next(k for k, (c, _) in days[0].items() if k[1] == "right" and abs(c - 203.1) < 1e-6)
    for d in range(3):
        assert days[d][grow][1] - days[0][grow][1] == pytest.approx(0.7e-3 / 7 * max(0, d - 1), abs=1e-12)
    assert days[0][fixed][1] == days[1][fixed][1] != 0.0
    assert days[2][fixed][1] == 0.0
    others = [k for k in days[0] if k not in (grow, fixed)]
    assert all(days[2][k] == days[0][k] for k in others)


def test_thermal_camber_is_periodic_and_no_fault(tiny):
    """0.05 mm at 15:00, (1 + cos(2 pi (h - 15) / 24)) / 2 of it at the hour h; a day later the same."""
    survey, out, _ = tiny
    for i in range(6):
        truth = json.loads((out / "truth" / "passes" / f"{survey.pass_id(i)}.json").read_text())
        h = truth["hour"]
        assert truth["thermal_camber"] == pytest.approx(0.05e-3 * 0.5 * (1 + math.cos(2 * math.pi * (h - 15) / 24)))
    history = survey.history
    x = np.linspace(100.0, 300.0, 2001)
    for h in (3.0, 9.5, 15.0, 21.25):
        assert np.allclose(history.camber_profile(1, h, x), history.camber_profile(1, h + 24.0, x), atol=1e-15)
    # the lift at the middle of the girder [159.7 m, 178.3 m] is the day's camber, none at its ends
    r = history.camber_profile(1, 15.0, np.array([159.7, 169.0, 178.3]))
    assert r[1] == pytest.approx([0.05e-3, 0.05e-3]) and np.allclose(r[[0, 2]], 0.0, atol=1e-12)
    # the days' truth (the permanent state) does not carry the camber: the joints' steps are the same
    assert _day(out, 0)[(1, "left")] == _day(out, 1)[(1, "left")]


def test_a_rerun_resumes(tiny, tmp_path):
    survey, out, _ = tiny
    again = run_survey(survey, out, workers=1)
    assert (again.ran, again.done) == (0, 6)
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    pid = survey.pass_id(3)
    original = (copy / "passes" / pid / "measured.csv").read_bytes()
    shutil.rmtree(copy / "passes" / pid)
    resumed = run_survey(survey, copy, workers=1)
    assert (resumed.ran, resumed.done) == (1, 6)
    assert (copy / "passes" / pid / "measured.csv").read_bytes() == original     # each pass from its own seed


@pytest.mark.parametrize("change, key", [
    (('vehicles = 2', 'vehicle = 2'), "fleet.vehicle"),
    (('rate = "0.7 mm/week"', 'rate = "0.7 mm"'), "change.0.rate"),
    (('chainage = "159.7 m"', 'chainage = "158 m"'), "change.0.chainage"),
    (('duration = "20 s"', 'duration = "20 m"'), "pass.duration"),
    (('gap = "2 um"', 'gap = "2 s"'), "noise.gap"),
    (('kind = "linear"', 'kind = "fast"'), "model.kind"),
    (('days = 3', 'days = 0'), "survey.days"),
])
def test_bad_input_is_one_line_naming_the_key_and_writes_nothing(tmp_path, capsys, change, key):
    text = TINY_SURVEY.read_text().replace(*change)
    assert text != TINY_SURVEY.read_text()
    with pytest.raises(Exception, match=key.replace(".", r"\.")):
        survey_from_text(text, base_dir=TINY_SURVEY.parent, where="s.toml")
    shutil.copy(TINY_SURVEY.parent / "tiny_line.toml", tmp_path / "tiny_line.toml")
    (tmp_path / "s.toml").write_text(text)
    assert main(["line", "survey", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err
    assert not (tmp_path / "out").exists()


def test_a_folder_of_another_survey_is_refused(tiny, capsys):
    _, out, _ = tiny
    text = TINY_SURVEY.read_text().replace("days = 3", "days = 4")
    other = survey_from_text(text, base_dir=TINY_SURVEY.parent, where="other.toml")
    with pytest.raises(Exception, match="holds another survey"):
        run_survey(other, out, workers=1)


def test_a_pass_starting_at_a_station_reads_no_negative_speed(tmp_path, capsys):
    """A tachometer reads a speed: standing at the station its noise is clipped at 0, never negative,
    so the record is one the estimator accepts (its speed channel >= 0). (Run by the command line,
    ``-q`` after the subcommand as after every other: nothing on stderr.)"""
    from maglevsim.records import load_record

    text = (TINY_SURVEY.read_text().replace("days = 3", "days = 1").replace("passes_per_day = 2", "passes_per_day = 1")
            .replace('start = ["0 m", "400 m"]', 'start = "0 m"')
            .replace('slip_time = "10 s"', 'slip_time = "10 s"\nnoise = "0.2 m/s"')
            .replace('duration = "20 s"', 'duration = "4 s"'))
    survey = survey_from_text(text, base_dir=TINY_SURVEY.parent, where="s.toml")
    shutil.copy(TINY_SURVEY.parent / "tiny_line.toml", tmp_path / "tiny_line.toml")
    (tmp_path / "s.toml").write_text(text)
    capsys.readouterr()
    assert main(["line", "survey", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--workers", "1",
                 "-q"]) == 0
    assert capsys.readouterr().err == ""
    folder = tmp_path / "out" / "passes" / survey.pass_id(0)
    truth = json.loads((tmp_path / "out" / "truth" / "passes" / f"{survey.pass_id(0)}.json").read_text())
    assert truth["track"]["speed"][0] == 0.0                   # the pass starts standing at station A
    speed = np.loadtxt(folder / "measured.csv", delimiter=",", skiprows=1)[:, -1]
    assert speed.min() == 0.0 and (speed == 0.0).sum() > 10 and (speed > 0.0).sum() > 10
    record = load_record(folder / "measured.csv")
    assert record.speed is not None and np.min(record.speed) == 0.0
