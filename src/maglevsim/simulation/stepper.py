"""The fast exact recurrence of one system: real modal coordinates, compiled scans, BLAS outputs.

See :mod:`maglevsim.simulation` for the method. :class:`Stepper` is pure: it takes a
:class:`StreamState` and a chunk of inputs, and gives back the outputs and the new state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..system import LinearSystem
from ..units import to_si
from .checks import check_finite
from .discrete import discretize

__all__ = ["StreamState", "Stepper"]

#: Largest condition number of the eigenvector matrix for which the modal recurrence is used.
_COND_LIMIT = 1e8


@dataclass(frozen=True, eq=False)
class StreamState:
    """Where a stream stands: the state at the last sample given, and that sample's input.

    Parameters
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

    Parameters
    ----------
    method : {"modal", "dense"}
        The recurrence used.
    n_inputs, n_states : int
        ``m`` and ``n`` of the system.
    outputs : tuple of str, length p
        The outputs computed.
    units : dict str -> str
        Their units.
    mu_re, mu_im : ndarray, shape (nc,)
        Real and imaginary parts of the multipliers of the complex pairs (modal method; empty
        for dense).
    mu_real : ndarray, shape (nr,)
        Multipliers ``exp(lambda dt)`` of the real modes.
    P : ndarray, shape (2m, n)
        Drive of ``[u[k-1], u[k]]`` into ``z[k] - mu z[k-1]``.
    CD : ndarray, shape (n + m, p)
        ``y = [z, u] @ CD``.
    T, Tinv : ndarray, shape (n, n)
        ``x = T z`` and ``z = Tinv x`` (identity for dense).
    Phi : ndarray, shape (n, n), or None
        The transition matrix, dense method only.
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
        """Discretize ``sys`` exactly over ``dt`` and prepare the fast recurrence.

        Parameters
        ----------
        sys : LinearSystem
        dt : float, [s], > 0
            Sample step (an SI float, a pint Quantity or a string with its unit).
        hold : {"foh", "zoh"}
        outputs : sequence of str, optional
            Outputs computed; default all.
        method : {"auto", "modal", "dense"}
            ``"auto"``: modal unless the eigenvectors are ill-conditioned.

        Returns
        -------
        Stepper
        """
        dt = to_si(dt, "time", name="dt", error=InputError)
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
        """The state before the first sample.

        Parameters
        ----------
        x0 : ndarray, shape (n,) or (B, n), optional
            Initial state in the system's realization; default 0.
        batch : int, optional
            Number of records ``B`` of a batch; None for a single record.

        Returns
        -------
        StreamState
        """
        n = self.n_states
        if x0 is None:
            x0 = np.zeros((n,) if batch is None else (batch, n))
        x0 = np.asarray(x0, dtype=float)
        shapes = [(n,)] if batch is None else [(n,), (batch, n)]
        if x0.shape not in shapes:
            raise InputError(f"x0: expected shape {' or '.join(map(str, shapes))}, got {x0.shape}")
        check_finite("x0", x0)
        if batch is not None and x0.ndim == 1:
            x0 = np.broadcast_to(x0, (batch, n))
        return StreamState(np.ascontiguousarray(x0 @ self.Tinv.T), None, 0)

    def state_x(self, state: StreamState) -> np.ndarray:
        """The state of ``state`` in the system's own coordinates.

        Parameters
        ----------
        state : StreamState

        Returns
        -------
        ndarray, shape (n,) or (B, n)
        """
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
        """Floats of scratch memory :meth:`scan` needs for a chunk.

        Parameters
        ----------
        K : int
            Samples in the chunk.
        batch : int, optional
            Records of a batch.

        Returns
        -------
        int
        """
        rows = (batch or 1) * (K + 1) * (self.n_states + self.n_inputs)
        # one record in modal form: also each sample's inputs [u[k-1], u[k]] and their drive
        return rows + (0 if batch or self.method != "modal" else (K + 1) * (2 * self.n_inputs + self.n_states))

    def scan(self, state: StreamState, u: np.ndarray, *, work: np.ndarray | None = None
             ) -> tuple[np.ndarray, StreamState]:
        """The state recurrence over a chunk: rows ``[z | u]`` per sample, and the new state.

        Parameters
        ----------
        state : StreamState
        u : ndarray, shape (K, m) or (B, K, m)
            Inputs at the next K samples.
        work : ndarray, optional
            Scratch memory of at least :meth:`work_size` floats.

        Returns
        -------
        rows : ndarray, shape (..., K, n + m)
            A view into ``work`` when given; they feed :meth:`output`.
        state : StreamState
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
        if self.method == "modal" and not lead:
            # the drive of every sample by one matrix product (the loop then holds only the modes)
            rest = work[size:size + K * (2 * m + n)]
            if rest.size < K * (2 * m + n):
                rest = np.empty(K * (2 * m + n))
            uu = rest[:K * 2 * m].reshape(K, 2 * m)
            drive = rest[K * 2 * m:K * (2 * m + n)].reshape(K, n)
            uu[0] = 0.0
            uu[1:, :m] = buf[:-1, n:]
            uu[1:, m:] = buf[1:, n:]
            np.matmul(uu, self.P, out=drive)
            _kernels.modal_scan_driven(self.mu_re, self.mu_im, self.mu_real, drive, buf, z0)
        elif self.method == "modal":
            _kernels.modal_scan_batch(self.mu_re, self.mu_im, self.mu_real, self.P, buf, z0)
        elif lead:
            for b in range(buf.shape[0]):
                _kernels.dense_scan(self.Phi, self.P, buf[b], z0[b])
        else:
            _kernels.dense_scan(self.Phi, self.P, buf, z0)
        rows = buf if first else buf[..., 1:, :]
        return rows, StreamState(buf[..., -1, :n].copy(), u[..., -1, :].copy(), state.samples + u.shape[-2])

    def output(self, rows: np.ndarray, *, out: np.ndarray | None = None) -> np.ndarray:
        """Outputs ``y = [z | u] @ [C; D]`` of the rows :meth:`scan` gave.

        Parameters
        ----------
        rows : ndarray, shape (..., K, n + m)
        out : ndarray, shape (..., K, p), optional
            Where to write.

        Returns
        -------
        y : ndarray, shape (..., K, p)
        """
        return np.matmul(rows, self.CD, out=out)


