"""The guaranteed deviation bound ``tsplines.deviation_bound`` (docs/simplification.md,
"Guaranteed deviation bound"; docs/theory_deviation.md).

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
    assert r.sampled <= dense + noise(a, b) or r.sampled <= 1.01 * dense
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
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans())
def test_different_knot_grids(seed, rational):
    """Two unrelated B-splines on [0, 1]^2: the common refinement of both grids."""
    a = random_bspline(6, 7, seed=seed, rational=rational)
    b = random_bspline(7, 5, seed=seed + 7, rational=rational)
    b = moved(b, 0.0, 0.05)
    a = moved(a, 0.0, 0.05)
    b = b.with_control_points(b.control_points * 0.1 + a.control_points.mean(axis=0))
    check(a, b)


def test_against_reference_evaluator():
    a = random_tspline(8, 8, seed=11, rational=True)
    b = perturbed(inserted(a, 11, 2), 1e-2, 12)
    r = deviation_bound(a, b)
    g = np.linspace(0, 1, 41)
    p = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    ref = np.linalg.norm(reference_surface(a, p)[0] - reference_surface(b, p)[0], axis=1).max()
    assert ref - noise(a, b) <= r.bound <= 2 * ref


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
    assert np.array_equal(a.control_points, cp)
    r = deviation_bound(a, b)
    assert r == deviation_bound(a, b)  # deterministic, frozen with ==
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.bound = 0.0
