"""The whole-mesh queries whose builder "one state per mesh" (docs/design.md) changed:
a base revision against the working tree, CPU time, in alternating child processes.

Meshes at about 10^6 anchors: a full tensor grid (``--grid`` functions per direction,
``TMesh.from_grid``), ``bench_insert.py``'s T-junction mesh (``--side``) built from its
segments, and the same mesh after one ``insert`` (a mesh made by an edit: only its
tables). Each figure is the smallest of a few calls, each on a fresh copy of the mesh
(``TMesh._trusted`` of the same segments; for the edited mesh a new insertion), in one
child process per version and round; the table shows the median over ``--rounds``
rounds and the ratio new / base. CPU time (``time.process_time``) because the machine
is shared: wall time of identical code swings 1.5x here.

Run: ``.venv/bin/python bench/bench_one_state.py f9ad495`` (``--rounds 1 --side 338
--grid 300`` for a quick run).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
ROOT = HERE.parent.parent


def _cpu(fn, make, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        obj = make()
        t0 = time.process_time()
        fn(obj)
        best = min(best, time.process_time() - t0)
    return best


def child(what: str, side: int, grid: int) -> dict:
    sys.path.insert(0, str(HERE.parent))
    import numpy as np
    import tsplines
    from tsplines import TMesh, TSpline
    from bench_insert import local_mesh_arrays
    out = {}
    if what == "grid":
        k = [0, 0, 0] + list(range(grid - 2)) + [grid - 3] * 3
        m0 = TMesh.from_grid(k, k)
    else:
        S, T, h, v, blocks = local_mesh_arrays(side)
        m0 = TMesh(S, T, h, v)
    if what == "edited":
        surf = TSpline(m0, np.zeros((m0.anchor_count, 3)))
        # non-vertex edge points (a + 1, b + 1) of the blocks: existing knot values
        points = iter([(S[a + 1], T[b + 1]) for a, b in blocks[::7].tolist()])

        def make():
            return tsplines.insert(surf, *next(points)).surface.tmesh
    else:
        def make():
            return TMesh._trusted(m0.s_knots, m0.t_knots, m0.horizontal, m0.vertical)
    calls = {
        "validate": lambda m: m.validate(),
        "t_junctions": lambda m: m.t_junctions(),
        "anchor_count": lambda m: m.anchor_count,
        "anchor_indices": lambda m: m.anchor_indices,
        "knot_indices of 1 point": lambda m: m.knot_indices([(m.M // 2, m.N // 2)]),
        "anchor_position of 1 point": lambda m: m.anchor_position(m.M // 2, m.N // 2),
        "without_empty_lines": lambda m: m.without_empty_lines(),
    }
    if what != "grid":
        calls["anchor_knot_indices"] = lambda m: m.anchor_knot_indices
    for name, fn in calls.items():
        out[name] = _cpu(fn, make, 2 if what == "edited" else 3)
    if what == "local":
        def validated():
            m = make()
            m.validate()
            return m
        out["anchor_knot_indices after validate"] = _cpu(lambda m: m.anchor_knot_indices,
                                                          validated, 2)
        rng = np.random.default_rng(0)
        cp = rng.normal(size=(m0.anchor_count, 3))
        (s0, s1), (t0, t1) = m0.domain
        q = rng.uniform(0.1, 0.9, (100, 2)) * [float(s1 - s0), float(t1 - t0)]
        q += [float(s0), float(t0)]
        out["TSpline(mesh, cp) + 100 points"] = _cpu(lambda m: TSpline(m, cp).evaluate(q),
                                                     make, 2)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev", help="git revision to compare the working tree against")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--side", type=int, default=1069, help="T-junction mesh (1069: 10^6 anchors)")
    ap.add_argument("--grid", type=int, default=1000, help="functions per direction of the grid")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child[0], int(args.child[1]), int(args.child[2]))))
        return
    res: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench_one_state_") as tmp:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", args.rev,
                               "src/tsplines"], check=True, capture_output=True).stdout
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(tmp, filter="data")
        srcs = {"base": str(Path(tmp) / "src"), "new": str(ROOT / "src")}
        for r in range(args.rounds):
            for what in ("grid", "local", "edited"):
                for ver in ("base", "new") if r % 2 == 0 else ("new", "base"):
                    env = dict(os.environ, PYTHONPATH=srcs[ver])
                    got = subprocess.run([sys.executable, str(HERE), args.rev, "--child", what,
                                          str(args.side), str(args.grid)],
                                         env=env, capture_output=True, text=True)
                    if got.returncode:
                        raise SystemExit(got.stderr)
                    for k, v in json.loads(got.stdout).items():
                        res.setdefault((what, k), {}).setdefault(ver, []).append(v)
    print(f"load average at the end: {os.getloadavg()}; rounds: {args.rounds}; "
          f"grid {args.grid} x {args.grid}, T-junction side {args.side}")
    print()
    print(f"| mesh | call | base {args.rev} (CPU) | new (CPU) | new / base |")
    print("|---|---|---:|---:|---:|")
    names = {"grid": "full grid", "local": "T-junctions, from segments",
             "edited": "T-junctions, made by an edit"}
    for (what, k), d in res.items():
        a, b = statistics.median(d["base"]), statistics.median(d["new"])
        print(f"| {names[what]} | {k} | {a * 1e3:.1f} ms | {b * 1e3:.1f} ms "
              f"| {b / a if a else float('nan'):.2f} |")


if __name__ == "__main__":
    main()
