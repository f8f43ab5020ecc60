"""The vectorised JSON reading path (tsplines.io.json_fast) against the careful reader.

The careful reader (``document_from_dict(_parse(text))``: json with location-keeping
hooks, per-item checks) is the oracle: on every text, ``json_format.loads`` (fast path,
else the careful one) must give the same surface bit for bit, or the same ReadError
message. Also: the fast path is really taken on the writer's output, its number
conversion equals ``float`` bit for bit, and the vectorised T-junction search equals
the per-vertex rule it replaced.
"""

from __future__ import annotations

import json
import random
import re

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from tsplines import ReadError, TSpline
from tsplines.io import json_fast, json_format
from tsplines.testing import random_bspline, random_tspline
from tsplines.validity import DOWN, LEFT, RIGHT, UP, valence


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def identical(a: TSpline, b: TSpline) -> bool:
    return (a.tmesh == b.tmesh and np.array_equal(bits(a.control_points), bits(b.control_points))
            and np.array_equal(bits(a.weights), bits(b.weights)))


def careful(text):
    """The careful reader alone: the surface or the ReadError message."""
    try:
        return json_format.document_from_dict(json_format._parse(text, "t.json"),
                                              source="t.json").surface
    except ReadError as exc:
        return str(exc)


def public(text):
    """``json_format.loads`` (fast path first): the surface or the ReadError message."""
    try:
        return json_format.loads(text, "t.json")
    except ReadError as exc:
        return str(exc)


def assert_same_outcome(text) -> None:
    a, b = careful(text), public(text)
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
    else:
        assert identical(a, b)


def fast(text) -> TSpline | None:
    doc = json_format._fast_document(text, "t.json")
    return None if doc is None else doc.surface


def surfaces():
    """Random B-splines and T-splines, rational or not, dim 1..3, and copies translated
    by +1e6 / +1e9 and rescaled by 1e-6 / 1e6 (other exponents, more digits)."""
    out = []
    for seed in range(3):
        for dim in (1, 2, 3):
            rational = seed % 2 == 1
            out.append(random_bspline(5, 6, dim, seed=seed, rational=rational))
            out.append(random_tspline(8, 9, dim, seed=seed, removals=10, rational=rational))
    base = random_tspline(9, 8, 3, seed=11, removals=12, rational=True)
    for f in (lambda p: p + 1e6, lambda p: p + 1e9, lambda p: p * 1e-6, lambda p: p * 1e6,
              lambda p: p * 1e-300, lambda p: p * 1e300):
        out.append(base.with_control_points(f(base.control_points)))
    return out


SURFACES = surfaces()


# ---------------------------------------------------------------------- well-formed input
@pytest.mark.parametrize("k", range(len(SURFACES)))
def test_fast_path_taken_and_identical_to_careful(k):
    surface = SURFACES[k]
    text = json_format.dumps(surface, name="n", description="d")
    for data in (text, text.encode()):
        got = fast(data)
        assert got is not None, "the writer's layout must take the fast path"
        assert identical(got, surface)  # the round trip is bit-exact
        assert identical(got, careful(data))
    doc = json_format._fast_document(text, "t.json")
    assert (doc.name, doc.description) == ("n", "d")


