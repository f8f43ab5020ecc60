"""One set of validity rules (tsplines.validity): the per-point rules that
``TMesh.validate`` and removal's edit checks share, against a brute-force statement of
the rules on unit-edge sets (docs/theory.md section 1, the frame convention), on random
meshes with random unit edges toggled (so that every kind of defect occurs)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from tsplines import TMesh, validity
from tsplines.testing import random_tmesh
from tsplines.workspace import Workspace


def brute_point_defects(H, V, M, N):
    """``{(i, j): kind}`` by the rules in words: one edge ends there (dangling); two
    perpendicular edges meet away from the four domain corners (corner); three edges meet
    and the missing unit edge lies inside a zero-width strip, between lines 2 and 3 or
    M-3 and M-2 (strip)."""
    out = {}
    for i in range(M + 1):
        for j in range(N + 1):
            left, right, down, up = ref.edge_bits(H, V, i, j)
            val = left + right + down + up
            if val == 1:
                out[(i, j)] = "dangling"
            elif val == 2 and not ((left and right) or (down and up)):
                if (i, j) not in ((0, 0), (M, 0), (0, N), (M, N)):
                    out[(i, j)] = "corner"
            elif val == 3 and _missing_unit_in_strip(i, j, left, right, down, M, N):
                out[(i, j)] = "strip"
    return out


def _missing_unit_in_strip(i, j, left, right, down, M, N):
    """The missing unit edge of a valence-3 point lies between lines 2 and 3 or between
    M-3 and M-2 (N-3 and N-2 for a vertical one)."""
    if not left or not right:
        unit = (i - 1, i) if not left else (i, i + 1)
        return unit in ((2, 3), (M - 3, M - 2))
    unit = (j - 1, j) if not down else (j, j + 1)
    return unit in ((2, 3), (N - 3, N - 2))


def _toggled(mesh, rng, count):
    """``mesh``'s segments with ``count`` random unit edges added or taken away."""
    H, V, M, N = ref.mesh_topology(mesh)
    for _ in range(count):
        if rng.random() < 0.5:
            e = (int(rng.integers(0, N + 1)), int(rng.integers(0, M)))
            H ^= {e}
        else:
            e = (int(rng.integers(0, M + 1)), int(rng.integers(0, N)))
            V ^= {e}
    return H, V, M, N


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10**6), removals=st.integers(0, 20), toggles=st.integers(0, 8))
def test_point_rules_equal_brute_force_and_validate(seed, removals, toggles):
    rng = np.random.default_rng(seed)
    mesh = random_tmesh(8, 8, seed=seed, removals=removals)
    H, V, M, N = _toggled(mesh, rng, toggles)
    want = brute_point_defects(H, V, M, N)
    # the rules point by point
    got = {}
    vertices = set(ref.brute_vertices(H, V, M, N))
    for i in range(M + 1):
        for j in range(N + 1):
            left, right, down, up = ref.edge_bits(H, V, i, j)
            bits = (validity.LEFT * left | validity.RIGHT * right | validity.DOWN * down
                    | validity.UP * up)
            kind = validity.point_defect(i, j, bits, M, N)
            if kind is not None:
                got[(i, j)] = kind
            assert validity.is_vertex(bits) == ((i, j) in vertices)
    assert got == want
    # TMesh.validate applies them to every point
    edited = TMesh(mesh.s_knots, mesh.t_knots, [(j, i, i + 1) for j, i in H],
                   [(i, j, j + 1) for i, j in V])
    found = {d.location: d.kind for d in edited.validate()
             if d.kind in ("dangling", "corner", "strip")}
    assert found == want
    # an edit session sees the same bits as the mesh built from its edges
    ws = Workspace(mesh)
    H0, V0, _, _ = ref.mesh_topology(mesh)
    for j, i in sorted(H ^ H0):
        if 3 < i < M - 4:  # away from the strips (a session continues edges across them)
            (ws.add_h if (j, i) in H else ws.remove_h)(j, i, i + 1)
    for i, j in sorted(V ^ V0):
        if 3 < j < N - 4:
            (ws.add_v if (i, j) in V else ws.remove_v)(i, j, j + 1)
    session = {d.location: d.kind for d in ws.to_tmesh().validate()}
    for p in sorted(ws.modified_points):
        assert validity.point_defect(*p, ws.flags(*p), M, N) == session.get(p)


def test_frame_lines_and_complete_lines():
    assert validity.frame_lines(10) == [0, 1, 2, 3, 7, 8, 9, 10]
    assert validity.frame_lines(7) == [0, 1, 2, 3, 4, 5, 6, 7]
    segs = np.array([(0, 0, 5), (1, 0, 2), (1, 3, 5), (2, 0, 4)])
    assert validity.is_complete_line(segs, 0, 5)
    assert not validity.is_complete_line(segs, 1, 5)  # a gap
    assert not validity.is_complete_line(segs, 2, 5)  # short
    assert not validity.is_complete_line(segs, 3, 5)  # absent


def test_across_strip_and_fixed_corners():
    assert validity.across_strip(3, 6, 12) == (2, 6)
    assert validity.across_strip(5, 9, 12) == (5, 10)
    assert validity.across_strip(4, 8, 12) == (4, 8)
    m = n = 12
    fixed = {(i, j) for i in range(m + 1) for j in range(n + 1)
             if validity.is_fixed_corner(i, j, m, n)}
    assert fixed == {(i, j) for i in (2, 3, 9, 10) for j in (2, 3, 9, 10)}


def test_an_edit_of_frame_points_only_derives_the_arrays():
    """An edit whose points all lie outside the anchor region (here: a unit of frame row
    0 taken away) patches the parent's arrays with an empty anchor window."""
    mesh = random_tmesh(7, 7, seed=3, removals=5)
    mesh.anchor_knot_indices  # noqa: B018 -- the arrays the edit patches
    ws = Workspace(mesh)
    ws.remove_h(0, 4, 5)
    new = ws.to_tmesh()
    fresh = TMesh(new.s_knots, new.t_knots, new.horizontal, new.vertical)
    np.testing.assert_array_equal(new.anchor_indices, fresh.anchor_indices)
    kinds = [d.kind for d in new.validate()]
    assert kinds == [d.kind for d in fresh.validate()] == ["frame", "corner", "corner"]
