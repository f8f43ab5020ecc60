"""Local refinement keeps the surface exactly (issue: local refinement)."""

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, strategies as st
from scipy.interpolate import BSpline, NdBSpline

import tsplines
from tsplines.refinement import insert, insert_knot_line, refinement_matrix
from reference import close
from tsplines.testing import (assert_surfaces_equal, max_relative_deviation, random_bspline,
                              random_tspline, sample_params)


def _scipy_surface(knots_u, knots_v, cp, w=None):
    """Homogeneous NdBSpline oracle of a tensor-product surface."""
    tu = np.array([float(x) for x in knots_u])
    tv = np.array([float(x) for x in knots_v])
    if w is None:
        w = np.ones(cp.shape[:2])
    h = np.concatenate([cp * w[..., None], w[..., None]], axis=2)
    spl = NdBSpline((tu, tv), h, 3)
    return lambda p: (lambda q: q[:, :-1] / q[:, -1:])(spl(p))


def _random_edge_point(surface, rng):
    """(s, t) on an existing knot line, with the other coordinate random (dyadic)."""
    S = sorted(set(surface.tmesh.s_knots))
    T = sorted(set(surface.tmesh.t_knots))
    if rng.random() < 0.5:
        return S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 128)), 128)
    return F(int(rng.integers(1, 128)), 128), T[int(rng.integers(1, len(T) - 1))]


# ---------------------------------------------------------------------- tensor product
@pytest.mark.parametrize("seed", range(6))
def test_knot_line_equals_bspline_knot_insertion(seed):
    rng = np.random.default_rng(seed)
    surf = random_bspline(6, 7, 3, seed=seed, rational=bool(seed % 2))
    value = F(int(rng.integers(1, 64)), 64)
    axis = seed % 2
    res = insert_knot_line(surf, **({"s": value} if axis == 0 else {"t": value}))
    mesh = surf.tmesh
    ku = np.array([float(x) for x in mesh.s_knots])
    kv = np.array([float(x) for x in mesh.t_knots])
    n_u, n_v = len(ku) - 4, len(kv) - 4
    h = surf.homogeneous_control_points.reshape(n_u, n_v, -1)
    if axis == 0:
        ref = BSpline(ku, h, 3).insert_knot(float(value)).c
    else:
        ref = np.swapaxes(BSpline(kv, np.swapaxes(h, 0, 1), 3).insert_knot(float(value)).c, 0, 1)
    got = res.surface.homogeneous_control_points.reshape(ref.shape)
    assert close(got, ref, 1e-13)
    assert len(res.inserted) == (n_v if axis == 0 else n_u)
    assert res.added == ()


def test_knot_line_raises_multiplicity_up_to_three():
    surf = random_bspline(7, 6, 2, seed=3, multiplicities=(1,))
    value = next(x for x in surf.tmesh.s_knots[4:-4])
    one = insert_knot_line(surf, s=value).surface
    two = insert_knot_line(one, s=value).surface
    assert_surfaces_equal(surf, two)
    with pytest.raises(tsplines.RefinementError, match="more than 3"):
        insert_knot_line(two, s=value)


def test_knot_line_agrees_with_splinepy():
    splinepy = pytest.importorskip("splinepy")
    surf = random_bspline(5, 5, 3, seed=11, multiplicities=(1,))
    ku = [float(x) for x in surf.tmesh.s_knots]
    kv = [float(x) for x in surf.tmesh.t_knots]
    # splinepy orders control points with the first parametric direction fastest
    cp = surf.control_points.reshape(5, 5, 3).transpose(1, 0, 2).reshape(-1, 3)
    ref = splinepy.BSpline(degrees=[3, 3], knot_vectors=[ku, kv], control_points=cp)
    ref.insert_knots(0, [0.3])
    res = insert_knot_line(surf, s=0.3).surface
    got = res.control_points.reshape(6, 5, 3).transpose(1, 0, 2).reshape(-1, 3)
    assert np.abs(got - ref.control_points).max() < 1e-13


# ---------------------------------------------------------------------- local insertion
@pytest.mark.parametrize("rational", [False, True])
def test_insert_on_bspline_matches_scipy_of_original(rational):
    surf = random_bspline(7, 7, 3, seed=5, rational=rational, multiplicities=(1, 2))
    mesh = surf.tmesh
    n_u, n_v = len(mesh.s_knots) - 4, len(mesh.t_knots) - 4
    w = surf.weights.reshape(n_u, n_v) if rational else None
    oracle = _scipy_surface(mesh.s_knots, mesh.t_knots, surf.control_points.reshape(n_u, n_v, 3), w)
    rng = np.random.default_rng(1)
    current = surf
    for _ in range(6):
        s, t = _random_edge_point(current, rng)
        try:
            current = insert(current, s, t).surface
        except tsplines.RefinementError:
            continue
        p = sample_params(current, 500, seed=2)
        ref = oracle(p)
        assert close(current.evaluate(p), ref)
    assert len(current) > len(surf)


