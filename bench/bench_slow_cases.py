"""Slow cases of exact ``simplify`` (issue 13): inputs of 10^2-10^4 anchors on which the
default strategy once took far longer per anchor than the scale benchmark.

Cases (each built reproducibly from ``--seed``):

* ``t_junctions``: the bundled example (113 anchors; nothing is exactly removable);
* ``grid19+400``: a bicubic B-spline on a 19 x 19 grid of uniform knot lines (seeded
  normal random 3D points), then 400 random local insertions (``bench_recovery.refine``),
  about 4200 anchors;
* ``peaks NxN``: the interpolating bicubic B-spline of MATLAB's ``peaks`` on an N x N grid
  (``tsplines.interpolate_grid``; generic heights: nothing is exactly removable), N = 30
  and 100 (``--peaks``);
* ``tees``: many T-junctions and non-removable points: a 12 x 12 B-spline with random
  points and 150 local insertions whose new control points are then randomised (so the
  inserted points are not removable either).

Each case runs ``simplify(surface)`` (exact, strategy ``"worklist"``) once with a wall-time
limit (``--limit``, default 120 s) and reports CPU and wall time, checks, removed points,
time per anchor, and a digest of the result (removed anchors and control points), so that
two revisions can be compared (``bench_compare.py REV --simplify`` runs these cases and the
scale benchmark's meshes against a base revision in one process).

Run: ``.venv/bin/python bench/bench_slow_cases.py`` (``--quick``: the small cases only;
``--only NAME ...``: those cases; ``--screen``: also count the local projections and how
many the window screen rejected, docs/theory.md section 13.10).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from importlib.resources import files
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import add_common_options, begin, emit, fmt_s, print_json  # noqa: E402


def peaks(x, y):
    return (3 * (1 - x) ** 2 * np.exp(-x ** 2 - (y + 1) ** 2)
            - 10 * (x / 5 - x ** 3 - y ** 5) * np.exp(-x ** 2 - y ** 2)
            - np.exp(-(x + 1) ** 2 - y ** 2) / 3)


def _refine(lib, rng, surface, k: int):
    """``k`` random local insertions with the package ``lib`` (either version)."""
    from bench_recovery import refine

    return refine(rng, surface, k, lib=lib)[0]


def _bspline(lib, n: int, rng):
    knots = [0, 0, 0] + list(range(n)) + [n - 1] * 3
    return lib.TSpline.from_bspline(knots, knots, rng.normal(size=(n + 2, n + 2, 3)))


def case_t_junctions(lib, seed):
    return lib.read(str(files(lib.__name__) / "examples" / "t_junctions.json"))


def case_grid(lib, seed, lines=19, insertions=400):
    rng = np.random.default_rng([seed, lines, insertions])
    return _refine(lib, rng, _bspline(lib, lines, rng), insertions)


def case_peaks(lib, seed, n=100):
    x = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(6 * x - 3, 6 * x - 3, indexing="ij")
    z = peaks(X, Y)
    return lib.interpolate_grid(x, x, (z - z.min()) / (z.max() - z.min()))


def case_tees(lib, seed):
    rng = np.random.default_rng([seed, 150])
    s = _refine(lib, rng, _bspline(lib, 12, rng), 150)
    cp = s.control_points + rng.normal(scale=1e-2, size=s.control_points.shape)
    return lib.TSpline(s.tmesh, cp)


def cases(quick: bool, peaks_sizes=(30, 100)):
    out = [("t_junctions", case_t_junctions), ("tees", case_tees)]
    out += [(f"peaks {n}x{n}", lambda lib, seed, n=n: case_peaks(lib, seed, n))
            for n in peaks_sizes if not quick or n <= 30]
    if not quick:
        out.append(("grid19+400", case_grid))
    return out


def digest(res) -> str:
    """A short hash of a result: the removed anchors and the final control points."""
    h = hashlib.sha1(repr(sorted((a.index, tuple(map(str, a.knots))) for a in res.removed))
                     .encode())
    h.update(np.ascontiguousarray(res.surface.control_points).tobytes())
    h.update(np.ascontiguousarray(res.surface.weights).tobytes())
    return h.hexdigest()[:10]


def run_case(lib, surface, limit: float | None) -> dict:
    """``simplify(surface)`` with a wall-time limit; a dict of figures."""
    class Stop(Exception):
        pass
    last = {}
    w0, c0 = time.perf_counter(), time.process_time()

    def progress(p):
        last.update(p._asdict())
        if limit is not None and time.perf_counter() - w0 > limit:
            raise Stop
    try:
        res = lib.simplify(surface, progress=progress)
    except Stop:
        res = None
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    out = {"anchors": len(surface), "wall_s": wall, "cpu_s": cpu, "finished": res is not None,
           "checked": last.get("checked"), "per_anchor_s": cpu / len(surface)}
    if res is not None:
        out.update(removed=len(res.removed), control_points=len(res.surface),
                   digest=digest(res),
                   rounds=[(r.name, r.checked, r.removed, round(r.seconds, 3))
                           for r in res.rounds])
    return out


class ScreenCount:
    """Counts the local projections of a run and what the window screen decided about
    them (``tsplines.projection``, docs/theory.md section 13.10): projections, those that
    reached a fit (the others have no unknown or more than the cap), rejected by a
    window, exact. Patches the library's functions while active."""

    def __init__(self, lib):
        from importlib import import_module
        self.projection = import_module(f"{lib.__name__}.projection")
        self.removal = import_module(f"{lib.__name__}.removal")
        self.calls = self.screened = self.rejected = self.exact = 0
        self._windows: list[bool] = []

    def __enter__(self):
        proj, rem = self.projection, self.removal
        self._saved = proj._window_rejects, proj.project_edit, rem.project_edit
        rejects, project = self._saved[0], self._saved[1]

        def counted_rejects(*a):
            got = rejects(*a)
            self._windows.append(got)
            return got

        def counted_project(*a, **k):
            start = len(self._windows)
            got = project(*a, **k)
            self.calls += 1
            self.screened += len(self._windows) > start  # it reached the fit
            self.rejected += any(self._windows[start:])
            self.exact += got is not None
            return got
        proj._window_rejects, proj.project_edit = counted_rejects, counted_project
        rem.project_edit = counted_project
        return self

    def __exit__(self, *exc):
        self.projection._window_rejects, self.projection.project_edit, \
            self.removal.project_edit = self._saved


