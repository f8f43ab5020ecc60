"""Removal benchmark: the time of one removal decision ``remove(surface, anchor)``.

Meshes: those of ``bench_insert.py`` (uniform integer knots, a periodic pattern of
T-junctions and non-vertex edge points; about 10^2, 10^3, 10^4, 10^5 anchors), seeded
normal random 3D control points.

Two kinds of anchors, timed separately:

* ``removable``: a point that was just inserted. The input surface is the mesh after
  ``K`` chained insertions at random non-vertex edge points (existing knot values, each
  adding one anchor), in distinct 4 x 4 blocks; each inserted point is then removed from
  that same surface (one decision per call, the surface itself never changes).
  Reported for the public ``remove`` -- the decision; the result's new surface is built
  on first access of ``Removal.surface`` -- then for ``remove`` followed by that access
  (the decision plus the new surface: copies of every control point and mesh table, O(n)
  block copies), and for ``remove_one(..., compact=False)`` plus the access, what
  ``simplify`` does per accepted removal.
* ``kept``: a random original interior anchor of the mesh without insertions (the
  control points are random, so the residue is not zero and the decision is "not
  removable"; every candidate topology is tried).

Timing: first call on a freshly constructed surface (public constructor: validated, so
the flag table and the anchors already exist; the first call builds the crossing
tables and anchor knot indices), median over ``--fresh`` fresh surfaces; then the median
(and min) of single calls on the same input surface. Target: under 5 ms and flat.

A cProfile of one warm decision of each kind on the largest mesh lists the hotspots.

Run: ``.venv/bin/python bench/bench_remove.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json  # noqa: E402
from bench_insert import Case, fit_exponent, print_profile, profile_table, timed  # noqa: E402

from tsplines import TMesh, TSpline, insert, remove  # noqa: E402
from tsplines.removal import remove_one  # noqa: E402

SIDES = (11, 34, 107, 338)
QUICK_SIDES = (11, 34)
CALLS = {11: 200, 34: 200, 107: 100, 338: 40}
INSERTED = {11: 2, 34: 16, 107: 40, 338: 40}  # chained insertions for the removable kind


def refined_surface(case: Case, k: int, seed: int):
    """The surface after ``k`` chained insertions at non-vertex edge points of distinct
    blocks; returns (surface, the inserted index points, seconds spent in ``insert``; the
    first call also builds the crossing tables and knot indices of the input)."""
    rng = np.random.default_rng([seed, case.side, 7])
    blocks = case.blocks.tolist()
    order = rng.permutation(len(blocks))[:k]
    surf = case.surface()
    pts = []
    seconds = 0.0
    for q in order.tolist():
        a, b = blocks[q]
        i, j = (a + 1, b + 1) if rng.random() < 0.5 else (a + 3, b + 3)
        t0 = time.perf_counter()
        res = insert(surf, case.S[i], case.T[j])
        seconds += time.perf_counter() - t0
        surf = res.surface
        pts.append(res.inserted[0].knots)
    # index points in the final surface (index lines never change here: existing knots)
    idx = [surf.anchor_at(s, t).index for s, t in pts]
    return surf, idx, seconds


def copy_surface(surface: TSpline) -> TSpline:
    """A freshly constructed copy (new mesh object, no cached tables but validation's)."""
    m = surface.tmesh
    return TSpline(TMesh(m.s_knots, m.t_knots, m.horizontal, m.vertical),
                   surface.control_points, surface.weights)


def run_kind(case: Case, kind: str, surf: TSpline, anchors, calls: int, fresh: int) -> list[dict]:
    anchors = [tuple(a) for a in anchors]
    seq = [anchors[k % len(anchors)] for k in range(calls + fresh)]
    firsts = []
    for k in range(fresh):
        s2 = copy_surface(surf)
        dt, _ = timed(lambda: remove(s2, seq[k]))
        firsts.append(dt)
    def built(res):
        res.surface  # noqa: B018 -- build the new surface (it is built on first use)
        return res
    variants = {"remove": lambda p: remove(surf, p)}
    if kind == "removable":
        variants["remove + .surface"] = lambda p: built(remove(surf, p))
        variants["remove_one(compact=False) + .surface"] = \
            lambda p: built(remove_one(surf, p, None, compact=False))
    times = {v: [] for v in variants}
    verdict = {v: [] for v in variants}
    added = []
    stage = []  # per call of `remove`: did the decision run the fixed point?
    names = list(variants)
    for n_call, p in enumerate(seq[fresh:]):
        for v in (names if n_call % 2 == 0 else names[::-1]):  # interleaved, alternating order
            dt, res = timed(lambda: variants[v](p))
            times[v].append(dt)
            verdict[v].append(bool(res.removable))
            if v == "remove":
                added.append(len(res.added))
                stage.append((p, dt, res.removable or bool(res.residue_terms)))
    rows = []
    for v in variants:
        row = {"bench": "remove", "record": "remove", "kind": kind, "call": v,
               "side": case.side, "anchors": len(surf), "t_junctions": case.n_tj,
               "first_call_s": statistics.median(firsts) if v == "remove" else None,
               "first_calls_s": firsts if v == "remove" else None,
               "median_s": statistics.median(times[v]), "min_s": min(times[v]),
               "max_s": max(times[v]), "calls": len(times[v]),
               "distinct_anchors": len(set(seq[fresh:])),
               "removable_fraction": float(np.mean(verdict[v])),
               "added_max": max(added) if added else 0}
        if v == "remove":
            fp = [dt for _, dt, ran in stage if ran]
            early = [dt for _, dt, ran in stage if not ran]
            row.update({"fixed_point_calls": len(fp), "early_calls": len(early),
                        "fixed_point_median_s": statistics.median(fp) if fp else None,
                        "early_median_s": statistics.median(early) if early else None,
                        "fixed_point_anchor": next((a for a, _, ran in stage if ran), None)})
        emit(row)
        rows.append(row)
    return rows


def report(rows) -> dict:
    print()
    print("One removal decision: first call on a freshly constructed surface (median over "
          "the fresh surfaces), then median (min) of single calls on the same input surface:")
    print()
    print("| anchors | kind | call | first call | median | min | max | calls (distinct "
          "anchors) | removable | < 5 ms |")
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        first = fmt_s(r["first_call_s"]) if r["first_call_s"] is not None else ""
        print(f"| {r['anchors']} | {r['kind']} | `{r['call']}` | {first} | {fmt_s(r['median_s'])} "
              f"| {fmt_s(r['min_s'])} | {fmt_s(r['max_s'])} | {r['calls']} ({r['distinct_anchors']}) "
              f"| {r['removable_fraction']:.0%} | {'yes' if r['median_s'] < 5e-3 else 'no'} |")
    print()
    print("The same `remove` calls split by how far the decision went: through the fixed "
          "point and the residue test, or rejected early (every candidate topology invalid, "
          "e.g. it would remove another anchor too):")
    print()
    print("| anchors | kind | fixed point: calls | median | rejected early: calls | median |")
    print("|---:|---|---:|---:|---:|---:|")
    for r in rows:
        if r["call"] != "remove":
            continue
        fp, ea = r["fixed_point_median_s"], r["early_median_s"]
        print(f"| {r['anchors']} | {r['kind']} | {r['fixed_point_calls']} "
              f"| {fmt_s(fp) if fp is not None else ''} | {r['early_calls']} "
              f"| {fmt_s(ea) if ea is not None else ''} |")
    summary = {"bench": "remove", "record": "summary"}
    print()
    print("| kind | call | median largest / smallest mesh | fitted exponent p (median ~ n^p) "
          "| first call largest / smallest | flat | all medians < 5 ms |")
    print("|---|---|---:|---:|---:|---|---|")
    for kind, call, key in (("removable", "remove", "median_s"),
                            ("removable", "remove + .surface", "median_s"),
                            ("removable", "remove_one(compact=False) + .surface", "median_s"),
                            ("kept", "remove", "median_s"),
                            ("kept", "remove", "fixed_point_median_s")):
        rs = sorted((r for r in rows if r["kind"] == kind and r["call"] == call
                     and r.get(key) is not None), key=lambda r: r["anchors"])
        if len(rs) < 2:
            continue
        ratio = rs[-1][key] / rs[0][key]
        p = fit_exponent([r["anchors"] for r in rs], [r[key] for r in rs])
        if key != "median_s":
            call = call + " (fixed point only)"
        fr = (rs[-1]["first_call_s"] / rs[0]["first_call_s"]) if rs[0]["first_call_s"] else None
        under = all(r[key] < 5e-3 for r in rs)
        print(f"| {kind} | `{call}` | {ratio:.1f} | {p:.2f} | "
              f"{'' if fr is None else f'{fr:.1f}'} | {'met' if ratio < 2 else 'missed'} "
              f"| {'met' if under else 'missed'} |")
        summary[f"{kind}/{call}"] = {"ratio_largest_smallest": ratio, "exponent": p,
                                     "first_call_ratio": fr, "all_under_5ms": under,
                                     "sizes": [r["anchors"] for r in rs]}
    emit(summary)
    return summary


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (smoke test)")
    ap.add_argument("--calls", type=int, default=None,
                    help="timed calls per mesh and kind (default 200, 200, 100, 40)")
    ap.add_argument("--fresh", type=int, default=3,
                    help="freshly constructed surfaces for the first-call time")
    ap.add_argument("--no-profile", action="store_true")
    add_common_options(ap)
    args = ap.parse_args(argv)
    t0 = begin("remove", args)
    rows = []
    last = None
    for side in (QUICK_SIDES if args.quick else SIDES):
        case = Case(side, args.seed)
        calls = args.calls or (20 if args.quick else CALLS[side])
        refined, inserted, build = refined_surface(case, INSERTED[side], args.seed)
        rng = np.random.default_rng([args.seed, side, 3])
        base = case.surface()
        anc = base.tmesh.anchor_indices
        interior = anc[(anc[:, 0] >= 4) & (anc[:, 0] <= case.M - 4)
                       & (anc[:, 1] >= 4) & (anc[:, 1] <= case.N - 4)]
        kept = interior[rng.permutation(len(interior))[:calls]].tolist()
        rows += run_kind(case, "removable", refined, inserted, calls, args.fresh)
        rows += run_kind(case, "kept", base, kept, calls, args.fresh)
        emit({"bench": "remove", "record": "setup", "anchors": case.n,
              "chained_insertions": len(inserted), "chained_insertions_s": build})
        print(f"# {case.n} anchors: removable {fmt_s(rows[-4]['median_s'])} (with the new "
              f"surface built {fmt_s(rows[-3]['median_s'])}), kept {fmt_s(rows[-1]['median_s'])} "
              f"(set-up: {len(inserted)} chained insertions, {fmt_s(build)} in insert)",
              flush=True)
        last = (case, refined, inserted, base, kept)
    rows.sort(key=lambda r: (r["kind"] != "removable", r["call"], r["anchors"]))
    report(rows)
    if not args.no_profile:
        case, refined, inserted, base, kept = last
        kept_fp = next((r["fixed_point_anchor"] for r in reversed(rows)
                        if r["kind"] == "kept" and r["call"] == "remove"), None) or kept[1]
        remove(refined, inserted[0])  # warm
        remove(base, kept[0])
        for kind, surf, p in (("removable", refined, inserted[1 % len(inserted)]),
                              ("kept", base, kept_fp)):
            total, cum, tot = profile_table(lambda: remove(surf, tuple(p)))
            print_profile(f"Profile: one warm `remove` ({kind} anchor {tuple(p)}) on the "
                          f"{len(surf)}-anchor mesh", total, cum, tot)
            emit({"bench": "remove", "record": "profile", "kind": kind, "anchors": len(surf),
                  "profiled_s": total, "top_cumulative": cum, "top_own": tot})
    print_json("remove")
    print(f"\n(bench_remove finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
