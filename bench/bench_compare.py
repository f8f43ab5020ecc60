"""Before/after: the working tree's tsplines against another revision, in one process.

The other revision's ``src/tsplines`` is taken with ``git archive`` (read-only; nothing in
the repository changes) into a temporary folder and imported as the package
``tsplines_base``; both versions then evaluate the surface of ``bench_evaluate.py`` at the
same parameters, with interleaved repeats. Reports times, speed-ups and the largest
difference between the two versions' results. Not part of ``run_all.py``.

With ``--local`` it compares the local operations instead, on the meshes of
``bench_insert.py`` (about 10^2 ... 10^5 anchors): one ``insert`` at an existing-knot edge
point and at a new knot value, each from the same input surface, and one ``remove``
decision for a just-inserted point (the surfaces of ``bench_remove.py``); both versions
alternate call by call (``--calls`` per size and kind, after a warm-up call that builds
the input's tables). Reports the medians, the ratio new / base and the largest difference
between the two versions' new control points.

With ``--simplify`` it compares exact ``simplify`` (strategy ``"worklist"``): on the
scale benchmark's meshes (``bench_scale.build``, ``--sizes``, default 10^3 and 10^4
anchors) and on the slow cases of ``bench_slow_cases.py``; one call per version and mesh,
each cut off after ``--limit`` seconds of CPU time (by a CPU-time timer signal, so a
single long check is cut off too; CPU time, since other jobs may share the machine). Reports CPU and wall time of both versions, their ratio, and
whether the results agree (the same removed anchors; the largest difference of the final
control points, relative to the bounding-box diagonal of the input's).

Run: ``.venv/bin/python bench/bench_compare.py REV`` (e.g. ``HEAD`` or a commit id),
``.venv/bin/python bench/bench_compare.py REV --local``,
``.venv/bin/python bench/bench_compare.py REV --simplify``.
"""

from __future__ import annotations

import argparse
import importlib.util
import io
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import (add_json_sink, emit, fmt_s, print_json, print_machine,  # noqa: E402
                   time_group, timeit)
from bench_evaluate import make_bspline, make_queries  # noqa: E402

