"""A long record estimated in chunks (:mod:`maglevsim.monitoring.smoother.chunked`) against the same
record estimated whole and against the record's truth: the same joints, heights and positions
within their stated errors, the profile within its error bar in the cores, a joint on a seam found
once; the record read by slices (:mod:`maglevsim.records.reader`) equal to the record read whole;
the progress callback, the memory check and the command line's ``--chunk``."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from maglevsim.cli import main
from maglevsim.errors import RecordError
from maglevsim.monitoring import SmootherOptions, estimate_smoother
from maglevsim.monitoring.smoother import chunked
from maglevsim.monitoring.smoother.chunked import estimate_chunked, plan_chunks
from maglevsim.parameters import Parameters
from maglevsim.records import Record, load_record
from maglevsim.records.reader import open_record

V = 20.0
#: The joints (rail, position [m], height [m]); the left one at 60 m meets the front magnets at 3 s,
#: the seam between the first two cores of 3 s.
JOINTS = (("left", 20.0, 5e-4), ("right", 33.0, -3e-4), ("left", 60.0, 4e-4), ("right", 95.0, 6e-4),
          ("left", 130.0, -4e-4), ("right", 150.0, 3e-4))
OPTIONS = SmootherOptions(anti_aliasing=False, speed_from_lag=False)


@pytest.fixture(scope="module")
def record():
    """A record of the linear model (Table 1) at 20 m/s, 8.5 s simulated at 20 kHz and point-sampled at
    2 kHz, with white noise of a seeded generator: a band-limited rail and six joints."""
    from maglevsim.inputs import cosine_step
    from maglevsim.loop import closed_loop
    from maglevsim.simulation import simulate

    p = Parameters.paper()
    fine = 20000.0
    t = np.arange(int(8.5 * fine)) / fine
    x = V * t
    waves = [(8.0, 2e-4, 0.3), (13.0, 1.5e-4, 1.1), (5.0, 1e-4, 2.0)]
    h = np.zeros((t.size, 4))
    for k, (rail, shift, lag) in enumerate((("left", 0.0, 0.0), ("left", 0.0, p.l_v), ("right", 0.7, 0.0),
                                            ("right", 0.7, p.l_v))):
        s = x - lag
        h[:, k] = sum(a * np.sin(2 * np.pi * s / L + ph + shift) for L, a, ph in waves)
        h[:, k] += sum(cosine_step(s - xj, hj, 0.02) for r, xj, hj in JOINTS if r == rail)
    chans = ("g1", "g2", "g3", "g4", "i1", "i2", "i3", "i4", "a1", "a2", "a3", "a4")
    res = simulate(closed_loop(p), t, h, outputs=chans)
    rng = np.random.default_rng(11)
    noise = {"g": 1e-6, "i": 5e-3, "a": 1e-2}
    take = slice(0, None, 10)
    y = {c: res.y[take, j] + rng.normal(0.0, noise[c[0]], t[take].size) for j, c in enumerate(chans)}
    return Record(t[take], y, V, 0.0, "linear")


@pytest.fixture(scope="module")
def both(record, tmp_path_factory):
    """The record estimated whole and in chunks of 3 s (its profile written to a file, every k-th row
    kept), and the chunked run's progress calls."""
    whole = estimate_smoother(record, options=OPTIONS, calibrate="off")
    calls = []
    path = tmp_path_factory.mktemp("chunked") / "profile.csv"
    with open(path, "w") as fh:
        parts = estimate_chunked(record, options=OPTIONS, calibrate="off", chunk=3.0, overlap=1.0, profile_file=fh,
                                 profile_points=1000, progress=lambda done, total: calls.append((done, total)))
    return whole, parts, calls, pd.read_csv(path)


def test_cores_tile_the_record():
    """The cores cover every sample once; a short last core joins the one before; windows reach past."""
    plan = plan_chunks(1000, 300, 50)
    assert [(c0, c1) for _, c0, c1, _ in plan] == [(0, 300), (300, 600), (600, 1000)]
    assert [(w0, w1) for w0, _, _, w1 in plan] == [(0, 350), (250, 650), (550, 1000)]
    assert [(c0, c1) for _, c0, c1, _ in plan_chunks(1200, 300, 50)][-1] == (900, 1200)


