"""Exact simulation of a :class:`LinearSystem` on an evenly spaced time grid: fast, in batches,
and streaming in bounded memory.

Exactness
---------
The input is held between samples, either constant (``hold="zoh"``) or linear (``hold="foh"``),
and the state is propagated exactly over each step with the matrix exponential of the augmented
matrix (Van Loan)::

    expm([[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]) = [[Phi, Ga, Gb], ...]
    zoh:  x[k+1] = Phi x[k] + Ga u[k]
    foh:  x[k+1] = Phi x[k] + (Ga - Gb) u[k] + Gb u[k+1]
    y[k] = C x[k] + D u[k]

which is what scipy.signal.lsim computes for the same hold.

Speed
-----
The recurrence is run in modal coordinates ``xi = V^-1 x`` (``A = V diag(lambda) V^-1``), where
``Phi`` is the diagonal ``exp(lambda dt)``: one complex multiply-add per mode and step in a compiled
loop (numba, :mod:`maglevsim._kernels`), the drive terms and the outputs as matrix products
(BLAS) over chunks of samples. Of each complex-conjugate pair only one mode is kept (the output
takes twice its real part). Where the eigenvectors are ill-conditioned (``cond(V) > 1e8``, near a
defective matrix) the dense recurrence is compiled instead. ``method="reference"`` runs the plain
Python loop of :func:`propagate_reference`, kept to check the fast paths against.

Memory
------
Work is done chunk by chunk (``chunk`` samples, default 32768), so the only large array is the
output; :func:`simulate_stream` and :func:`simulate_to_hdf5` yield or write outputs chunk by chunk
and hold nothing else, for records of any length.
"""

from __future__ import annotations

import os
import queue
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np
import scipy.linalg
import threadpoolctl

from .errors import InputError
from .result import Result
from .system import LinearSystem
from .timebase import check_time

__all__ = [
    "simulate", "simulate_stream", "simulate_to_hdf5", "discretize", "Discrete", "Stepper", "StreamState",
    "check_inputs", "propagate_reference",
]

DEFAULT_CHUNK = 32768
_COND_LIMIT = 1e8

Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class Discrete:
    """Exact discretization ``x[k+1] = Phi x[k] + G0 u[k] + G1 u[k+1]`` (G1 = 0 for zoh).

    Attributes
    ----------
    Phi : ndarray, shape (n, n)
    G0, G1 : ndarray, shape (n, m)
    dt : float, [s]
    hold : str
    """

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    dt: float
    hold: str


def discretize(sys: LinearSystem, dt: float, hold: str = "foh") -> Discrete:
    """Exact discretization of ``sys`` over ``dt`` [s] for a zero- or first-order input hold
    (``dt = 0`` gives the identity, for propagating to a point inside a step)."""
    if hold not in ("zoh", "foh"):
        raise InputError(f"hold: expected 'zoh' or 'foh', got {hold!r}")
    if not (np.isfinite(dt) and dt >= 0):
        raise InputError(f"dt: expected a finite step >= 0 s, got {dt!r}")
    n, m = sys.B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = sys.A * dt
    M[:n, n:n + m] = sys.B * dt
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi, Ga, Gb = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    if hold == "zoh":
        return Discrete(Phi, Ga, np.zeros_like(Ga), dt, hold)
    return Discrete(Phi, Ga - Gb, Gb, dt, hold)


# --------------------------------------------------------------------------------------------
# input checks


