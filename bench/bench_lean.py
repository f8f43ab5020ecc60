"""Lean set-up: memory and set-up time of a large surface, tsplines against splinepy.

Every measurement runs in a fresh child process (``--child``) so that peak memory is the
operating system's count for that process alone (``resource.getrusage``, ``ru_maxrss``).
A child imports its library, then builds a clamped bicubic B-spline of ``n x n`` control
points in 3D (seeded random non-uniform knots and points) and:

1. constructs the surface (tsplines: ``TSpline.from_bspline``; splinepy: ``BSpline``);
2. evaluates 100 random parameters on the fresh surface (``first 100``);
3. evaluates 10^6 random parameters (``first 10^6``: set-up included);
4. evaluates the same 10^6 parameters twice more (``set-up 10^6``: the faster of two).

``construct + first 100 + first 10^6`` is steps 1-3 together (the set-up target of
issue 13: construction plus the first evaluation of 10^6 points).

``added`` memory is the peak RSS minus the RSS after the imports (the surface, the
parameters, the results and every cache: what the issue measured); ``peak`` is the whole
process. The libraries alternate child by child (A B A B ...), ratios are taken pair by
pair and the median is printed. ``--base REV`` adds tsplines of another git revision
(``git archive`` into a temporary folder, nothing in the repository changes).

Also (``--paired N``): 10^6 points once set up with both libraries in one child,
alternating call by call, so that the ratio is not moved by the machine's load changing
between children.

Also (``--info N``): ``tsplines info`` on a written N x N JSON file, timed as a whole
command in a child (wall and CPU seconds), next to a child that only reads the file, and
(``--write``) ``tsplines.write`` of the read surface timed inside a child.

Run: ``.venv/bin/python bench/bench_lean.py --sizes 100 700`` (``--sizes 1000`` once: it
needs a few GB with old revisions).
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))


# ------------------------------------------------------------------ child side
def make_data(n: int, seed: int = 20240611):
    import numpy as np
    rng = np.random.default_rng(seed + n)
    knots = []
    for _ in range(2):
        inner = np.sort(rng.random(n - 4))
        inner = np.unique(np.round(inner * 2 ** 40)) / 2 ** 40  # distinct, inside (0, 1)
        while len(inner) < n - 4:  # (practically never)
            inner = np.unique(np.r_[inner, rng.random(n - 4 - len(inner))])
        inner = inner[(inner > 0) & (inner < 1)]
        knots.append(np.concatenate([np.zeros(4), inner[:n - 4], np.ones(4)]))
    cp = rng.normal(size=(n, n, 3))
    q = rng.random((10 ** 6, 2))
    return knots[0], knots[1], cp, q


def child(lib: str, n: int, cache_mb: float | None = None) -> None:
    import resource

    def rss() -> float:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

    if lib == "splinepy":
        import splinepy

        def construct(ku, kv, cp):
            return splinepy.BSpline(degrees=[3, 3], knot_vectors=[ku.tolist(), kv.tolist()],
                                    control_points=cp.transpose(1, 0, 2).reshape(-1, 3))

        def evaluate(s, q):
            return s.evaluate(q, nthreads=1)
    else:
        import tsplines
        if cache_mb is not None:
            import tsplines.cells
            tsplines.cells.CACHE_BYTES = int(cache_mb * 2 ** 20)

        def construct(ku, kv, cp):
            return tsplines.TSpline.from_bspline(ku, kv, cp)

        def evaluate(s, q):
            return s.evaluate(q)
    base = rss()
    ku, kv, cp, q = make_data(n)
    t0 = time.perf_counter()
    surface = construct(ku, kv, cp)
    t1 = time.perf_counter()
    evaluate(surface, q[:100])
    t2 = time.perf_counter()
    x = evaluate(surface, q)
    t3 = time.perf_counter()
    again = []
    for _ in range(2):
        del x
        t = time.perf_counter()
        x = evaluate(surface, q)
        again.append(time.perf_counter() - t)
    peak = rss()
    print(json.dumps({"lib": lib, "n": n, "construct_s": t1 - t0, "first100_s": t2 - t1,
                      "first_1e6_s": t3 - t2, "again_1e6_s": min(again),
                      "setup_s": t2 - t0, "setup_1e6_s": t3 - t0, "peak_mb": peak,
                      "added_mb": peak - base,
                      "check": float(x[:1000].sum())}))


def paired_child(n: int, repeats: int) -> None:
    """Both libraries in one process, set up, then 10^6 points alternately (A B A B ...):
    each ratio is taken between two neighbouring calls, so a change of the machine's load
    between children does not enter it (no memory figures here)."""
    import splinepy

    import tsplines
    ku, kv, cp, q = make_data(n)
    ts = tsplines.TSpline.from_bspline(ku, kv, cp)
    sp = splinepy.BSpline(degrees=[3, 3], knot_vectors=[ku.tolist(), kv.tolist()],
                          control_points=cp.transpose(1, 0, 2).reshape(-1, 3))
    ts.evaluate(q)
    sp.evaluate(q, nthreads=1)
    a, b = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        ts.evaluate(q)
        a.append(time.perf_counter() - t)
        t = time.perf_counter()
        sp.evaluate(q, nthreads=1)
        b.append(time.perf_counter() - t)
    print(json.dumps({"n": n, "tsplines_s": a, "splinepy_s": b}))


# ------------------------------------------------------------------ parent side
def base_tree(rev: str, folder: Path) -> Path:
    data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src/tsplines"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")
    return folder / "src"


def run_child(lib: str, n: int, src: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    cmd = [sys.executable, __file__, "--child", "tsplines" if lib != "splinepy" else "splinepy",
           "--n", str(n)]
    if "cache=" in lib:  # "tsplines cache=<MB>": the working tree with another cache size
        cmd += ["--cache-mb", lib.split("cache=")[1].split()[0]]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    rec = json.loads(out.strip().splitlines()[-1])
    rec["lib"] = lib
    return rec


def info_case(n: int, libs: dict, repeats: int, with_write: bool = False) -> list[tuple]:
    """``tsplines info FILE`` as a whole command (wall and CPU seconds), reading FILE
    alone and (``with_write``) ``tsplines.write`` of the read surface, on an n x n
    B-spline written as JSON; each version in its own child."""
    import resource

    import tsplines
    folder = tempfile.TemporaryDirectory()
    path = Path(folder.name) / f"bspline_{n}.json"
    ku, kv, cp, _ = make_data(n)
    tsplines.write(tsplines.TSpline.from_bspline(ku, kv, cp), path)
    read = ("from tsplines.cli._common import load; import sys; load(sys.argv[1])")
    write = ("import sys, time, tsplines; s = tsplines.read(sys.argv[1]); t = time.perf_counter(); "
             "tsplines.write(s, sys.argv[2]); print(time.perf_counter() - t)")
    out = []
    for lib, src in libs.items():
        if lib == "splinepy":
            continue
        env = dict(os.environ, PYTHONPATH=str(src))
        times = {"info": [], "read": [], "info_cpu": [], "write": []}
        for _ in range(repeats):
            for what, cmd in (("info", [sys.executable, "-m", "tsplines", "info", str(path)]),
                              ("read", [sys.executable, "-c", read, str(path)])):
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                t = time.perf_counter()
                subprocess.run(cmd, env=env, check=True, capture_output=True)
                times[what].append(time.perf_counter() - t)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                if what == "info":  # CPU seconds: less sensitive to a shared machine
                    times["info_cpu"].append(after.ru_utime + after.ru_stime
                                             - before.ru_utime - before.ru_stime)
            if with_write:
                res = subprocess.run([sys.executable, "-c", write, str(path),
                                      str(path.with_name("copy.json"))],
                                     env=env, check=True, capture_output=True, text=True)
                times["write"].append(float(res.stdout.strip().splitlines()[-1]))
        out.append((lib, statistics.median(times["info"]), statistics.median(times["read"]),
                    statistics.median(times["info_cpu"]),
                    statistics.median(times["write"]) if times["write"] else None))
    return out


def run_paired(n: int, repeats: int) -> dict:
    """:func:`paired_child` in a child process (this working tree's tsplines)."""
    from _util import emit
    cmd = [sys.executable, __file__, "--child", "paired", "--n", str(n), "--repeats",
           str(max(repeats, 5))]
    out = subprocess.run(cmd, env=dict(os.environ, PYTHONPATH=str(ROOT / "src")),
                         check=True, capture_output=True, text=True).stdout
    rec = json.loads(out.strip().splitlines()[-1])
    emit({"bench": "lean", "record": "paired", **rec})
    return rec


def print_paired(paired: list[dict]) -> None:
    if not paired:
        return
    print("### 10^6 points once set up, both libraries in one process, alternating "
          "(ratios of neighbouring calls)")
    print()
    print("| n x n | calls | tsplines median (s) | splinepy median (s) | "
          "ratios (min, median, max) |")
    print("|---|---:|---:|---:|---|")
    for rec in paired:
        r = sorted(x / y for x, y in zip(rec["tsplines_s"], rec["splinepy_s"]))
        print(f"| {rec['n']} | {len(r)} | {statistics.median(rec['tsplines_s']):.4g} | "
              f"{statistics.median(rec['splinepy_s']):.4g} | {r[0]:.2f}, "
              f"{statistics.median(r):.2f}, {r[-1]:.2f} |")
    print()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[100, 700])
    ap.add_argument("--repeats", type=int, default=3, help="children per library and size")
    ap.add_argument("--base", help="also measure tsplines of this git revision")
    ap.add_argument("--info", type=int, nargs="*", default=[],
                    help="also time `tsplines info` on an n x n JSON file, for these n")
    ap.add_argument("--write", action="store_true",
                    help="with --info: also time tsplines.write of the read surface (in a child)")
    ap.add_argument("--cache-mb", type=float, nargs="*", default=[],
                    help="also the working tree with tsplines.cells.CACHE_BYTES of these MB")
    ap.add_argument("--paired", type=int, nargs="*", default=[],
                    help="also time 10^6 points once set up with both libraries in one "
                         "process, alternating, for these n")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--json", help="also append the JSON records to this file")
    args = ap.parse_args(argv)
    if args.child == "paired":
        paired_child(args.n, args.repeats)
        return
    if args.child:
        child(args.child, args.n, args.cache_mb[0] if args.cache_mb else None)
        return
    from _util import add_json_sink, emit, print_machine
    if args.json:
        add_json_sink(args.json)
    print_machine("lean")
    tmp = tempfile.TemporaryDirectory()
    libs = {"tsplines": ROOT / "src", "splinepy": ROOT / "src"}
    for mb in args.cache_mb:
        libs[f"tsplines cache={mb:g} MB"] = ROOT / "src"
    if args.base:
        libs[f"tsplines@{args.base}"] = base_tree(args.base, Path(tmp.name))
    rows = []
    for n in args.sizes:
        recs: dict[str, list[dict]] = {k: [] for k in libs}
        for _ in range(args.repeats):
            for lib, src in libs.items():
                recs[lib].append(run_child(lib, n, src))
        for lib, rs in recs.items():
            emit({"bench": "lean", "record": "child", "lib": lib, "n": n, "runs": rs})
        rows.append((n, recs))
    infos = [(n, info_case(n, libs, args.repeats, args.write)) for n in args.info]
    for n, res in infos:
        emit({"bench": "lean", "record": "info", "n": n,
              "results": [{"lib": a, "info_s": b, "read_s": c, "info_cpu_s": d, "write_s": e}
                          for a, b, c, d, e in res]})
    paired = [run_paired(n, args.repeats) for n in args.paired]
    keys = [("added_mb", "added memory (MB)"), ("peak_mb", "peak RSS (MB)"),
            ("setup_s", "set-up: construct + first 100 points (s)"),
            ("first100_s", "first 100 points on a fresh surface (s)"),
            ("first_1e6_s", "first 10^6 points, set-up included (s)"),
            ("setup_1e6_s", "construct + first 100 + first 10^6 points (s)"),
            ("again_1e6_s", "10^6 points once set up (s)")]
    print()
    for n, recs in rows:
        print(f"### {n} x {n} control points ({n * n} anchors), medians of "
              f"{args.repeats} children per library; ratios pair by pair")
        print()
        names = list(recs)
        print("| quantity | " + " | ".join(names) + " | " + " | ".join(
            f"{a} / splinepy" for a in names if a != "splinepy") + " |")
        print("|---|" + "---:|" * (2 * len(names) - 1))
        for key, label in keys:
            med = {a: statistics.median(r[key] for r in recs[a]) for a in names}
            ratios = [statistics.median(x[key] / y[key] for x, y in zip(recs[a], recs["splinepy"]))
                      for a in names if a != "splinepy"]
            fmt = (lambda v: f"{v:.1f}") if key.endswith("mb") else (lambda v: f"{v:.4g}")
            print(f"| {label} | " + " | ".join(fmt(med[a]) for a in names) + " | "
                  + " | ".join(f"{r:.2f}" for r in ratios) + " |")
        print()
    print_paired(paired)
    for n, res in infos:
        print(f"### `tsplines info` on a {n} x {n} B-spline JSON file ({n * n} control points), "
              f"whole command, median of {args.repeats}")
        print()
        print("| version | info (s) | info, CPU (s) | reading the file alone (s) | "
              "info minus reading (s) | write (s) |")
        print("|---|---:|---:|---:|---:|---:|")
        for lib, t_info, t_read, cpu, t_write in res:
            wr = "-" if t_write is None else f"{t_write:.3g}"
            print(f"| {lib} | {t_info:.3g} | {cpu:.3g} | {t_read:.3g} | {t_info - t_read:.3g} "
                  f"| {wr} |")
        print()


if __name__ == "__main__":
    main()
