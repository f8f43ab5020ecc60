"""Persistent tables of a T-mesh for local operations (insertion, removal).

Local refinement and removal query a few rays, anchors and support boxes near one
point and then edit a few edges. :class:`LocalTables` holds what they query in a form
that a local edit can derive from cheaply:

* index lines carry *labels*, increasing integers with gaps, and every table keys a
  point ``(i, j)`` by the labels of its lines (``label << 31 | label``). A new index line
  takes a label inside a gap, so no key changes (an index-keyed table would shift every
  point beyond the line);
* the tables are :class:`~tsplines.rope.Rope` objects, so an edit copies only the window
  of rows it changes and shares the rest with the tables it came from.

An edit thus costs its window plus a search, independent of the mesh size (a full copy
now and then compacts a rope). Labels are converted to indices at the boundary: every
method here takes and returns index-space values. Every mesh answers knot inference
and its anchor and support queries from these tables: a mesh made from segments builds
them in one vectorised pass over its points on first use
(:meth:`LocalTables.from_segments`), a mesh made by an edit starts from them
(:meth:`LocalTables.edited`) and builds its segments from them (:meth:`LocalTables.segments`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .inference import SENTINEL, quintuples, with_sentinels
from .rope import Rope
from . import mesh_arrays
from .mesh_arrays import AnchorSplice, locate_sorted, patch_window, point_flags
from .validity import DOWN, LEFT, RIGHT, UP, anchor_region_ij, anchor_region_mask, vertex_mask

SHIFT = 31
MASK = (1 << SHIFT) - 1
# knot quintuples are inferred per block of at least this many anchors, in at most this
# many blocks (a rope of more pieces would be compacted, i.e. inferred whole, by an edit)
DEFERRED_BLOCK = 2048
DEFERRED_PIECES = 128
# label -> index by a lookup table while it has at most this many entries per label
LOOKUP_FACTOR = 16


def _reach(col: np.ndarray, starts: np.ndarray, anchor: np.ndarray, gap: int) -> tuple[int, int]:
    """``(left, right)``: the largest index distance from an anchor (``anchor`` marks the
    anchors among the entries of a row-major crossing table with column labels ``col``,
    labels ``gap`` apart, whose rows start at the positions ``starts``) to the crossing
    two entries before / after it on its row."""
    if len(col) < 3:
        return 0, 0
    d = col[2:] - col[:-2]
    # pairs across a row start leave the row (only on an invalid mesh; inference says so)
    for k in (starts - 2, starts - 1):
        d[k[(k >= 0) & (k < len(d))]] = 0
    # d >= 0 (labels increase along a row): the largest d * [anchor] is the largest d at
    # an anchor (0 if none), and a product is several times faster than a masked max
    out = np.empty_like(d)
    return tuple(int(np.multiply(d, a, out=out).max(initial=0)) // gap
                 for a in (anchor[2:], anchor[:-2]))


def _labels(count: int) -> np.ndarray:
    # evenly spread below 2**30, so that two labels pack into one int64 key
    gap = 1 << (30 - count.bit_length())
    out = np.arange(count, dtype=np.int64) * gap
    out.flags.writeable = False
    return out


def _frozen_rope(table: np.ndarray) -> Rope:
    """``table`` (a new array) made read-only, as a one-piece rope sharing it."""
    table.flags.writeable = False
    return Rope.of(table, share=True)


def _with_sentinels(keys: np.ndarray) -> Rope:
    return _frozen_rope(with_sentinels(keys))


def _sentinel_grids(major: np.ndarray, minor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The keys ``major[a] << SHIFT | minor[b]`` of a grid in C order with two sentinels
    at each end, and a boolean selection of the same length whose four ends are True
    (its inner part, ``[2:-2]``, to be filled): ``table[select]`` is a crossing table."""
    size = len(major) * len(minor)
    table = np.empty(size + 4, dtype=np.int64)
    table[:2], table[-2:] = -SENTINEL, SENTINEL
    np.bitwise_or((major << SHIFT)[:, None], minor[None, :],
                  out=table[2:-2].reshape(len(major), len(minor)))
    select = np.empty(size + 4, dtype=bool)
    select[:2] = select[-2:] = True
    return table, select


