"""BLAS on one thread around lowthrust's own small dense algebra.

NumPy's OpenBLAS starts a thread per core and lets its threads spin between calls; with JAX's
(XLA's) own thread pool in the same process they fight for the cores, and a small dense solve
becomes a hundred times slower (measured on a 2-core machine with JAX loaded: a 185-unknown
``numpy.linalg.solve`` 124 ms against 1.5 ms on one thread, a 1600 x 183 product 40 ms against 3.7 ms;
``benchmarks/small_problems.py`` prints the whole effect). The MLM's matrices are small (a few
hundred unknowns), so one thread is also the fastest. `single_thread_blas` limits BLAS to one
thread for the duration of a call and restores the caller's setting after (``threadpoolctl``; a
no-op where it is not installed), so nothing changes for the rest of the process.
"""

from __future__ import annotations

import contextlib
import functools


def single_thread_blas():
    """A context manager: BLAS (and LAPACK) on one thread inside, the caller's setting after."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


def with_single_thread_blas(fn):
    """Decorator form of `single_thread_blas`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with single_thread_blas():
            return fn(*args, **kwargs)

    return wrapper
