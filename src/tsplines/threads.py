"""BLAS threads for the many small dense problems of exact simplification.

``simplify`` solves hundreds of small least-squares problems (tens of unknowns, a few
hundred rows: :mod:`tsplines.projection`). OpenBLAS runs these on all its threads, which
only costs: on a loaded 2-core machine a 512 x 20 ``lstsq`` took 5 ms with the default
threads and 0.4 ms with one (``bench/bench_slow_cases.py``). :func:`single_blas_thread`
limits BLAS to one thread for the duration, through ``threadpoolctl`` (the optional
extra ``fast``); without it, it does nothing.
"""

from __future__ import annotations

import contextlib


def single_blas_thread():
    """A context manager: BLAS on one thread inside (a no-op without threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")
