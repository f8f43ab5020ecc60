"""T-Splines for Rhino ``.tsm`` files (record format ``#TS0200``), one rectangular region.

The format (read from public sample files; specification of the supported subset in
``docs/exports.md``, section "TSM") is a half-edge mesh, one record per line, indices from 0:

* ``f LINK FLAG``: a face and one of its links; ``e LINK INTERVAL``: an edge, one of its two
  links and its knot interval; ``v LINK DIR``: a vertex, one outgoing link and that link's
  direction (``EAST``, ``NORTH``, ``WEST``, ``SOUTH``);
* ``l PREV NEXT OPP VERTEX FACE EDGE FLAG``: a link (half-edge) from ``VERTEX`` with its
  ``FACE`` on the left (``-1``: the outside), its neighbours in the face loop, its twin;
  ``FLAG`` is the face's corner at the link's start: 0 a left turn (90 degrees), 1 straight
  on (180, a T-junction seen from this face), 2 a right turn (270, the outside at a
  domain corner);
* ``0m gvp V`` / ``0m gv V``: grip ``k`` (the k-th such line) belongs to vertex ``V``
  (``gvp``: the vertex's own grip); ``0m cg V VALENCE dN dW dS dE G...``: the further grips
  of a boundary vertex (the Bézier end condition): ``d`` counts grip rows in the directions
  north, west, south, east; the grips ``G`` follow per direction k in that order: the grip in
  direction k, then, when direction k+1 has a row too, the diagonal one between them;
* ``0g X Y Z W``: the grips (control points) in order: Cartesian coordinates and weight;
* ``ec EDGE 0``: a boundary edge's end condition; ``degree``, ``cap-type``,
  ``star-smoothness``, ``units``, ``force-bezier-end-conditions``, ``tol``, ``ver``: header.

Index space (``docs/theory.md`` section 1): the distinct s values of the vertices are the
knot lines; the boundary values get the clamped frame (four lines each), interior values one
line each; lines of equal value (zero knot intervals: repeated knots) are ordered by the
zero-length edges between them. A boundary vertex's own grip sits on the boundary anchor
(index 2 or M-2), its Bézier end-condition grip on the anchor next to it (index 3 or M-3):
the clamped B-spline's pair of boundary control points. Knot intervals are snapped to exact
rationals by :func:`tsplines.knots.snap_knot` relative to the interval itself.

Refused with :class:`~tsplines.errors.UnsupportedModelError` (naming the record and line):
star points, holes, several regions, a non-rectangular domain, zero knot intervals on the
boundary, other end conditions or degrees, unknown records. A malformed file raises
:class:`~tsplines.errors.ReadError`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from fractions import Fraction
from typing import IO

import numpy as np

from ..errors import ReadError, TSplineError, UnsupportedModelError, WriteError
from ..knots import snap_knot, to_knot
from ..surface import TSpline, control_point_defect
from ..tmesh import TMesh

__all__ = ["read", "write"]

HEADER = "#TS0200"
ORIGIN_COMMENT = "#tsplines-origin"  # our own comment: the knot values at the domain corner
DIRECTIONS = ("EAST", "NORTH", "WEST", "SOUTH")  # direction d: a quarter turn is d + 1
_STEP = ((1, 0), (0, 1), (-1, 0), (0, -1))
_HEADER_KEYS = ("degree", "cap-type", "star-smoothness", "units", "force-bezier-end-conditions",
                "tol", "ver")
# cg direction order north, west, south, east as directions d
_CG_ORDER = (1, 2, 3, 0)


@dataclass
class _Rec:
    line: int
    values: tuple


class _Parsed:
    def __init__(self):
        self.header: dict[str, _Rec] = {}
        self.faces: list[_Rec | None] = []
        self.edges: list[_Rec | None] = []
        self.verts: list[_Rec | None] = []
        self.links: list[_Rec | None] = []
        self.conds: list[_Rec] = []
        self.grip_map: list[_Rec] = []      # values (vertex, prime)
        self.compound: dict[int, _Rec] = {}  # vertex -> values (dims, grips)
        self.grips: list[_Rec] = []
        self.origin: _Rec | None = None


def _int(tok: str, where: str, source: str) -> int:
    try:
        return int(tok)
    except ValueError:
        raise ReadError(f"{source}: {where}: expected an integer, got {tok!r}") from None


def _float(tok: str, where: str, source: str) -> float:
    try:
        x = float(tok)
    except ValueError:
        raise ReadError(f"{source}: {where}: expected a number, got {tok!r}") from None
    if not math.isfinite(x):
        raise ReadError(f"{source}: {where}: {tok!r} is not finite")
    return x


def _values(args: list[str], kind: str, where: str, source: str) -> tuple:
    """``args`` as integers (``i``) and numbers (``f``) per ``kind``, exactly one each."""
    if len(args) != len(kind):
        raise ReadError(f"{source}: {where}: expected {len(kind)} values, got {len(args)}")
    return tuple((_int if c == "i" else _float)(a, where, source) for c, a in zip(kind, args))


# the value kinds of the entity records; a vertex ("v") has a link and a direction name
_ENTITY_KINDS = {"f": "ii", "e": "if", "l": "iiiiiii"}


def _parse(text: str, source: str) -> _Parsed:
    out = _Parsed()
    lines = text.splitlines()
    first = next((k for k, s in enumerate(lines) if s.strip()), None)
    if first is None or lines[first].split()[0] != HEADER:
        raise ReadError(f"{source}: not a TSM file: the first line must be {HEADER!r}")
    for k in range(first + 1, len(lines)):
        toks = lines[k].split()
        if toks:
            _parse_record(out, k + 1, toks[0], toks[1:], source)
    return out


def _parse_record(out: _Parsed, no: int, key: str, args: list[str], source: str) -> None:
    """Store the record ``key args`` of line ``no`` in ``out``."""
    where = f"line {no} ({key!r} record)"
    if key == ORIGIN_COMMENT:
        out.origin = _Rec(no, _origin(args, where, source))
    elif key.startswith("#"):
        return
    elif key in _HEADER_KEYS:
        out.header[key] = _Rec(no, tuple(args))
    elif key in ("f", "e", "v", "l"):
        table = {"f": out.faces, "e": out.edges, "v": out.verts, "l": out.links}[key]
        table.append(_entity(key, args, no, where, source))
    elif key == "ec":
        out.conds.append(_Rec(no, _values(args, "ii", where, source)))
    elif key == "0g":
        out.grips.append(_Rec(no, _values(args, "ffff", where, source)))
    elif key == "0m":
        _parse_meta(out, no, args, where, source)
    else:
        raise UnsupportedModelError(f"{source}: {where}: record {key!r} is not supported")


def _origin(args: list[str], where: str, source: str) -> tuple:
    """Our origin comment's knot values s and t."""
    if len(args) != 2:
        raise ReadError(f"{source}: {where}: expected the knot values s and t")
    try:
        return tuple(to_knot(a, where=where) for a in args)
    except TSplineError as exc:
        raise ReadError(f"{source}: {exc}") from None


