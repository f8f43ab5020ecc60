"""Bad input: every case raises a specific tsplines error whose message names what and where.

Never a bare KeyError / IndexError / TypeError; the offending inputs are not mutated.
"""

import copy

import numpy as np
import pytest

import reference as ref
from tsplines import (AnchorError, DomainError, GeometryError, KnotError, TMesh, TMeshError,
                      TSpline, TSplineError)

S, T = ref.HAND_S, ref.HAND_T
GRID = TMesh.from_grid(S, T)
N_ANCHORS = len(GRID.anchor_indices)  # 64
KU = [0, 0, 0, 0, 0.5, 1, 1, 1, 1]  # 5 functions
KV = [0, 0, 0, 0, 1, 1, 1, 1]  # 4 functions


def raises(cls, fragment, fn, *args, **kwargs):
    """Call fn, expect ``cls`` (a tsplines error) with ``fragment`` in its message; check
    that no argument was mutated."""
    before = copy.deepcopy((args, kwargs))
    with pytest.raises(cls) as info:
        fn(*args, **kwargs)
    assert isinstance(info.value, TSplineError)
    assert not isinstance(info.value, (KeyError, IndexError, TypeError))
    assert fragment in str(info.value), str(info.value)
    after = (args, kwargs)
    assert _same(before, after), "input mutated"
    return info.value


def _same(a, b):
    if isinstance(a, np.ndarray):
        numeric = a.dtype.kind in "fc"  # equal_nan is for float arrays only
        return isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b, equal_nan=numeric)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return a == b


def cp(n=N_ANCHORS, dim=3, seed=0):
    return np.random.default_rng(seed).normal(size=(n, dim))


@pytest.fixture(scope="module")
def surface():
    return TSpline(ref.hand_mesh_strip(), cp(63))


@pytest.fixture(scope="module")
def surface2d():
    return TSpline(GRID, cp(dim=2))


# ---------------------------------------------------------------- control points and weights
class TestControlPoints:
    def test_nan_and_inf_control_points(self):
        bad = cp()
        bad[5, 1] = np.nan
        e = raises(GeometryError, "control point 5 (anchor (2, 7)) is not finite", TSpline, GRID, bad)
        assert "nan" in str(e)
        bad = cp()
        bad[63, 0] = -np.inf
        raises(GeometryError, "control point 63 (anchor (9, 9)) is not finite", TSpline, GRID, bad)

    def test_nan_inf_and_non_positive_weights(self):
        for value, shown in [(np.nan, "nan"), (np.inf, "inf"), (0.0, "0.0"), (-1.5, "-1.5")]:
            w = np.ones(N_ANCHORS)
            w[9] = value
            e = raises(GeometryError, "weight 9 (anchor (3, 3)) must be positive and finite",
                       TSpline, GRID, cp(), w)
            assert shown in str(e)

    def test_wrong_shapes(self):
        raises(GeometryError, f"control_points must have shape (n, dim), got ({N_ANCHORS},)",
               TSpline, GRID, np.zeros(N_ANCHORS))
        raises(GeometryError, "control_points must have shape (n, dim), got (64, 0)",
               TSpline, GRID, np.zeros((N_ANCHORS, 0)))
        raises(GeometryError, "control_points must have shape (n, dim), got (64, 3, 1)",
               TSpline, GRID, np.zeros((N_ANCHORS, 3, 1)))
        raises(GeometryError, "got 63 control points for the 64 anchors of the T-mesh",
               TSpline, GRID, cp(63))
        raises(GeometryError, "got 65 control points for the 64 anchors",
               TSpline, GRID, cp(65).tolist())
        raises(GeometryError, "weights must have shape (64,), got (63,)",
               TSpline, GRID, cp(), np.ones(63))
        raises(GeometryError, "weights must have shape (64,), got (64, 1)",
               TSpline, GRID, cp(), np.ones((64, 1)))
        raises(GeometryError, "weights must have shape (64,), got ()", TSpline, GRID, cp(), 1.0)

    def test_counts_that_do_not_match_a_t_mesh(self):
        # the strip mesh has 63 anchors, not the 64 of the grid
        raises(GeometryError, "got 64 control points for the 63 anchors",
               TSpline, ref.hand_mesh_strip(), cp())

    def test_garbage_arrays(self):
        raises(GeometryError, "control_points must hold real numbers, got strings",
               TSpline, GRID, [["a", "b", "c"]] * N_ANCHORS)
        raises(GeometryError, "control_points must be an array of numbers",
               TSpline, GRID, [[1, 2], [3]] * 32)
        raises(GeometryError, "control_points must hold real numbers, got dict", TSpline, GRID,
               {"x": 1})
        raises(GeometryError, "weights must hold real numbers, got strings",
               TSpline, GRID, cp(), ["w"] * N_ANCHORS)

    def test_with_control_points_validates(self, surface):
        raises(GeometryError, "got 2 control points for the 63 anchors",
               surface.with_control_points, np.zeros((2, 3)))
        w = np.ones(63)
        w[0] = 0
        raises(GeometryError, "weight 0 (anchor (2, 2)) must be positive",
               surface.with_control_points, surface.control_points, w)

    def test_not_a_tmesh(self):
        raises(TMeshError, "tmesh must be a TMesh, not list", TSpline, [1, 2], cp())

    def test_invalid_mesh(self):
        dangling = GRID.without_segments(horizontal=[(6, 4, 7)], vertical=[(5, 6, 7)])
        e = raises(TMeshError, "dangling edge: the edge ends at index point (5, 6)",
                   TSpline, dangling, cp(len(dangling.anchor_indices)))
        assert [d.kind for d in e.defects] == ["dangling"] and e.defects[0].location == (5, 6)


