"""Control points and CPU time of ``tsplines.fit`` with and without the coarsening pass
(``coarsen=``), on the smooth cases of ``bench_approx.py`` (issue 12).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_fit_options.py [--cases
peaks:30:1e-2 ...]`` (data:size:tol; default the peaks and franke grids of 30, 60, 100 at
1e-2 and 1e-3). CPU seconds are the process time (single BLAS thread); wall time on a
shared machine depends on the load.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_approx import height_grid  # noqa: E402

import tsplines  # noqa: E402
import tsplines.fitting  # noqa: E402,F401  (loaded on first use otherwise: not in the timings)

DEFAULT = [f"{d}:{n}:{t}" for n in (30, 60, 100) for d in ("peaks", "franke")
           for t in ("1e-2", "1e-3")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=DEFAULT, help="data:size:tol")
    args = ap.parse_args()
    print(f"# tsplines from {Path(tsplines.__file__).parent}; load average {os.getloadavg()}")
    print("| data | grid | tol | points, coarsen=False | points, coarsen=True | bound | "
          "CPU s False | CPU s True |")
    print("|---|---|---|---|---|---|---|---|")
    totals = [0, 0]
    for case in args.cases:
        name, n, tol = case.split(":")
        x, y, z = height_grid(name, int(n))
        row = []
        for coarsen in (False, True):
            c0 = time.process_time()
            f = tsplines.fit(x, y, z, tol=float(tol), coarsen=coarsen, measure=False)
            row.append((len(f.surface), f.bound, time.process_time() - c0))
        totals[0] += row[0][0]
        totals[1] += row[1][0]
        print(f"| {name} | {n} | {tol} | {row[0][0]} | {row[1][0]} | {row[1][1]:.3g} | "
              f"{row[0][2]:.1f} | {row[1][2]:.1f} |", flush=True)
    print(f"# total points: coarsen=False {totals[0]}, coarsen=True {totals[1]}")
    print(f"# load average at end {os.getloadavg()}")


if __name__ == "__main__":
    main()