def check_inputs(sys: LinearSystem, t: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``h`` as float, shape (N, m) or (B, N, m) exactly; nothing is broadcast."""
    h = np.asarray(h, dtype=float)
    m, N = len(sys.inputs), t.size
    ok = (h.ndim == 2 and h.shape == (N, m)) or (h.ndim == 3 and h.shape[1:] == (N, m))
    if not ok:
        raise InputError(f"h: expected shape (N, {m}) = {(N, m)} or (B, {N}, {m}) for inputs "
                         f"{', '.join(sys.inputs)}, got {h.shape}")
    _check_finite("h", h)
    return h


def _check_finite(name: str, a: np.ndarray) -> None:
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise InputError(f"{name}: expected finite values, found {a[tuple(bad)]} at index {tuple(int(i) for i in bad)}")


# --------------------------------------------------------------------------------------------
# the reference path


def propagate_reference(d: Discrete, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """States ``x[0..N-1]`` by the plain recurrence (a Python loop: the reference path).

    Parameters
    ----------
    x0 : ndarray, shape (n,)
    u : ndarray, shape (N, m)

    Returns
    -------
    X : ndarray, shape (N, n)
    """
    N = u.shape[0]
    X = np.empty((N, x0.size))
    x = x0.copy()
    f0 = u @ d.G0.T
    f1 = u @ d.G1.T
    X[0] = x
    for k in range(N - 1):
        x = d.Phi @ x + f0[k] + f1[k + 1]
        X[k + 1] = x
    return X


# --------------------------------------------------------------------------------------------
# the fast path


@dataclass(frozen=True, eq=False)
class StreamState:
    """Where a stream stands: the state at the last sample given, and that sample's input.

    Attributes
    ----------
    z : ndarray, shape (n,) or (B, n)
        State in the stepper's real coordinates (modal or the system's own).
    u_last : ndarray, shape (m,) or (B, m), or None before the first sample
    samples : int
        Samples consumed so far.
    """

    z: np.ndarray
    u_last: np.ndarray | None
    samples: int = 0


@dataclass(frozen=True, eq=False)
class Stepper:
    """The exact recurrence of one system for one step, hold and output selection.

    Pure: :meth:`advance` takes a :class:`StreamState` and a chunk of inputs and returns the
    chunk's outputs and the new state; nothing inside changes. Build it with :meth:`build`.

    Real modal coordinates: ``z = T^-1 x`` with ``T = [Re v_1 .. Re v_nc, Im v_1 .. Im v_nc,
    w_1 .. w_nr]`` from the complex pairs ``v`` (one of each pair) and the real eigenvectors
    ``w`` of ``A``. A pair ``(a_j, b_j)`` of ``z`` (``x = a_j Re v_j + b_j Im v_j + ...``)
    advances as the complex number ``a_j + i b_j`` times ``conj(exp(lambda_j dt))``; a real mode
    by ``exp(lambda dt)``.
    """

    method: str
    n_inputs: int
    n_states: int
    outputs: tuple[str, ...]
    units: dict
    mu_re: np.ndarray           # (nc,) complex multipliers exp(lambda dt), real and imaginary parts
    mu_im: np.ndarray
    mu_real: np.ndarray         # (nr,) real multipliers
    P: np.ndarray               # (2m, n): drive [u[k-1], u[k]] -> z[k] - mu z[k-1]
    CD: np.ndarray              # (n + m, p): y = [z, u] @ CD
    T: np.ndarray               # (n, n): x = T z
    Tinv: np.ndarray            # (n, n): z = Tinv x
    Phi: np.ndarray | None      # (n, n) dense method only

    @classmethod
    def build(cls, sys: LinearSystem, dt: float, hold: str = "foh", outputs: Sequence[str] | None = None,
              method: str = "auto") -> "Stepper":
        """Discretize ``sys`` exactly over ``dt`` [s] and prepare the fast recurrence.

        ``method``: ``"auto"`` (modal unless the eigenvectors are ill-conditioned), ``"modal"``
        or ``"dense"``.
        """
        if method not in ("auto", "modal", "dense"):
            raise InputError(f"method: expected 'auto', 'modal', 'dense' or 'reference', got {method!r}")
        names = tuple(sys.outputs if outputs is None else outputs)
        idx = sys.output_index(names)
        C, D = sys.C[idx], sys.D[idx]
        d = discretize(sys, dt, hold)
        n, m = sys.B.shape
        units = {k: sys.units.get(k, "") for k in names}
        T = None
        if method in ("auto", "modal") and n:
            lam, V = np.linalg.eig(sys.A)
            pair, real = np.flatnonzero(lam.imag > 0), np.flatnonzero(lam.imag == 0)
            Vp = V[:, pair]
            T = np.hstack([Vp.real, Vp.imag, V[:, real].real])
            if method == "auto" and (T.shape[1] != n or np.linalg.cond(T) > _COND_LIMIT):
                T = None
        if T is None or method == "dense":
            T, Phi = np.eye(n), d.Phi.copy()
            mu_re = mu_im = mu_real = np.zeros(0)
            method = "dense"
        else:
            method, Phi = "modal", None
            mu = np.exp(lam[pair] * dt)
            # with x = a Re v + b Im v, (a + i b) advances by conj(exp(lambda dt))
            mu_re, mu_im, mu_real = mu.real.copy(), -mu.imag, np.exp(lam[real].real * dt)
        Tinv = np.linalg.inv(T)
        P = np.vstack([(Tinv @ d.G0).T, (Tinv @ d.G1).T])
        CD = np.vstack([(C @ T).T, D.T])
        return cls(method, m, n, names, units, mu_re, mu_im, mu_real, np.ascontiguousarray(P),
                   np.ascontiguousarray(CD), T, Tinv, Phi)

    # -- state ------------------------------------------------------------------------------
    def initial(self, x0: np.ndarray | None = None, batch: int | None = None) -> StreamState:
        """The state before the first sample, from ``x0`` (shape (n,) or (B, n); default 0)."""
        n = self.n_states
        if x0 is None:
            x0 = np.zeros((n,) if batch is None else (batch, n))
        x0 = np.asarray(x0, dtype=float)
        shapes = [(n,)] if batch is None else [(n,), (batch, n)]
        if x0.shape not in shapes:
            raise InputError(f"x0: expected shape {' or '.join(map(str, shapes))}, got {x0.shape}")
        _check_finite("x0", x0)
        if batch is not None and x0.ndim == 1:
            x0 = np.broadcast_to(x0, (batch, n))
        return StreamState(np.ascontiguousarray(x0 @ self.Tinv.T), None, 0)

    def state_x(self, state: StreamState) -> np.ndarray:
        """The state of ``state`` in the system's own coordinates, shape (n,) or (B, n)."""
        return state.z @ self.T.T

    # -- stepping ---------------------------------------------------------------------------
    def advance(self, state: StreamState, u: np.ndarray, *, out: np.ndarray | None = None,
                work: np.ndarray | None = None) -> tuple[np.ndarray, StreamState]:
        """Outputs at the samples of the chunk ``u`` and the state after it.

        Parameters
        ----------
        state : StreamState
        u : ndarray, shape (K, m) or (B, K, m)
            Inputs at the next K samples (finite; checked by the callers).
        out : ndarray, shape (K, p) or (B, K, p), optional
            Where to write the outputs.
        work : ndarray, optional
            Scratch memory of at least :meth:`work_size` floats, reused across calls to spare
            the allocation (it holds nothing between calls).

        Returns
        -------
        y : ndarray, shape (K, p) or (B, K, p)
        state : StreamState
        """
        rows, new_state = self.scan(state, u, work=work)
        return self.output(rows, out=out), new_state

    def work_size(self, K: int, batch: int | None = None) -> int:
        """Floats of scratch memory :meth:`scan` needs for a chunk of ``K`` samples."""
        return (batch or 1) * (K + 1) * (self.n_states + self.n_inputs)

    def scan(self, state: StreamState, u: np.ndarray, *, work: np.ndarray | None = None
             ) -> tuple[np.ndarray, StreamState]:
        """The state recurrence over a chunk: rows ``[z | u]`` per sample, and the new state.

        The rows (a view into ``work`` when given) feed :meth:`output`.
        """
        from . import _kernels

        n, m = self.n_states, self.n_inputs
        first = state.u_last is None
        lead = u.shape[:-2]
        K = u.shape[-2] + (0 if first else 1)   # the previous chunk's last sample leads this one
        size = int(np.prod(lead + (K, n + m)))
        if work is None or work.size < size:
            work = np.empty(size)
        buf = work[:size].reshape(lead + (K, n + m))
        buf[..., K - u.shape[-2]:, n:] = u
        if not first:
            buf[..., 0, n:] = state.u_last
        z0 = np.ascontiguousarray(state.z)
        if self.method == "modal":
            scan = _kernels.modal_scan_batch if lead else _kernels.modal_scan
            scan(self.mu_re, self.mu_im, self.mu_real, self.P, buf, z0)
        elif lead:
            for b in range(buf.shape[0]):
                _kernels.dense_scan(self.Phi, self.P, buf[b], z0[b])
        else:
            _kernels.dense_scan(self.Phi, self.P, buf, z0)
        rows = buf if first else buf[..., 1:, :]
        return rows, StreamState(buf[..., -1, :n].copy(), u[..., -1, :].copy(), state.samples + u.shape[-2])

    def output(self, rows: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
        """Outputs ``y = [z | u] @ [C; D]`` of the rows :meth:`scan` gave, shape (..., K, p)."""
        return np.matmul(rows, self.CD, out=out)


# --------------------------------------------------------------------------------------------
# entry points


def simulate(sys: LinearSystem, t: np.ndarray, h: np.ndarray, *, hold: str = "foh", x0: np.ndarray | None = None,
             outputs: Sequence[str] | None = None, method: str = "auto", chunk: int = DEFAULT_CHUNK,
             progress: Progress | None = None) -> Result:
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
                   progress: Progress | None) -> StreamState:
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
               progress: Progress | None) -> np.ndarray:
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