def main(argv=None) -> None:
    import tsplines
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--limit", type=float, default=120.0)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--peaks", type=int, nargs="*", default=[30, 100])
    ap.add_argument("--only", nargs="*", default=None, help="only these cases (names as printed)")
    ap.add_argument("--screen", action="store_true",
                    help="also count the local projections and the window screen's rejections")
    add_common_options(ap)
    args = ap.parse_args(argv)
    t_start = begin("slow_cases", args)
    print("| case | anchors | cpu | wall | checks | removed | cpu per anchor | digest |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for name, make in cases(args.quick, tuple(args.peaks)):
        if args.only is not None and name not in args.only:
            continue
        surface = make(tsplines, args.seed)
        if args.screen:
            with ScreenCount(tsplines) as count:
                r = run_case(tsplines, surface, args.limit)
            r["screen"] = {"projections": count.calls, "fitted": count.screened,
                           "rejected": count.rejected, "exact": count.exact}
        else:
            r = run_case(tsplines, surface, args.limit)
        emit({"bench": "slow_cases", "record": "case", "case": name, **r})
        print(f"| {name} | {r['anchors']} | {fmt_s(r['cpu_s'])} | {fmt_s(r['wall_s'])}"
              + ("" if r["finished"] else " (cut off)")
              + f" | {r['checked']} | {r.get('removed', '-')} | {fmt_s(r['per_anchor_s'])} "
              f"| {r.get('digest', '-')} |", flush=True)
        if r.get("screen"):
            c = r["screen"]
            print(f"#   local projections: {c['projections']}, reaching a fit {c['fitted']}, "
                  f"rejected by the window screen {c['rejected']}, exact {c['exact']}")
        if r.get("rounds"):
            print("#   rounds (name, checks, removed, s): "
                  + ", ".join(f"{n} {c} {k} {t}" for n, c, k, t in r["rounds"]))
    print_json("slow_cases")
    print(f"\n(bench_slow_cases finished in {time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