# ---------------------------------------------------------------- knots
class TestKnots:
    def test_decreasing(self):
        e = raises(TMeshError, "S decreases at index 5: 2 > 1", TSpline,
                   TMesh.from_grid([0, 0, 0, 0, 2, 1, 3, 4, 5, 5, 5, 5], T), cp())
        assert e.defects[0].location == ("S", 5)
        raises(KnotError, "knots_s decreases at index 5: 3/2 > 1", TSpline.from_bspline,
               [0, 0, 0, 0, 1.5, 1, 1, 1, 1], KV, np.zeros((5, 4, 3)))

    def test_unclamped(self):
        raises(KnotError, "knots_t is not clamped at the start", TSpline.from_bspline,
               KU, [0, 0, 0, 0.5, 1, 1, 1, 1], np.zeros((5, 4, 3)))
        raises(KnotError, "knots_s is not clamped at the end", TSpline.from_bspline,
               [0, 0, 0, 0, 0.5, 1, 1, 1, 2], KV, np.zeros((5, 4, 3)))
        raises(TMeshError, "T is not clamped at the start",
               TMesh.from_grid(S, [0, 0, 0, 1, 2, 3, 4, 5, 6, 6, 6, 6]).check)

    def test_interior_multiplicity_four(self):
        raises(KnotError, "knots_s repeats the interior value 1/2 more than 3 times (at index 7)",
               TSpline.from_bspline, [0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1], KV,
               np.zeros((8, 4, 3)))

    def test_too_short(self):
        raises(KnotError, "knots_s has 6 values; a clamped cubic knot vector needs at least 8",
               TSpline.from_bspline, [0, 0, 0, 1, 1, 1], KV, np.zeros((2, 4, 3)))

    def test_nan_and_inf_knots(self):
        raises(KnotError, "knots_s[4]: knot value nan is not finite", TSpline.from_bspline,
               [0, 0, 0, 0, float("nan"), 1, 1, 1, 1], KV, np.zeros((5, 4, 3)))
        raises(KnotError, "S[5]: knot value inf is not finite", TMesh,
               [0, 0, 0, 0, 1, np.inf, 2, 2, 2, 2], T, [], [])
        raises(KnotError, "T[0]: knot value nan is not finite", TMesh.from_grid,
               S, np.array([np.nan] + T[1:], dtype=float))

    def test_garbage_knots(self):
        raises(KnotError, "S[2]: a boolean is not a knot value", TMesh,
               [0, 0, True, 0, 1, 1, 1, 1], T, [], [])
        raises(KnotError, "S[4]: cannot read knot value 'x'", TMesh,
               [0, 0, 0, 0, "x", 1, 1, 1, 1], T, [], [])
        raises(KnotError, "T[3]: knot value of type NoneType is not supported", TMesh,
               S, [0, 0, 0, None, 1, 1, 1, 1], [], [])
        raises(KnotError, "S[1]: knot value of type complex is not supported", TMesh,
               [0, 1j, 0, 0, 1, 1, 1, 1], T, [], [])
        raises(KnotError, "S[0]: cannot read knot value '1/0'", TMesh,
               ["1/0", 0, 0, 0, 1, 1, 1, 1], T, [], [])
        raises(KnotError, "S: a knot vector must be a sequence of values, not a string", TMesh,
               "00001111", T, [], [])
        raises(KnotError, "T: a knot vector must be a sequence of values", TMesh, S, None, [], [])
        raises(KnotError, "knots_t: a knot vector must be a sequence of values",
               TSpline.from_bspline, KU, 5, np.zeros((5, 4, 3)))

    def test_knot_vectors_are_not_mutated(self):
        ku = [0, 0, 0, 0, 1.5, 1, 1, 1, 1]
        arr = np.array(KV, dtype=float)
        raises(KnotError, "knots_s decreases", TSpline.from_bspline, ku, arr, np.zeros((5, 4, 3)))
        assert ku == [0, 0, 0, 0, 1.5, 1, 1, 1, 1] and (arr == KV).all()


