"""Control point removal (issue: removal; Wang & Zheng 2006 sections 3-4, docs/theory.md sections 5 and 7).

The numbered sections follow the issue's "Must show" list. Cases found by searching are
frozen in tests/removal_cases.py; docs/removal.md describes them, the statistics and the
disagreements with the least-squares oracle.
"""

from __future__ import annotations

import math
from collections import Counter
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from removal_cases import single_blas_thread
import removal_cases as rc
from reference import close, reference_surface
from tsplines.blending import NoIdentity, reverse_1d
from tsplines.refinement import insert, insert_knot_line, refinement_matrix
from tsplines.removal import TOPOLOGIES, candidate_meshes, remove, removal_candidates
from tsplines.testing import (max_relative_deviation, random_bspline, random_tspline,
                              sample_params)
from tsplines.workspace import Workspace


# ---------------------------------------------------------------------- helpers
def _q(num, den):
    return F(0) if den == 0 else num / den


def cox_de_boor(knots, x):
    """Exact cubic ``N[k0..k4](x)`` by the recursion (Fractions, half-open, 0/0 = 0)."""
    k = [F(v) for v in knots]
    x = F(x)
    n = [F(1) if k[a] <= x < k[a + 1] else F(0) for a in range(4)]
    for p in (1, 2, 3):
        n = [_q(x - k[a], k[a + p] - k[a]) * n[a] + _q(k[a + p + 1] - x, k[a + p + 1] - k[a + 1]) * n[a + 1]
             for a in range(4 - p)]
    return n[0]


def edge_points(surface):
    """Knot values of the index points strictly inside the domain that lie on an edge
    but are no vertex (every single-anchor insertion is one of them)."""
    m = surface.tmesh
    ws = Workspace(m)
    S, T = m.s_knots, m.t_knots
    return [(S[i], T[j]) for i in range(4, m.M - 3) for j in range(4, m.N - 3)
            if not ws.is_vertex(i, j) and (ws.on_vertical(i, j) or ws.on_horizontal(i, j))]


def anchor_by_knots(surface, knots):
    hits = [a for a in surface.anchors if a.knots == tuple(knots)]
    assert len(hits) == 1, (knots, hits)
    return hits[0]


def same_surface(a, b):
    """Mesh equal and homogeneous control points to 1e-12 (relative)."""
    if a.tmesh != b.tmesh:
        return False
    ha, hb = a.homogeneous_control_points, b.homogeneous_control_points
    return close(ha, hb)


def check_exact(before, res, tol=1e-12):
    """Whenever a removal reports removable: dense sampling shows it within the bound
    (and < 1e-12 relative for an exact removal). Returns the measured deviation."""
    assert res.removable
    p = sample_params(before, 1500, seed=7)
    dev = max_relative_deviation(before, res.surface, p)
    size = float(np.linalg.norm(np.ptp(before.control_points, axis=0)))
    if res.deviation_bound <= 1e-12 * size:
        assert dev < tol, dev
    # the bound holds up to the evaluation's round-off at the model's size
    absolute = np.abs(before.evaluate(p) - res.surface.evaluate(p)).max()
    assert absolute <= res.deviation_bound * (1 + 1e-9) + 1e-14 * size
    assert res.surface.tmesh.is_valid()
    return dev


def _against_reference(before, after, n=150):
    """The new surface against the naive reference evaluator (tests/reference.py) of the
    old one: independent of the library's evaluation."""
    p = sample_params(before, n, seed=11)
    want = reference_surface(before, p)[0]
    assert close(after.evaluate(p), want)


def safe_remove(surface, anchor, **kw):
    """``remove``, with an InternalError turned into a record (it is a bug; reported)."""
    try:
        return remove(surface, anchor, **kw)
    except tsplines.InternalError as exc:
        return exc


# ====================================================================== 1. reverse transforms
def _knot_values():
    return st.lists(st.integers(0, 16), min_size=7, max_size=7).map(lambda v: [F(x, 4) for x in sorted(v)])


@pytest.mark.parametrize("drop", [0, 1, 3, 4])
@given(knots=_knot_values(),
       xs=st.lists(st.fractions(F(-2), F(7), max_denominator=64), min_size=3, max_size=6))
def test_reverse_transform_identities_exact(drop, knots, xs):
    """Paper eqs. 5-8 (docs/theory.md section 5): N[q] = c N[first] + d N[second], exactly, with
    repeated knots; the first quintuple lacks the dropped knot, the second is centred one
    knot closer to it; the coefficients are the primer's formulas."""
    q = (1, 2, 3, 4, 5)
    a = 0 if drop in (0, 1) else 6
    s0, s1, s2, s3, s4 = (knots[i] for i in q)
    av = knots[a]
    # four equal knots around the dropped one (e.g. 0, 0, 0, 0, 1/4 dropping the last
    # 0): N[q] jumps there and no identity exists; a valid mesh never asks for it
    dens = {0: [s3 - av], 1: [s4 - s1, s3 - av], 3: [s3 - s0, s1 - av], 4: [s1 - av]}[drop]
    if 0 in dens:
        with pytest.raises(ValueError, match="four equal knots"):
            reverse_1d(knots, q, drop, a)
        return
    pairs = reverse_1d(knots, q, drop, a)
    if drop == 0:
        want = [(F(1), (a, 2, 3, 4, 5)), (_q(av - s0, s3 - av), (a, 1, 2, 3, 4))]
    elif drop == 1:
        want = [(_q(s4 - s0, s4 - s1), (a, 1, 3, 4, 5)),
                (_q((av - s1) * (s4 - s0), (s3 - av) * (s4 - s1)), (a, 1, 2, 3, 4))]
    elif drop == 3:
        want = [(_q(s4 - s0, s3 - s0), (1, 2, 3, 5, a)),
                (_q((av - s3) * (s4 - s0), (s1 - av) * (s3 - s0)), (2, 3, 4, 5, a))]
    else:
        want = [(F(1), (1, 2, 3, 4, a)), (_q(av - s4, s1 - av), (2, 3, 4, 5, a))]
    assert pairs == [(c, k) for c, k in want if c != 0]
    assert q[drop] not in want[0][1] and a in want[0][1]  # the first lacks the dropped knot
    centre = want[1][1][2]                                  # the second is centred one closer
    assert centre == (q[2] - 1 if drop < 2 else q[2] + 1)
    # both sides at rational points, at every knot and at the midpoints
    pts = set(xs) | set(knots) | {(x + y) / 2 for x, y in zip(knots, knots[1:])}
    for x in sorted(pts):
        lhs = cox_de_boor([knots[i] for i in q], x)
        rhs = sum((c * cox_de_boor([knots[i] for i in k], x) for c, k in pairs), F(0))
        assert lhs == rhs, (x, lhs, rhs)


