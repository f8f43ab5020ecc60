"""``tsplines convert IN OUT``: import bicubic NURBS from Rhino ``.3dm`` and T-splines from
``.tsm``; write JSON or ``.tsm``."""

from __future__ import annotations

import os
from pathlib import Path

import click

from ._common import (JSON_OUT, CliError, Staging, check_output, emit_json, json_option, load,
                      write_surface, writing)

INPUTS = (".json", ".3dm", ".tsm")
OUTPUTS = {**JSON_OUT, ".tsm": "T-Splines for Rhino"}


def _read_3dm(path: str, index, skip_unsupported: bool):
    from ..export import read_3dm_nurbs
    if os.path.isdir(path):
        raise CliError(f"{path}: is a directory, not a file")
    if not os.path.exists(path):
        raise CliError(f"{path}: no such file")
    surfaces = read_3dm_nurbs(path, skip_unsupported=skip_unsupported)
    if not surfaces:
        raise CliError(f"{path}: the file holds no bicubic NURBS surface")
    if index is None:
        if len(surfaces) > 1:
            raise CliError(f"{path}: the file holds {len(surfaces)} bicubic NURBS surfaces; "
                           f"choose one with --index 0..{len(surfaces) - 1}")
        index = 0
    if not 0 <= index < len(surfaces):
        raise CliError(f"{path}: --index {index} is out of range: the file holds "
                       f"{len(surfaces)} bicubic NURBS surface(s), 0..{len(surfaces) - 1}")
    return surfaces[index], len(surfaces)


@click.command(help="""Convert between file formats.

\b
Input:  .json  a tsplines T-spline (rewritten in the canonical layout)
        .3dm   Rhino: a clamped bicubic NURBS surface, imported exactly as a
               tensor-product T-spline (--index K chooses one of several)
        .tsm   T-Splines for Rhino: one rectangular region without star points
Output: .json, .tsm (the T-mesh and grips; no name or description)

To write meshes, .iga or .3dm files use 'tsplines export'. The output must not exist
unless --force is given (and is never the input file).

\b
Examples:
  tsplines convert patch.3dm patch.json
  tsplines convert model.3dm part2.json --index 2 --name "part 2"
  tsplines convert model.tsm model.json
  tsplines convert simple.json simple.tsm
""")
@click.argument("source", metavar="IN", type=click.Path())
@click.argument("target", metavar="OUT", type=click.Path())
@click.option("--index", type=click.IntRange(min=0), default=None,
              help=".3dm input: which bicubic NURBS surface (in file order, from 0).")
@click.option("--skip-unsupported", is_flag=True,
              help=".3dm input: skip NURBS surfaces that are not clamped bicubic.")
@click.option("--name", default=None, help="Name stored in the JSON output.")
@click.option("--description", default=None, help="Description stored in the JSON output.")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@json_option
def command(source, target, index, skip_unsupported, name, description, force, as_json):
    ext = Path(source).suffix.lower()
    if ext not in INPUTS:
        raise CliError(f"{source}: unknown input format {ext or '(no extension)'!r} "
                       f"(convert reads: {', '.join(INPUTS)})")
    out_ext = Path(target).suffix.lower()
    if out_ext in (".obj", ".stl", ".ply", ".vtu", ".vtk", ".iga", ".3dm"):
        raise CliError(f"{target}: convert writes .json and .tsm only; use: tsplines export "
                       f"{source} -o {target}")
    if os.path.exists(target) and _same(source, target):
        raise CliError(f"{target}: is the input file; convert writes a new file")
    if out_ext == ".tsm" and (name is not None or description is not None):
        raise click.UsageError("--name and --description apply to .json output only (a .tsm "
                               "file has neither)")
    check_output(target, extensions=OUTPUTS, inputs=[source], force=force)
    surface, options = _read_input(source, ext, index, skip_unsupported, name, description)
    with Staging() as staging:
        if out_ext == ".tsm":
            from ..io import write
            tmp = staging.path(target)
            with writing(target, tmp):
                write(surface, tmp, file_format="tsm")
        else:
            write_surface(staging, surface, target, **options)
    if as_json:
        emit_json({"input": source, "output": target, "control_points": len(surface),
                   "dim": surface.dim, "rational": surface.is_rational,
                   "name": options.get("name")})
    else:
        click.echo(f"wrote {target}: {len(surface)} control points, dim {surface.dim}"
                   f"{', rational' if surface.is_rational else ''}")
    return 0


def _read_input(source: str, ext: str, index, skip_unsupported: bool, name, description):
    """The input surface and the write options of the output (name, description)."""
    if ext == ".3dm":
        surface, count = _read_3dm(source, index, skip_unsupported)
        options = {}
        stem = Path(source).stem
        options["name"] = name if name is not None else (
            stem if count == 1 else f"{stem} [{index or 0}]")
        if description is not None:
            options["description"] = description
        return surface, options
    if index is not None or skip_unsupported:
        raise click.UsageError("--index and --skip-unsupported apply to .3dm input only")
    doc = load(source)
    surface = doc.surface
    options = doc.write_options()
    if ext == ".tsm" and name is None:  # a .tsm has no name: the file's, as for .3dm
        options["name"] = Path(source).stem
    if name is not None:
        options["name"] = name
    if description is not None:
        options["description"] = description
    return surface, options


def _same(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)
