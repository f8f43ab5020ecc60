"""Issue 13 before/after: the working tree against a base revision, every figure of the issue
in one run, each measured in a fresh child process.

The base revision's ``src/tsplines`` is taken with ``git archive`` into a temporary folder
(:func:`bench_compare.load_revision`, read-only; nothing in the repository changes). Each
measurement below runs in a child process (``python bench/bench_issue13.py --child ...``)
whose ``PYTHONPATH`` is that folder's ``src`` (base) or this tree's ``src`` (new), so the
child imports exactly one version as ``tsplines`` (checked), starts with nothing cached,
and reports its own peak RSS (``getrusage(RUSAGE_SELF).ru_maxrss``). Children run one at a
time; a child that passes its time limit is stopped and reported as "> limit"; each child
runs under an address-space limit (``--max-gb``, default 80 % of the memory available at
the start) so that a runaway cannot take the shared machine down (reported as "memory").
The inputs (files) are written once, by the base version's own writer, and read by both
versions (so the new version also shows that it reads the old files).

Sections (``--parts``):

* ``eval``: a bicubic B-spline of n x n control points (``_util.random_bspline``, the
  surface of ``bench_evaluate.py`` at other sizes; n = 300, 700, 1000) and 10^6 seeded
  random parameters. Per child: construct (``TSpline.from_bspline``) and evaluate 100
  points (the time to the first values of a fresh surface), then evaluate the 10^6 points
  (the first time, so it includes whatever set-up remains), then again (median of
  ``--repeats``: evaluation once set up); peak RSS and its increase over the RSS before
  construction (the data and the imports). splinepy (``splinepy.BSpline``, ``nthreads=1``)
  does the same on the same surface in its own child (which does not import tsplines).
  The values at the first 1000 parameters are compared (relative to the bounding-box
  diagonal of the control points).
* ``info``: ``python -m tsplines info --json FILE`` on the JSON file of the n x n B-spline
  (n = 300, 1000): wall time of the whole command (interpreter start-up and import
  included), peak RSS, and whether both versions report the same figures.
* ``remove``: first removal decision on a freshly read surface (cold: new process, read,
  decide) and the second decision (warm), on ``bench_insert.py``'s T-junction meshes of
  about 10^5 and 10^6 anchors (sides 338, 1069) after 3 insertions at non-vertex edge
  points: the first inserted point (cold), the second (warm), and an original interior
  anchor that stays (warm, "not removable"); read time apart; the verdicts must agree.
* ``local``: ``bench_compare.py --local`` (insert at existing and new knot values, the
  removal decision of a just-inserted point; both versions in one process, alternating
  call by call, warm).
* ``simplify``: exact ``simplify`` (default strategy) of ``bench_scale.py``'s refined
  B-splines of about 10^3, 10^4, 10^5 anchors, read from a file (read time apart), with a
  time limit (``--limit-simplify``): CPU and wall time, checks, removed points, time per
  anchor, and whether both versions end with the same control points.
* ``slow``: the slow cases of the issue, the same way (``--limit-slow``): the bundled
  ``t_junctions`` example, and ``grid19+400`` -- a bicubic B-spline on a 19 x 19 grid of
  uniform knot lines (seeded normal random 3D points), then 400 random local insertions
  (``bench_recovery.refine``, seeded): about 4200 anchors. Each is also compared with the
  issue's target: CPU per anchor within 10x the median per anchor of the ``simplify`` rows.

At the end a table of the issue's targets with the measured values, then the JSON lines.

Run (from the repository root):
``.venv/bin/python bench/bench_issue13.py aa96ea0`` (long: the base version's slow cases take
most of it, each stopped at its limit),
``.venv/bin/python bench/bench_issue13.py aa96ea0 --quick`` (one size per section, short
limits: a few minutes; 2 min 10 s of CPU for both versions at aa96ea0),
``--parts eval info`` for some sections only, ``--json FILE`` to keep the records.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

from _util import ROOT, emit, fmt_s, random_bspline  # noqa: E402

PARTS = ("eval", "info", "remove", "local", "simplify", "slow")
VERSIONS = ("base", "new")


# =============================================================================== child side
# Everything below up to the parent side runs in a child process; it imports tsplines (the
# version on PYTHONPATH) only inside the functions.

def _maxrss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def _import_tsplines(src: str | None):
    import tsplines
    if src is not None:
        where = Path(tsplines.__file__).resolve()
        if not where.is_relative_to(Path(src).resolve()):
            raise SystemExit(f"child imported tsplines from {where}, not from {src}")
    return tsplines


def child_eval(p: dict) -> dict:
    """Construct a B-spline, evaluate 100 points, then 10^6 (first and repeated)."""
    ku, kv, cp = random_bspline(p["n_cp"], p["seed"])
    q = np.random.default_rng(p["seed"] + 1).random((p["points"], 2))
    if p["lib"] == "splinepy":
        import splinepy
        ctrl = cp.transpose(1, 0, 2).reshape(-1, 3)  # splinepy: first direction fastest

        def make():
            return splinepy.BSpline(degrees=[3, 3], knot_vectors=[ku.tolist(), kv.tolist()],
                                    control_points=ctrl)

        def ev(s, x):
            return s.evaluate(x, nthreads=1)
    else:
        ts = _import_tsplines(p["src"])

        def make():
            return ts.TSpline.from_bspline(ku, kv, cp)

        def ev(s, x):
            return s.evaluate(x)
    rss0 = _maxrss_bytes()
    c0 = time.process_time()
    t0 = time.perf_counter()
    s = make()
    t1 = time.perf_counter()
    ev(s, q[:100])
    t2 = time.perf_counter()
    first = ev(s, q)
    t3 = time.perf_counter()
    cpu_first = time.process_time() - c0
    again = []
    for _ in range(p["repeats"]):
        t = time.perf_counter()
        ev(s, q)
        again.append(time.perf_counter() - t)
    np.save(p["values"], np.asarray(first[:1000], dtype=float))
    return {"construct_s": t1 - t0, "first_100_s": t2 - t0, "first_full_s": t3 - t2,
            "to_first_full_s": t3 - t0, "cpu_to_first_full_s": cpu_first,
            "evaluate_s": statistics.median(again), "evaluate_all_s": again,
            "rss_before_bytes": rss0, "peak_rss_bytes": _maxrss_bytes(),
            "diagonal": float(np.linalg.norm(cp.reshape(-1, 3).max(0) - cp.reshape(-1, 3).min(0)))}


def _local_surface(ts, side: int, seed: int, k: int):
    """``bench_insert.py``'s mesh of ``side`` with random points, after ``k`` insertions at
    non-vertex edge points of distinct blocks (as ``bench_remove.refined_surface``); the
    inserted index points and an original interior anchor."""
    from bench_insert import local_mesh_arrays
    S, T, h, v, blocks = local_mesh_arrays(side)
    mesh = ts.TMesh(S, T, h, v)
    rng = np.random.default_rng([seed, side])
    surf = ts.TSpline(mesh, rng.normal(size=(len(mesh.anchors), 3)))
    order = rng.permutation(len(blocks))[:k]
    inserted = []
    for qb in order.tolist():
        a, b = blocks[qb].tolist()
        i, j = (a + 1, b + 1) if rng.random() < 0.5 else (a + 3, b + 3)
        res = ts.insert(surf, S[i], T[j])
        surf = res.surface
        inserted.append(res.inserted[0].knots)
    # existing knot values: the index lines do not change, so index points stay valid
    idx = [list(surf.anchor_at(s, t).index) for s, t in inserted]
    # an original anchor in the middle of a block (a, b) + (2, 1): an interior cross
    a, b = blocks[len(blocks) // 2].tolist()
    kept = [a + 2, b + 1]
    return surf, idx, kept


def child_write(p: dict) -> dict:
    """Write one input file with this version's writer; returns what the readers need."""
    ts = _import_tsplines(p["src"])
    kind = p["kind"]
    out = {}
    t0 = time.perf_counter()
    if kind == "bspline":
        ku, kv, cp = random_bspline(p["n_cp"], p["seed"])
        surf = ts.TSpline.from_bspline(ku, kv, cp)
    elif kind == "local":
        surf, idx, kept = _local_surface(ts, p["side"], p["seed"], 3)
        out.update(removable=idx, kept=kept)
    elif kind == "scale":
        from bench_scale import build
        _, surf, info = build(p["target"], p["seed"])
        out["build"] = info
    elif kind == "grid19+400":
        from bench_recovery import refine
        rng = np.random.default_rng([p["seed"], 19, 400])
        knots = [0, 0, 0] + list(range(19)) + [18] * 3
        surf = ts.TSpline.from_bspline(knots, knots, rng.normal(size=(21, 21, 3)))
        surf, attempts, _ = refine(rng, surf, 400)
        out["insertion_attempts"] = attempts
    else:
        raise SystemExit(f"unknown input kind {kind!r}")
    t1 = time.perf_counter()
    ts.write(surf, p["path"])
    out.update(anchors=len(surf), build_s=t1 - t0, write_s=time.perf_counter() - t1,
               bytes=os.path.getsize(p["path"]))
    return out


