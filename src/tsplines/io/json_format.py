"""The tsplines JSON format, version 1 (specification: ``docs/format.md``).

A file is one JSON object::

    {"format": "tsplines", "version": 1, "name": "...", "description": "...",
     "knots": {"s": ["0", "0", "0", "0", "1/3", ...], "t": [...]},
     "edges": {"horizontal": [[j, i0, i1], ...], "vertical": [[i, j0, j1], ...]},
     "control_points": [{"anchor": [i, j], "point": [x, y, z], "weight": 1.0}, ...]}

Knots are exact strings (``str(Fraction)``); edges are the maximal segments of the
index-space T-mesh; each control point names its anchor. ``weight`` may be omitted
(default 1); the writer omits it for non-rational surfaces and writes it on every point
otherwise. Floats are written with ``repr`` and so round-trip bit-exactly.

The reader needs nothing beyond the standard library: it checks the document itself and
raises :class:`~tsplines.errors.ReadError` naming the file and the JSON location of the
first problem, e.g. ``"mesh.json: control_points[3].anchor: (4, 7) is not an anchor"``.
``jsonschema`` is used only by the tests, against ``tsplines/schema/tspline-1.schema.json``.

A text in the writer's own layout (one control point per line) has its control points
read with array operations (:mod:`tsplines.io.json_fast`); any other text, and any text
with a problem, is read by the careful reader above, so results and messages are the
same either way (``tests/test_json_fast.py``).
"""

from __future__ import annotations

import json
import math
import re
from typing import IO, NamedTuple

import numpy as np

from ..errors import GeometryError, KnotError, ReadError, TMeshError, WriteError
from ..knots import float_knot_defect, to_knot
from ..surface import TSpline, control_point_defect
from ..tmesh import TMesh
from .json_fast import control_point_table, split_control_points

FORMAT = "tsplines"
VERSION = 1
SUPPORTED_VERSIONS = (1,)

# integer, fraction p/q (q > 0) or plain decimal; the writer writes str(Fraction)
KNOT_PATTERN = re.compile(r"[+-]?[0-9]+(/0*[1-9][0-9]*|\.[0-9]+)?")

_TOP_REQUIRED = ("format", "version", "knots", "edges", "control_points")
_TOP_OPTIONAL = ("name", "description")


class JsonDocument(NamedTuple):
    """A read JSON document: the surface and its optional ``name`` and ``description``."""

    surface: TSpline
    name: str | None
    description: str | None


# ---------------------------------------------------------------------- parsing helpers
class _BadNumber:
    """Stands in for a non-finite JSON number (``NaN``, ``Infinity``, ``1e999``) so the
    structural checks can report it with its location."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


class _Object(dict):
    """A JSON object that remembers keys given more than once (json keeps the last)."""

    duplicate_keys: tuple = ()


def _object_pairs(pairs) -> _Object:
    obj = _Object(pairs)
    if len(obj) != len(pairs):
        seen, dups = set(), []
        for key, _ in pairs:
            if key in seen and key not in dups:
                dups.append(key)
            seen.add(key)
        obj.duplicate_keys = tuple(dups)
    return obj


def _parse_float(text: str):
    value = float(text)
    return value if math.isfinite(value) else _BadNumber(text)


def _describe(value) -> str:
    """A short phrase naming a JSON value's type (and the value, if small)."""
    if isinstance(value, _BadNumber):
        return f"the non-finite number {value.text}"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        shown = value if len(value) <= 20 else value[:17] + "..."
        return f"a string ({json.dumps(shown)})"
    if isinstance(value, int):
        return f"an integer ({value})" if abs(value) < 10 ** 20 else "a huge integer"
    if isinstance(value, float):
        return f"a number ({value!r})"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, (list, tuple)):
        return "an array"
    return f"a {type(value).__name__}"


