"""Top-down adaptive T-spline fitting (``docs/theory.md``, section 14).

:func:`interpolate_grid` builds the reference of a height grid: the interpolating bicubic
B-spline (not-a-knot knots, as scipy's ``make_interp_spline``), with ``x`` and ``y``
exactly linear in the parameters (``s = x``, ``t = y``; the Greville abscissae as their
control values).

:func:`fit` approximates a polynomial reference T-spline within ``tol``:

* the fitted mesh lives in the reference's index space (its global knot vectors), so both
  surfaces are polynomials on the same Bézier cells and every knot of the result is a
  knot of the reference;
* it starts from the frame alone (one Bézier patch, 16 control points) and bisects the
  faces that hold a cell whose error exceeds ``tol`` (at the middle index line of the
  face, across its longer side); T-junction extensions that meet are turned into edges
  until the mesh is analysis-suitable (linearly independent, partition of unity);
* the control points minimise the Bézier coefficients of the difference (one linear
  least-squares problem per round, sparse normal equations), reweighted by Lawson's rule
  so that the largest coefficient, not their sum of squares, is what is reduced; the
  normal equations are assembled on coarse cells (:class:`_System`), the reported bound
  comes from the full extraction;
* once within ``tol``, a coarsening pass takes splits away again while the fit stays
  within ``tol`` (:func:`_coarsen`);
* the bound is the convex hull bound: on a cell the difference is a polynomial whose
  values lie in the convex hull of its Bernstein coefficients, so the largest
  coefficient norm bounds the full 3D distance at equal parameters (plus a round-off
  allowance).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import FitError, GeometryError, InternalError, KnotError, ParameterError
from .deviation import deviation_bound, restriction_matrices
from .extraction import build_extraction
from .hints import ArrayLike
from .surface import TSpline
from .tmesh import TMesh
from .validation import check_tolerance

_EPS = np.finfo(float).eps
_CERTIFY = 1.3  # cell bounds up to this factor above tol are checked with deviation_bound
#: a round splits at least this share of the control points beyond the first
#: _MIN_STEP_FROM: on a rough surface near the goal 7% of the bad faces is a few dozen
#: splits of thousands of points (terrain 100 x 100: 30 rounds, 40 s CPU); below, every
#: split counts (applied from 0, peaks 60 x 60 at 1e-3 took 423 points instead of 385)
_MIN_STEP, _MIN_STEP_FROM = 0.01, 1000
#: the coarsening pass (one Lawson fit per split tried) runs on fits up to this many
#: control points (bench/bench_fit_options.py: peaks 100 x 100 at 1e-3 452 -> 425 points,
#: 3.3 -> 8.2 s CPU; terrain 30 x 30 at 1e-2 889 -> 866, 2.5 -> 23.5 s); beyond,
#: thousands of splits would cost minutes
_COARSEN_MAX = 2000


# ------------------------------------------------------------------ the reference
def _grid_axis(values, name: str) -> np.ndarray:
    try:
        a = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError(f"{name} must be a 1D array of numbers") from None
    if a.ndim != 1 or len(a) < 4:
        raise GeometryError(f"{name} must be 1D with at least 4 values, got shape {a.shape}")
    if not np.isfinite(a).all():
        k = int(np.flatnonzero(~np.isfinite(a))[0])
        raise KnotError(f"{name}[{k}] = {a[k]} is not finite")
    bad = np.flatnonzero(np.diff(a) <= 0)
    if len(bad):
        k = int(bad[0])
        raise KnotError(f"{name} must be strictly increasing: {name}[{k}] = {a[k]} >= "
                        f"{name}[{k + 1}] = {a[k + 1]}")
    return a


def _grid(x, y, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y = _grid_axis(x, "x"), _grid_axis(y, "y")
    try:
        z = np.array(z, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError("z must be a 2D array of numbers") from None
    if z.shape != (len(x), len(y)):
        raise GeometryError(f"z must have shape (len(x), len(y)) = {(len(x), len(y))}, "
                            f"got {z.shape}")
    if not np.isfinite(z).all():
        i, j = (int(v) for v in np.argwhere(~np.isfinite(z))[0])
        raise GeometryError(f"z[{i}, {j}] = {z[i, j]} is not finite")
    return x, y, z


def interpolate_grid(x: ArrayLike, y: ArrayLike, z: ArrayLike) -> TSpline:
    """The interpolating bicubic B-spline of a height grid, as a T-spline.

    Parameters
    ----------
    x, y : array_like, shape (n_x,), (n_y,)
        Strictly increasing grid coordinates, at least 4 each.
    z : array_like, shape (n_x, n_y)
        Heights, ``z[i, j]`` at ``(x[i], y[j])``.

    Returns
    -------
    TSpline
        3D surface with parameters ``(s, t) = (x, y)``: ``P(x[i], y[j]) = (x[i], y[j],
        z[i, j])``; not-a-knot end conditions (the knots of scipy's
        ``make_interp_spline(..., k=3)``), ``n_x * n_y`` control points.

    Raises :class:`KnotError` for coordinates that are not strictly increasing or not
    finite, :class:`GeometryError` for wrong shapes or non-finite heights.
    """
    from scipy.interpolate import make_interp_spline
    x, y, z = _grid(x, y, z)
    sx = make_interp_spline(x, z, k=3, axis=0)
    sy = make_interp_spline(y, sx.c, k=3, axis=1)
    tx, ty = sx.t, sy.t
    gx = (tx[1:-3] + tx[2:-2] + tx[3:-1]) / 3  # Greville abscissae: s = sum g_i N_i(s)
    gy = (ty[1:-3] + ty[2:-2] + ty[3:-1]) / 3
    cp = np.empty((len(x), len(y), 3))
    cp[:, :, 0] = gx[:, None]
    cp[:, :, 1] = gy[None, :]
    cp[:, :, 2] = sy.c.T  # BSpline keeps the interpolation axis first in c
    return TSpline.from_bspline(tx, ty, cp)


# ------------------------------------------------------------------ results
class FitRound(NamedTuple):
    """One refinement round of :func:`fit` (also what a ``progress`` callback receives)."""

    round: int
    control_points: int
    bad_cells: int
    bound: float
    seconds: float


@dataclass(frozen=True)
class Fit:
    """Result of :func:`fit`.

    Attributes
    ----------
    surface : TSpline
        The fitted surface (in the reference's parameters; empty index lines dropped).
    reference : TSpline
        What was fitted: the interpolating spline of the grid, or the given surface.
    bound : float
        Guaranteed maximum distance ``|surface(s, t) - reference(s, t)|`` over the domain.
    max_deviation : float
        The same distance measured at dense parameters (``<= bound``).
    tol : float
    rounds : tuple of FitRound
    """

    surface: TSpline
    reference: TSpline
    bound: float
    max_deviation: float
    tol: float
    rounds: tuple[FitRound, ...]
    #: the result before its empty index lines are dropped: in the reference's index space
    full_surface: TSpline = field(default=None, repr=False, compare=False)

    @property
    def within_tol(self) -> bool:
        return self.bound <= self.tol

    @property
    def control_points(self) -> int:
        return len(self.surface)


# ------------------------------------------------------------------ the bound
class _Cells:
    """The reference's Bézier cells: coefficients (centred) and the cell -> index map."""

    def __init__(self, reference: TSpline):
        mesh = reference.tmesh
        ext = build_extraction(mesh.s_knots, mesh.t_knots, *mesh.anchor_knot_indices)
        h = ext.matrix @ reference.homogeneous_control_points
        w = h[:, -1]
        if np.abs(w - 1).max() > 1e-12:  # weights 1 up to round-off are polynomial
            raise FitError("fit needs a polynomial reference (unit weights and partition of "
                           f"unity); the weights' Bézier coefficients deviate from 1 by up to "
                           f"{float(np.abs(w - 1).max()):.3g}")
        cp = reference.control_points
        self.offset = 0.5 * (cp.min(axis=0) + cp.max(axis=0))  # fit centred: translation-safe
        self.target = h[:, :-1] - self.offset
        self.u, self.v = ext.u, ext.v
        s_f = np.array([float(k) for k in mesh.s_knots])
        t_f = np.array([float(k) for k in mesh.t_knots])
        # cell a spans index unit [ci[a], ci[a] + 1] (the last index of its left value)
        self.ci = np.searchsorted(s_f, self.u[:-1], side="right") - 1
        self.cj = np.searchsorted(t_f, self.v[:-1], side="right") - 1
        self.n_cells = (len(self.u) - 1, len(self.v) - 1)
        self.scale = float(np.abs(self.target).max()) if self.target.size else 0.0


def _allowance(cells: _Cells, coef: np.ndarray) -> float:
    """Round-off allowance of the convex hull bound: the Bernstein coefficients are sums of
    at most 16 products (relative error ~16 eps each), the final points are shifted back."""
    scale = max(cells.scale, float(np.abs(coef).max()) if coef.size else 0.0)
    return 64 * _EPS * scale + 4 * _EPS * float(np.abs(cells.offset).max())


def convex_hull_bound(a: TSpline, b: TSpline) -> float:
    """Guaranteed ``max |a - b|`` for two polynomial T-splines with the same global knot
    vectors (the same Bézier cells): the largest norm of the Bernstein coefficients of the
    difference, plus a round-off allowance (``docs/theory.md``, section 14.4)."""
    if a.tmesh.s_knots != b.tmesh.s_knots or a.tmesh.t_knots != b.tmesh.t_knots:
        raise FitError("convex_hull_bound needs surfaces with the same global knot vectors")
    cells = _Cells(a)
    ext = build_extraction(b.tmesh.s_knots, b.tmesh.t_knots, *b.tmesh.anchor_knot_indices)
    hb = ext.matrix @ b.homogeneous_control_points
    if np.abs(hb[:, -1] - 1).max() > 1e-12:
        raise FitError("convex_hull_bound needs polynomial surfaces")
    coef = hb[:, :-1] - cells.offset
    res = coef - cells.target
    return float(np.linalg.norm(res, axis=1).max()) + _allowance(cells, coef)


def dense_deviation(a: TSpline, b: TSpline, *, per_cell: int = 6) -> float:
    """Measured ``max |a(p) - b(p)|`` on a grid of ``per_cell`` points per side of every
    cell of the common refinement of both surfaces' Bézier cells (boundaries included)."""
    u = np.unique([float(k) for k in a.tmesh.s_knots] + [float(k) for k in b.tmesh.s_knots])
    v = np.unique([float(k) for k in a.tmesh.t_knots] + [float(k) for k in b.tmesh.t_knots])
    f = np.linspace(0, 1, per_cell)
    su = np.unique(np.concatenate([u[:-1, None] + np.diff(u)[:, None] * f[None, :-1]]).ravel())
    sv = np.unique(np.concatenate([v[:-1, None] + np.diff(v)[:, None] * f[None, :-1]]).ravel())
    su, sv = np.append(su, u[-1]), np.append(sv, v[-1])
    best = 0.0
    for k in range(0, len(su), max(1, 200_000 // len(sv))):  # rows in chunks: bounded memory
        part = su[k:k + max(1, 200_000 // len(sv))]
        p = np.stack(np.meshgrid(part, sv, indexing="ij"), axis=-1).reshape(-1, 2)
        best = max(best, float(np.linalg.norm(a.evaluate(p) - b.evaluate(p), axis=1).max()))
    return best


# ------------------------------------------------------------------ the mesh
class _Edges:
    """Unit edges of a T-mesh in a fixed index space: ``V[i, j]`` the unit of column ``i``
    from row ``j`` to ``j + 1``, ``H[i, j]`` the unit of row ``j`` from column ``i`` to
    ``i + 1``."""

    def __init__(self, s_knots, t_knots):
        self.S, self.T = tuple(s_knots), tuple(t_knots)
        self.M, self.N = len(self.S) - 1, len(self.T) - 1
        m, n = self.M, self.N
        self.V = np.zeros((m + 1, n), dtype=bool)
        self.H = np.zeros((m, n + 1), dtype=bool)
        self.log: list = []  # the splits: (axis, line, start, stop, units it added)
        for c in (0, 1, 2, 3, m - 3, m - 2, m - 1, m):
            self.V[c, :] = True
        for r in (0, 1, 2, 3, n - 3, n - 2, n - 1, n):
            self.H[:, r] = True

    def close_strips(self) -> None:
        """A line that reaches the domain boundary continues across the zero-width strip."""
        m, n = self.M, self.N
        rows = self.H[3, :]
        self.H[0:3, rows] = True
        rows = self.H[m - 4, :]
        self.H[m - 3:m, rows] = True
        cols = self.V[:, 3]
        self.V[cols, 0:3] = True
        cols = self.V[:, n - 4]
        self.V[cols, n - 3:n] = True

    def tmesh(self) -> TMesh:
        hj, hi = np.nonzero(self.H.T)  # row j, column i
        vi, vj = np.nonzero(self.V)
        h = np.stack([hj, hi, hi + 1], axis=1)
        v = np.stack([vi, vj, vj + 1], axis=1)
        return TMesh(self.S, self.T, _maximal(h), _maximal(v))

    def faces(self, ci: np.ndarray, cj: np.ndarray) -> np.ndarray:
        """Face ``(i0, i1, j0, j1)`` of every cell (index units ``ci`` x ``cj``), shape
        (len(ci), len(cj), 4)."""
        m, n = self.M, self.N
        V, H = self.V, self.H
        idx_i = np.arange(m + 1)[:, None]
        left = np.maximum.accumulate(np.where(V, idx_i, -1), axis=0)
        right = np.minimum.accumulate(np.where(V, idx_i, m + 1)[::-1], axis=0)[::-1]
        idx_j = np.arange(n + 1)[None, :]
        below = np.maximum.accumulate(np.where(H, idx_j, -1), axis=1)
        above = np.minimum.accumulate(np.where(H, idx_j, n + 1)[:, ::-1], axis=1)[:, ::-1]
        i0 = left[ci][:, cj]
        i1 = right[ci + 1][:, cj]
        j0 = below[ci][:, cj]
        j1 = above[ci][:, cj + 1]
        return np.stack([i0, i1, j0, j1], axis=-1)

    def split(self, face, axis: int) -> None:
        i0, i1, j0, j1 = (int(x) for x in face)
        if axis == 0:  # a vertical segment across the face
            line = (i0 + i1) // 2
            self.log.append((0, line, j0, j1, ~self.V[line, j0:j1]))
            self.V[line, j0:j1] = True
        else:
            line = (j0 + j1) // 2
            self.log.append((1, line, i0, i1, ~self.H[i0:i1, line]))
            self.H[i0:i1, line] = True

    def unsplit(self, entry) -> None:
        """Take away the units a split added."""
        axis, line, a, b, added = entry
        if axis == 0:
            self.V[line, a:b][added] = False
        else:
            self.H[a:b, line][added] = False

    def make_analysis_suitable(self) -> TMesh:
        """Turn meeting T-junction extensions into edges until none meet (terminates: at
        worst every line becomes complete, a tensor grid)."""
        for _ in range(self.M + self.N + 8):
            self.close_strips()
            mesh = self.tmesh()
            pairs = mesh.crossing_extensions()
            if not pairs:
                return mesh
            for ext_h, ext_v in pairs:
                self.H[ext_h.start:ext_h.stop, ext_h.line] = True
                self.V[ext_v.line, ext_v.start:ext_v.stop] = True
        raise FitError("analysis-suitable closure did not terminate")  # pragma: no cover


def _maximal(segs: np.ndarray) -> np.ndarray:
    """Merge unit segments ``(line, a, a + 1)`` (sorted by line, then a) into maximal ones."""
    if len(segs) == 0:
        return np.empty((0, 3), dtype=np.int64)
    order = np.lexsort((segs[:, 1], segs[:, 0]))
    segs = segs[order]
    brk = np.ones(len(segs), dtype=bool)
    brk[1:] = (segs[1:, 0] != segs[:-1, 0]) | (segs[1:, 1] != segs[:-1, 2])
    starts = np.flatnonzero(brk)
    ends = np.append(starts[1:], len(segs)) - 1
    return np.stack([segs[starts, 0], segs[starts, 1], segs[ends, 2]], axis=1).astype(np.int64)


# ------------------------------------------------------------------ least squares
def _restriction(u_ref: np.ndarray, u_coarse: np.ndarray):
    """Per reference cell of one direction: its coarse cell and the Bernstein restriction
    matrix from that coarse cell to it; plus where each coarse cell's run starts."""
    a = np.clip(np.searchsorted(u_coarse, u_ref[:-1], side="right") - 1, 0,
                len(u_coarse) - 2)
    w = u_coarse[a + 1] - u_coarse[a]
    R = restriction_matrices((u_ref[:-1] - u_coarse[a]) / w, (u_ref[1:] - u_coarse[a]) / w)
    starts = np.flatnonzero(np.diff(a, prepend=-1))
    return R, a, starts


class _System:
    """The least-squares problem of one fitted mesh, on coarse cells.

    The fitted functions use only some of the reference's knot lines, so they are
    polynomials on the coarse cells between the knot values they use; a reference
    cell's Bernstein coefficients of the fit are those of its coarse cell restricted
    (blossoming, convex weights) to it. The normal equations are then assembled per
    coarse cell (16 x 16 blocks summed over its reference cells) from an extraction
    with far fewer rows than the reference's cells: the same minimiser, a fraction of
    the work while the mesh is coarse.
    """

    def __init__(self, cells: "_Cells", mesh: TMesh):
        si, ti = mesh.anchor_knot_indices
        us, ut = np.unique(si), np.unique(ti)
        S, T = mesh.s_knots, mesh.t_knots
        ext = build_extraction([S[i] for i in us], [T[j] for j in ut],
                               np.searchsorted(us, si), np.searchsorted(ut, ti))
        self.E = ext.matrix  # rows 16 * coarse cell + 4p + q
        # per coarse cell its dense block (16 x width) and where the products of its
        # anchors go in the normal matrix (a fixed pattern: Lawson's solves only add)
        anchors, cu, cv = ext.cell_blocks
        nb, w = anchors.shape
        count = np.bincount(ext.pairs[0], minlength=nb)
        valid = np.arange(w)[None, :] < count[:, None]
        self.blocks = (cu[:, :, None, :] * cv[:, None, :, :]).reshape(nb, 16, w)
        self.mask = valid[:, :, None] & valid[:, None, :]
        n = len(si)
        keys = (anchors[:, :, None] * n + anchors[:, None, :])[self.mask]
        uniq, self.pos = np.unique(keys, return_inverse=True)
        self.pos = self.pos.reshape(-1)
        rows = uniq // n
        self.indices = (uniq % n).astype(np.int32)
        self.indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(rows, minlength=n), out=self.indptr[1:])
        self.Ru, self.au, self.su = _restriction(cells.u, ext.u)
        self.Rv, self.av, self.sv = _restriction(cells.v, ext.v)
        self.nc = (len(ext.u) - 1, len(ext.v) - 1)
        self.target = cells.target.reshape(len(self.Ru), len(self.Rv), 4, 4, -1)
        self.n = len(si)

    def _blocks(self, weights):
        """The 16 x 16 normal blocks per coarse cell (rows 4p + q), weighted per reference
        Bernstein coefficient (``weights`` shape (nu, nv, 4, 4)) or not (None).
        (Batched matmuls throughout: einsum of these shapes is 10x slower.)"""
        Ru, Rv = self.Ru, self.Rv
        nu, nv = len(Ru), len(Rv)
        ncu, ncv = self.nc
        if weights is None:
            gu = np.add.reduceat(Ru.transpose(0, 2, 1) @ Ru, self.su, axis=0)  # (a, r, R)
            gv = np.add.reduceat(Rv.transpose(0, 2, 1) @ Rv, self.sv, axis=0)  # (b, s, S)
            H = gu[:, None, :, None, :, None] * gv[None, :, None, :, None, :]
            return H.reshape(-1, 16, 16)
        av = (Rv[:, :, :, None] * Rv[:, :, None, :]).reshape(nv, 4, 16)  # (j, q, sS)
        au = (Ru[:, :, :, None] * Ru[:, :, None, :]).reshape(nu, 4, 16)  # (i, p, rR)
        w = weights.transpose(1, 0, 2, 3).reshape(nv, 4 * nu, 4)          # (j, ip, q)
        x = np.add.reduceat(w @ av, self.sv, axis=0)                       # (b, ip, sS)
        x = x.reshape(ncv, nu, 4, 16).transpose(1, 2, 0, 3).reshape(nu, 4, 16 * ncv)
        h = np.add.reduceat(au.transpose(0, 2, 1) @ x, self.su, axis=0)   # (a, rR, b sS)
        h = h.reshape(ncu, 4, 4, ncv, 4, 4).transpose(0, 3, 1, 4, 2, 5)
        return h.reshape(-1, 16, 16)

    def _rhs(self, weights):
        wt = self.target if weights is None else self.target * weights[..., None]
        nu, nv, _, _, k = wt.shape
        ncu, ncv = self.nc
        z = wt.transpose(1, 3, 0, 2, 4).reshape(nv, 4, -1)                  # (j, q, ipk)
        z = np.add.reduceat(self.Rv.transpose(0, 2, 1) @ z, self.sv, axis=0)  # (b, s, ipk)
        z = z.reshape(ncv, 4, nu, 4, k).transpose(2, 3, 0, 1, 4).reshape(nu, 4, -1)
        g = np.add.reduceat(self.Ru.transpose(0, 2, 1) @ z, self.su, axis=0)  # (a, r, bsk)
        return g.reshape(ncu, 4, ncv, 4, k).transpose(0, 2, 1, 3, 4).reshape(-1, k)

    def solve(self, weights=None) -> np.ndarray:
        B = self.blocks
        M = B.transpose(0, 2, 1) @ self._blocks(weights) @ B  # (cell, width, width)
        data = np.bincount(self.pos, weights=M[self.mask], minlength=len(self.indices))
        n = self.n
        # rows sorted by (row, column): CSR of A, i.e. CSC of A^T = A
        A = sp.csc_array((data, self.indices, self.indptr), shape=(n, n))
        rhs = self.E.T @ self._rhs(weights)
        try:  # SPD (analysis-suitable: independent functions): symmetric ordering
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
            return lu.solve(rhs)
        except RuntimeError:  # singular: least squares with a tiny ridge
            A = A + sp.identity(A.shape[0], format="csc") * (1e-14 * abs(A).max())
            return spla.spsolve(A, rhs)

    def residual(self, c: np.ndarray) -> np.ndarray:
        """Fit minus reference, per reference Bernstein coefficient (nu, nv, 4, 4, dim)."""
        ncu, ncv = self.nc
        nu, nv = len(self.Ru), len(self.Rv)
        b = (self.E @ c).reshape(ncu, ncv, 4, 4, -1)
        k = b.shape[-1]
        x = b.transpose(0, 2, 1, 3, 4).reshape(ncu, 4, -1)[self.au]        # (i, r, bsk)
        x = (self.Ru @ x).reshape(nu, 4, ncv, 4, k)[:, :, self.av]          # (i, p, j, s, k)
        x = x.transpose(2, 3, 0, 1, 4).reshape(nv, 4, -1)                   # (j, s, ipk)
        f = (self.Rv @ x).reshape(nv, 4, nu, 4, k).transpose(2, 0, 3, 1, 4)
        return f - self.target


_FLOOR = 1e-3  # Lawson's smallest relative weight: with 1e-8 the largest error grew again
#               after 2-3 steps (the fit drifts where the weights vanish); 1e-3 keeps
#               decreasing (peaks 60 x 60, 404 points: 1.38 -> 0.98 tol in 10 steps)


def _fit_points(system: _System, iterations: int, *, goal: float = 0.0, weights=None,
                patience: int = 2):
    """Control points (centred) minimising the largest Bernstein coefficient of the
    difference: least squares, then Lawson reweighting (weights times residual norms,
    floored); the best iterate is kept. Stops early once the largest norm is ``<= goal``
    or after ``patience`` steps without a new best. ``weights`` (nu, nv, 4, 4): start
    from these instead of plain least squares.

    Returns (coef, per-coefficient residual norms (nu, nv, 4, 4), per-cell errors
    (nu, nv), the weights of the best iterate)."""
    best = None
    since = 0
    for _ in range(iterations + 1):
        c = system.solve(weights)
        norms = np.linalg.norm(system.residual(c), axis=-1)
        worst = float(norms.max()) if norms.size else 0.0
        if best is None or worst < best[0]:
            best, since = (worst, c, norms, weights), 0
        else:
            since += 1
        if worst <= goal or since >= patience:
            break
        w = (np.ones(norms.shape) if weights is None else weights) * norms
        weights = np.maximum(w / w.max(), _FLOOR)
    _, c, norms, w = best
    nu, nv = norms.shape[:2]
    return c, norms, norms.reshape(nu, nv, 16).max(axis=2), w


def _full_cell_bound(cells: "_Cells", mesh: TMesh, coef: np.ndarray) -> float:
    """The convex hull bound of a fit on the reference's own cells, from the mesh's full
    extraction (the certified path, independent of :class:`_System`)."""
    E = build_extraction(mesh.s_knots, mesh.t_knots, *mesh.anchor_knot_indices).matrix
    res = E @ coef - cells.target
    return float(np.linalg.norm(res, axis=1).max()) + _allowance(cells, coef)


# ------------------------------------------------------------------ the fit
def _check_tol(tol) -> float:
    return check_tolerance(tol, error=FitError, optional=False, positive=True)


def fit(data: ArrayLike | TSpline, y: ArrayLike | None = None, z: ArrayLike | None = None,
        *, tol: float, iterations: int = 10, max_rounds: int = 200,
        progress: Callable[[FitRound], None] | None = None, measure: bool = True,
        fraction: float = 0.2, final_fraction: float = 0.07, coarsen: bool = True) -> Fit:
    """Adaptive T-spline fit within ``tol`` (module docstring; ``docs/theory.md``).

    ``fit(x, y, z, tol=...)`` fits the interpolating bicubic B-spline of a height grid
    (:func:`interpolate_grid`); ``fit(surface, tol=...)`` fits a polynomial T-spline.

    Parameters
    ----------
    tol : float, keyword-only
        Allowed distance (model units) between the result and the reference at equal
        parameters, full 3D.
    iterations : int
        Lawson reweighting steps per round (0: plain least squares).
    max_rounds : int
        Refinement rounds at most.
    progress : callable
        Called with a :class:`FitRound` after every round.
    measure : bool
        Measure the deviation densely (``Fit.max_deviation``; NaN when False).
    fraction, final_fraction : float in (0, 1]
        Share of the faces with too large an error that a round bisects (the worst
        first), and the share once the least-squares bound is within 3 tol (small steps
        near the goal: fewer points, more rounds).
    coarsen : bool
        Once within ``tol``, take splits away again (the latest first) while the
        minimax fit stays within ``tol``; one more :class:`FitRound`. Only on fits of
        at most 2000 control points.

    Raises :class:`FitError` for a bad ``tol`` or a rational reference,
    :class:`ParameterError` for a bad option.

    Returns
    -------
    Fit
        ``bound <= tol`` unless even the reference's own mesh cannot reach ``tol`` in
        floating point (then ``within_tol`` is False).
    """
    tol = _check_tol(tol)
    if not isinstance(coarsen, bool):
        raise ParameterError(f"coarsen must be True or False, got {coarsen!r}")
    for name, value, lo in (("iterations", iterations, 0), ("max_rounds", max_rounds, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise ParameterError(f"{name} must be an integer >= {lo}, got {value!r}")
    for name, value in (("fraction", fraction), ("final_fraction", final_fraction)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not 0 < value <= 1:
            raise ParameterError(f"{name} must be a number in (0, 1], got {value!r}")
    if isinstance(data, TSpline):
        if y is not None or z is not None:
            raise FitError("fit(surface, tol=...) takes no y or z")
        reference = data
    else:
        if y is None or z is None:
            raise FitError("fit needs either a TSpline or the grid x, y, z")
        reference = interpolate_grid(data, y, z)
    if reference.dim < 1:  # pragma: no cover (TSpline forbids it)
        raise GeometryError("empty control points")
    surface, bound, rounds = _adaptive(reference, tol, iterations, max_rounds, progress,
                                       fraction, final_fraction, coarsen)
    final = TSpline(surface.tmesh.without_empty_lines(), surface.control_points)
    # the reported bound: the guaranteed deviation of the result from the reference
    # (deviation_bound, with midpoint splitting), never above the fit's own cell bound
    bound = float(min(bound, deviation_bound(reference, final).bound))
    dev = dense_deviation(reference, final) if measure else float("nan")
    return Fit(final, reference, bound, dev, tol, tuple(rounds), surface)


def _adaptive(reference: TSpline, tol: float, iterations: int, max_rounds: int, progress,
              fraction: float, final_fraction: float, coarsen: bool = True,
              lawson_reach: float = 3.0):
    cells = _Cells(reference)
    edges = _Edges(reference.tmesh.s_knots, reference.tmesh.t_knots)
    rounds: list[FitRound] = []
    ci, cj = cells.ci, cells.cj
    lawson = None  # Lawson's weights carry over from round to round (warm start)
    for k in range(1, max_rounds + 1):
        t0 = time.perf_counter()
        mesh = edges.make_analysis_suitable()
        system = _System(cells, mesh)
        pou = float(np.abs(system.E.sum(axis=1) - 1).max())
        if pou > 1e-9:  # AS meshes keep it; the convex hull bound needs it
            raise InternalError(f"fitted mesh lost the partition of unity (by {pou:.3g})")
        # least squares keeps the error where the mesh is too coarse: it decides where to
        # refine; the minimax iterations only decide whether the mesh suffices
        coef, _, err, _ = _fit_points(system, 0)
        slack = _allowance(cells, coef)
        bound = float(err.max()) + slack
        certified = None
        if bound > tol and iterations and bound <= lawson_reach * tol:
            c2, _, e2, lawson = _fit_points(system, iterations, weights=lawson,
                                            goal=tol - slack)
            b2 = float(e2.max()) + _allowance(cells, c2)
            if tol < b2 <= _CERTIFY * tol:
                # the 16 coefficients overestimate; the sharper bound (degree-elevated
                # product, midpoint splits) may certify the fit
                d = deviation_bound(reference, TSpline(mesh, c2 + cells.offset),
                                    ratio=1.02).bound
                if d < b2:
                    b2 = certified = d
            if b2 <= tol:
                coef, bound = c2, b2
                err = np.minimum(e2, b2)  # the cells are all within tol now
                slack = 0.0
            else:
                certified = None
                # minimax lowers the largest error by bound / b2: refine only the cells
                # whose least-squares error that gain cannot bring under tol
                gain = max(bound / b2, 1.0)
                bad = err + slack > tol * gain
                if bad.any():
                    err = err / gain
        bad = err + slack > tol
        rounds.append(FitRound(k, system.n, int(bad.sum()),
                               float(bound), time.perf_counter() - t0))
        if progress is not None:
            progress(rounds[-1])
        # near the goal, small steps: a round's splits are then few and necessary
        near = bound <= lawson_reach * tol
        if not bad.any() or not _refine(edges, cells, ci, cj, bad, err,
                                        final_fraction if near else fraction,
                                        int(_MIN_STEP * max(system.n - _MIN_STEP_FROM, 0))):
            break
    if coarsen and not bad.any() and iterations and system.n <= _COARSEN_MAX:
        t0 = time.perf_counter()
        mesh, coef, bound, certified = _coarsen(edges, cells, tol, iterations, lawson, mesh,
                                                coef, bound, certified)
        rounds.append(FitRound(len(rounds) + 1, len(mesh.anchor_indices), 0, float(bound),
                               time.perf_counter() - t0))
        if progress is not None:
            progress(rounds[-1])
    # the reported cell bound from the full extraction (the coarse system only steers)
    full = _full_cell_bound(cells, mesh, coef)
    bound = full if certified is None else min(full, certified)
    surface = TSpline(mesh, coef + cells.offset)
    return surface, bound, rounds


def _coarsen(edges: _Edges, cells: _Cells, tol: float, iterations: int, lawson, mesh: TMesh,
             coef: np.ndarray, bound: float, certified):
    """Take splits away again, the latest first, while the minimax fit of the smaller
    mesh stays within ``tol`` (its cell bound; a split that is later needed by the
    analysis-suitable closure, or whose removal leaves a dangling edge, stays)."""
    n_best = len(mesh.anchor_indices)
    for entry in reversed(list(edges.log)):
        V, H = edges.V.copy(), edges.H.copy()
        edges.unsplit(entry)
        edges.close_strips()
        ok = edges.tmesh().is_valid()
        if ok:
            trial = edges.make_analysis_suitable()
            ok = len(trial.anchor_indices) < n_best
        if ok:
            system = _System(cells, trial)
            c2, _, e2, w2 = _fit_points(system, iterations, weights=lawson,
                                        goal=tol - _allowance(cells, coef))
            b2 = float(e2.max()) + _allowance(cells, c2)
            ok = b2 <= tol
        if ok:
            mesh, coef, bound, certified, lawson = trial, c2, b2, None, w2
            n_best = len(trial.anchor_indices)
        else:
            edges.V, edges.H = V, H
    return mesh, coef, bound, certified


def _refine(edges: _Edges, cells: _Cells, ci, cj, bad: np.ndarray, err: np.ndarray,
            fraction: float, at_least: int = 1) -> bool:
    """Bisect the faces holding bad cells (across their longer side), the worst
    ``fraction`` of them (at least ``at_least``, at least 1) first; where a bad cell's
    face is a single unit, the faces around it (growing rings). False if nothing
    changed."""
    faces = edges.faces(ci, cj)
    region = bad.copy()
    for _ in range(max(bad.shape) + 1):
        fs, inv = np.unique(faces[region].reshape(-1, 4), axis=0, return_inverse=True)
        worst = np.zeros(len(fs))
        np.maximum.at(worst, inv.reshape(-1), err[region].reshape(-1))
        wi, wj = fs[:, 1] - fs[:, 0], fs[:, 3] - fs[:, 2]
        ok = (wi > 1) | (wj > 1)
        if ok.any():
            fs, wi, wj, worst = fs[ok], wi[ok], wj[ok], worst[ok]
            take = np.argsort(-worst)[:max(1, at_least, int(math.ceil(fraction * len(fs))))]
            for f, a, b in zip(fs[take], wi[take], wj[take]):
                edges.split(f, 0 if (a >= b and a > 1) or b <= 1 else 1)
            return True
        grown = region.copy()  # dilate by one cell in each direction
        grown[1:] |= region[:-1]
        grown[:-1] |= region[1:]
        grown[:, 1:] |= region[:, :-1]
        grown[:, :-1] |= region[:, 1:]
        if (grown == region).all():
            return False
        region = grown
    return False


# ------------------------------------------------------------------ re-fitting
@dataclass(frozen=True)
class Refit:
    """Result of :func:`refit`: the surface, its bound before and after (the convex hull
    bound against the reference), and whether the new control points were taken."""

    surface: TSpline
    bound_before: float
    bound: float
    improved: bool


def refit(surface: TSpline, reference: TSpline, *, iterations: int = 10) -> Refit:
    """Fit the control points of ``surface`` (its mesh kept) to ``reference`` again.

    Both must be polynomial T-splines on the same global knot vectors (the same Bézier
    cells, e.g. a removal result before its empty lines are dropped). The new points
    minimise the largest Bernstein coefficient of the difference (least squares, then
    Lawson reweighting); they are taken only when their guaranteed bound is smaller, so
    re-fitting never increases the deviation bound.
    """
    before = convex_hull_bound(reference, surface)
    cells = _Cells(reference)
    coef = _fit_points(_System(cells, surface.tmesh), iterations)[0]
    after = _full_cell_bound(cells, surface.tmesh, coef)
    if not after < before:
        return Refit(surface, before, before, False)
    new = surface.with_control_points(coef + cells.offset)
    return Refit(new, before, after, True)
