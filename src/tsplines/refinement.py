"""Local refinement: exact control point and knot line insertion ([S04], docs/theory.md section 6).

Insertion edits the T-mesh, then runs the local refinement loop on exact blending-function
terms until every term is the blending function that the mesh infers at an anchor:

* violation 1 -- a term lacks a knot that the mesh dictates at its centre: refine it;
* violation 2 -- a term's centre is not an anchor, or it has a knot the mesh does not
  dictate there: add edges so that the mesh does (see :func:`_make_vertex` and
  :func:`_add_crossing`);
* violation 3 -- an anchor left without a term; it does not arise once 1 and 2 are clear
  (checked: :class:`~tsplines.errors.InternalError` if it ever does).

Insertion only uses existing index lines (plus the one line a new knot value creates),
refinement only adds knots and edges, so the loop terminates; it is bounded anyway.

Only the anchors whose support box contains an edited index point take part; every other
control point is the old one, shared with the input surface rather than copied (the new
mesh and surface are derived in time independent of the mesh size,
:mod:`tsplines.tables`). All coefficients are exact fractions, applied to the float
homogeneous control points at the end.

Internal interface: :class:`Refiner`, the refinement loop's state, which removal's fixed
point extends (:mod:`tsplines.removal`); not public API.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np
import scipy.sparse as sp

from .blending import Key, Terms
from .errors import InternalError, RefinementError
from .hints import KnotValue
from .knots import knot_vector_defects, to_knot
from .surface import Anchor, TSpline, rope_of, surface_from_ropes
from .mesh_arrays import AnchorSplice
from .tmesh import TMesh
from .workspace import Workspace

_MAX_STEPS = 200_000


@dataclass(frozen=True)
class Insertion:
    """Result of :func:`insert` and :func:`insert_knot_line`.

    Attributes
    ----------
    surface : TSpline
        The refined surface (equal to the input surface as a function).
    inserted : tuple of Anchor
        The anchors that were asked for (one for :func:`insert`, the points of the line
        for :func:`insert_knot_line`), in the new surface's index space.
    added : tuple of Anchor
        Every other anchor the insertion created: the far end of the new edge when it was
        not a vertex yet (and its partner across a zero-width boundary strip), and the
        points the refinement loop had to add.
    added_by_refinement : tuple of Anchor
        The part of ``added`` that the refinement loop created (violation 2): every
        point that was no anchor right after the new edge was put in, points on the new
        edge itself included (the loop can cross a long stem with further edges).
    matrix : scipy.sparse.csr_array, shape (len(surface), len(original))
        Exact refinement matrix (as floats) with ``new_homogeneous = matrix @ old_homogeneous``.
    added_edges : tuple of ((i0, j0), (i1, j1))
        Every edge segment the insertion added, in the new index space (maximal pieces,
        ``i0 <= i1``, ``j0 <= j1``, one of them equal): the new edge, and the edges the
        refinement loop added (some fill a gap of an existing line and create no
        anchor). ``remove_many(surface, inserted + added, edges=added_edges)`` takes
        exactly these away again: the original T-mesh, which the surface alone does not
        determine (docs/removal.md, "Which T-mesh comes back").
    """

    surface: TSpline
    inserted: tuple[Anchor, ...]
    added: tuple[Anchor, ...]
    added_by_refinement: tuple[Anchor, ...]
    _matrix_of: Callable[[], sp.csr_array] = field(repr=False, compare=False)
    added_edges: tuple[tuple[tuple[int, int], tuple[int, int]], ...] = ()

    @cached_property
    def matrix(self) -> sp.csr_array:
        # built on first use: it has a row per anchor, the insertion itself is local
        return self._matrix_of()

    def __getstate__(self) -> dict:
        self.matrix  # noqa: B018 -- a pickle holds the matrix, not its builder
        state = dict(self.__dict__)
        state["_matrix_of"] = None
        return state


# ---------------------------------------------------------------------- the loop
class Refiner:
    """Local refinement state on a workspace (shared with removal)."""

    def __init__(self, ws: Workspace):
        self.ws = ws
        self.base = ws.base
        self.S, self.T = self.base.s_knots, self.base.t_knots
        self.terms = Terms()
        self.active: set[int] = set()
        self.tables = ws.base.local_tables()
        # which knot a term missing both is given first: s (insertion), or t (the other
        # order, which refinement_matrix tries when s first leaves a stray term)
        self.t_first = False
        self.steps = 0
        # terms that lack no dictated knot, valid while the mesh has ws.edits edits: a
        # rescan after a pass that only changed terms checks the new ones alone
        self._complete: set[Key] = set()
        self._complete_at = -1

    def _tick(self):
        self.steps += 1
        if self.steps > _MAX_STEPS:
            raise InternalError("the local refinement loop exceeded its step bound")

    def activate(self, points) -> None:
        """Bring in the base anchors whose (closed) support box contains any of ``points``."""
        pts = np.array(sorted(points), dtype=np.int64).reshape(-1, 2)
        if not len(pts):
            return
        new = [k for k in self.tables.supporting(pts).tolist() if k not in self.active]
        self._add_base_terms(new)

    def _add_base_terms(self, positions: list[int]) -> None:
        if not positions:
            return
        si, ti = self.tables.quintuples(positions)
        for k, q, r in zip(positions, si.tolist(), ti.tolist()):
            self.active.add(k)
            self.terms.add_unit((tuple(q), tuple(r)), k)

    @staticmethod
    def _missing(q, mesh_q):
        for k in mesh_q:
            if q[0] < k < q[4] and k not in q:
                return k
        return None

    def violation1_pass(self) -> bool:
        """Refine terms until none lacks a dictated knot. Returns True if anything changed."""
        changed = False
        if self._complete_at != self.ws.edits:
            self._complete_at = self.ws.edits
            self._complete.clear()
        complete = self._complete
        first, second = (1, 0) if self.t_first else (0, 1)
        knots = (self.S, self.T)
        queue = list(self.terms)
        while queue:
            key = queue.pop()
            if key in complete or key not in self.terms:
                continue
            dictated = self.ws.infer(key[0][2], key[1][2])
            if key == dictated:  # the usual case: nothing can be missing
                complete.add(key)
                continue
            k = self._missing(key[first], dictated[first])
            if k is not None:
                queue += self.terms.refine(key, first, k, knots[first])
                changed = True
                self._tick()
                continue
            k = self._missing(key[second], dictated[second])
            if k is not None:
                queue += self.terms.refine(key, second, k, knots[second])
                changed = True
                self._tick()
                continue
            complete.add(key)
        return changed

    def violation2_fix(self, skip: Callable[[Key], bool] = lambda key: False) -> bool:
        """Fix one violation 2 by adding edges. Returns True if the mesh changed."""
        ws = self.ws
        for key in self.terms:
            if skip(key):
                continue
            si, ti = key
            c = (si[2], ti[2])
            if not ws.is_anchor(*c):
                if not ws.in_anchor_region(*c):
                    raise InternalError(f"a term is centred at {c}, outside the anchor region")
                before = set(ws.modified_points)
                _make_vertex(ws, c, si, ti, self.S, self.T)
                self.activate(ws.modified_points - before or {c})
                self._tick()
                return True
            msi, mti = ws.infer(*c)
            if si == msi and ti == mti:
                continue  # no extra knot on either axis
            for axis, q, mq in ((0, si, msi), (1, ti, mti)):
                extra = [k for k in q if k not in mq]
                if extra:
                    before = set(ws.modified_points)
                    _add_crossing(ws, axis, extra[0], c, si, ti, self.S, self.T)
                    self.activate(ws.modified_points - before)
                    self._tick()
                    return True
        return False

    def settle(self, skip: Callable[[Key], bool] = lambda key: False) -> None:
        """Run violations 1 and 2 to the fixed point."""
        while True:
            self.violation1_pass()
            if not self.violation2_fix(skip):
                return

    def absorb_landed_terms(self) -> None:
        """A term may have landed on an anchor that took no part: that anchor's own
        function joins it (its support is untouched, so its key is unchanged)."""
        if not len(self.tables):
            return
        act = sorted(self.active)
        known = set(map(tuple, self.tables.anchor_points(act).tolist())) if act else set()
        landed = set()
        for key in list(self.terms):
            if (key[0][2], key[1][2]) in known:
                continue
            k = self.base.anchor_position(key[0][2], key[1][2])
            if k is not None and k not in self.active:
                landed.add(k)
        self._add_base_terms(sorted(landed))

    def assemble(self, old: TSpline, new_mesh: TMesh, splice: AnchorSplice,
                 residue_keys=(), missing_ok: bool = False) -> "_Assembled":
        """Homogeneous control points of ``new_mesh`` (and the exact-valued matrix
        ``new = M @ old`` on demand).

        ``splice`` (from :meth:`Workspace.edited`) says where the base anchors went.
        Only the block of anchors between the
        edit's window and the active anchors is computed: anchors that did not take part
        are copied, the active ones are looked up in the terms. An anchor without a term
        (violation 3) is an internal error, or a zero row with ``missing_ok``.
        """
        tables = new_mesh.local_tables()
        self.absorb_landed_terms()
        act = np.array(sorted(self.active), dtype=np.int64)
        act_new = splice.new_positions(act)
        act_new = act_new[act_new >= 0]
        w_lo, w_hi = splice.lo, splice.lo + len(splice.window)
        a = int(min(w_lo, act_new.min(initial=w_lo)))
        b = int(max(w_hi, act_new.max(initial=w_hi - 1) + 1))
        orig = splice.origins(a, b)
        plain = (orig >= 0) & ~np.isin(orig, act)
        h_old = rope_of(old, "homogeneous_control_points")
        mid = np.zeros((b - a,) + h_old.row_shape)
        mid[plain] = h_old.take(orig[plain])
        used = set()
        r_extra, c_extra, v_extra = [], [], []
        rows = np.flatnonzero(~plain)
        for r, p in zip(rows.tolist(), tables.anchor_points(a + rows).tolist()):
            key = self.ws.infer(*p)
            coef = self.terms.get(key)
            if coef is None:
                if not missing_ok:
                    raise InternalError(f"violation 3: anchor {tuple(p)} has no blending function")
                coef = None
            used.add(key)
            for k, x in coef.floats() if coef is not None else ():
                r_extra.append(a + r)
                c_extra.append(k)
                v_extra.append(x)
        r_extra = np.array(r_extra, dtype=np.int64)
        c_extra = np.array(c_extra, dtype=np.int64)
        v_extra = np.array(v_extra)
        # in the order of the terms, as a running sum per row
        np.add.at(mid, r_extra - a, v_extra[:, None] * h_old.take(c_extra))
        left = [key for key in self.terms if key not in used and key not in residue_keys]
        if left:
            raise InternalError(f"{len(left)} terms match no anchor after refinement, "
                                f"e.g. {left[0]}")
        # rows that are one old function unchanged keep its point bit for bit
        single = np.bincount(r_extra - a, minlength=b - a)[rows] == 1
        at = np.searchsorted(r_extra, a + rows[single])
        one = v_extra[at] == 1.0
        plain_rows = np.flatnonzero(plain)
        kept = (np.concatenate([plain_rows, rows[single][one]]),
                np.concatenate([orig[plain_rows], c_extra[at][one]]))
        return _Assembled(old, a, b - splice.shift, mid, splice, a + rows,
                          (r_extra, c_extra, v_extra), kept)


@dataclass(frozen=True)
class _Assembled:
    """New homogeneous control points as a block edit of the old ones: new anchors
    ``a : a + len(mid)`` get ``mid``; the others are the old ones before ``a`` and from
    ``b_old`` on."""

    old: TSpline
    a: int
    b_old: int
    mid: np.ndarray
    splice: AnchorSplice
    computed: np.ndarray                     # new positions looked up in the terms
    extra: tuple[np.ndarray, np.ndarray, np.ndarray]  # their matrix entries
    kept: tuple[np.ndarray, np.ndarray]      # rows of mid that are old point k unchanged

    def homogeneous(self) -> np.ndarray:
        return rope_of(self.old, "homogeneous_control_points").spliced(
            self.a, self.b_old, self.mid).array()

    def first_bad_weight(self) -> int | None:
        """New position of the first anchor whose weight is not positive (the others are
        old weights, positive)."""
        bad = np.flatnonzero(~(self.mid[:, -1] > 0))
        return int(self.a + bad[0]) if len(bad) else None

    def surface(self, mesh: TMesh) -> TSpline:
        """The new surface on ``mesh`` (the edited mesh, or it without empty lines);
        weights must be positive (:meth:`first_bad_weight`)."""
        old, a, b = self.old, self.a, self.b_old
        w_mid = self.mid[:, -1]
        cp_mid = self.mid[:, :-1] / w_mid[:, None]
        rows, src = self.kept
        cp = rope_of(old, "control_points")
        cp_mid[rows] = cp.take(src)  # not w * x / w
        # the rows outside the window are shared with the old surface, not copied
        return surface_from_ropes(
            mesh, cp.spliced(a, b, cp_mid),
            rope_of(old, "weights").spliced(a, b, w_mid),
            rope_of(old, "homogeneous_control_points").spliced(a, b, self.mid))

    def matrix(self) -> sp.csr_array:
        """``new_homogeneous = matrix @ old_homogeneous`` (as floats)."""
        origin = self.splice.origin()
        plain = origin >= 0
        plain[self.computed] = False
        rows = np.flatnonzero(plain)
        r, c, v = self.extra
        return sp.csr_array((np.concatenate([np.ones(len(rows)), v]),
                             (np.concatenate([rows, r]), np.concatenate([origin[rows], c]))),
                            shape=(self.splice.n_new, len(self.old)))


def _first_cross(ws: Workspace, axis: int, i: int, j: int, step: int) -> int:
    r = ws.ray_s(i, j, step, 1) if axis == 0 else ws.ray_t(i, j, step, 1)
    if not r:
        raise InternalError(f"no crossing from {(i, j)} along axis {axis}")
    return r[0]


def _stem(ws: Workspace, axis: int, c: tuple[int, int], prefer: tuple[int, int],
          knots) -> None:
    """Add an edge along ``axis`` from ``c`` to the nearest crossing on one side.

    The side whose nearest crossing is the term's own neighbouring knot (``prefer`` =
    (knot before, knot after)) wins; otherwise the shorter (in parameter length), ties
    toward the negative side.
    """
    i, j = c
    pos = i if axis == 0 else j
    lo = _first_cross(ws, axis, i, j, -1)
    hi = _first_cross(ws, axis, i, j, 1)
    lo_ok, hi_ok = lo == prefer[0], hi == prefer[1]
    if lo_ok != hi_ok:
        use_lo = lo_ok
    else:
        use_lo = knots[pos] - knots[lo] <= knots[hi] - knots[pos]
    a, b = (lo, pos) if use_lo else (pos, hi)
    if axis == 0:
        ws.add_h(j, a, b)
    else:
        ws.add_v(i, a, b)


def _make_vertex(ws, c, si, ti, S, T) -> None:
    """Violation 2: the term centred at ``c`` has no anchor there; add edges at ``c``."""
    i, j = c
    onv, onh = ws.on_vertical(i, j), ws.on_horizontal(i, j)
    if onv and not onh:
        _stem(ws, 0, c, (si[1], si[3]), S)
    elif onh and not onv:
        _stem(ws, 1, c, (ti[1], ti[3]), T)
    elif not onv and not onh:
        # inside a face: split it through c along s; the next round adds the stem
        ws.add_h(j, _first_cross(ws, 0, i, j, -1), _first_cross(ws, 0, i, j, 1))
    else:
        raise InternalError(f"{c} lies on edges in both directions but is no vertex")


def _add_crossing(ws, axis, k, c, si, ti, S, T) -> None:
    """Violation 2: the term at anchor ``c`` has knot line ``k`` (along ``axis``) that the
    ray from ``c`` does not meet; add the perpendicular edge at the crossing point."""
    i, j = c
    p = (k, j) if axis == 0 else (i, k)
    if axis == 0:
        if ws.on_horizontal(*p):
            _stem(ws, 1, p, (ti[1], ti[3]), T)
        else:
            ws.add_v(k, _first_cross(ws, 1, k, j, -1), _first_cross(ws, 1, k, j, 1))
    else:
        if ws.on_vertical(*p):
            _stem(ws, 0, p, (si[1], si[3]), S)
        else:
            ws.add_h(k, _first_cross(ws, 0, i, k, -1), _first_cross(ws, 0, i, k, 1))


# ---------------------------------------------------------------------- assembling results
def _line_index(knots, value) -> list[int]:
    return list(range(bisect_left(knots, value), bisect_right(knots, value)))


def _locate(surface: TSpline, s, t) -> tuple[TMesh, tuple[int, int], Callable]:
    """Index point of (s, t), creating a new index line for a new knot value.

    Returns the (possibly widened) base mesh, the point, and the map from old anchor
    positions to base index points (an identity when no line was created).
    """
    s, t = to_knot(s, where="s"), to_knot(t, where="t")
    mesh = surface.tmesh
    (s0, s1), (t0, t1) = mesh.domain
    if not (s0 < s < s1 and t0 < t < t1):
        raise RefinementError(f"insertion point (s, t) = ({s}, {t}) must lie strictly inside the "
                              f"domain ({s0}, {s1}) x ({t0}, {t1}); the boundary and its "
                              "zero-width strip cannot take new control points")
    cols = _line_index(mesh.s_knots, s)
    rows = _line_index(mesh.t_knots, t)
    if not cols:
        mesh, i = mesh.with_s_line(s)
        cols = [i]  # a new column leaves the row indices as they are
    if not rows:
        mesh, j = mesh.with_t_line(t)
        rows = [j]
    cands = []
    ws = Workspace(mesh)
    for i in cols:
        for j in rows:
            if ws.is_vertex(i, j):
                cands.append((i, j, "vertex"))
            elif ws.on_vertical(i, j) or ws.on_horizontal(i, j):
                cands.append((i, j, "edge"))
    free = [(i, j) for i, j, kind in cands if kind == "edge"]
    if len(free) == 1:
        return mesh, free[0], ws
    if not cands:
        raise RefinementError(f"(s, t) = ({s}, {t}) lies inside a face, on no edge: insert a "
                              "point on an edge (an existing knot line) first")
    if not free:
        raise RefinementError(f"(s, t) = ({s}, {t}) is already a control point (anchor "
                              f"{cands[0][:2]}); nothing to insert")
    raise RefinementError(f"(s, t) = ({s}, {t}) is ambiguous: repeated knot values give the "
                          f"index points {free}; insert on a line without repeated knots")


def insert(surface: TSpline, s: KnotValue, t: KnotValue, *, direction: str | None = None,
           keep_analysis_suitable: bool = False) -> Insertion:
    """Insert a control point at knot values ``(s, t)`` without changing the surface.

    The point must lie on an edge of the T-mesh (an existing line, or a new knot value
    on an existing edge: a new index line is then created). It becomes a vertex by a
    new edge perpendicular to the edge it lies on, from the point across one adjacent
    face to the nearest perpendicular edge (its *stem*):

    * on a horizontal edge, ``direction`` is ``"+t"`` (the face above) or ``"-t"``;
    * on a vertical edge, ``direction`` is ``"+s"`` or ``"-s"``;
    * ``None`` prefers the side whose far end is already a vertex (then the insertion
      adds exactly one anchor before refinement), otherwise the shorter stem in parameter
      length (ties: the negative side).

    The far end of the stem becomes a vertex too when it was not one (reported in
    ``added``). Then the local refinement loop runs (module docstring).

    Parameters
    ----------
    surface : TSpline
    s, t : knot values
        Strictly inside the domain (not on the boundary or its zero-width strip).
    direction : {"+s", "-s", "+t", "-t"} or None
    keep_analysis_suitable : bool
        Refuse (``RefinementError``) an insertion that makes an analysis-suitable mesh
        non-AS.

    Returns
    -------
    Insertion

    Raises
    ------
    RefinementError
        Point outside the domain, on the boundary, inside a face, already an anchor,
        ambiguous (repeated knots), or a direction that does not fit.
    """
    if direction not in (None, "+s", "-s", "+t", "-t"):
        raise RefinementError("direction must be '+s', '-s', '+t', '-t' or None, "
                              f"got {direction!r}")
    base, (i, j), ws = _locate(surface, s, t)
    on_h = ws.on_horizontal(i, j)
    axis = 1 if on_h else 0  # the stem runs perpendicular to the edge the point is on
    if direction is not None and (direction[1] == "t") != (axis == 1):
        kind = "horizontal" if on_h else "vertical"
        raise RefinementError(f"(s, t) = ({s}, {t}) lies on a {kind} edge; its stem runs "
                              f"along {'t' if axis else 's'}, not {direction}")
    lo = _first_cross(ws, axis, i, j, -1)
    hi = _first_cross(ws, axis, i, j, 1)
    pos = j if axis else i
    knots = base.t_knots if axis else base.s_knots
    if direction is None:
        end_lo = ws.is_vertex(i, lo) if axis else ws.is_vertex(lo, j)
        end_hi = ws.is_vertex(i, hi) if axis else ws.is_vertex(hi, j)
        if end_lo != end_hi:
            negative = end_lo  # ending on an existing vertex adds no second point
        else:
            negative = knots[pos] - knots[lo] <= knots[hi] - knots[pos]
    else:
        negative = direction[0] == "-"
    a, b = (lo, pos) if negative else (pos, hi)
    if axis:
        ws.add_v(i, a, b)
    else:
        ws.add_h(j, a, b)
    result = _finish(surface, base, ws, [(i, j)])
    if keep_analysis_suitable and surface.tmesh.is_analysis_suitable() \
            and not result.surface.tmesh.is_analysis_suitable():
        raise RefinementError(f"inserting ({s}, {t}) would make the analysis-suitable mesh non-AS")
    return result


def insert_knot_line(surface: TSpline, *, s: KnotValue | None = None,
                     t: KnotValue | None = None) -> Insertion:
    """Insert a complete knot line ``s = value`` or ``t = value`` (tensor-product knot insertion).

    A new index line is always created (after equal values, so an existing value gains
    multiplicity); interior multiplicity may not exceed 3. The result is exact; on a
    tensor-product surface it equals B-spline knot insertion.
    """
    if (s is None) == (t is None):
        raise RefinementError("give exactly one of s= or t=")
    axis = 0 if s is not None else 1
    value = to_knot(s if axis == 0 else t, where="s" if axis == 0 else "t")
    mesh = surface.tmesh
    (s0, s1), (t0, t1) = mesh.domain
    lo, hi = (s0, s1) if axis == 0 else (t0, t1)
    if not lo < value < hi:
        raise RefinementError(f"knot line {'s' if axis == 0 else 't'} = {value} must lie strictly "
                              f"inside ({lo}, {hi})")
    base, idx = mesh.with_s_line(value) if axis == 0 else mesh.with_t_line(value)
    knots = base.s_knots if axis == 0 else base.t_knots
    defects = knot_vector_defects(knots, name="S" if axis == 0 else "T")
    if defects:
        raise RefinementError(f"cannot insert {value}: {defects[0]}")
    ws = Workspace(base)
    if axis == 0:
        ws.add_v(idx, 0, base.N)
        pts = [(idx, j) for j in range(2, base.N - 1)]
    else:
        ws.add_h(idx, 0, base.M)
        pts = [(i, idx) for i in range(2, base.M - 1)]
    return _finish(surface, base, ws, pts)


def _finish(surface: TSpline, base: TMesh, ws: Workspace, requested) -> Insertion:
    ref = Refiner(ws)
    ref.activate(ws.modified_points)
    # the anchors of the edit itself (the point, its stem's end); the loop may make
    # further points on the stem vertices, and those it added
    topological = {p for p in ws.modified_points if ws.is_anchor(*p)}
    ref.settle()
    new_mesh, splice = ws.edited()
    asm = ref.assemble(surface, new_mesh, splice)
    if asm.first_bad_weight() is not None:
        raise InternalError("refinement produced a non-positive weight")
    new = asm.surface(new_mesh)
    req = {tuple(p) for p in requested}
    base_ws = Workspace(base)
    fresh = sorted(p for p in ws.modified_points if ws.is_anchor(*p) and not base_ws.is_anchor(*p))
    S, T = base.s_knots, base.t_knots
    inserted = tuple(Anchor(p, (S[p[0]], T[p[1]])) for p in fresh if p in req)
    added = tuple(Anchor(p, (S[p[0]], T[p[1]])) for p in fresh if p not in req)
    by_loop = tuple(a for a in added if a.index not in topological)
    return Insertion(new, inserted, added, by_loop, asm.matrix,
                     added_edges=_added_edges(base_ws, ws))


def _added_edges(base_ws: Workspace, ws: Workspace) -> tuple:
    """The edge segments of ``ws`` that ``base_ws`` lacks, as maximal runs of unit
    edges ``((i0, j0), (i1, j1))``, rows first."""
    def runs(new, old):
        have = {x for a, b in old for x in range(a, b)}
        out: list[list[int]] = []
        for x in sorted(x for a, b in new for x in range(a, b) if x not in have):
            if out and out[-1][1] == x:
                out[-1][1] = x + 1
            else:
                out.append([x, x + 1])
        return out
    rows = [((a, j), (b, j)) for j in sorted(ws.mod_rows)
            for a, b in runs(ws.row(j), base_ws.row(j))]
    cols = [((i, a), (i, b)) for i in sorted(ws.mod_cols)
            for a, b in runs(ws.col(i), base_ws.col(i))]
    return tuple(rows + cols)


# ---------------------------------------------------------------------- refinement matrix
def _index_map(old_knots, new_knots) -> list[int]:
    """Old index -> new index: the r-th copy of a value maps to the r-th copy in new."""
    out, k = [], 0
    for x in old_knots:
        while k < len(new_knots) and new_knots[k] != x:
            k += 1
        if k == len(new_knots):
            raise RefinementError("new is not a refinement of old: its knot vectors do not "
                                  "contain the old ones")
        out.append(k)
        k += 1
    return out


def _refined_onto(ws: Workspace, keys, which, matched, *, t_first: bool):
    """The old functions ``keys[k]`` (``k`` in ``which``, unit coefficients) refined onto
    the mesh of ``ws`` (violation 1 only), and the keys of the terms that are no blending
    function of it (``matched``: those that are)."""
    terms = Terms()
    for k in which:
        terms.add_unit(keys[k], k)
    ref = Refiner(ws)  # on the new mesh: its knots and tables
    ref.t_first = t_first
    ref.terms, ref.active = terms, set(which)
    ref.violation1_pass()
    return terms, [key for key in terms if key not in matched]


def refinement_matrix(old: TSpline | TMesh, new: TSpline | TMesh) -> sp.csr_array:
    """Sparse matrix ``M`` with ``new_homogeneous = M @ old_homogeneous``.

    Valid whenever every blending function of ``old`` is a combination of those of
    ``new`` that the refinement rules reach, e.g. when ``new`` came from ``old`` by
    insertions. Computed exactly, returned as floats.

    Raises
    ------
    RefinementError
        If ``new`` is not a refinement of ``old``.
    """
    om = old.tmesh if isinstance(old, TSpline) else old
    nm = new.tmesh if isinstance(new, TSpline) else new
    smap = _index_map(om.s_knots, nm.s_knots)
    tmap = _index_map(om.t_knots, nm.t_knots)
    si, ti = om.anchor_knot_indices
    ws = Workspace(nm)
    keys = [(tuple(smap[x] for x in si[k].tolist()), tuple(tmap[x] for x in ti[k].tolist()))
            for k in range(len(si))]
    matched = {ws.infer(i, j) for i, j in nm.anchor_indices.tolist()}
    terms, stray = _refined_onto(ws, keys, range(len(si)), matched, t_first=False)
    if stray:
        # refinement is not confluent on a mesh that is not analysis-suitable: a
        # function split in s first may leave a piece that no anchor of new carries,
        # while split in t first it does not (the same function either way). Each old
        # function is then refined on its own, in the order that works.
        terms = Terms()
        for k in range(len(si)):
            for t_first in (False, True):
                part, stray = _refined_onto(ws, keys, (k,), matched, t_first=t_first)
                if not stray:
                    break
            if stray:
                raise RefinementError(f"new is not a refinement of old: the function "
                                      f"{stray[0]} of the refined old surface is not a "
                                      "blending function of new")
            for key, coef in part.items():
                terms.add(key, coef)
    rows, col, val = [], [], []
    for a, (i, j) in enumerate(nm.anchor_indices.tolist()):
        coef = terms.get(ws.infer(i, j))
        for k, x in coef.floats() if coef is not None else ():
            rows.append(a)
            col.append(k)
            val.append(x)
    return sp.csr_array((val, (rows, col)), shape=(len(nm.anchor_indices), len(si)))
