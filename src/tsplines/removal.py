"""Control point removal (Wang & Zheng 2006, section 3; docs/theory.md sections 5 and 7).

To remove the control point ``P_r`` at anchor ``r``:

1. *Topology.* Edit the T-mesh so that ``r`` is no vertex and every other vertex stays
   one (:func:`removal_candidates`): a T-junction loses its stem ("drop-stem"), or its
   through line is cut and the stem continued across ``r`` ("drop-through"); a crossing
   loses its horizontal edges ("drop-horizontal") or its vertical ones ("drop-vertical").
   A dropped edge is retracted up to the next vertex. An anchor on a boundary strip
   line is removed together with its partner across the strip, by taking away the stub
   of its line in the frame ("drop-boundary"); the four corner anchors of each domain
   corner are fixed. The edit then *cascades* (ours, :func:`remove`): vertices it
   leaves on a straight line go with ``r``, vertices it leaves dangling or bent into an
   L-shaped corner lose their remaining edges, and boundary stubs it leaves bare go
   too; every anchor this takes off the mesh is removed simultaneously (section 4).
2. *Split.* The surface is a sum of exact terms (:mod:`tsplines.blending`); the term of
   ``r`` is the residue.
3. *Fixed point.* Repeat: refine terms that lack a knot the mesh dictates (violation 1);
   apply a reverse transformation (paper eqs. 5-8) to terms that still have a knot whose
   crossing the topology update removed; add edges where a term has a knot the mesh
   does not indicate (violation 2, paper Fig. 5). Terms centred at ``r`` (or at another
   point the update took off the mesh) form the residue; refining them sends the pieces
   centred elsewhere back to the surface.
4. *Test.* Every coefficient is an exact combination ``sum_i rho_i P_i`` of the original
   control points, so the residue ``R`` is known exactly; ``P_r`` is removable when
   every residue term is zero (up to round-off, or within ``tol``) and all new weights
   are positive. In homogeneous form ``old = new + sum_k R_k B_k`` exactly.

The deviation bound (docs/theory.md section 7.5) follows from that identity: with
``x_new`` the new surface, ``w_old`` the old denominator and each term taken about the
centroid ``c_k`` of its control points,
``|x_old - x_new| <= sum_k (|R_k,x - c_k R_k,w| + X_k |R_k,w|) * max B_k / min w_old``,
where ``X_k`` bounds ``|x_new - c_k|`` (the new surface stays in the convex hull of its
control points, as the weights are positive), ``max B_k <= 1``, and ``min w_old`` is
bounded below by the smallest Bernstein coefficient of the old denominator over the
residues' support. Taking the terms about their own centres keeps the bound the same
wherever the model sits (docs/theory.md section 11).

Internal interface (names without an underscore but not public API, not in
``tsplines.__all__``): for :mod:`tsplines.removal_steps` (the steps simplification
composes) :func:`remove_one`, :func:`edit_key`, :func:`bound_parts`,
:func:`check_as_input`, :func:`check_tolerance`, :data:`PROJECT_MAX` and the edit-session
helpers :func:`finish_removal`, :func:`project_removal`, :func:`topology_defect`,
:func:`repairs`, :func:`drop_frame_stubs`, :func:`lost_anchors`, :func:`take_lines_away`,
:func:`anchors_at`;
for :mod:`tsplines.knot_lines`, :func:`remove_index_line`, :func:`residues_are_roundoff`;
for :mod:`tsplines.simultaneous` (the public ``remove_many``), :func:`resolve_anchors`,
:func:`remove_given_edges`, :func:`remove_points` and :func:`not_as_suitable`.
No other module uses this module's underscore names.
"""

from __future__ import annotations

import functools
import math
from bisect import bisect_left, bisect_right
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Callable, Iterable, Mapping

import numpy as np

from .blending import ExactCombination, Key, NoIdentity, reverse_1d
from .errors import InternalError, RemovalError
from .exactness import judge, judge_many
from .extraction import build_extraction
from .hints import AnchorRef
from .projection import project_edit
from .refinement import Refiner
from .surface import Anchor, TSpline
from . import validation
from . import validity
from .tmesh import TMesh
from .validity import DOWN, L_CORNERS, LEFT, POPCOUNT, RIGHT, UP, valence
from .values import FrozenMapping, frozen_array, value_semantics
from .workspace import Workspace

_STEP = {LEFT: (-1, 0), RIGHT: (1, 0), DOWN: (0, -1), UP: (0, 1)}
_OPPOSITE = {LEFT: RIGHT, RIGHT: LEFT, DOWN: UP, UP: DOWN}
TOPOLOGIES = ("drop-stem", "drop-through", "drop-horizontal", "drop-vertical", "drop-boundary")


@value_semantics()
@dataclass(frozen=True)
class ResidueTerm:
    """One term ``R B`` of the residue.

    ``knots`` are the exact knot quintuples ``(S[si], T[ti])`` of its blending function,
    ``center`` its index point, ``combination`` the exact coefficients ``{position: rho}``
    over the original control points (a read-only mapping, equal to the ``dict`` of the
    same items), ``value`` the homogeneous vector ``R``.
    """

    center: tuple[int, int]
    knots: tuple[tuple[Fraction, ...], tuple[Fraction, ...]]
    combination: Mapping[int, Fraction]
    value: np.ndarray

    def __post_init__(self) -> None:
        if not isinstance(self.combination, (FrozenMapping, ExactCombination)):
            object.__setattr__(self, "combination", FrozenMapping(self.combination))
        object.__setattr__(self, "value", frozen_array(self.value))

    def __setstate__(self, state: dict) -> None:  # an unpickled array is writable again
        comb = state["combination"]
        if not isinstance(comb, (FrozenMapping, ExactCombination)):
            comb = FrozenMapping(comb)
        self.__dict__.update(state, value=frozen_array(state["value"]), combination=comb)


# == compares the surfaces too (building them), by value; hash leaves them out
@value_semantics(also=("surface",))
@dataclass(frozen=True)
class Removal:
    """Result of :func:`remove` (and :func:`tsplines.remove_many`).

    Attributes
    ----------
    removable : bool
    surface : TSpline or None
        The surface without the point(s) when removable. The decision is local; this new
        surface (a copy of every control point) is built on first access.
    residue : ndarray, shape (dim + 1,)
        Homogeneous residue coefficient of the term centred at the removed anchor (the
        paper's ``R``; zero when that term vanished exactly); read-only.
    residue_terms : tuple of ResidueTerm
        Every residue term (usually one).
    deviation_bound : float
        Guaranteed maximum change of the surface (module docstring); for an exact removal
        the round-off bound (computed on first access), ``inf`` when no bound applies (not
        removable topology).
    added : tuple of Anchor
        Control points the algorithm inserted (paper Fig. 5), in the new index space.
    topology : str or None
        The candidate topology used (see :data:`TOPOLOGIES`).
    candidates : tuple of str
        The candidate topologies that exist for this anchor.
    reason : str or None
        Why the point is not removable.
    removed : tuple of Anchor
        The removed anchor(s), as in the input surface.
    """

    removable: bool
    _surface: TSpline | Callable[[], TSpline] | None = field(repr=False, compare=False)
    residue: np.ndarray
    residue_terms: tuple[ResidueTerm, ...]
    _deviation_bound: float | Callable[[], float] = field(repr=False, compare=False)
    added: tuple[Anchor, ...]
    topology: str | None
    candidates: tuple[str, ...]
    reason: str | None
    removed: tuple[Anchor, ...] = field(default=())
    # (sum_k |R_k,x - c_k R_k,w| + reach_k |R_k,w|, sum_k |R_k,w|): the bound before its
    # division by the old denominator's floor (see bound_parts)
    _bound_parts: tuple[float, float] | Callable[[], tuple[float, float]] | None = field(
        default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "residue", frozen_array(self.residue))

    @property
    def surface(self) -> TSpline | None:
        got = self._surface
        if callable(got):  # built on first use (a TSpline is not callable)
            got = got()
            object.__setattr__(self, "_surface", got)
        return got

    @property
    def deviation_bound(self) -> float:
        got = self._deviation_bound
        if callable(got):  # an exact removal's round-off bound, computed on first use
            got = got()
            object.__setattr__(self, "_deviation_bound", got)
        return got

    def __getstate__(self) -> dict:
        self.surface  # noqa: B018 -- a pickle holds the built surface, not the builder
        self.deviation_bound  # noqa: B018
        bound_parts(self)
        return dict(self.__dict__)

    def __setstate__(self, state: dict) -> None:  # an unpickled array is writable again
        self.__dict__.update(state, residue=frozen_array(state["residue"]))


def bound_parts(res: Removal) -> tuple[float, float] | None:
    """For a removal taken as exact: ``(numerator, weight)`` of its deviation bound, which
    is ``numerator / floor`` for a lower bound ``floor`` of the old denominator; ``weight``
    bounds how far the removal moves the denominator. A chain of exact removals from one
    surface ``S`` is thus bounded by ``sum numerator / (S.min_denominator() - sum
    weight)`` (used by :func:`tsplines.simplify`). ``None`` for other removals."""
    got = res._bound_parts
    if callable(got):
        got = got()
        object.__setattr__(res, "_bound_parts", got)
    return got


