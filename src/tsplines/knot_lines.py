"""Removal of a complete knot line (the tensor-product knot removal; docs/theory.md,
section "Knot lines").

A complete interior index line (a column ``i`` with ``4 <= i <= M - 4`` whose edge runs
from row 0 to row N, or such a row) carries one anchor per row (column). Removing the
line takes all of them away, the two on each boundary strip included, and drops its knot
from the global knot vector (one copy of it when the knot is repeated).

*Direct path* (the whole mesh is a tensor grid, i.e. a B-spline; a tensor-product region
inside a T-mesh takes the general path): per row of homogeneous control points this is
1D B-spline knot removal, the inverse of Boehm insertion (Tiller's method, The NURBS Book
section 5.4). With the knot ``u = U[r]`` of multiplicity ``m``
(``r`` its last copy), the old points ``P[first..last]`` (``first = r - 3``,
``last = r - m``) are replaced by ``last - first`` new points ``Q``; inserting ``u``
into the new knot vector gives ``P[a] = alpha_a Q[a] + (1 - alpha_a) Q[a - 1]`` for
``first <= a <= last`` with ``alpha_a = (u - U[a]) / (U[a + 4] - U[a])``. That is one
equation more than there are unknowns: ``Q`` is solved from both ends (forward from
``first``, backward from ``last``), and the middle equation ``a = c`` is left over. Its
mismatch ``R = P[c] - alpha_c Q[c] - (1 - alpha_c) Q[c - 1]`` is the residue: exactly
``old = new + R N_c`` (``N_c`` the old basis function ``c``) per row, so in 2D
``old = new + sum_rows R_row B_(c, row)``, one :class:`~tsplines.removal.ResidueTerm`
per row, centred on the removed line (or on an equal-valued line when ``m = 3``). The
coefficients of ``Q`` and ``R`` over the old points depend on the knots only: they are
computed once, exactly (``Fraction``), and applied to every row at once.

*General path* (a T-mesh): every edge of the line is taken away and the anchors on it
removed simultaneously by the machinery of :func:`tsplines.remove_many` (the paper's
fixed point and residue test, the local projection as exact fallback).

Exactness (``tol=None``) uses the round-off test of :func:`tsplines.remove` for every
residue term. The deviation bound (``tol`` given) of the direct path: the residue terms
of one line share their s-function ``N_c`` and their t-functions sum to one, so
``|x_old - x_new| <= (max |R_xyz - c R_w| + X max |R_w|) * max N_c / min w_old`` with
``c`` the centre of the bounding box of the control points near the line, ``X`` the
largest ``|x - c|`` of the old and new control points there and ``min w_old`` the
smallest old weight there (the same argument as :mod:`tsplines.removal`, centred so
that it does not depend on where the model sits).

Internal interface (not in ``tsplines.__all__``): :func:`remove_line_at` and
:func:`line_of_anchors` for :func:`tsplines.remove_many`; :func:`grid_lines` and
:func:`remove_grid_line` (a whole line of a tensor grid with empty index lines, in the
surface's own index space) for :func:`tsplines.simplify` (docs/theory.md section 13.12).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .errors import KnotError, RemovalError
from .hints import KnotValue
from .knots import to_knot
from .removal import (Removal, ResidueTerm, bound_parts, check_tolerance,
                      remove_index_line, residues_are_roundoff)
from .anchor import Anchor
from .surface import TSpline, trusted_surface
from .tmesh import TMesh, is_full_grid, trusted_mesh

__all__ = ["remove_knot_line", "remove_line_at", "line_of_anchors", "complete_lines",
           "grid_lines", "remove_grid_line"]

TOPOLOGY = "knot-line"
_COMPLETION = 512  # unknowns of the local projection (the general path's exact fallback)


def remove_knot_line(surface: TSpline, *, s: KnotValue | None = None,
                     t: KnotValue | None = None, tol: float | None = None,
                     keep_analysis_suitable: bool = False) -> Removal:
    """Remove one complete knot line ``s = value`` or ``t = value`` with all its anchors.

    The inverse of :func:`tsplines.insert_knot_line` (docs/theory.md, "Knot lines").

    Parameters
    ----------
    surface : TSpline
    s, t : knot value, keyword-only
        Exactly one: the knot of the line (``Fraction``, int, float or a string such as
        ``"1/2"``; compared exactly). A knot of multiplicity ``m`` is ``m`` index lines;
        one of them is removed (the last complete one, as insertion adds after equal
        values).
    tol : float or None, keyword-only
        ``None``: exact up to round-off (the test of :func:`tsplines.remove`, applied to
        every residue term, docs/theory.md section 11); ``deviation_bound`` is then the
        honest round-off bound, computed on first access. A number ``>= 0``: also accept
        when the guaranteed deviation bound is at most ``tol`` (model units).
    keep_analysis_suitable : bool, keyword-only
        Refuse a removal whose result is not analysis-suitable when the input is.

    Returns
    -------
    Removal
        ``removed`` lists every anchor of the line (and, on a T-mesh, any other anchor
        the edit had to take away); ``residue_terms`` one term per row (column) on the
        direct path; ``residue`` is the largest of them; the new surface is built on
        first access of ``surface``.

    Raises
    ------
    RemovalError
        Not exactly one of ``s``/``t``; a value that is no knot, the domain boundary, or
        the knot of no complete index line; invalid ``tol`` or ``keep_analysis_suitable``.
    """
    axis, value = _axis_value(s, t)
    tol_v = check_tolerance(tol)
    if not isinstance(keep_analysis_suitable, (bool, np.bool_)):
        raise RemovalError(f"keep_analysis_suitable must be True or False, got "
                           f"{keep_analysis_suitable!r}")
    lines = complete_lines(surface.tmesh, axis, value)
    return remove_line_at(surface, axis, lines[::-1], tol_v, keep_analysis_suitable)


def remove_line_at(surface: TSpline, axis: int, lines, tol_v: float | None,
                   keep_analysis_suitable: bool = False) -> Removal:
    """:func:`remove_knot_line` for complete interior index lines given by index
    (``axis`` 0: columns; validated by the caller), tried in the given order until one is
    removable (internal interface, also of :func:`tsplines.remove_many`)."""
    mesh = surface.tmesh
    knots = mesh.s_knots if axis == 0 else mesh.t_knots
    if is_full_grid(mesh):  # the result is a tensor grid too: analysis-suitable
        return _remove_tensor_line(surface, axis, lines[0], tol_v)
    else:
        res = None
        for line in lines:
            res = remove_index_line(surface, 1 - axis, line, tol_v, completion=_COMPLETION,
                                    name=_name(axis, knots[line]))
            if res.removable:
                break
    if keep_analysis_suitable and res.removable and mesh.is_analysis_suitable() \
            and not res.surface.tmesh.is_analysis_suitable():
        return Removal(False, None, res.residue, res.residue_terms, res.deviation_bound,
                       res.added, res.topology, res.candidates,
                       "the result would not be analysis-suitable (keep_analysis_suitable)",
                       res.removed)
    return res


def _name(axis: int, value: Fraction) -> str:
    return f"{TOPOLOGY} {'st'[axis]} = {value}"


def _axis_value(s, t) -> tuple[int, Fraction]:
    if (s is None) == (t is None):
        raise RemovalError("give exactly one of s= or t= (the knot of the line to remove)")
    axis = 0 if s is not None else 1
    try:
        return axis, to_knot(s if axis == 0 else t, where="st"[axis])
    except KnotError as exc:
        raise RemovalError(f"knot line: {exc}") from None


def complete_lines(mesh: TMesh, axis: int, value) -> list[int]:
    """Indices of the complete interior index lines with knot ``value`` (axis 0: columns
    ``s = value``, 1: rows ``t = value``), ascending; RemovalError saying why if none."""
    knots = mesh.s_knots if axis == 0 else mesh.t_knots
    name, last = "st"[axis], len(knots) - 1
    what = "column" if axis == 0 else "row"
    if value in (knots[0], knots[-1]):
        raise RemovalError(f"{name} = {value} is the domain boundary: its index lines "
                           f"(frame {what}s 0..3 or {last - 3}..{last}) cannot be removed")
    idx = [k for k, x in enumerate(knots) if x == value]
    if not idx:
        lo, hi = knots[0], knots[-1]
        where = "outside the domain" if not lo < value < hi else "not a knot"
        raise RemovalError(f"{name} = {value} is {where}: no index line has this knot "
                           f"(interior knots: {sorted(set(str(x) for x in knots[4:-4]))})")
    segs = mesh.vertical if axis == 0 else mesh.horizontal
    length = mesh.N if axis == 0 else mesh.M
    full = set(segs[(segs[:, 1] == 0) & (segs[:, 2] == length), 0].tolist())
    ok = [k for k in idx if k in full]
    if not ok:
        have = []
        for k in idx:
            mine = segs[segs[:, 0] == k]
            have.append(f"{what} {k} covers {int((mine[:, 2] - mine[:, 1]).sum())} of "
                        f"{length} units")
        raise RemovalError(f"{name} = {value} is the knot of no complete index line "
                           f"({'; '.join(have)}): remove its points with remove/remove_many")
    return ok


def line_of_anchors(mesh: TMesh, points) -> tuple[int, int] | None:
    """``(axis, index)`` when ``points`` (index pairs) are exactly the anchors of one
    complete interior index line (axis 0: a column), else None."""
    pts = {tuple(p) for p in points}
    if not pts:
        return None
    anchors = mesh.anchor_indices
    for axis, length, last in ((0, mesh.N, mesh.M), (1, mesh.M, mesh.N)):
        line = next(iter(pts))[axis]
        if not 4 <= line <= last - 4 or any(p[axis] != line for p in pts):
            continue
        on = anchors[anchors[:, axis] == line]
        if {tuple(p) for p in on.tolist()} != pts:
            continue
        segs = mesh.vertical if axis == 0 else mesh.horizontal
        if np.any((segs[:, 0] == line) & (segs[:, 1] == 0) & (segs[:, 2] == length)):
            return axis, line
    return None


def _grid(S, T) -> TMesh:
    """The tensor grid on exact knot vectors that come from a valid mesh (trusted)."""
    m, n = len(S) - 1, len(T) - 1
    h = np.column_stack([np.arange(n + 1), np.zeros(n + 1, int), np.full(n + 1, m)])
    v = np.column_stack([np.arange(m + 1), np.zeros(m + 1, int), np.full(m + 1, n)])
    return trusted_mesh(S, T, h.astype(np.int64), v.astype(np.int64))


def _removal_rows(U, r: int) -> tuple[int, int, np.ndarray, list, int]:
    """The exact recurrence of removing the copy ``U[r]`` (the last of its run) of a cubic
    knot vector ``U`` (module docstring).

    Returns ``(first, last, C, rho, c)``: the new points ``Q[first..last-1]`` are
    ``C @ P[first-1..last+1]`` (float rows of exact coefficients), the residue is
    ``rho . P[first-1..last+1]`` (``rho`` Fractions), centred at old index ``c``.
    """
    u = U[r]
    m = 1
    while U[r - m] == u:
        m += 1
    first, last = r - 3, r - m
    n_loc = last - first + 3  # P[first-1 .. last+1]

    def unit(a):  # ints: Fraction arithmetic takes them as they are
        e = [0] * n_loc
        e[a - first + 1] = 1
        return e

    def alpha(a):
        return (u - U[a]) / (U[a + 4] - U[a])

    nq = last - first
    q = {first - 1: unit(first - 1), last: unit(last + 1)}  # Q[last] = P[last + 1]
    fwd = (nq + 1) // 2
    for a in range(first, first + fwd):  # P[a] = al Q[a] + (1 - al) Q[a - 1]
        al = alpha(a)
        q[a] = [(x - (1 - al) * y) / al for x, y in zip(unit(a), q[a - 1])]
    for a in range(last, first + fwd, -1):  # the same equation, solved for Q[a - 1]
        al = alpha(a)
        q[a - 1] = [(x - al * y) / (1 - al) for x, y in zip(unit(a), q[a])]
    c = first + fwd
    al = alpha(c)
    rho = [Fraction(x - al * y - (1 - al) * z)
           for x, y, z in zip(unit(c), q[c], q[c - 1])]
    C = np.array([[float(x) for x in q[a]] for a in range(first, last)], dtype=float)
    return first, last, C.reshape(nq, n_loc), rho, c


def grid_lines(mesh: TMesh) -> tuple[list[int], list[int]] | None:
    """``(columns, rows)`` that carry edges when every edge of ``mesh`` lies on a complete
    index line (a tensor grid up to empty index lines, as a simplification leaves it),
    else ``None``."""
    h, v = mesh.horizontal, mesh.vertical
    if not (np.all(h[:, 1] == 0) and np.all(h[:, 2] == mesh.M)
            and np.all(v[:, 1] == 0) and np.all(v[:, 2] == mesh.N)):
        return None
    return sorted(v[:, 0].tolist()), sorted(h[:, 0].tolist())


def remove_grid_line(surface: TSpline, axis: int, line: int) -> Removal | None:
    """Exact removal of the complete interior index line ``line`` (``axis`` 0: a column)
    of a surface on a tensor grid with empty index lines, in the surface's own index
    space: the line's edges go, the line stays as an empty index line (internal interface
    of :func:`tsplines.simplify`'s whole-line step).

    The same removal as taking the line's edges away and deciding by the paper's fixed
    point (``removal_steps.remove_units``), by the direct path instead: per row, B-spline
    knot removal on the grid without its empty lines (module docstring), the result put
    back into the index space. ``None`` when the direct path does not apply: the mesh is
    no such grid, the line's knot is repeated among the lines in use, or a new weight
    would not be positive (the fixed point names that anchor in the surface's index
    space).
    """
    mesh = surface.tmesh
    used = grid_lines(mesh)
    if used is None:
        return None
    cols, rows = used
    lines = cols if axis == 0 else rows
    knots = mesh.s_knots if axis == 0 else mesh.t_knots
    if line not in lines or sum(knots[x] == knots[line] for x in lines) != 1:
        return None
    grid = _grid([mesh.s_knots[i] for i in cols], [mesh.t_knots[j] for j in rows])
    # the same anchors in the same order: anchor k of the grid is anchor k of the surface
    compact = trusted_surface(grid, surface.control_points, surface.weights, copy=False)
    got = _remove_tensor_line(compact, axis, lines.index(line), None,
                              index_of=lambda p: (cols[p[0]], rows[p[1]]))
    if not got.removable:
        if "weight" in (got.reason or ""):  # named in the grid's new index space
            return None
        return got
    h = mesh.horizontal
    v = mesh.vertical
    if axis == 0:
        v = v[v[:, 0] != line]
    else:
        h = h[h[:, 0] != line]
    new_mesh = trusted_mesh(mesh.s_knots, mesh.t_knots, h.copy(), v.copy())

    def build() -> TSpline:
        new = got.surface
        return trusted_surface(new_mesh, new.control_points, new.weights, copy=False)

    return Removal(True, build, got.residue, got.residue_terms, lambda: got.deviation_bound,
                   (), got.topology, got.candidates, None, got.removed,
                   lambda: bound_parts(got))


def _remove_tensor_line(surface: TSpline, axis: int, r: int, tol_v,
                        index_of=lambda p: p) -> Removal:
    """The direct path: 1D knot removal per row of homogeneous control points.
    ``index_of`` maps the grid's index points to the caller's (the removed anchors and
    the residue terms' centres are given in the caller's index space)."""
    mesh = surface.tmesh
    S, T = mesh.s_knots, mesh.t_knots
    nu, nv = mesh.M - 3, mesh.N - 3
    U = S if axis == 0 else T
    name = _name(axis, U[r])
    d1 = surface.dim + 1
    # grid[a, b]: B-spline point a along the removal direction, b across it
    pos = np.arange(nu * nv).reshape(nu, nv)
    if axis == 1:
        pos = pos.T
    h_old = surface.homogeneous_control_points
    r_last = r  # the copies of a repeated knot are alike on a grid: remove the last one
    while r_last + 1 < len(U) and U[r_last + 1] == U[r]:
        r_last += 1
    first, last, C, rho, c = _removal_rows(U, r_last)
    loc = pos[first - 1:last + 2]  # (n_loc, rows)
    P = h_old[loc]  # (n_loc, rows, d1)
    Q = np.einsum("qk,krd->qrd", C, P)
    rho_f = np.array([float(x) for x in rho])
    R = np.einsum("k,krd->rd", rho_f, P)
    line_pts = [(r, j) for j in range(2, mesh.N - 1)] if axis == 0 else \
        [(i, r) for i in range(2, mesh.M - 1)]
    removed = tuple(Anchor(index_of(p), (S[p[0]], T[p[1]])) for p in line_pts)
    nz = [(k, x) for k, x in enumerate(rho) if x]
    along = tuple(U[c:c + 5])
    across = T if axis == 0 else S
    terms = []
    # the old function c along the removal direction times each row's own across it
    for b, row in enumerate(loc.T.tolist()):
        other = tuple(across[b:b + 5])
        if axis == 0:
            center, ks = (c + 2, b + 2), (along, other)
        else:
            center, ks = (b + 2, c + 2), (other, along)
        terms.append(ResidueTerm(index_of(center), ks, {row[k]: x for k, x in nz}, R[b]))
    norms = np.linalg.norm(R, axis=1)
    main = R[int(np.argmax(norms))] if len(norms) else np.zeros(d1)
    cands = (TOPOLOGY,)

    def fail(reason, bound=math.inf):
        return Removal(False, None, main, tuple(terms), bound, (), name, cands, reason, removed)

    if not np.all(Q[..., -1] > 0):
        a, b = (int(x) for x in np.argwhere(~(Q[..., -1] > 0))[0])
        p = (first + a + 2, b + 2) if axis == 0 else (b + 2, first + a + 2)
        return fail(f"the new control point at anchor {p} (new index space) would get the "
                    f"non-positive weight {Q[a, b, -1]:.3e}")
    zero, undecidable = residues_are_roundoff(terms, h_old)
    if tol_v is None and not zero.all():
        decided = np.flatnonzero(~zero & ~undecidable)
        if len(decided):
            worst = int(decided[np.argmax(norms[decided])])
            return fail(f"the residue is not zero: |R| = {norms[worst]:.3e} for the term "
                        f"centred at {terms[worst].center}")
        worst = int(np.flatnonzero(undecidable)[0])
        return fail(f"cannot decide: the residue of the term centred at "
                    f"{terms[worst].center} is within the float resolution of the "
                    "coordinates, which is too coarse for the local spread of the control "
                    "points (a model far from the origin for its size)")
    if zero.all():
        # exact (also under a tolerance, which never does less): the honest round-off
        # bound is computed when asked for
        def bound() -> float:
            return _line_bound(surface, pos, Q, R, c)
    else:
        bound = _line_bound(surface, pos, Q, R, c)
        if not bound <= tol_v:
            return fail(f"the deviation bound {bound:.3e} exceeds tol = {tol_v:.3e}", bound)

    def build() -> TSpline:
        grid_h = h_old[pos]  # (nu, nv, d1) along the removal direction first
        new_h = np.concatenate([grid_h[:first], Q, grid_h[last + 1:]], axis=0)
        cp_old = surface.control_points[pos]
        new_cp = np.concatenate([cp_old[:first], Q[..., :-1] / Q[..., -1:],
                                 cp_old[last + 1:]], axis=0)
        new_w = new_h[..., -1]
        if axis == 1:
            new_cp, new_w = new_cp.transpose(1, 0, 2), new_w.T
        U_new = U[:r] + U[r + 1:]
        new_mesh = _grid(U_new, T) if axis == 0 else _grid(S, U_new)
        # trusted: a tensor grid on valid knot vectors; finite points, positive weights
        return trusted_surface(new_mesh, new_cp.reshape(-1, surface.dim), new_w.reshape(-1),
                               copy=False)

    def parts() -> tuple[float, float]:
        return _line_bound_parts(surface, pos, Q, R, c)[:2]

    return Removal(True, build, main, tuple(terms), bound, (), name, cands, None, removed,
                   parts)


def _line_bound_parts(surface, pos, Q, R, c) -> tuple[float, float, float]:
    """``(numerator, weight, floor)`` of the direct path's guaranteed deviation
    ``numerator / floor`` (module docstring); ``weight = max |R_w|`` bounds how far the
    removal moves the denominator (:func:`tsplines.removal.bound_parts`)."""
    # old and new functions that overlap the support of N_c: old indices c-3..c+3, and
    # the new ones are old ones shifted by at most one (or Q): c-4..c+5 holds them all
    lo, hi = max(c - 4, 0), min(c + 6, pos.shape[0])
    near = pos[lo:hi].ravel()
    x_old = surface.control_points[near]
    x_new = (Q[..., :-1] / Q[..., -1:]).reshape(-1, surface.dim)
    both = np.vstack([x_old, x_new])
    centre = (both.min(axis=0) + both.max(axis=0)) / 2
    X = float(np.linalg.norm(both - centre, axis=1).max())
    floor = float(surface.weights[near].min())
    r_xyz = R[:, :-1] - centre[None, :] * R[:, -1:]
    weight = float(np.abs(R[:, -1]).max(initial=0.0))
    top = float(np.linalg.norm(r_xyz, axis=1).max(initial=0.0)) + X * weight
    return top, weight, floor


def _line_bound(surface, pos, Q, R, c) -> float:
    """Guaranteed deviation of the direct path (module docstring)."""
    top, _, floor = _line_bound_parts(surface, pos, Q, R, c)
    return top / floor if floor > 0 else math.inf  # max N_c <= 1
