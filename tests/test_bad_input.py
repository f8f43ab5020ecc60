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
N_ANCHORS = len(GRID.anchors)  # 64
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
        return isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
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
                   TSpline, dangling, cp(len(dangling.anchors)))
        assert [d.kind for d in e.defects] == ["dangling"] and e.defects[0].location == (5, 6)


# ---------------------------------------------------------------- knots
class TestKnots:
    def test_decreasing(self):
        e = raises(TMeshError, "S decreases at index 5: 2 > 1", TSpline,
                   TMesh.from_grid([0, 0, 0, 0, 2, 1, 3, 4, 5, 5, 5, 5], T), cp())
        assert e.defects[0].location == ("S", 5)
        raises(KnotError, "knots_u decreases at index 5: 3/2 > 1", TSpline.from_bspline,
               [0, 0, 0, 0, 1.5, 1, 1, 1, 1], KV, np.zeros((5, 4, 3)))

    def test_unclamped(self):
        raises(KnotError, "knots_v is not clamped at the start", TSpline.from_bspline,
               KU, [0, 0, 0, 0.5, 1, 1, 1, 1], np.zeros((5, 4, 3)))
        raises(KnotError, "knots_u is not clamped at the end", TSpline.from_bspline,
               [0, 0, 0, 0, 0.5, 1, 1, 1, 2], KV, np.zeros((5, 4, 3)))
        raises(TMeshError, "T is not clamped at the start",
               TMesh.from_grid(S, [0, 0, 0, 1, 2, 3, 4, 5, 6, 6, 6, 6]).check)

    def test_interior_multiplicity_four(self):
        raises(KnotError, "knots_u repeats the interior value 1/2 more than 3 times (at index 7)",
               TSpline.from_bspline, [0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1], KV,
               np.zeros((8, 4, 3)))

    def test_too_short(self):
        raises(KnotError, "knots_u has 6 values; a clamped cubic knot vector needs at least 8",
               TSpline.from_bspline, [0, 0, 0, 1, 1, 1], KV, np.zeros((2, 4, 3)))

    def test_nan_and_inf_knots(self):
        raises(KnotError, "knots_u[4]: knot value nan is not finite", TSpline.from_bspline,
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
        raises(KnotError, "knots_v: a knot vector must be a sequence of values",
               TSpline.from_bspline, KU, 5, np.zeros((5, 4, 3)))

    def test_knot_vectors_are_not_mutated(self):
        ku = [0, 0, 0, 0, 1.5, 1, 1, 1, 1]
        arr = np.array(KV, dtype=float)
        raises(KnotError, "knots_u decreases", TSpline.from_bspline, ku, arr, np.zeros((5, 4, 3)))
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
