"""single_blas_thread: one OpenBLAS thread inside the block, the previous counts after it."""

import numpy as np
import pytest
import scipy.linalg

from ffsms_drake.common import blas_threads


def test_one_thread_inside_and_the_counts_restored_after():
    scipy.linalg.expm(np.eye(2))  # numpy's and scipy's BLAS loaded
    controls = blas_threads._controls()
    if not controls:
        pytest.skip("no OpenBLAS in this process")
    before = [get() for get, _ in controls]
    for _, put in controls:
        put(2)  # OpenBLAS caps it at its own maximum
    outside = [get() for get, _ in controls]
    try:
        with blas_threads.single_blas_thread():
            assert [get() for get, _ in controls] == [1] * len(controls)
            x = np.linalg.solve(np.eye(40) * 2.0, np.ones(40))
        assert [get() for get, _ in controls] == outside
        np.testing.assert_array_equal(x, 0.5)
    finally:
        for (_, put), n in zip(controls, before):
            put(n)
