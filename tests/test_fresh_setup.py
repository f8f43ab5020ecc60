"""The quick paths of a fresh surface's set-up give exactly what the checked paths give.

Each quick path accepts input by array operations and sends everything it does not
accept to the checks one by one (and their messages). Here each is compared with the
checked path: knot conversion per distinct value, the float pre-check of knot vectors,
the full-grid shortcut of ``TMesh.validate`` and ``anchor_count``, integer segment
arrays, the control-point limits, ``from_bspline`` without a second copy, and the
row-major layout of ``cubic_basis`` -- on random inputs, translated by 1e6 and scaled by
1e-6 included.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from tsplines import GeometryError, KnotError, TMesh, TMeshError, TSpline, knots
from tsplines import surface as surface_module
from tsplines.bspline import cubic_basis
from tsplines.knots import knot_vector_defect_list, knot_vector_floats, to_knot_vector

SETTINGS = settings(max_examples=60, derandomize=True, deadline=None)
SHIFTS = (0.0, 1e6)
SCALES = (1.0, 1e-6)


def _knot_values(seed: int, size: int, *, shift: float = 0.0, scale: float = 1.0,
                 repeats: bool = True, clamped: bool = True) -> np.ndarray:
    """A random knot vector as floats: sorted interior values (some repeated), clamped
    ends, moved by ``shift`` and scaled by ``scale``."""
    rng = np.random.default_rng(seed)
    inner = np.sort(rng.random(size))
    if repeats and size:
        inner[rng.integers(0, size, size // 3)] = inner[rng.integers(0, size)]
        inner = np.sort(inner)
    lo, hi = (0.0, 1.0) if clamped else (rng.random() * 0.5, 0.5 + rng.random() * 0.5)
    k = np.concatenate([np.full(4, lo), inner, np.full(4, hi)])
    return (k + shift) * scale


# ---------------------------------------------------------------- knot conversion
@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.integers(0, 40), st.sampled_from(SHIFTS),
       st.sampled_from(SCALES), st.sampled_from(["float64", "float32", "int64", "uint8"]))
def test_knots_per_distinct_value_equal_the_conversion_one_by_one(seed, size, shift, scale,
                                                                  dtype):
    if dtype in ("int64", "uint8"):
        values = np.round(_knot_values(seed, size) * 7).astype(dtype)
    else:
        values = _knot_values(seed, size, shift=shift, scale=scale)
        values = values.astype(dtype)
    rng = np.random.default_rng(seed)
    if dtype == "float64" and size:  # signed zeros, tiny and huge magnitudes
        values[rng.integers(0, len(values))] = rng.choice([-0.0, 5e-324, 1.5e300, -1e-310])
    before = values.copy()
    quick, floats = knot_vector_floats(values, name="S")
    assert quick == to_knot_vector(values.tolist() if dtype == "float64" else values, name="S")
    assert all(isinstance(k, Fraction) for k in quick)
    assert floats is not None and not floats.flags.writeable
    assert not np.shares_memory(floats, values)
    want = np.array([float(k) for k in quick])
    assert np.array_equal(floats, want) and not np.signbit(floats[want == 0]).any()
    np.testing.assert_array_equal(values, before)  # the input is not changed


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_knots_give_the_one_by_one_message(bad):
    values = _knot_values(1, 6)
    values[5] = bad
    with pytest.raises(KnotError) as quick:
        knot_vector_floats(values, name="knots_s")
    with pytest.raises(KnotError) as slow:
        to_knot_vector(list(values), name="knots_s")
    assert str(quick.value) == str(slow.value) and "knots_s[5]" in str(quick.value)


def test_other_inputs_take_the_one_by_one_conversion():
    values = [0, 0, 0, 0, "1/3", Fraction(1, 2), 1.0, 1, 1, 1]
    assert knot_vector_floats(values, name="S") == (to_knot_vector(values, name="S"), None)
    text = np.array(["0", "1/3"])
    assert knot_vector_floats(text, name="S") == (to_knot_vector(text, name="S"), None)
    for bad in (np.array([True, False]), "0001"):
        with pytest.raises(KnotError):
            knot_vector_floats(bad, name="S")


# ---------------------------------------------------------------- knot vector checks
def _knot_vector(data, size, shift, scale):
    """A random knot vector (Fractions or floats) with random defects."""
    seed = data.draw(st.integers(0, 2 ** 32 - 1))
    k = (_knot_values(seed, size, shift=shift, scale=scale,
                          clamped=data.draw(st.booleans())).tolist())
    edit = data.draw(st.sampled_from(["none", "swap", "run", "merge", "end", "huge"]))
    if edit == "swap" and len(k) > 2:
        a = data.draw(st.integers(0, len(k) - 2))
        k[a], k[a + 1] = k[a + 1], k[a]
    elif edit == "run" and len(k) > 9:
        a = data.draw(st.integers(4, len(k) - 8))
        k[a:a + 4] = [k[a]] * 4
    elif edit == "end":
        k = k[1:] if data.draw(st.booleans()) else k + [k[-1]]
    elif edit == "huge":
        k[-1] = k[-2] = k[-3] = k[-4] = 2.0 ** 1023
    exact = [Fraction(repr(x)) for x in k]
    if edit == "merge" and len(k) > 9:
        # two distinct Fractions with one float: the float check must not merge them
        a = data.draw(st.integers(4, len(k) - 6))
        exact[a + 1] = exact[a] + Fraction(1, 10 ** 30)
        exact[a + 2:] = sorted(exact[a + 2:])
    return tuple(exact)


@SETTINGS
@given(st.data(), st.integers(0, 30), st.sampled_from(SHIFTS), st.sampled_from(SCALES))
def test_the_float_precheck_of_knot_vectors_gives_the_exact_answers(data, size, shift, scale):
    exact = _knot_vector(data, size, shift, scale)
    with_floats = knot_vector_defect_list(exact, name="S",
                                          floats=np.array([float(x) for x in exact]))
    without = knot_vector_defect_list(exact, name="S")
    original = knots._surely_valid
    try:
        knots._surely_valid = lambda k, f: False  # the stages one by one
        checked = knot_vector_defect_list(exact, name="S")
    finally:
        knots._surely_valid = original
    assert with_floats == without == checked


def test_the_float_precheck_accepts_what_it_should():
    good = tuple(Fraction(x) for x in (0, 0, 0, 0, 1, 1, 1, 2, 3, 3, 3, 3))
    assert knots._surely_valid(good, None)
    close = tuple(Fraction(x) for x in (0, 0, 0, 0, 1, 2, 2, 2, 2, 2))
    assert not knots._surely_valid(close, None)  # end multiplicity above 4
    assert knot_vector_defect_list(close, name="S")


# ---------------------------------------------------------------- meshes
def _grid_by_hand(s, t):
    """``from_grid``'s mesh made through the constructor with list segments."""
    m, n = len(s) - 1, len(t) - 1
    return TMesh(list(s), list(t), [(j, 0, m) for j in range(n + 1)],
                 [(i, 0, n) for i in range(m + 1)])


