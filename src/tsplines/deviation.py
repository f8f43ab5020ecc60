"""Guaranteed bound on the deviation between two T-splines (docs/theory.md, section
"Guaranteed deviation bound"; docs/simplification.md).

:func:`deviation_bound` bounds ``max |a(s, t) - b(s, t)|`` (Euclidean, Cartesian, at
equal parameters) over the common domain, or over a parameter box, from above:

1. Both surfaces are cut into the cells of the *common refinement*: the union of both
   knot grids (each surface is one rational bicubic ``A / w`` on each cell of its own
   grid, :mod:`tsplines.extraction`). An own cell's Bernstein coefficients are restricted
   to a sub-cell by blossoming (:func:`restriction_matrices`).
2. Control points are centred on a common point first (homogeneous ``w (x - c)``), so
   the difference does not lose digits to a large offset.
3. On a cell ``a - b = (A w_b - B w_a) / (w_a w_b)``; the numerator has bidegree (6, 6)
   and its Bernstein coefficients ``c_k`` follow from the product formula. With
   positive denominators the convex hull property gives
   ``|a - b| <= max_k |c_k| / (min w_a,k * min w_b,k)`` (for polynomial surfaces this
   is at least as tight as the 16 coefficients of ``A - B``: degree elevation only
   shrinks the hull).
4. Cells whose bound exceeds ``ratio`` times the largest deviation sampled so far are
   split at their midpoints (de Casteljau, exact halving matrices); bounds converge
   quadratically. The sampled deviations are the exact values of the cell polynomials
   at the cell corners (corner Bernstein coefficients), so they are lower bounds of the
   true maximum up to round-off.
5. Every floating-point step adds a rigorous slack (relative to the magnitudes of the
   coefficients involved, never to ``max(1, |P|)``); see :data:`KAPPA` and the theory
   section for the error model.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from .errors import DomainError, GeometryError, ParameterError
from .extraction import extraction_pairs
from .surface import TSpline
from .validation import check_tolerance

__all__ = ["DeviationBound", "deviation_bound", "restriction_matrices"]

_U = np.finfo(np.float64).eps / 2  # unit round-off
_BATCH = 4096  # cells split per round (bounds the memory of one round to ~40 MB)

#: assumed error of one 1D extraction coefficient, in units of ``eps`` times the largest
#: coefficient of that function's row on that cell, against the B-spline of the knot
#: values rounded to doubles (the surface every evaluation sees): the collocation in
#: :mod:`tsplines.extraction` measured at most 13.0 (bench/bench_deviation.py --kappa);
#: 32 leaves a margin. A 2D entry (product of two rows) then errs by ``2 KAPPA + 1``.
KAPPA = 32.0

_C3 = np.array([1.0, 3.0, 3.0, 1.0])
_C6 = np.array([1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0])


def _halving(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein subdivision matrices at 1/2 for degree ``n``: the coefficients of the
    left and right halves are ``L @ c`` and ``R @ c``. Entries are ``C(i, j) / 2^i``,
    exact in binary floating point; rows are convex weights."""
    left = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            left[i, j] = math.comb(i, j) / 2.0 ** i
    right = left[::-1, ::-1].copy()
    return left, right


_H3 = _halving(3)
_H6 = _halving(6)


