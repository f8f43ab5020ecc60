"""``tsplines export FILE -o OUT.ext``: triangle meshes, ``.iga`` extraction, Rhino ``.3dm``,
STEP."""

from __future__ import annotations

from pathlib import Path

import click

from ._common import CliError, Staging, check_output, emit_json, json_option, load, writing

FORMATS = {
    ".obj": "Wavefront OBJ triangle mesh", ".stl": "STL triangle mesh",
    ".ply": "PLY triangle mesh", ".vtu": "VTK XML unstructured grid",
    ".vtk": "legacy VTK", ".iga": "Bezier extraction (.iga, Rhino T-spline plug-in format)",
    ".3dm": "Rhino 3dm", ".step": "STEP (AP214)", ".stp": "STEP (AP214)",
}
MESHES = (".obj", ".stl", ".ply", ".vtu", ".vtk")


@click.command(help="""Export the surface to another format, chosen by the output's extension.

\b
  .obj .stl .ply .vtu .vtk   triangle mesh (crack-free at T-junctions);
                             --resolution N subdivisions per Bezier element
  .iga                       Bezier extraction for GeoPDEs / tIGAr / nligaStruct
  .3dm                       Rhino: one rational bicubic patch per Bezier element,
                             or with --single-nurbs one NURBS surface (full grids only)
  .step .stp                 STEP: one B-spline surface (tensor grids), else the
                             Bezier elements sewn into one shell (needs OpenCascade)

STL and PLY are binary unless --ascii (binary STL stores float32).

\b
Examples:
  tsplines export surface.json -o surface.stl --resolution 8
  tsplines export surface.json -o surface.iga
  tsplines export surface.json -o surface.3dm
  tsplines export surface.json -o surface.step
""")
@click.argument("file", type=click.Path())
@click.option("-o", "--output", type=click.Path(), required=True,
              help="Output file; the extension chooses the format.")
@click.option("-r", "--resolution", type=click.IntRange(min=1, max=256), default=4,
              show_default=True, help="Triangle meshes: subdivisions per Bezier element.")
@click.option("--ascii", "ascii_", is_flag=True, help="STL / PLY: write text instead of binary.")
@click.option("--single-nurbs", is_flag=True,
              help=".3dm: write one NURBS surface (the T-mesh must be a full tensor grid).")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@json_option
def command(file, output, resolution, ascii_, single_nurbs, force, as_json):
    check_output(output, extensions=FORMATS, inputs=[file], force=force)
    ext = Path(output).suffix.lower()
    if ascii_ and ext not in (".stl", ".ply"):
        raise click.UsageError("--ascii applies to .stl and .ply only")
    if single_nurbs and ext != ".3dm":
        raise click.UsageError("--single-nurbs applies to .3dm only")
    doc = load(file)
    _check_writable(file, doc.surface, ext, single_nurbs)
    info = {"file": file, "output": output, "format": ext[1:]}
    with Staging() as staging:
        tmp = staging.path(output)
        with writing(output, tmp):
            counts, summary = _write(doc, tmp, ext, resolution, ascii_, single_nurbs)
    info.update(counts)
    if as_json:
        emit_json(info)
    else:
        click.echo(f"wrote {output}: {FORMATS[ext]}, {summary}")
    return 0


def _check_writable(file, surface, ext: str, single_nurbs: bool) -> None:
    """Refuse, before writing, what the output format cannot hold or needs installed."""
    from ..tmesh import TMesh
    if ext == ".iga" and surface.dim not in (2, 3):
        raise CliError(f"{file}: the .iga format holds 2D or 3D control points, this surface "
                       f"has dim={surface.dim}")
    if ext == ".3dm":
        try:
            import rhino3dm  # noqa: F401
        except ImportError:
            raise CliError("writing .3dm files needs rhino3dm: pip install "
                           "'tsplines[rhino]'") from None
        if surface.dim > 3:
            raise CliError(f"{file}: a surface of dimension {surface.dim} does not fit a 3dm file")
        mesh = surface.tmesh
        if single_nurbs and mesh != TMesh.from_grid(mesh.s_knots, mesh.t_knots):
            raise CliError(f"{file}: --single-nurbs needs a full tensor-product grid; this "
                           "T-mesh has T-junctions (leave out --single-nurbs)")
    if ext in (".step", ".stp"):
        try:
            import OCP  # noqa: F401
        except ImportError:
            raise CliError("writing STEP files needs OpenCascade: "
                           "pip install 'tsplines[step]'") from None
        if surface.dim not in (2, 3):
            raise CliError(f"{file}: STEP holds surfaces of dimension 2 or 3, this one has "
                           f"dimension {surface.dim}")


def _write(doc, tmp, ext: str, resolution: int, ascii_: bool, single_nurbs: bool):
    """Write ``doc``'s surface to ``tmp`` in the format of ``ext``; the counts for the
    JSON report and the summary line."""
    from ..export import write_3dm, write_iga, write_mesh
    surface = doc.surface
    if ext in MESHES:
        tri = write_mesh(surface, tmp, format=ext[1:], resolution=resolution,
                         binary=not ascii_)
        return (dict(vertices=tri.n_vertices, triangles=tri.n_triangles, resolution=resolution),
                f"{tri.n_vertices} vertices, {tri.n_triangles} triangles "
                f"(resolution {resolution})")
    if ext == ".iga":
        from ..bezier import bezier_extraction
        write_iga(surface, tmp)
        n = len(bezier_extraction(surface))
        return (dict(elements=n, nodes=len(surface)),
                f"{len(surface)} control points, {n} Bezier elements")
    if ext in (".step", ".stp"):
        from ..export.step import is_tensor_grid, write_step
        n = write_step(surface, tmp, name=doc.name or None)
        return (dict(faces=n), "one B-spline surface" if is_tensor_grid(surface.tmesh)
                else f"{n} Bezier patches sewn into one shell")
    n = write_3dm(surface, tmp, as_elements=not single_nurbs)
    return (dict(surfaces=n), "one NURBS surface for the whole grid" if single_nurbs
            else f"{n} bicubic Bezier patches (one per element)")