# ---------------------------------------------------------------------- topology
def _unit_remove(ws: Workspace, p, d) -> tuple[int, int]:
    di, dj = _STEP[d]
    q = (p[0] + di, p[1] + dj)
    if di:
        ws.remove_h(p[1], min(p[0], q[0]), max(p[0], q[0]))
    else:
        ws.remove_v(p[0], min(p[1], q[1]), max(p[1], q[1]))
    return q


def _retract(ws: Workspace, p, d) -> tuple[int, int] | None:
    """Remove the edge leaving ``p`` in direction ``d`` up to the next point with a
    perpendicular edge; returns that point (or None if the edge just ended)."""
    perp = (UP | DOWN) if d in (LEFT, RIGHT) else (LEFT | RIGHT)
    for _ in range(max(ws.M, ws.N) + 2):
        p = _unit_remove(ws, p, d)
        f = ws.flags(*p)
        if f & perp:
            return p
        if not f & d:
            return None
    raise InternalError("edge retraction did not terminate")


def _extend(ws: Workspace, p, d) -> tuple[int, int]:
    """Add an edge from ``p`` in direction ``d`` to the first perpendicular crossing."""
    i, j = p
    if d in (LEFT, RIGHT):
        r = ws.ray_s(i, j, 1 if d == RIGHT else -1, 1)
        ws.add_h(j, min(i, r[0]), max(i, r[0]))
        return (r[0], j)
    r = ws.ray_t(i, j, 1 if d == UP else -1, 1)
    ws.add_v(i, min(j, r[0]), max(j, r[0]))
    return (i, r[0])


def _boundary_side(mesh_or_ws, r):
    """For an anchor on a boundary strip line: (direction toward the frame, partner)."""
    i, j = r
    m, n = mesh_or_ws.M, mesh_or_ws.N
    if j in (2, 3):
        return DOWN, (i, 5 - j)
    if j in (n - 3, n - 2):
        return UP, (i, 2 * n - 5 - j)
    if i in (2, 3):
        return LEFT, (5 - i, j)
    if i in (m - 3, m - 2):
        return RIGHT, (2 * m - 5 - i, j)
    return None, None


def _apply_topology(ws: Workspace, r, name: str) -> None:
    f = ws.flags(*r)
    if name == "drop-boundary":
        # the stub of a line crossing the boundary strip and the frame: remove all of it
        toward, _ = _boundary_side(ws, r)
        i, j = r
        if toward in (DOWN, UP):
            lo, hi = (0, 3) if toward == DOWN else (ws.N - 3, ws.N)
            ws.remove_v(i, lo, hi)
        else:
            lo, hi = (0, 3) if toward == LEFT else (ws.M - 3, ws.M)
            ws.remove_h(j, lo, hi)
        return
    if name == "drop-horizontal":
        _retract(ws, r, LEFT)
        _retract(ws, r, RIGHT)
    elif name == "drop-vertical":
        _retract(ws, r, DOWN)
        _retract(ws, r, UP)
    else:
        missing = 15 & ~f
        stem = _OPPOSITE[missing]
        if name == "drop-stem":
            _retract(ws, r, stem)
        else:  # drop-through: cut the through line, continue the stem across r
            for d in ((LEFT, RIGHT) if stem in (UP, DOWN) else (DOWN, UP)):
                _retract(ws, r, d)
            _extend(ws, r, missing)


def _cascade(ws: Workspace) -> None:
    """Complete an edit (ours): a vertex that the edit left with one edge (dangling) or
    bent into an L-shaped corner loses its remaining edges, each up to the next vertex,
    and again at their far ends, until no such point is left. The closure is unique
    (every such point loses all its edges), so the order does not matter."""
    for _ in range(4 * (ws.M + ws.N) + 8):
        found = _edit_defects(ws)
        if found is None:
            return
        p, dirs = found
        for d in dirs:
            if ws.flags(*p) & d:
                _retract(ws, p, d)
    raise InternalError("the cascade of an edit did not terminate")


def _drop_bare_stubs(ws: Workspace, base_ws: Workspace) -> bool:
    """Drop the boundary stubs that an edit left bare (ours): a line piece from the
    frame to a boundary strip line (e.g. column ``i`` over rows 0..3) whose continuation
    into the interior the edit took away. By the frame rule a line that reaches a
    boundary strip line runs on to the frame, so the stub is the end of the removed
    line; its two strip anchors go with it. True if any was dropped."""
    dropped = False
    m, n = ws.M, ws.N
    for i in sorted(ws.mod_cols):
        if not 3 < i < m - 3:
            continue
        if ws.has_v(i, 2) and not ws.has_v(i, 3) and base_ws.has_v(i, 3):
            ws.remove_v(i, 0, 3)
            dropped = True
        if ws.has_v(i, n - 3) and not ws.has_v(i, n - 4) and base_ws.has_v(i, n - 4):
            ws.remove_v(i, n - 3, n)
            dropped = True
    for j in sorted(ws.mod_rows):
        if not 3 < j < n - 3:
            continue
        if ws.has_h(2, j) and not ws.has_h(3, j) and base_ws.has_h(3, j):
            ws.remove_h(j, 0, 3)
            dropped = True
        if ws.has_h(m - 3, j) and not ws.has_h(m - 4, j) and base_ws.has_h(m - 4, j):
            ws.remove_h(j, m - 3, m)
            dropped = True
    return dropped


def _topology_edit(mesh: TMesh, r, name: str, *, drop_stubs: bool = True):
    """The edit of candidate topology ``name`` at ``r`` with its cascade (see
    :func:`remove`): ``(base_ws, ws, gone, stubs)`` with ``gone`` every anchor it takes
    off the mesh (``r`` and, on the boundary, its partner first of all) and ``stubs``
    whether bare boundary stubs were dropped."""
    base_ws, ws = Workspace(mesh), Workspace(mesh)
    _apply_topology(ws, r, name)
    _cascade(ws)
    stubs = drop_stubs and name != "drop-boundary" and _drop_bare_stubs(ws, base_ws)
    gone = tuple(sorted(set(_lost_anchors(ws, base_ws)) | set(_gone(mesh, r))))
    return base_ws, ws, gone, stubs


def anchors_at(surface: TSpline, points) -> tuple[Anchor, ...]:
    """The :class:`Anchor` of each index point of ``points`` that is an anchor of
    ``surface`` (the same values as ``surface.anchor(position)``, without looking the
    point up again from its position)."""
    mesh = surface.tmesh
    s, t = mesh.s_knots, mesh.t_knots
    return tuple(Anchor((int(i), int(j)), (s[int(i)], t[int(j)])) for i, j in points
                 if mesh.anchor_position(i, j) is not None)


def _topology_defect(ws: Workspace, base_ws: Workspace, gone, skip=frozenset()) -> str | None:
    """Why the edited mesh is no valid candidate (None if it is one): the rules of
    :mod:`tsplines.validity` at the edited points, and the anchors kept.

    ``gone`` are the anchors that must disappear; every other anchor must stay one and
    no anchor may appear (vertices outside the anchor region carry no control point).
    Edited points in ``skip`` are not looked at.
    """
    m, n = ws.M, ws.N
    for r in gone:
        if ws.is_vertex(*r):
            return f"{r} is still a vertex"
        if validity.is_fixed_corner(*r, m, n):
            return f"the edit would also remove the corner anchor {r} (fixed)"
    for p in sorted(ws.modified_points - skip if skip else ws.modified_points):
        kind = validity.point_defect(*p, ws.flags(*p), m, n)
        if kind == validity.DANGLING:
            return f"the edit leaves a dangling edge at {p}"
        if p in gone:
            continue
        if kind == validity.CORNER:
            return f"the edit leaves an L-shaped corner at {p}"
        was, now = base_ws.is_anchor(*p), ws.is_anchor(*p)
        if was and not now:
            return f"the edit would also remove the anchor {p}"
        if now and not was:
            return f"the edit would create a new anchor at {p}"
        if kind == validity.STRIP:
            return f"the edit leaves a T-junction at {p} pointing into a boundary strip"
    return None


def _kind_candidates(flags: int) -> tuple[str, ...]:
    if valence(flags) == 4:
        return ("drop-horizontal", "drop-vertical")
    if valence(flags) == 3:
        return ("drop-stem", "drop-through")
    return ()


def _gone(mesh, r) -> tuple[tuple[int, int], ...]:
    """The anchors a removal of ``r`` takes away: ``r``, and on the boundary its partner."""
    _, partner = _boundary_side(mesh, r)
    return (r,) if partner is None else tuple(sorted((r, partner)))


def _candidates_for(mesh: TMesh, r, flags: int) -> tuple[str, ...]:
    if _boundary_side(mesh, r)[0] is not None:
        return ("drop-boundary",)
    return _kind_candidates(flags)


def removal_candidates(surface: TSpline, anchor: AnchorRef) -> tuple[str, ...]:
    """Names of the candidate topologies that give a valid T-mesh without ``anchor``
    (with the cascade of :func:`remove`)."""
    pos = surface.position(anchor)
    r = surface.tmesh.anchor_point(pos)
    _check_removable_anchor(surface.tmesh, r)
    out = []
    for name in _candidates_for(surface.tmesh, r, Workspace(surface.tmesh).flags(*r)):
        for drop in (True, False):
            base_ws, ws, gone, stubs = _topology_edit(surface.tmesh, r, name, drop_stubs=drop)
            if _topology_defect(ws, base_ws, gone) is None:
                out.append(name)
                break
            if not stubs:
                break
    return tuple(out)


