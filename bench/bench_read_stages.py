"""Where `tsplines info FILE` spends its CPU time on a large JSON file, stage by stage.

Writes (once, in a temporary folder) the JSON file of the n x n bicubic B-spline of
``bench_lean.py``, then in a fresh child process times with ``time.process_time`` (CPU
seconds: less sensitive than wall time to other jobs on a shared machine):

* the imports of ``tsplines info`` (numpy, scipy, the package);
* reading the file's bytes;
* splitting off the control points, parsing the rest, building and checking the T-mesh;
* the control points by the vectorised reader (``tsplines.io.json_fast``);
* the anchors and the ``TSpline``;
* the report of ``tsplines info`` (``tsplines.cli.info._report``).

Run: ``.venv/bin/python bench/bench_read_stages.py --n 1000 --repeats 2``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

CHILD = r'''
import sys, time
t0 = time.process_time()
import tsplines, tsplines.cli.info
from tsplines.io import json_format as jf, json_fast
from tsplines.cli._common import Document
t1 = time.process_time()
data = open(sys.argv[1], "rb").read()
t2 = time.process_time()
head, body = json_fast.split_control_points(data)
doc = jf._parse(head, "x")
mesh = jf._read_tmesh(jf._Reader("x"), doc, "x")
t3 = time.process_time()
table = json_fast.control_point_table(body, 3, False)
t4 = time.process_time()
surface = tsplines.TSpline(mesh, *jf._fast_points(table, mesh, 3, False))
t5 = time.process_time()
tsplines.cli.info._report(Document("x", surface, None, None))
t6 = time.process_time()
print(" ".join(f"{v:.3f}" for v in (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)))
'''
STAGES = ("imports", "read bytes", "split, head, T-mesh", "control points", "anchors, TSpline",
          "info report")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    from _util import print_machine
    import tsplines
    from bench_lean import make_data
    print_machine("read stages")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"bspline_{args.n}.json"
        ku, kv, cp, _ = make_data(args.n)
        tsplines.write(tsplines.TSpline.from_bspline(ku, kv, cp), path)
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        runs = []
        for _ in range(args.repeats):
            out = subprocess.run([sys.executable, "-c", CHILD, str(path)], env=env, check=True,
                                 capture_output=True, text=True).stdout
            runs.append([float(v) for v in out.split()])
    print(f"\n{args.n} x {args.n} control points, CPU seconds, the faster of {args.repeats} "
          "children per stage\n")
    print("| stage | CPU (s) |")
    print("|---|---:|")
    for k, name in enumerate(STAGES):
        print(f"| {name} | {min(r[k] for r in runs):.2f} |")
    print(f"| total | {sum(min(r[k] for r in runs) for k in range(len(STAGES))):.2f} |")


if __name__ == "__main__":
    main()
