"""``tsplines plot FILE -o OUT.png``: a picture of the pre-image or of the surface."""

from __future__ import annotations

import click

from ._common import (PICTURES, Staging, check_output, emit_json, json_option, load, parse_size,
                      writing)


def _size_cb(ctx, param, value):
    return None if value is None else parse_size(value)


@click.command(help="""Draw the T-mesh pre-image or the shaded surface to a PNG, SVG or PDF file.

--kind preimage (default) draws the T-mesh: knot lines, anchors and T-junctions, in
index space (--space index, default) or parameter space (--space parameter).
--kind surface draws the shaded 3D surface with its control net. --size sets the
picture size in pixels (a PNG has exactly that size; default 800x720).

\b
Examples:
  tsplines plot surface.json -o preimage.png
  tsplines plot surface.json -o surface.svg --kind surface --size 1200x900
""")
@click.argument("file", type=click.Path())
@click.option("-o", "--output", type=click.Path(), required=True,
              help="Picture file (.png, .svg or .pdf).")
@click.option("--kind", type=click.Choice(["preimage", "surface"]), default="preimage",
              show_default=True)
@click.option("--space", type=click.Choice(["index", "parameter"]), default=None,
              help="Pre-image space (default: index).")
@click.option("--size", callback=_size_cb, metavar="WxH", default=None,
              help="Size in pixels (default 800x720); text and markers scale with it.")
@click.option("--dpi", type=click.IntRange(min=10, max=1200), default=100, show_default=True,
              help="Resolution of SVG/PDF text and lines (a PNG keeps --size pixels and its "
                   "proportions).")
@click.option("--extensions", "show_extensions", is_flag=True,
              help="Pre-image: also draw the T-junction extensions (dashed).")
@click.option("--no-net", is_flag=True, help="Surface: do not draw the control net.")
@click.option("--title", default=None, help="Title of the picture.")
@click.option("--force", is_flag=True, help="Overwrite an existing picture file.")
@json_option
def command(file, output, kind, space, size, dpi, show_extensions, no_net, title, force,
            as_json):
    from ..plotting import plot
    if kind == "surface" and (space is not None or show_extensions):
        raise click.UsageError("--space and --extensions apply to --kind preimage only")
    if kind == "preimage" and no_net:
        raise click.UsageError("--no-net applies to --kind surface only")
    check_output(output, extensions=PICTURES, inputs=[file], force=force, what="picture")
    doc = load(file)
    options = {"title": title}
    if kind == "preimage":
        options.update(space=space or "index", show_extensions=show_extensions)
    else:
        options.update(control_net=not no_net)
    with Staging() as staging:
        tmp = staging.path(output)
        with writing(output, tmp):
            plot(doc.surface, tmp, kind=kind, size=size or (800, 720), dpi=dpi, **options)
    size = size or (800, 720)
    if as_json:
        emit_json({"file": file, "output": output, "kind": kind,
                   "space": options.get("space"), "size": list(size), "dpi": dpi})
    else:
        click.echo(f"wrote {output}: {kind} picture, {size[0]}x{size[1]} pixels")
    return 0
