"""Local edits derive the new mesh's tables from the old mesh's instead of rebuilding
them: its local tables (:mod:`tsplines.tables`, labels and ropes) at once, its arrays on
first use from those local tables. All must equal what a fresh mesh with the same
segments computes, after every insertion and removal."""

from fractions import Fraction as F
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from tsplines import TMesh
from tsplines import rope as rope_module
from tsplines.testing import random_tspline

# tables seeded by local edits; _support_reach may be an upper bound (a search window)
EXACT = ("_flags_grid_sparse", "_vertex_keys", "anchor_indices", "_crossings",
         "anchor_knot_indices")


def _fresh(mesh: TMesh) -> TMesh:
    return TMesh(mesh.s_knots, mesh.t_knots, mesh.horizontal, mesh.vertical)


def _from_local_tables(mesh: TMesh) -> TMesh:
    """A mesh whose arrays are built from ``mesh``'s local tables only (``mesh`` itself
    is not touched when it has them: no pending derivation runs)."""
    return TMesh._derived(mesh.s_knots, mesh.t_knots, mesh.local_tables())  # else from its arrays


def assert_local_tables_match(mesh: TMesh):
    """The local tables of ``mesh`` describe the mesh a fresh build of their segments
    gives: anchors, knot quintuples, crossings; the reach bounds the true one."""
    local = _from_local_tables(mesh)
    fresh = TMesh(mesh.s_knots, mesh.t_knots, local.horizontal, local.vertical)
    assert not fresh.validate()
    for name in ("anchor_indices", "anchor_knot_indices", "_crossings"):
        got, want = getattr(local, name), getattr(fresh, name)
        got = got if isinstance(got, tuple) else (got,)
        want = want if isinstance(want, tuple) else (want,)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w, err_msg=name)
    reach, true = local._support_reach, fresh._support_reach
    assert reach[0] >= true[0] and reach[1] >= true[1]
    return fresh


def assert_tables_match(mesh: TMesh):
    """Both the local tables and the arrays (patched from the parent's on first use)."""
    local_fresh = assert_local_tables_match(mesh)
    mesh.anchor_indices  # noqa: B018 -- runs the pending derivation, if any
    fresh = _fresh(mesh)
    assert fresh == local_fresh
    seeded = [name for name in EXACT if name in mesh.built_tables()]
    for name in seeded:
        got, want = getattr(mesh, name), getattr(fresh, name)
        got = got if isinstance(got, tuple) else (got,)
        want = want if isinstance(want, tuple) else (want,)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w, err_msg=name)
    if "_support_reach" in mesh.built_tables():
        reach, true = mesh._support_reach, fresh._support_reach
        assert reach[0] >= true[0] and reach[1] >= true[1]
    return seeded


def _edge_point(surface, rng, new_value: bool):
    S = sorted(set(surface.tmesh.s_knots))
    T = sorted(set(surface.tmesh.t_knots))
    if new_value:
        other = F(int(rng.integers(1, 256)), 256)
    if rng.random() < 0.5:
        s = S[int(rng.integers(1, len(S) - 1))]
        t = other if new_value else T[int(rng.integers(1, len(T) - 1))]
        return s, t
    t = T[int(rng.integers(1, len(T) - 1))]
    s = other if new_value else S[int(rng.integers(1, len(S) - 1))]
    return s, t


@given(seed=st.integers(0, 10_000), steps=st.integers(2, 8), arrays=st.booleans(),
       pieces=st.booleans())
def test_tables_after_insertions_and_removals(seed, steps, arrays, pieces):
    """``arrays``: check (and so build) every mesh's arrays, then the next edit patches
    them; otherwise only the local tables, so a chain of edits never builds arrays.
    ``pieces``: ropes keep their pieces however short (as on large meshes)."""
    with mock.patch.object(rope_module, "SMALL", 0 if pieces else rope_module.SMALL):
        _edits(seed, steps, arrays)


