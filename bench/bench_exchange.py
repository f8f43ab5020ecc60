"""Numbers quoted in docs/exports.md for the exchange formats (.3dm, splinepy, .tsm).

    .venv/bin/python bench/bench_exchange.py            # ~40 s on an idle machine
    .venv/bin/python bench/bench_exchange.py --quick    # smoke test

* non_as through .3dm: the Bézier weight range, and the largest deviation from
  ``evaluate`` of rhino3dm's patches written polynomial (the old writer) and as written now;
* the chance that a random double in [0, 1) is snapped by ``snap_knot`` (scale 1);
* .tsm round trips of random T-splines: how many come back with ``tmesh ==``, how many
  are at least the same T-spline (``same_tspline``) and how many the writer refuses.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

import tsplines  # noqa: E402
from tsplines.bezier import bezier_extraction  # noqa: E402
from tsplines.knots import snap_knot  # noqa: E402
from tsplines.testing import random_tspline, same_tspline, sample_params  # noqa: E402


def non_as_3dm(tmp: str) -> None:
    import rhino3dm
    from tsplines.export import write_3dm
    from tsplines.export.rhino import nurbs_surface
    s = tsplines.io.example("non_as")
    ext = bezier_extraction(s)
    q = ext.bezier_points(s)
    print(f"non_as: Bézier weights {q[:, :, -1].min():.4f} .. {q[:, :, -1].max():.4f}, "
          f"domain {[str(x) for x in s.tmesh.domain[0]]} x {[str(x) for x in s.tmesh.domain[1]]}")
    params = sample_params(s, 2000, seed=0)
    want = s.evaluate(params)
    path = os.path.join(tmp, "n.3dm")
    write_3dm(s, path)
    now = list(rhino3dm.File3dm.Read(path).Objects)
    worst_now = worst_old = 0.0
    for obj, e in zip(now, ext.elements):
        inside = ((params[:, 0] >= float(e.s[0])) & (params[:, 0] <= float(e.s[1]))
                  & (params[:, 1] >= float(e.t[0])) & (params[:, 1] <= float(e.t[1])))
        pts = q[e.index].reshape(4, 4, 4).transpose(1, 0, 2)
        ku = [float(e.s[0])] * 4 + [float(e.s[1])] * 4
        kv = [float(e.t[0])] * 4 + [float(e.t[1])] * 4
        old = nurbs_surface(ku, kv, pts, rational=False)  # what write_3dm wrote before
        for k in np.flatnonzero(inside):
            p = obj.Geometry.PointAt(*params[k])
            worst_now = max(worst_now, float(np.abs([p.X - want[k, 0], p.Y - want[k, 1],
                                                     p.Z - want[k, 2]]).max()))
            p = old.PointAt(*params[k])
            worst_old = max(worst_old, float(np.abs([p.X - want[k, 0], p.Y - want[k, 1],
                                                     p.Z - want[k, 2]]).max()))
    print(f"non_as via rhino3dm, largest deviation from evaluate at {len(params)} points: "
          f"polynomial patches {worst_old:.2e}, as written now {worst_now:.2e}")


def snap_rate(n: int) -> None:
    rng = np.random.default_rng(1)
    xs = rng.random(n)
    snapped = sum(1 for x in xs if snap_knot(float(x), scale=1.0).denominator <= 10**4)
    print(f"snap_knot: {snapped} of {n} random doubles in [0, 1) snapped "
          f"(rate {snapped / n:.1e})")


def tsm_round_trips(n: int, tmp: str) -> None:
    for mult in (False, True):
        exact = same = refused = 0
        for seed in range(n):
            s = random_tspline(8, 9, seed=seed, removals=14, rational=seed % 2 == 1,
                               multiplicities=(1, 1, 2, 3) if mult else (1,))
            path = os.path.join(tmp, "r.tsm")
            try:
                tsplines.write(s, path)
            except tsplines.WriteError:
                refused += 1
                continue
            b = tsplines.read(path)
            exact += b.tmesh == s.tmesh and np.array_equal(b.control_points, s.control_points)
            same += same_tspline(b, s)
        print(f".tsm round trips of {n} random T-splines 8 x 9"
              f"{' with repeated knots' if mult else ''}: {exact} tmesh ==, {same} same_tspline, "
              f"{refused} refused by the writer")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        non_as_3dm(tmp)
        snap_rate(2000 if args.quick else 200_000)
        tsm_round_trips(5 if args.quick else 200, tmp)


if __name__ == "__main__":
    main()
