"""The simulator's entry point: :func:`simulate`, a whole record or a batch, exact for the hold.

See :mod:`maglevsim.simulation` for the method.
"""

from __future__ import annotations

import queue
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Callable, Sequence

import numpy as np
import threadpoolctl

from ..errors import InputError
from ..system import LinearSystem
from ..timebase import check_time
from .checks import check_inputs
from .discrete import discretize, propagate_reference
from .result import Result
from .stepper import Stepper, StreamState

__all__ = ["simulate", "DEFAULT_CHUNK", "ProgressCallback"]

#: Samples per chunk of work.
DEFAULT_CHUNK = 32768

#: ``progress(done, total)``: samples done (summed over a batch) and the total.
ProgressCallback = Callable[[int, int], None]


def simulate(sys: LinearSystem, t: np.ndarray, h: np.ndarray, *, hold: str = "foh", x0: np.ndarray | None = None,
             outputs: Sequence[str] | None = None, method: str = "auto", chunk: int = DEFAULT_CHUNK,
             progress: ProgressCallback | None = None) -> Result:
    """Simulate ``sys`` on the evenly spaced times ``t`` with input ``h``.

    Parameters
    ----------
    sys : LinearSystem
    t : ndarray, shape (N,), [s]
        Evenly spaced.
    h : ndarray, shape (N, m) or (B, N, m)
        Inputs in the order of ``sys.inputs`` (for the closed loop ``h1..h4`` [m]).
    hold : {"foh", "zoh"}
        Input between samples: linear (exact for piecewise-linear inputs) or constant.
    x0 : ndarray, shape (n,) or (B, n), optional
        Initial state in the system's realization; default zero (the operating point).
    outputs : sequence of str, optional
        Channels to compute (only those are computed); default all.
    method : {"auto", "modal", "dense", "reference"}
        The recurrence (see the module's docstring); all exact for the hold.
    chunk : int
        Samples per chunk of work (bounds temporary memory).
    progress : callable(done, total), optional
        Called as work completes with the samples done (summed over a batch) and the total.

    Returns
    -------
    Result
        ``y`` of shape (N, p) or (B, N, p); ``x_final`` the state at ``t[-1]``.
    """
    t, dt = check_time(t, uniform=True)
    h = check_inputs(sys, t, h)
    names = tuple(sys.outputs if outputs is None else outputs)
    batch = h.shape[0] if h.ndim == 3 else None
    if method == "reference":
        return _simulate_reference(sys, t, dt, h, hold, x0, names, batch)
    if not (isinstance(chunk, (int, np.integer)) and chunk >= 1):
        raise InputError(f"chunk: expected a positive number of samples, got {chunk!r}")
    N = t.size
    y = np.empty(h.shape[:-1] + (len(names),))
    # one BLAS thread: the small matrices (expm, eig) and the skinny products here lose, not gain,
    # from OpenBLAS's threads; the two cores are used by the pipeline and the batch threads instead
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        stepper = Stepper.build(sys, dt, hold, names, method)
        if batch is None and N <= chunk:
            rows, state = stepper.scan(stepper.initial(x0), h)
            stepper.output(rows, out=y)
            if progress is not None:
                progress(N, N)
            x_final = stepper.state_x(state)
        elif batch is None:
            state = _run_pipelined(stepper, stepper.initial(x0), h, y, chunk, progress)
            x_final = stepper.state_x(state)
        else:
            x_final = _run_batch(stepper, stepper.initial(x0, batch), h, y, chunk, progress)
    return Result(t, y, names, stepper.units, x_final)


def _run_pipelined(stepper: Stepper, state: StreamState, h: np.ndarray, y: np.ndarray, chunk: int,
                   progress: ProgressCallback | None) -> StreamState:
    """One record in two pipelined stages: the recurrence of chunk j+1 (compiled, without the
    GIL) runs while the output product of chunk j runs in a second thread. Two scratch buffers
    alternate; each stage is single-threaded, so two cores are used without oversubscription."""
    N = h.shape[0]
    work = [np.empty(stepper.work_size(min(chunk, N))) for _ in range(2)]
    with ThreadPoolExecutor(1) as pool:
        pending = None
        for j, start in enumerate(range(0, N, chunk)):
            stop = min(N, start + chunk)
            rows, state = stepper.scan(state, h[start:stop], work=work[j % 2])
            if pending is not None:
                pending.result()
                if progress is not None:
                    progress(start, N)
            pending = pool.submit(stepper.output, rows, out=y[start:stop])
        pending.result()
    if progress is not None:
        progress(N, N)
    return state


def _run_batch(stepper: Stepper, state: StreamState, h: np.ndarray, y: np.ndarray, chunk: int,
               progress: ProgressCallback | None) -> np.ndarray:
    """A batch: records run whole, two at a time in two threads, each with its own scratch."""
    B, N, _ = h.shape
    spare = queue.SimpleQueue()
    for _ in range(2):
        spare.put(np.empty(stepper.work_size(min(chunk, N))))
    x_final = np.empty((B, stepper.n_states))

    def one(b: int) -> int:
        work = spare.get()
        try:
            st = StreamState(state.z[b], None, 0)
            for start in range(0, N, chunk):
                stop = min(N, start + chunk)
                rows, st = stepper.scan(st, h[b, start:stop], work=work)
                stepper.output(rows, out=y[b, start:stop])
            x_final[b] = stepper.state_x(st)
        finally:
            spare.put(work)
        return b

    with ThreadPoolExecutor(2) as pool:
        for done, future in enumerate(as_completed([pool.submit(one, b) for b in range(B)]), start=1):
            future.result()
            if progress is not None:
                progress(done * N, B * N)
    return x_final


def _simulate_reference(sys, t, dt, h, hold, x0, names, batch) -> Result:
    idx = sys.output_index(names)
    C, D = sys.C[idx], sys.D[idx]
    d = discretize(sys, dt, hold)
    n = sys.n_states
    x0 = np.zeros((n,) if batch is None else (batch, n)) if x0 is None else np.asarray(x0, dtype=float)
    if batch is None:
        X = propagate_reference(d, x0, h)
        y, xf = X @ C.T + h @ D.T, X[-1]
    else:
        x0 = np.broadcast_to(x0, (batch, n))
        y = np.empty((batch, t.size, len(names)))
        xf = np.empty((batch, n))
        for b in range(batch):
            X = propagate_reference(d, x0[b], h[b])
            y[b], xf[b] = X @ C.T + h[b] @ D.T, X[-1]
    return Result(t, y, names, {k: sys.units.get(k, "") for k in names}, xf)


