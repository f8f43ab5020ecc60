"""Pictures of T-meshes and T-spline surfaces (matplotlib, optional extra ``tsplines[plot]``).

matplotlib is imported inside the functions, never by ``import tsplines``; figures are
created as :class:`matplotlib.figure.Figure` objects with the Agg canvas (no pyplot, no
global state, no window), unless an ``ax`` of your own is passed.

* :func:`plot_preimage`: the pre-image of a T-mesh, in index or parameter space: edge
  segments (knot lines), anchors, T-junctions (one marker per orientation, pointing to the
  missing edge), optional highlighted removed / added points, as in the pre-image figures of
  Wang & Zheng (2006);
* :func:`plot_before_after`: two pre-images side by side (e.g. before and after removal);
* :func:`plot_surface`: the shaded surface with its control net;
* :func:`plot`: one call that makes a figure of a given pixel size and writes PNG / SVG / PDF.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import TSplineError

if TYPE_CHECKING:  # matplotlib is imported only when a picture is made
    from matplotlib.figure import Figure

    from .surface import TSpline
    from .tmesh import TMesh

__all__ = ["PlotError", "plot", "plot_before_after", "plot_preimage", "plot_surface"]

# colours (colour-blind safe Okabe-Ito palette)
_EDGE = "#3a3a3a"
_FRAME = "#b0b0b0"
_ANCHOR = "#0072B2"
_TJ = "#E69F00"
_REMOVED = "#D55E00"
_ADDED = "#009E73"
_EXT = "#CC79A7"
_DOMAIN = "#e8f1fa"
_TJ_MARKERS = {2: (">", "T-junction, missing +s edge"), 1: ("<", "T-junction, missing -s edge"),
               8: ("^", "T-junction, missing +t edge"), 4: ("v", "T-junction, missing -t edge")}


class PlotError(TSplineError, ImportError):
    """matplotlib is not installed."""


def _mpl():
    try:
        import matplotlib
    except ImportError:
        raise PlotError("plotting needs matplotlib (pip install 'tsplines[plot]')") from None
    return matplotlib


def _new_figure(size_px=(800, 600), dpi=100):
    _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    w, h = size_px
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _split(obj):
    """(tmesh, surface or None) of a TSpline or TMesh."""
    from .errors import TMeshError
    from .tmesh import TMesh
    if isinstance(obj, TMesh):
        return obj, None
    mesh = getattr(obj, "tmesh", None)
    if isinstance(mesh, TMesh):
        return mesh, obj
    raise TMeshError(f"expected a TSpline or a TMesh, not {type(obj).__name__}")


def _points(items, mesh, space, what):
    """Plot coordinates of highlighted points: Anchors or index pairs (i, j)."""
    from .errors import AnchorError
    out = []
    S, T = mesh.s_knots, mesh.t_knots
    for item in items:
        if hasattr(item, "index") and hasattr(item, "knots"):
            if space == "index":
                out.append(tuple(float(x) for x in item.index))
            else:
                out.append(tuple(float(x) for x in item.knots))
            continue
        try:
            i, j = (int(x) for x in item)
        except (TypeError, ValueError):
            raise AnchorError(f"{what} point {item!r} is neither an Anchor nor an index pair "
                              "(i, j)") from None
        if not (0 <= i <= mesh.M and 0 <= j <= mesh.N):
            raise AnchorError(f"{what} point {(i, j)} lies outside the index range "
                              f"(columns 0..{mesh.M}, rows 0..{mesh.N})")
        out.append((float(i), float(j)) if space == "index" else (float(S[i]), float(T[j])))
    return np.array(out, dtype=float).reshape(-1, 2)


_BASE_PX = (800.0, 720.0)  # the default picture: text sizes below are for it at 100 dpi
_MIN_TEXT_PX = 6.0          # never smaller than this many pixels


def _scale(ax) -> float:
    """Text, marker and line scale of one panel: its share of the figure, in pixels,
    against the default 800 x 720 picture, in points (so that ``dpi`` changes nothing
    but the resolution)."""
    fig = ax.figure
    w, h = fig.get_size_inches() * fig.dpi
    spec = ax.get_subplotspec() if hasattr(ax, "get_subplotspec") else None
    nrows, ncols = spec.get_gridspec().get_geometry() if spec is not None else (1, 1)
    pixels = min(w / ncols / _BASE_PX[0], h / nrows / _BASE_PX[1])
    return float(min(pixels, 2.0) * 100.0 / fig.dpi)


def _font(ax, size: float) -> float:
    """Font size (points) of a default-picture ``size``, scaled to the panel."""
    dpi = ax.figure.dpi
    return max(size * _scale(ax), _MIN_TEXT_PX * 72.0 / dpi)


def _compact(ax) -> bool:
    """Whether the panel is too small for the secondary axes, axis labels and legend."""
    return _scale(ax) * ax.figure.dpi / 100.0 < 0.55


def _declutter(fig) -> None:
    """Lay the figure out, then hide tick labels that overlap a neighbour and shrink
    titles wider than their figure, so that no text overlaps or leaves the picture."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width = fig.bbox.width
    for ax in fig.axes:
        axes = [ax] + list(getattr(ax, "child_axes", []))
        # 2D axes only: 3D tick labels are placed while drawing (see plot_surface)
        axis_list = [axis for a in axes if not hasattr(a, "zaxis")
                     for axis in (a.xaxis, a.yaxis)]
        # axis labels stay; a tick label that overlaps one, or a kept tick label of the
        # other axis, is hidden
        kept = [axis.label.get_window_extent(renderer) for axis in axis_list
                if axis.label.get_visible() and axis.label.get_text()]
        for axis in axis_list:
            for label in axis.get_ticklabels():
                if not (label.get_visible() and label.get_text()):
                    continue
                box = label.get_window_extent(renderer).expanded(1.1, 1.1)
                if any(box.overlaps(other) for other in kept):
                    label.set_visible(False)
                else:
                    kept.append(box)
        title = ax.title
        if title.get_text():
            box = title.get_window_extent(renderer)
            if box.width > 0.96 * width:
                title.set_fontsize(title.get_fontsize() * 0.96 * width / box.width)