def _edits(seed, steps, arrays):
    rng = np.random.default_rng(seed)
    current = random_tspline(7, 7, 3, seed=seed, removals=int(rng.integers(0, 6)))
    current.tmesh.anchor_knot_indices  # the tables a first edit patches
    for _ in range(steps):
        if rng.random() < 0.65:
            try:
                res = tsplines.insert(current, *_edge_point(current, rng, rng.random() < 0.4))
            except tsplines.RefinementError:
                continue
            new = res.surface
        else:
            anchors = current.anchors if arrays else None
            k = int(rng.integers(len(current)))
            index = anchors[k].index if arrays else current.anchor(k).index
            try:
                res = tsplines.remove(current, index)
            except tsplines.RemovalError:  # a fixed corner anchor
                continue
            if not res.removable:
                continue
            new = res.surface
        (assert_tables_match if arrays else assert_local_tables_match)(new.tmesh)
        current = new
    # the surfaces keep evaluating like a freshly built one
    fresh = tsplines.TSpline(_fresh(current.tmesh), current.control_points, current.weights)
    p = np.random.default_rng(seed).uniform(0.05, 0.95, size=(50, 2))
    (s0, s1), (t0, t1) = current.domain
    p = np.column_stack([float(s0) + p[:, 0] * float(s1 - s0), float(t0) + p[:, 1] * float(t1 - t0)])
    np.testing.assert_allclose(current.evaluate(p), fresh.evaluate(p), rtol=0, atol=1e-13)


def test_a_new_knot_line_shifts_every_table():
    surf = random_tspline(8, 8, 3, seed=3, removals=4)
    mesh = surf.tmesh
    mesh.anchor_knot_indices
    for value, axis in ((F(1, 3), 0), (F(2, 7), 1)):
        new, _ = mesh.with_s_line(value) if axis == 0 else mesh.with_t_line(value)
        assert not set(EXACT) & new.built_tables()  # nothing the size of the mesh yet
        assert_tables_match(new)
        # each array is built on its own, by the one builder every mesh uses: reading
        # anchor_indices builds the point-pass arrays it needs, not the knot quintuples
        assert {"_flags_grid_sparse", "_vertex_keys", "anchor_indices"} <= new.built_tables()
        assert not {"_crossings", "anchor_knot_indices"} & new.built_tables()
        new.crossing_tables(), new.anchor_knot_indices  # the rest, compared below
        assert set(EXACT) <= set(assert_tables_match(new))


def test_edits_patch_the_tables_and_report_where_anchors_went():
    surf = random_tspline(8, 8, 3, seed=11, removals=5)
    surf.tmesh.anchor_knot_indices
    res = tsplines.insert(surf, *_first_insertable(surf))
    new = res.surface.tmesh
    assert not set(EXACT) & new.built_tables()  # nothing the size of the mesh yet
    assert_tables_match(new)
    # matrix (built on demand from the splice) maps the old anchors to the new ones
    mat = res.matrix
    assert mat.shape == (len(new.anchor_indices), len(surf.tmesh.anchor_indices))
    np.testing.assert_allclose(mat @ surf.homogeneous_control_points,
                               res.surface.homogeneous_control_points, atol=1e-13)
    untouched = np.flatnonzero(np.diff(mat.indptr) == 1)
    assert len(untouched) > len(new.anchor_indices) // 2


def _first_insertable(surf):
    rng = np.random.default_rng(0)
    for _ in range(200):
        s, t = _edge_point(surf, rng, True)
        try:
            tsplines.insert(surf, s, t)
        except tsplines.RefinementError:
            continue
        return s, t
    pytest.fail("no insertable point found")


