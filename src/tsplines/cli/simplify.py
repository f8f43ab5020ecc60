"""``tsplines simplify FILE -o OUT``: remove as many control points as possible."""

from __future__ import annotations

import sys
import time

import click

from ._common import TOLERANCE
from ._common import (JSON_OUT, PICTURES, Staging, anchor_json, check_output,
                      common_output_options, emit_json, fmt_float, json_option, load,
                      resolve_output, write_surface, writing)


class ProgressBar:
    """A rich progress bar on stderr fed by :class:`tsplines.Progress` reports.

    The total is not known in advance: it is estimated as checks done plus checks queued.
    """

    def __init__(self, n_points: int, force_terminal: bool):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
        self._console = Console(file=sys.stderr, force_terminal=force_terminal or None)
        self._progress = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(bar_width=24),
            TextColumn("{task.completed:.0f} checked, {task.fields[removed]} removed, "
                       "{task.fields[queued]} queued, {task.fields[points]} points"),
            TimeElapsedColumn(), console=self._console, transient=False,
            refresh_per_second=8)
        self._task = self._progress.add_task("simplify", total=max(n_points, 1), removed=0,
                                             queued=n_points, points=n_points)

    def __enter__(self):
        self._progress.start()
        return self

    def __exit__(self, *exc):
        self._progress.stop()
        return False

    def __call__(self, p) -> None:
        self._progress.update(self._task, description=p.round, completed=p.checked,
                              total=max(p.checked + p.queued, 1), removed=p.removed,
                              queued=p.queued, points=p.control_points)


class _NoBar:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _map_added(added, final):
    """Anchors added on the way that are still in ``final``, as ``final`` index pairs."""
    out = []
    for a in added:
        hits = [b.index for b in final.anchors if b.knots == a.knots]
        if len(hits) == 1:
            out.append(hits[0])
    return out


@click.command(help="""Remove as many control points as possible while keeping the surface.

Two strategies: 'worklist' (default) checks every control point once, re-checks the
neighbours of every removal and then tries groups of points along edge lines (it
removes what knot insertion added); 'sweep' is the paper's repeated sweep over all
points. Without --tol every removal is exact up to round-off. With --tol the exact run
comes first, then the fewest points within TOL (model units) of the top-down fit
(polynomial surfaces) or of further approximate removals; the guaranteed deviation
bound of the result from the input is at most TOL.

A progress bar is shown on stderr when it is a terminal (not with --quiet; force it
with --progress). At the end a table lists every round. --plot writes a before/after
picture of the pre-images (.png, .svg or .pdf) with the removed points marked.

\b
Examples:
  tsplines simplify refined.json -o simple.json
  tsplines simplify refined.json --tol 1e-4 --strategy sweep -o simple.json --plot ba.png
""")
@click.argument("file", type=click.Path())
@click.option("--tol", type=TOLERANCE, default=None, metavar="TOL",
              help="Allowed deviation from the input, guaranteed (default: exact).")
@click.option("--strategy", type=click.Choice(["worklist", "sweep"]), default="worklist",
              show_default=True)
@click.option("-o", "--output", type=click.Path(), help="Output file (.json).")
@click.option("--keep-as", "keep_as", is_flag=True,
              help="Coarsening for analysis: take only removals that keep an analysis-suitable "
                   "mesh analysis-suitable (error for a non-AS input).")
@click.option("--plot", "plot_path", type=click.Path(), metavar="PICTURE",
              help="Also write a before/after pre-image picture (.png, .svg, .pdf).")
@click.option("--plot-space", type=click.Choice(["index", "parameter"]), default="index",
              show_default=True, help="Space of the before/after picture.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no round table.")
@click.option("--progress/--no-progress", "show_progress", default=None,
              help="Force the progress bar on or off (default: on when stderr is a terminal).")
@common_output_options
@json_option
def command(file, tol, strategy, output, keep_as, plot_path, plot_space, quiet,
            show_progress, in_place, force, as_json):
    from ..simplification import simplify
    output = resolve_output(output, in_place, file)
    check_output(output, extensions=JSON_OUT, inputs=[file], force=force, in_place=in_place)
    if plot_path is not None:
        check_output(plot_path, extensions=PICTURES, inputs=[file], force=force,
                     what="picture")
        if _same(plot_path, output):
            raise click.UsageError("the picture and the output must be different files")
    doc = load(file)
    surface = doc.surface
    if quiet:
        show = False
    elif show_progress is not None:
        show = show_progress
    else:
        show = _isatty(sys.stderr)
    bar = _NoBar()
    if show:
        try:
            bar = ProgressBar(len(surface), force_terminal=True)
        except ImportError:  # rich missing: no bar
            bar = _NoBar()
    t0 = time.perf_counter()
    with bar:
        result = simplify(surface, tol=tol, strategy=strategy,
                          progress=None if isinstance(bar, _NoBar) else bar,
                          keep_analysis_suitable=keep_as)
    seconds = time.perf_counter() - t0
    final = result.surface
    with Staging() as staging:
        write_surface(staging, final, output, **doc.write_options())
        if plot_path is not None:
            from ..plotting import plot_before_after
            tmp = staging.path(plot_path)
            space = plot_space
            added = _map_added(result.added, final) if space == "index" else result.added
            with writing(plot_path, tmp):
                plot_before_after(surface, final, removed=result.removed, added=added,
                                  path=tmp, space=space)
    if as_json:
        emit_json({
            "file": file, "output": output, "plot": plot_path, "strategy": result.strategy,
            "path": result.path,
            "tol": tol, "keep_analysis_suitable": keep_as,
            "analysis_suitable": final.tmesh.is_analysis_suitable(),
            "control_points_before": len(surface), "control_points_after": len(final),
            "removed": [anchor_json(a) for a in result.removed],
            "added": [anchor_json(a) for a in result.added],
            "deviation_bound": result.deviation_bound, "max_deviation": result.max_deviation,
            "seconds": seconds,
            "rounds": [{"name": r.name, "checked": r.checked, "removed": r.removed,
                        "added": r.added, "seconds": r.seconds} for r in result.rounds],
        })
        return 0
    if not quiet:
        _round_table(result.rounds)
    click.echo(f"{len(surface)} -> {len(final)} control points: removed {len(result.removed)}, "
               f"added {len(result.added)} ({result.strategy}, {result.path}, {seconds:.2f} s)")
    click.echo(f"deviation bound {fmt_float(result.deviation_bound)}, measured maximum "
               f"deviation {fmt_float(result.max_deviation)}")
    click.echo(f"wrote {output}" + (f" and {plot_path}" if plot_path else ""))
    return 0


def _same(a, b) -> bool:
    import os
    return os.path.abspath(a) == os.path.abspath(b)


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _round_table(rounds) -> None:
    rows = [(r.name, str(r.checked), str(r.removed), str(r.added), f"{r.seconds:.2f}")
            for r in rounds]
    header = ("round", "checked", "removed", "added", "seconds")
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:
        widths = [max(len(x) for x in col) for col in zip(header, *rows)]
        for row in (header, *rows):
            click.echo("  ".join(x.rjust(w) if k else x.ljust(w)
                                 for k, (x, w) in enumerate(zip(row, widths))))
        return
    table = Table(*header, title="rounds")
    for col in table.columns[1:]:
        col.justify = "right"
    for row in rows:
        table.add_row(*row)
    import shutil
    width = max(60, min(120, shutil.get_terminal_size((100, 24)).columns))
    Console(file=sys.stdout, width=width).print(table)
