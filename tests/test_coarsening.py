"""Bottom-up coarsening within a tolerance (tsplines.coarsening) and the tolerance path of
simplify: guaranteed bounds against dense measurement, re-fitting that never increases the
bound, the tensor-grid screen of the exact phase against exact simplify, and tolerance
mode removing a superset of what exact mode removes."""

from __future__ import annotations

from collections import Counter
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tsplines
from tsplines import TSpline
from tsplines.coarsening import coarsen, refit_region
from tsplines.errors import FitError
from tsplines.simplification import tensor_removal_candidates
from tsplines.testing import max_deviation, random_bspline


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        yield
        return
    with threadpool_limits(1):
        yield


def smooth_bspline(n: int, seed: int, *, shift: float = 0.0, scale: float = 1.0) -> TSpline:
    """A smooth graph surface: uniform knots, x and y at the Greville points, z a random
    sum of waves there (so that points are removable within a tolerance)."""
    rng = np.random.default_rng(seed)
    knots = [0] * 3 + list(range(n - 2)) + [n - 3] * 3
    g = np.array([sum(knots[i + 1:i + 4]) / 3 for i in range(n)]) / (n - 3)
    X, Y = np.meshgrid(g, g, indexing="ij")
    a = rng.uniform(0.5, 3.0, size=(3, 2))
    z = sum(np.sin(a[k, 0] * X + k) * np.cos(a[k, 1] * Y) for k in range(3)) / 3
    cp = np.stack([X, Y, z], axis=-1) * scale + shift
    return TSpline.from_bspline(knots, knots, cp)


def diag(surface: TSpline) -> float:
    cp = surface.control_points
    return float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))


def frozen(surface: TSpline):
    return surface.control_points.copy(), surface.weights.copy(), surface.tmesh


def unchanged(surface: TSpline, copy) -> bool:
    cp, w, mesh = copy
    return (np.array_equal(surface.control_points, cp) and np.array_equal(surface.weights, w)
            and surface.tmesh == mesh)


# ------------------------------------------------------------------ coarsen
@settings(max_examples=4)
@given(seed=st.integers(0, 10_000), n=st.integers(7, 8), rel=st.sampled_from([1e-2, 1e-3]))
def test_coarsen_bound_covers_dense_deviation(seed, n, rel):
    ref = smooth_bspline(n, seed)
    tol = rel * diag(ref)
    before = frozen(ref)
    c = coarsen(ref, tol)
    assert unchanged(ref, before)
    assert c.surface.tmesh.is_valid()
    assert np.all(c.surface.weights == 1)
    measured, _ = max_deviation(ref, c.surface, n=101)
    independent = tsplines.deviation_bound(ref, c.surface).bound
    assert measured <= c.bound * (1 + 1e-12)
    assert c.bound <= tol
    assert independent <= tol
    assert len(c.surface) <= len(ref)


def test_coarsen_removes_within_a_loose_tolerance():
    ref = smooth_bspline(8, 3)
    c = coarsen(ref, 2e-2 * diag(ref))
    assert len(c.surface) < len(ref) - 10
    assert c.steps > 0 and c.evaluations >= c.steps


@pytest.mark.parametrize("shift, scale", [(1e6, 1.0), (0.0, 1e-6), (0.0, 1e6)])
def test_coarsen_translated_and_scaled_copies(shift, scale):
    base = smooth_bspline(7, 11)
    tol = 1e-2 * diag(base)
    c0 = coarsen(base, tol)
    moved = smooth_bspline(7, 11, shift=shift, scale=scale)
    c1 = coarsen(moved, tol * scale)
    assert len(c1.surface) == len(c0.surface)
    assert c1.surface.tmesh == c0.surface.tmesh
    measured, _ = max_deviation(moved, c1.surface, n=101)
    assert measured <= c1.bound * (1 + 1e-9) + 1e-12 * diag(moved)
    assert c1.bound <= tol * scale


def test_coarsen_refuses_rational_and_bad_input():
    rat = random_bspline(6, 6, seed=1, rational=True)
    with pytest.raises(FitError):
        coarsen(rat, 1e-2)
    ref = smooth_bspline(7, 0)
    for bad in (0.0, -1.0, float("nan"), "1e-3"):
        with pytest.raises(FitError):
            coarsen(ref, bad)
    with pytest.raises(FitError):
        coarsen(ref, 1e-2, priority="x")


# ------------------------------------------------------------------ re-fitting
@settings(max_examples=6)
@given(seed=st.integers(0, 10_000), noise=st.sampled_from([1e-3, 1e-2, 1e-1]),
       box=st.tuples(st.integers(2, 6), st.integers(0, 3), st.integers(2, 6), st.integers(0, 3)))
def test_refit_region_never_increases_the_deviation(seed, noise, box):
    ref = smooth_bspline(8, seed)
    rng = np.random.default_rng(seed)
    moved = ref.with_control_points(ref.control_points
                                    + noise * rng.normal(size=ref.control_points.shape))
    before = frozen(moved)
    i0, di, j0, dj = box
    out = refit_region(moved, ref, (i0, i0 + di, j0, j0 + dj))
    assert unchanged(moved, before)
    assert out.bound <= out.bound_before
    dense_before, _ = max_deviation(ref, moved, n=61)
    dense_after, _ = max_deviation(ref, out.surface, n=61)
    assert dense_before <= out.bound_before * (1 + 1e-12)
    assert dense_after <= out.bound * (1 + 1e-12)
    assert tsplines.deviation_bound(ref, out.surface).bound <= out.bound_before * (1 + 1e-9)
    assert (out.surface is moved) == (not out.improved)


