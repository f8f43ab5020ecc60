"""Evaluation: the fast path (Bezier cells) against independent oracles.

* tensor-product surfaces against ``scipy.interpolate.NdBSpline`` (and one case against
  splinepy), homogeneous for NURBS;
* T-splines against the naive reference of ``tests/reference.py`` (Cox-de Boor on every
  anchor's knot quintuples, summed in homogeneous form).

One-sided conventions, checked below: on an interior knot line the fast path takes the cell
to the right (above), scipy's ``NdBSpline`` the interval ``t[l] <= x < t[l+1]`` (also the
right one) and the reference the half-open interval ``[k_a, k_a+1)`` (right); at the right
end of the domain all three take the left limit. So derivatives agree everywhere, C0 knot
lines (interior multiplicity 3) and the domain boundary included, and are compared there.
"""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import NdBSpline

import reference as ref
from tsplines import TMesh, TSpline
from tsplines.testing import random_knot_vector, random_tspline, sample_params

RTOL_SCIPY = 1e-13
RTOL_REF = 1e-12


def rel(a, b):
    """Relative deviation scaled by the oracle's magnitude (at least 1)."""
    return ref.rel_err(a, b)


def knot_params(ku, kv, rng, n_random=40):
    """Random params plus the full grid of distinct knot values (lines, corners, boundary)."""
    u = np.unique(np.array(ku, dtype=float))
    v = np.unique(np.array(kv, dtype=float))
    grid = np.stack(np.meshgrid(u, v, indexing="ij"), axis=-1).reshape(-1, 2)
    lo, hi = np.array([u[0], v[0]]), np.array([u[-1], v[-1]])
    on_s = np.stack([np.repeat(u, 3), rng.uniform(lo[1], hi[1], 3 * len(u))], axis=1)
    on_t = np.stack([rng.uniform(lo[0], hi[0], 3 * len(v)), np.repeat(v, 3)], axis=1)
    return np.concatenate([lo + (hi - lo) * rng.random((n_random, 2)), grid, on_s, on_t])


def scipy_nurbs(ku, kv, cp, w, params):
    """Points and first partials of a (rational) tensor B-spline by scipy, homogeneous."""
    t = (np.array(ku, dtype=float), np.array(kv, dtype=float))
    c = np.concatenate([cp * w[..., None], w[..., None]], axis=-1)
    spl = NdBSpline(t, c, 3)
    h, hs, ht = spl(params), spl(params, nu=(1, 0)), spl(params, nu=(0, 1))
    x = h[:, :-1] / h[:, -1:]
    ds = (hs[:, :-1] - x * hs[:, -1:]) / h[:, -1:]
    dt = (ht[:, :-1] - x * ht[:, -1:]) / h[:, -1:]
    return x, ds, dt


# ---------------------------------------------------------------- reference sanity
class TestReferenceBasis:
    """The oracle itself against known values and scipy's ``BSpline.basis_element``."""

    def test_uniform_values(self):
        k = [0, 1, 2, 3, 4]
        assert ref.basis_1d(k, 1.0, 4.0) == pytest.approx((1 / 6, 1 / 2), abs=1e-15)
        assert ref.basis_1d(k, 2.0, 4.0) == pytest.approx((2 / 3, 0.0), abs=1e-15)
        assert ref.basis_1d(k, 3.0, 4.0) == pytest.approx((1 / 6, -1 / 2), abs=1e-15)
        assert ref.basis_1d(k, 0.0, 4.0) == (0.0, 0.0)

    def test_clamped_ends_take_the_left_limit(self):
        assert ref.basis_1d([0, 0, 0, 0, 1], 0.0, 1.0) == (1.0, -3.0)
        assert ref.basis_1d([0, 1, 1, 1, 1], 1.0, 1.0) == (1.0, 3.0)  # right end: closed
        assert ref.basis_1d([0, 0, 1, 1, 1], 1.0, 1.0)[0] == 0.0
        assert ref.basis_1d([0, 1, 1, 1, 1], 1.0, 2.0) == (0.0, 0.0)  # interior: right piece

    @settings(max_examples=30)
    @given(seed=st.integers(0, 10**6))
    def test_against_scipy_basis_element(self, seed):
        from scipy.interpolate import BSpline
        rng = np.random.default_rng(seed)
        k = np.sort(rng.choice([0.0, 0.25, 0.5, 0.75, 1.0, 1.5], 5))
        if k[0] == k[4]:
            k[4] += 1.0
        b = BSpline.basis_element(k, extrapolate=False)
        xs = np.concatenate([rng.uniform(k[0], k[4], 20), k[:-1]])
        for x in xs:
            if x == k[4]:
                continue
            v, d = ref.basis_1d(k, x, np.inf)
            assert v == pytest.approx(float(np.nan_to_num(b(x))), abs=1e-14)
            if not np.any(k == x):  # scipy's derivative at a knot may take either side
                assert d == pytest.approx(float(b(x, nu=1)), rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------- tensor product vs scipy
@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n_u=st.integers(4, 9), n_v=st.integers(4, 9),
       dim=st.integers(1, 3), rational=st.booleans(),
       mult=st.sampled_from([(1,), (1, 2, 3), (2, 3), (3,)]))
