"""Public helpers for testing code that uses tsplines (and for tsplines' own tests).

* :func:`assert_surfaces_equal` compares two surfaces by dense sampling.
* :func:`max_deviation` measures ``max |a - b|`` densely (a measurement, not a bound;
  :func:`tsplines.deviation_bound` gives the guaranteed bound).
* :func:`same_tspline` compares two T-splines function by function (anchors, their
  knot vectors, control points), whatever their T-meshes look like.
* :func:`random_knot_vector`, :func:`random_bspline`, :func:`random_tmesh`,
  :func:`random_tspline` build random valid inputs from an explicit seed or
  ``numpy.random.Generator`` (never from global state); :func:`delete_random_edges`
  makes a T-mesh out of a given mesh the same way.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .errors import DomainError
from .surface import TSpline
from .tmesh import TMesh

_EPS = float(np.finfo(float).eps)


def _rng(seed) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def sample_params(surface: TSpline, n: int = 2000, *, seed=0,
                  include_knots: bool = True) -> np.ndarray:
    """Random parameters in the domain, plus (optionally) points on every knot line and
    the domain corners; shape (m, 2)."""
    rng = _rng(seed)
    (s0, s1), (t0, t1) = surface.domain
    lo = np.array([float(s0), float(t0)])
    hi = np.array([float(s1), float(t1)])
    pts = [lo + (hi - lo) * rng.random((n, 2))]
    if include_knots:
        su = np.unique([float(x) for x in surface.tmesh.s_knots])
        tv = np.unique([float(x) for x in surface.tmesh.t_knots])
        pts.append(np.stack([su, lo[1] + (hi[1] - lo[1]) * rng.random(len(su))], axis=1))
        pts.append(np.stack([lo[0] + (hi[0] - lo[0]) * rng.random(len(tv)), tv], axis=1))
        pts.append(np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]]))
    return np.concatenate(pts)


def model_size(surface: TSpline) -> float:
    """The size tolerances are relative to: the diagonal of the control points' bounding
    box (the geometry's own spread, unchanged by a translation); for a surface whose
    control points all coincide, their largest coordinate, or 1 at the origin."""
    cp = np.asarray(surface.control_points, dtype=float)
    if not cp.size:
        return 1.0
    diag = float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))
    if diag > 0:
        return diag
    return float(np.abs(cp).max()) or 1.0


def resolution(values: np.ndarray) -> float:
    """What evaluation cannot resolve at the coordinates' magnitude: 64 eps times the
    largest coordinate (a point is a sum of 16 rounded products)."""
    v = np.asarray(values, dtype=float)
    return 64 * _EPS * float(np.abs(v).max(initial=0.0))


def max_relative_deviation(a: TSpline, b: TSpline, params=None, *, seed=0) -> float:
    """``max |a(p) - b(p)| / model_size(a)`` over sample parameters (``params``, or
    :func:`sample_params` of ``a``)."""
    if params is None:
        params = sample_params(a, seed=seed)
    pa, pb = a.evaluate(params), b.evaluate(params)
    return float(np.abs(pa - pb).max() / model_size(a))


def max_deviation(a: TSpline, b: TSpline, *, n: int = 201, region=None,
                  chunk: int = 1 << 16) -> tuple[float, tuple[float, float]]:
    """Largest Euclidean distance ``|a(s, t) - b(s, t)|`` measured on a dense grid.

    A *measurement*: the maximum over an ``n x n`` uniform grid of the domain (or of
    ``region = (s0, s1, t0, t1)``) plus every knot line of both surfaces crossed with the
    grid, evaluated with :meth:`TSpline.evaluate`. It is a lower bound of the true
    maximum up to evaluation round-off; it shares no code with
    :func:`tsplines.deviation_bound`. Returns ``(value, (s, t))`` of the largest one.
    Raises :class:`tsplines.DomainError` when the domains differ.
    """
    if a.domain != b.domain:
        raise DomainError(f"max_deviation: the surfaces have different domains: "
                          f"{a.domain} and {b.domain}")
    (s0, s1), (t0, t1) = a.domain
    if region is None:
        region = (float(s0), float(s1), float(t0), float(t1))
    r0, r1, q0, q1 = (float(x) for x in region)
    gs, gt = np.linspace(r0, r1, n), np.linspace(q0, q1, n)

    def lines(values, lo, hi):
        v = np.unique([float(x) for x in values])
        return v[(v >= lo) & (v <= hi)]

    ks = lines(tuple(a.tmesh.s_knots) + tuple(b.tmesh.s_knots), r0, r1)
    kt = lines(tuple(a.tmesh.t_knots) + tuple(b.tmesh.t_knots), q0, q1)
    ss, tt = np.unique(np.concatenate([gs, ks])), np.unique(np.concatenate([gt, kt]))
    params = np.stack(np.meshgrid(ss, tt, indexing="ij"), axis=-1).reshape(-1, 2)
    best, where = -1.0, (r0, q0)
    for start in range(0, len(params), chunk):
        p = params[start:start + chunk]
        d = np.linalg.norm(a.evaluate(p) - b.evaluate(p), axis=1)
        k = int(np.argmax(d))
        if d[k] > best:
            best, where = float(d[k]), (float(p[k, 0]), float(p[k, 1]))
    return best, where


def assert_surfaces_equal(a: TSpline, b: TSpline, *, tol: float = 1e-12, params=None,
                          seed=0) -> None:
    """Assert that two surfaces agree at sample parameters within ``tol`` of
    :func:`model_size` of ``a``, plus the coordinates' :func:`resolution` (so translated
    copies of a model are held to the same relative standard as the original)."""
    if a.domain != b.domain:
        raise AssertionError(f"domains differ: {a.domain} != {b.domain}")
    if a.dim != b.dim:
        raise AssertionError(f"dimensions differ: {a.dim} != {b.dim}")
    if params is None:
        params = sample_params(a, seed=seed)
    pa, pb = a.evaluate(params), b.evaluate(params)
    size = model_size(a)
    dev = float(np.abs(pa - pb).max())
    if not dev <= tol * size + resolution(pa):
        raise AssertionError(f"surfaces differ by {dev / size:.3e} (relative to the model's "
                             f"size {size:.3e}), above tol={tol:.1e}")


def same_tspline(a: TSpline, b: TSpline, *, tol: float = 1e-12) -> bool:
    """``True`` when ``a`` and ``b`` are the same T-spline: the same blending functions
    (local knot vectors compared by value, which also fixes the anchors) with control
    points equal to ``tol`` of :func:`model_size` plus their :func:`resolution`, and
    weights equal to ``tol``.

    Two different T-meshes can infer exactly the same blending functions (an edge that
    no ray meets makes no difference), so this is the comparison to use when a mesh is
    reconstructed, e.g. by simplification; ``a.tmesh == b.tmesh`` is the stricter one.
    """
    def functions(x: TSpline) -> dict:
        # keyed by the knot vectors (by value): anchors in a clamped boundary strip share
        # their knot values but not their knot vectors
        S, T = x.tmesh.s_knots, x.tmesh.t_knots
        si, ti = x.tmesh.anchor_knot_indices
        return {(tuple(S[q] for q in s), tuple(T[q] for q in t)): k
                for k, (s, t) in enumerate(zip(si.tolist(), ti.tolist()))}
    fa, fb = functions(a), functions(b)
    if len(fa) != len(a) or len(fb) != len(b) or fa.keys() != fb.keys() or a.dim != b.dim:
        return False
    ia = np.array(list(fa.values()), dtype=np.int64)
    ib = np.array([fb[key] for key in fa], dtype=np.int64)
    allowed = tol * model_size(a) + resolution(a.control_points)
    return bool(np.abs(a.control_points[ia] - b.control_points[ib]).max(initial=0.0) <= allowed
                and np.abs(a.weights[ia] - b.weights[ib]).max(initial=0.0) <= tol)


def random_knot_vector(n_functions: int, *, seed=0, multiplicities=(1, 1, 1, 2, 3),
                       integer: bool = False) -> list[Fraction]:
    """A clamped cubic knot vector on [0, 1] with ``n_functions`` basis functions.

    Interior multiplicities are drawn from ``multiplicities`` (each 1, 2 or 3); knot values
    are random fractions with denominator 64 (at most 63 distinct interior values), or
    consecutive integers with ``integer=True`` (then the domain is ``[0, k + 1]``).
    ``n_functions == 4`` gives the Bezier knot vector ``[0]*4 + [1]*4``. Raises
    ``ValueError`` for ``n_functions < 4`` or a multiplicity outside 1..3.
    """
    rng = _rng(seed)
    if int(n_functions) < 4:
        raise ValueError(f"a clamped cubic knot vector has at least 4 basis functions, "
                         f"got n_functions={n_functions}")
    if not multiplicities or any(int(m) not in (1, 2, 3) for m in multiplicities):
        raise ValueError(f"interior multiplicities must be 1, 2 or 3, got {multiplicities!r}")
    n_interior = int(n_functions) - 4
    mult = []
    while sum(mult) < n_interior:
        mult.append(int(rng.choice(multiplicities)))
    if mult:
        mult[-1] -= sum(mult) - n_interior
    mult = [m for m in mult if m > 0]
    if not integer and len(mult) > 63:
        raise ValueError(f"{len(mult)} distinct interior knots do not fit denominator 64; "
                         "use integer=True")
    if integer:
        values = [Fraction(k + 1) for k in range(len(mult))]
        end = Fraction(len(mult) + 1)
    else:
        picks = rng.choice(np.arange(1, 64), len(mult), replace=False)
        values = sorted(Fraction(int(v), 64) for v in picks)
        end = Fraction(1)
    knots = [Fraction(0)] * 4
    for v, m in zip(values, mult):
        knots += [v] * m
    return knots + [end] * 4


def random_bspline(n_u: int = 6, n_v: int = 7, dim: int = 3, *, seed=0, rational: bool = False,
                   multiplicities=(1, 1, 1, 2, 3)) -> TSpline:
    """A random tensor-product B-spline (NURBS with ``rational=True``) as a T-spline."""
    rng = _rng(seed)
    ku = random_knot_vector(n_u, seed=rng, multiplicities=multiplicities)
    kv = random_knot_vector(n_v, seed=rng, multiplicities=multiplicities)
    cp = rng.normal(size=(n_u, n_v, dim))
    w = rng.uniform(0.5, 2.0, size=(n_u, n_v)) if rational else None
    return TSpline.from_bspline(ku, kv, cp, w)


def random_tmesh(n_s: int = 8, n_t: int = 8, *, seed=0, removals: int = 12,
                 multiplicities=(1,)) -> TMesh:
    """A random valid T-mesh: a tensor grid with random interior unit edges deleted.

    Each deletion is kept only if the mesh stays valid (no dangling edge, rectangular
    faces), so T-junctions of every orientation arise; AS and non-AS meshes both occur.
    A direction with 4 basis functions has no interior line: horizontal edges are then
    only removed when ``n_t > 4`` and vertical ones when ``n_s > 4`` (neither: the grid).
    """
    rng = _rng(seed)
    s = random_knot_vector(n_s, seed=rng, multiplicities=multiplicities)
    t = random_knot_vector(n_t, seed=rng, multiplicities=multiplicities)
    mesh = TMesh.from_grid(s, t)
    m, n = mesh.M, mesh.N
    if m < 8 and n < 8:  # no interior line in either direction
        return mesh
    return delete_random_edges(mesh, removals, seed=rng, tries=4 * removals)


def delete_random_edges(mesh: TMesh, count: int, *, seed=0, tries: int) -> TMesh:
    """``mesh`` with up to ``count`` random interior unit edges deleted, in at most
    ``tries`` attempts; a deletion is kept only if the mesh stays valid, and the frame
    lines stay complete. Horizontal and vertical edges are equally likely (only
    vertical ones when the mesh has no interior row, only horizontal ones when it has
    no interior column)."""
    rng = _rng(seed)
    m, n = mesh.M, mesh.N
    for _ in range(tries):
        if count <= 0:
            break
        if (rng.random() < 0.5 or m < 8) and n >= 8:
            j, i = int(rng.integers(4, n - 3)), int(rng.integers(3, m - 3))
            cand = mesh.without_segments(horizontal=[(j, i, i + 1)])
        else:
            i, j = int(rng.integers(4, m - 3)), int(rng.integers(3, n - 3))
            cand = mesh.without_segments(vertical=[(i, j, j + 1)])
        if cand != mesh and cand.is_valid():
            mesh = cand
            count -= 1
    return mesh


def random_tspline(n_s: int = 8, n_t: int = 8, dim: int = 3, *, seed=0, removals: int = 12,
                   rational: bool = False, multiplicities=(1,)) -> TSpline:
    """A random T-spline on :func:`random_tmesh` with random control points (and weights)."""
    rng = _rng(seed)
    mesh = random_tmesh(n_s, n_t, seed=rng, removals=removals, multiplicities=multiplicities)
    n = len(mesh.anchor_indices)
    w = rng.uniform(0.5, 2.0, size=n) if rational else None
    return TSpline(mesh, rng.normal(size=(n, dim)), w)


def random_insertion_case(seed: int):
    """``(surface, (s, t), insertion)``: a random B-spline (even seeds) or T-spline (odd
    seeds), rational for some seeds, and a successful :func:`tsplines.insert` at a random
    dyadic value on one of its knot lines; ``None`` when that insertion is refused (the
    round-trip cases of ``tests/test_cascade.py`` and ``bench/bench_round_trip.py``)."""
    from fractions import Fraction as F

    from .errors import RefinementError
    from .refinement import insert
    rng = np.random.default_rng(seed)
    if seed % 2 == 0:
        surf = random_bspline(int(rng.integers(5, 9)), int(rng.integers(5, 9)), 3, seed=seed,
                              multiplicities=(1,), rational=seed % 4 == 2)
    else:
        k = int(rng.integers(6, 9))
        surf = random_tspline(k, k, 3, seed=seed, removals=int(rng.integers(2, 16)),
                              rational=seed % 4 == 1)
    S, T = sorted(set(surf.tmesh.s_knots)), sorted(set(surf.tmesh.t_knots))
    if rng.random() < 0.5:
        pt = (S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 128)), 128))
    else:
        pt = (F(int(rng.integers(1, 128)), 128), T[int(rng.integers(1, len(T) - 1))])
    try:
        return surf, pt, insert(surf, *pt)
    except RefinementError:
        return None
