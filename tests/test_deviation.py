"""The guaranteed deviation bound ``tsplines.deviation_bound`` (docs/simplification.md,
"Guaranteed deviation bound"; docs/theory.md section 10.2).

Every bound is checked against a dense measurement (``tsplines.testing.max_deviation``,
plain evaluation on a grid plus all knot lines) and, on small cases, against the naive
reference evaluator of ``tests/reference.py``: the bound is never below the measured
maximum (up to the measurement's own round-off), and on typical cases it is within 2x
of it. Tolerances are relative to the spread (bounding-box diagonal) of the control points.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tsplines
from reference import reference_surface
from tsplines import DeviationBound, DomainError, GeometryError, ParameterError, deviation_bound
from tsplines.deviation import restriction_matrices
from tsplines.testing import max_deviation, random_bspline, random_tspline

EPS = np.finfo(float).eps
HYP = settings(max_examples=20, derandomize=True, deadline=None,
               suppress_health_check=[HealthCheck.too_slow])


def spread(*surfaces) -> float:
    pts = np.concatenate([s.control_points for s in surfaces])
    return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))


def round_off(*surfaces) -> float:
    """What a bound of identical surfaces may be: 1e-12 of the spread, times the squared
    weight ratio (the rational bound divides by both denominators' minima)."""
    w = np.concatenate([s.weights for s in surfaces])
    return 1e-12 * spread(*surfaces) * float(w.max() / w.min()) ** 2


def noise(*surfaces) -> float:
    """Round-off of a dense measurement: evaluation errs by a few eps of |P|."""
    return 64 * EPS * max(float(np.abs(s.control_points).max()) for s in surfaces)


def moved(surface, offset=0.0, scale=1.0):
    return surface.with_control_points(surface.control_points * scale + offset)


def perturbed(surface, size, seed):
    rng = np.random.default_rng(seed)
    return surface.with_control_points(surface.control_points
                                       + size * rng.normal(size=surface.control_points.shape))


def inserted(surface, seed, count=3):
    """``surface`` refined by a few random insertions (the same surface)."""
    rng = np.random.default_rng(seed)
    out = surface
    done = 0
    for _ in range(40):
        if done == count:
            break
        (s0, s1), (t0, t1) = out.domain
        m = out.tmesh
        # a new point on an existing full line: a knot value of one direction, random other
        if rng.random() < 0.5:
            t = m.t_knots[int(rng.integers(4, m.N - 3))]
            s = s0 + (s1 - s0) * int(rng.integers(1, 63)) / 64
        else:
            s = m.s_knots[int(rng.integers(4, m.M - 3))]
            t = t0 + (t1 - t0) * int(rng.integers(1, 63)) / 64
        try:
            out = tsplines.insert(out, s, t).surface
            done += 1
        except tsplines.RefinementError:
            continue
    return out


def check(a, b, *, tight=True, **kw) -> DeviationBound:
    r = deviation_bound(a, b, **kw)
    dense, _ = max_deviation(a, b, n=161, region=kw.get("region"))
    assert r.bound >= dense - noise(a, b), (r, dense)
    assert r.sampled <= r.bound
    # `sampled` is a real deviation, at `where`
    s, t = r.where
    at = float(np.linalg.norm(a.evaluate([[s, t]]) - b.evaluate([[s, t]])))
    assert abs(at - r.sampled) <= noise(a, b) + 1e-9 * r.sampled, (at, r)
    if tight and dense > 1e6 * noise(a, b):
        assert r.bound <= 2 * dense, (r, dense)
    return r


# ---------------------------------------------------------------- building blocks
def test_restriction_matrices_match_evaluation():
    rng = np.random.default_rng(0)
    lo = rng.random(50) * 0.5
    hi = lo + rng.random(50) * (1 - lo)
    R = restriction_matrices(lo, hi)
    c = rng.normal(size=(50, 4))
    sub = np.einsum("nij,nj->ni", R, c)
    x = rng.random(7)
    from tsplines.extraction import bernstein
    for n in range(50):
        full = bernstein(lo[n] + x * (hi[n] - lo[n])) @ c[n]
        part = bernstein(x) @ sub[n]
        assert np.allclose(full, part, rtol=0, atol=1e-13)
    assert np.array_equal(restriction_matrices(np.zeros(1), np.ones(1))[0], np.eye(4))
    assert (R >= 0).all() and np.allclose(R.sum(axis=2), 1, atol=1e-15)


# ---------------------------------------------------------------- identical surfaces
@pytest.mark.parametrize("rational", [False, True])
@pytest.mark.parametrize("kind", ["bspline", "tspline"])
def test_identical_surfaces_bound_at_round_off(kind, rational):
    for seed in range(3):
        if kind == "bspline":
            a = random_bspline(7, 6, seed=seed, rational=rational)
        else:
            a = random_tspline(9, 9, seed=seed, rational=rational)
        b = inserted(a, seed)
        assert len(b) > len(a)
        r = deviation_bound(a, b)
        assert 0 <= r.bound <= round_off(a, b), r
        assert deviation_bound(a, a).bound <= round_off(a)


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (1e9, 1.0), (0.0, 1e-6), (0.0, 1e6),
                                           (-3e5, 1e3)])
