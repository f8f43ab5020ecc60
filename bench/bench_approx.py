"""Approximation benchmark (issue 12): control points needed to stay within a tolerance,
tsplines against the fitting libraries, side by side in one run.

Data (heights normalised to [0, 1] on the grid, x and y on [0, 1]):

* ``peaks``: MATLAB's ``peaks`` function on [-3, 3]^2;
* ``franke``: Franke's function (R. Franke 1979, the standard smooth test surface for
  scattered-data and spline fitting) on [0, 1]^2, our smooth analytic surface;
* ``terrain``: matplotlib's sample DEM ``jacksboro_fault_dem.npz`` (344 x 403 int16
  elevations, 1 m steps, 840 m range), the top-left 340 x 340 block, resampled to n x n
  by area means over the blocks between ``round(linspace(0, 340, n + 1))`` (reproducible).
  Rough at these resolutions: no method gets far below the grid's own count here.

Grids n x n with n in 30, 60, 100 (``--sizes``); tol 1e-2 and 1e-3 of the height range
(``--tols``; the heights span exactly [0, 1], so tol is absolute).

Reference: the interpolating bicubic B-spline of the grid, built with scipy alone
(``make_interp_spline`` along each axis, not-a-knot), as a 3D surface with x and y
control points at the Greville abscissae, so x = s and y = t exactly. Checked: it
interpolates the grid, and ``TSpline.from_bspline`` of it agrees with scipy.

Methods (control points = coefficients / basis functions / anchors):

* ``tsplines simplify``: ``simplify(reference_tspline, tol=tol)``; reported bound =
  ``Simplification.deviation_bound``; the note names the path it took (``fit``,
  ``fit+coarsen``, ``coarsen``, ``removal``);
* ``tsplines fit``: ``tsplines.fit(x, y, z, tol=tol)`` when the library has ``fit``
  (else n/a); reported bound = its ``deviation_bound`` (or ``bound``) attribute;
* ``tsplines coarsen``: ``tsplines.coarsening.coarsen(reference_tspline, tol)``, the
  bottom-up priority-queue removal with local re-fitting alone; reported bound = its
  ``bound``;
* ``FITPACK smoothing``: scipy ``RectBivariateSpline(x, y, z, kx=3, ky=3, s=s)`` on the
  grid samples, s = 0 and then s bisected on log s (40 steps between 1e-10 and 1e3 x the
  sum of squares; FITPACK's "s too small" error counts as a step to larger s); the fewest
  coefficients among all tried fits that meet tol;
* ``uniform LSQ``: clamped cubic tensor spline with uniform knots, nx x ny coefficients,
  least squares to the reference sampled 4x per grid cell (separable: pinv(Bx) Z pinv(By)^T);
  every nx is tried with the smallest ny found by bisection, the fewest nx * ny that meets tol;
* ``THB (G+Smo)``: ``pygismo`` ``gsTHBSplineBasis2`` over a 4 x 4 element cubic tensor
  basis, ``gsFitting`` (lambda = 0) to the reference on the measurement grid itself (up to
  250 000 points; beyond, on the 4x grid); every element that contains a point of the
  measurement grid with error > tol is made one level finer (dyadic) together with a ring
  of one element around it (``refineElements``; a lone element would add no finer
  function), elements at least 2 sample spacings wide; refit, until tol is met (at most
  ``--thb-iterations`` rounds); count = THB basis size;
* ``LR B-splines (lrspline)``: ``lrspline.LRSplineSurface`` cubic over 4 x 4 elements; the
  elements whose part of the measurement grid has an error > tol are refined with the
  library's default strategy (``refine(elements)``), until tol is met. The bindings have
  no fitting, so the least squares (same samples and element size limit as THB) are ours: the LR B-splines'
  local knot vectors and scaling weights from lrspline, values by scipy's
  ``BSpline.basis_element``, normal equations by ``spsolve``; our evaluation is checked
  against lrspline's own at 200 random points per round (agreement in the note);
  count = number of LR B-splines.

Seconds: the whole method, its search or refinement loop included (wall time; a shared
machine inflates it: see the load average printed at the start and the end).

Deviation: ONE routine (``measure``) for every method: a tensor grid of parameters with 8
samples per grid cell and direction (the grid points included), the full 3D distance at
equal parameters to the reference; for the peers x and y are the parameters, so it is
|z difference|. "met" means measured max <= tol.

Each method runs under a wall-time limit (``--limit`` seconds, SIGALRM); a method cut off is
reported as "timeout". Ratio per case: the fewer control points of the two tsplines methods
that meet tol, over the fewest of the peers that meet tol (goal of issue 12: <= 1, aim 0.7).

Run: ``.venv/bin/python bench/bench_approx.py`` (all; long with today's ``simplify``, up to
``--limit`` s per method and case), ``--quick`` (30 x 30, tol 1e-2, ~5 min), ``--sizes 30 60
--tols 1e-2 --data peaks franke --methods "uniform LSQ"``, ``--json OUT``. Needs the
``bench`` extra (``pip install -e '.[bench]'``: matplotlib, pygismo, lrspline).
"""