def candidate_meshes(surface: TSpline, anchor, topology: str) -> tuple[TMesh, ...]:
    """The T-meshes of the edit of ``topology`` at ``anchor`` with its cascade
    (:func:`remove`), before the fixed point: the one with bare boundary stubs dropped
    first, then (when it differs) the one keeping them; only valid ones. For oracles
    and pictures."""
    r = _resolve(surface, anchor)
    if topology not in _candidates_for(surface.tmesh, r, Workspace(surface.tmesh).flags(*r)):
        raise RemovalError(f"topology {topology!r} does not apply to anchor {r}")
    out = []
    for drop in (True, False):
        base_ws, ws, gone, stubs = _topology_edit(surface.tmesh, r, topology, drop_stubs=drop)
        if _topology_defect(ws, base_ws, gone) is None:
            out.append(ws.to_tmesh())
        if not stubs:
            break
    return tuple(out)


def _check_removable_anchor(mesh: TMesh, r) -> None:
    i, j = r
    on_s = i in (2, 3, mesh.M - 3, mesh.M - 2)
    on_t = j in (2, 3, mesh.N - 3, mesh.N - 2)
    if on_s and on_t:
        raise RemovalError(f"anchor {r} is a corner anchor of the clamped boundary: the four "
                           "anchors at each domain corner are fixed by the convention and "
                           "cannot be removed")


def check_tolerance(tol, *, name: str = "tol") -> float | None:
    """A removal tolerance (``remove``, ``remove_many``, ``simplify``): ``None`` or a real,
    finite number >= 0, as a float (:func:`tsplines.validation.check_tolerance`)."""
    return validation.check_tolerance(tol, error=RemovalError, name=name)


# ---------------------------------------------------------------------- the loop
class _NoIdentity(Exception):
    """A reverse transformation has no identity (the term cannot lose the knot)."""


class _Remover(Refiner):
    """Refinement state plus residue handling and reverse transformations."""

    def __init__(self, ws: Workspace, base_ws: Workspace):
        super().__init__(ws)
        self.base_ws = base_ws
        self.topology_points = frozenset(ws.modified_points)
        # terms no reverse transform applies to, valid while the mesh has ws.edits edits
        # (the decision depends only on the key and the mesh, not on the coefficients)
        self._settled: set[Key] = set()
        self._settled_at = -1

    def lost(self, p) -> bool:
        """``p`` was touched by the topology update and is no anchor any more."""
        return p in self.topology_points and not self.ws.is_anchor(*p)

    def is_residue(self, key: Key) -> bool:
        return self.lost((key[0][2], key[1][2]))

    def _lost_crossing(self, axis: int, k: int, c) -> bool:
        p = (k, c[1]) if axis == 0 else (c[0], k)
        if axis == 0:
            return self.base_ws.on_vertical(*p) and not self.ws.on_vertical(*p)
        return self.base_ws.on_horizontal(*p) and not self.ws.on_horizontal(*p)

    def reverse_pass(self) -> bool:
        changed = False
        if self._settled_at != self.ws.edits:
            self._settled_at = self.ws.edits
            self._settled.clear()
        settled = self._settled
        for key in self.terms:
            if key in settled or key not in self.terms:
                continue
            if self.is_residue(key):
                settled.add(key)
                continue  # residue terms are only refined (paper step 4): no ping-pong
            si, ti = key
            c = (si[2], ti[2])
            msi, mti = self.ws.infer(*c)
            for axis, q, mq in ((0, si, msi), (1, ti, mti)):
                if q == mq:
                    continue  # every knot of q is in mq: no position below applies
                for pos in (0, 1, 3, 4):
                    k = q[pos]
                    if k in mq or not self._lost_crossing(axis, k, c):
                        continue
                    if pos > 2:
                        beyond = [x for x in mq[3:] if x > q[4]]
                    else:
                        beyond = [x for x in mq[:2][::-1] if x < q[0]]
                    if not beyond:
                        raise InternalError(f"no knot to replace the removed knot {k} of {key}")
                    knots = self.S if axis == 0 else self.T
                    try:
                        pairs = reverse_1d(knots, q, pos, beyond[0])
                    except NoIdentity as exc:  # a clamped end's four equal knots
                        raise _NoIdentity(str(exc)) from None
                    except ValueError as exc:  # a bug here, not a verdict on the point
                        raise InternalError(f"reverse transformation of {key} (axis {axis}, "
                                            f"knot {pos}): {exc}") from exc
                    coef = self.terms.pop(key)
                    for factor, nq in pairs:
                        self.terms.add((nq, ti) if axis == 0 else (si, nq), coef, factor)
                    self._tick()
                    changed = True
                    break
                else:
                    continue
                break
            else:
                settled.add(key)
        return changed

    def run(self) -> None:
        while True:
            self.violation1_pass()
            if self.reverse_pass():
                continue
            if not self.violation2_fix(skip=self.is_residue):
                return


def _judge_term(term: ResidueTerm, h: np.ndarray):
    comb = term.combination
    n = len(comb)
    rho = comb.floats() if isinstance(comb, ExactCombination) else map(float, comb.values())
    return judge(np.fromiter(comb, dtype=np.int64, count=n),
                 np.fromiter(rho, dtype=float, count=n), h)


def _local_old_floor(surface: TSpline, box) -> float:
    """Guaranteed lower bound of the old denominator ``sum_k w_k B_k`` on the index box
    ``(i0, i1, j0, j1)``: the smallest Bernstein coefficient over the cells inside it
    (convex hull property), from a local extraction of the anchors overlapping it."""
    mesh = surface.tmesh
    idx = mesh.anchors_overlapping(box)
    si, ti = mesh.anchor_knot_indices
    si, ti = si[idx], ti[idx]
    # only the knot window of these anchors: the cells stay local
    s0, t0 = int(si.min()), int(ti.min())
    S = mesh.s_knots[s0:int(si.max()) + 1]
    T = mesh.t_knots[t0:int(ti.max()) + 1]
    ext = build_extraction(S, T, si - s0, ti - t0)
    coef = (ext.matrix @ surface.homogeneous_control_points[idx, -1]).reshape(-1, 16).min(axis=1)
    i0, i1, j0, j1 = box
    S, T = mesh.s_knots, mesh.t_knots
    a0, a1 = np.searchsorted(ext.u, float(S[i0])), np.searchsorted(ext.u, float(S[i1]))
    b0, b1 = np.searchsorted(ext.v, float(T[j0])), np.searchsorted(ext.v, float(T[j1]))
    nv = len(ext.v) - 1
    cells = (np.arange(a0, a1)[:, None] * nv + np.arange(b0, b1)[None, :]).ravel()
    return float(coef[cells].min()) if len(cells) else math.inf


def _bound_numerator(surface: TSpline, residue_keys, judged, local):
    """``(numerator, weight, box)`` of the guaranteed ``max |x_old - x_new|`` from
    ``old = new + sum_k R_k B_k`` (module docstring), each term taken about its own
    centre ``c_k``: ``sum_k (|R_k,x - c_k R_k,w| + max |x_new - c_k| |R_k,w|)``, to be
    divided by a lower bound of the old denominator on ``box``; ``weight = sum_k |R_k,w|``."""
    mesh = surface.tmesh
    box = (min(k[0][0] for k in residue_keys), max(k[0][4] for k in residue_keys),
           min(k[1][0] for k in residue_keys), max(k[1][4] for k in residue_keys))
    # x_new on the residue supports is a convex combination of the control points of the
    # functions there, old ones or new ones
    h_near = surface.homogeneous_control_points[mesh.anchors_overlapping(box)]
    pts = [h_near[:, :-1] / h_near[:, -1:]]
    pts += [np.array([h[:-1] / h[-1] for _, h in local]).reshape(-1, surface.dim)]
    pts = np.vstack(pts)
    numerator = weight = 0.0
    for j in judged:
        reach = float(np.linalg.norm(pts - j.centre, axis=1).max(initial=0.0))
        numerator += float(np.linalg.norm(j.centred)) + reach * abs(j.weight)
        weight += abs(j.weight)
    return numerator, weight, box


def _remove_with(surface: TSpline, r, name: str, tol: float | None, cands, *,
                 compact: bool = True, completion: int = 0, keep_as: bool = False,
                 cascade: bool = True) -> Removal:
    """Removal of ``r`` by topology ``name`` with its cascade (:func:`remove`): the edit
    with the bare boundary stubs dropped first; if that is not removable (or breaks
    analysis suitability with ``keep_as``), the same edit keeping them. Without
    ``cascade`` only ``r`` (and its boundary partner) may go, as in the paper."""
    if not cascade:
        base_ws, ws = Workspace(surface.tmesh), Workspace(surface.tmesh)
        _apply_topology(ws, r, name)
        res = _finish_removal(surface, ws, base_ws, _gone(surface.tmesh, r), name, tol, cands,
                              compact, completion)
        return not_as_suitable(res, keep_as)
    first = None
    for drop in (True, False):
        base_ws, ws, gone, stubs = _topology_edit(surface.tmesh, r, name, drop_stubs=drop)
        # a cascaded group gets the exact local projection as the fallback, as the
        # groups of simplify do (the fixed point misses some exact group removals)
        fallback = completion or (PROJECT_MAX if tol is None and
                                  len(gone) > len(_gone(surface.tmesh, r)) else 0)
        res = _finish_removal(surface, ws, base_ws, gone, name, tol, cands, compact, fallback)
        res = not_as_suitable(res, keep_as)
        if res.removable:
            return res
        first = first or res
        if not stubs:
            break  # keeping the stubs is the same edit
    return first


