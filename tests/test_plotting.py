"""Pictures (tsplines.plotting, tsplines.plot)."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import tsplines
from tsplines import testing as tt

pytest.importorskip("matplotlib")
Image = pytest.importorskip("PIL.Image")

from tsplines.plotting import plot_before_after, plot_preimage, plot_surface  # noqa: E402

SURFACE = tt.random_tspline(9, 9, seed=4, removals=8)


def smooth(surface):
    """Control points on a smooth height field, so that the picture is readable."""
    mesh = surface.tmesh
    si, ti = mesh.knot_indices()
    S = np.array([float(x) for x in mesh.s_knots])
    T = np.array([float(x) for x in mesh.t_knots])
    x, y = S[si[:, 1:4]].mean(axis=1), T[ti[:, 1:4]].mean(axis=1)
    z = 0.3 * np.sin(3 * x) * np.cos(2 * y)
    return surface.with_control_points(np.stack([x, y, z], axis=1))


def check_png(path, size):
    img = Image.open(path)
    img.load()
    assert img.format == "PNG"
    assert img.size == size
    arr = np.asarray(img.convert("RGB"), dtype=float)
    assert arr.var() > 0
    colours = np.unique(arr.reshape(-1, 3), axis=0)
    assert len(colours) >= 8
    return arr


def test_import_tsplines_does_not_import_matplotlib():
    code = ("import sys, tsplines, tsplines.export, tsplines.bezier; "
            "assert callable(tsplines.plot); "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("kind,space", [("preimage", "index"), ("preimage", "parameter"),
                                        ("surface", None)])
def test_png_has_requested_size_and_content(tmp_path, kind, space):
    path = tmp_path / f"{kind}.png"
    kwargs = {"space": space} if space else {}
    obj = smooth(SURFACE) if kind == "surface" else SURFACE
    fig = tsplines.plot(obj, path, kind=kind, size=(640, 480), dpi=80, **kwargs)
    assert fig.get_size_inches().tolist() == [8.0, 6.0]
    arr = check_png(path, (640, 480))
    # several colours of the palette are used (anchors blue, T-junctions orange)
    if kind == "preimage":
        blue = np.all(np.abs(arr - [0, 114, 178]) < 30, axis=-1).sum()
        orange = np.all(np.abs(arr - [230, 159, 0]) < 30, axis=-1).sum()
        assert blue > 50 and orange > 50


def test_odd_pixel_sizes(tmp_path):
    path = tmp_path / "odd.png"
    tsplines.plot(SURFACE, path, size=(777, 555), dpi=96)
    check_png(path, (777, 555))


def test_svg_is_xml(tmp_path):
    for kind in ("preimage", "surface"):
        path = tmp_path / f"{kind}.svg"
        tsplines.plot(SURFACE, path, kind=kind, size=(500, 400))
        root = ET.parse(path).getroot()
        assert root.tag.endswith("svg")
        assert len(list(root.iter())) > 20


def test_preimage_highlights_and_extensions(tmp_path):
    mesh = SURFACE.tmesh
    ax = plot_preimage(mesh, space="index", highlight_removed=[SURFACE.anchors[12]],
                       highlight_added=[tuple(mesh.anchor_indices[20])], show_extensions=True,
                       title="custom")
    labels = ax.get_legend_handles_labels()[1]
    assert "removed (1)" in labels and "added (1)" in labels
    assert any(lab.startswith("T-junction, missing") for lab in labels)
    assert "T-junction extensions" in labels
    assert ax.get_title() == "custom"
    assert ax.get_aspect() == 1.0
    path = tmp_path / "h.png"
    ax.figure.savefig(path, dpi=100)
    check_png(path, (800, 720))
    with pytest.raises(tsplines.TSplineError, match="space must be"):
        plot_preimage(mesh, space="knots")
    with pytest.raises(tsplines.AnchorError, match="outside the index range"):
        plot_preimage(mesh, highlight_removed=[(99, 0)])


def test_before_after(tmp_path):
    before = SURFACE
    after = tt.random_tspline(9, 9, seed=5, removals=8)
    path = tmp_path / "ba.png"
    fig = plot_before_after(before, after, removed=[(5, 5)], added=[(4, 6)], path=path,
                            size=(1200, 600))
    assert len(fig.axes) >= 2
    check_png(path, (1200, 600))


def test_surface_with_own_axes_and_errors(tmp_path):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(4, 3), dpi=100)
    ax = fig.add_subplot(projection="3d")
    out = plot_surface(smooth(SURFACE), ax, control_net=True, resolution=2)
    assert out is ax
    assert any("control points" in lab for lab in ax.get_legend_handles_labels()[1])
    fig.savefig(tmp_path / "own.png")
    check_png(tmp_path / "own.png", (400, 300))
    with pytest.raises(tsplines.GeometryError, match="needs a TSpline"):
        plot_surface(SURFACE.tmesh)
    with pytest.raises(tsplines.TSplineError, match="kind must be"):
        tsplines.plot(SURFACE, kind="bars")
    with pytest.raises(tsplines.WriteError, match="unknown picture format"):
        tsplines.plot(SURFACE, tmp_path / "x.bmp")
    with pytest.raises(tsplines.TSplineError, match="size"):
        tsplines.plot(SURFACE, size=(10, 10))
    with pytest.raises(tsplines.TMeshError, match="TSpline or a TMesh"):
        tsplines.plot("surface")


# ---------------------------------------------------------------------- layout at any size
def _drawn_texts(fig):
    """The texts matplotlib actually draws (tick labels outside the axis limits are not)."""
    drawn = []
    from matplotlib.text import Text
    original = Text.draw

    def spy(self, renderer):
        if self.get_visible() and self.get_text().strip():
            drawn.append((self.get_text(), self.get_window_extent(renderer)))
        return original(self, renderer)

    Text.draw = spy
    try:
        fig.canvas.draw()
    finally:
        Text.draw = original
    return drawn


def assert_layout_holds(fig, what):
    texts = _drawn_texts(fig)
    assert texts, what
    W, H = fig.bbox.width, fig.bbox.height
    for text, box in texts:
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= W + 1 and box.y1 <= H + 1, \
            f"{what}: {text!r} at {box.bounds} leaves the {W:.0f} x {H:.0f} picture"
    for a in range(len(texts)):
        for b in range(a + 1, len(texts)):
            (ta, ba), (tb, bb) = texts[a], texts[b]
            inter_w = min(ba.x1, bb.x1) - max(ba.x0, bb.x0)
            inter_h = min(ba.y1, bb.y1) - max(ba.y0, bb.y0)
            assert inter_w <= 0.5 or inter_h <= 0.5, f"{what}: {ta!r} overlaps {tb!r}"


# (size in pixels, dpi): small at high dpi, the default, large at low dpi, tall
CASES = [((300, 250), 200), ((800, 720), 100), ((1200, 900), 50), ((500, 900), 200)]


@pytest.mark.parametrize("size, dpi", CASES)
@pytest.mark.parametrize("space", ["index", "parameter"])
def test_preimage_text_fits_and_does_not_overlap(size, dpi, space):
    surface = tsplines.io.example("t_junctions")
    fig = tsplines.plot(surface, size=size, dpi=dpi, space=space)
    assert_layout_holds(fig, f"preimage {space} {size} at {dpi} dpi")


@pytest.mark.parametrize("size, dpi", CASES)
def test_surface_text_fits_and_does_not_overlap(size, dpi):
    fig = tsplines.plot(tsplines.io.example("t_junctions"), kind="surface", size=size,
                        dpi=dpi, resolution=2)
    assert_layout_holds(fig, f"surface {size} at {dpi} dpi")


@pytest.mark.parametrize("size, dpi", [((600, 300), 200), ((1400, 720), 100),
                                       ((1400, 720), 50)])
def test_before_after_text_fits_and_panels_have_one_height(size, dpi):
    from tsplines.io.samples import sample
    base = sample("grid6")
    refined = tsplines.insert(base, 1.5, 1)  # one more column of index lines
    fig = plot_before_after(refined.surface, base, removed=refined.inserted + refined.added,
                            size=size, dpi=dpi)
    assert_layout_holds(fig, f"before/after {size} at {dpi} dpi")
    ax0, ax1 = fig.axes[:2]
    p0, p1 = ax0.get_position(), ax1.get_position()
    assert abs(p0.height - p1.height) < 1e-9 and abs(p0.y0 - p1.y0) < 1e-9
    assert abs(p0.width - p1.width) < 1e-9
    # one scale: a data unit is as many pixels in both panels
    def unit(ax):
        return ax.transData.transform((1, 1)) - ax.transData.transform((0, 0))
    assert np.allclose(unit(ax0), unit(ax1))


def test_text_scales_with_the_picture_not_with_dpi():
    surface = tsplines.io.example("t_junctions")
    sizes = {}
    for dpi in (50, 100, 200):
        fig = tsplines.plot(surface, size=(800, 720), dpi=dpi)
        ax = fig.axes[0]
        sizes[dpi] = ax.title.get_fontsize() * dpi / 72  # in pixels
    assert max(sizes.values()) - min(sizes.values()) < 1e-9


def test_surface_box_has_the_data_proportions():
    s = smooth(SURFACE)  # z spans 0.6, x and y about 1
    fig = tsplines.plot(s, kind="surface", size=(800, 720), control_net=True)
    ax = fig.axes[0]
    spans = np.array([np.subtract(*reversed(lim)) for lim in
                      (ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d())])
    box = np.array(ax.get_box_aspect())
    assert np.allclose(box / box.max(), spans / spans.max(), rtol=1e-9)
    cp = s.control_points
    assert spans[2] < 0.9 * spans[:2].max()  # z not stretched to the box
    assert spans[2] >= np.ptp(cp[:, 2]) - 1e-12


def test_flat_surface_box_is_a_sliver():
    s = smooth(SURFACE)
    flat = s.with_control_points(np.c_[s.control_points[:, :2], np.zeros(len(s))])
    ax = tsplines.plot(flat, kind="surface").axes[0]
    box = np.array(ax.get_box_aspect())
    assert box[2] / box.max() <= 1e-3 + 1e-12
