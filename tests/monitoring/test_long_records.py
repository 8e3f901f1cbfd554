"""Records as loggers write them and as long as operations make them: time stamps printed with a
logger's digits, read as the uniform grid they were printed from; the speed scale of a long record
estimated along it, against the tachometer's stated tolerance, with honest position error bars."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from maglevsim._timebase import printed_grid
from maglevsim.cli import main


def _printed(t: np.ndarray, fmt: str) -> np.ndarray:
    return np.array([float(fmt % x) for x in t])


@pytest.mark.parametrize("fmt, digits", [("%.10g", "10 significant digits"), ("%.6f", "6 decimals"),
                                         ("%.8g", "8 significant digits")])
def test_a_printed_grid_is_read_as_the_grid(fmt, digits):
    """Times ``t0 + k / rate`` at rates whose step is no whole number of printed digits, printed as
    a logger does: the grid found is the true one to a tenth of the printed digit, its rate to
    1e-8, and the precision assumed is the column's last digit."""
    for t0, rate, n in ((12.3456789, 2048.0, 120001), (0.1, 3000.0, 60001), (10.0, 2000.0 * (1 + 1e-7), 120001)):
        t = t0 + np.arange(n) / rate
        tp = _printed(t, fmt)
        grid = printed_grid(tp)
        # 6 decimals of times from 10 s to 99 s are also 8 significant digits
        same = {"8 significant digits"} if fmt == "%.6f" and t0 >= 10.0 else set()
        assert grid is not None and grid.digits in {digits} | same
        q = {"%.10g": 10.0 ** (np.floor(np.log10(t[-1])) - 9), "%.6f": 1e-6,
             "%.8g": 10.0 ** (np.floor(np.log10(t[-1])) - 7)}[fmt]
        assert grid.precision == pytest.approx(q, rel=1e-9)
        assert np.max(np.abs(grid.times(n) - t)) < 0.1 * q
        assert grid.rate == pytest.approx(rate, rel=1e-8)
        assert grid.residual <= 0.6 * q


def test_missing_or_uneven_samples_are_no_grid():
    """A sample left out, a clock that jitters beyond its printing, a rate that changes: no grid."""
    rng = np.random.default_rng(3)
    t = 10.0 + np.arange(60001) / 2048.0
    assert printed_grid(_printed(np.delete(t, 3000), "%.10g")) is None
    assert printed_grid(_printed(t + rng.normal(0.0, 1e-7, t.size), "%.10g")) is None
    assert printed_grid(_printed(np.concatenate([t[:30000], t[30000] + np.arange(1, 30001) / 2047.0]),
                                 "%.10g")) is None


@pytest.mark.slow
@pytest.mark.usefixtures("undrawn_figures")
def test_ten_digit_time_stamps_are_calibrated_as_exact_ones(tmp_path, capsys):
    """The sampled-nonlinear record with 1 % gain errors (the example bench's logger), its clock
    10 s on and a step that is no whole number of 1e-8 s, written once with exact times (17
    digits) and once as a logger writing ``%.10g`` (uneven by 1e-8 s: 2e-5 of the step, beyond the
    calibration's 1e-6): both are calibrated, and the joints' heights agree within 0.05 um; the
    estimate says which grid it read and at what precision. The same record with one sample
    missing is refused with the one-line error of an uneven record."""
    from test_smoother import digital_record

    rec, true = digital_record()
    t = 10.0 + rec.t * (1 + 1.23e-5)
    frame = pd.DataFrame({"t": t, **rec.channels})
    exact, printed = tmp_path / "exact.csv", tmp_path / "printed.csv"
    frame.to_csv(exact, index=False, float_format="%.17g")
    frame.assign(t=[float("%.10g" % x) for x in t]).to_csv(printed, index=False, float_format="%.17g")
    heights, meta = {}, {}
    for name, path in (("exact", exact), ("printed", printed)):
        out = tmp_path / name
        assert main(["estimate", str(path), "--out", str(out), "--speed", "12 m/s", "--quiet"]) == 0
        meta[name] = json.loads((out / "estimate.json").read_text())
        joints = pd.read_csv(out / "joints.csv")
        heights[name] = {(r, round(x, 2)): h for r, x, h in zip(joints.rail, joints.x, joints.height)}
    assert meta["exact"]["calibration_applied"] and meta["printed"]["calibration_applied"]
    assert "time_stamps" not in meta["exact"]
    stamps = meta["printed"]["time_stamps"]
    assert stamps["printed_with"] == "10 significant digits" and stamps["precision_s"] == pytest.approx(1e-8)
    assert stamps["rate_hz"] == pytest.approx(2000.0 / (1 + 1.23e-5), rel=1e-9)
    assert heights["exact"].keys() == heights["printed"].keys() and len(heights["exact"]) >= len(true)
    worst = max(abs(heights["exact"][k] - heights["printed"][k]) for k in heights["exact"])
    assert worst < 0.05e-6
    frame.drop(index=4000).assign(t=lambda f: [float("%.10g" % x) for x in f.t]).to_csv(
        tmp_path / "missing.csv", index=False, float_format="%.17g")
    capsys.readouterr()
    assert main(["estimate", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "m"), "--speed", "12 m/s",
                 "--quiet"]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "evenly spaced" in err[0] and not (tmp_path / "m").exists()


