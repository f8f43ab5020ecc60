"""Knot inference benchmark: ``TMesh.knot_indices()`` for every anchor of large T-meshes.

Meshes: a square index grid with a regular pattern of deleted unit edges (see
``_util.tjunction_mesh_arrays``): about half of the interior grid points are T-junctions
of all four orientations. Sizes of about 10^3, 10^4, 10^5 and 10^6 anchors. Each mesh is
checked once with ``is_valid()`` and against a brute-force ray march on 200 random
anchors, outside the timing.

Timed, each on a fresh (uncached) ``TMesh`` built from the same segment arrays:

* ``knot_indices_fresh``: ``mesh.knot_indices()`` on a fresh mesh, so it includes the
  one-off work: the point/edge-flag table, the anchors, the two sorted crossing tables;
* its parts, in order on one fresh mesh: ``anchors`` (flag table + vertices + anchors),
  ``tables`` (the crossing tables), ``query`` (the binary searches, everything cached);
* for information: ``validate()`` on a fresh mesh and the mesh construction itself.

Growth: time / (n log2 n) per size, and the exponent ``p`` of a least-squares fit
``time ~ n^p`` (an n log n law shows as p slightly above 1 over these sizes).

Run: ``.venv/bin/python bench/bench_inference.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import (add_json_sink, brute_force_knot_indices, emit, fmt_s,  # noqa: E402
                   print_json, print_machine, tjunction_mesh_arrays)

from tsplines import TMesh  # noqa: E402

SIDES = (32, 100, 316, 1000)  # about 1e3, 1e4, 1e5, 1e6 anchors
QUICK_SIDES = (32, 100)


def fit_exponent(n, t) -> float:
    """Least-squares slope of log t against log n."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def run(sides, repeats: int, seed: int) -> list[dict]:
    rows = []
    rng = np.random.default_rng(seed)
    for side in sides:
        s, t, h, v = tjunction_mesh_arrays(side)
        t0 = time.perf_counter()
        mesh = TMesh(s, t, h, v)
        construct = time.perf_counter() - t0
        if not mesh.is_valid():
            defects = mesh.validate()
            raise SystemExit(f"benchmark mesh side={side} is invalid: {defects[:3]}")
        n = len(mesh.anchor_indices)
        n_tj = len(mesh.t_junctions())
        si, ti = mesh.knot_indices()
        sample = rng.choice(n, size=min(200, n), replace=False)
        bs, bt = brute_force_knot_indices(mesh, mesh.anchor_indices[sample])
        if not (np.array_equal(bs, si[sample]) and np.array_equal(bt, ti[sample])):
            raise SystemExit(f"knot inference disagrees with the brute-force march (side={side})")

        def fresh():
            return TMesh(s, t, h, v)

        # one round = three fresh meshes: the whole call; its parts in order; validate()
        reps = repeats * 3 if n <= 200_000 else repeats
        times = {"knot_indices_fresh": [], "anchors": [], "tables": [], "query": [],
                 "validate_fresh": []}
        fresh().knot_indices()  # warm-up
        for _ in range(reps):
            m = fresh()
            gc.collect()
            t0 = time.perf_counter()
            m.knot_indices()
            times["knot_indices_fresh"].append(time.perf_counter() - t0)
            m = fresh()
            gc.collect()
            t0 = time.perf_counter()
            m.anchor_indices  # flag table of all grid points, vertices, anchors
            t1 = time.perf_counter()
            m._crossings  # private: the two sorted crossing tables, built once per mesh
            t2 = time.perf_counter()
            m.knot_indices()  # the binary searches only
            t3 = time.perf_counter()
            times["anchors"].append(t1 - t0)
            times["tables"].append(t2 - t1)
            times["query"].append(t3 - t2)
            m = fresh()
            gc.collect()
            t0 = time.perf_counter()
            m.validate()
            times["validate_fresh"].append(time.perf_counter() - t0)
        nlogn = n * math.log2(n)
        row = {"bench": "inference", "side": side, "M": mesh.M, "N": mesh.N, "anchors": n,
               "t_junctions": n_tj, "construct_s": construct, "repeats": reps,
               "brute_force_checked": int(len(sample))}
        for key, x in times.items():
            row[key + "_s"] = float(np.median(x))
            row[key + "_min_s"] = float(np.min(x))
        for key in ("knot_indices_fresh", "query"):
            row[key + "_ns_per_nlog2n"] = row[key + "_s"] / nlogn * 1e9
            row[key + "_min_ns_per_nlog2n"] = row[key + "_min_s"] / nlogn * 1e9
        emit(row)
        rows.append(row)
    return rows


