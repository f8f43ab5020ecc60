"""Local projection (``tsplines.projection``, used by ``tsplines.removal._project``): the
sparse path against the dense one.

``_project`` builds its design matrices sparsely and solves the normal equations with
iterative refinement from ``_SPARSE_FROM`` unknowns on, and uses dense ``lstsq`` below;
its keyword-only ``sparse`` forces either path. Both must take the same decision and give
the same control points. The case is the "skeleton" edit of ``simplify`` (every partial
index line taken away) on a refined rational B-spline, with 90 unknowns.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from tsplines import RefinementError, TSpline, insert, insert_knot_line
from tsplines import projection, removal, removal_steps
import reference


def _refined_bspline() -> TSpline:
    """A rational 10 x 10 B-spline with 6 knot lines and 4 local insertions."""
    rng = np.random.default_rng(20240611)
    knots = [0, 0, 0] + list(range(8)) + [7] * 3
    surface = TSpline.from_bspline(knots, knots, rng.normal(size=(10, 10, 3)),
                                   rng.uniform(0.5, 2.0, size=(10, 10)))
    for v in (F(3, 2), F(13, 4), F(41, 8)):
        surface = insert_knot_line(surface, s=v).surface
        surface = insert_knot_line(surface, t=v + F(1, 4)).surface
    done = 0
    while done < 4:  # an existing knot value and a random dyadic value (as bench_recovery)
        axis = int(rng.integers(2))
        x = F(int(rng.integers(1, 7)))
        y = F(int(rng.integers(1, 7 * 16)), 16)
        try:
            surface = insert(surface, *((x, y) if axis == 0 else (y, x))).surface
        except RefinementError:
            continue
        done += 1
    return surface


def _skeleton_edit(surface: TSpline):
    """The workspace of ``remove_partial_lines``'s edit and the anchors it takes away."""
    base_ws, ws = removal_steps.skeleton_edit(surface.tmesh)
    return ws, removal._lost_anchors(ws, base_ws)


@pytest.mark.parametrize("perturb", [False, True], ids=["exact", "perturbed"])
def test_sparse_projection_matches_dense(perturb):
    surface = _refined_bspline()
    if perturb:  # move one inserted point: the old surface is no B-spline on the skeleton
        ws0, gone0 = _skeleton_edit(surface)
        k = surface.tmesh.anchor_position(*gone0[len(gone0) // 2])
        cp = surface.control_points.copy()
        cp[k] += 1e-3
        surface = TSpline(surface.tmesh, cp, surface.weights)
    ws, gone = _skeleton_edit(surface)
    assert gone
    new_mesh = ws.to_tmesh()
    mod = np.array(sorted(ws.modified_points), dtype=np.int64)
    n_unknown = len(new_mesh.anchors_supporting(mod))
    assert n_unknown >= projection._SPARSE_FROM  # the default takes the sparse path here
    removed = tuple(surface.anchor(surface.tmesh.anchor_position(*g)) for g in gone)
    results = {sp: removal._project(surface, ws, gone, "skeleton", removed, False,
                                    max_unknowns=10**6, sparse=sp)
               for sp in (None, True, False)}
    decisions = {sp: res is not None for sp, res in results.items()}
    assert decisions == {None: not perturb, True: not perturb, False: not perturb}
    if perturb:
        return
    dense, sparse = results[False].surface, results[True].surface
    assert dense.tmesh == sparse.tmesh
    h_d, h_s = dense.homogeneous_control_points, sparse.homogeneous_control_points
    assert reference.close(h_s, h_d)
    assert np.array_equal(results[None].surface.homogeneous_control_points, h_s)
    # and the projection keeps the surface
    params = np.random.default_rng(1).uniform(0.0, 7.0, size=(500, 2))
    assert np.abs(sparse.evaluate(params) - surface.evaluate(params)).max() < 1e-12


def test_sparse_lstsq_dependent_columns():
    """Linearly dependent columns make ``a^T a`` singular: the shifted factorisation
    plus refinement still reaches round-off on a consistent system and the minimal
    residual on an inconsistent one."""
    import scipy.sparse as sp
    rng = np.random.default_rng(0)
    a = sp.random_array((400, 60), density=0.1, rng=rng, format="csc")
    a = a + sp.csc_array(np.eye(400, 60))
    a = sp.hstack([a, a[:, [3]], 2.0 * a[:, [7]]], format="csc")
    b = a @ rng.normal(size=(62, 4))
    x = projection._lstsq_sparse(a, b)
    assert np.abs(a @ x - b).max() <= 1e-13 * np.abs(b).max()
    b = b + 1e-3 * rng.normal(size=b.shape)
    x = projection._lstsq_sparse(a, b)
    best = np.linalg.lstsq(a.toarray(), b, rcond=None)[0]
    assert np.linalg.norm(a @ x - b) <= (1 + 1e-10) * np.linalg.norm(a @ best - b)
