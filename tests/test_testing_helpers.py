"""The public helpers of ``tsplines.testing``."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsplines import TMesh, TSpline
from tsplines.knots import knot_vector_defects
from tsplines.testing import (assert_surfaces_equal, max_relative_deviation, model_size,
                              resolution, same_tspline, random_bspline,
                              random_knot_vector, random_tmesh, random_tspline, sample_params)


def multiplicities(knots):
    vals, counts = np.unique(np.array([float(k) for k in knots]), return_counts=True)
    return vals, counts


# ---------------------------------------------------------------- random_knot_vector
@settings(max_examples=40)
@given(n=st.integers(4, 40), seed=st.integers(0, 10**6),
       mult=st.sampled_from([(1,), (2,), (3,), (1, 2, 3), (1, 1, 1, 2, 3)]),
       integer=st.booleans())
def test_random_knot_vector_is_valid(n, seed, mult, integer):
    k = random_knot_vector(n, seed=seed, multiplicities=mult, integer=integer)
    assert len(k) == n + 4
    assert all(isinstance(x, Fraction) for x in k)
    assert knot_vector_defects(tuple(k), name="K") == []
    vals, counts = multiplicities(k)
    assert counts[0] == counts[-1] == 4
    # interior multiplicities come from the allowed set (the last one may be cut short)
    inner = counts[1:-1]
    assert all(1 <= c <= 3 for c in inner)
    assert all(c in mult for c in inner[:-1])
    if integer:
        assert all(x.denominator == 1 for x in k) and k[0] == 0 and k[-1] == len(inner) + 1
    else:
        assert k[0] == 0 and k[-1] == 1 and all(64 % x.denominator == 0 for x in k)


def test_random_knot_vector_deterministic_and_no_global_state():
    state = np.random.get_state()
    np.random.seed(123)
    a = random_knot_vector(12, seed=7)
    np.random.seed(456)
    b = random_knot_vector(12, seed=7)
    assert a == b and a != random_knot_vector(12, seed=8)
    g1, g2 = np.random.default_rng(3), np.random.default_rng(3)
    assert random_knot_vector(12, seed=g1) == random_knot_vector(12, seed=g2)
    # a Generator is advanced (consecutive calls differ)
    assert random_knot_vector(12, seed=g1) != random_knot_vector(12, seed=np.random.default_rng(3))
    np.random.set_state(state)


def test_random_knot_vector_edge_cases():
    assert random_knot_vector(4) == [0, 0, 0, 0, 1, 1, 1, 1]
    assert random_knot_vector(4, integer=True) == [0, 0, 0, 0, 1, 1, 1, 1]
    assert random_knot_vector(5, integer=True) == [0, 0, 0, 0, 1, 2, 2, 2, 2]
    with pytest.raises(ValueError, match="at least 4 basis functions"):
        random_knot_vector(3)
    with pytest.raises(ValueError, match="multiplicities must be 1, 2 or 3"):
        random_knot_vector(8, multiplicities=(1, 4))
    with pytest.raises(ValueError, match="denominator 64"):
        random_knot_vector(80, multiplicities=(1,))
    assert len(random_knot_vector(80, multiplicities=(1,), integer=True)) == 84


# ---------------------------------------------------------------- random_bspline
@settings(max_examples=20)
@given(n_u=st.integers(4, 9), n_v=st.integers(4, 9), dim=st.integers(1, 3),
       rational=st.booleans(), seed=st.integers(0, 10**6))
def test_random_bspline(n_u, n_v, dim, rational, seed):
    b = random_bspline(n_u, n_v, dim, seed=seed, rational=rational)
    assert isinstance(b, TSpline) and len(b) == n_u * n_v and b.dim == dim
    mesh = b.tmesh
    assert mesh == TMesh.from_grid(mesh.s_knots, mesh.t_knots)
    assert mesh.M == n_u + 3 and mesh.N == n_v + 3
    assert b.is_rational == rational
    if rational:
        assert (b.weights >= 0.5).all() and (b.weights <= 2.0).all()
    else:
        assert (b.weights == 1).all()
    again = random_bspline(n_u, n_v, dim, seed=seed, rational=rational)
    assert again.tmesh == mesh and (again.control_points == b.control_points).all()


# ---------------------------------------------------------------- random_tmesh / random_tspline
@settings(max_examples=30)
@given(n_s=st.integers(4, 9), n_t=st.integers(4, 9), seed=st.integers(0, 10**6),
       removals=st.integers(0, 20), mult=st.sampled_from([(1,), (1, 2, 3)]))
def test_random_tmesh(n_s, n_t, seed, removals, mult):
    mesh = random_tmesh(n_s, n_t, seed=seed, removals=removals, multiplicities=mult)
    assert mesh.is_valid()
    assert mesh.M == n_s + 3 and mesh.N == n_t + 3
    grid = TMesh.from_grid(mesh.s_knots, mesh.t_knots)
    # only edges removed, at most `removals` unit edges, frame lines untouched
    units = lambda segs: int((segs[:, 2] - segs[:, 1]).sum())
    gone = units(grid.horizontal) + units(grid.vertical) - units(mesh.horizontal) - units(mesh.vertical)
    assert 0 <= gone <= removals
    assert mesh.with_segments(grid.horizontal, grid.vertical) == grid
    assert mesh == random_tmesh(n_s, n_t, seed=seed, removals=removals, multiplicities=mult)
    if removals == 0:
        assert mesh == grid


def test_random_tmesh_really_removes_edges_and_varies():
    meshes = [random_tmesh(8, 8, seed=s, removals=10) for s in range(10)]
    assert all(m.t_junctions() for m in meshes)
    assert len(set(meshes)) == 10
    tj_bits = {bits for m in meshes for _, bits in m.t_junctions()}
    assert tj_bits == {1, 2, 4, 8}  # every orientation occurs


def test_random_tmesh_small_sizes():
    assert random_tmesh(4, 4, removals=5) == TMesh.from_grid([0] * 4 + [1] * 4, [0] * 4 + [1] * 4)
    m = random_tmesh(4, 8, seed=2, removals=5)
    assert m.is_valid() and m.vertical.tolist() == [[i, 0, m.N] for i in range(m.M + 1)]
    m = random_tmesh(8, 4, seed=2, removals=5)
    assert m.is_valid() and m.horizontal.tolist() == [[j, 0, m.M] for j in range(m.N + 1)]


@settings(max_examples=15)
@given(seed=st.integers(0, 10**6), dim=st.integers(1, 3), rational=st.booleans())
def test_random_tspline(seed, dim, rational):
    a = random_tspline(6, 7, dim, seed=seed, removals=8, rational=rational)
    assert a.tmesh.is_valid() and a.dim == dim and len(a) == len(a.tmesh.anchor_indices)
    assert a.is_rational == rational
    b = random_tspline(6, 7, dim, seed=seed, removals=8, rational=rational)
    assert a.tmesh == b.tmesh and (a.control_points == b.control_points).all()
    assert (a.weights == b.weights).all()


# ---------------------------------------------------------------- sample_params
def test_sample_params():
    s = random_tspline(6, 7, seed=3, removals=5, multiplicities=(1, 2))
    p = sample_params(s, 100, seed=1)
    (s0, s1), (t0, t1) = s.domain
    assert p.ndim == 2 and p.shape[1] == 2
    assert (p[:, 0] >= float(s0)).all() and (p[:, 0] <= float(s1)).all()
    assert (p[:, 1] >= float(t0)).all() and (p[:, 1] <= float(t1)).all()
    su = {float(x) for x in s.tmesh.s_knots}
    tv = {float(x) for x in s.tmesh.t_knots}
    assert su <= set(p[:, 0].tolist()) and tv <= set(p[:, 1].tolist())
    for corner in [(s0, t0), (s0, t1), (s1, t0), (s1, t1)]:
        assert (np.abs(p - np.array(corner, dtype=float)).sum(axis=1) == 0).any()
    assert len(p) == 100 + len(su) + len(tv) + 4
    assert (sample_params(s, 100, seed=1) == p).all()
    assert not (sample_params(s, 100, seed=2) == p).all()
    plain = sample_params(s, 50, seed=1, include_knots=False)
    assert plain.shape == (50, 2)
    s.evaluate(p)  # all inside the domain


# ---------------------------------------------------------------- comparisons
def test_max_relative_deviation_and_assert_surfaces_equal():
    a = random_tspline(6, 6, seed=5, removals=4)
    assert a.tmesh.is_analysis_suitable()  # partition of unity: a shift moves every point
    assert max_relative_deviation(a, a) == 0.0
    assert_surfaces_equal(a, a)
    b = a.with_control_points(a.control_points + 1e-3)
    cp = a.control_points
    size = float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))
    assert model_size(a) == size
    assert max_relative_deviation(a, b) == pytest.approx(1e-3 / size, rel=1e-8)
    assert_surfaces_equal(a, b, tol=2e-3 / size)
    with pytest.raises(AssertionError, match=r"surfaces differ by .* \(relative to the model's "
                       r"size .*\), above tol=1.0e-12"):
        assert_surfaces_equal(a, b)
    # explicit params are used
    only = np.array([[0.5, 0.5]])
    assert max_relative_deviation(a, b, only) == pytest.approx(1e-3 / size)


def test_tolerances_follow_the_model_not_the_origin():
    """The same relative error passes or fails alike at the origin and far from it; the
    coordinates' resolution is allowed on top."""
    a = random_tspline(6, 6, seed=5, removals=4)
    size = model_size(a)
    for offset in (0.0, 1e3, 1e6):
        far = a.with_control_points(a.control_points + offset)
        assert model_size(far) == pytest.approx(size, rel=1e-9)
        off = far.with_control_points(far.control_points + [0.0, 0.0, 1e-6 * size])
        with pytest.raises(AssertionError, match="surfaces differ"):
            assert_surfaces_equal(far, off)  # 1e-6 of the size is not 1e-12 anywhere
        assert_surfaces_equal(far, off, tol=2e-6)
        assert same_tspline(far, far) and not same_tspline(far, off)
        assert same_tspline(far, off, tol=2e-6)
    # a translated copy's own round-off (one ulp at 1e6) is within the resolution term
    far = a.with_control_points(a.control_points + 1e6)
    nudged = far.with_control_points(np.nextafter(far.control_points, np.inf))
    assert_surfaces_equal(far, nudged)
    assert resolution(far.control_points) > 0 and resolution(np.zeros(3)) == 0