def test_round_trip_through_files_bit_exact(tmp_path):
    for k, surface in enumerate(SURFACES[-6:]):
        path = tmp_path / f"s{k}.json"
        tsplines.write(surface, path)
        assert identical(tsplines.read(path), surface)
        tsplines.write(tsplines.read(path), tmp_path / "again.json")
        assert (tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_special_floats_and_signed_zero():
    surface = SURFACES[1]
    cp = surface.control_points.copy()
    cp[0, 0], cp[1, 0], cp[2, 0] = -0.0, 5e-324, -2.0 ** -1074
    cp[3, 0], cp[4, 0], cp[5, 0] = 1.2345678901234567e300, 2.2250738585072014e-308, 0.1
    s = surface.with_control_points(cp)
    got = fast(json_format.dumps(s))
    assert got is not None and identical(got, s)


def with_tokens(surface: TSpline, token) -> str:
    """The writer's text of ``surface`` with each coordinate written by ``token(x, k)``."""
    text = json_format.dumps(surface)
    head, _, _ = text.partition('  "control_points": [')
    lines = []
    for k, ((i, j), p) in enumerate(zip(surface.tmesh.anchor_indices.tolist(),
                                        surface.control_points.tolist())):
        coords = ", ".join(token(x, k * 7 + c) for c, x in enumerate(p))
        lines.append(f'    {{"anchor": [{i}, {j}], "point": [{coords}]}}')
    return head + '  "control_points": [\n' + ",\n".join(lines) + "\n  ]\n}\n"


def _forms(x: float, k: int) -> str:
    """Other JSON spellings of a float (or of an integer near it)."""
    r = random.Random(k)
    choice = r.randrange(7)
    if choice == 0:
        return format(x, f".{r.randrange(0, 25)}e")
    if choice == 1:
        return format(x, f".{r.randrange(1, 30)}e").replace("e", "E")
    if choice == 2:
        return format(x, f".{r.randrange(1, 25)}f")
    if choice == 3 and abs(x) < 1e280:
        return str(int(x * 10 ** r.randrange(0, 25)))
    if choice == 4:
        m, _, e = repr(x).partition("e")
        if not e:
            return m + "e+00" + str(r.randrange(0, 5)) if "." in m else m
        return repr(x).replace("e+", "e+0").replace("e-", "e-00")
    if choice == 5:
        return "-0" if r.random() < 0.5 else "-0.0"
    return repr(x)


@pytest.mark.parametrize("k", [0, 5, 9, len(SURFACES) - 3, len(SURFACES) - 1])
def test_number_spellings_identical_to_careful(k):
    surface = SURFACES[k]
    if surface.is_rational:
        surface = TSpline(surface.tmesh, surface.control_points)
    text = with_tokens(surface, _forms)
    got = fast(text)
    assert got is not None  # other spellings are still the layout
    assert identical(got, careful(text))


@settings(max_examples=60)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=40),
       st.integers(0, 10 ** 6))
def test_decimal_conversion_equals_float(values, seed):
    """The uint64 / extended-precision conversion (and its float fallback) against
    float(text) on hypothesis floats in several spellings."""
    r = random.Random(seed)
    toks = []
    for x in values:
        toks.append(_forms(x, r.randrange(10 ** 9)))
    body = ("\n    " + ",\n    ".join(
        f'{{"anchor": [2, {k}], "point": [{t}]}}' for k, t in enumerate(toks))).encode()
    table = json_fast.control_point_table(body, 1, False)
    assert table is not None
    expect = [float(int(t)) if t.lstrip("-").isdigit() else float(t) for t in toks]
    assert np.array_equal(bits(table[:, 2]), bits(expect))


# ---------------------------------------------------------------------- other input
_SMALL = random_tspline(8, 8, 3, seed=5, removals=8, rational=True)
_TEXT = json_format.dumps(_SMALL)


def _swap(old, new, count=1):
    return _TEXT.replace(old, new, count)


