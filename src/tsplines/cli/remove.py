"""``tsplines remove FILE --anchor I,J | --at S,T | --knot-line s=V``: remove a control point
(or a complete knot line) if possible."""

from __future__ import annotations

from fractions import Fraction

import click
import numpy as np

from ..errors import RemovalError
from ._common import TOLERANCE
from ._common import (EXIT_NOT_POSSIBLE, JSON_OUT, CliError, Staging, anchor_json,
                      anchor_text, check_output, common_output_options, emit_json, fmt_float,
                      json_option, load, parse_index_pair, parse_knot_pair, resolve_output,
                      write_surface)

TOPOLOGIES = ("auto", "drop-stem", "drop-through", "drop-horizontal", "drop-vertical",
              "drop-boundary")


def _anchors_cb(ctx, param, value):
    return tuple(parse_index_pair(v) for v in value)


def _at_cb(ctx, param, value):
    return tuple(parse_knot_pair(v, "S,T") for v in value)


def _knot_line_cb(ctx, param, value):
    if value is None:
        return None
    from ..errors import KnotError
    from ..knots import to_knot
    name, sep, rest = str(value).partition("=")
    name = name.strip().lower()
    if not sep or name not in ("s", "t") or not rest.strip():
        raise click.BadParameter(f"expected s=VALUE or t=VALUE (e.g. s=1/2), got {value!r}")
    try:
        return name, to_knot(rest.strip(), where=name)
    except KnotError as exc:
        raise click.BadParameter(str(exc)) from None


def _not_removable(anchors, reason: str, candidates=()):
    from ..removal import Removal
    return Removal(False, None, np.zeros(0), (), float("inf"), (), None, tuple(candidates),
                   reason, tuple(anchors))


@click.command(help="""Remove a control point without changing the surface, if it can be done.

Select the point by its index point (--anchor I,J, as listed by 'tsplines info' and the
pre-image plot) or by its knot values (--at S,T, exact: 3/2 is 1.5). Give several
--anchor/--at to remove them simultaneously (a group removal). --knot-line s=V (or t=V)
removes the complete knot line s = V with all its control points, boundary ones
included (the tensor-product knot removal, tsplines.remove_knot_line).

Prints whether the point is removable and, if not, why; the residue norm (the
homogeneous coefficient left over, zero for an exact removal), the guaranteed deviation
bound and the control points the algorithm had to add. The removal takes with the
point the vertices its edit leaves as non-vertices (the other end of a stem, the arm of
an L-corner) and lists every removed point. With --tol the removal is
accepted when the deviation bound is at most TOL (model units); without it the removal
must be exact up to round-off.

The result is written to -o OUT (.json) or over the input with --in-place; without
either, nothing is written (a check only). Exit code 1 when the point is not removable.

\b
Examples:
  tsplines remove refined.json --at 1.5,1 -o simplified.json
  tsplines remove refined.json --anchor 5,4 --tol 1e-3 --json
  tsplines remove refined.json --knot-line s=1/2 -o coarser.json
""")
@click.argument("file", type=click.Path())
@click.option("-a", "--anchor", "anchors", multiple=True, metavar="I,J", callback=_anchors_cb,
              help="Index point of the control point (repeatable).")
@click.option("--at", "at", multiple=True, metavar="S,T", callback=_at_cb,
              help="Knot values of the control point (repeatable).")
@click.option("--knot-line", "knot_line", metavar="s=V|t=V", callback=_knot_line_cb,
              help="Remove the complete knot line s = V (or t = V) with all its points.")
@click.option("--tol", type=TOLERANCE, default=None, metavar="TOL",
              help="Accept an approximate removal whose deviation bound is at most TOL.")
@click.option("--topology", type=click.Choice(TOPOLOGIES), default="auto", show_default=True,
              help="The T-mesh edit to use (auto tries every candidate).")
@click.option("--keep-as", "keep_as", is_flag=True,
              help="Take only a removal that keeps an analysis-suitable mesh analysis-suitable "
                   "(error for a non-AS input).")