def _checked_validate(mesh):
    """``validate`` without the full-grid shortcut (the point pass over every point)."""
    original = TMesh._is_full_grid
    try:
        TMesh._is_full_grid = lambda self: False
        fresh = TMesh(mesh.s_knots, mesh.t_knots, mesh.horizontal, mesh.vertical)
        return fresh.validate(), fresh.anchor_count, len(fresh.anchor_indices)
    finally:
        TMesh._is_full_grid = original


@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.integers(0, 12), st.integers(0, 12),
       st.sampled_from(SHIFTS), st.sampled_from(SCALES), st.booleans())
def test_from_grid_equals_the_checked_constructor(seed, ms, mt, shift, scale, damage):
    s = _knot_values(seed, ms, shift=shift, scale=scale)
    t = _knot_values(seed + 1, mt, shift=shift, scale=scale)
    if damage:  # invalid knot vectors: the grid's validate still gives every defect
        s = s[1:] if seed % 2 else np.concatenate([s[:5], s[4:]])
    grid = TMesh.from_grid(s, t)
    by_hand = _grid_by_hand(s.tolist(), t.tolist())
    assert grid == by_hand and hash(grid) == hash(by_hand)
    assert grid._is_full_grid()
    defects, count, n_anchors = _checked_validate(by_hand)
    assert grid.validate() == by_hand.validate() == defects
    assert grid.anchor_count == by_hand.anchor_count == count == n_anchors
    np.testing.assert_array_equal(grid.anchor_indices, by_hand.anchor_indices)
    for sf, k in zip(grid.knot_floats(), (grid.s_knots, grid.t_knots)):
        np.testing.assert_array_equal(sf, [float(x) for x in k])


