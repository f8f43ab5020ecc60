"""Recovery benchmark: insert random local points into a B-spline, then ``simplify``.

Cases: random bicubic B-spline surfaces (3D) with 6 to 8 control points per direction
(or T-splines, ``--tspline-base``),
four types: uniform (integer) or non-uniform (random dyadic, some double knots, at
least one simple interior knot per direction) knots,
polynomial or rational (weights uniform in [0.5, 2]). Each case gets a random sequence of
``k`` successful local insertions ``insert(surface, s, t)`` (default direction): an
existing s knot value of the current surface with a random dyadic t (``t0 + (t1 - t0) *
r / 2^m``, ``m`` in 3..6), or vice versa; attempts that raise ``RefinementError`` (the
point inside a face, already an anchor, on a repeated knot line) are skipped and do not
count. Then ``simplify(refined, strategy="sweep")`` and ``simplify(refined)`` (the
default, ``"worklist"``), both exact (``tol=None``), timed one after the other on the
same refined surface.

Per ``k`` and strategy:

* removed fraction: ``(n_refined - n_final) / (n_refined - n_original)``, summed over
  the cases (and the median over cases);
* recovered: the fraction of cases with ``final.tmesh == original.tmesh`` exactly and
  control points and weights equal to 1e-12 (relative to max(1, max |P|));
* same T-spline: the fraction of cases where the final surface is the original T-spline
  function by function (``tsplines.testing.same_tspline``: the same anchors with the
  same knot vectors and control points), whatever the mesh looks like -- two T-meshes
  can differ by edges that no blending function sees;
* time of ``simplify`` (median and total over cases; it includes ``simplify``'s own final
  check of the deviation at about 4000 sample parameters);
* the measured deviation (``Simplification.max_deviation``), as a check.

Limits, so that a run stays within a few minutes: a ``simplify`` call is cut off after
``--limit`` seconds (default 60; counted as timed out, its case left out of the other
figures for that strategy), and no further k (nor, beyond the first four cases of a k,
any further case) is started once ``--budget`` seconds (default 240) have passed. Cases
per k: ``--cases`` (default 8, two of each type), half as many (at least 2) for k >= 100.

``--tspline-base``: the originals are random T-splines instead (``random_tspline``, 7 or 8
functions per direction, 8 T-junction-making edge deletions, same four types of knots
and weights), so the refined surface is no B-spline on its complete lines and the
"skeleton" group of ``simplify`` cannot take all insertions back at once (its finer
"skeleton levels", which keep the longest partial lines, usually can).

Run: ``.venv/bin/python bench/bench_recovery.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json  # noqa: E402

from tsplines import RefinementError, TSpline, insert  # noqa: E402
from tsplines import simplify  # noqa: E402  (older trees name the module tsplines.simplify)
from tsplines.testing import delete_random_edges, random_knot_vector, same_tspline  # noqa: E402

KS = (5, 10, 20, 50, 100, 200)
QUICK_KS = (5, 20)
TYPES = (("uniform", False), ("uniform", True), ("non-uniform", False), ("non-uniform", True))
STRATEGIES = ("sweep", "worklist")


def make_tspline(rng, uniform: bool, rational: bool) -> TSpline:
    """A random T-spline: the B-spline of :func:`make_bspline` (7 or 8 functions per
    direction) with random interior unit edges deleted while the mesh stays valid."""
    from tsplines import TMesh
    b = make_bspline(rng, uniform, rational, sizes=(7, 9))
    mesh = delete_random_edges(b.tmesh, 8, seed=rng, tries=400)
    k = len(mesh.anchor_indices)
    w = rng.uniform(0.5, 2.0, size=k) if rational else None
    return TSpline(TMesh(mesh.s_knots, mesh.t_knots, mesh.horizontal, mesh.vertical),
                   rng.normal(size=(k, 3)), w)


def make_bspline(rng, uniform: bool, rational: bool, sizes=(6, 9)) -> TSpline:
    n_u, n_v = (int(x) for x in rng.integers(*sizes, size=2))
    if uniform:
        ku = random_knot_vector(n_u, seed=rng, integer=True, multiplicities=(1,))
        kv = random_knot_vector(n_v, seed=rng, integer=True, multiplicities=(1,))
    else:
        def knots(n):  # redrawn until some interior knot is simple (else nothing to insert on)
            while True:
                k = random_knot_vector(n, seed=rng, multiplicities=(1, 1, 1, 2))
                inner = k[4:-4]
                if any(inner.count(x) == 1 for x in inner):
                    return k
        ku, kv = knots(n_u), knots(n_v)
    cp = rng.normal(size=(n_u, n_v, 3))
    w = rng.uniform(0.5, 2.0, size=(n_u, n_v)) if rational else None
    return TSpline.from_bspline(ku, kv, cp, w)


def random_point(rng, surface: TSpline):
    """An existing knot value in one direction (strictly inside the domain), a random
    dyadic value in the other."""
    (s0, s1), (t0, t1) = surface.domain
    axis = int(rng.integers(2))
    lo, hi = (s0, s1) if axis == 0 else (t0, t1)
    knots = surface.tmesh.s_knots if axis == 0 else surface.tmesh.t_knots
    inner = sorted({x for x in knots if lo < x < hi})
    m = int(rng.integers(3, 7))
    other_lo, other_hi = (t0, t1) if axis == 0 else (s0, s1)
    r = Fraction(int(rng.integers(1, 2 ** m)), 2 ** m)
    y = other_lo + (other_hi - other_lo) * r
    if not inner:
        return None
    x = inner[int(rng.integers(len(inner)))]
    return (x, y) if axis == 0 else (y, x)


def refine(rng, surface: TSpline, k: int, *, lib=None) -> tuple[TSpline, int, int]:
    """``k`` successful random insertions; returns (surface, attempts, skipped). ``lib``:
    the tsplines package to insert with (default this one; another version for
    before/after benchmarks)."""
    do_insert, error = (insert, RefinementError) if lib is None else \
        (lib.insert, lib.RefinementError)
    done = attempts = 0
    while done < k:
        attempts += 1
        if attempts > 100 * k + 100:
            raise SystemExit(f"only {done} of {k} insertions succeeded in {attempts} attempts")
        p = random_point(rng, surface)
        if p is None:
            continue
        try:
            surface = do_insert(surface, *p).surface
        except error:
            continue
        done += 1
    return surface, attempts, attempts - done


class SimplifyTimeout(Exception):
    """Raised from ``simplify``'s progress callback when a call exceeds its time limit."""