def test_from_bspline_equals_scipy(seed, n_u, n_v, dim, rational, mult):
    rng = np.random.default_rng(seed)
    ku = random_knot_vector(n_u, seed=rng, multiplicities=mult)
    kv = random_knot_vector(n_v, seed=rng, multiplicities=mult)
    cp = rng.normal(size=(n_u, n_v, dim)) * 10 ** rng.uniform(-2, 2)
    w = rng.uniform(0.3, 3.0, size=(n_u, n_v)) if rational else np.ones((n_u, n_v))
    surface = TSpline.from_bspline(ku, kv, cp, w if rational else None)
    params = knot_params(ku, kv, rng)
    x, ds, dt = scipy_nurbs(ku, kv, cp, w, params)
    assert rel(surface.evaluate(params), x) <= RTOL_SCIPY
    fds, fdt = surface.derivatives(params)
    assert rel(fds, ds) <= RTOL_SCIPY
    assert rel(fdt, dt) <= RTOL_SCIPY
    assert surface.is_rational == rational


def test_interior_multiplicities_two_and_three_are_exercised():
    ku = [0, 0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.5, 0.75, 1, 1, 1, 1]  # C1 at 1/4, C0 at 1/2
    kv = [0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1]
    rng = np.random.default_rng(5)
    cp = rng.normal(size=(10, 7, 3))
    w = rng.uniform(0.5, 2, size=(10, 7))
    surface = TSpline.from_bspline(ku, kv, cp, w)
    params = knot_params(ku, kv, rng)
    x, ds, dt = scipy_nurbs(ku, kv, cp, w, params)
    assert rel(surface.evaluate(params), x) <= RTOL_SCIPY
    fds, fdt = surface.derivatives(params)
    assert rel(fds, ds) <= RTOL_SCIPY and rel(fdt, dt) <= RTOL_SCIPY


def test_one_sided_derivatives_at_c0_line_and_boundary():
    """The documented conventions: right-sided on an interior C0 line, left limit at the end."""
    ku = [0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1]
    kv = [0, 0, 0, 0, 1, 1, 1, 1]
    rng = np.random.default_rng(1)
    surface = TSpline.from_bspline(ku, kv, rng.normal(size=(7, 4, 2)))
    h = 1e-7
    at = surface.derivatives([[0.5, 0.3]])[0]
    right = surface.derivatives([[0.5 + h, 0.3]])[0]
    left = surface.derivatives([[0.5 - h, 0.3]])[0]
    assert np.abs(at - right).max() < 1e-5 < np.abs(at - left).max()
    end = surface.derivatives([[1.0, 0.3]])[0]
    assert np.abs(end - surface.derivatives([[1.0 - h, 0.3]])[0]).max() < 1e-5
    # the value is continuous across the C0 line
    assert rel(surface.evaluate([[0.5 - 1e-12, 0.3]]), surface.evaluate([[0.5, 0.3]])) < 1e-10
    # scipy follows the same convention
    x, ds, _ = scipy_nurbs(ku, kv, surface.control_points.reshape(7, 4, 2), np.ones((7, 4)),
                           np.array([[0.5, 0.3], [1.0, 0.3]]))
    assert rel(np.vstack([at, end]), ds) <= RTOL_SCIPY