def test_a_mesh_that_is_not_a_full_grid_takes_the_point_pass():
    s = [0, 0, 0, 0, 1, 2, 3, 4, 4, 4, 4]
    mesh = _grid_by_hand(s, s)
    assert mesh._is_full_grid()
    # (5, 5) keeps only its edge up: a dangling edge
    cut = mesh.without_segments(horizontal=[(5, 4, 6)], vertical=[(5, 4, 5)])
    assert not cut._is_full_grid()
    assert cut.validate() == _checked_validate(cut)[0] != []
    with pytest.raises(TMeshError, match="dangling"):
        TSpline(cut, np.zeros((cut.anchor_count, 3)))


@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from(["int64", "int32", "uint16", "uint64"]))
def test_integer_segment_arrays_equal_the_one_by_one_checks(seed, dtype):
    rng = np.random.default_rng(seed)
    h = rng.integers(0, 12, size=(rng.integers(0, 8), 3))
    v = rng.integers(0, 12, size=(rng.integers(0, 8), 3))
    kind = rng.integers(0, 4)
    if kind == 1 and len(h):
        h[0, 2] = h[0, 1]  # zero length
    elif kind == 2 and len(v):
        v[-1, 0] = 2 ** 31 if dtype in ("int64", "uint64") else 30000  # too large / fine
    s = list(range(12))
    as_lists = ([tuple(r) for r in h.tolist()], [tuple(r) for r in v.tolist()])
    if dtype in ("uint16", "uint64"):
        h, v = np.abs(h), np.abs(v)
    try:
        expected = TMesh(s, s, *as_lists)
    except TMeshError as e:
        with pytest.raises(TMeshError) as got:
            TMesh(s, s, h.astype(dtype), v.astype(dtype))
        # the array takes the one-by-one checks, whose messages show its row
        assert str(got.value).split("=")[0] == str(e).split("=")[0]
        return
    assert TMesh(s, s, h.astype(dtype), v.astype(dtype)) == expected


def test_huge_negative_indices_are_refused_as_before():
    s = list(range(12))
    bad = np.array([[-(2 ** 63), 0, 3]], dtype=np.int64)
    with pytest.raises(TMeshError, match="index too large"):
        TMesh(s, s, bad, np.empty((0, 3), dtype=np.int64))


# ---------------------------------------------------------------- control points
@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from(["fine", "nan", "inf", "big", "tiny w",
                                                     "big w", "zero w", "product"]))
def test_the_quick_control_point_limits_give_the_checked_answer(seed, kind):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    p = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-300, 300)
    w = rng.random(n) + 0.5
    k = int(rng.integers(0, n))
    limit = surface_module.evaluation_limit(n)
    if kind == "nan":
        p[k, 1] = np.nan
    elif kind == "inf":
        w[k] = np.inf
    elif kind == "big":
        p[k, 0] = limit * 1.5
    elif kind == "tiny w":
        w[k] = 2.0 ** -1000
    elif kind == "big w":
        w[k] = limit * 2
    elif kind == "zero w":
        w[k] = 0.0
    elif kind == "product":
        p[k] = np.sqrt(limit) * 2
        w[k] = np.sqrt(limit)
    quick = surface_module.control_point_defect(p, w)
    original = surface_module._within_limits
    try:
        surface_module._within_limits = lambda points, weights: False
        checked = surface_module.control_point_defect(p, w)
    finally:
        surface_module._within_limits = original
    assert quick == checked
    if kind == "fine" and 10.0 ** 300 * 4 * 40 < limit:
        assert quick is None


