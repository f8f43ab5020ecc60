"""Simultaneous removal of several control points (docs/theory.md section 7.6): the
public :func:`remove_many`.

It chooses between the two ways of taking a group away: the anchors of one complete
interior index line go as that knot line (:mod:`tsplines.knot_lines`), any other group
by an edit of the T-mesh decided by the paper's fixed point (:mod:`tsplines.removal`,
through its internal interface). Kept apart from both so that neither imports the other
for it.
"""

from __future__ import annotations

from typing import Iterable

from .hints import AnchorRef
from .knot_lines import line_of_anchors, remove_line_at
from .removal import (Removal, check_as_input, check_tolerance, not_as_suitable,
                      remove_given_edges, remove_points, resolve_anchors)
from .surface import TSpline

__all__ = ["remove_many"]


def remove_many(surface: TSpline, anchors: Iterable[AnchorRef], *, tol: float | None = None,
                keep_analysis_suitable: bool = False,
                edges: Iterable[tuple[tuple[int, int], tuple[int, int]]] | None = None) -> Removal:
    """Remove several control points simultaneously (the paper's section 4).

    The topology update makes every given anchor (and, on the boundary, its partner
    across the strip) a non-vertex by taking edges away; the residue then has one term
    per removed point and all must vanish (or the total deviation bound stay within
    ``tol``). This removes groups that no single removal can, e.g. the two ends of a
    one-face edge, or every point an insertion added.

    The edits tried first (ours): at each given anchor keep nothing, its horizontal pair
    or its vertical pair of edges and take the others away up to their next vertices,
    consistently between neighbouring given anchors, such that every other anchor stays
    one; bare boundary stubs go too (as in :func:`remove`). They are tried in the order
    of fewest edges taken away, then shortest total length (the pieces an insertion
    brought are short), the first removable one wins; a group of more than one
    point that the paper's fixed point does not show removable gets the exact local
    projection as a fallback. When no such edit is removable, the sequential choice of
    each anchor's first candidate topology (as before) is tried.

    ``keep_analysis_suitable=True``: only an analysis-suitable result is taken (the
    input must be AS), see :func:`remove`.

    When ``anchors`` are exactly the anchors of one complete interior index line, that
    line is removed as :func:`tsplines.remove_knot_line` does (its boundary anchors
    included).

    ``edges``: the edit given instead of searched, as edge segments ``((i0, j0), (i1,
    j1))`` of the mesh to take away (e.g. :attr:`tsplines.Insertion.added_edges`, the
    undo of an insertion); exactly the given anchors (and their boundary partners) must
    leave the mesh by it. The fixed point, with the exact projection as the fallback,
    decides as for a searched edit. An insertion's own edges give back its original
    T-mesh, which the surface alone does not determine: the refinement can fill a gap of
    a line, and the same mesh comes from the original with that unit edge
    (docs/removal.md, "Which T-mesh comes back").

    Returns a :class:`Removal` whose ``removed`` lists every removed anchor.

    Raises :class:`~tsplines.errors.RemovalError` for an ``edges`` item that is not a
    segment of the mesh.
    """
    tol_v = check_tolerance(tol)
    rs = resolve_anchors(surface, anchors)
    keep_as = check_as_input(surface, keep_analysis_suitable)
    if edges is not None:
        return remove_given_edges(surface, rs, edges, tol_v, keep_as)
    line = line_of_anchors(surface.tmesh, rs)
    if line is not None:  # all anchors of a complete line: the knot-line removal
        return not_as_suitable(remove_line_at(surface, line[0], [line[1]], tol_v), keep_as)
    return remove_points(surface, rs, tol_v, keep_as)
