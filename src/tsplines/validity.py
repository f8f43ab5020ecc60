"""The validity rules of a T-mesh (docs/theory.md section 1, the frame convention), each once.

A point's edges are the bit set of the unit edges meeting there (``LEFT | RIGHT | DOWN |
UP``). The rules below decide from those bits and the index range ``[0, M] x [0, N]``:

* a *vertex* is a point where edges meet other than straight through (valence 3 or 4,
  or an L-shaped corner); an *anchor* is a vertex of the anchor region ``[2, M-2] x
  [2, N-2]``;
* a valid mesh has no *dangling* edge end (valence 1), no L-shaped corner other than the
  four corners of the index domain, no T-junction that points into a zero-width boundary
  strip, and complete frame lines ``0, 1, 2, 3, M-3, M-2, M-1, M`` (likewise in ``j``).

:meth:`tsplines.TMesh.validate` applies them to every point of a mesh; the edit checks
of removal (:mod:`tsplines.removal`) and the edit session
(:class:`~tsplines.workspace.Workspace`) to the points an edit changed.
"""

from __future__ import annotations

import numpy as np

# direction bits of the edges meeting at a grid point
LEFT, RIGHT, DOWN, UP = 1, 2, 4, 8
L_CORNERS = (LEFT | DOWN, LEFT | UP, RIGHT | DOWN, RIGHT | UP)
POPCOUNT = np.array([bin(k).count("1") for k in range(16)], dtype=np.int8)
_VALENCE = tuple(int(k) for k in POPCOUNT)  # plain ints: the scalar rules run in edit loops

# the kinds of point defect (TMesh.validate's Defect.kind)
DANGLING, CORNER, STRIP = "dangling", "corner", "strip"


def valence(bits: int) -> int:
    """Number of unit edges meeting at a point."""
    return _VALENCE[bits]


def is_vertex(bits: int) -> bool:
    """Edges meet at the point other than straight through."""
    return _VALENCE[bits] >= 3 or bits in L_CORNERS


def vertex_mask(bits: np.ndarray) -> np.ndarray:
    """:func:`is_vertex` of an array of bit sets: a point with a horizontal and a vertical
    edge (valence 3 or 4, or an L), in two bit tests (faster than a table lookup)."""
    b = np.asarray(bits)
    return ((b & (LEFT | RIGHT)) != 0) & ((b & (DOWN | UP)) != 0)


def in_anchor_region(i: int, j: int, m: int, n: int) -> bool:
    """``(i, j)`` lies in ``[2, M-2] x [2, N-2]``, where vertices carry control points."""
    return 2 <= i <= m - 2 and 2 <= j <= n - 2


def anchor_region_mask(pts: np.ndarray, m: int, n: int) -> np.ndarray:
    """:func:`in_anchor_region` of index points, shape (k, 2)."""
    return anchor_region_ij(pts[:, 0], pts[:, 1], m, n)


def anchor_region_ij(i: np.ndarray, j: np.ndarray, m: int, n: int) -> np.ndarray:
    """:func:`in_anchor_region` of index points given as two arrays ``i``, ``j``."""
    return (i >= 2) & (i <= m - 2) & (j >= 2) & (j <= n - 2)


def is_fixed_corner(i: int, j: int, m: int, n: int) -> bool:
    """``(i, j)`` is one of the 16 corner anchors of the boundary strips (never removed:
    the four corner values of the surface depend on them alone)."""
    return i in (2, 3, m - 3, m - 2) and j in (2, 3, n - 3, n - 2)


def is_dangling(bits: int) -> bool:
    """One edge ends at the point without meeting another."""
    return _VALENCE[bits] == 1


def is_bad_corner(i: int, j: int, bits: int, m: int, n: int) -> bool:
    """An L-shaped corner other than a corner of the index domain (a face that is not a
    rectangle)."""
    return bits in L_CORNERS and (i, j) not in ((0, 0), (m, 0), (0, n), (m, n))


def points_into_strip(i: int, j: int, bits: int, m: int, n: int) -> bool:
    """A T-junction whose missing edge lies in a zero-width boundary strip: from the
    boundary line (3, M-3) or from its frame side (2, M-2). A line that reaches the
    boundary line must continue across the strip (docs/theory.md section 9, pitfall 3)."""
    if _VALENCE[bits] != 3:
        return False
    missing = 15 & ~bits
    return any(missing == edge and (i, j)[axis] == _strip_line(at, (m, n)[axis])
               for edge, axis, at in _STRIP_ENDS)


# the T-junctions that point into a boundary strip: (missing edge, axis of the line the
# point lies on, 0 for a column i, 1 for a row j, and that line: counted from the start
# when >= 0, from the end M or N when negative)
_STRIP_ENDS = ((LEFT, 0, 3), (LEFT, 0, -2), (RIGHT, 0, -3), (RIGHT, 0, 2),
               (DOWN, 1, 3), (DOWN, 1, -2), (UP, 1, -3), (UP, 1, 2))


def _strip_line(at: int, end: int) -> int:
    return at if at >= 0 else end + at


def point_defect(i: int, j: int, bits: int, m: int, n: int) -> str | None:
    """The defect at a point, if any: :data:`DANGLING`, :data:`CORNER` or :data:`STRIP`
    (at most one applies: they need valence 1, 2 and 3)."""
    if is_dangling(bits):
        return DANGLING
    if is_bad_corner(i, j, bits, m, n):
        return CORNER
    if points_into_strip(i, j, bits, m, n):
        return STRIP
    return None


def may_have_defect(bits: np.ndarray) -> np.ndarray:
    """Points that :func:`point_defect` needs to look at (valence 1 or 3, or an L shape):
    a vectorised prefilter for whole-mesh checks."""
    val = POPCOUNT[bits]
    return (val == 1) | (val == 3) | np.isin(bits, L_CORNERS)


def defect_mask(i: np.ndarray, j: np.ndarray, bits: np.ndarray, m: int, n: int) -> np.ndarray:
    """Where :func:`point_defect` is not None, for arrays of points ``i``, ``j`` and their
    bit sets (the same rules, vectorised; a whole-mesh check runs the scalar rule only on
    these points, for the kind and the message)."""
    bits = np.asarray(bits)
    val = POPCOUNT[bits]
    corner = np.isin(bits, L_CORNERS) & ~(((i == 0) | (i == m)) & ((j == 0) | (j == n)))
    missing = 15 & ~bits
    strip = np.zeros(np.shape(bits), dtype=bool)
    for edge, axis, at in _STRIP_ENDS:  # points_into_strip's table
        strip |= (missing == edge) & ((i, j)[axis] == _strip_line(at, (m, n)[axis]))
    strip &= val == 3
    return (val == 1) | corner | strip


def frame_lines(last: int) -> list[int]:
    """The frame lines ``0, 1, 2, 3, last-3, last-2, last-1, last`` (sorted, distinct),
    which must be complete lines."""
    return sorted({0, 1, 2, 3, last - 3, last - 2, last - 1, last})


def is_complete_line(segs: np.ndarray, line: int, length: int) -> bool:
    """Maximal segments ``segs`` (rows ``(line, a, b)``) cover ``line`` from 0 to ``length``."""
    on = segs[segs[:, 0] == line]
    return bool(len(on) == 1 and on[0, 1] == 0 and on[0, 2] == length)


def across_strip(a: int, b: int, last: int) -> tuple[int, int]:
    """An edge ``a..b`` that reaches a boundary line (3 or ``last - 3``) extended across
    the zero-width strip beyond it, so that it leaves no T-junction pointing into it."""
    return (2 if a == 3 else a), (last - 2 if b == last - 3 else b)