def _entity(key: str, args: list[str], no: int, where: str, source: str) -> _Rec | None:
    """A face, edge, vertex or link record; ``None`` for an empty slot."""
    if not args:  # an empty slot (a deleted entity); it must not be referenced
        return None
    if key != "v":
        return _Rec(no, _values(args, _ENTITY_KINDS[key], where, source))
    if len(args) != 2:
        raise ReadError(f"{source}: {where}: expected a link and a direction")
    if args[1] not in DIRECTIONS:
        raise ReadError(f"{source}: {where}: unknown direction {args[1]!r} "
                        f"(known: {', '.join(DIRECTIONS)})")
    return _Rec(no, (_int(args[0], where, source), DIRECTIONS.index(args[1])))


def _parse_meta(out: _Parsed, no: int, args: list[str], where: str, source: str) -> None:
    """A ``0m`` record: grip-to-vertex map or compound grip."""
    if not args:
        raise ReadError(f"{source}: {where}: empty meta record")
    sub, rest = args[0], args[1:]
    if sub == "odd-grip-map":
        return
    if sub in ("gvp", "gv"):
        if len(rest) != 1:
            raise ReadError(f"{source}: {where}: expected one vertex index")
        out.grip_map.append(_Rec(no, (_int(rest[0], where, source), sub == "gvp")))
    elif sub == "cg":
        vals = [_int(a, where, source) for a in rest]
        if len(vals) < 6 or vals[1] != 4:
            raise UnsupportedModelError(
                f"{source}: {where}: only compound grips of valence 4 with four "
                "direction counts are supported")
        v = vals[0]
        if v in out.compound:
            raise ReadError(f"{source}: {where}: second compound grip record for "
                            f"vertex {v} (first on line {out.compound[v].line})")
        out.compound[v] = _Rec(no, (tuple(vals[2:6]), tuple(vals[6:])))
    else:
        raise UnsupportedModelError(f"{source}: {where}: meta record {sub!r} is not "
                                    "supported")


def _check_header(p: _Parsed, source: str) -> None:
    def value(key, default):
        rec = p.header.get(key)
        return (rec.values[0] if rec.values else "", rec.line) if rec else (default, None)

    deg, line = value("degree", "3")
    if deg != "3":
        raise UnsupportedModelError(f"{source}: line {line}: degree {deg}: only cubic "
                                    "T-splines are supported")
    bez, line = value("force-bezier-end-conditions", "1")
    if bez != "1":
        raise UnsupportedModelError(
            f"{source}: line {line}: force-bezier-end-conditions {bez}: only Bézier end "
            "conditions (1) map onto the clamped frame")


def _ref(p: _Parsed, table: str, k: int, where: str, source: str) -> _Rec:
    items = getattr(p, table)
    name = {"faces": "face", "edges": "edge", "verts": "vertex", "links": "link"}[table]
    if not 0 <= k < len(items) or items[k] is None:
        raise ReadError(f"{source}: {where}: {name} {k} does not exist (the file has "
                        f"{len(items)} {name} records)")
    return items[k]


def _topology(p: _Parsed, source: str):
    """The checked half-edge structure: direction per link, knot coordinates per vertex,
    knot interval per edge, the boundary loop."""
    _check_links(p, source)
    _check_entity_links(p, source)
    live = [k for k in range(len(p.links)) if p.links[k] is not None]
    if not live:
        raise ReadError(f"{source}: the file has no links (no mesh)")
    _check_vertex_angles(p, live, source)
    boundary = _boundary_loop(p, live, source)
    seed = next(v for v, rec in enumerate(p.verts) if rec is not None)
    direction = _directions(p, live, seed, source)
    _check_rectangles(p, live, boundary, source)
    interval = _intervals(p, source)
    coord = _coordinates(p, live, seed, direction, interval, source)
    return direction, coord, interval, boundary