_FIRST = _TEXT[_TEXT.index('"point": [') + 10:].split(",")[0]  # the first coordinate
EDITS = {
    "indent 2 (json.dumps)": json.dumps(json.loads(_TEXT), indent=2),
    "one line": json.dumps(json.loads(_TEXT)),
    "crlf": _TEXT.replace("\n", "\r\n"),
    "tab": _swap("    {", "\t{"),
    "keys swapped": _swap('{"anchor": [2, 2], "point": [', '{"point": ['),
    "true": _swap(_FIRST, "true"),
    "string": _swap(_FIRST, '"1.5"'),
    "NaN": _swap(_FIRST, "NaN"),
    "1e999": _swap(_FIRST, "1e999"),
    "-1e999": _swap(_FIRST, "-1e999"),
    "huge int": _swap(_FIRST, "1" + "0" * 400),
    "leading zero": _swap(_FIRST, "01.5"),
    "leading zero exp ok": _swap(_FIRST, "1.5e007"),
    "dot end": _swap(_FIRST, "1."),
    "dot start": _swap(_FIRST, ".5"),
    "plus": _swap(_FIRST, "+1.5"),
    "double minus": _swap(_FIRST, "--1.5"),
    "two dots": _swap(_FIRST, "1.2.3"),
    "two exps": _swap(_FIRST, "1e2e3"),
    "exp dot": _swap(_FIRST, "1e2.5"),
    "bare exp": _swap(_FIRST, "1e"),
    "exp sign only": _swap(_FIRST, "1e+"),
    "anchor float": _swap('"anchor": [2, 2]', '"anchor": [2.0, 2e0]'),
    "anchor half": _swap('"anchor": [2, 2]', '"anchor": [2.5, 2]'),
    "anchor negative": _swap('"anchor": [2, 2]', '"anchor": [-2, 2]'),
    "anchor -0": _swap('"anchor": [2, 2]', '"anchor": [-0, 2]'),
    "anchor three": _swap('"anchor": [2, 2]', '"anchor": [2, 2, 2]'),
    "anchor big": _swap('"anchor": [2, 2]', '"anchor": [2, 99999999999999999999]'),
    "anchor duplicate": _swap('"anchor": [2, 3]', '"anchor": [2, 2]'),
    "weight zero": re.sub(r'"weight": [^}]*', '"weight": 0.0', _TEXT, count=1),
    "weight negative": _TEXT.replace('"weight": ', '"weight": -', 1),
    "extra field": _swap('"weight": ', '"extra": 1, "weight": '),
    "duplicate key": _swap('"weight": ', '"weight": 1.0, "weight": '),
    "dim mismatch": _swap(_FIRST + ",", _FIRST + ", 0.5,"),
    "unicode escape key": _swap('"anchor"', '"\\u0061nchor"'),
    "trailing comma": _TEXT.replace("}\n  ]", "},\n  ]"),
    "no points": _TEXT[:_TEXT.index('"control_points": [') + 19] + "]\n}\n",
    "bom": "\ufeff" + _TEXT,
    "second control_points": _TEXT.replace('"format"', '"control_points": [], "format"', 1),
    "comment-like tail": _TEXT + "x",
    "deep first line": _swap('"point": [' + _FIRST, '"point": [' + "[" * 100000 + _FIRST),
    "points reversed": None,  # filled below
}


def _reversed_points() -> str:
    head, _, rest = _TEXT.partition('  "control_points": [\n')
    lines = rest.split("\n  ]")[0].split(",\n")
    return head + '  "control_points": [\n' + ",\n".join(lines[::-1]) + "\n  ]\n}\n"


EDITS["points reversed"] = _reversed_points()


@pytest.mark.parametrize("name", sorted(EDITS))
def test_edited_text_same_outcome_as_careful(name):
    text = EDITS[name]
    assert text != _TEXT
    assert_same_outcome(text)
    assert_same_outcome(text.encode("utf-8"))


def test_edits_the_fast_path_still_takes():
    for name in ("leading zero exp ok", "anchor float", "points reversed"):
        got = fast(EDITS[name])
        assert got is not None, name
        assert identical(got, careful(EDITS[name]))


def test_edits_the_fast_path_declines():
    for name in ("true", "NaN", "1e999", "leading zero", "dot end", "plus", "two dots",
                 "anchor half", "anchor duplicate", "weight negative", "extra field",
                 "duplicate key", "indent 2 (json.dumps)", "bom", "second control_points"):
        assert fast(EDITS[name]) is None, name
        assert isinstance(careful(EDITS[name]), (str, TSpline))


_ALPHABET = list('0123456789-+.eE[]{},:" \n\tatn') + ["\\", "é", "1e5", "-0", "],"]


