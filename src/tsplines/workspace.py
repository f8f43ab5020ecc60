"""An edit session over the persistent tables of an immutable :class:`~tsplines.tmesh.TMesh`.

Refinement and removal (and simplification through removal) change a few edges near one
point. A workspace is the one place where they edit: it keeps no copy of the mesh, only
the lines it touched. It loads the edge intervals of a line from the base mesh's
:class:`~tsplines.tables.LocalTables` when that line is first touched, answers rays with
the one ray rule (:func:`tsplines.inference.walk` over the base's crossing tables,
passing over the touched lines, plus the touched lines' own crossings), decides vertices
and anchors by the rules of :mod:`tsplines.validity`, and records every index point whose
edges changed. Cost per query: O(log n) plus the size of the touched lines; the edited
mesh (:meth:`edited`) is derived from the base's tables locally too (docs/design.md).
"""

from __future__ import annotations

import weakref
from bisect import bisect_left, bisect_right, insort


from .errors import InternalError
from .inference import walk
from .tables import SHIFT
from .mesh_arrays import AnchorSplice
from .tmesh import TMesh, edited_mesh
from .validity import DOWN, LEFT, RIGHT, UP, across_strip, in_anchor_region, is_vertex


# a line's edges: sorted disjoint intervals (a, b), never changed in place (an edit
# replaces the line's tuple), so workspaces share them with the mesh's tables
Intervals = tuple[tuple[int, int], ...]