# ------------------------------------------------------------------ the tensor screen
def _flagged_removable(surface: TSpline) -> bool:
    mask = tensor_removal_candidates(surface)
    m, n = surface.tmesh.M, surface.tmesh.N
    for i, j in np.argwhere(mask):
        r = (int(i) + 2, int(j) + 2)
        if r[0] in (2, 3, m - 3, m - 2) and r[1] in (2, 3, n - 3, n - 2):
            continue
        if tsplines.is_removable(surface, r):
            return True
    return False


@settings(max_examples=10)
@given(seed=st.integers(0, 10_000), planted=st.sampled_from(["none", "line", "part"]),
       rational=st.booleans())
def test_tensor_screen_decides_exact_simplify(seed, planted, rational):
    surf = random_bspline(6, 6, seed=seed, rational=rational, multiplicities=(1, 1, 2))
    if planted != "none":
        lined = tsplines.insert_knot_line(surf, s=Fraction(1, 3)).surface
        if planted == "part":  # only the lower rows stay removable on the new line
            cp = lined.control_points.copy()
            col = lined.tmesh.s_knots.index(Fraction(1, 3))
            for k, (i, j) in enumerate(lined.tmesh.anchor_indices.tolist()):
                if i == col and j > 4:
                    cp[k] += 0.3
            lined = lined.with_control_points(cp)
        surf = lined
    mask = tensor_removal_candidates(surf)
    assert mask is not None and mask.shape == (surf.tmesh.M - 3, surf.tmesh.N - 3)
    exact = tsplines.simplify(surf)
    if not _flagged_removable(surf):
        assert len(exact.removed) == 0
    if planted == "line":
        col = surf.tmesh.s_knots.index(Fraction(1, 3))
        assert mask[col - 2].all()
        assert len(exact.removed) > 0


def test_tensor_screen_only_for_tensor_grids():
    surf = tsplines.io.example("t_junctions")
    assert tensor_removal_candidates(surf) is None


def test_simplify_tol_takes_the_screen_on_a_grid_interpolant():
    x = y = np.linspace(0, 1, 17)  # 289 points: above COARSEN_MAX, the fit paths only
    z = np.sin(5 * x)[:, None] * np.cos(3 * y)[None, :]
    ref = tsplines.interpolate_grid(x, y, z)
    before = frozen(ref)
    res = tsplines.simplify(ref, tol=1e-3)
    assert unchanged(ref, before)
    assert res.rounds[0].name == "exact: tensor screen"
    assert res.path in ("fit", "fit+coarsen", "coarsen", "removal")
    assert res.max_deviation <= res.deviation_bound <= 1e-3
    measured, _ = max_deviation(ref, res.surface, n=151)
    assert measured <= res.deviation_bound * (1 + 1e-12)
    assert len(res.surface) < len(ref)


# ------------------------------------------------------------------ superset of exact
def _gone(surface: TSpline, result: TSpline) -> Counter:
    return Counter(a.knots for a in surface.anchors) - Counter(a.knots for a in result.anchors)


@pytest.mark.parametrize("name", ["paper_fig7"])  # tensor_grid and rational:
# tests/test_simplify.py::test_tolerance_superset_of_exact_on_examples
def test_tolerance_removes_a_superset_of_exact(name):
    surf = tsplines.io.example(name)
    tol = 1e-3 * diag(surf)
    before = frozen(surf)
    exact = tsplines.simplify(surf)
    approx = tsplines.simplify(surf, tol=tol)
    assert unchanged(surf, before)
    gone = _gone(surf, exact.surface)
    kept = Counter(a.knots for a in approx.surface.anchors)
    assert not (gone & kept), f"{name}: tolerance mode keeps what exact mode removed"
    assert len(approx.surface) <= len(exact.surface)
    assert approx.deviation_bound <= tol
    measured, _ = max_deviation(surf, approx.surface, n=101)
    assert measured <= approx.deviation_bound * (1 + 1e-9) + 1e-12 * diag(surf)


@settings(max_examples=4)
@given(seed=st.integers(0, 10_000))
def test_tolerance_superset_of_exact_on_refined_random_cases(seed):
    rng = np.random.default_rng(seed)
    surf = random_bspline(5, 6, seed=seed, multiplicities=(1,), rational=bool(seed % 2))
    for _ in range(3):
        s = Fraction(int(rng.integers(1, 32)), 32) * surf.tmesh.s_knots[-1]
        t = surf.tmesh.t_knots[int(rng.integers(4, len(surf.tmesh.t_knots) - 4))]
        try:
            surf = tsplines.insert(surf, s, t).surface
        except tsplines.TSplineError:
            pass
    exact = tsplines.simplify(surf)
    tol = 1e-3 * diag(surf)
    approx = tsplines.simplify(surf, tol=tol)
    kept = Counter(a.knots for a in approx.surface.anchors)
    assert not (_gone(surf, exact.surface) & kept)
    assert approx.deviation_bound <= tol
    measured, _ = max_deviation(surf, approx.surface, n=101)
    assert measured <= approx.deviation_bound * (1 + 1e-9) + 1e-12 * diag(surf)
