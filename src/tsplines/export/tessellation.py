"""Crack-free triangulation of a T-spline surface over its Bézier elements.

Each Bézier element (:mod:`tsplines.bezier`) is sampled on a regular ``n x n`` grid of its
own. Along every element edge the vertices are the union of the edge samples of *all*
elements whose boundary lies on that stretch of the line, plus every element corner on it
(T-junctions included), so two neighbouring elements use exactly the same vertices on
their shared edge. Vertices are keyed by their exact parameters (``Fraction`` pairs): same
parameter, same vertex. The interior of an element is a regular grid split into triangles;
the ring between the grid and the element boundary is zipped side by side (every triangle
has two vertices on one of two parallel lines), so any number of extra boundary vertices
is accepted. Triangles are counter-clockwise in parameter space, i.e. their geometric
normal points along ``dP/ds x dP/dt``.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..bezier import bezier_extraction
from ..errors import GeometryError

__all__ = ["TriangleMesh", "tessellate"]


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """A triangle mesh of a surface.

    Attributes
    ----------
    params : ndarray, shape (n, 2)
        Parameters ``(s, t)`` of the vertices.
    points : ndarray, shape (n, 3)
        Vertex positions (surfaces of dimension 1 or 2 are padded with zeros).
    normals : ndarray, shape (n, 3)
        Unit vertex normals (``surface.normals``; where the tangent plane degenerates the
        normalised sum of the incident triangle normals is used instead).
    triangles : ndarray of int, shape (m, 3)
        Vertex indices, counter-clockwise in parameter space.
    element : ndarray of int, shape (m,)
        The Bézier element of each triangle.
    """

    params: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray
    element: np.ndarray

    @property
    def n_vertices(self) -> int:
        return len(self.points)

    @property
    def n_triangles(self) -> int:
        return len(self.triangles)

    def face_normals(self) -> np.ndarray:
        """Unit geometric normals of the triangles, shape (m, 3) (NaN where degenerate)."""
        return _face_normals(self.points, self.triangles)

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Unique undirected edges ``(k, 2)`` (sorted pairs) and how many triangles use each."""
        tri = self.triangles
        e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        e.sort(axis=1)
        return np.unique(e, axis=0, return_counts=True)


def _face_normals(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0, n / length, np.nan)


def _zip(outer: list[int], inner: list[int], along_o: list, along_i: list, out: list) -> None:
    """Triangulate the strip between two chains on parallel lines (both in traversal order,
    the inner chain to the left of the outer one)."""
    o = i = 0
    while o < len(outer) - 1 or i < len(inner) - 1:
        if i == len(inner) - 1 or (o < len(outer) - 1 and along_o[o + 1] <= along_i[i + 1]):
            out.append((outer[o], outer[o + 1], inner[i]))
            o += 1
        else:
            out.append((outer[o], inner[i + 1], inner[i]))
            i += 1


def tessellate(surface, resolution: int = 4, *, extraction=None) -> TriangleMesh:
    """Triangulate ``surface`` without cracks at T-junctions.

    Parameters
    ----------
    surface : TSpline
        The surface; dimension 1 to 3 (lower dimensions are padded with zeros).
    resolution : int, optional
        Subdivisions of every element edge (>= 1); each element gets about
        ``2 * resolution**2`` triangles plus two per extra edge vertex.
    extraction : BezierExtraction, optional
        Reuse an existing :func:`~tsplines.bezier.bezier_extraction` of the surface.

    Returns
    -------
    TriangleMesh

    Raises
    ------
    GeometryError
        If ``resolution`` is not a positive integer or the surface has more than 3
        coordinates.
    """
    if (isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer))
            or resolution < 1):
        raise GeometryError(f"tessellate: resolution must be a positive integer, "
                            f"got {resolution!r}")
    if surface.dim > 3:
        raise GeometryError(f"tessellate: a surface of dimension {surface.dim} cannot be "
                            "triangulated in 3D")
    n = int(resolution)
    ext = bezier_extraction(surface) if extraction is None else extraction
    fr = [Fraction(a, n) for a in range(n + 1)]
    line_h, line_v = _edge_samples(ext.elements, fr)
    vertices = _Vertices()
    tris: list[tuple[int, int, int]] = []
    owner: list[int] = []
    for e in ext.elements:
        start = len(tris)
        _element_triangles(e, fr, line_h, line_v, vertices.id, tris)
        owner += [e.index] * (len(tris) - start)

    params = np.array([[float(s), float(t)] for s, t in vertices.keys]).reshape(-1, 2)
    (d0, d1), (e0, e1) = surface.domain
    params[:, 0] = np.clip(params[:, 0], float(d0), float(d1))
    params[:, 1] = np.clip(params[:, 1], float(e0), float(e1))
    tri = np.array(tris, dtype=np.int64).reshape(-1, 3)
    pts = surface.evaluate(params)
    if surface.dim < 3:
        pts = np.hstack([pts, np.zeros((len(pts), 3 - surface.dim))])
    nrm = _vertex_normals(surface, params, pts, tri)
    for arr in (params, pts, nrm, tri):
        arr.flags.writeable = False
    elem = np.array(owner, dtype=np.int64)
    elem.flags.writeable = False
    return TriangleMesh(params, pts, nrm, tri, elem)


