"""The T-mesh in index space (docs/theory.md section 1).

Vertical index lines ``i = 0..M`` carry the knot values ``S[i]`` (constant s), horizontal
index lines ``j = 0..N`` carry ``T[j]``. Edges are unions of unit segments between
neighbouring index points and are stored as maximal segments:

* ``horizontal``: ``(j, i0, i1)``, the segment of row ``j`` from column ``i0`` to ``i1``;
* ``vertical``: ``(i, j0, j1)``, the segment of column ``i`` from row ``j0`` to ``j1``.

Conventions (checked by :meth:`TMesh.validate`; each rule is a function of
:mod:`tsplines.validity`, shared with the edit checks of removal):

* ``S`` and ``T`` are clamped cubic knot vectors (:func:`tsplines.knots.knot_vector_defects`);
* the *frame* lines ``i in {0, 1, 2, 3, M-3, M-2, M-1, M}`` and likewise in ``j`` are
  complete lines: lines 3 and M-3 are the domain boundary, 2..3 and M-3..M-2 the
  zero-width boundary strips, 0 and 1 (M-1 and M) carry the clamped end knots. A partial
  line inside the clamped knots would give two index keys to one function;
* no T-junction points into a zero-width boundary strip (a line that reaches the
  boundary line continues across the strip), so every boundary value keeps its two
  anchors (docs/theory.md section 9, pitfall 3);
* every face is a rectangle: no dangling edge (valence-1 point) and no L-shaped corner
  other than the four corners of the index domain.

A grid point is a *vertex* when edges meet there other than straight through. The
*anchors* (the points that carry control points) are the vertices with ``2 <= i <= M-2``
and ``2 <= j <= N-2``, in ``(i, j)`` lexicographic order; control point ``k`` of a
:class:`~tsplines.surface.TSpline` belongs to anchor ``k``.

The mesh is an immutable value object. Derived topology is computed once on first use,
each table by one builder for every mesh: the point-pass arrays (edge flags, vertices,
anchors, the index-keyed crossing tables) from the segments, knot inference
(:mod:`tsplines.inference`) and the anchor and support queries from the persistent
label-keyed tables (:mod:`tsplines.tables`). A mesh made from segments builds those
tables from them on first use; a mesh made by a local edit (:mod:`tsplines.refinement`,
:mod:`tsplines.removal`) starts from tables derived from its parent's in time
independent of the mesh size, and builds its segments from them when first used (never
from the parent's arrays).

The array primitives it shares with its tables (unit edges, the point pass, sorted-key
windows, the anchor splice) are in :mod:`tsplines.mesh_arrays`; the edge-flag bits and
the validity rules in :mod:`tsplines.validity`.

Internal interface (names without an underscore but not public API, not in
``tsplines.__all__``): :func:`trusted_mesh` (a mesh from checked segments, for
:mod:`tsplines.knot_lines`), :func:`edited_mesh` (a mesh edited at given points, its
local tables derived from its parent's, for :mod:`tsplines.workspace`) and
:func:`is_full_grid` (every index line one complete segment: a B-spline's tensor grid,
for knot-line removal and STEP export). No other module calls this module's underscore
names.
"""

from __future__ import annotations

import warnings
from bisect import bisect_right
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple, Sequence

import numpy as np

from .errors import TMeshError
from .hints import ArrayLike, KnotValue, KnotVector, Segments
from .inference import quintuples, with_sentinels
from .knots import knot_floats, knot_vector_defect_list, knot_vector_floats
from .mesh_arrays import AnchorSplice, maximal_segments, point_flags, unit_edges
from .validity import (CORNER, DANGLING, DOWN, LEFT, POPCOUNT, RIGHT, STRIP, UP,
                       anchor_region_ij, anchor_region_mask, defect_mask, frame_lines,
                       is_complete_line, may_have_defect,
                       point_defect, vertex_mask)

if TYPE_CHECKING:
    from .tables import LocalTables

# the direction bits (LEFT, RIGHT, DOWN, UP) and the validity rules live in validity.py


@dataclass(frozen=True)
class Defect:
    """One defect found by :meth:`TMesh.validate`.

    ``kind`` is a short keyword (``"knots"``, ``"range"``, ``"frame"``, ``"strip"``,
    ``"dangling"``, ``"corner"``); ``location`` what the defect concerns:

    * ``"knots"``: ``("S", k)`` or ``("T", k)``, the first offending position of the knot
      vector (``k`` is ``None`` when the vector is too short);
    * ``"range"``: ``("horizontal" | "vertical", line, start, stop)``, the segment;
    * ``"frame"``: ``("row" | "column", line)``;
    * ``"strip"``, ``"dangling"``, ``"corner"``: the index point ``(i, j)``.
    """

    kind: str
    message: str
    location: tuple | None = None

    def __str__(self) -> str:
        return self.message


class Extension(NamedTuple):
    """A T-junction extension (docs/theory.md section 3): a closed segment on one index line.

    ``direction`` is ``"s"`` for a horizontal extension (on row ``line``, columns
    ``start..stop``) and ``"t"`` for a vertical one (on column ``line``, rows
    ``start..stop``). ``junction`` is the T-junction's index point.
    """

    junction: tuple[int, int]
    direction: str
    line: int
    start: int
    stop: int