@pytest.mark.parametrize("drop, a, fragment", [
    (2, 0, "non-centre"), (5, 6, "non-centre"), (0, 3, "left of the support"),
    (1, 1, "left of the support"), (3, 5, "right of the support"), (4, 2, "right of the support"),
])
def test_reverse_transform_wrong_arguments(drop, a, fragment):
    knots = [F(v) for v in range(7)]
    with pytest.raises(ValueError, match=fragment):
        reverse_1d(knots, (1, 2, 3, 4, 5), drop, a)


# ====================================================================== 2. Fig. 4
def _row7_oracle(mesh_a, mesh_b):
    """Independent exact 1D oracle for the Fig. 4 residue.

    On row 7 every function has the t-quintuple T[5..9], so the removal is the 1D removal
    of knot S[7]: express each old s-function N_i^A (anchors (i, 7)) in the basis
    {N_j^B} + {N_r} by exact evaluation and exact Gaussian elimination; rho_i is the
    coefficient of N_r = Pr's function.
    """
    S = mesh_a.s_knots
    def funcs(mesh):
        si, _ = mesh.knot_indices([(i, 7) for i in range(2, mesh.M - 1) if mesh.anchor_position(i, 7) is not None])
        return [tuple(S[x] for x in row) for row in si.tolist()]
    old = funcs(mesh_a)
    pr = tuple(S[x] for x in mesh_a.knot_indices([rc.FIG4_PR])[0][0].tolist())
    basis = funcs(mesh_b) + [pr]
    assert len(basis) == len(old)
    xs = sorted({(x + y) / 2 for x, y in zip(S, S[1:]) if x != y} | {x + F(1, 3) for x in S[:-1] if x + F(1, 3) < S[-1]})
    A = [[cox_de_boor(b, x) for b in basis] for x in xs]
    out = []
    for f in old:
        rhs = [cox_de_boor(f, x) for x in xs]
        coef = _exact_lstsq(A, rhs)
        out.append(coef[-1])
    return old, out


def _exact_lstsq(A, b):
    """Exact solution of the (consistent, full column rank) system A c = b."""
    n = len(A[0])
    # normal equations, exact
    M = [[sum(A[r][i] * A[r][j] for r in range(len(A))) for j in range(n)] + [sum(A[r][i] * b[r] for r in range(len(A)))]
         for i in range(n)]
    for c in range(n):
        p = next(r for r in range(c, n) if M[r][c] != 0)
        M[c], M[p] = M[p], M[c]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c] / M[c][c]
                M[r] = [x - f * y for x, y in zip(M[r], M[c])]
    sol = [M[i][n] / M[i][i] for i in range(n)]
    for r in range(len(A)):
        assert sum(A[r][i] * sol[i] for i in range(n)) == b[r]
    return sol


def test_fig4_reverse_transform_matches_new_mesh_and_residue():
    with_pr, without_pr = rc.fig4_meshes()
    S = with_pr.s_knots
    (si_p1, ti_p1) = with_pr.knot_indices([rc.FIG4_P1])
    (si_pr, ti_pr) = with_pr.knot_indices([rc.FIG4_PR])
    q = tuple(si_p1[0].tolist())
    assert q == (4, 5, 6, 7, 8) and rc.FIG4_PR[0] in q  # P1's quintuple contains s3 = S[7]
    assert ws_flags(with_pr, rc.FIG4_PR) == 3            # Pr is a T-junction
    # the new mesh dictates P1's knots [s0, s1, s2, s4, s5]: the reverse transform (eq. 7)
    new_si = tuple(without_pr.knot_indices([rc.FIG4_P1])[0][0].tolist())
    assert new_si == (4, 5, 6, 8, 9)
    pairs = reverse_1d(S, q, 3, 9)
    (c, first), (d, second) = pairs
    assert first == new_si
    assert tuple(without_pr.local_knots(*rc.FIG4_P1)[0]) == tuple(S[x] for x in first)
    assert second == tuple(si_pr[0].tolist())  # the residue's (Pr's) s-quintuple
    assert tuple(ti_p1[0].tolist()) == tuple(ti_pr[0].tolist())  # so the term is Pr's function
    # exact coefficients: s0..s4 = 1, 3, 4, 6, 7 and a = s5 = 9
    s0, s1, s2, s3, s4, a = (S[x] for x in (4, 5, 6, 7, 8, 9))
    assert c == (s4 - s0) / (s3 - s0) == F(6, 5)
    assert d == (a - s3) * (s4 - s0) / ((s1 - a) * (s3 - s0)) == F(-3, 5)


def ws_flags(mesh, p):
    from tsplines.validity import POPCOUNT
    return int(POPCOUNT[Workspace(mesh).flags(*p)])


@pytest.mark.parametrize("rational", [False, True])
def test_fig4_remove_redundant_pr(rational):
    with_pr, without_pr = rc.fig4_meshes()
    rng = np.random.default_rng(4)
    n = len(without_pr.anchor_indices)
    base = tsplines.TSpline(without_pr, rng.normal(size=(n, 3)),
                            rng.uniform(0.5, 2, n) if rational else None)
    ins = insert(base, rc.FIG4_S[7], rc.FIG4_T[7])
    assert ins.added == () and ins.surface.tmesh == with_pr
    surf = ins.surface
    res = remove(surf, rc.FIG4_PR)
    assert res.removable and res.topology == "drop-stem" and res.added == ()
    assert [a.index for a in res.removed] == [rc.FIG4_PR]
    assert same_surface(res.surface, base)
    check_exact(surf, res)
    _against_reference(surf, res.surface)
    # the residue: one term, Pr's own function, and its exact combination is the 1D
    # knot-removal functional (independent oracle)
    (term,) = res.residue_terms
    assert term.center == rc.FIG4_PR
    assert term.knots == with_pr.local_knots(*rc.FIG4_PR)
    old, rho = _row7_oracle(with_pr, without_pr)
    want = {}
    for f, r in zip(old, rho):
        if r:
            i = next(i for i in range(2, with_pr.M - 1)
                     if with_pr.anchor_position(i, 7) is not None
                     and with_pr.local_knots(i, 7)[0] == f)
            want[surf.position((i, 7))] = r
    assert term.combination == want
    assert term.combination[surf.position(rc.FIG4_PR)] == 1
    assert term.combination[surf.position(rc.FIG4_P1)] == F(-3, 5)
    assert np.abs(res.residue).max() < 1e-13