from __future__ import annotations

import argparse
import math
import shlex
import signal
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.interpolate import BSpline, RectBivariateSpline, make_interp_spline

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, print_json  # noqa: E402

import tsplines  # noqa: E402
import tsplines.fitting  # noqa: E402,F401  (loaded on first use otherwise: not in the timings)
from tsplines import TSpline  # noqa: E402

DATA = ("peaks", "franke", "terrain")
SIZES = (30, 60, 100)
TOLS = (1e-2, 1e-3)
OVERSAMPLE = 8   # measurement samples per grid cell and direction
FIT_SAMPLES = 4  # samples per grid cell of the reference for the LSQ and THB fits
ADAPTIVE_FIT_POINTS = 250_000  # above, THB and LR fit the FIT_SAMPLES grid instead
TERRAIN_BLOCK = 340


# ---------------------------------------------------------------------- data
def peaks(x, y):
    return (3 * (1 - x) ** 2 * np.exp(-x ** 2 - (y + 1) ** 2)
            - 10 * (x / 5 - x ** 3 - y ** 5) * np.exp(-x ** 2 - y ** 2)
            - np.exp(-(x + 1) ** 2 - y ** 2) / 3)


def franke(x, y):
    return (0.75 * np.exp(-((9 * x - 2) ** 2 + (9 * y - 2) ** 2) / 4)
            + 0.75 * np.exp(-(9 * x + 1) ** 2 / 49 - (9 * y + 1) / 10)
            + 0.5 * np.exp(-((9 * x - 7) ** 2 + (9 * y - 3) ** 2) / 4)
            - 0.2 * np.exp(-(9 * x - 4) ** 2 - (9 * y - 7) ** 2))


def terrain_block() -> np.ndarray:
    import matplotlib.cbook as cbook
    dem = cbook.get_sample_data("jacksboro_fault_dem.npz")
    return np.asarray(dem["elevation"], dtype=float)[:TERRAIN_BLOCK, :TERRAIN_BLOCK]


def height_grid(name: str, n: int):
    """``(x, y, z)``: x, y = linspace(0, 1, n), z of shape (n, n) (z[i, j] at x[i], y[j])
    normalised to [0, 1]."""
    x = np.linspace(0.0, 1.0, n)
    y = np.linspace(0.0, 1.0, n)
    if name == "peaks":
        X, Y = np.meshgrid(6 * x - 3, 6 * y - 3, indexing="ij")
        z = peaks(X, Y)
    elif name == "franke":
        X, Y = np.meshgrid(x, y, indexing="ij")
        z = franke(X, Y)
    elif name == "terrain":
        # area means over n x n blocks (anti-aliased, and the 1 m steps averaged out)
        e = np.round(np.linspace(0, TERRAIN_BLOCK, n + 1)).astype(int)
        dem = terrain_block()
        z = np.add.reduceat(np.add.reduceat(dem, e[:-1], axis=0), e[:-1], axis=1)
        z = z / np.outer(np.diff(e), np.diff(e))
    else:
        raise SystemExit(f"unknown data {name!r}; choose from {DATA}")
    z = (z - z.min()) / (z.max() - z.min())
    return x, y, z