def restriction_matrices(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Matrices ``R`` (n, 4, 4) with ``R @ c`` the cubic Bernstein coefficients of the
    restriction of ``sum_j c_j b_j(x)`` to ``[lo, hi]`` (reparametrised to [0, 1]).

    Row ``i`` is the blossom of ``b_j`` at ``(lo,) * (3 - i) + (hi,) * i``. All entries
    are non-negative for ``0 <= lo <= hi <= 1``, rows sum to 1, and ``lo = 0, hi = 1``
    gives the identity exactly.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    out = np.empty(lo.shape + (4, 4))
    a, b = lo, hi
    ma, mb = 1.0 - a, 1.0 - b
    # blossom of b_j at (x1, x2, x3): sum over j-subsets of prod x * prod (1 - x) (others)
    for i in range(4):
        xs = [a] * (3 - i) + [b] * i
        ms = [ma] * (3 - i) + [mb] * i
        out[..., i, 0] = ms[0] * ms[1] * ms[2]
        out[..., i, 1] = xs[0] * ms[1] * ms[2] + ms[0] * xs[1] * ms[2] + ms[0] * ms[1] * xs[2]
        out[..., i, 2] = xs[0] * xs[1] * ms[2] + xs[0] * ms[1] * xs[2] + ms[0] * xs[1] * xs[2]
        out[..., i, 3] = xs[0] * xs[1] * xs[2]
    return out


@dataclass(frozen=True)
class DeviationBound:
    """Result of :func:`deviation_bound`.

    Attributes
    ----------
    bound : float
        Guaranteed upper bound of ``max |a(s, t) - b(s, t)|`` over the domain (or the
        region): Euclidean norm of the Cartesian difference at equal parameters. ``inf``
        when a denominator could not be bounded away from 0.
    sampled : float
        The largest deviation evaluated at sample points during the computation (a lower
        bound of the true maximum, up to round-off).
    where : tuple of 2 floats
        ``(s, t)`` of ``sampled``.
    cells : int
        Number of cells of the final partition (common refinement plus splits).
    splits : int
        Number of cells split (each into four).
    worst_cell : tuple of 4 floats
        ``(s0, s1, t0, t1)`` of the cell whose bound is ``bound``.
    """

    bound: float
    sampled: float
    where: tuple[float, float]
    cells: int
    splits: int
    worst_cell: tuple[float, float, float, float]

    @property
    def ratio(self) -> float:
        """``bound / sampled`` (``inf`` when nothing was sampled above 0)."""
        return self.bound / self.sampled if self.sampled > 0 else math.inf


# ---------------------------------------------------------------- validation
def _check_pair(a, b) -> None:
    for name, x in (("a", a), ("b", b)):
        if not isinstance(x, TSpline):
            raise GeometryError(f"deviation_bound: {name} must be a TSpline, not "
                                f"{type(x).__name__}")
    if a.domain != b.domain:
        raise DomainError(f"deviation_bound: the surfaces have different domains: "
                          f"{_fmt_domain(a.domain)} and {_fmt_domain(b.domain)}")
    if a.dim != b.dim:
        raise GeometryError(f"deviation_bound: the surfaces have different dimensions: "
                            f"{a.dim} and {b.dim}")


def _fmt_domain(d) -> str:
    (s0, s1), (t0, t1) = d
    return f"[{s0}, {s1}] x [{t0}, {t1}]"


def _region(surface: TSpline, region) -> tuple[float, float, float, float]:
    (s0, s1), (t0, t1) = surface.domain
    dom = (float(s0), float(s1), float(t0), float(t1))
    if region is None:
        return dom
    try:
        box = tuple(float(x) for x in region)
    except (TypeError, ValueError):
        raise DomainError(f"deviation_bound: region must be (s0, s1, t0, t1), got "
                          f"{region!r}") from None
    if len(box) != 4 or not all(math.isfinite(x) for x in box):
        raise DomainError(f"deviation_bound: region must be 4 finite numbers "
                          f"(s0, s1, t0, t1), got {region!r}")
    r0, r1, q0, q1 = box
    if not (r0 < r1 and q0 < q1):
        raise DomainError(f"deviation_bound: region {box} is empty (need s0 < s1, t0 < t1)")
    if r0 < dom[0] or r1 > dom[1] or q0 < dom[2] or q1 > dom[3]:
        raise DomainError(f"deviation_bound: region {box} is not inside the domain "
                          f"{_fmt_domain(surface.domain)}")
    return box


def _budget(max_splits) -> int:
    if isinstance(max_splits, bool) or not isinstance(max_splits, (int, np.integer)) \
            or max_splits < 0:
        raise ParameterError(f"deviation_bound: max_splits must be a non-negative integer, "
                             f"got {max_splits!r}")
    return int(max_splits)


def _ratio(ratio) -> float:
    try:
        r = float(ratio)
    except (TypeError, ValueError):
        r = math.nan
    if not (r >= 1.0 and math.isfinite(r)):
        raise ParameterError(f"deviation_bound: ratio must be a finite number >= 1, "
                             f"got {ratio!r}")
    return r


def _tolerance(tol) -> float | None:
    return check_tolerance(tol, error=ParameterError, prefix="deviation_bound: ")


# ---------------------------------------------------------------- per-mesh data
class _MeshData:
    """Float knots of a mesh and, for whole-domain use, the separable extraction of all
    its anchors with the sparse operator that assembles the cells' coefficients. Depends
    on the mesh only, so surfaces sharing a mesh (refits) share it."""

    def __init__(self, mesh):
        self.s_f = np.array([float(x) for x in mesh.s_knots])
        self.t_f = np.array([float(x) for x in mesh.t_knots])
        self.u = np.unique(self.s_f)
        self.v = np.unique(self.t_f)
        self._whole = None

    def whole(self, mesh):
        if self._whole is None:
            si, ti = mesh.anchor_knot_indices
            self._whole = _Assembly(self, si, ti, None)
        return self._whole


_MESHES: dict[int, tuple] = {}


def _mesh_data(mesh) -> _MeshData:
    key = id(mesh)
    hit = _MESHES.get(key)
    if hit is not None and hit[0]() is mesh:
        return hit[1]
    data = _MeshData(mesh)
    _MESHES[key] = (weakref.ref(mesh, lambda _, k=key: _MESHES.pop(k, None)), data)
    return data


class _Assembly:
    """Extraction pairs of some anchors restricted to a range of own cells, and the
    sparse operator ``S`` with ``coef = S @ (rows_t x P[owner])``."""

    def __init__(self, data: _MeshData, si, ti, cells):
        nvc = len(data.v) - 1
        cell, owner, rows_s, rows_t, _ = extraction_pairs(data.u, data.v, data.s_f,
                                                          data.t_f, si, ti)
        ca, cb = cell // nvc, cell % nvc
        if cells is None:
            a0, a1, b0, b1 = 0, len(data.u) - 1, 0, nvc
        else:
            a0, a1, b0, b1 = cells
            keep = (ca >= a0) & (ca < a1) & (cb >= b0) & (cb < b1)
            ca, cb, owner = ca[keep], cb[keep], owner[keep]
            rows_s, rows_t = rows_s[keep], rows_t[keep]
        self.cells = (a0, a1, b0, b1)
        na, nb = a1 - a0, b1 - b0
        loc = (ca - a0) * nb + (cb - b0)
        n_pairs = len(loc)
        self.shape = (na, nb)
        self.owner, self.rows_t, self.loc = owner, rows_t, loc
        self.emax = np.abs(rows_s).max(axis=1) * np.abs(rows_t).max(axis=1)
        self.count = np.bincount(loc, minlength=na * nb).reshape(na, nb)
        rows = (4 * loc[:, None] + np.arange(4)[None, :]).reshape(-1)
        cols = np.repeat(np.arange(n_pairs), 4)
        self.op = sp.csr_array((rows_s.reshape(-1), (rows, cols)),
                               shape=(4 * na * nb, n_pairs))

    def coefficients(self, h: np.ndarray):
        """Own-cell coefficients (na, nb, 4, 4, D) of homogeneous points ``h`` (per
        anchor of the assembly) and the per-cell magnitudes ``sum max|row| |P|`` of the
        numerator (inf-norm) and the denominator."""
        na, nb = self.shape
        d1 = h.shape[1]
        y = self.rows_t[:, :, None] * h[self.owner][:, None, :]  # (pairs, 4q, D)
        coef = np.asarray(self.op @ y.reshape(len(y), 4 * d1)).reshape(na, nb, 4, 4, d1)
        pn = np.abs(h[:, :-1]).max(axis=1)
        mag_num = np.bincount(self.loc, weights=self.emax * pn[self.owner],
                              minlength=na * nb).reshape(na, nb)
        mag_den = np.bincount(self.loc, weights=self.emax * h[self.owner, -1],
                              minlength=na * nb).reshape(na, nb)
        return coef, mag_num, mag_den


def _cell_range(values: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    """Cells ``[k0, k1)`` of the cell boundaries ``values`` that meet ``[lo, hi]``."""
    k0 = max(int(np.searchsorted(values, lo, side="right")) - 1, 0)
    k1 = min(int(np.searchsorted(values, hi, side="left")), len(values) - 1)
    return k0, max(k1, k0 + 1)


class _Part:
    """One surface restricted to a parameter box: its own cells there, their homogeneous
    Bernstein coefficients (centred on a common point) and per-cell magnitudes for the
    round-off slack."""

    def __init__(self, surface: TSpline, box, whole: bool):
        mesh = surface.tmesh
        data = _mesh_data(mesh)
        self.u, self.v = data.u, data.v
        r0, r1, q0, q1 = box
        if whole:
            self.asm = data.whole(mesh)
            self.cp, self.w = surface.control_points, surface.weights
        else:
            # the anchors whose supports can meet the region (index box, closed)
            i0 = max(int(np.searchsorted(data.s_f, r0, side="right")) - 1, 0)
            i1 = min(int(np.searchsorted(data.s_f, r1, side="left")), mesh.M)
            j0 = max(int(np.searchsorted(data.t_f, q0, side="right")) - 1, 0)
            j1 = min(int(np.searchsorted(data.t_f, q1, side="left")), mesh.N)
            idx = mesh.anchors_overlapping((i0, i1, j0, j1))
            si, ti = mesh.knot_indices(mesh.anchor_indices[idx])
            cells = _cell_range(data.u, r0, r1) + _cell_range(data.v, q0, q1)
            self.asm = _Assembly(data, si, ti, cells)
            self.cp, self.w = surface.control_points[idx], surface.weights[idx]
        self.a0, _, self.b0, _ = self.asm.cells

    def build(self, centre: np.ndarray):
        # x - c has error <= u |x - c| (exact by Sterbenz near c): relative to the spread
        h = np.empty((len(self.cp), self.cp.shape[1] + 1))
        np.subtract(self.cp, centre, out=h[:, :-1])
        h[:, :-1] *= self.w[:, None]
        h[:, -1] = self.w
        self.coef, self.mag_num, self.mag_den = self.asm.coefficients(h)
        self.count = self.asm.count

    def locate(self, values: np.ndarray, axis: int):
        """Own cell (relative index), local coordinates of the union cells' ends and
        the own cell widths."""
        knots = self.u if axis == 0 else self.v
        first = self.a0 if axis == 0 else self.b0
        n_own = self.coef.shape[axis]
        lo_v = values[:-1]
        k = np.searchsorted(knots, lo_v, side="right") - 1
        k = np.clip(k, first, first + n_own - 1)
        left = knots[k]
        width = knots[k + 1] - left
        # consecutive union cells in one own cell share the computed end, and the own
        # cell's ends map to 0 and 1 exactly: the pieces cover the own cell exactly
        x0 = (lo_v - left) / width
        x1 = (values[1:] - left) / width
        return k - first, x0, x1, width

    def union_coefficients(self, us, vs):
        """Coefficients on the union cells, cell-last (4, 4, D, ns * nt), magnitudes,
        counts (ns * nt) and the geometry of the restriction."""
        ks, xs0, xs1, ws = self.locate(us, 0)
        kt, xt0, xt1, wt = self.locate(vs, 1)
        ident_s = (xs0 == 0.0) & (xs1 == 1.0)
        ident_t = (xt0 == 0.0) & (xt1 == 1.0)
        ns, nt = len(ks), len(kt)
        nb = self.coef.shape[1]
        d1 = self.coef.shape[4]
        x = self.coef[ks]  # (ns, nb, 4p, 4q, D)
        x = np.ascontiguousarray(x.transpose(0, 2, 1, 3, 4)).reshape(ns, 4, -1)
        if not ident_s.all():
            x = np.matmul(restriction_matrices(xs0, xs1), x)
        x = x.reshape(ns, 4, nb, 4, d1)[:, :, kt]  # (ns, 4i, nt, 4q, D)
        x = np.ascontiguousarray(x.transpose(2, 3, 0, 1, 4)).reshape(nt, 4, -1)
        if not ident_t.all():
            x = np.matmul(restriction_matrices(xt0, xt1), x)
        # (nt, 4j, ns, 4i, D) -> (4i, 4j, D, ns, nt)
        x = np.ascontiguousarray(x.reshape(nt, 4, ns, 4, d1).transpose(3, 1, 4, 2, 0))
        x = x.reshape(4, 4, d1, ns * nt)
        pick = (ks[:, None], kt[None, :])
        restricted = ((~ident_s)[:, None].astype(float) + (~ident_t)[None, :]).reshape(-1)
        return (x, self.mag_num[pick].reshape(-1), self.mag_den[pick].reshape(-1),
                self.count[pick].reshape(-1), restricted, (ws, wt, ident_s, ident_t))


def _union_values(pa: _Part, pb: _Part, lo: float, hi: float, axis: int) -> np.ndarray:
    va = pa.u if axis == 0 else pa.v
    vb = pb.u if axis == 0 else pb.v
    allv = np.concatenate([va, vb, [lo, hi]])
    allv = allv[(allv >= lo) & (allv <= hi)]
    return np.unique(allv)


# ---------------------------------------------------------------- cell algebra
_W3 = _C3[:, None] * _C3[None, :]
_W6 = _C6[:, None] * _C6[None, :]


def _product(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bernstein coefficients (7, 7, d, n) of the products of bicubics ``x`` (4, 4, d, n)
    and ``y`` (4, 4, n) (product formula per direction, cells last)."""
    xs = x * _W3[:, :, None, None]
    ys = (y * _W3[:, :, None])[:, :, None, :]
    out = np.zeros((7, 7) + x.shape[2:])
    tmp = np.empty((4, 4) + x.shape[2:])
    for i in range(4):
        for j in range(4):
            np.multiply(ys, xs[i, j], out=tmp)
            out[i:i + 4, j:j + 4] += tmp
    out /= _W6[:, :, None, None]
    return out


def _halve(c: np.ndarray, mats, axis: int) -> list[np.ndarray]:
    """Both halves of Bernstein coefficients along ``axis`` (0 or 1)."""
    n = c.shape[axis]
    if axis == 0:
        flat = c.reshape(n, -1)
        return [(m @ flat).reshape(c.shape) for m in mats]
    moved = np.moveaxis(c, 1, 0)
    flat = np.ascontiguousarray(moved).reshape(n, -1)
    return [np.moveaxis((m @ flat).reshape(moved.shape), 0, 1) for m in mats]


class _Cells:
    """A batch of cells, cells last: numerator coefficients ``c`` (7, 7, d, n) of
    ``A w_b - B w_a``, denominators ``wa``, ``wb`` (4, 4, n), absolute error bounds
    ``ec``, ``ea``, ``eb`` (n,) of those coefficients, an extra slack ``shift`` (n,) in
    Cartesian units, and the boxes (n, 4)."""

    def __init__(self, c, wa, wb, ec, ea, eb, shift, box):
        self.c, self.wa, self.wb = c, wa, wb
        self.ec, self.ea, self.eb = ec, ea, eb
        self.shift, self.box = shift, box

    def __len__(self) -> int:
        return len(self.box)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per cell: the guaranteed bound and the part of it that is round-off slack."""
        d = self.c.shape[2]
        top = np.sqrt(np.square(self.c).sum(axis=2).max(axis=(0, 1)))
        top *= 1 + 4 * d * _U  # the norm's own rounding
        amin = self.wa.min(axis=(0, 1)) - self.ea
        bmin = self.wb.min(axis=(0, 1)) - self.eb
        ok = (amin > 0) & (bmin > 0)
        den = np.where(ok, amin * bmin * (1 - 4 * _U), 1.0)
        slack_num = math.sqrt(d) * self.ec
        bound = np.where(ok, (top + slack_num) / den * (1 + 4 * _U) + self.shift, np.inf)
        slack = np.where(ok, slack_num / den + self.shift, np.inf)
        return bound, slack

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Deviations at the four corners (exact values of the cell polynomials there):
        per cell the largest and the index 0..3 of its corner (bit 0: s end, bit 1: t)."""
        vals = np.empty((4, len(self)))
        for k, (i, j) in enumerate(((0, 0), (6, 0), (0, 6), (6, 6))):
            num = np.sqrt(np.square(self.c[i, j]).sum(axis=0))
            vals[k] = num / (self.wa[i // 2, j // 2] * self.wb[i // 2, j // 2])
        k = vals.argmax(axis=0)
        return vals[k, np.arange(len(k))], k

    def corner(self, n: int, k: int) -> tuple[float, float]:
        s0, s1, t0, t1 = self.box[n]
        return (float(s1 if k & 1 else s0), float(t1 if k & 2 else t0))

    def split(self) -> "_Cells":
        """Every cell into four: children ``n + q N`` of cell ``n`` for the quarters
        ``q`` = (s low, t low), (s low, t high), (s high, t low), (s high, t high)."""
        cmax = np.abs(self.c).max(axis=(0, 1, 2))
        amax = np.abs(self.wa).max(axis=(0, 1))
        bmax = np.abs(self.wb).max(axis=(0, 1))
        cs = [q for half in _halve(self.c, _H6, 0) for q in _halve(half, _H6, 1)]
        was = [q for half in _halve(self.wa, _H3, 0) for q in _halve(half, _H3, 1)]
        wbs = [q for half in _halve(self.wb, _H3, 0) for q in _halve(half, _H3, 1)]
        c = np.concatenate(cs, axis=-1)
        wa = np.concatenate(was, axis=-1)
        wb = np.concatenate(wbs, axis=-1)
        # exact convex weights: each output rounds a sum of <= 7 (4) products per
        # direction, error <= 7u (4u) times the largest input, twice
        ec = np.tile(self.ec + 16 * _U * (cmax + self.ec), 4)
        ea = np.tile(self.ea + 10 * _U * (amax + self.ea), 4)
        eb = np.tile(self.eb + 10 * _U * (bmax + self.eb), 4)
        s0, s1, t0, t1 = self.box.T
        sm, tm = 0.5 * (s0 + s1), 0.5 * (t0 + t1)
        boxes = np.concatenate([np.stack(q, 1) for q in ((s0, sm, t0, tm), (s0, sm, tm, t1),
                                                         (sm, s1, t0, tm), (sm, s1, tm, t1))])
        return _Cells(c, wa, wb, ec, ea, eb, np.tile(self.shift, 4), boxes)

    @staticmethod
    def join(x: "_Cells", y: "_Cells") -> "_Cells":
        """The cells of ``x`` and then those of ``y``."""
        if not len(x):
            return y
        return _Cells(np.concatenate([x.c, y.c], axis=-1),
                      np.concatenate([x.wa, y.wa], axis=-1),
                      np.concatenate([x.wb, y.wb], axis=-1),
                      np.concatenate([x.ec, y.ec]), np.concatenate([x.ea, y.ea]),
                      np.concatenate([x.eb, y.eb]), np.concatenate([x.shift, y.shift]),
                      np.concatenate([x.box, y.box]))

    def take(self, keep: np.ndarray) -> "_Cells":
        return _Cells(self.c[..., keep], self.wa[..., keep], self.wb[..., keep],
                      self.ec[keep], self.ea[keep], self.eb[keep], self.shift[keep],
                      self.box[keep])


def _initial_cells(a: TSpline, b: TSpline, box, whole: bool) -> _Cells:
    pa, pb = _Part(a, box, whole), _Part(b, box, whole)
    both = np.concatenate([pa.cp, pb.cp])
    centre = 0.5 * (both.min(axis=0) + both.max(axis=0))
    pa.build(centre)
    pb.build(centre)
    r0, r1, q0, q1 = box
    us = _union_values(pa, pb, r0, r1, 0)
    vs = _union_values(pa, pb, q0, q1, 1)

    def side(part):
        x, mag_n, mag_d, m, restricted, geo = part.union_coefficients(us, vs)
        # own coefficients: (2 KAPPA + 1) eps per extraction entry, 2u for centring and
        # weighting the points, (m + 2) u for a sum of m terms; a restriction (where not
        # the identity) 16 u per direction (entries of R carry <= 6u, the 4-term
        # products 4u more), all times the magnitude
        rel = (2 * KAPPA + 1) * 2 * _U + (m + 4) * _U + 16 * _U * restricted
        return x[:, :, :-1], x[:, :, -1], rel * mag_n, rel * mag_d, geo + (mag_n, mag_d)

    A, wa, eA, ewa, geo_a = side(pa)
    B, wb, eB, ewb, geo_b = side(pb)
    c = _product(A, wb)
    c -= _product(B, wa)
    # true coefficients are within e of the computed ones; the product's own rounding:
    # each output is a convex combination of <= 16 products scaled by small integers
    xa = np.abs(A).max(axis=(0, 1, 2)) + eA
    xb = np.abs(B).max(axis=(0, 1, 2)) + eB
    ya = np.abs(wa).max(axis=(0, 1)) + ewa
    yb = np.abs(wb).max(axis=(0, 1)) + ewb
    ec = eA * yb + xa * ewb + eB * ya + xb * ewa + 48 * _U * (xa * yb + xb * ya)
    # union cells are parametrised through a's local coordinates (they tile a's own
    # cells exactly); b's computed local ends differ from the true ones by
    # <= 2u (1 + h_a / h_b) of b's own cell per restricted direction: times the
    # Lipschitz bound of B / w_b in b's own local units,
    # (6 max|B_own| + |B / w_b| 6 max|w_b,own|) / min w_b
    wsa, wta, _, _, _, _ = geo_a
    wsb, wtb, isb, itb, mag_nb, mag_db = geo_b
    bmin = np.maximum(wb.min(axis=(0, 1)) - ewb, 0.0)
    gap = ((2 * _U * (1 + wsa / wsb) * (~isb))[:, None]
           + (2 * _U * (1 + wta / wtb) * (~itb))[None, :]).reshape(-1)
    safe = np.where(bmin > 0, bmin, 1.0)
    own_n, own_d = mag_nb * (1 + 1e-10), mag_db * (1 + 1e-10)  # with their own errors
    lip = np.where(bmin > 0, 6 * (own_n + xb / safe * own_d) / safe, np.inf)
    with np.errstate(invalid="ignore"):
        shift = np.where(gap > 0, lip * gap, 0.0)
    n = len(shift)
    box_cells = np.stack(np.broadcast_arrays(us[:-1, None], us[1:, None],
                                             vs[None, :-1], vs[None, 1:]), -1).reshape(n, 4)
    return _Cells(c, wa, wb, ec, ewa, ewb, shift, box_cells)


# ---------------------------------------------------------------- the bound
def deviation_bound(a: TSpline, b: TSpline, *, max_splits: int = 20000,
                    region: Sequence[float] | None = None,
                    ratio: float = 1.25, tol: float | None = None) -> DeviationBound:
    """Guaranteed upper bound of ``max |a(s, t) - b(s, t)|`` over the domain.

    Parameters
    ----------
    a, b : TSpline
        Surfaces on the same domain and of the same dimension; their T-meshes and knot
        vectors may differ (the bound works on the common refinement of both knot grids).
        Rational surfaces are allowed (positive weights).
    max_splits : int
        Budget of cell splits (each cuts a cell into four at its midpoint) spent on the
        cells whose bound exceeds ``ratio`` times the largest sampled deviation.
    region : (s0, s1, t0, t1), optional
        Restrict to this parameter box (inside the domain). Only the anchors whose
        supports can meet the box are used, so a small box of a big surface is cheap.
    ratio : float
        Splitting stops when every cell's bound is at most ``ratio * sampled`` (or within
        four times its own round-off slack, or the budget is spent).
    tol : float, optional
        Only settle whether the deviation is within ``tol``: cells whose bound is at
        most ``tol`` are not split, and splitting stops once a sampled deviation exceeds
        ``tol``. The bound is still guaranteed, but need not be tight then.

    Returns
    -------
    DeviationBound
        ``bound`` (guaranteed), ``sampled`` (largest deviation evaluated, a lower bound),
        ``where``, ``cells``, ``splits``, ``worst_cell``.

    Raises
    ------
    DomainError
        Different domains, or a region that is malformed or not inside the domain.
    GeometryError
        Not two TSplines, or different dimensions.
    ParameterError
        ``max_splits`` negative or not an integer, ``ratio`` below 1, ``tol`` negative.

    Notes
    -----
    docs/theory.md, section "Guaranteed deviation bound": the bound is the convex-hull
    bound of the Bernstein coefficients of ``(A w_b - B w_a) / (w_a w_b)`` on every cell,
    plus a rigorous slack for floating-point round-off (relative to the magnitudes of the
    coefficients). Translating both surfaces by the same vector leaves it unchanged up to
    that slack; scaling both scales it.

    Examples
    --------
    >>> import tsplines
    >>> from tsplines.testing import random_bspline
    >>> s = random_bspline(6, 6, seed=1)
    >>> r = tsplines.deviation_bound(s, tsplines.insert(s, 0.3, 0.25).surface)
    >>> r.bound < 1e-11
    True
    """
    _check_pair(a, b)
    budget = _budget(max_splits)
    target = _ratio(ratio)
    settle = _tolerance(tol)
    box = _region(a, region)
    cells = _initial_cells(a, b, box, region is None)
    done_bound, done_cell = -1.0, (math.nan,) * 4
    sampled, where = 0.0, (float(box[0]), float(box[2]))
    splits = n_done = 0
    while True:
        bound, slack = cells.bounds()
        smax, corner = cells.samples()
        k = int(np.argmax(smax))
        if smax[k] > sampled:
            sampled, where = float(smax[k]), cells.corner(k, int(corner[k]))
        # cells with an infinite bound split too (a denominator near 0 may resolve)
        need = ((bound > target * sampled) & (bound > 4 * slack)) | ~np.isfinite(bound)
        if settle is not None:
            need &= bound > settle
        left = budget - splits
        if left <= 0 or not need.any() or (settle is not None and sampled > settle):
            break
        idx = np.flatnonzero(need)
        take = min(left, _BATCH)
        if len(idx) > take:  # the worst first; the others wait, unsplit
            idx = idx[np.argsort(-bound[idx], kind="stable")[:take]]
        finished = ~need
        if finished.any():
            k = int(np.argmax(np.where(finished, bound, -1.0)))
            if bound[k] > done_bound:
                done_bound, done_cell = float(bound[k]), tuple(float(x) for x in cells.box[k])
            n_done += int(finished.sum())
        waiting = need.copy()
        waiting[idx] = False
        splits += len(idx)
        cells = _Cells.join(cells.take(waiting), cells.take(idx).split())
    k = int(np.argmax(bound))
    if bound[k] > done_bound:
        done_bound, done_cell = float(bound[k]), tuple(float(x) for x in cells.box[k])
    return DeviationBound(bound=max(done_bound, 0.0), sampled=sampled, where=where,
                          cells=n_done + len(cells), splits=splits, worst_cell=done_cell)
