"""Structural sharing behind local edits: ropes (:mod:`tsplines.rope`), the label-keyed
local tables of a mesh (:mod:`tsplines.tables`) and surfaces whose arrays are built from
ropes on first use. Oracles: plain numpy arrays, freshly built meshes, dense surfaces."""

import dataclasses
import pickle
from fractions import Fraction as F
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from tsplines import TMesh, TSpline
from tsplines import rope as rope_module
from tsplines.rope import MAX_PIECES, Rope
from tsplines.testing import max_relative_deviation, random_tspline, sample_params

from test_mesh_tables import assert_local_tables_match, assert_tables_match


# ---------------------------------------------------------------------- ropes
def _sorted_splices(rng, ref, rope, count):
    """Random splices that keep ``ref`` sorted and unique, applied to both."""
    for _ in range(count):
        lo = int(rng.integers(0, len(ref) + 1))
        hi = int(rng.integers(lo, len(ref) + 1))
        left = ref[lo - 1] if lo > 0 else -1000
        right = ref[hi] if hi < len(ref) else 1000
        if right - left < 2:
            continue
        w = np.unique(rng.integers(left + 1, right, int(rng.integers(0, 4))))
        rope = rope.spliced(lo, hi, w)
        ref = np.concatenate([ref[:lo], w, ref[hi:]]).astype(np.int64)
    return ref, rope


def pieces_always():
    """Ropes keep their pieces however short (by default a short rope is one piece), so
    that small test meshes exercise the paths of large ones."""
    return mock.patch.object(rope_module, "SMALL", 0)


@given(seed=st.integers(0, 10_000), edits=st.integers(0, 12), materialise=st.booleans())
def test_rope_reads_like_the_array_it_stands_for(seed, edits, materialise):
    with pieces_always():
        _rope_reads_like_its_array(seed, edits, materialise)


def test_a_short_rope_stays_one_piece():
    rope = Rope.of(np.arange(10)).spliced(3, 5, np.array([100]))
    assert rope.n_pieces == 1
    np.testing.assert_array_equal(rope.array(), [0, 1, 2, 100, 5, 6, 7, 8, 9])


def _rope_reads_like_its_array(seed, edits, materialise):
    rng = np.random.default_rng(seed)
    ref = np.unique(rng.integers(0, 200, int(rng.integers(1, 60)))).astype(np.int64)
    start = Rope.of(ref)
    ref2, rope = _sorted_splices(rng, ref, start, edits)
    np.testing.assert_array_equal(start.array(), ref)  # the original is unchanged
    if materialise:
        rope.array()  # afterwards the rope reads from one piece
    assert len(rope) == len(ref2)
    for key in range(-5, 210, 3):
        for side in ("left", "right"):
            want = int(np.searchsorted(ref2, key, side=side))
            assert rope.search(key, side) == want
            piece, off = rope.cursor(key, side)
            assert rope.starts[piece] + off == want
    keys = np.arange(-5, 210, 2)
    np.testing.assert_array_equal(rope.searchsorted(keys), np.searchsorted(ref2, keys))
    np.testing.assert_array_equal(rope.searchsorted(keys, side="right"),
                                  np.searchsorted(ref2, keys, side="right"))
    if len(ref2):
        pos = rng.integers(0, len(ref2), 17)
        np.testing.assert_array_equal(rope.take(pos), ref2[pos])
        assert int(rope.at(int(pos[0]))) == ref2[pos[0]]
    lo = int(rng.integers(0, len(ref2) + 1))
    hi = int(rng.integers(lo, len(ref2) + 3))
    np.testing.assert_array_equal(rope.window(lo, hi), ref2[lo:hi])
    np.testing.assert_array_equal(rope.array(), ref2)
    assert not rope.array().flags.writeable


