"""Knot-line removal benchmark: ``tsplines.remove_knot_line`` against splinepy's
``BSpline.remove_knots`` on the same clamped bicubic B-splines.

Surfaces: ``n x n`` control points (n = 20, 30, 40; seeded uniform random 3D points),
uniform integer knots; the knot ``s = 5/2`` is inserted (exactly removable) and then
removed again, once by each library, from the same control points. Timed in one process,
interleaved call by call (a slow phase of the shared machine hits both alike), median of
``--repeats``:

* ``tsplines decision``: ``remove_knot_line(surface, s="5/2")`` (the result's surface is
  built on first access, not here);
* ``tsplines + surface``: the same followed by ``Removal.surface`` (the new TSpline);
* ``splinepy``: ``remove_knots(0, [2.5], tolerance=1e-10)`` on the refined spline, made
  afresh before each call outside the timed region (with the workaround of
  docs/removal.md for splinepy 0.2.1: a dummy knot inserted and removed first).

The ratios tsplines / splinepy are printed (target: within 10x). Before timing, five fresh
splinepy removals are checked with scipy's ``NdBSpline`` against the original surface
(4 x 4 points in every cell):
how many were right is printed (without the workaround splinepy 0.2.1 often returned
``[True]`` with wrong control points), and our control points must equal every right one (1e-12 of the model's
size; the bench exits non-zero otherwise). The timing does not depend on it.

That a normal ``remove`` decision is not slower with this module is measured with
``bench/bench_compare.py REV --local`` (this tree against the revision before it).

Run: ``.venv/bin/python bench/bench_knot_line.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json  # noqa: E402

import tsplines  # noqa: E402

SIZES = (20, 30, 40)


def _cases(n: int, rng):
    import splinepy
    kv = [0, 0, 0, 0] + list(range(1, n - 3)) + [n - 3] * 4
    cp = rng.random((n, n, 3))
    surface = tsplines.TSpline.from_bspline(kv, kv, cp)
    refined = tsplines.insert_knot_line(surface, s="5/2").surface
    refined.homogeneous_control_points  # noqa: B018 -- cached, as in any later use
    # splinepy: the first parametric direction runs fastest
    grid = refined.control_points.reshape(n + 1, n, 3)
    S = [float(x) for x in refined.tmesh.s_knots]
    T = [float(x) for x in kv]
    cp_sp = np.ascontiguousarray(grid.transpose(1, 0, 2).reshape(-1, 3))

    def sp():
        # splinepy 0.2.1's remove_knots gives wrong results on a spline fresh from the
        # constructor (its core works on memory it does not own; docs/removal.md): insert
        # and remove a dummy knot in the other direction first (exact), untimed
        out = splinepy.BSpline(degrees=[3, 3], knot_vectors=[S, T], control_points=cp_sp.copy())
        out.insert_knots(1, [0.5])
        out.remove_knots(1, [0.5], tolerance=1e-10)
        return out
    return surface, refined, sp


def _check(surface, refined, sp, n, checks: int = 5) -> tuple[float, int]:
    """Largest relative difference of our control points from splinepy's, over the
    splinepy results that are right (their surface equals the original, checked with
    scipy); and how many of ``checks`` fresh splinepy calls were right."""
    from scipy.interpolate import NdBSpline
    res = tsplines.remove_knot_line(refined, s="5/2")
    if not res.removable:
        raise SystemExit(f"n={n}: tsplines did not remove the inserted knot: {res.reason}")
    ours = res.surface.control_points.reshape(n, n, 3).transpose(1, 0, 2).reshape(-1, 3)
    size = float(np.linalg.norm(np.ptp(surface.control_points, axis=0)))
    kv = np.array([float(x) for x in surface.tmesh.s_knots])
    # 4 x 4 points in every cell: they determine a bicubic spline (16 coefficients each)
    f = (np.arange(4) + 0.5) / 4
    along = (kv[3:-4, None] + (kv[4:-3] - kv[3:-4])[:, None] * f[None, :]).ravel()
    pts = np.stack(np.meshgrid(along, along), -1).reshape(-1, 2)
    truth = surface.evaluate(pts)
    worst, right = 0.0, 0
    for _ in range(checks):
        c = sp()
        ok = c.remove_knots(0, [2.5], tolerance=1e-10)
        theirs = np.array(c.control_points)
        kvs = [np.asarray(k, dtype=float) for k in c.knot_vectors]
        grid = theirs.reshape(len(kvs[1]) - 4, len(kvs[0]) - 4, 3).transpose(1, 0, 2)
        got = NdBSpline(tuple(kvs), grid, 3)(pts)
        if all(ok) and np.abs(got - truth).max() <= 1e-12 * size:
            right += 1
            worst = max(worst, float(np.abs(ours - theirs).max()) / size)
    if worst > 1e-12:
        raise SystemExit(f"n={n}: tsplines and a right splinepy result disagree by {worst:.2e}")
    return worst, right


def _interleaved(refined, sp, repeats: int) -> dict:
    times = {"decision": [], "with_surface": [], "splinepy": []}
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        tsplines.remove_knot_line(refined, s="5/2")
        times["decision"].append(time.perf_counter() - t0)
        gc.collect()
        t0 = time.perf_counter()
        tsplines.remove_knot_line(refined, s="5/2").surface  # noqa: B018
        times["with_surface"].append(time.perf_counter() - t0)
        c = sp()
        gc.collect()
        t0 = time.perf_counter()
        c.remove_knots(0, [2.5], tolerance=1e-10)
        times["splinepy"].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_common_options(ap)
    ap.add_argument("--repeats", type=int, default=41)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    t_start = begin("knot_line", args)
    repeats = 5 if args.quick else args.repeats
    sizes = SIZES[:1] if args.quick else SIZES
    rng = np.random.default_rng(args.seed)
    print(f"\n## remove_knot_line vs splinepy remove_knots (median of {repeats}, interleaved)")
    print(f"{'n x n':>8} {'tsplines decision':>18} {'+ surface':>10} {'splinepy':>10} "
          f"{'ratio decision':>15} {'ratio + surface':>16} {'max |diff| rel':>15} "
          f"{'splinepy right':>15}")
    for n in sizes:
        surface, refined, sp = _cases(n, rng)
        dev, right = _check(surface, refined, sp, n)
        t = _interleaved(refined, sp, repeats)
        r1, r2 = t["decision"] / t["splinepy"], t["with_surface"] / t["splinepy"]
        print(f"{f'{n} x {n}':>8} {fmt_s(t['decision']):>18} {fmt_s(t['with_surface']):>10} "
              f"{fmt_s(t['splinepy']):>10} {r1:>14.1f}x {r2:>15.1f}x {dev:>15.1e} {right:>11} / 5")
        emit({"bench": "knot_line", "record": "vs_splinepy", "n": n, "repeats": repeats,
              "decision_s": t["decision"], "with_surface_s": t["with_surface"],
              "splinepy_s": t["splinepy"], "ratio_decision": r1, "ratio_with_surface": r2,
              "max_rel_diff": dev, "splinepy_right_of_5": right})
    print(f"\n(finished in {time.perf_counter() - t_start:.1f} s)")
    print_json("knot_line")
    return 0


if __name__ == "__main__":
    sys.exit(main())