# ---------------------------------------------------------------- from_bspline
@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.integers(4, 9), st.integers(4, 9),
       st.sampled_from(SHIFTS), st.sampled_from(SCALES), st.booleans(), st.booleans())
def test_from_bspline_equals_the_checked_constructor(seed, ns, nt, shift, scale, rational,
                                                    as_lists):
    rng = np.random.default_rng(seed)
    ks = _knot_values(seed, ns - 4, shift=shift, scale=scale, repeats=False)
    kt = _knot_values(seed + 7, nt - 4, shift=shift, scale=scale, repeats=False)
    cp = (rng.normal(size=(ns, nt, 3)) + shift) * scale
    w = rng.random((ns, nt)) + 0.5 if rational else None
    args = (ks, kt, cp, w)
    if as_lists:
        args = tuple(None if a is None else a.tolist() for a in args)
    before = [None if a is None else np.array(a, copy=True) for a in args]
    quick = TSpline.from_bspline(*args)
    mesh = _grid_by_hand(ks.tolist(), kt.tolist())
    checked = TSpline(mesh, cp.reshape(-1, 3), None if w is None else w.reshape(-1))
    assert quick == checked and quick.tmesh == checked.tmesh
    for a, b in zip(args, before):  # the inputs are not changed
        if a is not None:
            np.testing.assert_array_equal(np.asarray(a), b)
    for arr in (quick.control_points, quick.weights):
        assert not arr.flags.writeable
        assert arr.flags.c_contiguous
        for a in args:
            if isinstance(a, np.ndarray):
                assert not np.shares_memory(arr, a)
    params = np.random.default_rng(seed + 1).random((50, 2))
    (s0, s1), (t0, t1) = quick.domain
    params = np.stack([float(s0) + params[:, 0] * float(s1 - s0),
                       float(t0) + params[:, 1] * float(t1 - t0)], axis=1)
    np.testing.assert_array_equal(quick.evaluate(params), checked.evaluate(params))


def test_from_bspline_still_refuses_bad_input_with_the_same_messages():
    k = [0, 0, 0, 0, 1, 1, 1, 1]
    cp = np.zeros((4, 4, 3))
    with pytest.raises(KnotError, match=r"knots_s decreases at index 4"):
        TSpline.from_bspline(np.array([0, 0, 0, 0, -1, 1, 1, 1, 1.0]), k, np.zeros((5, 4, 3)))
    with pytest.raises(KnotError, match=r"knots_t\[2\]: knot value nan is not finite"):
        TSpline.from_bspline(k, np.array([0, 0, np.nan, 0, 1, 1, 1, 1.0]), cp)
    with pytest.raises(GeometryError, match="need control_points of shape"):
        TSpline.from_bspline(np.array(k, dtype=float), k, np.zeros((4, 5, 3)))
    bad = cp.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(GeometryError, match=r"control point 6 \(anchor \(3, 4\)\) is not finite"):
        TSpline.from_bspline(np.array(k, dtype=float), k, bad)
    assert np.isnan(bad[1, 2, 0])  # unchanged input
    with pytest.raises(GeometryError, match="weight 0"):
        TSpline.from_bspline(k, k, cp, np.zeros((4, 4)))


def test_a_list_input_is_converted_once_and_the_result_owns_its_arrays():
    k = [0, 0, 0, 0, 1, 2, 2, 2, 2]
    cp = np.random.default_rng(3).normal(size=(5, 5, 2))
    surf = TSpline.from_bspline(k, k, cp.tolist())
    np.testing.assert_array_equal(surf.control_points, cp.reshape(-1, 2))
    assert not surf.control_points.flags.writeable
    with pytest.raises(ValueError):
        surf.control_points[0, 0] = 1.0
    direct = TSpline(surf.tmesh, cp.reshape(-1, 2).tolist())
    assert direct == surf