def test_from_bspline_equals_splinepy():
    splinepy = pytest.importorskip("splinepy")
    ku = [0, 0, 0, 0, 0.2, 0.5, 0.5, 0.8, 1, 1, 1, 1]
    kv = [0, 0, 0, 0, 0.3, 0.3, 0.3, 0.6, 1, 1, 1, 1]
    rng = np.random.default_rng(11)
    cp = rng.normal(size=(8, 8, 3))
    w = rng.uniform(0.5, 2.0, size=(8, 8))
    surface = TSpline.from_bspline(ku, kv, cp, w)
    # splinepy: first parametric direction runs fastest
    nurbs = splinepy.NURBS(degrees=[3, 3], knot_vectors=[ku, kv],
                           control_points=cp.transpose(1, 0, 2).reshape(-1, 3),
                           weights=w.T.reshape(-1, 1))
    params = np.concatenate([rng.random((50, 2)), [[0, 0], [1, 1], [0.5, 0.3], [0.2, 1.0]]])
    assert rel(surface.evaluate(params), nurbs.evaluate(params)) <= RTOL_SCIPY
    inner = rng.random((30, 2))  # away from knot lines: no one-sided question
    fds, fdt = surface.derivatives(inner)
    assert rel(fds, nurbs.derivative(inner, orders=[1, 0])) <= 1e-12
    assert rel(fdt, nurbs.derivative(inner, orders=[0, 1])) <= 1e-12


def test_bspline_anchor_layout():
    ku = random_knot_vector(6, seed=3)
    kv = random_knot_vector(5, seed=4)
    cp = np.arange(6 * 5 * 2, dtype=float).reshape(6, 5, 2)
    surface = TSpline.from_bspline(ku, kv, cp)
    for (i, j), row in zip(surface.tmesh.anchor_indices.tolist(), surface.control_points):
        assert (row == cp[i - 2, j - 2]).all()
    # the B-spline's corner points are interpolated (clamped ends)
    corners = surface.evaluate([[0, 0], [1, 1], [0, 1], [1, 0]])
    np.testing.assert_allclose(corners, [cp[0, 0], cp[-1, -1], cp[0, -1], cp[-1, 0]], atol=1e-13)


# ---------------------------------------------------------------- T-splines vs the reference
HAND = {"stem": ref.hand_mesh_stem, "crossing": ref.hand_mesh_crossing,
        "crossing_as": ref.hand_mesh_crossing_as, "strip": ref.hand_mesh_strip,
        "grid": lambda: TMesh.from_grid(ref.HAND_S, ref.HAND_T)}


def check_against_reference(surface, params):
    x, ds, dt = ref.reference_surface(surface, params)
    assert rel(surface.evaluate(params), x) <= RTOL_REF
    fds, fdt = surface.derivatives(params)
    assert rel(fds, ds) <= RTOL_REF
    assert rel(fdt, dt) <= RTOL_REF
    R = surface.basis_matrix(params)
    assert isinstance(R, sp.csr_array) and R.shape == (len(params), len(surface))
    assert rel(R @ surface.control_points, x) <= RTOL_REF
    np.testing.assert_allclose(R.sum(axis=1), 1.0, rtol=0, atol=1e-13)
    assert rel(R.toarray(), ref.reference_rational_basis(surface, params)) <= RTOL_REF
    return x


@pytest.mark.parametrize("name", sorted(HAND))
@pytest.mark.parametrize("rational", [False, True])
def test_hand_meshes_against_reference(name, rational):
    mesh = HAND[name]()
    rng = np.random.default_rng(len(name))
    n = len(mesh.anchor_indices)
    surface = TSpline(mesh, rng.normal(size=(n, 3)), rng.uniform(0.5, 2, n) if rational else None)
    check_against_reference(surface, sample_params(surface, 150, seed=2))


@pytest.mark.parametrize("name", ["stem", "crossing_as", "strip", "grid"])
def test_partition_of_unity_on_hand_as_meshes(name):
    mesh = HAND[name]()
    assert mesh.is_analysis_suitable()
    surface = TSpline(mesh, np.zeros((len(mesh.anchor_indices), 1)))
    params = sample_params(surface, 300, seed=4)
    B, Bs, Bt = ref.basis_values(surface, params)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(Bs.sum(axis=1), 0.0, rtol=0, atol=1e-12)
    # the fast path's basis matrix is normalised; equal to the raw B_k it shows sum B_k = 1
    assert np.abs(surface.basis_matrix(params).toarray() - B).max() <= 1e-13
    assert (B >= -1e-15).all()