def _check_links(p: _Parsed, source: str) -> None:
    """Every link's references exist and agree with its twin and its next link."""
    links = p.links
    for k, rec in enumerate(links):
        if rec is None:
            continue
        prev, nxt, opp, v, f, e, flag = rec.values
        where = f"line {rec.line} (link {k})"
        for other in (prev, nxt, opp):
            _ref(p, "links", other, where, source)
        _ref(p, "verts", v, where, source)
        _ref(p, "edges", e, where, source)
        if f != -1:
            _ref(p, "faces", f, where, source)
        if links[opp].values[2] != k or opp == k:
            raise ReadError(f"{source}: {where}: its twin {opp} does not point back to it")
        if links[nxt].values[0] != k:
            raise ReadError(f"{source}: {where}: next link {nxt} has another previous link")
        if links[nxt].values[4] != f:
            raise ReadError(f"{source}: {where}: next link {nxt} lies on another face")
        if links[opp].values[5] != e:
            raise ReadError(f"{source}: {where}: its twin {opp} lies on another edge")
        if links[nxt].values[3] != links[opp].values[3]:
            raise ReadError(f"{source}: {where}: the next link {nxt} does not start where "
                            "the link ends")
        if flag not in (0, 1, 2):
            raise UnsupportedModelError(f"{source}: {where}: corner flag {flag} is not "
                                        "supported (0, 1, 2)")


def _check_entity_links(p: _Parsed, source: str) -> None:
    """The link a face, edge or vertex record names belongs to it."""
    for kind, table, pos in (("face", p.faces, 4), ("edge", p.edges, 5), ("vertex", p.verts, 3)):
        for k, rec in enumerate(table):
            if rec is None:
                continue
            where = f"line {rec.line} ({kind} {k})"
            lk = _ref(p, "links", rec.values[0], where, source)
            if lk.values[pos] != k:
                raise ReadError(f"{source}: {where}: link {rec.values[0]} does not belong to it")


def _check_vertex_angles(p: _Parsed, live: list[int], source: str) -> None:
    """No star points: the angles (quarter turns) of the faces around each vertex sum to 4."""
    links = p.links
    angle: dict[int, int] = {}
    valences: dict[int, int] = {}
    for k in live:
        v, flag = links[k].values[3], links[k].values[6]
        angle[v] = angle.get(v, 0) + flag + 1
        valences[v] = valences.get(v, 0) + 1
    for v, rec in enumerate(p.verts):
        if rec is None:
            continue
        if v not in angle:
            raise ReadError(f"{source}: line {rec.line} (vertex {v}): no link starts there")
        valence = valences[v]
        if angle[v] != 4:
            raise UnsupportedModelError(
                f"{source}: line {rec.line} (vertex {v}): a star point (valence {valence}, "
                f"face angles {90 * angle[v]} degrees); only T-meshes without star points "
                "are supported")


def _boundary_loop(p: _Parsed, live: list[int], source: str) -> list[int]:
    """The one loop of outside links (several: holes or several regions)."""
    links = p.links
    loops = []
    seen = set()
    for k in live:
        if links[k].values[4] != -1 or k in seen:
            continue
        loop = _face_loop(p, k, source)
        seen.update(loop)
        loops.append(loop)
    if not loops:
        raise UnsupportedModelError(f"{source}: the mesh has no boundary (a closed surface); "
                                    "only one rectangular region is supported")
    if len(loops) > 1:
        lines = ", ".join(str(links[loop[0]].line) for loop in loops)
        raise UnsupportedModelError(
            f"{source}: the mesh has {len(loops)} boundary loops (links on lines {lines}): "
            "holes or several regions; only one rectangular region is supported")
    return loops[0]


def _face_loop(p: _Parsed, k: int, source: str) -> list[int]:
    """The links of link ``k``'s face loop, from ``k`` on."""
    links = p.links
    loop = [k]
    nxt = links[k].values[1]
    while nxt != k:
        loop.append(nxt)
        nxt = links[nxt].values[1]
        if len(loop) > len(links):
            raise ReadError(f"{source}: line {links[k].line} (link {k}): its face loop "
                            "does not close")
    return loop


