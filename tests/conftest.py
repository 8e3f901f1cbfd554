import os

# One BLAS thread in every test process and in every process a test starts (set before numpy is
# imported; a value given in the environment is kept): the tests' matrices are small, and with one
# test worker per core the BLAS library's own threads only contend for the cores. OpenBLAS's idle
# threads wait by spinning, which on a loaded machine costs more than the threads gain.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import contextlib  # noqa: E402
import signal  # noqa: E402
import threading  # noqa: E402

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


#: Compile (or load) the kernels into numba's disk cache: one call of a digital model compiles the
#: exponential stepping's (about 10 s on a core), a small Kalman smoother the estimator's (about 3 s),
#: a single and a batched linear run the simulator's and two short series the line's change
#: detectors' (about 3 s), which every test process and every process a test starts would otherwise pay at once in a fresh
#: install.
_WARM_KERNELS = ("""
import numpy as np
import maglevsim as ms
from maglevsim.fidelity import simulate_model
t = np.arange(0, 0.02, 1e-4)
simulate_model("sampled-nonlinear", ms.Parameters.paper(), t, ms.jump(t, corner=2, height=1e-4, start=0.01, speed=0.2))
""", """
import numpy as np
from maglevsim.monitoring.smoother.kalman import predict, smooth_rows, steady_gains
F, H = np.array([[1.0, 0.01], [0.0, 0.99]]), np.array([[1.0, 0.0]])
gains = steady_gains(F, H, np.diag([1e-6, 1e-4]), np.array([[1e-2]]))
y = np.random.default_rng(1).normal(size=(200, 1))
e, xr = predict(gains, H, y, [0, 1])
smooth_rows(gains, e, xr, [0, 1])
""", """
import numpy as np
import maglevsim as ms
from maglevsim.line.fusion import cusum, ramp_glr
loop = ms.closed_loop(ms.Parameters.paper())
t = np.arange(0, 0.02, 1e-4)
h = ms.jump(t, corner=2, height=1e-4, start=0.01, speed=0.2)
for hold in ("zoh", "foh"):
    ms.simulate(loop, t, h, hold=hold)
    ms.simulate(loop, t, np.stack([h, h]), hold=hold)
rng = np.random.default_rng(1)
cusum(rng.normal(size=50))
ramp_glr(np.arange(40) / 4.0, rng.normal(size=40), np.ones(40))
""")


#: The environment variable naming the lock file the kernels' warm-up holds (see below).
WARM_LOCK = "MAGLEVSIM_TEST_WARM_LOCK"
#: Seconds the warm-up may take before its processes are killed (a compilation takes about 10 s).
WARM_TIMEOUT = 600.0
_WARMING: list = []
_WARMING_TIMER: list = []


def pytest_sessionstart(session):
    """In the process that starts the test workers, the kernels' disk cache is filled once, so that
    the workers and the processes their tests start load the kernels instead of compiling them side
    by side. The warm-up runs while the workers start and collect the tests; each worker waits for
    it before its first test (:func:`pytest_collection_finish`). A failure here is left to the
    tests that use the kernels.

    The warm-up's processes inherit an open file description holding an exclusive ``flock`` of the
    lock file named in ``MAGLEVSIM_TEST_WARM_LOCK``: the lock is released when the last of them
    ends, however it ends, and a worker's shared ``flock`` of the same file returns then."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    import fcntl
    import subprocess
    import sys
    import tempfile

    fd, path = tempfile.mkstemp(prefix="maglevsim-warm-", suffix=".lock")
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        _WARMING.extend(subprocess.Popen([sys.executable, "-W", "ignore", "-c", code], stdout=subprocess.DEVNULL,
                                         stderr=subprocess.DEVNULL, pass_fds=(fd,)) for code in _WARM_KERNELS)
    finally:
        os.close(fd)                      # the processes' copies hold the lock now
    os.environ[WARM_LOCK] = path          # inherited by the workers, started after this hook
    # a warm-up that hangs is killed after WARM_TIMEOUT seconds, which releases the lock
    timer = threading.Timer(WARM_TIMEOUT, lambda: [p.kill() for p in _WARMING if p.poll() is None])
    timer.daemon = True
    timer.start()
    _WARMING_TIMER.append(timer)


def pytest_collection_finish(session):
    """A test worker waits here, after its collection, until the kernels' warm-up has ended."""
    path = os.environ.get(WARM_LOCK)
    if not hasattr(session.config, "workerinput") or not path:
        return
    import fcntl

    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:             # the warm-up is over and its lock file removed
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
    finally:
        os.close(fd)


def pytest_sessionfinish(session):
    """The warm-up's processes reaped and its lock file removed (in the process that started them)."""
    for timer in _WARMING_TIMER:
        timer.cancel()
    for proc in _WARMING:
        proc.wait()
    _WARMING.clear()
    _WARMING_TIMER.clear()
    path = os.environ.pop(WARM_LOCK, None)
    if path and not hasattr(session.config, "workerinput"):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


@pytest.fixture(scope="session")
def params():
    return Parameters.paper()


@pytest.fixture(scope="session")
def loop(params):
    return closed_loop(params)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def undrawn_figures():
    """The test's figures made but not drawn, each file holding only the PNG signature
    (tests/undrawn.py): for the tests that read what a command prints and tabulates."""
    from undrawn import undrawn_figures as undrawn

    with undrawn():
        yield
