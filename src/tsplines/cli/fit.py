"""``tsplines fit INPUT --tol TOL -o OUT``: an adaptive T-spline fit within a tolerance."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from ._common import (JSON_OUT, CliError, Staging, check_output, common_output_options,
                      emit_json, fmt_float, json_option, load, write_surface)


def _grid(path: str):
    """``x``, ``y``, ``z`` from a ``.npz`` file (arrays of those names)."""
    import numpy as np
    try:
        with np.load(path) as data:
            missing = [k for k in ("x", "y", "z") if k not in data.files]
            if missing:
                raise CliError(f"{path}: a height grid needs arrays x, y and z; missing "
                               f"{', '.join(missing)} (has {', '.join(data.files) or 'none'})")
            return data["x"], data["y"], data["z"]
    except (OSError, ValueError) as exc:
        raise CliError(f"{path}: cannot read a .npz height grid ({exc})") from None


class _Bar:
    """A rich status line on stderr fed by :class:`tsplines.fitting.FitRound` reports."""

    def __init__(self):
        from rich.console import Console
        self._console = Console(file=sys.stderr, force_terminal=True)

    def __call__(self, r) -> None:
        self._console.print(f"round {r.round}: {r.control_points} control points, "
                            f"{r.bad_cells} cells above tol, bound {r.bound:.3g} "
                            f"({r.seconds:.2f} s)", highlight=False)


@click.command(help="""Fit a T-spline within a tolerance (adaptive, top-down).

INPUT is a height grid (.npz with arrays x, y of increasing coordinates and z of shape
(len(x), len(y))) or a polynomial T-spline (.json). The reference is the interpolating
bicubic B-spline of the grid (x = s, y = t exactly), or the surface itself. The fit
starts from one Bezier patch and bisects the faces where the error exceeds TOL; its
knots are among the reference's. The guaranteed deviation bound (full 3D distance at
equal parameters) and the densely measured maximum are printed.

\b
Examples:
  tsplines fit heights.npz --tol 1e-3 -o fitted.json
  tsplines fit surface.json --tol 0.01 -o fitted.json --json
""")
@click.argument("file", type=click.Path())
@click.option("--tol", type=float, required=True, metavar="TOL",
              help="Allowed deviation (model units), > 0.")
@click.option("-o", "--output", type=click.Path(), required=True, help="Output file (.json).")
@click.option("-q", "--quiet", is_flag=True, help="No per-round lines.")
@click.option("--progress/--no-progress", "show_progress", default=None,
              help="Force the per-round lines on or off (default: on when stderr is a terminal).")
@common_output_options
@json_option
def command(file, tol, output, quiet, show_progress, in_place, force, as_json):
    from ..fitting import fit
    if in_place:
        raise click.UsageError("fit writes a new file: use -o/--output")
    check_output(output, extensions=JSON_OUT, inputs=[file], force=force)
    ext = Path(file).suffix.lower()
    if ext == ".npz":
        import os
        if not os.path.exists(file):
            raise CliError(f"{file}: no such file")
        data, options = _grid(file), {}
    else:
        doc = load(file)
        data, options = (doc.surface,), doc.write_options()
    show = (not quiet) and (show_progress if show_progress is not None else _isatty(sys.stderr))
    bar = None
    if show:
        try:
            bar = _Bar()
        except ImportError:
            bar = None
    t0 = time.perf_counter()
    result = fit(*data, tol=tol, progress=bar)
    seconds = time.perf_counter() - t0
    with Staging() as staging:
        write_surface(staging, result.surface, output, **options)
    ref = result.reference
    if as_json:
        emit_json({"file": file, "output": output, "tol": tol,
                   "control_points_reference": len(ref),
                   "control_points": len(result.surface), "bound": result.bound,
                   "max_deviation": result.max_deviation, "within_tol": result.within_tol,
                   "seconds": seconds, "rounds": [r._asdict() for r in result.rounds]})
        return 0
    click.echo(f"{len(ref)} -> {len(result.surface)} control points in {len(result.rounds)} "
               f"rounds ({seconds:.2f} s)")
    click.echo(f"deviation bound {fmt_float(result.bound)}, measured maximum deviation "
               f"{fmt_float(result.max_deviation)} (tol {fmt_float(tol)})")
    click.echo(f"wrote {output}")
    return 0 if result.within_tol else 1


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
