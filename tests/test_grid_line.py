"""simplify's whole-line step on a tensor grid (tsplines.knot_lines.remove_grid_line).

On a tensor grid with empty index lines (what simplification leaves), a complete interior
line is removed by B-spline knot removal per row instead of the paper's fixed point on
the line's edges (``removal_steps.remove_units``). The two must agree: the same decision
and reason, the same removed anchors and new mesh, the same control points. Oracles:
``remove_units`` (the fixed point), the naive reference evaluator of tests/reference.py
(the new surface equals the old one at 1e-12 of the model's size), and scipy's NdBSpline
of the grid without its empty lines. Every case also moved far from the origin and
rescaled.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import NdBSpline

import tsplines
from tsplines.knot_lines import grid_lines, remove_grid_line
from tsplines.removal_steps import remove_units

from reference import allowed, reference_surface

PLACEMENTS = [(1.0, 0.0), (1.0, 1e6), (1e-6, 0.0), (1e6, -1e9), (1e-3, 1e3)]


def size(surface) -> float:
    return float(np.linalg.norm(np.ptp(surface.control_points, axis=0)))


def placed(surface, scale: float, shift: float):
    return tsplines.TSpline(surface.tmesh, surface.control_points * scale + shift,
                            surface.weights)


def refined_grid(seed: int, rational: bool = False):
    """A random B-spline with a few inserted knot lines (removable again) and, for odd
    seeds, perturbed points (then nothing is removable)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(6, 9))
    knots = [0, 0, 0] + list(range(n)) + [n - 1] * 3
    w = rng.uniform(0.5, 2.0, size=(n + 2, n + 2)) if rational else None
    s = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(n + 2, n + 2, 3)),
                                      weights=w)
    for k in range(3):
        v = F(int(rng.integers(1, 8 * (n - 1))), 8)
        try:
            s = tsplines.insert_knot_line(s, **({"s": v} if k % 2 else {"t": v})).surface
        except tsplines.TSplineError:
            pass  # an existing knot
    if seed % 2:
        cp = s.control_points + rng.normal(scale=1e-3, size=s.control_points.shape)
        s = tsplines.TSpline(s.tmesh, cp, s.weights)
    return s


def complete_lines(mesh, axis):
    segs = mesh.vertical if axis == 0 else mesh.horizontal
    last = mesh.M if axis == 0 else mesh.N
    return [k for k in range(4, last - 3) if len(segs[segs[:, 0] == k]) == 1]


def both(surface, axis, k):
    mesh = surface.tmesh
    other = mesh.N if axis == 0 else mesh.M
    return (remove_grid_line(surface, axis, k),
            remove_units(surface, 1 - axis, k, 0, other, None, compact=False))


def assert_same(a, b, surface):
    if a is None:  # declined: only when a new weight would not be positive
        assert not b.removable and "non-positive weight" in b.reason
        return
    assert a.removable == b.removable, (a.reason, b.reason)
    assert sorted(x.index for x in a.removed) == sorted(x.index for x in b.removed)
    assert [x.knots for x in sorted(a.removed)] == [x.knots for x in sorted(b.removed)]
    # the same residue terms: centres, knots and homogeneous values
    ta = sorted(a.residue_terms, key=lambda t: t.center)
    tb = sorted(b.residue_terms, key=lambda t: t.center)
    assert [(t.center, t.knots) for t in ta] == [(t.center, t.knots) for t in tb]
    h = surface.homogeneous_control_points
    for x, y in zip(ta, tb):
        assert np.abs(x.value - y.value).max() <= allowed(h), (x.center, x.value, y.value)
    if not a.removable:  # the same kind of refusal (the sizes they quote are measured
        assert a.reason.split(":")[0] == b.reason.split(":")[0]  # differently)
        return
    ma, mb = a.surface.tmesh, b.surface.tmesh
    assert ma.s_knots == mb.s_knots and ma.t_knots == mb.t_knots
    assert np.array_equal(ma.horizontal, mb.horizontal)
    assert np.array_equal(ma.vertical, mb.vertical)
    cp_b = b.surface.control_points
    assert np.abs(a.surface.control_points - cp_b).max() <= allowed(cp_b)
    assert np.abs(a.surface.weights - b.surface.weights).max() <= 1e-12
    # the new surface is the old one (reference evaluator), and its bound holds
    params = tsplines.testing.sample_params(surface, 400, seed=1)
    want = reference_surface(surface, params)[0]
    dev = float(np.linalg.norm(reference_surface(a.surface, params)[0] - want, axis=1).max())
    assert dev <= allowed(want)
    assert dev <= a.deviation_bound * (1 + 1e-9) + allowed(want, 1e-14)
    parts = tsplines.removal.bound_parts(a)
    assert parts is not None and parts[0] >= 0 and parts[1] >= 0


def remove_inserted_line(surface, seed):
    """A removable whole-line removal of ``surface`` by the fixed point, or None."""
    for axis in (0, 1):
        for k in complete_lines(surface.tmesh, axis):
            a, b = both(surface, axis, k)
            if b.removable:
                return a, b, axis, k
    return None