def _not_as(res: Removal) -> Removal:
    """``res`` refused because its result is not analysis-suitable."""
    return Removal(False, None, res.residue, res.residue_terms, res.deviation_bound, res.added,
                   res.topology, res.candidates,
                   "the result would not be analysis-suitable (keep_analysis_suitable=True)",
                   res.removed)


def check_as_input(surface: TSpline, keep_as) -> bool:
    if not isinstance(keep_as, (bool, np.bool_)):
        raise RemovalError(f"keep_analysis_suitable must be True or False, got {keep_as!r}")
    if keep_as and not surface.tmesh.is_analysis_suitable():
        n = len(surface.tmesh.crossing_extensions())
        raise RemovalError("keep_analysis_suitable=True needs an analysis-suitable input, but "
                           f"the T-mesh is not ({n} pairs of crossing T-junction extensions; "
                           "TMesh.crossing_extensions lists them)")
    return bool(keep_as)


def _finish_removal(surface: TSpline, ws: Workspace, base_ws: Workspace, gone, name, tol,
                    cands, compact: bool, completion: int = 0, *,
                    project_first: bool = False) -> Removal:
    """Validate the edited topology, run the fixed point, test the residue.

    ``project_first`` (exact mode with ``completion``): try the local projection before
    the fixed point, for very large groups (the skeleton), where the fixed point costs
    about quadratically in the group's size (a full rescan after every violation-2 fix)
    while one sparse projection decides the pure edit; the fixed point then runs only
    when the projection is not exact (docs/performance.md, "Slow simplify cases")."""
    removed = anchors_at(surface, gone)
    defect = _topology_defect(ws, base_ws, gone)
    d1 = surface.dim + 1
    if defect is not None:
        return Removal(False, None, np.zeros(d1), (), math.inf, (), name, cands,
                       f"topology {name!r} is not valid: {defect}", removed)
    if completion and project_first and tol is None:
        projected = _project(surface, ws.copy(), gone, name, removed, compact,
                             max_unknowns=int(completion))
        if projected is not None:
            return projected
        return _finish_removal(surface, ws, base_ws, gone, name, tol, cands, compact, False)
    if completion:
        # keep a copy of the pure topology edit for the projection fallback
        topo_ws = ws.copy()
        result = _finish_removal(surface, ws, base_ws, gone, name, tol, cands, compact, False)
        if result.removable or tol is not None:
            return result
        # a fixed point that added no edge left the pure edit, with its rays inferred
        same = ws if ws.edits == topo_ws.edits else topo_ws
        projected = _project(surface, same, gone, name, removed, compact,
                             max_unknowns=int(completion))
        return result if projected is None else projected
    key = _fixed_point_key(surface, ws, base_ws, gone, tol)
    got = _FIXED_POINT_FAILED["results"].get(key)
    if got is not None:  # the same edit of the same surface: the same failure
        return replace(got, topology=name, candidates=cands)
    res = _fixed_point_removal(surface, ws, base_ws, gone, name, tol, cands, compact, removed)
    if not res.removable:
        _FIXED_POINT_FAILED["results"][key] = res
    return res


# the failed fixed points of the last surface, by edit (ours): simplify's groups meet the
# edits of its single checks again (e.g. a piece that takes one anchor away as a
# single topology does), and the fixed point is deterministic in (surface, edited mesh,
# removed anchors, tol), so its verdict is looked up instead of computed again
# (docs/theory.md section 13.9)
_FIXED_POINT_FAILED: dict = {"surface": None, "results": {}}
_FIXED_POINT_MAX = 1 << 12


def _fixed_point_key(surface: TSpline, ws: Workspace, base_ws: Workspace, gone, tol):
    """The memo key of a fixed point: the lines the edit changed (their contents), the
    points it touched, the removed anchors and ``tol``; the memo holds one surface
    (strongly, so that ids stay unique)."""
    memo = _FIXED_POINT_FAILED
    if memo["surface"] is not surface or len(memo["results"]) >= _FIXED_POINT_MAX:
        memo["surface"], memo["results"] = surface, {}
    rows = tuple((j, r) for j in sorted(ws.mod_rows)
                 if (r := tuple(map(tuple, ws.row(j)))) != tuple(map(tuple, base_ws.row(j))))
    cols = tuple((i, c) for i in sorted(ws.mod_cols)
                 if (c := tuple(map(tuple, ws.col(i)))) != tuple(map(tuple, base_ws.col(i))))
    # the touched points matter too: they are the fixed point's start and its lost points
    return rows, cols, frozenset(ws.modified_points), tuple(gone), tol


def _fixed_point_removal(surface: TSpline, ws: Workspace, base_ws: Workspace, gone, name,
                         tol, cands, compact: bool, removed: tuple) -> Removal:
    """The paper's fixed point on the edited topology, then the residue test
    (``docs/theory.md`` sections 7.3-7.5)."""
    mesh = surface.tmesh
    d1 = surface.dim + 1
    rem = _Remover(ws, base_ws)
    rem.activate(ws.modified_points | set(gone))
    try:
        rem.run()
    except _NoIdentity as exc:
        return Removal(False, None, np.zeros(d1), (), math.inf, (), name, cands,
                       f"a blending function cannot lose a knot of the edit ({exc})", removed)
    h_old = surface.homogeneous_rows()  # the rows the decision reads, not the whole array
    residue_keys = [k for k in rem.terms if rem.is_residue(k)]
    terms, main = _residue_terms(rem, mesh, residue_keys, h_old, gone, d1)
    added = tuple(Anchor(p, (mesh.s_knots[p[0]], mesh.t_knots[p[1]]))
                  for p in sorted(ws.modified_points)
                  if ws.is_anchor(*p) and not base_ws.is_anchor(*p))

    def fail(reason, bound=math.inf):
        return Removal(False, None, main, tuple(terms), bound, added, name, cands, reason, removed)

    # violation 2 fixes may put the removed point back on the mesh: nothing was removed
    back = [g for g in gone if ws.is_vertex(*g)]
    if back:
        return fail(f"the fixed point made {back[0]} a vertex again (edges added for "
                    "violation 2): the point is not removed by this topology")

    # the new control points that differ from the old ones (the decision is local; the
    # whole new surface is assembled only once the point is known to be removable)
    rem.absorb_landed_terms()  # so that the local rows are all the rows that change
    local = _local_rows(rem, ws, base_ws, h_old)
    w_local = np.array([h[-1] for _, h in local])
    if len(w_local) and not np.all(w_local > 0):
        p, h = next((p, h) for p, h in local if not h[-1] > 0)
        return fail(f"the new control point at anchor {p} would get the non-positive "
                    f"weight {h[-1]:.3e}")
    judged = [_judge_term(t, h_old) for t in terms]
    if tol is None:
        reason = _exact_refusal(terms, judged)
        if reason is not None:
            return fail(reason)
    parts: tuple | Callable[[], tuple] | None = (0.0, 0.0)
    bound: float | Callable[[], float] = 0.0
    if terms:
        @functools.cache
        def numerator():
            return _bound_numerator(surface, residue_keys, judged, local)

        def lazy_bound() -> float:
            value, _, box = numerator()
            floor = _local_old_floor(surface, box)
            return value / floor if floor > 0 else math.inf

        parts, bound = (lambda: numerator()[:2]), lazy_bound
        # a tolerance never does less than exact mode: what is zero up to round-off is
        # taken, and its round-off bound is only computed when asked for
        if tol is not None and not all(j.zero for j in judged):
            bound = lazy_bound()
            if not bound <= tol:
                return fail(f"the deviation bound {bound:.3e} exceeds tol = {tol:.3e}", bound)
            parts = None

    def build() -> TSpline:
        new_mesh, splice = ws.edited()
        asm = rem.assemble(surface, new_mesh, splice, residue_keys=set(residue_keys),
                           missing_ok=True)
        bad = asm.first_bad_weight()
        if bad is not None:  # _local_rows checked these very points above
            raise InternalError(f"the new control point at anchor "
                                f"{tuple(new_mesh.anchor_indices[bad].tolist())} has the weight "
                                f"{asm.mid[bad - asm.a, -1]:.3e} after the local check")
        return asm.surface(new_mesh.without_empty_lines() if compact else new_mesh)
    return Removal(True, build, main, tuple(terms), bound, added, name, cands, None, removed,
                   parts)


def _residue_terms(rem, mesh, residue_keys, h_old: np.ndarray, gone, d1: int):
    """The residue terms of the fixed point and the sum of those centred at a removed
    point (the main residue)."""
    terms = []
    main = np.zeros(d1)
    for key in residue_keys:
        coef = rem.terms.get(key)
        value = sum((x * h_old[k] for k, x in coef.floats()), np.zeros(d1))
        center = (key[0][2], key[1][2])
        terms.append(ResidueTerm(center, (tuple(mesh.s_knots[x] for x in key[0]),
                                          tuple(mesh.t_knots[x] for x in key[1])),
                                 ExactCombination(coef), value))
        if center in gone:
            main = main + value
    return terms, main