# ---------------------------------------------------------------- from_bspline shapes
class TestFromBsplineShapes:
    def test_wrong_grid(self):
        raises(GeometryError, "knot vectors of lengths 9 and 8 need control_points of shape "
               "(5, 4, dim) with dim >= 1, got (4, 5, 3)", TSpline.from_bspline, KU, KV,
               np.zeros((4, 5, 3)))
        raises(GeometryError, "need control_points of shape (5, 4, dim) with dim >= 1, got (5, 4)",
               TSpline.from_bspline, KU, KV, np.zeros((5, 4)))
        raises(GeometryError, "weights must have shape (5, 4), got (20,)",
               TSpline.from_bspline, KU, KV, np.zeros((5, 4, 3)), np.ones(20))
        raises(GeometryError, "control_points must hold real numbers, got strings",
               TSpline.from_bspline, KU, KV, "abc")

    def test_bad_weights(self):
        w = np.ones((5, 4))
        w[1, 2] = -1.0
        # flat position 1 * 4 + 2 = 6 is anchor (3, 4)
        raises(GeometryError, "weight 6 (anchor (3, 4)) must be positive and finite, got -1.0",
               TSpline.from_bspline, KU, KV, np.zeros((5, 4, 3)), w)
        pts = np.zeros((5, 4, 3))
        pts[4, 3, 2] = np.nan
        raises(GeometryError, "control point 19 (anchor (6, 5)) is not finite",
               TSpline.from_bspline, KU, KV, pts)


# ---------------------------------------------------------------- segments
class TestSegments:
    def test_dangling_edges_and_bad_segments(self):
        mesh = GRID.without_segments(horizontal=[(6, 4, 7)], vertical=[(5, 6, 7)])
        raises(TMeshError, "dangling edge: the edge ends at index point (5, 6)", mesh.check)
        raises(TMeshError, "horizontal segment #1 = (2, 5) has 2 entries, expected 3",
               TMesh, S, T, [(0, 0, 11), (2, 5)], [])
        raises(TMeshError, "vertical segment #0 = (0.5, 0, 3): indices must be integers",
               TMesh, S, T, [], [(0.5, 0, 3)])
        raises(TMeshError, "vertical segment #0 = 'abc': indices must be integers",
               TMesh, S, T, [], ["abc"])
        raises(TMeshError, "horizontal segments must be a sequence", TMesh, S, T, None, [])
        raises(TMeshError, "horizontal segment #0 = (4, 3, 3) has zero length",
               TMesh, S, T, [(4, 3, 3)], [])

    def test_segment_lists_not_mutated(self):
        h = [[0, 0, 11], [2, 5]]
        raises(TMeshError, "has 2 entries", TMesh, S, T, h, [])
        assert h == [[0, 0, 11], [2, 5]]