def _as_segments(segments, *, name: str) -> np.ndarray:
    """Check and orient a sequence of ``(line, a, b)`` triples; returns an (k, 3) int array."""
    quick = _segment_array(segments)
    if quick is not None:
        return quick
    try:
        items = list(segments)
    except TypeError:
        raise TMeshError(f"{name} segments must be a sequence of (line, start, stop)") from None
    out = np.empty((len(items), 3), dtype=np.int64)
    for k, seg in enumerate(items):
        try:
            vals = list(seg)
        except TypeError:
            raise TMeshError(f"{name} segment #{k} = {seg!r} is not a (line, start, stop) "
                             "triple") from None
        if len(vals) != 3:
            raise TMeshError(f"{name} segment #{k} = {seg!r} has {len(vals)} entries, expected 3")
        for v in vals:
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise TMeshError(f"{name} segment #{k} = {seg!r}: indices must be integers")
        line, a, b = (int(v) for v in vals)
        if max(abs(line), abs(a), abs(b)) >= 1 << 30:
            raise TMeshError(f"{name} segment #{k} = {seg!r}: index too large")
        if a == b:
            raise TMeshError(f"{name} segment #{k} = {seg!r} has zero length")
        out[k] = (line, min(a, b), max(a, b))
    return out


def _segment_array(segments) -> np.ndarray | None:
    """:func:`_as_segments` of an integer ndarray (k, 3) that it accepts, in array
    operations (a new array); ``None`` for anything else, which then takes the checks
    one by one (and their messages)."""
    if not (isinstance(segments, np.ndarray) and segments.dtype.kind in "iu"
            and segments.ndim == 2 and segments.shape[1] == 3):
        return None
    limit = 1 << 30  # the loop's bound on |index|, tested before any cast can wrap
    if len(segments) and (int(segments.max()) >= limit or int(segments.min()) <= -limit):
        return None
    seg = segments.astype(np.int64)
    if (seg[:, 1] == seg[:, 2]).any():
        return None
    out = np.empty_like(seg)
    out[:, 0] = seg[:, 0]
    np.minimum(seg[:, 1], seg[:, 2], out=out[:, 1])
    np.maximum(seg[:, 1], seg[:, 2], out=out[:, 2])
    return out


def _maximal(units: np.ndarray) -> np.ndarray:
    """Merge sorted unique unit segments into maximal segments ``(line, a, b)``."""
    if len(units) == 0:
        return np.empty((0, 3), dtype=np.int64)
    brk = np.ones(len(units), dtype=bool)
    brk[1:] = (units[1:, 0] != units[:-1, 0]) | (units[1:, 1] != units[:-1, 1] + 1)
    starts = np.flatnonzero(brk)
    ends = np.append(starts[1:], len(units)) - 1
    return np.stack([units[starts, 0], units[starts, 1], units[ends, 1] + 1], axis=1)



class _Table:
    """A derived table of a mesh, built on first use by the decorated builder (the one
    way to build it, whatever made the mesh) and stored in the instance, so later reads
    are plain lookups. The segments and the local tables are tables too: a mesh is
    given one of them and builds the other on first use."""

    def __init__(self, build):
        self.build = build
        self.__doc__ = build.__doc__

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.build(obj)
        return value


class _Array(_Table):
    """A whole-mesh array (one of :data:`_ARRAYS`): one builder, the same for every mesh,
    run on its own when the array is first read. The point-pass arrays come from the
    segments (:func:`~tsplines.mesh_arrays.point_flags`), the knot quintuples and the
    reach from the :class:`~tsplines.tables.LocalTables` (docs/design.md, "One state
    per mesh")."""


# the whole-mesh arrays, each built from earlier ones, the segments or the tables
_ARRAYS = ("_flags_grid_sparse", "_vertex_keys", "anchor_indices", "_crossings",
           "anchor_knot_indices", "_support_reach")
# the derived tables a mesh may hold (see TMesh.built_tables)
_DERIVED = ("_hot", "_h", "_v", "vertices") + _ARRAYS


