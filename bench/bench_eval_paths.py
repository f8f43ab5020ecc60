"""Evaluation once set up, by path: one B-spline evaluated at 10^6 points through each
of tsplines' evaluation paths and by splinepy, interleaved in one process.

Paths (tsplines.cells): ``window`` the default for a large B-spline (direct evaluation
through the grid contracted in t, ``window_table``), ``16-column`` the direct kernel
without that table (``WINDOW_BYTES = 0``), ``bezier`` the per-cell Bézier coefficients
(a cache large enough for all cells), and splinepy's ``BSpline.evaluate(nthreads=1)``.
Each is timed ``--repeats`` times round-robin after one warm-up call (which builds the
tables); reported: median and min, and the ratios of the medians to splinepy's.

    PYTHONPATH=src .venv/bin/python bench/bench_eval_paths.py --sizes 300 700 1000
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json, random_bspline, time_group  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[300, 700, 1000])
    ap.add_argument("--points", type=int, default=10 ** 6)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--paths", nargs="*", default=["window", "16-column", "bezier"],
                    choices=["window", "16-column", "bezier"])
    add_common_options(ap)
    args = ap.parse_args(argv)
    begin("eval_paths", args)
    import splinepy

    import tsplines
    import tsplines.cells as cells
    print("| control points | path | median | min | median / splinepy's |")
    print("|---|---|---:|---:|---:|")
    for n in args.sizes:
        ku, kv, cp = random_bspline(n, args.seed)
        q = np.random.default_rng(args.seed + 1).random((args.points, 2))
        surfaces = {}
        saved = cells.CACHE_BYTES, cells.WINDOW_BYTES
        try:
            for path in args.paths:
                cells.CACHE_BYTES = 1 << 40 if path == "bezier" else saved[0]
                cells.WINDOW_BYTES = 0 if path == "16-column" else saved[1]
                s = tsplines.TSpline.from_bspline(ku, kv, cp)
                s.evaluate(q)  # builds this path's tables (read when the cells are made)
                surfaces[path] = s
        finally:
            cells.CACHE_BYTES, cells.WINDOW_BYTES = saved
        ctrl = cp.transpose(1, 0, 2).reshape(-1, 3)  # splinepy: first direction fastest
        b = splinepy.BSpline(degrees=[3, 3], knot_vectors=[ku.tolist(), kv.tolist()],
                             control_points=ctrl)
        fns = {path: (lambda s=s: s.evaluate(q)) for path, s in surfaces.items()}
        fns["splinepy"] = lambda: b.evaluate(q, nthreads=1)
        res = time_group(fns, repeats=args.repeats)
        ref = res["splinepy"]["median"]
        for name, r in res.items():
            print(f"| {n} x {n} | {name} | {fmt_s(r['median'])} | {fmt_s(r['min'])} "
                  f"| {r['median'] / ref:.2f} |", flush=True)
            emit({"bench": "eval_paths", "record": "time", "n_cp": n, "points": args.points,
                  "path": name, **r, "ratio_to_splinepy": r["median"] / ref})
        del surfaces, fns
    print_json("eval_paths")


if __name__ == "__main__":
    main()
