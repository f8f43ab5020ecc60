"""Bézier extraction per element (tsplines.bezier)."""

from fractions import Fraction as F

import numpy as np
import pytest

import tsplines
from tsplines import testing as tt
from mesh_cases import AS_SURFACE, NON_AS_SURFACE, SPLIT_MESH, find_seed  # noqa: F401
from tsplines.bezier import (BezierExtraction, bernstein, bezier_extraction, extended_tmesh,
                             extraction_row)


# ---------------------------------------------------------------- helpers
def exact_basis(knots, x):
    """Cox-de Boor in exact arithmetic, half-open intervals, 0/0 = 0."""
    k = [F(v) for v in knots]
    x = F(x)
    n = [F(1) if k[a] <= x < k[a + 1] else F(0) for a in range(4)]
    for p in (1, 2, 3):
        new = []
        for a in range(4 - p):
            left = (x - k[a]) / (k[a + p] - k[a]) * n[a] if k[a + p] != k[a] else F(0)
            right = ((k[a + p + 1] - x) / (k[a + p + 1] - k[a + 1]) * n[a + 1]
                     if k[a + p + 1] != k[a + 1] else F(0))
            new.append(left + right)
        n = new
    return n[0]


def exact_bernstein(u):
    u = F(u)
    return [(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u * u * (1 - u), u ** 3]




def surfaces():
    rng = np.random.default_rng(11)
    split = tsplines.TSpline(SPLIT_MESH, rng.normal(size=(len(SPLIT_MESH.anchor_indices), 3)),
                             rng.uniform(0.5, 2, len(SPLIT_MESH.anchor_indices)))
    return {
        "as": AS_SURFACE,
        "non-as": NON_AS_SURFACE,
        "split": split,
        "bspline": tt.random_bspline(7, 6, seed=2),
        "nurbs-repeated": tt.random_bspline(9, 8, seed=5, rational=True,
                                            multiplicities=(1, 2, 3)),
        "non-as-repeated": tt.random_tspline(11, 11, seed=8, removals=14,
                                             multiplicities=(1, 2, 3)),
    }


SURFACES = surfaces()


# ---------------------------------------------------------------- 1D rows
def test_primer_example_rows_exact():
    rows = [extraction_row([0, 1, 2, 3, 4], k, k + 1) for k in range(4)]
    assert rows == [
        (0, 0, 0, F(1, 6)),
        (F(1, 6), F(1, 3), F(2, 3), F(2, 3)),
        (F(2, 3), F(2, 3), F(1, 3), F(1, 6)),
        (F(1, 6), 0, 0, 0),
    ]
    assert all(isinstance(c, F) for r in rows for c in r)


@pytest.mark.parametrize("knots", [
    [0, 1, 2, 3, 4], [0, 0, 0, 0, 1], [0, 0, 0, 1, 2], [0, 0, 1, 1, 2], [0, 1, 1, 1, 2],
    [0, F(1, 3), F(1, 3), 2, 5], [F(1, 7), F(2, 7), 1, 1, 1], [0, 1, 1, 1, 1],
    [-2, F(-1, 2), 0, 3, 4],
])
def test_extraction_row_equals_the_polynomial_piece(knots):
    vals = sorted(set(F(k) for k in knots))
    for a, b in zip(vals, vals[1:]):
        row = extraction_row(knots, a, b)
        for u in (F(1, 5), F(1, 2), F(5, 7), F(9, 10)):
            x = a + (b - a) * u
            assert sum(c * bb for c, bb in zip(row, exact_bernstein(u))) == exact_basis(knots, x)


def test_extraction_row_subinterval_of_a_knot_span():
    # an element may be smaller than a knot span (e.g. split by another function's knots)
    row = extraction_row([0, 1, 2, 3, 4], F(1, 4), F(3, 4))
    for u in (F(0), F(1, 3), F(1)):
        x = F(1, 4) + F(1, 2) * u
        value = sum(c * b for c, b in zip(row, exact_bernstein(u)))
        assert value == exact_basis([0, 1, 2, 3, 4], x)


def test_extraction_row_errors():
    with pytest.raises(tsplines.DomainError, match="contains a knot"):
        extraction_row([0, 1, 2, 3, 4], 0, 2)
    with pytest.raises(tsplines.DomainError, match="inside the support"):
        extraction_row([0, 1, 2, 3, 4], 3, 5)
    with pytest.raises(tsplines.GeometryError, match="5 non-decreasing"):
        extraction_row([0, 2, 1, 3, 4], 0, 1)


# ---------------------------------------------------------------- elements
@pytest.mark.parametrize("name", sorted(SURFACES))
def test_element_patches_equal_the_surface(name):
    surface = SURFACES[name]
    ext = bezier_extraction(surface)
    q = ext.bezier_points(surface)
    assert q.shape == (len(ext.elements), 16, surface.dim + 1)
    rng = np.random.default_rng(1)
    # strictly inside the element: on a knot line the surface uses the cell right/above
    local = np.vstack([rng.random((6, 2)), [[1e-9, 1e-9], [1 - 1e-9, 1 - 1e-9], [0.5, 0.5]]])
    bb = (bernstein(local[:, 1])[:, :, None] * bernstein(local[:, 0])[:, None, :]).reshape(-1, 16)
    worst = 0.0
    size, res = tt.model_size(surface), tt.resolution(surface.control_points)
    for e in ext.elements:
        h = bb @ q[e.index]
        ref = surface.evaluate(e.to_parameter(local))
        worst = max(worst, float(np.abs(h[:, :-1] / h[:, -1:] - ref).max()))
    assert worst <= 1e-12 * size + res, worst
    # the independent evaluation path of BezierExtraction
    p = tt.sample_params(surface, 300, seed=4)
    dev = np.abs(ext.evaluate(surface, p) - surface.evaluate(p)).max()
    assert dev <= 1e-12 * size + res


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_elements_tile_the_domain(name):
    surface = SURFACES[name]
    ext = bezier_extraction(surface)
    (s0, s1), (t0, t1) = surface.domain
    assert sum(e.area for e in ext.elements) == (s1 - s0) * (t1 - t0)
    for e in ext.elements:
        assert e.area > 0
        assert s0 <= e.s[0] < e.s[1] <= s1 and t0 <= e.t[0] < e.t[1] <= t1
    els = ext.elements
    for a in range(len(els)):
        for b in range(a + 1, len(els)):
            ea, eb = els[a], els[b]
            overlap = (ea.s[0] < eb.s[1] and eb.s[0] < ea.s[1]
                       and ea.t[0] < eb.t[1] and eb.t[0] < ea.t[1])
            assert not overlap, (ea, eb)


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_every_function_is_one_polynomial_on_every_element(name):
    surface = SURFACES[name]
    mesh = surface.tmesh
    ext = bezier_extraction(surface)
    si, ti = mesh.knot_indices()
    S, T = mesh.s_knots, mesh.t_knots
    for e in ext.elements:
        listed = set(e.functions)
        assert list(e.functions) == sorted(listed)
        for k in range(len(si)):
            ks = [S[x] for x in si[k]]
            kt = [T[x] for x in ti[k]]
            meets = ks[0] < e.s[1] and ks[4] > e.s[0] and kt[0] < e.t[1] and kt[4] > e.t[0]
            assert meets == (k in listed)
            if meets:
                assert not any(e.s[0] < x < e.s[1] for x in ks)
                assert not any(e.t[0] < x < e.t[1] for x in kt)


@pytest.mark.parametrize("name", ["as", "bspline", "nurbs-repeated"])
def test_rows_sum_to_one_and_match_basis_matrix(name):
    surface = SURFACES[name]
    ext = bezier_extraction(surface)
    for e in ext.elements:
        exact = e.exact_matrix()
        assert [sum(col) for col in zip(*exact)] == [1] * 16  # partition of unity
        assert np.array_equal(e.matrix, np.array([[float(c) for c in r] for r in exact]))
    # the blending functions at the element centres, through the rows and through the surface
    unit = tsplines.TSpline(surface.tmesh, surface.control_points)
    centres = np.array([e.to_parameter([0.5, 0.5]) for e in ext.elements])
    basis = unit.basis_matrix(centres).toarray()
    bb = (bernstein(0.5)[:, None] * bernstein(0.5)[None, :]).reshape(16)
    for e in ext.elements:
        row = np.zeros(basis.shape[1])
        row[list(e.functions)] = e.matrix @ bb
        assert np.allclose(row, basis[e.index], atol=1e-14, rtol=0)


def test_as_mesh_needs_no_split_and_elements_are_extended_faces():
    ext = bezier_extraction(AS_SURFACE)
    assert ext.n_split == 0
    assert not any(e.split for e in ext.elements)
    ext_mesh = extended_tmesh(AS_SURFACE.tmesh)
    assert ext.extended == ext_mesh
    # each element is a face: no extended-mesh edge crosses its interior
    for e in ext.elements:
        i0, i1, j0, j1 = e.face
        for j, a, b in ext_mesh.horizontal.tolist():
            assert not (j0 < j < j1 and a < i1 and b > i0)
        for i, a, b in ext_mesh.vertical.tolist():
            assert not (i0 < i < i1 and a < j1 and b > j0)


def test_non_as_split_fallback():
    ext = bezier_extraction(SPLIT_MESH)
    assert not SPLIT_MESH.is_analysis_suitable()
    assert ext.n_split == 2
    split = [e for e in ext.elements if e.split]
    assert split
    # the split pieces of one face tile that face
    S, T = SPLIT_MESH.s_knots, SPLIT_MESH.t_knots
    for face in {e.face for e in split}:
        i0, i1, j0, j1 = face
        pieces = [e for e in split if e.face == face]
        assert len(pieces) >= 2
        assert sum(e.area for e in pieces) == (S[i1] - S[i0]) * (T[j1] - T[j0])
        # unsplit, the face would hold a knot of a function that meets it
        si, ti = SPLIT_MESH.knot_indices()
        cut = False
        for k in range(len(si)):
            ks, kt = [S[x] for x in si[k]], [T[x] for x in ti[k]]
            if ks[0] < S[i1] and ks[4] > S[i0] and kt[0] < T[j1] and kt[4] > T[j0]:
                cut |= any(S[i0] < x < S[i1] for x in ks) or any(T[j0] < x < T[j1] for x in kt)
        assert cut
    rng = np.random.default_rng(2)
    surface = tsplines.TSpline(SPLIT_MESH, rng.normal(size=(len(SPLIT_MESH.anchor_indices), 3)))
    p = tt.sample_params(surface, 400, seed=1)
    assert np.abs(ext.evaluate(surface, p) - surface.evaluate(p)).max() <= 1e-12 * max(
        1.0, float(np.abs(surface.evaluate(p)).max()))


@pytest.mark.parametrize("seed", range(12))
def test_random_surfaces_through_elements(seed):
    rng = np.random.default_rng(seed)
    kind = seed % 3
    if kind == 0:
        surface = tt.random_bspline(int(rng.integers(4, 9)), int(rng.integers(4, 9)), seed=seed,
                                    rational=bool(seed % 2))
    else:
        surface = tt.random_tspline(int(rng.integers(8, 12)), int(rng.integers(8, 12)),
                                    seed=seed, removals=int(rng.integers(3, 25)),
                                    rational=bool(seed % 2),
                                    multiplicities=(1,) if kind == 1 else (1, 1, 2, 3))
    ext = bezier_extraction(surface)
    p = tt.sample_params(surface, 300, seed=seed)
    ref = surface.evaluate(p)
    allowed = 1e-12 * tt.model_size(surface) + tt.resolution(ref)
    assert np.abs(ext.evaluate(surface, p) - ref).max() <= allowed
    (s0, s1), (t0, t1) = surface.domain
    assert sum(e.area for e in ext.elements) == (s1 - s0) * (t1 - t0)
    if surface.tmesh.is_analysis_suitable():
        assert ext.n_split == 0


def test_bspline_elements_are_the_knot_spans():
    surface = SURFACES["nurbs-repeated"]
    ext = bezier_extraction(surface)
    su = sorted(set(surface.tmesh.s_knots))
    tv = sorted(set(surface.tmesh.t_knots))
    assert len(ext.elements) == (len(su) - 1) * (len(tv) - 1)
    assert ext.n_split == 0
    # sorted by (t0, s0): u runs fastest
    keys = [(e.t[0], e.s[0]) for e in ext.elements]
    assert keys == sorted(keys)


def test_cache_and_errors():
    ext = bezier_extraction(AS_SURFACE)
    assert bezier_extraction(AS_SURFACE.tmesh) is ext
    assert isinstance(ext, BezierExtraction) and len(ext) == len(ext.elements)
    assert "elements" in repr(ext)
    with pytest.raises(tsplines.TMeshError, match="TSpline or a TMesh"):
        bezier_extraction("mesh")
    with pytest.raises(tsplines.GeometryError, match="not the T-mesh"):
        ext.bezier_points(NON_AS_SURFACE)
    with pytest.raises(tsplines.DomainError, match="no element"):
        ext.element_at([[2.0, 0.5]])