def test_rope_rows_and_with_rows():
    base = np.arange(30, dtype=np.float64).reshape(10, 3)
    rope = Rope.of(base).spliced(2, 4, np.full((3, 3), -1.0))
    want = np.concatenate([base[:2], np.full((3, 3), -1.0), base[4:]])
    np.testing.assert_array_equal(rope.array(), want)
    assert rope.row_shape == (3,)
    changed = rope.with_rows([0, 7], np.array([[9.0, 9, 9], [8, 8, 8]]))
    want2 = want.copy()
    want2[[0, 7]] = [[9, 9, 9], [8, 8, 8]]
    np.testing.assert_array_equal(changed.array(), want2)
    np.testing.assert_array_equal(rope.array(), want)  # unchanged
    with pytest.raises(IndexError, match="outside a rope"):
        rope.spliced(5, 40, base[:1])


def test_rope_compacts_when_pieces_pile_up():
    ref = np.arange(0, 100_000, 10, dtype=np.int64)
    rope = Rope.of(ref)
    counts = []
    for k in range(400):  # each splice cuts a piece in two and adds one
        p = 7 + 23 * k
        rope = rope.spliced(p, p + 1, np.array([ref[p] + 1]))
        counts.append(rope.n_pieces)
    assert max(counts) <= MAX_PIECES
    assert min(counts[MAX_PIECES:]) < MAX_PIECES  # it did compact
    want = ref.copy()
    want[7 + 23 * np.arange(400)] += 1
    np.testing.assert_array_equal(rope.array(), want)


def test_rope_adopts_or_copies():
    a = np.arange(5)
    r = Rope.of(a)
    a[0] = 99  # a copy was taken
    assert r.array()[0] == 0
    b = np.arange(5)
    b.flags.writeable = False
    assert Rope.of(b).array() is b


# ---------------------------------------------------------------------- local tables
def _gap(knots):
    """Two neighbouring distinct knot values inside the domain."""
    inner = sorted(set(knots[3:-3]))
    return inner[1], inner[2]


def test_label_gaps_run_out_and_the_tables_are_rebuilt():
    surf = random_tspline(6, 6, 3, seed=4, removals=3)
    mesh = surf.tmesh
    gaps = []
    # halving one gap again and again: 2**30 / 16 lines leaves about 25 halvings
    a, b = _gap(mesh.s_knots)
    for depth in range(1, 40):
        value = a + (b - a) / 2 ** depth
        new, idx = mesh.with_s_line(value)
        gaps.append(new.has_local_tables())
        assert new.s_knots[idx] == value
        assert_local_tables_match(new)
        mesh = new
    assert gaps[0] and not all(gaps)  # some had a gap, at least one was rebuilt
    fresh = TMesh(mesh.s_knots, mesh.t_knots, mesh.horizontal, mesh.vertical)
    assert mesh == fresh


def test_insertions_in_one_gap_stay_exact():
    surf = random_tspline(6, 6, 3, seed=5, removals=2)
    cur = surf
    a, b = _gap(surf.tmesh.s_knots)
    t = _gap(surf.tmesh.t_knots)[0]
    for depth in range(1, 34):  # past the label gap
        res = tsplines.insert(cur, a + (b - a) / 2 ** depth, t, direction="+t")
        cur = res.surface
    params = sample_params(surf, 400, seed=1)
    assert max_relative_deviation(surf, cur, params) < 1e-12
    assert_tables_match(cur.tmesh)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), pieces=st.booleans())
def test_a_chain_of_insertions_builds_no_arrays(seed, pieces):
    """Each insertion starts from the last result; no mesh array is built on the way,
    and the end result matches a fresh build and the original surface."""
    if pieces:
        with pieces_always():
            _chain(seed)
    else:
        _chain(seed)


