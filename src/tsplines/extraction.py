"""Bézier extraction on the cells of the global knot grid: the evaluation fast path.

Every blending function is a polynomial on each cell of the grid formed by all distinct
values of ``S`` and ``T`` (that grid refines the Bézier mesh of docs/theory.md section 8, so each
cell lies inside one Bézier element). The extraction matrix ``E`` has one row per cell
Bernstein coefficient, ``row = 16 * cell + 4 * p + q`` with ``cell = a * n_t_cells + b``,
and one column per anchor:

    B_k(s, t) = sum_pq E[16 * cell + 4p + q, k] b_p(u) b_q(v)   on that cell,

where ``b`` are the cubic Bernstein polynomials in the cell's local coordinates. It is
found per distinct knot quintuple and direction by collocating the polynomial piece at
four interior points of the cell (a 4 x 4 solve with condition number about 10.7, at the
local coordinates the rounded sample points really have), so its entries carry a
rounding error of a few ulp.

Evaluation kernel (:meth:`CellExtraction.contract`): with per-cell coefficients
``C[cell, p, q, c]`` (for a surface, ``E^T`` applied to the homogeneous control points)
a value is ``sum_q b_q(v) sum_p b_p(u) C[cell, p, q, :]``. The inner sum over ``p`` is a
sparse product: a CSR matrix with one row per parameter and four entries ``b_p(u)`` in
the columns ``4 * cell + p`` of ``C`` viewed as a ``(4 n_cells, 4 dim)`` array. scipy's
compiled CSR-times-dense loop then reads each parameter's 16 coefficient rows straight
from the (cache-resident) cell table, without materialising a gathered copy; the outer
sum over ``q`` is a small ``einsum``. Cells are located with a uniform bucket table per
direction (:class:`CellAxis`), which returns exactly what a binary search would.
:meth:`CellExtraction.blending` (behind ``TSpline.basis_matrix``) uses the same sparse
products on the separable per-cell blocks of :attr:`CellExtraction.cell_blocks`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .bspline import cubic_basis

_TAU = np.array([1.0, 3.0, 5.0, 7.0]) / 8.0
_BINV = np.linalg.inv(np.array(
    [[(1 - x) ** 3, 3 * x * (1 - x) ** 2, 3 * x * x * (1 - x), x ** 3] for x in _TAU]))

#: parameters per block in :meth:`CellExtraction.contract` and ``blending``: keeps a
#: block's working set (about 2 MB for a 3D surface) in cache; 2**14 measured best of
#: 2**12 .. 2**16 (2**16 is about 1.5 times slower, 2**12 about 1.1 times)
CHUNK = 1 << 14


def bernstein(x: np.ndarray, *, derivative: bool = False):
    """Cubic Bernstein values (n, 4) at local coordinates ``x`` in [0, 1] (and derivatives)."""
    x = np.asarray(x, dtype=np.float64)
    y = 1.0 - x
    xx, yy = x * x, y * y
    b = np.empty(x.shape + (4,))
    np.multiply(yy, y, out=b[..., 0])
    np.multiply(yy, x, out=b[..., 1])
    b[..., 1] *= 3.0
    np.multiply(xx, y, out=b[..., 2])
    b[..., 2] *= 3.0
    np.multiply(xx, x, out=b[..., 3])
    if not derivative:
        return b
    xy6 = x * y
    xy6 *= 6.0
    yy *= 3.0  # 3 y^2
    xx *= 3.0  # 3 x^2
    d = np.empty(x.shape + (4,))
    np.negative(yy, out=d[..., 0])
    np.subtract(yy, xy6, out=d[..., 1])
    np.subtract(xy6, xx, out=d[..., 2])
    d[..., 3] = xx
    return b, d


class CellAxis:
    """Cell location along one direction: ``find(s)`` is the index ``a`` of the cell
    ``[values[a], values[a+1])`` holding ``s`` (the last cell is closed; parameters
    outside are clamped to the first or last cell), the same as
    ``clip(searchsorted(values, s, "right") - 1, 0, n_cells - 1)``.

    A uniform table of ``L`` buckets gives, for every bucket, a lower bound of the cell
    index of its parameters (taken one bucket early, so a rounding error of the bucket
    index cannot overshoot); a fixed number of vectorised upward steps finishes the
    search. Falls back to binary search when the knots are too clustered for the table.
    """

    def __init__(self, values: np.ndarray):
        values = np.asarray(values, dtype=np.float64)
        self.inner = np.ascontiguousarray(values[1:-1])
        self.lo = np.ascontiguousarray(values[:-1])
        self.width = np.diff(values)
        self.upper = values[1:].copy()
        self.upper[-1] = np.inf  # never step beyond the last cell
        n_cells = len(values) - 1
        self.origin = float(values[0])
        span = float(values[-1] - values[0])
        size = int(min(max(8 * n_cells, 16), 1 << 16))
        self.size = size
        self.steps = -1  # binary search
        magnitude = max(abs(float(values[0])), abs(float(values[-1])))
        if n_cells > 1 and span > 0 and span / size > 1e3 * np.finfo(float).eps * magnitude:
            self.scale = size / span
            k = np.arange(size)
            self.table = np.searchsorted(self.inner, self.origin + (k - 1) / self.scale,
                                         side="left")
            reach = np.searchsorted(self.inner, self.origin + (k + 2) / self.scale, side="right")
            steps = int((reach - self.table).max())
            if steps <= 6:
                self.steps = steps

    def find(self, s: np.ndarray) -> np.ndarray:
        if self.steps < 0:
            return np.searchsorted(self.inner, s, side="right")
        k = np.subtract(s, self.origin)
        k *= self.scale
        np.fmax(k, 0.0, out=k)  # fmax/fmin also send NaN to a valid bucket
        np.fmin(k, self.size - 1, out=k)
        a = self.table[k.astype(np.intp)]
        for _ in range(self.steps):
            a += s >= self.upper[a]
        return a

    def local(self, s: np.ndarray):
        """Cell index, local coordinate in [0, 1] and cell width."""
        a = self.find(s)
        x, h = self.at(s, a)
        return a, x, h

    def at(self, s: np.ndarray, a: np.ndarray):
        """Local coordinate and width of parameters ``s`` in their cells ``a`` (``find``)."""
        h = self.width.take(a)
        x = s - self.lo.take(a)
        x /= h
        return x, h


@dataclass(frozen=True)
class CellExtraction:
    """Cell grid and extraction matrix of a T-mesh (see the module docstring).

    Attributes
    ----------
    u, v : ndarray
        Distinct knot values in s and t (cell boundaries), as floats.
    matrix : scipy.sparse.csr_array, shape (16 * n_cells, n_anchors)
    pairs : tuple
        Its separable form (see the field comment); used by :attr:`cell_blocks`.
    """

    u: np.ndarray
    v: np.ndarray
    matrix: sp.csr_array
    #: the (cell, anchor) pairs behind ``matrix``: ``(cell, anchor, rows_s, rows_t)`` with
    #: the 1D Bernstein rows (k, 4) whose outer products are the matrix entries
    pairs: tuple = field(default=None, repr=False, compare=False)

    @property
    def n_cells(self) -> tuple[int, int]:
        return len(self.u) - 1, len(self.v) - 1

    @cached_property
    def _axes(self) -> tuple[CellAxis, CellAxis]:
        return CellAxis(self.u), CellAxis(self.v)

    def locate(self, s: np.ndarray, t: np.ndarray):
        """Cell index, local coordinates and cell widths for parameters inside the domain."""
        au, av = self._axes
        a, x, hu = au.local(s)
        b, y, hv = av.local(t)
        return a * (len(self.v) - 1) + b, x, y, hu, hv

    def contract(self, coef: np.ndarray, p: np.ndarray, order: int = 0,
                 chunk: int = CHUNK) -> list[np.ndarray]:
        """``sum_pq b_p(u) b_q(v) coef[cell, p, q, :]`` at parameters ``p`` (n, 2).

        ``coef`` has shape (n_cells, 4, 4 * k), index ``[cell, p, q * k + c]``. Returns
        ``[value]`` or, with ``order=1``, ``[value, d/ds, d/dt]``, each of shape (n, k).
        """
        k = coef.shape[2] // 4
        table = np.ascontiguousarray(coef)
        n = len(p)
        outs = [np.empty((n, k)) for _ in range(1 + 2 * order)]
        n_t = len(self.v) - 1
        au, av = self._axes
        for start in range(0, n, chunk):
            stop = min(start + chunk, n)
            a, x, hu = au.local(p[start:stop, 0])
            b, y, hv = av.local(p[start:stop, 1])
            contract_cells(table, a * n_t + b, x, y, hu, hv, order,
                           [o[start:stop] for o in outs])
        return outs

    @cached_property
    def cell_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-cell dense, separable extraction blocks, for :meth:`blending`.

        Restricted to a cell a blending function is a tensor product (docs/theory.md section 8):
        ``B_k = (sum_p cu[cell, p, r] b_p(u)) (sum_q cv[cell, q, r] b_q(v))`` where
        ``r`` is the rank of anchor ``k`` among the anchors supported on the cell.

        Returns ``(anchors, cu, cv)``: ``anchors`` (n_cells, w) holds per cell the
        ascending anchor numbers (padded with 0), ``cu`` and ``cv`` (n_cells, 4, w) the
        1D Bernstein coefficients (padding coefficients are exactly 0).
        """
        if self.pairs is None:
            raise ValueError("cell_blocks needs the pairs recorded by build_extraction")
        n_cells = (len(self.u) - 1) * (len(self.v) - 1)
        cell, owner, rows_s, rows_t = self.pairs
        order = np.argsort(cell, kind="stable")  # pairs come anchor by anchor: (cell, anchor)
        cell, owner = cell[order], owner[order]
        count = np.bincount(cell, minlength=n_cells)
        width = max(int(count.max()) if len(count) else 0, 1)
        rank = np.arange(len(cell)) - (np.cumsum(count) - count)[cell]
        anchors = np.zeros((n_cells, width), dtype=np.int64)
        anchors[cell, rank] = owner
        cu = np.zeros((n_cells, width, 4))
        cv = np.zeros((n_cells, width, 4))
        cu[cell, rank] = rows_s[order]
        cv[cell, rank] = rows_t[order]
        return (anchors, np.ascontiguousarray(cu.transpose(0, 2, 1)),
                np.ascontiguousarray(cv.transpose(0, 2, 1)))

    def blending(self, p: np.ndarray, chunk: int = CHUNK) -> tuple[np.ndarray, np.ndarray]:
        """Values of the blending functions supported on each parameter's cell.

        Returns ``(cell, values)``: the cell index (n,) and (n, w) values, column ``r``
        belonging to anchor ``cell_blocks[0][cell, r]`` (0 in the padding columns).
        """
        anchors, cu, cv = self.cell_blocks
        n_cells, _, w = cu.shape
        tu, tv = cu.reshape(4 * n_cells, w), cv.reshape(4 * n_cells, w)
        n = len(p)
        cells = np.empty(n, dtype=np.int64)
        vals = np.empty((n, w))
        itype = np.int32 if 4 * n_cells < 2 ** 31 - 1 else np.int64
        four = np.arange(4, dtype=itype)
        n_t = len(self.v) - 1
        au, av = self._axes
        for start in range(0, n, chunk):
            stop = min(start + chunk, n)
            m = stop - start
            a, x, _ = au.local(p[start:stop, 0])
            b, y, _ = av.local(p[start:stop, 1])
            cell = cells[start:stop]
            np.multiply(a, n_t, out=cell)
            cell += b
            cols = ((4 * cell).astype(itype)[:, None] + four).reshape(-1)
            ptr = np.arange(0, 4 * m + 1, 4, dtype=itype)
            shape = (m, 4 * n_cells)
            np.multiply(sp.csr_array((bernstein(x).reshape(-1), cols, ptr), shape=shape) @ tu,
                        sp.csr_array((bernstein(y).reshape(-1), cols, ptr), shape=shape) @ tv,
                        out=vals[start:stop])
        return cells, vals


def unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(rows, axis=0, return_inverse=True)`` for an integer array (n, w), by a
    lexicographic sort of the columns (numpy's row-wise unique sorts opaque byte strings,
    about 30 times slower on 10^5 rows)."""
    rows = np.asarray(rows)
    if len(rows) == 0:
        return rows.reshape(0, rows.shape[1]), np.zeros(0, dtype=np.intp)
    order = np.lexsort(rows.T[::-1])
    new = np.zeros(len(rows), dtype=bool)
    new[0] = True
    for c in range(rows.shape[1]):  # column by column: no sorted copy of all rows
        col = rows[:, c][order]
        new[1:] |= col[1:] != col[:-1]
    del col
    inv = np.empty(len(rows), dtype=np.intp)
    inv[order] = np.cumsum(new) - 1
    return rows[order[new]], inv


def extraction_rows(values: np.ndarray, quint_idx: np.ndarray, knots_f: np.ndarray):
    """1D extraction rows of anchors with index quintuples ``quint_idx`` (n, 5) on the
    cells between the distinct knot values ``values``.

    Returns per anchor its cell count and the offset of its first row in ``cell`` and
    ``coef``; rows are computed once per distinct quintuple (shared between anchors).
    """
    uniq, inv = unique_rows(quint_idx)
    kv = knots_f[uniq]  # (u, 5) float knot values
    first = np.searchsorted(values, kv[:, 0])
    last = np.searchsorted(values, kv[:, 4])
    count = last - first
    offset = np.cumsum(count) - count
    cell = np.repeat(first, count) + (np.arange(count.sum()) - np.repeat(offset, count))
    lo, hi = values[cell], values[cell + 1]
    width = (hi - lo)[:, None]
    xs = lo[:, None] + width * _TAU[None, :]  # (r, 4)
    samples = cubic_basis(np.repeat(kv[np.repeat(np.arange(len(kv)), count)], 4, axis=0),
                          xs.ravel()).reshape(-1, 4)
    # The sample points are rounded to doubles: on a narrow cell far from 0 their local
    # coordinates differ from _TAU by up to ulp(x) / width (1e-12 for a cell of width 1e-4
    # near 1), and collocating at _TAU would carry that into the coefficients. Collocate at
    # the local coordinates the samples really have (xs - lo is exact for nearby values).
    tau = (xs - lo[:, None]) / width
    exact = (tau == _TAU[None, :]).all(axis=1)
    coef = samples @ _BINV.T
    if not exact.all():
        bad = ~exact
        coef[bad] = np.linalg.solve(bernstein(tau[bad]), samples[bad][:, :, None])[:, :, 0]
    return count[inv], offset[inv], cell, coef


def row_pairs(first_s: np.ndarray, n_s: np.ndarray, first_t: np.ndarray,
              n_t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (s row, t row) pair of each anchor, anchor by anchor, s-major: anchor ``k``
    has the s rows ``first_s[k] + (0 .. n_s[k])`` and the t rows likewise. Returns the s
    and t row of each pair and the pairs per anchor."""
    pairs = n_s * n_t
    r = np.arange(int(pairs.sum())) - np.repeat(np.cumsum(pairs) - pairs, pairs)
    per_t = np.repeat(n_t, pairs)
    return (np.repeat(first_s, pairs) + r // per_t, np.repeat(first_t, pairs) + r % per_t,
            pairs)