# ---------------------------------------------------------------- parameters
class TestParams:
    def test_outside_the_domain(self, surface):
        for fn in (surface.evaluate, surface.derivatives, surface.normals, surface.basis_matrix):
            raises(DomainError, "parameter #1 = (5.5, 1.0) lies outside the domain [0, 5] x [0, 8]",
                   fn, [[1.0, 1.0], [5.5, 1.0]])
            raises(DomainError, "parameter #0 = (-1e-09, 1.0) lies outside the domain",
                   fn, np.array([[-1e-9, 1.0]]))
            raises(DomainError, "(2 such parameters)", fn, [[1.0, 9.0], [1.0, -1.0]])

    def test_nan_and_inf(self, surface):
        for fn in (surface.evaluate, surface.derivatives, surface.basis_matrix):
            raises(DomainError, "parameter #0 = (nan, 1.0) is not finite", fn, [[np.nan, 1.0]])
            raises(DomainError, "parameter #1 = (1.0, inf) is not finite", fn, [[1, 1], [1.0, np.inf]])
        raises(DomainError, "parameter #3 (params[1, 1]) = (1.0, nan) is not finite",
               surface.evaluate, np.array([[[1, 1], [1, 1]], [[1, 1], [1, np.nan]]]))

    def test_wrong_shape(self, surface):
        for fn in (surface.evaluate, surface.derivatives, surface.normals):
            raises(DomainError, "params must have shape (..., 2), got (3,)", fn, [1.0, 2.0, 3.0])
            raises(DomainError, "params must have shape (..., 2), got (4, 3)", fn, np.zeros((4, 3)))
            raises(DomainError, "params must have shape (..., 2), got ()", fn, 1.0)
            raises(DomainError, "params must be an array of numbers", fn, [[1, 2], [3]])
            raises(DomainError, "params must be an array of numbers", fn, [["a", "b"]])
        raises(DomainError, "basis_matrix takes params of shape (n, 2), got (2, 2, 2)",
               surface.basis_matrix, np.ones((2, 2, 2)))

    def test_params_not_mutated(self, surface):
        p = np.array([[1.0, 1.0], [7.0, 1.0]])
        raises(DomainError, "outside the domain", surface.evaluate, p)
        assert p.tolist() == [[1.0, 1.0], [7.0, 1.0]]


# ---------------------------------------------------------------- anchors
class TestAnchors:
    def test_unknown(self, surface):
        # (4, 5) is not a vertex of the strip mesh: s = 1, t = 3 has no anchor
        raises(AnchorError, "no anchor has knot values (s, t) = (1, 3)", surface.anchor_at, 1, 3)
        raises(AnchorError, "no anchor has knot values (s, t) = (1/3, 3)",
               surface.anchor_at, "1/3", 3)
        assert surface.anchor_at(1, 2).index == (4, 4)

    def test_ambiguous_boundary_strip(self, surface):
        raises(AnchorError, "2 anchors share knot values (0, 3): index points [(2, 5), (3, 5)]",
               surface.anchor_at, 0, 3)
        raises(AnchorError, "4 anchors share knot values (0, 0): index points "
               "[(2, 2), (2, 3), (3, 2), (3, 3)]", surface.anchor_at, 0.0, 0)
        assert surface.position((3, 5)) == surface.position(surface.anchors[surface.position((3, 5))])

    def test_position(self, surface):
        raises(AnchorError, "index point (4, 5) is not an anchor of this T-mesh",
               surface.position, (4, 5))
        # outside the index range: no aliasing with another anchor's key
        raises(AnchorError, "index point (1, 14) is not an anchor", surface.position, (1, 14))
        raises(AnchorError, "index point (-1, 5) is not an anchor", surface.position, (-1, 5))
        for bad in [(2.5, 3), ("2", "3"), "23", (True, 3), (2,), (2, 3, 4), 7, None]:
            raises(AnchorError, "expected an Anchor or an index pair (i, j) of integers",
                   surface.position, bad)
        assert surface.position((np.int64(2), np.int32(2))) == 0
        other = TSpline(GRID, cp())
        stranger = other.anchors[other.position((4, 5))]
        raises(AnchorError, "index point (4, 5) is not an anchor", surface.position, stranger)

    def test_anchor_from_another_surface_with_other_knots(self, surface):
        from tsplines import Anchor
        from fractions import Fraction
        fake = Anchor((4, 4), (Fraction(7), Fraction(2)))
        raises(AnchorError, "does not belong to this surface", surface.position, fake)

    def test_anchor_at_garbage(self, surface):
        raises(KnotError, "s: knot value nan is not finite", surface.anchor_at, float("nan"), 0)
        raises(KnotError, "t: cannot read knot value 'abc'", surface.anchor_at, 0, "abc")


