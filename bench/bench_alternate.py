"""Exact ``simplify`` of one case by a git revision and by the working tree, alternating,
each call in a fresh process: CPU seconds per run, medians, min and max, and whether the
results agree (``bench_slow_cases.digest``: removed anchors and control points).

On a shared machine one call per version (``bench_compare.py REV --simplify``) moves by
tens of percent; alternating fresh processes puts both versions under the same load.

Cases: the names of ``bench_slow_cases.py`` (``t_junctions``, ``tees``, ``peaks 30x30``,
``grid19+400``) and ``scale N`` (``bench_scale.py``'s refined B-spline of about N anchors).

Run: ``.venv/bin/python bench/bench_alternate.py f9ad495 t_junctions --runs 5``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))


def _child(case: str, seed: int) -> None:
    import tsplines
    from bench_slow_cases import cases, run_case
    if case.startswith("scale "):
        from bench_scale import build
        surface = build(int(case.split()[1]), seed)[1]
    else:
        make = dict(cases(False, (30, 100)))[case]
        surface = make(tsplines, seed)
    r = run_case(tsplines, surface, None)
    del r["rounds"]
    print(json.dumps({**r, "library": tsplines.__file__}))


def _run(src: Path, case: str, seed: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, __file__, "--child", case, str(seed)],
                         env=env, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:  # one call: --child CASE SEED
        return _child(argv[1], int(argv[2]))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rev", help="git revision to compare the working tree against")
    ap.add_argument("case")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seed", type=int, default=20240611)
    args = ap.parse_args(argv)
    from _util import print_machine
    print_machine("alternate")
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                            check=True, capture_output=True, text=True).stdout.strip()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_alternate_") as tmp:
        data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", args.rev,
                               "src/tsplines"], check=True, capture_output=True).stdout
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(tmp, filter="data")
        srcs = {f"base {commit}": Path(tmp) / "src", "new": ROOT / "src"}
        runs: dict[str, list[dict]] = {k: [] for k in srcs}
        for k in range(args.runs):
            for name, src in srcs.items():
                r = _run(src, args.case, args.seed)
                runs[name].append(r)
                print(f"# run {k + 1}, {name}: cpu {r['cpu_s']:.3f} s, wall {r['wall_s']:.3f} s, "
                      f"removed {r['removed']}, digest {r['digest']}", flush=True)
    print(f"\n{args.case} ({runs['new'][0]['anchors']} anchors), {args.runs} alternating runs "
          "per version, CPU seconds:\n")
    print("| version | runs | median | min | max | digest |")
    print("|---|---|---:|---:|---:|---|")
    med = {}
    for name, rs in runs.items():
        cpu = [r["cpu_s"] for r in rs]
        med[name] = statistics.median(cpu)
        digests = sorted({r["digest"] for r in rs})
        print(f"| {name} | {', '.join(f'{c:.3f}' for c in cpu)} | {med[name]:.3f} | "
              f"{min(cpu):.3f} | {max(cpu):.3f} | {', '.join(digests)} |")
    base, new = med[f"base {commit}"], med["new"]
    same = {r["digest"] for rs in runs.values() for r in rs}
    print(f"\nbase / new (medians): {base / new:.2f}; results "
          + ("agree" if len(same) == 1 else "DIFFER"))
    print(f"# load average at end {[round(x, 2) for x in os.getloadavg()]}")
    print(f"(bench_alternate finished in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