def _damaged(rng: random.Random) -> str:
    """The small text with one to three random edits, mostly among the control points."""
    text = _TEXT
    start = text.index('"control_points"')
    for _ in range(rng.randint(1, 3)):
        at = rng.randrange(start if rng.random() < 0.9 else 0, len(text))
        kind = rng.randrange(4)
        if kind == 0:
            text = text[:at] + text[at + 1:]
        elif kind == 1:
            text = text[:at] + rng.choice(_ALPHABET) + text[at:]
        elif kind == 2:
            text = text[:at] + rng.choice(_ALPHABET) + text[at + 1:]
        else:  # a digit changed: still valid most of the time
            digits = [k for k in range(at, min(len(text), at + 40)) if text[k].isdigit()]
            if digits:
                d = digits[0]
                text = text[:d] + str(rng.randrange(10)) + text[d + 1:]
    return text


def test_a_thousand_damaged_texts_same_outcome():
    rng = random.Random(20261217)
    outcomes = {"error": 0, "surface": 0, "fast": 0}
    for _ in range(1000):
        text = _damaged(rng)
        a, b = careful(text), public(text)
        if isinstance(a, str) or isinstance(b, str):
            assert a == b, text
            outcomes["error"] += 1
        else:
            assert identical(a, b)
            outcomes["surface"] += 1
            outcomes["fast"] += fast(text) is not None
    # the check has teeth: errors, surfaces, and surfaces read by the fast path
    assert min(outcomes.values()) >= 30, outcomes


@settings(max_examples=40)
@given(st.integers(0, 2 ** 32 - 1), st.booleans())
def test_damaged_random_surfaces_same_outcome(seed, bspline):
    rng = random.Random(seed)
    s = (random_bspline(5, 5, rng.randint(1, 3), seed=seed, rational=rng.random() < 0.5)
         if bspline else random_tspline(8, 8, 2, seed=seed, removals=6))
    text = json_format.dumps(s)
    at = rng.randrange(text.index('"control_points"'), len(text))
    text = text[:at] + rng.choice(_ALPHABET) + text[at + rng.randint(0, 1):]
    assert_same_outcome(text.encode())


# ---------------------------------------------------------------------- T-junctions
def _t_junctions_per_vertex(mesh):
    """The rule before vectorisation: a loop over the vertices."""
    keys, fl = mesh._vertex_keys
    n1, m, n = mesh.N + 1, mesh.M, mesh.N
    out = []
    for key, b in zip(keys.tolist(), fl.tolist()):
        if valence(b) != 3:
            continue
        i, j = divmod(key, n1)
        missing = 15 & ~b
        di, dj = {LEFT: (-1, 0), RIGHT: (1, 0), DOWN: (0, -1), UP: (0, 1)}[missing]
        if (2 <= min(i, i + di) and max(i, i + di) <= m - 2
                and 2 <= min(j, j + dj) and max(j, j + dj) <= n - 2):
            out.append(((i, j), missing))
    return out


@settings(max_examples=15)
@given(st.integers(0, 2 ** 32 - 1), st.integers(0, 30))
def test_t_junctions_equal_per_vertex_rule(seed, removals):
    mesh = random_tspline(9, 10, 1, seed=seed, removals=removals).tmesh
    got = mesh.t_junctions()
    assert got == _t_junctions_per_vertex(mesh)
    assert all(type(v) is int for (p, b) in got for v in (*p, b))


def _edge_flags_reference(mesh):
    """Bits of every touched point from the unit edges, by a dict."""
    flags: dict[int, int] = {}
    n1 = mesh.N + 1
    for j, a, b in mesh.horizontal.tolist():
        for i in range(a, b):
            flags[i * n1 + j] = flags.get(i * n1 + j, 0) | RIGHT
            flags[(i + 1) * n1 + j] = flags.get((i + 1) * n1 + j, 0) | LEFT
    for i, a, b in mesh.vertical.tolist():
        for j in range(a, b):
            flags[i * n1 + j] = flags.get(i * n1 + j, 0) | UP
            flags[i * n1 + j + 1] = flags.get(i * n1 + j + 1, 0) | DOWN
    keys = sorted(flags)
    return keys, [flags[k] for k in keys]