def simplify_limited(surface: TSpline, strategy: str, limit: float | None):
    """``simplify`` with a wall-time limit (checked after every removal check through the
    ``progress`` callback). Returns (seconds, Simplification or None when cut off, the
    last ``Progress`` as a dict)."""
    last = {}

    def progress(p):
        last.update(p._asdict())
        if limit is not None and time.perf_counter() - t0 > limit:
            raise SimplifyTimeout

    gc.collect()
    t0 = time.perf_counter()
    try:
        res = simplify(surface, strategy=strategy, progress=progress)
    except SimplifyTimeout:
        return time.perf_counter() - t0, None, last
    return time.perf_counter() - t0, res, last


def recovered(final: TSpline, original: TSpline) -> bool:
    if final.tmesh != original.tmesh:
        return False
    scale = max(1.0, float(np.abs(original.control_points).max()))
    return bool(np.abs(final.control_points - original.control_points).max() <= 1e-12 * scale
                and np.abs(final.weights - original.weights).max() <= 1e-12)


def run(ks, cases_for, seed: int, limit: float | None, budget: float | None,
        make=make_bspline) -> list[dict]:
    rows = []
    t_start = time.perf_counter()
    for k in ks:
        if budget is not None and time.perf_counter() - t_start > budget:
            print(f"# k={k}: not run (the time budget of {budget:.0f} s is used up)", flush=True)
            emit({"bench": "recovery", "record": "skipped", "k": k, "reason": "budget"})
            continue
        n_cases = cases_for(k)
        per = {s: {"removed": [], "inserted": [], "recovered": [], "same": [], "time": [], "dev": [],
                   "checked": [], "timeouts": 0} for s in STRATEGIES}
        refine_times, sizes = [], []
        for c in range(n_cases):
            if budget is not None and c >= len(TYPES) and time.perf_counter() - t_start > budget:
                print(f"# k={k}: stopped after {c} of {n_cases} cases (time budget)", flush=True)
                emit({"bench": "recovery", "record": "skipped", "k": k, "cases_run": c,
                      "cases_planned": n_cases, "reason": "budget"})
                n_cases = c
                break
            uniform, rational = TYPES[c % len(TYPES)][0] == "uniform", TYPES[c % len(TYPES)][1]
            rng = np.random.default_rng([seed, k, c])
            original = make(rng, uniform, rational)
            t0 = time.perf_counter()
            refined, attempts, skipped = refine(rng, original, k)
            refine_times.append(time.perf_counter() - t0)
            n0, n1 = len(original), len(refined)
            sizes.append(n1)
            for strategy in STRATEGIES:
                dt, res, last = simplify_limited(refined, strategy, limit)
                d = per[strategy]
                if res is None:
                    d["timeouts"] += 1
                    emit({"bench": "recovery", "record": "case", "k": k, "case": c,
                          "strategy": strategy, "n_original": n0, "n_refined": n1,
                          "knots": "uniform" if uniform else "non-uniform",
                          "rational": rational, "timed_out_after_s": dt,
                          "progress_at_cut_off": last})
                    continue
                nf = len(res.surface)
                d["removed"].append(n1 - nf)
                d["inserted"].append(n1 - n0)
                d["recovered"].append(recovered(res.surface, original))
                d["same"].append(same_tspline(res.surface, original))
                d["time"].append(dt)
                d["dev"].append(res.max_deviation)
                d["checked"].append(sum(r.checked for r in res.rounds))
                emit({"bench": "recovery", "record": "case", "k": k, "case": c,
                      "knots": "uniform" if uniform else "non-uniform", "rational": rational,
                      "strategy": strategy, "n_original": n0, "n_refined": n1, "n_final": nf,
                      "attempts": attempts, "skipped": skipped,
                      "recovered": d["recovered"][-1], "same_tspline": d["same"][-1],
                      "seconds": dt,
                      "checks": d["checked"][-1], "max_deviation": res.max_deviation,
                      "refine_seconds": refine_times[-1]})
        for strategy in STRATEGIES:
            d = per[strategy]
            fr = [r / i if i else 1.0 for r, i in zip(d["removed"], d["inserted"])]
            if not fr:
                row = {"bench": "recovery", "record": "summary", "k": k, "strategy": strategy,
                       "cases": n_cases, "timeouts": d["timeouts"], "completed": 0,
                       "n_refined_median": statistics.median(sizes)}
                emit(row)
                rows.append(row)
                continue
            row = {"bench": "recovery", "record": "summary", "k": k, "strategy": strategy,
                   "cases": n_cases, "timeouts": d["timeouts"], "completed": len(fr),
                   "removed_fraction": sum(d["removed"]) / max(sum(d["inserted"]), 1),
                   "removed_fraction_median": statistics.median(fr),
                   "removed_fraction_min": min(fr),
                   "recovered_fraction": float(np.mean(d["recovered"])),
                   "same_tspline_fraction": float(np.mean(d["same"])),
                   "median_s": statistics.median(d["time"]), "max_s": max(d["time"]),
                   "total_s": sum(d["time"]), "checks_median": statistics.median(d["checked"]),
                   "max_deviation": max(d["dev"]),
                   "n_refined_median": statistics.median(sizes),
                   "refine_total_s": sum(refine_times)}
            emit(row)
            rows.append(row)
        print(f"# k={k}: {n_cases} cases, refined sizes {min(sizes)}..{max(sizes)}; "
              + "; ".join(f"{r['strategy']} " + (
                  f"removed {r['removed_fraction']:.1%}, recovered "
                  f"{r['recovered_fraction']:.0%}, same T-spline "
                  f"{r['same_tspline_fraction']:.0%}, {fmt_s(r['median_s'])}"
                  if r.get("completed") else "no case finished")
                  + (f", {r['timeouts']} timed out" if r["timeouts"] else "")
                  for r in rows[-2:]), flush=True)
    return rows


