"""Scale benchmark: ``simplify`` on large refined meshes against a global least-squares fit.

Meshes: a bicubic B-spline with 10 x 10 control points on uniform integer knots (seeded
normal random 3D points, polynomial) refined by ``insert_knot_line`` at random dyadic
values (alternately s and t) until about ``n`` anchors, then ``n / 50`` random local
insertions (an existing knot value with a random dyadic value in the other direction,
as in ``bench_recovery.py``; ``RefinementError`` skipped). Sizes about 10^3, 10^4 and
10^5 anchors by default (``--sizes``); the 10^5 case takes about 3 minutes, most of it
building the mesh and the baseline's one fit on the refined mesh.

Timed on each mesh:

* ``simplify(refined)`` with the default strategy ``"worklist"`` (``--strategies
  worklist sweep`` adds the paper's sweep), exact, with a wall-time limit per call
  (``--limit``, default 240 s; a call cut off is reported with its progress then);
* the *baseline*: the global least-squares projection of the refined surface onto the
  mesh that ``simplify`` ended with (the same decisions): the blending-function matrix
  ``B = TSpline(final_mesh, zeros).basis_matrix(params, rational=False)`` at a tensor
  grid of ``q`` x ``q`` points per cell of the final mesh's knot grid (``q = 3``, raised
  until there are >= 4 parameters per function), the homogeneous values of the refined
  surface there, and the homogeneous control points from ``scipy.sparse.linalg.lsqr``
  (per coordinate, ``atol = btol = 1e-14``) and, separately, from ``spsolve`` of the
  normal equations ``B^T B x = B^T y`` (on the refined mesh only ``spsolve``).
  Reported: set-up (matrix and right-hand side), each solve, the total with the faster
  solver, and the agreement with ``simplify``'s control points;
* ratio baseline / simplify, and the growth exponent of simplify's time.

A global fit only projects onto a mesh that is already chosen. Deciding every removal by
a global fit (fit the candidate mesh, accept when the fit is exact) would cost one fit per
check ``simplify`` made; that cost is extrapolated as ``checks x (t_fit(refined mesh) +
t_fit(final mesh)) / 2`` (the meshes shrink from the refined to the final size during
the run; bounds: ``checks x t_fit(final)`` and ``checks x t_fit(refined)``), with
``t_fit`` the faster of the two solvers, set-up included, timed once on each mesh.

Run: ``.venv/bin/python bench/bench_scale.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json  # noqa: E402
from bench_insert import fit_exponent  # noqa: E402
from bench_recovery import refine, simplify_limited  # noqa: E402

from tsplines import TSpline, insert_knot_line  # noqa: E402

SIZES = (1000, 10000, 100000)
QUICK_SIZES = (300, 1000)


def build(n_target: int, seed: int) -> tuple[TSpline, TSpline, dict]:
    """(original B-spline, refined surface, build info)."""
    rng = np.random.default_rng([seed, n_target])
    nf = 10
    knots = [0, 0, 0] + list(range(0, nf - 2)) + [nf - 3] * 3
    original = TSpline.from_bspline(knots, knots, rng.normal(size=(nf, nf, 3)))
    end = nf - 3
    t0 = time.perf_counter()
    cur = original
    used = {0: set(range(end + 1)), 1: set(range(end + 1))}
    lines = 0
    side = math.isqrt(int(n_target * 0.98))
    while (cur.tmesh.M - 3) < side or (cur.tmesh.N - 3) < side:
        axis = lines % 2
        while True:
            v = Fraction(int(rng.integers(1, 256 * end)), 256)
            if v not in used[axis]:
                used[axis].add(v)
                break
        cur = insert_knot_line(cur, **({"s": v} if axis == 0 else {"t": v})).surface
        lines += 1
    t_lines = time.perf_counter() - t0
    n_lines = len(cur)
    k_local = max(1, n_target // 50)
    t0 = time.perf_counter()
    cur, attempts, skipped = refine(rng, cur, k_local)
    t_local = time.perf_counter() - t0
    info = {"knot_lines": lines, "after_lines": n_lines, "knot_lines_s": t_lines,
            "local_insertions": k_local, "local_attempts": attempts, "local_s": t_local}
    return original, cur, info


def mesh_difference(final, original) -> dict:
    """How the final mesh differs from the original B-spline's (empty when equal)."""
    if final == original:
        return {}
    def segs(a):
        return {tuple(x) for x in a.tolist()}
    out = {"final_s_knots": len(final.s_knots), "final_t_knots": len(final.t_knots),
           "original_s_knots": len(original.s_knots), "original_t_knots": len(original.t_knots),
           "extra_s_knots": sorted(set(final.s_knots) - set(original.s_knots)),
           "extra_t_knots": sorted(set(final.t_knots) - set(original.t_knots))}
    if final.s_knots == original.s_knots and final.t_knots == original.t_knots:
        out["extra_horizontal"] = sorted(segs(final.horizontal) - segs(original.horizontal))[:10]
        out["extra_vertical"] = sorted(segs(final.vertical) - segs(original.vertical))[:10]
    else:
        out["final_horizontal_sample"] = final.horizontal[:40].tolist()
        out["final_vertical_sample"] = final.vertical[:40].tolist()
    return {"mesh_difference": out}


