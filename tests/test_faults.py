"""Faults for real: SIGKILL and SIGINT at chosen moments of ``run``, ``analyze`` and ``paper``, a
read-only target and a full disk (a real tmpfs).

The signal is sent by the command to itself from inside a chosen call, never after a sleep: the
child process, before it runs the command, installs ``FAULT`` below, which wraps ``os.replace``
(the last step of every :func:`maglevsim.io.atomic_write`: the k-th call is the k-th file, the
manifest last) or the step that puts the finished folder in place. After each, ``--out`` holds
nothing or a complete folder (its manifest verified against the bytes), and a rerun gives the same
files, byte for byte, as an uninterrupted run.

The child is forked from the test's process, which has the package and its libraries imported
already (a new interpreter spends about 3 s of CPU importing them before the command starts, 18
times): it is a process of its own, which the signal kills or interrupts as it would the
``maglevsim`` command, and whose exit status and stderr are the command's. The installed command's
own start (``python -m maglevsim``) is run by tests/cli/test_cli.py.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from maglevsim.cli import main
from maglevsim.io import MANIFEST, check_output

pytestmark = pytest.mark.slow          # real processes, signals and file systems: seconds each

FAULT = """\
import os, re, signal

_spec = os.environ.get("MAGLEVSIM_TEST_FAULT")
if _spec:
    _where, _k, _when, _sig = _spec.split(":")
    _k, _sig, _count = int(_k), getattr(signal, "SIG" + _sig), [0]

    def _wrap(call, *args):
        _count[0] += 1
        if _count[0] != _k:
            return call(*args)
        if _when == "before":
            os.kill(os.getpid(), _sig)
        result = call(*args)
        if _when == "after":
            os.kill(os.getpid(), _sig)
        return result

    if _where == "replace":             # the k-th file written by maglevsim.io.atomic_write
        _tmp, _replace = re.compile(r"^\\..+\\.\\d+-[0-9a-f]{8}\\.tmp$"), os.replace
        def replace(src, dst, *a, **kw):
            if _tmp.match(os.path.basename(os.fspath(src))):
                return _wrap(lambda: _replace(src, dst, *a, **kw))
            return _replace(src, dst, *a, **kw)
        os.replace = replace
    else:
        import maglevsim.io.folders as _io
        if _where == "folder":          # the finished folder put in place
            _put = _io._put_in_place
            _io._put_in_place = lambda tmp, target: _wrap(_put, tmp, target)
        elif _where == "exchange":      # the atomic swap with a previous output
            _exchange = _io._exchange
            _io._exchange = lambda a, b: _wrap(_exchange, a, b)
        elif _where == "aside":         # no swap: between moving the previous output aside and the new in
            _io._RENAMEAT2, _rename = None, os.rename
            def rename(src, dst, *a, **kw):
                if ".old-" in os.path.basename(os.fspath(dst)):
                    return _wrap(lambda: _rename(src, dst, *a, **kw))
                return _rename(src, dst, *a, **kw)
            os.rename = rename
