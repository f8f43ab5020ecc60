"""Lazy per-block evaluation (tsplines.cells): blocks built on demand, single cells for a
few points, a bounded cache: all give bit-identical results to one block holding the
whole grid and to the whole-surface extraction matrix, and agree with the naive
reference evaluator on translated and rescaled copies."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from tsplines import TSpline
from tsplines.cells import BlockCells
from tsplines.testing import random_bspline, random_tspline, sample_params


def cells_of(surface, **kw):
    si, ti = surface.tmesh.anchor_knot_indices
    return BlockCells(surface.tmesh.s_knots, surface.tmesh.t_knots, si, ti,
                      surface.control_points, surface.weights, **kw)


def whole(surface):
    """One block holding the whole grid, everything cached."""
    return cells_of(surface, block=1 << 20, budget=1 << 40)


def params_of(surface, n, seed):
    return sample_params(surface, n, seed=seed)


CONFIGS = [{"block": 1, "budget": 0}, {"block": 2, "budget": 1 << 40},
           {"block": 3, "budget": 4096}, {"block": 5, "budget": 0},
           {"block": 32, "budget": 1 << 40}]


def assert_identical(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


@settings(max_examples=25)
@given(seed=st.integers(0, 10**6), n_s=st.integers(4, 9), n_t=st.integers(4, 9),
       removals=st.integers(0, 14), rational=st.booleans(), order=st.integers(0, 1),
       mult=st.sampled_from([(1,), (1, 2, 3), (3,)]))
def test_blocks_on_demand_equal_the_whole_grid_bit_for_bit(seed, n_s, n_t, removals, rational,
                                                           order, mult):
    surface = random_tspline(n_s, n_t, 3, seed=seed, removals=removals, rational=rational,
                             multiplicities=mult)
    p = params_of(surface, 60, seed)
    expect = whole(surface).contract(p, order)
    for kw in CONFIGS:
        c = cells_of(surface, **kw)
        assert_identical(c.contract(p, order), expect)
        # a second call reads the cache (or rebuilds): the same again
        assert_identical(c.contract(p, order), expect)
        # a few points: only the cells they need (the FEW path)
        assert_identical(cells_of(surface, **kw).contract(p[:3], order),
                         [x[:3] for x in expect])


@pytest.mark.parametrize("seed", range(4))
def test_block_coefficients_equal_the_extraction_matrix(seed):
    """The coefficients of every cell equal the whole-surface extraction matrix applied
    to the control points (the former evaluation path), bit for bit."""
    surface = random_tspline(8, 9, 2, seed=seed, removals=10, rational=seed % 2 == 1,
                             multiplicities=(1, 2))
    for kw in CONFIGS:
        table = cells_of(surface, **kw).full_table()
        assert np.array_equal(table, surface._cell_bezier)


def test_few_point_cells_equal_the_block_rows():
    surface = random_bspline(12, 11, 3, seed=3, rational=True)
    c = cells_of(surface, block=4)
    for bid in range(c.n_blocks):
        full = c.build_block(bid)
        some = np.array([0, 3, 5, len(full) - 1])
        some = np.unique(some[some < len(full)])
        assert np.array_equal(c.build_cells(bid, some), full[some])


def test_cache_stays_within_budget_and_results_do_not_depend_on_it():
    surface = random_bspline(40, 35, 3, seed=5, multiplicities=(1, 2))
    p = params_of(surface, 3000, 5)
    expect = whole(surface).contract(p, 1)
    one_block = cells_of(surface, block=4).build_block(0).nbytes
    for budget in (0, one_block, 7 * one_block + 1, 1 << 40):
        c = cells_of(surface, block=4, budget=budget)
        assert_identical(c.contract(p, 1), expect)
        assert c._cached_bytes <= budget
        assert_identical(c.contract(p, 1), expect)
        assert c._cached_bytes <= budget


@pytest.mark.parametrize("shift,scale", [(0.0, 1.0), (1e6, 1.0), (1e9, 1.0), (0.0, 1e-6),
                                         (0.0, 1e6), (1e9, 1e-6)])
@pytest.mark.parametrize("seed", range(3))
def test_lazy_evaluation_against_reference_on_translated_and_scaled_copies(seed, shift, scale):
    base = random_tspline(8, 8, 3, seed=seed, removals=12, rational=seed == 1,
                          multiplicities=(1, 2))
    cp = np.asarray(base.control_points) * scale + shift
    surface = TSpline(base.tmesh, cp, base.weights)
    p = params_of(surface, 40, seed)
    B, Bs, Bt = ref.basis_values(surface, p)  # Cox-de Boor on every anchor
    hom = surface.homogeneous_control_points
    expect = [B @ hom, Bs @ hom, Bt @ hom]
    spread = float(np.linalg.norm(hom.max(axis=0) - hom.min(axis=0)))
    # the float resolution of the coordinates (|P| eps per term) plus 1e-12 of the spread
    size = float(np.abs(hom).max())
    # derivatives: the same over the narrowest cell (sum dB_k P_k cancels the shift)
    knots = np.unique(np.r_[np.array(surface.tmesh.s_knots, dtype=float),
                            np.array(surface.tmesh.t_knots, dtype=float)])
    h_min = float(np.diff(knots).min())
    eps = np.finfo(float).eps
    tols = (1e-12 * spread + 64 * eps * size, 1e-10 * spread + 1024 * eps * size / h_min,
            1e-10 * spread + 1024 * eps * size / h_min)
    for kw in CONFIGS[:3]:
        got = cells_of(surface, **kw).contract(p, 1)
        for g, e, tol in zip(got, expect, tols):
            assert np.abs(g - e).max() <= tol
    # the surface's own evaluate goes through the same lazy path
    assert np.array_equal(surface.evaluate(p), whole(surface).contract(p)[0][:, :-1]
                          / whole(surface).contract(p)[0][:, -1:])


def test_min_denominator_equals_the_extraction_matrix_value():
    surface = random_tspline(9, 8, 3, seed=11, removals=8, rational=True)
    ext = surface._extraction
    expect = float((ext.matrix @ surface.homogeneous_control_points[:, -1]).min())
    assert surface.min_denominator() == expect
    for kw in CONFIGS:
        assert cells_of(surface, **kw).min_weight_coefficient() == expect


def test_a_fresh_surface_evaluates_few_points_without_building_every_block():
    rng = np.random.default_rng(2)
    knots = [0] * 4 + list(range(1, 117)) + [117] * 4
    kv = [0] * 4 + list(range(1, 112)) + [112] * 4
    surface = TSpline.from_bspline(knots, kv, rng.normal(size=(120, 115, 3)))
    p = params_of(surface, 5, 2)[:5]
    surface.evaluate(p)
    cells = surface._cells
    assert cells._full is None and not cells._cache  # only single cells were built
    assert np.array_equal(surface.evaluate(p), whole(surface).contract(p)[0][:, :-1]
                          / whole(surface).contract(p)[0][:, -1:])


# ---------------------------------------------------------------- element count (info)
def test_element_count_equals_the_extraction_on_random_meshes():
    from tsplines.bezier import bezier_extraction, element_count
    from tsplines.testing import random_tmesh
    seen_non_as = seen_as = 0
    for seed in range(30):
        mesh = random_tmesh(7, 7, seed=seed, removals=4 + seed % 12,
                            multiplicities=((1,), (1, 2), (1, 2, 3))[seed % 3])
        count = element_count(mesh)  # before the extraction is cached
        assert count == len(bezier_extraction(mesh))
        seen_as += mesh.is_analysis_suitable()
        seen_non_as += not mesh.is_analysis_suitable()
    assert seen_as and seen_non_as  # both branches were exercised


@pytest.mark.parametrize("name", ["hand_mesh_stem", "hand_mesh_crossing", "hand_mesh_crossing_as",
                                  "hand_mesh_strip"])
def test_element_count_on_hand_meshes(name):
    from tsplines.bezier import bezier_extraction, element_count
    mesh = getattr(ref, name)()
    mesh = getattr(mesh, "tmesh", mesh)
    assert element_count(mesh) == len(bezier_extraction(mesh))