def fit_params(mesh, per_function: float = 4.0) -> np.ndarray:
    """A tensor grid of q x q points in every cell of the mesh's knot grid, with q >= 3
    chosen so that there are at least ``per_function`` points per anchor."""
    u = np.unique([float(x) for x in mesh.s_knots])
    v = np.unique([float(x) for x in mesh.t_knots])
    q = 3
    while (q * (len(u) - 1)) * (q * (len(v) - 1)) < per_function * len(mesh.anchor_indices):
        q += 1
    tau = (np.arange(q) + 0.5) / q
    su = (u[:-1, None] + np.diff(u)[:, None] * tau[None, :]).ravel()
    tv = (v[:-1, None] + np.diff(v)[:, None] * tau[None, :]).ravel()
    return np.stack([np.repeat(su, len(tv)), np.tile(tv, len(su))], axis=1)


def global_fit(source: TSpline, mesh, solver: str) -> dict:
    """Least-squares projection of ``source`` (homogeneous) onto the functions of ``mesh``."""
    gc.collect()
    t0 = time.perf_counter()
    params = fit_params(mesh)
    n = len(mesh.anchor_indices)
    B = TSpline(mesh, np.zeros((n, 1))).basis_matrix(params, rational=False)
    y = source.basis_matrix(params, rational=False) @ source.homogeneous_control_points
    t1 = time.perf_counter()
    if solver == "lsqr":
        x = np.empty((n, y.shape[1]))
        iters = []
        for c in range(y.shape[1]):
            out = spla.lsqr(B, y[:, c], atol=1e-14, btol=1e-14, iter_lim=20 * n)
            x[:, c] = out[0]
            iters.append(int(out[2]))
    else:
        BT = B.T.tocsr()
        x = spla.spsolve((BT @ B).tocsc(), BT @ y)
        x = np.asarray(x).reshape(n, -1)
        iters = None
    t2 = time.perf_counter()
    resid = float(np.abs(B @ x - y).max())
    return {"setup_s": t1 - t0, "solve_s": t2 - t1, "total_s": t2 - t0, "x": x,
            "params": len(params), "functions": n, "iterations": iters, "residual": resid}