def report(rows, limit) -> None:
    print()
    print("Per k: removed fraction (of the anchors the insertions added: sum over the finished "
          "cases; median and min over them), exact recovery of the original surface "
          "(fraction of the finished cases), time per simplify call"
          + (f"; calls cut off after {limit:.0f} s count as timed out and are left out of "
             "the other columns" if limit else "") + ":")
    print()
    print("| k | cases | refined anchors (median) | strategy | finished | removed | median (min) "
          "per case | recovered exactly | same T-spline | simplify median | max | total "
          "| checks (median) | max deviation |")
    print("|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        head = (f"| {r['k']} | {r['cases']} | {r['n_refined_median']:g} | {r['strategy']} "
                f"| {r.get('completed', 0)}/{r['cases']} ")
        if not r.get("completed"):
            print(head + "| | | | | | | | | |")
            continue
        print(head + f"| {r['removed_fraction']:.1%} | {r['removed_fraction_median']:.1%} "
              f"({r['removed_fraction_min']:.1%}) | {r['recovered_fraction']:.0%} "
              f"| {r['same_tspline_fraction']:.0%} "
              f"| {fmt_s(r['median_s'])} | {fmt_s(r['max_s'])} | {fmt_s(r['total_s'])} "
              f"| {r['checks_median']:g} | {r['max_deviation']:.1e} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="k = 5, 20 with 4 cases (smoke test)")
    ap.add_argument("--ks", type=int, nargs="*", default=None, help=f"default {KS}")
    ap.add_argument("--cases", type=int, default=8,
                    help="cases per k (cycling through the four types); halved for k >= 100")
    ap.add_argument("--limit", type=float, default=60.0,
                    help="wall-time limit of one simplify call in seconds (0: none)")
    ap.add_argument("--budget", type=float, default=240.0,
                    help="no further k (and beyond the first four cases of a k, no further "
                    "case) is started after this many seconds (0: none)")
    ap.add_argument("--tspline-base", action="store_true",
                    help="random T-splines (not B-splines) as the originals")
    add_common_options(ap)
    args = ap.parse_args(argv)
    t0 = begin("recovery", args)
    ks = args.ks or (QUICK_KS if args.quick else KS)
    if args.quick:
        def cases_for(k):
            return 4
    else:
        def cases_for(k):
            return max(2, args.cases // 2) if k >= 100 else args.cases
    limit = args.limit or None
    if args.tspline_base:
        print("# originals: random T-splines (--tspline-base)")
    emit({"bench": "recovery", "record": "originals",
          "kind": "tspline" if args.tspline_base else "bspline"})
    rows = run(ks, cases_for, args.seed, limit, args.budget or None,
               make_tspline if args.tspline_base else make_bspline)
    report(rows, limit)
    print_json("recovery")
    print(f"\n(bench_recovery finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