# ---------------------------------------------------------------------- reference
class Reference:
    """The interpolating bicubic B-spline of a grid (scipy only) and the measurement grid."""

    def __init__(self, x, y, z):
        self.x, self.y, self.z = x, y, z
        n, m = z.shape
        cx = make_interp_spline(x, z, k=3, axis=0)
        cxy = make_interp_spline(y, cx.c, k=3, axis=1)
        # a BSpline keeps its interpolation axis first: cxy.c is (m, n)
        self.tx, self.ty, self.c = cx.t, cxy.t, np.moveaxis(cxy.c, 0, 1)
        self.gx = np.array([self.tx[i + 1:i + 4].mean() for i in range(n)])
        self.gy = np.array([self.ty[j + 1:j + 4].mean() for j in range(m)])
        # measurement parameters: OVERSAMPLE per cell, grid points included
        self.u = np.linspace(x[0], x[-1], OVERSAMPLE * (n - 1) + 1)
        self.v = np.linspace(y[0], y[-1], OVERSAMPLE * (m - 1) + 1)
        self.zd = self.tensor_eval(self.tx, self.ty, self.c, self.u, self.v)
        # fitting samples of the reference (FIT_SAMPLES per cell)
        self.fu = np.linspace(x[0], x[-1], FIT_SAMPLES * (n - 1) + 1)
        self.fv = np.linspace(y[0], y[-1], FIT_SAMPLES * (m - 1) + 1)
        self.fz = self.tensor_eval(self.tx, self.ty, self.c, self.fu, self.fv)

    @staticmethod
    def tensor_eval(tx, ty, c, u, v):
        bu = BSpline.design_matrix(u, tx, 3)
        bv = BSpline.design_matrix(v, ty, 3)
        return np.asarray((bu @ (bv @ c.T).T))

    def tspline(self) -> TSpline:
        n, m = self.c.shape
        cp = np.empty((n, m, 3))
        cp[..., 0] = self.gx[:, None]
        cp[..., 1] = self.gy[None, :]
        cp[..., 2] = self.c
        return TSpline.from_bspline(self.tx, self.ty, cp)

    def measure(self, points) -> float:
        """Max full 3D distance, over the measurement grid, between ``points`` (shape
        (len(u), len(v), 3): the method's surface at the parameters (u[i], v[j])) and the
        reference there, whose x and y are the parameters."""
        d0 = points[..., 0] - self.u[:, None]
        d1 = points[..., 1] - self.v[None, :]
        d2 = points[..., 2] - self.zd
        return float(np.sqrt(d0 * d0 + d1 * d1 + d2 * d2).max())

    def height_points(self, z):
        """A height field on the measurement grid as 3D points (x, y = parameters)."""
        U, V = np.meshgrid(self.u, self.v, indexing="ij")
        return np.stack([U, V, z], axis=-1)


def tspline_points(surface: TSpline, ref: Reference, chunk: int = 100_000):
    """``surface`` evaluated on the measurement grid (parameters mapped linearly from the
    reference's domain to the surface's, in case they differ)."""
    (s0, s1), (t0, t1) = [(float(a), float(b)) for a, b in surface.domain]
    u = s0 + (ref.u - ref.u[0]) * (s1 - s0) / (ref.u[-1] - ref.u[0])
    v = t0 + (ref.v - ref.v[0]) * (t1 - t0) / (ref.v[-1] - ref.v[0])
    U, V = np.meshgrid(u, v, indexing="ij")
    params = np.stack([U.ravel(), V.ravel()], axis=1)
    out = np.concatenate([surface.evaluate(params[k:k + chunk])
                          for k in range(0, len(params), chunk)])
    if out.shape[1] == 1:  # a height-only surface
        return ref.height_points(out[:, 0].reshape(U.shape))
    return out.reshape(U.shape + (out.shape[1],))


def check_reference(ref: Reference) -> dict:
    """Interpolation error at the grid points (scipy) and tsplines' copy vs scipy."""
    at_grid = Reference.tensor_eval(ref.tx, ref.ty, ref.c, ref.x, ref.y)
    interp = float(np.abs(at_grid - ref.z).max())
    ts = ref.tspline()
    copy_dev = ref.measure(tspline_points(ts, ref))
    return {"interp_err": interp, "tspline_vs_scipy": copy_dev, "control_points": len(ts)}


