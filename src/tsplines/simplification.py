"""Removing many control points: whole-model simplification (paper section 4 and beyond).

Two strategies:

``"sweep"`` -- the paper's: check every control point in turn, remove each removable
one, repeat whole sweeps until a sweep removes nothing.

``"worklist"`` (the default) -- ours, built to remove every point that knot insertion
added, where the sweep stops short:

1. *Skeleton.* First, the coarsest group: every anchor off the complete index lines
   (the tensor-product skeleton) at once -- exact whenever the surface is a B-spline on
   its complete lines (tried first, because single removals can cut an original line
   short and close this shortcut). Exact mode decides it by the local projection first,
   the paper's fixed point only when the projection is not exact (on thousands of
   anchors the fixed point costs about quadratically). When the skeleton is not
   exact, the finer *skeleton levels* (ours;
   :func:`tsplines.removal_steps.partial_line_levels`): level ``theta`` takes away every
   partial index line whose edges cover at most the fraction ``theta`` of it,
   for the distinct coverages from the largest down, so each level keeps the longest
   partial lines of the one before; the edges this leaves dangling are retracted up to
   the next vertex (as in step 4), and the first level whose local projection
   (``tsplines.projection``, up to ``_SKELETON_FIT`` unknowns) is exact is taken,
   then the levels are tried again on the new mesh. Local insertions into a T-spline
   bring short new lines while the T-spline's own partial lines are long (complete
   lines with holes), so some level takes all the new lines back at once -- a group
   that no sequence of single or segment removals finds, because the inserted pieces
   of crossing lines are only removable together. With ``tol > 0`` the levels are
   decided by the paper's fixed point and the deviation bound instead.
2. *Whole lines.* Then every complete interior index line as one group (tensor-product
   knot removal): one check per line instead of one per point. On a tensor grid (with the
   empty index lines earlier removals left) an exact check takes the direct path of
   B-spline knot removal (:func:`tsplines.knot_lines.remove_grid_line`; docs/theory.md
   section 13.12), the same removal as the paper's fixed point on the line's edges.
3. *Worklist of single removals.* Every anchor is checked once; after a removal only
   the anchors whose support overlaps the removed function's support are checked again
   (their blending functions are the only ones that can have changed), so the cost
   grows about linearly with the mesh. Each check tries every candidate topology.
   The anchors that are T-junctions when queued go first (ours): a T-junction ends a
   line piece that an insertion may have brought, while a removal at a crossing cuts a
   line, possibly the original's beside an inserted one (at a double knot, say), which
   can be exact and still leave the inserted pieces removable no more.
4. *Groups.* When the worklist is empty, each anchor that failed is tried together
   with its neighbours on an edge line: every piece of the edge line through it, between
   two of its vertices (up to two vertices each way, shortest first), is taken away and
   all anchors that this removes are removed simultaneously (the n-term residue of the
   paper's section 4). An inserted edge whose two ends were both added cannot lose
   either end alone, but loses both together. When taking the piece away leaves edges
   dangling or bent into L-shaped corners (the stems that end on an inserted piece),
   those are retracted up to their next vertex too, and again until the mesh is valid
   (an L-shaped corner can lose either arm: both are tried; at most 6 retractions and
   24 variants per piece; ``tsplines.removal_steps.repaired_unit_edits``), so one
   candidate takes back an inserted piece with the short edges of the other direction
   that came with it.
   Each distinct edit is checked once per mesh. A success refills the worklist, and
   the skeleton (with its levels) is tried again on the new mesh.
   Group candidates that the paper's fixed point does not show removable get a second
   test: a local projection (ours; ``tsplines.projection``): the changed
   functions' control points are fitted to the old surface at 16 points per cell of
   every support involved, and the group is removed when the fit is exact to
   round-off (which for bicubic pieces means exact everywhere).
5. Removals that would add as many points as they remove are never taken.

With ``tol > 0`` exact simplification runs first (on a tensor grid possibly decided by a
proven screen, :func:`tensor_removal_candidates`), then the approximate paths -- the
top-down fit, bottom-up coarsening with local re-fitting (:mod:`tsplines.coarsening`), the
removal worklist with per-removal budgets -- and the result with the fewest points is
taken (:func:`_simplify_within`); its guaranteed deviation bound and the measured maximum
deviation (dense sampling against the input) are reported.
"""

from __future__ import annotations

import time
from collections import Counter, deque
import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from .errors import RemovalError
from .knot_lines import grid_lines, remove_grid_line
# the removal steps simplification composes (their module's docstring)
from .removal_steps import (PROJECT_MAX, Removal, bound_parts, check_as_input,
                            check_tolerance, edit_key, partial_line_levels, remove_edit,
                            remove_lines, remove_one, remove_partial_lines, remove_units,
                            repaired_unit_edits, segment_removals)
