"""One BLAS thread for the small matrices and skinny products of the steppers and workers.

``threadpoolctl.threadpool_limits`` scans the loaded native libraries on every call (0.5 to 7 ms,
more than a short simulation takes); :func:`one_blas_thread` scans once, at its first use (when
numpy's and scipy's BLAS are loaded), and reuses that controller.
"""

from __future__ import annotations

import threading

import threadpoolctl

__all__ = ["one_blas_thread"]

_LOCK = threading.Lock()
_CONTROLLER: threadpoolctl.ThreadpoolController | None = None


def one_blas_thread():
    """A context manager limiting the BLAS libraries to one thread inside its block.

    Returns
    -------
    contextlib.AbstractContextManager
        ``threadpoolctl``'s limiter, from a controller built once per process.
    """
    global _CONTROLLER
    with _LOCK:
        if _CONTROLLER is None:
            _CONTROLLER = threadpoolctl.ThreadpoolController()
        controller = _CONTROLLER
    return controller.limit(limits=1, user_api="blas")
