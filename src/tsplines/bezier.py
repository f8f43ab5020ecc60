"""Bézier extraction per element (docs/theory.md section 8).

The *Bézier elements* of a T-spline are the faces of the extended T-mesh: every interior
T-junction is extended by its face and edge extension (docs/theory.md section 3,
:meth:`TMesh.extensions`), and the faces of the resulting mesh with positive area in
parameter space are the elements (faces of zero width or height, from repeated knots, are
skipped). On each element every blending function is one polynomial,

    B_A(s, t) = sum_{p, q} C_A^e[4 q + p] b_p(u) b_q(v),

where ``b_p`` are the cubic Bernstein polynomials in the element's local coordinates
``u = (s - s0) / (s1 - s0)``, ``v = (t - t0) / (t1 - t0)`` (the same polynomials as on
(-1, 1) after the affine change of variable) and ``u`` runs fastest. The row
``C_A^e = kron(row_t, row_s)`` is the Kronecker product of two 1D rows, each found exactly
(:class:`fractions.Fraction`) by inserting both element boundaries into the function's knot
quintuple up to multiplicity 3 (:func:`extraction_row`). In homogeneous form the element's
Bézier control points are ``(C^e)^T P``.

Non-analysis-suitable meshes
----------------------------
On an analysis-suitable mesh every face of the extended mesh is a polynomial element for
every function. On a non-AS mesh a function may have a knot line inside an extended face
(for instance when a T-junction extension stops at a line that another function's knot
vector skips). :func:`bezier_extraction` checks every function on every face; a face cut
by a knot line of a function whose support meets it is split along all such knot values
(one split is enough: the sub-rectangles meet only a subset of the functions and contain
none of their knots). Split elements have ``split=True``; :attr:`BezierExtraction.n_split`
counts the faces that needed it.

Examples
--------
>>> import tsplines
>>> from tsplines.bezier import bezier_extraction
>>> surface = tsplines.testing.random_tspline(seed=3)
>>> ext = bezier_extraction(surface)
>>> sum(e.area for e in ext.elements) == 1
True
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from .bspline import refine
from .errors import DomainError, GeometryError, InternalError, TMeshError
from .mesh_arrays import unit_edges
from .tmesh import TMesh

__all__ = [
    "BezierElement", "BezierExtraction", "bernstein", "bezier_extraction", "extended_tmesh",
    "extraction_row",
]

_ZERO, _ONE = Fraction(0), Fraction(1)


# ---------------------------------------------------------------- 1D exact extraction
def extraction_row(knots: Sequence, a, b) -> tuple[Fraction, Fraction, Fraction, Fraction]:
    """Exact Bernstein coefficients of ``N[knots]`` restricted to the interval ``[a, b]``.

    Parameters
    ----------
    knots : sequence of 5 exact knot values (``Fraction`` or ``int``)
        Non-decreasing knot quintuple of a cubic B-spline.
    a, b : exact values
        The element interval, ``a < b``; it must lie inside ``[knots[0], knots[4]]`` and
        contain no knot in its interior.

    Returns
    -------
    tuple of 4 Fractions
        ``c`` with ``N[knots](s) = sum_p c[p] b_p((s - a) / (b - a))`` on ``[a, b]``.

    Notes
    -----
    Both boundaries are inserted (docs/theory.md section 4, :func:`tsplines.bspline.refine`) until
    each has multiplicity 3 in the refined knot vector (a boundary equal to the first or
    last knot cannot be inserted and needs no insertion). Afterwards the refined B-splines
    whose support contains ``[a, b]`` have knots ``[x, a, a, a, b]``, ``[a, a, a, b, b]``,
    ``[a, a, b, b, b]``, ``[a, b, b, b, y]``: on ``[a, b]`` these are the Bernstein
    polynomials ``b_0 .. b_3``, so their coefficients form the row.

    Examples
    --------
    >>> [str(c) for c in extraction_row([0, 1, 2, 3, 4], 1, 2)]
    ['1/6', '1/3', '2/3', '2/3']
    """
    s = tuple(Fraction(k) for k in knots)
    a, b = Fraction(a), Fraction(b)
    if len(s) != 5 or any(s[k + 1] < s[k] for k in range(4)):
        raise GeometryError(f"extraction_row: knots {[str(k) for k in s]} must be 5 "
                            "non-decreasing values")
    if not (s[0] <= a < b <= s[4]):
        raise DomainError(f"extraction_row: interval [{a}, {b}] is not a non-empty interval "
                          f"inside the support [{s[0]}, {s[4]}]")
    if any(a < k < b for k in s):
        raise DomainError(f"extraction_row: interval [{a}, {b}] contains a knot of "
                          f"{[str(k) for k in s]} in its interior")
    terms: dict[tuple, Fraction] = {s: _ONE}
    for value in (a, b):
        if not s[0] < value < s[4]:
            continue
        for _ in range(3 - s.count(value)):
            new: dict[tuple, Fraction] = {}
            for q, c in terms.items():
                if q[0] < value < q[4]:
                    for coef, part in refine(q, value):
                        new[part] = new.get(part, _ZERO) + c * coef
                else:
                    new[q] = new.get(q, _ZERO) + c
            terms = new
    row = [_ZERO] * 4
    for q, c in terms.items():
        if any(q[r] == a and q[r + 1] == b for r in range(4)):
            row[4 - sum(1 for k in q if k <= a)] += c
    return tuple(row)


def bernstein(x, *, derivative: bool = False):
    """Cubic Bernstein polynomials at ``x`` in [0, 1], shape ``x.shape + (4,)``."""
    x = np.asarray(x, dtype=np.float64)
    y = 1.0 - x
    b = np.stack([y ** 3, 3 * x * y * y, 3 * x * x * y, x ** 3], axis=-1)
    if not derivative:
        return b
    d = np.stack([-3 * y * y, 3 * y * y - 6 * x * y, 6 * x * y - 3 * x * x, 3 * x * x], axis=-1)
    return b, d


# ---------------------------------------------------------------- elements
@dataclass(frozen=True, eq=False)
class BezierElement:
    """One Bézier element: a rectangle of parameter space on which every blending function
    is a single bicubic polynomial.

    Attributes
    ----------
    index : int
        Position in :attr:`BezierExtraction.elements`.
    s, t : tuple of 2 Fractions
        Exact parameter ranges ``(s0, s1)`` and ``(t0, t1)``.
    face : tuple of 4 ints
        ``(i0, i1, j0, j1)``: the face of the extended T-mesh (index space) holding the
        element; the element *is* that face unless ``split``.
    functions : tuple of int
        Control point rows (anchor positions) of the blending functions that do not vanish
        on the element, increasing.
    rows_s, rows_t : tuple of 4-tuples of Fractions
        Exact 1D extraction rows of each function, in the order of ``functions``.
    split : bool
        ``True`` when the face was cut further because a function had a knot inside it
        (only on non-analysis-suitable meshes).
    """

    index: int
    s: tuple[Fraction, Fraction]
    t: tuple[Fraction, Fraction]
    face: tuple[int, int, int, int]
    functions: tuple[int, ...]
    rows_s: tuple[tuple[Fraction, ...], ...] = field(repr=False)
    rows_t: tuple[tuple[Fraction, ...], ...] = field(repr=False)
    split: bool = False

    @property
    def area(self) -> Fraction:
        """Exact area in parameter space."""
        return (self.s[1] - self.s[0]) * (self.t[1] - self.t[0])

    @property
    def corners(self) -> tuple[tuple[Fraction, Fraction], ...]:
        """Exact corners, counter-clockwise from ``(s0, t0)``."""
        (s0, s1), (t0, t1) = self.s, self.t
        return ((s0, t0), (s1, t0), (s1, t1), (s0, t1))

    @cached_property
    def matrix(self) -> np.ndarray:
        """Extraction operator ``C^e``, shape (n_functions, 16), ``u`` fastest: column
        ``4 q + p`` multiplies ``b_p(u) b_q(v)``. Each entry is the exact product rounded
        once to float64. Read-only."""
        out = np.array([[float(c) for c in row] for row in self.exact_matrix()],
                       dtype=np.float64).reshape(-1, 16)
        out.flags.writeable = False
        return out

    def exact_matrix(self) -> list[list[Fraction]]:
        """``C^e`` with exact entries (list of rows of 16 Fractions, ``u`` fastest)."""
        return [[ct * cs for ct in rt for cs in rs] for rs, rt in zip(self.rows_s, self.rows_t)]

    def to_local(self, params) -> np.ndarray:
        """Local coordinates ``(u, v)`` in [0, 1]^2 of parameters ``(s, t)``, shape (..., 2)."""
        p = np.asarray(params, dtype=np.float64)
        lo = np.array([float(self.s[0]), float(self.t[0])])
        hi = np.array([float(self.s[1]), float(self.t[1])])
        return (p - lo) / (hi - lo)

    def to_parameter(self, local) -> np.ndarray:
        """Parameters ``(s, t)`` of local coordinates ``(u, v)`` in [0, 1]^2, shape (..., 2)."""
        x = np.asarray(local, dtype=np.float64)
        lo = np.array([float(self.s[0]), float(self.t[0])])
        hi = np.array([float(self.s[1]), float(self.t[1])])
        return lo + x * (hi - lo)


_CACHE: "weakref.WeakKeyDictionary[TMesh, BezierExtraction]" = weakref.WeakKeyDictionary()


class BezierExtraction:
    """The Bézier elements of a T-mesh (see the module docstring).

    Use :func:`bezier_extraction` to build (and cache) one.

    Attributes
    ----------
    tmesh : TMesh
        The original T-mesh.
    extended : TMesh
        The extended T-mesh (all interior T-junction extensions added as edges).
    elements : tuple of BezierElement
        Sorted by ``(t0, s0)``.
    n_split : int
        Number of extended faces that had to be split (0 on AS meshes).
    """

    def __init__(self, tmesh: TMesh, extended: TMesh, elements, n_split: int):
        self.tmesh = tmesh
        self.extended = extended
        self.elements = tuple(elements)
        self.n_split = n_split

    def __len__(self) -> int:
        return len(self.elements)

    def __iter__(self):
        return iter(self.elements)

    def __repr__(self) -> str:
        return (f"BezierExtraction({len(self.elements)} elements, {self.n_split} faces split, "
                f"{len(self.tmesh.anchor_indices)} functions)")

    # ------------------------------------------------------------ per-surface data
    def _check_surface(self, surface) -> None:
        if getattr(surface, "tmesh", None) is None or surface.tmesh != self.tmesh:
            raise GeometryError("the surface's T-mesh is not the T-mesh of this Bézier "
                                "extraction")

    def bezier_points(self, surface) -> np.ndarray:
        """Homogeneous Bézier control points ``(C^e)^T P`` of every element.

        Returns
        -------
        ndarray, shape (n_elements, 16, dim + 1)
            Entry ``[e, 4 q + p]`` is the point of Bernstein pair ``b_p(u) b_q(v)``
            (``u`` fastest), as ``(w x, w y, ..., w)``.
        """
        self._check_surface(surface)
        hom = surface.homogeneous_control_points
        out = np.empty((len(self.elements), 16, hom.shape[1]))
        for k, e in enumerate(self.elements):
            out[k] = e.matrix.T @ hom[list(e.functions)]
        return out

    def element_at(self, params) -> np.ndarray:
        """Index of the element holding each parameter ``(s, t)`` (shape (..., 2)).

        On a shared boundary the element to the right (above) is chosen, as
        :meth:`TSpline.evaluate` does; on the domain's upper boundary the last one.
        """
        p = np.asarray(params, dtype=np.float64)
        lead = p.shape[:-1]
        p = p.reshape(-1, 2)
        out = np.full(len(p), -1, dtype=np.int64)
        box = self._boxes
        (s0, s1), (t0, t1) = self.tmesh.domain
        smax, tmax = float(s1), float(t1)
        for k in range(len(p)):
            s, t = p[k]
            ok_s = (box[:, 0] <= s) & ((s < box[:, 1]) | ((box[:, 1] == smax) & (s == smax)))
            ok_t = (box[:, 2] <= t) & ((t < box[:, 3]) | ((box[:, 3] == tmax) & (t == tmax)))
            hit = np.flatnonzero(ok_s & ok_t)
            if len(hit) == 0:
                raise DomainError(f"parameter #{k} = {(float(s), float(t))} lies in no element "
                                  f"of the domain [{s0}, {s1}] x [{t0}, {t1}]")
            out[k] = hit[0]
        return out.reshape(lead)

    @cached_property
    def _boxes(self) -> np.ndarray:
        return np.array([[float(e.s[0]), float(e.s[1]), float(e.t[0]), float(e.t[1])]
                         for e in self.elements]).reshape(-1, 4)

    def evaluate(self, surface, params) -> np.ndarray:
        """Evaluate ``surface`` through its element Bézier patches at ``params`` (..., 2).

        An independent path to :meth:`TSpline.evaluate` (used to test the extraction).
        """
        p = np.asarray(params, dtype=np.float64)
        lead = p.shape[:-1]
        p = p.reshape(-1, 2)
        elem = self.element_at(p)
        q = self.bezier_points(surface)
        box = self._boxes[elem]
        u = (p[:, 0] - box[:, 0]) / (box[:, 1] - box[:, 0])
        v = (p[:, 1] - box[:, 2]) / (box[:, 3] - box[:, 2])
        bb = (bernstein(v)[:, :, None] * bernstein(u)[:, None, :]).reshape(-1, 16)
        h = np.einsum("nk,nkc->nc", bb, q[elem])
        return (h[:, :-1] / h[:, -1:]).reshape(lead + (surface.dim,))


# ---------------------------------------------------------------- construction
def extended_tmesh(tmesh: TMesh) -> TMesh:
    """The T-mesh with every interior T-junction's face and edge extension added as edges."""
    ext = tmesh.extensions()
    h = [(e.line, e.start, e.stop) for e in ext if e.direction == "s" and e.start != e.stop]
    v = [(e.line, e.start, e.stop) for e in ext if e.direction == "t" and e.start != e.stop]
    if not h and not v:
        return tmesh
    return tmesh.with_segments(horizontal=h, vertical=v)