def _edge_samples(elements, fr):
    """The sorted edge samples on every horizontal (t = const) and vertical (s = const)
    line, from all elements with a side on it."""
    on_h: dict[Fraction, set] = {}
    on_v: dict[Fraction, set] = {}
    for e in elements:
        (s0, s1), (t0, t1) = e.s, e.t
        ss = [s0 + (s1 - s0) * x for x in fr]
        tt = [t0 + (t1 - t0) * x for x in fr]
        on_h.setdefault(t0, set()).update(ss)
        on_h.setdefault(t1, set()).update(ss)
        on_v.setdefault(s0, set()).update(tt)
        on_v.setdefault(s1, set()).update(tt)
    line_h = {k: sorted(v) for k, v in on_h.items()}
    line_v = {k: sorted(v) for k, v in on_v.items()}
    return line_h, line_v


class _Vertices:
    """Vertex numbers by exact parameters: same parameters, same vertex."""

    def __init__(self):
        self.index: dict[tuple[Fraction, Fraction], int] = {}
        self.keys: list[tuple[Fraction, Fraction]] = []

    def id(self, s, t) -> int:
        k = (s, t)
        v = self.index.get(k)
        if v is None:
            v = self.index[k] = len(self.keys)
            self.keys.append(k)
        return v


def _between(line, lo, hi):
    return line[bisect_left(line, lo):bisect_right(line, hi)]


def _element_triangles(e, fr, line_h, line_v, vid, tris: list) -> None:
    """Append the triangles of element ``e``: its inner grid, and the ring zipped between
    the grid and the element's boundary vertices (all edge samples on its sides)."""
    n = len(fr) - 1
    (s0, s1), (t0, t1) = e.s, e.t
    bottom = _between(line_h[t0], s0, s1)
    top = _between(line_h[t1], s0, s1)[::-1]
    right = _between(line_v[s1], t0, t1)
    left = _between(line_v[s0], t0, t1)[::-1]
    if n >= 2:
        inner_b, inner_r, inner_t, inner_l = _inner_grid(e, fr, vid, tris)
    else:
        c = ((s0 + s1) / 2, (t0 + t1) / 2)
        inner_b = inner_r = inner_t = inner_l = [c]
    sides = (
        ([(x, t0) for x in bottom], inner_b, lambda p: p[0]),
        ([(s1, y) for y in right], inner_r, lambda p: p[1]),
        ([(x, t1) for x in top], inner_t, lambda p: -p[0]),
        ([(s0, y) for y in left], inner_l, lambda p: -p[1]),
    )
    for outer, inner, along in sides:
        _zip([vid(*p) for p in outer], [vid(*p) for p in inner],
             [along(p) for p in outer], [along(p) for p in inner], tris)


def _inner_grid(e, fr, vid, tris: list):
    """Append the triangles of element ``e``'s inner grid (samples 1..n-1 both ways); return
    the grid's bottom, right, top and left chains, counter-clockwise."""
    n = len(fr) - 1
    (s0, s1), (t0, t1) = e.s, e.t
    gs = [s0 + (s1 - s0) * x for x in fr]
    gt = [t0 + (t1 - t0) * x for x in fr]
    grid = {(a, b): vid(gs[a], gt[b]) for a in range(1, n) for b in range(1, n)}
    for a in range(1, n - 1):
        for b in range(1, n - 1):
            p00, p10 = grid[a, b], grid[a + 1, b]
            p01, p11 = grid[a, b + 1], grid[a + 1, b + 1]
            tris += [(p00, p10, p11), (p00, p11, p01)]
    rng = range(1, n)
    return ([(gs[a], gt[1]) for a in rng], [(gs[n - 1], gt[b]) for b in rng],
            [(gs[a], gt[n - 1]) for a in reversed(rng)], [(gs[1], gt[b]) for b in reversed(rng)])


def _vertex_normals(surface, params, pts, tri):
    """``surface.normals`` (``+z`` below dimension 3); where the tangent plane degenerates,
    the normalised sum of the incident triangle normals."""
    if surface.dim == 3:
        nrm = surface.normals(params)
    else:
        nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    bad = ~np.isfinite(nrm).all(axis=1)
    if bad.any():
        fn = np.nan_to_num(_face_normals(pts, tri))
        acc = np.zeros_like(pts)
        for k in range(3):
            np.add.at(acc, tri[:, k], fn)
        length = np.linalg.norm(acc, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            fix = np.where(length > 0, acc / length, [[0.0, 0.0, 1.0]])
        nrm = np.where(bad[:, None], fix, nrm)
    return nrm
