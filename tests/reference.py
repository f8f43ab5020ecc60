"""A naive, independent reference for tests only.

Nothing here uses ``tsplines.bspline`` or ``tsplines.extraction``; the only inputs taken from
the library are the raw data of a T-mesh (knot vectors and edge segments) and of a surface
(control points and weights).

* :func:`unit_edges`, :func:`brute_vertices`, :func:`brute_knot_indices`: the topology by
  brute force: expand the segments into unit edges and walk the rays one index step at a time
  (docs/theory.md section 2: only perpendicular edges count, segments are closed, the ray runs on
  through faces).
* :func:`basis_1d`: the cubic B-spline ``N[k0..k4]`` and its derivative by the Cox-de Boor
  recursion, scalar, in plain Python floats (0/0 = 0). Intervals are half-open
  ``[k_a, k_a+1)``; at the right end of the domain (``x == right``) the last non-empty
  interval ending there is closed, which gives the left limit there.
* :func:`reference_surface`: ``sum_k P_k B_k`` in homogeneous form over *all* anchors (no
  support culling), divided at the end; first partials by the quotient rule.
"""

from __future__ import annotations

import numpy as np

from tsplines.testing import resolution  # the tolerance rule only; the oracles are here


# ---------------------------------------------------------------- topology by brute force
def unit_edges(horizontal, vertical):
    """Sets of unit edges from ``(line, a, b)`` segments (any orientation of a, b).

    Returns ``(H, V)``: ``(j, i) in H`` is the horizontal unit edge from ``(i, j)`` to
    ``(i + 1, j)``; ``(i, j) in V`` the vertical one from ``(i, j)`` to ``(i, j + 1)``.
    """
    H, V = set(), set()
    for line, a, b in (tuple(int(x) for x in seg) for seg in horizontal):
        for p in range(min(a, b), max(a, b)):
            H.add((line, p))
    for line, a, b in (tuple(int(x) for x in seg) for seg in vertical):
        for p in range(min(a, b), max(a, b)):
            V.add((line, p))
    return H, V


def edge_bits(H, V, i, j):
    """``(left, right, down, up)`` booleans of the unit edges meeting at ``(i, j)``."""
    return ((j, i - 1) in H, (j, i) in H, (i, j - 1) in V, (i, j) in V)


def brute_vertices(H, V, M, N):
    """All vertices: valence 3 or 4, or valence 2 with a turn (an L corner)."""
    out = []
    for i in range(M + 1):
        for j in range(N + 1):
            left, right, down, up = edge_bits(H, V, i, j)
            valence = left + right + down + up
            turn = valence == 2 and not ((left and right) or (down and up))
            if valence >= 3 or turn:
                out.append((i, j))
    return out


def brute_anchors(H, V, M, N):
    return [(i, j) for i, j in brute_vertices(H, V, M, N) if 2 <= i <= M - 2 and 2 <= j <= N - 2]


def brute_knot_indices(H, V, M, N, points):
    """Index quintuples by walking unit steps along the four rays of every point."""
    si, ti = [], []
    for i, j in points:
        def on_vertical(a):  # does the ray along row j meet a vertical edge at column a?
            return (a, j - 1) in V or (a, j) in V

        def on_horizontal(b):  # does the ray along column i meet a horizontal edge at row b?
            return (b, i - 1) in H or (b, i) in H

        right = [a for a in range(i + 1, M + 1) if on_vertical(a)][:2]
        left = [a for a in range(i - 1, -1, -1) if on_vertical(a)][:2]
        up = [b for b in range(j + 1, N + 1) if on_horizontal(b)][:2]
        down = [b for b in range(j - 1, -1, -1) if on_horizontal(b)][:2]
        if min(len(right), len(left), len(up), len(down)) < 2:
            raise ValueError(f"a ray from {(i, j)} meets fewer than two lines")
        si.append([left[1], left[0], i, right[0], right[1]])
        ti.append([down[1], down[0], j, up[0], up[1]])
    return np.array(si, dtype=np.int64).reshape(-1, 5), np.array(ti, dtype=np.int64).reshape(-1, 5)


def brute_t_junctions(H, V, M, N):
    """``((i, j), missing)`` for valence-3 points, ``missing`` in {"left","right","down","up"}."""
    out = []
    names = ("left", "right", "down", "up")
    for i in range(M + 1):
        for j in range(N + 1):
            bits = edge_bits(H, V, i, j)
            if sum(bits) == 3:
                out.append(((i, j), names[bits.index(False)]))
    return out