# ---------------------------------------------------------------- geometry
def test_normals_need_3d(surface2d):
    raises(GeometryError, "normals need 3D control points, this surface has dim=2",
           surface2d.normals, [[0.5, 0.5]])
    one = TSpline(GRID, cp(dim=1))
    raises(GeometryError, "this surface has dim=1", one.normals, [[0.5, 0.5]])
    # the dimension is checked before the parameters
    raises(GeometryError, "normals need 3D control points", surface2d.normals, [[99.0, 0.5]])


def test_error_hierarchy():
    for cls in (AnchorError, DomainError, GeometryError, KnotError, TMeshError):
        assert issubclass(cls, TSplineError) and issubclass(cls, ValueError)


# ---------------------------------------------------------------- found by trying (issue 11)
HUGE = 10 ** 400  # exact as a knot, but float(HUGE) overflows
LIMIT_KNOT = 2 ** 1022  # the largest knot magnitude accepted (docs/format.md)


def _huge_end(knots, value):
    """``knots`` with its last four values (the clamped end) replaced by ``value``."""
    return list(knots[:-4]) + [value] * 4


class TestKnotsTooLargeForFloats:
    def test_tmesh_and_tspline(self):
        s = _huge_end(S, HUGE)
        mesh = TMesh.from_grid(s, T)  # construction only normalises ...
        e = raises(TMeshError, "S[8]: knot value about 1e400 is too large", mesh.check)
        assert e.defects[0].kind == "knots" and e.defects[0].location == ("S", 8)
        assert "2**1022" in str(e)
        # ... TSpline checks its mesh before any float is formed (no OverflowError)
        raises(TMeshError, "T[0]: knot value about -1e400 is too large", TSpline,
               TMesh.from_grid(S, [-HUGE] * 4 + T[4:]), cp())
        mesh_args = (s, T, [(j, 0, 11) for j in range(12)], [(i, 0, 11) for i in range(12)])
        raises(TMeshError, "S[8]: knot value", lambda *a: TMesh(*a).check(), *mesh_args)

    def test_from_bspline(self):
        from fractions import Fraction
        raises(KnotError, "knots_s[5]: knot value about 1e400 is too large",
               TSpline.from_bspline, _huge_end(KU, HUGE), KV, np.zeros((5, 4, 3)))
        e = raises(KnotError, "knots_t[4]: knot value about 1e400 is too large",
                   TSpline.from_bspline, KU, _huge_end(KV, Fraction(HUGE, 3)), np.zeros((5, 4, 3)))
        assert "1/3" not in str(e)  # the 400 digits are not printed
        raises(KnotError, "knots_s[5]: knot value about 1e400", TSpline.from_bspline,
               _huge_end(KU, str(HUGE)), KV, np.zeros((5, 4, 3)))

    def test_distinct_knots_equal_as_floats(self):
        from fractions import Fraction
        tiny = Fraction(1, HUGE)
        raises(KnotError, "knots_s[3] = 0 and knots_s[4] = about 1e-400 are distinct but "
               "equal as floats (0.0)", TSpline.from_bspline,
               [0, 0, 0, 0, tiny, 1, 1, 1, 1], KV, np.zeros((5, 4, 3)))
        close = 1 + Fraction(1, 10 ** 20)
        raises(KnotError, "knots_s[4] = 1 and knots_s[5] = 100000000000000000001/"
               "100000000000000000000 are distinct but equal as floats (1.0)",
               TSpline.from_bspline, [0, 0, 0, 0, 1, close, 2, 2, 2, 2], KV,
               np.zeros((6, 4, 3)))

    def test_the_limit_is_accepted_and_evaluates(self):
        """Knots at +-2**1022 (every difference 2**1023, still finite) evaluate finitely,
        against the naive reference."""
        ku = [-LIMIT_KNOT] * 4 + [0] + [LIMIT_KNOT] * 4
        pts = np.random.default_rng(3).normal(size=(5, 4, 3))
        surf = TSpline.from_bspline(ku, KV, pts)
        params = [[-float(LIMIT_KNOT) * 0.5, 0.25], [0.0, 0.5], [float(LIMIT_KNOT), 1.0]]
        got = surf.evaluate(params)
        assert np.isfinite(got).all()
        want = ref.reference_surface(surf, params)[0]
        assert np.abs(got - want).max() <= 1e-12 * np.ptp(pts.reshape(-1, 3), axis=0).max()
        raises(KnotError, "knots_s[5]: knot value", TSpline.from_bspline,
               [-LIMIT_KNOT] * 4 + [0] + [2 * LIMIT_KNOT] * 4, KV, pts)


