"""Fixes for slow cases of exact simplify (issue 13): same decisions, less time."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import tsplines
from tsplines.removal_steps import finish_removal, lost_anchors, skeleton_edit
from tsplines.testing import sample_params
from tsplines.threads import single_blas_thread

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import bench_slow_cases  # noqa: E402


def _skeleton_both(surface):
    """The skeleton removal decided projection-first (simplify's order now) and
    fixed-point-first (the order before)."""
    out = []
    for first in (True, False):
        base_ws, ws = skeleton_edit(surface.tmesh)
        gone = lost_anchors(ws, base_ws)
        out.append(finish_removal(surface, ws, base_ws, gone, "skeleton", None, (), False,
                                   100_000, project_first=first))
    return out


def _diag(surface):
    cp = surface.control_points
    return float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))


@pytest.mark.parametrize("lines,insertions,seed", [(7, 6, 1), (7, 12, 2), (8, 10, 3)])
@pytest.mark.parametrize("shift,scale", [(0.0, 1.0), (1e6, 1.0), (0.0, 1e-6), (1e9, 1e6)])
def test_skeleton_projection_first_same_decision(lines, insertions, seed, shift, scale):
    """Local insertions into a B-spline: the skeleton is exact; both orders remove the
    same anchors and give the same surface (to 1e-12 of the geometry's size), also on
    translated and rescaled copies."""
    s = bench_slow_cases.case_grid(tsplines, seed, lines, insertions)
    s = tsplines.TSpline(s.tmesh, s.control_points * scale + shift, s.weights)
    new, old = _skeleton_both(s)
    assert new.removable and old.removable
    assert new.removed == old.removed
    a, b = new.surface, old.surface
    assert a.tmesh == b.tmesh
    # 1e-12 of the geometry's size, plus the float resolution of evaluating at its place
    tol = 1e-12 * _diag(s) + 64 * float(np.spacing(np.abs(s.control_points).max()))
    params = sample_params(s, 500, seed=seed)
    assert np.abs(a.evaluate(params) - b.evaluate(params)).max() <= tol
    assert np.abs(a.evaluate(params) - s.evaluate(params)).max() <= tol


def test_skeleton_not_exact_falls_back_to_fixed_point():
    """Randomised control points: the projection is not exact, the fixed point decides
    as before (the same verdict and reason)."""
    s = bench_slow_cases.case_grid(tsplines, 4, 7, 8)
    rng = np.random.default_rng(4)
    s = tsplines.TSpline(s.tmesh, s.control_points + rng.normal(
        scale=0.1, size=s.control_points.shape), s.weights)
    new, old = _skeleton_both(s)
    assert not new.removable and not old.removable
    assert new.reason == old.reason


def test_t_junctions_unchanged():
    """The bundled example: nothing is exactly removable (as before the fix)."""
    from importlib.resources import files
    s = tsplines.read(str(files("tsplines") / "examples" / "t_junctions.json"))
    res = tsplines.simplify(s)
    assert len(res.removed) == 0 and len(res.surface) == len(s)


def test_single_blas_thread_restores():
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def blas_threads():
        return [d["num_threads"] for d in threadpoolctl.threadpool_info()
                if d["user_api"] == "blas"]
    before = blas_threads()
    with single_blas_thread():
        assert all(n == 1 for n in blas_threads())
    assert blas_threads() == before