class TMesh:
    """An index-space T-mesh with exact, global clamped knot vectors.

    Parameters
    ----------
    s_knots, t_knots : sequence of knot values
        ``S[0..M]`` and ``T[0..N]``; converted exactly (:mod:`tsplines.knots`).
    horizontal : sequence of ``(j, i0, i1)``
        Horizontal edge segments (row ``j``, columns ``i0..i1``). Overlapping or touching
        segments on one line are merged.
    vertical : sequence of ``(i, j0, j1)``
        Vertical edge segments (column ``i``, rows ``j0..j1``).

    Construction only normalises; call :meth:`validate` (or :meth:`check`) to find
    topological defects. Use :meth:`from_grid` for a full tensor grid.
    """

    # A mesh is given by its segments (the constructor, _trusted) or by its LocalTables
    # (_derived, made by a local edit); the other one is built from it on first use
    # (LocalTables.from_segments / LocalTables.segments). Every other derived table has
    # one builder for every mesh: the point-pass arrays from the segments, knot
    # inference and the anchor queries from the tables. No method asks how the mesh was
    # made or which tables exist.

    def __init__(self, s_knots: KnotVector, t_knots: KnotVector, horizontal: Segments,
                 vertical: Segments) -> None:
        self._s, sf = knot_vector_floats(s_knots, name="S")
        self._t, tf = knot_vector_floats(t_knots, name="T")
        if sf is not None and tf is not None:
            self.__dict__["_knot_floats"] = (sf, tf)
        h = _as_segments(horizontal, name="horizontal")
        v = _as_segments(vertical, name="vertical")
        # segments outside the index range are kept aside for validate() to report; they
        # are never expanded into unit edges (a huge index must not exhaust memory)
        h, v, self._out_of_range = self._split_range(h, v, ((), ()))
        self._h = maximal_segments(h)
        self._v = maximal_segments(v)
        self._h.flags.writeable = False
        self._v.flags.writeable = False

    def _split_range(self, h: np.ndarray, v: np.ndarray, aside: tuple) -> tuple:
        """``(h_in, v_in, aside + out-of-range segments as tuples)`` for this index range."""
        m, n = self.M, self.N
        h_ok = (h[:, 0] >= 0) & (h[:, 0] <= n) & (h[:, 1] >= 0) & (h[:, 2] <= m)
        v_ok = (v[:, 0] >= 0) & (v[:, 0] <= m) & (v[:, 1] >= 0) & (v[:, 2] <= n)
        out = (aside[0] + tuple(map(tuple, h[~h_ok].tolist())),
               aside[1] + tuple(map(tuple, v[~v_ok].tolist())))
        return h[h_ok], v[v_ok], out

    @classmethod
    def _trusted(cls, s_knots, t_knots, h: np.ndarray, v: np.ndarray, *,
                 floats: tuple[np.ndarray, np.ndarray] | None = None) -> "TMesh":
        """Internal fast path: knots already Fractions, segments already maximal arrays
        inside the index range; ``floats``, if given, ``float`` of every knot of ``S``
        and of ``T`` (read-only arrays). Nothing is checked here: :meth:`check` does
        the same work on this mesh as on one made by the constructor."""
        self = cls.__new__(cls)
        self._s, self._t = tuple(s_knots), tuple(t_knots)
        self._h, self._v = h, v
        self._out_of_range = ((), ())
        self._h.flags.writeable = False
        self._v.flags.writeable = False
        if floats is not None:
            self.__dict__["_knot_floats"] = floats
        return self

    @classmethod
    def _derived(cls, s_knots, t_knots, tables: "LocalTables") -> "TMesh":
        """Internal: a mesh known by its :class:`~tsplines.tables.LocalTables` (made by a
        local edit); its segments and arrays are built from them on first use."""
        self = cls.__new__(cls)
        self._s, self._t = tuple(s_knots), tuple(t_knots)
        self._out_of_range = ((), ())
        self.__dict__["_hot"] = tables
        return self

    # the two given forms of a mesh: each is built from the other when not given
    @_Table
    def _h(self) -> np.ndarray:
        return self._hot.segments(True)

    @_Table
    def _v(self) -> np.ndarray:
        return self._hot.segments(False)

    @_Table
    def _hot(self):
        from .tables import LocalTables
        return LocalTables.from_segments(self.M, self.N, self._h, self._v,
                                         self._flags_grid_sparse)  # the point pass, once

    def __getstate__(self) -> dict:
        # the segments define the mesh; every table is rebuilt on first use
        return {"_s": self._s, "_t": self._t, "_h": self._h, "_v": self._v,
                "_out_of_range": self._out_of_range}

    @classmethod
    def from_grid(cls, s_knots: KnotVector, t_knots: KnotVector) -> "TMesh":
        """The full tensor grid on knot vectors ``S`` and ``T`` (a B-spline's T-mesh)."""
        s, sf = knot_vector_floats(s_knots, name="S")
        t, tf = knot_vector_floats(t_knots, name="T")
        return cls.from_grid_knots(s, t, None if sf is None or tf is None else (sf, tf))

    @classmethod
    def from_grid_knots(cls, s: tuple[Fraction, ...], t: tuple[Fraction, ...],
                        floats: tuple[np.ndarray, np.ndarray] | None = None) -> "TMesh":
        """Internal: :meth:`from_grid` of knots already converted (tuples of Fractions;
        ``floats`` as for :meth:`_trusted`)."""
        m, n = len(s) - 1, len(t) - 1
        if m < 1 or n < 1:
            raise TMeshError("a grid needs at least two knots in each direction")
        # the constructor's segments, already maximal, sorted and inside the range
        h = np.stack([np.arange(n + 1), np.zeros(n + 1, dtype=np.int64),
                      np.full(n + 1, m)], axis=1).astype(np.int64)
        v = np.stack([np.arange(m + 1), np.zeros(m + 1, dtype=np.int64),
                      np.full(m + 1, n)], axis=1).astype(np.int64)
        return cls._trusted(s, t, h, v, floats=floats)

    # ------------------------------------------------------------------ basic data
    @property
    def s_knots(self) -> tuple[Fraction, ...]:
        """``S[0..M]``, exact."""
        return self._s

    @property
    def t_knots(self) -> tuple[Fraction, ...]:
        """``T[0..N]``, exact."""
        return self._t

    @property
    def M(self) -> int:
        """Index of the last vertical line."""
        return len(self._s) - 1

    @property
    def N(self) -> int:
        """Index of the last horizontal line."""
        return len(self._t) - 1

    @_Table
    def _knot_floats(self) -> tuple[np.ndarray, np.ndarray]:
        return knot_floats(self._s), knot_floats(self._t)

    def knot_floats(self) -> tuple[np.ndarray, np.ndarray]:
        """Internal: ``float`` of every knot of ``S`` and of ``T`` (``inf`` beyond the
        float range), read-only arrays, computed once (or taken from the float input)."""
        return self._knot_floats

    def _is_full_grid(self) -> bool:
        """Every index line is one segment over the whole index range (as
        :meth:`from_grid` makes), found from the maximal segments in O(M + N)."""
        if self._out_of_range != ((), ()):
            return False
        m, n = self.M, self.N
        h, v = self._h, self._v
        return bool(len(h) == n + 1 and len(v) == m + 1 and m >= 1 and n >= 1
                    and (h[:, 1] == 0).all() and (h[:, 2] == m).all()
                    and (v[:, 1] == 0).all() and (v[:, 2] == n).all()
                    and (h[:, 0] == np.arange(n + 1)).all()
                    and (v[:, 0] == np.arange(m + 1)).all())

    @property
    def horizontal(self) -> np.ndarray:
        """Maximal horizontal segments ``(j, i0, i1)``, shape (k, 3), sorted, read-only."""
        return self._h

    @property
    def vertical(self) -> np.ndarray:
        """Maximal vertical segments ``(i, j0, j1)``, shape (k, 3), sorted, read-only."""
        return self._v

    @property
    def domain(self) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
        """``((s_min, s_max), (t_min, t_max))``, exact (``S[3], S[M-3]``, ``T[3], T[N-3]``).

        Raises :class:`TMeshError` when a knot vector has fewer than 8 values.
        """
        if min(len(self._s), len(self._t)) < 8:
            raise TMeshError(f"no parameter domain: the knot vectors have {len(self._s)} and "
                             f"{len(self._t)} values, a clamped cubic one needs at least 8")
        return (self._s[3], self._s[-4]), (self._t[3], self._t[-4])

    def __eq__(self, other) -> bool:
        if not isinstance(other, TMesh):
            return NotImplemented
        return (self._s == other._s and self._t == other._t
                and np.array_equal(self._h, other._h) and np.array_equal(self._v, other._v)
                and self._out_of_range == other._out_of_range)

    def __hash__(self) -> int:
        return hash((self._s, self._t, self._h.tobytes(), self._v.tobytes()))

    def __repr__(self) -> str:
        return (f"TMesh(M={self.M}, N={self.N}, {len(self._h)} horizontal and "
                f"{len(self._v)} vertical segments, {len(self.anchor_indices)} anchors)")

    # ------------------------------------------------------------------ internal tables
    def crossing_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """Internal: the index-keyed crossing tables of knot inference
        (:mod:`tsplines.inference`): row-major keys ``j * (M + 1) + i`` of the points on
        vertical edges and column-major keys ``i * (N + 1) + j`` of the points on
        horizontal edges, with sentinels (read-only, built on first use)."""
        return self._crossings

    def local_tables(self) -> "LocalTables":
        """Internal: the persistent :class:`~tsplines.tables.LocalTables` of this mesh
        (derived by the edit that made it, or built from its segments on first use)."""
        return self._hot

    def has_local_tables(self) -> bool:
        """Internal: whether :meth:`local_tables` is built (or was derived by an edit)."""
        return "_hot" in self.__dict__

    def built_tables(self) -> frozenset[str]:
        """Internal: the names of the derived tables this mesh holds now, e.g.
        ``"anchor_indices"``, ``"_crossings"``, ``"_hot"`` (the local tables); for tests of what
        an edit derives eagerly and what it leaves for first use."""
        return frozenset(name for name in _DERIVED if name in self.__dict__)

    # ------------------------------------------------------------------ validity
    def validate(self) -> list[Defect]:
        """Every defect of the mesh, each with its location; empty when valid."""
        sf, tf = self.knot_floats()
        defects = [Defect("knots", msg, ("S", k))
                   for msg, k in knot_vector_defect_list(self._s, name="S", floats=sf)]
        defects += [Defect("knots", msg, ("T", k))
                    for msg, k in knot_vector_defect_list(self._t, name="T", floats=tf)]
        m, n = self.M, self.N
        for name, segs in zip(("horizontal", "vertical"), self._out_of_range):
            for line, a, b in segs:
                what = "row" if name == "horizontal" else "column"
                defects.append(Defect(
                    "range", f"{name} segment on {what} {line} from {a} to {b} lies outside "
                    f"the index range (rows 0..{n}, columns 0..{m})", (name, line, a, b)))
        if any(d.kind == "range" for d in defects) or m < 7 or n < 7:
            return defects
        if self._is_full_grid():
            # complete frame lines; every point has valence 4, or 3 on the border of the
            # index range missing its outward edge, or is a corner of it: no point defect
            return defects
        keys, fl = self._flags_grid_sparse
        for line in frame_lines(m):
            if not is_complete_line(self._v, line, n):
                defects.append(Defect("frame", f"frame column {line} must be a complete "
                                      f"vertical line from row 0 to {n}", ("column", line)))
        for line in frame_lines(n):
            if not is_complete_line(self._h, line, m):
                defects.append(Defect("frame", f"frame row {line} must be a complete "
                                      f"horizontal line from column 0 to {m}", ("row", line)))
        found: dict[str, list[tuple[int, int]]] = {DANGLING: [], STRIP: [], CORNER: []}
        keys, fl = (a[may_have_defect(fl)] for a in (keys, fl))
        i, j = np.divmod(keys, n + 1)
        bad = defect_mask(i, j, fl, m, n)  # the scalar rule below only where one applies
        for key, bits in zip(keys[bad].tolist(), fl[bad].tolist()):
            p = divmod(key, n + 1)
            kind = point_defect(p[0], p[1], bits, m, n)
            if kind is not None:
                found[kind].append(p)
        defects += [Defect(DANGLING, f"dangling edge: the edge ends at index point {p} without "
                           "meeting another edge", p) for p in found[DANGLING]]
        defects += [Defect(STRIP, f"T-junction at index point {p} points into the zero-width "
                           "boundary strip: the line must continue across the strip", p)
                    for p in found[STRIP]]
        defects += [Defect(CORNER, f"L-shaped corner at index point {p}: faces of a T-mesh "
                           "must be rectangles", p) for p in found[CORNER]]
        return defects

    def is_valid(self) -> bool:
        """``True`` when :meth:`validate` finds no defect."""
        return not self.validate()

    def check(self) -> "TMesh":
        """Raise :class:`TMeshError` listing the defects, or return the mesh unchanged."""
        if "_checked" in self.__dict__:  # immutable: once found valid, always valid
            return self
        defects = self.validate()
        if defects:
            shown = "; ".join(d.message for d in defects[:5])
            more = f" (and {len(defects) - 5} more)" if len(defects) > 5 else ""
            raise TMeshError(f"invalid T-mesh: {shown}{more}", defects)
        self.__dict__["_checked"] = True
        return self

    # ------------------------------------------------------------------ topology
    @_Array
    def _flags_grid_sparse(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted point keys ``i*(N+1)+j`` of every point touched by an edge, and their bits."""
        return point_flags(self.M, self.N, self._h, self._v)

    def edge_flags(self, i: int, j: int) -> int:
        """Bit set of the edges meeting at index point ``(i, j)`` (LEFT/RIGHT/DOWN/UP);
        0 for a point outside the index range."""
        if not (0 <= i <= self.M and 0 <= j <= self.N):
            return 0
        keys, fl = self._flags_grid_sparse
        k = i * (self.N + 1) + j
        p = np.searchsorted(keys, k)
        return int(fl[p]) if p < len(keys) and keys[p] == k else 0

    @_Array
    def _vertex_keys(self) -> tuple[np.ndarray, np.ndarray]:
        keys, fl = self._flags_grid_sparse
        is_vertex = vertex_mask(fl)
        return keys[is_vertex], fl[is_vertex]

    @cached_property
    def vertices(self) -> np.ndarray:
        """Index points of all vertices, shape (n, 2), ``(i, j)`` lexicographic, read-only."""
        keys, _ = self._vertex_keys
        out = np.stack([keys // (self.N + 1), keys % (self.N + 1)], axis=1)
        out.flags.writeable = False
        return out

    @_Array
    def anchor_indices(self) -> np.ndarray:
        """Index points of the anchors, shape (n, 2), ``(i, j)`` lexicographic, read-only
        (:attr:`tsplines.TSpline.anchors` is the tuple of :class:`~tsplines.Anchor`)."""
        vx = self.vertices
        out = np.ascontiguousarray(vx[anchor_region_mask(vx, self.M, self.N)])
        out.flags.writeable = False
        return out

    @cached_property
    def anchor_count(self) -> int:
        """The number of anchors (``len(anchor_indices)``), without building the array."""
        if self._is_full_grid():  # every point of [2, M-2] x [2, N-2] is a vertex
            return max(self.M - 3, 0) * max(self.N - 3, 0)
        keys, _ = self._vertex_keys
        i, j = np.divmod(keys, self.N + 1)
        return int(np.count_nonzero(anchor_region_ij(i, j, self.M, self.N)))

    @property
    def anchors(self) -> np.ndarray:
        """Deprecated name of :attr:`anchor_indices` (``TSpline.anchors`` is the tuple of
        :class:`~tsplines.Anchor`: one meaning per name)."""
        warnings.warn("TMesh.anchors is renamed TMesh.anchor_indices (TSpline.anchors is the "
                      "tuple of Anchor)", DeprecationWarning, stacklevel=2)
        return self.anchor_indices

    def anchors_supporting(self, points: ArrayLike) -> np.ndarray:
        """Positions of the anchors whose closed support box (in index space) contains
        any of ``points``; O(log n) plus the anchors in the column window of the points
        (the one support query, :meth:`tsplines.tables.LocalTables.supporting`)."""
        return self._hot.supporting(points)

    def anchors_overlapping(self, box: Sequence[int]) -> np.ndarray:
        """Positions of the anchors whose closed support box meets the index box
        ``(i0, i1, j0, j1)`` (:meth:`tsplines.tables.LocalTables.overlapping`)."""
        return self._hot.overlapping(box)

    @_Array
    def _support_reach(self) -> tuple[int, int]:
        """Largest index distance from an anchor to the left/right end of its support
        (an upper bound after local edits: the tables' search window)."""
        return self._hot.reach

    def anchor_point(self, position: int) -> tuple[int, int]:
        """Index point ``(i, j)`` of anchor ``position`` (``anchor_indices[position]``; a
        negative position counts from the end), from the tables, without the whole array."""
        n = len(self._hot)
        p = int(position) + n if int(position) < 0 else int(position)
        if not 0 <= p < n:
            raise IndexError(f"index {position} is out of bounds for axis 0 with size {n}")
        i, j = self._hot.anchor_points([p])[0].tolist()
        return i, j

    def anchor_position(self, i: int, j: int) -> int | None:
        """Position of anchor ``(i, j)`` in :attr:`anchor_indices`, or ``None`` if it is no anchor
        (also for a point outside the index range)."""
        if not (0 <= i <= self.M and 0 <= j <= self.N):
            return None
        return self._hot.position(i, j)

    # ------------------------------------------------------------------ local edits
    def _edited(self, points, bits, rows: dict, cols: dict) -> tuple["TMesh", "AnchorSplice"]:
        """This mesh with the edges at the sorted distinct index ``points`` changed so
        that their edge flags are ``bits``; ``rows``/``cols`` hold the new intervals of
        every modified line. Returns the new mesh and the anchor splice to it.

        The new mesh's local tables are derived from this mesh's (time independent of
        the mesh size); everything else of it is built from them on first use, so a
        chain of edits never keeps its ancestors' arrays alive.
        """
        tables, splice = self._hot.edited(points, bits, rows, cols)
        return TMesh._derived(self._s, self._t, tables), splice

    # ------------------------------------------------------------------ knot inference
    @_Array
    def _crossings(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted keys of the points on vertical edges (row-major ``j*(M+1)+i``) and on
        horizontal edges (column-major ``i*(N+1)+j``), padded with sentinels."""
        n1, m1 = self.N + 1, self.M + 1
        keys, fl = self._flags_grid_sparse
        ii, jj = keys // n1, keys % n1
        onv = (fl & (UP | DOWN)) != 0
        onh = (fl & (LEFT | RIGHT)) != 0
        vrow = np.sort(jj[onv] * m1 + ii[onv])
        hcol = keys[onh]  # already sorted column-major
        return with_sentinels(vrow), with_sentinels(hcol)

    def knot_indices(self, points: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Index quintuples by ray casting (docs/theory.md section 2).

        Parameters
        ----------
        points : array_like of int, shape (n, 2), optional
            Index points; default :attr:`anchor_indices`. A point need not be a vertex.

        Returns
        -------
        si, ti : ndarray of int, shape (n, 5)
            ``si = [i0, i1, i, i3, i4]``: the two nearest vertical lines met by the rays
            toward -s and +s (perpendicular edges only, closed segments, through faces);
            likewise ``ti``. Knot values are ``S[si]``, ``T[ti]``. Each query costs
            O(log n) (binary search in the sorted crossing tables).

        Raises
        ------
        TMeshError
            If a point lies outside the index range ``[0, M] x [0, N]``, or a ray meets
            fewer than two lines (only on an invalid mesh).
        """
        pts = (self.anchor_indices if points is None
               else np.asarray(points, dtype=np.int64).reshape(-1, 2))
        i, j = pts[:, 0], pts[:, 1]
        out = np.flatnonzero((i < 0) | (i > self.M) | (j < 0) | (j > self.N))
        if len(out):
            raise TMeshError(f"knot inference at index point {tuple(pts[out[0]].tolist())}: "
                             f"outside the index range [0, {self.M}] x [0, {self.N}]")
        return self._hot.knot_indices(pts)

    @_Array
    def anchor_knot_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """``knot_indices()`` of every anchor, computed once (read-only arrays): the
        tables' quintuples, inferred per block of anchors (kept by the tables)."""
        si, ti = self._hot.all_quintuples()
        si.flags.writeable = False
        ti.flags.writeable = False
        return si, ti

    def grid_knot_indices(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The knot quintuples of a full tensor grid, per anchor column and row, found
        locally; ``None`` for any other mesh.

        A full grid (every index line one segment over the whole range, as
        :meth:`from_grid` makes) has every vertex of ``[2, M-2] x [2, N-2]`` as an anchor,
        in position ``(i - 2) (N - 3) + (j - 2)``, and every row meets every vertical
        line, so the s quintuple of anchor ``(i, j)`` depends on ``i`` alone (and the t
        one on ``j``). Returns ``(si, ti)`` of shapes (M - 3, 5) and (N - 3, 5): the one
        ray-casting rule (:func:`~tsplines.inference.quintuples`) on the crossings of one
        row and of one column, O(M + N), without the whole mesh's tables.
        """
        m, n = self.M, self.N
        if m < 4 or n < 4 or not self._is_full_grid():
            return None
        m1, n1 = m + 1, n + 1
        i = np.arange(2, m - 1, dtype=np.int64)
        j = np.arange(2, n - 1, dtype=np.int64)
        # the crossings of row 2 (every column) and of column 2 (every row)
        row = with_sentinels(2 * m1 + np.arange(m1, dtype=np.int64))
        col = with_sentinels(2 * n1 + np.arange(n1, dtype=np.int64))
        si = quintuples(row, 2 * m1 + i, np.full(len(i), 2), m1,
                        np.stack([i, np.full(len(i), 2)], axis=1), "s")
        ti = quintuples(col, 2 * n1 + j, np.full(len(j), 2), n1,
                        np.stack([np.full(len(j), 2), j], axis=1), "t")
        return si, ti

    def local_knots(self, i: int, j: int) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
        """Exact knot quintuples ``(S[si], T[ti])`` inferred at index point ``(i, j)``."""
        si, ti = self.knot_indices([(i, j)])
        return (tuple(self._s[k] for k in si[0].tolist()),
                tuple(self._t[k] for k in ti[0].tolist()))

    # ------------------------------------------------------------------ analysis suitability
    def t_junctions(self) -> list[tuple[tuple[int, int], int]]:
        """Interior T-junctions as ``((i, j), missing_direction_bit)``.

        A T-junction counts when its missing unit edge lies inside the anchor region
        ``[2, M-2] x [2, N-2]``; T-junctions whose missing edge points into the frame have
        no influence on any blending function.
        """
        keys, fl = self._vertex_keys
        n1, m, n = self.N + 1, self.M, self.N
        three = POPCOUNT[fl] == 3  # array operations: a B-spline has 10^6 vertices
        keys, missing = keys[three], (15 & ~fl[three]).astype(np.int64)
        i, j = keys // n1, keys % n1
        i2 = i + (missing == RIGHT) - (missing == LEFT)  # the far end of the missing edge
        j2 = j + (missing == UP) - (missing == DOWN)
        inside = ((np.minimum(i, i2) >= 2) & (np.maximum(i, i2) <= m - 2)
                  & (np.minimum(j, j2) >= 2) & (np.maximum(j, j2) <= n - 2))
        return [((a, b), c) for a, b, c in zip(i[inside].tolist(), j[inside].tolist(),
                                               missing[inside].tolist())]

    def extensions(self) -> list[Extension]:
        """Face-and-edge extensions of every interior T-junction (docs/theory.md section 3)."""
        tj = self.t_junctions()
        if not tj:
            return []
        si, ti = self.knot_indices([p for p, _ in tj])
        out = []
        for k, ((i, j), miss) in enumerate(tj):
            if miss == RIGHT:
                out.append(Extension((i, j), "s", j, int(si[k, 1]), int(si[k, 4])))
            elif miss == LEFT:
                out.append(Extension((i, j), "s", j, int(si[k, 0]), int(si[k, 3])))
            elif miss == UP:
                out.append(Extension((i, j), "t", i, int(ti[k, 1]), int(ti[k, 4])))
            else:
                out.append(Extension((i, j), "t", i, int(ti[k, 0]), int(ti[k, 3])))
        return out

    def crossing_extensions(self) -> list[tuple[Extension, Extension]]:
        """Pairs (horizontal, vertical) of extensions that meet; empty when AS."""
        ext = self.extensions()
        hs = [e for e in ext if e.direction == "s"]
        vs = [e for e in ext if e.direction == "t"]
        if not hs or not vs:
            return []
        H = np.array([(e.line, e.start, e.stop) for e in hs], dtype=np.int64)
        V = np.array([(e.line, e.start, e.stop) for e in vs], dtype=np.int64)
        # candidates: the vertical extensions whose column lies in a horizontal one's
        # span (a binary search each), then the row test; O((H + V) log V + candidates)
        by_col = np.argsort(V[:, 0], kind="stable")
        cols = V[by_col, 0]
        lo = np.searchsorted(cols, H[:, 1], side="left")
        hi = np.maximum(np.searchsorted(cols, H[:, 2], side="right"), lo)
        x = np.repeat(np.arange(len(H)), hi - lo)
        y = by_col[np.arange(len(x)) - np.repeat(np.cumsum(hi - lo) - (hi - lo) - lo, hi - lo)]
        hit = (V[y, 1] <= H[x, 0]) & (H[x, 0] <= V[y, 2])
        x, y = x[hit], y[hit]
        order = np.lexsort((y, x))  # pairs in (horizontal, vertical) order, as listed
        return [(hs[a], vs[b]) for a, b in zip(x[order].tolist(), y[order].tolist())]

    def is_analysis_suitable(self) -> bool:
        """``True`` when no horizontal T-junction extension meets a vertical one."""
        return not self.crossing_extensions()

    # ------------------------------------------------------------------ edits (new objects)
    def with_segments(self, horizontal: Segments = (), vertical: Segments = ()) -> "TMesh":
        """A new mesh with the given segments added (merged with the existing ones).

        Added segments outside the index range are kept aside (like the constructor does)
        for :meth:`validate` to report.
        """
        h, v, aside = self._split_range(_as_segments(horizontal, name="horizontal").reshape(-1, 3),
                                        _as_segments(vertical, name="vertical").reshape(-1, 3),
                                        self._out_of_range)
        mesh = TMesh._trusted(self._s, self._t, maximal_segments(np.concatenate([self._h, h])),
                              maximal_segments(np.concatenate([self._v, v])))
        mesh._out_of_range = aside
        return mesh

    def without_segments(self, horizontal: Segments = (), vertical: Segments = ()) -> "TMesh":
        """A new mesh with the unit edges covered by the given segments removed."""
        def cut(own, rem, name):
            units = unit_edges(own)
            gone = unit_edges(_as_segments(rem, name=name).reshape(-1, 3))
            if len(gone):
                keep = ~(np.isin(units[:, 0] * (1 << 32) + units[:, 1],
                                 gone[:, 0] * (1 << 32) + gone[:, 1]))
                units = units[keep]
            return _maximal(units)
        mesh = TMesh._trusted(self._s, self._t, cut(self._h, horizontal, "horizontal"),
                              cut(self._v, vertical, "vertical"))
        mesh._out_of_range = self._out_of_range
        return mesh

    def without_empty_lines(self) -> "TMesh":
        """A new mesh without the index lines that carry no edge at all (and their knots).

        Such a line meets no ray and no anchor, so the blending functions are unchanged;
        anchor order is preserved (indices above a dropped line shift down).
        """
        used_cols, used_rows = self._hot.used_lines()  # a search per line
        # a horizontal segment passing a column does not make the column used
        if used_cols.all() and used_rows.all():
            return self
        cmap = np.cumsum(used_cols) - 1
        rmap = np.cumsum(used_rows) - 1
        h, v = self._h.copy(), self._v.copy()
        keep_h = np.ones(len(h), dtype=bool)
        keep_v = np.ones(len(v), dtype=bool)
        h[:, 0], h[:, 1], h[:, 2] = rmap[h[:, 0]], cmap[h[:, 1]], cmap[h[:, 2]]
        v[:, 0], v[:, 1], v[:, 2] = cmap[v[:, 0]], rmap[v[:, 1]], rmap[v[:, 2]]
        # an endpoint on a dropped line cannot happen on a valid mesh (it would dangle)
        s = tuple(x for x, u in zip(self._s, used_cols) if u)
        t = tuple(x for x, u in zip(self._t, used_rows) if u)
        return TMesh._trusted(s, t, maximal_segments(h[keep_h]), maximal_segments(v[keep_v]))

    def with_s_line(self, value: KnotValue) -> tuple["TMesh", int]:
        """Insert an empty vertical index line for knot ``value`` (after equal values).

        Returns the new mesh and the new line's index; segments right of it shift by one.
        """
        return self._with_line(value, axis=0)

    def with_t_line(self, value: KnotValue) -> tuple["TMesh", int]:
        """Insert an empty horizontal index line for knot ``value`` (after equal values)."""
        return self._with_line(value, axis=1)

    def _with_line(self, value, axis):
        from .knots import to_knot
        val = to_knot(value)
        knots = self._s if axis == 0 else self._t
        lo, hi = knots[3], knots[-4]
        if not lo < val < hi:
            raise TMeshError(f"new knot {val} must lie strictly inside the domain ({lo}, {hi})")
        idx = bisect_right(knots, val)
        new = knots[:idx] + (val,) + knots[idx:]
        s, t = (new, self._t) if axis == 0 else (self._s, new)
        tables = self._hot.with_line(axis, idx)
        if tables is None:  # no label gap left: the new mesh builds its tables anew
            return TMesh._trusted(s, t, *self._shifted_segments(axis, idx)), idx
        return TMesh._derived(s, t, tables), idx

    def _shifted_segments(self, axis: int, idx: int) -> tuple[np.ndarray, np.ndarray]:
        """The segments after inserting the empty index line ``idx`` (``axis`` 0: a
        column): lines beyond it shift, segments across it get longer."""
        h, v = self._h.copy(), self._v.copy()
        if axis == 0:
            v[v[:, 0] >= idx, 0] += 1
            h[h[:, 1] >= idx, 1] += 1
            h[h[:, 2] >= idx, 2] += 1
        else:
            h[h[:, 0] >= idx, 0] += 1
            v[v[:, 1] >= idx, 1] += 1
            v[v[:, 2] >= idx, 2] += 1
        h.flags.writeable = False
        v.flags.writeable = False
        return h, v


# the internal interface (module docstring)
trusted_mesh = TMesh._trusted
edited_mesh = TMesh._edited
is_full_grid = TMesh._is_full_grid