class TestEvaluationOverflow:
    def test_points_too_large(self):
        pts = cp()
        pts[5, 2] = 1e307
        e = raises(GeometryError, "control point 5 (anchor (2, 7)) is too large: |w x| = 1.000e+307",
                   TSpline, GRID, pts)
        assert "evaluation could overflow" in str(e) and "n = 64" in str(e)
        # finite point and weight whose product overflows
        w = np.ones(N_ANCHORS)
        w[7], pts = 1e200, cp()
        pts[7] = 1e200
        raises(GeometryError, "control point 7 (anchor (2, 9)) is too large: |w x| = inf",
               TSpline, GRID, pts, w)

    def test_weights_too_large_or_too_small(self):
        w = np.ones(N_ANCHORS)
        w[9] = 1e307
        raises(GeometryError, "weight 9 (anchor (3, 3)) is too large", TSpline, GRID, cp(), w)
        w[9] = 1e-300
        e = raises(GeometryError, "weight 9 (anchor (3, 3)) is too small: 1e-300 < 2**-969",
                   TSpline, GRID, cp(), w)
        assert "scale all weights up" in str(e)

    def test_from_bspline_and_with_control_points(self, surface):
        pts = np.zeros((5, 4, 3))
        pts[4, 3, 0] = -1e308
        raises(GeometryError, "control point 19 (anchor (6, 5)) is too large",
               TSpline.from_bspline, KU, KV, pts)
        raises(GeometryError, "control point 0 (anchor (2, 2)) is too large",
               surface.with_control_points, np.full((63, 3), 1e307))

    def test_the_limit_is_accepted_and_evaluates_finitely(self):
        """The sufficient bound: every |w x| and w at float max / (2 n), all of one sign
        (the worst case for the sums), on a T-spline with T-junctions and a rational one,
        evaluates to finite values at the corners, the knots and random parameters."""
        import tsplines
        from tsplines.surface import evaluation_limit
        for name in ("t_junctions", "rational"):
            base = tsplines.io.example(name)
            n = len(base)
            limit = evaluation_limit(n)
            w = np.full(n, limit) if name == "rational" else base.weights
            pts = np.full((n, base.dim), limit) / w[:, None]
            surf = TSpline(base.tmesh, pts, w)
            (s0, s1), (t0, t1) = base.domain
            g = np.random.default_rng(1).random((200, 2))
            params = np.c_[float(s0) + g[:, 0] * float(s1 - s0), float(t0) + g[:, 1] * float(t1 - t0)]
            ks = np.array([float(k) for k in base.tmesh.s_knots])
            kt = np.array([float(k) for k in base.tmesh.t_knots])
            params = np.r_[params, np.array(np.meshgrid(ks, kt)).reshape(2, -1).T]
            got = surf.evaluate(params)
            assert np.isfinite(got).all(), name
            want = ref.reference_surface(surf, params[::10])[0]
            assert np.abs(got[::10] - want).max() <= 1e-12 * np.abs(want).max(), name
            raises(GeometryError, "is too large", TSpline, base.tmesh, pts * 1.0000001, w)