@click.option("-o", "--output", type=click.Path(), help="Output file (.json).")
@common_output_options
@json_option
def command(file, anchors, at, knot_line, tol, topology, keep_as, output, in_place, force,
            as_json):
    from ..removal import remove
    from ..simultaneous import remove_many
    if knot_line is not None and (anchors or at):
        raise click.UsageError("--knot-line removes a whole line: give it without --anchor/--at")
    if knot_line is not None and topology != "auto":
        raise click.UsageError("--topology applies to a single point, not to --knot-line")
    if not anchors and not at and knot_line is None:
        raise click.UsageError("give the point to remove with --anchor I,J or --at S,T "
                               "(or a line with --knot-line s=V)")
    output = resolve_output(output, in_place, file, required=False)
    if output is not None:
        check_output(output, extensions=JSON_OUT, inputs=[file], force=force, in_place=in_place)
    doc = load(file)
    surface = doc.surface
    if knot_line is not None:
        return _knot_line(doc, file, knot_line, tol, output, as_json)
    selected = [surface.anchors[surface.position(ij)] for ij in anchors]
    selected += [surface.anchor_at(s, t) for s, t in at]
    unique = list(dict.fromkeys(selected))
    if len(unique) > 1 and topology != "auto":
        raise click.UsageError("--topology applies to a single point only")
    if keep_as and not surface.tmesh.is_analysis_suitable():
        raise RemovalError(f"{file}: --keep-as needs an analysis-suitable input, but the T-mesh "
                           f"is not ({len(surface.tmesh.crossing_extensions())} pairs of crossing "
                           "T-junction extensions; 'tsplines info' lists them)")
    try:
        if len(unique) == 1:
            res = remove(surface, unique[0], tol=tol, topology=topology,
                         keep_analysis_suitable=keep_as)
        else:
            res = remove_many(surface, unique, tol=tol, keep_analysis_suitable=keep_as)
    except RemovalError as exc:  # e.g. a domain corner anchor: not removable, with reason
        res = _not_removable(unique, str(exc))
    return _report(doc, file, res, unique, output, as_json)


def _knot_line(doc, file, knot_line, tol, output, as_json) -> int:
    from ..knot_lines import remove_knot_line
    surface = doc.surface
    name, value = knot_line
    knots = surface.tmesh.s_knots if name == "s" else surface.tmesh.t_knots
    if value not in knots:  # a selection that does not exist, like an unknown anchor
        raise CliError(f"--knot-line {name}={value}: no index line has the knot {value} "
                       f"(knots: {', '.join(sorted(set(map(str, knots)), key=Fraction))})")
    try:
        res = remove_knot_line(surface, tol=tol, **{name: value})
    except RemovalError as exc:  # a boundary or incomplete line: not removable, with reason
        res = _not_removable((), str(exc))
    return _report(doc, file, res, None, output, as_json, knot_line=f"{name}={value}")


def _report(doc, file, res, unique, output, as_json, knot_line=None) -> int:
    surface = doc.surface
    if res.removable and output is not None:
        with Staging() as staging:
            write_surface(staging, res.surface, output, **doc.write_options())
    residue = float(np.linalg.norm(res.residue)) if len(res.residue) else None
    term_max = max((float(np.linalg.norm(t.value)) for t in res.residue_terms), default=None)
    if as_json:
        emit_json({
            "file": file, "removable": res.removable, "reason": res.reason,
            **({"knot_line": knot_line} if knot_line is not None else {}),
            "anchors": [anchor_json(a) for a in (res.removed if unique is None else unique)],
            "removed": [anchor_json(a) for a in res.removed] if res.removable else [],
            "topology": res.topology, "candidates": list(res.candidates),
            "residue": res.residue, "residue_norm": residue,
            "residue_terms": len(res.residue_terms), "max_residue_term_norm": term_max,
            "deviation_bound": res.deviation_bound,
            "added": [anchor_json(a) for a in res.added],
            "control_points_before": len(surface),
            "control_points_after": len(res.surface) if res.removable else None,
            "output": output if res.removable else None,
        })
    else:
        _print_text(res, unique, residue, term_max, surface, output, knot_line)
    return 0 if res.removable else EXIT_NOT_POSSIBLE


def _print_text(res, selected, residue, term_max, surface, output, knot_line=None) -> None:
    echo = click.echo
    if knot_line is not None:
        what = f"knot line {knot_line} ({len(res.removed)} control points)"
    else:
        what = ", ".join(anchor_text(a) for a in selected)
    if res.removable:
        echo(f"removable: {what}")
        echo(f"  topology:        {res.topology}")
        if selected is not None and set(res.removed) != set(selected):  # it cascaded
            echo(f"  removed:         {', '.join(anchor_text(a) for a in res.removed)}")
    else:
        echo(f"not removable: {what}")
        echo(f"  reason:          {res.reason}")
        if res.candidates:
            echo(f"  candidates:      {', '.join(res.candidates)}")
    if residue is not None:
        echo(f"  residue norm:    {fmt_float(residue)}"
             + (f" ({len(res.residue_terms)} residue terms, largest {fmt_float(term_max)})"
                if len(res.residue_terms) > 1 else ""))
    echo(f"  deviation bound: {fmt_float(res.deviation_bound)}")
    echo(f"  added points:    {len(res.added)}")
    for a in res.added:
        echo(f"    {anchor_text(a)}")
    if res.removable:
        echo(f"  control points:  {len(surface)} -> {len(res.surface)}")
        if output is not None:
            echo(f"wrote {output}")
        else:
            echo("(nothing written: give -o OUT or --in-place to save the result)")
