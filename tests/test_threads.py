"""one_blas_thread limits every BLAS library threadpoolctl sees to one thread, and restores them."""

import numpy as np
import threadpoolctl

from maglevsim.threads import one_blas_thread


def _blas_threads():
    return [lib["num_threads"] for lib in threadpoolctl.threadpool_info() if lib["user_api"] == "blas"]


def test_one_blas_thread_limits_and_restores():
    np.dot(np.ones((3, 3)), np.ones((3, 3)))            # numpy's BLAS loaded
    before = _blas_threads()
    assert before, "no BLAS library seen by threadpoolctl"
    for _ in range(2):                                   # the cached controller works more than once
        with one_blas_thread():
            assert _blas_threads() == [1] * len(before)
        assert _blas_threads() == before
