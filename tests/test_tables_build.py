"""The persistent tables of a mesh built directly from its segments
(:meth:`tsplines.tables.LocalTables.from_segments`: one vectorised pass, knot quintuples
inferred per block of anchors on first read) against tables built the old way from
brute-force topology (tests/reference.py): the crossing tables, segments, anchors, knot
quintuples and reach, on random T-meshes (dense and sparse point passes), after random
edits, and block by block as queries read them."""

from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import reference as ref
from mesh_cases import random_edit
import tsplines
from tsplines import TMesh, mesh_arrays
from tsplines.rope import Deferred
from tsplines.tables import LocalTables
from tsplines.testing import random_tmesh
from tsplines.workspace import Workspace

PASSES = {"dense": 10 ** 9, "sparse": 0}  # mesh_arrays.DENSE: always / never the dense grid


def brute_tables(mesh: TMesh) -> dict:
    """Everything the tables hold, in index space, by brute force (the old way: from
    the mesh's unit edges, vertices and ray walks)."""
    H, V, M, N = ref.mesh_topology(mesh)
    on_v = {(i, j) for i, j in V} | {(i, j + 1) for i, j in V}
    on_h = {(i, j) for j, i in H} | {(i + 1, j) for j, i in H}
    anchors = sorted(ref.brute_anchors(H, V, M, N))
    si, ti = ref.brute_knot_indices(H, V, M, N, anchors)
    reach = ((int((si[:, 2] - si[:, 0]).max()), int((si[:, 4] - si[:, 2]).max()))
             if len(anchors) else (0, 0))
    return {"vrow": sorted(on_v, key=lambda p: (p[1], p[0])), "hcol": sorted(on_h),
            "horizontal": mesh.horizontal.tolist(), "vertical": mesh.vertical.tolist(),
            "anchors": anchors, "si": si.tolist(), "ti": ti.tolist(), "reach": reach}


def table_view(tab: LocalTables) -> dict:
    """The same from the tables (labels converted to indices)."""
    def points(rope, major_first_is_col):
        keys = rope.array()[2:-2]
        a, b = keys >> 31, keys & ((1 << 31) - 1)
        if major_first_is_col:
            return list(zip(tab.cl.searchsorted(a).tolist(), tab.rl.searchsorted(b).tolist()))
        return list(zip(tab.cl.searchsorted(b).tolist(), tab.rl.searchsorted(a).tolist()))
    k = np.arange(len(tab))
    si, ti = tab.quintuples(k)
    return {"vrow": points(tab.vrow, False), "hcol": points(tab.hcol, True),
            "horizontal": tab.segments(True).tolist(), "vertical": tab.segments(False).tolist(),
            "anchors": [tuple(p) for p in tab.anchor_points(k).tolist()],
            "si": si.tolist(), "ti": ti.tolist(), "reach": tuple(tab.reach)}


def assert_matches(got: dict, want: dict, exact_reach: bool = True):
    for name in want:
        if name == "reach":
            if exact_reach:
                assert got[name] == want[name]
            else:  # an edit keeps an upper bound
                assert got[name][0] >= want[name][0] and got[name][1] >= want[name][1]
        else:
            assert [tuple(x) for x in got[name]] == [tuple(x) for x in want[name]], name


def _mesh(seed: int) -> TMesh:
    rng = np.random.default_rng(seed)
    return random_tmesh(int(rng.integers(5, 11)), int(rng.integers(5, 11)), seed=seed,
                        removals=int(rng.integers(0, 25)),
                        multiplicities=(1, 1, 2) if seed % 3 == 0 else (1,))


def _direct(mesh: TMesh) -> LocalTables:
    return LocalTables.from_segments(mesh.M, mesh.N, mesh.horizontal, mesh.vertical)


