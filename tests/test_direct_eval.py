"""Direct evaluation of tensor-grid blocks (tsplines.cells, ``BlockCells(direct=True)``):
points summed from 1D basis values and the control points instead of per-cell Bézier
coefficients. Checked against the naive reference evaluator (Cox-de Boor on every anchor)
and scipy's NdBSpline at 1e-12 of the model's spread, on random T-splines (mixed tensor
and general blocks) and B-splines, rational included, and on translated and rescaled
copies; and against the Bézier path, which it equals up to rounding."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
import tsplines.cells
from test_evaluation import scipy_nurbs
from tsplines import TSpline
from tsplines.cells import BlockCells
from tsplines.testing import random_bspline, random_knot_vector, random_tspline, sample_params

EPS = np.finfo(float).eps
COPIES = [(0.0, 1.0), (1e6, 1.0), (0.0, 1e-6), (0.0, 1e6), (1e6, 1e-6)]


def cells_of(surface, **kw):
    si, ti = surface.tmesh.anchor_knot_indices
    return BlockCells(surface.tmesh.s_knots, surface.tmesh.t_knots, si, ti,
                      surface.control_points, surface.weights, **kw)


def copy_of(surface, shift, scale):
    return TSpline(surface.tmesh, np.asarray(surface.control_points) * scale + shift,
                   surface.weights)


def reference_homogeneous(surface, p):
    B, Bs, Bt = ref.basis_values(surface, p)
    hom = surface.homogeneous_control_points
    return [B @ hom, Bs @ hom, Bt @ hom], hom


def tolerances(surface, hom):
    """1e-12 of the spread plus the coordinates' float resolution; derivatives the same
    over the narrowest cell (as tests/test_lazy_cells.py)."""
    spread = float(np.linalg.norm(hom.max(axis=0) - hom.min(axis=0)))
    size = float(np.abs(hom).max())
    knots = np.unique(np.r_[np.array(surface.tmesh.s_knots, dtype=float),
                            np.array(surface.tmesh.t_knots, dtype=float)])
    h_min = float(np.diff(knots).min())
    return (1e-12 * spread + 64 * EPS * size,
            1e-10 * spread + 1024 * EPS * size / h_min,
            1e-10 * spread + 1024 * EPS * size / h_min)


def assert_close_to_reference(surface, cells, p):
    expect, hom = reference_homogeneous(surface, p)
    got = cells.contract(p, 1)
    for g, e, tol in zip(got, expect, tolerances(surface, hom)):
        assert np.abs(g - e).max() <= tol
    return got


def kinds(cells):
    """(tensor blocks, general blocks) of a BlockCells with points in every block."""
    t = sum(cells.tensor_block(b) is not None for b in range(cells.n_blocks))
    return t, cells.n_blocks - t


@settings(max_examples=20, derandomize=True, deadline=None)
@given(seed=st.integers(0, 10**6), n_s=st.integers(4, 9), n_t=st.integers(4, 9),
       removals=st.integers(0, 14), rational=st.booleans(), block=st.sampled_from([1, 2, 3, 32]),
       mult=st.sampled_from([(1,), (1, 2, 3), (3,)]), copy=st.sampled_from(COPIES))
def test_direct_path_against_reference_on_random_tsplines(seed, n_s, n_t, removals, rational,
                                                          block, mult, copy):
    base = random_tspline(n_s, n_t, 3, seed=seed, removals=removals, rational=rational,
                          multiplicities=mult)
    surface = copy_of(base, *copy)
    p = sample_params(surface, 50, seed=seed)
    c = cells_of(surface, block=block, budget=0, direct=True)
    assert_close_to_reference(surface, c, p)
    # a second call reads the remembered tensor blocks: the same values
    again = cells_of(surface, block=block, budget=0, direct=True)
    again.contract(p, 0)
    for x, y in zip(again.contract(p, 1), c.contract(p, 1)):
        assert np.array_equal(x, y)


def test_mixed_meshes_use_both_kinds_of_blocks():
    """T-splines whose anchors are not one tensor grid: some blocks are tensor grids,
    some are not (at least 4 such meshes); both kinds evaluate to the reference. (A
    random T-mesh may still be one grid, its anchors every pair of their s and t
    quintuples; those are skipped here.)"""
    mixed = 0
    for seed in range(12):
        surface = random_tspline(9, 9, 3, seed=seed, removals=10, rational=seed % 2 == 0,
                                 multiplicities=(1, 2))
        c = cells_of(surface, block=1, budget=0, direct=True)
        if c.whole_tensor() is not None:
            continue
        tensor, general = kinds(c)
        assert general > 0
        assert_close_to_reference(surface, c, sample_params(surface, 200, seed=seed))
        mixed += tensor > 0
    assert mixed >= 4


@pytest.mark.parametrize("copy", COPIES)
@pytest.mark.parametrize("seed", range(4))
def test_bsplines_are_one_grid_and_match_scipy(seed, copy, monkeypatch):
    """A B-spline (NURBS for odd seeds) is one tensor grid; with a cache too small for its
    coefficients the surface evaluates it directly; points and partials as scipy's."""
    monkeypatch.setattr(tsplines.cells, "CACHE_BYTES", 0)
    shift, scale = copy
    rng = np.random.default_rng(seed)
    ku = random_knot_vector(9, seed=rng, multiplicities=(1, 1, 2, 3))
    kv = random_knot_vector(8, seed=rng, multiplicities=(1, 2))
    cp = rng.normal(size=(9, 8, 3)) * scale + shift
    w = rng.uniform(0.5, 2.0, size=(9, 8)) if seed % 2 else np.ones((9, 8))
    surface = TSpline.from_bspline(ku, kv, cp, w)
    assert surface._cells.direct and surface._cells.whole_tensor() is not None
    p = sample_params(surface, 300, seed=seed)
    x, ds, dt = scipy_nurbs(ku, kv, cp, w, p)
    assert ref.close(surface.evaluate(p), x)
    gs, gt = surface.derivatives(p)
    h = float(np.diff(np.unique(np.r_[np.array(ku, float), np.array(kv, float)])).min())
    for g, e in ((gs, ds), (gt, dt)):  # partials: the resolution over the narrowest cell
        assert np.abs(g - e).max() <= 1e-10 * ref.spread(e) + ref.resolution(x) / h
    # the same surface through the Bézier path: equal up to rounding
    bezier = cells_of(surface, budget=1 << 40).contract(p, 0)[0]
    direct = surface._cells.contract(p, 0)[0]
    assert np.abs(direct - bezier).max() <= 64 * EPS * np.abs(bezier).max()