def mesh_topology(tmesh):
    """``(H, V, M, N)`` of a :class:`tsplines.TMesh`, from its stored segments."""
    H, V = unit_edges(tmesh.horizontal.tolist(), tmesh.vertical.tolist())
    return H, V, tmesh.M, tmesh.N


# ---------------------------------------------------------------- Cox-de Boor, scalar
def _q(num, den):
    return 0.0 if den == 0 else num / den


def basis_1d(knots, x, right_end):
    """``(N[k0..k4](x), N'(x))`` for a cubic on five knots, by the recursion (floats).

    ``right_end`` is the right end of the domain: there the last non-empty interval whose
    right end equals it is taken as closed (left limit).
    """
    k = [float(v) for v in knots]
    x = float(x)
    # degree 0: four pieces
    n = []
    for a in range(4):
        inside = k[a] <= x < k[a + 1]
        if x == right_end and k[a] < k[a + 1] == right_end:
            inside = True
        n.append(1.0 if inside else 0.0)
    # raise the degree to 3, differentiating the last step:
    # N_{a,p} = (x - k_a)/(k_{a+p} - k_a) N_{a,p-1} + (k_{a+p+1} - x)/(k_{a+p+1} - k_{a+1}) N_{a+1,p-1}
    for p in (1, 2):
        n = [_q(x - k[a], k[a + p] - k[a]) * n[a]
             + _q(k[a + p + 1] - x, k[a + p + 1] - k[a + 1]) * n[a + 1]
             for a in range(4 - p)]
    value = _q(x - k[0], k[3] - k[0]) * n[0] + _q(k[4] - x, k[4] - k[1]) * n[1]
    # N'_{0,3} = 3 (N_{0,2}/(k3 - k0) - N_{1,2}/(k4 - k1))
    deriv = 3.0 * (_q(n[0], k[3] - k[0]) - _q(n[1], k[4] - k[1]))
    return value, deriv


def basis_values(surface, params):
    """Blending functions ``B_k`` and partials at params: three arrays (n_params, n_anchors).

    The quintuples come from ``surface.tmesh.knot_indices()`` (checked separately against
    :func:`brute_knot_indices`).
    """
    mesh = surface.tmesh
    si, ti = mesh.knot_indices()
    S, T = mesh.s_knots, mesh.t_knots
    (_, s_hi), (_, t_hi) = mesh.domain
    s_hi, t_hi = float(s_hi), float(t_hi)
    sq = [[S[a] for a in row] for row in si.tolist()]
    tq = [[T[b] for b in row] for row in ti.tolist()]
    params = np.asarray(params, dtype=float).reshape(-1, 2)
    B = np.zeros((len(params), len(sq)))
    Bs = np.zeros_like(B)
    Bt = np.zeros_like(B)
    for r, (s, t) in enumerate(params.tolist()):
        for k in range(len(sq)):
            ns, dns = basis_1d(sq[k], s, s_hi)
            if ns == 0.0 and dns == 0.0:
                continue
            nt, dnt = basis_1d(tq[k], t, t_hi)
            B[r, k] = ns * nt
            Bs[r, k] = dns * nt
            Bt[r, k] = ns * dnt
    return B, Bs, Bt


def reference_surface(surface, params):
    """``(points, dP/ds, dP/dt)`` at params (n, 2) by summing over all anchors."""
    B, Bs, Bt = basis_values(surface, params)
    w = np.asarray(surface.weights, dtype=float)
    Ph = np.hstack([np.asarray(surface.control_points) * w[:, None], w[:, None]])
    h, hs, ht = B @ Ph, Bs @ Ph, Bt @ Ph
    x = h[:, :-1] / h[:, -1:]
    ds = (hs[:, :-1] - x * hs[:, -1:]) / h[:, -1:]
    dt = (ht[:, :-1] - x * ht[:, -1:]) / h[:, -1:]
    return x, ds, dt


def reference_rational_basis(surface, params):
    """Dense ``w_k B_k / sum_l w_l B_l``, shape (n_params, n_anchors)."""
    B, _, _ = basis_values(surface, params)
    wb = B * np.asarray(surface.weights, dtype=float)[None, :]
    return wb / wb.sum(axis=1, keepdims=True)


