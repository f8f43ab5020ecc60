"""Type aliases of the public API's arguments (what the functions accept, for type checkers
and readers; the functions validate at run time all the same)."""

from __future__ import annotations

from fractions import Fraction
from typing import Sequence, TypeAlias, Union

import numpy as np
from numpy.typing import ArrayLike

from .anchor import Anchor

#: an exact knot value: converted exactly (``float`` by its shortest repr, ``str`` as a
#: fraction such as ``"1/3"``); :mod:`tsplines.knots`
KnotValue: TypeAlias = Union[int, float, Fraction, str, np.integer, np.floating]
#: a knot vector: a sequence (or 1-D array) of knot values
KnotVector: TypeAlias = Union[Sequence[KnotValue], np.ndarray]
#: an anchor of a surface: an :class:`~tsplines.Anchor` or its index pair ``(i, j)``
AnchorRef: TypeAlias = Union[Anchor, tuple[int, int], Sequence[int], np.ndarray]
#: parameter points ``(s, t)``: array_like of shape (n, 2) (or (2,))
Params: TypeAlias = ArrayLike
#: edge segments ``(line, start, stop)``: array_like of integer triples
Segments: TypeAlias = ArrayLike

__all__ = ["AnchorRef", "ArrayLike", "KnotValue", "KnotVector", "Params", "Segments"]