def test_a_reverse_transformation_without_identity_refuses_the_removal(monkeypatch):
    """Where a function cannot lose the knot (four equal knots: a clamped end, reached by
    segment removals of simplify), the removal is refused with the reason, not taken
    with the function silently dropped."""
    import tsplines.removal as removal_module
    with_pr, without_pr = rc.fig4_meshes()
    n = len(without_pr.anchor_indices)
    base = tsplines.TSpline(without_pr, np.random.default_rng(4).normal(size=(n, 3)))
    surf = insert(base, rc.FIG4_S[7], rc.FIG4_T[7]).surface
    before = surf.control_points.copy()

    def no_identity(*args):
        raise NoIdentity("reverse_1d: ... leaves no identity: four equal knots")
    monkeypatch.setattr(removal_module, "reverse_1d", no_identity)
    res = remove(surf, rc.FIG4_PR, topology="drop-stem")
    assert not res.removable and res.surface is None
    assert "cannot lose a knot" in res.reason and "four equal knots" in res.reason
    np.testing.assert_array_equal(surf.control_points, before)


def test_an_error_inside_a_reverse_transformation_is_a_failure_not_a_verdict(monkeypatch):
    """Only the missing identity is a verdict ("not removable"); any other error of
    reverse_1d (a broken contract: a bug) propagates as InternalError."""
    import tsplines.removal as removal_module
    with_pr, without_pr = rc.fig4_meshes()
    n = len(without_pr.anchor_indices)
    base = tsplines.TSpline(without_pr, np.random.default_rng(4).normal(size=(n, 3)))
    surf = insert(base, rc.FIG4_S[7], rc.FIG4_T[7]).surface
    assert remove(surf, rc.FIG4_PR, topology="drop-stem").removable  # it needs reverse_1d

    def broken(*args):
        raise ValueError("reverse_1d: the new knot must lie left of the support")
    monkeypatch.setattr(removal_module, "reverse_1d", broken)
    with pytest.raises(tsplines.InternalError, match="reverse transformation.*left of the support"):
        remove(surf, rc.FIG4_PR, topology="drop-stem")


def test_fig4_not_redundant():
    """Pr carrying a free control point: not removable, residue = sum rho_i P_i."""
    with_pr, _ = rc.fig4_meshes()
    n = len(with_pr.anchor_indices)
    surf = tsplines.TSpline(with_pr, np.random.default_rng(5).normal(size=(n, 3)))
    res = remove(surf, rc.FIG4_PR, topology="drop-stem")
    assert not res.removable and res.surface is None and "residue is not zero" in res.reason
    (term,) = res.residue_terms
    h = surf.homogeneous_control_points
    want = sum((float(r) * h[k] for k, r in term.combination.items()), np.zeros(4))
    assert np.allclose(res.residue, want, rtol=0, atol=1e-14)
    assert np.linalg.norm(res.residue) > 1e-3


# ====================================================================== 3. Fig. 5
@pytest.mark.parametrize("rational", [False, True])
def test_fig5_removal_adds_a_control_point(rational):
    original, refined = rc.fig5_surface(rational=rational)
    assert (len(original), len(refined)) == (70, 82)
    assert removal_candidates(refined, rc.FIG5_REMOVE) == ("drop-stem",)
    res = remove(refined, rc.FIG5_REMOVE, topology="drop-stem")
    assert res.removable
    assert [a.index for a in res.added] == rc.FIG5_ADDED
    assert [a.index for a in res.removed] == [rc.FIG5_REMOVE]
    assert len(res.surface) == len(refined)  # one removed, one added: the count does not drop
    new_anchors = {tuple(a) for a in res.surface.tmesh.anchor_indices.tolist()}
    assert rc.FIG5_REMOVE not in new_anchors and set(rc.FIG5_ADDED) <= new_anchors
    check_exact(refined, res)
    _against_reference(refined, res.surface)
    # "auto" takes the same; the other kind of edit gives no valid mesh
    auto = remove(refined, rc.FIG5_REMOVE)
    assert auto.removable and auto.topology == "drop-stem" and auto.surface.tmesh == res.surface.tmesh
    other = remove(refined, rc.FIG5_REMOVE, topology="drop-through")
    assert not other.removable and "is not valid" in other.reason


# ====================================================================== 4. Fig. 6
@pytest.mark.parametrize("rational", [False, True])
def test_fig6_p2_only_after_p1(rational):
    original = rc.fig6_surface(rational=rational)
    ins = insert(original, *rc.FIG6_P1)
    (p1,) = ins.inserted
    (p2,) = ins.added_by_refinement
    assert ins.added == ins.added_by_refinement
    assert (p1.index, p1.knots, p2.index, p2.knots) == ((6, 4), rc.FIG6_P1, (4, 4), rc.FIG6_P2)
    refined = ins.surface
    first = remove(refined, p2)
    assert not first.removable and "residue is not zero" in first.reason
    assert np.linalg.norm(first.residue) > 1e-3
    r1 = remove(refined, p1)
    assert r1.removable and r1.added == ()
    check_exact(refined, r1)
    q2 = anchor_by_knots(r1.surface, p2.knots)
    r2 = remove(r1.surface, q2)
    assert r2.removable and r2.added == ()
    check_exact(r1.surface, r2)
    assert same_surface(r2.surface, original)


