"""Lazy per-block Bézier coefficients: the evaluation path of a surface.

The cells of the global knot grid (docs/theory.md section 8; layout as in
:mod:`tsplines.extraction`) are grouped into square blocks of ``BLOCK x BLOCK`` cells.
A block's homogeneous Bézier coefficients ``C[cell, p, 4 q + c]`` are built when an
evaluation first puts parameters into it (at least one per ``FEW`` cells; fewer build
only the cells they fall in), from the 1D extraction rows of the anchors whose supports
overlap the block, and kept while the cache holds at most ``budget`` bytes. When the
coefficients of all cells fit the budget, a large evaluation builds them all once and
then reads one table (the former whole-surface path, without its extraction matrix).

So a fresh surface evaluates a few points without a whole-surface extraction, and a
set-up surface keeps O(n) memory with a small constant: per anchor a few integers (its
1D rows are shared between equal knot quintuples; a B-spline keeps about four rows per
knot line), plus the bounded cache; the coefficients of all cells, 16 (dim + 1) floats
per cell, never have to be resident at once.

Direct evaluation (``direct``; ``TSpline`` uses it when the coefficients of all cells
exceed the budget, where the blocks would otherwise be rebuilt on every large call):
where the anchors overlapping a block (or the whole mesh) are every pair of a set of s
rows and a set of t rows (a local tensor grid; a B-spline is one), a point is summed
straight from the 1D basis values and the control points, ``sum_ij Bs_i(s) Bt_j(t)
(w P, w)_ij`` (:func:`tensor_contract`), with no per-cell coefficients at all; other
blocks take the Bézier path. It equals the Bézier path up to rounding (a few ulp of the
coefficients' size, tests/test_direct_eval.py), not bit for bit. A whole tensor grid (a
B-spline) evaluated at many points keeps its homogeneous control points contracted in t
(:meth:`BlockCells.window_table`: per grid row in s and cell in t, 4 Bernstein
coefficients of ``dim + 1`` floats, about 4 (dim + 1) floats per anchor, up to
``WINDOW_BYTES``), so that a point reads 4 contiguous runs instead of 16 scattered
control points (:func:`window_contract`; docs/performance.md "Evaluation once set up,
session 7").

Values of the Bézier path do not depend on the blocking: a block's coefficients are the
rows of the whole-grid extraction for its cells (same 1D rows, the same anchors summed in
the same increasing order), and evaluation reads the same 16 coefficients per parameter. So
evaluating through blocks built on demand gives bit-identical results to a single block
holding the whole grid.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .extraction import (CHUNK, CellAxis, bernstein_pair, contract_cells, contract_rows,
                         extraction_rows, row_pairs)

#: cells per block side (a block of a 3D surface: 32 x 32 cells x 64 floats = 512 KB)
BLOCK = 32
#: a block with fewer than 1 / FEW points per cell builds only the cells they need
FEW = 8
#: bytes of block coefficients a surface keeps between evaluations (32 MB). The trade-off:
#: a surface whose coefficients (16 (dim + 1) floats per cell) exceed it rebuilds the
#: blocks it does not keep on every large evaluation (docs/performance.md, "Lean set-up")
CACHE_BYTES = 1 << 25
#: largest window table (:meth:`BlockCells.window_table`, ``4 k`` floats per grid row and
#: cell in t of a whole tensor grid, 128 MB for a 1000 x 1000 surface in 3D) that direct
#: evaluation builds; a larger grid takes the slower 16-column kernel (:func:`tensor_contract`)
WINDOW_BYTES = 1 << 28


def anchor_quintuples(tmesh, chunk: int = 1 << 16) -> tuple[np.ndarray, np.ndarray]:
    """``tmesh.knot_indices()`` of every anchor as int32 arrays, inferred a chunk of
    anchors at a time (the int64 arrays and the ray-casting temporaries of all anchors
    at once would dominate the peak memory of a surface's set-up)."""
    anchors = tmesh.anchor_indices
    n = len(anchors)
    small = max(tmesh.M, tmesh.N) < 2 ** 31 - 1
    si = np.empty((n, 5), dtype=np.int32 if small else np.int64)
    ti = np.empty_like(si)
    for start in range(0, n, chunk):
        a, b = tmesh.knot_indices(anchors[start:start + chunk])
        si[start:start + chunk] = a
        ti[start:start + chunk] = b
    return si, ti


def surface_cells(tmesh, points, weights) -> "BlockCells":
    """The evaluation data of a surface (``TSpline._cells``): direct evaluation when the
    coefficients of all cells exceed the cache; a full tensor grid's mesh then gives its
    quintuples per line (O(M + N) set-up, no knot inference of every anchor)."""
    s_f, t_f = tmesh.knot_floats()  # float(knot) of every knot, kept by the mesh
    cells = BlockCells(s_f, t_f, None, None, points, weights, direct=None)
    grid = tmesh.grid_knot_indices() if cells.direct else None
    if grid is not None:
        cells._grid = grid
    else:
        # not the mesh's cached anchor_knot_indices: the cells keep only their 1D rows,
        # so the (n, 5) quintuples need not stay in memory
        cells.si, cells.ti = anchor_quintuples(tmesh)
    return cells


class BlockCells:
    """Cell location and per-block coefficients of one surface (see the module docstring).

    Parameters
    ----------
    s_knots, t_knots : sequences of exact knots (the T-mesh's ``S`` and ``T``), or
        float64 arrays of their floats (``TMesh.knot_floats``)
    si, ti : ndarray, shape (n, 5)
        Index quintuples of the anchors (``TMesh.anchor_knot_indices``).
    points : ndarray, shape (n, dim)
        Control points.
    weights : ndarray, shape (n,)
        Weights. The homogeneous values ``(w x, w)`` (``k = dim + 1`` of them) are
        formed for the anchors of one block at a time, the same products as
        ``TSpline.homogeneous_control_points`` (so no (n, k) array is kept).
    block : int
        Cells per block side.
    budget : int, optional
        Bytes of coefficients kept between evaluations; default the module's
        ``CACHE_BYTES`` at the time the object is made.
    grid : tuple, optional
        ``(si, ti)`` per anchor column and row of a full tensor grid
        (:meth:`~tsplines.tmesh.TMesh.grid_knot_indices`), given instead of ``si``, ``ti``:
        the set-up is then O(M + N) (:meth:`whole_tensor` directly, per-anchor rows only
        if the Bézier path needs them).
    direct : bool or None
        Evaluate the blocks whose anchors form a local tensor grid directly from basis
        values (:meth:`tensor_block`, :func:`tensor_contract`) instead of building their
        Bézier coefficients; the other blocks as above. Equal to the Bézier path up to
        rounding (not bit for bit). None: when the coefficients of all cells do not fit
        ``budget`` (where blocks would otherwise be rebuilt on every call); ``TSpline``
        passes None.
    """

    def __init__(self, s_knots, t_knots, si, ti, points, weights, *, block: int = BLOCK,
                 budget: int | None = None, direct: bool | None = False, grid=None):
        self.s_f, self.t_f = _as_floats(s_knots), _as_floats(t_knots)
        self.u = np.unique(self.s_f)  # small: one value per knot line
        self.v = np.unique(self.t_f)
        self.si, self.ti = si, ti  # dropped once the rows are built
        self.points, self.weights = points, weights
        self.k = points.shape[1] + 1
        self.block = int(block)
        self.budget = int(CACHE_BYTES if budget is None else budget)  # read when made
        self.n_u, self.n_v = len(self.u) - 1, len(self.v) - 1
        self.n_bu = -(-self.n_u // self.block)
        self.n_bv = -(-self.n_v // self.block)
        self.axes = (CellAxis(self.u), CellAxis(self.v))
        self._cache: dict[int, np.ndarray] = {}
        self._cached_bytes = 0
        self._full: np.ndarray | None = None
        self._members = None
        self._rows_cache = None
        self.direct = self.table_bytes > self.budget if direct is None else bool(direct)
        self._tensors: dict[int, tuple | None] = {}
        self._windows: tuple | None | bool = False  # window_table: not built yet
        self._whole = False  # not looked for yet
        # a full tensor grid's T-mesh: the quintuples per anchor column and row
        # (TMesh.grid_knot_indices) instead of per anchor; per-anchor rows only on demand
        self._grid = grid
        self._line_rows = None
        self._hom_weights = None if np.all(weights == 1.0) else weights

    @property
    def n_blocks(self) -> int:
        return self.n_bu * self.n_bv

    @property
    def table_bytes(self) -> int:
        """Bytes of the coefficients of all cells."""
        return self.n_u * self.n_v * 16 * self.k * 8

    # ------------------------------------------------------------ blocks
    def _rows(self):
        """The 1D extraction rows of every anchor (:func:`extraction_rows`), per
        direction: ``(count, offset, cell, coef)``; rows are shared between anchors with
        equal quintuples, so a B-spline keeps about 4 rows per knot line."""
        if self._rows_cache is None and self._grid is not None:
            (cs, os_, cell_s, coef_s), (ct, ot, cell_t, coef_t) = self._lines()
            ns, nt = len(cs), len(ct)  # anchor (a, b) of the grid is a * nt + b
            self._rows_cache = ((np.repeat(cs, nt), np.repeat(os_, nt), cell_s, coef_s),
                                (np.tile(ct, ns), np.tile(ot, ns), cell_t, coef_t))
            self._first = (np.repeat(self._line_first[0], nt), np.tile(self._line_first[1], ns))
        if self._rows_cache is None:
            def small(x):
                return x.astype(np.int32) if len(x) and x.max() < 2 ** 31 - 1 else x
            # one direction at a time, each quintuple array dropped once used: the (n, 5)
            # arrays (80 bytes per anchor) need not stay in memory
            rs = extraction_rows(self.u, self.si, self.s_f)
            self.si = None
            rt = extraction_rows(self.v, self.ti, self.t_f)
            self.ti = None
            # coefficients stored transposed (4, rows): gathers then give contiguous rows
            self._rows_cache = tuple((small(c), small(o), cell, np.ascontiguousarray(coef.T))
                                     for c, o, cell, coef in (rs, rt))
            # first cell of each support (0 when it has none)
            self._first = tuple(small(np.where(c > 0, cell[np.minimum(o, len(cell) - 1)], 0))
                                for c, o, cell, _ in self._rows_cache)
        return self._rows_cache

    def _lines(self):
        """Grid mode: the 1D rows of the anchor columns and rows (``_rows`` per line)."""
        if self._line_rows is None:
            out = []
            for q, values, knots in ((self._grid[0], self.u, self.s_f),
                                     (self._grid[1], self.v, self.t_f)):
                c, o, cell, coef = extraction_rows(values, q, knots)
                out.append((c.astype(np.int32), o.astype(np.int32), cell,
                            np.ascontiguousarray(coef.T)))
            self._line_rows = tuple(out)
            self._line_first = tuple(np.where(c > 0, cell[np.minimum(o, len(cell) - 1)], 0)
                                     for c, o, cell, _ in out)
        return self._line_rows

    def _block_members(self):
        """CSR ``(ptr, anchors)``: per block, the anchors (increasing) whose support
        overlaps it; built once, about 1.3 entries per anchor for blocks of 32 cells."""
        if self._members is None:
            bs = self.block
            (cs, _, _, _), (ct, _, _, _) = self._rows()
            # 32-bit work arrays where they fit: this pass is the set-up's memory peak
            big = max(len(cs), self.n_u, self.n_v, self.n_blocks) >= 2 ** 30
            it = np.int64 if big else np.int32
            r0, q0 = (x.astype(it, copy=False) for x in self._first)
            live = (cs > 0) & (ct > 0)
            a0, b0 = r0 // bs, q0 // bs
            ns = np.where(live, (r0 + cs - 1) // bs + 1 - a0, 0).astype(it, copy=False)
            nt = np.where(live, (q0 + ct - 1) // bs + 1 - b0, 0).astype(it, copy=False)
            count = ns * nt
            total = int(count.sum(dtype=np.int64))
            if total >= 2 ** 31 - 1:
                it = np.int64
            owner = np.repeat(np.arange(len(count), dtype=it), count)
            r = np.arange(total, dtype=it)
            r -= np.repeat((np.cumsum(count, dtype=it) - count).astype(it, copy=False), count)
            ntr = nt[owner]
            bid = (a0[owner] + r // ntr).astype(it, copy=False)
            bid *= self.n_bv
            bid += b0[owner] + r % ntr
            del r, ntr
            order = _stable_order(bid, self.n_blocks)  # anchors stay increasing per block
            ptr = np.zeros(self.n_blocks + 1, dtype=np.int64)
            np.cumsum(np.bincount(bid, minlength=self.n_blocks), out=ptr[1:])
            self._members = (ptr, owner[order])
        return self._members

    def _block_range(self, bid: int) -> tuple[int, int, int, int]:
        bu, bv = divmod(bid, self.n_bv)
        bs = self.block
        return (bu * bs, min((bu + 1) * bs, self.n_u), bv * bs, min((bv + 1) * bs, self.n_v))

    def homogeneous(self, K: np.ndarray) -> np.ndarray:
        """``(w x, w)`` of the anchors ``K``, shape (len(K), k)."""
        w = self.weights[K]
        return np.hstack([self.points[K] * w[:, None], w[:, None]])

    def build_block(self, bid: int) -> np.ndarray:
        """Coefficients of block ``bid``, shape (cells, 4, 4 k), cells in (s, t)
        lexicographic order inside the block."""
        ptr, members = self._block_members()
        K = members[ptr[bid]:ptr[bid + 1]].astype(np.int64)
        a0, a1, b0, b1 = self._block_range(bid)
        width = b1 - b0
        n_cells = (a1 - a0) * width
        k = self.k
        if len(K) == 0:
            return np.zeros((n_cells, 4, 4 * k))
        (cs, os_, cell_s, coef_s), (ct, ot, cell_t, coef_t) = self._rows()
        # each anchor's rows inside the block: its cells are consecutive from the first
        rs0, rs1 = self._clip(cs[K], os_[K], cell_s, a0, a1)
        rt0, rt1 = self._clip(ct[K], ot[K], cell_t, b0, b1)
        i_s, i_t, pairs = row_pairs(rs0, rs1 - rs0, rt0, rt1 - rt0)
        total = len(i_s)
        local = (cell_s[i_s] - a0) * width + (cell_t[i_t] - b0)
        # the block's extraction as a CSC matrix, one column per anchor: the pairs come
        # anchor by anchor with cells in lexicographic order, so the rows of a column
        # increase (canonical, no sort). scipy's CSC product adds column after column,
        # so every coefficient sums its anchors in increasing order, for every blocking:
        # the same coefficients bit for bit
        # (products laid out with the pairs innermost: numpy's loops are fast there)
        outer = coef_s[:, i_s][:, None, :] * coef_t[:, i_t][None, :, :]  # (4, 4, pairs)
        data = np.ascontiguousarray(outer.reshape(16, total).T).reshape(-1)
        itype = np.int32 if 16 * max(n_cells, total) < 2 ** 31 - 1 else np.int64
        rows = (16 * local.astype(itype)[:, None] + np.arange(16, dtype=itype)).reshape(-1)
        indptr = np.zeros(len(K) + 1, dtype=itype)
        np.cumsum(16 * pairs, out=indptr[1:])
        mat = sp.csc_array((data, rows, indptr), shape=(16 * n_cells, len(K)))
        mat.has_canonical_format = True
        coef = mat @ self.homogeneous(K)
        return np.ascontiguousarray(coef).reshape(n_cells, 4, 4 * k)

    def build_cells(self, bid: int, cells: np.ndarray) -> np.ndarray:
        """Coefficients of some cells of block ``bid`` (``cells``: increasing local
        indices), shape (len(cells), 4, 4 k): the same values as those cells' rows of
        :meth:`build_block` (the same products, summed in the same order), for a few
        points without building the whole block."""
        ptr, members = self._block_members()
        K = members[ptr[bid]:ptr[bid + 1]].astype(np.int64)
        a0, _, b0, b1 = self._block_range(bid)
        m, k = len(cells), self.k
        if len(K) == 0:
            return np.zeros((m, 4, 4 * k))
        (cs, os_, _, coef_s), (ct, ot, _, coef_t) = self._rows()
        a = a0 + cells // (b1 - b0)
        b = b0 + cells % (b1 - b0)
        r0, q0 = self._first[0][K].astype(np.int64), self._first[1][K].astype(np.int64)
        ds = a[None, :] - r0[:, None]  # (anchors, cells)
        dt = b[None, :] - q0[:, None]
        hit = (ds >= 0) & (ds < cs[K][:, None]) & (dt >= 0) & (dt < ct[K][:, None])
        kk, jj = np.nonzero(hit)  # anchor by anchor, cells increasing: canonical CSC
        i_s = os_[K][kk] + ds[kk, jj]
        i_t = ot[K][kk] + dt[kk, jj]
        outer = coef_s[:, i_s][:, None, :] * coef_t[:, i_t][None, :, :]
        data = np.ascontiguousarray(outer.reshape(16, len(kk)).T).reshape(-1)
        itype = np.int32 if 16 * max(m, len(kk)) < 2 ** 31 - 1 else np.int64
        rows = (16 * jj.astype(itype)[:, None] + np.arange(16, dtype=itype)).reshape(-1)
        indptr = np.zeros(len(K) + 1, dtype=itype)
        np.cumsum(16 * np.bincount(kk, minlength=len(K)), out=indptr[1:])
        mat = sp.csc_array((data, rows, indptr), shape=(16 * m, len(K)))
        mat.has_canonical_format = True
        return np.ascontiguousarray(mat @ self.homogeneous(K)).reshape(m, 4, 4 * k)

    @staticmethod
    def _clip(count, offset, cell, lo, hi):
        """Row range ``[r0, r1)`` of each anchor's rows whose cells lie in ``[lo, hi)``."""
        count = count.astype(np.int64)
        offset = offset.astype(np.int64)
        first = np.where(count > 0, cell[np.minimum(offset, len(cell) - 1)], lo)
        start = np.clip(lo - first, 0, count)
        stop = np.clip(hi - first, 0, count)
        stop = np.maximum(stop, start)
        return offset + start, offset + stop

    def tensor_block(self, bid: int):
        """Block ``bid`` as a local tensor grid (:meth:`tensor_of`), or None; remembered
        per block (a few KB)."""
        if bid not in self._tensors:
            ptr, members = self._block_members()
            self._tensors[bid] = self.tensor_of(members[ptr[bid]:ptr[bid + 1]],
                                                *self._block_range(bid))
        return self._tensors[bid]

    def whole_tensor(self):
        """The whole mesh as one tensor grid (a B-spline, or a T-mesh whose anchors are
        every pair of their s and t rows), or None; found once."""
        if self._whole is False and self._grid is not None:
            (cs, os_, _, coef_s), (ct, ot, _, coef_t) = self._lines()
            s_index, s_coef = _cover(self._line_first[0], cs, os_, coef_s, 0, self.n_u)
            t_index, t_coef = _cover(self._line_first[1], ct, ot, coef_t, 0, self.n_v)
            self._whole = (_Grid(None, s_index, t_index, (len(cs), len(ct))), s_index, s_coef,
                           t_index, t_coef)
        if self._whole is False:
            (cs, _, _, _), (ct, _, _, _) = self._rows()
            live = np.flatnonzero((cs > 0) & (ct > 0))
            self._whole = self.tensor_of(live, 0, self.n_u, 0, self.n_v)
        return self._whole

    def tensor_of(self, K: np.ndarray, a0: int, a1: int, b0: int, b1: int):
        """The anchors ``K`` (all that overlap the cells ``[a0, a1) x [b0, b1)``) as a
        tensor grid, or None when they are not one.

        They form a tensor grid when they are every pair of a set of distinct s rows
        (knot quintuples in s) and a set of t rows: then on each cell ``(a, b)`` the
        anchors are exactly the pairs of the s rows covering column ``a`` and the t rows
        covering row ``b`` (docs/theory.md section 8), and a value is
        ``sum_ij Bs_i(s) Bt_j(t) P_ij`` as for a B-spline. Returns ``(grid, s_index,
        s_coef, t_index, t_coef)``: ``grid`` (I, J) the anchors, ``s_index`` (columns, w)
        the grid rows covering each column ``a0 ..``, ``s_coef`` (columns, w, 4) their
        Bernstein coefficients on it (zero rows pad), and likewise in t.
        """
        if len(K) == 0:
            return None
        (cs, os_, _, coef_s), (ct, ot, _, coef_t) = self._rows()
        su, s_inv = np.unique(os_[K], return_inverse=True)
        tu, t_inv = np.unique(ot[K], return_inverse=True)
        if len(K) != len(su) * len(tu):
            return None
        key = s_inv.astype(np.int64) * len(tu) + t_inv
        if np.bincount(key, minlength=len(K)).max() != 1:
            return None
        it = np.int32 if len(self.weights) < 2 ** 31 - 1 else np.int64
        grid = np.empty(len(K), dtype=it)
        grid[key] = K
        grid = grid.reshape(len(su), len(tu))
        ks, kt = grid[:, 0], grid[0, :]  # one anchor per grid row / column: its 1D data
        s_index, s_coef = _cover(self._first[0][ks], cs[ks], os_[ks], coef_s, a0, a1)
        t_index, t_coef = _cover(self._first[1][kt], ct[kt], ot[kt], coef_t, b0, b1)
        return _Grid(grid, s_index, t_index), s_index, s_coef, t_index, t_coef

    def block_table(self, bid: int) -> np.ndarray:
        """Coefficients of block ``bid``, from the cache or built (and cached while the
        cache holds fewer than ``budget`` bytes)."""
        hit = self._cache.get(bid)
        if hit is not None:
            return hit
        table = self.build_block(bid)
        if self._cached_bytes + table.nbytes <= self.budget:
            table.flags.writeable = False
            self._cache[bid] = table
            self._cached_bytes += table.nbytes
        return table

    def full_table(self) -> np.ndarray:
        """Coefficients of every cell, shape (n_cells, 4, 4 k), cell ``a * n_v + b``:
        the blocks put side by side (bit-identical to them)."""
        if self._full is not None:
            return self._full
        out = np.empty((self.n_u, self.n_v, 4, 4 * self.k))
        for bid in range(self.n_blocks):
            a0, a1, b0, b1 = self._block_range(bid)
            table = self._cache.pop(bid, None)  # moved into the full table, not kept twice
            if table is None:
                table = self.build_block(bid)
            else:
                self._cached_bytes -= table.nbytes
            out[a0:a1, b0:b1] = table.reshape(a1 - a0, b1 - b0, 4, 4 * self.k)
        out = out.reshape(-1, 4, 4 * self.k)
        out.flags.writeable = False
        if out.nbytes <= self.budget:
            self._full = out
            self._cached_bytes = out.nbytes
        return out

    # ------------------------------------------------------------ evaluation
    def contract(self, p: np.ndarray, order: int = 0, finish=None):
        """``sum_pq b_p(u) b_q(v) C[cell, p, q, :]`` at parameters ``p`` (n, 2) inside the
        domain: ``[value]`` or, with ``order=1``, ``[value, d/ds, d/dt]``, each (n, k).

        With ``finish``, nothing is returned: ``finish(rows, results)`` is called for
        parts of the parameters (``rows`` a slice or index array), so a caller that
        turns them into points needs no (n, k) arrays of homogeneous values.
        """
        n = len(p)
        outs = None
        if finish is None:
            outs = [np.empty((n, self.k)) for _ in range(1 + 2 * order)]

            def finish(rows, res):
                for o, r in zip(outs, res):
                    o[rows] = r
        if n == 0:
            return outs
        fits = self.table_bytes <= self.budget
        if self._full is not None or (fits and n >= self.n_u * self.n_v):
            table = self.full_table()
            au, av = self.axes
            for start in range(0, n, CHUNK):
                stop = min(start + CHUNK, n)
                a, x, hu = au.local(p[start:stop, 0])
                b, y, hv = av.local(p[start:stop, 1])
                finish(slice(start, stop),
                       contract_cells(table, a * self.n_v + b, x, y, hu, hv, order))
            return outs
        bs = self.block
        au, av = self.axes
        whole = self.whole_tensor() if self.direct else None
        # cells located once (the blocks' groups reuse them); 32-bit where they fit
        it = np.int32 if max(self.n_u, self.n_v) < 2 ** 31 - 1 else np.int64
        ca, cb = np.empty(n, dtype=it), np.empty(n, dtype=it)
        bid = np.empty(n, dtype=np.int32 if self.n_blocks < 2 ** 31 else np.int64)
        for start in range(0, n, CHUNK):
            stop = min(start + CHUNK, n)
            ca[start:stop] = au.find(p[start:stop, 0])
            cb[start:stop] = av.find(p[start:stop, 1])
            bid[start:stop] = ((ca[start:stop] // bs) * self.n_bv + cb[start:stop] // bs)
        if whole is not None:
            self._contract_grid(whole, p, ca, cb, bid, order, finish)
            return outs
        if self.n_blocks == 1:
            groups = [(0, np.arange(n))]
        else:
            perm = _stable_order(bid, self.n_blocks)
            cut = np.flatnonzero(np.diff(bid[perm])) + 1
            starts = np.r_[0, cut]
            groups = [(int(bid[perm[s0]]), perm[s0:s1])
                      for s0, s1 in zip(starts, np.r_[cut, n])]
        del bid
        for block, idx in groups:
            a0, a1, b0, b1 = self._block_range(block)
            tensor = self.tensor_block(block) if self.direct else None
            if tensor is not None:
                for sel, a, b, x, hu, y, hv in self._parts(p, idx, ca, cb):
                    finish(sel, tensor_contract(tensor, self.points, self._hom_weights,
                                                a - a0, x, hu, b - b0, y, hv, order))
                continue
            few = len(idx) * FEW < (a1 - a0) * (b1 - b0) and block not in self._cache
            table = None if few else self.block_table(block)
            for sel, a, b, x, hu, y, hv in self._parts(p, idx, ca, cb):
                cell = (a - a0) * (b1 - b0) + (b - b0)
                if few:  # only the cells these points need (not cached)
                    cells, cell = np.unique(cell, return_inverse=True)
                    res = contract_cells(self.build_cells(block, cells), cell.reshape(-1),
                                         x, y, hu, hv, order)
                else:
                    res = contract_cells(table, cell, x, y, hu, hv, order)
                finish(sel, res)
        return outs

    def _contract_grid(self, whole, p, ca, cb, bid, order, finish) -> None:
        """:meth:`contract` on a mesh that is one tensor grid (:meth:`whole_tensor`), the
        parameters' cells ``ca``, ``cb`` and blocks ``bid`` given: no per-block work; the
        parameters are only taken block by block so that the control points each part
        reads stay in cache."""
        n = len(p)
        perm = _stable_order(bid, self.n_blocks) if self.n_blocks > 1 else np.arange(n)
        size = whole[0].shape[0] * whole[0].shape[1]
        # the table costs O(grid): built by the first call with points for a quarter of it
        # (a few points on a fresh surface take the 16-column kernel), then kept
        windows = self.window_table(whole) if self._windows is not False or 4 * n >= size \
            else None
        for sel, a, b, x, hu, y, hv in self._parts(p, perm, ca, cb):
            if windows is not None:
                finish(sel, window_contract(whole, windows, a, x, hu, b, y, hv, order))
            else:
                finish(sel, tensor_contract(whole, self.points, self._hom_weights,
                                            a, x, hu, b, y, hv, order))

    def window_table(self, whole):
        """The whole tensor grid (:meth:`whole_tensor`) contracted in t: per grid row
        ``r`` in s and cell ``b`` in t, the Bernstein coefficients of
        ``sum_j Bt_j (w P, w)_rj`` on that cell (``T[r n_v + b, q] = sum_j t_coef[b, j, q]
        (w P, w)[r, t_index[b, j]]``), shape (I n_v, 4, k); None when it would exceed
        ``WINDOW_BYTES``. Returned with the first table row of each ``s_index`` entry
        (``s_index n_v``, (columns, ws)).

        With it a point reads the ``ws`` rows of its cell, ``4 k`` contiguous floats each
        (:func:`window_contract`), instead of ``ws wt`` scattered control points; built
        once (a block of grid rows at a time), kept."""
        if self._windows is False:
            grid, _, _, t_index, t_coef = whole
            (n_s, J), n_v, k = grid.shape, len(t_index), self.k
            self._windows = None
            if n_s * n_v * 4 * k * 8 <= WINDOW_BYTES:
                table = np.empty((n_s, n_v, 4, k))
                coef = np.ascontiguousarray(t_coef.transpose(0, 2, 1))  # (b, q, j)
                for r0 in range(0, n_s, 64):
                    r1 = min(r0 + 64, n_s)
                    K = (np.arange(r0 * J, r1 * J) if grid.identity
                         else grid.flat[r0 * J:r1 * J].astype(np.int64))
                    hom = self.homogeneous(K).reshape(r1 - r0, J, k)
                    # (rows, b, j, k) gathered rows times the coefficients in t (a
                    # batched matmul: twice as fast as the einsum here)
                    np.matmul(coef, hom.take(t_index, axis=1), out=table[r0:r1])
                table = table.reshape(n_s * n_v, 4, k)
                table.flags.writeable = False
                # the table rows of the grid rows covering each column: s_index n_v
                it = np.int32 if len(table) < 2 ** 31 - 1 else np.int64
                self._windows = (table, (whole[1] * n_v).astype(it))
        return self._windows

    def _parts(self, p, idx, ca, cb):
        """The parameters ``p[idx]`` in parts of at most ``CHUNK``: ``(sel, a, b, x, hu,
        y, hv)``, their cells ``a``, ``b`` (located already: ``ca``, ``cb``) and local
        coordinates with the cells' widths."""
        au, av = self.axes
        for start in range(0, len(idx), CHUNK):
            sel = idx[start:start + CHUNK]
            a, b = ca.take(sel), cb.take(sel)
            q = p.take(sel, axis=0)
            x, hu = au.at(q[:, 0], a)
            y, hv = av.at(q[:, 1], b)
            yield sel, a, b, x, hu, y, hv

    def min_weight_coefficient(self) -> float:
        """Smallest Bernstein coefficient of the last coordinate (the denominator) over
        all cells, block by block."""
        k = self.k
        if self._full is not None:
            return float(self._full.reshape(-1, 4, 4, k)[..., -1].min(initial=np.inf))
        best = np.inf
        for bid in range(self.n_blocks):
            table = self.block_table(bid)
            best = min(best, float(table.reshape(-1, 4, 4, k)[..., -1].min(initial=np.inf)))
        return best


def _as_floats(knots) -> np.ndarray:
    """``float`` of every knot; a float64 array is taken as it is (already those)."""
    if isinstance(knots, np.ndarray) and knots.dtype == np.float64:
        return knots
    return np.array([float(x) for x in knots])


def _cover(first, count, offset, coef, lo, hi):
    """Per column ``c`` of ``[lo, hi)``: the 1D functions covering it, of ``len(first)``
    functions (function ``r`` on the cells ``first[r] + (0 .. count[r])`` with its rows
    ``offset[r] + ...`` in ``coef`` (4, rows)), as ``(index (cols, w), coef (cols, w, 4))``
    in increasing ``r``, padded with zero coefficients."""
    first = first.astype(np.int64)
    count = count.astype(np.int64)
    r0 = np.clip(lo - first, 0, count)  # each function's cells inside [lo, hi)
    r1 = np.clip(hi - first, 0, count)
    n = np.maximum(r1 - r0, 0)
    fn = np.repeat(np.arange(len(first)), n)
    d = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + np.repeat(r0, n)
    col = first[fn] + d - lo
    order = np.argsort(col, kind="stable")  # column by column, functions increasing
    col, fn, d = col[order], fn[order], d[order]
    per = np.bincount(col, minlength=hi - lo)
    w = max(int(per.max()), 1)
    slot = np.arange(len(col)) - (np.cumsum(per) - per)[col]
    index = np.zeros((hi - lo, w), dtype=np.int64)
    c = np.zeros((hi - lo, w, 4))
    index[col, slot] = fn
    c[col, slot] = coef[:, offset.astype(np.int64)[fn] + d].T
    return index, c


def tensor_contract(tensor, points, weights, a, x, hu, b, y, hv, order: int) -> list[np.ndarray]:
    """Homogeneous values (and with ``order=1`` the two partials) at local coordinates
    ``x``, ``y`` of the columns ``a`` and rows ``b`` of a tensor grid
    (:meth:`BlockCells.tensor_of`): ``sum_ij Bs_i Bt_j (w P, w)_ij`` with the 1D basis
    values ``Bs = s_coef[a] . b(x)``; ``weights`` None when all are 1. As in
    :func:`~tsplines.extraction.contract_cells`, the sum over the anchors is scipy's
    compiled CSR-times-dense loop, here straight on the control points (no gathered or
    homogeneous copy of them): ``sum (W_ij w_ij) P_ij`` and ``sum W_ij w_ij``."""
    grid, s_index, s_coef, t_index, t_coef = tensor
    bu, dbu, bv, dbv = bernstein_pair(x, y, order)
    cs, ct = s_coef.take(a, axis=0), t_coef.take(b, axis=0)  # (m, w, 4)
    Bs, Bt = _dot4(cs, bu), _dot4(ct, bv)
    m, ws, wt = len(a), Bs.shape[1], Bt.shape[1]
    cols = grid.cols(s_index, a, t_index, b)
    w = None if weights is None else weights.take(cols).reshape(m, ws * wt)
    ptr = np.arange(0, ws * wt * m + 1, ws * wt, dtype=cols.dtype)
    shape = (m, len(points))
    dim = points.shape[1]
    ones = np.ones(max(ws * wt, 4))

    def product(u, v):
        # einsum's outer product: about twice as fast as broadcasting on these short axes
        data = np.einsum("mi,mj->mij", u, v).reshape(m, ws * wt)
        res = np.empty((m, dim + 1))
        if w is not None:
            data *= w
            np.matmul(data, ones[:ws * wt], out=res[:, dim])
        else:  # sum_ij u_i v_j = (sum_i u_i)(sum_j v_j): two short sums, not 16 per point
            np.multiply(u @ ones[:ws], v @ ones[:wt], out=res[:, dim])
        res[:, :dim] = sp.csr_array((data.reshape(-1), cols, ptr), shape=shape) @ points
        return res
    out = [product(Bs, Bt)]
    if order:
        out.append(product(_dot4(cs, dbu), Bt) / hu[:, None])
        out.append(product(Bs, _dot4(ct, dbv)) / hv[:, None])
    return out


def window_contract(tensor, windows, a, x, hu, b, y, hv, order: int) -> list[np.ndarray]:
    """:func:`tensor_contract` through the grid contracted in t
    (:meth:`BlockCells.window_table`): ``R_q = sum_i Bs_i T[s_index[a, i] n_v + b, q]``
    (scipy's CSR-times-dense loop, ``ws`` entries per point, each reading ``4 k``
    contiguous floats), then ``sum_q b_q(y) R_q``; the partial in t reuses ``R``. Equal
    to :func:`tensor_contract` up to rounding (the same sums, in another order)."""
    s_coef = tensor[2]
    windows, s_rows = windows
    bu, dbu, bv, dbv = bernstein_pair(x, y, order)
    cs = s_coef.take(a, axis=0)
    Bs = _dot4(cs, bu)
    m, ws = len(a), Bs.shape[1]
    n_rows, _, k = windows.shape
    cols = s_rows.take(a, axis=0)
    cols += b.astype(cols.dtype)[:, None]
    cols = cols.reshape(-1)
    ptr = np.arange(0, ws * m + 1, ws, dtype=cols.dtype)
    return contract_rows(windows.reshape(n_rows, 4 * k), cols, ptr, Bs,
                         _dot4(cs, dbu) if order else None, bv, dbv, hu, hv)


class _Grid:
    """The anchors of a tensor grid (I, J), and the anchor numbers ``cols(...)`` of the
    pairs of rows ``s_index[a]`` and ``t_index[b]``, (m * ws * wt,) s-major: by
    arithmetic where the grid is the anchors in order and the rows of every column are
    consecutive (a B-spline), else by a gather."""

    def __init__(self, grid: np.ndarray | None, s_index: np.ndarray, t_index: np.ndarray,
                 shape: tuple[int, int] | None = None):
        # grid None: the anchors in order, (I, J) = shape (a full tensor grid's T-mesh)
        self.shape = grid.shape if grid is not None else shape
        J = self.shape[1]
        if grid is None:
            self.flat = None
            self.identity = True
            itype = np.int32 if self.shape[0] * J < 2 ** 31 - 1 else np.int64
        else:
            self.flat = grid.reshape(-1)
            self.identity = bool(grid[0, 0] == 0 and (np.diff(self.flat) == 1).all())
            itype = self.flat.dtype
        consecutive = all((ix == ix[:, :1] + np.arange(ix.shape[1])).all()
                          for ix in (s_index, t_index))
        if consecutive:  # one base per column and row, 16 fixed offsets
            self.s_base = (s_index[:, 0] * J).astype(itype)
            self.t_base = t_index[:, 0].astype(itype)
            ws, wt = s_index.shape[1], t_index.shape[1]
            self.offsets = (np.arange(ws)[:, None] * J + np.arange(wt)).reshape(-1).astype(itype)
        else:
            self.s_base = None

    def cols(self, s_index, a, t_index, b) -> np.ndarray:
        if self.s_base is not None:
            base = self.s_base.take(a)
            base += self.t_base.take(b)
            flat = (base[:, None] + self.offsets).reshape(-1)
        else:
            J = self.shape[1]
            flat = ((s_index.take(a, axis=0) * J)[:, :, None]
                    + t_index.take(b, axis=0)[:, None, :]).reshape(-1)
        return flat if self.identity else self.flat.take(flat)


def _dot4(c, b):
    """``einsum("mwp,mp->mw", c, b)``: the 1D basis values from their Bernstein
    coefficients ``c`` (m, w, 4) and the Bernstein values ``b`` (m, 4) (einsum: batched
    4 x 4 matmul is twice as slow here)."""
    return np.einsum("mwp,mp->mw", c, b)


def _stable_order(keys: np.ndarray, bound: int) -> np.ndarray:
    """``np.argsort(keys, kind="stable")`` for keys in ``[0, bound)``: with 16-bit keys
    numpy sorts by radix (several times faster than on int64)."""
    if bound <= 1 << 16:
        return np.argsort(keys.astype(np.uint16), kind="stable")
    return np.argsort(keys, kind="stable")
