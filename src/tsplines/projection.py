"""Local least-squares projection (ours): the exactness test for large group edits.

When an edit of the T-mesh takes several control points away at once, the paper's fixed
point may not show the removal exact although it is (the terms it cannot match are
only matched together). :func:`project_edit` decides such an edit directly: on the
edited mesh only the functions whose support meets an edited point differ from the old
ones; their control points are fitted to the old surface by least squares at 4 x 4
interior points of every cell where the surface can change, and the edit is accepted
when the fit is exact to round-off (16 points determine a bicubic piece, so the surface
is then kept everywhere). Small fits are dense (``numpy.linalg.lstsq``), large ones
sparse (normal equations with iterative refinement). A window screen (the same fit on the
cells next to an edited point) first rejects the fits that cannot be exact, most of those
a simplification tries, without changing any verdict (docs/theory.md section 13.10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InternalError
from .exactness import fit_allowance, fit_is_exact
from .surface import TSpline, trusted_surface
from .workspace import Workspace

_TAU4 = np.array([1.0, 3.0, 5.0, 7.0]) / 8.0
# from this many unknowns on, _project builds its matrices sparsely and solves the normal
# equations (measured: both take the same time at 40-50 unknowns, dense lstsq is faster
# below, sparse is 2x faster at 60 and 20x at 370)
_SPARSE_FROM = 40
_LEBESGUE = 36.0  # of tensor interpolation at (1, 3, 5, 7) / 8 on a cell
_FIT_EXACT = 1e-13  # of the local spread: the surface is then kept to < 1e-12
_REFINE_STEPS = 10  # at most, in _lstsq_sparse (it stops when the residual stalls)


def _values(S, T, si, ti, su, tv) -> np.ndarray:
    """Blending function values on the tensor grid ``su x tv`` (s-major), shape
    (len(su) * len(tv), n_functions); separable, so only 1D evaluations are made."""
    from .bspline import cubic_basis
    n_f = len(si)
    if not n_f:
        return np.zeros((len(su) * len(tv), 0))
    ns = cubic_basis(np.repeat(S[si], len(su), axis=0), np.tile(su, n_f)).reshape(n_f, len(su))
    nt = cubic_basis(np.repeat(T[ti], len(tv), axis=0), np.tile(tv, n_f)).reshape(n_f, len(tv))
    return (ns.T[:, None, :] * nt.T[None, :, :]).reshape(len(su) * len(tv), n_f)


def _values_many(S, T, groups, su, tv) -> list[np.ndarray]:
    """:func:`_values` of several groups of functions ``[(si, ti)]`` at once: each
    distinct knot quintuple is evaluated once per direction (functions share them
    along their lines), and the entries are the same floats as :func:`_values`'s."""
    from .bspline import cubic_basis
    sizes = [len(si) for si, _ in groups]
    if not sum(sizes):
        return [np.zeros((len(su) * len(tv), 0)) for _ in groups]
    si = np.concatenate([np.asarray(g[0]).reshape(-1, 5) for g in groups])
    ti = np.concatenate([np.asarray(g[1]).reshape(-1, 5) for g in groups])
    us, inv_s = np.unique(si, axis=0, return_inverse=True)
    ut, inv_t = np.unique(ti, axis=0, return_inverse=True)
    inv_s, inv_t = inv_s.reshape(-1), inv_t.reshape(-1)
    ns = cubic_basis(np.repeat(S[us], len(su), axis=0), np.tile(su, len(us))).reshape(len(us), -1)
    nt = cubic_basis(np.repeat(T[ut], len(tv), axis=0), np.tile(tv, len(ut))).reshape(len(ut), -1)
    out, start = [], 0
    for n_f in sizes:
        a, b = ns[inv_s[start:start + n_f]], nt[inv_t[start:start + n_f]]
        out.append((a.T[:, None, :] * b.T[None, :, :]).reshape(len(su) * len(tv), n_f))
        start += n_f
    return out


def _support_values(K, idx, x):
    """1D values of the functions with knot indices ``idx`` at the samples of the sorted
    ``x`` that lie inside their supports (no sample is a knot).

    Returns
    -------
    values, positions : ndarray, shape (sum(counts),)
        Function by function, in increasing ``x``; ``positions`` index ``x``.
    counts, starts : ndarray, shape (n_functions,)
        Entries per function and the offset of each function's first entry.
    """
    from .bspline import cubic_basis
    k = K[idx]
    lo = np.searchsorted(x, k[:, 0])
    counts = np.searchsorted(x, k[:, 4]) - lo
    starts = np.cumsum(counts) - counts
    pos = np.arange(int(counts.sum())) + np.repeat(lo - starts, counts)
    return cubic_basis(np.repeat(k, counts, axis=0), x[pos]), pos, counts, starts