# ---------------------------------------------------------------- cubic_basis layout
def _cubic_basis_columns(knots, x, derivative=False):
    """The former layout of :func:`cubic_basis` (columns of the (m, 5) array)."""
    def div(num, den):
        out = np.zeros(np.broadcast(num, den).shape)
        np.divide(num, den, out=out, where=den != 0)
        return out
    k = np.asarray(knots, dtype=float)
    x = np.asarray(x, dtype=float)[:, None]
    n = ((k[:, :-1] <= x) & (x < k[:, 1:])).astype(float)
    for p in (1, 2):
        left = div(x - k[:, :-p - 1], k[:, p:-1] - k[:, :-p - 1]) * n[:, :-1]
        right = div(k[:, p + 1:] - x, k[:, p + 1:] - k[:, 1:-p]) * n[:, 1:]
        n = left + right
    a = div(x[:, 0] - k[:, 0], k[:, 3] - k[:, 0]) * n[:, 0]
    b = div(k[:, 4] - x[:, 0], k[:, 4] - k[:, 1]) * n[:, 1]
    if not derivative:
        return a + b
    d = 3 * (div(n[:, 0], k[:, 3] - k[:, 0]) - div(n[:, 1], k[:, 4] - k[:, 1]))
    return a + b, d


@SETTINGS
@given(st.integers(0, 2 ** 32 - 1), st.integers(0, 300), st.sampled_from(SHIFTS),
       st.sampled_from(SCALES))
