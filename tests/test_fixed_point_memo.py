"""The memo of failed fixed points (tsplines.removal._FIXED_POINT_FAILED, ours): simplify
gives the same results with and without it -- the same removed anchors in the same order,
bit-identical control points and weights -- on random refined T-splines (with the
inserted points kept, so that some are removable, and perturbed, so that none is), on
the bundled t_junctions example, and on translated (+1e6) and rescaled (x1e-6) copies."""

from __future__ import annotations

from importlib.resources import files

import numpy as np
import pytest

import tsplines
from tsplines import removal

from removal_cases import refined_bspline, single_blas_thread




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


def _same_with_and_without_memo(s, monkeypatch) -> list[bool]:
    """simplify ``s`` with the memo and with every lookup missing; the results must be
    the same. Returns, per lookup of the first run, whether it found a failure."""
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
    _same(with_memo, without)
    return hits


@pytest.mark.parametrize("seed, perturb", [(1, False), (2, True)])
def test_memo_keeps_simplify_results(seed, perturb, monkeypatch):
    for s in _copies(refined_bspline(seed, perturb, salt=13)):
        hits = _same_with_and_without_memo(s, monkeypatch)
        monkeypatch.undo()
        assert hits  # the memo was consulted


def test_memo_keeps_t_junctions(monkeypatch):
    s = tsplines.read(str(files("tsplines") / "examples" / "t_junctions.json"))
    hits = _same_with_and_without_memo(s, monkeypatch)
    assert any(hits)  # t_junctions' groups repeat single checks' edits (56 in 281)