# ====================================================================== 5. Fig. 3
def _lines_surface(rational=False):
    b = rc.bspline(rc.UNIFORM, rc.UNIFORM, seed=3, rational=rational)
    one = insert_knot_line(b, s=F(5, 2)).surface  # new column 6
    two = insert_knot_line(one, t=F(5, 2)).surface  # new row 6
    return b, one, two


@pytest.mark.parametrize("rational", [False, True])
def test_fig3_two_topologies(rational):
    b, one, two = _lines_surface(rational)
    # the crossing of the two redundant lines: both topologies remove it, differently
    assert removal_candidates(two, (6, 6)) == ("drop-horizontal", "drop-vertical")
    h = remove(two, (6, 6), topology="drop-horizontal")
    v = remove(two, (6, 6), topology="drop-vertical")
    for res in (h, v):
        assert res.removable and res.added == () and len(res.surface) == len(two) - 1
        check_exact(two, res)
    assert h.surface.tmesh != v.surface.tmesh
    assert h.surface.tmesh == two.tmesh.without_segments(horizontal=[(6, 5, 7)])
    assert v.surface.tmesh == two.tmesh.without_segments(vertical=[(6, 5, 7)])
    # a crossing of the redundant column 6 with the original row 5: only the vertical
    # edges can go
    assert removal_candidates(one, (6, 5)) == ("drop-horizontal", "drop-vertical")
    no = remove(one, (6, 5), topology="drop-horizontal")
    yes = remove(one, (6, 5), topology="drop-vertical")
    assert not no.removable and "residue is not zero" in no.reason and no.surface is None
    assert yes.removable and yes.surface.tmesh == one.tmesh.without_segments(vertical=[(6, 4, 6)])
    check_exact(one, yes)
    auto = remove(one, (6, 5))
    assert auto.topology == "drop-vertical" and auto.removable


# ====================================================================== 6. insert, then remove
INSERT_REMOVE_STATS: list[tuple] = []  # (source, s, t, outcome) of every single-anchor case


def _random_surface(seed, kind, rational):
    rng = np.random.default_rng(seed)
    if kind == "bspline":
        return random_bspline(int(rng.integers(5, 8)), int(rng.integers(5, 8)), 3, seed=seed,
                              rational=rational, multiplicities=(1,))
    n = int(rng.integers(6, 9))
    return random_tspline(n, n, 3, seed=seed, removals=int(rng.integers(2, 16)), rational=rational)


def _insert_then_remove(surface, source, limit=None, rng=None):
    """Every single-anchor insertion into ``surface`` (optionally ``limit`` random ones),
    then its removal. Appends to INSERT_REMOVE_STATS; returns the outcomes."""
    pts = edge_points(surface)
    if limit is not None and len(pts) > limit:
        pts = [pts[k] for k in sorted(rng.choice(len(pts), limit, replace=False))]
    out = []
    for s, t in pts:
        ins = insert(surface, s, t)  # on an edge, not a vertex: it must succeed
        if ins.added:
            continue  # not a single-anchor insertion
        (a,) = ins.inserted
        res = safe_remove(ins.surface, a)
        if isinstance(res, Exception):
            outcome = "removal-internal-error"
        elif not res.removable:
            outcome = "not-removable"
        elif res.surface.tmesh != surface.tmesh:
            outcome = "other-mesh"
        elif not same_surface(res.surface, surface):
            outcome = "other-points"
        else:
            check_exact(ins.surface, res)
            outcome = "ok"
        INSERT_REMOVE_STATS.append((source, s, t, outcome))
        out.append(outcome)
    return out


def _pre_insert(surface, rng, count):
    """``count`` random insertions on existing lines at new knot values (they make new
    index lines whose stems end at T-junctions: the points beyond those are
    single-anchor insertions)."""
    for _ in range(count):
        S = sorted(set(surface.tmesh.s_knots))
        s = S[int(rng.integers(1, len(S) - 1))]
        t = F(int(rng.integers(1, 128)), 128)
        try:
            surface = insert(surface, *((s, t) if rng.random() < 0.5 else (t, s))).surface
        except tsplines.RefinementError:
            pass
    return surface


@given(seed=st.integers(0, 100_000), kind=st.sampled_from(["bspline", "tspline"]),
       rational=st.booleans(), pre=st.integers(0, 3))
@settings(max_examples=100)
def test_insert_then_remove_gives_back_the_original(seed, kind, rational, pre):
    """A single-anchor insertion (``added == ()``) is undone by removing that anchor: the
    original T-mesh (==) and control points/weights (1e-12)."""
    rng = np.random.default_rng(seed)
    surface = _pre_insert(_random_surface(seed, kind, rational), rng, pre)
    outcomes = _insert_then_remove(surface, (seed, kind, rational, pre), limit=12, rng=rng)
    # measured: every insertion and every removal succeeds
    assert all(o == "ok" for o in outcomes), outcomes


# the frozen sweep; MEASURED_SWEEP is what it gave (docs/removal.md)
SWEEP = [(seed, kind, rational) for seed in range(40)
         for kind, rational in (("bspline", False), ("tspline", False), ("tspline", True))]


def test_insert_then_remove_statistics():
    before = len(INSERT_REMOVE_STATS)
    for seed, kind, rational in SWEEP:
        rng = np.random.default_rng(seed + 7)
        surface = _pre_insert(_random_surface(seed, kind, rational), rng, seed % 3)
        _insert_then_remove(surface, (seed, kind, rational, seed % 3))
    got = Counter(o for *_, o in INSERT_REMOVE_STATS[before:])
    assert got == MEASURED_SWEEP, got
    # the hypothesis run (when it ran first) shows the same: no removal failure
    assert not [r for r in INSERT_REMOVE_STATS if r[-1] != "ok"]


MEASURED_SWEEP = Counter({"ok": 183})  # 183 single-anchor cases, no failure