def report(rows) -> None:
    print()
    print("Median (min) over the repeats, each on a fresh mesh:")
    print()
    print("| anchors | T-junctions | repeats | knot_indices (fresh) | = anchors | + tables "
          "| + query | fresh / (n log2 n) | query / (n log2 n) | validate (fresh) "
          "| construction |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['anchors']} | {r['t_junctions']} | {r['repeats']} "
              f"| {fmt_s(r['knot_indices_fresh_s'])} ({fmt_s(r['knot_indices_fresh_min_s'])}) "
              f"| {fmt_s(r['anchors_s'])} | {fmt_s(r['tables_s'])} "
              f"| {fmt_s(r['query_s'])} ({fmt_s(r['query_min_s'])}) "
              f"| {r['knot_indices_fresh_ns_per_nlog2n']:.1f} ns "
              f"({r['knot_indices_fresh_min_ns_per_nlog2n']:.1f}) "
              f"| {r['query_ns_per_nlog2n']:.1f} ns ({r['query_min_ns_per_nlog2n']:.1f}) "
              f"| {fmt_s(r['validate_fresh_s'])} | {fmt_s(r['construct_s'])} |")
    if len(rows) >= 2:
        n = [r["anchors"] for r in rows]
        keys = ("knot_indices_fresh", "query", "anchors", "validate_fresh")
        spans = [(a, a + 1) for a in range(len(n) - 1)] + [(0, len(n) - 1)]
        if len(n) > 3:
            spans.append((0, 2))  # the brief's sizes 1e3..1e5 (without 1e6)
        spans = list(dict.fromkeys(spans))
        print()
        print("Fitted exponent p of time ~ n^p (least squares over the sizes of each span; "
              "from the medians, in parentheses from the minima), next to the exponent a pure "
              "n log n law has over the same span:")
        print()
        print("| sizes | n log n | " + " | ".join(keys) + " |")
        print("|---|---:|" + "---:|" * len(keys))
        fits = []
        for a, b in spans:
            nn = n[a:b + 1]
            ref = fit_exponent(nn, [k * math.log(k) for k in nn])
            med = {k: fit_exponent(nn, [r[k + "_s"] for r in rows[a:b + 1]]) for k in keys}
            best = {k: fit_exponent(nn, [r[k + "_min_s"] for r in rows[a:b + 1]]) for k in keys}
            print(f"| {nn[0]}..{nn[-1]} | {ref:.2f} | "
                  + " | ".join(f"{med[k]:.2f} ({best[k]:.2f})" for k in keys) + " |")
            fits.append({"sizes": nn, "nlogn_reference": ref, "exponents_median": med,
                         "exponents_min": best})
        emit({"bench": "inference", "record": "fit", "fits": fits})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (smoke test)")
    ap.add_argument("--repeats", type=int, default=5,
                    help="repeats for 10^6 anchors; three times as many for smaller meshes")
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--json", help="also append the JSON records to this file")
    args = ap.parse_args(argv)
    if args.json:
        add_json_sink(args.json)
    print_machine("inference")
    t0 = time.perf_counter()
    rows = run(QUICK_SIDES if args.quick else SIDES, args.repeats, args.seed)
    report(rows)
    print_json("inference")
    print(f"\n(bench_inference finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