from .anchor import Anchor
from .surface import TSpline, trusted_surface
from .testing import sample_params
from .threads import single_blas_thread
from .validity import POPCOUNT
from .workspace import Workspace

STRATEGIES = ("worklist", "sweep")
# unknown control points of the skeleton's local projection; the sparse fit takes about
# 0.4 s and 90 MB for 3600 unknowns (10^4 anchors), 2 s and 180 MB for 10600 (3 x 10^4),
# so the cap only bounds memory
_SKELETON_FIT = 100_000


class Round(NamedTuple):
    """Figures of one round: a sweep, or a worklist/group phase."""

    name: str
    checked: int
    removed: int
    added: int
    seconds: float


class Progress(NamedTuple):
    """What a ``progress`` callback receives after every check."""

    round: str
    checked: int
    removed: int
    queued: int
    control_points: int


@dataclass(frozen=True)
class Simplification:
    """Result of :func:`simplify`.

    Attributes
    ----------
    surface : TSpline
        The simplified surface (empty index lines dropped).
    removed : tuple of Anchor
        The removed anchors in removal order, as anchors of the input surface.
    added : tuple of Anchor
        Anchors that removals inserted on the way (in the input's index space).
    rounds : tuple of Round
    deviation_bound : float
        Exact mode: the sum of the guaranteed bounds of all removals (for exact ones
        their round-off bounds, against the input's denominator:
        :func:`tsplines.removal.bound_parts`). With ``tol > 0``: the guaranteed deviation
        of the result from the input (:func:`tsplines.deviation_bound`), ``<= tol``.
    max_deviation : float
        Measured maximum distance to the input at dense sample parameters.
    strategy : str
    path : str
        How the result was made: ``"exact"`` (exact removals only), ``"fit"`` (the
        top-down fit of the input, :func:`tsplines.fit`), ``"fit+coarsen"`` (the fit,
        then bottom-up coarsening, :func:`tsplines.coarsening.coarsen`), ``"coarsen"``
        (coarsening of the exact result) or ``"removal"`` (exact, then approximate
        removals); see :func:`_simplify_within`.
    """

    surface: TSpline
    removed: tuple[Anchor, ...]
    added: tuple[Anchor, ...]
    rounds: tuple[Round, ...]
    deviation_bound: float
    max_deviation: float
    strategy: str
    path: str = "exact"


def _removable_points(mesh) -> list[tuple[int, int]]:
    m, n = mesh.M, mesh.N
    out = []
    for i, j in mesh.anchor_indices.tolist():
        corner = (i in (2, 3, m - 3, m - 2)) and (j in (2, 3, n - 3, n - 2))
        if not corner:
            out.append((i, j))
    return out


def _accept(res: Removal) -> bool:
    return res.removable and len(res.removed) > len(res.added)


def _neighbours(surface: TSpline, res: Removal, old_surface: TSpline) -> list[tuple[int, int]]:
    """Anchors of ``surface`` whose support box meets the removed functions' supports."""
    si, ti = surface.tmesh.anchor_knot_indices
    osi, oti = old_surface.tmesh.anchor_knot_indices
    mask = np.zeros(len(si), dtype=bool)
    for a in res.removed:
        k = old_surface.tmesh.anchor_position(*a.index)
        if k is None:
            continue
        lo_s, hi_s, lo_t, hi_t = osi[k, 0], osi[k, 4], oti[k, 0], oti[k, 4]
        mask |= (si[:, 0] <= hi_s) & (si[:, 4] >= lo_s) & (ti[:, 0] <= hi_t) & (ti[:, 4] >= lo_t)
    return [tuple(p) for p in surface.tmesh.anchor_indices[mask].tolist()]


