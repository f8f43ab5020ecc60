"""Local refinement benchmark: the time of one ``insert(surface, s, t)`` on large meshes.

Meshes (:func:`local_mesh_arrays`): a bicubic surface on uniform integer knots with
``side`` functions per direction, seeded normal random 3D control points, and a periodic
pattern (period 4, away from the frame) of deleted edges that makes T-junctions of all
four orientations *and* leaves two non-vertex points per 4 x 4 block on an edge:

* ``(a+1, b+1)``: on a horizontal edge, the vertical unit edges above and below deleted;
* ``(a+3, b+3)``: on a vertical edge, the horizontal unit edges left and right deleted.

About 10^2, 10^3, 10^4, 10^5 anchors (sides 11, 34, 107, 338).

Three kinds of insertion, timed separately:

* ``existing``: such a non-vertex edge point, so ``(s, t)`` are existing knot values;
  its stem ends on an existing vertex either way, so the insertion adds one anchor
  before the refinement loop;
* ``new``: a point with one new dyadic knot value (``k/8`` between two integer knots)
  on a random interior unit edge; ``insert`` creates a new index line, so the base mesh
  is a new object (no cached tables) every time;
* ``chain``: successive insertions, each call on the previous call's result
  (``res = insert(res.surface, s, t)``), so that costs a call defers to the next one
  (lazily built tables, structural sharing, periodic compaction) are paid inside the
  chain.

Timing of ``existing`` and ``new``, per mesh: the surface is constructed once with the
public constructor (which validates the mesh, so the point/edge flag table and the
anchors already exist); the *first* ``insert`` on it also builds the sorted crossing
tables and the anchor knot indices (cached on the mesh). That first call is reported
separately (median over ``--fresh`` freshly constructed surfaces, each with a different
point); then the median (and min) of single calls at further random points on one and
the same input surface, every call from that surface (never chained). One result per
mesh and kind is checked against the input surface at 2000 sample parameters (outside
the timing). The local work of each call is counted in an untimed replay: the knot
quintuples its refinement loop inferred (``Workspace._infer`` calls); on the 10^2 mesh
the refinement of a new knot value reaches the boundary and does about half the work of
the larger meshes, so "per inference" compares like with like.

Timing of ``chain``, per mesh: one freshly constructed surface, warmed by one insertion
whose result is discarded (so the first-call table building of the input is not in the
chain), then a chain of K successful insertions (K = the calls count of the other
kinds, ``--chain N`` overrides). The points alternate between the two kinds above, as
exact knot values computed from the original mesh: an existing-knot-value edge point
(each of them at most once, in random order; on the small meshes they run out, and the
rest of the chain takes new-knot-value points only) and a new-knot-value point (on a unit
edge of the original mesh; a value drawn before is not drawn again). Earlier insertions
of the chain may have made a candidate a vertex; ``insert`` then raises
``RefinementError``, and the next candidate of that kind is drawn: such attempts are
counted (skipped) but not timed. Reported: median, min, max and mean (total chain time
/ K, so periodic work such as compaction that falls on a few calls counts in full) per
chained insertion, the anchors before and after. The final chain surface is checked
against the original surface (outside the timing) at 2 x 2000 sample parameters: the
check above near the first and near the last inserted point.

Summary: the ratio of the largest to the smallest mesh of the median and of the mean
time and the fitted exponent of the median, per kind; the target is a flat median
(ratio < 2).

A cProfile of one warm insertion of the ``existing`` and the ``new`` kind on the largest
mesh lists the hotspots.

Run: ``.venv/bin/python bench/bench_insert.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import io
import pstats
import statistics
import sys
import time
from fractions import Fraction
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import ROOT, _runs, add_common_options, begin, emit, fmt_s, print_json  # noqa: E402

from tsplines import RefinementError, TMesh, TSpline, insert  # noqa: E402
from tsplines.testing import max_relative_deviation, sample_params  # noqa: E402
from tsplines.workspace import Workspace  # noqa: E402

SIDES = (11, 34, 107, 338)  # about 1e2, 1e3, 1e4, 1e5 anchors
QUICK_SIDES = (11, 34)
CALLS = {11: 200, 34: 200, 107: 100, 338: 30}  # timed calls per kind (after the first)
KINDS = ("existing", "new", "chain")


# ---------------------------------------------------------------------- meshes
def local_mesh_arrays(side: int, *, margin: int = 4):
    """Segments of a T-mesh with ``side`` functions per direction before the deletions
    (uniform integer knots, ``M = N = side + 3``).

    Per 4 x 4 block with lower-left index point ``(a, b)`` (``margin <= a, b``, the block
    inside ``[margin, M - margin]``): delete the vertical unit edges of column ``a+1``
    between rows ``b`` and ``b+2`` and the horizontal unit edges of row ``b+3`` between
    columns ``a+2`` and ``a+4``. The touched point sets of different deletions are
    disjoint, so every face stays a rectangle and nothing dangles: ``(a+1, b)``,
    ``(a+1, b+2)``, ``(a+2, b+3)``, ``(a+4, b+3)`` become T-junctions, ``(a+1, b+1)`` and
    ``(a+3, b+3)`` non-vertex points on an edge (no anchor).

    Returns ``(S, T, horizontal, vertical, blocks)`` with ``blocks`` the ``(a, b)`` array.
    """
    m = n = side + 3
    vert = np.ones((m + 1, n), dtype=bool)   # vert[i, j]: unit (i, j..j+1)
    hor = np.ones((n + 1, m), dtype=bool)    # hor[j, i]: unit (j, i..i+1)
    lo, hi = margin, m - margin
    base = np.arange(lo, hi - 3, 4)
    a, b = np.meshgrid(base, base, indexing="ij")
    a, b = a.ravel(), b.ravel()
    vert[a + 1, b] = False
    vert[a + 1, b + 1] = False
    hor[b + 3, a + 2] = False
    hor[b + 3, a + 3] = False
    knots = [0, 0, 0] + list(range(0, m - 5)) + [m - 6] * 3
    assert len(knots) == m + 1
    return knots, knots, _runs(hor), _runs(vert), np.stack([a, b], axis=1)


class Case:
    """One benchmark mesh: arrays, a validated surface builder, the insertion points."""

    def __init__(self, side: int, seed: int):
        self.side = side
        self.S, self.T, self.h, self.v, self.blocks = local_mesh_arrays(side)
        mesh = TMesh(self.S, self.T, self.h, self.v)
        defects = mesh.validate()
        if defects:
            raise SystemExit(f"benchmark mesh side={side} is invalid: {defects[:3]}")
        self.n = len(mesh.anchor_indices)
        self.n_tj = len(mesh.t_junctions())
        self.M, self.N = mesh.M, mesh.N
        rng = np.random.default_rng([seed, side])
        self.cp = rng.normal(size=(self.n, 3))
        self.hor_units = {(int(j), int(i)) for j, a, b in self.h.tolist() for i in range(a, b)}
        self.ver_units = {(int(i), int(j)) for i, a, b in self.v.tolist() for j in range(a, b)}

    def surface(self) -> TSpline:
        """A freshly constructed (validated, uncached apart from validation) surface."""
        return TSpline(TMesh(self.S, self.T, self.h, self.v), self.cp)

    def existing_points(self, rng, k: int) -> list[tuple[Fraction, Fraction]]:
        """``k`` random non-vertex edge points (existing knot values), half of each kind."""
        pts = [(a + 1, b + 1) for a, b in self.blocks.tolist()] + \
              [(a + 3, b + 3) for a, b in self.blocks.tolist()]
        order = rng.permutation(len(pts))
        out = [pts[q] for q in order[:k]]
        while len(out) < k:  # small meshes: fewer distinct points than calls; reuse
            out += [pts[q] for q in order[:k - len(out)]]
        return [(Fraction(self.S[i]), Fraction(self.T[j])) for i, j in out]

    def new_points(self, rng, k: int) -> list[tuple[Fraction, Fraction]]:
        """``k`` random points with one new knot value ``x + r/8`` on an interior unit edge."""
        out = []
        lo, hi = 4, self.M - 4
        while len(out) < k:
            i, j = (int(x) for x in rng.integers(lo, hi, size=2))
            r = Fraction(int(rng.integers(1, 8)), 8)
            if rng.random() < 0.5:
                if (j, i) in self.hor_units:  # on row j between columns i and i+1
                    out.append((Fraction(self.S[i]) + r, Fraction(self.T[j])))
            elif (i, j) in self.ver_units:    # on column i between rows j and j+1
                out.append((Fraction(self.S[i]), Fraction(self.T[j]) + r))
        return out


# ---------------------------------------------------------------------- helpers
def timed(fn):
    gc.collect()
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def fit_exponent(n, t) -> float:
    """Least-squares slope of log t against log n."""
    return float(np.polyfit(np.log(n), np.log(t), 1)[0])


def local_check(old: TSpline, new: TSpline, s, t, seed: int) -> float:
    """Largest relative deviation at 1000 random parameters plus 1000 near ``(s, t)``."""
    (s0, s1), (t0, t1) = old.domain
    rng = np.random.default_rng(seed)
    near = np.array([float(s), float(t)]) + rng.uniform(-3, 3, size=(1000, 2))
    near = np.clip(near, [float(s0), float(t0)], [float(s1), float(t1)])
    params = np.concatenate([sample_params(old, 1000, seed=seed, include_knots=False), near])
    return max_relative_deviation(old, new, params)


def profile_table(fn, *, top: int = 15, strip: str = str(ROOT) + "/") -> tuple[float, list[dict]]:
    """cProfile of one call of ``fn``: (profiled total seconds, top entries by cumulative
    time, each {function, ncalls, tottime, cumtime})."""
    prof = cProfile.Profile()
    gc.collect()
    t0 = time.perf_counter()
    prof.enable()
    fn()
    prof.disable()
    total = time.perf_counter() - t0
    st = pstats.Stats(prof, stream=io.StringIO())
    rows = []
    for (file, line, name), (cc, nc, tt, ct, _) in st.stats.items():
        where = file.replace(strip, "")
        if "site-packages/" in where:
            where = where.split("site-packages/", 1)[1]
        elif "/lib/python3" in where:
            where = "stdlib/" + where.split("/lib/python3", 1)[1].split("/", 1)[-1]
        label = f"{where}:{line}({name})" if line else name
        rows.append({"function": label, "ncalls": nc, "tottime": tt, "cumtime": ct})
    rows.sort(key=lambda r: -r["cumtime"])
    # drop the profiler's own entry points
    rows = [r for r in rows if "disable" not in r["function"] and "<lambda>" not in r["function"]]
    by_tot = sorted(rows, key=lambda r: -r["tottime"])
    return total, rows[:top], by_tot[:top]


def print_profile(title: str, total: float, cum: list[dict], tot: list[dict]) -> None:
    print(f"\n{title} (profiled run {fmt_s(total)}; cProfile adds overhead to "
          "Python-level calls):\n")
    print("| function (by cumulative time) | calls | cumulative | own |")
    print("|---|---:|---:|---:|")
    for r in cum:
        print(f"| `{r['function']}` | {r['ncalls']} | {fmt_s(r['cumtime'])} | {fmt_s(r['tottime'])} |")
    print("\n| function (by own time) | calls | own | cumulative |")
    print("|---|---:|---:|---:|")
    for r in tot[:10]:
        print(f"| `{r['function']}` | {r['ncalls']} | {fmt_s(r['tottime'])} | {fmt_s(r['cumtime'])} |")


# ---------------------------------------------------------------------- benchmark
def run_case(case: Case, kind: str, calls: int, fresh: int, seed: int) -> dict:
    rng = np.random.default_rng([seed, case.side, 0 if kind == "existing" else 1])
    pick = case.existing_points if kind == "existing" else case.new_points
    pts = pick(rng, calls + fresh)
    firsts = []
    for k in range(fresh):
        surf = case.surface()
        dt, _ = timed(lambda: insert(surf, *pts[k]))
        firsts.append(dt)
    # a second call on the same (now warm) input, at the same point: cache effect only
    dt_again, res = timed(lambda: insert(surf, *pts[fresh - 1]))
    dev = local_check(surf, res.surface, *pts[fresh - 1], seed)
    times, added = [], []
    for p in pts[fresh:]:
        dt, res = timed(lambda: insert(surf, *p))
        times.append(dt)
        added.append(len(res.surface) - case.n)
    work = inferences(surf, pts[fresh:])
    per_inference = [t / w for t, w in zip(times, work)]
    row = {"bench": "insert", "record": "insert", "kind": kind, "side": case.side,
           "anchors": case.n, "t_junctions": case.n_tj, "M": case.M, "N": case.N,
           "first_call_s": statistics.median(firsts), "first_calls_s": firsts,
           "same_point_again_s": dt_again,
           "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
           "mean_s": statistics.fmean(times), "calls": len(times), "fresh_surfaces": fresh,
           "anchors_added_median": statistics.median(added), "anchors_added_max": max(added),
           "inferences_median": statistics.median(work),
           "per_inference_median_s": statistics.median(per_inference),
           "max_rel_deviation_checked": dev}
    if dev > 1e-12:
        raise SystemExit(f"insertion changed the surface: deviation {dev:.3e} (side {case.side})")
    emit(row)
    return row


def inferences(surf: TSpline, pts) -> list[int]:
    """The local work of each insertion: how many knot quintuples its refinement loop
    inferred (``Workspace._infer`` calls, counted in a replay outside the timing; the
    insertions are deterministic)."""
    counts = [0]
    real = Workspace._infer

    def counted(self, i, j):
        counts[0] += 1
        return real(self, i, j)

    out = []
    with mock.patch.object(Workspace, "_infer", counted):
        for p in pts:
            counts[0] = 0
            insert(surf, *p)
            out.append(counts[0])
    return out


def run_chain(case: Case, calls: int, seed: int) -> dict:
    """A chain of ``calls`` successful insertions, each on the previous result."""
    rng = np.random.default_rng([seed, case.side, 2])
    pool = case.existing_points(rng, 2 * len(case.blocks))  # each such point once
    existing = iter(pool)
    new_queue: list = []
    tried: set = set()

    def next_new():
        while True:
            if not new_queue:
                new_queue.extend(reversed(case.new_points(rng, 64)))
            p = new_queue.pop()
            if p not in tried:
                return p

    orig = case.surface()
    insert(orig, *pool[-1])  # warm-up: builds the input's tables; the result is discarded
    cur, inserted = orig, []
    times, kinds, after_skip = [], [], []
    skipped = {"existing": 0, "new": 0}
    exhausted, skip_pending, attempts = False, False, 0
    max_attempts = len(pool) + 20 * calls
    while len(times) < calls:
        kind = "new" if exhausted or len(times) % 2 else "existing"
        if kind == "existing":
            p = next(existing, None)
            if p is None:  # every existing-knot-value point tried: new values from here on
                exhausted = True
                continue
        else:
            p = next_new()
        tried.add(p)
        attempts += 1
        if attempts > max_attempts:
            raise SystemExit(f"chain side={case.side}: {attempts} attempts for "
                             f"{len(times)} insertions; candidates exhausted")
        try:
            dt, res = timed(lambda: insert(cur, *p))
        except RefinementError:  # a vertex by now (or on no edge): draw the next candidate
            skipped[kind] += 1
            skip_pending = True
            continue
        cur = res.surface
        times.append(dt)
        kinds.append(kind)
        inserted.append(p)
        after_skip.append(skip_pending)
        skip_pending = False
    dev = max(local_check(orig, cur, *inserted[0], seed),
              local_check(orig, cur, *inserted[-1], seed + 1))
    by_kind = {k: [dt for dt, kk in zip(times, kinds) if kk == k] for k in ("existing", "new")}
    slowest = sorted(range(len(times)), key=lambda q: -times[q])[:5]
    row = {"bench": "insert", "record": "insert", "kind": "chain", "side": case.side,
           "anchors": case.n, "t_junctions": case.n_tj, "M": case.M, "N": case.N,
           "anchors_after": len(cur), "M_after": cur.tmesh.M, "N_after": cur.tmesh.N,
           "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
           "mean_s": sum(times) / len(times), "total_s": sum(times), "calls": len(times),
           "insertions_existing": len(by_kind["existing"]), "insertions_new": len(by_kind["new"]),
           "median_existing_s": statistics.median(by_kind["existing"]) if by_kind["existing"] else None,
           "median_new_s": statistics.median(by_kind["new"]) if by_kind["new"] else None,
           "skipped_existing": skipped["existing"], "skipped_new": skipped["new"],
           "calls_after_a_skip": sum(after_skip),
           "slowest_calls": [[q, times[q]] for q in slowest],
           "max_rel_deviation_checked": dev}
    if dev > 1e-12:
        raise SystemExit(f"the insertion chain changed the surface: deviation {dev:.3e} "
                         f"(side {case.side})")
    emit(row)
    return row


def report(rows) -> dict:
    print()
    print("One `insert` call: first call on a freshly constructed surface (median over the "
          "fresh surfaces), then median (min) of single calls on the same input surface:")
    print()
    print("| anchors | T-junctions | kind | first call | same point again | median | min "
          "| calls | anchors added (median, max) | knot inferences (median) "
          "| median per inference |")
    print("|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in (r for r in rows if r["kind"] != "chain"):
        print(f"| {r['anchors']} | {r['t_junctions']} | {r['kind']} | {fmt_s(r['first_call_s'])} "
              f"| {fmt_s(r['same_point_again_s'])} | {fmt_s(r['median_s'])} "
              f"| {fmt_s(r['min_s'])} | {r['calls']} "
              f"| {r['anchors_added_median']:g}, {r['anchors_added_max']} "
              f"| {r['inferences_median']:g} | {fmt_s(r['per_inference_median_s'])} |")
    chain = [r for r in rows if r["kind"] == "chain"]
    if chain:
        print()
        print("Chained `insert` calls (each on the previous result; existing and new knot "
              "values alternating), per insertion; mean = total chain time / insertions:")
        print()
        print("| anchors | T-junctions | insertions (existing, new) | median "
              "| median (existing, new) | min | mean | max | skipped (existing, new) "
              "| anchors after |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in chain:
            per_kind = ", ".join("-" if r[k] is None else fmt_s(r[k])
                                 for k in ("median_existing_s", "median_new_s"))
            print(f"| {r['anchors']} | {r['t_junctions']} "
                  f"| {r['calls']} ({r['insertions_existing']}, {r['insertions_new']}) "
                  f"| {fmt_s(r['median_s'])} | {per_kind} "
                  f"| {fmt_s(r['min_s'])} | {fmt_s(r['mean_s'])} "
                  f"| {fmt_s(r['max_s'])} | {r['skipped_existing']}, {r['skipped_new']} "
                  f"| {r['anchors_after']} |")
    summary = {"bench": "insert", "record": "summary"}
    print()
    print("| kind | median largest / smallest mesh | mean largest / smallest "
          "| fitted exponent p (median ~ n^p) | first call largest / smallest "
          "| per inference largest / smallest | target |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for kind in KINDS:
        rs = [r for r in rows if r["kind"] == kind]
        if len(rs) < 2:
            continue
        ratio = rs[-1]["median_s"] / rs[0]["median_s"]
        mratio = rs[-1]["mean_s"] / rs[0]["mean_s"]
        p = fit_exponent([r["anchors"] for r in rs], [r["median_s"] for r in rs])
        pm = fit_exponent([r["anchors"] for r in rs], [r["mean_s"] for r in rs])
        fratio = rs[-1]["first_call_s"] / rs[0]["first_call_s"] if "first_call_s" in rs[0] else None
        wratio = (rs[-1]["per_inference_median_s"] / rs[0]["per_inference_median_s"]
                  if "per_inference_median_s" in rs[0] else None)
        flat = "met" if ratio < 2 else "missed"
        mflat = "met" if mratio < 2 else "missed"
        print(f"| {kind} | {ratio:.1f} | {mratio:.1f} | {p:.2f} "
              f"| {'-' if fratio is None else f'{fratio:.1f}'} "
              f"| {'-' if wratio is None else f'{wratio:.1f}'} "
              f"| flat: {flat} (mean: {mflat}) |")
        summary[kind] = {"ratio_largest_smallest": ratio, "mean_ratio_largest_smallest": mratio,
                         "per_inference_ratio": wratio,
                         "exponent": p, "mean_exponent": pm, "first_call_ratio": fratio,
                         "flat_median": ratio < 2, "flat_mean": mratio < 2,
                         "sizes": [r["anchors"] for r in rs]}
    emit(summary)
    return summary


def profiles(case: Case, seed: int) -> None:
    surf = case.surface()
    rng = np.random.default_rng([seed, 99])
    p_old = case.existing_points(rng, 2)
    p_new = case.new_points(rng, 2)
    insert(surf, *p_old[0])  # warm the caches of the input mesh
    for kind, p in (("existing", p_old[1]), ("new", p_new[1])):
        total, cum, tot = profile_table(lambda: insert(surf, *p))
        print_profile(f"Profile: one warm `insert` ({kind} knot values) on the "
                      f"{case.n}-anchor mesh", total, cum, tot)
        emit({"bench": "insert", "record": "profile", "kind": kind, "anchors": case.n,
              "profiled_s": total, "top_cumulative": cum, "top_own": tot})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (smoke test)")
    ap.add_argument("--calls", type=int, default=None,
                    help="timed calls per mesh and kind (default 200, 200, 100, 30)")
    ap.add_argument("--chain", type=int, default=None,
                    help="insertions per chain (default: the calls count)")
    ap.add_argument("--fresh", type=int, default=3,
                    help="freshly constructed surfaces for the first-call time")
    ap.add_argument("--no-profile", action="store_true")
    add_common_options(ap)
    args = ap.parse_args(argv)
    t0 = begin("insert", args)
    sides = QUICK_SIDES if args.quick else SIDES
    rows, case = [], None
    for side in sides:
        case = Case(side, args.seed)
        calls = args.calls or (20 if args.quick else CALLS[side])
        for kind in ("existing", "new"):
            rows.append(run_case(case, kind, calls, args.fresh, args.seed))
            print(f"# {case.n} anchors, {kind}: median {fmt_s(rows[-1]['median_s'])}", flush=True)
        rows.append(run_chain(case, args.chain or calls, args.seed))
        print(f"# {case.n} anchors, chain of {rows[-1]['calls']}: median "
              f"{fmt_s(rows[-1]['median_s'])}, mean {fmt_s(rows[-1]['mean_s'])}", flush=True)
    rows.sort(key=lambda r: (r["kind"], r["anchors"]))
    report(rows)
    if not args.no_profile:
        profiles(case, args.seed)
    print_json("insert")
    print(f"\n(bench_insert finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
