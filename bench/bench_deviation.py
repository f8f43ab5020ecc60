"""Benchmark of the guaranteed deviation bound (tsplines.deviation_bound).

    PYTHONPATH=src python bench/bench_deviation.py            # all three parts
    PYTHONPATH=src python bench/bench_deviation.py --kappa    # one part (also --time, --tight)

* ``--kappa``: the error of the extraction rows (tsplines.extraction, collocation) against
  exact rows (Fractions) of the B-splines of the knot values rounded to doubles, in eps
  times the row's largest coefficient: the figure behind ``tsplines.deviation.KAPPA``.
* ``--time``: a 100 x 100 bicubic B-spline against a 30 x 30 one with unrelated knots
  (first call, and again with the per-mesh data cached), and small regions of it.
* ``--tight``: bound / densely measured maximum on random pairs (B-splines, T-splines,
  rational, different knot grids, perturbations of refined copies).
"""

from __future__ import annotations

import argparse
import time
from fractions import Fraction

import numpy as np

import tsplines
from tsplines import TMesh
from tsplines.bezier import extraction_row
from tsplines.extraction import build_extraction
from tsplines.testing import max_deviation, random_bspline, random_tspline


def kappa(cases: int = 60, seed: int = 5) -> float:
    rng = np.random.default_rng(seed)
    worst, rows = 0.0, 0
    for case in range(cases):
        if case % 3 == 0:
            mesh = random_tspline(10, 9, seed=case, removals=10, multiplicities=(1, 1, 2, 3)).tmesh
        else:  # unit-free knots, offset 0 or 10^6 (narrow cells far from 0)
            off = Fraction(10 ** 6) if case % 3 == 1 else Fraction(0)
            inner = sorted(Fraction(int(x), int(d)) for x, d in
                           zip(rng.integers(1, 1000, 8), rng.integers(1, 1000, 8)))
            kv = [off] * 4 + [off + x for x in inner] + [off + 1000] * 4
            mesh = TMesh.from_grid(kv, kv)
        si, ti = mesh.anchor_knot_indices
        ext = build_extraction(mesh.s_knots, mesh.t_knots, si, ti)
        cell, owner, rs, _ = ext.pairs
        u = sorted({float(x) for x in mesh.s_knots})
        nv = len({float(x) for x in mesh.t_knots}) - 1
        for r in range(len(cell)):
            a, k = int(cell[r]) // nv, int(owner[r])
            q = [Fraction(float(mesh.s_knots[x])) for x in si[k]]
            exact = np.array([float(x) for x in extraction_row(q, Fraction(u[a]),
                                                               Fraction(u[a + 1]))])
            scale = np.abs(exact).max()
            rows += 1
            if scale > 0:
                worst = max(worst, float(np.abs(exact - rs[r]).max() / scale / np.finfo(float).eps))
    print(f"kappa: {rows} rows of {cases} meshes, largest error {worst:.1f} eps x row max "
          f"(tsplines.deviation.KAPPA = {tsplines.deviation.KAPPA})")
    return worst


def grid_spline(n: int, f) -> tsplines.TSpline:
    knots = [0.0] * 4 + list(np.arange(1, n - 3) / (n - 3)) + [1.0] * 4
    g = np.linspace(0, 1, n)
    x, y = np.meshgrid(g, g, indexing="ij")
    return tsplines.TSpline.from_bspline(knots, knots, np.stack([x, y, f(x, y)], -1))


def timing() -> None:
    def f(x, y):
        return np.sin(3 * x) * np.cos(2 * y) + 0.1 * np.sin(20 * x * y)

    a, b = grid_spline(100, f), grid_spline(30, f)
    for label in ("first call", "mesh data cached"):
        t, c0 = time.perf_counter(), time.process_time()
        r = tsplines.deviation_bound(a, b)
        el, cpu = time.perf_counter() - t, time.process_time() - c0
        print(f"time: 100x100 vs 30x30, {label}: {el:.3f} s wall, {cpu:.3f} s CPU, "
              f"{r.cells} cells, {r.splits} splits, bound {r.bound:.6g}, sampled {r.sampled:.6g}")
    dense, _ = max_deviation(a, b, n=401)
    print(f"time: dense maximum (401^2 + knot lines) {dense:.6g}, bound / dense "
          f"{r.bound / dense:.4f}")
    rng = np.random.default_rng(0)
    boxes = []
    for _ in range(50):
        s0, t0 = rng.random(2) * 0.95
        boxes.append((s0, s0 + 0.05, t0, t0 + 0.05))
    t, c0 = time.perf_counter(), time.process_time()
    for box in boxes:
        tsplines.deviation_bound(a, b, region=box)
    el = (time.perf_counter() - t) / len(boxes)
    cpu = (time.process_time() - c0) / len(boxes)
    print(f"time: region 0.05 x 0.05 of the same pair: {1e3 * el:.1f} ms wall, "
          f"{1e3 * cpu:.1f} ms CPU per call")
    c = a.with_control_points(a.control_points + 1e-4 * rng.normal(size=a.control_points.shape))
    t, c0 = time.perf_counter(), time.process_time()
    for _ in range(3):
        r = tsplines.deviation_bound(a, c)
    el, cpu = (time.perf_counter() - t) / 3, (time.process_time() - c0) / 3
    print(f"time: 100x100 vs itself perturbed (one mesh, cached): {el:.3f} s wall, "
          f"{cpu:.3f} s CPU, "
          f"{r.splits} splits")


def tightness(cases: int = 40) -> None:
    ratios = {}
    for seed in range(cases):
        rng = np.random.default_rng(seed)
        rational = bool(seed % 2)
        kind = ("bspline", "tspline", "grids")[seed % 3]
        if kind == "bspline":
            a = random_bspline(7, 6, seed=seed, rational=rational)
            b = a.with_control_points(a.control_points
                                      + 1e-3 * rng.normal(size=a.control_points.shape))
        elif kind == "tspline":
            a = random_tspline(9, 9, seed=seed, rational=rational)
            b = a.with_control_points(a.control_points
                                      + 1e-3 * rng.normal(size=a.control_points.shape))
        else:
            a = random_bspline(6, 7, seed=seed, rational=rational)
            b = random_bspline(7, 5, seed=seed + 7, rational=rational)
            b = b.with_control_points(0.1 * b.control_points + a.control_points.mean(axis=0))
        r = tsplines.deviation_bound(a, b)
        dense, _ = max_deviation(a, b, n=301)
        ratios.setdefault((kind, rational), []).append((r.bound / dense, r.splits))
    for (kind, rational), vals in sorted(ratios.items()):
        q = np.array([v for v, _ in vals])
        sp = np.array([s for _, s in vals])
        print(f"tight: {kind:8s} rational={rational!s:5s} n={len(q):2d} bound/dense "
              f"median {np.median(q):.3f} max {q.max():.3f}, splits median "
              f"{int(np.median(sp))} max {sp.max()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kappa", action="store_true")
    ap.add_argument("--time", action="store_true")
    ap.add_argument("--tight", action="store_true")
    args = ap.parse_args()
    every = not (args.kappa or args.time or args.tight)
    if every or args.kappa:
        kappa()
    if every or args.time:
        timing()
    if every or args.tight:
        tightness()


if __name__ == "__main__":
    main()