# ---------------------------------------------------------------------- time limit
class Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise Timeout


def limited(fn, limit: float):
    """``(seconds, result or None when cut off after limit seconds)``."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    t0 = time.perf_counter()
    try:
        res = fn()
    except Timeout:
        res = None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return time.perf_counter() - t0, res


# ---------------------------------------------------------------------- methods
def run_simplify(ref: Reference, tol: float):
    surf = ref.tspline()
    res = tsplines.simplify(surf, tol=tol)
    pts = tspline_points(res.surface, ref)
    return {"control_points": len(res.surface), "measured": ref.measure(pts),
            "bound": float(res.deviation_bound),
            "note": f"path {res.path}; own measured max {res.max_deviation:.3g}"}


def run_fit(ref: Reference, tol: float):
    res = tsplines.fit(ref.x, ref.y, ref.z, tol=tol)
    surf = getattr(res, "surface", res)
    bound = None
    for name in ("deviation_bound", "bound"):
        b = getattr(res, name, None)
        if b is not None:
            bound = float(getattr(b, "bound", b))
            break
    pts = tspline_points(surf, ref)
    return {"control_points": len(surf), "measured": ref.measure(pts), "bound": bound,
            "note": ""}


def run_coarsen(ref: Reference, tol: float):
    """Bottom-up alone: ``tsplines.coarsening.coarsen`` of the reference (what simplify's
    ``coarsen`` path does on small surfaces; ``fit+coarsen`` starts it from the fit)."""
    from tsplines.coarsening import coarsen
    res = coarsen(ref.tspline(), tol)
    pts = tspline_points(res.surface, ref)
    return {"control_points": len(res.surface), "measured": ref.measure(pts),
            "bound": float(res.bound), "note": f"{res.steps} steps, {res.evaluations} evaluations"}


def run_fitpack(ref: Reference, tol: float, steps: int = 40):
    x, y, z = ref.x, ref.y, ref.z
    ss = float((z * z).sum())
    best = None
    tried = 0

    def attempt(s):
        nonlocal best, tried
        tried += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                spl = RectBivariateSpline(x, y, z, kx=3, ky=3, s=s)
            except ValueError:  # FITPACK's "s too small" (maxit reached): go to larger s
                return True
        dev = ref.measure(ref.height_points(spl(ref.u, ref.v)))
        ncoef = len(spl.get_coeffs())
        ok = dev <= tol
        if ok and (best is None or ncoef < best[0]):
            best = (ncoef, dev, s)
        return ok

    lo, hi = math.log(1e-10 * ss), math.log(1e3 * ss)
    attempt(0.0)  # the interpolant: meets tol
    if best is None:
        return {"control_points": None, "measured": None, "bound": None,
                "note": "even the interpolant (s = 0) misses tol"}
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if attempt(math.exp(mid)):
            lo = mid
        else:
            hi = mid
    return {"control_points": best[0], "measured": best[1], "bound": None,
            "note": f"s={best[2]:.3g} ({tried} fits)"}


def uniform_knots(k: int):
    """Clamped cubic knots on [0, 1] with k coefficients (k - 3 uniform spans)."""
    return np.concatenate([[0.0] * 3, np.linspace(0.0, 1.0, k - 2), [1.0] * 3])


def run_lsq(ref: Reference, tol: float):
    n, m = ref.z.shape
    kmax_x, kmax_y = n + 2, m + 2
    pinv_x, pinv_y, dm_x, dm_y = {}, {}, {}, {}

    def mats(k, f, cache_p, cache_d, dense):
        if k not in cache_p:
            t = uniform_knots(k)
            cache_p[k] = np.linalg.pinv(BSpline.design_matrix(f, t, 3).toarray())
            cache_d[k] = BSpline.design_matrix(dense, t, 3)
        return cache_p[k], cache_d[k]

    fits = 0

    def dev(kx, ky):
        nonlocal fits
        fits += 1
        px, dx = mats(kx, ref.fu, pinv_x, dm_x, ref.u)
        py, dy = mats(ky, ref.fv, pinv_y, dm_y, ref.v)
        c = px @ ref.fz @ py.T
        zd = np.asarray(dx @ (dy @ c.T).T)
        return ref.measure(ref.height_points(zd))

    best = None
    for kx in range(4, kmax_x + 1):
        if best is not None and 4 * kx >= best[0]:
            break
        if dev(kx, kmax_y) > tol:
            continue
        lo, hi = 3, kmax_y            # dev(kx, lo) > tol assumed, dev(kx, hi) <= tol
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if mid >= 4 and dev(kx, mid) <= tol:
                hi = mid
            else:
                lo = mid
        cand = (kx * hi, kx, hi)
        if best is None or cand[0] < best[0]:
            best = cand
    if best is None:
        return {"control_points": None, "measured": None, "bound": None,
                "note": f"no uniform fit up to {kmax_x} x {kmax_y} meets tol"}
    return {"control_points": best[0], "measured": dev(best[1], best[2]), "bound": None,
            "note": f"{best[1]} x {best[2]} ({fits} fits)"}


def run_thb(ref: Reference, tol: float, iterations: int = 12, e0: int = 4):
    """Adaptive THB fit with G+Smo: fit, refine the marked elements (with a ring), refit."""
    import pygismo as gs
    kv = [0.0] * 4 + list(np.linspace(0.0, 1.0, e0 + 1)[1:-1]) + [1.0] * 4
    tb = gs.nurbs.gsTensorBSplineBasis2(gs.nurbs.gsKnotVector(kv, 3), gs.nurbs.gsKnotVector(kv, 3))
    thb = gs.hsplines.gsTHBSplineBasis2(tb)
    U, V = np.meshgrid(ref.u, ref.v, indexing="ij")
    meas_pts = np.vstack([U.ravel(), V.ravel()])
    # fitted to the reference on the measurement grid itself (in the peer's favour) up to
    # ADAPTIVE_FIT_POINTS points, else on the FIT_SAMPLES grid (gsFitting's time grows with the
    # points); elements at least 2 fitting spacings wide (finer ones would have too few
    # samples and gsFitting no result)
    if meas_pts.shape[1] <= ADAPTIVE_FIT_POINTS:
        fit_pts, fit_z, per_cell = meas_pts, ref.zd.ravel()[None, :], OVERSAMPLE
    else:
        FU, FV = np.meshgrid(ref.fu, ref.fv, indexing="ij")
        fit_pts, fit_z = np.vstack([FU.ravel(), FV.ravel()]), ref.fz.ravel()[None, :]
        per_cell = FIT_SAMPLES
    maxlev = max(1, int(math.log2(per_cell * (len(ref.x) - 1) / 2 / e0)))
    # our record of the level of every finest cell (the refinement we asked for)
    fine = e0 * 2 ** maxlev
    level = np.zeros((fine, fine), dtype=np.int8)
    history = []
    dev = None
    for it in range(iterations + 1):
        fitting = gs.modelling.gsFitting(fit_pts, fit_z, thb)
        fitting.compute(0.0)
        geo = fitting.result()
        if geo is None:
            return {"control_points": None, "measured": None, "bound": None,
                    "note": f"gsFitting gave no result at basis size {thb.size()}"}
        zd = geo.eval(meas_pts)[0].reshape(U.shape)
        dev = ref.measure(ref.height_points(zd))
        history.append((thb.size(), dev))
        if dev <= tol or it == iterations:
            break
        err = np.abs(zd - ref.zd) > tol
        fu, fv = U[err], V[err]
        ci = np.minimum((fu * fine).astype(int), fine - 1)
        cj = np.minimum((fv * fine).astype(int), fine - 1)
        lev = level[ci, cj].astype(int)
        size = fine // (e0 * 2 ** lev)  # finest cells per element side at its level
        ei, ej = ci // size, cj // size
        keep = lev < maxlev
        elems = np.unique(np.stack([lev, ei, ej], axis=1)[keep], axis=0)
        if len(elems) == 0:
            break
        # each marked element with a ring of one element of its level is made at least
        # one level finer (a lone element adds no function of the finer level: their
        # supports are 2 x 2 elements); refineElements boxes: [level, lower, upper] in
        # that level's element indices
        boxes = []
        for lv, a, b in elems.tolist():
            k = e0 * 2 ** lv
            a0, a1, b0, b1 = max(a - 1, 0), min(a + 2, k), max(b - 1, 0), min(b + 2, k)
            boxes += [lv + 1, 2 * a0, 2 * b0, 2 * a1, 2 * b1]
            sz = fine // k
            blk = level[a0 * sz:a1 * sz, b0 * sz:b1 * sz]
            np.maximum(blk, lv + 1, out=blk)
        thb.refineElements(boxes)
    return {"control_points": history[-1][0], "measured": dev, "bound": None,
            "note": f"{per_cell}/cell, {len(history) - 1} refinements; sizes "
                    + ",".join(str(s) for s, _ in history)}


def _lr_matrix(funcs, weights, u, v):
    """Sparse values of LR B-splines (local knot vectors ``funcs[k] = (ku, kv)``, scaling
    weights) on the tensor grid u x v (row ``i * len(v) + j``); at a support's right end
    on the domain's end the left limit is taken (as everywhere in a clamped spline)."""
    import scipy.sparse as sp
    rows, cols, vals = [], [], []
    nv = len(v)
    for k, ((ku, kv), g) in enumerate(zip(funcs, weights)):
        vals_uv = []
        for knots, x in ((ku, u), (kv, v)):
            i0 = np.searchsorted(x, knots[0], side="left")
            i1 = np.searchsorted(x, knots[-1], side="right")
            xs = x[i0:i1]
            b = BSpline.basis_element(knots, extrapolate=False)
            val = b(np.minimum(xs, np.nextafter(knots[-1], -np.inf)))
            vals_uv.append((i0, np.nan_to_num(val)))
        (iu, bu), (iv, bv) = vals_uv
        blk = g * np.outer(bu, bv)
        r = (iu + np.arange(len(bu)))[:, None] * nv + (iv + np.arange(len(bv)))[None, :]
        nz = blk != 0
        rows.append(r[nz])
        cols.append(np.full(int(nz.sum()), k))
        vals.append(blk[nz])
    return sp.csr_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(len(u) * nv, len(funcs)))


