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


def pytest_sessionstart(session):
    """Before the test workers start (in the process that starts them), the kernels' disk cache is
    filled once, so that the workers and the processes their tests start load the kernels instead
    of compiling them side by side. A failure here is left to the tests that use the kernels."""
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    import subprocess
    import sys

    procs = [subprocess.Popen([sys.executable, "-W", "ignore", "-c", code], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL) for code in _WARM_KERNELS]
    for proc in procs:
        try:
            proc.wait(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="session")
def params():
    return Parameters.paper()


@pytest.fixture(scope="session")
def loop(params):
    return closed_loop(params)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
