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
from dataclasses import dataclass

import numpy as np

from .errors import DomainError, GeometryError, ParameterError
from .extraction import build_extraction
from .surface import TSpline

__all__ = ["DeviationBound", "deviation_bound", "restriction_matrices"]

_U = np.finfo(np.float64).eps / 2  # unit round-off

#: assumed error of one 1D extraction coefficient, in units of ``eps`` times the largest
#: coefficient of that function's row on that cell, against the B-spline of the knot
#: values rounded to doubles (the surface every evaluation sees): the collocation in
#: :mod:`tsplines.extraction` measured at most 12.1 (bench/bench_deviation.py --kappa);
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


# ---------------------------------------------------------------- per-surface data
class _Part:
    """One surface restricted to a parameter box: its own cells there, their homogeneous
    Bernstein coefficients (centred on ``centre``) and per-cell magnitudes for the
    round-off slack."""

    def __init__(self, surface: TSpline, box):
        mesh = surface.tmesh
        s_f = np.array([float(x) for x in mesh.s_knots])
        t_f = np.array([float(x) for x in mesh.t_knots])
        r0, r1, q0, q1 = box
        (d0, d1), (e0, e1) = surface.domain
        whole = (r0, r1, q0, q1) == (float(d0), float(d1), float(e0), float(e1))
        if whole:
            idx = None
            si, ti = mesh.anchor_knot_indices
        else:
            # index box of the anchors whose supports can meet the region
            i0 = max(int(np.searchsorted(s_f, r0, side="right")) - 1, 0)
            i1 = min(int(np.searchsorted(s_f, r1, side="left")), mesh.M)
            j0 = max(int(np.searchsorted(t_f, q0, side="right")) - 1, 0)
            j1 = min(int(np.searchsorted(t_f, q1, side="left")), mesh.N)
            idx = mesh.anchors_overlapping((i0, i1, j0, j1))
            si, ti = mesh.knot_indices(mesh.anchors[idx])
        self.idx = idx
        self.si, self.ti = si, ti
        self.mesh = mesh
        cp = surface.control_points if idx is None else surface.control_points[idx]
        w = surface.weights if idx is None else surface.weights[idx]
        self.cp, self.w = cp, w

    def build(self, centre: np.ndarray, box):
        mesh = self.mesh
        ext = build_extraction(mesh.s_knots, mesh.t_knots, self.si, self.ti)
        self.u, self.v = ext.u, ext.v
        nvc = len(ext.v) - 1
        # x - c has error <= u |x - c| (exact by Sterbenz near c): relative to the spread
        h = np.empty((len(self.cp), self.cp.shape[1] + 1))
        np.subtract(self.cp, centre, out=h[:, :-1])
        h[:, :-1] *= self.w[:, None]
        h[:, -1] = self.w
        r0, r1, q0, q1 = box
        a0 = max(int(np.searchsorted(ext.u, r0, side="right")) - 1, 0)
        a1 = min(int(np.searchsorted(ext.u, r1, side="left")), len(ext.u) - 1)
        b0 = max(int(np.searchsorted(ext.v, q0, side="right")) - 1, 0)
        b1 = min(int(np.searchsorted(ext.v, q1, side="left")), len(ext.v) - 1)
        self.a0, self.b0 = a0, b0
        na, nb = a1 - a0, b1 - b0
        cells = (np.arange(a0, a1)[:, None] * nvc + np.arange(b0, b1)[None, :]).reshape(-1)
        if na * nb * 16 == ext.matrix.shape[0]:
            mat = ext.matrix
        else:
            rows = (cells[:, None] * 16 + np.arange(16)[None, :]).reshape(-1)
            mat = ext.matrix[rows]
        d1 = h.shape[1]
        # coef[a, b, p, q, comp] on own cells (a, b) relative to (a0, b0)
        self.coef = np.asarray(mat @ h).reshape(na, nb, 4, 4, d1)
        # per own cell: sum_k max|row_k| |P_k| (numerator: inf-norm over components,
        # denominator: w_k) and the number of functions, from the separable pairs
        cell, owner, rows_s, rows_t = ext.pairs
        emax = np.abs(rows_s).max(axis=1) * np.abs(rows_t).max(axis=1)
        local = np.full(len(ext.u) * nvc + 1, -1, dtype=np.int64)
        local[cells] = np.arange(len(cells))
        pos = local[cell]
        keep = pos >= 0
        pos, owner, emax = pos[keep], owner[keep], emax[keep]
        n = len(cells)
        pn = np.abs(h[:, :-1]).max(axis=1)
        self.mag_num = np.bincount(pos, weights=emax * pn[owner], minlength=n).reshape(na, nb)
        self.mag_den = np.bincount(pos, weights=emax * h[owner, -1], minlength=n).reshape(na, nb)
        self.count = np.bincount(pos, minlength=n).reshape(na, nb)

    def locate(self, values: np.ndarray, axis: int):
        """Own cell (relative index) and local coordinates of the union cells' ends."""
        knots = self.u if axis == 0 else self.v
        first = self.a0 if axis == 0 else self.b0
        n_own = self.coef.shape[axis]
        lo_v = values[:-1]
        k = np.searchsorted(knots, lo_v, side="right") - 1
        k = np.clip(k, first, first + n_own - 1)
        left = knots[k]
        width = knots[k + 1] - left
        # consecutive union cells in one own cell share the computed end: exact coverage
        x0 = (lo_v - left) / width
        x1 = (values[1:] - left) / width
        x0 = np.where(lo_v == left, 0.0, x0)
        x1 = np.where(values[1:] == knots[k + 1], 1.0, x1)
        return k - first, x0, x1, width