class TestComplexAndNonNumberPoints:
    @pytest.mark.parametrize("bad, fragment", [
        (lambda p: p + 0j, "complex numbers (dtype complex128)"),
        (lambda p: p + 1e-3j, "complex numbers"),
        (lambda p: p.astype(str), "strings"),
        (lambda p: p > 0, "booleans"),
        (lambda p: np.array(p.tolist()[:-1] + [[None, 1, 2]], dtype=object), "NoneType None"),
        (lambda p: np.array(p.tolist()[:-1] + [[1j, 1, 2]], dtype=object), "the complex number 1j"),
        (lambda p: np.array(p.tolist()[:-1] + [[True, 1, 2]], dtype=object), "a boolean (True)"),
    ])
    def test_tspline_and_from_bspline(self, bad, fragment):
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no ComplexWarning (or any other) on the way
            raises(GeometryError, f"control_points must hold real numbers, got {fragment}",
                   TSpline, GRID, bad(cp()))
            raises(GeometryError, f"control_points must hold real numbers, got {fragment}",
                   TSpline.from_bspline, KU, KV, bad(cp(20)).reshape(5, 4, 3))

    def test_complex_weights(self):
        raises(GeometryError, "weights must hold real numbers, got complex numbers",
               TSpline, GRID, cp(), np.ones(N_ANCHORS) + 0j)
        raises(GeometryError, "weights must hold real numbers, got complex numbers",
               TSpline.from_bspline, KU, KV, np.zeros((5, 4, 3)), np.ones((5, 4), complex))

    def test_exact_numbers_are_accepted(self):
        from fractions import Fraction
        pts = np.array([[Fraction(k, 3), k, 2.5] for k in range(N_ANCHORS)], dtype=object)
        surf = TSpline(GRID, pts)
        assert surf.control_points.dtype == np.float64
        assert surf.control_points[4].tolist() == [4 / 3, 4.0, 2.5]
        assert TSpline(GRID, cp().astype(np.float32)).control_points.dtype == np.float64
        huge = np.array([[10 ** 400, 0, 0]] + cp()[1:].tolist(), dtype=object)
        raises(GeometryError, "control_points holds a number too large for a float",
               TSpline, GRID, huge)

    @pytest.mark.parametrize("shape", [(5, 4), (5, 4, 0)])
    def test_zero_dimensional_points(self, shape):
        raises(GeometryError, f"knot vectors of lengths 9 and 8 need control_points of shape "
               f"(5, 4, dim) with dim >= 1, got {shape}", TSpline.from_bspline, KU, KV,
               np.zeros(shape))
        raises(GeometryError, "control_points must have shape (n, dim), got (64, 0)",
               TSpline, GRID, np.zeros((64, 0)))


class TestTolerance:
    BAD = ["1e3", True, False, np.bool_(True), float("nan"), float("inf"), -float("inf"),
           -1e-300, -1, 1j, 1 + 0j, [0.1], b"1"]

    @pytest.fixture(scope="class")
    @classmethod
    def refined(cls):
        import tsplines
        from fractions import Fraction
        base = TSpline.from_bspline([0] * 4 + [1, 2] + [3] * 4, [0] * 4 + [1, 2] + [3] * 4,
                                    np.random.default_rng(0).random((6, 6, 3)))
        return tsplines.insert(base, Fraction(3, 2), 1).surface

    @pytest.mark.parametrize("tol", BAD, ids=repr)
    def test_rejected_everywhere(self, refined, tol):
        import tsplines
        from tsplines import remove_many
        before = (refined.control_points.copy(), refined.weights.copy(), refined.tmesh)
        anchor = (5, 4)
        for fn, args in ((tsplines.remove, (refined, anchor)), (tsplines.is_removable, (refined, anchor)),
                         (remove_many, (refined, [anchor])), (tsplines.simplify, (refined,))):
            with pytest.raises(tsplines.RemovalError) as info:
                fn(*args, tol=tol)
            assert str(info.value).startswith("tol must be a finite number >= 0 or None, got "), info.value
            assert repr(tol) in str(info.value)
        assert np.array_equal(refined.control_points, before[0])
        assert np.array_equal(refined.weights, before[1]) and refined.tmesh == before[2]

    @pytest.mark.parametrize("tol", [0, 0.0, 1e-3, np.float32(1e-3), np.float64(0.5), 7,
                                     __import__("fractions").Fraction(1, 2)], ids=repr)
    def test_real_numbers_accepted(self, refined, tol):
        import tsplines
        res = tsplines.remove(refined, (5, 4), tol=tol)
        assert isinstance(res, tsplines.Removal)
        assert res.removable or tol == 0  # (tol = 0 refuses a round-off bound > 0)

    def test_one_validator(self):
        """simplify and remove share removal.check_tolerance (one place for the rule)."""
        import inspect
        import sys
        from tsplines import removal
        simplify_module = sys.modules["tsplines.simplification"]
        assert simplify_module.check_tolerance is removal.check_tolerance
        assert "check_tolerance(tol)" in inspect.getsource(simplify_module.simplify)