def simplify(surface: TSpline, *, tol: float | None = None, strategy: str = "worklist",
             progress: Callable[[Progress], None] | None = None,
             keep_analysis_suitable: bool = False) -> Simplification:
    """Remove as many control points as possible while keeping the surface.

    Parameters
    ----------
    surface : TSpline
    tol : float or None, keyword-only
        ``None``: exact (every removal exact up to round-off). A number ``> 0``: the
        guaranteed deviation of the result from the input stays within ``tol`` (model
        units); exact simplification runs first, then the fewest points of the
        approximate paths (fit, coarsening, removals) are taken (:func:`_simplify_within`,
        docs/simplification.md, "With a tolerance").
    strategy : {"worklist", "sweep"}, keyword-only
        See the module docstring.
    progress : callable, keyword-only
        Called with a :class:`Progress` after every removal check (and after every
        round of the fit, with ``round`` ``"fit k"``, and every coarsening step, with
        ``round`` ``"coarsen"``).
    keep_analysis_suitable : bool, keyword-only
        Coarsening for analysis: on an analysis-suitable input take only removals whose
        result is analysis-suitable (a candidate that breaks it is skipped and the next
        one tried), so every intermediate and the final mesh are AS. A non-AS input
        raises ``RemovalError``.

    Returns
    -------
    Simplification
    """
    tol_v = check_tolerance(tol)
    if strategy not in STRATEGIES:
        raise RemovalError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
    keep_as = check_as_input(surface, keep_analysis_suitable)
    if tol_v:  # tolerance mode: exact first, then approximately (_simplify_within)
        return _simplify_within(surface, tol_v, strategy, progress, keep_as)
    state = _State(surface, tol_v, progress, keep_as)
    with single_blas_thread():  # many small fits: threads only cost (tsplines.threads)
        if strategy == "sweep":
            state.sweeps()
        else:
            state.worklist()
    final = state.surface
    final = trusted_surface(final.tmesh.without_empty_lines(), final.control_points, final.weights)
    params = sample_params(surface, 4000, seed=0)
    dev = float(np.linalg.norm(surface.evaluate(params) - final.evaluate(params), axis=1).max())
    return Simplification(final, tuple(state.removed), tuple(state.added), tuple(state.rounds),
                          state.total_bound(surface), dev, strategy)


