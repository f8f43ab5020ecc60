"""One knot inference (tsplines.inference): the row-wise rule ``quintuples`` (whole-mesh
builds, re-inferred anchors) against the scalar ray ``walk`` (edit sessions), on the
index-keyed tables of ``TMesh`` and the label-keyed ropes of ``LocalTables``, both against
the brute-force walker of ``tests/reference.py`` (docs/theory.md section 2)."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from mesh_cases import random_edit
import tsplines
from tsplines import TMeshError
from tsplines.inference import quintuples, walk
from tsplines.rope import Rope
from tsplines.tables import SHIFT
from tsplines.testing import random_tmesh
from tsplines.workspace import Workspace


def _scalar(table, line, pos, width, index_of=None):
    """The quintuple of one point from four walks."""
    lo = walk(table, line, pos, width, -1, 2, index_of)
    hi = walk(table, line, pos, width, 1, 2, index_of)
    assert len(lo) == 2 and len(hi) == 2
    centre = pos if index_of is None else index_of[pos]
    return [lo[1], lo[0], centre, hi[0], hi[1]]


def _points(mesh):
    """Every index point of the anchor region (anchors or not)."""
    return [(i, j) for i in range(2, mesh.M - 1) for j in range(2, mesh.N - 1)]


def _in_pieces(rope: Rope, cuts: int, rng) -> Rope:
    """The same rows as ``rope`` in several pieces (as after many edits)."""
    arr = rope.array()
    at = np.sort(rng.choice(np.arange(1, len(arr)), size=min(cuts, len(arr) - 1), replace=False))
    return Rope([p.copy() for p in np.split(arr, at)], arr[:0])


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10**6), n_s=st.integers(4, 9), n_t=st.integers(4, 9),
       removals=st.integers(0, 25), mult=st.sampled_from([(1,), (1, 2, 3), (2, 3)]))
def test_rowwise_equals_scalar_equals_brute_force(seed, n_s, n_t, removals, mult):
    mesh = random_tmesh(n_s, n_t, seed=seed, removals=removals, multiplicities=mult)
    pts = _points(mesh)
    H, V, M, N = ref.mesh_topology(mesh)
    bsi, bti = ref.brute_knot_indices(H, V, M, N, pts)
    P = np.array(pts, dtype=np.int64)
    i, j = P[:, 0], P[:, 1]
    m1, n1 = M + 1, N + 1
    # index keys (TMesh)
    vrow, hcol = mesh.crossing_tables()
    np.testing.assert_array_equal(quintuples(vrow, j * m1 + i, j, m1, P, "s"), bsi)
    np.testing.assert_array_equal(quintuples(hcol, i * n1 + j, i, n1, P, "t"), bti)
    for k, (a, b) in enumerate(pts):
        assert _scalar(vrow, b, a, m1) == bsi[k].tolist()
        assert _scalar(hcol, a, b, n1) == bti[k].tolist()
    # label keys (LocalTables), one piece and many pieces
    tab = mesh.local_tables()
    cl, rl = tab.cl, tab.rl
    col_of = {int(x): k for k, x in enumerate(cl.tolist())}
    row_of = {int(x): k for k, x in enumerate(rl.tolist())}
    rng = np.random.default_rng(seed)
    split = (_in_pieces(tab.vrow, 5, rng), _in_pieces(tab.hcol, 5, rng))
    for vt, ht in ((tab.vrow, tab.hcol), split):
        width = 1 << SHIFT
        li, lj = cl[i], rl[j]
        got_s = cl.searchsorted(quintuples(vt, lj * width + li, lj, width, P, "s"))
        got_t = rl.searchsorted(quintuples(ht, li * width + lj, li, width, P, "t"))
        np.testing.assert_array_equal(got_s, bsi)
        np.testing.assert_array_equal(got_t, bti)
        for k, (a, b) in enumerate(pts):
            assert _scalar(vt, int(rl[b]), int(cl[a]), width, col_of) == bsi[k].tolist()
            assert _scalar(ht, int(cl[a]), int(rl[b]), width, row_of) == bti[k].tolist()
    # and the three callers agree with it
    si, ti = mesh.knot_indices(pts)
    np.testing.assert_array_equal(si, bsi)
    np.testing.assert_array_equal(ti, bti)
    si, ti = tab.knot_indices(pts)
    np.testing.assert_array_equal(si, bsi)
    np.testing.assert_array_equal(ti, bti)
    ws = Workspace(mesh)
    for k, p in enumerate(pts):
        assert ws.infer(*p) == (tuple(bsi[k].tolist()), tuple(bti[k].tolist()))


def test_walk_skips_lines_and_stops_at_the_line_end():
    mesh = random_tmesh(6, 6, seed=1, removals=0)  # a grid: columns 0..M on every row
    vrow, _ = mesh.crossing_tables()
    m1 = mesh.M + 1
    assert walk(vrow, 4, 4, m1, 1, 3) == [5, 6, 7]
    assert walk(vrow, 4, 4, m1, 1, 3, skip={5}) == [6, 7, 8]
    assert walk(vrow, 4, 4, m1, -1, 10) == [3, 2, 1, 0]  # the line's first crossing
    assert walk(vrow, 4, mesh.M, m1, 1, 2) == []


def test_a_ray_that_meets_too_few_lines_names_the_point():
    mesh = random_tmesh(6, 6, seed=1, removals=0)
    vrow, _ = mesh.crossing_tables()
    m1 = mesh.M + 1
    P = np.array([[1, 4]])
    with pytest.raises(TMeshError, match=r"index point \(1, 4\).*along s"):
        quintuples(vrow, P[:, 1] * m1 + P[:, 0], P[:, 1], m1, P, "s")


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10**6), edits=st.integers(1, 6), pieces=st.booleans())
def test_edit_sessions_infer_like_a_fresh_mesh(seed, edits, pieces):
    """After edits in a session (edges added and taken away inside the frame), its rays
    (the walk over the base tables plus the edited lines) equal the row-wise rule on the
    edited mesh built afresh."""
    rng = np.random.default_rng(seed)
    mesh = random_tmesh(8, 8, seed=seed, removals=int(rng.integers(0, 15)))
    if pieces:  # the base tables as a long chain of edits leaves them
        tab = mesh.local_tables()
        mesh = tsplines.TMesh._derived(mesh.s_knots, mesh.t_knots, dataclasses.replace(
            tab, vrow=_in_pieces(tab.vrow, 6, rng), hcol=_in_pieces(tab.hcol, 6, rng)))
    ws = Workspace(mesh)
    M, N = mesh.M, mesh.N
    for _ in range(edits):  # pieces inside the frame, so every ray meets two lines
        random_edit(ws, rng)
    rows = {j: ws.row(j) for j in range(N + 1)}
    cols = {i: ws.col(i) for i in range(M + 1)}
    fresh = tsplines.TMesh(mesh.s_knots, mesh.t_knots,
                           [(j, a, b) for j, ivs in rows.items() for a, b in ivs],
                           [(i, a, b) for i, ivs in cols.items() for a, b in ivs])
    H, V, _, _ = ref.mesh_topology(fresh)
    pts = _points(fresh)
    bsi, bti = ref.brute_knot_indices(H, V, M, N, pts)
    si, ti = fresh.knot_indices(pts)
    np.testing.assert_array_equal(si, bsi)
    np.testing.assert_array_equal(ti, bti)
    for k, p in enumerate(pts):
        assert ws.infer(*p) == (tuple(bsi[k].tolist()), tuple(bti[k].tolist()))
