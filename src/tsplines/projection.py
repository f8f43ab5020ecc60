"""Local least-squares projection (ours): the exactness test for large group edits.

When an edit of the T-mesh takes several control points away at once, the paper's fixed
point may not show the removal exact although it is (the terms it cannot match are
only matched together). :func:`project_edit` decides such an edit directly: on the
edited mesh only the functions whose support meets an edited point differ from the old
ones; their control points are fitted to the old surface by least squares at 4 x 4
interior points of every cell where the surface can change, and the edit is accepted
when the fit is exact to round-off (16 points determine a bicubic piece, so the surface
is then kept everywhere). Small fits are dense (``numpy.linalg.lstsq``), large ones
sparse (normal equations with iterative refinement).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exactness import fit_is_exact
from .surface import TSpline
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


@dataclass(frozen=True)
class Projected:
    """An exact projection: the new surface, and the numerator and weight part of its
    round-off deviation bound on the index box ``box`` (as :func:`tsplines.removal.bound_parts`)."""

    surface: TSpline
    numerator: float
    weight: float
    box: tuple[int, int, int, int]


def project_edit(surface: TSpline, ws: Workspace, *, max_unknowns: int, compact: bool,
                 sparse: bool | None = None) -> Projected | None:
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
    acceptance test is the same.
    """
    old_mesh = surface.tmesh
    new_mesh, splice = ws.edited()
    mod = np.array(sorted(ws.modified_points), dtype=np.int64)
    unknown = new_mesh.anchors_supporting(mod)
    if not len(unknown) or len(unknown) > max_unknowns:
        return None  # a large local fit costs more than it is likely to win
    if sparse is None:
        sparse = len(unknown) >= _SPARSE_FROM
    values = _values_sparse if sparse else _values
    nsi, nti = new_mesh.anchor_knot_indices
    osi, oti = old_mesh.anchor_knot_indices
    # the surface can change only on the supports of the new functions that changed and
    # of the old functions that the edit touched
    touched = old_mesh.anchors_supporting(mod)
    box = (int(min(nsi[unknown, 0].min(), osi[touched, 0].min(initial=10**9))),
           int(max(nsi[unknown, 4].max(), osi[touched, 4].max(initial=-1))),
           int(min(nti[unknown, 0].min(), oti[touched, 0].min(initial=10**9))),
           int(max(nti[unknown, 4].max(), oti[touched, 4].max(initial=-1))))
    S = np.array([float(x) for x in old_mesh.s_knots])
    T = np.array([float(x) for x in old_mesh.t_knots])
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

    # the unchanged functions of the new mesh keep their old control points; one with
    # its old anchor and knots cancels its old counterpart exactly, so both are left out
    # of the target (most of the box for a large edit)
    to_old = splice.origin()  # an anchor off the edit keeps its place: never -1 here
    fixed = np.setdiff1d(new_mesh.anchors_overlapping(box), unknown)
    twin = to_old[fixed]
    same = (osi[twin] == nsi[fixed]).all(axis=1) & (oti[twin] == nti[fixed]).all(axis=1)
    old_fit = np.setdiff1d(old_near, twin[same])
    fixed = fixed[~same]
    target = values(S, T, osi[old_fit], oti[old_fit], su, tv) @ centred(old_fit)
    target = target - values(S, T, nsi[fixed], nti[fixed], su, tv) @ centred(to_old[fixed])
    a_mat = values(S, T, nsi[unknown], nti[unknown], su, tv)
    if sparse:
        sol = _lstsq_sparse(a_mat, target)
    else:
        sol, *_ = np.linalg.lstsq(a_mat, target, rcond=None)
    residual = a_mat @ sol - target
    if not fit_is_exact(residual, h_near, centre, rel=_FIT_EXACT) or not np.all(sol[:, -1] > 0):
        return None
    changed = np.zeros(len(to_old), dtype=bool)
    changed[unknown] = True
    # the unchanged points are copied as they are (not as w * x / w)
    cp = np.empty((len(to_old), surface.dim))
    w = np.empty(len(to_old))
    cp[~changed] = surface.control_points[to_old[~changed]]
    w[~changed] = surface.weights[to_old[~changed]]
    w[unknown] = sol[:, -1]
    cp[unknown] = sol[:, :-1] / sol[:, -1:] + centre
    new = TSpline._trusted(new_mesh.without_empty_lines() if compact else new_mesh, cp, w,
                           copy=False)
    # old - new is a bicubic per cell, known at the 4 x 4 fitted points of each cell: its
    # size is at most the Lebesgue constant (6 per direction for these points) times
    # theirs; x_new stays in the hull of the control points on the box
    pts = np.vstack([h_near[:, :-1] / h_near[:, -1:], cp[unknown], cp[fixed]])
    reach = float(np.linalg.norm(pts - centre, axis=1).max(initial=0.0))
    r_x = float(np.linalg.norm(residual[:, :-1], axis=1).max(initial=0.0))
    r_w = float(np.abs(residual[:, -1]).max(initial=0.0))
    return Projected(new, _LEBESGUE * (r_x + reach * r_w), _LEBESGUE * r_w, box)


