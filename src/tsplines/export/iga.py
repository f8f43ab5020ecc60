"""The ``.iga`` Bézier extraction format of the Rhino T-spline plug-in (Scott, Hughes,
Sederberg, Sederberg, "An integrated approach to engineering design and analysis using the
Autodesk T-spline plugin for Rhino3d"), read by GeoPDEs, tIGAr and nligaStruct.

Layout written (one item per line, single spaces, no leading blanks, no comments, so that
the strictest readers, which index lines by position, accept it)::

    type surface                  (or "type plane" when every z is 0)
    nodeN <number of control points>
    elemN <number of Bézier elements>
    node x y z w                  (nodeN lines; Euclidean coordinates and the weight)
    belem <n> 3 3                 (per element: number of functions, degrees in u and v)
    <n 0-based control point ids>
    <n rows of 16 extraction coefficients, u running fastest>
    set <k> side Left_side <e> LEFT ...   (the four boundary sides, GeoPDEs' order:
    set <k> side Right_side ...            s = s_min, s = s_max, t = t_min, t = t_max;
    set <k> side Bottom_side ...           LEFT/RIGHT/BOTTOM/TOP is the element's side:
    set <k> side Top_side ...              xi = -1, xi = 1, eta = -1, eta = 1)

Element ``e`` restricted to it, function ``A = ids[a]`` is
``sum_{j, i} C[a, 4 j + i] b_i(xi) b_j(eta)`` with the cubic Bernstein polynomials ``b`` on
(-1, 1) in each direction, and the geometry is rational:
``x(xi, eta) = sum_a w_A x_A N_a / sum_a w_A N_a``. See ``docs/exports.md`` for the
conventions and where the public readers differ. The file carries no parameter ranges; the
elements are written in the order of :func:`tsplines.bezier.bezier_extraction`, whose
element ``e`` maps ``xi = 2 u - 1`` to ``s = s0 + u (s1 - s0)`` (likewise ``eta``, ``t``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from math import comb
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..bezier import bezier_extraction
from ..errors import DomainError, ReadError, UnsupportedModelError, WriteError

__all__ = ["IgaData", "IgaDomain", "IgaElement", "SIDE_SETS", "evaluate_iga", "read_iga",
           "write_iga"]

# the four boundary side sets written, in GeoPDEs' side order (drchlt_sides = [1 2 3 4]):
# (name, position in the element, which end of which parameter)
SIDE_SETS = (("Left_side", "LEFT", 0, 0), ("Right_side", "RIGHT", 0, 1),
             ("Bottom_side", "BOTTOM", 1, 0), ("Top_side", "TOP", 1, 1))
_SOLID_TYPES = ("volume", "thickened_surface")


def _num(x: float) -> str:
    x = float(x)
    if x == 0.0:
        return "0"
    if x == 1.0:
        return "1"
    return repr(x)


def write_iga(surface, path, *, sets: bool = True) -> None:
    """Write the Bézier extraction of ``surface`` as an ``.iga`` file.

    Parameters
    ----------
    surface : TSpline
        Dimension 2 or 3 (dimension 2 is written with ``z = 0``).
    path : str or os.PathLike
    sets : bool
        Write the side sets of the four boundary sides (:data:`SIDE_SETS`) after the
        elements (default).

    Raises
    ------
    WriteError
        Unwritable path, or a surface of dimension other than 2 or 3.
    """
    if surface.dim not in (2, 3):
        raise WriteError(f"cannot write {os.fspath(path)}: the .iga format holds 2D or 3D "
                         f"control points, this surface has dim={surface.dim}")
    ext = bezier_extraction(surface)
    cp = surface.control_points
    if surface.dim == 2:
        cp = np.hstack([cp, np.zeros((len(cp), 1))])
    kind = "plane" if np.all(cp[:, 2] == 0.0) else "surface"
    lines = [f"type {kind}", f"nodeN {len(cp)}", f"elemN {len(ext.elements)}"]
    for (x, y, z), w in zip(cp.tolist(), surface.weights.tolist()):
        lines.append(f"node {_num(x)} {_num(y)} {_num(z)} {_num(w)}")
    for e in ext.elements:
        lines.append(f"belem {len(e.functions)} 3 3")
        lines.append(" ".join(str(k) for k in e.functions))
        for row in e.matrix.tolist():
            lines.append(" ".join(_num(c) for c in row))
    if sets:
        (s_lo, s_hi), (t_lo, t_hi) = surface.tmesh.domain
        ends = ((s_lo, s_hi), (t_lo, t_hi))
        for set_name, position, axis, end in SIDE_SETS:
            value = ends[axis][end]
            on = [e.index for e in ext.elements if (e.s, e.t)[axis][end] == value]
            items = " ".join(f"{k} {position}" for k in on)
            lines.append(f"set {len(on)} side {set_name} {items}")
    data = ("\n".join(lines) + "\n").encode("ascii")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


@dataclass(frozen=True, eq=False)
class IgaElement:
    """One ``belem`` block: control point ids (0-based), degrees ``(p, q)`` and the
    extraction operator, shape ``(len(functions), (p + 1) * (q + 1))``, u fastest."""

    functions: np.ndarray
    degrees: tuple[int, int]
    matrix: np.ndarray


@dataclass(frozen=True, eq=False)
class IgaDomain:
    """One ``domain`` block (a subdomain for domain decomposition): its elements, the
    control point ids non-zero on it, and per element the positions of that element's
    functions in ``dofs`` (all 0-based)."""

    elements: np.ndarray
    dofs: np.ndarray
    connectivity: tuple[np.ndarray, ...]


@dataclass(frozen=True, eq=False)
class IgaData:
    """The content of an ``.iga`` file.

    Attributes
    ----------
    type : str
        ``"surface"``, ``"plane"`` (or whatever the file's ``type`` line says).
    nodes : ndarray, shape (n, 4)
        ``x y z w`` per control point (Euclidean coordinates and weight).
    elements : tuple of IgaElement
    sets : tuple of str
        The ``set`` lines (node, side and element sets) as written.
    side_sets : dict
        The side sets: name -> tuple of ``(element, position)``, position ``"LEFT"``,
        ``"RIGHT"``, ``"BOTTOM"`` or ``"TOP"`` (upper case).
    domains : tuple of IgaDomain
        The ``domain`` blocks.
    """

    type: str
    nodes: np.ndarray
    elements: tuple[IgaElement, ...]
    sets: tuple[str, ...] = ()
    side_sets: dict = field(default_factory=dict)
    domains: tuple[IgaDomain, ...] = ()

    def evaluate(self, element: int, xi) -> np.ndarray:
        """Shorthand for :func:`evaluate_iga`."""
        return evaluate_iga(self, element, xi)


def read_iga(path) -> IgaData:
    """Read an ``.iga`` file (see the module docstring).

    Blank lines and lines starting with ``#`` are skipped; keywords are case-insensitive;
    ``set`` lines are kept, side sets parsed; ``domain`` blocks are read; any degree is
    accepted.

    Raises
    ------
    ReadError
        Missing file, malformed or inconsistent content (the message names the line).
    UnsupportedModelError
        Volume elements (``type volume``, ``type thickened_surface``, or a ``belem`` line
        with three degrees): only surfaces are supported.
    """
    name = os.fspath(path)
    try:
        text = Path(name).read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise ReadError(f"cannot read {name}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ReadError(f"cannot read {name}: {getattr(exc, 'strerror', None) or exc}") from None
    lines = [(k + 1, ln.strip()) for k, ln in enumerate(text.splitlines())]
    lines = [(k, ln) for k, ln in lines if ln and not ln.startswith("#")]
    reader = _IgaReader(name, lines)
    reader.read_records()
    return reader.result()


class _IgaReader:
    """An ``.iga`` file's records read in order; errors name the file and the line."""

    def __init__(self, name: str, lines: list[tuple[int, str]]):
        self.name = name
        self.lines = lines  # (line number, stripped text), blank and comment lines left out
        self.pos = 0
        self.kind = None
        self.n_nodes = None
        self.n_elem = None
        self.nodes: list[list[float]] = []
        self.elements: list[IgaElement] = []
        self.sets: list[str] = []
        self.side_sets: dict = {}  # name -> (line number, ((element, position), ...))
        self.domains: list = []  # (line number, elements, dofs, [(line number, row), ...])

    def fail(self, lineno, msg):
        raise ReadError(f"{self.name}, line {lineno}: {msg}")

    def numbers(self, lineno, items, kind, what):
        try:
            return [kind(x) for x in items]
        except ValueError:
            self.fail(lineno, f"cannot read {what} from {' '.join(items)[:60]!r}")

    def next_line(self, what):
        if self.pos >= len(self.lines):
            raise ReadError(f"{self.name}: file ends before {what}")
        self.pos += 1
        return self.lines[self.pos - 1]

    def read_records(self) -> None:
        handlers = {"type": self._type, "noden": self._count, "elemn": self._count,
                    "node": self._node, "belem": self._element, "set": self._set,
                    "domain": self._domain}
        while self.pos < len(self.lines):
            lineno, ln = self.next_line("the end")
            words = ln.split()
            handler = handlers.get(words[0].lower())
            if handler is None:
                self.fail(lineno, f"unknown keyword {words[0]!r}")
            handler(lineno, ln, words)

    def _type(self, lineno, ln, words):
        if len(words) < 2:
            self.fail(lineno, "the type line names no type")
        self.kind = words[1].lower()
        if self.kind in _SOLID_TYPES:
            raise UnsupportedModelError(
                f"{self.name}, line {lineno}: 'type {words[1]}': volume elements are not "
                "supported (surfaces only: type plane or surface)")

    def _count(self, lineno, ln, words):
        tag = words[0].lower()
        what = "nodes" if tag == "noden" else "elements"
        if len(words) != 2:
            self.fail(lineno, f"the {words[0]} line needs one number (of {what})")
        (count,) = self.numbers(lineno, words[1:2], int, f"the number of {what}")
        if tag == "noden":
            self.n_nodes = count
        else:
            self.n_elem = count

    def _node(self, lineno, ln, words):
        vals = self.numbers(lineno, words[1:], float, "node coordinates")
        if len(vals) != 4:
            self.fail(lineno, f"a node line needs x y z w, got {len(vals)} numbers")
        if not vals[3] > 0:
            self.fail(lineno, f"node weight must be positive, got {vals[3]}")
        self.nodes.append(vals)

    def _element(self, lineno, ln, words):
        head = self.numbers(lineno, words[1:], int, "the element header")
        if len(head) == 4:
            raise UnsupportedModelError(
                f"{self.name}, line {lineno}: a belem line with three degrees is a volume "
                "element; only surface elements (two degrees) are supported")
        if len(head) != 3 or head[0] < 1 or min(head[1:]) < 0:
            self.fail(lineno, "a belem line needs: number of functions, degree u, degree v")
        nf, p, q = head
        e = len(self.elements)
        k2, ids_line = self.next_line(f"the ids of element {e}")
        ids = self.numbers(k2, ids_line.split(), int, "control point ids")
        if len(ids) != nf:
            self.fail(k2, f"element {e} lists {len(ids)} ids, its belem line says {nf}")
        rows = []
        for _ in range(nf):
            k3, row_line = self.next_line(f"the extraction rows of element {e}")
            row = self.numbers(k3, row_line.split(), float, "extraction coefficients")
            if len(row) != (p + 1) * (q + 1):
                self.fail(k3, f"an extraction row of element {e} has {len(row)} "
                          f"entries, degrees ({p}, {q}) need {(p + 1) * (q + 1)}")
            rows.append(row)
        self.elements.append(IgaElement(np.array(ids, dtype=np.int64), (p, q), np.array(rows)))

    def _set(self, lineno, ln, words):
        self.sets.append(ln)
        if not (len(words) >= 3 and words[2].lower() == "side"):
            return
        if len(words) < 4:
            self.fail(lineno, "a side set needs: set <count> side <name> <element> <side> ...")
        (count,) = self.numbers(lineno, words[1:2], int, "the number of sides")
        pairs = words[4:]
        if len(pairs) != 2 * count:
            self.fail(lineno, f"side set {words[3]!r} says {count} sides and lists "
                      f"{len(pairs) / 2:g}")
        ids = self.numbers(lineno, pairs[0::2], int, "element numbers")
        where = [p.upper() for p in pairs[1::2]]
        bad = [p for p in where if p not in ("LEFT", "RIGHT", "BOTTOM", "TOP")]
        if bad:
            self.fail(lineno, f"unknown side {bad[0]!r} (LEFT, RIGHT, BOTTOM, TOP)")
        if words[3] in self.side_sets:
            self.fail(lineno, f"a second side set named {words[3]!r}")
        self.side_sets[words[3]] = (lineno, tuple(zip(ids, where)))

    def _domain(self, lineno, ln, words):
        head = self.numbers(lineno, words[1:], int, "the domain header")
        if len(head) != 2 or min(head) < 0:
            self.fail(lineno, "a domain line needs: number of elements, number of functions")
        n_dom_el, n_dofs = head
        d = len(self.domains)
        k1, el_line = self.next_line(f"the elements of domain {d}")
        dom_el = self.numbers(k1, el_line.split(), int, "element numbers")
        if len(dom_el) != n_dom_el:
            self.fail(k1, f"domain {d} lists {len(dom_el)} elements, its domain "
                      f"line says {n_dom_el}")
        k2, dof_line = self.next_line(f"the functions of domain {d}")
        dofs = self.numbers(k2, dof_line.split(), int, "control point ids")
        if len(dofs) != n_dofs:
            self.fail(k2, f"domain {d} lists {len(dofs)} functions, its domain "
                      f"line says {n_dofs}")
        conn = []
        for _ in range(n_dom_el):
            k3, c_line = self.next_line(f"the connectivity of domain {d}")
            row = self.numbers(k3, c_line.split(), int, "domain indices")
            if row and (min(row) < 0 or max(row) >= n_dofs):
                self.fail(k3, f"domain {d}: index outside 0..{n_dofs - 1}")
            conn.append((k3, row))
        self.domains.append((lineno, dom_el, dofs, conn))

    def result(self) -> IgaData:
        """The file's content, its counts and cross references checked."""
        name, elements = self.name, self.elements
        if self.kind is None:
            raise ReadError(f"{name}: no 'type' line")
        if self.n_nodes is not None and self.n_nodes != len(self.nodes):
            raise ReadError(f"{name}: nodeN says {self.n_nodes} nodes, the file has "
                            f"{len(self.nodes)}")
        if self.n_elem is not None and self.n_elem != len(elements):
            raise ReadError(f"{name}: elemN says {self.n_elem} elements, the file has "
                            f"{len(elements)}")
        node_arr = np.array(self.nodes, dtype=np.float64).reshape(-1, 4)
        for k, e in enumerate(elements):
            if len(e.functions) and (e.functions.min() < 0 or e.functions.max() >= len(node_arr)):
                raise ReadError(f"{name}: element {k} refers to a node id outside "
                                f"0..{len(node_arr) - 1}")
        for set_name, (lineno, items) in self.side_sets.items():
            for k, _ in items:
                if not 0 <= k < len(elements):
                    raise ReadError(f"{name}, line {lineno}: side set {set_name!r} names "
                                    f"element {k}; the file has {len(elements)}")
        domains = tuple(self._checked_domain(d) for d in range(len(self.domains)))
        return IgaData(self.kind, node_arr, tuple(elements), tuple(self.sets),
                       {k: v for k, (_, v) in self.side_sets.items()}, domains)

    def _checked_domain(self, d: int) -> IgaDomain:
        """Domain ``d``: its elements exist, its connectivity gives their control points."""
        name, elements = self.name, self.elements
        lineno, dom_el, dofs, conn = self.domains[d]
        for k, (k3, row) in zip(dom_el, conn):
            if not 0 <= k < len(elements):
                raise ReadError(f"{name}, line {lineno}: domain {d} names element {k}; the "
                                f"file has {len(elements)}")
            if [dofs[r] for r in row] != elements[k].functions.tolist():
                raise ReadError(f"{name}, line {k3}: domain {d}: the connectivity of element "
                                f"{k} does not give its control point ids")
        return IgaDomain(np.array(dom_el, dtype=np.int64), np.array(dofs, dtype=np.int64),
                         tuple(np.array(r, dtype=np.int64) for _, r in conn))


def _bernstein_pm1(degree: int, x: np.ndarray) -> np.ndarray:
    """Bernstein polynomials of ``degree`` on (-1, 1) at ``x``, shape (n, degree + 1)."""
    u = 0.5 * (1.0 + x)
    k = np.arange(degree + 1)
    c = np.array([comb(degree, i) for i in k], dtype=np.float64)
    return c * u[:, None] ** k * (1.0 - u[:, None]) ** (degree - k)


def evaluate_iga(data: IgaData, element: int, xi) -> np.ndarray:
    """Geometry of ``.iga`` element ``element`` at local coordinates ``xi`` in [-1, 1]^2.

    Parameters
    ----------
    data : IgaData
    element : int
    xi : array_like, shape (..., 2)
        ``(xi, eta)``, both in [-1, 1] (u = xi runs fastest in the extraction rows).

    Returns
    -------
    ndarray, shape (..., 3)
        ``sum_a w_a x_a N_a / sum_a w_a N_a``.
    """
    if not 0 <= element < len(data.elements):
        raise DomainError(f"element {element} does not exist (the file has "
                          f"{len(data.elements)} elements)")
    x = np.asarray(xi, dtype=np.float64)
    if x.shape[-1:] != (2,):
        raise DomainError(f"xi must have shape (..., 2), got {x.shape}")
    lead = x.shape[:-1]
    x = x.reshape(-1, 2)
    if not (np.isfinite(x).all() and (np.abs(x) <= 1.0).all()):
        raise DomainError(f"local coordinates must lie in [-1, 1]^2 (element {element})")
    e = data.elements[element]
    p, q = e.degrees
    bu, bv = _bernstein_pm1(p, x[:, 0]), _bernstein_pm1(q, x[:, 1])
    bb = (bv[:, :, None] * bu[:, None, :]).reshape(len(x), -1)  # u fastest
    basis = bb @ e.matrix.T  # (n, n_functions)
    nodes = data.nodes[e.functions]
    w = nodes[:, 3]
    den = basis @ w
    pts = (basis * w) @ nodes[:, :3] / den[:, None]
    return pts.reshape(lead + (3,))