def child_info(p: dict) -> dict:
    """``tsplines info --json FILE`` in-process (the parent times the whole command)."""
    import contextlib
    import io
    buf = io.StringIO()
    t0 = time.perf_counter()
    _import_tsplines(p["src"])
    from tsplines.cli import main
    with contextlib.redirect_stdout(buf):
        code = main(["info", "--json", p["path"]])
    dt = time.perf_counter() - t0
    try:
        rep = json.loads(buf.getvalue())
    except json.JSONDecodeError:
        rep = {}
    keep = ("control_points", "dim", "rational", "index_range", "segments", "vertices",
            "bezier_elements", "analysis_suitable", "extensions", "valid")
    summary = {k: rep[k] for k in keep if k in rep}
    if isinstance(rep.get("t_junctions"), dict):
        summary["t_junctions"] = rep["t_junctions"].get("count")
    return {"exit_code": code, "in_process_s": dt, "summary": summary,
            "peak_rss_bytes": _maxrss_bytes()}


def _read(ts, p):
    if p.get("example"):
        from importlib.resources import files
        return ts.read(str(files("tsplines") / "examples" / f"{p['example']}.json"))
    return ts.read(p["path"])


def child_remove(p: dict) -> dict:
    """Read a surface, then removal decisions one after the other (cold, warm, warm)."""
    ts = _import_tsplines(p["src"])
    t0 = time.perf_counter()
    surf = _read(ts, p)
    t_read = time.perf_counter() - t0
    calls = []
    for name, idx in (("removable, first (cold)", p["removable"][0]),
                      ("removable, second (warm)", p["removable"][1]),
                      ("kept (warm)", p["kept"])):
        c = time.process_time()
        t = time.perf_counter()
        res = ts.remove(surf, tuple(idx))
        calls.append({"call": name, "s": time.perf_counter() - t,
                      "cpu_s": time.process_time() - c, "removable": bool(res.removable),
                      "removed": len(res.removed)})
    return {"anchors": len(surf), "read_s": t_read, "calls": calls,
            "peak_rss_bytes": _maxrss_bytes()}


