"""A short tour (what ``make demo`` runs): ``python -m tsplines.demo [EXAMPLE_OR_FILE]``.

Reads the bundled ``t_junctions.json`` (or another bundled example by name, or a file),
validates it, prints a summary of the T-mesh, evaluates points and normals on a parameter
grid, and checks the partition of unity. Then the main job: the bundled ``tensor_grid``
B-spline gets one inserted point that is removed again (the original comes back), an
original point is tested and stays (with the reason), and the B-spline refined by 12
seeded local insertions is simplified with the paper's sweep and with the default
strategy. Exit status 0 when every check passes.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from . import __version__
from .errors import TSplineError
from .io import example_names, example_path, read
from .io.json_format import JsonDocument, read_document
from .validity import DOWN, LEFT, RIGHT, UP

GRID = 41          # evaluation grid per direction
PARTITION_TOL = 1e-12
_MISSING = {LEFT: "left", RIGHT: "right", DOWN: "down", UP: "up"}


def _num(x: float, width: int, digits: int) -> str:
    """Fixed-point, with rounding noise such as -1e-17 shown as 0 rather than -0.000."""
    return f"{round(float(x), digits) + 0.0:{width}.{digits}f}"


def main(argv=None) -> int:
    """Run the demo; returns the exit status (0 when all checks pass)."""
    parser = argparse.ArgumentParser(prog="python -m tsplines.demo",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("source", nargs="?", default="t_junctions",
                        help=f"a bundled example ({', '.join(example_names())}) or a .json file")
    args = parser.parse_args(argv)
    try:
        path = example_path(args.source) if args.source.removesuffix(".json") in example_names() \
            else args.source
        if str(path).lower().endswith(".json"):
            doc = read_document(path)  # JSON keeps a name and a description
        else:
            doc = JsonDocument(read(path), None, None)
    except TSplineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    surface, mesh = doc.surface, doc.surface.tmesh

    print(f"tsplines {__version__} demo: {doc.name or args.source} ({path})")
    if doc.description:
        print(f"  {doc.description}")
    defects = mesh.validate()
    print(f"T-mesh: {'valid' if not defects else f'INVALID ({len(defects)} defects)'}; "
          f"index lines i = 0..{mesh.M}, j = 0..{mesh.N}; {len(mesh.horizontal)} horizontal "
          f"and {len(mesh.vertical)} vertical maximal segments")
    tj = mesh.t_junctions()
    counts = {name: sum(1 for _, bit in tj if bit == b) for b, name in _MISSING.items()}
    detail = f" (missing edge {', '.join(f'{k} {v}' for k, v in counts.items())})" if tj else ""
    print(f"anchors: {len(mesh.anchor_indices)} (one control point each); "
          f"T-junctions: {len(tj)}{detail}")
    if tj:
        print("  at index points " + " ".join(f"({i},{j})" for (i, j), _ in tj[:10])
              + (" ..." if len(tj) > 10 else ""))
    suitable = mesh.is_analysis_suitable()
    crossings = 0 if suitable else len(mesh.crossing_extensions())
    print(f"analysis-suitable: {'yes' if suitable else f'no ({crossings} crossing extensions)'}")
    (s0, s1), (t0, t1) = surface.domain
    print(f"domain: [{s0}, {s1}] x [{t0}, {t1}]; dimension: {surface.dim}; "
          f"rational: {'yes' if surface.is_rational else 'no'}")

    s = np.linspace(float(s0), float(s1), GRID)
    t = np.linspace(float(t0), float(t1), GRID)
    params = np.stack(np.meshgrid(s, t, indexing="ij"), axis=-1).reshape(-1, 2)
    points = surface.evaluate(params)
    print(f"evaluated on a {GRID} x {GRID} parameter grid ({len(params)} points); a few:")
    picks = [0, (GRID // 4) * GRID + GRID // 4, (GRID // 2) * GRID + GRID // 2,
             (3 * GRID // 4) * GRID + GRID // 3, len(params) - 1]
    show_normals = surface.dim == 3
    labels = ["x", "y", "z"] if surface.dim <= 3 else ["x0", "x1", "x2"]
    header = "      s      t |" + "".join(f"{c:>10}" for c in labels[:surface.dim])
    if show_normals:
        header += " |" + "".join(f"{c:>8}" for c in ("n_x", "n_y", "n_z"))
    print(header)
    normals = surface.normals(params[picks]) if show_normals else None
    for row, k in enumerate(picks):
        line = f"  {params[k, 0]:5.3f}  {params[k, 1]:5.3f} |" + "".join(
            _num(x, 10, 5) for x in points[k][:3])
        if show_normals:
            line += " |" + "".join(_num(x, 8, 4) for x in normals[row])
        print(line)

    # raw blending functions (the rational basis would sum to 1 by construction)
    deviation = float(np.abs(surface.basis_matrix(params, rational=False).sum(axis=1) - 1.0).max())
    partition_ok = deviation <= PARTITION_TOL
    print(f"partition of unity: max |sum_k B_k - 1| = {deviation:.1e} on the grid "
          f"({'holds' if partition_ok else 'FAILS'} at tolerance {PARTITION_TOL:.0e})")
    lo, hi = points.min(axis=0), points.max(axis=0)
    names = "xyz" if surface.dim <= 3 else [f"x{k}" for k in range(surface.dim)]
    print("bounding box of the grid points: " + ", ".join(
        f"{names[c]} [{_num(lo[c], 0, 4)}, {_num(hi[c], 0, 4)}]" for c in range(surface.dim)))
    # a non-AS mesh may lose the partition of unity legitimately; an AS one must not
    ok = not defects and (partition_ok or not suitable)
    ok = _removal_job() and ok
    print("all checks passed" if ok else "some checks FAILED")
    return 0 if ok else 1


def _removal_job(*, insertions: int = 12, seed: int = 3) -> bool:
    """The main job: insert a point into the bundled B-spline and remove it again (the
    original comes back); try an original point (it stays, with the reason); then refine
    by local insertions and take the inserted points out by simplification (the paper's
    sweep and our default)."""
    from fractions import Fraction

    from .refinement import insert
    from .removal import remove
    from .simplification import simplify
    from .io import example
    from .testing import model_size, resolution

    original = example("tensor_grid")
    scale = model_size(original)
    print(f"\nremoval: tensor_grid ({len(original)} points)")
    point = (Fraction(3, 8), Fraction(1, 3))
    ins = insert(original, *point)
    back = remove(ins.surface, ins.surface.anchor_at(*point))
    same = back.removable and back.surface.tmesh == original.tmesh and np.allclose(
        back.surface.control_points, original.control_points, rtol=0, atol=1e-12 * scale)
    print(f"  insert (s, t) = (3/8, 1/3): {len(original)} -> {len(ins.surface)} points (the "
          f"point {ins.inserted[0].index}, the end of its stem "
          f"{', '.join(str(a.index) for a in ins.added)})")
    print(f"  remove it again: {'removable' if back.removable else 'NOT removable'}"
          + (f" ({back.topology}, removed {', '.join(str(a.index) for a in back.removed)}): "
             f"{'the original mesh and control points' if same else 'NOT the original'}"
             if back.removable else f" -- {back.reason}"))
    kept = original.anchor(original.position((5, 5)))  # at the double knot s = 1/2
    stay = remove(original, kept)
    print(f"  remove the original point {kept.index} at (1/2, 1/3): "
          + ("removable (unexpected)" if stay.removable else f"it stays -- {stay.reason}"))
    rng = np.random.default_rng(seed)
    current, tries, done = original, 0, 0
    while insertions and tries < 50 * insertions:
        tries += 1
        S = sorted(set(current.tmesh.s_knots))
        T = sorted(set(current.tmesh.t_knots))
        if rng.random() < 0.5:
            point = (S[int(rng.integers(1, len(S) - 1))], Fraction(int(rng.integers(1, 128)), 128))
        else:
            point = (Fraction(int(rng.integers(1, 128)), 128), T[int(rng.integers(1, len(T) - 1))])
        try:
            result = insert(current, *point)
        except TSplineError:
            continue
        current, insertions, done = result.surface, insertions - 1, done + 1
    print(f"  refined by {done} seeded local insertions: {len(original)} -> {len(current)} points")
    ok = same and not stay.removable
    for strategy in ("sweep", "worklist"):
        res = simplify(current, strategy=strategy)
        back = res.surface.tmesh == original.tmesh and np.allclose(
            res.surface.control_points, original.control_points, rtol=0, atol=1e-12)
        rounds = ", ".join(f"{r.removed}" for r in res.rounds)
        fate = ("the original mesh and control points exactly" if back else
                f"{len(res.surface)} points where the original had {len(original)}")
        print(f"  simplify ({strategy:8s}): {len(current)} -> {len(res.surface)} points in "
              f"{sum(r.seconds for r in res.rounds):.1f} s (removed per round: {rounds}); "
              f"max deviation {res.max_deviation:.1e}: {fate}")
        ok = ok and res.max_deviation <= 1e-12 * scale + resolution(original.control_points)
    return ok


if __name__ == "__main__":
    sys.exit(main())