def _directions(p: _Parsed, live: list[int], seed: int, source: str) -> dict[int, int]:
    """Direction per link: seeded by vertex ``seed``'s record, propagated along face loops
    and twins; checked against every vertex record."""
    links = p.links
    direction: dict[int, int] = {}
    queue = deque()
    direction[p.verts[seed].values[0]] = p.verts[seed].values[1]
    queue.append(p.verts[seed].values[0])

    def assign(k, d, via):
        d %= 4
        if k in direction:
            if direction[k] != d:
                raise UnsupportedModelError(
                    f"{source}: line {links[k].line} (link {k}): its direction is "
                    f"{DIRECTIONS[direction[k]]} along one path and {DIRECTIONS[d]} along "
                    f"another (from link {via}): not a rectangular T-mesh")
            return
        direction[k] = d
        queue.append(k)

    while queue:
        k = queue.popleft()
        prev, nxt, opp, _, _, _, flag = links[k].values
        d = direction[k]
        assign(opp, d + 2, k)
        assign(nxt, d + 1 - links[nxt].values[6], k)
        assign(prev, d - 1 + flag, k)
    missing = [k for k in live if k not in direction]
    if missing:
        raise UnsupportedModelError(f"{source}: line {links[missing[0]].line} (link "
                                    f"{missing[0]}): not connected to the rest of the mesh "
                                    "(several regions); only one region is supported")
    for v, rec in enumerate(p.verts):
        if rec is not None and direction[rec.values[0]] != rec.values[1]:
            raise UnsupportedModelError(
                f"{source}: line {rec.line} (vertex {v}): its link {rec.values[0]} runs "
                f"{DIRECTIONS[direction[rec.values[0]]]}, the record says "
                f"{DIRECTIONS[rec.values[1]]}")
    return direction


def _check_rectangles(p: _Parsed, live: list[int], boundary: list[int], source: str) -> None:
    """Faces are rectangles (four left turns); the outside has four right turns."""
    links = p.links
    by_face: dict[int, list[int]] = {}
    for k in live:
        by_face.setdefault(links[k].values[4], []).append(k)
    for f, rec in enumerate(p.faces):
        if rec is None:
            continue
        loop = by_face.get(f, [])
        corners = sum(1 for k in loop if links[k].values[6] == 0)
        if corners != 4 or any(links[k].values[6] == 2 for k in loop):
            raise UnsupportedModelError(f"{source}: line {rec.line} (face {f}): not a "
                                        "rectangle")
    if sum(1 for k in boundary if links[k].values[6] == 2) != 4 or any(
            links[k].values[6] == 0 for k in boundary):
        raise UnsupportedModelError(f"{source}: the boundary is not a rectangle (a domain "
                                    "with reflex corners)")


def _intervals(p: _Parsed, source: str) -> dict[int, Fraction]:
    """Knot interval per edge, exact."""
    interval: dict[int, Fraction] = {}
    for e, rec in enumerate(p.edges):
        if rec is None:
            continue
        x = rec.values[1]
        if x < 0:
            raise ReadError(f"{source}: line {rec.line} (edge {e}): negative knot interval "
                            f"{x!r}")
        interval[e] = snap_knot(x, scale=x, where=f"line {rec.line}")
    return interval


def _coordinates(p: _Parsed, live: list[int], seed: int, direction: dict[int, int],
                 interval: dict[int, Fraction], source: str):
    """Knot coordinates per vertex, exact, by walking the links from vertex ``seed``."""
    links = p.links
    coord: dict[int, tuple[Fraction, Fraction]] = {seed: (Fraction(0), Fraction(0))}
    todo = deque([seed])
    out_links: dict[int, list[int]] = {}
    for k in live:
        out_links.setdefault(links[k].values[3], []).append(k)
    while todo:
        v = todo.popleft()
        for k in out_links[v]:
            d, e = direction[k], links[k].values[5]
            w = links[links[k].values[2]].values[3]
            step = _STEP[d]
            c = (coord[v][0] + step[0] * interval[e], coord[v][1] + step[1] * interval[e])
            if w in coord:
                if coord[w] != c:
                    raise UnsupportedModelError(
                        f"{source}: line {p.edges[e].line} (edge {e}): the knot intervals "
                        f"around the faces do not add up (vertex {w} at {coord[w]} and at {c})")
            else:
                coord[w] = c
                todo.append(w)
    return coord


def _line_keys(p: _Parsed, direction, coord, interval, source: str):
    """Per vertex, the keys ``(value, rank)`` of its column and its row.

    Lines of equal value (zero knot intervals, repeated knots) are told apart by rank: a
    line piece (vertices joined along the line) one zero-length step east (north) of
    another ranks one higher; pieces of equal value and rank are one index line.
    """
    links = p.links
    live = [k for k in range(len(links)) if links[k] is not None]
    keys = {v: [None, None] for v in coord}
    for axis in (0, 1):
        parent = {v: v for v in coord}

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        for k in live:  # links along the other axis join the vertices of one line
            if direction[k] % 2 != axis:
                parent[find(links[k].values[3])] = find(links[links[k].values[2]].values[3])
        after: dict[int, set] = {}
        for k in live:  # zero-length steps east (axis 0) or north (axis 1)
            if direction[k] == axis and interval[links[k].values[5]] == 0:
                a = find(links[k].values[3])
                b = find(links[links[k].values[2]].values[3])
                after.setdefault(a, set()).add(b)
        rank = _ranks({find(v) for v in coord}, after, source)
        for v in coord:
            keys[v][axis] = (coord[v][axis], rank[find(v)])
    return {v: tuple(k) for v, k in keys.items()}


def _cg_rows(west: bool, south: bool, east: bool, north: bool) -> tuple[int, ...]:
    """The end-condition grip rows of a vertex on the given boundaries (north, west, south,
    east): one row pointing inward from each boundary it lies on."""
    inward = {0: west, 1: south, 2: east, 3: north}
    return tuple(int(inward[d]) for d in _CG_ORDER)


