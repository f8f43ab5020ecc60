"""Wall and CPU time of one ``tsplines.fit`` (issue 12's timing goal: 100 x 100 at tol 1e-3).

On a shared machine the wall time depends on the load; the process CPU time is what an
idle machine would need (single-threaded: run with ``OPENBLAS_NUM_THREADS=1``).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_fit_time.py [--data peaks]
[--size 100] [--tol 1e-3]`` (data as in ``bench_approx.py``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_approx import DATA, height_grid  # noqa: E402

import tsplines  # noqa: E402
import tsplines.fitting  # noqa: E402,F401  (loaded on first use otherwise: not in the timings)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", choices=DATA, default="peaks")
    ap.add_argument("--size", type=int, default=100)
    ap.add_argument("--tol", type=float, default=1e-3)
    args = ap.parse_args()
    x, y, z = height_grid(args.data, args.size)
    print(f"# load average at start {os.getloadavg()}")
    w0, c0 = time.perf_counter(), time.process_time()
    f = tsplines.fit(x, y, z, tol=args.tol)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(f"{args.data} {args.size}x{args.size} tol {args.tol}: {len(f.surface)} control points, "
          f"bound {f.bound:.3g}, measured {f.max_deviation:.3g}, {len(f.rounds)} rounds, "
          f"wall {wall:.1f} s, cpu {cpu:.1f} s")
    print(f"# load average at end {os.getloadavg()}")


if __name__ == "__main__":
    main()
