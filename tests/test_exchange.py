""".3dm patches (rational where a Bézier weight differs from 1), exact knots on import, and
to_splinepy, each against TSpline.evaluate (tests/reference.py checks evaluate itself)."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest

import tsplines
from tsplines import TSpline
from tsplines.bezier import bezier_extraction
from tsplines.export import (UnsupportedSplineError, from_splinepy, read_3dm_nurbs, to_splinepy,
                             write_3dm)
from tsplines.knots import snap_knot, snap_knot_vector
from tsplines.testing import random_bspline, random_tspline, sample_params

rhino3dm = pytest.importorskip("rhino3dm")
splinepy = pytest.importorskip("splinepy")

EXAMPLES = tsplines.io.example_names()
COPIES = [(1.0, 0.0), (1.0, 1e6), (1.0, 1e9), (1e-6, 0.0), (1e6, 0.0)]


def _copy(surface, scale, shift):
    return dataclasses.replace(surface, control_points=surface.control_points * scale + shift)


def _tol(surface):
    """1e-12 of the control points' bounding-box diagonal, plus the rounding floor of
    coordinates far from 0 (a translated copy's points carry eps * |P| themselves)."""
    p = surface.control_points
    diag = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    return 1e-12 * diag + 8 * np.finfo(float).eps * float(np.abs(p).max())


def _inside(e, p):
    return ((p[:, 0] >= float(e.s[0])) & (p[:, 0] <= float(e.s[1]))
            & (p[:, 1] >= float(e.t[0])) & (p[:, 1] <= float(e.t[1])))


def test_all_examples_present():
    assert {"non_as", "rational"} <= set(EXAMPLES)


# ------------------------------------------------------------------ .3dm
@pytest.mark.parametrize("name", EXAMPLES)
@pytest.mark.parametrize("scale, shift", COPIES)
def test_3dm_every_example_read_back_by_rhino(tmp_path, name, scale, shift):
    surface = _copy(tsplines.io.example(name), scale, shift)
    path = tmp_path / "s.3dm"
    count = write_3dm(surface, path)
    ext = bezier_extraction(surface)
    weights = ext.bezier_points(surface)[:, :, -1]
    objs = list(rhino3dm.File3dm.Read(str(path)).Objects)
    assert len(objs) == count == len(ext.elements)
    params = sample_params(surface, 400, seed=2)
    want = surface.evaluate(params)
    worst, covered = 0.0, np.zeros(len(params), bool)
    for obj, e in zip(objs, ext.elements):
        srf = obj.Geometry
        deviates = bool(np.any(np.abs(weights[e.index] - 1) > 1e-14))
        assert srf.IsRational == (surface.is_rational or deviates)
        inside = _inside(e, params)
        covered |= inside
        for k in np.flatnonzero(inside):
            p = srf.PointAt(*params[k])
            worst = max(worst, float(np.abs(np.array([p.X, p.Y, p.Z])[:surface.dim]
                                            - want[k]).max()))
    assert covered.all()
    assert worst <= _tol(surface), worst


def test_3dm_non_as_needs_rational_patches(tmp_path):
    # the case of issue 14: unit control weights, Bézier weights 0.93..1
    surface = tsplines.io.example("non_as")
    assert not surface.is_rational
    w = bezier_extraction(surface).bezier_points(surface)[:, :, -1]
    assert w.min() < 0.95
    write_3dm(surface, tmp_path / "n.3dm")
    objs = list(rhino3dm.File3dm.Read(str(tmp_path / "n.3dm")).Objects)
    assert any(o.Geometry.IsRational for o in objs)
    assert not all(o.Geometry.IsRational for o in objs)  # unit-weight patches stay polynomial


def _thirds_bspline(rational, seed=0, scale=1):
    k = [Fraction(x) * scale for x in (0, 0, 0, 0, Fraction(1, 3), Fraction(1, 7),
                                       Fraction(2, 3), Fraction(5, 6), 1, 1, 1, 1)]
    k = sorted(k)
    rng = np.random.default_rng(seed)
    cp = rng.normal(size=(8, 8, 3))
    w = rng.uniform(0.5, 2, size=(8, 8)) if rational else None
    return TSpline.from_bspline(k, k, cp, w)


@pytest.mark.parametrize("rational", [False, True])
@pytest.mark.parametrize("scale", [1, Fraction(1, 1000), 1000])
def test_3dm_round_trip_keeps_exact_knots(tmp_path, rational, scale):
    surface = _thirds_bspline(rational, scale=scale)
    path = tmp_path / "b.3dm"
    write_3dm(surface, path, as_elements=False)
    back = read_3dm_nurbs(path)[0]
    assert back.tmesh == surface.tmesh
    assert Fraction(1, 3) * scale in back.tmesh.s_knots
    assert np.array_equal(back.weights, surface.weights)


@pytest.mark.parametrize("name", ["tensor_grid", "rational"])
def test_3dm_tensor_examples_round_trip(tmp_path, name):
    surface = tsplines.io.example(name)
    write_3dm(surface, tmp_path / "t.3dm", as_elements=False)
    back = read_3dm_nurbs(tmp_path / "t.3dm")[0]
    assert back.tmesh == surface.tmesh
    assert np.abs(back.control_points - surface.control_points).max() <= _tol(surface)


def test_snap_knot_rules():
    assert snap_knot(1 / 3, scale=1) == Fraction(1, 3)
    assert snap_knot(0.1, scale=1) == Fraction(1, 10)
    assert snap_knot(0.123456789, scale=1) == Fraction(123456789, 10**9)  # kept as written
    assert snap_knot(1000 / 3, scale=1000) == Fraction(1000, 3)
    # a knot far from 0 with a span of 1: the double's own error (1e-10) is above the
    # tolerance (1e-13 of the span), so it is not snapped
    assert snap_knot(1e6 + 1 / 3, scale=1).denominator > 10**4
    v = snap_knot_vector([0, 0, 0, 0, 1 / 3, 1 / 7, 1, 1, 1, 1], name="S")
    assert v[4:6] == (Fraction(1, 3), Fraction(1, 7))


# ------------------------------------------------------------------ splinepy
@pytest.mark.parametrize("name", EXAMPLES)
@pytest.mark.parametrize("scale, shift", COPIES)
def test_to_splinepy_every_example(name, scale, shift):
    surface = _copy(tsplines.io.example(name), scale, shift)
    out = to_splinepy(surface)
    params = sample_params(surface, 300, seed=4)
    want = surface.evaluate(params)
    mesh = surface.tmesh
    if mesh == tsplines.TMesh.from_grid(mesh.s_knots, mesh.t_knots):
        assert type(out).__name__ == ("NURBS" if surface.is_rational else "BSpline")
        got = np.asarray(out.evaluate(params))
        assert np.abs(got - want).max() <= _tol(surface)
        return
    assert isinstance(out, tuple)
    covered = np.zeros(len(params), bool)
    worst = 0.0
    for el in out:
        inside = _inside(el.element, params)
        covered |= inside
        w = bezier_extraction(surface).bezier_points(surface)[el.element.index, :, -1]
        rational = surface.is_rational or bool(np.any(np.abs(w - 1) > 1e-14))
        assert type(el.spline).__name__ == ("RationalBezier" if rational else "Bezier")
        if inside.any():
            worst = max(worst, float(np.abs(el.evaluate(params[inside]) - want[inside]).max()))
    assert covered.all()
    assert worst <= _tol(surface), worst


@pytest.mark.parametrize("seed", range(4))
def test_to_splinepy_random(seed):
    surface = random_tspline(8, 8, seed=seed, removals=12, rational=seed % 2 == 1)
    out = to_splinepy(surface, elements=True)
    params = sample_params(surface, 200, seed=seed)
    want = surface.evaluate(params)
    for el in out:
        inside = _inside(el.element, params)
        if inside.any():
            assert np.abs(el.evaluate(params[inside]) - want[inside]).max() <= _tol(surface)


def test_splinepy_round_trip_exact_knots():
    for surface in (_thirds_bspline(False), _thirds_bspline(True, seed=3),
                    random_bspline(6, 7, seed=5, rational=True)):
        back = from_splinepy(to_splinepy(surface))
        assert back.tmesh == surface.tmesh
        assert np.array_equal(back.control_points, surface.control_points)
        assert np.array_equal(back.weights, surface.weights)


def test_to_splinepy_refusals():
    with pytest.raises(UnsupportedSplineError, match="not a full tensor grid"):
        to_splinepy(tsplines.io.example("t_junctions"), elements=False)
    with pytest.raises(tsplines.GeometryError, match="expects a TSpline"):
        to_splinepy("surface.json")
