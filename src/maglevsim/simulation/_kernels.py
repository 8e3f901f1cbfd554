"""Compiled inner loops of the simulator (numba). Private: called by :mod:`maglevsim.simulation.stepper`.

The recurrence works on one real buffer per record, shape (K, n + m): per sample the state
``z`` (n) and then the input ``u`` (m). In modal form the first ``nc`` state columns are the real
parts of ``nc`` complex modes, the next ``nc`` their imaginary parts, and the last ``nr`` the real
modes (a layout that the compiler vectorizes). Keeping the input beside the state makes the
outputs one matrix product ``[z | u] @ [C; D]``. A single record's drive ``P^T [u[k-1], u[k]]``
is one matrix product over the chunk before its scan (the loop then costs only the modes'
multiplications, about 20 ns a sample of the paper's loop against 60 with the drive in the loop);
a batch forms it in the loop, each record on its own thread.

Subnormal numbers: a fast mode that is no longer driven decays geometrically into the subnormal
range (below 2.2e-308), where arithmetic is about a hundred times slower. States smaller in
magnitude than ``TINY = 1e-280`` are therefore set to zero: an absolute change of at most 1e-280
in a state, far below double precision of any signal this package simulates.
"""

from __future__ import annotations

import numba
import numpy as np

from .._jit import njit

__all__ = ["modal_scan_driven", "modal_scan_batch", "dense_scan", "TINY"]

TINY = 1e-280


@njit(inline="always", nogil=True, fastmath={"contract"})
def _advance(mu_re, mu_im, mu_real, d, prev, row):
    """One sample of the modes: ``row = mu * prev + d`` (complex pairs, then real modes), flushed
    below :data:`TINY`."""
    nc = mu_re.size
    for j in range(nc):
        re = d[j] + mu_re[j] * prev[j] - mu_im[j] * prev[nc + j]
        im = d[nc + j] + mu_re[j] * prev[nc + j] + mu_im[j] * prev[j]
        row[j] = re if abs(re) > TINY else 0.0
        row[nc + j] = im if abs(im) > TINY else 0.0
    for j in range(mu_real.size):
        c = 2 * nc + j
        v = d[c] + mu_real[j] * prev[c]
        row[c] = v if abs(v) > TINY else 0.0


@njit(cache=True, nogil=True, fastmath={"contract"})
def _scan(mu_re, mu_im, mu_real, P, buf, z0):
    K = buf.shape[0]
    nc = mu_re.size
    nr = mu_real.size
    n = 2 * nc + nr
    m = P.shape[0] // 2
    d = np.empty(n)
    for j in range(n):
        buf[0, j] = z0[j]
    for k in range(1, K):
        prev = buf[k - 1]
        row = buf[k]
        # drive: P[:m] from u[k-1], P[m:] from u[k]; the inputs sit in columns n..n+m-1
        for j in range(n):
            d[j] = 0.0
        for i in range(m):
            a = prev[n + i]
            b = row[n + i]
            for j in range(n):
                d[j] += P[i, j] * a + P[m + i, j] * b
        _advance(mu_re, mu_im, mu_real, d, prev, row)


@njit(cache=True, nogil=True, fastmath={"contract"})
def modal_scan_driven(mu_re, mu_im, mu_real, drive, buf, z0):
    """In place over ``buf`` (K, n + m) = [z | u]: row 0 of z = ``z0``; for k >= 1
    ``z[k] = mu * z[k-1] + drive[k]``, ``drive`` (K, n) the drive ``P[:m]^T u[k-1] + P[m:]^T u[k]``
    of each sample (row 0 unused), one matrix product over the chunk beforehand
    (:meth:`maglevsim.simulation.Stepper.scan`): the loop holds only the modes' multiplications."""
    K = buf.shape[0]
    nc = mu_re.size
    nr = mu_real.size
    for j in range(2 * nc + nr):
        buf[0, j] = z0[j]
    for k in range(1, K):
        prev = buf[k - 1]
        row = buf[k]
        d = drive[k]
        _advance(mu_re, mu_im, mu_real, d, prev, row)


@njit(cache=True, parallel=True)
def modal_scan_batch(mu_re, mu_im, mu_real, P, buf, z0):
    """:func:`modal_scan_driven` over a batch, the drive formed in the loop: ``buf`` (B, K, n + m),
    ``z0`` (B, n); ``z[k] = mu * z[k-1] + P[:m]^T u[k-1] + P[m:]^T u[k]``."""
    for b in numba.prange(buf.shape[0]):
        _scan(mu_re, mu_im, mu_real, P, buf[b], z0[b])


@njit(cache=True, nogil=True)
def dense_scan(Phi, P, buf, x0):
    """As :func:`modal_scan_batch` for one record with a dense real ``Phi`` (n, n): ``x[k] = Phi x[k-1] + drive``."""
    K = buf.shape[0]
    n = Phi.shape[0]
    m = P.shape[0] // 2
    for j in range(n):
        buf[0, j] = x0[j]
    for k in range(1, K):
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Phi[i, j] * buf[k - 1, j]
            for j in range(m):
                acc += P[j, i] * buf[k - 1, n + j] + P[m + j, i] * buf[k, n + j]
            buf[k, i] = acc if abs(acc) > TINY else 0.0