class _Reader:
    """Checks a parsed document field by field; every failure names the JSON location."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, message: str):
        raise ReadError(f"{self.source}: {where}: {message}" if where else
                        f"{self.source}: {message}")

    def obj(self, value, where: str, required: tuple, optional: tuple = ()) -> dict:
        if not isinstance(value, dict):
            self.fail(where, f"expected an object, got {_describe(value)}")
        for key in getattr(value, "duplicate_keys", ()):
            self.fail(where, f"field {key!r} is given more than once")
        for key in value:
            if key not in required and key not in optional:
                known = ", ".join(required + optional)
                self.fail(where, f"unknown field {key!r} (expected: {known})")
        for key in required:
            if key not in value:
                self.fail(where, f"missing field {key!r}")
        return value

    def array(self, value, where: str, length: int | None = None) -> list:
        if not isinstance(value, list):
            self.fail(where, f"expected an array, got {_describe(value)}")
        if length is not None and len(value) != length:
            self.fail(where, f"expected an array of {length} entries, got {len(value)}")
        return value

    def string(self, value, where: str) -> str:
        if not isinstance(value, str):
            self.fail(where, f"expected a string, got {_describe(value)}")
        return value

    def integer(self, value, where: str) -> int:
        """An integer; a number with zero fractional part (``2.0``) counts, as in JSON Schema."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected an integer, got {_describe(value)}")
        if isinstance(value, float):
            if not value.is_integer():
                self.fail(where, f"expected an integer, got {_describe(value)}")
            value = int(value)
        return value

    def index(self, value, where: str, upper: int, what: str) -> int:
        """A non-negative integer index at most ``upper``."""
        k = self.integer(value, where)
        if k < 0:
            self.fail(where, f"{what} index {k} is negative")
        if k > upper:
            self.fail(where, f"{what} index {k} is out of range 0..{upper}")
        return k

    def number(self, value, where: str) -> float:
        """A finite number (int or float, not bool) as a float."""
        if isinstance(value, _BadNumber):
            self.fail(where, f"{value.text} is not allowed: numbers must be finite")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a number, got {_describe(value)}")
        try:
            out = float(value)
        except OverflowError:
            out = math.inf
        if not math.isfinite(out):
            self.fail(where, f"{_describe(value)} is too large: numbers must be finite")
        return out

    def knot(self, value, where: str):
        if isinstance(value, str):
            if not KNOT_PATTERN.fullmatch(value):
                self.fail(where, f"cannot read the knot value {json.dumps(value)}: expected an "
                          "integer, a fraction p/q or a decimal such as \"0.25\"")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(where, f"expected a knot value (a string such as \"1/3\" or a number), "
                      f"got {_describe(value)}")
        try:
            knot = to_knot(value, where=where)
        except KnotError as exc:
            self.fail(where, str(exc).split(": ", 1)[-1])
        problem = float_knot_defect(knot)
        if problem:
            self.fail(where, problem)
        return knot