class _State:
    def __init__(self, surface: TSpline, tol: float | None, progress, keep_as: bool = False):
        self.surface = surface
        self.keep_as = keep_as
        self.tol = tol
        self.progress = progress
        self.bound = 0.0
        self.numerator = self.weight = 0.0  # exact removals' round-off, see bound_parts
        self.removed: list[Anchor] = []
        self.added: list[Anchor] = []
        self.rounds: list[Round] = []
        self._checked = 0
        self._round = ""
        self._skeleton_tried = None
        self._before: TSpline | None = None  # the surface before the last group removal
        self._last: Removal | None = None  # and that removal

    def total_bound(self, surface: TSpline) -> float:
        """The accumulated bound; the exact removals' round-off part is divided by a lower
        bound of every intermediate denominator: the input's less what they moved."""
        if not self.numerator:
            return self.bound
        floor = surface.min_denominator() - self.weight
        return self.bound + (self.numerator / floor if floor > 0 else math.inf)

    def _accept(self, res: Removal) -> bool:
        return _accept(res) and (not self.keep_as or res.surface.tmesh.is_analysis_suitable())

    def _tol_left(self):
        return None if self.tol is None else max(self.tol - self.bound, 0.0)

    def _report(self, queued: int) -> None:
        if self.progress is not None:
            self.progress(Progress(self._round, self._checked, len(self.removed), queued,
                                   len(self.surface)))

    def _take(self, res: Removal) -> None:
        self.surface = res.surface
        parts = bound_parts(res)
        if self.tol is None and parts is not None:
            # exact: the round-off bounds are summed against the input's denominator
            self.numerator += parts[0]
            self.weight += parts[1]
        else:
            self.bound += res.deviation_bound
        self.removed.extend(res.removed)
        self.added.extend(res.added)

    def _try_one(self, r) -> Removal | None:
        if self.surface.tmesh.anchor_position(*r) is None:
            return None
        self._checked += 1
        # single removals without the cascade of remove(): simplify's own groups take
        # the pieces away (the cascade there would also remove original points that
        # are redundant only together, a change of simplify's results left to decide)
        res = remove_one(self.surface, r, self._tol_left(), compact=False,
                          keep_as=self.keep_as, cascade=False)
        return res if self._accept(res) else None

    def sweeps(self) -> None:
        k = 0
        while True:
            k += 1
            self._round = f"sweep {k}"
            t0, c0, r0, a0 = time.perf_counter(), self._checked, len(self.removed), len(self.added)
            points = _removable_points(self.surface.tmesh)
            for idx, r in enumerate(points):
                res = self._try_one(r)
                if res is not None:
                    self._take(res)
                self._report(len(points) - idx - 1)
            self.rounds.append(Round(self._round, self._checked - c0, len(self.removed) - r0,
                                     len(self.added) - a0, time.perf_counter() - t0))
            if len(self.removed) == r0:
                return

    def _whole_lines(self) -> None:
        """Try each complete interior index line as one group (B-spline knot removal);
        one check per line instead of one per point on it."""
        for axis in (0, 1):
            k = 4
            while True:
                mesh = self.surface.tmesh
                last = mesh.M if axis == 0 else mesh.N
                if k > last - 4:
                    break
                segs = mesh.vertical if axis == 0 else mesh.horizontal
                other = mesh.N if axis == 0 else mesh.M
                on = segs[segs[:, 0] == k]
                if len(on) == 1 and on[0, 1] == 0 and on[0, 2] == other:
                    self._checked += 1
                    # exact on a tensor grid: B-spline knot removal, the same removal as
                    # the fixed point's on the line's edges (knot_lines.remove_grid_line)
                    res = remove_grid_line(self.surface, axis, k) if self.tol is None \
                        else None
                    if res is None:
                        # the column (axis 0) is a vertical line: remove_units works on columns
                        res = remove_units(self.surface, 1 - axis, k, 0, other,
                                            self._tol_left(), compact=False)
                    self._report(0)
                    if self._accept(res):
                        self._take(res)
                k += 1

    def _group(self, r, tried: set) -> bool:
        """Try the segment groups through ``r`` (shortest first), each with the edges it
        leaves dangling retracted; take the first acceptable one."""
        completion = PROJECT_MAX if self.tol is None else 0
        for axis, line, a, b in segment_removals(self.surface, r, reach=2):
            for ws, base_ws, gone, name in repaired_unit_edits(self.surface, axis, line, a, b):
                key = edit_key(ws)
                if key in tried:
                    continue
                tried.add(key)
                self._checked += 1
                res = remove_edit(self.surface, ws, base_ws, gone, name, self._tol_left(),
                                   compact=False, completion=completion)
                if self._accept(res):
                    self._before = self.surface
                    self._last = res
                    self._take(res)
                    return True
        return False

    def _skeleton(self, queue, queued) -> bool:
        """Try removing every anchor off the complete lines at once; refill the queue."""
        mesh = self.surface.tmesh
        if mesh is self._skeleton_tried:
            return False  # already tried on this very mesh
        self._skeleton_tried = mesh
        if grid_lines(mesh) is not None:
            return False  # a tensor grid already (up to empty index lines)
        self._checked += 1
        # beyond _SKELETON_FIT unknowns only the paper's fixed point decides
        res = remove_partial_lines(self.surface, self._tol_left(), compact=False,
                                    completion=_SKELETON_FIT if self.tol is None else 0)
        if self._accept(res):
            self._take(res)
        elif not self._levels():
            return False
        self._skeleton_tried = self.surface.tmesh
        for p in _removable_points(self.surface.tmesh):
            if p not in queued:
                queue.append(p)
                queued.add(p)
        return True

    def _levels(self) -> bool:
        """The finer skeleton levels (:func:`~tsplines.removal_steps.partial_line_levels`),
        coarsest first; after a success, again on the new mesh. True if any was taken."""
        took = False
        while True:
            for lines in partial_line_levels(self.surface.tmesh)[1:]:
                self._checked += 1
                res = remove_lines(self.surface, lines, self._tol_left(), compact=False,
                                    completion=_SKELETON_FIT)
                self._report(0)
                if self._accept(res):
                    self._take(res)
                    took = True
                    break
            else:
                return took

    def worklist(self) -> None:
        points = _removable_points(self.surface.tmesh)
        queue = _TeeFirst(lambda: self.surface.tmesh, points)
        queued = set(points)
        failed: list[tuple[int, int]] = []
        # the coarsest candidate first: single removals could cut an original line short
        # and close this shortcut
        self._round = "skeleton"
        t0, c0, r0, a0 = time.perf_counter(), self._checked, len(self.removed), len(self.added)
        self._skeleton(queue, queued)
        self.rounds.append(Round(self._round, self._checked - c0, len(self.removed) - r0,
                                 len(self.added) - a0, time.perf_counter() - t0))
        self._round = "lines"
        t0, c0, r0, a0 = time.perf_counter(), self._checked, len(self.removed), len(self.added)
        self._whole_lines()
        self.rounds.append(Round(self._round, self._checked - c0, len(self.removed) - r0,
                                 len(self.added) - a0, time.perf_counter() - t0))
        phase = 0
        while True:
            phase += 1
            self._round = f"worklist {phase}"
            t0, c0, r0, a0 = time.perf_counter(), self._checked, len(self.removed), len(self.added)
            while queue:
                r = queue.popleft()
                queued.discard(r)
                old = self.surface
                res = self._try_one(r)
                if res is None:
                    if self.surface.tmesh.anchor_position(*r) is not None:
                        failed.append(r)
                else:
                    self._take(res)
                    for p in _neighbours(self.surface, res, old):
                        if p not in queued and not _is_corner(self.surface.tmesh, p):
                            queue.append(p)
                            queued.add(p)
                self._report(len(queue))
            self.rounds.append(Round(self._round, self._checked - c0, len(self.removed) - r0,
                                     len(self.added) - a0, time.perf_counter() - t0))
            # group phase
            self._round = f"groups {phase}"
            t0, c0, r0, a0 = time.perf_counter(), self._checked, len(self.removed), len(self.added)
            if failed and self._skeleton(queue, queued):
                failed = []
            tried: set = set()
            for r in sorted(set(failed)):
                mesh = self.surface.tmesh
                if mesh.anchor_position(*r) is None or _is_corner(mesh, r):
                    continue
                if not _near_t_junction(self.surface.tmesh, r):
                    continue  # on complete lines only: single removals already decided
                if self._group(r, tried):
                    tried = set()
                    for p in _neighbours(self.surface, self._last, self._before):
                        if p not in queued and not _is_corner(self.surface.tmesh, p):
                            queue.append(p)
                            queued.add(p)
                self._report(len(queue))
            failed = []
            self.rounds.append(Round(self._round, self._checked - c0, len(self.removed) - r0,
                                     len(self.added) - a0, time.perf_counter() - t0))
            if not queue:
                return