def _values_sparse(S, T, si, ti, su, tv):
    """:func:`_values` as a ``scipy.sparse.csc_array``: only the samples inside each
    function's support are evaluated (a support spans few cells of the grid)."""
    import scipy.sparse as sp
    n_f, n_t = len(si), len(tv)
    shape = (len(su) * n_t, n_f)
    if not n_f:
        return sp.csc_array(shape)
    vs, ps, cs, _ = _support_values(S, si, su)
    vt, pt, ct, ot = _support_values(T, ti, tv)
    # one entry per (s sample, t sample) pair of a function: each s entry is repeated
    # once per t entry of its function; columns come out in order, rows sorted in each
    f_s = np.repeat(np.arange(n_f), cs)
    rep = ct[f_s]
    ia = np.repeat(np.arange(len(vs)), rep)
    ib = np.arange(int(rep.sum())) + np.repeat(ot[f_s] - (np.cumsum(rep) - rep), rep)
    indptr = np.concatenate(([0], np.cumsum(cs * ct)))
    return sp.csc_array((vs[ia] * vt[ib], ps[ia] * n_t + pt[ib], indptr), shape=shape)


def _lstsq_sparse(a, b: np.ndarray) -> np.ndarray:
    """Least-squares solution of ``a x = b`` for a sparse ``a`` (``b`` dense, 2D).

    The normal equations ``G x = a^T b`` with ``G = a^T a`` are factorised once by
    sparse LU, with the diagonal shifted by ``1e-12 max diag(G)`` so that the
    factorisation exists also when the functions are linearly dependent on the
    samples. Iterative refinement on the least-squares residual, ``x += (G + shift)^-1
    a^T (b - a x)`` (iterated Tikhonov), then removes both the shift and the
    ``cond(a)^2`` error of the normal equations: for a consistent system the residual
    reaches round-off in one or two steps. Refinement stops when the largest residual
    no longer halves.
    """
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu
    at = a.T.tocsr()
    g = (at @ a).tocsc()
    n = g.shape[0]
    shift = 1e-12 * float(g.diagonal().max(initial=0.0))
    lu = splu((g + sp.csc_array((np.full(n, shift), np.arange(n), np.arange(n + 1)),
                                shape=(n, n))).tocsc())
    x = lu.solve(at @ b)
    r = b - a @ x
    err = np.abs(r).max(initial=0.0)
    for _ in range(_REFINE_STEPS):
        step = x + lu.solve(at @ r)
        r_step = b - a @ step
        new_err = np.abs(r_step).max(initial=0.0)
        if new_err < err:
            x, r = step, r_step
        if not new_err < 0.5 * err:
            break  # at round-off (or stalled: then the fit is rejected anyway)
        err = new_err
    return x


# the window screen of project_edit (docs/theory.md section 13.10): the same fit on the
# cells within _WINDOW cells of an edited point (at most _WINDOWS points, then one wider
# window at the middle one); it rejects
# when the target's distance from the window's span is above _SCREEN_MARGIN times what an
# exact fit leaves there plus _SCREEN_SLACK of the target, and decides nothing when the
# window's columns are worse conditioned than 1 / _SCREEN_COND (rounding could then move
# that distance by more than the slack)
_WINDOW = 1
_WINDOWS = 3
_SCREEN_MARGIN = 1e3
_SCREEN_SLACK = 1e-6
_SCREEN_COND = 1e-6
# True: the screen decides first; False: the full fit only; "check": both, and an
# InternalError when the screen rejects a fit that is exact (for the tests)
WINDOW_SCREEN: bool | str = True