def child_simplify(p: dict) -> dict:
    """Read a surface, then exact ``simplify`` with a time limit (progress callback)."""
    import hashlib
    ts = _import_tsplines(p["src"])
    t0 = time.perf_counter()
    surf = _read(ts, p)
    t_read = time.perf_counter() - t0
    last = {}

    class Stop(Exception):
        pass

    def progress(pr):
        last.update(pr._asdict())
        if time.perf_counter() - w0 > p["limit"]:
            raise Stop

    w0, c0 = time.perf_counter(), time.process_time()
    try:
        res = ts.simplify(surf, progress=progress)
    except Stop:
        res = None
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    out = {"anchors": len(surf), "read_s": t_read, "wall_s": wall, "cpu_s": cpu,
           "finished": res is not None, "checked": last.get("checked"),
           "progress": {k: str(v) for k, v in last.items()}, "peak_rss_bytes": _maxrss_bytes()}
    if res is not None:
        final = res.surface
        removed = sorted(tuple(str(x) for x in a.knots) for a in res.removed)
        out.update(removed=len(res.removed), final=len(final),
                   removed_digest=hashlib.sha1(repr(removed).encode()).hexdigest()[:12])
        np.save(p["values"], np.column_stack([final.control_points, final.weights]))
        cps = surf.control_points
        out["diagonal"] = float(np.linalg.norm(cps.max(0) - cps.min(0)))
    return out


CHILDREN = {"eval": child_eval, "write": child_write, "info": child_info,
            "remove": child_remove, "simplify": child_simplify}


def child_main(task: str, params: str, result: str) -> None:
    p = json.loads(params)
    if p.get("max_bytes"):
        resource.setrlimit(resource.RLIMIT_AS, (p["max_bytes"], p["max_bytes"]))
    try:
        out = CHILDREN[task](p)
    except MemoryError:
        out = {"status": "memory"}
    Path(result).write_text(json.dumps(out, default=str))


# =============================================================================== parent side
class Runner:
    """Runs children one at a time: each version's ``src`` on PYTHONPATH, a time limit,
    an address-space limit; results come back through a JSON file."""

    def __init__(self, srcs: dict, tmp: Path, max_bytes: int | None):
        self.srcs, self.tmp, self.max_bytes = srcs, tmp, max_bytes
        self.count = 0

    def run(self, task: str, version: str, params: dict, timeout: float) -> dict:
        self.count += 1
        result = self.tmp / f"result{self.count}.json"
        src = str(self.srcs[version])
        params = {**params, "src": src, "max_bytes": self.max_bytes}
        env = dict(os.environ, PYTHONPATH=src)
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", task,
               json.dumps(params), str(result)]
        t0 = time.perf_counter()
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        try:
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True,
                                  timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"status": "timeout", "limit_s": timeout,
                    "command_s": time.perf_counter() - t0}
        dt = time.perf_counter() - t0
        if proc.returncode != 0 or not result.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            status = "memory" if "MemoryError" in (proc.stderr or "") else "failed"
            return {"status": status, "returncode": proc.returncode, "error": " | ".join(tail),
                    "command_s": dt}
        out = json.loads(result.read_text())
        out.setdefault("status", "ok")
        out["command_s"] = dt
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)  # the child's CPU, user + system
        out["command_cpu_s"] = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        return out