def run(sizes, strategies, seed: int, limit: float | None) -> list[dict]:
    rows = []
    for n_target in sizes:
        t0 = time.perf_counter()
        original, refined, info = build(n_target, seed)
        print(f"# ~{n_target}: refined mesh {len(refined)} anchors ({info['knot_lines']} knot "
              f"lines in {fmt_s(info['knot_lines_s'])}, {info['local_insertions']} local "
              f"insertions in {fmt_s(info['local_s'])})", flush=True)
        # on the refined mesh only spsolve: lsqr needs hundreds of iterations there (on the
        # final meshes both are timed)
        fit_refined = {"spsolve": global_fit(refined, refined.tmesh, "spsolve")}
        for strategy in strategies:
            dt, res, last = simplify_limited(refined, strategy, limit)
            row = {"bench": "scale", "record": "simplify", "target": n_target,
                   "strategy": strategy, "n_original": len(original),
                   "n_refined": len(refined), **info, "simplify_s": dt,
                   "timed_out": res is None}
            if res is None:
                row["progress_at_cut_off"] = last
                print(f"#   {strategy}: cut off after {fmt_s(dt)} in {last.get('round')}: "
                      f"{last.get('checked')} checks, {last.get('removed')} removed, "
                      f"{last.get('control_points')} control points left", flush=True)
                emit(row)
                rows.append(row)
                continue
            final = res.surface
            checks = sum(r.checked for r in res.rounds)
            fits = {sv: global_fit(refined, final.tmesh, sv) for sv in ("spsolve", "lsqr")}
            h_simpl = final.homogeneous_control_points
            scale = max(1.0, float(np.abs(h_simpl).max()))
            agree = {sv: float(np.abs(f["x"] - h_simpl).max() / scale) for sv, f in fits.items()}
            best = min(fits, key=lambda sv: fits[sv]["total_s"])
            best_r = min(fit_refined, key=lambda sv: fit_refined[sv]["total_s"])
            t_fin, t_ref = fits[best]["total_s"], fit_refined[best_r]["total_s"]
            row.update(mesh_difference(final.tmesh, original.tmesh))
            row.update({
                "n_final": len(final), "checks": checks,
                "rounds": [r._asdict() for r in res.rounds],
                "recovered_original": final.tmesh == original.tmesh,
                "max_deviation": res.max_deviation,
                "baseline": {sv: {k: v for k, v in f.items() if k != "x"} for sv, f in fits.items()},
                "baseline_best_solver": best, "baseline_s": t_fin,
                "baseline_agreement_rel": agree,
                "ratio_baseline_over_simplify": t_fin / dt,
                "fit_refined": {sv: {k: v for k, v in f.items() if k != "x"}
                                for sv, f in fit_refined.items()},
                "fit_refined_best_solver": best_r, "fit_refined_s": t_ref,
                "decisions_by_global_fit_s": checks * (t_ref + t_fin) / 2,
                "decisions_by_global_fit_bounds_s": [checks * t_fin, checks * t_ref],
            })
            row["ratio_decisions_over_simplify"] = row["decisions_by_global_fit_s"] / dt
            emit(row)
            rows.append(row)
            print(f"#   {strategy}: {len(refined)} -> {len(final)} anchors in {fmt_s(dt)} "
                  f"({checks} checks); baseline fit {fmt_s(t_fin)} ({best})", flush=True)
        print(f"#   (size done in {fmt_s(time.perf_counter() - t0)})", flush=True)
    return rows


