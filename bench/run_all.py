"""Run every benchmark (``make bench``), each in a fresh interpreter, one after the other.

Usage: ``.venv/bin/python bench/run_all.py [--quick] [--json FILE]``. ``--quick`` runs small
sizes only (a smoke test of the scripts, not a measurement); ``--json FILE`` also appends
every benchmark's machine-readable records to FILE. ``bench_approx.py`` (issue 12's
approximation benchmark against the fitting libraries) is not in ``--quick``. The output
of each script ends with its records as JSON lines. Exits non-zero if a benchmark fails.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHMARKS = ("bench_evaluate.py", "bench_inference.py", "bench_insert.py", "bench_remove.py",
              "bench_knot_line.py", "bench_recovery.py", "bench_scale.py", "bench_approx.py")
# not in the --quick smoke run: minutes even at their smallest size
NOT_QUICK = ("bench_approx.py",)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", help="append the JSON records of all benchmarks to this file")
    args = ap.parse_args(argv)
    extra = (["--quick"] if args.quick else []) + (["--json", args.json] if args.json else [])
    failed = []
    t0 = time.perf_counter()
    for name in BENCHMARKS:
        if args.quick and name in NOT_QUICK:
            print(f"\n======== {name}: not in --quick (run it alone with --quick) ========")
            continue
        print(f"\n======== {name} ========", flush=True)
        rc = subprocess.call([sys.executable, str(HERE / name), *extra])
        if rc:
            failed.append(name)
    print(f"\n(all benchmarks finished in {time.perf_counter() - t0:.1f} s"
          + (f"; FAILED: {', '.join(failed)})" if failed else ")"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
