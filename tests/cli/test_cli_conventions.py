"""Conventions of a command-line tool: ``--version``, progress bars only on a terminal, ``--quiet``,
``--out`` onto an existing file. The terminal is a real pty: the command runs on it as a subprocess
once (:func:`cli`, the bar on a terminal of a given size), and otherwise in this process with its
stderr on the pty (:func:`cli_on_a_terminal`); the other commands run in this process
(:func:`cli_here`), a campaign's worker processes included."""

import contextlib
import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios
import threading
import tomllib
from pathlib import Path

import pytest

import maglevsim
from maglevsim.cli import main

ROOT = Path(__file__).resolve().parents[2]

BASE = """
[run]
duration = "0.2 s"
sample_rate = "2 kHz"
speed = "20 m/s"

[guideway.joints]
spacing = "5 m"
height = "0.3 mm"
seed = 3

[noise]
gap = "2 um"
current = "10 mA"
acceleration = "0.02 m/s^2"
seed = 5
"""

CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = 6
seed = 1

[vary]
"run.speed" = { uniform = ["5 m/s", "30 m/s"] }
"""

# a jump of -6 mm at 20 m/s closes the linear model's gap: two RangeWarnings (run_text of test_ranges.py)
WARNED = """
[run]
duration = "0.5 s"
sample_rate = "10 kHz"

[[jump]]
corner = 2
height = "-6 mm"
start = "0.1 s"
speed = "20 m/s"
"""


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(maglevsim.__file__).resolve().parents[1]) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("TQDM_DISABLE", None)
    return env


def cli(*args, cwd, stderr_pty=False, size=None):
    """Run ``maglevsim ARGS``; its exit code, stdout and stderr (stderr on a pty if asked, of ``size``
    (lines, columns), else one that reports no size, 0 x 0)."""
    argv = [sys.executable, "-m", "maglevsim.cli", *map(str, args)]
    if not stderr_pty:
        r = subprocess.run(argv, capture_output=True, text=True, env=_env(), cwd=cwd, timeout=300)
        return r.returncode, r.stdout, r.stderr
    master, slave = _terminal(size)
    try:
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL, env=_env(),
                                cwd=cwd)
    finally:
        os.close(slave)
    chunks: list = []
    try:
        _drain(master, chunks)
    finally:
        os.close(master)
    out = proc.stdout.read().decode()
    proc.stdout.close()
    return proc.wait(timeout=300), out, b"".join(chunks).decode(errors="replace")


def _terminal(size=None) -> tuple[int, int]:
    """A pty's two ends (master, slave), the slave's size ``size`` (lines, columns) if given, else 0 x 0."""
    master, slave = pty.openpty()
    if size is not None:
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", *size, 0, 0))
    return master, slave


def _drain(master: int, chunks: list) -> None:
    """Read the pty's master end until every end of its slave is closed."""
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:                                    # EIO: every end of the pty's slave is closed
            return
        if not data:
            return
        chunks.append(data)


def cli_on_a_terminal(monkeypatch, *args, cwd, size=None):
    """``maglevsim ARGS`` in this process, in ``cwd``, with its stderr on a pty (of ``size``, as
    :func:`cli`); its exit code, stdout and what the terminal received."""
    master, slave = _terminal(size)
    chunks: list = []
    reader = threading.Thread(target=_drain, args=(master, chunks), daemon=True)
    reader.start()
    monkeypatch.chdir(cwd)
    out = io.StringIO()
    try:
        with open(slave, "w", encoding="utf-8") as terminal:
            assert terminal.isatty()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(terminal):
                try:
                    code = main([str(a) for a in args])
                except SystemExit as exc:             # argparse's errors
                    code = exc.code
    finally:
        reader.join(30)
        os.close(master)
    return code, out.getvalue(), b"".join(chunks).decode(errors="replace")


def cli_here(capsys, monkeypatch, *args, cwd):
    """``maglevsim ARGS`` in this process, in ``cwd``; its exit code, stdout and stderr (stderr is
    not a terminal, as with :func:`cli` without a pty)."""
    monkeypatch.chdir(cwd)
    capsys.readouterr()
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:                     # argparse's --version and errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def campaign(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    return tmp_path / "c.toml"


def test_version_is_the_packages(capsys, monkeypatch):
    expected = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    code, out, err = cli_here(capsys, monkeypatch, "--version", cwd=ROOT)
    assert (code, out, err) == (0, f"maglevsim {expected}\n", "")


@pytest.mark.parametrize("size", [None, (30, 100)])
def test_progress_bar_on_a_terminal_only(campaign, tmp_path, size, capsys, monkeypatch):
    if size is not None:
        # the command's own process on a terminal of 30 x 100: the bar, within its width
        code, out, err = cli("campaign", campaign, "--out", tmp_path / "tty.h5", "--workers", "1", cwd=tmp_path,
                             stderr_pty=True, size=size)
    else:
        # a terminal that reports no size (0 x 0)
        code, out, err = cli_on_a_terminal(monkeypatch, "campaign", campaign, "--out", tmp_path / "tty.h5",
                                           "--workers", "1", cwd=tmp_path)
    assert code == 0, err
    assert "\r" in err and "6/6" in err and "scenario" in err            # tqdm's bar, redrawn in place
    if size is not None:
        assert max(len(line) for line in err.replace("\r", "\n").splitlines()) <= 100
        return
    code, out, err = cli_here(capsys, monkeypatch, "campaign", campaign, "--out", tmp_path / "pipe.h5", "--workers",
                              "1", cwd=tmp_path)
    assert code == 0 and err == ""                                       # a pipe or a log file: no bar
    assert "6 of 6 scenarios" in out


