"""Cubic B-spline basis functions on five knots (docs/theory.md sections 3-5).

Float evaluation is vectorised over many (knots, parameter) pairs. The refinement and
reverse-transformation formulas work on exact ``Fraction`` knot values so that every
coefficient the library derives from them is exact.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence

import numpy as np


def _div(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den with 0/0 = 0 (Cox-de Boor convention); den == 0 gives 0."""
    out = np.zeros(np.broadcast(num, den).shape)
    nz = den != 0
    np.divide(num, den, out=out, where=nz)
    return out


def cubic_basis(knots: np.ndarray, x: np.ndarray, *, derivative: bool = False):
    """Evaluate ``N[k0..k4](x)`` (and optionally its derivative) pairwise.

    Parameters
    ----------
    knots : ndarray, shape (m, 5)
        Non-decreasing knot quintuples.
    x : ndarray, shape (m,)
        Parameters; intervals are half-open ``[k_a, k_a+1)``.

    Returns
    -------
    values : ndarray, shape (m,)
    deriv : ndarray, shape (m,), only with ``derivative=True``
    """
    # one contiguous row per knot position (5, m): the same operations on each element
    # as on columns of the (m, 5) array, but numpy's loops run over m, not over 4 entries
    k = np.ascontiguousarray(np.asarray(knots, dtype=float).T)
    x = np.asarray(x, dtype=float)
    n = [((k[a] <= x) & (x < k[a + 1])).astype(float) for a in range(4)]  # degree 0
    for p in (1, 2):
        n = [_div(x - k[a], k[a + p] - k[a]) * n[a]
             + _div(k[a + p + 1] - x, k[a + p + 1] - k[a + 1]) * n[a + 1]
             for a in range(4 - p)]  # degree p
    a = _div(x - k[0], k[3] - k[0]) * n[0]
    b = _div(k[4] - x, k[4] - k[1]) * n[1]
    if not derivative:
        return a + b
    d = 3 * (_div(n[0], k[3] - k[0]) - _div(n[1], k[4] - k[1]))
    return a + b, d


# ---------------------------------------------------------------- exact 1D identities
def refine(knots: Sequence[Fraction], k: Fraction):
    """Insert knot *value* ``k`` (``s0 < k < s4``) into ``N[s0..s4]`` (docs/theory.md section 4).

    Value form of :func:`tsplines.blending.refine_1d` (the new knot goes after equal
    values). Returns ``[(c, first_five), (d, last_five)]``, zero coefficients dropped,
    with ``N[s] = c N[first] + d N[second]`` exactly.
    """
    from bisect import bisect_right

    from .blending import refine_1d
    s = list(knots)
    if not s[0] < k < s[4]:
        raise ValueError(f"refine: knot {k} must lie strictly inside ({s[0]}, {s[4]})")
    pos = bisect_right(s, k)
    merged = s[:pos] + [k] + s[pos:]
    q = tuple(i for i in range(6) if i != pos)
    return [(c, tuple(merged[i] for i in piece)) for c, piece in refine_1d(merged, q, pos)]