def test_identical_surfaces_translated_and_scaled(offset, scale):
    a = random_tspline(9, 8, seed=4, rational=True)
    b = inserted(a, 4)
    a2, b2 = moved(a, offset, scale), moved(b, offset, scale)
    r = deviation_bound(a2, b2)
    # moving rounds the points to ulp(offset): the moved copies really differ by that
    carry = 16 * EPS * abs(offset) * float(a.weights.max() / a.weights.min()) ** 2
    assert r.bound <= round_off(a2, b2) + carry, r
    assert r.bound >= max_deviation(a2, b2, n=101)[0] - noise(a2, b2)


@pytest.mark.parametrize("rational", [False, True])
def test_constant_shift_is_exact(rational):
    """b = a + v: the deviation is |v| everywhere (an exact oracle)."""
    a = random_tspline(9, 9, seed=5, rational=rational)
    v = np.array([3e-3, -4e-3, 1.2e-2])
    b = moved(a, v)
    r = deviation_bound(a, b)
    exact = float(np.linalg.norm(v))
    assert exact * (1 - 1e-12) <= r.bound <= exact * (1.25 if rational else 1 + 1e-9), r
    assert abs(r.sampled - exact) <= 1e-12 * exact + noise(a, b)
    measured, _ = max_deviation(a, b, n=31)
    assert abs(measured - exact) <= 1e-12 * exact + noise(a, b)


# ---------------------------------------------------------------- perturbed surfaces
@HYP
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans(), tspline=st.booleans(),
       size=st.sampled_from([1e-1, 1e-3, 1e-6]))
def test_bound_above_dense_and_tight(seed, rational, tspline, size):
    if tspline:
        a = random_tspline(8, 8, seed=seed, rational=rational)
    else:
        a = random_bspline(6, 7, seed=seed, rational=rational)
    b = perturbed(inserted(a, seed, count=2), size, seed + 1)
    check(a, b)


@HYP
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans(), tspline=st.booleans())
def test_different_knot_grids(seed, rational, tspline):
    """Two unrelated surfaces on [0, 1]^2: the common refinement of both grids."""
    if tspline:
        a = random_tspline(8, 7, seed=seed, rational=rational)
        b = random_tspline(7, 9, seed=seed + 7, rational=rational, multiplicities=(1, 2))
    else:
        a = random_bspline(6, 7, seed=seed, rational=rational)
        b = random_bspline(7, 5, seed=seed + 7, rational=rational)
    b = b.with_control_points(b.control_points * 0.1 + a.control_points.mean(axis=0))
    check(a, b)


def test_simplified_surface():
    """The bound of ``simplify(tol=)``'s result against its input: within 2x of the
    measured deviation; simplify's own reported bound (the smaller of two guaranteed
    bounds) is never below what is measured and within tol."""
    n = 10
    knots = [0.0] * 4 + list(np.arange(1, n - 3) / (n - 3)) + [1.0] * 4
    g = np.linspace(0, 1, n)
    x, y = np.meshgrid(g, g, indexing="ij")
    a = tsplines.TSpline.from_bspline(
        knots, knots, np.stack([x, y, np.sin(2 * x) * np.cos(1.5 * y) + 0.5 * x * y], -1))
    res = tsplines.simplify(a, tol=1e-2)
    assert len(res.surface) < len(a)
    r = check(a, res.surface)
    assert r.sampled <= res.deviation_bound * (1 + 1e-12) <= 1e-2
    assert res.max_deviation <= res.deviation_bound


