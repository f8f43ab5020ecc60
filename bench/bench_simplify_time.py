"""Time of ``simplify(interpolating bicubic B-spline of an n x n grid, tol=...)`` (issue 12
goal: 100 x 100 at tol 1e-3 in under 60 s), wall and process CPU, with the path taken and
the rounds. Data as in ``bench_approx.py`` (heights normalised to [0, 1]).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_simplify_time.py --data peaks
--size 100 --tol 1e-3``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_approx import Reference, height_grid  # noqa: E402

import tsplines  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="peaks")
    ap.add_argument("--size", type=int, default=100)
    ap.add_argument("--tol", type=float, default=1e-3)
    args = ap.parse_args(argv)
    print(f"# tsplines from {Path(tsplines.__file__).parent}; load average {os.getloadavg()}; "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    x, y, z = height_grid(args.data, args.size)
    ref = Reference(x, y, z).tspline()
    w0, c0 = time.perf_counter(), time.process_time()
    last = [None]

    def progress(p):  # one line per change of round, with the time so far
        name = p.round.split()[0]
        if name != last[0]:
            last[0] = name
            print(f"  {time.perf_counter() - w0:7.1f} s wall, {time.process_time() - c0:7.1f} s "
                  f"CPU: {p.round} ({p.control_points} points)", flush=True)
    res = tsplines.simplify(ref, tol=args.tol, progress=progress)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(f"{args.data} {args.size}x{args.size} tol {args.tol:g}: {len(ref)} -> {len(res.surface)} "
          f"control points, path {res.path}, bound {res.deviation_bound:.3g}, measured "
          f"{res.max_deviation:.3g}; wall {wall:.1f} s, CPU {cpu:.1f} s")
    for r in res.rounds:
        print(f"  round {r.name}: checked {r.checked}, removed {r.removed}, added {r.added}, "
              f"{r.seconds:.1f} s")
    print(f"# load average at end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
