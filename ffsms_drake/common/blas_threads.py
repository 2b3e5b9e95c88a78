"""One BLAS thread for a block of small dense linear algebra.

OpenBLAS splits even a 30 x 30 product over its threads; on a machine whose cores are busy the
threads wait for each other, and the flexible MPC's sample (matrix exponentials and products of a
few dozen rows) ran 8 times slower with numpy's and scipy's default two threads than with one
(a 2 s S1 run on a loaded 2-core machine: 32 s against 4 s). :func:`single_blas_thread` sets the
OpenBLAS libraries numpy and scipy loaded to one thread inside its block and restores their count
after it, so nothing outside the block changes (what threadpoolctl does, without the dependency).
Without OpenBLAS (another BLAS, or a platform without /proc) it does nothing.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools

_PREFIXES = ("openblas_", "scipy_openblas_")
_SUFFIXES = ("", "64_")


@functools.lru_cache(maxsize=1)
def _controls() -> tuple:
    """(get, set) pairs of every OpenBLAS loaded in this process."""
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line})
    except OSError:
        return ()
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for p in _PREFIXES:
            for s in _SUFFIXES:
                get, put = getattr(lib, f"{p}get_num_threads{s}", None), getattr(lib, f"{p}set_num_threads{s}", None)
                if get is not None and put is not None:
                    out.append((get, put))
    return tuple(out)


@contextlib.contextmanager
def single_blas_thread():
    """Run the block with one OpenBLAS thread, the previous counts restored after it."""
    controls = _controls()
    before = [get() for get, _ in controls]
    for _, put in controls:
        put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(controls, before):
            put(n)


__all__ = ["single_blas_thread"]