def _mb(b) -> str:
    if b is None:
        return "-"
    return (f"{b / 2 ** 10:.0f} kB" if b < 2 ** 20 else f"{b / 2 ** 20:.0f} MB" if b < 2 ** 30
            else f"{b / 2 ** 30:.2f} GB")


def _t(r: dict, key: str) -> str:
    """A time of a child's result, or why there is none."""
    st = r.get("status", "ok")
    if st == "timeout":
        return f"> {r['limit_s']:.0f} s"
    if st != "ok":
        return st
    v = r.get(key)
    return "-" if v is None else fmt_s(v)


def _cut(r: dict, key: str) -> str:
    """Like :func:`_t`; for a run cut off at its limit the time it had taken by then."""
    if r.get("status") == "timeout":
        return f"> {fmt_s(r[key])}" if key in r else f"killed after {fmt_s(r['command_s'])}"
    return _t(r, key)


def _ratio(a: dict, b: dict, key: str) -> str:
    if a.get("status", "ok") != "ok" or b.get("status", "ok") != "ok":
        if a.get("status") == "timeout" and b.get("status", "ok") == "ok" and b.get(key):
            return f"> {a.get(key, a['limit_s']) / b[key]:.1f}"  # at least the time at cut-off
        return "-"
    if not a.get(key) or not b.get(key):
        return "-"
    return f"{a[key] / b[key]:.2f}"


