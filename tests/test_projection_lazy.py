"""The lazy set-up of the local projection (tsplines.projection._lazy_plan, ours: no
edited mesh until the fit is exact) against the eager one (the edited mesh first): the
same unknown and fixed functions, the same old functions in the target, and the same
result (None, or bit-identical control points, weights and bound) on the group edits of
simplify and on single-point edits, for random refined T-splines and t_junctions, with
translated (+1e6) and rescaled (x1e-6) copies."""

from __future__ import annotations

from importlib.resources import files

import numpy as np
import pytest

import tsplines
from tsplines import projection, removal, removal_steps
from tsplines.workspace import Workspace

from removal_cases import refined_bspline


LIMIT = 60  # edits per surface (the first anchors' groups and singles)




def _edits(surface):
    """Simplify's group edits (every anchor, every piece, every repair) and the single
    topology edits of every anchor, each a workspace over the surface's mesh."""
    mesh = surface.tmesh
    for r in map(tuple, mesh.anchor_indices.tolist()):
        if r[0] in (2, 3, mesh.M - 3, mesh.M - 2) and r[1] in (2, 3, mesh.N - 3, mesh.N - 2):
            continue  # a fixed corner anchor
        for axis, line, a, b in removal_steps.segment_removals(surface, r, reach=2):
            for ws, _, _, _ in removal_steps.repaired_unit_edits(surface, axis, line, a, b):
                yield ws
        for name in removal._candidates_for(mesh, r, Workspace(mesh).flags(*r)):
            yield removal._topology_edit(mesh, r, name)[1]


def _key(plan, surface):
    old = surface.tmesh
    box = plan.box
    old_fit = np.setdiff1d(old.anchors_overlapping(box), plan.same_old)
    unknown = plan.unknown_old
    if unknown is None:
        to_old = plan.edited[1].origin()
        unknown = to_old[plan.unknown_new]
    return (box, unknown.tolist(), plan.usi.tolist(), plan.uti.tolist(), plan.fsi.tolist(),
            plan.fti.tolist(), plan.fixed_old.tolist(), old_fit.tolist())


def _check(surface, limit=None):
    compared = lazy_used = exact = 0
    for n, ws in enumerate(_edits(surface)):
        if limit is not None and n >= limit:
            break
        mod = np.array(sorted(ws.modified_points), dtype=np.int64).reshape(-1, 2)
        lazy = projection._lazy_plan(surface, ws.copy(), mod, 10 ** 6)
        eager = projection._eager_plan(surface, ws.copy(), mod, 10 ** 6)
        if lazy is False:
            continue
        lazy_used += 1
        assert (lazy is None) == (eager is None)
        if lazy is not None:
            assert _key(lazy, surface) == _key(eager, surface)
        for cap in (48,):
            a = projection.project_edit(surface, ws.copy(), max_unknowns=cap, compact=False)
            b = projection.project_edit(surface, ws.copy(), max_unknowns=cap, compact=False,
                                        lazy=False)
            assert (a is None) == (b is None)
            if a is not None:
                exact += 1
                assert a.box == b.box and a.numerator == b.numerator and a.weight == b.weight
                assert a.surface.tmesh == b.surface.tmesh
                assert np.array_equal(a.surface.control_points, b.surface.control_points)
                assert np.array_equal(a.surface.weights, b.surface.weights)
        compared += 1
    return compared, lazy_used, exact


@pytest.mark.parametrize("seed, perturb", [(1, False), (2, True)])
def test_lazy_plan_matches_eager(seed, perturb):
    s = refined_bspline(seed, perturb, salt=17)
    total = [0, 0, 0]
    for c in (s, tsplines.TSpline(s.tmesh, s.control_points + 1e6, s.weights),
              tsplines.TSpline(s.tmesh, s.control_points * 1e-6, s.weights)):
        got = _check(c, limit=LIMIT)
        total = [x + y for x, y in zip(total, got)]
    assert total[0] > 60 and total[1] == total[0]
    if not perturb:
        assert total[2] > 0  # some projections are exact (inserted points come back)


def test_lazy_plan_matches_eager_t_junctions():
    s = tsplines.read(str(files("tsplines") / "examples" / "t_junctions.json"))
    compared, lazy_used, _ = _check(s, limit=LIMIT)
    assert compared > 30