def spread(b) -> float:
    """The size a tolerance on the values ``b`` is relative to: the diagonal of their
    bounding box (rows are points, the last axis their coordinates), unchanged by a
    translation; for values that all coincide their largest magnitude, or 1 at zero."""
    b = np.asarray(b, dtype=float)
    if b.size == 0:
        return 1.0
    rows = b.reshape(-1, b.shape[-1]) if b.ndim > 1 else b.reshape(-1, 1)
    diag = float(np.linalg.norm(rows.max(axis=0) - rows.min(axis=0)))
    return diag if diag > 0 else (float(np.abs(b).max()) or 1.0)


def allowed(b, tol: float = 1e-12) -> float:
    """``tol`` of :func:`spread` plus the values' float resolution (64 eps of their largest
    magnitude: what a sum of 16 rounded products cannot resolve far from the origin)."""
    b = np.asarray(b, dtype=float)
    return tol * spread(b) + resolution(b)


def close(a, b, tol: float = 1e-12) -> bool:
    """``max |a - b| <= allowed(b, tol)``."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise AssertionError(f"shapes differ: {a.shape} != {b.shape}")
    return a.size == 0 or float(np.abs(a - b).max()) <= allowed(b, tol)


def rel_err(a, b):
    """``max |a - b| / spread(b)``, the resolution term subtracted (0 when within it)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise AssertionError(f"shapes differ: {a.shape} != {b.shape}")
    if a.size == 0:
        return 0.0
    return max(0.0, float(np.abs(a - b).max()) - resolution(b)) / spread(b)


# ---------------------------------------------------------------- hand-built T-meshes
# Shared knot vectors (M = N = 11). S has a double knot (indices 5 and 6 both have value 2),
# so index and value differ; frame lines are {0, 1, 2, 3, 8, 9, 10, 11}.
#   index: 0 1 2 3 4 5 6 7 8 9 10 11
HAND_S = [0, 0, 0, 0, 1, 2, 2, 4, 5, 5, 5, 5]
HAND_T = [0, 0, 0, 0, 2, 3, 5, 6, 8, 8, 8, 8]
HAND_M = HAND_N = 11


def _full_rows():
    return [(j, 0, HAND_M) for j in range(HAND_N + 1)]


def _full_columns(skip=()):
    return [(i, 0, HAND_N) for i in range(HAND_M + 1) if i not in skip]


def hand_mesh_stem():
    """Column 5 misses the unit edges between rows 5 and 7 (explicit segments).

    T-junctions: (5, 5) missing up (the stem of column 5 ends on row 5), (5, 7) missing
    down; (5, 6) lies on row 6 only, not a vertex. Horizontal rays along row 6 run
    through the face [4, 6] x [5, 7].
    """
    from tsplines import TMesh
    vertical = _full_columns(skip=(5,)) + [(5, 0, 5), (5, 11, 7)]  # one segment reversed
    return TMesh(HAND_S, HAND_T, _full_rows(), vertical)


def hand_mesh_crossing():
    """Non-AS: row 6 misses (5..6) and column 7 misses (4..5); the extensions touch at (7, 6)."""
    from tsplines import TMesh
    rows = [r for r in _full_rows() if r[0] != 6] + [(6, 0, 5), (6, 6, 11)]
    cols = _full_columns(skip=(7,)) + [(7, 0, 4), (7, 5, 11)]
    return TMesh(HAND_S, HAND_T, rows, cols)


def hand_mesh_crossing_as():
    """Like :func:`hand_mesh_crossing` but column 7 misses (3..4): the extensions miss."""
    from tsplines import TMesh
    rows = [r for r in _full_rows() if r[0] != 6] + [(6, 0, 5), (6, 6, 11)]
    cols = _full_columns(skip=(7,)) + [(7, 0, 3), (7, 4, 11)]
    return TMesh(HAND_S, HAND_T, rows, cols)


def hand_mesh_strip():
    """Column 4 misses the units between rows 4 and 6 next to the zero-width strip at s = 0."""
    from tsplines import TMesh
    cols = _full_columns(skip=(4,)) + [(4, 0, 4), (4, 6, 11)]
    return TMesh(HAND_S, HAND_T, _full_rows(), cols)