class _TeeFirst:
    """The worklist's queue: first in, first out, but the anchors that were T-junctions
    when they were queued come first. A T-junction ends a line piece that an insertion
    may have brought, while the removal at a crossing cuts a line, possibly the
    original's next to the inserted one, which can leave the inserted pieces removable
    no more (and the result a different T-spline with more points)."""

    def __init__(self, mesh_of, points=()):
        self._mesh_of = mesh_of
        self._tees: deque = deque()
        self._rest: deque = deque()
        for p in points:
            self.append(p)

    def append(self, p) -> None:
        tee = POPCOUNT[self._mesh_of().edge_flags(*p)] == 3
        (self._tees if tee else self._rest).append(p)

    def popleft(self):
        return self._tees.popleft() if self._tees else self._rest.popleft()

    def __len__(self) -> int:
        return len(self._tees) + len(self._rest)


def _is_corner(mesh, p) -> bool:
    i, j = p
    return (i in (2, 3, mesh.M - 3, mesh.M - 2)) and (j in (2, 3, mesh.N - 3, mesh.N - 2))


def _near_t_junction(mesh, r) -> bool:
    """``r`` is a T-junction or a vertex of a partial index line (groups can help there)."""
    ws = Workspace(mesh)
    i, j = r
    if bin(ws.flags(i, j)).count("1") == 3:
        return True
    full_row = any(a == 0 and b == mesh.M for a, b in ws.row(j))
    full_col = any(a == 0 and b == mesh.N for a, b in ws.col(i))
    return not (full_row and full_col)


# ------------------------------------------------------------------ tolerance mode
# a residue of a tensor grid's knot-removal test below this share of its points' spread
# may be zero by the exactness rule (which accepts at most ~1e-12 of it: tsplines.exactness)
_TENSOR_SCREEN = 1e-8
# coarsening from the exact result (tsplines.coarsening) is tried up to this many control
# points: it evaluates every candidate by a local fit (3-10 ms each) and, alone, is ahead
# of the fit on small grids but far behind (and slow) on 30 x 30 ones
# (bench_approx.py --methods "tsplines coarsen" "tsplines fit"; docs/simplification.md)
COARSEN_MAX = 256
# the pass after the fit needs room: skipped when the fit's bound is within this share
# of the tolerance left (peaks 60 x 60 at 1e-3: the fit's bound is 0.988 tol, the pass
# spent minutes on candidates none of which fits), and it stops after this many candidate
# evaluations per control point
_POST_SLACK = 0.05
_POST_EVALUATIONS = 40
# and it also starts from a fit to this share of the tolerance (peaks 30 x 30 at 1e-3:
# 320 points against the fit's 424, whose bound leaves no room; docs/performance.md).
# Both starts only up to SHARE_MAX points: the pass costs 3-10 ms per evaluation, 40 per
# point (terrain 60 x 60 at 1e-2: 413 s for 3372 -> 2967 points), so not on 100 x 100 grids
FIT_SHARE = 0.85
SHARE_MAX = 4000
# the removal worklist with per-removal budgets runs beside the other paths up to this many
# points (it decides one anchor at a time, milliseconds each even when nothing can go)
REMOVAL_MAX = 100


def _knot_removal_functional(knots: np.ndarray, i: int) -> np.ndarray:
    """The 5 coefficients ``lam`` (max |lam| = 1) with: a spline on ``knots`` (a clamped
    cubic index-space knot vector, anchor ``k`` on the window ``knots[k-2:k+3]``) lies in
    the space without knot index ``i`` exactly when ``sum_k lam_k P_(i-2+k) = 0``. The
    coarse functions are written in the fine ones by collocation; ``lam`` spans the left
    null space of that 5 x 4 matrix."""
    from .bspline import cubic_basis
    fine = np.array([knots[k - 2:k + 3] for k in range(i - 2, i + 3)])
    coarse_v = np.delete(knots, i)
    coarse = np.array([coarse_v[c - 2:c + 3] for c in range(i - 2, i + 2)])
    edges = np.unique(knots[i - 4:i + 5])
    frac = np.array([0.11, 0.29, 0.5, 0.71, 0.89])
    x = (edges[:-1, None] + np.diff(edges)[:, None] * frac[None, :]).ravel()
    F = np.column_stack([cubic_basis(np.repeat(q[None], len(x), axis=0), x) for q in fine])
    C = np.column_stack([cubic_basis(np.repeat(q[None], len(x), axis=0), x) for q in coarse])
    A = np.linalg.lstsq(F, C, rcond=None)[0]
    lam = np.linalg.svd(A)[0][:, -1]
    return lam / np.abs(lam).max()


