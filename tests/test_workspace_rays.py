"""Workspaces of one mesh share the base mesh's rays (tsplines.workspace): each workspace,
queried before, between and after its own edits, interleaved with other workspaces of
the same mesh, infers what the row-wise rule gives on its edited mesh built afresh."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import reference as ref
from mesh_cases import random_edit
import tsplines
from tsplines.testing import random_tmesh
from tsplines.workspace import Workspace


def _expected(ws, mesh):
    """``{point: quintuples}`` of the edited mesh by the brute-force rule (tests/reference.py)."""
    rows = {j: ws.row(j) for j in range(ws.N + 1)}
    cols = {i: ws.col(i) for i in range(ws.M + 1)}
    fresh = tsplines.TMesh(mesh.s_knots, mesh.t_knots,
                           [(j, a, b) for j, ivs in rows.items() for a, b in ivs],
                           [(i, a, b) for i, ivs in cols.items() for a, b in ivs])
    H, V, _, _ = ref.mesh_topology(fresh)
    pts = np.array([(i, j) for i in range(3, ws.M - 2) for j in range(3, ws.N - 2)])
    bsi, bti = ref.brute_knot_indices(H, V, ws.M, ws.N, pts)
    return {tuple(p): (tuple(s), tuple(t))
            for p, s, t in zip(pts.tolist(), bsi.tolist(), bti.tolist())}


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10 ** 6), sessions=st.integers(2, 4), edits=st.integers(1, 4))
def test_interleaved_sessions_of_one_mesh_infer_like_fresh_meshes(seed, sessions, edits):
    rng = np.random.default_rng(seed)
    mesh = random_tmesh(9, 9, seed=seed, removals=int(rng.integers(0, 15)))
    wss = [Workspace(mesh) for _ in range(sessions)]
    for step in range(edits + 1):
        for ws in wss:
            want = _expected(ws, mesh)
            # a random half of the points, in a random order (the memos fill unevenly)
            keys = list(want)
            for k in rng.permutation(len(keys))[: len(keys) // 2 + 1]:
                p = keys[int(k)]
                assert ws.infer(*p) == want[p], (step, p)
            if step < edits:
                random_edit(ws, rng)
    # a session started after all of these still sees the base mesh
    fresh = Workspace(mesh)
    want = _expected(fresh, mesh)
    for p, q in want.items():
        assert fresh.infer(*p) == q