@pytest.mark.parametrize("k", [1, 5, 40, 4000])  # 4000 points take the prefix-sum path
def test_anchors_supporting_matches_brute_force(k):
    rng = np.random.default_rng(k)
    for seed in range(5):
        mesh = random_tspline(12, 12, 3, seed=seed, removals=10).tmesh
        pts = np.column_stack([rng.integers(0, mesh.M + 1, k), rng.integers(0, mesh.N + 1, k)])
        si, ti = mesh.anchor_knot_indices
        want = np.flatnonzero(((si[:, 0, None] <= pts[None, :, 0]) & (pts[None, :, 0] <= si[:, 4, None])
                               & (ti[:, 0, None] <= pts[None, :, 1])
                               & (pts[None, :, 1] <= ti[:, 4, None])).any(axis=1))
        np.testing.assert_array_equal(np.sort(mesh.anchors_supporting(pts)), want)


@pytest.mark.parametrize("pieces", [False, True])
def test_anchors_overlapping_matches_brute_force(pieces):
    """The one support query (LocalTables) on constructed meshes and on meshes made by
    insertions (tables derived, ropes in pieces)."""
    rng = np.random.default_rng(7)
    with mock.patch.object(rope_module, "SMALL", 0 if pieces else rope_module.SMALL):
        for seed in range(4):
            surf = random_tspline(10, 10, 3, seed=seed, removals=8)
            meshes = [surf.tmesh]
            for _ in range(3):
                try:
                    surf = tsplines.insert(surf, *_edge_point(surf, rng, True)).surface
                except tsplines.RefinementError:
                    continue
                meshes.append(surf.tmesh)
            for mesh in meshes:
                si, ti = _fresh(mesh).anchor_knot_indices
                for _ in range(10):
                    i0, i1 = np.sort(rng.integers(0, mesh.M + 1, 2))
                    j0, j1 = np.sort(rng.integers(0, mesh.N + 1, 2))
                    want = np.flatnonzero((si[:, 0] <= i1) & (si[:, 4] >= i0)
                                          & (ti[:, 0] <= j1) & (ti[:, 4] >= j0))
                    got = mesh.anchors_overlapping((int(i0), int(i1), int(j0), int(j1)))
                    np.testing.assert_array_equal(np.sort(got), want)


def test_workspace_flags_agree_with_edge_queries_and_the_mesh():
    from tsplines.validity import DOWN, LEFT, RIGHT, UP
    from tsplines.workspace import Workspace
    for seed in range(12):
        mesh = random_tspline(9, 9, 3, seed=seed, removals=14).tmesh
        ws = Workspace(mesh)
        for i in range(mesh.M + 1):
            for j in range(mesh.N + 1):
                assert ws.flags(i, j) == mesh.edge_flags(i, j)
        rng = np.random.default_rng(seed)
        for _ in range(3):
            j, a = int(rng.integers(4, mesh.N - 3)), int(rng.integers(3, mesh.M - 5))
            ws.remove_h(j, a, a + 1)
        ws.add_v(int(rng.integers(4, mesh.M - 3)), 3, mesh.N - 3)
        for i in range(mesh.M + 1):
            for j in range(mesh.N + 1):
                want = ((LEFT if ws.has_h(i - 1, j) else 0) | (RIGHT if ws.has_h(i, j) else 0)
                        | (DOWN if ws.has_v(i, j - 1) else 0) | (UP if ws.has_v(i, j) else 0))
                assert ws.flags(i, j) == want


def test_answers_do_not_depend_on_which_tables_exist():
    """Every mesh answers through one builder per table (knot inference and anchor
    queries from its LocalTables, the point-pass arrays from its segments): the order in
    which its tables are built changes no answer, and a mesh made by an edit answers
    like the same mesh built afresh."""
    surf = random_tspline(9, 9, 3, seed=5, removals=10)
    mesh = surf.tmesh
    pts = [(i, j) for i in range(2, mesh.M - 1) for j in range(2, mesh.N - 1)]

    def answers(m):
        si, ti = m.knot_indices(pts)
        return (si.tolist(), ti.tolist(), [m.anchor_position(*p) for p in pts],
                m.anchor_indices.tolist(), m.without_empty_lines() == m)

    before = answers(mesh)
    assert mesh.has_local_tables()  # the knot and anchor queries read them, on every mesh
    mesh.local_tables()
    assert mesh.has_local_tables() and answers(mesh) == before
    arrays_first = _fresh(mesh)  # whole-mesh arrays read before the tables exist
    arrays_first.anchor_indices, arrays_first.crossing_tables()
    assert answers(arrays_first) == before == answers(_from_local_tables(mesh))
    new = tsplines.insert(surf, *_first_insertable(surf)).surface.tmesh
    assert new.has_local_tables() and not {"anchor_indices", "_crossings"} & new.built_tables()
    assert answers(new) == answers(_fresh(new))


