"""A workspace's remembered answers (tsplines.workspace, docs/theory.md section 13.11):
the edge bits and anchor status of a point off the edit are the base mesh's, shared by all
workspaces of the mesh, and those at touched points are forgotten where an edit touches.
Each workspace, queried before, between and after its own edits (and copies made between
them), interleaved with other workspaces of the same mesh, answers what its edited mesh,
built afresh, says."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mesh_cases import random_edit
import tsplines
from tsplines.testing import random_tmesh
from tsplines.workspace import Workspace


def _fresh(ws, mesh) -> tsplines.TMesh:
    rows = {j: ws.row(j) for j in range(ws.N + 1)}
    cols = {i: ws.col(i) for i in range(ws.M + 1)}
    return tsplines.TMesh(mesh.s_knots, mesh.t_knots,
                          [(j, a, b) for j, ivs in rows.items() for a, b in ivs],
                          [(i, a, b) for i, ivs in cols.items() for a, b in ivs])


def _check(ws, mesh, rng) -> int:
    fresh = _fresh(ws, mesh)
    anchors = set(map(tuple, fresh.anchor_indices.tolist()))
    pts = [(i, j) for i in range(ws.M + 1) for j in range(ws.N + 1)]
    for k in rng.permutation(len(pts)):  # a random order: the memos fill unevenly
        i, j = pts[int(k)]
        assert ws.flags(i, j) == fresh.edge_flags(i, j), (i, j)
        assert ws.is_anchor(i, j) == ((i, j) in anchors), (i, j)
    return len(pts)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10 ** 6), sessions=st.integers(2, 3), edits=st.integers(1, 4))
def test_interleaved_sessions_answer_like_fresh_meshes(seed, sessions, edits):
    rng = np.random.default_rng(seed)
    mesh = random_tmesh(9, 9, seed=seed, removals=int(rng.integers(0, 15)))
    wss = [Workspace(mesh) for _ in range(sessions)]
    checked = 0
    for step in range(edits + 1):
        for n, ws in enumerate(list(wss)):
            checked += _check(ws, mesh, rng)
            if step < edits:
                if rng.random() < 0.3:  # a copy goes on separately (it keeps the answers)
                    wss.append(ws.copy())
                random_edit(ws, rng)
    assert checked > 0
    # a session started after all of these still sees the base mesh
    _check(Workspace(mesh), mesh, rng)


def test_an_edit_and_its_undo_give_the_base_answers_back():
    mesh = random_tmesh(9, 9, seed=3, removals=6)
    ws = Workspace(mesh)
    rng = np.random.default_rng(0)
    before = {(i, j): (ws.flags(i, j), ws.is_anchor(i, j))
              for i in range(ws.M + 1) for j in range(ws.N + 1)}
    line = 5
    old = ws.row(line)
    ws.remove_h(line, 3, ws.M - 3)
    _check(ws, mesh, rng)
    for a, b in old:
        ws.add_h(line, a, b)
    assert ws.row(line) == old
    after = {(i, j): (ws.flags(i, j), ws.is_anchor(i, j))
             for i in range(ws.M + 1) for j in range(ws.N + 1)}
    assert after == before