@pytest.mark.parametrize("seed", range(3))
def test_direct_path_equals_the_bezier_path_up_to_rounding(seed):
    surface = random_bspline(12, 11, 3, seed=seed, rational=seed == 1)
    p = sample_params(surface, 400, seed=seed)
    bezier = cells_of(surface, block=1 << 20, budget=1 << 40).contract(p, 1)
    for block in (1, 4, 32):
        direct = cells_of(surface, block=block, budget=0, direct=True).contract(p, 1)
        for d, b in zip(direct, bezier):
            assert np.abs(d - b).max() <= 64 * EPS * np.abs(b).max()


def test_surface_chooses_direct_only_when_the_coefficients_do_not_fit(monkeypatch):
    surface = random_tspline(8, 8, 3, seed=4, removals=9, rational=True)
    assert not surface._cells.direct  # fits the default cache: the Bézier path, as before
    monkeypatch.setattr(tsplines.cells, "CACHE_BYTES", 1024)
    fresh = TSpline(surface.tmesh, surface.control_points, surface.weights)
    assert fresh._cells.direct
    p = sample_params(fresh, 100, seed=4)
    x, ds, dt = ref.reference_surface(fresh, p)
    assert ref.close(fresh.evaluate(p), x)
    gs, gt = fresh.derivatives(p)
    assert ref.close(gs, ds, 1e-10) and ref.close(gt, dt, 1e-10)
    n = fresh.normals(p)
    assert np.abs(np.einsum("nc,nc->n", n, gs)).max() <= 1e-10 * np.abs(gs).max()