@settings(max_examples=12)
@given(st.integers(0, 2 ** 32 - 1), st.integers(0, 30), st.booleans())
def test_edge_flags_dense_and_sparse_equal_reference(seed, removals, spread):
    mesh = random_tspline(9, 10, 1, seed=seed, removals=removals).tmesh
    if spread:  # empty index lines make the grid sparse: the sorting path
        for v in ("1/7", "2/7", "3/7", "4/7"):
            mesh, _ = mesh.with_s_line(v)
        mesh = tsplines.TMesh(mesh.s_knots, mesh.t_knots, mesh.horizontal, mesh.vertical)
    keys, fl = mesh._flags_grid_sparse
    ref_keys, ref_fl = _edge_flags_reference(mesh)
    assert keys.tolist() == ref_keys and fl.tolist() == ref_fl
    assert fl.dtype == np.int8


def _crossings_brute_force(mesh):
    ext = mesh.extensions()
    hs = [e for e in ext if e.direction == "s"]
    vs = [e for e in ext if e.direction == "t"]
    return [(h, v) for h in hs for v in vs
            if h.start <= v.line <= h.stop and v.start <= h.line <= v.stop]


@settings(max_examples=12)
@given(st.integers(0, 2 ** 32 - 1), st.integers(5, 40))
def test_crossing_extensions_equal_brute_force(seed, removals):
    mesh = random_tspline(10, 10, 1, seed=seed, removals=removals).tmesh
    assert mesh.crossing_extensions() == _crossings_brute_force(mesh)


def test_crossing_extensions_of_the_non_as_example():
    mesh = tsplines.io.example("non_as").tmesh
    got = mesh.crossing_extensions()
    assert got and got == _crossings_brute_force(mesh)


@settings(max_examples=80)
@given(st.text(alphabet="0123456789-+.eE", min_size=1, max_size=7), st.integers(0, 2))
def test_random_number_tokens_same_outcome(token, slot):
    """A coordinate (or the weight) replaced by a random string of number characters:
    valid JSON numbers are read as json reads them, everything else as the careful
    reader reports it."""
    line = _TEXT[_TEXT.index('{"anchor": [2, 2]'):].split("\n")[0]
    point = line[line.index('"point": [') + 10:line.index("]", line.index('"point"'))]
    coords = point.split(", ")
    if slot < 2:
        coords[slot] = token
        new = line.replace(point, ", ".join(coords))
    else:
        new = line[:line.index('"weight": ') + 10] + token + "},"
    text = _TEXT.replace(line, new, 1)
    assert_same_outcome(text.encode())


@pytest.mark.parametrize("token", [
    "9007199254740993", "9007199254740993.0", "-9007199254740993e0", "9007199254740995",
    "1.00000000000000011102230246251565404236316680908203125", "0.30000000000000004",
    "2.2250738585072011e-308", "4.9406564584124654e-324", "1.7976931348623157e308",
    "123456789012345678", "1234567890123456789", "12345678901234567890", "1e22", "1e23",
    "8.988465674311579e307", "0.1e-26", "1e27", "1e-27", "-0.0", "-0", "0e5", "-0E-5"])
def test_hard_tokens_equal_float(token):
    """Halfway cases of the extended-precision rounding (2**53 + 1), more than 19
    digits, exponents beyond 27, signed zeros: bit for bit as json reads them."""
    body = f'\n    {{"anchor": [2, 2], "point": [{token}]}}'.encode()
    table = json_fast.control_point_table(body, 1, False)
    expect = float(int(token)) if token.lstrip("-").isdigit() else float(token)
    assert bits(table[:, 2]).tolist() == bits([expect]).tolist()