# ====================================================================== 7. tensor product
def _splinepy(surface, axis):
    splinepy = pytest.importorskip("splinepy")
    m = surface.tmesh
    nu, nv = len(m.s_knots) - 4, len(m.t_knots) - 4
    # splinepy orders control points with the first parametric direction fastest
    cp = np.ascontiguousarray(
        surface.control_points.reshape(nu, nv, -1).transpose(1, 0, 2).reshape(-1, surface.dim))
    spline = splinepy.BSpline(degrees=[3, 3], knot_vectors=[[float(x) for x in m.s_knots],
                                                            [float(x) for x in m.t_knots]],
                              control_points=cp)
    # splinepy 0.2.1: remove_knots on a spline fresh from the constructor returns wrong
    # control points (allocator garbage such as 6.9e-310 in the first ones, zeros or
    # stale values in others: it works on memory it does not own; docs/removal.md).
    # After any knot insertion its core owns its buffers: insert a knot in the middle of
    # the first span of the other direction and remove it again (exact), then use it.
    other = 1 if axis == 0 else 0
    kv = m.t_knots if axis == 0 else m.s_knots
    dummy = float((kv[3] + next(x for x in kv if x > kv[3])) / 2)
    spline.insert_knots(other, [dummy])
    assert spline.remove_knots(other, [dummy], tolerance=1e-12) == [True]
    return spline


def _remove_line(surface, inserted, axis):
    """Remove the anchors of a knot line one by one: interior points first, then the
    boundary pairs ("drop-boundary"); anchors are looked up by knot values."""
    cur = surface
    n = cur.tmesh.N if axis == 0 else cur.tmesh.M
    pos = (lambda a: a.index[1]) if axis == 0 else (lambda a: a.index[0])
    interior = [a for a in inserted if 4 <= pos(a) <= n - 4]
    boundary = [a for a in inserted if a not in interior]
    decisions = []
    for a in interior + boundary:
        hits = [b for b in cur.anchors if b.knots == a.knots]
        if a in boundary and not hits:
            continue  # went with its partner across the strip
        # boundary values have two anchors (the strip); take the first
        res = remove(cur, hits[0])
        decisions.append((a.knots, res.topology, res.removable))
        if not res.removable:
            return cur, decisions
        assert res.added == ()
        check_exact(cur, res)
        cur = res.surface
    return cur, decisions


@pytest.mark.parametrize("seed, axis", [(3, 0), (4, 1), (5, 0)])
def test_knot_line_removal_equals_bspline_knot_removal(seed, axis):
    surf = random_bspline(6, 7, 3, seed=seed, multiplicities=(1,))
    value = F(int(np.random.default_rng(seed).integers(1, 64)), 64)
    while value in surf.tmesh.s_knots + surf.tmesh.t_knots:
        value += F(1, 128)
    ins = insert_knot_line(surf, **({"s": value} if axis == 0 else {"t": value}))
    back, decisions = _remove_line(ins.surface, ins.inserted, axis)
    assert all(ok for *_, ok in decisions)
    n_interior = len(ins.inserted) - 4
    names = [name for _, name, _ in decisions]
    # the last interior point takes the two boundary stubs it leaves bare with it (the
    # cascade of remove): no "drop-boundary" step is left
    assert len(names) == n_interior
    assert set(names[:n_interior]) <= {"drop-vertical", "drop-horizontal", "drop-stem"}
    assert same_surface(back, surf)
    # splinepy removes the same knot from the same surface with the same control points
    ref = _splinepy(ins.surface, axis)
    assert ref.remove_knots(axis, [float(value)], tolerance=1e-10) == [True]
    nu, nv = len(surf.tmesh.s_knots) - 4, len(surf.tmesh.t_knots) - 4
    ours = back.control_points.reshape(nu, nv, 3).transpose(1, 0, 2).reshape(-1, 3)
    assert np.abs(np.asarray(ref.control_points) - ours).max() < 1e-12


def test_knot_line_rational_round_trip():
    surf = random_bspline(6, 6, 3, seed=9, rational=True, multiplicities=(1,))
    ins = insert_knot_line(surf, t=F(37, 64))
    back, decisions = _remove_line(ins.surface, ins.inserted, 1)
    assert all(ok for *_, ok in decisions) and same_surface(back, surf)


@pytest.mark.parametrize("seed", [3, 6])
def test_needed_knot_line_is_refused_by_both(seed):
    surf = random_bspline(6, 7, 3, seed=seed, multiplicities=(1,))
    value = surf.tmesh.s_knots[5]  # an interior knot of the original surface
    ref = _splinepy(surf, 0)
    assert ref.remove_knots(0, [float(value)], tolerance=1e-10) == [False]
    line = [a for a in surf.anchors if a.knots[0] == value]
    _, decisions = _remove_line(surf, line, 0)
    assert decisions[-1][2] is False and len(decisions) == 1  # the first interior point fails
    # every point of that line is not removable, with every candidate topology
    for a in line:
        try:
            names = removal_candidates(surf, a)
        except tsplines.RemovalError:
            continue  # a corner anchor
        for name in names:
            assert not remove(surf, a, topology=name).removable


# ====================================================================== 8. no false positives
def _fig4_redundant(rational):
    with_pr, without_pr = rc.fig4_meshes()
    rng = np.random.default_rng(8)
    n = len(without_pr.anchor_indices)
    base = tsplines.TSpline(without_pr, rng.normal(size=(n, 3)),
                            rng.uniform(0.5, 2, n) if rational else None)
    return base, insert(base, rc.FIG4_S[7], rc.FIG4_T[7]).surface


