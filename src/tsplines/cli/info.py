"""``tsplines info FILE``: what a T-spline file holds and whether its T-mesh is sound."""

from __future__ import annotations

import click

from ..errors import ReadError, TMeshError
from ..validity import DOWN, LEFT, RIGHT, UP
from ._common import (EXIT_USAGE, CliError, emit_json, invalid_mesh_defects, json_option, load,
                      one_line)

_MISSING = {RIGHT: "+s", LEFT: "-s", UP: "+t", DOWN: "-t"}


def _report(doc) -> dict:
    from ..bezier import element_count
    surface = doc.surface
    mesh = surface.tmesh
    (s0, s1), (t0, t1) = surface.domain
    tj = mesh.t_junctions()
    ext = mesh.extensions()
    crossings = mesh.crossing_extensions()
    try:
        mesh.check()  # remembered: the reader checked it
        defects = []
    except TMeshError:
        defects = mesh.validate()
    elements = element_count(surface)  # counted, not extracted
    by_dir = {name: sum(1 for _, bit in tj if bit == b) for b, name in _MISSING.items()}
    return {
        "file": doc.path,
        "name": doc.name,
        "description": doc.description,
        "control_points": len(surface),
        "dim": surface.dim,
        "rational": surface.is_rational,
        "domain": {"s": [s0, s1], "t": [t0, t1]},
        "index_range": {"M": mesh.M, "N": mesh.N},
        "knots": {"s": list(mesh.s_knots), "t": list(mesh.t_knots)},
        "segments": {"horizontal": len(mesh.horizontal), "vertical": len(mesh.vertical)},
        "vertices": len(mesh.vertices),
        "bezier_elements": elements,
        "t_junctions": {
            "count": len(tj),
            "by_missing_edge": by_dir,
            "points": [{"index": list(p), "missing": _MISSING[bit]} for p, bit in tj],
        },
        "analysis_suitable": not crossings,
        "extensions": len(ext),
        "crossing_extensions": {
            "count": len(crossings),
            "pairs": [{"horizontal": list(h.junction), "vertical": list(v.junction)}
                      for h, v in crossings],
        },
        "valid": not defects,
        "defects": [{"kind": d.kind, "message": d.message} for d in defects],
    }


def _print_text(r: dict, verbose: bool) -> None:
    echo = click.echo
    title = r["file"] + (f" ({r['name']})" if r["name"] else "")
    echo(title)
    if r["description"]:
        echo(f"  {r['description']}")
    d = r["domain"]
    echo(f"control points:   {r['control_points']}")
    echo(f"dimension:        {r['dim']}")
    echo(f"rational:         {'yes' if r['rational'] else 'no'}")
    echo(f"domain:           [{d['s'][0]}, {d['s'][1]}] x [{d['t'][0]}, {d['t'][1]}]")
    echo(f"index lines:      i = 0..{r['index_range']['M']}, j = 0..{r['index_range']['N']}")
    echo(f"segments:         {r['segments']['horizontal']} horizontal, "
         f"{r['segments']['vertical']} vertical (maximal)")
    echo(f"Bezier elements:  {r['bezier_elements']}")
    tj = r["t_junctions"]
    detail = ", ".join(f"{n} missing {k}" for k, n in tj["by_missing_edge"].items() if n)
    echo(f"T-junctions:      {tj['count']}" + (f" ({detail})" if detail else ""))
    if verbose:
        for p in tj["points"]:
            echo(f"  ({p['index'][0]}, {p['index'][1]}) missing {p['missing']} edge")
    cx = r["crossing_extensions"]
    if r["analysis_suitable"]:
        echo(f"analysis-suitable: yes ({r['extensions']} extensions, none crossing)")
    else:
        echo(f"analysis-suitable: no ({cx['count']} crossing pairs of the "
             f"{r['extensions']} extensions)")
        if verbose:
            for pair in cx["pairs"]:
                h, v = pair["horizontal"], pair["vertical"]
                echo(f"  extension of ({h[0]}, {h[1]}) crosses extension of ({v[0]}, {v[1]})")
    _print_validity(r["defects"])


def _print_validity(defects) -> None:
    if not defects:
        click.echo("valid:            yes (no defects)")
        return
    click.echo(f"valid:            NO ({len(defects)} defects)")
    for d in defects:
        click.echo(f"  [{d['kind']}] {d['message']}")


@click.command(help="""Summarise a T-spline file and check its T-mesh.

Prints the number of control points, dimension, whether the surface is rational, the
parameter domain, the T-junctions, whether the T-mesh is analysis-suitable (and how many
T-junction extensions cross if not) and a validity report. For a file whose T-mesh is
invalid the report lists every defect, and the exit code is 2.

\b
Example:
  tsplines info surface.json
  tsplines info surface.json --json | jq .analysis_suitable
""")
@click.argument("file", type=click.Path(dir_okay=True))
@click.option("-v", "--verbose", is_flag=True,
              help="List every T-junction and crossing extension pair.")
@json_option
def command(file, verbose, as_json):
    try:
        doc = load(file)
    except ReadError as exc:
        defects = invalid_mesh_defects(exc)
        if not defects:
            raise
        # an invalid T-mesh: the validity report is the answer, with exit code 2
        report = [{"kind": d.kind, "message": d.message} for d in defects]
        if as_json:
            emit_json({"file": file, "valid": False, "defects": report})
        else:
            click.echo(file)
            _print_validity(report)
        raise CliError(one_line(str(exc)), EXIT_USAGE) from None
    r = _report(doc)
    if as_json:
        emit_json(r)
    else:
        _print_text(r, verbose)
    return 0