def part_eval(run: Runner, args, commit, tmp, targets) -> None:
    rows = []
    for n in args.eval_sizes:
        res = {}
        for lib in ("base", "new", "splinepy"):
            version = "new" if lib == "splinepy" else lib
            vals = tmp / f"eval_{n}_{lib}.npy"
            r = run.run("eval", version, {"lib": lib if lib == "splinepy" else "tsplines",
                                          "n_cp": n, "points": args.points, "seed": args.seed,
                                          "repeats": args.repeats, "values": str(vals)},
                        args.limit_eval)
            res[lib] = r
            r["values_file"] = vals if vals.exists() else None
            print(f"# eval {n} x {n}, {lib}: to first 100 values {_t(r, 'first_100_s')}, "
                  f"first 10^6 {_t(r, 'first_full_s')}, again {_t(r, 'evaluate_s')}, "
                  f"peak {_mb(r.get('peak_rss_bytes'))}", flush=True)
        ref = res["splinepy"]
        diffs = {}
        if ref.get("values_file") is not None:
            v_ref = np.load(ref["values_file"])
            for lib in VERSIONS:
                if res[lib].get("values_file") is not None:
                    diffs[lib] = float(np.abs(np.load(res[lib]["values_file"]) - v_ref).max()
                                       / ref["diagonal"])
        for lib, r in res.items():
            r.pop("values_file", None)
            if "peak_rss_bytes" in r:
                r["rss_added_bytes"] = r["peak_rss_bytes"] - r["rss_before_bytes"]
            emit({"bench": "issue13", "record": "eval", "base_rev": commit, "n_cp": n,
                  "points": args.points, "lib": lib, **r,
                  "max_difference_vs_splinepy_rel_diagonal": diffs.get(lib)})
        rows.append((n, res, diffs))
        targets.append(("peak RSS, set-up + 10^6 points, new / splinepy", f"{n} x {n}",
                        _ratio(res["new"], res["splinepy"], "peak_rss_bytes"),
                        "<= 3" if n >= 700 else "(<= 3 at 700, 1000)",
                        _ratio(res["base"], res["splinepy"], "peak_rss_bytes")))
        targets.append(("construct + first 10^6 values, new / splinepy", f"{n} x {n}",
                        _ratio(res["new"], res["splinepy"], "to_first_full_s"), "<= 5",
                        _ratio(res["base"], res["splinepy"], "to_first_full_s")))
        targets.append(("fresh surface, 100 points, new / splinepy", f"{n} x {n}",
                        _ratio(res["new"], res["splinepy"], "first_100_s"), "<= 20",
                        _ratio(res["base"], res["splinepy"], "first_100_s")))
        targets.append(("10^6 points once set up, new / splinepy", f"{n} x {n}",
                        _ratio(res["new"], res["splinepy"], "evaluate_s"), "<= 0.5",
                        _ratio(res["base"], res["splinepy"], "evaluate_s")))
    print()
    print(f"Set-up, evaluation and memory, one child process per cell; {args.points} points; "
          f"'again': median of {args.repeats}:")
    print()
    print("| control points | version | construct | construct + 100 points | first 10^6 points "
          "| 10^6 points again | peak RSS | RSS added | max difference vs splinepy |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for n, res, diffs in rows:
        for lib in ("base", "new", "splinepy"):
            r = res[lib]
            d = diffs.get(lib)
            name = f"base {commit}" if lib == "base" else lib
            print(f"| {n} x {n} | {name} | {_t(r, 'construct_s')} | {_t(r, 'first_100_s')} "
                  f"| {_t(r, 'first_full_s')} | {_t(r, 'evaluate_s')} "
                  f"| {_mb(r.get('peak_rss_bytes'))} | {_mb(r.get('rss_added_bytes'))} "
                  f"| {'-' if d is None or lib == 'splinepy' else f'{d:.1e}'} |")
    print()
    print("| control points | ratio | base / splinepy | new / splinepy | base / new |")
    print("|---|---|---:|---:|---:|")
    for n, res, _ in rows:
        for label, key in (("construct + 100 points", "first_100_s"),
                           ("construct + 100 + first 10^6", "to_first_full_s"),
                           ("10^6 points again", "evaluate_s"), ("peak RSS", "peak_rss_bytes"),
                           ("RSS added", "rss_added_bytes")):
            print(f"| {n} x {n} | {label} | {_ratio(res['base'], res['splinepy'], key)} "
                  f"| {_ratio(res['new'], res['splinepy'], key)} "
                  f"| {_ratio(res['base'], res['new'], key)} |")
    print("\n(max difference: max |tsplines - splinepy| over the first 1000 points / bounding-box "
          f"diagonal of the control points; 'memory': the child passed its address-space limit "
          f"of {_mb(run.max_bytes)}, --max-gb)")


def _write_input(run: Runner, args, path, what: str, **params) -> dict | None:
    """Write one input file with the base version's writer (``child_write``); its record,
    or None (said on stdout) when the writing failed."""
    w = run.run("write", "base", {**params, "seed": args.seed, "path": str(path)},
                args.limit_write)
    if w.get("status") != "ok":
        print(f"# {what}: writing the input failed: {w}", flush=True)
        return None
    return w


def part_info(run: Runner, args, commit, tmp, targets) -> None:
    rows = []
    for n in args.info_sizes:
        path = tmp / f"bspline_{n}.json"
        w = _write_input(run, args, path, f"info {n} x {n}", kind="bspline", n_cp=n)
        if w is None:
            continue
        res = {v: run.run("info", v, {"path": str(path)}, args.limit_info) for v in VERSIONS}
        same = (res["base"].get("summary") == res["new"].get("summary")
                if all(r.get("status") == "ok" for r in res.values()) else None)
        for v, r in res.items():
            emit({"bench": "issue13", "record": "info", "base_rev": commit, "n_cp": n,
                  "version": v, "file_bytes": w["bytes"], **r, "same_report": same})
        print(f"# info {n} x {n}: base {_t(res['base'], 'command_s')} "
              f"(CPU {_t(res['base'], 'command_cpu_s')}), new {_t(res['new'], 'command_s')} "
              f"(CPU {_t(res['new'], 'command_cpu_s')})", flush=True)
        rows.append((n, w, res, same))
        if n >= 1000:
            targets.append(("`tsplines info` (whole command)", f"{n} x {n}",
                            _t(res["new"], "command_s"), "< 2 s", _t(res["base"], "command_s")))
    print()
    print(f"`python -m tsplines info --json FILE`, whole command (start-up included), limit "
          f"{args.limit_info:.0f} s:")
    print()
    print(f"| control points | file | base {commit} | new | base / new | CPU base, new "
          "| peak RSS base, new | same report |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for n, w, res, same in rows:
        dif = "yes" if same else "-" if same is None else "NO"
        print(f"| {n} x {n} | {_mb(w['bytes'])} | {_t(res['base'], 'command_s')} "
              f"| {_t(res['new'], 'command_s')} | {_ratio(res['base'], res['new'], 'command_s')} "
              f"| {_t(res['base'], 'command_cpu_s')}, {_t(res['new'], 'command_cpu_s')} "
              f"| {_mb(res['base'].get('peak_rss_bytes'))}, {_mb(res['new'].get('peak_rss_bytes'))}"
              f" | {dif} |")


def part_remove(run: Runner, args, commit, tmp, targets) -> None:
    rows = []
    for side in args.remove_sides:
        path = tmp / f"local_{side}.json"
        w = _write_input(run, args, path, f"remove, side {side}", kind="local", side=side)
        if w is None:
            continue
        order = VERSIONS if side % 2 else VERSIONS[::-1]
        res = {v: run.run("remove", v, {"path": str(path), "removable": w["removable"],
                                        "kept": w["kept"]}, args.limit_remove) for v in order}
        verdicts = {v: [c["removable"] for c in r["calls"]] for v, r in res.items()
                    if r.get("status") == "ok"}
        agree = len(set(map(tuple, verdicts.values()))) == 1 if len(verdicts) == 2 else None
        for v, r in res.items():
            emit({"bench": "issue13", "record": "remove_cold", "base_rev": commit, "side": side,
                  "anchors": w["anchors"], "version": v, **r, "verdicts_agree": agree})
        print(f"# remove, {w['anchors']} anchors: "
              + ", ".join(f"{v} read {_t(r, 'read_s')}, first decision {_t(_call(r, 0), 's')}"
                          for v, r in res.items()), flush=True)
        rows.append((w["anchors"], res, agree))
        if w["anchors"] >= 9 * 10 ** 5:
            targets.append(("first removal decision, freshly read", f"{w['anchors']} anchors",
                            _first(res["new"]), "< 100 ms", _first(res["base"])))
    print()
    print("Removal decisions on a freshly read surface (cold: the first call in a new process; "
          "warm: the calls after it); wall (CPU) time:")
    print()
    print(f"| anchors | call | base {commit} | new | base / new | verdict |")
    print("|---:|---|---:|---:|---:|---|")
    for n, res, agree in rows:
        b, a = res["base"], res["new"]
        print(f"| {n} | read the file | {_t(b, 'read_s')} | {_t(a, 'read_s')} "
              f"| {_ratio(b, a, 'read_s')} | |")
        for k in range(3):
            cb, ca = _call(b, k), _call(a, k)
            one = cb if "call" in cb else ca
            verdict = ("-" if "call" not in one else
                       "removable" if one["removable"] else "not removable")
            if agree is False:
                verdict += " (the versions DISAGREE)"
            print(f"| {n} | {one.get('call', k)} | {_t(cb, 's')}{_cpu(cb)} | {_t(ca, 's')}"
                  f"{_cpu(ca)} | {_ratio(cb, ca, 's')} | {verdict} |")


def _cpu(r: dict) -> str:
    return f" ({fmt_s(r['cpu_s'])} CPU)" if "cpu_s" in r else ""


def _call(r: dict, k: int) -> dict:
    """Call ``k`` of a removal child, or the child's status when it did not finish."""
    return r["calls"][k] if r.get("status") == "ok" else r


def _first(r: dict) -> str:
    return _t(_call(r, 0), "s")


def part_local(args, commit, base_module) -> None:
    import tsplines
    from bench_compare import compare_local
    compare_local({"base": base_module, "new": tsplines}, commit, args.calls,
                  args.local_sides, args.seed)


def _simplify_rows(run: Runner, args, commit, tmp, cases, limit) -> list:
    rows = []
    for name, params in cases:
        if "kind" in params:
            path = tmp / f"{name.replace(' ', '_').replace('^', '')}.json"
            w = _write_input(run, args, path, f"simplify {name}", **params)
            if w is None:
                continue
            src = {"path": str(path)}
            print(f"# simplify {name}: input of {w['anchors']} anchors built in "
                  f"{fmt_s(w['build_s'])}, written in {fmt_s(w['write_s'])}", flush=True)
        else:
            w, src = {}, params
        res = {}
        for v in VERSIONS:
            vals = tmp / f"simplify_{name.replace(' ', '_').replace('~', '')}_{v}.npy"
            # the hard limit: reading the file, and the check running at the soft limit
            res[v] = run.run("simplify", v, {**src, "limit": limit, "values": str(vals)},
                             limit + 30)
            res[v]["values_file"] = vals if vals.exists() else None
            if res[v]["status"] == "timeout":  # killed: no progress report
                res[v]["limit_s"], res[v]["killed"] = limit, True
            elif res[v]["status"] == "ok" and not res[v]["finished"]:
                res[v]["status"], res[v]["limit_s"] = "timeout", limit
        same = None
        if all(r.get("status") == "ok" and r.get("values_file") is not None
               for r in res.values()):
            a, b = (np.load(res[v]["values_file"]) for v in VERSIONS)
            same_set = res["base"]["removed_digest"] == res["new"]["removed_digest"]
            d = (float(np.abs(a - b).max() / res["new"]["diagonal"]) if a.shape == b.shape
                 else None)
            same = {"same_removed_set": same_set, "max_difference_rel_diagonal": d}
        for v, r in res.items():
            r.pop("values_file", None)
            emit({"bench": "issue13", "record": "simplify", "base_rev": commit, "case": name,
                  "version": v, "input": w, **r, "comparison": same})
        print(f"# simplify {name} ({res['new'].get('anchors', w.get('anchors'))} anchors): "
              f"base {_cut(res['base'], 'cpu_s')} CPU, new {_cut(res['new'], 'cpu_s')} CPU",
              flush=True)
        rows.append((name, w, res, same))
    return rows


def _print_simplify(rows, commit, title) -> None:
    print()
    print(title)
    print()
    print(f"| case | anchors | base {commit}: CPU (wall) | new: CPU (wall) | base / new (CPU) "
          "| checks base, new | removed base, new | CPU per anchor, new | same result |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for name, w, res, same in rows:
        b, a = res["base"], res["new"]
        n = a.get("anchors", b.get("anchors", w.get("anchors")))
        if same is None:
            sm = "-"
        else:
            d = same["max_difference_rel_diagonal"]
            sm = (("same removed set" if same["same_removed_set"] else "DIFFERENT removed set")
                  + (f", max cp difference {d:.1e}" if d is not None else ", other shapes"))
        per = (fmt_s(a["cpu_s"] / a["anchors"]) if a.get("status") == "ok" else "-")
        print(f"| {name} | {n} | {_cut(b, 'cpu_s')} ({_cut(b, 'wall_s')}) "
              f"| {_cut(a, 'cpu_s')} ({_cut(a, 'wall_s')}) | {_ratio(b, a, 'cpu_s')} "
              f"| {b.get('checked', '-')}, {a.get('checked', '-')} "
              f"| {b.get('removed', '-')}, {a.get('removed', '-')} | {per} | {sm} |")
    print("\n(a run cut off at its wall-time limit shows '> ' the CPU and wall time it had taken "
          "and the checks done by then; 'killed': stopped at the limit + 30 s, inside a check)")


def part_simplify(run: Runner, args, commit, tmp, targets) -> list:
    cases = [(f"scale ~{n}", {"kind": "scale", "target": n}) for n in args.simplify_sizes]
    rows = _simplify_rows(run, args, commit, tmp, cases, args.limit_simplify)
    _print_simplify(rows, commit, f"Exact simplify of bench_scale.py's refined B-splines "
                    f"(read from a file; limit {args.limit_simplify:.0f} s):")
    return rows


def part_slow(run: Runner, args, commit, tmp, targets, scale_rows) -> None:
    cases = [("t_junctions", {"example": "t_junctions"}),
             ("grid19+400", {"kind": "grid19+400"})]
    rows = _simplify_rows(run, args, commit, tmp, cases, args.limit_slow)
    _print_simplify(rows, commit, f"Exact simplify, the slow cases of the issue (limit "
                    f"{args.limit_slow:.0f} s):")
    per = {v: [r[v]["cpu_s"] / r[v]["anchors"] for _, _, r, _ in scale_rows
               if r[v].get("status") == "ok" and r[v]["anchors"] <= 2 * 10 ** 4]
           for v in VERSIONS}
    med = {v: statistics.median(x) if x else None for v, x in per.items()}
    if med["new"]:
        print(f"\nmedian CPU per anchor of the simplify rows up to 10^4 anchors: base "
              f"{fmt_s(med['base']) if med['base'] else '-'}, new {fmt_s(med['new'])}")
    emit({"bench": "issue13", "record": "simplify_median_per_anchor", "base_rev": commit,
          "median_cpu_per_anchor_s": med})
    for name, _, res, _ in rows:
        def rel(v):
            r = res[v]
            if not med[v]:
                return "-"
            if r.get("status") == "timeout":
                return (f"> {r['cpu_s'] / r['anchors'] / med[v]:.1f}" if "cpu_s" in r
                        else "> (killed)")
            if r.get("status") != "ok":
                return r.get("status", "-")
            return f"{r['cpu_s'] / r['anchors'] / med[v]:.1f}"
        targets.append((f"simplify {name}: CPU per anchor / median of the scale rows", "",
                        rel("new"), "<= 10", rel("base")))
        if name == "t_junctions":
            targets.append(("simplify t_junctions (CPU)", "", _cut(res["new"], "cpu_s"),
                            "< 1 s", _cut(res["base"], "cpu_s")))


def main(argv=None) -> None:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--child":
        child_main(*sys.argv[2:5])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev", help="git revision to compare the working tree against")
    ap.add_argument("--quick", action="store_true",
                    help="smaller sizes and limits (about 3 minutes)")
    ap.add_argument("--parts", nargs="*", choices=PARTS, default=list(PARTS))
    ap.add_argument("--points", type=int, default=10 ** 6)
    ap.add_argument("--repeats", type=int, default=3, help="eval: repeats of 10^6 points again")
    ap.add_argument("--eval-sizes", type=int, nargs="*", default=None, help="default 300 700 1000")
    ap.add_argument("--info-sizes", type=int, nargs="*", default=None,
                    help="default 300 1000 (--quick: 30)")
    ap.add_argument("--remove-sides", type=int, nargs="*", default=None,
                    help="default 338 1069 (about 10^5, 10^6 anchors)")
    ap.add_argument("--local-sides", type=int, nargs="*", default=None,
                    help="default 11 34 107 338")
    ap.add_argument("--calls", type=int, default=None, help="local: calls per row (default 60)")
    ap.add_argument("--simplify-sizes", type=int, nargs="*", default=None,
                    help="default 1000 10000 100000")
    ap.add_argument("--limit-eval", type=float, default=300.0)
    ap.add_argument("--limit-info", type=float, default=None, help="default 100 s")
    ap.add_argument("--limit-remove", type=float, default=300.0)
    ap.add_argument("--limit-write", type=float, default=900.0,
                    help="building and writing an input file")
    ap.add_argument("--limit-simplify", type=float, default=None, help="default 90 s")
    ap.add_argument("--limit-slow", type=float, default=None, help="default 45 s")
    ap.add_argument("--max-gb", type=float, default=None,
                    help="address-space limit of a child (default 80%% of available memory)")
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--json", help="also append the JSON records to this file")
    args = ap.parse_args(argv)
    q = args.quick
    defaults = {"eval_sizes": ([300], [300, 700, 1000]), "info_sizes": ([30], [300, 1000]),
                "remove_sides": ([338], [338, 1069]), "local_sides": ([11, 34], [11, 34, 107, 338]),
                "calls": (20, 60), "simplify_sizes": ([1000], [1000, 10000, 100000]),
                "limit_info": (60.0, 100.0), "limit_simplify": (30.0, 90.0),
                "limit_slow": (20.0, 45.0)}
    for k, (quick, full) in defaults.items():
        if getattr(args, k) is None:
            setattr(args, k, quick if q else full)

    from _util import add_json_sink, print_json, print_machine, source_state
    from bench_compare import load_revision
    if args.json:
        add_json_sink(args.json)
    t_start = time.perf_counter()
    print_machine("issue13")
    emit({"bench": "issue13", "record": "source", **source_state()})
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                            check=True, capture_output=True, text=True).stdout.strip()
    if args.max_gb is None:
        avail = next(int(line.split()[1]) * 1024 for line in
                     Path("/proc/meminfo").read_text().splitlines()
                     if line.startswith("MemAvailable"))
        max_bytes = int(0.8 * avail)
    else:
        max_bytes = int(args.max_gb * 2 ** 30)
    emit({"bench": "issue13", "record": "settings", "base_rev": commit,
          **{k: v for k, v in vars(args).items() if k != "json"}, "max_bytes": max_bytes})
    targets: list = []
    with tempfile.TemporaryDirectory(prefix="bench_issue13_") as tmp_name:
        tmp = Path(tmp_name)
        base = load_revision(args.rev, tmp / "base")
        srcs = {"base": tmp / "base" / "src", "new": ROOT / "src"}
        print(f"# base: {args.rev} ({commit}) from {srcs['base']}; new: the working tree "
              f"({srcs['new']}); children's address-space limit {_mb(max_bytes)}", flush=True)
        run = Runner(srcs, tmp, max_bytes)
        if "eval" in args.parts:
            part_eval(run, args, commit, tmp, targets)
        if "info" in args.parts:
            part_info(run, args, commit, tmp, targets)
        if "remove" in args.parts:
            part_remove(run, args, commit, tmp, targets)
        if "local" in args.parts:
            part_local(args, commit, base)
        scale_rows = []
        if "simplify" in args.parts:
            scale_rows = part_simplify(run, args, commit, tmp, targets)
        if "slow" in args.parts:
            part_slow(run, args, commit, tmp, targets, scale_rows)
    if targets:
        print()
        print("The issue's targets (ratios from the tables above):")
        print()
        print(f"| target | case | new | goal | base {commit} |")
        print("|---|---|---:|---|---:|")
        for name, case, new, goal, old in targets:
            print(f"| {name} | {case} | {new} | {goal} | {old} |")
            emit({"bench": "issue13", "record": "target", "base_rev": commit, "target": name,
                  "case": case, "new": new, "goal": goal, "base": old})
    print_json("issue13")
    print(f"\n(bench_issue13 finished in {time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