"""

SCENARIO = """\
[run]
duration = "0.6 s"
sample_rate = "2 kHz"
speed = "20 m/s"
start = "0 m"
[[guideway.joint]]
rail = "left"
position = "3 m"
height = "0.5 mm"
"""

#: ``run`` writes its CSV files and no figures: its faults fall on the CSV files and the manifest, and
#: ``analyze`` and ``paper`` write their figures through the same atomic writes.
COMMANDS = {
    "run": lambda d, out, *extra: ["run", str(d / "s.toml"), "--out", str(out), "--no-plots", *extra],
    "analyze": lambda d, out, *extra: ["analyze", "--out", str(out), "--no-sweep", *extra],
    "paper": lambda d, out, *extra: ["paper", "--out", str(out), *extra],
}
#: Files (the manifest included) each command writes, so replace:LAST is the manifest.
N_FILES = {"run": 4, "analyze": 7, "paper": 4}


def _files(folder: Path) -> dict[str, bytes]:
    """Every file's bytes, the manifest without its time."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            data = p.read_bytes()
            if p.name == MANIFEST:
                m = json.loads(data)
                m.pop("created")
                data = json.dumps(m, sort_keys=True).encode()
            out[p.relative_to(folder).as_posix()] = data
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Each command's files from an uninterrupted run (in this process)."""
    d = tmp_path_factory.mktemp("reference")
    (d / "s.toml").write_text(SCENARIO)
    refs = {}
    for name, args in COMMANDS.items():
        with contextlib.redirect_stdout(open(os.devnull, "w")):
            assert main(args(d, d / name)) in (0, 1)
        refs[name] = _files(d / name)
        assert len(refs[name]) == N_FILES[name] and check_output(d / name).complete
    with contextlib.redirect_stdout(open(os.devnull, "w")):
        assert main(COMMANDS["run"](d, d / "run-h5", "--format", "h5")) == 0
    refs["run-h5"] = _files(d / "run-h5")
    return d, refs