@pytest.mark.parametrize("where", ["before", "after"])
def test_quiet_drops_the_bar_on_a_terminal(campaign, tmp_path, where, monkeypatch):
    args = ["campaign", campaign, "--out", tmp_path / "q.h5", "--workers", "1"]
    args = ["--quiet", *args] if where == "before" else [*args, "-q"]
    code, out, err = cli_on_a_terminal(monkeypatch, *args, cwd=tmp_path)
    assert code == 0 and err == "" and "6 of 6 scenarios" in out


def test_a_campaign_s_warnings_come_back_from_its_worker_processes_as_lines(tmp_path, capsys, monkeypatch):
    """A scenario's warnings, raised in a worker process, are printed by the command as its own
    one-line warnings, the same lines as with the scenarios run in the command's process (not
    Python's raw two-line form, which names a source line); ``-q`` drops them."""
    (tmp_path / "base.toml").write_text(WARNED + '[noise]\nseed = 1\ngap = "2 um"\n')
    (tmp_path / "c.toml").write_text('[campaign]\nbase = "base.toml"\nscenarios = 2\nseed = 1\n')
    said = {}
    for workers in ("1", "2"):
        code, out, err = cli_here(capsys, monkeypatch, "campaign", tmp_path / "c.toml", "--out",
                                  tmp_path / f"w{workers}.h5", "--workers", workers, cwd=tmp_path)
        lines = err.splitlines()
        assert code == 0 and "2 of 2 scenarios" in out, err
        assert lines and all(line.startswith("maglevsim campaign: warning: ") for line in lines), err
        said[workers] = sorted(lines)
    assert said["1"] == said["2"]
    code, out, err = cli_here(capsys, monkeypatch, "campaign", tmp_path / "c.toml", "--out", tmp_path / "q.h5",
                              "--workers", "2", "-q", cwd=tmp_path)
    assert code == 0 and err == "" and "2 of 2 scenarios" in out


def test_quiet_drops_notes_and_warnings_not_errors(tmp_path, capsys, monkeypatch):
    (tmp_path / "s.toml").write_text(WARNED)
    code, _, err = cli_here(capsys, monkeypatch, "run", tmp_path / "s.toml", "--out", tmp_path / "loud", "--no-plots",
                            cwd=tmp_path)
    lines = err.splitlines()
    assert code == 0 and len(lines) >= 2 and all(line.startswith("maglevsim run: warning: ") for line in lines)
    code, _, err = cli_here(capsys, monkeypatch, "run", tmp_path / "s.toml", "--out", tmp_path / "quiet", "--no-plots",
                            "--quiet", cwd=tmp_path)
    assert code == 0 and err == "" and (tmp_path / "quiet" / "manifest.json").is_file()
    code, _, err = cli_here(capsys, monkeypatch, "run", tmp_path / "missing.toml", "--out", tmp_path / "x", "-q",
                            cwd=tmp_path)
    assert code == 2 and err.count("\n") == 1 and err.startswith("maglevsim run: error: ") and "missing.toml" in err


@pytest.mark.parametrize("command", [["paper"], ["run", "s.toml"], ["analyze", "--no-sweep"], ["compare-models"],
                                     ["validate", "r.csv", "--scenario", "s.toml"],
                                     ["estimate", "r.csv"], ["campaign", "c.toml"]])
def test_out_onto_an_existing_file_is_one_line_naming_out(tmp_path, command, capsys, monkeypatch):
    (tmp_path / "s.toml").write_text(WARNED)
    (tmp_path / "r.csv").write_text("t,g1\n0,0\n")
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    (tmp_path / "base.toml").write_text(BASE)
    target = tmp_path / "taken"
    target.write_bytes(b"someone's notes\n")
    code, out, err = cli_here(capsys, monkeypatch, *command, "--out", "taken", cwd=tmp_path)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert err.startswith(f"maglevsim {command[0]}: error: --out taken: ") and "Errno" not in err
    assert target.read_bytes() == b"someone's notes\n"


def test_an_interrupt_while_the_bar_draws_leaves_the_next_line_on_its_own():
    """A Ctrl-C whose KeyboardInterrupt lands as the bar's write returns (the text is out, tqdm has not
    noted it drew, the usual moment when a user answers the bar just drawn): the bar's line is
    ended, so the command's ``interrupted`` line starts a line of its own."""
    import io

    from maglevsim.cli.common import progress_bar

    class Terminal(io.StringIO):
        interrupted = False

        def isatty(self):
            return True

        def write(self, text):
            n = super().write(text)
            if "%" in text and not self.interrupted:   # the interrupt, as the first bar's write returns
                self.interrupted = True
                raise KeyboardInterrupt
            return n

    stream = Terminal()
    with pytest.raises(KeyboardInterrupt):
        with progress_bar("simulating", stream=stream) as bar:
            bar(10, 100)
    stream.write("maglevsim run: interrupted\n")
    lines = stream.getvalue().replace("\r", "\n").splitlines()
    assert stream.interrupted and "simulating" in stream.getvalue()
    assert lines[-1] == "maglevsim run: interrupted"