def _exact_refusal(terms, judged) -> str | None:
    """Why an exact removal is refused (a residue term that is not zero, or one the
    coordinates' resolution cannot decide: ``docs/theory.md`` section 11), or ``None``."""
    bad = [(t, j) for t, j in zip(terms, judged) if not j.zero]
    if not bad:
        return None
    decided = [(t, j) for t, j in bad if not j.undecidable]
    if decided:
        t, j = max(decided, key=lambda tj: tj[1].size)
        return (f"the residue is not zero: |R| = {j.size:.3e} "
                f"for the term centred at {t.center}")
    t, j = bad[0]
    return (f"cannot decide: the residue of the term centred at {t.center} "
            f"(|R| = {j.size:.3e}) is within the float resolution of "
            "the coordinates, which is too coarse for the local spread of the "
            "control points (a model far from the origin for its size)")


PROJECT_MAX = 48  # unknown control points in one local projection (groups of simplify)


def _project(surface: TSpline, ws: Workspace, gone, name, removed, compact,
             max_unknowns: int = 48, *, sparse: bool | None = None) -> Removal | None:
    """Removal by local projection (ours, the fallback when the paper's fixed point does
    not show the point removable; :mod:`tsplines.projection`). ``None`` when the fit is
    not exact."""
    got = project_edit(surface, ws, max_unknowns=max_unknowns, compact=compact, sparse=sparse)
    if got is None:
        return None

    def bound() -> float:
        floor = _local_old_floor(surface, got.box)
        return got.numerator / floor if floor > 0 else math.inf

    d1 = surface.dim + 1
    return Removal(True, got.surface, np.zeros(d1), (), bound, (), f"{name} (projected)", (),
                   None, removed, (got.numerator, got.weight))


def _local_rows(rem: "_Remover", ws: Workspace, base_ws: Workspace, h_old):
    """``[(anchor, homogeneous point)]`` for the anchors whose point may change."""
    act = sorted(rem.active)
    pts = set(map(tuple, rem.tables.anchor_points(act).tolist())) if act else set()
    pts |= {p for p in ws.modified_points if ws.is_anchor(*p)}
    out = []
    for p in sorted(pts):
        if not ws.is_anchor(*p):
            continue
        coef = rem.terms.get(ws.infer(*p))
        h = np.zeros(h_old.shape[1])
        for k, x in coef.floats() if coef is not None else ():
            h += x * h_old[k]
        out.append((p, h))
    return out



# ---------------------------------------------------------------------- remove as insert's inverse
def _link_change(ws: Workspace, axis: int, line: int, a: int, b: int) -> str | None:
    """What taking the edge units of row (axis 0) or column (axis 1) ``line`` from ``a``
    to ``b`` out of ``ws`` would change (``None``: nothing): a point's vertex status, the
    mesh's validity there (a dangling edge, an L-shaped corner, a T-junction pointing
    into a boundary strip), or the knot quintuple of an anchor whose ray meets the line
    there as its first or second crossing (ours)."""
    m, n = ws.M, ws.N
    after = ws.copy()
    (after.remove_h if axis == 0 else after.remove_v)(line, a, b)
    pts = [(x, line) if axis == 0 else (line, x) for x in range(a, b + 1)]
    corners = {(0, 0), (m, 0), (0, n), (m, n)}
    for p in pts:
        f = after.flags(*p)
        if ws.is_vertex(*p) != after.is_vertex(*p):
            return f"the vertex status of {p}"
        if POPCOUNT[f] == 1 or (f in L_CORNERS and p not in corners):
            return f"the validity at {p}"
        if POPCOUNT[f] == 3:
            missing = 15 & ~f
            if (missing, p[0]) in ((LEFT, 3), (RIGHT, m - 3), (RIGHT, 2), (LEFT, m - 2)) or \
                    (missing, p[1]) in ((DOWN, 3), (UP, n - 3), (UP, 2), (DOWN, n - 2)):
                return f"a T-junction into a boundary strip at {p}"
    # the rays across the line at a point it no longer covers: the anchors up to the
    # second crossing on either side see it among their first two crossings
    for p in pts:
        covered = after.on_horizontal(*p) if axis == 0 else after.on_vertical(*p)
        if covered:
            continue
        for step in (-1, 1):
            if axis == 0:
                far = ws.ray_t(p[0], p[1], step, 2)[-1]
                near = [(p[0], y) for y in range(p[1] + step, far + step, step)]
            else:
                far = ws.ray_s(p[0], p[1], step, 2)[-1]
                near = [(x, p[1]) for x in range(p[0] + step, far + step, step)]
            for q in near:
                if ws.is_anchor(*q) and ws.infer(*q) != after.infer(*q):
                    return f"the knots of the anchor {q}"
    return None


def _links_in(ws: Workspace, box):
    """The links (edge runs between consecutive points with a perpendicular edge) of the
    interior lines that meet the index box ``(i0, i1, j0, j1)``, outside the frame:
    ``(axis, line, a, b)``."""
    i0, i1, j0, j1 = box
    m, n = ws.M, ws.N
    out = []
    for axis, lo, hi, first, last in ((0, j0, j1, i0, i1), (1, i0, i1, j0, j1)):
        end = n if axis == 0 else m
        width = m if axis == 0 else n
        for line in range(max(lo, 4), min(hi, end - 4) + 1):
            for x, y in (ws.row(line) if axis == 0 else ws.col(line)):
                if y < first or x > last:
                    continue
                cut = [z for z in range(x, y + 1)
                       if (ws.flags(z, line) & (UP | DOWN) if axis == 0
                           else ws.flags(line, z) & (LEFT | RIGHT))]
                for a, b in zip(cut, cut[1:]):
                    if a >= 3 and b <= width - 3 and b >= first and a <= last:
                        out.append((axis, line, a, b))
    return out


def _inverse_of_insert(surface: TSpline, r, got: TSpline) -> TSpline:
    """:func:`_reinsertion_preimage`, or ``got`` when there is none."""
    found = _reinsertion_preimage(surface, r, got)
    return got if found is None else found


def _inverse_of_some_insert(surface: TSpline, rs, got: TSpline) -> TSpline:
    """:func:`_reinsertion_preimage` for the first of the anchors ``rs`` (in order) that
    has one, or ``got`` (the choice of :func:`remove_many` for a group: the points an
    insertion brought, one of which it inserted)."""
    for r in rs[:_REINSERT_TRIES]:
        found = _reinsertion_preimage(surface, r, got)
        if found is not None:
            return found
    return got


# remove_many tries the reinsertion of at most this many of its anchors (each costs an
# insertion or a few, paid when the result's surface is built)
_REINSERT_TRIES = 8


def _reinsertion_preimage(surface: TSpline, r, got: TSpline) -> TSpline | None:
    """The result ``got`` of removing anchor ``r`` from ``surface``, or the same T-spline
    on ``got``'s mesh without one idle link -- a link near ``r`` that crosses ``r``'s
    knot value and on which no vertex, validity or knot vector depends
    (:func:`_link_change`) -- when only that mesh inserts back to ``surface``'s:
    ``insert(result, s_r, t_r).surface.tmesh == surface.tmesh`` (ours). The refinement
    of an insertion can fill a gap of a line that the stem meets; the removal keeps
    that unit edge (the surface alone does not show whether the original had it), and
    where the unit would turn the reinsertion's stem the other way, the mesh without it
    is the one the insertion came from (docs/removal.md, "Which T-mesh comes back").
    ``None`` when neither inserts back."""
    from .errors import TSplineError
    from .refinement import insert
    S, T = surface.tmesh.s_knots, surface.tmesh.t_knots
    s, t = S[r[0]], T[r[1]]

    def inserts_back(cand: TSpline) -> bool:
        try:
            return insert(cand, s, t).surface.tmesh == surface.tmesh
        except TSplineError:
            return False
    if inserts_back(got):
        return got
    si, ti = Workspace(surface.tmesh).infer(*r)
    mesh = got.tmesh
    S2, T2 = mesh.s_knots, mesh.t_knots
    box = (bisect_left(S2, S[si[0]]), bisect_right(S2, S[si[4]]) - 1,
           bisect_left(T2, T[ti[0]]), bisect_right(T2, T[ti[4]]) - 1)
    ws = Workspace(mesh)
    for axis, line, a, b in _links_in(ws, box):
        crosses = S2[a] < s < S2[b] if axis == 0 else T2[a] < t < T2[b]
        if not crosses or _link_change(ws, axis, line, a, b) is not None:
            continue
        trial = ws.copy()
        (trial.remove_h if axis == 0 else trial.remove_v)(line, a, b)
        cand = TSpline(trial.to_tmesh().without_empty_lines(), got.control_points,
                       got.weights if got.is_rational else None)
        if inserts_back(cand):
            return cand
    return None


def _resolve(surface: TSpline, anchor) -> tuple[int, int]:
    pos = surface.position(anchor)
    r = surface.tmesh.anchor_point(pos)
    _check_removable_anchor(surface.tmesh, r)
    return r