@pytest.mark.parametrize("rational, what", [(False, "point"), (True, "point"), (True, "weight")])
def test_perturbed_point_is_not_removable(rational, what):
    base, surf = _fig4_redundant(rational)
    exact = remove(surf, rc.FIG4_PR)
    size = float(np.linalg.norm(np.ptp(surf.control_points, axis=0)))
    assert exact.removable and 0 <= exact.deviation_bound <= 1e-14 * size
    (term,) = exact.residue_terms
    rng = np.random.default_rng(1)
    for anchor in (rc.FIG4_P1, rc.FIG4_PR, (8, 7)):
        k = surf.position(anchor)
        rho = term.combination[k]
        cp, w = surf.control_points.copy(), surf.weights.copy()
        if what == "point":
            delta = 1e-3 * rng.normal(size=3)
            cp[k] += delta
            delta_h = np.append(w[k] * delta, 0.0)
        else:
            dw = 0.01 * w[k]
            w[k] += dw
            delta_h = np.append(cp[k] * dw, dw)
        moved = surf.with_control_points(cp, w)
        res = remove(moved, rc.FIG4_PR)
        assert not res.removable and "residue is not zero" in res.reason and res.surface is None
        # the exact combination does not depend on the geometry
        assert res.residue_terms[0].combination == term.combination
        assert np.abs(res.residue - exact.residue - float(rho) * delta_h).max() < 1e-15
        # within a tolerance above the guaranteed bound: accepted, and the surface moves
        # by at most the bound
        probe = remove(moved, rc.FIG4_PR, tol=1e6)
        bound = probe.deviation_bound
        assert probe.removable and 0 < bound < 1
        accepted = remove(moved, rc.FIG4_PR, tol=bound * 1.001)
        assert accepted.removable and accepted.deviation_bound == bound
        p = sample_params(moved, 3000, seed=3)
        moved_by = np.abs(moved.evaluate(p) - accepted.surface.evaluate(p)).max()
        assert 0 < moved_by <= bound
        check_exact(moved, accepted)
        refused = remove(moved, rc.FIG4_PR, tol=bound * 0.999)
        assert not refused.removable and "deviation bound" in refused.reason
        assert refused.deviation_bound == bound


def test_exact_removal_within_round_off_and_tol_zero():
    base, surf = _fig4_redundant(False)
    res = remove(surf, rc.FIG4_PR, tol=0.0)
    # a tolerance never does less than exact mode: the residue is only round-off here, so
    # tol=0 removes the point, with the same honest (round-off) bound as tol=None
    exact = remove(surf, rc.FIG4_PR)
    assert res.removable and exact.removable
    assert 0 < res.deviation_bound == exact.deviation_bound < 1e-15
    check_exact(surf, res)
    loose = remove(surf, rc.FIG4_PR, tol=1e-9)
    assert loose.removable and loose.deviation_bound < 1e-13
    check_exact(surf, loose)


def test_non_positive_weight_is_rejected():
    """An exact removal whose new weights would not be positive: build the surface on
    the mesh without Pr with a negative weight in homogeneous form, refine it onto the
    mesh with Pr (all weights positive there), then remove Pr."""
    with_pr, without_pr = rc.fig4_meshes()
    n = len(without_pr.anchor_indices)
    w = np.ones(n)
    w[without_pr.anchor_position(*rc.FIG4_P1)] = -0.05
    x = np.random.default_rng(2).normal(size=(n, 3))
    h = refinement_matrix(without_pr, with_pr) @ np.hstack([x * w[:, None], w[:, None]])
    assert h[:, -1].min() > 0
    surf = tsplines.TSpline(with_pr, h[:, :-1] / h[:, -1:], h[:, -1])
    res = remove(surf, rc.FIG4_PR)
    assert not res.removable and res.surface is None
    assert "non-positive weight" in res.reason and "(6, 7)" in res.reason
    assert np.abs(res.residue).max() < 1e-13  # the residue itself vanished
    with_tol = remove(surf, rc.FIG4_PR, tol=1.0)
    assert not with_tol.removable and with_tol.deviation_bound == math.inf


# ====================================================================== 9. least-squares oracle
def _candidate_mesh(surface, r, name):
    """The first candidate mesh of the cascaded edit (bare boundary stubs dropped)."""
    return candidate_meshes(surface, r, name)[0]


def _candidate_fits(surface, r, name, params):
    """Some variant of the cascaded edit (stubs dropped or kept) fits the surface."""
    return any(_fit_residual(surface, mesh, params) < 1e-10
               for mesh in candidate_meshes(surface, r, name))


def _fit_residual(surface, mesh, params):
    """Relative residual of the best fit of the homogeneous surface by ``mesh``'s raw
    blending functions (dense least squares)."""
    basis = tsplines.TSpline(mesh, np.zeros((len(mesh.anchor_indices), 1))).basis_matrix(params, rational=False)
    target = surface.basis_matrix(params, rational=False) @ surface.homogeneous_control_points
    a = basis.toarray()
    coef, *_ = np.linalg.lstsq(a, target, rcond=None)
    return float(np.linalg.norm(a @ coef - target) / np.linalg.norm(target))


ORACLE_STATS: Counter = Counter()


@pytest.fixture
def one_blas_thread():
    """numpy's OpenBLAS at one thread during the oracle tests (see removal_cases)."""
    with single_blas_thread():
        yield


def _oracle_cases():
    """Random small T-splines (random control points) and the results of one to three
    insertions into them (redundant points), with the anchors to examine."""
    for seed in ORACLE_SEEDS:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(6, 8))
        surf = random_tspline(n, n, 3, seed=seed, removals=int(rng.integers(2, 14)), rational=bool(seed % 2))
        yield surf, [surf.anchors[int(k)] for k in rng.permutation(len(surf))[:4]]
        cur, new = surf, []
        for _ in range(int(rng.integers(1, 4))):
            pts = edge_points(cur)
            if rng.random() < 0.5 or not pts:
                S = sorted(set(cur.tmesh.s_knots))
                s, t = S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 128)), 128)
                if rng.random() < 0.5:
                    s, t = t, s
            else:
                s, t = pts[int(rng.integers(len(pts)))]
            try:
                ins = insert(cur, s, t)
            except tsplines.RefinementError:
                continue
            cur, new = ins.surface, [a.knots for a in ins.inserted + ins.added] + new
        if cur is not surf:
            pick = {k for k in new if sum(b.knots == k for b in cur.anchors) == 1}
            yield cur, [a for a in cur.anchors if a.knots in pick][:6]


ORACLE_SEEDS = [*range(120), 258]  # 258: a removal that adds points (docs/removal.md)