def _cg_offsets(dims) -> list[tuple[int, int]]:
    """The index offsets of a compound grip's grips from the vertex's own grip, in file
    order: per direction with a row its grip, then the diagonal one when the next has one."""
    order = []
    for pos, d in enumerate(_CG_ORDER):
        if dims[pos]:
            step = _STEP[d]
            order.append(step)
            nd = _CG_ORDER[(pos + 1) % 4]
            if dims[(pos + 1) % 4]:
                order.append((step[0] + _STEP[nd][0], step[1] + _STEP[nd][1]))
    return order


def _ranks(pieces: set, after: dict, source: str) -> dict:
    """Per line piece the length of the longest chain of zero-length steps ``after`` it
    (a topological order; a cycle is no T-mesh)."""
    indeg = {q: 0 for q in pieces}
    for a, bs in after.items():
        for b in bs:
            indeg[b] += 1
    rank = {q: 0 for q in pieces}
    ready = deque(q for q in pieces if indeg[q] == 0)
    done = 0
    while ready:
        a = ready.popleft()
        done += 1
        for b in after.get(a, ()):
            rank[b] = max(rank[b], rank[a] + 1)
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
    if done != len(pieces):
        raise UnsupportedModelError(f"{source}: zero knot intervals form a cycle: not a "
                                    "T-mesh")
    return rank


def _grips(p: _Parsed, coord, source: str):
    """Per vertex: its grip and its end-condition grips by (ds, dt) offset."""
    by_vertex, prime = _grip_owners(p, source)
    for v, rec in p.compound.items():
        _ref(p, "verts", v, f"line {rec.line} (compound grip record)", source)
    s_vals = sorted({c[0] for c in coord.values()})
    t_vals = sorted({c[1] for c in coord.values()})
    layout: dict[int, dict[tuple[int, int], int]] = {}
    for v, rec in enumerate(p.verts):
        if rec is None:
            continue
        where = f"line {rec.line} (vertex {v})"
        if v not in prime:
            raise UnsupportedModelError(f"{source}: {where}: the vertex has no grip of its own")
        s, t = coord[v]
        want = _cg_rows(s == s_vals[0], t == t_vals[0], s == s_vals[-1], t == t_vals[-1])
        slots = _vertex_slots(p, v, rec, prime[v], want, source)
        if sorted(slots.values()) != sorted(by_vertex.get(v, [])):
            raise ReadError(f"{source}: {where}: grips {sorted(by_vertex.get(v, []))} belong "
                            f"to the vertex, its records place {sorted(slots.values())}")
        layout[v] = slots
    return layout, s_vals, t_vals


def _grip_owners(p: _Parsed, source: str):
    """The grips of each vertex, and each vertex's own grip ('gvp')."""
    if len(p.grip_map) != len(p.grips):
        where = f"line {p.grips[0].line}" if p.grips else "the file"
        raise ReadError(f"{source}: {where}: {len(p.grips)} grips ('0g' records) but "
                        f"{len(p.grip_map)} grip-to-vertex records ('0m gv'/'0m gvp')")
    by_vertex: dict[int, list[int]] = {}
    prime: dict[int, int] = {}
    for g, rec in enumerate(p.grip_map):
        v, is_prime = rec.values
        _ref(p, "verts", v, f"line {rec.line} (grip {g})", source)
        by_vertex.setdefault(v, []).append(g)
        if is_prime:
            if v in prime:
                raise ReadError(f"{source}: line {rec.line}: vertex {v} has a second own grip "
                                f"('gvp'; the first is grip {prime[v]})")
            prime[v] = g
    return by_vertex, prime


def _vertex_slots(p: _Parsed, v: int, rec: _Rec, own: int, want: tuple, source: str):
    """Vertex ``v``'s grips by offset, its compound grip record checked against the
    Bézier end condition's rows ``want``."""
    cg = p.compound.get(v)
    dims, extra = (cg.values if cg else ((0, 0, 0, 0), ()))
    if dims != want:
        line = cg.line if cg else rec.line
        raise UnsupportedModelError(
            f"{source}: line {line} (vertex {v}): end-condition grip rows {list(dims)} "
            f"(north, west, south, east); a Bézier end condition here has {list(want)}")
    order = _cg_offsets(dims)
    if len(extra) != len(order):
        raise UnsupportedModelError(f"{source}: line {cg.line}: vertex {v} lists "
                                    f"{len(extra)} end-condition grips, its rows need "
                                    f"{len(order)}")
    slots = {(0, 0): own}
    for off, g in zip(order, extra):
        slots[off] = g
    return slots


def _index_map(vals):
    """Knot value -> (index of the line, index of the vertex's own anchor); knot vector."""
    m = len(vals) + 5
    line = {vals[0]: 3, vals[-1]: m - 3}
    for k, x in enumerate(vals[1:-1]):
        line[x] = 4 + k
    anchor = dict(line)
    anchor[vals[0]], anchor[vals[-1]] = 2, m - 2
    knots = [key[0] for key in [vals[0]] * 4 + list(vals[1:-1]) + [vals[-1]] * 4]
    return line, anchor, knots