def _chain(seed):
    rng = np.random.default_rng(seed)
    surf = random_tspline(7, 7, 3, seed=seed, removals=int(rng.integers(0, 6)),
                          rational=bool(seed % 2))
    cur, done = surf, 0
    S = sorted(set(surf.tmesh.s_knots[3:-3]))
    T = sorted(set(surf.tmesh.t_knots[3:-3]))
    for _ in range(30):
        if rng.random() < 0.5:
            s, t = F(int(rng.integers(1, 64)), 64) * (S[-1] - S[0]) + S[0], T[int(rng.integers(1, len(T) - 1))]
        else:
            s, t = S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 64)), 64) * (T[-1] - T[0]) + T[0]
        try:
            res = tsplines.insert(cur, s, t)
        except tsplines.RefinementError:
            continue
        cur, done = res.surface, done + 1
        bulk = {"_flags_grid_sparse", "anchor_indices", "anchor_knot_indices", "_crossings", "_h"}
        assert not bulk & cur.tmesh.built_tables()
        assert "control_points" not in cur.built_arrays()
    if done:
        assert_local_tables_match(cur.tmesh)
        fresh = TSpline(TMesh(cur.tmesh.s_knots, cur.tmesh.t_knots, cur.tmesh.horizontal,
                              cur.tmesh.vertical), cur.control_points, cur.weights)
        params = sample_params(surf, 300, seed=seed)
        np.testing.assert_allclose(cur.evaluate(params), fresh.evaluate(params), rtol=0, atol=1e-13)
        assert max_relative_deviation(surf, cur, params) < 1e-12


# ---------------------------------------------------------------------- surfaces from ropes
def _inserted():
    surf = random_tspline(7, 7, 3, seed=2, removals=3, rational=True)
    s = surf.tmesh.s_knots[5]
    t = (surf.tmesh.t_knots[5] + surf.tmesh.t_knots[6]) / 2
    return surf, tsplines.insert(surf, s, t)


def test_a_surface_from_ropes_reads_like_a_dense_one():
    surf, res = _inserted()
    new = res.surface
    assert "control_points" not in new.built_arrays()
    assert len(new) == len(new.tmesh.anchor_indices) and new.dim == 3
    dense = TSpline(new.tmesh, np.array(new.control_points), np.array(new.weights))
    for name in ("control_points", "weights", "homogeneous_control_points"):
        got = getattr(new, name)
        assert isinstance(got, np.ndarray) and not got.flags.writeable
        # the new homogeneous rows come from the exact combination itself, not from
        # w * (x / w): equal up to that rounding
        np.testing.assert_allclose(got, getattr(dense, name), rtol=1e-15, atol=0)
    np.testing.assert_array_equal(new.control_points, dense.control_points)
    assert new.control_points is new.control_points  # built once
    assert new.built_arrays() == {"control_points", "weights", "homogeneous_control_points"}
    # rows the insertion did not touch are the input's, bit for bit
    mat = res.matrix
    copied = np.flatnonzero((np.diff(mat.indptr) == 1) & (mat.data[mat.indptr[:-1]] == 1.0))
    assert len(copied) > len(new) // 2
    np.testing.assert_array_equal(new.control_points[copied],
                                  surf.control_points[mat.indices[mat.indptr[copied]]])


def test_a_surface_from_ropes_pickles_and_replaces():
    new = _inserted()[1].surface
    back = pickle.loads(pickle.dumps(new))
    np.testing.assert_array_equal(back.control_points, new.control_points)
    np.testing.assert_array_equal(back.weights, new.weights)
    assert back.tmesh == new.tmesh
    moved = dataclasses.replace(new, control_points=new.control_points + 1.0)
    np.testing.assert_array_equal(moved.control_points, new.control_points + 1.0)
    np.testing.assert_array_equal(moved.weights, new.weights)
    other = new.with_control_points(np.zeros_like(new.control_points))
    assert not other.control_points.any()
    assert repr(new).startswith("TSpline(")


def test_a_mesh_from_local_tables_pickles_and_compares():
    mesh = _inserted()[1].surface.tmesh
    back = pickle.loads(pickle.dumps(mesh))
    assert back == mesh and hash(back) == hash(mesh)
    assert not {"_pending", "_hot"} & back.built_tables()
    np.testing.assert_array_equal(back.anchor_indices, mesh.anchor_indices)