def test_least_squares_oracle_agrees(one_blas_thread):
    """For every candidate topology of the sampled anchors: the candidate mesh fits the
    original homogeneous surface (relative residual < 1e-10) iff ``remove(...,
    topology=name)`` says removable. The only disagreements are removals whose fixed
    point adds control points: the fit on the candidate mesh fails, the fit on the
    algorithm's final mesh succeeds."""
    agree, disagree = Counter(), []
    for surf, anchors in _oracle_cases():
        p = sample_params(surf, 1200, seed=1)
        for a in anchors:
            try:
                names = removal_candidates(surf, a)
            except tsplines.RemovalError:
                continue  # corner anchor
            for name in names:
                res = remove(surf, a, topology=name)
                fit_ok = _candidate_fits(surf, a.index, name, p)
                if res.removable:
                    check_exact(surf, res)
                if fit_ok == res.removable:
                    agree[fit_ok] += 1
                else:
                    disagree.append((a.index, name, fit_ok, res))
    ORACLE_STATS.update(agree)
    ORACLE_STATS["disagree"] += len(disagree)
    for index, name, fit_ok, res in disagree:
        assert not fit_ok and res.removable and res.added, (index, name)
        assert _fit_residual(res.surface, res.surface.tmesh, sample_params(res.surface, 1200, seed=1)) < 1e-10
    # measured (docs/removal.md): 174 + 315 agreements, 1 disagreement (seed 258: the
    # removal of (4, 5) adds (4, 7) and (5, 7))
    assert (agree[True], agree[False], len(disagree)) == MEASURED_ORACLE, (agree, len(disagree))


MEASURED_ORACLE = (174, 315, 1)


def test_least_squares_oracle_disagrees_where_points_are_added(one_blas_thread):
    """The documented disagreement: the Fig. 5 removal is exact only because the fixed
    point adds a control point, so the candidate mesh itself cannot represent the
    surface; the final mesh can."""
    _, refined = rc.fig5_surface()
    p = sample_params(refined, 1500, seed=1)
    res = remove(refined, rc.FIG5_REMOVE, topology="drop-stem")
    assert res.removable and res.added
    on_candidate = _fit_residual(refined, _candidate_mesh(refined, rc.FIG5_REMOVE, "drop-stem"), p)
    on_final = _fit_residual(refined, res.surface.tmesh, p)
    assert on_candidate > 1e-7 and on_final < 1e-12


# ====================================================================== 10. bad input
@pytest.fixture
def fig4_surface():
    return _fig4_redundant(True)[1]


def _snapshot(surface):
    return (surface.tmesh, surface.tmesh.horizontal.copy(), surface.tmesh.vertical.copy(),
            surface.control_points.copy(), surface.weights.copy())


def _unchanged(surface, snap):
    mesh, h, v, cp, w = snap
    assert surface.tmesh is mesh and surface.tmesh == mesh
    assert np.array_equal(surface.tmesh.horizontal, h) and np.array_equal(surface.tmesh.vertical, v)
    assert np.array_equal(surface.control_points, cp) and np.array_equal(surface.weights, w)
    assert not surface.control_points.flags.writeable and not surface.weights.flags.writeable


@pytest.mark.parametrize("anchor, fragment", [
    ((7, 8), "not an anchor"),           # on an edge, no vertex
    ((0, 0), "not an anchor"),           # outside the anchor region
    ((99, 3), "not an anchor"),
    ((-1, 5), "not an anchor"),
    ("ab", "expected an Anchor or an index pair"),
    ((1.0, 2.0), "expected an Anchor or an index pair"),
    ((True, 5), "expected an Anchor or an index pair"),
    ((5, 5, 5), "expected an Anchor or an index pair"),
    (None, "expected an Anchor or an index pair"),
    (tsplines.Anchor((6, 7), (F(1), F(1))), "does not belong"),
])
def test_bad_anchor(fig4_surface, anchor, fragment):
    snap = _snapshot(fig4_surface)
    for fn in (remove, removal_candidates, tsplines.is_removable):
        with pytest.raises(tsplines.AnchorError, match=fragment):
            fn(fig4_surface, anchor)
    _unchanged(fig4_surface, snap)


@pytest.mark.parametrize("anchor", [(2, 2), (3, 3), (2, 11), (12, 3), (11, 12), (3, 12)])
def test_corner_anchor(fig4_surface, anchor):
    snap = _snapshot(fig4_surface)
    for fn in (remove, removal_candidates):
        with pytest.raises(tsplines.RemovalError, match="corner anchor"):
            fn(fig4_surface, anchor)
    _unchanged(fig4_surface, snap)


@pytest.mark.parametrize("tol", [float("nan"), -1.0, -1e-300, float("inf"), -float("inf"), "abc", [1e-3]])
def test_bad_tol(fig4_surface, tol):
    snap = _snapshot(fig4_surface)
    with pytest.raises(tsplines.RemovalError, match="tol must be"):
        remove(fig4_surface, rc.FIG4_PR, tol=tol)
    _unchanged(fig4_surface, snap)


@pytest.mark.parametrize("anchor, topology, fragment", [
    (rc.FIG4_PR, "drop-all", "topology must be 'auto' or one of"),
    (rc.FIG4_PR, None, "topology must be 'auto' or one of"),
    (rc.FIG4_PR, "drop-horizontal", "does not apply"),       # a T-junction
    (rc.FIG4_PR, "drop-boundary", "does not apply"),
    ((6, 6), "drop-stem", "does not apply"),                 # a crossing
    ((6, 6), "drop-through", "does not apply"),
    ((2, 6), "drop-vertical", "does not apply"),             # a boundary anchor
])
def test_bad_topology(fig4_surface, anchor, topology, fragment):
    snap = _snapshot(fig4_surface)
    with pytest.raises(tsplines.RemovalError, match=fragment):
        remove(fig4_surface, anchor, topology=topology)
    _unchanged(fig4_surface, snap)


@pytest.mark.parametrize("anchor", [rc.FIG4_PR, (6, 6), (2, 6), (6, 3)])
def test_every_topology_name_applies_or_raises(fig4_surface, anchor):
    kinds = {rc.FIG4_PR: ("drop-stem", "drop-through"), (6, 6): ("drop-horizontal", "drop-vertical"),
             (2, 6): ("drop-boundary",), (6, 3): ("drop-boundary",)}[anchor]
    assert set(removal_candidates(fig4_surface, anchor)) <= set(kinds)
    for name in TOPOLOGIES:
        if name in kinds:
            res = remove(fig4_surface, anchor, topology=name)
            assert res.topology == name and res.candidates == kinds
        else:
            with pytest.raises(tsplines.RemovalError, match="does not apply"):
                remove(fig4_surface, anchor, topology=name)