def _window_rejects(S, T, groups, rows_old, rows_fixed, su, tv, u, v, point,
                    allowance, width: int = 1) -> bool:
    """Whether the fit restricted to the cells around ``point`` shows that the whole fit
    cannot be exact (docs/theory.md section 13.10). ``groups``: the knot indices of the
    old, the fixed and the unknown functions of the fit; ``rows_old``, ``rows_fixed``: the
    centred homogeneous points of the first two; ``su``, ``tv``: the fit's samples (4
    per cell of the grids ``u``, ``v``); ``allowance``: what the fit accepts per column;
    ``width``: the window's cells on each side of the point."""
    i = int(np.searchsorted(u, S[point[0]]))
    j = int(np.searchsorted(v, T[point[1]]))
    c0, c1 = max(i - width, 0), min(i + width, len(u) - 1)
    d0, d1 = max(j - width, 0), min(j + width, len(v) - 1)
    if c1 <= c0 or d1 <= d0:
        return False
    lo_s, hi_s, lo_t, hi_t = u[c0], u[c1], v[d0], v[d1]
    near, keeps = [], []
    for si, ti in groups:  # the functions that are not zero on the window
        si, ti = np.asarray(si).reshape(-1, 5), np.asarray(ti).reshape(-1, 5)
        keep = (S[si[:, 0]] < hi_s) & (S[si[:, 4]] > lo_s) & \
            (T[ti[:, 0]] < hi_t) & (T[ti[:, 4]] > lo_t)
        near.append((si[keep], ti[keep]))
        keeps.append(keep)
    if not sum(len(si) for si, _ in near):
        return False  # every function there keeps its point: nothing to decide
    v_old, v_fixed, a_mat = _window_values(S, T, near, su[4 * c0:4 * c1], tv[4 * d0:4 * d1])
    target = v_old @ rows_old[keeps[0]] - v_fixed @ rows_fixed[keeps[1]]
    scale = np.sqrt((target * target).sum(axis=0))
    if a_mat.shape[1]:
        # unit columns (the same span), an orthonormal basis of it by Householder QR;
        # cond <= |R|_F |R^-1|_F bounds the conditioning
        a_mat = a_mat / np.sqrt((a_mat * a_mat).sum(axis=0))
        if a_mat.shape[1] > a_mat.shape[0]:
            return False  # more functions than samples: dependent
        q, r = np.linalg.qr(a_mat)
        if not np.all(np.abs(np.diag(r)) > 0):
            return False
        cond = np.linalg.norm(r) * np.linalg.norm(np.linalg.inv(r))
        if not cond * _SCREEN_COND < 1.0:
            return False  # nearly dependent columns: no decision
        target = target - q @ (q.T @ target)
    dist = np.sqrt((target * target).sum(axis=0))
    limit = _SCREEN_MARGIN * np.sqrt(len(target)) * allowance + _SCREEN_SLACK * scale
    return bool(np.any(dist > limit))


def _window_values(S, T, groups, su, tv) -> list[np.ndarray]:
    """:func:`_values` of a few groups of functions on a small grid, evaluated together
    (no search for shared quintuples: there are few functions)."""
    sizes = [len(si) for si, _ in groups]
    full = _values(S, T, np.concatenate([g[0] for g in groups]),
                   np.concatenate([g[1] for g in groups]), su, tv)
    return np.split(full, np.cumsum(sizes)[:-1], axis=1)