def test_cubic_basis_is_bit_identical_to_the_column_layout(seed, m, shift, scale):
    rng = np.random.default_rng(seed)
    k = np.sort(rng.integers(0, 5, size=(m, 5)) + rng.random((m, 5)) * (seed % 3 != 0), axis=1)
    k = (k + shift) * scale
    x = rng.uniform(k[:, 0] - scale, k[:, 4] + scale) if m else np.zeros(0)
    x[: m // 3] = k[np.arange(m // 3), rng.integers(0, 5, m // 3)]  # on knots
    np.testing.assert_array_equal(cubic_basis(k, x), _cubic_basis_columns(k, x))
    for got, want in zip(cubic_basis(k, x, derivative=True),
                         _cubic_basis_columns(k, x, derivative=True)):
        assert got.shape == want.shape and np.array_equal(got, want)


def test_surface_values_still_match_scipy():
    from scipy.interpolate import BSpline
    rng = np.random.default_rng(11)
    k = _knot_values(4, 6, shift=1e6, scale=1e-6, repeats=False)
    cp = rng.normal(size=(10, 10, 1))
    surf = tsplines.TSpline.from_bspline(k, k, cp)
    (s0, s1), _ = surf.domain
    u = float(s0) + rng.random(30) * float(s1 - s0)
    v = float(s0) + rng.random(30) * float(s1 - s0)
    ref = np.array([BSpline(k, BSpline(k, cp[:, :, 0].T, 3)(b), 3)(a) for a, b in zip(u, v)])
    got = surf.evaluate(np.stack([u, v], axis=1))[:, 0]
    assert np.abs(got - ref).max() <= 1e-12 * np.ptp(cp)


# ---------------------------------------------------------------- tables and vertices
def test_vertex_mask_is_the_scalar_rule_on_every_bit_set():
    from tsplines.validity import is_vertex, vertex_mask
    bits = np.arange(16, dtype=np.int8)
    assert vertex_mask(bits).tolist() == [is_vertex(int(b)) for b in bits]


def _tables_view(tab):
    return {"vrow": tab.vrow.array().tolist(), "hcol": tab.hcol.array().tolist(),
            "akeys": tab.akeys.array().tolist(), "reach": tuple(tab.reach),
            "si": tab.si.array().tolist(), "ti": tab.ti.array().tolist(),
            "segments": [r.array().tolist() for r in (tab.hseg, tab.hend, tab.vseg, tab.vend)]}


@pytest.mark.parametrize("case", ["grid", "cut grid", "sparse lines", "local"])
def test_dense_tables_equal_the_sorted_ones(case):
    """The dense pass (a grid of bits; every point touched, or not) and the sparse one
    (sorted points) give the same tables."""
    from unittest import mock
    from tsplines import mesh_arrays
    from tsplines.tables import LocalTables
    s = [0] * 4 + list(range(1, 12)) + [12] * 4
    if case == "local":
        import sys
        from pathlib import Path
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
        from bench_insert import local_mesh_arrays
        S, T, h, v, _ = local_mesh_arrays(11)
        mesh = TMesh(S, T, h, v)
    else:
        mesh = TMesh.from_grid(s, s)
        if case == "cut grid":
            mesh = mesh.without_segments(horizontal=[(7, 5, 9)])
        elif case == "sparse lines":
            mesh = mesh.without_segments(vertical=[(6, 4, 12)], horizontal=[(6, 4, 12)])
    mesh.check()
    views = []
    for dense in (10 ** 9, 0):
        with mock.patch.object(mesh_arrays, "DENSE", dense):
            views.append(_tables_view(LocalTables.from_segments(
                mesh.M, mesh.N, mesh.horizontal, mesh.vertical)))
    assert views[0] == views[1]
    flags = mesh_arrays.point_flags(mesh.M, mesh.N, mesh.horizontal, mesh.vertical)
    every_point = len(flags[0]) == (mesh.M + 1) * (mesh.N + 1)
    if case in ("grid", "cut grid"):  # the dense pass takes the bits as the grid
        assert every_point
    if case == "sparse lines":  # the dense pass scatters the bits into a zero grid
        assert not every_point


@pytest.mark.parametrize("m, n", [(7, 7), (8, 11), (12, 9)])
def test_defect_mask_is_the_scalar_rule_at_every_point_and_bit_set(m, n):
    from tsplines.validity import defect_mask, point_defect
    i, j, bits = (a.reshape(-1) for a in np.meshgrid(np.arange(m + 1), np.arange(n + 1),
                                                     np.arange(16, dtype=np.int8),
                                                     indexing="ij"))
    want = [point_defect(a, b, int(c), m, n) is not None
            for a, b, c in zip(i.tolist(), j.tolist(), bits.tolist())]
    assert defect_mask(i, j, bits, m, n).tolist() == want
    assert any(want) and not all(want)


def test_validate_of_a_t_mesh_lists_the_same_defects_as_the_point_by_point_rule():
    """Random damage to a T-mesh (bench_insert's local mesh): ``validate`` with the
    vectorised rule equals the scalar rule on every candidate point."""
    import sys
    from pathlib import Path
    from tsplines.validity import may_have_defect, point_defect
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    from bench_insert import local_mesh_arrays
    S, T, h, v, _ = local_mesh_arrays(11)
    rng = np.random.default_rng(5)
    damaged = 0
    for trial in range(20):
        mesh = TMesh(S, T, h, v)
        hs = mesh.horizontal[rng.choice(len(mesh.horizontal), 3, replace=False)]
        vs = mesh.vertical[rng.choice(len(mesh.vertical), 3, replace=False)]
        cut = [(line, a, a + 1) for line, a, b in hs.tolist()]
        cutv = [(line, a, a + 1) for line, a, b in vs.tolist()]
        bad = mesh.without_segments(horizontal=cut, vertical=cutv)
        keys, fl = bad._flags_grid_sparse
        n1 = bad.N + 1
        points = [(divmod(k, n1), b) for k, b in zip(keys.tolist(), fl.tolist())
                  if may_have_defect(np.array([b], dtype=np.int8))[0]]
        want = [(kind, p) for p, b in points
                if (kind := point_defect(p[0], p[1], b, bad.M, bad.N)) is not None]
        got = [(d.kind, d.location) for d in bad.validate()
               if d.kind in ("dangling", "corner", "strip")]
        assert sorted(got) == sorted(want)
        damaged += bool(got)
    assert damaged >= 10  # most cuts leave a defect to find
