"""A fresh T-mesh surface, before/after: construct ``TSpline(TMesh(S, T, h, v), points)``
on ``bench_insert.py``'s T-junction meshes (sides 107, 338, 1069: about 10^4, 10^5, 10^6
anchors) and evaluate its first 100 values, each version in fresh child processes.

The base revision's ``src/tsplines`` is taken with ``git archive`` (read-only) into a
temporary folder; a child imports exactly one version (``PYTHONPATH``), builds the mesh
arrays (``local_mesh_arrays``, not timed) and seeded normal random control points, then
times the construction (mesh and surface: conversion and checks) and the first
evaluation of 100 seeded random parameters (knot inference, extraction rows, blocks).
Wall and CPU time; the versions alternate child by child (``--repeats`` each); medians.
The values of both versions are compared (they must be equal).

Run: ``.venv/bin/python bench/bench_fresh_tmesh.py REV`` (``--sides 107 338`` for a
quick run).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _util import ROOT, add_common_options, begin, emit, fmt_s, print_json  # noqa: E402


def child(side: int, seed: int, values: str) -> dict:
    """Runs in a child process: one fresh surface, construct and first 100 values."""
    import tsplines as ts
    from bench_insert import local_mesh_arrays
    S, T, h, v, _ = local_mesh_arrays(side)
    rng = np.random.default_rng([seed, side])
    n = ts.TMesh(S, T, h, v).anchor_count  # the size only; this mesh is dropped
    cp = rng.normal(size=(n, 3))
    q = rng.random((100, 2))
    c0, t0 = time.process_time(), time.perf_counter()
    surf = ts.TSpline(ts.TMesh(S, T, h, v), cp)
    c1, t1 = time.process_time(), time.perf_counter()
    (s0, s1), (u0, u1) = surf.domain
    params = np.stack([float(s0) + q[:, 0] * float(s1 - s0),
                       float(u0) + q[:, 1] * float(u1 - u0)], axis=1)
    out = surf.evaluate(params)
    c2, t2 = time.process_time(), time.perf_counter()
    np.save(values, out)
    return {"anchors": n, "construct_s": t1 - t0, "construct_cpu_s": c1 - c0,
            "first_100_s": t2 - t1, "first_100_cpu_s": c2 - c1}


def main(argv=None) -> None:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--child":
        side, seed, values, result = sys.argv[2:6]
        Path(result).write_text(json.dumps(child(int(side), int(seed), values)))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev", help="git revision to compare the working tree against")
    ap.add_argument("--sides", type=int, nargs="*", default=[107, 338, 1069])
    ap.add_argument("--repeats", type=int, default=3)
    add_common_options(ap)
    args = ap.parse_args(argv)
    t_start = begin("fresh_tmesh", args)
    from bench_compare import load_revision
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                            check=True, capture_output=True, text=True).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_fresh_tmesh_") as tmp_name:
        tmp = Path(tmp_name)
        load_revision(args.rev, tmp / "base")
        srcs = {"base": tmp / "base" / "src", "new": ROOT / "src"}
        print(f"# base: {args.rev} ({commit}); new: the working tree ({srcs['new']})")
        for side in args.sides:
            res = {"base": [], "new": []}
            same = True
            for k in range(args.repeats):
                for version in (("base", "new") if k % 2 == 0 else ("new", "base")):
                    values = tmp / f"values_{version}.npy"
                    result = tmp / "result.json"
                    env = dict(os.environ, PYTHONPATH=str(srcs[version]))
                    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                                    str(side), str(args.seed), str(values), str(result)],
                                   env=env, check=True)
                    r = json.loads(result.read_text())
                    res[version].append(r)
                    emit({"bench": "fresh_tmesh", "base_rev": commit, "side": side,
                          "version": version, **r})
                same &= bool(np.array_equal(np.load(tmp / "values_base.npy"),
                                            np.load(tmp / "values_new.npy")))
            med = {v: {key: statistics.median(r[key] for r in rs) for key in rs[0]}
                   for v, rs in res.items()}
            rows.append((side, med, same))
            print(f"# side {side}: {med['new']['anchors']:.0f} anchors, construct base "
                  f"{fmt_s(med['base']['construct_s'])} new {fmt_s(med['new']['construct_s'])}; "
                  f"first 100 base {fmt_s(med['base']['first_100_s'])} new "
                  f"{fmt_s(med['new']['first_100_s'])}", flush=True)
    print()
    print(f"A fresh T-mesh surface, medians of {args.repeats} children per version (CPU time "
          "in parentheses):")
    print()
    print(f"| anchors | step | base {commit} | new | base / new (CPU) |")
    print("|---:|---|---:|---:|---:|")
    for side, med, same in rows:
        b, a = med["base"], med["new"]
        for label, key in (("construct (mesh + surface)", "construct"),
                           ("first 100 values", "first_100")):
            print(f"| {a['anchors']:.0f} | {label} | {fmt_s(b[key + '_s'])} "
                  f"({fmt_s(b[key + '_cpu_s'])}) | {fmt_s(a[key + '_s'])} "
                  f"({fmt_s(a[key + '_cpu_s'])}) | {b[key + '_cpu_s'] / a[key + '_cpu_s']:.2f} |")
        print(f"| {a['anchors']:.0f} | values equal in both versions | | | "
              f"{'yes' if same else 'NO'} |")
    print_json("fresh_tmesh")
    print(f"\n(bench_fresh_tmesh finished in {time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