def remove(surface: TSpline, anchor: AnchorRef, *, tol: float | None = None,
           topology: str = "auto",
           keep_analysis_suitable: bool = False) -> Removal:
    """Remove one control point without changing the surface, if it can be done.

    The chosen topology takes the point's edges away (module docstring, step 1). Where
    that leaves another vertex as no vertex, the edit *cascades* (ours; see
    ``docs/removal.md``, "Removal that cascades"): a vertex left on a straight line (the
    other end of a stem) is removed with the point; a vertex left with one edge or bent
    into an L-shaped corner loses its remaining edges up to their next vertices (the arm
    of an L-corner), and so on; a boundary stub whose continuation into the interior the
    edit took away (by the frame rule it is the end of that line) goes too, with its two
    strip anchors. All these points are removed simultaneously (paper section 4: one
    residue term per removed point, all must vanish) and listed in ``removed``; if the
    edit with the stubs dropped is not removable, the same edit keeping them is tried.
    Points added by the fixed point (paper Fig. 5) are listed in ``added``.

    Which T-mesh (ours; ``docs/removal.md``, "Which T-mesh comes back"): the surface does
    not determine the mesh an insertion came from -- its refinement can fill a gap of a
    line, and the original with that unit edge refines to the same mesh -- so the edit's
    result keeps such edges. When the point went with others (a cascade) and that
    result does not insert back to the input (``insert(result, s, t)``), but the same
    T-spline without one idle link crossing the point's knot value does, that mesh is
    returned (chosen when ``surface`` is first built; every anchor, knot vector and
    control point stays; not with ``keep_analysis_suitable``). The exact undo of an
    insertion is :func:`remove_many` with ``edges=insertion.added_edges``.

    Last resort (``topology="auto"`` only, when no candidate is removable): the point
    together with the other anchors of its line piece (:func:`line_piece_groups`: the
    piece of the stem's index line -- of both lines at a crossing -- joined with the
    collinear pieces next to it across one-unit gaps, not a complete line, 2 to 8
    anchors), by the first valid edit of :func:`remove_many`'s search; where no edit
    takes exactly that group, the short pieces crossing it (at most two more anchors
    each) go too. This takes back an insertion whose refinement put further points on
    the new line. One fixed point (with the exact projection fallback) per group, at
    most two groups; ``topology`` then names the piece, ``removed`` lists every anchor.

    Parameters
    ----------
    surface : TSpline
    anchor : Anchor or (i, j)
        The anchor to remove (an :class:`~tsplines.surface.Anchor` of ``surface`` or an
        index pair).
    tol : float or None, keyword-only
        ``None``: exact up to round-off -- every residue term ``R = sum_i rho_i P_i`` is
        judged about the centroid of its points, per coordinate, against the round-off
        of its computation at the geometry's own scale (at most 1e-12 of the local
        spread) plus the float resolution of the coordinates (:mod:`tsplines.exactness`,
        docs/theory.md section 11), so the verdict does not depend on where the model sits
        or on its units; coordinates too coarse for the geometry give "cannot decide".
        ``deviation_bound`` is then the honest round-off bound, computed on first use. A
        number ``>= 0``: also accept when the guaranteed deviation bound (module
        docstring) is at most ``tol``, in model units; what is exact is always accepted.
    topology : str, keyword-only
        ``"auto"`` tries every candidate (:func:`removal_candidates`), each with its
        cascade, and keeps the removable result with the fewest added control points,
        then the fewest removed ones (the least extra change), then the smallest
        deviation bound; if none is removable, the line-piece last resort above. Or one
        of :data:`TOPOLOGIES` to force it (it cascades the same way, no last resort).
    keep_analysis_suitable : bool, keyword-only
        Take only a result whose T-mesh is analysis-suitable (coarsening for analysis;
        ``docs/removal.md``). In ``"auto"`` mode a candidate whose result is not AS is
        skipped and the next one tried. The input must be analysis-suitable.

    Returns
    -------
    Removal
        Never raises for a point that simply is not removable: see ``reason``.

    Raises
    ------
    AnchorError
        ``anchor`` is not an anchor of ``surface``.
    RemovalError
        Corner anchor, invalid ``tol`` or ``topology``, ``keep_analysis_suitable`` not a
        bool, or ``keep_analysis_suitable=True`` on a non-AS input.
    """
    r = _resolve(surface, anchor)
    tol_v = check_tolerance(tol)
    keep_as = check_as_input(surface, keep_analysis_suitable)
    res = remove_one(surface, r, tol_v, topology, keep_as=keep_as)
    if not res.removable or len(res.removed) < 2 or keep_as:
        return res  # (keep_as: the result was checked analysis-suitable as it is)
    # a cascade (the point with its stem's end, ...): the mesh that inserts back to the
    # input, chosen when the surface is built (a single point's stem ends on a vertex,
    # and then an idle edge does not turn the reinsertion's stem)
    return replace(res, _surface=lambda: _inverse_of_insert(surface, r, res.surface))


def remove_one(surface: TSpline, r, tol_v, topology="auto", *, compact: bool = True,
                completion: int = 0, keep_as: bool = False, cascade: bool = True) -> Removal:
    flags = Workspace(surface.tmesh).flags(*r)
    kinds = _candidates_for(surface.tmesh, r, flags)
    if topology != "auto":
        if topology not in TOPOLOGIES:
            raise RemovalError(f"topology must be 'auto' or one of {TOPOLOGIES}, got {topology!r}")
        if topology not in kinds:
            raise RemovalError(f"topology {topology!r} does not apply to anchor {r} "
                               f"(candidates: {kinds})")
        return _remove_with(surface, r, topology, tol_v, kinds, compact=compact,
                            completion=completion, keep_as=keep_as, cascade=cascade)
    results = [_remove_with(surface, r, name, tol_v, kinds, compact=compact,
                            completion=completion, keep_as=keep_as, cascade=cascade)
               for name in kinds]
    good = [res for res in results if res.removable]
    if good:
        return min(good, key=lambda res: (len(res.added), len(res.removed), _bound_key(res)))
    if cascade:
        res = _remove_line_piece(surface, r, tol_v, kinds, compact=compact,
                                 completion=completion, keep_as=keep_as)
        if res is not None:
            return res
    valid = [res for res in results if res.residue_terms]
    if valid:
        return min(valid, key=lambda res: max(np.linalg.norm(t.value) for t in res.residue_terms))
    return results[0]


_PIECE_GAP = 1  # pieces of one index line joined across gaps of up to this many units
_PIECE_ANCHORS = 8  # anchors in one line-piece group, at most


def line_piece_groups(mesh: TMesh, r) -> list[tuple[str, int, int, int, tuple]]:
    """The line-piece groups of the last resort of :func:`remove` at anchor ``r``.

    For each edge line through ``r`` -- only the stem's line of a T-junction, both lines
    of a crossing -- the piece of the index line containing ``r``, joined with the
    collinear pieces next to it across gaps of at most one unit (the refinement of an
    insertion puts its further points on the new line in such pieces). Skipped when that
    is the complete index line (:func:`tsplines.remove_knot_line` removes those) or
    holds fewer than two or more than eight anchors. Returns ``[(what, line, a, b,
    anchors)]`` (``what``: "row" or "column", ``a``, ``b``: the run's ends along it),
    fewest anchors first.
    """
    ws = Workspace(mesh)
    f = ws.flags(*r)
    axes = (0, 1)
    if valence(f) == 3:  # the stem's line: the axis whose pair of edges is incomplete
        axes = (0,) if f & (LEFT | RIGHT) != (LEFT | RIGHT) else (1,)
    out = []
    for axis in axes:
        line, pos = (r[1], r[0]) if axis == 0 else (r[0], r[1])
        pieces = ws.row(line) if axis == 0 else ws.col(line)
        last = mesh.M if axis == 0 else mesh.N
        k = next((n for n, (a, b) in enumerate(pieces) if a <= pos <= b), None)
        if k is None:
            continue
        lo = hi = k
        while lo > 0 and pieces[lo][0] - pieces[lo - 1][1] <= _PIECE_GAP:
            lo -= 1
        while hi + 1 < len(pieces) and pieces[hi + 1][0] - pieces[hi][1] <= _PIECE_GAP:
            hi += 1
        a, b = pieces[lo][0], pieces[hi][1]
        if a == 0 and b == last:
            continue
        pts = [(x, line) if axis == 0 else (line, x) for x in range(a, b + 1)]
        group = tuple(p for p in pts if ws.is_anchor(*p))
        if 2 <= len(group) <= _PIECE_ANCHORS:
            out.append((len(group), axis, ("row" if axis == 0 else "column", line, a, b, group)))
    return [g for _, _, g in sorted(out)]


def _remove_line_piece(surface: TSpline, r, tol_v, cands=(), *, compact: bool = True,
                       completion: int = 0, keep_as: bool = False) -> Removal | None:
    """The last resort of :func:`remove`: ``r`` with the other anchors of its line piece
    (:func:`line_piece_groups`), removed simultaneously by the first (fewest, shortest
    edges) edit of :func:`remove_many`'s search; where no edit takes exactly that group,
    the group with the short pieces crossing it (:func:`_short_crossing_pieces`).
    ``None`` when none is removable. One fixed point per group and at most two groups,
    so a point that stays stays cheap."""
    mesh = surface.tmesh
    for what, line, a, b, group in line_piece_groups(mesh, r):
        name = f"line piece {what} {line} [{a}, {b}]"
        for extra in ((), _short_crossing_pieces(mesh, group, what == "row")):
            if extra is None:
                break
            gone = tuple(sorted({g for p in group + extra for g in _gone(mesh, p)}))
            edit = next(_link_edits(mesh, gone), None)
            if edit is None:
                continue  # no valid edit takes exactly these: the short crossing pieces too
            res = _finish_removal(surface, edit[1], edit[0], gone,
                                  name + (" with crossing pieces" if extra else ""),
                                  tol_v, cands, compact, completion or PROJECT_MAX)
            res = not_as_suitable(res, keep_as)
            if res.removable:
                return res
            break
    return None