@pytest.mark.parametrize("scale, shift", PLACEMENTS)
@pytest.mark.parametrize("seed", range(3))
def test_agrees_with_the_fixed_point_on_every_line(seed, scale, shift):
    """Every complete line of a refined grid, and again after one removal left an empty
    index line: the direct path decides and removes as the fixed point does."""
    s = placed(refined_grid(seed, rational=seed % 3 == 2), scale, shift)
    seen_removable = False
    every = (scale, shift) == (1.0, 0.0)  # moved copies: a few lines each (the time)
    for round_ in range(2):
        for axis in (0, 1):
            lines = complete_lines(s.tmesh, axis)
            for k in lines if every else lines[::4]:
                a, b = both(s, axis, k)
                assert_same(a, b, s)
                seen_removable |= b.removable
        got = remove_inserted_line(s, seed)
        if got is None:
            break
        s = got[1].surface  # an empty index line from now on
        assert grid_lines(s.tmesh) is not None
        assert len(grid_lines(s.tmesh)[got[2]]) == (s.tmesh.M if got[2] == 0
                                                    else s.tmesh.N)  # one line fewer
    if seed % 2 == 0 and every:
        assert seen_removable  # the inserted lines are removable again


@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), placement=st.sampled_from(PLACEMENTS))
def test_agrees_on_random_grids(seed, placement):
    s = placed(refined_grid(seed), *placement)
    for axis in (0, 1):
        for k in complete_lines(s.tmesh, axis)[:2]:
            assert_same(*both(s, axis, k), s)


def test_result_is_the_bspline_without_the_knot():
    """Against scipy: an inserted line removed from a grid with an empty index line gives
    the B-spline on the knots in use (NdBSpline of the compacted net), exactly the
    original surface."""
    s0 = refined_grid(0)
    s = s0
    got = remove_inserted_line(s, 0)
    s = got[1].surface  # one empty line
    got = remove_inserted_line(s, 0)
    assert got is not None
    a, _, axis, k = got
    new = a.surface
    cols, rows = grid_lines(new.tmesh)
    S = np.array([float(new.tmesh.s_knots[i]) for i in cols])
    T = np.array([float(new.tmesh.t_knots[j]) for j in rows])
    net = new.homogeneous_control_points.reshape(len(cols) - 4, len(rows) - 4, -1)
    params = tsplines.testing.sample_params(s, 300, seed=2)
    h = NdBSpline((S, T), net, 3)(params)
    want = reference_surface(s0, params)[0]
    assert np.abs(h[:, :-1] / h[:, -1:] - want).max() <= allowed(want)


def test_declines_what_it_does_not_cover():
    """``None`` (the fixed point decides) off a tensor grid, for a repeated knot, and for
    a line that is not in use."""
    t_mesh = tsplines.io.example("t_junctions")
    assert grid_lines(t_mesh.tmesh) is None
    assert remove_grid_line(t_mesh, 0, 4) is None
    knots = [0, 0, 0, 0, 1, 2, 2, 3, 4, 5, 5, 5, 5]  # 2 is a double knot: lines 5 and 6
    rng = np.random.default_rng(0)
    s = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(9, 9, 3)))
    assert s.tmesh.s_knots[5] == s.tmesh.s_knots[6] == 2
    assert remove_grid_line(s, 0, 5) is None and remove_grid_line(s, 1, 6) is None
    assert remove_grid_line(s, 0, 4) is not None
    got = remove_inserted_line(refined_grid(0), 0)
    emptied = got[1].surface
    assert remove_grid_line(emptied, got[2], got[3]) is None  # the empty line


def test_simplify_takes_the_same_lines_and_points():
    """simplify with the direct path gives what the fixed point gives (the whole-line
    step patched back to remove_units), bit for bit."""
    from tsplines import simplification
    rng = np.random.default_rng(4)
    knots = [0, 0, 0] + list(range(7)) + [6] * 3
    s = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(9, 9, 3)))
    for k, v in enumerate((F(5, 2), F(7, 4), F(9, 2), F(1, 3))):
        s = tsplines.insert_knot_line(s, **({"s": v} if k % 2 else {"t": v})).surface
    s = tsplines.insert(s, F(7, 4), F(3, 8)).surface  # a T-junction for the skeleton
    original = simplification.remove_grid_line
    used = []

    def counted(*a):
        got = original(*a)
        used.append(got is not None and got.removable)
        return got
    try:
        simplification.remove_grid_line = counted
        fast = tsplines.simplify(s)
        simplification.remove_grid_line = lambda *a: None
        slow = tsplines.simplify(s)
    finally:
        simplification.remove_grid_line = original
    assert sum(used) >= 4  # the inserted lines went by the direct path
    assert [a.index for a in fast.removed] == [a.index for a in slow.removed]
    assert len(fast.removed) >= 5
    assert np.array_equal(fast.surface.control_points, slow.surface.control_points)
    assert fast.surface.tmesh.s_knots == slow.surface.tmesh.s_knots
    assert [(r.name, r.checked, r.removed) for r in fast.rounds] == \
        [(r.name, r.checked, r.removed) for r in slow.rounds]