def read(data: bytes, source: str) -> TSpline:
    """Read a ``.tsm`` file's bytes as a :class:`TSpline` (format in the module docstring)."""
    p = _parse(_decode(data, source), source)
    _check_header(p, source)
    for rec in p.conds:
        _ref(p, "edges", rec.values[0], f"line {rec.line}", source)
    direction, values, interval, boundary = _topology(p, source)
    coord = _line_keys(p, direction, values, interval, source)
    _check_edge_conditions(p, boundary, source)
    layout, s_vals, t_vals = _grips(p, coord, source)
    _check_extent(s_vals, t_vals, source)
    s_line, s_anchor, S = _index_map(s_vals)
    t_line, t_anchor, T = _index_map(t_vals)
    horizontal, vertical = _index_lines(p, direction, coord, (s_vals, s_line, len(S) - 1),
                                        (t_vals, t_line, len(T) - 1))
    origin = p.origin.values if p.origin else (Fraction(0), Fraction(0))
    S = [x + origin[0] for x in S]
    T = [x + origin[1] for x in T]
    mesh = TMesh(S, T, horizontal, vertical)
    defects = mesh.validate()
    if defects:
        raise UnsupportedModelError(f"{source}: the T-mesh in index space is not valid: "
                                    f"{defects[0].message}")
    cp, w = _control_points(p, mesh, layout, coord, s_anchor, t_anchor, source)
    return TSpline(mesh, cp, None if np.all(w == 1.0) else w)