def _short_crossing_pieces(mesh: TMesh, group, on_row: bool):
    """The anchors off ``group`` on the short pieces (at most two more anchors each, not
    complete lines) of the perpendicular lines through ``group`` (the refinement of an
    insertion carries such pieces across the new line); ``None`` when there are none."""
    ws = Workspace(mesh)
    extra = []
    for p in group:
        line, pos = (p[0], p[1]) if on_row else (p[1], p[0])
        last = mesh.N if on_row else mesh.M
        for a, b in ws.col(line) if on_row else ws.row(line):
            if a <= pos <= b and not (a == 0 and b == last):
                pts = [(line, x) if on_row else (x, line) for x in range(a, b + 1)]
                more = [q for q in pts if q not in group and ws.is_anchor(*q)]
                if len(more) <= 2:
                    extra += [q for q in more if q not in extra]
    return tuple(extra) or None


def _bound_key(res: Removal) -> float:
    """Orders removals by their bound; exact ones tie (round-off), so the first candidate
    topology wins among them, wherever the model sits."""
    return 0.0 if res._bound_parts is not None else res.deviation_bound


def is_removable(surface: TSpline, anchor: AnchorRef, *, tol: float | None = None) -> bool:
    """``remove(surface, anchor, tol=tol).removable``."""
    return remove(surface, anchor, tol=tol).removable


def resolve_anchors(surface: TSpline, anchors: Iterable[AnchorRef]) -> list[tuple[int, int]]:
    """The distinct index points of ``anchors`` (each checked as by :func:`remove`), in
    order; :class:`~tsplines.errors.RemovalError` when there is none."""
    rs: list[tuple[int, int]] = []
    for a in anchors:
        r = _resolve(surface, a)
        if r not in rs:
            rs.append(r)
    if not rs:
        raise RemovalError("remove_many needs at least one anchor")
    return rs


def remove_given_edges(surface: TSpline, rs, edges, tol_v, keep_as: bool) -> Removal:
    """:func:`tsplines.remove_many` with ``edges`` given (checked here)."""
    res = _remove_given_edges(surface, rs, _check_edges(surface.tmesh, edges), tol_v)
    return not_as_suitable(res, keep_as)


def not_as_suitable(res: Removal, keep_as: bool) -> Removal:
    """``res``, refused when ``keep_as`` and its result is not analysis-suitable."""
    if keep_as and res.removable and not res.surface.tmesh.is_analysis_suitable():
        return _not_as(res)
    return res


def remove_points(surface: TSpline, rs, tol_v, keep_as: bool) -> Removal:
    """:func:`tsplines.remove_many` of the resolved points ``rs`` by a searched edit (they
    are not the anchors of one complete line)."""
    mesh = surface.tmesh
    gone = tuple(sorted({g for r in rs for g in _gone(mesh, r)}))
    first = None
    completion = PROJECT_MAX if tol_v is None and len(gone) > 1 else 0
    for k, (base_ws, ws) in enumerate(_link_edits(mesh, gone)):
        # the first edit takes the fewest, shortest edges away (what an insertion brought):
        # its exact projection may be twice as large (seed 177 of the round trips: 50)
        res = _finish_removal(surface, ws, base_ws, gone, "edges", tol_v, (), True,
                              2 * completion if k == 0 else completion)
        res = not_as_suitable(res, keep_as)
        if res.removable:
            return _prefer_reinsertion(surface, rs, res, keep_as)
        first = first or res
    res = _remove_group(surface, rs, tol_v)
    res = not_as_suitable(res, keep_as)
    if res.removable:
        return _prefer_reinsertion(surface, rs, res, keep_as)
    return res if first is None else first


def _prefer_reinsertion(surface: TSpline, rs, res: Removal, keep_as: bool) -> Removal:
    """``res`` whose surface, when first built, is the mesh that one of the removed
    anchors ``rs`` inserts back to the input, if a mesh of the same T-spline with one idle
    link less does and ``res``'s own does not (:func:`_reinsertion_preimage`; as in
    :func:`remove`; not with ``keep_as``, whose check was made on the edit's result)."""
    if keep_as or len(res.removed) < 2:
        return res
    return replace(res, _surface=lambda: _inverse_of_some_insert(surface, rs, res.surface))


def _check_edges(mesh: TMesh, edges) -> list[tuple[int, int, int, int]]:
    """``edges`` of :func:`remove_many` as ``(axis, line, a, b)`` (axis 0: a row), each
    a segment of ``mesh``; RemovalError naming the first that is not."""
    ws = Workspace(mesh)
    out = []
    try:
        items = list(edges)
    except TypeError:
        raise RemovalError(f"edges must be a sequence of segments ((i0, j0), (i1, j1)), "
                           f"got {edges!r}") from None
    for k, e in enumerate(items):
        try:
            (i0, j0), (i1, j1) = e
            pts = [int(x) for x in (i0, j0, i1, j1)]
            if any(not isinstance(x, (int, np.integer)) or isinstance(x, (bool, np.bool_))
                   for x in (i0, j0, i1, j1)):
                raise TypeError
        except (TypeError, ValueError):
            raise RemovalError(f"edges[{k}] = {e!r} is not a segment ((i0, j0), (i1, j1)) of "
                               "integer index points") from None
        i0, j0, i1, j1 = pts
        if (i0 == i1) == (j0 == j1):
            raise RemovalError(f"edges[{k}] = {e!r} is neither horizontal nor vertical "
                               "(or has length zero)")
        axis, line, a, b = (0, j0, min(i0, i1), max(i0, i1)) if j0 == j1 else \
            (1, i0, min(j0, j1), max(j0, j1))
        last = mesh.M if axis == 0 else mesh.N
        inside = 0 <= line <= (mesh.N if axis == 0 else mesh.M) and 0 <= a and b <= last
        covered = inside and any(x <= a and b <= y for x, y in
                                 (ws.row(line) if axis == 0 else ws.col(line)))
        if not covered:
            raise RemovalError(f"edges[{k}] = {e!r} is not an edge of the T-mesh")
        out.append((axis, line, a, b))
    return out


def _remove_given_edges(surface: TSpline, rs, edges, tol_v) -> Removal:
    """:func:`remove_many` with its edit given: take ``edges`` away, then the anchors
    that leave the mesh must be exactly ``rs`` (with their boundary partners)."""
    mesh = surface.tmesh
    gone = tuple(sorted({g for r in rs for g in _gone(mesh, r)}))
    base_ws, ws = Workspace(mesh), Workspace(mesh)
    for axis, line, a, b in edges:
        (ws.remove_h if axis == 0 else ws.remove_v)(line, a, b)
    lost = _lost_anchors(ws, base_ws)
    if set(lost) != set(gone):
        more, kept = sorted(set(lost) - set(gone)), sorted(set(gone) - set(lost))
        why = (f"they would also remove the anchors {more}" if more else
               f"the anchors {kept} would stay")
        return Removal(False, None, np.zeros(surface.dim + 1), (), math.inf, (), "given edges",
                       (), f"the given edges do not take off exactly these anchors: {why}",
                       tuple(surface.anchor(mesh.anchor_position(*g)) for g in gone))
    completion = 2 * PROJECT_MAX if tol_v is None and len(gone) > 1 else 0
    return _finish_removal(surface, ws, base_ws, gone, "given edges", tol_v, (), True,
                           completion)


_LINK_EDITS = 64  # valid edits tried by remove_many
_LINK_NODES = 4096  # search nodes


def _links(ws: Workspace, p):
    """``{direction: (far vertex, length)}`` of the edges at vertex ``p``, each up to the
    next vertex along it."""
    out = {}
    f = ws.flags(*p)
    for d in (LEFT, RIGHT, DOWN, UP):
        if not f & d:
            continue
        perp = (UP | DOWN) if d in (LEFT, RIGHT) else (LEFT | RIGHT)
        di, dj = _STEP[d]
        q, n = p, 0
        while True:
            q, n = (q[0] + di, q[1] + dj), n + 1
            g = ws.flags(*q)
            if g & perp or not g & d:
                break
        out[d] = (q, n)
    return out


def _link_edits(mesh: TMesh, gone):
    """Valid edits that make every point of ``gone`` a non-vertex by taking away whole
    edges between vertices (see :func:`remove_many`); yields ``(base_ws, ws)``, fewest
    and shortest edges taken away first."""
    base_ws = Workspace(mesh)
    links = {g: _links(base_ws, g) for g in gone}
    tried = 0
    seen: set = set()
    for cut in _link_cuts(gone, links):
        for ws in _cut_variants(mesh, base_ws, cut):
            k = edit_key(ws)
            if k in seen:
                continue
            seen.add(k)
            lost = set(_lost_anchors(ws, base_ws))
            if lost != set(gone) or _topology_defect(ws, base_ws, gone) is not None:
                continue
            yield base_ws, ws
            tried += 1
            if tried >= _LINK_EDITS:
                return