def extraction_pairs(u: np.ndarray, v: np.ndarray, s_f: np.ndarray, t_f: np.ndarray,
                     si: np.ndarray, ti: np.ndarray):
    """The separable extraction of anchors with index quintuples ``si``, ``ti``, without
    assembling the matrix: ``(cell, owner, rows_s, rows_t, pairs)``.

    ``u``, ``v`` are the distinct knot values (cell boundaries) and ``s_f``, ``t_f`` the
    knot vectors, as floats. Per (cell, anchor) pair, anchor by anchor and cells in
    (s, t) lexicographic order: the cell ``a * (len(v) - 1) + b``, the anchor, and its 1D
    Bernstein rows (k, 4) whose outer product is its block of the extraction;
    ``pairs[k]`` counts anchor ``k``'s cells.
    """
    cs, off_s, cell_s, coef_s = extraction_rows(u, si, s_f)
    ct, off_t, cell_t, coef_t = extraction_rows(v, ti, t_f)
    rs, rt, pairs = row_pairs(off_s, cs, off_t, ct)
    nvc = len(v) - 1
    cell = cell_s[rs] * nvc + cell_t[rt]
    owner = np.repeat(np.arange(len(si)), pairs)
    return cell, owner, coef_s[rs], coef_t[rt], pairs