def _run(speed, duration: str, seed: int, high: str = "0.8 mm"):
    """A record of the sampled-nonlinear bench truth (the vehicle's mass and amplifier drawn within
    10 %, the example bench's logger with 1 % gain errors and an exact tachometer): the record and
    the joints' true (rail, position, height)."""
    import tomllib
    from pathlib import Path

    from maglevsim.records import Record
    from maglevsim.scenario.model import Scenario
    from maglevsim.scenario.run import run_scenario

    base = tomllib.loads((Path(__file__).resolve().parents[2] / "examples" / "bench_base.toml").read_text())
    base["run"].update(duration=duration, sample_rate="10 kHz", speed=speed, start="0 m")
    base["guideway"]["joints"] = [{"rail": rail, "spacing": sp, "first": first, "seed": s,
                                   "height": {"uniform": ["0.1 mm", high]}}
                                  for rail, sp, first, s in (("left", "12.00713 m", "6.0037 m", 3 + seed),
                                                             ("right", "13.4917 m", "10.00291 m", 40 + seed))]
    base["noise"]["logger"].update(speed_gain_error=0.0, speed_noise="0 m/s")
    rng = np.random.default_rng(seed)
    base["vehicle"].update(m=f"{150 * rng.uniform(0.9, 1.1):.4g} kg", f_amp=f"{1500 * rng.uniform(0.9, 1.1):.4g} Hz")
    run = run_scenario(Scenario.from_dict(base, where="test"))
    m = run.measured
    rec = Record(m.t, {n[:-5]: m[n] for n in m.outputs if n.endswith("_meas") and n != "speed_meas"},
                 m["speed_meas"], 0.0, "long")
    return rec, [(j.rail, j.position, j.height) for j in run.joints]


def _matched(est, true):
    """(true position, estimated joint) pairs on the same rail within 0.1 m, over the profile's stretch."""
    lo, hi = est.x[0] + 1.0, est.x[-1] - 1.0
    pairs, used = [], set()
    for rail, x, _ in true:
        if not lo < x < hi:
            continue
        near = [(abs(j.x - x), k) for k, j in enumerate(est.joints) if j.rail == rail and k not in used
                and abs(j.x - x) < 0.1]
        if near:
            k = min(near)[1]
            used.add(k)
            pairs.append((x, est.joints[k]))
    return pairs, sum(1 for _, x, _ in true if lo < x < hi)