def test_tol_settles_the_question():
    a = random_tspline(9, 9, seed=61, rational=True)
    b = perturbed(a, 1e-3, 62)
    full = deviation_bound(a, b)
    dense, _ = max_deviation(a, b, n=161)
    above = deviation_bound(a, b, tol=dense * 0.5)  # certainly violated
    assert above.sampled > dense * 0.5 and above.bound >= dense - noise(a, b)
    below = deviation_bound(a, b, tol=full.bound * 3)  # certainly within
    assert dense - noise(a, b) <= below.bound <= full.bound * 3
    assert below.splits <= full.splits


def test_non_standard_tspline():
    """A non-AS mesh whose blending functions do not sum to 1: with unit weights the
    surface is still rational (the denominator is the sum), and the bound treats it so."""
    a = random_tspline(8, 8, seed=0)
    p = np.random.default_rng(0).random((400, 2))
    total = np.asarray(a.basis_matrix(p, rational=False).sum(axis=1)).ravel()
    assert not a.is_rational and total.min() < 0.9
    for size in (1e-2, 1e-5):
        check(a, perturbed(a, size, 71))
    assert deviation_bound(a, inserted(a, 72, 2)).bound <= round_off(a)


@pytest.mark.parametrize("dim", [1, 2, 4])
def test_other_dimensions(dim):
    a = random_tspline(8, 8, dim=dim, seed=81 + dim, rational=dim == 2)
    check(a, perturbed(inserted(a, 82, 2), 1e-3, 83))


@pytest.mark.parametrize("offset", [0, 10 ** 6])
def test_parameter_domain_away_from_zero(offset):
    """Integer knots on [offset, offset + 9]: cell widths 1, knot values up to 10^6."""
    rng = np.random.default_rng(91)
    knots = [offset] * 4 + [offset + k for k in range(1, 9)] + [offset + 9] * 4
    a = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(12, 12, 3)),
                                      rng.uniform(0.5, 2, size=(12, 12)))
    b = inserted(a, 92, 2)
    assert deviation_bound(a, b).bound <= round_off(a, b)
    check(a, perturbed(b, 1e-3, 93))
    check(a, perturbed(b, 1e-3, 93), region=(offset + 2.5, offset + 4, offset, offset + 1.5))


def test_against_reference_evaluator():
    a = random_tspline(8, 8, seed=11, rational=True)
    b = perturbed(inserted(a, 11, 2), 1e-2, 12)
    r = deviation_bound(a, b)
    g = np.linspace(0, 1, 15)
    p = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    p = np.vstack([p, [r.where]])  # the point of the sampled maximum, independently
    ref = np.linalg.norm(reference_surface(a, p)[0] - reference_surface(b, p)[0], axis=1).max()
    assert ref - noise(a, b) <= r.bound <= 2 * ref


@settings(max_examples=8, derandomize=True, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans())
def test_bound_above_reference_samples(seed, rational):
    """Small random T-splines with different meshes: the bound is above every deviation
    the naive reference evaluator finds (grid, knot-line crossings, and `where`)."""
    a = random_tspline(6, 7, seed=seed, rational=rational, removals=4)
    b = random_tspline(7, 6, seed=seed + 1, rational=rational, removals=4)
    b = b.with_control_points(0.2 * b.control_points + a.control_points.mean(axis=0))
    r = deviation_bound(a, b)
    knots = np.unique([float(x) for x in a.tmesh.s_knots + b.tmesh.s_knots])
    g = np.unique(np.concatenate([np.linspace(0, 1, 6), knots]))
    p = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    p = np.vstack([p, [r.where]])
    ref = np.linalg.norm(reference_surface(a, p)[0] - reference_surface(b, p)[0], axis=1)
    assert ref.max() - noise(a, b) <= r.bound
    assert abs(ref[-1] - r.sampled) <= noise(a, b) + 1e-9 * r.sampled


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (1e9, 1.0), (0.0, 1e-6), (0.0, 1e6)])
def test_translated_and_scaled_copies(offset, scale):
    a = random_tspline(8, 8, seed=21, rational=True)
    b = perturbed(inserted(a, 21, 2), 1e-3, 22)
    r0 = deviation_bound(a, b)
    r = deviation_bound(moved(a, offset, scale), moved(b, offset, scale))
    # the bound follows the geometry: scaled by `scale`, translation only adds round-off
    # (the difference itself carries eps * offset from rounding the moved points)
    sp = spread(a, b) * scale
    carry = 8 * EPS * (abs(offset) + scale * float(np.abs(a.control_points).max()))
    assert abs(r.bound - r0.bound * scale) <= 1e-10 * sp + 4 * carry, (r, r0)
    assert r.bound >= max_deviation(moved(a, offset, scale), moved(b, offset, scale),
                                    n=101)[0] - noise(moved(a, offset, scale))