def test_insert_reports_the_point_and_extra_anchors():
    knots = [0, 0, 0, 0, 1, 2, 3, 4, 5, 5, 5, 5]
    surf = tsplines.TSpline.from_bspline(knots, knots, np.random.default_rng(0).random((8, 8, 3)))
    res = insert(surf, F(5, 2), 2)
    # a new column s = 5/2 at index 6; the stem goes down across the face to row t = 1
    assert [a.index for a in res.inserted] == [(6, 5)]
    assert [a.knots for a in res.added] == [(F(5, 2), F(1))]
    assert res.added_by_refinement == ()
    assert len(res.surface) == len(surf) + 2
    assert_surfaces_equal(surf, res.surface)
    up = insert(surf, F(5, 2), 2, direction="+t")
    assert [a.knots for a in up.added] == [(F(5, 2), F(3))]
    assert_surfaces_equal(surf, up.surface)


def test_insert_that_needs_an_extra_point():
    """[S04] violation 2 (the situation of Wang & Zheng's Fig. 6): refining one function
    puts a term where the mesh has no anchor, so the loop adds a control point."""
    mesh = tsplines.testing.random_tmesh(7, 7, seed=5, removals=4)
    n = len(mesh.anchor_indices)
    surf = tsplines.TSpline(mesh, np.random.default_rng(5).normal(size=(n, 3)))
    res = insert(surf, F(43, 128), F(5, 8))
    assert [a.index for a in res.inserted] == [(5, 6)]
    assert {a.index for a in res.added_by_refinement} == {(4, 4), (5, 5)}
    assert_surfaces_equal(surf, res.surface)
    assert res.surface.tmesh.is_valid()


@given(seed=st.integers(0, 10_000), rational=st.booleans(), steps=st.integers(1, 6))
def test_random_insertion_sequences_keep_the_surface(seed, rational, steps):
    rng = np.random.default_rng(seed)
    surf = random_tspline(7, 7, 3, seed=seed, removals=int(rng.integers(0, 6)), rational=rational)
    current = surf
    for _ in range(steps):
        s, t = _random_edge_point(current, rng)
        try:
            res = insert(current, s, t)
        except tsplines.RefinementError:
            continue
        new = res.surface
        assert new.tmesh.is_valid()
        assert max_relative_deviation(current, new) <= 1e-12
        # every anchor owns exactly one function: the refinement matrix reproduces the
        # old blending functions from the new ones at sample points
        p = sample_params(current, 200, seed=seed)
        b_old = current.basis_matrix(p) if not rational else None
        if b_old is not None and np.allclose(current.basis_matrix(p).sum(axis=1), 1):
            mat = refinement_matrix(current, new)
            h_new = mat @ current.homogeneous_control_points
            assert np.abs(h_new - new.homogeneous_control_points).max() < 1e-12
        current = new
    assert max_relative_deviation(surf, current) <= 1e-12


@given(seed=st.integers(0, 10_000))
def test_unit_weights_stay_one_when_the_result_is_analysis_suitable(seed):
    rng = np.random.default_rng(seed)
    surf = random_bspline(6, 6, 3, seed=seed, multiplicities=(1,))
    current = surf
    for _ in range(3):
        s, t = _random_edge_point(current, rng)
        try:
            current = insert(current, s, t).surface
        except tsplines.RefinementError:
            continue
        if current.tmesh.is_analysis_suitable():
            assert np.abs(current.weights - 1).max() < 1e-14


def test_refinement_matrix_over_several_insertions_and_rejects_non_refinements():
    surf = random_bspline(6, 6, 3, seed=8)
    rng = np.random.default_rng(8)
    current = surf
    for _ in range(4):
        s, t = _random_edge_point(current, rng)
        try:
            current = insert(current, s, t).surface
        except tsplines.RefinementError:
            pass
    mat = refinement_matrix(surf, current)
    assert mat.shape == (len(current), len(surf))
    got = mat @ surf.homogeneous_control_points
    assert np.abs(got - current.homogeneous_control_points).max() < 1e-12
    with pytest.raises(tsplines.RefinementError, match="not a refinement"):
        refinement_matrix(current, surf)


