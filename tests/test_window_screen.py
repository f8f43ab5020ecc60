"""The window screen of the local projection (tsplines.projection.WINDOW_SCREEN, ours;
docs/theory.md section 13.10): a small fit on the cells around an edited point that
rejects a projection which cannot be exact before the full fit is set up.

It must never change a verdict: simplify gives the same removed and added anchors in the
same order and bit-identical control points and weights with the screen and without it,
on random refined B-splines (inserted points kept, so that groups and skeleton levels are
exact, or perturbed, so that none is), random T-splines with insertions (rational
included), and translated (+1e6) and rescaled (x1e-6) copies; in "check" mode (the full
fit runs after every rejection and raises when it is exact) no rejected fit is exact; and
project_edit gives the same answer both ways on simplify's own group edits."""

from __future__ import annotations

import numpy as np
import pytest

import tsplines
from tsplines import projection, removal_steps
from tsplines.errors import RefinementError
from tsplines.testing import random_tspline

from removal_cases import refined_bspline, single_blas_thread


def _copies(s: tsplines.TSpline):
    yield s
    yield tsplines.TSpline(s.tmesh, s.control_points + 1e6, s.weights)
    yield tsplines.TSpline(s.tmesh, s.control_points * 1e-6, s.weights)


def _tspline_start(seed: int) -> tsplines.TSpline:
    """A random T-spline (rational for odd seeds) with three random insertions."""
    s = random_tspline(7, 7, 3, seed=seed, removals=8, rational=bool(seed % 2))
    rng = np.random.default_rng(seed)
    done = 0
    while done < 3:
        mesh = s.tmesh
        i = int(rng.integers(4, mesh.M - 3))
        j = int(rng.integers(4, mesh.N - 3))
        a, b = mesh.s_knots[i], mesh.t_knots[j]
        # a midpoint between two knot values on an existing knot value: a new edge
        x = (mesh.s_knots[i] + mesh.s_knots[i + 1]) / 2 if rng.integers(2) else a
        y = (mesh.t_knots[j] + mesh.t_knots[j + 1]) / 2 if x == a else b
        try:
            s = tsplines.insert(s, x, y).surface
        except RefinementError:
            continue
        done += 1
    return s


def _outcome(s):
    with single_blas_thread():
        res = tsplines.simplify(s)
    return ([a.index for a in res.removed], [a.index for a in res.added],
            res.surface.control_points.copy(), res.surface.weights.copy())


class _Count:
    """Counts the window decisions and the exact full fits of one run."""

    def __init__(self, monkeypatch):
        self.rejected = self.passed = self.exact = 0
        rejects, project = projection._window_rejects, projection.project_edit

        def counted(*args):
            got = rejects(*args)
            if got:
                self.rejected += 1
            else:
                self.passed += 1
            return got

        def counted_project(*args, **kw):
            got = project(*args, **kw)
            self.exact += got is not None
            return got
        monkeypatch.setattr(projection, "_window_rejects", counted)
        monkeypatch.setattr(projection, "project_edit", counted_project)
        # removal calls the projection through its own name
        from tsplines import removal
        monkeypatch.setattr(removal, "project_edit", counted_project)


def _same_both_ways(s, monkeypatch) -> _Count:
    """simplify ``s`` with the screen and in check mode (every fit runs in full, as
    without the screen, and an exact one the screen rejected raises): the same results."""
    count = _Count(monkeypatch)
    monkeypatch.setattr(projection, "WINDOW_SCREEN", True)
    screened = _outcome(s)
    monkeypatch.setattr(projection, "WINDOW_SCREEN", "check")
    full = _outcome(s)
    assert screened[0] == full[0] and screened[1] == full[1]
    assert np.array_equal(screened[2], full[2])
    assert np.array_equal(screened[3], full[3])
    return count


@pytest.mark.parametrize("seed, perturb", [(1, False), (2, True)])
def test_screen_keeps_simplify_results(seed, perturb, monkeypatch):
    total = [0, 0, 0]
    for s in _copies(refined_bspline(seed, perturb, salt=29)):
        c = _same_both_ways(s, monkeypatch)
        total = [total[0] + c.rejected, total[1] + c.passed, total[2] + c.exact]
    if perturb:
        assert total[0] > 0  # the screen decided something
    else:
        assert total[2] > 0  # exact projections went through it


@pytest.mark.parametrize("seed", [5, 8])
def test_screen_keeps_simplify_results_on_tsplines(seed, monkeypatch):
    total = [0, 0]
    for s in _copies(_tspline_start(seed)):
        c = _same_both_ways(s, monkeypatch)
        total = [total[0] + c.rejected, total[1] + c.exact]
    assert total[0] > 0


def _group_edits(surface, limit):
    mesh = surface.tmesh
    n = 0
    for r in map(tuple, mesh.anchor_indices.tolist()):
        if r[0] in (2, 3, mesh.M - 3, mesh.M - 2) and r[1] in (2, 3, mesh.N - 3, mesh.N - 2):
            continue
        for axis, line, a, b in removal_steps.segment_removals(surface, r, reach=2):
            for ws, _, _, _ in removal_steps.repaired_unit_edits(surface, axis, line, a, b):
                yield ws
                n += 1
                if n >= limit:
                    return


@pytest.mark.parametrize("perturb", [False, True])
def test_project_edit_same_with_and_without_screen(perturb, monkeypatch):
    exact = 0
    for s in _copies(refined_bspline(4, perturb, salt=31)):
        for ws in _group_edits(s, 40):
            monkeypatch.setattr(projection, "WINDOW_SCREEN", False)
            full = projection.project_edit(s, ws.copy(), max_unknowns=48, compact=False)
            monkeypatch.setattr(projection, "WINDOW_SCREEN", True)
            fast = projection.project_edit(s, ws.copy(), max_unknowns=48, compact=False)
            assert (full is None) == (fast is None)
            if full is not None:
                exact += 1
                assert full.numerator == fast.numerator and full.box == fast.box
                assert np.array_equal(full.surface.control_points, fast.surface.control_points)
                assert np.array_equal(full.surface.weights, fast.surface.weights)
            monkeypatch.setattr(projection, "WINDOW_SCREEN", "check")
            projection.project_edit(s, ws.copy(), max_unknowns=48, compact=False)
    if not perturb:
        assert exact > 0