def _fit_inside(fig, ax, rounds: int = 4) -> None:
    """Shrink a (3D) axes until its labels, tick labels and title lie inside the figure
    (constrained layout does not handle 3D axes)."""
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=1.0)
    W, H = fig.bbox.width, fig.bbox.height
    margin = 2.0  # pixels
    for _ in range(rounds):
        fig.canvas.draw()
        box = ax.get_tightbbox(fig.canvas.get_renderer())
        pos = ax.get_position()
        over_l = max(0.0, margin - box.x0) / W
        over_r = max(0.0, box.x1 - (W - margin)) / W
        over_b = max(0.0, margin - box.y0) / H
        over_t = max(0.0, box.y1 - (H - margin)) / H
        if max(over_l, over_r, over_b, over_t) == 0.0:
            return
        x0, x1 = pos.x0 + 1.1 * over_l, pos.x1 - 1.1 * over_r
        y0, y1 = pos.y0 + 1.1 * over_b, pos.y1 - 1.1 * over_t
        if x1 - x0 < 0.2 or y1 - y0 < 0.2:
            return
        ax.set_position([x0, y0, x1 - x0, y1 - y0])


def _knot_label(x) -> str:
    s = str(x)
    return s if len(s) <= 6 else f"{float(x):.3g}"


def plot_preimage(surface_or_tmesh, ax=None, space: str = "index", highlight_removed=(),
                  highlight_added=(), title: str | None = None, *, show_extensions: bool = False,
                  show_anchors: bool = True, legend: bool = True):
    """Draw the pre-image of a T-mesh.

    Parameters
    ----------
    surface_or_tmesh : TSpline or TMesh
    ax : matplotlib Axes, optional
        Draw into it; default a new figure.
    space : {"index", "parameter"}
        Index space (lines at integer positions, equal aspect, knot values on the top and
        right axes) or parameter space (lines at the knot values; repeated knots coincide).
    highlight_removed, highlight_added : sequence of Anchor or (i, j)
        Points to mark as removed (red crosses in circles) or added (green squares). Index
        pairs refer to the plotted mesh; an :class:`~tsplines.Anchor` is drawn at its
        ``index`` (index space) or ``knots`` (parameter space).
    title : str, optional
    show_extensions : bool
        Also draw the T-junction extensions (docs/theory.md section 3) as dashed lines.
    show_anchors : bool
        Draw the anchors.
    legend : bool
        Add a legend below the plot.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if space not in ("index", "parameter"):
        raise TSplineError(f"space must be 'index' or 'parameter', got {space!r}")
    mesh, _ = _split(surface_or_tmesh)
    if ax is None:
        fig = _new_figure((800, 720))
        fig.set_layout_engine("constrained")
        ax = fig.add_subplot()
    _mpl()
    k = _scale(ax)
    compact = _compact(ax)
    if space == "index":
        xs, ys = np.arange(mesh.M + 1, dtype=float), np.arange(mesh.N + 1, dtype=float)
    else:
        xs = np.array([float(x) for x in mesh.s_knots])
        ys = np.array([float(x) for x in mesh.t_knots])
    _draw_knot_lines(ax, mesh, xs, ys, space, k)
    _draw_domain(ax, mesh, xs, ys, space, k)
    if show_extensions:
        _draw_extensions(ax, mesh, xs, ys, k)
    marker_size = (34 if max(mesh.M, mesh.N) <= 30 else 14) * k * k  # an area
    if show_anchors:
        anc = mesh.anchor_indices
        ax.scatter(xs[anc[:, 0]], ys[anc[:, 1]], s=marker_size, color=_ANCHOR, zorder=4,
                   edgecolors="white", linewidths=0.6 * k,
                   label=f"anchors ({len(anc)} control points)")
    tj = mesh.t_junctions()
    _draw_t_junctions(ax, tj, xs, ys, marker_size, k)
    _draw_highlights(ax, mesh, space, highlight_removed, highlight_added, marker_size, k)
    pad_x = 0.04 * (xs[-1] - xs[0] or 1.0)
    pad_y = 0.04 * (ys[-1] - ys[0] or 1.0)
    ax.set_xlim(xs[0] - pad_x, xs[-1] + pad_x)
    ax.set_ylim(ys[0] - pad_y, ys[-1] + pad_y)
    label_size, tick_size = _font(ax, 10), _font(ax, 8)
    if space == "index":
        _index_axes(ax, mesh, compact, label_size, tick_size, k)
    else:
        _parameter_axes(ax, mesh, compact, label_size)
    ax.tick_params(labelsize=tick_size, length=3.5 * k, width=0.8 * k, pad=3.5 * k)
    ax.xaxis.labelpad = ax.yaxis.labelpad = 4 * k
    ax.grid(False)
    for spine in ax.spines.values():
        spine.set_visible(False)
    if title is None:
        kind = "AS" if mesh.is_analysis_suitable() else "not AS"
        title = (f"pre-image ({space} space): {len(mesh.anchor_indices)} control points, "
                 f"{len(tj)} T-junctions, {kind}")
    ax.set_title(title, fontsize=_font(ax, 10), pad=6 * k)
    if legend and not compact:
        handles, labels = ax.get_legend_handles_labels()
        if handles:
            ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.1),
                      ncol=3, fontsize=_font(ax, 7.5), frameon=False, handlelength=1.6,
                      columnspacing=1.2)
    return ax


def _draw_knot_lines(ax, mesh, xs, ys, space, k) -> None:
    """The edges, the lines of the clamped frame lighter."""
    from matplotlib.collections import LineCollection
    m, n = mesh.M, mesh.N
    frame_i = {0, 1, 2, m - 2, m - 1, m}
    frame_j = {0, 1, 2, n - 2, n - 1, n}
    segs, fsegs = [], []
    for j, i0, i1 in mesh.horizontal.tolist():
        (fsegs if j in frame_j else segs).append([(xs[i0], ys[j]), (xs[i1], ys[j])])
    for i, j0, j1 in mesh.vertical.tolist():
        (fsegs if i in frame_i else segs).append([(xs[i], ys[j0]), (xs[i], ys[j1])])
    # frame lines inside the domain boundary are real edges: draw the domain boundary dark
    ax.add_collection(LineCollection(fsegs, colors=_FRAME, linewidths=0.9 * k, zorder=1,
                                     label="frame (zero-width boundary strips)"
                                     if space == "index" else None))
    ax.add_collection(LineCollection(segs, colors=_EDGE, linewidths=1.4 * k, zorder=2,
                                     label="edges (knot lines)"))


def _draw_domain(ax, mesh, xs, ys, space, k) -> None:
    """The parameter domain, shaded, with a dark boundary."""
    m, n = mesh.M, mesh.N
    if space == "index":
        box = [(3, 3), (m - 3, 3), (m - 3, n - 3), (3, n - 3), (3, 3)]
        box = [(xs[a], ys[b]) for a, b in box]
    else:
        (s0, s1), (t0, t1) = mesh.domain
        box = [(float(s0), float(t0)), (float(s1), float(t0)), (float(s1), float(t1)),
               (float(s0), float(t1)), (float(s0), float(t0))]
    bx, by = zip(*box)
    ax.fill(bx, by, facecolor=_DOMAIN, edgecolor="none", zorder=0, label="domain")
    ax.plot(bx, by, color=_EDGE, linewidth=2.2 * k, zorder=2, solid_capstyle="butt")


def _draw_extensions(ax, mesh, xs, ys, k) -> None:
    """The T-junction extensions, dashed."""
    from matplotlib.collections import LineCollection
    esegs = []
    for e in mesh.extensions():
        if e.direction == "s":
            esegs.append([(xs[e.start], ys[e.line]), (xs[e.stop], ys[e.line])])
        else:
            esegs.append([(xs[e.line], ys[e.start]), (xs[e.line], ys[e.stop])])
    if esegs:
        ax.add_collection(LineCollection(esegs, colors=_EXT, linewidths=1.2 * k,
                                         linestyles=(0, (4, 3)), zorder=3,
                                         label="T-junction extensions"))


def _draw_t_junctions(ax, tj, xs, ys, marker_size, k) -> None:
    """One marker per orientation, pointing to the missing edge."""
    for bit, (marker, label) in _TJ_MARKERS.items():
        pts = np.array([p for p, miss in tj if miss == bit], dtype=int).reshape(-1, 2)
        if len(pts):
            ax.scatter(xs[pts[:, 0]], ys[pts[:, 1]], s=marker_size * 2.2, marker=marker,
                       color=_TJ, edgecolors="#7a5200", linewidths=0.6 * k, zorder=5,
                       label=label)


def _draw_highlights(ax, mesh, space, removed, added, marker_size, k) -> None:
    """Removed points (crosses in circles) and added points (squares)."""
    rem = _points(removed, mesh, space, "removed")
    if len(rem):
        ax.scatter(rem[:, 0], rem[:, 1], s=marker_size * 6, facecolors="none",
                   edgecolors=_REMOVED, linewidths=2.0 * k, zorder=6)
        ax.scatter(rem[:, 0], rem[:, 1], s=marker_size * 2.5, marker="x", color=_REMOVED,
                   linewidths=2.0 * k, zorder=6, label=f"removed ({len(rem)})")
    add = _points(added, mesh, space, "added")
    if len(add):
        ax.scatter(add[:, 0], add[:, 1], s=marker_size * 5, marker="s", facecolors="none",
                   edgecolors=_ADDED, linewidths=2.0 * k, zorder=6,
                   label=f"added ({len(add)})")


def _index_axes(ax, mesh, compact, label_size, tick_size, k) -> None:
    """Index space: equal aspect, integer ticks, knot values on the opposite axes."""
    from matplotlib.ticker import MaxNLocator
    ax.set_aspect("equal")
    if not compact:
        ax.set_xlabel("index i (vertical knot lines)", fontsize=label_size)
        ax.set_ylabel("index j (horizontal knot lines)", fontsize=label_size)
    # as many integer ticks as fit the panel at this font size
    ax.xaxis.set_major_locator(MaxNLocator(nbins="auto", integer=True))
    ax.yaxis.set_major_locator(MaxNLocator(nbins="auto", integer=True))
    if not compact:
        _knot_value_axes(ax, mesh, tick_size, k)


def _knot_value_axes(ax, mesh, tick_size, k) -> None:
    """Secondary axes (top, right) labelled with the knot values of the index lines."""
    m, n = mesh.M, mesh.N
    step_x = max(1, int(np.ceil((m + 1) / 24)))
    step_y = max(1, int(np.ceil((n + 1) / 24)))
    top = ax.secondary_xaxis("top")
    ti = np.arange(3, m - 2, step_x)
    top_labels = [_knot_label(mesh.s_knots[i]) for i in ti]
    crowded = sum(len(x) for x in top_labels) > 2.5 * len(top_labels) and len(ti) > 4
    top.set_xticks(ti, top_labels, fontsize=_font(ax, 7),
                   rotation=90 if crowded else 0)
    top.set_xlabel("s knot value", fontsize=tick_size)
    right = ax.secondary_yaxis("right")
    tj_ = np.arange(3, n - 2, step_y)
    right.set_yticks(tj_, [_knot_label(mesh.t_knots[j]) for j in tj_],
                     fontsize=_font(ax, 7))
    right.set_ylabel("t knot value", fontsize=tick_size)
    top.xaxis.labelpad = right.yaxis.labelpad = 4 * k
    for sec in (top, right):
        sec.tick_params(length=3.5 * k, width=0.8 * k, pad=3.5 * k)
        for spine in sec.spines.values():
            spine.set_visible(False)


def _parameter_axes(ax, mesh, compact, label_size) -> None:
    """Parameter space: equal aspect unless the domain is very long and thin."""
    from matplotlib.ticker import MaxNLocator
    (s0, s1), (t0, t1) = mesh.domain
    w, h = float(s1 - s0), float(t1 - t0)
    if w > 0 and h > 0 and 0.2 <= w / h <= 5:
        ax.set_aspect("equal")
    if not compact:
        ax.set_xlabel("s", fontsize=label_size)
        ax.set_ylabel("t", fontsize=label_size)
    ax.xaxis.set_major_locator(MaxNLocator(nbins="auto"))
    ax.yaxis.set_major_locator(MaxNLocator(nbins="auto"))


def plot_before_after(before, after, removed=(), added=(), path=None, *, space: str = "index",
                      titles=None, size=(1400, 720), dpi: int = 100):
    """Two pre-images side by side (e.g. before and after control point removal).

    Parameters
    ----------
    before, after : TSpline or TMesh
    removed : sequence of Anchor or (i, j)
        Highlighted in ``before`` (index pairs of the ``before`` mesh).
    added : sequence of Anchor or (i, j)
        Highlighted in ``after`` (index pairs of the ``after`` mesh).
    path : str or os.PathLike, optional
        Write the figure (format by extension: png, svg, pdf).
    space : {"index", "parameter"}
    titles : pair of str, optional
    size : (width, height) in pixels
    dpi : int

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _new_figure(size, dpi)
    ax0, ax1 = fig.subplots(1, 2)
    mb, _ = _split(before)
    ma, _ = _split(after)
    if titles is None:
        titles = (f"before: {len(mb.anchor_indices)} control points",
                  f"after: {len(ma.anchor_indices)} control points")
    plot_preimage(before, ax0, space, highlight_removed=removed, title=titles[0], legend=False)
    plot_preimage(after, ax1, space, highlight_added=added, title=titles[1], legend=False)
    _same_box(ax0, ax1)
    seen: dict[str, object] = {}
    for ax in (ax0, ax1):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label.startswith("anchors"):
                label = "anchors (control points)"
            seen.setdefault(label, handle)
    if not _compact(ax0):
        fig.legend(list(seen.values()), list(seen.keys()), loc="outside lower center", ncol=5,
                   fontsize=_font(ax0, 8), frameon=False, handlelength=1.6,
                   columnspacing=1.4)
    fig.set_layout_engine("constrained")
    _declutter(fig)
    if path is not None:
        _save(fig, path, dpi)
    return fig


