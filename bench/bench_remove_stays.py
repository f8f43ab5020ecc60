"""What the last resort of ``remove`` (the anchor with the other anchors of its line
piece, docs/removal.md "Removal that cascades") costs on points that genuinely stay.

The points: every other anchor of the refined surfaces of the round-trip cases
(``bench_round_trip.random_case``, odd seeds: random T-splines) that ``remove`` does not
take. Each is timed with and without the last resort (it is switched off by replacing
``removal._remove_line_piece``), interleaved, best of ``-r`` runs each, in one process:

    PYTHONPATH=src .venv/bin/python bench/bench_remove_stays.py
"""

from __future__ import annotations

import argparse
import timeit

import tsplines
from tsplines import removal

from bench_round_trip import random_case


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=30, help="seeds 1, 3, .. below this")
    ap.add_argument("-r", type=int, default=3, help="runs per point (best taken)")
    args = ap.parse_args(argv)
    with_lr = removal._remove_line_piece
    without = lambda *a, **k: None  # noqa: E731
    points = []
    for seed in range(1, args.seeds, 2):
        case = random_case(seed)
        if case is None:
            continue
        surf = case[2].surface
        for a in surf.anchors[::2]:
            try:
                if not removal.remove(surf, a).removable:
                    points.append((surf, a))
            except tsplines.RemovalError:
                pass  # a corner anchor
    grouped = [bool(removal.line_piece_groups(s.tmesh, a.index)) for s, a in points]
    # interleaved per point (without, with, without, ...), so that a change of the
    # machine's load between the two does not bias the ratio
    times = {"without": [], "with": []}
    try:
        for surf, a in points:
            best = {"without": float("inf"), "with": float("inf")}
            for _ in range(args.r):
                for name, fn in (("without", without), ("with", with_lr)):
                    removal._remove_line_piece = fn
                    t = timeit.timeit(lambda: removal.remove(surf, a), number=1)
                    best[name] = min(best[name], t)
            for name in times:
                times[name].append(best[name])
    finally:
        removal._remove_line_piece = with_lr
    total = {k: sum(v) for k, v in times.items()}
    in_groups = {k: sum(t for t, g in zip(v, grouped) if g) for k, v in times.items()}
    n, m = len(points), sum(grouped)
    print(f"{n} points that stay (seeds 1..{args.seeds - 1} odd), {m} with a line-piece group")
    print(f"remove without the last resort: {total['without'] / n * 1e3:.1f} ms per point")
    print(f"remove with it:                 {total['with'] / n * 1e3:.1f} ms per point "
          f"({total['with'] / total['without'] - 1:+.0%})")
    if m:
        print(f"  on the {m} with a group: {in_groups['without'] / m * 1e3:.1f} -> "
              f"{in_groups['with'] / m * 1e3:.1f} ms "
              f"({in_groups['with'] / in_groups['without'] - 1:+.0%})")


if __name__ == "__main__":
    main()
