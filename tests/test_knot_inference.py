"""Knot inference (docs/theory.md section 2): ray casting on indices.

The fast ``TMesh.knot_indices`` (binary search in sorted crossing tables) is checked against
a brute-force walker (``reference.brute_knot_indices``: unit steps over the set of unit
edges) on random meshes, and against quintuples worked out by hand on small meshes.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from tsplines import TMesh, TMeshError
from tsplines.testing import random_tmesh

S, T = ref.HAND_S, ref.HAND_T


def quintuples(mesh, point):
    si, ti = mesh.knot_indices([point])
    return si[0].tolist(), ti[0].tolist()


def values(mesh, point):
    s, t = mesh.local_knots(*point)
    assert all(isinstance(x, Fraction) for x in s + t)
    return [int(x) if x.denominator == 1 else x for x in s], [int(x) if x.denominator == 1 else x for x in t]


# ---------------------------------------------------------------- hand-worked quintuples
class TestHandStem:
    """Column 5 is cut between rows 5 and 7 (``reference.hand_mesh_stem``)."""

    mesh = ref.hand_mesh_stem()

    def test_stem_ending_on_the_ray_row_counts(self):
        # ray from (4, 5) toward +s: the stem of column 5 *ends* at (5, 5): closed segment
        assert quintuples(self.mesh, (4, 5)) == ([2, 3, 4, 5, 6], [3, 4, 5, 6, 7])
        assert values(self.mesh, (4, 5)) == ([0, 0, 1, 2, 2], [0, 2, 3, 5, 6])
        # and from the other side, the stem of the upper part ends at (5, 7)
        assert quintuples(self.mesh, (6, 7))[0] == [4, 5, 6, 7, 8]

    def test_ray_through_a_face(self):
        # (5, 6) is on no vertical edge: the rays along row 6 run through the face
        assert quintuples(self.mesh, (4, 6)) == ([2, 3, 4, 6, 7], [4, 5, 6, 7, 8])
        assert values(self.mesh, (4, 6)) == ([0, 0, 1, 2, 4], [2, 3, 5, 6, 8])
        assert quintuples(self.mesh, (6, 6)) == ([3, 4, 6, 7, 8], [4, 5, 6, 7, 8])
        assert values(self.mesh, (6, 6)) == ([0, 1, 2, 4, 5], [2, 3, 5, 6, 8])

    def test_index_not_value(self):
        # S[5] == S[6] == 2: the quintuple is by index; (5, 5) skips no line
        assert quintuples(self.mesh, (5, 5)) == ([3, 4, 5, 6, 7], [3, 4, 5, 6, 7])
        assert values(self.mesh, (5, 5)) == ([0, 1, 2, 2, 4], [0, 2, 3, 5, 6])
        assert quintuples(self.mesh, (5, 7)) == ([3, 4, 5, 6, 7], [5, 6, 7, 8, 9])
        assert values(self.mesh, (5, 7)) == ([0, 1, 2, 2, 4], [3, 5, 6, 8, 8])

    def test_vertical_rays_cross_rows_regardless_of_the_cut(self):
        # the ray up column 5 from (5, 5) meets rows 6 and 7 (horizontal edges there)
        assert quintuples(self.mesh, (5, 5))[1] == [3, 4, 5, 6, 7]

    def test_point_that_is_not_a_vertex(self):
        # knot_indices accepts any index point, e.g. the non-vertex (5, 6)
        assert quintuples(self.mesh, (5, 6)) == ([3, 4, 5, 6, 7], [4, 5, 6, 7, 8])


class TestHandStrip:
    """Zero-width boundary strip at s = 0 (columns 0..3) with a cut column 4."""

    mesh = ref.hand_mesh_strip()

    def test_plain_boundary_anchors(self):
        # row 4: the tensor-product pattern [0,0,0,0,s4] and [0,0,0,s4,s5]
        assert quintuples(self.mesh, (2, 4))[0] == [0, 1, 2, 3, 4]
        assert values(self.mesh, (2, 4))[0] == [0, 0, 0, 0, 1]
        assert quintuples(self.mesh, (3, 4))[0] == [1, 2, 3, 4, 5]
        assert values(self.mesh, (3, 4))[0] == [0, 0, 0, 1, 2]

    def test_boundary_anchors_skip_the_cut_column(self):
        # row 5: column 4 has no edge at (4, 5), the rays go on to columns 5 and 6
        assert quintuples(self.mesh, (2, 5)) == ([0, 1, 2, 3, 5], [3, 4, 5, 6, 7])
        assert values(self.mesh, (2, 5))[0] == [0, 0, 0, 0, 2]
        assert quintuples(self.mesh, (3, 5)) == ([1, 2, 3, 5, 6], [3, 4, 5, 6, 7])
        assert values(self.mesh, (3, 5))[0] == [0, 0, 0, 2, 2]

    def test_two_anchors_with_equal_values(self):
        anchors = [tuple(a) for a in self.mesh.anchor_indices.tolist()]
        assert (2, 5) in anchors and (3, 5) in anchors and (4, 5) not in anchors
        assert self.mesh.local_knots(2, 5)[0][2] == self.mesh.local_knots(3, 5)[0][2] == 0

    def test_corner_anchor(self):
        assert values(self.mesh, (2, 2)) == ([0, 0, 0, 0, 1], [0, 0, 0, 0, 2])
        assert values(self.mesh, (8, 8)) == ([2, 4, 5, 5, 5], [5, 6, 8, 8, 8])
        assert values(self.mesh, (9, 9)) == ([4, 5, 5, 5, 5], [6, 8, 8, 8, 8])


class TestHandCrossing:
    mesh = ref.hand_mesh_crossing()

    def test_quintuples(self):
        assert quintuples(self.mesh, (5, 6))[0] == [3, 4, 5, 6, 7]
        assert quintuples(self.mesh, (6, 6))[0] == [4, 5, 6, 7, 8]
        assert quintuples(self.mesh, (7, 4))[1] == [2, 3, 4, 5, 6]
        assert quintuples(self.mesh, (7, 5))[1] == [3, 4, 5, 6, 7]
        # (6, 5) ray up column 6: (6, 6) lies on row 6 (unit 6..7): counts
        assert quintuples(self.mesh, (6, 5))[1] == [3, 4, 5, 6, 7]


def test_tensor_grid_windows():
    """A full grid: the local knot vector of anchor i is the window S[i-2..i+2]."""
    mesh = TMesh.from_grid(S, T)
    si, ti = mesh.knot_indices()
    anchors = mesh.anchor_indices
    assert len(anchors) == (mesh.M - 3) * (mesh.N - 3)
    assert (si == anchors[:, :1] + np.arange(-2, 3)).all()
    assert (ti == anchors[:, 1:] + np.arange(-2, 3)).all()


def test_default_points_are_the_anchors():
    mesh = ref.hand_mesh_stem()
    si, ti = mesh.knot_indices()
    si2, ti2 = mesh.knot_indices(mesh.anchor_indices)
    assert (si == si2).all() and (ti == ti2).all() and len(si) == len(mesh.anchor_indices)


def test_points_outside_the_index_range():
    mesh = ref.hand_mesh_stem()
    for p in [(-1, 4), (12, 4), (4, -1), (4, 12)]:
        with pytest.raises(TMeshError, match=r"outside the index range \[0, 11\] x \[0, 11\]"):
            mesh.knot_indices([p])


def test_invalid_mesh_rays_fail_with_location():
    # no frame at all: only the rows, rays along s meet nothing
    mesh = TMesh(S, T, [(j, 0, 11) for j in range(12)], [])
    with pytest.raises(TMeshError, match=r"index point \(2, 0\).*along s"):
        mesh.knot_indices([(2, 0)])


# ---------------------------------------------------------------- brute force on random meshes
@settings(max_examples=40)
@given(seed=st.integers(0, 10**6), n_s=st.integers(4, 9), n_t=st.integers(4, 9),
       removals=st.integers(0, 25), mult=st.sampled_from([(1,), (1, 2, 3), (2, 3)]))
def test_knot_indices_equal_brute_force(seed, n_s, n_t, removals, mult):
    mesh = random_tmesh(n_s, n_t, seed=seed, removals=removals, multiplicities=mult)
    assert mesh.is_valid()
    H, V, M, N = ref.mesh_topology(mesh)
    # anchors first (the default), then every index point of the anchor region
    anchors = [tuple(p) for p in mesh.anchor_indices.tolist()]
    assert anchors == ref.brute_anchors(H, V, M, N)
    si, ti = mesh.knot_indices()
    bsi, bti = ref.brute_knot_indices(H, V, M, N, anchors)
    np.testing.assert_array_equal(si, bsi)
    np.testing.assert_array_equal(ti, bti)
    pts = [(i, j) for i in range(2, M - 1) for j in range(2, N - 1)]
    si, ti = mesh.knot_indices(pts)
    bsi, bti = ref.brute_knot_indices(H, V, M, N, pts)
    np.testing.assert_array_equal(si, bsi)
    np.testing.assert_array_equal(ti, bti)
    # quintuples are strictly increasing indices, centred on the point
    assert (np.diff(si, axis=1) > 0).all() and (np.diff(ti, axis=1) > 0).all()


@settings(max_examples=15)
@given(seed=st.integers(0, 10**6))
def test_brute_force_on_explicit_segments(seed):
    """The brute force also works from the raw (unmerged, unoriented) input segments."""
    rng = np.random.default_rng(seed)
    mesh = random_tmesh(7, 7, seed=seed, removals=10)
    # split every maximal segment at a random point and reverse some: same mesh
    h, v = [], []
    for src, dst in ((mesh.horizontal, h), (mesh.vertical, v)):
        for line, a, b in src.tolist():
            c = int(rng.integers(a, b + 1))
            for x, y in ((a, c), (c, b)):
                if x != y:
                    dst.append((line, y, x) if rng.random() < 0.5 else (line, x, y))
    again = TMesh(mesh.s_knots, mesh.t_knots, h, v)
    assert again == mesh
    H, V = ref.unit_edges(h, v)
    si, ti = again.knot_indices()
    bsi, bti = ref.brute_knot_indices(H, V, mesh.M, mesh.N, again.anchor_indices.tolist())
    assert (si == bsi).all() and (ti == bti).all()