def run_lr(ref: Reference, tol: float, iterations: int = 12, e0: int = 4):
    """Adaptive LR B-spline fit: lrspline gives the mesh, its refinement (marked elements,
    the library's default strategy) and the evaluation; the least squares are ours (the
    bindings have no fitting), checked against lrspline's own evaluation."""
    import scipy.sparse.linalg as spla
    import lrspline
    kv = [0.0] * 3 + list(np.linspace(0.0, 1.0, e0 + 1)) + [1.0] * 3
    lr = lrspline.LRSplineSurface(e0 + 3, e0 + 3, 4, 4, kv, kv)
    n = len(ref.x)
    if len(ref.u) * len(ref.v) <= ADAPTIVE_FIT_POINTS:
        fu, fv, fz, per_cell = ref.u, ref.v, ref.zd, OVERSAMPLE
    else:
        fu, fv, fz, per_cell = ref.fu, ref.fv, ref.fz, FIT_SAMPLES
    min_width = 2.0 / (per_cell * (n - 1))  # elements at least 2 fitting spacings wide
    rng = np.random.default_rng(0)
    history, dev, agree = [], None, 0.0
    for it in range(iterations + 1):
        basis = list(lr.basis)
        funcs = [(np.asarray(b[0], float), np.asarray(b[1], float)) for b in basis]
        # LR B-splines carry a scaling weight (partition of unity): read it off lrspline
        weights = []
        for b, (ku, kv_) in zip(basis, funcs):
            um, vm = 0.5 * (ku[0] + ku[4]), 0.5 * (kv_[0] + kv_[4])  # inside the support
            plain = (BSpline.basis_element(ku, extrapolate=False)(um)
                     * BSpline.basis_element(kv_, extrapolate=False)(vm))
            weights.append(b.w.evaluate(um, vm, True, True) / plain)
        a = _lr_matrix(funcs, weights, fu, fv)
        ata = (a.T @ a).tocsc()
        coef = spla.spsolve(ata, a.T @ fz.ravel())
        if not np.all(np.isfinite(coef)):
            return {"control_points": None, "measured": None, "bound": None,
                    "note": f"singular least squares at {len(basis)} functions"}
        lr.controlpoints = coef[:, None]
        zd = (_lr_matrix(funcs, weights, ref.u, ref.v) @ coef).reshape(ref.zd.shape)
        # our evaluation against lrspline's at random measurement points
        iu = rng.integers(0, len(ref.u), 200)
        iv = rng.integers(0, len(ref.v), 200)
        theirs = np.array([lr.evaluate(ref.u[i], ref.v[j])[0] for i, j in zip(iu, iv)])
        agree = max(agree, float(np.abs(theirs - zd[iu, iv]).max()))
        dev = ref.measure(ref.height_points(zd))
        history.append((len(basis), dev))
        if dev <= tol or it == iterations:
            break
        err = np.abs(zd - ref.zd)
        marked = []
        for el in lr.elements:
            (u0, v0), (u1, v1) = el.start(), el.end()
            if min(u1 - u0, v1 - v0) < 2 * min_width:
                continue
            i0, i1 = np.searchsorted(ref.u, [u0, u1])
            j0, j1 = np.searchsorted(ref.v, [v0, v1])
            if err[i0:i1 + 1, j0:j1 + 1].max() > tol:
                marked.append(el)
        if not marked:
            break
        lr.refine(marked)
    if agree > 1e-9:
        raise RuntimeError(f"our LR evaluation disagrees with lrspline's by {agree:.3g}")
    return {"control_points": history[-1][0], "measured": dev, "bound": None,
            "note": f"{per_cell}/cell, {len(history) - 1} refinements; sizes "
                    + ",".join(str(s) for s, _ in history)
                    + f"; vs lrspline eval {agree:.1e}"}


