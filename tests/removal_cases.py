"""Hand-built and frozen T-meshes for the control point removal tests (tests/test_removal.py).

Every mesh is written out as explicit knot vectors and edge segments, so that the cases do
not depend on :mod:`tsplines.testing`'s random generators staying the same. The cases that
were found by a search (docs/removal.md) record how they were found; only the mesh and the
insertion points are frozen, the control points are drawn from a fixed seed.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np

import tsplines
from tsplines.refinement import insert


def _frac(values):
    return [F(v) for v in values]


def grid_segments(M, N):
    """All horizontal and vertical segments of the full (M+1) x (N+1) index grid."""
    return [(j, 0, M) for j in range(N + 1)], [(i, 0, N) for i in range(M + 1)]


# ---------------------------------------------------------------------- Fig. 4
# Non-uniform knots; interior index lines 4..10, frame 0..3 and 11..14.
FIG4_S = _frac([0, 0, 0, 0, 1, 3, 4, 6, 7, 9, 10, 12, 12, 12, 12])
FIG4_T = _frac([0, 0, 0, 0, 2, 3, 5, 6, 8, 9, 11, 12, 12, 12, 12])
FIG4_PR = (7, 7)   # the T-junction Pr = (s3, t2) of the paper's Fig. 4
FIG4_P1 = (6, 7)   # P1 = (s2, t2): its s-quintuple [s0..s4] = S[4..8] contains s3 = S[7]


def fig4_meshes():
    """``(with_pr, without_pr)``.

    ``with_pr``: the full grid with column 7 missing above row 7, so that ``Pr = (7, 7)``
    is a T-junction (its stem runs down to the crossing ``(7, 6)``). ``without_pr``: the
    same without Pr's stem (column 7 missing above row 6), the mesh after the topology
    update "drop-stem".
    """
    h, v = grid_segments(14, 14)
    grid = tsplines.TMesh(FIG4_S, FIG4_T, h, v).check()
    with_pr = grid.without_segments(vertical=[(7, 7, 14)]).check()
    without_pr = with_pr.without_segments(vertical=[(7, 6, 7)]).check()
    return with_pr, without_pr


# ---------------------------------------------------------------------- Fig. 5
# Found by the search in docs/removal.md (seed 505 of the sweep "random T-spline plus up to
# seven insertions, then every candidate of every anchor"): a random 9 x 9 T-mesh, two
# insertions; removing the T-junction (8, 6) of the result with "drop-stem" is exact but
# has to add the control point (7, 4): the point count stays 82.
FIG5_S = _frac(["0", "0", "0", "0", "19/64", "11/16", "47/64", "3/4", "13/16", "1", "1", "1", "1"])
FIG5_T = _frac(["0", "0", "0", "0", "5/64", "25/64", "1/2", "21/32", "23/32", "1", "1", "1", "1"])
FIG5_H = [(0, 0, 12), (1, 0, 12), (2, 0, 12), (3, 0, 12), (4, 0, 4), (4, 9, 12), (5, 0, 3),
          (5, 6, 12), (6, 0, 3), (6, 4, 5), (6, 6, 8), (6, 9, 12), (7, 0, 12), (8, 0, 12),
          (9, 0, 12), (10, 0, 12), (11, 0, 12), (12, 0, 12)]
FIG5_V = [(0, 0, 12), (1, 0, 12), (2, 0, 12), (3, 0, 12), (4, 0, 7), (4, 8, 12), (5, 0, 7),
          (5, 9, 12), (6, 0, 7), (6, 9, 12), (7, 0, 5), (7, 9, 12), (8, 0, 7), (8, 8, 12),
          (9, 0, 12), (10, 0, 12), (11, 0, 12), (12, 0, 12)]
FIG5_INSERTIONS = [(F(3, 4), F(1, 2)), (F(53, 128), F(1, 2))]
FIG5_REMOVE = (8, 6)          # in the index space of the surface after the insertions
FIG5_ADDED = [(7, 4)]         # the point the removal adds (index space of the result)


def fig5_surface(seed=505, rational=False):
    """``(original, refined)``: a surface on the frozen mesh and the result of the two
    insertions (70 and 82 control points)."""
    mesh = tsplines.TMesh(FIG5_S, FIG5_T, FIG5_H, FIG5_V).check()
    rng = np.random.default_rng(seed)
    n = len(mesh.anchor_indices)
    w = rng.uniform(0.5, 2.0, n) if rational else None
    surf = tsplines.TSpline(mesh, rng.normal(size=(n, 3)), w)
    cur = surf
    for s, t in FIG5_INSERTIONS:
        cur = insert(cur, s, t).surface
    return surf, cur


# ---------------------------------------------------------------------- Fig. 6
# Found by the search in docs/removal.md (seed 54 of "random 7 x 7 T-spline, every
# single-point insertion at an existing index point whose refinement adds points"):
# inserting P1 = (5/16, 5/64) makes the refinement add P2 = (7/32, 5/64).
FIG6_S = _frac(["0", "0", "0", "0", "7/32", "19/64", "5/16", "1", "1", "1", "1"])
FIG6_T = _frac(["0", "0", "0", "0", "5/64", "37/64", "53/64", "1", "1", "1", "1"])
FIG6_H = [(0, 0, 10), (1, 0, 10), (2, 0, 10), (3, 0, 10), (4, 0, 5), (4, 7, 10), (5, 0, 6),
          (5, 7, 10), (6, 0, 6), (6, 7, 10), (7, 0, 10), (8, 0, 10), (9, 0, 10), (10, 0, 10)]
FIG6_V = [(0, 0, 10), (1, 0, 10), (2, 0, 10), (3, 0, 10), (4, 0, 3), (4, 5, 10), (5, 0, 10),
          (6, 0, 10), (7, 0, 10), (8, 0, 10), (9, 0, 10), (10, 0, 10)]
FIG6_P1 = (F(5, 16), F(5, 64))   # knot values of the inserted point, index (6, 4)
FIG6_P2 = (F(7, 32), F(5, 64))   # knot values of the point the refinement adds, index (4, 4)


def fig6_surface(seed=54, rational=False):
    mesh = tsplines.TMesh(FIG6_S, FIG6_T, FIG6_H, FIG6_V).check()
    rng = np.random.default_rng(seed)
    n = len(mesh.anchor_indices)
    w = rng.uniform(0.5, 2.0, n) if rational else None
    return tsplines.TSpline(mesh, rng.normal(size=(n, 3)), w)


# ---------------------------------------------------------------------- small grids
UNIFORM = _frac([0, 0, 0, 0, 1, 2, 3, 4, 5, 5, 5, 5])


def bspline(knots_u, knots_v, seed=0, dim=3, rational=False):
    rng = np.random.default_rng(seed)
    nu, nv = len(knots_u) - 4, len(knots_v) - 4
    w = rng.uniform(0.5, 2.0, (nu, nv)) if rational else None
    return tsplines.TSpline.from_bspline(knots_u, knots_v, rng.normal(size=(nu, nv, dim)), w)


import contextlib  # noqa: E402

import numpy as np  # noqa: E402


@contextlib.contextmanager
def single_blas_thread():
    """Best effort: numpy's OpenBLAS at one thread during the oracle tests.

    Its threads spin on every one of the few hundred small dense fits; on a loaded
    two-core machine that made the oracle test 10-20x slower (56 s instead of 3 s).
    Restored afterwards; does nothing when the library or symbol is not found."""
    import ctypes
    from pathlib import Path
    lib = None
    try:
        path = next((Path(np.__file__).parent.parent / "numpy.libs").glob("libscipy_openblas*.so"))
        lib = ctypes.CDLL(str(path))
        get, put = lib.scipy_openblas_get_num_threads64_, lib.scipy_openblas_set_num_threads64_
        old = int(get())
        put(1)
    except (StopIteration, OSError, AttributeError):
        lib = None
    yield
    if lib is not None:
        put(old)


# ---------------------------------------------------------------------- seeded refined B-splines
def refined_bspline(seed: int, perturb: bool, *, salt: int) -> tsplines.TSpline:
    """A bicubic 8 x 8 B-spline on integer knots with 8 random insertions (seeded by
    ``[seed, salt]``), its control points perturbed by 1e-2 when ``perturb`` (then little
    is removable): for tests that compare two paths of simplify or the projection on the
    same random inputs (not a frozen case)."""
    rng = np.random.default_rng([seed, salt])
    knots = [0, 0, 0] + list(range(6)) + [5] * 3
    s = tsplines.TSpline.from_bspline(knots, knots, rng.normal(size=(8, 8, 3)))
    done = 0
    while done < 8:
        axis = int(rng.integers(2))
        x = F(int(rng.integers(1, 5)))
        y = F(int(rng.integers(1, 32)), 32) * 5
        try:
            s = tsplines.insert(s, *((x, y) if axis == 0 else (y, x))).surface
        except tsplines.TSplineError:
            continue
        done += 1
    if perturb:
        s = tsplines.TSpline(s.tmesh, s.control_points
                             + rng.normal(scale=1e-2, size=s.control_points.shape))
    return s