def tensor_removal_candidates(surface: TSpline) -> np.ndarray | None:
    """Screen of the exact single removals of a tensor-product surface.

    ``None`` unless every index line of the mesh is complete. Otherwise a boolean array
    (n_s, n_t) over the anchors (``surface.control_points`` order): ``True`` where a
    single removal could be exact. On a tensor grid the removal of anchor ``(i, j)`` that
    takes column ``i``'s edges through it away changes only the functions of row ``j``,
    which lose knot ``S[i]``: the new space is the old one with row ``j``'s s-spline
    restricted to the knots without ``S[i]``, so the removal is exact only when the 1D
    knot-removal residue of row ``j``'s control points at ``i`` is zero (likewise the row's
    edges and column ``i``'s residue at ``j``; a boundary removal takes the strip's two
    anchors, one of whose residues must vanish; a whole line needs all its residues to
    vanish). An anchor whose two residues both exceed ``_TENSOR_SCREEN`` of their points'
    spread (10^4 times what the exactness rule accepts) is not removable exactly, so when
    no flagged anchor is removable (:func:`_exact_phase` asks the removal itself about
    each), exact simplification (either strategy) removes nothing: no single removal, no
    line (its anchors' residues all vanish), and on a tensor grid no group (groups start
    at T-junctions and partial lines; ``docs/theory.md`` section 13.6).
    ``tests/test_coarsening.py`` checks this against ``simplify``.
    """
    mesh = surface.tmesh
    m, n = mesh.M, mesh.N
    h, v = mesh.horizontal, mesh.vertical
    if len(h) != n + 1 or len(v) != m + 1 or (h[:, 1] != 0).any() or (h[:, 2] != m).any() \
            or (v[:, 1] != 0).any() or (v[:, 2] != n).any():
        return None
    ns, nt = m - 3, n - 3
    hom = surface.homogeneous_control_points.reshape(ns, nt, -1)
    out = np.zeros((ns, nt), dtype=bool)
    for axis, knots, count in ((0, mesh.s_knots, m), (1, mesh.t_knots, n)):
        kf = np.array([float(k) for k in knots])
        net = hom if axis == 0 else hom.transpose(1, 0, 2)
        flag = out if axis == 0 else out.T
        for i in range(4, count - 3):
            lam = _knot_removal_functional(kf, i)
            pts = net[i - 4:i + 1]  # anchors i-2..i+2 of this direction, every other line
            w = pts[..., -1]
            x = pts[..., :-1] / w[..., None]
            c = x.mean(axis=0)
            g = w[..., None] * (x - c)
            centred = np.einsum("k,kjd->jd", lam, g)
            weight = np.einsum("k,kj->j", lam, w)
            spread = np.sqrt((g * g).sum(axis=2)).max(axis=0)
            res = 1e3 * np.einsum("k,kjd->jd", np.abs(lam), w[..., None] * np.spacing(np.abs(x)))
            small = np.all(np.abs(centred) <= _TENSOR_SCREEN * spread[:, None] + res, axis=1) \
                & (np.abs(weight) <= _TENSOR_SCREEN * np.einsum("k,kj->j", np.abs(lam), w))
            flag[i - 2] |= small
    return out


def _exact_phase(surface: TSpline, strategy: str, progress, keep_as: bool) -> Simplification:
    """Exact simplification, or its proven shortcut on a tensor grid where
    :func:`tensor_removal_candidates` flags no anchor (nothing is exactly removable)."""
    from .removal import is_removable
    t0 = time.perf_counter()
    mask = tensor_removal_candidates(surface)
    if mask is not None:
        mesh = surface.tmesh
        flagged = [(int(i) + 2, int(j) + 2) for i, j in np.argwhere(mask)]
        flagged = [r for r in flagged if not _is_corner(mesh, r)]
        # the flagged ones are decided by the removal itself (a handful on smooth data)
        if not any(is_removable(surface, r) for r in flagged):
            rounds = (Round("exact: tensor screen", int(mask.size) + len(flagged), 0, 0,
                            time.perf_counter() - t0),)
            return Simplification(surface, (), (), rounds, 0.0, 0.0, strategy, "exact")
    return simplify(surface, strategy=strategy, progress=progress,
                    keep_analysis_suitable=keep_as)