def simulate_stream(sys: LinearSystem, dt: float, chunks: Iterable[np.ndarray], *, hold: str = "foh",
                    x0: np.ndarray | None = None, outputs: Sequence[str] | None = None,
                    method: str = "auto") -> Iterator[np.ndarray]:
    """Simulate chunk by chunk: inputs in, outputs out, the state carried across chunks.

    Parameters
    ----------
    sys : LinearSystem
    dt : float, [s]
        Sample step.
    chunks : iterable of ndarray, each shape (K_j, m) (or (B, K_j, m), the same B throughout)
        Consecutive input samples; chunk lengths may vary.
    hold, x0, outputs, method
        As for :func:`simulate`.

    Yields
    ------
    ndarray, shape (K_j, p) or (B, K_j, p)
        The outputs at the samples of each chunk; concatenated they equal :func:`simulate`'s.
    """
    names = tuple(sys.outputs if outputs is None else outputs)
    stepper = Stepper.build(sys, dt, hold, names, method)
    state = None
    work = None
    m = len(sys.inputs)
    for j, u in enumerate(chunks):
        u = np.asarray(u, dtype=float)
        if u.ndim not in (2, 3) or u.shape[-1] != m or u.shape[-2] < 1:
            raise InputError(f"chunk {j}: expected shape (K, {m}) or (B, K, {m}), got {u.shape}")
        _check_finite(f"chunk {j}", u)
        if state is None:
            state = stepper.initial(x0, u.shape[0] if u.ndim == 3 else None)
            batch_shape = u.shape[:-2]
        elif u.shape[:-2] != batch_shape:
            raise InputError(f"chunk {j}: expected batch shape {batch_shape}, got {u.shape[:-2]}")
        batch = u.shape[0] if u.ndim == 3 else 1
        need = batch * (u.shape[-2] + 1) * (sys.n_states + m)
        if work is None or work.size < need:
            work = np.empty(need)
        y, state = stepper.advance(state, u, work=work)
        yield y