def build_extraction(s_knots, t_knots, si: np.ndarray, ti: np.ndarray) -> CellExtraction:
    """Extraction for anchors with index quintuples ``si``, ``ti`` (shape (n, 5))."""
    s_f = np.array([float(x) for x in s_knots])
    t_f = np.array([float(x) for x in t_knots])
    u = np.array(sorted({float(x) for x in set(s_knots)}))
    v = np.array(sorted({float(x) for x in set(t_knots)}))
    n = len(si)
    cell, owner, rows_s, rows_t, pairs = extraction_pairs(u, v, s_f, t_f, si, ti)
    total = len(cell)
    ncell = (len(u) - 1) * (len(v) - 1)
    itype = np.int32 if max(16 * ncell, 16 * total) < 2 ** 31 - 1 else np.int64
    vals = (rows_s[:, :, None] * rows_t[:, None, :]).reshape(-1)
    # per anchor (column) the rows come in increasing order: cells in (s, t) lexicographic
    # order, then 4p + q; so the CSC arrays are canonical and convert to CSR in one pass
    rows = (cell.astype(itype)[:, None] * 16 + np.arange(16, dtype=itype)[None, :]).reshape(-1)
    indptr = np.zeros(n + 1, dtype=itype)
    np.cumsum(16 * pairs, out=indptr[1:])
    mat = sp.csc_array((vals, rows, indptr), shape=(16 * ncell, n)).tocsr()
    return CellExtraction(u, v, mat, (cell.astype(np.int64), owner, rows_s, rows_t))


