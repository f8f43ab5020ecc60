"""Evaluation benchmark: tsplines against splinepy and scipy on one bicubic B-spline surface.

Surface: 100 x 100 control points in 3D (seeded normal random), bicubic, clamped knot
vectors with 96 random (seeded, non-uniform) interior knots on [0, 1] in each direction.
Queries: 10^6 seeded uniform random parameters in [0, 1]^2. All three libraries evaluate
the same surface at the same parameters, in one process, one after the other:

* tsplines: ``TSpline.from_bspline(...).evaluate(q)``; its one-off set-up (knot inference,
  Bézier extraction, per-cell coefficients) is timed separately on fresh surfaces;
* splinepy: ``splinepy.BSpline(degrees=[3, 3], knot_vectors=..., control_points=...)``
  (control points with the first parametric direction running fastest) and
  ``.evaluate(q, nthreads=1)``; splinepy's default ``settings.NTHREADS`` is 1 and the
  comparison is single-threaded; a run with all cores is shown for information;
* scipy: ``scipy.interpolate.NdBSpline((ku, kv), c, 3)(q)`` (compiled, single-threaded).

Every time is the median of several repeats after one warm-up call; the libraries'
repeats are interleaved round-robin so that load from other processes hits all alike. The three results
are cross-checked (maximum differences printed). For information: first partial
derivatives, the basis (design) matrix, and tsplines on a T-spline with about 10^4
anchors and 3.9 * 10^3 T-junctions (no competitor evaluates T-splines).

Run: ``.venv/bin/python bench/bench_evaluate.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import (add_json_sink, emit, fmt_s, print_json, print_machine,  # noqa: E402
                   random_bspline, time_group, timeit, tjunction_mesh_arrays)

import tsplines  # noqa: E402

N_CP = 100
DEGREE = 3


def make_bspline(seed: int):
    return random_bspline(N_CP, seed)


def make_queries(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed + 1).random((n, 2))


def rel(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--points", type=int, default=10 ** 6)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--quick", action="store_true", help="10^5 points, 3 repeats (smoke test)")
    ap.add_argument("--no-extras", action="store_true",
                    help="only the evaluation comparison (no derivatives, basis matrix, T-spline)")
    ap.add_argument("--json", help="also append the JSON records to this file")
    args = ap.parse_args(argv)
    if args.quick:
        args.points, args.repeats = 10 ** 5, 3
    if args.json:
        add_json_sink(args.json)
    t_start = time.perf_counter()
    info = print_machine("evaluate")
    print(f"# tsplines {tsplines.__version__} from {Path(tsplines.__file__).parent}")

    import splinepy
    import splinepy.settings
    from scipy.interpolate import NdBSpline

    ku, kv, cp = make_bspline(args.seed)
    q = make_queries(args.points, args.seed)
    n, reps = len(q), args.repeats
    ncpu = os.cpu_count() or 1
    print(f"# surface: {N_CP} x {N_CP} control points, 3D, bicubic, clamped non-uniform knots; "
          f"{n} random parameters; median of {reps} repeats after 1 warm-up")
    print(f"# splinepy settings: NTHREADS={splinepy.settings.NTHREADS} "
          f"CHECK_BOUNDS={splinepy.settings.CHECK_BOUNDS}; calls pass nthreads=1 explicitly")

    def make_ts():
        return tsplines.TSpline.from_bspline(ku, kv, cp)

    def make_sp():
        return splinepy.BSpline(degrees=[DEGREE, DEGREE], knot_vectors=[ku.tolist(), kv.tolist()],
                                control_points=cp.transpose(1, 0, 2).reshape(-1, 3))

    def make_sc():
        return NdBSpline((ku, kv), cp, DEGREE)

    # ------------------------------------------------------------- one-off set-up costs
    setup = {
        "tsplines_construct": timeit(lambda _: make_ts(), setup=lambda: None, repeats=5),
        "tsplines_extraction": timeit(lambda s: s._extraction, setup=make_ts, repeats=5),
        "tsplines_cell_coefficients": timeit(lambda s: s._cell_bezier,
                                             setup=lambda: _with_extraction(make_ts()), repeats=5),
        "tsplines_first_evaluate_total": timeit(lambda s: s.evaluate(q), setup=make_ts, repeats=3),
        "splinepy_construct": timeit(lambda _: make_sp(), setup=lambda: None, repeats=5),
        "scipy_construct": timeit(lambda _: make_sc(), setup=lambda: None, repeats=5),
    }
    ts, spl, sc = make_ts(), make_sp(), make_sc()
    ts.evaluate(q[:10])  # builds the extraction

    # ------------------------------------------------------------- evaluation
    res = {}
    res["tsplines"] = ts.evaluate(q)
    res["splinepy"] = spl.evaluate(q, nthreads=1)
    res["scipy"] = sc(q)
    t_eval = time_group({
        "tsplines": lambda: ts.evaluate(q),
        "splinepy": lambda: spl.evaluate(q, nthreads=1),
        "scipy": lambda: sc(q),
        f"splinepy_nthreads={ncpu}": lambda: spl.evaluate(q, nthreads=ncpu),
    }, repeats=reps)
    agree = {
        "tsplines_vs_splinepy": rel(res["tsplines"], res["splinepy"]),
        "tsplines_vs_scipy": rel(res["tsplines"], res["scipy"]),
        "splinepy_vs_scipy": rel(res["splinepy"], res["scipy"]),
    }
    max_abs = {k: float(np.abs(res["tsplines"] - res[k]).max()) for k in ("splinepy", "scipy")}
    emit({"bench": "evaluate", "record": "evaluate", "points": n, "repeats": reps,
          "times_s": {k: v["median"] for k, v in t_eval.items()},
          "min_s": {k: v["min"] for k, v in t_eval.items()},
          "ratio_tsplines_over_splinepy": t_eval["tsplines"]["median"] / t_eval["splinepy"]["median"],
          "ratio_tsplines_over_scipy": t_eval["tsplines"]["median"] / t_eval["scipy"]["median"],
          "ratio_of_min_tsplines_over_splinepy": t_eval["tsplines"]["min"] / t_eval["splinepy"]["min"],
          "ratio_of_min_tsplines_over_scipy": t_eval["tsplines"]["min"] / t_eval["scipy"]["min"],
          "max_rel_difference": agree, "max_abs_difference_tsplines_vs": max_abs})
    emit({"bench": "evaluate", "record": "setup",
          **{k + "_s": v["median"] for k, v in setup.items()}})

    rows = [("evaluate", t_eval["tsplines"], t_eval["splinepy"], t_eval["scipy"])]
    extra_rows = []
    if not args.no_extras:
        # --------------------------------------------------------- derivatives
        ds, dt = ts.derivatives(q)
        d_sp = spl.derivative(q, orders=[[1, 0], [0, 1]], nthreads=1)
        d_sc = (sc(q, nu=(1, 0)), sc(q, nu=(0, 1)))
        t_der = time_group({
            "tsplines": lambda: ts.derivatives(q),
            "splinepy": lambda: spl.derivative(q, orders=[[1, 0], [0, 1]], nthreads=1),
            "scipy": lambda: (sc(q, nu=(1, 0)), sc(q, nu=(0, 1))),
        }, repeats=max(3, reps - 2))
        agree_d = {"tsplines_vs_splinepy": max(rel(ds, d_sp[:, 0]), rel(dt, d_sp[:, 1])),
                   "tsplines_vs_scipy": max(rel(ds, d_sc[0]), rel(dt, d_sc[1]))}
        emit({"bench": "evaluate", "record": "derivatives", "points": n,
              "times_s": {k: v["median"] for k, v in t_der.items()}, "max_rel_difference": agree_d})
        rows.append(("derivatives (ds and dt)", t_der["tsplines"], t_der["splinepy"], t_der["scipy"]))
        del ds, dt, d_sp, d_sc

        # --------------------------------------------------------- basis matrix
        b_ts = ts.basis_matrix(q)
        vals, supp = spl.basis_and_support(q, nthreads=1)
        b_sc = NdBSpline.design_matrix(q, (ku, kv), DEGREE)
        t_bas = time_group({
            "tsplines": lambda: ts.basis_matrix(q),
            "splinepy": lambda: spl.basis_and_support(q, nthreads=1),
            "scipy": lambda: NdBSpline.design_matrix(q, (ku, kv), DEGREE),
        }, repeats=max(3, reps - 2))
        # splinepy numbers control points with u fastest; tsplines and scipy with v fastest
        col = (supp % N_CP) * N_CP + supp // N_CP
        import scipy.sparse as sps
        b_sp = sps.csr_array((vals.ravel(), (np.repeat(np.arange(n), vals.shape[1]), col.ravel())),
                             shape=b_ts.shape)
        agree_b = {"tsplines_vs_splinepy": float(abs(b_ts - b_sp).max()),
                   # scipy infers the column count from the largest index: pad it
                   "tsplines_vs_scipy": float(abs(b_ts - sps.csr_array(
                       (b_sc.data, b_sc.indices, b_sc.indptr), shape=b_ts.shape)).max()),
                   "rows_times_cp_vs_evaluate": rel(b_ts @ ts.control_points, res["tsplines"])}
        emit({"bench": "evaluate", "record": "basis_matrix", "points": n, "nnz": int(b_ts.nnz),
              "times_s": {k: v["median"] for k, v in t_bas.items()}, "max_abs_difference": agree_b})
        rows.append(("basis matrix (sparse; splinepy: dense values + support ids)",
                     t_bas["tsplines"], t_bas["splinepy"], t_bas["scipy"]))
        del b_ts, vals, supp, b_sc, b_sp

        # --------------------------------------------------------- a T-spline
        s_k, t_k, h, v = tjunction_mesh_arrays(100)
        mesh = tsplines.TMesh(s_k, t_k, h, v)
        rng = np.random.default_rng(args.seed + 2)
        n_a = len(mesh.anchor_indices)

        def make_tts():
            return tsplines.TSpline(tsplines.TMesh(s_k, t_k, h, v), cps_t)
        cps_t = rng.normal(size=(n_a, 3))
        (s0, s1), (t0, t1) = mesh.domain
        qt = np.column_stack([float(s0) + (float(s1) - float(s0)) * q[:, 0],
                              float(t0) + (float(t1) - float(t0)) * q[:, 1]])
        tts = make_tts()
        ev = tts.evaluate(qt)
        check = rel(tts.basis_matrix(qt[:20000]) @ cps_t, ev[:20000])
        t_tset = timeit(lambda s: (s._extraction, s._cell_bezier), setup=make_tts, repeats=3)
        t_tev = timeit(lambda: tts.evaluate(qt), repeats=reps)
        t_tder = timeit(lambda: tts.derivatives(qt), repeats=max(3, reps - 2))
        n_tj = len(mesh.t_junctions())
        emit({"bench": "evaluate", "record": "tspline", "anchors": n_a, "t_junctions": n_tj,
              "points": n, "setup_s": t_tset["median"], "evaluate_s": t_tev["median"],
              "derivatives_s": t_tder["median"], "basis_rows_vs_evaluate": check})
        extra_rows.append((f"T-spline, {n_a} anchors, {n_tj} T-junctions: set-up "
                           f"{fmt_s(t_tset['median'])}, evaluate {fmt_s(t_tev['median'])}, "
                           f"derivatives {fmt_s(t_tder['median'])} "
                           f"(basis rows x control points vs evaluate: {check:.1e})"))

    # ------------------------------------------------------------- report
    print()
    print(f"Set-up (one-off), median of 5 fresh objects:")
    print(f"  tsplines: construct TSpline {fmt_s(setup['tsplines_construct']['median'])}, "
          f"extraction (knot inference + extraction matrix) "
          f"{fmt_s(setup['tsplines_extraction']['median'])}, per-cell coefficients "
          f"{fmt_s(setup['tsplines_cell_coefficients']['median'])}; first evaluate() of "
          f"{n} points on a fresh surface, all included: "
          f"{fmt_s(setup['tsplines_first_evaluate_total']['median'])}")
    print(f"  splinepy: construct {fmt_s(setup['splinepy_construct']['median'])}; "
          f"scipy: construct {fmt_s(setup['scipy_construct']['median'])}")
    print()
    print(f"{n} points, median (min) of {reps} interleaved repeats; splinepy and scipy "
          "single-threaded:")
    print()
    print("| operation | tsplines | splinepy (1 thread) | scipy | tsplines / splinepy "
          "| tsplines / scipy |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, a, b, c in rows:
        print(f"| {name} | {fmt_s(a['median'])} ({fmt_s(a['min'])}) "
              f"| {fmt_s(b['median'])} ({fmt_s(b['min'])}) | {fmt_s(c['median'])} "
              f"({fmt_s(c['min'])}) | {a['median'] / b['median']:.2f} "
              f"| {a['median'] / c['median']:.2f} |")
    print(f"\nRatios of the best (min) times for evaluate: tsplines / splinepy "
          f"{t_eval['tsplines']['min'] / t_eval['splinepy']['min']:.2f}, tsplines / scipy "
          f"{t_eval['tsplines']['min'] / t_eval['scipy']['min']:.2f}")
    key = f"splinepy_nthreads={ncpu}"
    print(f"For information: splinepy evaluate with nthreads={ncpu}: "
          f"{fmt_s(t_eval[key]['median'])}")
    print(f"Throughput: tsplines {n / t_eval['tsplines']['median'] / 1e6:.2f} M points/s, "
          f"splinepy {n / t_eval['splinepy']['median'] / 1e6:.2f}, "
          f"scipy {n / t_eval['scipy']['median'] / 1e6:.2f}")
    print("\nAgreement of evaluate (max |difference| / max(1, max |value|)): "
          + ", ".join(f"{k} {v:.1e}" for k, v in agree.items()))
    if not args.no_extras:
        print("Agreement of derivatives (same measure): "
              + ", ".join(f"{k} {v:.1e}" for k, v in agree_d.items()))
        print("Agreement of basis matrices (max |difference|): "
              + ", ".join(f"{k} {v:.1e}" for k, v in agree_b.items()))
        for line in extra_rows:
            print(line)
    target = t_eval["tsplines"]["median"] / t_eval["splinepy"]["median"]
    print(f"\nTarget tsplines <= 1.5 x splinepy for evaluate: "
          f"{'met' if target <= 1.5 else 'NOT met'} (ratio {target:.2f})")
    print_json("evaluate")
    print(f"\n(bench_evaluate finished in {time.perf_counter() - t_start:.1f} s)")
    if max(agree.values()) > 1e-12:
        raise SystemExit("the three libraries disagree: see the agreement line")


def _with_extraction(surface):
    surface._extraction  # noqa: B018 - build it outside the timing
    return surface


if __name__ == "__main__":
    main()