def _decode(data: bytes, source: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        try:
            return data.decode("latin-1")
        except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes every byte
            raise ReadError(f"{source}: not a text file") from None


def _check_edge_conditions(p: _Parsed, boundary: list[int], source: str) -> None:
    """Only the Bézier end condition (0), and only on boundary edges (no creases)."""
    boundary_edges = {p.links[k].values[5] for k in boundary}
    for rec in p.conds:
        e, cond = rec.values
        if e not in boundary_edges:
            raise UnsupportedModelError(f"{source}: line {rec.line}: edge condition on "
                                        f"interior edge {e} (a crease) is not supported")
        if cond != 0:
            raise UnsupportedModelError(f"{source}: line {rec.line}: edge condition {cond} "
                                        f"on edge {e} is not supported (0)")


def _check_extent(s_vals, t_vals, source: str) -> None:
    """An area in both directions, and no repeated knot lines on the boundary."""
    for name, vals in (("s", s_vals), ("t", t_vals)):
        if len(vals) < 2 or vals[0][0] == vals[-1][0]:
            raise UnsupportedModelError(f"{source}: the mesh has no area (one {name} value)")
        for end in (vals[0], vals[-1]):
            if sum(1 for key in vals if key[0] == end[0]) > 1:
                raise UnsupportedModelError(
                    f"{source}: a zero knot interval on the {name} = {end[0]} boundary "
                    "(boundary knot multiplicity above 4) is not supported")


def _index_lines(p: _Parsed, direction, coord, s_axis, t_axis):
    """The T-mesh's horizontal and vertical index lines: the clamped frame, the file's
    edges, and the lines of the boundary strips. ``s_axis`` and ``t_axis`` are the line
    keys, key -> index line, and the last index (M or N)."""
    (s_vals, s_line, M), (t_vals, t_line, N) = s_axis, t_axis
    lo_s, hi_s, lo_t, hi_t = s_vals[0], s_vals[-1], t_vals[0], t_vals[-1]
    horizontal = [(j, 0, M) for j in (0, 1, 2, 3, N - 3, N - 2, N - 1, N)]
    vertical = [(i, 0, N) for i in (0, 1, 2, 3, M - 3, M - 2, M - 1, M)]
    for rec in p.edges:
        if rec is None:
            continue
        k = rec.values[0]
        a = coord[p.links[k].values[3]]
        b = coord[p.links[p.links[k].values[2]].values[3]]
        if direction[k] % 2 == 0:  # along s: a row
            (x0, x1), t = sorted((a[0], b[0])), a[1]
            i0 = 0 if x0 == lo_s else s_line[x0]
            i1 = M if x1 == hi_s else s_line[x1]
            horizontal.append((t_line[t], i0, i1))
        else:
            (y0, y1), s = sorted((a[1], b[1])), a[0]
            j0 = 0 if y0 == lo_t else t_line[y0]
            j1 = N if y1 == hi_t else t_line[y1]
            vertical.append((s_line[s], j0, j1))
    for s, t in coord.values():  # lines of the boundary strips
        if s in (lo_s, hi_s):
            horizontal.append((t_line[t], 0, 3) if s == lo_s else (t_line[t], M - 3, M))
        if t in (lo_t, hi_t):
            vertical.append((s_line[s], 0, 3) if t == lo_t else (s_line[s], N - 3, N))
    return horizontal, vertical


def _control_points(p: _Parsed, mesh: TMesh, layout, coord, s_anchor, t_anchor, source: str):
    """The grips placed on the anchors: points and weights, one grip per anchor."""
    anchors = {tuple(a): n for n, a in enumerate(mesh.anchor_indices.tolist())}
    cp = np.full((len(anchors), 3), np.nan)
    w = np.full(len(anchors), np.nan)
    for v, slots in layout.items():
        s, t = coord[v]
        for (ds, dt), g in slots.items():
            ij = (s_anchor[s] + ds, t_anchor[t] + dt)
            rec = p.grips[g]
            if ij not in anchors:
                raise UnsupportedModelError(f"{source}: line {rec.line} (grip {g} of vertex "
                                            f"{v}): index point {ij} is not an anchor")
            n = anchors[ij]
            if not math.isnan(w[n]):
                raise ReadError(f"{source}: line {rec.line}: grip {g} lands on an anchor "
                                "that already has a grip")
            x, y, z, weight = rec.values
            if not weight > 0:
                raise ReadError(f"{source}: line {rec.line} (grip {g}): weight {weight!r} "
                                "must be positive")
            cp[n], w[n] = (x, y, z), weight
    if np.isnan(w).any():
        n = int(np.flatnonzero(np.isnan(w))[0])
        anchor = tuple(mesh.anchor_indices[n].tolist())
        raise UnsupportedModelError(f"{source}: anchor {anchor} has no grip")
    problem = control_point_defect(cp, w)
    if problem:  # e.g. coordinates so large that evaluation would overflow
        what, n, message = problem
        raise ReadError(f"{source}: the grip of anchor {tuple(mesh.anchor_indices[n].tolist())}: "
                        f"{'point' if what == 'point' else 'weight'} {message}")
    return cp, w


# ------------------------------------------------------------------------- writer
def _domain_vertices(mesh: TMesh):
    """Vertices of the mesh restricted to the domain [3, M-3] x [3, N-3], by index point,
    and their neighbours per direction."""
    M, N = mesh.M, mesh.N
    H, V = set(), set()
    for j, a, b in mesh.horizontal.tolist():
        if 3 <= j <= N - 3:
            H.update((j, i) for i in range(max(a, 3), min(b, M - 3)))
    for i, a, b in mesh.vertical.tolist():
        if 3 <= i <= M - 3:
            V.update((i, j) for j in range(max(a, 3), min(b, N - 3)))

    def bits(i, j):  # east, north, west, south
        return ((j, i) in H, (i, j) in V, (j, i - 1) in H, (i, j - 1) in V)

    # a vertex of the whole mesh (a line of the boundary strip ending on the boundary
    # makes one there too: its anchors carry grips)
    vertex_points = set(map(tuple, mesh.vertices.tolist()))
    verts = [(i, j) for i in range(3, M - 2) for j in range(3, N - 2) if (i, j) in vertex_points]
    vset = set(verts)
    nbr = {}
    for (i, j) in verts:
        b = bits(i, j)
        for d in range(4):
            if not b[d]:
                continue
            di, dj = _STEP[d]
            a, c = i + di, j + dj
            while (a, c) not in vset:
                a, c = a + di, c + dj
            nbr[(i, j), d] = (a, c)
    return verts, nbr


def _fmt(x: float) -> str:
    return repr(float(x))


@dataclass
class _Links:
    """The writer's half-edge structure; links ``2e`` and ``2e + 1`` are edge ``e``'s twins."""
    edges: list    # per edge: (vertex, direction east or north)
    link_of: dict  # (vertex, direction) -> link
    start: list    # per link: its vertex
    dirs: list     # per link: its direction
    nxt: list      # per link: the next link of its face loop
    prev: list     # per link: the previous link of its face loop
    flag: list     # per link: the face's corner at its start (0 left, 1 straight, 2 right)
    face: list     # per link: its face (-1: the outside)
    faces: list    # per face: its first link


def _half_edges(verts, nbr) -> _Links:
    """Links: one per vertex and direction, face loops turning as far left as they can."""
    link_of: dict[tuple, int] = {}
    edges = []
    for ij in verts:
        for d in (0, 1):  # east and north: each edge once
            if (ij, d) in nbr:
                e = len(edges)
                edges.append((ij, d))
                link_of[ij, d] = 2 * e
                link_of[nbr[ij, d], d + 2] = 2 * e + 1
    n_links = 2 * len(edges)
    start, dirs = [None] * n_links, [None] * n_links
    for (ij, d), k in link_of.items():
        start[k], dirs[k] = ij, d
    nxt, flag = [None] * n_links, [None] * n_links
    for k in range(n_links):
        end = nbr[start[k], dirs[k]]
        for turn, f in ((1, 0), (0, 1), (3, 2)):  # left, straight on, right
            d = (dirs[k] + turn) % 4
            if (end, d) in link_of:
                nxt[k] = link_of[end, d]
                flag[nxt[k]] = f
                break
    prev = [None] * n_links
    for k in range(n_links):
        prev[nxt[k]] = k
    face, faces = _face_numbers(start, dirs, nxt)
    return _Links(edges, link_of, start, dirs, nxt, prev, flag, face, faces)


def _face_numbers(start, dirs, nxt):
    """Face per link and first link per face; the outside (-1) is the loop through the
    link running west on the bottom boundary."""
    n_links = len(nxt)
    face = [None] * n_links
    faces = []
    bottom = next(k for k in range(n_links) if dirs[k] == 2 and start[k][1] == 3)
    for k0 in [bottom] + list(range(n_links)):
        if face[k0] is not None:
            continue
        f = -1 if k0 == bottom else len(faces)
        if f >= 0:
            faces.append(k0)
        k = k0
        while face[k] is None:
            face[k] = f
            k = nxt[k]
    return face, faces


def _topology_records(links: _Links, verts, nbr, S, T) -> list[str]:
    """The face, edge, vertex, link and edge-condition records."""
    vid = {ij: n for n, ij in enumerate(verts)}
    out = [f"f {k} 0" for k in links.faces]
    for ij, d in links.edges:
        a, b = ij, nbr[ij, d]
        interval = S[b[0]] - S[a[0]] if d == 0 else T[b[1]] - T[a[1]]
        out.append(f"e {links.link_of[ij, d]} {_fmt(interval)}")
    for ij in verts:
        d = next(d for d in range(4) if (ij, d) in links.link_of)
        out.append(f"v {links.link_of[ij, d]} {DIRECTIONS[d]}")
    for k in range(len(links.nxt)):
        out.append(f"l {links.prev[k]} {links.nxt[k]} {k ^ 1} {vid[links.start[k]]} "
                   f"{links.face[k]} {k // 2} {links.flag[k]}")
    boundary = sorted({k // 2 for k in range(len(links.nxt)) if links.face[k] == -1})
    out += [f"ec {e} 0" for e in boundary]
    return out


def _grip_records(verts, anchors: dict, M: int, N: int):
    """Per vertex its own grip and its Bézier end-condition grips: the anchors in grip
    order, the grip-to-vertex records and the compound grip records."""
    grips, gmap, compound = [], [], []
    for v, (i, j) in enumerate(verts):
        own = (2 if i == 3 else M - 2 if i == M - 3 else i,
               2 if j == 3 else N - 2 if j == N - 3 else j)
        dims = _cg_rows(i == 3, j == 3, i == M - 3, j == N - 3)
        extra = []
        for off in [(0, 0)] + _cg_offsets(dims):
            g = len(grips)
            grips.append(anchors[own[0] + off[0], own[1] + off[1]])
            gmap.append(f"0m {'gvp' if off == (0, 0) else 'gv'} {v}")
            if off != (0, 0):
                extra.append(g)
        if extra:
            compound.append(f"0m cg {v} 4 {' '.join(map(str, dims))} "
                            f"{' '.join(map(str, extra))}")
    return grips, gmap, compound


def write(surface: TSpline, stream: IO[str]) -> None:
    """Write ``surface`` as a ``.tsm`` file (the subset :func:`read` reads).

    Repeated interior knots become zero knot intervals. Raises :class:`WriteError` for a
    dimension above 3.
    """
    mesh = surface.tmesh
    if surface.dim > 3:
        raise WriteError(f"a TSM grip has 3 coordinates; the surface has dimension {surface.dim}")
    S, T = mesh.s_knots, mesh.t_knots
    verts, nbr = _domain_vertices(mesh)
    links = _half_edges(verts, nbr)
    w = surface.weights
    cp = np.zeros((len(surface), 3))
    cp[:, :surface.dim] = surface.control_points
    anchors = {tuple(a): n for n, a in enumerate(mesh.anchor_indices.tolist())}
    out = [HEADER, "", "degree 3", "cap-type 1", "star-smoothness 0", "units 1 millimeters",
           "force-bezier-end-conditions 1"]
    if S[0] != 0 or T[0] != 0:
        out.append(f"{ORIGIN_COMMENT} {S[0]} {T[0]}")
    out += _topology_records(links, verts, nbr, S, T)
    grips, gmap, compound = _grip_records(verts, anchors, mesh.M, mesh.N)
    if len(grips) != len(anchors):
        raise WriteError(f"the T-mesh's {len(anchors)} anchors do not map onto the "
                         f"{len(grips)} grips of its domain vertices")
    out += ["0m odd-grip-map"] + gmap + compound
    for n in grips:
        x, y, z = cp[n]
        out.append(f"0g {_fmt(x)} {_fmt(y)} {_fmt(z)} {_fmt(w[n])}")
    out += ["", "tol 1e-05", "ver 904", ""]
    text = "\n".join(out)
    _check_read_back(surface, text)
    stream.write(text)


def _functions(surface: TSpline) -> dict:
    """Blending functions by their knot values -> (point, weight)."""
    mesh = surface.tmesh
    S, T = mesh.s_knots, mesh.t_knots
    si, ti = mesh.anchor_knot_indices
    return {(tuple(S[q] for q in a), tuple(T[q] for q in b)): (tuple(p), w)
            for a, b, p, w in zip(si.tolist(), ti.tolist(), surface.control_points.tolist(),
                                  surface.weights.tolist())}


def _check_read_back(surface: TSpline, text: str) -> None:
    """Refuse a file that would read back as another T-spline.

    A .tsm knows lines by knot value: a piece of a repeated-knot line that no zero-length
    edge joins to its twin line is read on the first of the equal-valued lines, which can
    change the blending functions of anchors beside a T-junction ending on it.
    """
    back = read(text.encode("utf-8"), "<written>")
    if back.tmesh == surface.tmesh:
        return
    mine = _functions(surface)
    pad = np.zeros((len(surface), 3))
    pad[:, :surface.dim] = surface.control_points
    mine = {k: (tuple(pad[n]), w) for n, (k, (_, w)) in enumerate(mine.items())}
    if _functions(back) != mine:
        raise WriteError("the T-mesh has a piece of a repeated-knot line that no zero-length "
                         "edge joins to its twin line; a .tsm (knot lines by value) would "
                         "read it back as another T-spline")


def _register() -> None:
    from . import Format, register_format
    register_format(Format("tsm", (".tsm",), reader=read, writer=write, binary=False))


_register()
