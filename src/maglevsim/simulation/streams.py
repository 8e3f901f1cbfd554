"""Simulation chunk by chunk, in bounded memory: a stream of outputs, or an HDF5 file."""

from __future__ import annotations

import os
from typing import Iterable, Iterator, Sequence

import numpy as np

from ..errors import InputError
from ..system import LinearSystem
from ..units import to_si
from .checks import check_finite
from .core import ProgressCallback
from .stepper import Stepper

__all__ = ["simulate_stream", "simulate_to_hdf5"]


def simulate_stream(sys: LinearSystem, dt: float, chunks: Iterable[np.ndarray], *, hold: str = "foh",
                    x0: np.ndarray | None = None, outputs: Sequence[str] | None = None,
                    method: str = "auto") -> Iterator[np.ndarray]:
    """Simulate chunk by chunk: inputs in, outputs out, the state carried across chunks.

    Parameters
    ----------
    sys : LinearSystem
    dt : float, [s]
        Sample step (an SI float, a pint Quantity or a string with its unit).
    chunks : iterable of ndarray, each shape (K_j, m) (or (B, K_j, m), the same B throughout)
        Consecutive input samples; chunk lengths may vary.
    hold : {"foh", "zoh"}
        Input between samples, as for :func:`simulate`.
    x0 : ndarray, shape (n,) or (B, n), optional
        Initial state in the system's realization; default zero.
    outputs : sequence of str, optional
        Outputs computed; default all of ``sys``.
    method : {"auto", "modal", "dense"}
        The recurrence, as for :meth:`Stepper.build`.

    Yields
    ------
    ndarray, shape (K_j, p) or (B, K_j, p)
        The outputs at the samples of each chunk; concatenated they equal :func:`simulate`'s.
    """
    dt = to_si(dt, "time", name="dt", error=InputError)
    names = tuple(sys.outputs if outputs is None else outputs)
    stepper = Stepper.build(sys, dt, hold, names, method)
    state = None
    work = None
    m = len(sys.inputs)
    for j, u in enumerate(chunks):
        u = np.asarray(u, dtype=float)
        if u.ndim not in (2, 3) or u.shape[-1] != m or u.shape[-2] < 1:
            raise InputError(f"chunk {j}: expected shape (K, {m}) or (B, K, {m}), got {u.shape}")
        check_finite(f"chunk {j}", u)
        if state is None:
            state = stepper.initial(x0, u.shape[0] if u.ndim == 3 else None)
            batch_shape = u.shape[:-2]
        elif u.shape[:-2] != batch_shape:
            raise InputError(f"chunk {j}: expected batch shape {batch_shape}, got {u.shape[:-2]}")
        need = stepper.work_size(u.shape[-2], u.shape[0] if u.ndim == 3 else None)
        if work is None or work.size < need:
            work = np.empty(need)
        y, state = stepper.advance(state, u, work=work)
        yield y


def simulate_to_hdf5(path: str | os.PathLike, sys: LinearSystem, dt: float, chunks: Iterable[np.ndarray],
                     n_samples: int, *, hold: str = "foh", x0: np.ndarray | None = None,
                     outputs: Sequence[str] | None = None, dtype: str = "float64", t0: float = 0.0,
                     progress: ProgressCallback | None = None, attrs: dict | None = None) -> None:
    """Stream a long single-record run into an HDF5 file, in bounded memory, atomically.

    Layout: dataset ``signals`` (n_samples, p) of ``dtype`` with attribute ``columns`` (the
    output names) and ``units``; attributes ``t0`` [s] and ``dt`` [s] at the root (the time of
    sample k is ``t0 + k dt``) and ``x_final`` (the state at the last sample, to continue the
    run). The file appears under ``path`` only once complete.

    Parameters
    ----------
    path : str or os.PathLike
    sys : LinearSystem
    dt : float, [s]
        Sample step (an SI float, a pint Quantity or a string with its unit).
    chunks : iterable of ndarray, each shape (K_j, m)
        Consecutive input samples of one record.
    n_samples : int
        Total number of samples the chunks hold.
    hold : {"foh", "zoh"}
        Input between samples, as for :func:`~maglevsim.simulate`.
    x0 : ndarray, shape (n,), optional
        Initial state in the system's realization; default zero.
    outputs : sequence of str, optional
        Outputs stored; default all of ``sys``.
    dtype : str
        Type of the stored signals.
    t0 : float, [s]
        Time of the first sample.
    progress : callable(done, total), optional
        Called after each chunk with the samples written.
    attrs : dict, optional
        Further root attributes.
    """
    dt = to_si(dt, "time", name="dt", error=InputError)
    t0 = to_si(t0, "time", name="t0", error=InputError)
    import h5py

    from ..io import atomic_write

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
                check_finite(f"chunk {j}", u)
                if done + u.shape[0] > n_samples:
                    raise InputError(f"chunks: more than n_samples = {n_samples} samples given")
                if work is None or work.size < stepper.work_size(u.shape[0]):
                    work = np.empty(stepper.work_size(u.shape[0]))
                y, state = stepper.advance(state, u, work=work)
                ds[done:done + u.shape[0]] = y.astype(dtype, copy=False)
                done += u.shape[0]
                if progress is not None:
                    progress(done, n_samples)
            if done != n_samples:
                raise InputError(f"chunks: expected n_samples = {n_samples} samples, got {done}")
            f.attrs["x_final"] = stepper.state_x(state)

    atomic_write(path, write)
