import os

# One BLAS thread in every test process and in every process a test starts (set before numpy is
# imported; a value given in the environment is kept): the tests' matrices are small, and with one
# test worker per core the BLAS library's own threads only contend for the cores. OpenBLAS's idle
# threads wait by spinning, which on a loaded machine costs more than the threads gain.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import signal  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# Python's own Ctrl-C handler in every test process, whatever the shell that started the tests left:
# a shell without job control starts a background command with SIGINT ignored, and the tests of
# Ctrl-C (a command's, a plug-in's) are about the handler a user's terminal gives.
signal.signal(signal.SIGINT, signal.default_int_handler)

from maglevsim import Parameters, closed_loop  # noqa: E402

# `-n auto` (pyproject.toml's addopts) starts one test worker per core this process may run on, at
# most MAX_WORKERS: many tests start worker processes of their own (campaigns, Dask clusters), so
# more test workers than that only add contention on a large machine.
MAX_WORKERS = 8


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, min(cores, MAX_WORKERS))


def pytest_configure(config):
    """Compile the package's numba kernels once, in pytest's controlling process, before the test
    workers start.

    numba keeps each compiled kernel on disk (``maglevsim._jit``); but on a fresh install the cache
    is empty, and every test worker and every process a test starts (campaign workers, command
    lines) compiles the same kernels side by side until one of them has written it. Running the
    kernels here first, on a short sampled-data run, its estimate, a linear batch and the line's
    change detector, leaves the cache written for all of them. On a warm cache this loads the
    kernels and costs a few seconds. Without test workers (``-n 0``) nothing is done: one process
    compiles each kernel once as the tests reach it.
    """
    if hasattr(config, "workerinput") or not config.pluginmanager.hasplugin("xdist"):
        return
    if config.getoption("numprocesses", None) in (None, 0, "0"):
        return
    _compile_kernels()


def _compile_kernels():
    import contextlib
    import io
    import tempfile
    from pathlib import Path

    from maglevsim import jump, simulate
    from maglevsim.cli import main
    from maglevsim.line.fusion import cusum

    base = Path(__file__).resolve().parents[1] / "examples" / "bench_base.toml"
    with tempfile.TemporaryDirectory(prefix="maglevsim-kernels-") as tmp:
        scenario = Path(tmp) / "scenario.toml"
        scenario.write_text(base.read_text().replace('duration = "10 s"', 'duration = "1 s"'))
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            for argv in (["run", str(scenario), "--out", f"{tmp}/run", "--no-plots"],
                         ["estimate", f"{tmp}/run/measured.csv", "--out", f"{tmp}/est"]):
                if main(argv) != 0:
                    raise RuntimeError(f"compiling the kernels: maglevsim {' '.join(argv)} failed")
    loop = closed_loop(Parameters.paper())
    t = np.arange(2000) * 1e-4
    h = jump(t, corner=1, height=1e-4, start=0.05, speed=20.0)
    simulate(loop, t, h)
    simulate(loop, t, np.stack([h, h]))
    cusum(np.zeros(50))


@pytest.fixture(scope="session")
def params():
    return Parameters.paper()


@pytest.fixture(scope="session")
def loop(params):
    return closed_loop(params)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