def _same_box(*axes) -> None:
    """Draw the panels at one scale in boxes of one shape (the same height and width):
    every panel spans the largest width and height, from its own lower-left corner, so
    that index lines of the same number line up across the panels."""
    width = max(abs(np.subtract(*ax.get_xlim())) for ax in axes)
    height = max(abs(np.subtract(*ax.get_ylim())) for ax in axes)
    for ax in axes:
        x0, y0 = ax.get_xlim()[0], ax.get_ylim()[0]
        ax.set_xlim(x0, x0 + width)
        ax.set_ylim(y0, y0 + height)
        ax.set_box_aspect(height / width)


def _control_net(mesh):
    """Pairs of control point rows joined by T-mesh edges (consecutive anchors on a segment)."""
    anc = mesh.anchor_indices
    pos = {(i, j): k for k, (i, j) in enumerate(anc.tolist())}
    by_row: dict[int, list[int]] = {}
    by_col: dict[int, list[int]] = {}
    for i, j in anc.tolist():
        by_row.setdefault(j, []).append(i)
        by_col.setdefault(i, []).append(j)
    pairs = []
    for j, i0, i1 in mesh.horizontal.tolist():
        on = sorted(i for i in by_row.get(j, ()) if i0 <= i <= i1)
        pairs += [(pos[a, j], pos[b, j]) for a, b in zip(on, on[1:])]
    for i, j0, j1 in mesh.vertical.tolist():
        on = sorted(j for j in by_col.get(i, ()) if j0 <= j <= j1)
        pairs += [(pos[i, a], pos[i, b]) for a, b in zip(on, on[1:])]
    return pairs


