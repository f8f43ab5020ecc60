"""The memo of failed fixed points (tsplines.removal._FIXED_POINT_FAILED, ours): simplify
gives the same results with and without it -- the same removed anchors in the same order,
bit-identical control points and weights -- on random refined T-splines (with the
inserted points kept, so that some are removable, and perturbed, so that none is), on
the bundled t_junctions example, and on translated (+1e6) and rescaled (x1e-6) copies."""

from __future__ import annotations

from fractions import Fraction
from importlib.resources import files

import numpy as np
import pytest

import tsplines
from tsplines import removal

from removal_cases import single_blas_thread


def _refined(seed: int, perturb: bool) -> tsplines.TSpline:
    rng = np.random.default_rng([seed, 13])
    knots = [0, 0, 0] + list(range(6)) + [5] * 3
    s = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(8, 8, 3)))
    done = 0
    while done < 8:
        axis = int(rng.integers(2))
        x = Fraction(int(rng.integers(1, 5)))
        y = Fraction(int(rng.integers(1, 32)), 32) * 5
        try:
            s = tsplines.insert(s, *((x, y) if axis == 0 else (y, x))).surface
        except tsplines.TSplineError:
            continue
        done += 1
    if perturb:
        s = tsplines.TSpline(s.tmesh, s.control_points
                             + rng.normal(scale=1e-2, size=s.control_points.shape))
    return s


def _copies(s: tsplines.TSpline):
    yield s
    yield tsplines.TSpline(s.tmesh, s.control_points + 1e6, s.weights)
    yield tsplines.TSpline(s.tmesh, s.control_points * 1e-6, s.weights)


def _outcome(s):
    with single_blas_thread():
        res = tsplines.simplify(s)
    return ([a.index for a in res.removed], [a.index for a in res.added],
            res.surface.control_points.copy(), res.surface.weights.copy())


def _same(a, b):
    assert a[0] == b[0] and a[1] == b[1]
    assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])


@pytest.mark.parametrize("seed, perturb", [(1, False), (2, True)])
def test_memo_keeps_simplify_results(seed, perturb, monkeypatch):
    for s in _copies(_refined(seed, perturb)):
        hits = []
        key_of = removal._fixed_point_key

        def counted(*args):
            key = key_of(*args)
            hits.append(key in removal._FIXED_POINT_FAILED["results"])
            return key
        monkeypatch.setattr(removal, "_fixed_point_key", counted)
        with_memo = _outcome(s)
        monkeypatch.setattr(removal, "_FIXED_POINT_MAX", 0)  # every lookup misses
        without = _outcome(s)
        monkeypatch.undo()
        _same(with_memo, without)
        assert hits  # the memo was consulted


def test_memo_keeps_t_junctions(monkeypatch):
    s = tsplines.read(str(files("tsplines") / "examples" / "t_junctions.json"))
    hits = []
    key_of = removal._fixed_point_key

    def counted(*args):
        key = key_of(*args)
        hits.append(key in removal._FIXED_POINT_FAILED["results"])
        return key
    monkeypatch.setattr(removal, "_fixed_point_key", counted)
    with_memo = _outcome(s)
    monkeypatch.setattr(removal, "_FIXED_POINT_MAX", 0)
    without = _outcome(s)
    _same(with_memo, without)
    assert any(hits)  # t_junctions' groups repeat single checks' edits (56 in 281)