METHODS = (
    ("tsplines simplify", run_simplify, True),
    ("tsplines fit", run_fit, True),
    ("tsplines coarsen", run_coarsen, True),
    ("FITPACK smoothing", run_fitpack, False),
    ("uniform LSQ", run_lsq, False),
    ("THB (G+Smo)", run_thb, False),
    ("LR B-splines (lrspline)", run_lr, False),
)


# ---------------------------------------------------------------------- driver
def _version(dist: str):
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def fmt(x, spec=".3g"):
    return "n/a" if x is None else format(x, spec)


def run_case(name, n, tol, limit, thb_iterations, rows, methods=None):
    x, y, z = height_grid(name, n)
    ref = Reference(x, y, z)
    chk = check_reference(ref)
    print(f"\n## {name} {n}x{n}, tol {tol:g}: reference {chk['control_points']} control points, "
          f"interpolation error {chk['interp_err']:.2e}, tsplines copy vs scipy "
          f"{chk['tspline_vs_scipy']:.2e}", flush=True)
    emit({"bench": "approx", "record": "reference", "data": name, "grid": n, **chk})
    if chk["interp_err"] > 1e-12 or chk["tspline_vs_scipy"] > 1e-12:
        raise SystemExit("reference check failed")
    case = []
    for label, fn, ours in METHODS:
        if methods is not None and label not in methods:
            continue
        if label == "tsplines fit" and not hasattr(tsplines, "fit"):
            r = {"control_points": None, "measured": None, "bound": None,
                 "note": "n/a: tsplines has no fit", "seconds": None}
        else:
            kw = {"iterations": thb_iterations} if fn in (run_thb, run_lr) else {}
            try:
                secs, r = limited(lambda: fn(ref, tol, **kw), limit)
            except ImportError as exc:
                secs, r = None, {"control_points": None, "measured": None, "bound": None,
                                 "note": f"n/a: {exc}"}
            if r is None:
                r = {"control_points": None, "measured": None, "bound": None,
                     "note": f"timeout after {limit:g} s"}
            r["seconds"] = secs
        r["met"] = None if r["measured"] is None else bool(r["measured"] <= tol)
        if r["bound"] is not None and r["measured"] is not None:
            r["bound_ok"] = bool(r["measured"] <= r["bound"])
            if not r["bound_ok"]:
                r["note"] = ("REPORTED BOUND BELOW THE MEASURED MAXIMUM; " + r["note"]).rstrip("; ")
        row = {"data": name, "grid": n, "tol": tol, "method": label, "ours": ours, **r}
        case.append(row)
        rows.append(row)
        emit({"bench": "approx", "record": "result", **row})
        print(f"| {name} | {n}x{n} | {tol:g} | {label} | {fmt(r['control_points'], 'd')} | "
              f"{fmt(r['measured'])} | {fmt(r['bound'])} | "
              f"{'n/a' if r['met'] is None else ('yes' if r['met'] else 'NO')} | "
              f"{fmt(r['seconds'], '.2f')} | {r['note']} |", flush=True)
    ok = [r for r in case if r["met"]]
    ours = [r["control_points"] for r in ok if r["ours"]]
    peers = [r["control_points"] for r in ok if not r["ours"]]
    ratio = None
    if ours and peers:
        ratio = min(ours) / min(peers)
    summary = {"data": name, "grid": n, "tol": tol,
               "best_tsplines": min(ours) if ours else None,
               "best_peer": min(peers) if peers else None, "ratio": ratio}
    for r in case:
        if r["ours"]:
            label = r["method"]
            summary[f"ratio {label}"] = (r["control_points"] / min(peers)
                                         if r["met"] and peers else None)
    emit({"bench": "approx", "record": "ratio", **summary})
    print(f"ratio tsplines/best peer: {fmt(ratio, '.3f')} (best tsplines "
          f"{summary['best_tsplines']}, best peer {summary['best_peer']}; "
          + ", ".join(f"{k} {fmt(v, '.3f')}" for k, v in summary.items() if k.startswith("ratio "))
          + ")", flush=True)
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="30 x 30 and tol 1e-2 only")
    ap.add_argument("--sizes", type=int, nargs="*", default=None, help=f"default {SIZES}")
    ap.add_argument("--tols", type=float, nargs="*", default=None, help=f"default {TOLS}")
    ap.add_argument("--data", nargs="*", default=None, choices=DATA, help=f"default {DATA}")
    ap.add_argument("--limit", type=float, default=600.0,
                    help="wall-time limit per method and case, seconds (default 600)")
    ap.add_argument("--thb-iterations", type=int, default=12)
    ap.add_argument("--methods", nargs="*", default=None, choices=[m[0] for m in METHODS],
                    metavar="METHOD", help="a subset of the methods (default all): "
                    + ", ".join(repr(m[0]) for m in METHODS))
    add_common_options(ap)
    args = ap.parse_args(argv)
    sizes = args.sizes or ((30,) if args.quick else SIZES)
    tols = args.tols or ((1e-2,) if args.quick else TOLS)
    data = args.data or DATA
    t0 = begin("approx", args)
    cmd = " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv])
    print(f"# command: {cmd}")
    print(f"# tsplines imported from {Path(tsplines.__file__).parent} (the git HEAD above is "
          f"this script's tree)")
    print(f"# tsplines.fit available: {hasattr(tsplines, 'fit')}; peers: "
          + ", ".join(f"{m} {_version(m)}" for m in ("pygismo", "lrspline")))
    emit({"bench": "approx", "record": "setup", "command": cmd, "sizes": sizes, "tols": tols,
          "data": data, "oversample": OVERSAMPLE, "fit_samples": FIT_SAMPLES,
          "limit": args.limit, "has_fit": hasattr(tsplines, "fit"),
          "tsplines_path": str(Path(tsplines.__file__).parent),
          "pygismo": _version("pygismo"), "lrspline": _version("lrspline")})
    print("\n| data | grid | tol | method | control points | measured max | bound (tsplines) "
          "| met tol? | seconds | note |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows, summaries = [], []
    for n in sizes:
        for name in data:
            for tol in tols:
                summaries.append(run_case(name, n, tol, args.limit, args.thb_iterations, rows,
                                          args.methods))
    print("\n# summary: control points of the best tsplines method and of the best peer (met tol)")
    print("| data | grid | tol | best tsplines | best peer | ratio |")
    print("|---|---|---|---|---|---|")
    for s in summaries:
        print(f"| {s['data']} | {s['grid']}x{s['grid']} | {s['tol']:g} | "
              f"{fmt(s['best_tsplines'], 'd')} | {fmt(s['best_peer'], 'd')} | "
              f"{fmt(s['ratio'], '.3f')} |")
    print(f"\n# total {time.perf_counter() - t0:.1f} s")
    print_json("approx")
    return 0


if __name__ == "__main__":
    sys.exit(main())