def _link_cuts(gone, links) -> list:
    """The consistent choices of links to take away (each point of ``gone`` keeps none,
    or one straight pair, of its links), as sorted lists of ``(p, q)`` edges, fewest and
    shortest first; at most :data:`_LINK_NODES` search nodes."""
    gone_set = set(gone)
    options = []
    for g in gone:
        dirs = set(links[g])
        opts = [frozenset()]
        for pair in ((LEFT, RIGHT), (DOWN, UP)):
            if set(pair) <= dirs:
                opts.append(frozenset(pair))
        options.append([dirs - keep for keep in opts])
    found = []
    nodes = 0

    def choose(g, drop, state):
        """The links of ``g`` that ``drop`` decides, or ``None`` if they contradict."""
        new = {}
        for d, (q, _) in links[g].items():
            lk = (min(g, q), max(g, q))
            removed = d in drop
            if state.get(lk, removed) != removed or new.get(lk, removed) != removed:
                return None
            if q in gone_set or removed:
                new[lk] = removed
        return new

    def search(k, state):
        nonlocal nodes
        nodes += 1
        if nodes > _LINK_NODES:
            return
        if k == len(gone):
            found.append(dict(state))
            return
        for drop in options[k]:
            new = choose(gone[k], drop, state)
            if new is not None:
                search(k + 1, {**state, **new})

    search(0, {})
    scored = []
    for state in found:
        cut = sorted(lk for lk, removed in state.items() if removed)
        length = sum(abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in cut)
        scored.append((len(cut), length, cut))
    scored.sort()
    return [cut for _, _, cut in scored]


def _cut_variants(mesh: TMesh, base_ws: Workspace, cut) -> tuple:
    """The edit that takes the edges of ``cut`` away, with and without the bare stubs it
    leaves (the given anchors decide whether a bare stub goes), frame stubs dropped."""
    plain = Workspace(mesh)
    for a, b in cut:
        if a[1] == b[1]:
            plain.remove_h(a[1], a[0], b[0])
        else:
            plain.remove_v(a[0], a[1], b[1])
    stubbed = plain.copy()
    variants = (stubbed, plain) if _drop_bare_stubs(stubbed, base_ws) else (plain,)
    for ws in variants:
        _drop_frame_stubs(ws)
    return variants


def _remove_group(surface: TSpline, rs, tol_v, *, compact: bool = True) -> Removal:
    mesh = surface.tmesh
    gone = tuple(sorted({g for r in rs for g in _gone(mesh, r)}))
    base_ws = Workspace(mesh)
    chosen: list[tuple[tuple[int, int], str]] = []

    def replay(extra=None):
        ws = Workspace(mesh)
        for r, name in chosen + ([extra] if extra else []):
            _apply_topology(ws, r, name)
        return ws

    ws = replay()
    for r in rs:
        if not ws.is_vertex(*r):
            continue  # an earlier edit already took it off the mesh
        names = _candidates_for(mesh, r, ws.flags(*r))
        best = None
        for name in names:
            trial = replay((r, name))
            if not trial.is_vertex(*r):
                best = (name, trial)
                # prefer an edit after which the group's remaining topology stays valid
                if _topology_defect_partial(trial, base_ws, gone) is None:
                    break
        if best is None:
            return Removal(False, None, np.zeros(surface.dim + 1), (), math.inf, (), None, (),
                           f"no candidate topology takes {r} off the mesh",
                           tuple(surface.anchor(mesh.anchor_position(*g)) for g in gone))
        chosen.append((r, best[0]))
        ws = best[1]
    name = "+".join(sorted({n for _, n in chosen})) or None
    return _finish_removal(surface, ws, base_ws, gone, name, tol_v, (), compact)


def _topology_defect_partial(ws: Workspace, base_ws: Workspace, gone) -> str | None:
    """Like :func:`_topology_defect`, but anchors of ``gone`` may still be vertices."""
    still = tuple(g for g in gone if not ws.is_vertex(*g))
    return _topology_defect(ws, base_ws, still, skip=frozenset(gone) - set(still))


# ---------------------------------------------------------------------- repaired groups
def _edit_defects(ws: Workspace):
    """The first point of an edit that a retraction can repair: ``(p, directions)``.

    A dangling edge end (one edge at ``p``) is retracted along that edge; an L-shaped
    corner (not a domain corner) along either of its two edges. ``None`` when the edit
    has neither.
    """
    m, n = ws.M, ws.N
    for p in sorted(ws.modified_points):
        f = ws.flags(*p)
        if validity.is_dangling(f):
            return p, (f,)
        if validity.is_bad_corner(*p, f, m, n):
            return p, tuple(d for d in (LEFT, RIGHT, DOWN, UP) if f & d)
    return None


def _repairs(ws: Workspace, *, max_edits: int = 6, max_nodes: int = 24):
    """Edits that complete ``ws`` (an edge removal) by retracting the edges it left
    dangling or bent into L-shaped corners, up to the next vertex each, until no such
    defect is left (ours).

    An inserted point often brings a short edge in each direction: a piece of a new
    index line and the stems that end on it. Taking the piece away leaves the stems
    dangling, so the edit that undoes the insertion takes both. Retracting an arm of an
    L-shaped corner has two choices; both are explored, depth first, with at most
    ``max_edits`` retractions per edit and ``max_nodes`` workspaces in all. Yields the
    finished workspaces (``ws`` itself first when it has no such defect).
    """
    stack = [(ws, 0)]
    nodes = 0
    while stack and nodes < max_nodes:
        cur, depth = stack.pop()
        nodes += 1
        found = _edit_defects(cur)
        if found is None:
            yield cur
            continue
        if depth >= max_edits:
            continue
        p, dirs = found
        branches = []
        for d in dirs:
            nxt = cur.copy() if len(dirs) > 1 else cur
            _retract(nxt, p, d)
            branches.append((nxt, depth + 1))
        stack.extend(reversed(branches))


def edit_key(ws: Workspace) -> tuple:
    """The edited lines of ``ws`` as a hashable key (the same key: the same edit)."""
    return (tuple((j, tuple(map(tuple, ws.row(j)))) for j in sorted(ws.mod_rows)),
            tuple((i, tuple(map(tuple, ws.col(i)))) for i in sorted(ws.mod_cols)))


def _drop_frame_stubs(ws: Workspace) -> None:
    """Drop leftover pieces between the two outer frame lines of every edited line (they
    carry no anchor, and the index line could never disappear)."""
    for j in sorted(ws.mod_rows):
        for x, y in [p for p in ws.row(j) if p[1] <= 1 or p[0] >= ws.M - 1]:
            ws.remove_h(j, x, y)
    for i in sorted(ws.mod_cols):
        for x, y in [p for p in ws.col(i) if p[1] <= 1 or p[0] >= ws.N - 1]:
            ws.remove_v(i, x, y)


def _lost_anchors(ws: Workspace, base_ws: Workspace) -> tuple[tuple[int, int], ...]:
    return tuple(sorted(p for p in ws.modified_points
                        if base_ws.is_anchor(*p) and not ws.is_anchor(*p)))


def _take_lines_away(ws: Workspace, lines) -> None:
    """Take away every edge of the index lines ``(axis, line)`` (axis 0: a row), then the
    frame stubs this leaves."""
    for axis, line in lines:
        if axis == 0:
            for a, b in list(ws.row(line)):
                ws.remove_h(line, a, b)
        else:
            for a, b in list(ws.col(line)):
                ws.remove_v(line, a, b)
    _drop_frame_stubs(ws)


# ---------------------------------------------------------------------- for removal_steps.py
# the named interface of tsplines.removal_steps (the steps simplification composes)
finish_removal = _finish_removal
project_removal = _project
topology_defect = _topology_defect
repairs = _repairs
drop_frame_stubs = _drop_frame_stubs
lost_anchors = _lost_anchors
take_lines_away = _take_lines_away


# ---------------------------------------------------------------------- for knot_lines.py
# a small named interface, so that tsplines.knot_lines needs none of the private names
def residues_are_roundoff(terms, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``tol=None`` test of :func:`remove` (:mod:`tsplines.exactness`) for many
    residue terms: bool arrays ``(zero, undecidable)``, one entry per term. Terms that
    share their coefficients (the rows of a knot line) are judged in one call."""
    terms = list(terms)
    if not terms:
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    coefs = tuple(terms[0].combination.values())
    if all(tuple(t.combination.values()) == coefs for t in terms[1:]):
        pos = np.array([list(t.combination) for t in terms], dtype=np.int64)
        zero, undecidable, *_ = judge_many(pos.reshape(len(terms), -1),
                                           np.array([float(x) for x in coefs]), h)
        return zero, undecidable
    judged = [_judge_term(t, h) for t in terms]
    return (np.array([j.zero for j in judged], dtype=bool),
            np.array([j.undecidable for j in judged], dtype=bool))


def remove_index_line(surface: TSpline, axis: int, line: int, tol_v: float | None, *,
                      completion: int = 0, name: str | None = None) -> Removal:
    """Take away every edge of index line ``line`` (axis 0: a row, 1: a column), retract
    the edges this leaves dangling, and remove every anchor that goes with it
    simultaneously: the paper's fixed point and residue test (as :func:`remove_many`),
    with the local projection (up to ``completion`` unknowns) as the exact fallback.
    The general path of :func:`tsplines.remove_knot_line` (T-meshes)."""
    mesh = surface.tmesh
    base_ws = Workspace(mesh)
    ws = Workspace(mesh)
    _take_lines_away(ws, [(axis, line)])
    name = name or f"line {'row' if axis == 0 else 'column'} {line}"
    for done in _repairs(ws, max_edits=16, max_nodes=32):
        _drop_frame_stubs(done)
        gone = _lost_anchors(done, base_ws)
        if not gone or _topology_defect(done, base_ws, gone) is not None:
            continue
        return _finish_removal(surface, done, base_ws, gone, name, tol_v, (name,), True,
                               completion)
    return Removal(False, None, np.zeros(surface.dim + 1), (), math.inf, (), name, (),
                   "no valid edit takes this line away", ())
