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
    k = np.asarray(knots, dtype=float)
    x = np.asarray(x, dtype=float)[:, None]
    n = ((k[:, :-1] <= x) & (x < k[:, 1:])).astype(float)  # degree 0, shape (m, 4)
    for p in (1, 2):
        left = _div(x - k[:, :-p - 1], k[:, p:-1] - k[:, :-p - 1]) * n[:, :-1]
        right = _div(k[:, p + 1:] - x, k[:, p + 1:] - k[:, 1:-p]) * n[:, 1:]
        n = left + right  # degree p, shape (m, 4 - p)
    a = _div(x[:, 0] - k[:, 0], k[:, 3] - k[:, 0]) * n[:, 0]
    b = _div(k[:, 4] - x[:, 0], k[:, 4] - k[:, 1]) * n[:, 1]
    if not derivative:
        return a + b
    d = 3 * (_div(n[:, 0], k[:, 3] - k[:, 0]) - _div(n[:, 1], k[:, 4] - k[:, 1]))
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
