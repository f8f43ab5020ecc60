"""``tsplines evaluate FILE``: surface points (derivatives, normals) at parameters."""

from __future__ import annotations

import click
import numpy as np

from ._common import CliError, emit_json, json_option, load, parse_knot_pair


def _params_callback(ctx, param, value):
    return tuple(parse_knot_pair(v, "S,T") for v in value)


def grid_params(surface, n: int) -> np.ndarray:
    """``n x n`` parameters spanning the domain, ``s`` running fastest."""
    (s0, s1), (t0, t1) = surface.domain
    s = np.linspace(float(s0), float(s1), n)
    t = np.linspace(float(t0), float(t1), n)
    ss, tt = np.meshgrid(s, t)  # rows t, columns s: s fastest when flattened
    return np.stack([ss.ravel(), tt.ravel()], axis=1)


def _row(values) -> str:
    return " ".join(repr(float(x)) for x in values)


@click.command(help="""Evaluate the surface at parameters.

Give the parameters with --params S,T (repeatable; numbers or exact fractions such as
1/3) or ask for an N x N grid over the domain with --grid N (s runs fastest). Text
output has one line per parameter: s t, the point, then (with --derivatives) dP/ds and
dP/dt, then (with --normals, 3D surfaces only) the unit normal. Floats are printed
with full precision (shortest round-trip form); a degenerate normal prints as nan.

\b
Examples:
  tsplines evaluate surface.json --params 0.5,0.5 --params 1/3,1
  tsplines evaluate surface.json --grid 11 --normals --json
""")
@click.argument("file", type=click.Path())
@click.option("-p", "--params", "params", multiple=True, metavar="S,T", callback=_params_callback,
              help="A parameter pair (repeatable).")
@click.option("-g", "--grid", type=click.IntRange(min=2, max=2000), metavar="N",
              help="Evaluate on an N x N grid spanning the domain.")
@click.option("-d", "--derivatives", is_flag=True, help="Also print dP/ds and dP/dt.")
@click.option("-n", "--normals", is_flag=True, help="Also print unit normals (3D surfaces).")
@json_option
def command(file, params, grid, derivatives, normals, as_json):
    if bool(params) == (grid is not None):
        raise click.UsageError("give either --params S,T (one or more) or --grid N")
    doc = load(file)
    surface = doc.surface
    if normals and surface.dim != 3:
        raise CliError(f"{file}: normals need a 3D surface, this one has dim={surface.dim}")
    p = grid_params(surface, grid) if grid is not None else _checked_params(surface, params)
    columns = {"points": surface.evaluate(p)}
    if derivatives:
        columns["ds"], columns["dt"] = surface.derivatives(p)
    if normals:
        columns["normals"] = surface.normals(p)
    if as_json:
        out = {"file": file, "dim": surface.dim, "params": p, "points": columns["points"]}
        if derivatives:
            out["derivatives"] = {"s": columns["ds"], "t": columns["dt"]}
        if normals:
            out["normals"] = columns["normals"]
        emit_json(out)
        return 0
    _echo_table(surface.dim, p, columns)
    return 0


def _checked_params(surface, params) -> np.ndarray:
    """The ``--params`` pairs as floats, each inside the domain."""
    (s0, s1), (t0, t1) = surface.domain
    for s, t in params:
        if not (s0 <= s <= s1 and t0 <= t <= t1):
            raise CliError(f"parameter ({s}, {t}) lies outside the domain "
                           f"[{s0}, {s1}] x [{t0}, {t1}]")
    return np.array([[float(s), float(t)] for s, t in params])


def _echo_table(dim: int, p: np.ndarray, columns: dict) -> None:
    """One header line, then per parameter: s t, the point, the derivatives and the normal
    (those of ``columns`` given)."""
    names = ["x", "y", "z"] if dim <= 3 else [f"x{k}" for k in range(dim)]
    header = ["s", "t"] + names[:dim]
    if "ds" in columns:
        header += [f"d{c}/ds" for c in names[:dim]] + [f"d{c}/dt" for c in names[:dim]]
    if "normals" in columns:
        header += ["nx", "ny", "nz"]
    click.echo("# " + " ".join(header))
    blocks = [columns[key] for key in ("points", "ds", "dt", "normals") if key in columns]
    for k in range(len(p)):
        row = list(p[k])
        for block in blocks:
            row += list(block[k])
        click.echo(_row(row))
