"""Insert, then remove: of N random insertions, how many does the plain ``remove`` of the
inserted point (``refined.anchor_at(s, t)``) and ``remove_many(inserted + added)`` take
back to the original (issue 11).

The cases are the ones of ``tests/test_cascade.py`` (``random_case``): random B-splines
and T-splines (some rational), one insertion on an existing line at a random value.
Run against another tree for a before/after, e.g.

    PYTHONPATH=src .venv/bin/python bench/bench_round_trip.py -n 100
    PYTHONPATH=/path/to/old/src .venv/bin/python bench/bench_round_trip.py -n 100

The third count is the undo with the insertion's own record of its edges
(``Insertion.added_edges``), which the surface alone does not determine.
``--seeds`` lists the seeds of every outcome other than ``==``.

Outcomes: ``==`` (original T-mesh and control points, 1e-12 of the model's size),
``extra edges`` (the same blending functions and points, the mesh keeps edges that the
insertion's refinement added without a point; for the plain ``remove`` marked "same
refined mesh" when that mesh, with the original points, inserts to exactly the refined
mesh again: then the refined surface cannot tell it from the original, docs/removal.md
"Which T-mesh comes back"), ``other`` (removable, another surface
representation), ``not removable`` (with the first words of the reason).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from tsplines.refinement import insert
from tsplines.removal import remove, remove_many
from tsplines.surface import TSpline
from tsplines.testing import random_insertion_case


def random_case(seed):
    return random_insertion_case(seed)


def _functions(surface):
    S, T = surface.tmesh.s_knots, surface.tmesh.t_knots
    si, ti = surface.tmesh.anchor_knot_indices
    return {(tuple(S[q] for q in s), tuple(T[q] for q in t)): k
            for k, (s, t) in enumerate(zip(si.tolist(), ti.tolist()))}


def _inserts_back(got, surf, pt, ins) -> bool:
    other = TSpline(got.tmesh, surf.control_points, surf.weights if surf.is_rational else None)
    return insert(other, *pt).surface.tmesh == ins.surface.tmesh


def outcome(res, surf) -> str:
    if not res.removable:
        return "not removable: " + res.reason.split(":")[0]
    got = res.surface
    cp = surf.control_points
    size = float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))
    fa, fb = _functions(got), _functions(surf)
    if fa.keys() != fb.keys():
        return "other"
    ia = np.array(list(fa.values()))
    ib = np.array([fb[k] for k in fa])
    if np.abs(got.control_points[ia] - surf.control_points[ib]).max() > 1e-12 * size:
        return "other"
    return "==" if got.tmesh == surf.tmesh else "extra edges"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", type=int, default=100, help="number of successful insertions")
    ap.add_argument("--seeds", action="store_true",
                    help="list the seeds of every outcome other than '=='")
    args = ap.parse_args(argv)
    plain, many, alone, undo = Counter(), Counter(), Counter(), Counter()
    odd: dict[tuple, list[int]] = {}
    t0, seed, done = time.perf_counter(), 0, 0
    while done < args.n:
        case = random_case(seed)
        seed += 1
        if case is None:
            continue
        done += 1
        surf, pt, ins = case
        res = remove(ins.surface, ins.surface.anchor_at(*pt))
        o = outcome(res, surf)
        if o == "extra edges":
            # does the mesh remove gives back insert to the same refined mesh? Then no
            # rule on the refined surface alone can return the original instead
            o += " (same refined mesh)" if _inserts_back(res.surface, surf, pt, ins) else \
                " (another refined mesh)"
        plain[o] += 1
        alone[(not ins.added_by_refinement, o)] += 1
        many_res = remove_many(ins.surface, ins.inserted + ins.added)
        m = outcome(many_res, surf)
        if m == "extra edges":
            m += " (same refined mesh)" if _inserts_back(many_res.surface, surf, pt, ins) \
                else " (another refined mesh)"
        many[m] += 1
        if o != "==":
            odd.setdefault(("remove", not ins.added_by_refinement, o), []).append(seed - 1)
        if m != "==":
            odd.setdefault(("remove_many", m), []).append(seed - 1)
        if hasattr(ins, "added_edges"):  # not in older trees
            u = outcome(remove_many(ins.surface, ins.inserted + ins.added,
                                    edges=ins.added_edges), surf)
            undo[u] += 1
            if u != "==":
                odd.setdefault(("remove_many edges=", u), []).append(seed - 1)
    print(f"{args.n} random insertions (seeds 0..{seed - 1}), {time.perf_counter() - t0:.1f} s")
    print("remove(refined, refined.anchor_at(s, t)):")
    for k, v in plain.most_common():
        print(f"  {v:4d}  {k}")
    print("  by kind (insertion without refinement-added points?, outcome):")
    for k, v in sorted(alone.items()):
        print(f"  {v:4d}  {k}")
    print("remove_many(refined, inserted + added):")
    for k, v in many.most_common():
        print(f"  {v:4d}  {k}")
    print("remove_many(refined, inserted + added, edges=added_edges):")
    for k, v in undo.most_common():
        print(f"  {v:4d}  {k}")
    if args.seeds:
        for k, v in sorted(odd.items(), key=str):
            print(k, v)


if __name__ == "__main__":
    main()
