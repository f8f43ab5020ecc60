"""Surfaces and meshes shared by the Bézier-extraction and export tests."""

import tsplines
from tsplines import testing as tt


def find_seed(predicate, make, limit=200):
    for seed in range(limit):
        obj = make(seed)
        if predicate(obj):
            return obj
    raise AssertionError("no seed found")


AS_SURFACE = find_seed(lambda s: s.tmesh.is_analysis_suitable() and len(s.tmesh.t_junctions()) >= 4,
                       lambda seed: tt.random_tspline(10, 10, seed=seed, removals=5, rational=True))
NON_AS_SURFACE = tt.random_tspline(12, 11, seed=3, removals=20, rational=True,
                                   multiplicities=(1, 1, 2))
# a non-AS mesh on which an extended face is cut by a knot line of a function meeting it
# (found with tt.random_tmesh(9, 10, seed=15, removals=25); written out so that the test
# does not depend on the random generator)
SPLIT_MESH = tsplines.TMesh(
    [0, 0, 0, 0, "1/4", "21/32", "11/16", "51/64", "55/64", 1, 1, 1, 1],
    [0, 0, 0, 0, "9/64", "15/32", "17/32", "45/64", "29/32", "15/16", 1, 1, 1, 1],
    [[0, 0, 12], [1, 0, 12], [2, 0, 12], [3, 0, 12], [4, 0, 4], [4, 9, 12], [5, 0, 4],
     [5, 5, 8], [5, 9, 12], [6, 0, 4], [6, 6, 12], [7, 0, 4], [7, 6, 8], [7, 9, 12],
     [8, 0, 12], [9, 0, 8], [9, 9, 12], [10, 0, 12], [11, 0, 12], [12, 0, 12], [13, 0, 12]],
    [[0, 0, 13], [1, 0, 13], [2, 0, 13], [3, 0, 13], [4, 0, 8], [4, 10, 13], [5, 0, 9],
     [5, 10, 13], [6, 0, 8], [6, 10, 13], [7, 0, 5], [7, 10, 13], [8, 0, 13], [9, 0, 13],
     [10, 0, 13], [11, 0, 13], [12, 0, 13]])


def random_edit(ws, rng):
    """A piece of an interior line added or taken away, inside the frame."""
    M, N = ws.M, ws.N
    horizontal = rng.random() < 0.5
    length, across = (M, N) if horizontal else (N, M)
    line = int(rng.integers(4, across - 3))
    lo = int(rng.integers(3, length - 3))
    hi = int(rng.integers(lo + 1, length - 2))
    if rng.random() < 0.5:
        (ws.add_h if horizontal else ws.add_v)(line, lo, hi)
    else:
        (ws.remove_h if horizontal else ws.remove_v)(line, lo, hi)
