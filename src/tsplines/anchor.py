"""The :class:`Anchor` of a control point: its index pair and exact knot values.

Its own small module (importing nothing of the package) so that both the type aliases
of :mod:`tsplines.hints` and :mod:`tsplines.surface` can take it without importing each
other; ``tsplines.Anchor`` and ``tsplines.surface.Anchor`` are this class.
"""

from __future__ import annotations

from fractions import Fraction
from typing import NamedTuple

__all__ = ["Anchor"]


class Anchor(NamedTuple):
    """An anchor: its index point ``(i, j)`` and exact knot values ``(s, t) = (S[i], T[j])``."""

    index: tuple[int, int]
    knots: tuple[Fraction, Fraction]