def simulate_to_hdf5(path: str | os.PathLike, sys: LinearSystem, dt: float, chunks: Iterable[np.ndarray],
                     n_samples: int, *, hold: str = "foh", x0: np.ndarray | None = None,
                     outputs: Sequence[str] | None = None, dtype: str = "float64", t0: float = 0.0,
                     progress: Progress | None = None, attrs: dict | None = None) -> None:
    """Stream a long single-record run into an HDF5 file, in bounded memory, atomically.

    Layout: dataset ``signals`` (n_samples, p) of ``dtype`` with attribute ``columns`` (the
    output names) and ``units``; attributes ``t0`` [s] and ``dt`` [s] at the root (the time of
    sample k is ``t0 + k dt``) and ``x_final`` (the state at the last sample, to continue the
    run). The file appears under ``path`` only once complete.
    """
    import h5py

    from .io import atomic_write

    names = tuple(sys.outputs if outputs is None else outputs)

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            f.attrs["t0"] = t0
            f.attrs["dt"] = dt
            for key, value in (attrs or {}).items():
                f.attrs[key] = value
            ds = f.create_dataset("signals", shape=(n_samples, len(names)), dtype=dtype,
                                  chunks=(min(n_samples, 16384), len(names)))
            ds.attrs["columns"] = list(names)
            ds.attrs["units"] = [sys.units.get(k, "") for k in names]
            stepper = Stepper.build(sys, dt, hold, names)
            state, work, done = stepper.initial(x0), None, 0
            m = len(sys.inputs)
            for j, u in enumerate(chunks):
                u = np.asarray(u, dtype=float)
                if u.ndim != 2 or u.shape[1] != m or u.shape[0] < 1:
                    raise InputError(f"chunk {j}: expected single-record inputs of shape (K, {m}), got {u.shape}")
                _check_finite(f"chunk {j}", u)
                if done + u.shape[0] > n_samples:
                    raise InputError(f"chunks: more than n_samples = {n_samples} samples given")
                if work is None or work.size < (u.shape[0] + 1) * (sys.n_states + m):
                    work = np.empty((u.shape[0] + 1) * (sys.n_states + m))
                y, state = stepper.advance(state, u, work=work)
                ds[done:done + u.shape[0]] = y.astype(dtype, copy=False)
                done += u.shape[0]
                if progress is not None:
                    progress(done, n_samples)
            if done != n_samples:
                raise InputError(f"chunks: expected n_samples = {n_samples} samples, got {done}")
            f.attrs["x_final"] = stepper.state_x(state)

    atomic_write(path, write)