class TestRead:
    def test_directory_missing_and_unreadable(self, tmp_path, monkeypatch):
        import pathlib
        import tsplines
        from tsplines import ReadError
        from tsplines.io.json_format import read_document
        for fn in (tsplines.read, read_document):
            raises(ReadError, f"{tmp_path}: is a directory, not a file", fn, tmp_path)
            raises(ReadError, f"{tmp_path}: is a directory, not a file", fn, str(tmp_path))
            raises(ReadError, "nothing: no such file", fn, tmp_path / "nothing")
            raises(ReadError, "nothing.json: no such file", fn, tmp_path / "nothing.json")
        path = tmp_path / "locked.json"
        path.write_bytes(tsplines.io.example_path("tensor_grid").read_bytes())

        def refuse(self):
            raise PermissionError(13, "Permission denied")
        monkeypatch.setattr(pathlib.Path, "read_bytes", refuse)
        for fn in (tsplines.read, read_document):
            raises(ReadError, "locked.json: permission denied", fn, path)


class TestJsonReading:
    """The reader reports the JSON location; the file is not changed."""

    @staticmethod
    def _doc():
        import json
        import tsplines
        return json.loads(tsplines.io.example_path("tensor_grid").read_text())

    def _fails(self, tmp_path, doc, fragment, raw=None):
        import json
        import tsplines
        from tsplines.io import json_format
        path = tmp_path / "bad.json"
        text = raw if raw is not None else json.dumps(doc)
        path.write_text(text)
        raises(tsplines.ReadError, fragment, tsplines.read, path)
        raises(tsplines.ReadError, fragment.replace("bad.json", "<document>"),
               json_format.from_dict, doc) if doc is not None else None
        assert path.read_text() == text
        return path

    def test_huge_knots(self, tmp_path):
        doc = self._doc()
        doc["knots"]["s"][-4:] = ["1" + "0" * 400] * 4
        self._fails(tmp_path, doc, "bad.json: knots.s[8]: knot value about 1e400 is too large")
        doc = self._doc()
        doc["knots"]["t"][-4:] = [f"{HUGE}/3"] * 4
        self._fails(tmp_path, doc, "bad.json: knots.t[7]: knot value about 1e400 is too large")
        # a JSON integer literal of 401 digits: the same
        doc = self._doc()
        text = __import__("json").dumps(doc).replace('"s": ["0", "0", "0", "0"', '"s": [0, 0, 0, 0', 1)
        text = text.replace('"1", "1", "1", "1"], "t"', f'{HUGE}, {HUGE}, {HUGE}, {HUGE}], "t"', 1)
        self._fails(tmp_path, None, "bad.json: knots.s[8]: knot value about 1e400 is too large",
                    raw=text)

    def test_points_whose_evaluation_would_overflow(self, tmp_path):
        doc = self._doc()
        doc["control_points"][3]["point"][1] = 1.7e308
        anchor = tuple(doc["control_points"][3]["anchor"])
        self._fails(tmp_path, doc, f"bad.json: control_points[3].point: anchor {anchor} point "
                    "is too large: |w x| = 1.700e+308")
        doc = self._doc()
        doc["control_points"][5]["weight"] = 1e-300
        self._fails(tmp_path, doc, "bad.json: control_points[5].weight: anchor")

    @pytest.mark.parametrize("value, fragment", [("1.0", "a string"), (True, "a boolean"),
                                                 (None, "null"), ([1], "an array")])
    def test_non_number_coordinates(self, tmp_path, value, fragment):
        doc = self._doc()
        doc["control_points"][2]["point"][0] = value
        self._fails(tmp_path, doc, f"bad.json: control_points[2].point[0]: expected a number, "
                    f"got {fragment}")