def test_chunks_find_the_joints_the_whole_record_finds(both):
    """Every true joint found once by both, at its position and height within each one's stated
    error; the chunked estimate's heights and positions within the two estimates' combined errors
    of the whole record's."""
    whole, parts, _, _ = both
    assert parts.info["chunks"]["count"] == 3
    key = lambda j: (j.rail, j.x)                                   # noqa: E731
    w, c = sorted(whole.joints, key=key), sorted(parts.joints, key=key)
    assert len(w) == len(c) == len(JOINTS)
    for (rail, xt, ht), jw, jc in zip(sorted(JOINTS, key=lambda j: (j[0], j[1])), w, c):
        assert jw.rail == jc.rail == rail
        for j in (jw, jc):
            assert abs(j.height - ht) < 4 * j.height_std + 0.02 * abs(ht)
            assert abs(j.x - xt) < 0.005
        assert abs(jw.height - jc.height) < 3 * math.hypot(jw.height_std, jc.height_std)
        assert abs(jw.x - jc.x) < 0.002


def test_positions_continue_across_the_seams_whatever_each_window_integrates_from(record, monkeypatch):
    """Each window integrates its own speed (scale) from its own start, so at a seam its positions may
    differ from the window before's by centimetres; they are made to continue there. A window whose
    positions are all off by a constant (5 cm more each window) therefore gives the same joints and
    profile as before, where without the continuation every core's joints would be off by its offset."""
    parts = estimate_chunked(record, options=OPTIONS, calibrate="off", chunk=3.0, overlap=1.0)
    real = chunked._estimate
    calls = []

    def offset(rec, *args, state, **kwargs):
        est = real(rec, *args, state=state, **kwargs)
        calls.append(None)
        shifted, moved = chunked._shifted(est, state, 0.05 * len(calls))
        state.update(moved)
        return shifted

    monkeypatch.setattr(chunked, "_estimate", offset)
    again = estimate_chunked(record, options=OPTIONS, calibrate="off", chunk=3.0, overlap=1.0)
    assert len(calls) == 3
    assert [j.rail for j in again.joints] == [j.rail for j in parts.joints]
    assert np.allclose([j.x for j in again.joints], [j.x + 0.05 for j in parts.joints], atol=1e-9)
    assert np.allclose(again.x, parts.x + 0.05, atol=1e-9) and np.allclose(again.profile, parts.profile)


def test_a_joint_on_a_seam_is_found_once(both):
    """The left joint at 60 m meets the front magnets at 3 s, the first seam: one joint there."""
    _, parts, _, _ = both
    assert parts.info["chunks"]["cores_s"][1][0] == pytest.approx(3.0)
    near = [j for j in parts.joints if j.rail == "left" and abs(j.x - 60.0) < 1.0]
    assert len(near) == 1


def test_chunked_profile_agrees_with_the_whole_one_in_the_cores(both, record):
    """The two profiles on one grid, the whole record's stretch, in the short and D1 wavebands.
    Farther than a window's overlap (1 s here, 20 m) from a seam, the chunked profile is the whole
    one to a tenth of the whole one's stated error in the short band and within it in D1; over the
    whole stretch, seams included, within three times it (this test's overlap is a tenth of the
    default's at 20 m/s: the seams' transient reaches into D1)."""
    from maglevsim.monitoring.bands import band_filter
    from maglevsim.monitoring.score import score_bands

    whole, parts, _, table = both
    x, profile = table.x.to_numpy(), table[["left", "right"]].to_numpy()
    assert x[0] == pytest.approx(whole.x[0]) and x[-1] == pytest.approx(whole.x[-1], abs=0.02)
    assert np.all(np.diff(x) > 0) and np.allclose(np.diff(x), V * record.dt)
    bands = (("short", 2.5 * V * record.dt, 3.0), ("D1", 3.0, 25.0))
    stated = whole.info["band_std_m"]
    for b in score_bands(x, profile, whole.x, whole.profile, bands=bands):
        assert b.rmse < 3 * stated[b.band][0 if b.rail == "left" else 1], b
    d = np.column_stack([np.interp(x, whole.x, whole.profile[:, r]) for r in range(2)]) - profile
    seams = [V * t0 for t0, _ in parts.info["chunks"]["cores_s"][1:]]
    far = np.all([np.abs(x - s) > V * 1.0 for s in seams], axis=0)
    far &= (x > x[0] + 25.0) & (x < x[-1] - 25.0)      # the band filter's ends
    for (name, lo, hi), fraction in zip(bands, (0.1, 1.0)):
        rms = np.sqrt(np.mean(band_filter(x, d, (lo, hi))[far] ** 2, axis=0))
        assert np.all(rms < fraction * np.array(stated[name])), (name, rms)


def test_progress_reaches_the_total(both, record):
    _, _, calls, _ = both
    n = record.t.size
    assert calls[0] == (0, n) and calls[-1] == (n, n)
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:])) and len(calls) == 4


