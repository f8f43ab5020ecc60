"""T-mesh topology: normalisation, vertices, anchors, T-junctions, extensions, validation."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from tsplines import Defect, Extension, TMesh, TMeshError
from tsplines.testing import random_tmesh
from tsplines.validity import DOWN, LEFT, RIGHT, UP

S, T = ref.HAND_S, ref.HAND_T
GRID = TMesh.from_grid(S, T)


def kinds_and_locations(mesh):
    return [(d.kind, d.location) for d in mesh.validate()]


# ---------------------------------------------------------------- construction
class TestConstruction:
    def test_segments_are_merged_and_oriented(self):
        mesh = TMesh(S, T, [(j, 0, 11) for j in range(12)] + [(4, 3, 1), (4, 11, 5)],
                     [(i, 11, 0) for i in range(12)] + [(3, 2, 6), (3, 6, 9)])
        assert mesh == GRID
        assert mesh.horizontal.tolist() == [[j, 0, 11] for j in range(12)]
        assert mesh.vertical.tolist() == [[i, 0, 11] for i in range(12)]

    def test_touching_segments_merge_gaps_do_not(self):
        mesh = TMesh(S, T, [(4, 0, 3), (4, 3, 5), (4, 6, 11)], [])
        assert mesh.horizontal.tolist() == [[4, 0, 5], [4, 6, 11]]

    def test_knots_are_exact(self):
        mesh = TMesh([0, 0, 0, 0, 0.1, "1/3", Fraction(1, 2), 1, 1, 1, 1], T, [], [])
        assert mesh.s_knots[4] == Fraction(1, 10)
        assert mesh.s_knots[5] == Fraction(1, 3)
        assert all(isinstance(x, Fraction) for x in mesh.s_knots + mesh.t_knots)
        assert mesh.M == 10 and mesh.N == 11
        assert GRID.domain == ((0, 5), (0, 8))

    def test_read_only_and_hashable(self):
        mesh = ref.hand_mesh_stem()
        for arr in (mesh.horizontal, mesh.vertical, mesh.vertices, mesh.anchor_indices):
            with pytest.raises(ValueError):
                arr[0, 0] = 99
        assert hash(mesh) == hash(ref.hand_mesh_stem()) and mesh == ref.hand_mesh_stem()
        assert mesh != GRID and len({mesh, ref.hand_mesh_stem(), GRID}) == 2
        assert "63 anchors" in repr(mesh)

    def test_input_lists_are_not_mutated(self):
        h = [[j, 11, 0] for j in range(12)]
        v = [[i, 0, 11] for i in range(12)]
        s = list(S)
        h0, v0 = [list(x) for x in h], [list(x) for x in v]
        TMesh(s, T, h, v)
        assert h == h0 and v == v0 and s == S

    def test_edge_flags(self):
        mesh = ref.hand_mesh_stem()
        assert mesh.edge_flags(5, 5) == LEFT | RIGHT | DOWN
        assert mesh.edge_flags(5, 6) == LEFT | RIGHT
        assert mesh.edge_flags(5, 7) == LEFT | RIGHT | UP
        assert mesh.edge_flags(4, 4) == 15
        assert mesh.edge_flags(0, 0) == RIGHT | UP
        # outside the index range: nothing (no aliasing with points of the next column)
        assert mesh.edge_flags(4, 12) == 0 and mesh.edge_flags(-1, 3) == 0 and mesh.edge_flags(12, 0) == 0


# ---------------------------------------------------------------- vertices, anchors, T-junctions
class TestHandTopology:
    def test_grid(self):
        assert len(GRID.vertices) == 12 * 12
        assert len(GRID.anchor_indices) == (11 - 3) * (11 - 3)
        assert GRID.t_junctions() == [] and GRID.extensions() == []
        assert GRID.is_analysis_suitable()

    def test_stem(self):
        mesh = ref.hand_mesh_stem()
        assert mesh.is_valid()
        vx = {tuple(p) for p in mesh.vertices.tolist()}
        assert len(vx) == 144 - 1 and (5, 6) not in vx and (5, 5) in vx and (5, 7) in vx
        assert len(mesh.anchor_indices) == 63
        assert mesh.anchor_position(5, 6) is None
        assert mesh.anchor_position(2, 2) == 0 and mesh.anchor_position(9, 9) == 62
        # (5, 5): the missing edge points up; (5, 7): down
        assert mesh.t_junctions() == [((5, 5), UP), ((5, 7), DOWN)]
        assert mesh.extensions() == [Extension((5, 5), "t", 5, 4, 7), Extension((5, 7), "t", 5, 5, 8)]
        assert mesh.crossing_extensions() == [] and mesh.is_analysis_suitable()

    def test_anchors_lexicographic_and_in_region(self):
        mesh = ref.hand_mesh_crossing()
        a = mesh.anchor_indices.tolist()
        assert a == sorted(a)
        assert all(2 <= i <= 9 and 2 <= j <= 9 for i, j in a)
        assert len(a) == 64  # every T-junction is a vertex, no point lost

    def test_strip(self):
        mesh = ref.hand_mesh_strip()
        assert mesh.t_junctions() == [((4, 4), UP), ((4, 6), DOWN)]
        assert len(mesh.anchor_indices) == 63 and mesh.anchor_position(4, 5) is None


class TestExtensionsAndAS:
    def test_non_as_hand_worked(self):
        mesh = ref.hand_mesh_crossing()
        assert mesh.is_valid()
        assert mesh.t_junctions() == [((5, 6), RIGHT), ((6, 6), LEFT), ((7, 4), UP), ((7, 5), DOWN)]
        h1 = Extension((5, 6), "s", 6, 4, 7)  # missing +s: si[1]..si[4] = 4..7
        h2 = Extension((6, 6), "s", 6, 4, 7)  # missing -s: si[0]..si[3] = 4..7
        v1 = Extension((7, 4), "t", 7, 3, 6)  # missing +t: ti[1]..ti[4] = 3..6
        v2 = Extension((7, 5), "t", 7, 3, 6)  # missing -t: ti[0]..ti[3] = 3..6
        assert mesh.extensions() == [h1, h2, v1, v2]
        # they only touch at (7, 6): closed segments make that a crossing
        assert mesh.crossing_extensions() == [(h1, v1), (h1, v2), (h2, v1), (h2, v2)]
        assert not mesh.is_analysis_suitable()

    def test_as_contrast(self):
        mesh = ref.hand_mesh_crossing_as()
        assert mesh.is_valid()
        assert mesh.extensions()[2:] == [Extension((7, 3), "t", 7, 2, 5),
                                         Extension((7, 4), "t", 7, 2, 5)]
        assert mesh.crossing_extensions() == [] and mesh.is_analysis_suitable()

    def test_second_non_as_case(self):
        # row 5 cut between columns 4 and 5, column 6 cut between rows 6 and 7
        mesh = GRID.without_segments(horizontal=[(5, 4, 5)], vertical=[(6, 6, 7)])
        assert mesh.is_valid()
        assert mesh.t_junctions() == [((4, 5), RIGHT), ((5, 5), LEFT), ((6, 6), UP), ((6, 7), DOWN)]
        h1, h2 = Extension((4, 5), "s", 5, 3, 6), Extension((5, 5), "s", 5, 3, 6)
        v1, v2 = Extension((6, 6), "t", 6, 5, 8), Extension((6, 7), "t", 6, 5, 8)
        assert mesh.extensions() == [h1, h2, v1, v2]
        assert mesh.crossing_extensions() == [(h1, v1), (h1, v2), (h2, v1), (h2, v2)]
        assert not mesh.is_analysis_suitable()
        # one column further right the row-5 extension stops short of column 7: AS
        mesh = GRID.without_segments(horizontal=[(5, 4, 5)], vertical=[(7, 6, 7)])
        assert mesh.extensions()[0] == h1 and mesh.is_analysis_suitable()


@settings(max_examples=30)
@given(seed=st.integers(0, 10**6), n_s=st.integers(5, 9), n_t=st.integers(5, 9),
       removals=st.integers(0, 20))
def test_topology_equals_brute_force(seed, n_s, n_t, removals):
    mesh = random_tmesh(n_s, n_t, seed=seed, removals=removals, multiplicities=(1, 2))
    H, V, M, N = ref.mesh_topology(mesh)
    assert [tuple(p) for p in mesh.vertices.tolist()] == ref.brute_vertices(H, V, M, N)
    assert [tuple(p) for p in mesh.anchor_indices.tolist()] == ref.brute_anchors(H, V, M, N)
    names = {LEFT: "left", RIGHT: "right", DOWN: "down", UP: "up"}
    delta = {"left": (-1, 0), "right": (1, 0), "down": (0, -1), "up": (0, 1)}
    interior = []
    for (i, j), miss in ref.brute_t_junctions(H, V, M, N):
        di, dj = delta[miss]
        if 2 <= min(i, i + di) and max(i, i + di) <= M - 2 and 2 <= min(j, j + dj) and max(j, j + dj) <= N - 2:
            interior.append(((i, j), miss))
    assert [(p, names[b]) for p, b in mesh.t_junctions()] == interior
    # crossing pairs by brute force over the extension list
    ext = mesh.extensions()
    pairs = [(h, v) for h in ext if h.direction == "s" for v in ext if v.direction == "t"
             if h.start <= v.line <= h.stop and v.start <= h.line <= v.stop]
    assert sorted(mesh.crossing_extensions()) == sorted(pairs)
    assert mesh.is_analysis_suitable() == (not pairs)


def test_random_meshes_include_as_and_non_as():
    flags = {random_tmesh(7, 7, seed=s, removals=6).is_analysis_suitable() for s in range(30)}
    assert flags == {True, False}


# ---------------------------------------------------------------- validation
class TestValidation:
    def assert_defects(self, mesh, expected):
        found = kinds_and_locations(mesh)
        assert found == expected
        assert mesh.is_valid() == (not expected)
        if expected:
            with pytest.raises(TMeshError) as info:
                mesh.check()
            assert info.value.defects == tuple(mesh.validate())
            assert all(isinstance(d, Defect) for d in info.value.defects)
            assert "invalid T-mesh" in str(info.value)
            assert mesh.validate()[0].message in str(info.value)
        else:
            assert mesh.check() is mesh

    def test_valid_hand_meshes(self):
        for mesh in (GRID, ref.hand_mesh_stem(), ref.hand_mesh_crossing(),
                     ref.hand_mesh_crossing_as(), ref.hand_mesh_strip()):
            self.assert_defects(mesh, [])

    def test_dangling_edge(self):
        mesh = GRID.without_segments(horizontal=[(6, 4, 7)], vertical=[(5, 6, 7)])
        self.assert_defects(mesh, [("dangling", (5, 6))])
        d = mesh.validate()[0]
        assert "dangling edge" in d.message and "(5, 6)" in d.message and str(d) == d.message

    def test_l_corner(self):
        mesh = GRID.without_segments(horizontal=[(6, 4, 5)], vertical=[(5, 6, 7)])
        self.assert_defects(mesh, [("corner", (5, 6))])
        assert "L-shaped corner at index point (5, 6)" in mesh.validate()[0].message

    def test_non_monotone_knots(self):
        mesh = TMesh.from_grid([0, 0, 0, 0, 2, 1, 3, 4, 5, 5, 5, 5], T)
        self.assert_defects(mesh, [("knots", ("S", 5))])
        assert "S decreases at index 5: 2 > 1" in mesh.validate()[0].message

    def test_unclamped_knots(self):
        mesh = TMesh.from_grid(S, [0, 0, 0, 1, 2, 3, 4, 5, 6, 6, 6, 6])
        self.assert_defects(mesh, [("knots", ("T", 3))])
        assert "T is not clamped at the start" in mesh.validate()[0].message
        mesh = TMesh.from_grid([0, 0, 0, 0, 1, 2, 3, 4, 5, 5, 5, 6], T)
        self.assert_defects(mesh, [("knots", ("S", 8))])
        assert "S is not clamped at the end" in mesh.validate()[0].message
        mesh = TMesh.from_grid([0, 0, 0, 0, 0, 2, 3, 4, 5, 5, 5, 5], T)
        self.assert_defects(mesh, [("knots", ("S", 4))])
        assert "start multiplicity above 4" in mesh.validate()[0].message

    def test_interior_multiplicity_four(self):
        mesh = TMesh.from_grid([0, 0, 0, 0, 1, 2, 2, 2, 2, 5, 5, 5, 5], T)
        self.assert_defects(mesh, [("knots", ("S", 8))])
        assert "repeats the interior value 2 more than 3 times (at index 8)" in mesh.validate()[0].message
        # multiplicity 5: still one defect for the run
        mesh = TMesh.from_grid([0, 0, 0, 0, 1, 2, 2, 2, 2, 2, 5, 5, 5, 5], T)
        assert kinds_and_locations(mesh) == [("knots", ("S", 8))]
        # multiplicity 3 is fine
        assert TMesh.from_grid([0, 0, 0, 0, 1, 2, 2, 2, 5, 5, 5, 5], T).is_valid()

    def test_too_short_knot_vector(self):
        mesh = TMesh([0, 0, 0, 1, 1, 1], T, [], [])
        assert kinds_and_locations(mesh) == [("knots", ("S", None))]
        assert "S has 6 values" in mesh.validate()[0].message
        with pytest.raises(TMeshError, match="at least 8"):
            mesh.domain

    def test_segment_outside_the_index_range(self):
        mesh = GRID.with_segments(horizontal=[(5, 0, 14)])
        self.assert_defects(mesh, [("range", ("horizontal", 5, 0, 14))])
        assert "horizontal segment on row 5 from 0 to 14 lies outside the index range" in mesh.validate()[0].message
        mesh = GRID.with_segments(vertical=[(12, 0, 3)])
        self.assert_defects(mesh, [("range", ("vertical", 12, 0, 3))])
        mesh = TMesh(S, T, [(-1, 0, 3)] + [(j, 0, 11) for j in range(12)], GRID.vertical)
        self.assert_defects(mesh, [("range", ("horizontal", -1, 0, 3))])
        # a huge index is reported, not expanded into unit edges (constructor and edits)
        with pytest.raises(TMeshError, match=r"horizontal segment #0 = \(5, 0, 1000000000000000\): index too large"):
            TMesh(S, T, [(5, 0, 10**15)], [])
        huge = 10**8
        mesh = TMesh(S, T, list(GRID.horizontal) + [(5, 0, huge)], GRID.vertical)
        self.assert_defects(mesh, [("range", ("horizontal", 5, 0, huge))])
        mesh = GRID.with_segments(vertical=[(3, -huge, 2)])
        self.assert_defects(mesh, [("range", ("vertical", 3, -huge, 2))])
        # edits keep the out-of-range segments aside
        again = mesh.without_segments(horizontal=[(5, 4, 5)]).with_segments(horizontal=[(5, 4, 5)])
        assert again == mesh and again.validate() == mesh.validate()
        assert mesh != GRID

    def test_incomplete_frame_line(self):
        mesh = GRID.without_segments(vertical=[(2, 4, 5)])
        self.assert_defects(mesh, [("frame", ("column", 2))])
        assert "frame column 2 must be a complete vertical line from row 0 to 11" in mesh.validate()[0].message
        # the domain boundary lines (3 and M-3) are frame lines too
        mesh = GRID.without_segments(horizontal=[(8, 5, 6)])
        self.assert_defects(mesh, [("frame", ("row", 8))])

    def test_t_junction_into_the_strip(self):
        # row 5 cut inside the zero-width strip s = 0 (columns 2..3)
        mesh = GRID.without_segments(horizontal=[(5, 2, 3)])
        self.assert_defects(mesh, [("strip", (2, 5)), ("strip", (3, 5))])
        # column 5 starting on the boundary row 3 (no edge across the strip below)
        mesh = GRID.without_segments(vertical=[(5, 0, 3)])
        self.assert_defects(mesh, [("strip", (5, 3))])
        assert "zero-width boundary strip" in mesh.validate()[0].message

    def test_several_defects_all_reported(self):
        mesh = TMesh([0, 0, 0, 0, 2, 1, 3, 4, 5, 5, 5, 5], T, GRID.horizontal,
                     GRID.without_segments(vertical=[(2, 4, 5)]).vertical
                     ).without_segments(horizontal=[(6, 4, 7)], vertical=[(5, 6, 7)])
        found = kinds_and_locations(mesh)
        assert found == [("knots", ("S", 5)), ("frame", ("column", 2)), ("dangling", (5, 6))]
        with pytest.raises(TMeshError) as info:
            mesh.check()
        assert [d.kind for d in info.value.defects] == ["knots", "frame", "dangling"]

    def test_segments_must_be_integer_triples(self):
        for bad, fragment in [([(1, 2)], r"horizontal segment #0 = \(1, 2\) has 2 entries"),
                              ([(1.5, 0, 3)], "indices must be integers"),
                              ([(True, 0, 3)], "indices must be integers"),
                              ([(3, 4, 4)], "zero length"),
                              ([3], "is not a .line, start, stop. triple"),
                              (7, "must be a sequence")]:
            with pytest.raises(TMeshError, match=fragment):
                TMesh(S, T, bad, [])

    @settings(max_examples=20)
    @given(seed=st.integers(0, 10**6), removals=st.integers(0, 20))
    def test_random_meshes_are_valid(self, seed, removals):
        mesh = random_tmesh(7, 6, seed=seed, removals=removals, multiplicities=(1, 2, 3))
        assert mesh.validate() == [] and mesh.is_valid() and mesh.check() is mesh


# ---------------------------------------------------------------- edits return new objects
class TestEdits:
    def test_without_and_with_segments_round_trip(self):
        cut = GRID.without_segments(vertical=[(5, 5, 7)])
        assert cut.vertical[cut.vertical[:, 0] == 5].tolist() == [[5, 0, 5], [5, 7, 11]]
        assert cut == ref.hand_mesh_stem()
        assert cut.with_segments(vertical=[(5, 5, 7)]) == GRID
        assert GRID.vertical.tolist() == [[i, 0, 11] for i in range(12)]  # unchanged

    def test_with_s_line(self):
        mesh, idx = ref.hand_mesh_stem().with_s_line(Fraction(3))
        assert idx == 7 and mesh.M == 12
        assert mesh.s_knots[6:9] == (2, 3, 4)
        assert mesh.horizontal.tolist() == [[j, 0, 12] for j in range(12)]
        # the old column 7 became 8; the new column 7 is empty; column 5 still cut
        assert mesh.vertical[mesh.vertical[:, 0] == 7].tolist() == []
        assert mesh.vertical[mesh.vertical[:, 0] == 8].tolist() == [[8, 0, 11]]
        assert mesh.vertical[mesh.vertical[:, 0] == 5].tolist() == [[5, 0, 5], [5, 7, 11]]
        mesh, idx = GRID.with_s_line(2)  # after the equal values S[5] = S[6] = 2
        assert idx == 7 and mesh.s_knots[5:8] == (2, 2, 2)
        with pytest.raises(TMeshError, match="strictly inside the domain"):
            GRID.with_t_line(8)

    def test_with_t_line(self):
        mesh, idx = GRID.with_t_line("1/2")
        assert idx == 4 and mesh.t_knots[3:6] == (0, Fraction(1, 2), 2)
        assert mesh.vertical.tolist() == [[i, 0, 12] for i in range(12)]
        assert mesh.horizontal[:, 0].tolist() == [0, 1, 2, 3] + list(range(5, 13))
