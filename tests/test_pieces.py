"""The compiled loops run in pieces: results independent of the cuts, progress, Ctrl-C honoured.

References: the same loop run in one piece (cuts of 1 and 7 steps give the same numbers bit for
bit: every quantity a step reads is carried between the pieces), the textbook predictor written
here in plain numpy, and a real ``maglevsim run`` in a subprocess interrupted with SIGINT.
"""

import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import maglevsim as ms
from maglevsim import _pieces
from maglevsim.fidelity import UnphysicalMagnetWarning, simulate_model, stepping
from maglevsim.monitoring.smoother import kalman

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _quiet_magnet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnphysicalMagnetWarning)
        yield


def test_pieces_cover_the_range_once_in_order():
    for total, size in ((10, 3), (9, 3), (1, 5), (0, 4)):
        got = list(_pieces.pieces(total, size=size))
        assert got[0][0] == 0 and got[-1][1] == total
        assert all(a[1] == b[0] for a, b in zip(got, got[1:]))
        assert all(b - a == size for a, b in got[:-1])
    assert list(_pieces.pieces(0)) == [(0, 0)]                    # one empty piece: the loop's start runs
    # sized to the time a piece takes: pieces of no work grow 4x each
    sizes = [b - a for a, b in _pieces.pieces(10**9, first=10)][:4]
    assert sizes == [10, 40, 160, 640]


def _cut(monkeypatch, module, size):
    """Pieces of ``size`` steps in ``module``'s loops, whatever they ask for."""
    def fixed(total, **kw):
        kw["size"] = size
        return _pieces.pieces(total, **kw)
    monkeypatch.setattr(module, "pieces", fixed)


@pytest.mark.parametrize("model", ["sampled", "nonlinear", "sampled-nonlinear"])
@pytest.mark.parametrize("case", ["jump", "contact"])
def test_fidelity_stepping_cut_into_pieces_is_bit_identical(params, monkeypatch, model, case):
    if case == "jump":           # 2 sub-steps per output (the 0.1 ms default step on a 0.2 ms grid)
        t = np.arange(0.0, 0.1, 2e-4)
        h = ms.jump(t, corner=2, height=0.5e-3, start=0.02, speed=0.2)
        kw = {}
    else:                        # a stop at contact inside a piece
        t = np.arange(0, 0.003, 1e-4)
        h = ms.jump(t, 1, -5e-3, 0.001, 100.0)
        kw = {"contact_gap": 1e-3}
    whole = simulate_model(model, params, t, h, **kw)
    for size in (1, 7):
        _cut(monkeypatch, stepping, size)
        calls = []
        cut = simulate_model(model, params, t, h, progress=lambda done, total: calls.append((done, total)), **kw)
        assert np.array_equal(cut.y, whole.y) and np.array_equal(cut.t, whole.t)
        assert np.array_equal(cut.x_final, whole.x_final)
        assert [(e.kind, e.corner, e.time) for e in cut.events] == [(e.kind, e.corner, e.time) for e in whole.events]
        done = [d for d, _ in calls]
        assert done == sorted(done) and all(n == t.size for _, n in calls)
        if case == "jump":
            assert len(calls) == -(-(t.size - 1) * 2 // size) and done[-1] == t.size     # 2 sub-steps an output
        else:
            assert whole.stopped and cut.stopped


def test_smoother_passes_cut_into_pieces_are_bit_identical_and_the_predictor(monkeypatch):
    rng = np.random.default_rng(3)
    n, ny, N = 5, 2, 400
    F = 0.9 * np.linalg.qr(rng.standard_normal((n, n)))[0]
    H = rng.standard_normal((ny, n))
    gains = kalman.steady_gains(F, H, 0.1 * np.eye(n), np.array([0.5, 0.2]))
    y = rng.standard_normal((N, ny))
    rows = [0, 3]
    e, xr = kalman.predict(gains, H, y, rows)
    xs = kalman.smooth_rows(gains, e, xr, rows)
    # the textbook predictor x-[k+1] = Phi x-[k] + F K y[k], in numpy
    x, e_ref = np.zeros(n), np.empty_like(y)
    for k in range(N):
        e_ref[k] = y[k] - H @ x
        x = gains.Phi @ x + gains.FK @ y[k]
    assert np.allclose(e, e_ref, rtol=1e-12, atol=1e-12)
    for size in (1, 7, 64):
        calls = []
        e2, xr2 = kalman.predict(gains, H, y, rows, chunk=size, progress=lambda d, t: calls.append(d))
        xs2 = kalman.smooth_rows(gains, e2, xr2, rows, chunk=size)
        assert np.array_equal(e2, e) and np.array_equal(xr2, xr) and np.array_equal(xs2, xs)
        assert calls[-1] == N and len(calls) == -(-N // size)


SAMPLED = """
[run]
duration = "60 s"
sample_rate = "2 kHz"
speed = "20 m/s"

[guideway.joints]
spacing = "12 m"
height = "0.2 mm"
seed = 3

[model]
kind = "sampled"
sample_rate = "500 kHz"
"""


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(ms.__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("TQDM_DISABLE", None)
    return env


def test_ctrl_c_ends_a_long_sampled_run_within_two_seconds(tmp_path):
    """``maglevsim run`` of a sampled model for minutes (3e7 controller steps), on a terminal: its progress bar appears, and
    SIGINT ends it within 2 s with the one line, writing nothing."""
    (tmp_path / "long.toml").write_text(SAMPLED)
    out = tmp_path / "out"
    master, slave = pty.openpty()
    # a child inherits an ignored SIGINT through exec: start it with the default, as a shell does
    proc = subprocess.Popen([sys.executable, "-m", "maglevsim.cli", "run", str(tmp_path / "long.toml"), "--out",
                             str(out), "--no-plots"], stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL,
                            env=_env(), cwd=tmp_path, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # the parent keeps its copy of the terminal's slave side open to the end: the child's last lines
    # stay readable on the master after the child has exited (with no slave open, Linux may answer
    # EIO before the buffered output is read)
    text = b""

    def read(timeout: float) -> bytes:
        ready, _, _ = select.select([master], [], [], timeout)
        return os.read(master, 65536) if ready else b""

    try:
        deadline = time.monotonic() + 240
        while not re.search(rb"simulating: +\d+%", text):
            if time.monotonic() > deadline or proc.poll() is not None:
                pytest.fail(f"no progress bar: {text.decode(errors='replace')!r}")
            text += read(0.1)
        assert b"simulating" in text                           # the bar of the sampled model's stepping
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
        took = time.monotonic() - sent
        rest = b""
        while True:                                             # what the child wrote, to the end
            data = read(0.5)
            if not data:
                break
            rest += data
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(slave)
        os.close(master)
    err = (text + rest).decode(errors="replace").replace("\r", "\n")
    lines = [ln for ln in err.splitlines() if ln.startswith("maglevsim")]
    assert code == 130 and took < 2.0, (code, took, err)
    assert lines[-1] == "maglevsim run: interrupted" and "Traceback" not in err, err
    assert proc.stdout.read() == b""
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]