def _merge(intervals) -> Intervals:
    out: list[tuple[int, int]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return tuple(out)


def _subtract(intervals: Intervals, a: int, b: int) -> Intervals:
    out = []
    for x, y in intervals:
        if y <= a or x >= b:
            out.append((x, y))
            continue
        if x < a:
            out.append((x, a))
        if y > b:
            out.append((b, y))
    return tuple(out)


# the base mesh's rays, and its points' edge bits and anchor status, shared by all
# workspaces on the same tables (a simplification tries many edits of one mesh). Held by
# weak reference, for the last few meshes and up to a bounded number of points each, so
# that the memo never keeps a mesh alive nor grows with the mesh's size
_BASE_MEMO: dict[int, tuple[weakref.ref, dict, dict, dict]] = {}
_BASE_MEMO_MESHES = 2
_BASE_MEMO_POINTS = 1 << 16


def _base_memo(tables) -> tuple[dict, dict, dict]:
    """``(rays, flags, anchors)`` of the base mesh with these tables, by point."""
    got = _BASE_MEMO.get(id(tables))
    if got is None or got[0]() is not tables:
        if len(_BASE_MEMO) >= _BASE_MEMO_MESHES:
            _BASE_MEMO.clear()
        got = _BASE_MEMO[id(tables)] = (weakref.ref(tables), {}, {}, {})
    return got[1:]


class Workspace:
    """Editable edges on top of ``base`` (which is never modified)."""

    def __init__(self, base: TMesh):
        self.base = base
        self.M, self.N = base.M, base.N
        # per touched line: sorted disjoint intervals [a, b] and their starts (for bisect)
        self._rows: dict[int, Intervals] = {}
        self._cols: dict[int, Intervals] = {}
        self._row_starts: dict[int, list[int]] = {}
        self._col_starts: dict[int, list[int]] = {}
        self.mod_rows: set[int] = set()
        self.mod_cols: set[int] = set()
        self._mod_rows_sorted: list[int] = []
        self._mod_cols_sorted: list[int] = []
        self.modified_points: set[tuple[int, int]] = set()
        self._tables = tables = base.local_tables()
        self._vrow, self._hcol = tables.vrow, tables.hcol
        self._cl, self._rl, self._col_of, self._row_of = tables.lists
        # inferred quintuples, indexed by column and by row for invalidation
        self._memo: dict[tuple[int, int], tuple] = {}
        self._memo_cols: dict[int, set[int]] = {}
        self._memo_rows: dict[int, set[int]] = {}
        # edge bits and is_anchor answers at modified points (an edit forgets those of
        # the points it touches); a point off modified_points has the base mesh's edges
        # there, so its bits and anchor status are the base's, shared by the base's
        # workspaces
        self._flags: dict[tuple[int, int], int] = {}
        # the touched points by line of the other direction: per row, the sorted columns
        # where a vertical edit touched it (per column, the rows of horizontal edits);
        # only there can a ray along that row (column) meet other crossings than the base's
        self._vpts: dict[int, list[int]] = {}
        self._hpts: dict[int, list[int]] = {}
        self._anchors: dict[tuple[int, int], bool] = {}
        self._base, self._base_flags, self._base_anchors = _base_memo(tables)
        # edits made so far: a caller's answers that depend only on the mesh stay valid
        # while this count is unchanged
        self.edits = 0

    def copy(self) -> "Workspace":
        """An independent workspace with the same edits (on the same base)."""
        out = Workspace(self.base)
        out._rows.update(self._rows)  # intervals and starts are replaced, never changed
        out._cols.update(self._cols)
        out._row_starts.update(self._row_starts)
        out._col_starts.update(self._col_starts)
        out.mod_rows, out.mod_cols = set(self.mod_rows), set(self.mod_cols)
        out._mod_rows_sorted = list(self._mod_rows_sorted)
        out._mod_cols_sorted = list(self._mod_cols_sorted)
        out.modified_points = set(self.modified_points)
        out._flags, out._anchors = dict(self._flags), dict(self._anchors)  # same edges
        out._vpts = {k: list(v) for k, v in self._vpts.items()}
        out._hpts = {k: list(v) for k, v in self._hpts.items()}
        out.edits = self.edits
        return out

    # ------------------------------------------------------------------ edges
    def _load(self, store, starts, horizontal, line):
        got = store.get(line)
        if got is None:
            got, starts[line] = self._tables.line_intervals(horizontal, line)
            store[line] = got
        return got

    def row(self, j: int) -> Intervals:
        """Horizontal edge intervals ``(i0, i1)`` on row ``j`` (sorted, disjoint)."""
        return self._load(self._rows, self._row_starts, True, j)

    def col(self, i: int) -> Intervals:
        """Vertical edge intervals ``(j0, j1)`` on column ``i`` (sorted, disjoint)."""
        return self._load(self._cols, self._col_starts, False, i)

    def _interval_end(self, horizontal: bool, line: int, x: int) -> int:
        """End of the interval on ``line`` starting at or before ``x`` (-1 if none)."""
        if horizontal:
            ivs = self._rows.get(line)
            if ivs is None:
                ivs = self.row(line)
            starts = self._row_starts[line]
        else:
            ivs = self._cols.get(line)
            if ivs is None:
                ivs = self.col(line)
            starts = self._col_starts[line]
        k = bisect_right(starts, x) - 1
        return ivs[k][1] if k >= 0 else -1

    def has_h(self, i: int, j: int) -> bool:
        """Unit edge from ``(i, j)`` to ``(i + 1, j)``."""
        return self._interval_end(True, j, i) >= i + 1

    def has_v(self, i: int, j: int) -> bool:
        """Unit edge from ``(i, j)`` to ``(i, j + 1)``."""
        return self._interval_end(False, i, j) >= j + 1

    def on_vertical(self, i: int, j: int) -> bool:
        """``(i, j)`` lies on a vertical edge (closed)."""
        return self._interval_end(False, i, j) >= j

    def on_horizontal(self, i: int, j: int) -> bool:
        return self._interval_end(True, j, i) >= i

    def flags(self, i: int, j: int) -> int:
        """Bit set of the edges meeting at ``(i, j)``. An edit changes the unit edges of
        its range only, and every end of those is in ``modified_points``: elsewhere the
        bits are the base mesh's (remembered for all its workspaces)."""
        memo = self._flags if (i, j) in self.modified_points else self._base_flags
        got = memo.get((i, j))
        if got is None:
            if len(memo) >= _BASE_MEMO_POINTS:
                memo.clear()
            got = memo[(i, j)] = self._flags_now(i, j)
        return got

    def _flags_now(self, i: int, j: int) -> int:
        """:meth:`flags` from the current intervals: one bisection per direction (the
        intervals of a line are disjoint and never touch)."""
        f = 0
        ivs = self._rows.get(j)  # the loaded line, or load it (row() without the call)
        if ivs is None:
            ivs = self.row(j)
        k = bisect_right(self._row_starts[j], i) - 1
        if k >= 0:
            a, b = ivs[k]
            if i <= b:
                f |= (LEFT if a < i else 0) | (RIGHT if i < b else 0)
        ivs = self._cols.get(i)
        if ivs is None:
            ivs = self.col(i)
        k = bisect_right(self._col_starts[i], j) - 1
        if k >= 0:
            a, b = ivs[k]
            if j <= b:
                f |= (DOWN if a < j else 0) | (UP if j < b else 0)
        return f

    def is_vertex(self, i: int, j: int) -> bool:
        return is_vertex(self.flags(i, j))

    def in_anchor_region(self, i: int, j: int) -> bool:
        return in_anchor_region(i, j, self.M, self.N)

    def is_anchor(self, i: int, j: int) -> bool:
        memo = self._anchors if (i, j) in self.modified_points else self._base_anchors
        got = memo.get((i, j))
        if got is None:
            if len(memo) >= _BASE_MEMO_POINTS:
                memo.clear()
            got = memo[(i, j)] = (in_anchor_region(i, j, self.M, self.N)
                                  and is_vertex(self.flags(i, j)))
        return got

    # ------------------------------------------------------------------ edits
    def _touch(self, horizontal: bool, line: int, a: int, b: int):
        # a horizontal edge on [a, b] changes only the vertical rays of columns a..b (and
        # a vertical one only the horizontal rays of rows a..b): forget those inferences
        self.edits += 1
        # the unit edges of [a, b] on the line changed, so the bits of its points there
        flags, anchors = self._flags, self._anchors
        for x in range(a, b + 1):
            p = (x, line) if horizontal else (line, x)
            flags.pop(p, None)
            anchors.pop(p, None)
        memo = self._memo
        index = self._memo_cols if horizontal else self._memo_rows
        for x in range(a, b + 1):
            for y in index.pop(x, ()):
                memo.pop((x, y) if horizontal else (y, x), None)
        mods, ordered = ((self.mod_rows, self._mod_rows_sorted) if horizontal
                         else (self.mod_cols, self._mod_cols_sorted))
        if line not in mods:
            mods.add(line)
            insort(ordered, line)
        by_line = self._hpts if horizontal else self._vpts
        for x in range(a, b + 1):
            self.modified_points.add((x, line) if horizontal else (line, x))
            got = by_line.get(x)
            if got is None:
                by_line[x] = [line]
            else:
                k = bisect_left(got, line)
                if k == len(got) or got[k] != line:
                    got.insert(k, line)

    def _set_row(self, j: int, ivs: Intervals):
        self._rows[j], self._row_starts[j] = ivs, [a for a, _ in ivs]

    def _set_col(self, i: int, ivs: Intervals):
        self._cols[i], self._col_starts[i] = ivs, [a for a, _ in ivs]

    def add_h(self, j: int, a: int, b: int):
        a, b = across_strip(a, b, self.M)  # no T-junction into a strip
        self._set_row(j, _merge(self.row(j) + ((a, b),)))
        self._touch(True, j, a, b)

    def add_v(self, i: int, a: int, b: int):
        a, b = across_strip(a, b, self.N)
        self._set_col(i, _merge(self.col(i) + ((a, b),)))
        self._touch(False, i, a, b)

    def remove_h(self, j: int, a: int, b: int):
        self._set_row(j, _subtract(self.row(j), a, b))
        self._touch(True, j, a, b)

    def remove_v(self, i: int, a: int, b: int):
        self._set_col(i, _subtract(self.col(i), a, b))
        self._touch(False, i, a, b)

    # ------------------------------------------------------------------ rays
    def _on_horizontal_at(self, j: int, i: int) -> bool:
        return self.on_horizontal(i, j)

    def _next(self, table, line_label, pos_label, index_of, line, pos, step, modified, ordered,
              covers, count=2):
        """First ``count`` positions beyond ``pos`` (direction ``step``) on ``line``: the
        base mesh's crossings (keys ``line_label << SHIFT | label``; ``index_of`` maps a
        label to its index) on unmodified lines (:func:`tsplines.inference.walk`, the one
        ray rule), merged with the modified lines (sorted in ``ordered``) that cross the
        line now (``covers(c, line)``)."""
        found = walk(table, line_label, pos_label, 1 << SHIFT, step, count, index_of, modified)
        # modified lines beyond the last base crossing needed cannot be among the first
        limit = found[-1] if len(found) == count else None
        q = bisect_right(ordered, pos) if step > 0 else bisect_left(ordered, pos) - 1
        mods = 0
        while 0 <= q < len(ordered) and mods < count:
            c = ordered[q]
            if limit is not None and (c - limit) * step > 0:
                break
            if covers(c, line):
                found.append(c)
                mods += 1
            q += step
        if mods:
            found.sort(key=lambda c: c * step)
            del found[count:]
        return found

    def ray_s(self, i: int, j: int, step: int, count: int = 2) -> list[int]:
        """Columns of the first vertical edges met from ``(i, j)`` toward ``step * s``."""
        return self._next(self._vrow, self._rl[j], self._cl[i], self._col_of, j, i, step,
                          self.mod_cols, self._mod_cols_sorted, self.on_vertical, count)

    def ray_t(self, i: int, j: int, step: int, count: int = 2) -> list[int]:
        """Rows of the first horizontal edges met from ``(i, j)`` toward ``step * t``."""
        return self._next(self._hcol, self._cl[i], self._rl[j], self._row_of, i, j, step,
                          self.mod_rows, self._mod_rows_sorted, self._on_horizontal_at, count)

    def infer(self, i: int, j: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Index quintuples inferred at ``(i, j)`` in the current (edited) mesh."""
        got = self._memo.get((i, j))
        if got is None:
            got = self._memo[(i, j)] = self._infer(i, j)
            self._memo_cols.setdefault(i, set()).add(j)
            self._memo_rows.setdefault(j, set()).add(i)
        return got

    def _infer(self, i: int, j: int):
        # each ray of the base mesh holds when no vertical edit (for the s rays; horizontal
        # for the t rays) touched the ray's line between the start and its second
        # crossing: whether (c, j) lies on a vertical edge changes only where an edit on
        # column c touched (c, j), and the first two crossings change only by such a change
        left, right, down, up = self._base_rays(i, j)
        cols = self._vpts.get(j)
        if cols:
            if len(left) < 2 or bisect_left(cols, left[1]) != bisect_left(cols, i):
                left = self.ray_s(i, j, -1)
            if len(right) < 2 or bisect_right(cols, i) != bisect_right(cols, right[1]):
                right = self.ray_s(i, j, 1)
        rows = self._hpts.get(i)
        if rows:
            if len(down) < 2 or bisect_left(rows, down[1]) != bisect_left(rows, j):
                down = self.ray_t(i, j, -1)
            if len(up) < 2 or bisect_right(rows, j) != bisect_right(rows, up[1]):
                up = self.ray_t(i, j, 1)
        if len(left) < 2 or len(right) < 2 or len(down) < 2 or len(up) < 2:
            raise InternalError(f"knot inference at {(i, j)}: a ray meets fewer than two lines")
        return ((left[1], left[0], i, right[0], right[1]), (down[1], down[0], j, up[0], up[1]))

    def _base_rays(self, i: int, j: int):
        """The four rays from ``(i, j)`` in the base mesh (left, right, down, up; each
        the first two lines met, nearest first), remembered across the base's workspaces."""
        got = self._base.get((i, j))
        if got is None:
            if len(self._base) >= _BASE_MEMO_POINTS:
                self._base.clear()
            none: tuple = ()
            got = self._base[(i, j)] = tuple(
                self._next(table, line, pos, index_of, a, b, step, none, [], covers)
                for table, line, pos, index_of, a, b, covers in (
                    (self._vrow, self._rl[j], self._cl[i], self._col_of, j, i, self.on_vertical),
                    (self._hcol, self._cl[i], self._rl[j], self._row_of, i, j,
                     self._on_horizontal_at))
                for step in (-1, 1))
        return got

    # ------------------------------------------------------------------ result
    def to_tmesh(self) -> TMesh:
        """The edited mesh as a new immutable :class:`TMesh`."""
        return self.edited()[0]

    def edited(self) -> tuple[TMesh, AnchorSplice]:
        """The edited mesh and the :class:`~tsplines.mesh_arrays.AnchorSplice` that maps the
        base mesh's anchors to its anchors (:meth:`TMesh._edited`: the base's local
        tables patched at the edited points; the arrays follow on first use)."""
        pts = sorted(self.modified_points)
        bits = [self.flags(i, j) for i, j in pts]
        return edited_mesh(self.base, pts, bits, {j: self._rows[j] for j in self.mod_rows},
                           {i: self._cols[i] for i in self.mod_cols})