@pytest.mark.parametrize("kind", sorted(PASSES))
@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10 ** 6))
def test_tables_from_segments_equal_the_brute_force_ones(kind, seed):
    mesh = _mesh(seed)
    with mock.patch.object(mesh_arrays, "DENSE", PASSES[kind]):
        tab = _direct(mesh)
        assert_matches(table_view(tab), brute_tables(mesh))
        # the point pass behind TMesh.validate: the same flags either way
        keys, bits = mesh_arrays.point_flags(mesh.M, mesh.N, mesh.horizontal, mesh.vertical)
    H, V, M, N = ref.mesh_topology(mesh)
    want = {}
    for i in range(M + 1):
        for j in range(N + 1):
            b = ref.edge_bits(H, V, i, j)
            if any(b):
                want[i * (N + 1) + j] = b[0] * 1 | b[1] * 2 | b[2] * 4 | b[3] * 8
    assert keys.tolist() == list(want) and bits.tolist() == list(want.values())


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10 ** 6), edits=st.integers(1, 5), sessions=st.integers(1, 3))
def test_tables_after_random_edits_equal_the_brute_force_ones(seed, edits, sessions):
    """Edits derive the tables from the base's (LocalTables.edited), sharing its deferred
    blocks; each result equals the brute-force tables and a direct build of its segments,
    and the blocks still deferred are filled with the same rows afterwards."""
    rng = np.random.default_rng(seed)
    mesh = _mesh(seed)
    with mock.patch("tsplines.tables.DEFERRED_BLOCK", 4):  # many blocks on a small mesh
        for _ in range(sessions):
            ws = Workspace(mesh)
            for _ in range(edits):
                random_edit(ws, rng)
            new, _ = ws.edited()
            if new.validate():
                continue
            tab = new.local_tables()
            want = brute_tables(TMesh(new.s_knots, new.t_knots, tab.segments(True),
                                      tab.segments(False)))
            assert_matches(table_view(tab), want, exact_reach=False)
            assert_matches(table_view(_direct(new)), want)
            mesh = new
    assert_matches(table_view(mesh.local_tables()), brute_tables(mesh), exact_reach=False)


def test_quintuples_are_inferred_per_block_as_queries_read_them():
    """A support query fills only the blocks of its column window; every filled block
    equals brute force, and an edit shares the blocks it does not touch."""
    mesh = random_tmesh(30, 30, seed=5, removals=60)
    with mock.patch("tsplines.tables.DEFERRED_BLOCK", 16):
        tab = _direct(mesh)
    n_blocks = tab.si.n_pieces
    assert n_blocks > 8 and tab.si.n_deferred() == n_blocks == tab.ti.n_deferred()
    got = tab.supporting([(15, 15)])
    assert 0 < tab.si.n_deferred() < n_blocks - 2  # a window, not the whole mesh
    H, V, M, N = ref.mesh_topology(mesh)
    anchors = ref.brute_anchors(H, V, M, N)
    si, ti = ref.brute_knot_indices(H, V, M, N, anchors)
    inside = [k for k in range(len(anchors))
              if si[k, 0] <= 15 <= si[k, 4] and ti[k, 0] <= 15 <= ti[k, 4]]
    assert got.tolist() == inside
    filled = [k for k, p in zip(range(len(tab.si.pieces)), tab.si.pieces)
              if not (type(p) is Deferred and p._value is None)]
    for k in filled:
        lo, hi = tab.si.starts[k], tab.si.starts[k + 1]
        np.testing.assert_array_equal(tab.cl.searchsorted(tab.si.window(lo, hi)), si[lo:hi])
    # the rest, on demand, from the same rule
    qs, qt = tab.quintuples(np.arange(len(tab)))
    np.testing.assert_array_equal(qs, si)
    np.testing.assert_array_equal(qt, ti)
    assert tab.si.n_deferred() == 0 == tab.ti.n_deferred()


def test_a_fresh_mesh_uses_the_direct_build():
    mesh = random_tmesh(9, 9, seed=2, removals=10)
    tab = mesh.local_tables()
    assert tab.si.n_deferred() == tab.si.n_pieces  # nothing inferred up front
    assert_matches(table_view(tab), brute_tables(mesh))


@pytest.mark.parametrize("rational", [False, True])
def test_homogeneous_rows_equal_the_array_rows(rational):
    """The rows a removal decision reads (TSpline.homogeneous_rows, here always the row
    view) are the rows of homogeneous_control_points, bit for bit: on a surface with
    arrays, before and after the array is built, and on one made by a local edit."""
    import tsplines
    from tsplines.surface import HomogeneousRows
    from tsplines.testing import random_tspline
    surf = random_tspline(8, 8, 3, seed=7, rational=rational, removals=6)
    m = surf.tmesh
    edited = tsplines.insert(surf, m.s_knots[5], (m.t_knots[5] + m.t_knots[6]) / 2).surface
    with mock.patch.object(HomogeneousRows, "ARRAY_UP_TO", 0):
        for s in (tsplines.TSpline(surf.tmesh, surf.control_points,
                                   surf.weights if rational else None), edited):
            rows = s.homogeneous_rows()
            assert isinstance(rows, HomogeneousRows)
            n = len(s)
            keys = np.array([[0, 3], [n - 1, -2]])
            got = np.array([rows[k] for k in range(-n, n)])
            picked = rows[keys]
            want = s.homogeneous_control_points  # built only now
            assert rows.shape == want.shape
            np.testing.assert_array_equal(got, np.concatenate([want, want]))
            np.testing.assert_array_equal(picked, want[keys])
            assert s.homogeneous_rows() is want  # once built, the array itself


