"""BLAS threads for the many small dense problems of exact simplification.

``simplify`` solves hundreds of small least-squares problems (tens of unknowns, a few
hundred rows: :mod:`tsplines.projection`). OpenBLAS runs these on all its threads, which
only costs: on a loaded 2-core machine such an ``lstsq`` took many times as long with
OpenBLAS's default threads as with one (docs/performance.md, "Slow simplify cases").
:func:`single_blas_thread` limits BLAS to one thread for the duration, through
``threadpoolctl`` (the optional extra ``fast``); without it, it does nothing.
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