def _value_ranks(knots) -> np.ndarray:
    """Rank of each knot's value among the distinct values (exact)."""
    distinct = sorted(set(knots))
    pos = {v: k for k, v in enumerate(distinct)}
    return np.array([pos[v] for v in knots], dtype=np.int64)


def _faces(mesh: TMesh) -> np.ndarray:
    """Faces of a T-mesh as index boxes ``(i0, i1, j0, j1)``, shape (n, 4)."""
    m, n = mesh.M, mesh.N
    vpres = np.zeros((m + 1, n), dtype=bool)  # vertical unit edge (i, j)..(i, j+1)
    hpres = np.zeros((n + 1, m), dtype=bool)  # horizontal unit edge (i, j)..(i+1, j)
    vu, hu = unit_edges(mesh.vertical), unit_edges(mesh.horizontal)
    vpres[vu[:, 0], vu[:, 1]] = True
    hpres[hu[:, 0], hu[:, 1]] = True
    cell = np.arange(m * n).reshape(m, n)  # cell (a, b) = [a, a+1] x [b, b+1]
    # join (a, b)-(a+1, b) when vertical edge (a+1, b) is absent
    ja = ~vpres[1:m, :]
    jb = ~hpres[1:n, :].T  # (m, n-1): join (a, b)-(a, b+1) when horizontal (b+1, a) absent
    rows = np.concatenate([cell[:-1, :][ja], cell[:, :-1][jb]])
    cols = np.concatenate([cell[1:, :][ja], cell[:, 1:][jb]])
    from scipy.sparse.csgraph import connected_components  # loads scipy.sparse.linalg
    graph = sp.coo_array((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(m * n, m * n))
    ncomp, label = connected_components(graph, directed=False)
    a = np.repeat(np.arange(m), n)
    b = np.tile(np.arange(n), m)
    i0 = np.full(ncomp, m)
    j0 = np.full(ncomp, n)
    i1 = np.zeros(ncomp, dtype=np.int64)
    j1 = np.zeros(ncomp, dtype=np.int64)
    np.minimum.at(i0, label, a)
    np.minimum.at(j0, label, b)
    np.maximum.at(i1, label, a + 1)
    np.maximum.at(j1, label, b + 1)
    count = np.bincount(label, minlength=ncomp)
    bad = np.flatnonzero(count != (i1 - i0) * (j1 - j0))
    if len(bad):
        k = int(bad[0])
        raise TMeshError(f"the extended T-mesh has a non-rectangular face inside the index box "
                         f"columns {i0[k]}..{i1[k]}, rows {j0[k]}..{j1[k]}")
    return np.stack([i0, i1, j0, j1], axis=1)


def bezier_extraction(obj) -> BezierExtraction:
    """The Bézier elements and exact extraction rows of a T-spline or T-mesh.

    Parameters
    ----------
    obj : TSpline or TMesh
        The result depends on the T-mesh only; it is cached per (equal) T-mesh.

    Returns
    -------
    BezierExtraction

    Raises
    ------
    TMeshError
        If the T-mesh is invalid.
    """
    tmesh = obj if isinstance(obj, TMesh) else getattr(obj, "tmesh", None)
    if not isinstance(tmesh, TMesh):
        raise TMeshError(f"bezier_extraction needs a TSpline or a TMesh, not {type(obj).__name__}")
    hit = _CACHE.get(tmesh)
    if hit is not None:
        return hit
    tmesh.check()
    out = _build(tmesh)
    _CACHE[tmesh] = out
    return out


def _positive_faces(extended: TMesh, rs: np.ndarray, rt: np.ndarray):
    """The faces of the extended T-mesh with positive area: index boxes and value-rank
    boxes, each (n, 4)."""
    faces = _faces(extended)
    fr = np.stack([rs[faces[:, 0]], rs[faces[:, 1]], rt[faces[:, 2]], rt[faces[:, 3]]], axis=1)
    keep = (fr[:, 1] > fr[:, 0]) & (fr[:, 3] > fr[:, 2])
    return faces[keep], fr[keep]


def _sorted_ranks(knots) -> np.ndarray | None:
    """:func:`_value_ranks` of a nondecreasing knot vector by neighbour comparisons (no
    set of Fractions); ``None`` if it is not nondecreasing."""
    steps = []
    for a, b in zip(knots, knots[1:]):
        if b < a:
            return None
        steps.append(a < b)
    return np.concatenate([[0], np.cumsum(steps, dtype=np.int64)])


def _edge_grid(segs: np.ndarray, lines: int, length: int) -> np.ndarray:
    """Whether each unit edge ``(line, pos)`` (from ``pos`` to ``pos + 1``) is covered by a
    segment: bool (lines, length), by a difference array per line."""
    d = np.zeros((lines, length + 1), dtype=np.int32)
    if len(segs):
        np.add.at(d, (segs[:, 0], segs[:, 1]), 1)
        np.add.at(d, (segs[:, 0], segs[:, 2]), -1)
    return np.cumsum(d[:, :length], axis=1) > 0


def _rectangle_faces(mesh: TMesh):
    """:func:`_faces` without a graph, as grids over the cells ``(a, b)``: ``(corner,
    right, above)``, the faces being ``(a, right[a, b], b, above[a, b])`` for the cells
    with ``corner[a, b]``; ``None`` unless every face is a rectangle (then :func:`_faces`
    decides and reports).

    Each cell gets the box from the nearest edge on its left, right, below and above it
    (in its row and column). If every two neighbouring cells without an edge between
    them have the same box, each face is its cells' box: from any cell its row up to
    those edges and then each column up to its own (equal) box's edges are joined to it.
    Each face is then given by its lower-left cell."""
    m, n = mesh.M, mesh.N
    if m < 1 or n < 1:
        return None
    vert = _edge_grid(mesh.vertical, m + 1, n)  # (i, j)..(i, j+1)
    horz = _edge_grid(mesh.horizontal, n + 1, m)  # (i, j)..(i+1, j), indexed [j, i]
    vert[0], vert[m], horz[0], horz[n] = True, True, True, True  # no cell outside
    col = np.arange(m + 1, dtype=np.int32)[:, None]
    row = np.arange(n + 1, dtype=np.int32)[:, None]
    left = np.maximum.accumulate(np.where(vert, col, -1), axis=0)[:m]  # (m, n)
    right = np.minimum.accumulate(np.where(vert, col, m + 1)[::-1], axis=0)[::-1][1:]
    below = np.maximum.accumulate(np.where(horz, row, -1), axis=0)[:n].T  # (m, n)
    above = np.minimum.accumulate(np.where(horz, row, n + 1)[::-1], axis=0)[::-1][1:].T
    box = (left, right, below, above)
    joined_s = ~vert[1:m]  # cells (a, b) and (a + 1, b)
    joined_t = ~horz[1:n].T  # cells (a, b) and (a, b + 1)
    for x in box:
        if ((x[1:] != x[:-1]) & joined_s).any() or ((x[:, 1:] != x[:, :-1]) & joined_t).any():
            return None
    corner = (left == col[:m]) & (below == row[:n].T)
    return corner, right, above


def _positive_face_count(extended: TMesh, rs: np.ndarray, rt: np.ndarray) -> int:
    """``len(_positive_faces(...)[0])``."""
    grids = _rectangle_faces(extended)
    if grids is None:
        return len(_positive_faces(extended, rs, rt)[0])
    corner, right, above = grids
    m, n = corner.shape
    return int((corner & (rs.take(right) > rs[:m, None]) & (rt.take(above) > rt[None, :n])).sum())


def element_count(obj) -> int:
    """``len(bezier_extraction(obj))`` without the extraction: on an analysis-suitable
    T-mesh no face is split (docs/theory.md section 8), so the elements are the faces of
    positive area of the extended T-mesh; otherwise the faces are split as
    :func:`bezier_extraction` does, without its exact rows.

    Raises :class:`TMeshError` for an invalid T-mesh, like :func:`bezier_extraction`.
    """
    tmesh = obj if isinstance(obj, TMesh) else getattr(obj, "tmesh", None)
    if not isinstance(tmesh, TMesh):
        raise TMeshError(f"element_count needs a TSpline or a TMesh, not {type(obj).__name__}")
    hit = _CACHE.get(tmesh)
    if hit is not None:
        return len(hit)
    tmesh.check()
    if tmesh.is_analysis_suitable():
        rs, rt = _sorted_ranks(tmesh.s_knots), _sorted_ranks(tmesh.t_knots)
        if rs is not None and rt is not None:
            return _positive_face_count(extended_tmesh(tmesh), rs, rt)
    rs, rt = _value_ranks(tmesh.s_knots), _value_ranks(tmesh.t_knots)
    faces, fr = _positive_faces(extended_tmesh(tmesh), rs, rt)
    if tmesh.is_analysis_suitable():
        return len(fr)
    return len(_element_boxes(tmesh, faces, fr, rs, rt)[0])


def _element_boxes(tmesh: TMesh, faces, fr, rs, rt):
    """Elements as value-rank boxes: the faces, split where a function overlapping a face
    has a knot inside it. Returns ``(boxes, n_split)``, ``boxes`` a list of
    ``(rank box, face, split)``."""
    si, ti = tmesh.knot_indices()
    ks, kt = rs[si], rt[ti]  # (n, 5) knot value ranks of every function
    boxes: list[tuple[tuple[int, int, int, int], tuple[int, int, int, int], bool]] = []
    n_split = 0
    chunk = max(1, 4_000_000 // max(1, len(ks)))
    for c0 in range(0, len(fr), chunk):
        f = fr[c0:c0 + chunk]
        over = ((ks[None, :, 0] < f[:, None, 1]) & (ks[None, :, 4] > f[:, None, 0])
                & (kt[None, :, 0] < f[:, None, 3]) & (kt[None, :, 4] > f[:, None, 2]))
        for k in range(len(f)):
            a0, a1, b0, b1 = (int(x) for x in f[k])
            fn = np.flatnonzero(over[k])
            cut_s = np.unique(ks[fn][(ks[fn] > a0) & (ks[fn] < a1)])
            cut_t = np.unique(kt[fn][(kt[fn] > b0) & (kt[fn] < b1)])
            face = tuple(int(x) for x in faces[c0 + k])
            if len(cut_s) == 0 and len(cut_t) == 0:
                boxes.append(((a0, a1, b0, b1), face, False))
                continue
            n_split += 1
            gs = [a0, *cut_s.tolist(), a1]
            gt = [b0, *cut_t.tolist(), b1]
            for x in range(len(gs) - 1):
                for y in range(len(gt) - 1):
                    boxes.append(((gs[x], gs[x + 1], gt[y], gt[y + 1]), face, True))
    return boxes, n_split


def _build(tmesh: TMesh) -> BezierExtraction:
    S, T = tmesh.s_knots, tmesh.t_knots
    rs, rt = _value_ranks(S), _value_ranks(T)
    vs = sorted(set(S))
    vt = sorted(set(T))
    extended = extended_tmesh(tmesh)
    faces, fr = _positive_faces(extended, rs, rt)
    boxes, n_split = _element_boxes(tmesh, faces, fr, rs, rt)
    si, ti = tmesh.knot_indices()
    ks, kt = rs[si], rt[ti]
    chunk = max(1, 4_000_000 // max(1, len(ks)))
    boxes.sort(key=lambda item: (item[0][2], item[0][0]))
    if boxes:
        B = np.array([b for b, _, _ in boxes])
    else:
        B = np.empty((0, 4), dtype=np.int64)
    quint_s = [tuple(S[x] for x in row) for row in si.tolist()]
    quint_t = [tuple(T[x] for x in row) for row in ti.tolist()]
    cache_s: dict = {}
    cache_t: dict = {}
    elements = []
    for c0 in range(0, len(B), chunk):
        f = B[c0:c0 + chunk]
        over = ((ks[None, :, 0] < f[:, None, 1]) & (ks[None, :, 4] > f[:, None, 0])
                & (kt[None, :, 0] < f[:, None, 3]) & (kt[None, :, 4] > f[:, None, 2]))
        for k in range(len(f)):
            a0, a1, b0, b1 = (int(x) for x in f[k])
            fn = np.flatnonzero(over[k]).tolist()
            sa, sb, ta, tb = vs[a0], vs[a1], vt[b0], vt[b1]
            rows_s, rows_t = [], []
            for g in fn:
                key = (quint_s[g], sa, sb)
                row = cache_s.get(key)
                if row is None:
                    row = cache_s[key] = extraction_row(quint_s[g], sa, sb)
                rows_s.append(row)
                key = (quint_t[g], ta, tb)
                row = cache_t.get(key)
                if row is None:
                    row = cache_t[key] = extraction_row(quint_t[g], ta, tb)
                rows_t.append(row)
            _, face, split = boxes[c0 + k]
            elements.append(BezierElement(len(elements), (sa, sb), (ta, tb), face, tuple(fn),
                                          tuple(rows_s), tuple(rows_t), split))
    (d0, d1), (e0, e1) = tmesh.domain
    total = sum((e.area for e in elements), _ZERO)
    if total != (d1 - d0) * (e1 - e0):
        raise InternalError(f"Bézier elements cover an area of {total}, the domain "
                            f"[{d0}, {d1}] x [{e0}, {e1}] has {(d1 - d0) * (e1 - e0)}")
    return BezierExtraction(tmesh, extended, elements, n_split)