def _simplify_within(surface: TSpline, tol: float, strategy: str, progress,
                     keep_as: bool = False) -> Simplification:
    """``simplify(surface, tol=tol)`` for ``tol > 0`` (docs/simplification.md, "With a
    tolerance").

    1. Exact simplification, so that nothing exact mode removes is kept; on a tensor
       grid whose screen (:func:`tensor_removal_candidates`) shows nothing exactly
       removable, skipped (the argument: ``docs/theory.md`` section 13.6).
    2. Polynomial input: the top-down fit (:func:`tsplines.fit`) of the exact result, in
       the exact result's index space, within what is left of ``tol``; it counts only
       when none of the anchors that exact mode removed comes back (always so when the
       exact result is a tensor grid: every mesh in its index space is a sub-mesh, whose
       vertices are vertices of the grid).
    3. Polynomial input: bottom-up coarsening (:func:`tsplines.coarsening.coarsen`:
       priority-queue removal with local re-fitting) from the fit's result and, up to
       :data:`SHARE_MAX` points, from a fit to :data:`FIT_SHARE` of the tolerance left
       (both ``"fit+coarsen"``), and, up to :data:`COARSEN_MAX` points, from the exact
       result (``"coarsen"``); it only takes edges away.
    4. Rational input, nothing better found, or at most :data:`REMOVAL_MAX` points: the
       removal worklist from the exact result with the budget left (per-removal bounds).
    5. The fewest points win. ``deviation_bound`` is the guaranteed deviation of the
       result from the input (:func:`tsplines.deviation_bound`, or the exact result's
       bound plus the path's own when smaller), not a sum of per-step bounds; ``<= tol``.

    The result's ``removed`` and ``added`` are the exact run's, followed by what the
    approximate path took away from the exact result and added to it (as anchors of the
    input's index space); its rounds are the exact run's plus one round for that path.
    """
    from .testing import max_deviation

    exact = _exact_phase(surface, strategy, progress, keep_as)
    best = _Best(surface, exact, tol, keep_as)
    if best.exact_bound < tol and best.polynomial:
        f = _fit_path(best, progress)
        _coarsen_paths(best, f, progress)
    if best.exact_bound < tol and (best.path == "exact" or len(exact.surface) <= REMOVAL_MAX):
        _removal_path(best, progress)
    removed, added, rounds = list(exact.removed), list(exact.added), list(exact.rounds)
    if best.path != "exact":
        gone, new = _continued(surface, exact, best.surface)
        removed += gone
        added += new
        rounds.append(Round(best.path, best.extra[0], len(gone), len(new), best.extra[1]))
    measured, _ = max_deviation(surface, best.surface)
    return Simplification(best.surface, tuple(removed), tuple(added), tuple(rounds),
                          float(best.bound), float(measured), strategy, best.path)


class _Best:
    """The tolerance paths' best result so far: the fewest points within ``tol``."""

    def __init__(self, surface: TSpline, exact: Simplification, tol: float, keep_as: bool):
        from .deviation import deviation_bound

        self.input, self.exact, self.tol, self.keep_as = surface, exact, tol, keep_as
        self.surface, self.path = exact.surface, "exact"
        self.bound = self.exact_bound = deviation_bound(surface, exact.surface).bound
        self.extra: tuple = ()
        self.polynomial = bool(np.abs(exact.surface.weights - 1).max() <= 1e-12)
        # the anchors exact mode removed: no path may bring one back
        self.lost = {a.knots for a in exact.removed} - {a.knots for a in exact.surface.anchors}

    def offer(self, result: TSpline, path: str, own_bound: float, extra: tuple, *,
              base_bound: float | None = None, check_lost: bool = False) -> bool:
        """Take ``result`` when it has fewer points and its guaranteed bound against the
        input (the smaller of ``base_bound + own_bound`` and the deviation bound) is within
        ``tol``."""
        from .deviation import deviation_bound

        if len(result) >= len(self.surface):
            return False
        base = self.exact_bound if base_bound is None else base_bound
        bound = min(base + own_bound, deviation_bound(self.input, result).bound)
        if bound > self.tol or (check_lost and self.lost & {a.knots for a in result.anchors}):
            return False
        if self.keep_as and not result.tmesh.is_analysis_suitable():
            return False
        self.surface, self.path, self.bound, self.extra = result, path, bound, extra
        return True


def _fit_path(best: _Best, progress):
    """Path "fit": the top-down fit of the exact result within what is left of ``tol``
    (it counts only when none of the anchors exact mode removed comes back). Returns the
    fit (or ``None``) for the coarsening paths."""
    from .errors import FitError
    from .fitting import fit

    t1 = time.perf_counter()
    try:
        f = fit(best.exact.surface, tol=best.tol - best.bound,
                progress=_fit_report(progress, len(best.input)), measure=False)
    except FitError:  # not a polynomial spline (the blending functions' sum is not 1)
        return None
    best.offer(f.surface, "fit", f.bound, (len(f.rounds), time.perf_counter() - t1),
               base_bound=best.bound, check_lost=True)
    return f