def test_partition_of_unity_on_random_as_meshes():
    """The first 25 random AS meshes with T-junctions (sizes, removals, multiplicities vary)."""
    from tsplines.testing import random_tmesh
    found = 0
    for seed in range(300):
        rng = np.random.default_rng(seed)
        mesh = random_tmesh(int(rng.integers(5, 9)), int(rng.integers(5, 9)), seed=rng,
                            removals=int(rng.integers(2, 7)),
                            multiplicities=[(1,), (1, 2, 3)][seed % 2])
        if not (mesh.is_analysis_suitable() and mesh.t_junctions()):
            continue
        found += 1
        surface = TSpline(mesh, np.zeros((len(mesh.anchor_indices), 1)))
        params = sample_params(surface, 40, seed=seed)
        B, _, _ = ref.basis_values(surface, params)
        np.testing.assert_allclose(B.sum(axis=1), 1.0, rtol=0, atol=1e-13)
        assert np.abs(surface.basis_matrix(params).toarray() - B).max() <= 1e-13
        if found == 25:
            break
    assert found == 25


def test_why_the_domain_boundary_lines_are_frame_lines():
    """A gap of two units in the boundary row 3 leaves column 5 with one boundary anchor:
    the mesh is AS by its extensions but loses the partition of unity, so validate()
    rejects it (frame row 3 must be complete)."""
    from types import SimpleNamespace
    grid = TMesh.from_grid(ref.HAND_S, ref.HAND_T)
    mesh = grid.without_segments(horizontal=[(3, 4, 6)])
    assert [(d.kind, d.location) for d in mesh.validate()] == [("frame", ("row", 3))]
    assert mesh.is_analysis_suitable() and mesh.anchor_position(5, 3) is None
    params = np.array([[2.0, 0.0], [2.0, 0.01], [1.5, 0.2], [3.0, 0.5]])
    B, _, _ = ref.basis_values(SimpleNamespace(tmesh=mesh), params)
    assert np.abs(B.sum(axis=1) - 1).max() > 0.1
    B, _, _ = ref.basis_values(SimpleNamespace(tmesh=grid), params)
    assert np.abs(B.sum(axis=1) - 1).max() < 1e-15


def test_t_junctions_in_the_frame_do_not_matter():
    """Column 5 misses its unit between the frame rows 1 and 2: valid, and (unlike primer
    section 3's 'extend every T-junction') not an interior T-junction: no blending function
    sees it, the surface is the B-spline's."""
    grid = TMesh.from_grid(ref.HAND_S, ref.HAND_T)
    mesh = grid.without_segments(vertical=[(5, 1, 2)])
    assert mesh.is_valid() and mesh.t_junctions() == [] and mesh.extensions() == []
    brute = ref.brute_t_junctions(*ref.mesh_topology(mesh))
    assert ((5, 1), "up") in brute and ((5, 2), "down") in brute
    assert (mesh.anchor_indices == grid.anchor_indices).all()
    for a, b in zip(mesh.knot_indices(), grid.knot_indices()):
        assert (a == b).all()
    cp = np.random.default_rng(0).normal(size=(len(grid.anchor_indices), 3))
    p = sample_params(TSpline(grid, cp), 50)
    assert rel(TSpline(mesh, cp).evaluate(p), TSpline(grid, cp).evaluate(p)) == 0.0


@settings(max_examples=40)
@given(seed=st.integers(0, 10**6), n_s=st.integers(4, 8), n_t=st.integers(4, 8),
       removals=st.integers(0, 14), dim=st.integers(1, 3), rational=st.booleans(),
       mult=st.sampled_from([(1,), (1, 2, 3), (3,)]))
def test_random_tsplines_against_reference(seed, n_s, n_t, removals, dim, rational, mult):
    surface = random_tspline(n_s, n_t, dim, seed=seed, removals=removals, rational=rational,
                             multiplicities=mult)
    params = sample_params(surface, 25, seed=seed)
    check_against_reference(surface, params)