def _union_values(pa: _Part, pb: _Part, lo: float, hi: float, axis: int) -> np.ndarray:
    va = pa.u if axis == 0 else pa.v
    vb = pb.u if axis == 0 else pb.v
    allv = np.concatenate([va, vb, [lo, hi]])
    allv = allv[(allv >= lo) & (allv <= hi)]
    return np.unique(allv)


# ---------------------------------------------------------------- cell algebra
def _restrict(coef, k_s, rs, k_t, rt, ident_s, ident_t):
    """Coefficients of every union cell (ns, nt, 4, 4, d) from own cells."""
    c = coef[k_s[:, None], k_t[None, :]]  # (ns, nt, 4, 4, d)
    if not ident_s.all():
        c = np.einsum("sip,stpqd->stiqd", rs, c)
    if not ident_t.all():
        c = np.einsum("tjq,stiqd->stijd", rt, c)
    return c


def _product(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bernstein coefficients (n, 7, 7, d) of the product of bicubics ``x`` (n, 4, 4, d)
    and ``y`` (n, 4, 4) (product formula per direction)."""
    xs = x * (_C3[:, None, None] * _C3[None, :, None])
    ys = y * (_C3[:, None] * _C3[None, :])
    out = np.zeros((x.shape[0], 7, 7, x.shape[3]))
    for i in range(4):
        for j in range(4):
            out[:, i:i + 4, j:j + 4, :] += xs[:, i, j, None, None, :] * ys[:, :, :, None]
    out /= (_C6[:, None] * _C6[None, :])[None, :, :, None]
    return out


class _Cells:
    """A batch of cells: numerator coefficients ``c`` (n, 7, 7, d) of
    ``A w_b - B w_a``, denominators ``wa``, ``wb`` (n, 4, 4), absolute error bounds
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
        d = self.c.shape[3]
        top = np.sqrt(np.einsum("nijd,nijd->nij", self.c, self.c).max(axis=(1, 2)))
        top *= 1 + 4 * d * _U  # the norm's own rounding
        amin = self.wa.min(axis=(1, 2)) - self.ea
        bmin = self.wb.min(axis=(1, 2)) - self.eb
        den = amin * bmin * (1 - 4 * _U)
        slack_num = math.sqrt(d) * self.ec
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where((amin > 0) & (bmin > 0), (top + slack_num) / den, np.inf)
            slack = np.where((amin > 0) & (bmin > 0), slack_num / den, np.inf)
        bound = bound * (1 + 4 * _U) + self.shift
        return bound, slack + self.shift

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Deviations at the four corners (exact values of the cell polynomials there):
        per cell the largest and the index 0..3 of its corner (s0t0, s1t0, s0t1, s1t1)."""
        vals = []
        for i, j in ((0, 0), (6, 0), (0, 6), (6, 6)):
            num = np.sqrt(np.einsum("nd,nd->n", self.c[:, i, j], self.c[:, i, j]))
            vals.append(num / (self.wa[:, i // 2, j // 2] * self.wb[:, i // 2, j // 2]))
        vals = np.stack(vals, axis=1)
        k = vals.argmax(axis=1)
        return vals[np.arange(len(k)), k], k

    def corner(self, n: int, k: int) -> tuple[float, float]:
        s0, s1, t0, t1 = self.box[n]
        return (float(s1 if k & 1 else s0), float(t1 if k & 2 else t0))

    def split(self) -> "_Cells":
        """Every cell into four (children of cell n at 4n .. 4n + 3: s-half, then t-half)."""
        n = len(self)
        l6, r6 = _H6
        l3, r3 = _H3
        cmax = np.abs(self.c).max(axis=(1, 2, 3))
        amax = np.abs(self.wa).max(axis=(1, 2))
        bmax = np.abs(self.wb).max(axis=(1, 2))
        cs = [np.einsum("ip,npqd,jq->nijd", hs, self.c, ht)
              for hs in (l6, r6) for ht in (l6, r6)]
        was = [np.einsum("ip,npq,jq->nij", hs, self.wa, ht)
               for hs in (l3, r3) for ht in (l3, r3)]
        wbs = [np.einsum("ip,npq,jq->nij", hs, self.wb, ht)
               for hs in (l3, r3) for ht in (l3, r3)]
        c = np.stack(cs, axis=1).reshape((4 * n,) + self.c.shape[1:])
        wa = np.stack(was, axis=1).reshape(4 * n, 4, 4)
        wb = np.stack(wbs, axis=1).reshape(4 * n, 4, 4)
        # exact convex weights: each output rounds a sum of <= 7 (4) products per
        # direction, error <= 7u (4u) times the largest input, twice
        ec = np.repeat(self.ec + 16 * _U * (cmax + self.ec), 4)
        ea = np.repeat(self.ea + 10 * _U * (amax + self.ea), 4)
        eb = np.repeat(self.eb + 10 * _U * (bmax + self.eb), 4)
        s0, s1, t0, t1 = self.box.T
        sm, tm = 0.5 * (s0 + s1), 0.5 * (t0 + t1)
        boxes = np.stack([np.stack([s0, sm, t0, tm], 1), np.stack([s0, sm, tm, t1], 1),
                          np.stack([sm, s1, t0, tm], 1), np.stack([sm, s1, tm, t1], 1)], 1)
        return _Cells(c, wa, wb, ec, ea, eb, np.repeat(self.shift, 4), boxes.reshape(-1, 4))

    def take(self, keep: np.ndarray) -> "_Cells":
        return _Cells(self.c[keep], self.wa[keep], self.wb[keep], self.ec[keep],
                      self.ea[keep], self.eb[keep], self.shift[keep], self.box[keep])


def _initial_cells(a: TSpline, b: TSpline, box) -> _Cells:
    pa, pb = _Part(a, box), _Part(b, box)
    both = np.concatenate([pa.cp, pb.cp])
    if len(both):
        centre = 0.5 * (both.min(axis=0) + both.max(axis=0))
    else:
        centre = np.zeros(a.dim)
    pa.build(centre, box)
    pb.build(centre, box)
    r0, r1, q0, q1 = box
    us = _union_values(pa, pb, r0, r1, 0)
    vs = _union_values(pa, pb, q0, q1, 1)
    ns, nt = len(us) - 1, len(vs) - 1

    def side(part):
        ks, xs0, xs1, ws = part.locate(us, 0)
        kt, xt0, xt1, wt = part.locate(vs, 1)
        ident_s = (xs0 == 0.0) & (xs1 == 1.0)
        ident_t = (xt0 == 0.0) & (xt1 == 1.0)
        c = _restrict(part.coef, ks, restriction_matrices(xs0, xs1), kt,
                      restriction_matrices(xt0, xt1), ident_s, ident_t)
        mag_n = part.mag_num[ks[:, None], kt[None, :]]
        mag_d = part.mag_den[ks[:, None], kt[None, :]]
        m = part.count[ks[:, None], kt[None, :]]
        # own coefficients: (2 KAPPA + 1) eps per extraction entry, (m + 2) u for a sum
        # of m terms;
        # restriction (where not the identity): entries of R carry <= 8u, the 4-term
        # products 4u more; 16 u per direction times the magnitude
        rel = ((2 * KAPPA + 1) * 2 * _U + (m + 2) * _U
               + 16 * _U * ((~ident_s)[:, None].astype(float) + (~ident_t)[None, :]))
        return (c[..., :-1], c[..., -1], rel * mag_n, rel * mag_d, mag_n, mag_d,
                (ws, wt, ident_s, ident_t))

    A, wa, eA, ewa, mA, mwa, geo_a = side(pa)
    B, wb, eB, ewb, mB, mwb, geo_b = side(pb)
    n = ns * nt
    A = A.reshape(n, 4, 4, -1)
    B = B.reshape(n, 4, 4, -1)
    wa, wb = wa.reshape(n, 4, 4), wb.reshape(n, 4, 4)
    eA, ewa, eB, ewb = (x.reshape(n) for x in (eA, ewa, eB, ewb))
    c = _product(A, wb)
    c -= _product(B, wa)
    # propagated coefficient errors and the product's own rounding (each output is a
    # convex combination of <= 16 products, scaled by exact small integers)
    # true coefficients are within e of the computed ones
    xa = np.abs(A).max(axis=(1, 2, 3)) + eA
    xb = np.abs(B).max(axis=(1, 2, 3)) + eB
    ya = np.abs(wa).max(axis=(1, 2)) + ewa
    yb = np.abs(wb).max(axis=(1, 2)) + ewb
    ec = eA * yb + xa * ewb + eB * ya + xb * ewa + 48 * _U * (xa * yb + xb * ya)
    # the union cell is parametrised through a's coordinates; b's local ends differ by
    # <= 2u (1 + h_a / h_b) in b's local units per direction where b is restricted:
    # times b's Lipschitz bound 6 (|B| + |B| |w_b|max / w_b,min) / w_b,min
    wsa, wta, _, _ = geo_a
    wsb, wtb, isb, itb = geo_b
    bmin = np.maximum(wb.min(axis=(1, 2)) - ewb, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lip = np.where(bmin > 0, 6 * (xb + xb * yb / bmin) / bmin, np.inf)
        gap = (2 * _U * (1 + wsa / wsb) * (~isb))[:, None] \
            + (2 * _U * (1 + wta / wtb) * (~itb))[None, :]
        shift = np.where(gap.reshape(n) > 0, lip * gap.reshape(n), 0.0)
    box_cells = np.stack(np.broadcast_arrays(us[:-1, None], us[1:, None],
                                             vs[None, :-1], vs[None, 1:]), -1).reshape(n, 4)
    return _Cells(c, wa, wb, ec, ewa, ewb, shift, box_cells)


# ---------------------------------------------------------------- the bound
def deviation_bound(a: TSpline, b: TSpline, *, max_splits: int = 20000, region=None,
                    ratio: float = 1.25) -> DeviationBound:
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
        a small multiple of its own round-off slack, or the budget is spent).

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
        ``max_splits`` negative or not an integer, ``ratio`` below 1.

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
    >>> r.bound < 1e-12
    True
    """
    _check_pair(a, b)
    budget = _budget(max_splits)
    target = _ratio(ratio)
    box = _region(a, region)
    cells = _initial_cells(a, b, box)
    done_bound, done_cell = -1.0, (math.nan,) * 4
    sampled, where = 0.0, (float(box[0]), float(box[2]))
    splits = 0
    n_done = 0
    while True:
        bound, slack = cells.bounds()
        smax, corner = cells.samples()
        if len(smax):
            k = int(np.argmax(smax))
            if smax[k] > sampled:
                sampled, where = float(smax[k]), cells.corner(k, int(corner[k]))
        need = (bound > target * sampled) & (bound > 4 * slack) & np.isfinite(bound)
        # cells with an infinite bound split too (a denominator near 0 may resolve)
        need |= ~np.isfinite(bound)
        left = budget - splits
        if left <= 0 or not need.any():
            break
        idx = np.flatnonzero(need)
        if len(idx) > left:
            idx = idx[np.argsort(-bound[idx], kind="stable")[:left]]
            need = np.zeros(len(cells), dtype=bool)
            need[idx] = True
        finished = ~need
        if finished.any():
            k = int(np.argmax(np.where(finished, bound, -1.0)))
            if bound[k] > done_bound:
                done_bound, done_cell = float(bound[k]), tuple(float(x) for x in cells.box[k])
            n_done += int(finished.sum())
        splits += int(need.sum())
        cells = cells.take(need).split()
    if len(cells):
        k = int(np.argmax(bound))
        if bound[k] > done_bound:
            done_bound, done_cell = float(bound[k]), tuple(float(x) for x in cells.box[k])
    return DeviationBound(bound=max(done_bound, 0.0), sampled=sampled, where=where,
                          cells=n_done + len(cells), splits=splits, worst_cell=done_cell)