def test_invalid_candidate_is_a_result_not_an_error():
    """A topology that applies to the anchor but leaves an invalid mesh: not removable,
    with the reason (the stem of the Fig. 5 point cannot be turned into a through line)."""
    _, refined = rc.fig5_surface()
    snap = _snapshot(refined)
    res = remove(refined, rc.FIG5_REMOVE, topology="drop-through")
    assert not res.removable and res.reason.startswith("topology 'drop-through' is not valid")
    assert res.deviation_bound == math.inf and res.surface is None
    _unchanged(refined, snap)


def test_input_never_mutated(fig4_surface):
    snap = _snapshot(fig4_surface)
    for a in fig4_surface.anchors:
        try:
            names = removal_candidates(fig4_surface, a)
        except tsplines.RemovalError:
            continue
        for name in names:
            remove(fig4_surface, a, topology=name)
            remove(fig4_surface, a, topology=name, tol=1e-3)
    _unchanged(fig4_surface, snap)


@pytest.mark.parametrize("target", ["_Remover.run", "_Remover.reverse_pass", "_Remover.violation1_pass",
                                    "_Remover.assemble", "_finish_removal"])
def test_failure_midway_leaves_the_input_alone(fig4_surface, monkeypatch, target):
    import tsplines.removal as removal_mod
    snap = _snapshot(fig4_surface)

    def boom(*args, **kwargs):
        raise RuntimeError("injected failure")
    if "." in target:
        cls, attr = target.split(".")
        monkeypatch.setattr(getattr(removal_mod, cls), attr, boom)
    elif hasattr(removal_mod, target):
        monkeypatch.setattr(removal_mod, target, boom)
    else:
        pytest.fail(f"tsplines.removal has no {target}")
    with pytest.raises(RuntimeError, match="injected failure"):
        remove(fig4_surface, rc.FIG4_PR).surface  # the new surface is built on first use
    _unchanged(fig4_surface, snap)
    monkeypatch.undo()
    res = remove(fig4_surface, rc.FIG4_PR)  # and it still works afterwards
    check_exact(fig4_surface, res)
    _unchanged(fig4_surface, snap)


def _placed(surface, shift=0.0, scale=1.0):
    return surface.with_control_points(np.asarray(surface.control_points) * scale + shift,
                                       surface.weights)


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
@pytest.mark.parametrize("size, removable", [(1e-15, True), (1e-13, True), (3e-12, False)])
def test_round_off_threshold_of_exact_removal(size, removable, scale):
    """tol=None accepts residues at round-off level of the local geometry and never one
    above 1e-12 of its spread (tsplines.exactness): a perturbation of the removed point,
    in units of the local spread, shows where the line is, in any units."""
    base, surf = _fig4_redundant(False)
    surf = _placed(surf, scale=scale)
    k = surf.position(rc.FIG4_PR)
    (term,) = remove(surf, rc.FIG4_PR).residue_terms
    near = surf.control_points[list(term.combination)]
    spread = float(np.linalg.norm(near - near.mean(axis=0), axis=1).max())
    cp = surf.control_points.copy()
    cp[k, 0] += size * spread / 10 if size == 1e-13 else size * spread
    res = remove(surf.with_control_points(cp, surf.weights), rc.FIG4_PR)
    assert res.removable == removable
    if removable:
        check_exact(surf, res)


@pytest.mark.parametrize("shift, scale", [(1e3, 1.0), (1e6, 1.0), (1e9, 1.0), (1e6, 1e3),
                                          (0.0, 1e-12), (0.0, 1e12), (-1e12, 1e6)])
@pytest.mark.parametrize("rational", [False, True])
def test_exact_verdicts_do_not_depend_on_placement(shift, scale, rational):
    """The same verdicts, bounds (relative to the size) and removed surfaces wherever the
    model sits and whatever its units; a genuine residue stays one."""
    base, surf = _fig4_redundant(rational)
    k = surf.position(rc.FIG4_PR)
    cp = surf.control_points.copy()
    cp[k] += 1e-4 * np.array([0.3, -0.2, 0.5])  # above the resolution at 1e9
    bumped = surf.with_control_points(cp, surf.weights)
    for case, want in ((surf, True), (bumped, False)):
        at_origin = remove(case, rc.FIG4_PR)
        placed = _placed(case, shift, scale)
        res = remove(placed, rc.FIG4_PR)
        assert res.removable == at_origin.removable == want, res.reason
        size = float(np.linalg.norm(np.ptp(placed.control_points, axis=0)))
        if want:
            # the bound is honest and at round-off of the size (or of the resolution)
            resolution = 64 * float(np.spacing(np.abs(placed.control_points).max()))
            assert res.deviation_bound <= 1e-13 * size + resolution
            p = sample_params(placed, 500, seed=5)
            moved = np.abs(placed.evaluate(p) - res.surface.evaluate(p)).max()
            assert moved <= 1e-12 * size + resolution
            assert res.surface.tmesh == at_origin.surface.tmesh
        else:
            assert "residue is not zero" in res.reason


def test_coordinates_too_coarse_for_the_spread_cannot_decide():
    """A model of size 2e-3 at 1e12 (float spacing 1.2e-4): the residue cannot be told
    from zero; the answer is "not removable" with that reason, never a silent change."""
    base, surf = _fig4_redundant(False)
    placed = _placed(surf, shift=1e12, scale=1e-3)
    res = remove(placed, rc.FIG4_PR)
    assert not res.removable and res.surface is None
    assert "cannot decide" in res.reason and "resolution" in res.reason


def test_new_surface_is_built_once_on_first_use(fig4_surface):
    res = remove(fig4_surface, rc.FIG4_PR)
    assert res.removable and callable(res._surface)  # the decision did not build it
    first = res.surface
    assert first is res.surface and isinstance(first, tsplines.TSpline)
    check_exact(fig4_surface, res)


def test_removal_result_pickles_with_its_surface(fig4_surface):
    import pickle
    res = remove(fig4_surface, rc.FIG4_PR)
    back = pickle.loads(pickle.dumps(res))
    assert back.removable and isinstance(back._surface, tsplines.TSpline)
    np.testing.assert_array_equal(back.surface.control_points, res.surface.control_points)
    assert back.surface.tmesh == res.surface.tmesh