def test_keep_analysis_suitable_refuses():
    knots = [0, 0, 0, 0, 1, 2, 3, 4, 4, 4, 4]
    mesh = tsplines.TMesh.from_grid(knots, knots)
    surf = tsplines.TSpline(mesh, np.random.default_rng(0).random((len(mesh.anchor_indices), 3)))
    first = insert(surf, F(3, 2), 2, direction="+t").surface
    assert first.tmesh.is_analysis_suitable()
    refused = accepted = 0
    for s in (F(k, 2) for k in range(1, 8)):
        for t in range(1, 4):
            for point in ((s, F(t)), (F(t), s)):
                try:
                    free = insert(first, *point)
                except tsplines.RefinementError:
                    continue  # not an edge point, or already a vertex
                if free.surface.tmesh.is_analysis_suitable():
                    kept = insert(first, *point, keep_analysis_suitable=True)
                    assert kept.surface.tmesh == free.surface.tmesh
                    accepted += 1
                else:
                    with pytest.raises(tsplines.RefinementError, match="non-AS"):
                        insert(first, *point, keep_analysis_suitable=True)
                    refused += 1
    assert refused > 0 and accepted > 0


# ---------------------------------------------------------------------- bad input
@pytest.fixture
def grid_surface():
    knots = [0, 0, 0, 0, 1, 2, 3, 3, 3, 3]
    return tsplines.TSpline.from_bspline(knots, knots, np.random.default_rng(4).random((6, 6, 3)))


@pytest.mark.parametrize("s, t, message", [
    (5, 1, "strictly inside the domain"),
    (0, 1, "strictly inside the domain"),
    (1, 3, "strictly inside the domain"),
    (1, 1, "already a control point"),
    (F(1, 2), F(1, 2), "inside a face"),
])
def test_insert_bad_points(grid_surface, s, t, message):
    before = grid_surface.control_points.copy()
    with pytest.raises(tsplines.RefinementError, match=message):
        insert(grid_surface, s, t)
    assert np.array_equal(grid_surface.control_points, before)
    assert grid_surface.control_points.flags.writeable is False


def test_insert_nan_and_bad_direction(grid_surface):
    with pytest.raises(tsplines.KnotError, match="not finite"):
        insert(grid_surface, float("nan"), 1)
    with pytest.raises(tsplines.RefinementError, match="direction"):
        insert(grid_surface, F(1, 2), 1, direction="up")
    with pytest.raises(tsplines.RefinementError, match="runs along t"):
        insert(grid_surface, F(1, 2), 1, direction="+s")
    with pytest.raises(tsplines.RefinementError, match="exactly one"):
        insert_knot_line(grid_surface)


def test_insertion_result_pickles_with_its_matrix():
    import pickle
    surface = random_bspline(6, 6, seed=2)
    res = insert(surface, F(1, 3), surface.tmesh.t_knots[5])
    back = pickle.loads(pickle.dumps(res))
    assert (back.matrix != res.matrix).nnz == 0
    assert back.surface.tmesh == res.surface.tmesh and back.added == res.added


def test_refinement_matrix_where_splitting_in_s_first_leaves_a_stray_piece():
    """Seed 6 of the random insertion sequences (found by hypothesis): on this mesh, not
    analysis-suitable, an old function split in s first leaves a piece no anchor of the
    refined mesh carries, split in t first it does not. ``refinement_matrix`` then refines
    each old function in the order that works: the insertion's own exact matrix, which
    maps the control points exactly, also for moved and rescaled copies."""
    rng = np.random.default_rng(6)
    surf = random_tspline(7, 7, 3, seed=6, removals=int(rng.integers(0, 6)), rational=False)
    steps = []
    for _ in range(3):
        s, t = _random_edge_point(surf, rng)
        try:
            res = insert(surf, s, t)
        except tsplines.RefinementError:
            continue
        steps.append((surf, res))
        surf = res.surface
    old, res = steps[-1]
    assert not old.tmesh.is_analysis_suitable()
    mat = refinement_matrix(old, res.surface)
    np.testing.assert_array_equal(mat.toarray(), res.matrix.toarray())
    for shift, scale in ((0.0, 1.0), (1e6, 1.0), (0.0, 1e-6), (1e9, 1e6)):
        a = tsplines.TSpline(old.tmesh, old.control_points * scale + shift)
        b = tsplines.TSpline(res.surface.tmesh, res.surface.control_points * scale + shift)
        got = mat @ a.homogeneous_control_points
        spread = np.ptp(b.control_points, axis=0).max()
        assert np.abs(got - b.homogeneous_control_points)[:, :-1].max() <= 1e-12 * spread + 64 * np.spacing(abs(shift) + spread)