def test_the_profile_written_core_by_core_is_the_one_kept(both):
    """The profile file's rows are the profile; the estimate keeps every k-th of them."""
    _, parts, _, table = both
    assert list(table.columns) == chunked.PROFILE_HEADER.split(",")
    k = parts.info["chunks"]["profile_every"]
    assert k > 1 and table.shape[0] == parts.info["chunks"]["profile_rows"]
    assert np.allclose(table.x.to_numpy()[::k], parts.x) and np.allclose(table.left.to_numpy()[::k],
                                                                            parts.profile[:, 0])


def test_the_memory_check_refuses_with_one_line_naming_the_option(record):
    with pytest.raises(RecordError) as exc:
        estimate_chunked(record, options=OPTIONS, calibrate="off", chunk=3.0, overlap=1.0, name="--chunk",
                         memory_limit=1e6)
    text = str(exc.value)
    assert "\n" not in text and text.startswith("--chunk: would hold") and "give a shorter --chunk" in text


def test_a_chunk_too_short_for_its_overlap_is_refused(record):
    with pytest.raises(Exception, match="chunk: 2 s is too short for the overlap of 1 s"):
        estimate_chunked(record, options=OPTIONS, calibrate="off", chunk=2.0, overlap=1.0)


@pytest.mark.parametrize("kind", ["csv", "h5"])
def test_slices_of_a_file_are_the_whole_record_s(record, tmp_path, kind):
    """Overlapping slices read in order (a CSV) or not (HDF5): the samples and the tachometer's position
    of the record read whole."""
    n = record.t.size
    speed = V * (1 + 0.01 * np.sin(record.t))
    frame = {"t": record.t, **{c: record.channels[c] for c in ("g1", "a2")}, "speed": speed}
    path = tmp_path / f"r.{kind}"
    if kind == "csv":
        pd.DataFrame(frame).to_csv(path, index=False, float_format="%.17g")
    else:
        import h5py

        with h5py.File(path, "w") as f:
            for c, v in frame.items():
                f[c] = v
    whole = load_record(path, start="7 m")
    with open_record(path, start="7 m") as reader:
        assert reader.streamed and reader.n == n and reader.dt == pytest.approx(whole.dt)
        spans = [(0, 5000), (4000, 11000), (10500, n)] + ([(2000, 3000)] if kind == "h5" else [])
        for k0, k1 in spans:
            part = reader.read(k0, k1)
            assert np.array_equal(part.t, whole.t[k0:k1])
            assert np.array_equal(part.channels["a2"], whole.channels["a2"][k0:k1])
            assert part.start == pytest.approx(whole.x_front()[k0], abs=1e-9)


def test_estimate_chunk_on_the_command_line(record, tmp_path, capsys, monkeypatch):
    """``--chunk`` with a unit: the record estimated in chunks, ``estimate.json`` says how; a bad value,
    a chunk shorter than its overlap, or a whole record (``--chunk off``) beyond the memory limit: one
    line naming ``--chunk``, exit 2, nothing written."""
    path = tmp_path / "r.csv"
    pd.DataFrame({"t": record.t, **record.channels}).to_csv(path, index=False, float_format="%.17g")
    base = ["estimate", str(path), "--speed", "20 m/s", "--calibrate", "off", "--logger", "hold", "--quiet"]
    for bad, said in (("3 parsecs", "--chunk"), ("-1 s", "--chunk: expected a value > 0"),
                      ("3 s", "--chunk: 3 s is too short for the overlap")):
        out = tmp_path / "bad"
        assert main(base + ["--out", str(out), "--chunk", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0] and not out.exists()
    import maglevsim.ranges

    with monkeypatch.context() as m:                 # the whole record at once, checked before it is read
        m.setattr(maglevsim.ranges, "memory_limit", lambda: 1e6)
        assert main(base + ["--out", str(tmp_path / "whole"), "--chunk", "off"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--chunk: would hold" in err[0] and "give --chunk" in err[0]
        assert not (tmp_path / "whole").exists()
    monkeypatch.setattr(chunked, "LONG_WAVE", 0.0)                # an overlap of 1 s at 20 m/s
    out = tmp_path / "est"
    assert main(base + ["--out", str(out), "--chunk", "3000 ms"]) == 0
    meta = json.loads((out / "estimate.json").read_text())
    assert meta["chunks"]["count"] == 3 and meta["chunks"]["chunk_s"] == 3.0 and meta["chunks"]["overlap_s"] == 1.0
    joints = pd.read_csv(out / "joints.csv")
    assert sorted(zip(joints.rail, joints.x.round(1))) == sorted((r, x) for r, x, _ in JOINTS)
    profile = pd.read_csv(out / "profile.csv")
    assert profile.shape[0] == meta["chunks"]["profile_rows"] and (out / "estimate.png").is_file()