def bernstein_pair(x: np.ndarray, y: np.ndarray, order: int):
    """``(bu, dbu, bv, dbv)``: the cubic Bernstein values at local coordinates ``x`` (in
    s) and ``y`` (in t), with ``order=1`` their derivatives (else ``None``)."""
    if order:
        bu, dbu = bernstein(x, derivative=True)
        bv, dbv = bernstein(y, derivative=True)
        return bu, dbu, bv, dbv
    return bernstein(x), None, bernstein(y), None


def contract_rows(flat: np.ndarray, cols: np.ndarray, ptr: np.ndarray, wu: np.ndarray,
                  dwu, bv: np.ndarray, dbv, hu: np.ndarray, hv: np.ndarray,
                  outs=None) -> list[np.ndarray]:
    """Per parameter ``n``: ``R_n = sum_i wu[n, i] flat[cols[ptr[n] + i]]`` (scipy's
    compiled CSR-times-dense loop; a row of ``flat`` is 4 Bernstein coefficients in t of
    ``k`` values), then ``sum_q bv[n, q] R_nq``; with ``dwu`` (the derivatives of ``wu``
    in s) also the two partials, the one in t reusing ``R``, divided by the cell widths
    ``hu``, ``hv``. The contraction of :func:`contract_cells` and of
    :func:`tsplines.cells.window_contract`; ``outs`` (optional) receives the results."""
    m, k = len(bv), flat.shape[1] // 4
    order = dwu is not None
    if outs is None:
        outs = [np.empty((m, k)) for _ in range(1 + 2 * order)]
    shape = (m, flat.shape[0])
    rows = (sp.csr_array((wu.reshape(-1), cols, ptr), shape=shape) @ flat).reshape(m, 4, k)
    np.einsum("nq,nqc->nc", bv, rows, out=outs[0])
    if order:
        drows = (sp.csr_array((dwu.reshape(-1), cols, ptr), shape=shape) @ flat).reshape(m, 4, k)
        np.einsum("nq,nqc->nc", bv, drows, out=outs[1])
        outs[1] /= hu[:, None]
        np.einsum("nq,nqc->nc", dbv, rows, out=outs[2])
        outs[2] /= hv[:, None]
    return outs


def contract_cells(table: np.ndarray, cell: np.ndarray, x: np.ndarray, y: np.ndarray,
                   hu: np.ndarray, hv: np.ndarray, order: int, outs=None) -> list[np.ndarray]:
    """``sum_pq b_p(x) b_q(y) table[cell, p, q, :]`` per parameter (local coordinates
    ``x``, ``y`` in cells ``cell`` of widths ``hu``, ``hv``), and with ``order=1`` the two
    partial derivatives: the contraction of :meth:`CellExtraction.contract` and of the
    per-block tables of :mod:`tsplines.cells`. ``table`` has shape (cells, 4, 4 k);
    ``outs`` (optional) receives the results."""
    n_cells = table.shape[0]
    k = table.shape[2] // 4
    flat = table.reshape(4 * n_cells, 4 * k)
    m = len(cell)
    itype = np.int32 if 4 * n_cells < 2 ** 31 - 1 else np.int64
    cols = ((4 * cell).astype(itype)[:, None] + np.arange(4, dtype=itype)).reshape(-1)
    ptr = np.arange(0, 4 * m + 1, 4, dtype=itype)
    bu, dbu, bv, dbv = bernstein_pair(x, y, order)
    return contract_rows(flat, cols, ptr, bu, dbu, bv, dbv, hu, hv, outs)