import tsplines  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def load_revision(rev: str, folder: Path):
    """Import ``src/tsplines`` of git revision ``rev`` as the package ``tsplines_base``."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src/tsplines"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")
    pkg = folder / "src" / "tsplines"
    spec = importlib.util.spec_from_file_location("tsplines_base", pkg / "__init__.py",
                                                  submodule_search_locations=[str(pkg)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["tsplines_base"] = module
    spec.loader.exec_module(module)
    return module


def rel(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def compare_local(lib: dict, commit: str, calls: int, sides, seed: int) -> None:
    """``--local``: insert and remove, both versions alternating call by call."""
    import gc
    import statistics
    from bench_insert import Case
    from bench_remove import refined_surface

    def timed(fn):
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        return time.perf_counter() - t0, out

    def versions(k):  # alternate which version goes first
        return ("base", "new") if k % 2 else ("new", "base")

    rows = []
    for side in sides:
        case = Case(side, seed)
        surf = {k: m.TSpline(m.TMesh(case.S, case.T, case.h, case.v), case.cp) for k, m in lib.items()}
        jobs = []
        for kind in ("existing", "new"):
            rng = np.random.default_rng([seed, side, 11 if kind == "existing" else 12])
            pts = (case.existing_points if kind == "existing" else case.new_points)(rng, calls + 1)
            jobs.append((f"insert ({kind} knot values)", surf,
                         lambda m, s, p: m.insert(s, *p).surface, pts))
        refined, idx, _ = refined_surface(case, min(40, len(case.blocks)), seed)
        rm = refined.tmesh
        rsurf = {k: m.TSpline(m.TMesh(rm.s_knots, rm.t_knots, rm.horizontal, rm.vertical),
                              refined.control_points) for k, m in lib.items()}
        jobs.append(("remove (decision, removable point)", rsurf,
                     lambda m, s, p: m.remove(s, p).removable, [idx[k % len(idx)] for k in range(calls + 1)]))
        for name, surfaces, op, pts in jobs:
            for k, m in lib.items():
                op(m, surfaces[k], pts[0])  # warm-up: the input's tables
            times = {"base": [], "new": []}
            diff = 0.0
            for q, p in enumerate(pts[1:]):
                out = {}
                for k in versions(q):
                    dt, out[k] = timed(lambda: op(lib[k], surfaces[k], p))
                    times[k].append(dt)
                if isinstance(out["new"], bool):
                    if out["new"] != out["base"]:
                        raise SystemExit(f"{name}: the versions disagree at {p}")
                else:
                    diff = max(diff, rel(out["new"].control_points, out["base"].control_points))
            b, a = statistics.median(times["base"]), statistics.median(times["new"])
            rows.append((len(surfaces["new"]), name, b, a, diff))
            emit({"bench": "compare", "record": "local", "base_rev": commit, "operation": name,
                  "anchors": len(surfaces["new"]), "calls": calls, "base_s": b, "new_s": a,
                  "new_over_base": a / b, "max_difference": diff})
            print(f"# {len(surfaces['new'])} anchors, {name}: base {fmt_s(b)}, new {fmt_s(a)}",
                  flush=True)
    print()
    print(f"Median of {calls} calls per row, the two versions alternating call by call:")
    print()
    print(f"| anchors | operation | base {commit} | new (working tree) | new / base "
          "| max difference of the new control points |")
    print("|---:|---|---:|---:|---:|---:|")
    for n, name, b, a, d in rows:
        print(f"| {n} | {name} | {fmt_s(b)} | {fmt_s(a)} | {a / b:.2f} | "
              + ("(same decisions)" if name.startswith("remove") else f"{d:.1e}") + " |")


class _Cutoff(Exception):
    """Raised by the timer signal of :func:`_simplify_timed`."""


def _simplify_timed(m, surface, limit: float):
    """``m.simplify(surface)`` with a CPU-time limit: (cpu s, wall s, result or None)."""
    import gc
    import signal

    def stop(signum, frame):
        raise _Cutoff
    gc.collect()
    old = signal.signal(signal.SIGPROF, stop)
    w0, c0 = time.perf_counter(), time.process_time()
    signal.setitimer(signal.ITIMER_PROF, limit)
    try:
        res = m.simplify(surface)
    except _Cutoff:
        res = None
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)
    return time.process_time() - c0, time.perf_counter() - w0, res


def compare_simplify(lib: dict, commit: str, sizes, limit: float, seed: int,
                     slow: bool, peaks=(30, 100), only=None) -> None:
    """``--simplify``: exact simplify on the scale meshes and the slow cases."""
    import bench_slow_cases
    from bench_scale import build

    def convert(m, surf):
        t = surf.tmesh
        return m.TSpline(m.TMesh(t.s_knots, t.t_knots, t.horizontal, t.vertical),
                         surf.control_points, surf.weights)

    cases = [(f"scale ~{n}", lambda m, n=n: convert(m, build(n, seed)[1])) for n in sizes]
    if slow:
        cases += [(name, lambda m, make=make: make(m, seed))
                  for name, make in bench_slow_cases.cases(False, tuple(peaks))
                  if only is None or name in only]
    rows = []
    for name, make in cases:
        new_surface = make(lib["new"])
        surfaces = {"new": new_surface, "base": convert(lib["base"], new_surface)}
        out = {}
        for k in ("base", "new"):
            out[k] = _simplify_timed(lib[k], surfaces[k], limit)
            print(f"# {name} ({len(new_surface)} anchors), {k}: cpu {fmt_s(out[k][0])}, wall "
                  f"{fmt_s(out[k][1])}" + ("" if out[k][2] is not None else " (cut off)"),
                  flush=True)
        rb, rn = out["base"][2], out["new"][2]
        agree, diff = "-", None
        if rb is not None and rn is not None:
            same = [a.index for a in rb.removed] == [a.index for a in rn.removed]
            same_set = {a.index for a in rb.removed} == {a.index for a in rn.removed}
            cp = new_surface.control_points
            diag = float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))
            mb, mn = rb.surface.tmesh, rn.surface.tmesh  # of two packages: compare arrays
            if (tuple(mb.s_knots), tuple(mb.t_knots)) == (tuple(mn.s_knots), tuple(mn.t_knots)) \
                    and np.array_equal(mb.horizontal, mn.horizontal) \
                    and np.array_equal(mb.vertical, mn.vertical):
                diff = float(np.abs(rb.surface.control_points - rn.surface.control_points).max()
                             / diag)
            agree = ("same removals" if same else "same removed set" if same_set
                     else "DIFFERENT removals")
            if diff is None:
                agree += ", DIFFERENT mesh"
        rows.append((name, len(new_surface), out, agree, diff))
        emit({"bench": "compare", "record": "simplify", "base_rev": commit, "case": name,
              "anchors": len(new_surface), "limit_s": limit,
              **{f"{k}_{q}": v for k in out for q, v in
                 (("cpu_s", out[k][0]), ("wall_s", out[k][1]),
                  ("finished", out[k][2] is not None),
                  ("removed", None if out[k][2] is None else len(out[k][2].removed)))},
              "agreement": agree, "max_cp_difference": diff})
    print()
    print(f"Exact simplify (worklist), one call per version, cut off after {fmt_s(limit)} CPU:")
    print()
    print(f"| case | anchors | base {commit} cpu (wall) | new cpu (wall) | base / new (cpu) "
          "| removed (base, new) | results | max cp difference / diagonal |")
    print("|---|---:|---:|---:|---:|---:|---|---:|")
    for name, n, out, agree, diff in rows:
        cell = {k: (f"{fmt_s(out[k][0])} ({fmt_s(out[k][1])})"
                    + ("" if out[k][2] is not None else " cut off")) for k in out}
        rem = {k: "-" if out[k][2] is None else str(len(out[k][2].removed)) for k in out}
        ratio = out["base"][0] / out["new"][0]
        print(f"| {name} | {n} | {cell['base']} | {cell['new']} | "
              + (">= " if out["base"][2] is None else "") + f"{ratio:.1f} | "
              f"{rem['base']}, {rem['new']} | {agree} | "
              + ("-" if diff is None else f"{diff:.1e}") + " |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev", help="git revision to compare the working tree against")
    ap.add_argument("--local", action="store_true",
                    help="compare insert and remove (bench_insert's meshes) instead")
    ap.add_argument("--calls", type=int, default=60, help="--local: calls per size and kind")
    ap.add_argument("--quick", action="store_true", help="--local: the two small meshes only")
    ap.add_argument("--simplify", action="store_true",
                    help="compare exact simplify (scale meshes and bench_slow_cases) instead")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 10000],
                    help="--simplify: scale benchmark sizes")
    ap.add_argument("--limit", type=float, default=300.0,
                    help="--simplify: CPU-time limit per call (s)")
    ap.add_argument("--peaks", type=int, nargs="*", default=[30, 100],
                    help="--simplify: sizes of the peaks cases")
    ap.add_argument("--cases", nargs="*", default=None,
                    help="--simplify: only these slow cases (names as printed)")
    ap.add_argument("--no-slow", action="store_true",
                    help="--simplify: the scale meshes only")
    ap.add_argument("--points", type=int, default=10 ** 6)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--json", help="also append the JSON records to this file")
    args = ap.parse_args(argv)
    if args.json:
        add_json_sink(args.json)
    t_start = time.perf_counter()
    print_machine("compare")
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                            check=True, capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        base = load_revision(args.rev, Path(tmp))
        print(f"# base: {args.rev} ({commit}); new: the working tree "
              f"({Path(tsplines.__file__).parent})")
        if args.simplify:
            compare_simplify({"base": base, "new": tsplines}, commit, args.sizes, args.limit,
                             args.seed, not args.no_slow, args.peaks, args.cases)
            print_json("compare")
            print(f"\n(bench_compare finished in {time.perf_counter() - t_start:.1f} s)")
            return
        if args.local:
            compare_local({"base": base, "new": tsplines}, commit, args.calls,
                          (11, 34) if args.quick else (11, 34, 107, 338), args.seed)
            print_json("compare")
            print(f"\n(bench_compare finished in {time.perf_counter() - t_start:.1f} s)")
            return
        ku, kv, cp = make_bspline(args.seed)
        q = make_queries(args.points, args.seed)
        lib = {"base": base, "new": tsplines}
        make = {k: (lambda m=m: m.TSpline.from_bspline(ku, kv, cp)) for k, m in lib.items()}
        surf = {k: f() for k, f in make.items()}
        for s in surf.values():
            s.evaluate(q[:10])
            s.basis_matrix(q[:10])
        setup = {k: timeit(lambda s: (s._extraction, s._cell_bezier), setup=f, repeats=5)
                 for k, f in make.items()}
        ops = {
            "evaluate": lambda s: s.evaluate(q),
            "derivatives": lambda s: s.derivatives(q),
            "basis_matrix": lambda s: s.basis_matrix(q),
        }
        from scipy.interpolate import NdBSpline
        ref = NdBSpline((ku, kv), cp, 3)(q)
        vs_scipy = {k: rel(s.evaluate(q), ref) for k, s in surf.items()}
        emit({"bench": "compare", "record": "evaluate_vs_scipy", "base_rev": commit, **vs_scipy})
        rows = []
        for name, op in ops.items():
            t = time_group({k: (lambda s=s, op=op: op(s)) for k, s in surf.items()},
                           repeats=args.repeats)
            a, b = op(surf["new"]), op(surf["base"])
            if name == "derivatives":
                diff = max(rel(a[0], b[0]), rel(a[1], b[1]))
            elif name == "basis_matrix":
                diff = float(abs(a - b).max())
            else:
                diff = rel(a, b)
            rows.append((name, t["base"], t["new"], diff))
            emit({"bench": "compare", "record": name, "base_rev": commit, "points": len(q),
                  "base_s": t["base"]["median"], "new_s": t["new"]["median"],
                  "speedup": t["base"]["median"] / t["new"]["median"], "max_difference": diff})
        emit({"bench": "compare", "record": "setup", "base_rev": commit,
              "base_s": setup["base"]["median"], "new_s": setup["new"]["median"]})
    print()
    print(f"{len(q)} points, median (min) of {args.repeats} interleaved repeats:")
    print()
    print(f"| operation | base {commit} | new (working tree) | speed-up | max difference |")
    print("|---|---:|---:|---:|---:|")
    for name, b, a, d in rows:
        print(f"| {name} | {fmt_s(b['median'])} ({fmt_s(b['min'])}) | {fmt_s(a['median'])} "
              f"({fmt_s(a['min'])}) | {b['median'] / a['median']:.2f} | {d:.1e} |")
    print(f"| set-up (extraction + cell coefficients, fresh surface) "
          f"| {fmt_s(setup['base']['median'])} | {fmt_s(setup['new']['median'])} "
          f"| {setup['base']['median'] / setup['new']['median']:.2f} | |")
    print("\n(max difference: relative, max |new - base| / max(1, max |base|); for the basis "
          "matrix absolute)")
    print(f"evaluate against scipy NdBSpline (same measure): base {vs_scipy['base']:.1e}, "
          f"new {vs_scipy['new']:.1e}")
    print_json("compare")
    print(f"\n(bench_compare finished in {time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