def _interrupted(d: Path, argv: list[str], fault: str):
    """Run the CLI in a child process that signals itself at ``fault``; its exit code (``-N`` when
    killed by signal N) and stderr.

    The child is forked from this process (see the module's docstring) and runs ``FAULT``, then
    ``maglevsim ARGV`` with Python's own Ctrl-C handler, as a shell starts the command; its
    stdout goes to /dev/null, its stderr to a pipe read here."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:                                                 # the child: never returns
        code = 1
        try:
            os.close(read_end)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(write_end, 2)
            sys.stdout = open(1, "w", closefd=False)       # noqa: SIM115 - the child's streams, to its end
            sys.stderr = open(2, "w", closefd=False)       # noqa: SIM115
            signal.signal(signal.SIGINT, signal.default_int_handler)
            os.environ["MAGLEVSIM_TEST_FAULT"] = fault
            exec(compile(FAULT, "FAULT", "exec"), {"__name__": "fault"})      # noqa: S102 - the test's own code
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:                                    # noqa: BLE001 - reported on the child's stderr
            import traceback
            traceback.print_exc()
        finally:
            with contextlib.suppress(BaseException):
                sys.stdout.flush()
                sys.stderr.flush()
            os._exit(code if isinstance(code, int) else 1)
    os.close(write_end)
    err, deadline = b"", time.monotonic() + 600
    with os.fdopen(read_end, "rb") as pipe:                  # to its end: the child's exit closes it
        while time.monotonic() < deadline:
            if select.select([pipe], [], [], 1.0)[0]:
                chunk = pipe.read1(65536)
                if not chunk:
                    break
                err += chunk
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise AssertionError(f"maglevsim {' '.join(argv)} did not end within 600 s")
        time.sleep(0.01)
    return os.waitstatus_to_exitcode(status), err.decode()


def _check_interrupted(code, err, sig, command):
    if sig == "KILL":
        assert code == -signal.SIGKILL, err
    else:
        assert code == 130 and err == f"maglevsim {command}: interrupted\n", (code, err)


def _stray(parent: Path, name: str) -> list[str]:
    return [p for p in os.listdir(parent) if p.startswith(f".{name}.")]


#: run at every kind of moment (a file written but not renamed, renamed, the manifest written but not
#: renamed, renamed, the folder about to be put in place, put in place); analyze and paper (slower) at
#: three of them.
CASES = [(command, fault) for command in COMMANDS for fault in (
    "replace:1:before:KILL", "replace:2:after:INT", f"replace:{N_FILES[command]}:before:KILL",
    f"replace:{N_FILES[command]}:after:INT", "folder:1:before:INT", "folder:1:after:KILL")
    if command == "run" or fault in ("replace:2:after:INT", f"replace:{N_FILES[command]}:before:KILL",
                                     "folder:1:after:KILL")]


@pytest.mark.parametrize("command, fault", CASES, ids=[f"{c}-{f.replace(':', '-')}" for c, f in CASES])
def test_an_interrupted_command_leaves_nothing_or_a_complete_folder_and_a_rerun_the_same_files(
        reference, tmp_path, command, fault):
    d, refs = reference
    out = tmp_path / "out"
    code, err = _interrupted(d, COMMANDS[command](d, out), fault)
    _check_interrupted(code, err, fault.rsplit(":", 1)[1], command)
    if fault.startswith("folder:1:after"):
        # in place before the signal: complete (its manifest's checksums hold) with the reference's files;
        # the bytes are compared after the rerun below, in this process like the reference (a child's
        # BLAS may round the last digit of a margin differently)
        assert check_output(out).complete and _files(out).keys() == refs[command].keys()
    else:
        assert not out.exists()
    if fault.endswith("INT"):
        assert _stray(tmp_path, "out") == []                       # Ctrl-C cleans up after itself
    with contextlib.redirect_stdout(open(os.devnull, "w")):
        assert main(COMMANDS[command](d, out)) in (0, 1)
    assert _files(out) == refs[command] and check_output(out).complete
    assert _stray(tmp_path, "out") == []                           # the killed run's temporaries removed


RERUN = ["exchange:1:before:KILL", "exchange:1:after:INT", "aside:1:after:KILL", "aside:1:after:INT"]


@pytest.mark.parametrize("fault", RERUN)
def test_an_interrupted_rerun_into_a_previous_output_leaves_the_old_or_the_new_folder_never_a_mix(
        reference, tmp_path, fault):
    """The previous output is an HDF5 run; the interrupted one writes CSV."""
    d, refs = reference
    out = tmp_path / "out"
    with contextlib.redirect_stdout(open(os.devnull, "w")):
        assert main(COMMANDS["run"](d, out, "--format", "h5")) == 0
    code, err = _interrupted(d, COMMANDS["run"](d, out), fault)
    _check_interrupted(code, err, fault.rsplit(":", 1)[1], "run")
    if fault == "aside:1:after:KILL":
        assert not out.exists()                    # killed between the two renames: the old one is aside
    elif fault == "exchange:1:after:INT":
        assert _files(out) == refs["run"]
    else:
        assert _files(out) == refs["run-h5"]       # the INT between the renames puts the old one back
    with contextlib.redirect_stdout(open(os.devnull, "w")):
        assert main(COMMANDS["run"](d, out)) == 0
    assert _files(out) == refs["run"] and check_output(out).complete
    assert _stray(tmp_path, "out") == []


@contextlib.contextmanager
def _disk(size: str):
    """A real tmpfs of ``size``, or a skip saying why it could not be mounted."""
    folder = Path(tempfile.mkdtemp(prefix="maglevsim-out-"))
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True,
                       text=True)
    if r.returncode:
        folder.rmdir()
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip() or r.returncode}); "
                    f"tests/test_outputs.py injects the errors instead")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)
        folder.rmdir()


def test_a_full_disk_gives_one_line_naming_the_file_and_leaves_nothing(reference, capsys):
    """paper.csv is about 9 MB; the disk has 1 MB."""
    d, _ = reference
    with _disk("1m") as disk:
        assert main(COMMANDS["paper"](d, disk / "p")) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Errno" not in err, err
        assert f"{disk / 'p' / 'paper.csv'}:" in err and "the disk is full" in err
        assert os.listdir(disk) == []


def test_a_read_only_target_gives_one_line_and_keeps_the_previous_output(reference, capsys):
    d, refs = reference
    with _disk("16m") as disk:
        with contextlib.redirect_stdout(open(os.devnull, "w")):
            assert main(COMMANDS["run"](d, disk / "out")) == 0
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        capsys.readouterr()
        assert main(COMMANDS["run"](d, disk / "out", "--format", "h5")) == 2
        assert main(COMMANDS["run"](d, disk / "new")) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 2 and all("Read-only file system" in line and "--out" in line for line in err), err
        assert _files(disk / "out") == refs["run"] and sorted(os.listdir(disk)) == ["out"]