def report(rows, limit) -> None:
    done = [r for r in rows if not r["timed_out"]]
    print()
    print("simplify against the global least-squares projection onto the same final mesh "
          "(baseline = set-up + the faster solve):")
    print()
    print("| refined anchors | strategy | final | original | checks | simplify | baseline "
          "(solver) | baseline / simplify | set-up | spsolve | lsqr (iterations) "
          "| agreement (spsolve, lsqr) | recovered |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        if r["timed_out"]:
            pr = r["progress_at_cut_off"]
            print(f"| {r['n_refined']} | {r['strategy']} | ({pr.get('control_points')} at cut-off) "
                  f"| {r['n_original']} | ({pr.get('checked')}) | cut off after "
                  f"{fmt_s(r['simplify_s'])} ({pr.get('round')}) | | | | | | | |")
            continue
        b = r["baseline"]
        it = b["lsqr"]["iterations"]
        print(f"| {r['n_refined']} | {r['strategy']} | {r['n_final']} | {r['n_original']} "
              f"| {r['checks']} | {fmt_s(r['simplify_s'])} | {fmt_s(r['baseline_s'])} "
              f"({r['baseline_best_solver']}) | {r['ratio_baseline_over_simplify']:.3f} "
              f"| {fmt_s(b['spsolve']['setup_s'])} | {fmt_s(b['spsolve']['solve_s'])} "
              f"| {fmt_s(b['lsqr']['solve_s'])} ({max(it)}) "
              f"| {r['baseline_agreement_rel']['spsolve']:.1e}, "
              f"{r['baseline_agreement_rel']['lsqr']:.1e} "
              f"| {'yes' if r['recovered_original'] else 'no'} |")
    for r in done:
        d = r.get("mesh_difference")
        if d:
            print(f"\n{r['n_refined']} anchors, {r['strategy']}: the final mesh is not the original "
                  f"one: knot vectors of lengths {d['final_s_knots']}, {d['final_t_knots']} "
                  f"(original {d['original_s_knots']}, {d['original_t_knots']}); extra knot "
                  f"values s {[str(x) for x in d['extra_s_knots']][:8]}, "
                  f"t {[str(x) for x in d['extra_t_knots']][:8]}")
    print()
    print("Deciding every check by a global fit instead (extrapolated: checks x mean of one "
          "fit on the refined and on the final mesh; bounds in parentheses):")
    print()
    print("| refined anchors | strategy | checks | one fit, refined mesh | one fit, final mesh "
          "| all decisions by global fit | / simplify |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    for r in done:
        lo, hi = r["decisions_by_global_fit_bounds_s"]
        print(f"| {r['n_refined']} | {r['strategy']} | {r['checks']} | {fmt_s(r['fit_refined_s'])} "
              f"| {fmt_s(r['baseline_s'])} | {fmt_s(r['decisions_by_global_fit_s'])} "
              f"({fmt_s(lo)} .. {fmt_s(hi)}) | {r['ratio_decisions_over_simplify']:.0f} |")
    fits = []
    for strategy in sorted({r["strategy"] for r in done}):
        rs = sorted((r for r in done if r["strategy"] == strategy), key=lambda r: r["n_refined"])
        if len(rs) >= 2:
            n = [r["n_refined"] for r in rs]
            p = fit_exponent(n, [r["simplify_s"] for r in rs])
            pb = fit_exponent(n, [r["baseline_s"] for r in rs])
            pc = fit_exponent(n, [r["simplify_s"] / r["checks"] for r in rs])
            print(f"\nGrowth ({strategy}, {n[0]}..{n[-1]} anchors): simplify time ~ n^{p:.2f}, "
                  f"time per check ~ n^{pc:.2f}, baseline fit ~ n^{pb:.2f}")
            fits.append({"strategy": strategy, "sizes": n, "simplify_exponent": p,
                         "per_check_exponent": pc, "baseline_exponent": pb})
            last = rs[-1]
            est = last["simplify_s"] * (1e5 / last["n_refined"]) ** p
            print(f"Extrapolated to 1e5 anchors with that exponent: about {fmt_s(est)}")
            fits[-1]["extrapolated_1e5_s"] = est
    emit({"bench": "scale", "record": "fit", "fits": fits, "limit_s": limit})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="about 300 and 1000 anchors (smoke test)")
    ap.add_argument("--sizes", type=int, nargs="*", default=None, help=f"default {SIZES}")
    ap.add_argument("--strategies", nargs="*", default=["worklist"],
                    choices=["worklist", "sweep"])
    ap.add_argument("--limit", type=float, default=240.0,
                    help="wall-time limit of one simplify call in seconds (0: none)")
    ap.add_argument("--profile", action="store_true",
                    help="also print a cProfile of simplify on the first size (run separately)")
    add_common_options(ap)
    args = ap.parse_args(argv)
    t0 = begin("scale", args)
    sizes = args.sizes or (QUICK_SIZES if args.quick else SIZES)
    rows = run(sizes, args.strategies, args.seed, args.limit or None)
    report(rows, args.limit)
    if args.profile:
        from bench_insert import print_profile, profile_table
        from tsplines import simplify
        _, refined, _ = build(sizes[0], args.seed)
        for strategy in args.strategies:
            total, cum, tot = profile_table(lambda: simplify(refined, strategy=strategy),
                                            top=25)
            print_profile(f"Profile: simplify(strategy={strategy!r}) on the {len(refined)}-anchor "
                          "mesh", total, cum, tot)
            emit({"bench": "scale", "record": "profile", "strategy": strategy,
                  "anchors": len(refined), "profiled_s": total, "top_cumulative": cum,
                  "top_own": tot})
    print_json("scale")
    print(f"\n(bench_scale finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