@pytest.mark.slow
def test_a_minute_long_record_keeps_its_positions():
    """60 s at 20 m/s (1.2 km) of the sampled-nonlinear truth, the estimator told the nominal vehicle.
    With the exact speed told exact (tolerance 0), it is used as given: every joint is found and
    lands within 20 mm of where it is (the joints' own timing only), with no error bar from the
    speed. With a tachometer 0.2 % fast (2.4 m at the end) and that tolerance told, the scale is
    estimated per window of 200 m from the front-to-rear lag: the joints land within 3 of their own
    error bars (``x_std``, which grows with the distance from the start), and within 40 mm."""
    from maglevsim.monitoring import SmootherOptions, estimate_smoother
    from maglevsim.records import Record

    rec, true = _run("20 m/s", "61 s", 5)
    assert rec.t[-1] > 60.0
    o = SmootherOptions(controller_rate="1.82 kHz")
    exact = estimate_smoother(rec, options=o.replace(speed_tolerance=0.0), calibrate="off")
    pairs, n = _matched(exact, true)
    assert n > 150 and len(pairs) >= 0.99 * n
    assert max(abs(j.x - x) for x, j in pairs) < 0.02
    assert all(j.x_std == 0.0 for _, j in pairs) and exact.info["speed_scale_used"] == 1.0
    fast = Record(rec.t, dict(rec.channels), rec.speed * 1.002, rec.start, rec.source)
    est = estimate_smoother(fast, options=o.replace(speed_tolerance=0.002), calibrate="off")
    pairs, n = _matched(est, true)
    assert len(pairs) >= 0.99 * n
    err = np.array([j.x - x for x, j in pairs])
    sd = np.array([j.x_std for _, j in pairs])
    assert np.all(np.abs(err) <= 3 * sd) and np.max(np.abs(err)) < 0.04
    order = np.argsort([j.x for _, j in pairs])
    assert np.all(np.diff(sd[order]) >= -1e-9) and sd[order][0] < 0.2 * sd[order][-1]
    windows = est.info["speed_scale_windows"]
    assert len(windows) == 6 and all(abs(w["used"] * 1.002 - 1) < 2e-4 for w in windows)


def _scale_and_rest(pairs, true):
    """The heights' common relative error (the least-squares scale of the errors on the true heights)
    and the RMS [m] of what it leaves."""
    height = {(rail, round(x, 6)): h for rail, x, h in true}
    h = np.array([height[j.rail, round(x, 6)] for x, j in pairs])
    e = np.array([j.height for _, j in pairs]) - h
    k = float(h @ e / (h @ h))
    return k, float(np.sqrt(np.mean((e - k * h) ** 2))), float(np.sqrt(np.mean(e ** 2)))


@pytest.mark.slow
def test_a_long_records_heights_are_off_by_one_scale_and_nothing_grows_along_it():
    """12.5 s at 30 m/s (375 m) of the sampled-nonlinear truth, the vehicle drawn within 10 %, the
    example bench's logger (1 % gain errors) and its accelerometers' drifting bias, estimated as the
    method ``model`` told the nominal vehicle, the calibration reading all of it: length costs the
    heights nothing. Their error is one scale for the whole record, the mean of the sensors' log
    gain errors, which no relation of the record determines (on this draw of the gains 0.7 %, and
    0.86 % on the record's first 4 s alone: one draw of the heights' floor, whatever the length);
    the scale of each third of the joints is within 0.25 % of the whole's (0.13 % measured), and
    what the scale leaves is within 1.5 um RMS (the gaps' noise and the corners' own gains: 1.2 um
    measured)."""
    from maglevsim.monitoring import SmootherOptions, estimate_smoother

    rec, true = _run("30 m/s", "12.5 s", 7, high="0.5 mm")
    est = estimate_smoother(rec, options=SmootherOptions(controller_rate="1.82 kHz", speed_tolerance=0.0))
    pairs, n = _matched(est, true)
    assert n > 50 and len(pairs) == n
    scale, rest, _ = _scale_and_rest(pairs, true)
    assert rest < 1.5e-6
    order = sorted(pairs, key=lambda p: p[0])
    for third in (order[:n // 3], order[n // 3:2 * n // 3], order[2 * n // 3:]):
        assert abs(_scale_and_rest(third, true)[0] - scale) < 2.5e-3