# ---------------------------------------------------------------- region
def test_region_restriction():
    a = random_tspline(10, 10, seed=31)
    b = perturbed(a, 1e-3, 32)
    full = deviation_bound(a, b)
    parts = []
    for box in [(0.0, 0.5, 0.0, 0.5), (0.5, 1.0, 0.0, 0.5), (0.0, 0.5, 0.5, 1.0),
                (0.5, 1.0, 0.5, 1.0)]:
        r = check(a, b, region=box)
        s, t = r.where
        assert box[0] <= s <= box[1] and box[2] <= t <= box[3]
        parts.append(r)
    # the whole domain is the union of the four boxes
    assert max(p.sampled for p in parts) <= full.bound
    assert full.sampled <= max(p.bound for p in parts)
    small = check(a, b, region=(0.3, 0.35, 0.6, 0.62), tight=False)
    assert small.bound <= full.bound * (1 + 1e-9)


def test_region_is_local_on_a_large_surface():
    """A small box of a 60 x 60 B-spline: only the anchors near the box are used."""
    rng = np.random.default_rng(5)
    knots = [0.0] * 4 + list(np.arange(1, 57) / 57) + [1.0] * 4
    a = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(60, 60, 3)))
    b = perturbed(a, 1e-4, 6)
    r = check(a, b, region=(0.41, 0.45, 0.2, 0.23))
    assert r.cells < 50


# ---------------------------------------------------------------- budget and errors
def test_split_budget_zero_is_still_a_bound():
    a = random_tspline(8, 8, seed=41, rational=True)
    b = perturbed(a, 1e-2, 42)
    r0 = deviation_bound(a, b, max_splits=0)
    r = deviation_bound(a, b)
    dense, _ = max_deviation(a, b, n=161)
    assert r0.splits == 0 and r0.bound >= r.bound - 1e-15 and r.bound >= dense - noise(a, b)


def test_ratio_controls_the_tightness():
    a = random_tspline(8, 8, seed=43, rational=True)
    b = perturbed(a, 1e-2, 44)
    dense, _ = max_deviation(a, b, n=161)
    loose = deviation_bound(a, b, ratio=2.0)
    tight = deviation_bound(a, b, ratio=1.02)
    assert tight.bound <= 1.02 * tight.sampled * (1 + 1e-12)
    assert tight.splits >= loose.splits
    assert dense - noise(a, b) <= tight.bound <= loose.bound * (1 + 1e-12)
    assert loose.bound <= 2 * loose.sampled


def test_errors_and_inputs_unchanged():
    a = random_tspline(8, 8, seed=51)
    b = perturbed(a, 1e-2, 52)
    cp = a.control_points.copy()
    other = random_bspline(6, 6, seed=1)
    other = dataclasses.replace(other)
    knots = [0, 0, 0, 0, 1, 2, 2, 2, 2]
    wide = tsplines.TSpline.from_bspline(knots, knots, np.zeros((5, 5, 3)))
    with pytest.raises(DomainError, match="different domains"):
        deviation_bound(a, wide)
    with pytest.raises(DomainError, match="different domains"):
        max_deviation(a, wide)
    with pytest.raises(GeometryError, match="dimensions"):
        deviation_bound(a, a.with_control_points(a.control_points[:, :2]))
    with pytest.raises(GeometryError, match="TSpline"):
        deviation_bound(a, "b")
    for bad in [(0.2, 0.1, 0, 1), (0, 2, 0, 1), (0, 1, 0), (0, 1, 0, math.nan), "box"]:
        with pytest.raises(DomainError):
            deviation_bound(a, b, region=bad)
    for bad in [-1, 1.5, True, "3"]:
        with pytest.raises(ParameterError):
            deviation_bound(a, b, max_splits=bad)
    with pytest.raises(ParameterError):
        deviation_bound(a, b, ratio=0.5)
    for bad in [-1e-3, math.inf, "x", "1e-3", True]:
        with pytest.raises(ParameterError):
            deviation_bound(a, b, tol=bad)
    assert np.array_equal(a.control_points, cp)
    r = deviation_bound(a, b)
    assert r == deviation_bound(a, b)  # deterministic, frozen with ==
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.bound = 0.0
