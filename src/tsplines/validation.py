"""Validation of the tolerances the library's functions take (one rule for ``tol=``)."""

from __future__ import annotations

import math
import numbers

import numpy as np


def check_tolerance(tol, *, error: type[Exception], name: str = "tol", optional: bool = True,
                    positive: bool = False, prefix: str = "") -> float | None:
    """``tol`` as a float: a real, finite number (not a bool, str or complex), ``>= 0``
    (``> 0`` with ``positive``), or ``None`` when ``optional``; else ``error`` with a message
    that names the argument (after ``prefix``)."""
    if tol is None and optional:
        return None
    want = ("a finite number > 0" if positive else "a finite number >= 0") + \
        (" or None" if optional else "")
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, numbers.Real):
        raise error(f"{prefix}{name} must be {want}, got {type(tol).__name__} {tol!r}")
    try:
        t = float(tol)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{prefix}{name} must be {want}, got {tol!r}") from None
    if not (math.isfinite(t) and (t > 0 if positive else t >= 0)):
        raise error(f"{prefix}{name} must be {want}, got {tol!r}")
    return t