# ---------------------------------------------------------------------- reading
def _parse(data: bytes | str, source: str):
    if isinstance(data, bytes):
        try:
            data = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ReadError(f"{source}: not UTF-8 text (invalid byte at offset "
                            f"{exc.start})") from None
    try:
        return json.loads(data, parse_constant=_BadNumber, parse_float=_parse_float,
                          object_pairs_hook=_object_pairs)
    except json.JSONDecodeError as exc:
        truncated = exc.pos >= len(data.rstrip())
        hint = " (the file looks truncated)" if truncated and data.strip() else ""
        if not data.strip():
            raise ReadError(f"{source}: invalid JSON: the file is empty") from None
        raise ReadError(f"{source}: invalid JSON at line {exc.lineno}, column {exc.colno}: "
                        f"{exc.msg}{hint}") from None
    except RecursionError:
        raise ReadError(f"{source}: invalid JSON: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer literal above Python's digit limit
        raise ReadError(f"{source}: invalid JSON: {exc}") from None


def from_dict(doc, *, source: str = "<document>") -> TSpline:
    """The surface of a parsed JSON document (a dict as produced by :func:`to_dict`).

    ``doc`` is not modified. ``source`` names the document in error messages.

    Raises
    ------
    ReadError
        On any malformed field, with the JSON location, or an invalid T-mesh (the
        :class:`~tsplines.errors.TMeshError` is chained).
    """
    return document_from_dict(doc, source=source).surface


def document_from_dict(doc, *, source: str = "<document>") -> JsonDocument:
    """Like :func:`from_dict`, also returning the document's ``name`` and ``description``."""
    r = _Reader(source)
    _check_format(r, doc)
    r.obj(doc, "", _TOP_REQUIRED, _TOP_OPTIONAL)
    name = r.string(doc["name"], "name") if "name" in doc else None
    description = r.string(doc["description"], "description") if "description" in doc else None
    mesh = _read_tmesh(r, doc, source)
    points, weights = _read_control_points(r, doc["control_points"], mesh)
    try:
        surface = TSpline(mesh, points, weights)
    except (GeometryError, TMeshError) as exc:  # the checks above should prevent this
        raise ReadError(f"{source}: {exc}") from exc
    return JsonDocument(surface, name, description)


def _check_format(r: _Reader, doc) -> None:
    """A JSON object of format "tsplines" in a version this reader knows."""
    if not isinstance(doc, dict):
        r.fail("", f"expected a JSON object at the top level, got {_describe(doc)}")
    if "format" not in doc:
        r.fail("", "not a tsplines file: missing field 'format' (expected \"tsplines\")")
    if doc["format"] != FORMAT:
        r.fail("format", "not a tsplines file: expected \"tsplines\", got "
               f"{_describe(doc['format'])}")
    if "version" not in doc:
        r.fail("", "missing field 'version'")
    version = r.integer(doc["version"], "version")
    if version not in SUPPORTED_VERSIONS:
        r.fail("version", f"unsupported format version {version} (this reader knows "
               f"version {', '.join(map(str, SUPPORTED_VERSIONS))}); a newer tsplines may "
               "read it")


def _read_tmesh(r: _Reader, doc, source: str) -> TMesh:
    """The checked T-mesh of the document's knots and edges."""
    knots = r.obj(doc["knots"], "knots", ("s", "t"))
    s = [r.knot(v, f"knots.s[{k}]") for k, v in enumerate(r.array(knots["s"], "knots.s"))]
    t = [r.knot(v, f"knots.t[{k}]") for k, v in enumerate(r.array(knots["t"], "knots.t"))]
    m, n = len(s) - 1, len(t) - 1
    edges = r.obj(doc["edges"], "edges", ("horizontal", "vertical"))
    horizontal = _read_segments(r, edges, "horizontal", n, m, "row", "column")
    vertical = _read_segments(r, edges, "vertical", m, n, "column", "row")
    try:
        return TMesh(s, t, horizontal, vertical).check()
    except (TMeshError, KnotError) as exc:
        raise ReadError(f"{source}: {exc}") from exc


def _read_segments(r: _Reader, edges, kind: str, line_max: int, pos_max: int,
                   line_what: str, pos_what: str) -> list[tuple[int, int, int]]:
    """The ``edges.<kind>`` segments ``[line, start, stop]``, indices in range."""
    out = []
    for k, seg in enumerate(r.array(edges[kind], f"edges.{kind}")):
        where = f"edges.{kind}[{k}]"
        r.array(seg, where, 3)
        line = r.index(seg[0], f"{where}[0]", line_max, line_what)
        a = r.index(seg[1], f"{where}[1]", pos_max, pos_what)
        b = r.index(seg[2], f"{where}[2]", pos_max, pos_what)
        if a >= b:
            r.fail(where, f"start {a} must be less than stop {b}")
        out.append((line, a, b))
    return out


def _read_control_points(r: _Reader, items, mesh: TMesh):
    """Points (one per anchor, in anchor order) and weights of ``control_points``."""
    anchors = mesh.anchor_indices
    position = {(int(i), int(j)): p for p, (i, j) in enumerate(anchors.tolist())}
    cps = r.array(items, "control_points")
    n_anchors = len(anchors)
    points = [None] * n_anchors
    weights = np.ones(n_anchors)
    seen: dict[int, int] = {}
    dim = None
    for k, cp in enumerate(cps):
        where = f"control_points[{k}]"
        r.obj(cp, where, ("anchor", "point"), ("weight",))
        p = _control_point_anchor(r, cp, where, mesh, position, seen)
        seen[p] = k
        coords = r.array(cp["point"], f"{where}.point")
        if not coords:
            r.fail(f"{where}.point", "a point needs at least one coordinate")
        if dim is None:
            dim = len(coords)
        elif len(coords) != dim:
            r.fail(f"{where}.point", f"has {len(coords)} coordinates but control_points[0].point "
                   f"has {dim}: all points must have the same dimension")
        points[p] = [r.number(x, f"{where}.point[{c}]") for c, x in enumerate(coords)]
        if "weight" in cp:
            w = r.number(cp["weight"], f"{where}.weight")
            if not w > 0:
                r.fail(f"{where}.weight", f"weights must be positive, got {w!r}")
            weights[p] = w
    if len(seen) < n_anchors:
        missing = next(q for q in range(n_anchors) if q not in seen)
        r.fail("control_points", f"anchor {tuple(anchors[missing].tolist())} has no control "
               f"point ({n_anchors} anchors, {len(cps)} control points)")
    points = np.array(points, dtype=np.float64)
    problem = control_point_defect(points, weights)
    if problem:  # e.g. coordinates so large that evaluation would overflow
        what, p, message = problem
        r.fail(f"control_points[{seen[p]}].{what}", f"anchor {tuple(anchors[p].tolist())} "
               f"{'point' if what == 'point' else 'weight'} {message}")
    return points, weights


def _control_point_anchor(r: _Reader, cp, where: str, mesh: TMesh, position: dict,
                          seen: dict) -> int:
    """The position of a control point's anchor: an anchor of the mesh, not given before."""
    anchor = r.array(cp["anchor"], f"{where}.anchor", 2)
    i = r.index(anchor[0], f"{where}.anchor[0]", mesh.M, "column")
    j = r.index(anchor[1], f"{where}.anchor[1]", mesh.N, "row")
    p = position.get((i, j))
    if p is None:
        r.fail(f"{where}.anchor", f"index point ({i}, {j}) is not an anchor of the T-mesh "
               "(anchors are the vertices with 2 <= i <= M-2 and 2 <= j <= N-2)")
    if p in seen:
        r.fail(f"{where}.anchor", f"duplicate anchor ({i}, {j}), already given by "
               f"control_points[{seen[p]}]")
    return p


def _fast_document(data: bytes | str, source: str) -> JsonDocument | None:
    """The document of a text in the writer's layout, its control points read with
    array operations (:mod:`tsplines.io.json_fast`); ``None`` when anything is off
    (then the careful reader reads the text and reports the problem)."""
    split = split_control_points(data)
    if split is None:
        return None
    head, body = split
    r = _Reader(source)
    try:
        doc = _parse(head, source)
        _check_format(r, doc)
        r.obj(doc, "", _TOP_REQUIRED, _TOP_OPTIONAL)
        if not (isinstance(doc["control_points"], list) and not doc["control_points"]):
            return None
        name = r.string(doc["name"], "name") if "name" in doc else None
        description = (r.string(doc["description"], "description") if "description" in doc
                       else None)
        first = _first_line(body)
        if not (isinstance(first, dict) and list(first) in (["anchor", "point"],
                                                           ["anchor", "point", "weight"])
                and isinstance(first["point"], list)):
            return None
        mesh = _read_tmesh(r, doc, source)
    except (ReadError, ValueError, RecursionError):  # the careful reader says what
        return None
    dim, rational = len(first["point"]), "weight" in first
    table = control_point_table(body, dim, rational)
    if table is None:
        return None
    found = _fast_points(table, mesh, dim, rational)
    if found is None:
        return None
    try:
        surface = TSpline(mesh, *found)
    except (GeometryError, TMeshError):
        return None
    return JsonDocument(surface, name, description)


def _first_line(body):
    """The first control point of ``body`` (bytes or a memoryview) as json reads it."""
    size = 1 << 12
    while True:
        text = bytes(body[:size])
        end = text.find(b"\n", 1)
        if end > 0 or len(text) < size:
            break
        size *= 4
    return json.loads(text[:len(text) if end < 0 else end].strip().rstrip(b","))


def _fast_points(table: np.ndarray, mesh: TMesh, dim: int, rational: bool):
    """``(points, weights)`` in anchor order from the rows ``(i, j, point.., weight)``,
    or ``None`` unless every anchor of ``mesh`` is given once with sound numbers."""
    anchors = mesh.anchor_indices
    ij = table[:, :2]
    if len(table) != len(anchors) or not np.isfinite(ij).all() or (ij != np.floor(ij)).any():
        return None
    i, j = ij[:, 0], ij[:, 1]
    if i.min() < 0 or i.max() > mesh.M or j.min() < 0 or j.max() > mesh.N:
        return None
    n1 = mesh.N + 1
    keys = i.astype(np.int64) * n1 + j.astype(np.int64)
    want = anchors[:, 0] * n1 + anchors[:, 1]
    order = None
    if not np.array_equal(keys, want):  # another order: each anchor once, then sorted
        order = np.argsort(keys, kind="stable")
        if not np.array_equal(keys[order], want):
            return None
    points = table[:, 2:2 + dim]
    weights = table[:, 2 + dim] if rational else np.ones(len(table))
    if order is not None:
        points, weights = points[order], weights[order]
    points, weights = np.ascontiguousarray(points), np.ascontiguousarray(weights)
    if control_point_defect(points, weights) is not None:
        return None
    return points, weights


def _document(data: bytes | str, source: str) -> JsonDocument:
    """The document of a JSON text: the fast path, else the careful reader."""
    fast = _fast_document(data, source)
    return fast if fast is not None else document_from_dict(_parse(data, source), source=source)


def loads(data: bytes | str, source: str = "<string>") -> TSpline:
    """The surface of a JSON text (``bytes`` are decoded as UTF-8)."""
    return _document(data, source).surface


def read(data: bytes, source: str) -> TSpline:
    """Format reader for :func:`tsplines.io.read`: the surface of a file's bytes."""
    return loads(data, source)


def read_document(path) -> JsonDocument:
    """Read a JSON file with its ``name`` and ``description``."""
    from . import checked_fspath, read_file_bytes
    path = checked_fspath(path, ReadError)
    return _document(read_file_bytes(path), path)


# ---------------------------------------------------------------------- writing
def to_dict(surface: TSpline, *, name: str | None = None, description: str | None = None) -> dict:
    """The JSON document of a surface, as a dict of plain Python values.

    ``name`` and ``description`` are written when given. ``weight`` is written on every
    control point of a rational surface and omitted otherwise (it defaults to 1).
    """
    doc = _head_dict(surface, name, description)
    mesh = surface.tmesh
    rational = surface.is_rational
    cps = []
    for (i, j), point, w in zip(mesh.anchor_indices.tolist(), surface.control_points.tolist(),
                                surface.weights.tolist()):
        entry = {"anchor": [i, j], "point": point}
        if rational:
            entry["weight"] = w
        cps.append(entry)
    doc["control_points"] = cps
    return doc


def _head_dict(surface: TSpline, name, description) -> dict:
    """Every field of the document but ``control_points`` (which :func:`to_dict` adds)."""
    if not isinstance(surface, TSpline):
        raise WriteError(f"expected a TSpline, got {type(surface).__name__}")
    for key, value in (("name", name), ("description", description)):
        if value is not None and not isinstance(value, str):
            raise WriteError(f"{key} must be a string, got {type(value).__name__}")
    mesh = surface.tmesh
    doc: dict = {"format": FORMAT, "version": VERSION}
    if name is not None:
        doc["name"] = name
    if description is not None:
        doc["description"] = description
    doc["knots"] = {"s": [str(k) for k in mesh.s_knots], "t": [str(k) for k in mesh.t_knots]}
    doc["edges"] = {"horizontal": mesh.horizontal.tolist(), "vertical": mesh.vertical.tolist()}
    return doc


def _point_lines(surface: TSpline):
    """The text of each control point entry, as ``json.dumps`` of :func:`to_dict`'s
    entries writes it, without a dict per point: ``json.dumps`` of a block of points
    (at most 1/64 of them) at a time, split into the points' texts."""
    anchors = surface.tmesh.anchor_indices.tolist()
    points = surface.control_points.tolist()
    weights = surface.weights.tolist() if surface.is_rational else None
    step = max(1, len(points) // 64)
    for a in range(0, len(points), step):
        texts = _dumps(points[a:a + step])[2:-2].split("], [")
        if weights is None:
            for (i, j), p in zip(anchors[a:a + step], texts):
                yield f'{{"anchor": [{i}, {j}], "point": [{p}]}}'
        else:
            for (i, j), p, w in zip(anchors[a:a + step], texts,
                                    _dumps(weights[a:a + step])[1:-1].split(", ")):
                yield f'{{"anchor": [{i}, {j}], "point": [{p}], "weight": {w}}}'


def _document_chunks(surface: TSpline, name, description):
    """The text of the document of ``surface``, as ``_chunks(to_dict(...))`` gives it."""
    doc = _head_dict(surface, name, description)
    if not (np.isfinite(surface.control_points).all() and np.isfinite(surface.weights).all()):
        return _chunks(to_dict(surface, name=name, description=description))  # json refuses
    doc["control_points"] = _PointTexts(_point_lines(surface))
    return _chunks(doc)


def _dumps(value) -> str:
    # repr floats round-trip exactly; NaN cannot occur in a TSpline but is refused anyway
    return json.dumps(value, allow_nan=False, ensure_ascii=False)


class _PointTexts(NamedTuple):
    """``control_points`` of a document being written, as the entries' JSON texts."""

    texts: object  # an iterable of str


def _chunks(doc: dict):
    """The text of ``doc``: one line per scalar field, edge and control point
    (``control_points`` a list of entries or :class:`_PointTexts`)."""
    yield "{\n"
    keys = list(doc)
    for n, key in enumerate(keys):
        value = doc[key]
        end = ",\n" if n < len(keys) - 1 else "\n"
        if key == "knots":
            yield (f'  "knots": {{\n    "s": {_dumps(value["s"])},\n'
                   f'    "t": {_dumps(value["t"])}\n  }}{end}')
        elif key == "edges":
            yield '  "edges": {\n'
            for m, kind in enumerate(("horizontal", "vertical")):
                segs = value[kind]
                body = ",\n".join(f"      {_dumps(s)}" for s in segs)
                close = "," if m == 0 else ""
                yield (f'    "{kind}": [\n{body}\n    ]{close}\n' if segs
                       else f'    "{kind}": []{close}\n')
            yield f"  }}{end}"
        elif key == "control_points":
            lines = value.texts if isinstance(value, _PointTexts) else map(_dumps, value)
            yield '  "control_points": [' + ",".join(f"\n    {t}" for t in lines) + "\n"
            yield f"  ]{end}"
        else:
            yield f"  {_dumps(key)}: {_dumps(value)}{end}"
    yield "}\n"


def dumps(surface: TSpline, *, name: str | None = None, description: str | None = None) -> str:
    """The JSON text of a surface (see :func:`to_dict`)."""
    return "".join(_document_chunks(surface, name, description))


def write(surface: TSpline, stream: IO[str], *, name: str | None = None,
          description: str | None = None) -> None:
    """Format writer for :func:`tsplines.io.write`: write the JSON text to a text stream."""
    for chunk in _document_chunks(surface, name, description):
        stream.write(chunk)


def _register():
    from . import Format, register_format
    register_format(Format("json", (".json",), reader=read, writer=write, binary=False))


_register()
