"""Bottom-up coarsening within a tolerance: priority-queue removal with local re-fitting
(``docs/theory.md``, section 13.7; docs/simplification.md, "With a tolerance").

:func:`coarsen` removes control points from a polynomial T-spline while the guaranteed
deviation from a polynomial reference (on the same global knot vectors) stays within
``tol``:

* a *candidate* takes away a piece of one index line: the piece through an anchor between
  its neighbouring vertices (the single removal of that anchor, with the vertices it leaves
  on a straight line), the same piece carried across a zero-width boundary strip, or a
  whole interior line (tensor-product knot removal); every edit is checked to leave a valid
  T-mesh (no dangling edge, no L-corner, no T-junction into a boundary strip) that keeps
  the partition of unity on the cells it touches;
* its *cost* is the largest Bernstein coefficient norm of the difference to the reference,
  on the cells it changes, after the control points of the blending functions whose knots
  changed are fitted again to the reference by least squares over those cells (Lawson
  reweighting toward the minimax): the convex hull bound of the result there;
* candidates sit in a priority queue by cost; the cheapest is taken, then the candidates of
  the anchors near the change are evaluated again (and every popped candidate whose mesh
  changed since its evaluation is re-evaluated before it is taken: lazy greedy); after a
  taken removal the control points of the functions around it (one ring more) are fitted
  again and kept only when the bound on their cells goes down;
* it stops when the cheapest candidate would exceed ``tol`` (less a round-off allowance).

Rational surfaces are not handled here (``simplify`` then uses the removal worklist).
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import FitError
from .extraction import build_extraction, extraction_pairs
from .surface import TSpline
from .tmesh import TMesh
from .validation import check_tolerance
from .validity import is_vertex, point_defect
from .workspace import Workspace

_EPS = np.finfo(float).eps
_LAWSON = 4  # reweighted solves per local fit
_PRIORITY = ("cost", "per_point")


class CoarsenStep(NamedTuple):
    """What a ``progress`` callback of :func:`coarsen` receives after a taken removal."""

    step: int
    control_points: int
    cost: float
    evaluations: int


@dataclass(frozen=True)
class Coarsening:
    """Result of :func:`coarsen`.

    Attributes
    ----------
    surface : TSpline
        The coarsened surface (empty index lines dropped).
    full_surface : TSpline
        The same in the reference's index space.
    bound : float
        Guaranteed ``max |surface - reference|`` (convex hull bound on the cells, with a
        round-off allowance; the smaller of it and :func:`tsplines.deviation_bound`).
    steps : int
        Removals taken.
    evaluations : int
        Candidate evaluations (each a local fit).
    seconds : float
    """

    surface: TSpline
    full_surface: TSpline
    bound: float
    steps: int
    evaluations: int
    seconds: float


def _allowance(scale: float, offset: np.ndarray) -> float:
    """Round-off allowance of the cell bound (as in :mod:`tsplines.fitting`): Bernstein
    coefficients are short sums of products, the points are shifted back by ``offset``."""
    return 64 * _EPS * scale + 4 * _EPS * float(np.abs(offset).max(initial=0.0))


class _State:
    """The current mesh and control points (centred) with the Bézier coefficients of the
    current surface and of the reference on every cell of the common index space."""

    def __init__(self, reference: TSpline, start: TSpline):
        mesh = reference.tmesh
        if start.tmesh.s_knots != mesh.s_knots or start.tmesh.t_knots != mesh.t_knots:
            raise FitError("coarsen: the start surface must share the reference's knot vectors")
        self.dim = reference.dim
        cp = reference.control_points
        self.offset = 0.5 * (cp.min(axis=0) + cp.max(axis=0))
        self.s_f = np.array([float(k) for k in mesh.s_knots])
        self.t_f = np.array([float(k) for k in mesh.t_knots])
        self.u = np.unique(self.s_f)
        self.v = np.unique(self.t_f)
        self.n_cells = (len(self.u) - 1) * (len(self.v) - 1)
        self._cache: tuple[dict, dict] = ({}, {})
        self.target = self._coefficients(reference, "reference")[..., :-1]
        cur = self._coefficients(start, "start")
        self.w = cur[..., -1].copy()
        self.cur = cur[..., :-1].copy()
        self.err = np.linalg.norm(self.target - self.cur, axis=2).max(axis=1)
        self.scale = float(np.abs(self.target).max(initial=0.0))
        self.mesh = start.tmesh
        self.points = {tuple(a): p for a, p in zip(start.tmesh.anchor_indices.tolist(),
                                                   start.control_points - self.offset)}

    def _coefficients(self, surface: TSpline, name: str) -> np.ndarray:
        m = surface.tmesh
        ext = build_extraction(m.s_knots, m.t_knots, *m.anchor_knot_indices)
        h = surface.homogeneous_control_points
        if np.abs(surface.weights - 1).max(initial=0.0) > 1e-12:
            raise FitError(f"coarsen needs polynomial surfaces; the {name} has weights "
                           "other than 1")
        c = ext.matrix @ np.column_stack([h[:, :-1] - self.offset, h[:, -1]])
        c = c.reshape(self.n_cells, 16, self.dim + 1)
        if np.abs(c[..., -1] - 1).max(initial=0.0) > 1e-12:
            raise FitError(f"coarsen needs polynomial surfaces; the {name} lacks the "
                           "partition of unity")
        return c

    def _rows(self, q: tuple, axis: int):
        """1D extraction of index quintuple ``q``: (first cell, rows (k, 4)), cached (the
        index space is fixed, so a quintuple always has the same rows)."""
        cache = self._cache[axis]
        got = cache.get(q)
        if got is None:
            # the other direction: one cell, the single function N[0, 0, 0, 0, 1]
            one = np.array([q], dtype=np.int64)
            unit, dummy = np.array([0.0, 1.0]), np.array([0.0, 0.0, 0.0, 0.0, 1.0])
            other = np.arange(5, dtype=np.int64)[None, :]
            if axis == 0:
                cell, _, rs, _, _ = extraction_pairs(self.u, unit, self.s_f, dummy, one, other)
            else:
                cell, _, _, rs, _ = extraction_pairs(unit, self.v, dummy, self.t_f, other, one)
            got = cache[q] = (int(cell[0]), rs)
        return got

    def pairs(self, quints):
        """(cell, owner, 16 Bernstein coefficients) of the functions ``quints`` (a list of
        (si, ti) index quintuples)."""
        nvc = len(self.v) - 1
        cells, owners, blocks = [], [], []
        for k, (qs, qt) in enumerate(quints):
            a0, rs = self._rows(qs, 0)
            b0, rt = self._rows(qt, 1)
            ca = a0 + np.arange(len(rs))
            cb = b0 + np.arange(len(rt))
            cells.append((ca[:, None] * nvc + cb[None, :]).ravel())
            owners.append(np.full(len(rs) * len(rt), k))
            blocks.append((rs[:, None, :, None] * rt[None, :, None, :]).reshape(-1, 16))
        if not cells:
            return (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64),
                    np.empty((0, 16)))
        return np.concatenate(cells), np.concatenate(owners), np.concatenate(blocks)

    def surface(self) -> TSpline:
        mesh = self.mesh
        keys = map(tuple, mesh.anchor_indices.tolist())
        cp = np.array([self.points[a] for a in keys]) + self.offset
        return TSpline(mesh, cp)


class _Eval(NamedTuple):
    key: tuple
    cost: float
    gone: tuple
    changed: dict  # anchor -> (si, ti) in the new mesh
    new_points: dict  # anchor -> centred control point
    cells: np.ndarray
    cur: np.ndarray  # new coefficients on cells
    err: np.ndarray
    w: np.ndarray
    ws: Workspace
    box: tuple


def _lsq(A: np.ndarray, T: np.ndarray, iterations: int):
    """Control points minimising the Bernstein residual ``T - A c`` (rows of 16 per cell),
    least squares then Lawson reweighting by the residual norms; the best max kept."""
    if A.shape[1] == 0:
        return np.zeros((0, T.shape[1])), T
    weights = None
    best = None
    for _ in range(iterations + 1):
        Aw = A if weights is None else A * weights[:, None]
        G = Aw.T @ A
        try:  # normal equations: B-spline bases are well conditioned
            c = np.linalg.solve(G, Aw.T @ T)
        except np.linalg.LinAlgError:  # dependent functions: least squares
            sw = 1.0 if weights is None else np.sqrt(weights)[:, None]
            c = np.linalg.lstsq(A * sw, T * sw, rcond=None)[0]
        res = T - A @ c
        norms = np.linalg.norm(res, axis=1)
        worst = float(norms.max(initial=0.0))
        if best is None or worst < best[0]:
            best = (worst, c, res)
        if worst <= 0:
            break
        w = (np.ones(len(norms)) if weights is None else weights) * norms
        w = w / w.max()
        weights = np.maximum(w, 1e-8)
    return best[1], best[2]


def _local_fit(state: _State, old, new, fit_keys, iterations: int):
    """Replace the functions ``old`` (anchor -> (si, ti) with their current points) by
    ``new`` (anchor -> (si, ti)); fit the points of ``fit_keys`` (a subset of ``new``;
    the other new functions keep their current points) over the cells touched.

    Returns ``(cells, cur, err, w, points)`` or ``None`` when the partition of unity is
    lost on a cell."""
    dim = state.dim
    parts = []
    if old:
        keys = list(old)
        oc, oo, ob = state.pairs([old[k] for k in keys])
        parts.append(oc)
    nkeys = list(new)
    if nkeys:
        nc, no, nb = state.pairs([new[k] for k in nkeys])
        parts.append(nc)
    cells = np.unique(np.concatenate(parts)) if parts else np.empty(0, dtype=np.int64)
    n = len(cells)
    base = state.cur[cells].copy()  # current coefficients without the old functions
    w = state.w[cells].copy()
    if old:
        loc = np.searchsorted(cells, oc)
        pts = np.array([state.points[k] for k in keys])
        np.add.at(base, loc, -ob[:, :, None] * pts[oo][:, None, :])
        np.add.at(w, loc, -ob)
    free = {k: q for q, k in enumerate(k for k in nkeys if k in fit_keys)}
    A = np.zeros((n * 16, len(free)))
    if nkeys:
        loc = np.searchsorted(cells, nc)
        np.add.at(w, loc, nb)
        fixed = [q for q, k in enumerate(nkeys) if k not in free]
        if fixed:
            sel = np.isin(no, fixed)
            pts = np.array([state.points[nkeys[q]] for q in no[sel]])
            np.add.at(base, loc[sel], nb[sel][:, :, None] * pts[:, None, :])
        col = np.array([free.get(k, -1) for k in nkeys])[no]
        sel = col >= 0
        rows = (loc[sel][:, None] * 16 + np.arange(16)[None, :])
        np.add.at(A, (rows, np.repeat(col[sel][:, None], 16, axis=1)), nb[sel])
    if n and np.abs(w - 1).max() > 1e-9:
        return None
    T = (state.target[cells] - base).reshape(-1, dim)
    c, res = _lsq(A, T, iterations)
    cur = state.target[cells] - res.reshape(n, 16, dim)
    err = np.linalg.norm(res, axis=1).reshape(n, 16).max(axis=1) if n else np.zeros(0)
    points = {k: c[q] for k, q in free.items()}
    return cells, cur, err, w, points


def _flags_ok(ws: Workspace, pts, m: int, n: int) -> bool:
    """No point of ``pts`` breaks a rule of :mod:`tsplines.validity` (dangling end,
    L-shaped corner, T-junction into a boundary strip)."""
    return all(point_defect(*p, ws.flags(*p), m, n) is None for p in pts)


def _evaluate(state: _State, key, iterations: int) -> _Eval | None:
    """Cost of candidate ``key = (axis, line, a, b)`` (axis 0: column ``line``, rows a..b;
    axis 1: row ``line``, columns a..b), or None when it is no valid removal."""
    axis, line, a, b = key
    mesh = state.mesh
    m, n = mesh.M, mesh.N
    ws = Workspace(mesh)
    if axis == 0:
        if not all(ws.has_v(line, r) for r in range(a, b)):
            return None
        ws.remove_v(line, a, b)
        pts = [(line, r) for r in range(a, b + 1)]
        box = (line, line, a, b)
    else:
        if not all(ws.has_h(r, line) for r in range(a, b)):
            return None
        ws.remove_h(line, a, b)
        pts = [(r, line) for r in range(a, b + 1)]
        box = (a, b, line, line)
    if not _flags_ok(ws, pts, m, n):
        return None
    gone = tuple(p for p in pts if mesh.anchor_position(*p) is not None and not ws.is_anchor(*p))
    if not gone or any(ws.is_anchor(*p) and mesh.anchor_position(*p) is None for p in pts):
        return None
    if any(p[0] in (2, 3, m - 3, m - 2) and p[1] in (2, 3, n - 3, n - 2) for p in gone):
        return None  # corner anchors are fixed
    si, ti = mesh.anchor_knot_indices
    anchors = mesh.anchor_indices
    old, new = {}, {}
    gone_set = set(gone)
    for k in mesh.anchors_overlapping(box).tolist():
        p = (int(anchors[k, 0]), int(anchors[k, 1]))
        q_old = (tuple(si[k].tolist()), tuple(ti[k].tolist()))
        if p in gone_set:
            old[p] = q_old
            continue
        if not a <= p[1 - axis] <= b:
            continue  # only the rays along the piece's crossing lines can change
        q_new = ws.infer(*p)
        if q_new != q_old:
            old[p] = q_old
            new[p] = q_new
    for p in gone:
        if p not in old:  # pragma: no cover (a gone anchor's support meets its own point)
            k = mesh.anchor_position(*p)
            old[p] = (tuple(si[k].tolist()), tuple(ti[k].tolist()))
    fitted = _local_fit(state, old, new, set(new), iterations)
    if fitted is None:
        return None
    cells, cur, err, w, points = fitted
    cost = float(err.max(initial=0.0))
    return _Eval(key, cost, gone, new, points, cells, cur, err, w, ws, _support_box(old, new))


def _support_box(*quints) -> tuple:
    i0 = j0 = math.inf
    i1 = j1 = -math.inf
    for d in quints:
        for s, t in d.values():
            i0, i1 = min(i0, s[0]), max(i1, s[4])
            j0, j1 = min(j0, t[0]), max(j1, t[4])
    return int(i0), int(i1), int(j0), int(j1)


def _candidates(mesh: TMesh, anchors) -> set:
    """Candidate keys of the anchors ``anchors`` of ``mesh`` (module docstring)."""
    m, n = mesh.M, mesh.N
    ws = Workspace(mesh)
    out = set()
    for i, j in anchors:
        for axis in (0, 1):
            line, pos, last = (i, j, n) if axis == 0 else (j, i, m)
            if not 4 <= line <= (m if axis == 0 else n) - 4:
                continue  # frame lines stay
            def on(x, line=line, axis=axis):
                return ws.flags(line, x) if axis == 0 else ws.flags(x, line)
            lo = pos - 1
            while lo > 0 and not is_vertex(on(lo)):
                lo -= 1
            hi = pos + 1
            while hi < last and not is_vertex(on(hi)):
                hi += 1
            variants = {(lo, hi), (0 if lo <= 3 else lo, last if hi >= last - 3 else hi)}
            for a, b in variants:
                out.add((axis, line, a, b))
    # whole lines
    for axis, segs, last, top in ((0, mesh.vertical, n, m), (1, mesh.horizontal, m, n)):
        for line, a, b in segs.tolist():
            if a == 0 and b == last and 4 <= line <= top - 4:
                out.add((axis, line, 0, last))
    return out


def coarsen(reference: TSpline, tol: float, *, start: TSpline | None = None,
            priority: str = "cost", iterations: int = _LAWSON,
            progress: Callable[[CoarsenStep], None] | None = None,
            max_evaluations: int | None = None) -> Coarsening:
    """Remove control points while the guaranteed deviation from ``reference`` stays
    within ``tol`` (module docstring).

    Parameters
    ----------
    reference : TSpline
        Polynomial (unit weights, partition of unity).
    tol : float
        Allowed distance at equal parameters (full 3D), model units, > 0.
    start : TSpline, optional
        Where to start (default: ``reference``); polynomial, on the reference's global
        knot vectors (its index space).
    priority : {"cost", "per_point"}
        Order of the queue: the cost, or the cost per removed control point.
    iterations : int
        Lawson reweighting steps of every local fit (0: plain least squares).
    progress : callable
        Called with a :class:`CoarsenStep` after every taken removal.
    max_evaluations : int, optional
        Stop once this many candidates were evaluated (the result is within ``tol`` at
        every step, so stopping early only keeps more points).

    Raises :class:`FitError` for a bad ``tol``/``priority``, a rational surface or a start
    on other knot vectors.
    """
    from .deviation import deviation_bound
    t0 = time.perf_counter()
    tol = check_tolerance(tol, error=FitError, optional=False, positive=True)
    if priority not in _PRIORITY:
        raise FitError(f"priority must be one of {_PRIORITY}, got {priority!r}")
    state = _State(reference, reference if start is None else start)
    slack = _allowance(state.scale, state.offset)
    budget = tol - slack
    evaluations = 0

    def rank(ev: _Eval) -> float:
        return ev.cost if priority == "cost" else ev.cost / len(ev.gone)

    heap: list = []
    stamp = 0
    counter = 0
    queued: set = set()  # keys in the heap; the others are evaluated when near a change

    def push(keys) -> None:
        nonlocal evaluations, counter
        for key in sorted(keys - queued):
            if max_evaluations is not None and evaluations >= max_evaluations:
                return
            ev = _evaluate(state, key, iterations)
            evaluations += 1
            if ev is not None and ev.cost <= budget:
                counter += 1
                queued.add(key)
                heapq.heappush(heap, (rank(ev), counter, stamp, key))

    push(_candidates(state.mesh, map(tuple, state.mesh.anchor_indices.tolist())))
    steps = 0
    while heap and (max_evaluations is None or evaluations < max_evaluations):
        _, _, at, key = heapq.heappop(heap)
        queued.discard(key)
        # evaluated again on the current mesh before it is taken (lazy greedy: costs of
        # candidates that the last removals did not touch are unchanged, the others are
        # updated when they come to the top)
        ev = _evaluate(state, key, iterations)
        evaluations += 1
        if ev is None or ev.cost > budget:
            continue  # dropped: it comes back if a later removal makes it a new candidate
        if at != stamp and heap and rank(ev) > heap[0][0]:
            counter += 1
            queued.add(key)
            heapq.heappush(heap, (rank(ev), counter, stamp, key))
            continue
        # the global bound stays within the budget: the cells outside are unchanged
        _take(state, ev)
        steps += 1
        stamp += 1
        _polish(state, ev, iterations)
        if progress is not None:
            progress(CoarsenStep(steps, len(state.points), ev.cost, evaluations))
        near = state.mesh.anchors_overlapping(ev.box)
        fresh = _candidates_near(state.mesh, map(tuple, state.mesh.anchor_indices[near].tolist()),
                                 ev.box)
        push(fresh)
    full = state.surface()
    final = TSpline(full.tmesh.without_empty_lines(), full.control_points)
    bound = float(state.err.max(initial=0.0)) + slack
    bound = min(bound, deviation_bound(reference, final).bound)
    return Coarsening(final, full, bound, steps, evaluations, time.perf_counter() - t0)


def _candidates_near(mesh: TMesh, anchors, box) -> set:
    """The candidates of ``anchors`` plus the whole lines crossing ``box``, only."""
    keys = _candidates(mesh, anchors)
    i0, i1, j0, j1 = box
    return {k for k in keys if k[2] != 0 or k[3] not in (mesh.M, mesh.N)
            or (k[0] == 0 and i0 - 4 <= k[1] <= i1 + 4) or (k[0] == 1 and j0 - 4 <= k[1] <= j1 + 4)}


def _take(state: _State, ev: _Eval) -> None:
    state.mesh = ev.ws.to_tmesh()
    for p in ev.gone:
        del state.points[p]
    state.points.update(ev.new_points)
    state.cur[ev.cells] = ev.cur
    state.err[ev.cells] = ev.err
    state.w[ev.cells] = ev.w


def _polish(state: _State, ev: _Eval, iterations: int) -> None:
    """Re-fit the functions around a taken removal (its changed functions and those whose
    support meets their cells); kept only when the bound on the cells involved does not
    grow, so re-fitting never increases the deviation bound."""
    refit_box(state, ev.box, iterations)


def refit_box(state: _State, box, iterations: int = _LAWSON) -> bool:
    """Fit the control points of every anchor whose support meets ``box`` again (the rest
    fixed) over the cells of their supports; taken only when the largest cell error there
    goes down. True if taken."""
    mesh = state.mesh
    idx = mesh.anchors_overlapping(box)
    if not len(idx):
        return False
    si, ti = mesh.anchor_knot_indices
    anchors = mesh.anchor_indices
    funcs = {(int(anchors[k, 0]), int(anchors[k, 1])):
             (tuple(si[k].tolist()), tuple(ti[k].tolist())) for k in idx.tolist()}
    fitted = _local_fit(state, funcs, funcs, set(funcs), iterations)
    if fitted is None:  # pragma: no cover (the same functions: the sum is unchanged)
        return False
    cells, cur, err, _, points = fitted
    if not float(err.max(initial=0.0)) < float(state.err[cells].max(initial=0.0)):
        return False
    state.cur[cells] = cur
    state.err[cells] = err
    state.points.update(points)
    return True


@dataclass(frozen=True)
class LocalRefit:
    """Result of :func:`refit_region`: the surface and the guaranteed bounds of the whole
    surface (convex hull bound against the reference, with the round-off allowance)
    before and after; ``improved``: the bound on the re-fitted cells went down and the
    new points were taken (the whole surface's bound may stay, set elsewhere)."""

    surface: TSpline
    bound_before: float
    bound: float
    improved: bool


def refit_region(surface: TSpline, reference: TSpline, box, *,
                 iterations: int = _LAWSON) -> LocalRefit:
    """Fit the control points of the anchors of ``surface`` whose supports meet the index
    box ``box = (i0, i1, j0, j1)`` to ``reference`` again (local least squares over the
    cells of their supports, Lawson reweighting), the other points fixed. Both polynomial,
    on the same global knot vectors. The new points are taken only when the largest cell
    bound on those cells goes down, so the deviation bound never increases."""
    state = _State(reference, surface)
    slack = _allowance(state.scale, state.offset)
    before = float(state.err.max(initial=0.0)) + slack
    taken = refit_box(state, tuple(int(x) for x in box), iterations)
    after = float(state.err.max(initial=0.0)) + slack
    out = state.surface() if taken else surface
    return LocalRefit(out, before, after if taken else before, taken)