def test_non_as_meshes_lose_the_partition_of_unity_sometimes():
    """Not a property of the code but of the mathematics: the fast path still agrees."""
    from tsplines.testing import random_tmesh
    lost = 0
    for seed in range(40):
        mesh = random_tmesh(7, 7, seed=seed, removals=12)
        if mesh.is_analysis_suitable():
            continue
        surface = TSpline(mesh, np.zeros((len(mesh.anchor_indices), 1)))
        params = sample_params(surface, 40, seed=seed)
        B, _, _ = ref.basis_values(surface, params)
        if np.abs(B.sum(axis=1) - 1).max() > 1e-9:
            lost += 1
            R = surface.basis_matrix(params).toarray()
            assert rel(R, B / B.sum(axis=1, keepdims=True)) <= RTOL_REF
    assert lost >= 1


# ---------------------------------------------------------------- shapes, normals, immutability
def test_shapes_of_results():
    surface = random_tspline(6, 6, 3, seed=1, removals=4)
    p = sample_params(surface, 12, seed=0, include_knots=False).reshape(3, 4, 2)
    assert surface.evaluate(p).shape == (3, 4, 3)
    ds, dt = surface.derivatives(p)
    assert ds.shape == dt.shape == (3, 4, 3)
    assert surface.normals(p).shape == (3, 4, 3)
    assert surface.evaluate(p[0, 0]).shape == (3,)
    assert surface.evaluate(np.empty((0, 2))).shape == (0, 3)
    assert rel(surface.evaluate(p).reshape(-1, 3), surface.evaluate(p.reshape(-1, 2))) == 0.0
    assert surface.basis_matrix(p[0]).shape == (4, len(surface))


def test_normals_are_unit_and_orthogonal():
    surface = random_tspline(6, 6, 3, seed=2, removals=5, rational=True)
    p = sample_params(surface, 50, seed=1, include_knots=False)
    n = surface.normals(p)
    ds, dt = surface.derivatives(p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-13)
    assert np.abs(np.einsum("ij,ij->i", n, ds)).max() < 1e-10 * np.abs(ds).max()
    assert np.abs(np.einsum("ij,ij->i", n, dt)).max() < 1e-10 * np.abs(dt).max()
    cross = np.cross(ds, dt)
    assert (np.einsum("ij,ij->i", n, cross) > 0).all()


def test_degenerate_normal_is_nan():
    ku = [0, 0, 0, 0, 1, 1, 1, 1]
    cp = np.zeros((4, 4, 3))
    cp[..., 0] = np.arange(4)[:, None]  # no t-dependence: dP/dt = 0
    surface = TSpline.from_bspline(ku, ku, cp)
    assert np.isnan(surface.normals([[0.5, 0.5]])).all()


@settings(max_examples=15)
@given(seed=st.integers(0, 10**6), rational=st.booleans())
def test_inputs_not_mutated_and_not_shared(seed, rational):
    rng = np.random.default_rng(seed)
    mesh = random_tspline(6, 6, seed=seed, removals=6).tmesh
    n = len(mesh.anchor_indices)
    cp = rng.normal(size=(n, 3))
    w = rng.uniform(0.5, 2, n) if rational else None
    cp0 = cp.copy()
    w0 = None if w is None else w.copy()
    surface = TSpline(mesh, cp, w)
    p = sample_params(surface, 20, seed=seed)
    p0 = p.copy()
    before = surface.evaluate(p)
    ds0, _ = surface.derivatives(p)
    surface.basis_matrix(p)
    assert (cp == cp0).all() and (w is None or (w == w0).all()) and (p == p0).all()
    # later changes to the inputs do not reach the surface
    cp += 100.0
    if w is not None:
        w *= 3.0
    assert (surface.evaluate(p) == before).all()
    assert (surface.derivatives(p)[0] == ds0).all()
    assert not np.shares_memory(surface.control_points, cp)
    with pytest.raises(ValueError):
        surface.control_points[0, 0] = 1.0
    with pytest.raises(ValueError):
        surface.weights[0] = 1.0
    # from_bspline: likewise
    ku = random_knot_vector(5, seed=rng)
    grid = rng.normal(size=(5, 5, 2))
    g0 = grid.copy()
    b = TSpline.from_bspline(ku, ku, grid)
    v = b.evaluate([[0.3, 0.7]])
    grid[:] = 0
    assert (b.evaluate([[0.3, 0.7]]) == v).all() and (g0 != 0).any()