def plot_surface(surface, ax=None, control_net: bool = True, *, resolution: int | None = None,
                 color: str = "#8fb8de", title: str | None = None, elev: float = 28,
                 azim: float = -58):
    """Shaded 3D picture of a surface, optionally with its control net.

    Parameters
    ----------
    surface : TSpline
        Dimension 1 to 3 (padded with zeros).
    ax : matplotlib 3D Axes, optional
    control_net : bool
        Draw the control points and the T-mesh edges joining them.
    resolution : int, optional
        Subdivisions per Bézier element (:func:`tsplines.export.tessellate`); default
        between 2 and 6 so that the picture has at most about 20 000 triangles.
    color : str
        Base colour of the surface (shaded by the light direction).
    title : str, optional
    elev, azim : float
        View angles.

    Returns
    -------
    matplotlib Axes (3D)
    """
    from .export.tessellation import tessellate
    mesh_t, surface = _split(surface)
    if surface is None:
        from .errors import GeometryError
        raise GeometryError("plot_surface needs a TSpline (a TMesh has no geometry)")
    if ax is None:
        ax = _new_figure((800, 700)).add_subplot(projection="3d")
    _mpl()
    from matplotlib.colors import LightSource, to_rgb
    from matplotlib.ticker import MaxNLocator
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    k = _scale(ax)
    compact = _compact(ax)

    if resolution is None:
        from .bezier import bezier_extraction
        n_el = len(bezier_extraction(surface).elements)
        resolution = int(max(2, min(6, np.sqrt(10_000 / max(1, n_el)))))
    tri = tessellate(surface, resolution)
    pts, tris = tri.points, tri.triangles
    # smooth shading: the mean of the vertex normals of each triangle, two-sided light
    fn = tri.normals[tris].mean(axis=1)
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    light = LightSource(azdeg=315, altdeg=50)
    ldir = np.array(light.direction)
    shade = np.abs(fn @ ldir)
    base = np.array(to_rgb(color))
    rgb = np.clip(base[None, :] * (0.35 + 0.65 * shade[:, None]), 0, 1)
    poly = Poly3DCollection(pts[tris], facecolors=rgb, edgecolors="none", linewidths=0,
                            antialiased=False, zorder=1)
    ax.add_collection3d(poly)
    cloud = [pts]
    if control_net:
        cp = surface.control_points
        cp3 = np.hstack([cp, np.zeros((len(cp), max(0, 3 - cp.shape[1])))])[:, :3]
        pairs = _control_net(mesh_t)
        if pairs:
            ax.add_collection3d(Line3DCollection(cp3[np.array(pairs)], colors="#333333",
                                                 linewidths=0.8 * k, alpha=0.8,
                                                 label="control net"))
        ax.scatter(cp3[:, 0], cp3[:, 1], cp3[:, 2], s=10 * k * k, color=_REMOVED,
                   depthshade=False, label=f"control points ({len(cp3)})")
        cloud.append(cp3)
        if not compact:
            ax.legend(loc="upper left", fontsize=_font(ax, 8), frameon=False)
    allp = np.vstack(cloud)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = hi - lo
    # equal scale on the three axes: the box has the data's proportions (a flat direction
    # gets a sliver, 1e-3 of the largest span, so that the box stays three-dimensional)
    top = span.max() if span.max() > 0 else 1.0
    span = np.maximum(span, 1e-3 * top)
    ax.set_xlim(lo[0], lo[0] + span[0])
    ax.set_ylim(lo[1], lo[1] + span[1])
    ax.set_zlim(lo[2], lo[2] + span[2])
    ax.set_box_aspect(tuple(span / top))
    ax.view_init(elev=elev, azim=azim)
    tick_size = _font(ax, 7)
    if compact:
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
    else:
        ax.set_xlabel("x", fontsize=_font(ax, 8))
        ax.set_ylabel("y", fontsize=_font(ax, 8))
        ax.set_zlabel("z", fontsize=_font(ax, 8))
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.labelpad = 9 * k
        for axis, share in zip((ax.xaxis, ax.yaxis, ax.zaxis), span / top):
            pixels = k * ax.figure.dpi / 100.0  # the panel against the default picture
            # few ticks, none at the ends, where the three axes meet
            axis.set_major_locator(MaxNLocator(nbins=max(1, int(round(5 * share * pixels))),
                                               prune="both"))
    ax.tick_params(labelsize=tick_size, pad=2 * k)
    if title is None:
        title = (f"T-spline surface: {len(surface)} control points, "
                 f"{tri.n_triangles} triangles")
    ax.set_title(title, fontsize=_font(ax, 10))
    return ax


