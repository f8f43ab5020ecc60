"""Building a mesh's persistent tables (``TMesh.local_tables()``) on a fresh mesh:
``LocalTables.from_segments`` (one vectorised point pass, no knot inference up front),
against what that build used to cost -- the whole-mesh arrays it was built from (the
point flags, crossings, anchors and the knot inference of every anchor). Also the
inference of all the deferred blocks afterwards (what a whole-mesh reader pays once),
and the point pass alone (``point_flags``: what ``TMesh.validate`` reads; the tables
include it). Since "one state per mesh" (docs/design.md) ``anchor_knot_indices`` reads
the tables' blocks on every mesh, so the "old build" column is then the crossing tables
plus the tables plus every block: no longer a path of the library (``bench_one_state.py``
compares the real paths of a base revision and the working tree).

Meshes: ``bench_insert.py``'s T-junction meshes (``local_mesh_arrays``; sides 338 and
1069 are about 10^5 and 10^6 anchors). Each timing builds from a fresh ``TMesh`` of the
same segments (construction not timed); medians of ``--repeats``, interleaved.

Run: ``.venv/bin/python bench/bench_tables_build.py`` (``--sides 107 338`` for a quick run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json  # noqa: E402


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sides", type=int, nargs="*", default=[338, 1069])
    ap.add_argument("--repeats", type=int, default=5)
    add_common_options(ap)
    args = ap.parse_args(argv)
    t_start = begin("tables_build", args)
    import tsplines
    from tsplines.mesh_arrays import point_flags
    from bench_insert import local_mesh_arrays
    print()
    print("| anchors | M x N | point pass | tables (from_segments) | old build: arrays + "
          "inference of all anchors | then all deferred blocks |")
    print("|---:|---|---:|---:|---:|---:|")
    for side in args.sides:
        S, T, h, v, _ = local_mesh_arrays(side)
        base = tsplines.TMesh(S, T, h, v)
        args_mesh = (base.s_knots, base.t_knots, base.horizontal, base.vertical)
        times = {"pass": [], "tables": [], "old": [], "blocks": []}
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            point_flags(base.M, base.N, base.horizontal, base.vertical)
            times["pass"].append(time.perf_counter() - t0)
            m = tsplines.TMesh(*args_mesh)
            t0 = time.perf_counter()
            tab = m.local_tables()
            t1 = time.perf_counter()
            tab.si.array(), tab.ti.array()  # every block inferred (as a whole-mesh reader)
            t2 = time.perf_counter()
            times["tables"].append(t1 - t0)
            times["blocks"].append(t2 - t1)
            m = tsplines.TMesh(*args_mesh)
            t0 = time.perf_counter()
            m.crossing_tables()
            m.anchor_knot_indices  # noqa: B018 -- flags, vertices, anchors, inference
            times["old"].append(time.perf_counter() - t0)
        med = {k: statistics.median(x) for k, x in times.items()}
        n = len(base.anchor_indices)
        emit({"bench": "tables_build", "side": side, "anchors": n, "M": base.M, "N": base.N,
              **{f"{k}_s": x for k, x in med.items()}, "all": times})
        print(f"| {n} | {base.M} x {base.N} | {fmt_s(med['pass'])} | {fmt_s(med['tables'])} "
              f"| {fmt_s(med['old'])} "
              f"| {fmt_s(med['blocks'])} |", flush=True)
    print_json("tables_build")
    print(f"\n(bench_tables_build finished in {time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