@pytest.mark.parametrize("seed", range(5))
def test_grid_knot_indices_are_the_anchor_quintuples_of_a_full_grid(seed):
    """TMesh.grid_knot_indices (one row's and one column's crossings) gives every
    anchor's quintuples of a full grid (repeated knots included), in anchor order, and
    None for a T-mesh with T-junctions."""
    surface = random_bspline(5 + seed, 9 - seed, 2, seed=seed, multiplicities=(1, 2, 3))
    mesh = surface.tmesh
    si, ti = mesh.grid_knot_indices()
    anchors = mesh.anchor_indices
    full_si, full_ti = mesh.anchor_knot_indices
    assert np.array_equal(full_si, si[anchors[:, 0] - 2])
    assert np.array_equal(full_ti, ti[anchors[:, 1] - 2])
    assert np.array_equal((anchors[:, 0] - 2) * (mesh.N - 3) + anchors[:, 1] - 2,
                          np.arange(len(anchors)))
    tmesh = random_tspline(8, 8, seed=seed, removals=6).tmesh
    if len(tmesh.t_junctions()):
        assert tmesh.grid_knot_indices() is None


@pytest.mark.parametrize("seed", range(4))
def test_grid_mode_equals_per_anchor_set_up(seed):
    """BlockCells given the per-line quintuples of a full grid: the Bézier path bit for
    bit as with every anchor's quintuples (its per-anchor rows are made from the lines'),
    the same bound of the denominator, and the direct path within rounding."""
    surface = random_bspline(10, 9, 3, seed=seed, rational=seed % 2 == 1,
                             multiplicities=(1, 2, 3))
    mesh = surface.tmesh
    p = sample_params(surface, 150, seed=seed)
    full = cells_of(surface, block=3, budget=1 << 40)
    expect = full.contract(p, 1)
    line = mesh.grid_knot_indices()
    for direct in (False, True):
        c = BlockCells(mesh.s_knots, mesh.t_knots, None, None, surface.control_points,
                       surface.weights, block=3, budget=1 << 40, direct=direct, grid=line)
        got = c.contract(p, 1)
        for g, e in zip(got, expect):
            if direct:
                assert np.abs(g - e).max() <= 64 * EPS * np.abs(e).max()
            else:
                assert np.array_equal(g, e)
        assert c.min_weight_coefficient() == full.min_weight_coefficient()
    assert_close_to_reference(surface, c, p)


@pytest.mark.parametrize("copy", COPIES)
@pytest.mark.parametrize("seed", range(2))
def test_window_table_path_matches_the_reference_and_the_16_column_kernel(seed, copy,
                                                                         monkeypatch):
    """A whole tensor grid evaluates through its window table (the grid contracted in t,
    tsplines.cells.window_contract); with the table refused (WINDOW_BYTES 0)
    through the 16-column kernel: both match the naive reference, values and partials,
    rational included, on translated and rescaled copies, and their values each other up
    to a few ulp of the coordinates."""
    shift, scale = copy
    base = random_bspline(10, 9, 3, seed=seed, rational=seed % 2 == 1)
    surface = copy_of(base, shift, scale)
    p = sample_params(surface, 150, seed=seed)
    windowed = cells_of(surface, budget=0, direct=True)
    assert windowed.window_table(windowed.whole_tensor()) is not None
    got = assert_close_to_reference(surface, windowed, p)
    monkeypatch.setattr(tsplines.cells, "WINDOW_BYTES", 0)
    plain = cells_of(surface, budget=0, direct=True)
    assert plain.window_table(plain.whole_tensor()) is None
    other = assert_close_to_reference(surface, plain, p)
    size = 64 * EPS * float(np.abs(surface.homogeneous_control_points).max())
    assert np.abs(got[0] - other[0]).max() <= size  # values: a few ulp of the coordinates


def test_window_table_of_a_grid_whose_anchors_are_not_in_grid_order():
    """The anchors of a B-spline given in a shuffled order: the whole tensor grid is found
    through a gather (not the identity), and the window path gives the same values and
    partials as the anchors in order, up to rounding."""
    surface = random_bspline(9, 8, 3, seed=5, rational=True)
    si, ti = surface.tmesh.anchor_knot_indices
    order = np.random.default_rng(5).permutation(len(si))
    shuffled = BlockCells(surface.tmesh.s_knots, surface.tmesh.t_knots, si[order], ti[order],
                          surface.control_points[order], surface.weights[order],
                          budget=0, direct=True)
    whole = shuffled.whole_tensor()
    assert whole is not None and not whole[0].identity
    assert shuffled.window_table(whole) is not None
    p = sample_params(surface, 200, seed=5)
    got = assert_close_to_reference(surface, shuffled, p)
    plain = cells_of(surface, budget=0, direct=True).contract(p, 1)
    for g, e, tol in zip(got, plain, tolerances(surface, surface.homogeneous_control_points)):
        assert np.abs(g - e).max() <= tol