_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def _save(fig, path, dpi):
    from .errors import WriteError
    from .atomic import atomic_path
    ext = Path(os.fspath(path)).suffix.lower()
    fmt = _FORMATS.get(ext)
    if fmt is None:
        raise WriteError(f"cannot write {os.fspath(path)}: unknown picture format {ext!r} "
                         "(use .png, .svg or .pdf)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)


def plot(obj: TSpline | TMesh, path: str | os.PathLike[str] | None = None, kind: str = "preimage",
         size: tuple[int, int] = (800, 720), dpi: int = 100, **kwargs: Any) -> Figure:
    """Make a picture of a T-spline or T-mesh, optionally writing it to a file.

    Parameters
    ----------
    obj : TSpline or TMesh
    path : str or os.PathLike, optional
        Write PNG, SVG or PDF (by the extension); the PNG has exactly ``size`` pixels.
    kind : {"preimage", "surface"}
        :func:`plot_preimage` or :func:`plot_surface` (the latter needs a TSpline).
    size : (width, height)
        In pixels.
    dpi : int
    **kwargs
        Passed to :func:`plot_preimage` / :func:`plot_surface`.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    TSplineError
        Unknown ``kind`` or size; :class:`~tsplines.WriteError` for an unwritable path.
    """
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise TSplineError(f"size must be (width, height) in pixels, got {size!r}") from None
    if w < 50 or h < 50 or dpi <= 0:
        raise TSplineError(f"size {size!r} (pixels) or dpi {dpi!r} too small")
    fig = _new_figure((w, h), dpi)
    if kind == "preimage":
        ax = fig.add_subplot()
        plot_preimage(obj, ax, **kwargs)
        fig.set_layout_engine("constrained")
    elif kind == "surface":
        ax = fig.add_subplot(projection="3d")
        plot_surface(obj, ax, **kwargs)
        _fit_inside(fig, ax)
    else:
        raise TSplineError(f"kind must be 'preimage' or 'surface', got {kind!r}")
    _declutter(fig)
    if path is not None:
        _save(fig, path, dpi)
    return fig