@settings(max_examples=30, derandomize=True, deadline=None)
@given(count=st.integers(1, 300), halvings=st.lists(st.integers(0, 10_000), max_size=40),
       data=st.randoms(use_true_random=False))
def test_label_lookup_is_searchsorted(count, halvings, data):
    """The label -> index conversion of the tables (a lookup table while the labels are
    spread evenly enough, else a search) equals ``searchsorted`` in the labels, for
    fresh labels and after new lines halve gaps again and again (as with_line does)."""
    from tsplines.tables import LabelIndex, _labels, label_lookup
    labels = _labels(count)
    for h in halvings:  # a new line in the middle of a gap, while there is one
        k = h % max(len(labels) - 1, 1)
        if len(labels) > 1 and labels[k + 1] - labels[k] >= 2:
            labels = np.insert(labels, k + 1, (labels[k] + labels[k + 1]) // 2)
    q = np.array([data.choice(labels.tolist()) for _ in range(50)], dtype=np.int64)
    index = LabelIndex(labels, labels[:1])
    np.testing.assert_array_equal(index.indices(0, q), labels.searchsorted(q))
    np.testing.assert_array_equal(index.indices(0, q.reshape(10, 5)),
                                  labels.searchsorted(q).reshape(10, 5))
    got = label_lookup(labels)
    if got is not None:  # exact on every label
        shift, table = got
        index = labels >> shift if table is None else table[labels >> shift]
        np.testing.assert_array_equal(index, np.arange(len(labels)))
    if not halvings:  # fresh labels: the index is the shifted label
        assert got is not None and got[1] is None


def test_label_lookup_falls_back_to_a_search_for_uneven_labels():
    from tsplines.tables import LabelIndex, label_lookup
    labels = np.array([0, 1, 3, 1 << 29], dtype=np.int64)  # smallest gap 1, largest 2**29
    assert label_lookup(labels) is None
    index = LabelIndex(labels, labels)
    np.testing.assert_array_equal(index.indices(1, labels[::-1]), [3, 2, 1, 0])
    labels = np.array([0, 4, 6, 8], dtype=np.int64)  # a halved gap: a table, not the shift
    shift, table = label_lookup(labels)
    assert shift == 1 and table is not None
    np.testing.assert_array_equal(LabelIndex(labels, labels).indices(0, [8, 0, 6, 4]),
                                  [3, 0, 2, 1])


def test_a_mesh_given_by_its_tables_answers_like_one_given_by_its_segments():
    """One builder per table: a full grid known only by its LocalTables (as an edit
    makes) gives the same grid quintuples, anchors, flags and knot answers."""
    knots = [0, 0, 0, 0, 1, 2, 3, 4, 5, 5, 5, 5]
    grid = TMesh.from_grid(knots, knots[:-1] + [6])
    tabled = _from_local_tables(grid)
    assert not {"_h", "_v"} & tabled.built_tables()
    for a, b in zip(tabled.grid_knot_indices(), grid.grid_knot_indices()):
        np.testing.assert_array_equal(a, b)
    assert tabled == grid and tabled.anchor_count == grid.anchor_count
    for name in EXACT:
        got, want = getattr(tabled, name), getattr(grid, name)
        for g, w in zip(got if isinstance(got, tuple) else (got,),
                        want if isinstance(want, tuple) else (want,)):
            np.testing.assert_array_equal(g, w, err_msg=name)
    assert tabled.t_junctions() == grid.t_junctions() == []