def _anchor_mask(grid: np.ndarray, m: int, n: int) -> np.ndarray:
    """The anchors of a dense grid of edge bits ``[i, j]`` (``i <= m``, ``j <= n``): its
    vertices in the anchor region ``[2, m-2] x [2, n-2]``."""
    anc = vertex_mask(grid)
    anc[:2], anc[m - 1:], anc[:, :2], anc[:, n - 1:] = False, False, False, False
    return anc


def _selected(table: np.ndarray, select: np.ndarray) -> Rope:
    """``table[select]`` as a read-only one-piece rope (see :func:`_sentinel_grids`)."""
    return _frozen_rope(table[select])


def _patch(rope: Rope, keys: np.ndarray, keep: np.ndarray) -> Rope:
    """``rope`` (sorted unique keys) with the sorted ``keys`` deleted, then ``keys[keep]``
    put back: one window from the first to the last key is copied."""
    if not len(keys):
        return rope
    pos, hit = locate_sorted(rope, keys)
    lo, hi = int(pos[0]), int(pos[-1] + hit[-1])
    _, _, (win,) = patch_window(rope.window(lo, hi), keys, pos - lo, hit, keep)
    return rope.spliced(lo, hi, win)


def supports_containing(si: np.ndarray, ti: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which support boxes (rows of the index quintuples ``si``, ``ti``) contain any of
    the index points ``pts``: a boolean mask."""
    if len(pts) * len(si) <= 1 << 16:
        inside = ((si[:, 0, None] <= pts[None, :, 0]) & (pts[None, :, 0] <= si[:, 4, None])
                  & (ti[:, 0, None] <= pts[None, :, 1]) & (pts[None, :, 1] <= ti[:, 4, None]))
        return inside.any(axis=1)
    # many points: count them in each support box with a 2D prefix sum over the
    # points' bounding box (linear instead of anchors x points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    w, h = int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1
    grid = np.zeros((w + 1, h + 1), dtype=np.int64)
    np.add.at(grid, (pts[:, 0] - lo[0] + 1, pts[:, 1] - lo[1] + 1), 1)
    grid = grid.cumsum(axis=0).cumsum(axis=1)
    i0 = np.clip(si[:, 0] - lo[0], 0, w)
    i1 = np.clip(si[:, 4] - lo[0] + 1, 0, w)
    j0 = np.clip(ti[:, 0] - lo[1], 0, h)
    j1 = np.clip(ti[:, 4] - lo[1] + 1, 0, h)
    return (grid[i1, j1] - grid[i0, j1] - grid[i1, j0] + grid[i0, j0]) > 0


def label_lookup(labels: np.ndarray) -> tuple[int, np.ndarray | None] | None:
    """``(shift, table)`` with ``table[label >> shift]`` the index of each of the sorted
    distinct ``labels`` (``table`` None when ``label >> shift`` is the index itself, as
    for the evenly spread labels of a table built from segments), or None when the
    smallest gap between two labels would make the table longer than
    :data:`LOOKUP_FACTOR` entries per label (then search).

    With ``2**shift`` at most the smallest gap, ``label >> shift`` differs for any two
    labels, so the table is exact for every value that is a label."""
    n = len(labels)
    gap = int(np.diff(labels).min()) if n > 1 else 1
    shift = gap.bit_length() - 1
    size = (int(labels[-1]) >> shift) + 1 if n else 1
    if size > LOOKUP_FACTOR * (n + 1):
        return None
    if size == n and (labels == np.arange(n, dtype=np.int64) << shift).all():
        return shift, None
    table = np.zeros(size, dtype=np.int64)
    table[labels >> shift] = np.arange(n, dtype=np.int64)
    table.flags.writeable = False
    return shift, table


class LabelIndex:
    """A named cache of :class:`LocalTables`: the column and row labels as Python lists
    and label -> index dicts (the scalar rays of an edit session read them), and the
    label -> index lookups of the row-wise conversions, built on first use and shared by
    all tables with the same labels."""

    __slots__ = ("_cl", "_rl", "_built", "_lookups")

    def __init__(self, cl: np.ndarray, rl: np.ndarray, built=None):
        self._cl, self._rl, self._built = cl, rl, built
        self._lookups: list = [False, False]  # False: not built yet

    def indices(self, axis: int, labels) -> np.ndarray:
        """The index of each of ``labels`` (an array of column labels for ``axis`` 0, of
        row labels for 1; every value must be one): ``searchsorted`` in the labels, by
        a lookup table when they are spread evenly enough (the same answer)."""
        own = self._cl if axis == 0 else self._rl
        lookup = self._lookups[axis]
        if lookup is False:
            lookup = self._lookups[axis] = label_lookup(own)
        q = np.asarray(labels, dtype=np.int64)
        if lookup is None:
            return own.searchsorted(q)
        shift, table = lookup
        return q >> shift if table is None else table[q >> shift]

    def get(self) -> tuple[list[int], list[int], dict[int, int], dict[int, int]]:
        if self._built is None:
            cl, rl = self._cl.tolist(), self._rl.tolist()
            self._built = (cl, rl, {x: k for k, x in enumerate(cl)},
                           {x: k for k, x in enumerate(rl)})
        return self._built

    def with_line(self, axis: int, idx: int, label: int, labels: np.ndarray) -> "LabelIndex":
        """The index after a new line ``idx`` with ``label`` (``labels``: the new labels of
        that direction); derived from this one when it is built."""
        cl, rl = (labels, self._rl) if axis == 0 else (self._cl, labels)
        if self._built is None:
            return LabelIndex(cl, rl)
        lists = list(self._built)
        changed = lists[axis][:]
        changed.insert(idx, label)
        lists[axis], lists[axis + 2] = changed, {x: k for k, x in enumerate(changed)}
        return LabelIndex(cl, rl, tuple(lists))


@dataclass(frozen=True, eq=False)
class LocalTables:
    """Label-keyed, rope-backed tables of one mesh (module docstring). Internal.

    ``cl``/``rl`` are the labels of the columns/rows; ``vrow`` the row-major keys of the
    points on vertical edges and ``hcol`` the column-major keys of the points on
    horizontal edges (both with two sentinels at each end); ``hseg``/``hend`` the
    horizontal maximal segments (key of the row and start, label of the end) and
    ``vseg``/``vend`` the vertical ones; ``akeys`` the anchors' keys in anchor order and
    ``si``/``ti`` their knot quintuples as labels; ``reach`` an upper bound of the index
    distance from an anchor to the left/right end of its support.
    """

    cl: np.ndarray
    rl: np.ndarray
    vrow: Rope
    hcol: Rope
    hseg: Rope
    hend: Rope
    vseg: Rope
    vend: Rope
    akeys: Rope
    si: Rope
    ti: Rope
    reach: tuple[int, int]
    # per line, its intervals once read (see line_intervals); dropped by every edit
    _intervals: dict = field(default_factory=dict, repr=False)
    # the labels as lists and dicts (see lists); kept by edits that keep the labels
    _label_index: "LabelIndex | None" = field(default=None, repr=False)

    def __post_init__(self):
        if self._label_index is None:
            object.__setattr__(self, "_label_index", LabelIndex(self.cl, self.rl))

    # ------------------------------------------------------------------ building
    @classmethod
    def from_segments(cls, m: int, n: int, h: np.ndarray, v: np.ndarray,
                      flags: tuple[np.ndarray, np.ndarray] | None = None) -> "LocalTables":
        """The tables of the mesh with index range ``[0, m] x [0, n]`` and the maximal
        segments ``h``, ``v`` (sorted, inside the range): one vectorised pass over its
        points, whose edge bits ``flags`` (:func:`~tsplines.mesh_arrays.point_flags` of the
        segments) are computed when not given. The knot quintuples are inferred per
        block of anchors when a query first reads them (deferred rope pieces, kept)."""
        cl, rl = _labels(m + 1), _labels(n + 1)
        keys, fl = point_flags(m, n, h, v) if flags is None else flags
        m1, n1 = m + 1, n + 1
        grid = None
        if m1 * n1 > mesh_arrays.DENSE * (len(keys) + 1):  # sparse: from the sorted points
            i, j = np.divmod(keys, n1)
            ckeys = (cl[i] << SHIFT) | rl[j]
            order = np.argsort((j << SHIFT) | i)
            rkeys, rfl = (ckeys[order] & MASK) << SHIFT | (ckeys[order] >> SHIFT), fl[order]
            anc = vertex_mask(fl) & anchor_region_ij(i, j, m, n)
            akeys = ckeys[anc]
            hcol = _with_sentinels(ckeys[(fl & (LEFT | RIGHT)) != 0])
            onv = (rfl & (UP | DOWN)) != 0
            vkeys = rkeys[onv]
            vrow = _with_sentinels(vkeys)
            ranc = anc[order][onv]
            rows = vkeys >> SHIFT
            starts = np.flatnonzero(rows[1:] != rows[:-1]) + 1
        else:  # dense: the same by boolean masks of the grid [i, j] and its transpose [j, i]
            if len(keys) == m1 * n1:  # every point has an edge: the bits are the grid
                grid = fl.reshape(m1, n1)
            else:
                grid = np.zeros(m1 * n1, dtype=np.int8)
                grid[keys] = fl
                grid = grid.reshape(m1, n1)
            anc = _anchor_mask(grid, m, n)
            # each table is one boolean selection from a key grid with the sentinels at
            # its ends (fewer and smaller temporaries: a fresh process pays for new pages)
            table, select = _sentinel_grids(cl, rl)
            np.not_equal(grid & (LEFT | RIGHT), 0, out=select[2:-2].reshape(m1, n1))
            akeys = table[2:-2][anc.reshape(-1)]
            hcol = _selected(table, select)
            gt = np.ascontiguousarray(grid.T)  # row-major
            table, select = _sentinel_grids(rl, cl)
            onv = select[2:-2].reshape(n1, m1)
            np.not_equal(gt & (UP | DOWN), 0, out=onv)
            vrow = _selected(table, select)
            del table
            ranc = _anchor_mask(gt, n, m)[onv]  # anc.T, without a strided copy
            starts = np.cumsum(np.count_nonzero(onv, axis=1))[:-1]
            # the reach in index units: the column of every row-major vertical crossing
            cols = np.broadcast_to(np.arange(m1, dtype=np.int32), (n1, m1))[onv]
        akeys.flags.writeable = False
        # the reach: every vertex lies on a vertical edge, so an anchor's s-rays meet the
        # entries of the row-major crossing table next to its own
        if grid is None:
            reach = _reach(vkeys & MASK, starts, ranc, int(cl[1]) if m else 1)
        else:
            reach = _reach(cols, starts, ranc, 1)
        k = len(akeys)
        block = max(DEFERRED_BLOCK, -(-k // DEFERRED_PIECES))
        width = 1 << SHIFT

        def fill(lo: int, hi: int, axis: str) -> np.ndarray:
            a = akeys[lo:hi]
            li, lj = a >> SHIFT, a & MASK
            pts = np.stack([cl.searchsorted(li), rl.searchsorted(lj)], axis=1)  # for a message
            if axis == "s":
                return quintuples(vrow, (lj << SHIFT) | li, lj, width, pts, "s")
            return quintuples(hcol, a, li, width, pts, "t")

        empty = np.empty((0, 5), dtype=np.int64)
        si = Rope.deferred(k, block, lambda lo, hi: fill(lo, hi, "s"), empty)
        ti = Rope.deferred(k, block, lambda lo, hi: fill(lo, hi, "t"), empty)
        return cls(cl, rl, vrow, hcol,
                   Rope.of((rl[h[:, 0]] << SHIFT) | cl[h[:, 1]], share=True),
                   Rope.of(cl[h[:, 2]], share=True),
                   Rope.of((cl[v[:, 0]] << SHIFT) | rl[v[:, 1]], share=True),
                   Rope.of(rl[v[:, 2]], share=True),
                   Rope.of(akeys, share=True), si, ti, reach)

    @property
    def M(self) -> int:
        return len(self.cl) - 1

    @property
    def N(self) -> int:
        return len(self.rl) - 1

    # ------------------------------------------------------------------ anchors
    def __len__(self) -> int:
        return len(self.akeys)

    def anchor_points(self, positions) -> np.ndarray:
        """Index points of the anchors at ``positions``, shape (k, 2)."""
        keys = self.akeys.take(positions)
        return np.stack([self.columns(keys >> SHIFT), self.rows(keys & MASK)], axis=1)

    def quintuples(self, positions) -> tuple[np.ndarray, np.ndarray]:
        """Index quintuples ``(si, ti)`` of the anchors at ``positions``, each (k, 5)."""
        return self.columns(self.si.take(positions)), self.rows(self.ti.take(positions))

    def all_quintuples(self) -> tuple[np.ndarray, np.ndarray]:
        """Index quintuples ``(si, ti)`` of every anchor, in anchor order, each (n, 5)
        (every deferred block inferred and kept)."""
        return self.columns(self.si.array()), self.rows(self.ti.array())

    def columns(self, labels) -> np.ndarray:
        """Column index of each column label in ``labels`` (any shape)."""
        return self._label_index.indices(0, labels)

    def rows(self, labels) -> np.ndarray:
        """Row index of each row label in ``labels`` (any shape)."""
        return self._label_index.indices(1, labels)

    def position(self, i: int, j: int) -> int | None:
        """Anchor position of index point ``(i, j)`` (inside the index range), or None."""
        key = (int(self.cl[i]) << SHIFT) | int(self.rl[j])
        p = self.akeys.search(key)
        return p if p < len(self.akeys) and int(self.akeys.at(p)) == key else None

    def _column_window(self, c0: int, c1: int) -> tuple[int, int, np.ndarray, np.ndarray]:
        """Anchor positions ``a:b`` of columns ``c0..c1`` (clipped) and their quintuples
        (as labels)."""
        c0, c1 = max(c0, 0), min(c1, self.M)
        a = self.akeys.search(int(self.cl[c0]) << SHIFT)
        b = self.akeys.search((int(self.cl[c1]) + 1) << SHIFT)
        return a, b, self.si.window(a, b), self.ti.window(a, b)

    def _box_labels(self, i0: int, i1: int, j0: int, j1: int) -> tuple[int, int, int, int]:
        # labels are increasing, so index comparisons hold for labels too
        m, n = self.M, self.N
        return (int(self.cl[min(max(i0, 0), m)]), int(self.cl[min(max(i1, 0), m)]),
                int(self.rl[min(max(j0, 0), n)]), int(self.rl[min(max(j1, 0), n)]))

    def supporting(self, points) -> np.ndarray:
        """Positions of the anchors whose closed support box contains any of ``points``."""
        pts = np.asarray(points, dtype=np.int64).reshape(-1, 2)
        if not len(pts) or not len(self.akeys):
            return np.empty(0, dtype=np.int64)
        reach_left, reach_right = self.reach
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        a, b, si, ti = self._column_window(int(lo[0]) - reach_right, int(hi[0]) + reach_left)
        x0, x1, y0, y1 = self._box_labels(int(lo[0]), int(hi[0]), int(lo[1]), int(hi[1]))
        box = (si[:, 0] <= x1) & (si[:, 4] >= x0) & (ti[:, 0] <= y1) & (ti[:, 4] >= y0)
        sel = np.flatnonzero(box)
        if len(pts) == 1 or not len(sel):
            return a + sel
        si, ti = self.columns(si[sel]), self.rows(ti[sel])
        return a + sel[supports_containing(si, ti, pts)]

    def overlapping(self, box) -> np.ndarray:
        """Positions of the anchors whose closed support box meets ``(i0, i1, j0, j1)``."""
        i0, i1, j0, j1 = box
        if not len(self.akeys):
            return np.empty(0, dtype=np.int64)
        reach_left, reach_right = self.reach
        a, b, si, ti = self._column_window(i0 - reach_right, i1 + reach_left)
        x0, x1, y0, y1 = self._box_labels(i0, i1, j0, j1)
        hit = (si[:, 0] <= x1) & (si[:, 4] >= x0) & (ti[:, 0] <= y1) & (ti[:, 4] >= y0)
        return a + np.flatnonzero(hit)

    # ------------------------------------------------------------------ rays
    def knot_indices(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Index quintuples at index points inside the index range (ray casting)."""
        pts = np.asarray(points, dtype=np.int64).reshape(-1, 2)
        i, j = pts[:, 0], pts[:, 1]
        li, lj = self.cl[i], self.rl[j]
        width = 1 << SHIFT
        si = self.columns(quintuples(self.vrow, (lj << SHIFT) | li, lj, width, pts, "s"))
        ti = self.rows(quintuples(self.hcol, (li << SHIFT) | lj, li, width, pts, "t"))
        return si, ti

    # ------------------------------------------------------------------ segments
    @property
    def lists(self) -> tuple[list[int], list[int], dict[int, int], dict[int, int]]:
        """The column and row labels as Python lists, and label -> index dicts."""
        return self._label_index.get()

    def line_intervals(self, horizontal: bool, line: int) -> tuple[tuple, list[int]]:
        """Edge intervals ``(a, b)`` (indices) on row ``line`` (``horizontal``) or column,
        and their starts (shared: never change them)."""
        got = self._intervals.get((horizontal, line))
        if got is not None:
            return got
        segs, ends, own, other = ((self.hseg, self.hend, self.rl, self.cl) if horizontal
                                  else (self.vseg, self.vend, self.cl, self.rl))
        lab = int(own[line])
        lo = segs.search(lab << SHIFT)
        hi = segs.search((lab + 1) << SHIFT)
        got = ((), [])
        if hi > lo:
            a = other.searchsorted(segs.window(lo, hi) & MASK).tolist()
            b = other.searchsorted(ends.window(lo, hi)).tolist()
            got = (tuple(zip(a, b)), a)
        self._intervals[(horizontal, line)] = got
        return got

    def used_lines(self) -> tuple[np.ndarray, np.ndarray]:
        """Whether each column / row carries an edge of its own (boolean arrays)."""
        out = []
        for segs, labels in ((self.vseg, self.cl), (self.hseg, self.rl)):
            lo = segs.searchsorted(labels << SHIFT)
            out.append(segs.searchsorted((labels + 1) << SHIFT) > lo)
        return out[0], out[1]

    def segments(self, horizontal: bool) -> np.ndarray:
        """All maximal segments ``(line, a, b)`` in index space, sorted (read-only)."""
        segs, ends, own, other = ((self.hseg, self.hend, self.rows, self.columns) if horizontal
                                  else (self.vseg, self.vend, self.columns, self.rows))
        keys = segs.array()
        out = np.stack([own(keys >> SHIFT), other(keys & MASK), other(ends.array())],
                       axis=1).astype(np.int64)
        out.flags.writeable = False
        return out

    def _segments_edited(self, horizontal: bool, lines: dict) -> tuple[Rope, Rope]:
        segs, ends, own, other = ((self.hseg, self.hend, self.rl, self.cl) if horizontal
                                  else (self.vseg, self.vend, self.cl, self.rl))
        for line in sorted(lines):
            lab = int(own[line])
            lo = segs.search(lab << SHIFT)
            hi = segs.search((lab + 1) << SHIFT)
            ivs = np.array(lines[line], dtype=np.int64).reshape(-1, 2)
            segs = segs.spliced(lo, hi, (np.int64(lab) << SHIFT) | other[ivs[:, 0]])
            ends = ends.spliced(lo, hi, other[ivs[:, 1]])
        return segs, ends

    # ------------------------------------------------------------------ edits
    def edited(self, points, bits, rows: dict, cols: dict) -> tuple["LocalTables", AnchorSplice]:
        """The tables after an edit: the sorted distinct index ``points`` now have the edge
        flags ``bits``; ``rows``/``cols`` give the new intervals of every modified line.
        Returns the new tables and the anchor splice from these anchors to the new ones."""
        cl, rl = self.cl, self.rl
        pts = np.asarray(points, dtype=np.int64).reshape(-1, 2)
        nbits = np.asarray(bits, dtype=np.int8).reshape(-1)
        li, lj = cl[pts[:, 0]], rl[pts[:, 1]]
        ckeys = (li << SHIFT) | lj  # sorted: the points are (i, j)-lexicographic
        rkeys = (lj << SHIFT) | li
        order = np.argsort(rkeys, kind="stable")
        onv = (nbits & (UP | DOWN)) != 0
        onh = (nbits & (LEFT | RIGHT)) != 0
        vrow = _patch(self.vrow, rkeys[order], onv[order])
        hcol = _patch(self.hcol, ckeys, onh)
        hseg, hend = self._segments_edited(True, rows)
        vseg, vend = self._segments_edited(False, cols)

        m, n = self.M, self.N
        region = anchor_region_mask(pts, m, n)
        amod = ckeys[region]
        akeys, si, ti = self.akeys, self.si, self.ti
        splice = AnchorSplice.identity(len(akeys))
        if len(amod):
            apos, ahit = locate_sorted(akeys, amod)
            lo, hi = int(apos[0]), int(apos[-1] + ahit[-1])
            _, _, (wkeys, worigin) = patch_window(
                akeys.window(lo, hi), amod, apos - lo, ahit, vertex_mask(nbits[region]),
                (np.arange(lo, hi), np.where(ahit, apos, -1)))
            splice = AnchorSplice(lo, hi, worigin, len(akeys))
            akeys = akeys.spliced(lo, hi, wkeys)
            kept = worigin >= 0
            wsi, wti = np.zeros((len(wkeys), 5), np.int64), np.zeros((len(wkeys), 5), np.int64)
            wsi[kept], wti[kept] = si.take(worigin[kept]), ti.take(worigin[kept])
            si, ti = si.spliced(lo, hi, wsi), ti.spliced(lo, hi, wti)
        touched = splice.new_positions(self.supporting(pts))
        fresh = splice.lo + np.flatnonzero(splice.window < 0)
        redo = np.union1d(touched[touched >= 0], fresh)
        out = replace(self, vrow=vrow, hcol=hcol, hseg=hseg, hend=hend, vseg=vseg, vend=vend,
                      akeys=akeys, si=si, ti=ti, _intervals={})
        if len(redo):
            qs, qt = out.knot_indices(out.anchor_points(redo))
            left, right = self.reach
            left = max(left, int((qs[:, 2] - qs[:, 0]).max()))
            right = max(right, int((qs[:, 4] - qs[:, 2]).max()))
            out = replace(out, si=si.with_rows(redo, cl[qs]), ti=ti.with_rows(redo, rl[qt]),
                          reach=(left, right))  # an upper bound serves as a search window
        return out, splice  # the same labels: replace() keeps the label index

    def with_line(self, axis: int, idx: int) -> "LocalTables | None":
        """The tables after inserting an empty index line at ``idx`` (0: a column), or
        None when the neighbouring labels leave no gap (then build the tables anew).

        Keys stay; the points where edges cross the new line straight through are added
        to the crossing table along it."""
        labels = self.cl if axis == 0 else self.rl
        left, right = int(labels[idx - 1]), int(labels[idx])
        if right - left < 2:
            return None
        lab = (left + right) // 2
        new_labels = np.insert(labels, idx, lab)
        new_labels.flags.writeable = False
        # an edge crosses the new line where it runs from line idx - 1 to line idx: at the
        # points of line idx on such edges that do not start a segment there
        table, segs = (self.hcol, self.hseg) if axis == 0 else (self.vrow, self.vseg)
        a = table.search(right << SHIFT)
        b = table.search((right + 1) << SHIFT)
        across = table.window(a, b) & MASK
        _, starting = locate_sorted(segs, (across << SHIFT) | right)
        added = (np.int64(lab) << SHIFT) | across[~starting]
        table = table.spliced(a, a, added)
        index = self._label_index.with_line(axis, idx, lab, new_labels)
        if axis == 0:  # a support box may now span one more column
            out = replace(self, cl=new_labels, hcol=table, _intervals={}, _label_index=index,
                          reach=(self.reach[0] + 1, self.reach[1] + 1))
        else:
            out = replace(self, rl=new_labels, vrow=table, _intervals={}, _label_index=index)
        return out