def test_assert_surfaces_equal_domain_and_dimension():
    a = random_bspline(5, 5, 3, seed=1)
    knots = [0, 0, 0, 0, 1, 2, 2, 2, 2]
    other_domain = TSpline.from_bspline(knots, knots, np.zeros((5, 5, 3)))
    with pytest.raises(AssertionError, match="domains differ"):
        assert_surfaces_equal(a, other_domain)
    flat = TSpline(a.tmesh, a.control_points[:, :2])
    with pytest.raises(AssertionError, match="dimensions differ: 3 != 2"):
        assert_surfaces_equal(a, flat)


def test_same_surface_on_two_meshes_compares_equal():
    """A B-spline and the same surface with an extra knot line (refined by hand)."""
    ku = [0, 0, 0, 0, 1, 1, 1, 1]
    rng = np.random.default_rng(0)
    cp = rng.normal(size=(4, 4, 3))
    a = TSpline.from_bspline(ku, ku, cp)
    # insert s = 1/2 (Boehm): new control points along u
    k = 0.5
    alpha = [1.0, (k - 0) / 1, (k - 0) / 1, (k - 0) / 1, 0.0]  # single interior knot, all in (0, 1)
    new = np.empty((5, 4, 3))
    new[0] = cp[0]
    for i in (1, 2, 3):
        new[i] = alpha[i] * cp[i] + (1 - alpha[i]) * cp[i - 1]
    new[4] = cp[3]
    b = TSpline.from_bspline([0, 0, 0, 0, 0.5, 1, 1, 1, 1], ku, new)
    assert_surfaces_equal(a, b, tol=1e-14)


def test_same_tspline_compares_functions_not_meshes():
    import tsplines
    from tsplines.testing import same_tspline
    surface = random_bspline(7, 7, seed=4)
    mesh = surface.tmesh
    # a unit edge between two crossings: no ray meets its interior, so no blending
    # function changes when it goes (the two cells merge into one face)
    thinner = mesh.without_segments(horizontal=[(5, 5, 6)])
    assert thinner.is_valid() and thinner != mesh
    other = tsplines.TSpline(thinner, surface.control_points, surface.weights)
    assert same_tspline(surface, other) and same_tspline(other, surface)
    moved = surface.control_points.copy()
    moved[7, 1] += 1e-9
    assert not same_tspline(surface, tsplines.TSpline(mesh, moved))
    refined = tsplines.insert_knot_line(surface, s=Fraction(3, 7)).surface
    assert not same_tspline(surface, refined)  # other anchors
