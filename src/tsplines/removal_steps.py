"""The removal steps :mod:`tsplines.simplification` composes (docs/theory.md section 13).

Each step takes away a given piece of the T-mesh and removes every anchor this takes off
the mesh at once (docs/theory.md section 7.6): edge units of one line between two
vertices (:func:`remove_units`, with the repairs that complete it:
:func:`repaired_unit_edits`), whole index lines (:func:`remove_lines`), every partial line
(the tensor-product skeleton, :func:`remove_partial_lines`), or an edit the caller made
(:func:`remove_edit`); :func:`segment_removals` and :func:`partial_line_levels` list the
candidates. The decision is :mod:`tsplines.removal`'s, reached through its named interface
(:func:`~tsplines.removal.finish_removal`, :func:`~tsplines.removal.project_removal`, ...).

Internal interface (not in ``tsplines.__all__``); simplification imports removal's
internals from here only.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .removal import (PROJECT_MAX, Removal, anchors_at, bound_parts, check_as_input,
                      check_tolerance, drop_frame_stubs, edit_key, finish_removal,
                      lost_anchors, project_removal, remove_one, repairs, take_lines_away,
                      topology_defect)
from .surface import TSpline
from .tmesh import TMesh
from .workspace import Workspace

__all__ = ["PROJECT_MAX", "Removal", "bound_parts", "check_as_input", "check_tolerance",
           "edit_key", "partial_line_levels", "remove_edit", "remove_lines", "remove_one",
           "remove_partial_lines", "remove_units", "repaired_unit_edits", "segment_removals",
           "skeleton_edit"]


def _line_vertices(ws: Workspace, r, axis: int, reach: int) -> list[int]:
    """Positions (along ``axis``) of the vertices on the maximal segment through ``r``.

    Walks from ``r`` both ways along the edge line (``axis`` 0: the row, 1: the column)
    while edges continue, up to ``reach`` vertices per side; sorted.
    """
    i, j = r
    out = [i if axis == 0 else j]
    for step in (-1, 1):
        p, found = r, 0
        while found < reach:
            q = (p[0] + step, p[1]) if axis == 0 else (p[0], p[1] + step)
            has = ws.has_h(min(p[0], q[0]), p[1]) if axis == 0 else ws.has_v(p[0], min(p[1], q[1]))
            if not has:
                break
            p = q
            if ws.is_vertex(*p):
                out.append(p[0] if axis == 0 else p[1])
                found += 1
    return sorted(out)


def segment_removals(surface: TSpline, anchor, *, reach: int = 4):
    """Candidate groups for simultaneous removal: pieces of an edge line through ``anchor``.

    Yields ``(axis, line, a, b)``: removing the edge units of row/column ``line`` between
    positions ``a`` and ``b`` (vertices of that line). These undo the insertion of an
    edge (paper section 4: several points inserted together are removed together).
    """
    r = surface.tmesh.anchor_point(surface.position(anchor))
    ws = Workspace(surface.tmesh)
    out = []
    for axis in (0, 1):
        verts = _line_vertices(ws, r, axis, reach)
        if len(verts) < 2:
            continue
        k = verts.index(r[axis])
        line = r[1] if axis == 0 else r[0]
        for lo in range(0, k + 1):
            for hi in range(max(k, lo + 1), len(verts)):
                out.append((hi - lo, axis, line, verts[lo], verts[hi]))
    out.sort()
    return [c[1:] for c in out]


def remove_units(surface: TSpline, axis: int, line: int, a: int, b: int, tol_v, *,
                  compact: bool = True, completion: int = 0) -> Removal:
    """Remove the edge units of a row (axis 0) or column (axis 1) between ``a`` and ``b``;
    every anchor this takes off the mesh is removed (simultaneous removal)."""
    mesh = surface.tmesh
    base_ws = Workspace(mesh)
    ws = Workspace(mesh)
    if axis == 0:
        ws.remove_h(line, a, b)
        last, pieces, drop = mesh.M, ws.row(line), ws.remove_h
    else:
        ws.remove_v(line, a, b)
        last, pieces, drop = mesh.N, ws.col(line), ws.remove_v
    # a leftover piece between the two outer frame lines carries no anchor: drop it too,
    # or the index line could never disappear
    for x, y in [p for p in pieces if p[1] <= 1 or p[0] >= last - 1]:
        drop(line, x, y)
    gone = lost_anchors(ws, base_ws)
    if not gone:
        return Removal(False, None, np.zeros(surface.dim + 1), (), math.inf, (), None, (),
                       "the edit removes no anchor", ())
    what = "row" if axis == 0 else "column"
    return finish_removal(surface, ws, base_ws, gone, f"segment {what} {line} [{a}, {b}]",
                           tol_v, (), compact, completion)


def skeleton_edit(mesh: TMesh) -> tuple[Workspace, Workspace]:
    """``(base, edited)`` workspaces of the skeleton edit: every segment off the complete
    index lines taken away."""
    base_ws, ws = Workspace(mesh), Workspace(mesh)
    for segs, n_pos, remove in ((mesh.horizontal, mesh.M, ws.remove_h),
                                (mesh.vertical, mesh.N, ws.remove_v)):
        full = set(segs[(segs[:, 1] == 0) & (segs[:, 2] == n_pos), 0].tolist())
        for line, a, b in segs.tolist():
            if line not in full:
                remove(line, a, b)
    return base_ws, ws


def remove_partial_lines(surface: TSpline, tol_v, *, compact: bool = True,
                          completion: int = 0) -> Removal:
    """Simultaneous removal of every anchor that is not on two complete index lines.

    The coarsest candidate topology: only the complete lines (the tensor-product
    skeleton) stay. Exact whenever the surface is a B-spline on that skeleton.
    """
    base_ws, ws = skeleton_edit(surface.tmesh)
    gone = lost_anchors(ws, base_ws)
    if not gone:
        return Removal(False, None, np.zeros(surface.dim + 1), (), math.inf, (), None, (),
                       "the mesh is a tensor grid already", ())
    # exact: the projection first (the fixed point on a group this large is slow)
    return finish_removal(surface, ws, base_ws, gone, "skeleton", tol_v, (), compact,
                           completion, project_first=True)


def repaired_unit_edits(surface: TSpline, axis: int, line: int, a: int, b: int, **kw):
    """The valid edits that remove the edge units of row/column ``line`` between ``a``
    and ``b`` and retract what this leaves dangling (:func:`~tsplines.removal.repairs`); yields
    ``(ws, gone, name)`` with ``gone`` the anchors the edit takes off the mesh."""
    mesh = surface.tmesh
    base_ws = Workspace(mesh)
    ws = Workspace(mesh)
    (ws.remove_h if axis == 0 else ws.remove_v)(line, a, b)
    drop_frame_stubs(ws)
    what = "row" if axis == 0 else "column"
    for k, done in enumerate(repairs(ws, **kw)):
        drop_frame_stubs(done)
        gone = lost_anchors(done, base_ws)
        if not gone:
            continue
        name = f"segment {what} {line} [{a}, {b}]" + (" (repaired)" if done is not ws else "")
        yield done, base_ws, gone, name


def remove_edit(surface: TSpline, ws: Workspace, base_ws: Workspace, gone, name, tol_v, *,
                 compact: bool = True, completion: int = 0) -> Removal:
    """Remove ``gone`` by the edited topology ``ws`` (validated, then the paper's fixed
    point; with ``completion`` the local projection as the fallback)."""
    return finish_removal(surface, ws, base_ws, gone, name, tol_v, (), compact, completion)


def partial_line_levels(mesh: TMesh) -> list[tuple[tuple[int, int], ...]]:
    """Nested candidate groups of whole partial index lines, coarsest first (ours).

    A partial index line is one whose edges do not cover it from frame to frame; its
    coverage is the fraction of its unit edges that exist. Level ``theta`` takes away
    every partial line of coverage at most ``theta``; the levels run over the distinct
    coverages, largest first, so the first level is the skeleton (every partial line)
    and each further level keeps the longest lines of the one before. Points inserted
    into a T-spline bring short new lines, while the original's partial lines are long
    (complete lines with a few holes): some level separates them.

    Returns the levels as tuples of ``(axis, line)`` (axis 0: a row, 1: a column).
    """
    cov = []
    for axis, segs, full in ((0, mesh.horizontal, mesh.M), (1, mesh.vertical, mesh.N)):
        if not len(segs):
            continue
        lines = segs[:, 0]
        length = segs[:, 2] - segs[:, 1]
        uniq, inv = np.unique(lines, return_inverse=True)
        total = np.bincount(inv, weights=length)
        for line, c in zip(uniq.tolist(), total.tolist()):
            if c < full:
                cov.append((Fraction(int(c), full), axis, line))
    cov.sort()
    out = []
    for theta in sorted({c for c, _, _ in cov}, reverse=True):
        out.append(tuple((axis, line) for c, axis, line in cov if c <= theta))
    return out


def remove_lines(surface: TSpline, lines, tol_v, *, compact: bool = True,
                  completion: int = 0, max_nodes: int = 64) -> Removal:
    """Take away every edge of the given index lines (``(axis, line)``, axis 0: a row),
    retract the edges this leaves dangling (:func:`~tsplines.removal.repairs`, the first
    valid result), and remove every anchor that this takes off the mesh simultaneously.

    Exact (``tol_v`` None): decided by the local projection alone (up to ``completion``
    unknowns; it is exact whenever the surface lies in the coarser spline space, and
    far cheaper than the fixed point for a group this large). With a tolerance: the
    paper's fixed point and the deviation bound.
    """
    mesh = surface.tmesh
    base_ws = Workspace(mesh)
    ws = Workspace(mesh)
    take_lines_away(ws, lines)
    name = f"lines ({len(lines)})"
    d1 = surface.dim + 1
    for done in repairs(ws, max_edits=4 * len(lines) + 16, max_nodes=max_nodes):
        drop_frame_stubs(done)
        gone = lost_anchors(done, base_ws)
        if not gone or topology_defect(done, base_ws, gone) is not None:
            continue
        removed = anchors_at(surface, gone)  # lost anchors: every one is an anchor
        if tol_v is not None:
            return finish_removal(surface, done, base_ws, gone, name, tol_v, (), compact)
        projected = None
        if completion:
            projected = project_removal(surface, done, gone, name, removed, compact,
                                 max_unknowns=int(completion))
        if projected is not None:
            return projected
        return Removal(False, None, np.zeros(d1), (), math.inf, (), name, (),
                       "the local projection is not exact", removed)
    return Removal(False, None, np.zeros(d1), (), math.inf, (), name, (),
                   "no valid edit takes these lines away", ())