def _screen_windows(mod: np.ndarray) -> list:
    """The windows to try, ``(point, width)``: up to ``_WINDOWS`` edited points spread over
    ``mod`` (sorted), the middle one first, ``_WINDOW`` cells each side; then the middle
    point's wider window (``_WINDOW + 1``)."""
    n = len(mod)
    picks = [n // 2] + [k * n // (_WINDOWS + 1) for k in range(1, _WINDOWS + 1)
                        if k * n // (_WINDOWS + 1) != n // 2]
    out = [(mod[k], _WINDOW) for k in list(dict.fromkeys(picks))[:_WINDOWS]]
    return out + [(mod[n // 2], _WINDOW + 1)] if n else out


@dataclass(frozen=True)
class Projected:
    """An exact projection: the new surface, and the numerator and weight part of its
    round-off deviation bound on the index box ``box`` (as :func:`tsplines.removal.bound_parts`)."""

    surface: TSpline
    numerator: float
    weight: float
    box: tuple[int, int, int, int]


@dataclass
class _Plan:
    """What a fit needs from the edited mesh: the knot indices of its unknown functions
    and of the fixed functions that differ from their old twins (in the new mesh's
    order), the old positions of those twins, of the unchanged twins (left out of the
    target), of the old functions the edit touched, and how to get the new mesh."""

    usi: np.ndarray
    uti: np.ndarray
    fsi: np.ndarray
    fti: np.ndarray
    fixed_old: np.ndarray  # old positions of the differing fixed functions
    same_old: np.ndarray  # old positions of fixed functions equal to their old twins
    touched: np.ndarray
    box: tuple[int, int, int, int]
    unknown_new: np.ndarray | None  # new positions (the eager plan), else found later
    unknown_old: np.ndarray | None  # old positions (the lazy plan)
    edited: tuple | None  # (new_mesh, splice) when already built


def _box(usi, uti, osi, oti, touched) -> tuple[int, int, int, int]:
    # the surface can change only on the supports of the new functions that changed and
    # of the old functions that the edit touched
    return (int(min(usi[:, 0].min(), osi[touched, 0].min(initial=10**9))),
            int(max(usi[:, 4].max(), osi[touched, 4].max(initial=-1))),
            int(min(uti[:, 0].min(), oti[touched, 0].min(initial=10**9))),
            int(max(uti[:, 4].max(), oti[touched, 4].max(initial=-1))))


def _eager_plan(surface: TSpline, ws: Workspace, mod, max_unknowns: int) -> _Plan | None:
    """The plan from the edited mesh, built first (any edit; the reference)."""
    old_mesh = surface.tmesh
    new_mesh, splice = ws.edited()
    unknown = new_mesh.anchors_supporting(mod)
    if not len(unknown) or len(unknown) > max_unknowns:
        return None  # a large local fit costs more than it is likely to win
    nsi, nti = new_mesh.anchor_knot_indices
    osi, oti = old_mesh.anchor_knot_indices
    touched = old_mesh.anchors_supporting(mod)
    box = _box(nsi[unknown], nti[unknown], osi, oti, touched)
    # the unchanged functions of the new mesh keep their old control points; one with
    # its old anchor and knots cancels its old counterpart exactly, so both are left out
    # of the target (most of the box for a large edit)
    to_old = splice.origin()  # an anchor off the edit keeps its place: never -1 here
    fixed = np.setdiff1d(new_mesh.anchors_overlapping(box), unknown)
    twin = to_old[fixed]
    same = (osi[twin] == nsi[fixed]).all(axis=1) & (oti[twin] == nti[fixed]).all(axis=1)
    fixed = fixed[~same]
    return _Plan(nsi[unknown], nti[unknown], nsi[fixed], nti[fixed], to_old[fixed],
                 twin[same], touched, box, unknown, None, (new_mesh, splice))


def _removes_only(ws: Workspace, base: Workspace) -> bool:
    """Every edge of the edited lines of ``ws`` is an edge of ``base``."""
    for lines, get, get_base in ((ws.mod_rows, ws.row, base.row),
                                 (ws.mod_cols, ws.col, base.col)):
        for line in lines:
            before = get_base(line)
            for a, b in get(line):
                if not any(c <= a and b <= d for c, d in before):
                    return False
    return True


# the lazy set-up infers every touched anchor's knots on the workspace; from this many on
# (and a sixteenth of the mesh) building the edited mesh's tables is cheaper
_LAZY_MAX = 256
_MESH_MEMO: dict = {"mesh": None}  # the last old mesh's read-only workspace and float knots


def _mesh_memo(mesh) -> dict:
    """A workspace of ``mesh`` (only read here) and its knots as float arrays, kept for
    the last mesh (the candidates of one simplification step share it)."""
    if _MESH_MEMO["mesh"] is not mesh:
        _MESH_MEMO.clear()
        _MESH_MEMO.update(mesh=mesh, S=np.array([float(x) for x in mesh.s_knots]),
                          T=np.array([float(x) for x in mesh.t_knots]))
    return _MESH_MEMO


def _base_workspace(mesh) -> Workspace:
    memo = _mesh_memo(mesh)
    if "ws" not in memo:
        memo["ws"] = Workspace(mesh)
    return memo["ws"]


def _lazy_plan(surface: TSpline, ws: Workspace, mod, max_unknowns: int):
    """The plan without building the edited mesh (docs/theory.md section 13.8), for an
    edit that only removes edges and creates no anchor; ``False`` when it does not
    apply (then :func:`_eager_plan`), ``None`` when there is nothing to fit.

    Such an edit changes a function only if its old support holds a point the edit
    touched (a ray changes only where it meets a removed edge, within the support), so
    the functions outside ``touched`` are the old ones, and the new mesh's anchors are
    the old ones that stay vertices, in the same order. Also ``False`` for an edit that
    touches more than ``_LAZY_MAX`` anchors and a sixteenth of the mesh (then building
    the edited mesh costs less than inferring them one by one)."""
    old_mesh = surface.tmesh
    touched = old_mesh.anchors_supporting(mod)
    if len(touched) > max(_LAZY_MAX, len(old_mesh.anchor_indices) // 16):
        return False  # a large edit: one inference per touched anchor costs more
    base = _base_workspace(old_mesh)
    if not _removes_only(ws, base):
        return False
    # (a valid removal edit creates none: a point off the vertices has no edge or two
    # opposite ones, and losing edges leaves it so or dangling)
    if any(ws.is_anchor(i, j) and not base.is_anchor(i, j) for i, j in ws.modified_points):
        return False
    osi, oti = old_mesh.anchor_knot_indices
    points = old_mesh.anchor_indices
    new_knots = {}
    for pos in touched.tolist():
        i, j = points[pos].tolist()
        if ws.is_anchor(i, j):
            new_knots[pos] = ws.infer(i, j)
    kept = np.array(sorted(new_knots), dtype=np.int64)
    ksi = np.array([new_knots[p][0] for p in kept.tolist()], dtype=np.int64).reshape(-1, 5)
    kti = np.array([new_knots[p][1] for p in kept.tolist()], dtype=np.int64).reshape(-1, 5)
    mi, mj = mod[:, 0], mod[:, 1]
    holds = ((ksi[:, :1] <= mi) & (mi <= ksi[:, 4:]) &
             (kti[:, :1] <= mj) & (mj <= kti[:, 4:])).any(axis=1)
    unknown = kept[holds]
    if not len(unknown) or len(unknown) > max_unknowns:
        return None
    usi, uti = ksi[holds], kti[holds]
    box = _box(usi, uti, osi, oti, touched)
    # the new functions overlapping the box: the unchanged old ones there, and the
    # touched ones whose new support meets it
    i0, i1, j0, j1 = box
    meets = ((ksi[:, 0] <= i1) & (ksi[:, 4] >= i0) & (kti[:, 0] <= j1) & (kti[:, 4] >= j0))
    other = np.setdiff1d(old_mesh.anchors_overlapping(box), touched)
    moved = kept[meets & ~holds]
    differs = ((ksi[meets & ~holds] != osi[moved]).any(axis=1) |
               (kti[meets & ~holds] != oti[moved]).any(axis=1))
    fixed_old = moved[differs]
    same_old = np.union1d(other, moved[~differs])
    rows = np.searchsorted(kept, fixed_old)
    return _Plan(usi, uti, ksi[rows], kti[rows], fixed_old, same_old, touched, box, None,
                 unknown, None)


def project_edit(surface: TSpline, ws: Workspace, *, max_unknowns: int, compact: bool,
                 sparse: bool | None = None, lazy: bool = True) -> Projected | None:
    """The surface on the mesh edited in ``ws`` with the changed control points fitted to
    ``surface`` (a :class:`Projected`), or ``None`` when the fit is not exact (or has more than
    ``max_unknowns`` unknowns, or a non-positive weight).

    The fit runs about the centroid of the old control points involved; it is exact when
    its error is at round-off level, 1e-13 of their spread plus the float resolution of
    the coordinates (:func:`tsplines.exactness.fit_is_exact`); the deviation bound it
    reports is 36 times the fitted residual over the old denominator's floor
    (docs/theory.md section 11.6). ``compact`` drops the
    index lines the edit left empty. ``sparse`` picks the linear algebra: ``None`` by
    size (sparse from ``_SPARSE_FROM`` unknowns on), ``True`` sparse matrices and
    :func:`_lstsq_sparse`, ``False`` dense matrices and ``numpy.linalg.lstsq``; the
    acceptance test is the same. ``lazy`` (an edit that only removes edges): the fit
    is set up from the old mesh's tables and the workspace's inference, and the
    edited mesh is built only for an exact fit (docs/theory.md section 13.8); the same
    matrices, so the same result, as with ``lazy=False``. With :data:`WINDOW_SCREEN`
    the fit on a window of cells around an edited point decides first when it shows that
    the fit cannot be exact (docs/theory.md section 13.10; never an exact one).
    """
    old_mesh = surface.tmesh
    mod = np.array(sorted(ws.modified_points), dtype=np.int64).reshape(-1, 2)
    plan = _lazy_plan(surface, ws, mod, max_unknowns) if lazy else False
    if plan is False:
        plan = _eager_plan(surface, ws, mod, max_unknowns)
    if plan is None:
        return None
    n_unknown = len(plan.usi)
    if sparse is None:
        sparse = n_unknown >= _SPARSE_FROM
    osi, oti = old_mesh.anchor_knot_indices
    box = plan.box
    memo = _mesh_memo(old_mesh)
    S, T = memo["S"], memo["T"]
    u = np.unique(S[box[0]:box[1] + 1])
    v = np.unique(T[box[2]:box[3] + 1])
    su = (u[:-1, None] + np.diff(u)[:, None] * _TAU4[None, :]).ravel()
    tv = (v[:-1, None] + np.diff(v)[:, None] * _TAU4[None, :]).ravel()
    h_old = surface.homogeneous_control_points
    old_near = old_mesh.anchors_overlapping(box)
    # the fit runs about a local centre, so that its exactness test does not depend on
    # where the model sits (tsplines.exactness)
    h_near = h_old[old_near]
    centre = (h_near[:, :-1] / h_near[:, -1:]).mean(axis=0)

    def centred(idx):
        rows = np.array(h_old[idx])
        rows[:, :-1] -= rows[:, -1:] * centre
        return rows

    old_fit = np.setdiff1d(old_near, plan.same_old)
    groups = [(osi[old_fit], oti[old_fit]), (plan.fsi, plan.fti), (plan.usi, plan.uti)]
    screened = False
    if WINDOW_SCREEN:  # a cheap window first: most fits of a simplification are not exact
        rows_old, rows_fixed = centred(old_fit), centred(plan.fixed_old)
        allowance = fit_allowance(h_near, centre, rel=_FIT_EXACT)
        screened = any(_window_rejects(S, T, groups, rows_old, rows_fixed, su, tv, u, v, p,
                                       allowance, width) for p, width in _screen_windows(mod))
        if screened and WINDOW_SCREEN != "check":
            return None
    if sparse:
        v_old, v_fixed, a_mat = (_values_sparse(S, T, si, ti, su, tv) for si, ti in groups)
    else:  # one evaluation per distinct quintuple; the same floats as _values
        v_old, v_fixed, a_mat = _values_many(S, T, groups, su, tv)
    target = v_old @ centred(old_fit)
    target = target - v_fixed @ centred(plan.fixed_old)
    if sparse:
        sol = _lstsq_sparse(a_mat, target)
    else:
        sol, *_ = np.linalg.lstsq(a_mat, target, rcond=None)
    residual = a_mat @ sol - target
    if not fit_is_exact(residual, h_near, centre, rel=_FIT_EXACT) or not np.all(sol[:, -1] > 0):
        return None
    if screened:
        raise InternalError("the window screen rejected an exact projection")
    new_mesh, splice = plan.edited or ws.edited()
    to_old = splice.origin()
    unknown = plan.unknown_new
    if unknown is None:
        unknown = np.searchsorted(to_old, plan.unknown_old)
        if not np.array_equal(to_old[np.minimum(unknown, len(to_old) - 1)], plan.unknown_old):
            raise InternalError("the edited mesh's anchors are not the old ones in order")
    changed = np.zeros(len(to_old), dtype=bool)
    changed[unknown] = True
    # the unchanged points are copied as they are (not as w * x / w)
    cp = np.empty((len(to_old), surface.dim))
    w = np.empty(len(to_old))
    cp[~changed] = surface.control_points[to_old[~changed]]
    w[~changed] = surface.weights[to_old[~changed]]
    w[unknown] = sol[:, -1]
    cp[unknown] = sol[:, :-1] / sol[:, -1:] + centre
    new = trusted_surface(new_mesh.without_empty_lines() if compact else new_mesh, cp, w,
                          copy=False)
    # old - new is a bicubic per cell, known at the 4 x 4 fitted points of each cell: its
    # size is at most the Lebesgue constant (6 per direction for these points) times
    # theirs; x_new stays in the hull of the control points on the box
    pts = np.vstack([h_near[:, :-1] / h_near[:, -1:], cp[unknown],
                     surface.control_points[plan.fixed_old]])
    reach = float(np.linalg.norm(pts - centre, axis=1).max(initial=0.0))
    r_x = float(np.linalg.norm(residual[:, :-1], axis=1).max(initial=0.0))
    r_w = float(np.abs(residual[:, -1]).max(initial=0.0))
    return Projected(new, _LEBESGUE * (r_x + reach * r_w), _LEBESGUE * r_w, box)