def _fit_report(progress, n_input: int):
    def report(r):
        if progress is not None:
            progress(Progress(f"fit {r.round}", r.round, n_input - r.control_points, 0,
                              r.control_points))
    return report


def _coarsen_paths(best: _Best, f, progress) -> None:
    """Paths "fit+coarsen" and "coarsen": priority-queue removal with local re-fitting
    (:mod:`tsplines.coarsening`) from the fit's result (it drops what the fit's bisection
    and closure put in needlessly), from a fit to :data:`FIT_SHARE` of the tolerance left
    and, on small surfaces, from the exact result. It only takes edges away, so nothing
    exact mode removed comes back."""
    from .coarsening import coarsen
    from .errors import FitError
    from .fitting import fit

    def report_c(r):
        if progress is not None:
            progress(Progress("coarsen", r.evaluations, len(best.input) - r.control_points,
                              0, r.control_points))
    exact = best.exact.surface
    fit_tol = best.tol - best.exact_bound
    starts = []  # (path, start surface, its size, the figures of what made it)
    if best.path == "fit" and len(f.surface) <= SHARE_MAX and \
            f.bound < (1 - _POST_SLACK) * fit_tol:
        starts.append(("fit+coarsen", f.full_surface, len(f.surface), best.extra))
    if len(exact) <= SHARE_MAX:
        # the fit to a share of the tolerance leaves the pass room to work in
        t1 = time.perf_counter()
        try:
            f2 = fit(exact, tol=FIT_SHARE * fit_tol,
                     progress=_fit_report(progress, len(best.input)), measure=False)
        except FitError:
            f2 = None
        if f2 is not None and not best.lost & {a.knots for a in f2.surface.anchors}:
            starts.append(("fit+coarsen", f2.full_surface, len(f2.surface),
                           (len(f2.rounds), time.perf_counter() - t1)))
    if len(exact) <= COARSEN_MAX:
        starts.append(("coarsen", None, len(exact), (0, 0.0)))
    for name, start, size, before in starts:
        t1 = time.perf_counter()
        try:
            c = coarsen(exact, fit_tol, start=start, progress=report_c,
                        max_evaluations=_POST_EVALUATIONS * size)
        except FitError:  # not a polynomial spline (the blending functions' sum is not 1)
            continue
        best.offer(c.surface, name, c.bound,
                   (c.evaluations + before[0], time.perf_counter() - t1 + before[1]))


def _removal_path(best: _Best, progress) -> None:
    """Path "removal": the removal worklist from the exact result with per-removal budgets
    (rational surfaces; on small ones it can still beat the other paths)."""
    t1 = time.perf_counter()
    state = _State(best.exact.surface, best.tol - best.exact_bound, progress, best.keep_as)
    state._round = "removal"
    state.worklist()
    final = state.surface
    final = trusted_surface(final.tmesh.without_empty_lines(), final.control_points,
                            final.weights)
    best.offer(final, "removal", state.bound, (state._checked, time.perf_counter() - t1))


def _continued(surface: TSpline, exact: Simplification, final: TSpline):
    """Anchors of ``exact.surface`` that ``final`` lacks and anchors of ``final`` that
    ``exact.surface`` lacks, both as anchors of the input's index space (compared by knot
    values, with multiplicity: two anchors share values on a clamped boundary)."""
    # the exact result's anchors in the input's index space: input - removed + added
    pool: dict = {}
    left = Counter(exact.removed)
    for a in list(surface.anchors) + list(exact.added):
        if left[a]:
            left[a] -= 1
        else:
            pool.setdefault(a.knots, []).append(a)
    have = Counter(a.knots for a in final.anchors)
    gone = []
    for key, items in pool.items():
        surplus = len(items) - have[key]
        if surplus > 0:
            gone.extend(items[-surplus:])
    had = Counter({k: len(v) for k, v in pool.items()})
    new = []
    for a in final.anchors:
        if had[a.knots]:
            had[a.knots] -= 1
        else:
            new.append(_in_index_space(a, final.tmesh, surface.tmesh))
    return gone, new


def _in_index_space(a: Anchor, mesh, target) -> Anchor:
    """``a`` (an anchor of ``mesh``) in the index space of ``target``, whose knot vectors
    hold every knot value of ``mesh``: the same offset among equal values."""
    from bisect import bisect_left
    (i, j), (s, t) = a
    i2 = bisect_left(target.s_knots, s) + (i - bisect_left(mesh.s_knots, s))
    j2 = bisect_left(target.t_knots, t) + (j - bisect_left(mesh.t_knots, t))
    return Anchor((i2, j2), (s, t))
