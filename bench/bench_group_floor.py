"""How far exact ``simplify`` of a slow case can get under issue 13's limit (10x the
median CPU time per anchor of the scale benchmark) without changing what it searches:
lower bounds measured by taking parts of the work away.

Each variant runs in a fresh process on the working tree's library; the scale rows
(``bench_scale.build``, default 10^3 and 10^4 anchors) are run in the same session and
give the median per anchor. Variants (patched into the child process; none is a
library option):

* ``as is``: ``simplify(surface)``, strategy ``"worklist"``;
* ``free fixed point``: the paper's fixed point (``removal._fixed_point_removal``)
  replaced by an instant "not removable"; every other step of every candidate (its
  repairs, its key, the local projection with its window screen) still runs. On a case
  where nothing is removed this takes the same path with the fixed point's time taken
  out, so it bounds from below what any speed-up of the fixed point alone can reach
  (the digest column shows that the result is the same);
* ``reach 1``: the group phase tries only the pieces between the nearest vertices on
  each side (``segment_removals(..., reach=1)``; the library uses 2), a smaller search;
* ``no groups``: the group phase tries no candidate at all.

The scale rows and the variants run interleaved, ``--repeats`` times (default 2), and
the medians are reported: a shared machine's load moves CPU times by tens of percent
between minutes, and the ratio to the median depends on both.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_group_floor.py`` (``--case``:
a ``bench_slow_cases`` name, default ``tees``; ``--also``: more cases, as they are;
``--sizes``: the scale rows).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

VARIANTS = ("as is", "free fixed point", "reach 1", "no groups")


def _patch(variant: str) -> None:
    import numpy as np

    from tsplines import removal, simplification
    if variant == "free fixed point":
        def not_removable(surface, ws, base_ws, gone, name, tol, cands, compact, removed):
            return removal.Removal(False, None, np.zeros(surface.dim + 1), (), np.inf, (),
                                   name, cands, "fixed point skipped (bench)", removed)
        removal._fixed_point_removal = not_removable
    elif variant == "reach 1":
        pieces = simplification.segment_removals
        simplification.segment_removals = lambda s, r, reach=2: pieces(s, r, reach=1)
    elif variant == "no groups":
        simplification._State._group = lambda self, r, tried: False
    elif variant != "as is":
        raise SystemExit(f"unknown variant {variant!r}")


def _child(case: str, variant: str, seed: int) -> None:
    import tsplines
    from bench_slow_cases import cases, run_case
    _patch(variant)
    if case.startswith("scale "):
        from bench_scale import build
        surface = build(int(case.split()[1]), seed)[1]
    else:
        surface = dict(cases(False, (30, 100)))[case](tsplines, seed)
    r = run_case(tsplines, surface, None)
    print(json.dumps(r))


def _run(case: str, variant: str, seed: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run([sys.executable, __file__, "--child", case, variant, str(seed)],
                         env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:  # one call: --child CASE VARIANT SEED
        return _child(argv[1], argv[2], int(argv[3]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="tees")
    ap.add_argument("--also", nargs="*", default=[],
                    help="more bench_slow_cases names, run as they are (variant 'as is')")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 10000])
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS))
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=20240611)
    args = ap.parse_args(argv)
    from _util import emit, print_json, print_machine
    print_machine("group_floor")
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    print(f"# library: the working tree at {head}")
    t0 = time.perf_counter()
    scale: dict[int, list[dict]] = {n: [] for n in args.sizes}
    runs: dict[str, list[dict]] = {}
    for k in range(args.repeats):  # scale rows and variants interleaved, under one load
        for n in args.sizes:
            r = _run(f"scale {n}", "as is", args.seed)
            scale[n].append(r)
            print(f"# repeat {k + 1}, scale {n}: {r['anchors']} anchors, cpu {r['cpu_s']:.3f} s, "
                  f"{1e3 * r['per_anchor_s']:.3f} ms per anchor", flush=True)
        for case, variant in [(args.case, v) for v in args.variants] + \
                [(c, "as is") for c in args.also]:
            r = _run(case, variant, args.seed)
            runs.setdefault(f"{case}: {variant}", []).append(r)
            print(f"# repeat {k + 1}, {case}, {variant}: cpu {r['cpu_s']:.3f} s, "
                  f"digest {r['digest']}", flush=True)
    per_anchor = [statistics.median(r["per_anchor_s"] for r in rs) for rs in scale.values()]
    median = statistics.median(per_anchor)
    print(f"\n# median per anchor of the scale rows (median over {args.repeats} repeats per "
          f"size): {1e3 * median:.3f} ms (limit 10x: {1e4 * median:.2f} ms per anchor)\n")
    print("| case: variant | anchors | cpu (runs) | checks | removed | cpu per anchor "
          "| / median | cpu per check | digest | rounds of the first run (checks, s) |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---|---|")
    for name, rs in runs.items():
        r = rs[0]
        cpu = statistics.median(x["cpu_s"] for x in rs)
        per = cpu / r["anchors"]
        rounds = ", ".join(f"{n} {c} ({s:.2f})" for n, c, _, s in r["rounds"])
        digests = ", ".join(sorted({x["digest"] for x in rs}))
        print(f"| {name} | {r['anchors']} | {cpu:.2f} s ("
              + ", ".join(f"{x['cpu_s']:.2f}" for x in rs)
              + f") | {r['checked']} | {r['removed']} | {1e3 * per:.2f} ms | {per / median:.1f} "
              f"| {1e3 * cpu / r['checked']:.2f} ms | {digests} | {rounds} |", flush=True)
        emit({"bench": "group_floor", "record": "case", "case": name,
              "median_per_anchor_s": median, "cpu_s_runs": [x["cpu_s"] for x in rs],
              "ratio": per / median, **r})
    for n, rs in scale.items():
        r = rs[0]
        cpu = statistics.median(x["cpu_s"] for x in rs)
        print(f"| scale {n} | {r['anchors']} | {cpu:.2f} s ("
              + ", ".join(f"{x['cpu_s']:.2f}" for x in rs)
              + f") | {r['checked']} | {r['removed']} | {1e3 * cpu / r['anchors']:.3f} ms | "
              f"{cpu / r['anchors'] / median:.1f} | {1e3 * cpu / r['checked']:.2f} ms | "
              f"{r['digest']} | |")
    print_json("group_floor")
    print(f"(bench_group_floor finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