def test_point_flags_of_touching_or_overlapping_segments():
    """Segments of one line that touch or overlap (not maximal) give the flags of their
    union, like the maximal ones (the dense pass steps aside for them)."""
    mesh = random_tmesh(7, 7, seed=3, removals=8)
    want = mesh_arrays.point_flags(mesh.M, mesh.N, mesh.horizontal, mesh.vertical)

    def split(segs):
        out = []
        for line, a, b in segs.tolist():
            if b - a >= 2:
                c = (a + b) // 2
                out += [(line, a, c), (line, c - (line % 2), b)]  # touching or overlapping
            else:
                out.append((line, a, b))
        return np.array(sorted(out), dtype=np.int64)
    for kind in sorted(PASSES):
        with mock.patch.object(mesh_arrays, "DENSE", PASSES[kind]):
            got = mesh_arrays.point_flags(mesh.M, mesh.N, split(mesh.horizontal),
                                           split(mesh.vertical))
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


def test_anchor_point_is_the_row_of_anchor_indices():
    """TMesh.anchor_point (read from the tables on a mesh made by an edit) gives the rows
    of anchor_indices, negative positions included; out of range is an IndexError."""
    import tsplines
    from tsplines.testing import random_tspline
    surf = random_tspline(8, 8, 3, seed=7, removals=6)
    m = surf.tmesh
    new = tsplines.insert(surf, m.s_knots[5], (m.t_knots[5] + m.t_knots[6]) / 2).surface.tmesh
    for mesh in (m, new):
        n = len(mesh.local_tables())
        got = [mesh.anchor_point(k) for k in range(-n, n)]
        want = [tuple(p) for p in mesh.anchor_indices.tolist()]
        assert got == want + want
        for bad in (n, -n - 1):
            with pytest.raises(IndexError):
                mesh.anchor_point(bad)


@settings(max_examples=200, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.integers(-5, 5), st.integers(-8, 8), st.integers(-8, 8)),
                max_size=30))
def test_maximal_segments_merge_like_unit_edges(raw):
    """``mesh_arrays.maximal_segments`` (sort and merge) gives the segments that merging
    the unit edges gives, overlapping, touching, empty and reversed segments included."""
    segs = np.array(raw, dtype=np.int64).reshape(-1, 3)
    got = mesh_arrays.maximal_segments(segs)
    units = mesh_arrays.unit_edges(segs[segs[:, 1] < segs[:, 2]])
    want = []
    for line, pos in units.tolist():
        if want and want[-1][0] == line and want[-1][2] == pos:
            want[-1][2] = pos + 1
        else:
            want.append([line, pos, pos + 1])
    np.testing.assert_array_equal(got, np.array(want, dtype=np.int64).reshape(-1, 3))


@settings(max_examples=40, derandomize=True, deadline=None)
@given(st.integers(0, 10_000))
def test_anchor_count_without_the_anchor_array(seed):
    """``TMesh.anchor_count`` (from the vertex keys) is ``len(anchor_indices)``, on meshes
    from segments and on meshes made by an edit, and a surface's constructor reads it
    instead of building the anchor array."""
    from tsplines.testing import random_tmesh
    mesh = random_tmesh(6, 7, seed=seed, removals=seed % 5)
    fresh = TMesh(mesh.s_knots, mesh.t_knots, mesh.horizontal, mesh.vertical)
    n = fresh.anchor_count
    surf = tsplines.TSpline(fresh, np.zeros((n, 2)))
    assert "anchor_indices" not in surf.tmesh.built_tables()
    assert n == len(fresh.anchor_indices) == len(mesh.anchor_indices)
    s, t = surf.tmesh.s_knots, surf.tmesh.t_knots
    for i in range(3, surf.tmesh.M - 2):
        try:
            res = tsplines.insert(surf, s[i], (t[4] + t[5]) / 2)
        except tsplines.RefinementError:
            continue
        edited = res.surface.tmesh
        assert edited.anchor_count == len(edited.anchor_indices) == len(res.surface)
        break
