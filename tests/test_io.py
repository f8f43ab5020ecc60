"""The JSON file format: exact round trips, schema, bad input, atomic writes, examples."""

from __future__ import annotations

import copy
import json
import os
import re
import tempfile
from fractions import Fraction
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, strategies as st

import tsplines
from tsplines import ReadError, TMesh, TMeshError, TSpline, WriteError
from tsplines.io import json_format
from tsplines.testing import random_bspline, random_tspline, sample_params

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"tensor_grid": True, "t_junctions": True, "non_as": False, "rational": True}
VALIDATOR = jsonschema.Draft202012Validator(tsplines.io.schema())


def bits(a) -> np.ndarray:
    """The raw bits of a float array, so -0.0 != 0.0 and NaN payloads count."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_identical(a: TSpline, b: TSpline) -> None:
    assert a.tmesh == b.tmesh
    assert np.array_equal(bits(a.control_points), bits(b.control_points))
    assert np.array_equal(bits(a.weights), bits(b.weights))
    params = sample_params(a, 200)
    assert np.array_equal(bits(a.evaluate(params)), bits(b.evaluate(params)))


def small_surface(rational: bool = False) -> TSpline:
    """A 25-point T-spline with two T-junctions (the example of docs/format.md)."""
    k = ["0", "0", "0", "0", "1/2", "1", "1", "1", "1"]
    mesh = TMesh.from_grid(k, k).without_segments(vertical=[(4, 3, 4)])
    rng = np.random.default_rng(7)
    n = len(mesh.anchor_indices)
    return TSpline(mesh, rng.normal(size=(n, 3)), rng.uniform(0.5, 2, n) if rational else None)


@pytest.fixture
def doc() -> dict:
    return json_format.to_dict(small_surface(rational=True), name="small")


def read_error(doc_or_text, source="bad.json") -> str:
    """Read a document (dict) or text and return the ReadError message; the dict must
    come back unchanged."""
    if isinstance(doc_or_text, dict):
        before = copy.deepcopy(doc_or_text)
        with pytest.raises(ReadError) as info:
            json_format.from_dict(doc_or_text, source=source)
        assert doc_or_text == before, "the reader modified its input"
    else:
        with pytest.raises(ReadError) as info:
            json_format.loads(doc_or_text, source)
    message = str(info.value)
    assert message.startswith(source + ":"), message
    assert "\n" not in message
    return message


# ---------------------------------------------------------------------- examples
def test_bundled_examples_are_listed():
    assert set(EXAMPLES) <= set(tsplines.io.example_names())


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_valid_schema_and_properties(name):
    path = tsplines.io.example_path(name)
    assert path == tsplines.io.example_path(name + ".json")
    VALIDATOR.validate(json.loads(path.read_text()))
    surface = tsplines.io.example(name)
    assert surface.tmesh.is_valid()
    assert surface.tmesh.is_analysis_suitable() is EXAMPLES[name]
    assert surface.dim == 3
    assert surface.is_rational is (name == "rational")
    if name == "t_junctions":
        missing = {bit for _, bit in surface.tmesh.t_junctions()}
        assert len(surface.tmesh.t_junctions()) >= 4 and len(missing) == 4
    if name == "tensor_grid":
        assert not surface.tmesh.t_junctions()
        steps = np.diff([float(x) for x in surface.tmesh.s_knots[3:-3]])
        assert len(set(steps.round(12))) > 1, "knots should be non-uniform"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_round_trip_exact(name, tmp_path):
    doc = json_format.read_document(tsplines.io.example_path(name))
    out = tmp_path / f"{name}.json"
    tsplines.write(doc.surface, out, name=doc.name, description=doc.description)
    assert_identical(doc.surface, tsplines.read(out))
    # the bundled file is exactly what the writer writes (examples are regenerable)
    assert out.read_bytes() == tsplines.io.example_path(name).read_bytes()


def test_rational_example_is_an_exact_torus():
    surface = tsplines.io.example("rational")
    p = surface.evaluate(sample_params(surface, 2000))
    rho = np.hypot(p[:, 0], p[:, 1])
    assert np.abs(np.hypot(rho - 2.0, p[:, 2]) - 0.5).max() < 1e-13


def test_docs_example_reads_and_matches_schema():
    text = (ROOT / "docs" / "format.md").read_text()
    block = re.search(r"```json\n(.*?)```", text, re.S).group(1)
    VALIDATOR.validate(json.loads(block))
    surface = json_format.loads(block, "format.md")
    assert surface.tmesh == small_surface().tmesh
    # column 4 stops at row 3 (missing edge up) and starts again at row 4 (missing edge down)
    assert [((i, j), b) for (i, j), b in surface.tmesh.t_junctions()] == [((4, 3), 8), ((4, 4), 4)]
    assert len(surface.tmesh.anchor_indices) == len(surface) == 25


def test_top_level_read_write_exported():
    assert tsplines.read is tsplines.io.read and tsplines.write is tsplines.io.write
    assert {"read", "write"} <= set(tsplines.__all__)


# ---------------------------------------------------------------------- round trips
@given(seed=st.integers(0, 2**32 - 1), dim=st.integers(1, 3), rational=st.booleans(),
       removals=st.integers(0, 16), tensor=st.booleans())
def test_round_trip_random_exact(seed, dim, rational, removals, tensor):
    if tensor:
        surface = random_bspline(5, 6, dim, seed=seed, rational=rational)
    else:
        surface = random_tspline(8, 9, dim, seed=seed, removals=removals, rational=rational)
    text = json_format.dumps(surface)
    doc = json.loads(text)
    VALIDATOR.validate(doc)
    assert ("weight" in doc["control_points"][0]) is surface.is_rational
    assert_identical(surface, json_format.loads(text))


def test_round_trip_through_file_keeps_special_floats(tmp_path):
    surface = small_surface(rational=True)
    cp = surface.control_points.copy()
    cp[0] = [-0.0, 5e-324, 1.2345678901234567e300]  # signed zero, subnormal, huge
    cp[1] = [0.1, 1 / 3, -2.0 ** -1074]
    surface = surface.with_control_points(cp)
    path = tmp_path / "s.json"
    tsplines.write(surface, path)
    assert_identical(surface, tsplines.read(path))
    assert tsplines.read(str(path)).tmesh == surface.tmesh


def test_knot_forms_accepted(doc):
    # strings of every grammar form, integers and floats (by repr) all give exact knots
    doc["knots"]["s"] = [0, "0", "+0", 0.0, "0.5", 1, "1.0", "2/2", "1/1"]
    doc["knots"]["t"] = ["0"] * 4 + [0.5] + ["1"] * 4
    mesh = json_format.from_dict(doc).tmesh
    assert mesh.s_knots == (0, 0, 0, 0, Fraction(1, 2), 1, 1, 1, 1)
    assert mesh.t_knots == mesh.s_knots
    doc["knots"]["s"][4] = 0.1  # a float is taken by its repr: 1/10, not the binary double
    assert json_format.from_dict(doc).tmesh.s_knots[4] == Fraction(1, 10)


def test_weights_optional_and_points_in_any_order(doc):
    surface = json_format.from_dict(doc)
    shuffled = copy.deepcopy(doc)
    shuffled["control_points"].reverse()
    assert_identical(surface, json_format.from_dict(shuffled))
    for cp in doc["control_points"][::2]:
        del cp["weight"]
    mixed = json_format.from_dict(doc)
    assert np.array_equal(mixed.weights[::2], np.ones(len(mixed.weights[::2])))
    assert np.array_equal(mixed.weights[1::2], surface.weights[1::2])


def test_non_rational_written_without_weights():
    doc = json_format.to_dict(small_surface(rational=False))
    assert all("weight" not in cp for cp in doc["control_points"])
    assert "name" not in doc and "description" not in doc
    assert json_format.from_dict(doc).weights.tolist() == [1.0] * 25


def test_integral_floats_count_as_integers(doc):
    doc["version"] = 1.0
    doc["edges"]["vertical"][0] = [0.0, 0, 8.0]
    doc["control_points"][0]["anchor"] = [2.0, 2]
    assert json_format.from_dict(doc).tmesh == small_surface().tmesh
    VALIDATOR.validate(doc)  # JSON Schema agrees


def test_overlapping_segments_are_merged(doc):
    doc["edges"]["horizontal"] = [[j, 0, 5] for j in range(9)] + [[j, 3, 8] for j in range(9)]
    assert json_format.from_dict(doc).tmesh == small_surface().tmesh


# ---------------------------------------------------------------------- bad input
def _set(path, value):
    def mutate(d):
        *head, last = path
        for key in head:
            d = d[key]
        d[last] = value
    return mutate


def _delete(path):
    def mutate(d):
        *head, last = path
        for key in head:
            d = d[key]
        del d[last]
    return mutate


CP = "control_points"
BAD_DOCS = [
    # (mutation, message fragments)
    (_set(["format"], "meshio"), ["format", "not a tsplines file", '"meshio"']),
    (_delete(["format"]), ["missing field 'format'"]),
    (_set(["version"], 2), ["version", "unsupported format version 2"]),
    (_delete(["version"]), ["missing field 'version'"]),
    (_set(["version"], "1"), ["version", "expected an integer", 'a string ("1")']),
    (_set(["version"], True), ["version", "expected an integer", "boolean"]),
    (_set(["extra"], 1), ["unknown field 'extra'"]),
    (_set(["name"], 3), ["name", "expected a string"]),
    (_delete(["knots"]), ["missing field 'knots'"]),
    (_delete(["knots", "t"]), ["knots", "missing field 't'"]),
    (_set(["knots"], [0, 1]), ["knots", "expected an object, got an array"]),
    (_set(["knots", "s"], "0 0 0 0 1"), ["knots.s", "expected an array"]),
    (_set(["knots", "s", 4], "1/0"), ["knots.s[4]", "cannot read the knot value", "1/0"]),
    (_set(["knots", "s", 4], "one half"), ["knots.s[4]", "cannot read the knot value"]),
    (_set(["knots", "t", 4], None), ["knots.t[4]", "expected a knot value", "null"]),
    (_set(["knots", "t", 4], False), ["knots.t[4]", "boolean"]),
    (_delete(["edges", "vertical"]), ["edges", "missing field 'vertical'"]),
    (_set(["edges", "vertical", 3], [3, 0]), ["edges.vertical[3]", "3 entries, got 2"]),
    (_set(["edges", "vertical", 3], [3, -1, 8]), ["edges.vertical[3][1]", "row index -1 is negative"]),
    (_set(["edges", "vertical", 3], [3, 0, 8.5]), ["edges.vertical[3][2]", "expected an integer", "8.5"]),
    (_set(["edges", "vertical", 3], [3, "0", 8]), ["edges.vertical[3][1]", "expected an integer", "string"]),
    (_set(["edges", "horizontal", 3], [3, 8, 0]), ["edges.horizontal[3]", "start 8 must be less than stop 0"]),
    (_set(["edges", "horizontal", 3], [9, 0, 8]), ["edges.horizontal[3][0]", "row index 9 is out of range 0..8"]),
    (_set(["edges", "horizontal", 3], [3, 0, 10**30]), ["edges.horizontal[3][2]", "out of range"]),
    (_set([CP], {}), ["control_points", "expected an array, got an object"]),
    (_set([CP, 3], [2, 5]), ["control_points[3]", "expected an object"]),
    (_delete([CP, 3, "anchor"]), ["control_points[3]", "missing field 'anchor'"]),
    (_set([CP, 3, "wieght"], 1.0), ["control_points[3]", "unknown field 'wieght'"]),
    (_set([CP, 3, "anchor"], [2, -3]), ["control_points[3].anchor[1]", "negative"]),
    (_set([CP, 3, "anchor"], [2, 3.5]), ["control_points[3].anchor[1]", "expected an integer"]),
    (_set([CP, 3, "anchor"], [2]), ["control_points[3].anchor", "2 entries, got 1"]),
    # every index point of 2..6 x 2..6 is a vertex of the small mesh: also remove column 4's
    # edge between rows 4 and 5, so (4, 4), inside the anchor range, lies on row 4 passing
    # straight through, and the control point that names it (control_points[12]) is wrong
    (_set(["edges", "vertical", 5], [4, 5, 8]),
     ["control_points[12].anchor", "(4, 4) is not an anchor"]),
    (_set([CP, 3, "anchor"], [1, 3]), ["control_points[3].anchor", "(1, 3) is not an anchor"]),
    (_set([CP, 3, "anchor"], [2, 2]), ["control_points[3].anchor", "duplicate anchor (2, 2)",
                                       "control_points[0]"]),
    (_delete([CP, 5]), ["control_points", "anchor (3, 2) has no control point", "25 anchors, 24"]),
    (_set([CP, 3, "point"], [1.0, "2.0", 3.0]), ["control_points[3].point[1]", "expected a number", "string"]),
    (_set([CP, 3, "point"], [1.0, True, 3.0]), ["control_points[3].point[1]", "expected a number", "boolean"]),
    (_set([CP, 3, "point"], [1.0, None, 3.0]), ["control_points[3].point[1]", "null"]),
    (_set([CP, 3, "point"], [1.0, 2.0]), ["control_points[3].point", "2 coordinates", "has 3"]),
    (_set([CP, 3, "point"], []), ["control_points[3].point", "at least one coordinate"]),
    (_set([CP, 3, "point"], [1.0, 10**400, 3.0]), ["control_points[3].point[1]", "too large"]),
    (_set([CP, 3, "weight"], 0), ["control_points[3].weight", "positive", "0.0"]),
    (_set([CP, 3, "weight"], -1.5), ["control_points[3].weight", "positive", "-1.5"]),
    (_set([CP, 3, "weight"], "1"), ["control_points[3].weight", "expected a number"]),
]


@pytest.mark.parametrize("mutate, fragments", BAD_DOCS,
                         ids=[f"{'-'.join(f[:1])}-{k}" for k, (_, f) in enumerate(BAD_DOCS)])
def test_bad_document(doc, mutate, fragments):
    mutate(doc)
    message = read_error(doc)
    for fragment in fragments:
        assert fragment in message, message


@pytest.mark.parametrize("k", [0, 2, 6, 7, 12, 27, 30, 41])
def test_bad_documents_also_fail_the_schema(doc, k):
    # the schema is meaningful: a sample of the bad documents above violate it too
    mutate, _ = BAD_DOCS[k]
    mutate(doc)
    assert not VALIDATOR.is_valid(doc)


def test_schema_itself_is_valid():
    jsonschema.Draft202012Validator.check_schema(tsplines.io.schema())
    assert tsplines.io.schema()["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def test_not_an_object():
    assert "expected a JSON object at the top level, got an array" in read_error("[1, 2]")
    assert "got a string" in read_error('"tsplines"')


TEXT_CASES = [
    ("", ["invalid JSON", "empty"]),
    ("{\"format\": \"tsplines\", \"version\": 1,", ["invalid JSON at line 1", "truncated"]),
    ("{format: 1}", ["invalid JSON at line 1, column 2"]),
    ("{\"format\": \"tsplines\", \"version\": NaN}", ["version", "NaN"]),
    ("{\"format\": \"tsplines\", \"version\": 1, \"format\": \"tsplines\"}",
     ["field 'format' is given more than once"]),
]


@pytest.mark.parametrize("text, fragments", TEXT_CASES)
def test_bad_text(text, fragments):
    message = read_error(text)
    for fragment in fragments:
        assert fragment in message, message


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_numbers_rejected(doc, literal):
    text = json_format.dumps(json_format.from_dict(doc))
    first = text.index('"point": [') + len('"point": [')
    text = text[:first] + literal + text[text.index(",", first):]
    message = read_error(text)
    assert "control_points[0].point[0]" in message and literal in message
    assert "finite" in message


def test_truncated_file(tmp_path):
    path = tmp_path / "cut.json"
    path.write_text(json_format.dumps(small_surface())[:-40])
    with pytest.raises(ReadError, match=r"cut\.json: invalid JSON .*truncated"):
        tsplines.read(path)


def test_not_utf8(tmp_path):
    path = tmp_path / "latin.json"
    path.write_bytes(b'{"format": "tsplines", "name": "caf\xe9"}')
    with pytest.raises(ReadError, match="latin.json: not UTF-8"):
        tsplines.read(path)


def test_topology_defects_reported_with_cause(doc):
    # cut row 4 (the only free row) between columns 3 and 5: the upper part of column 4
    # then ends at (4, 4) inside a face (rows 0..3 and 5..8, columns 0..3 and 5..8 are frame)
    doc["edges"]["horizontal"][4] = [4, 0, 3]
    doc["edges"]["horizontal"].append([4, 5, 8])
    with pytest.raises(ReadError) as info:
        json_format.from_dict(doc, source="t.json")
    message = str(info.value)
    assert message.startswith("t.json: invalid T-mesh:") and "dangling edge" in message
    assert "(4, 4)" in message
    assert isinstance(info.value.__cause__, TMeshError)
    assert [(d.kind, d.location) for d in info.value.__cause__.defects] == [("dangling", (4, 4))]


def test_unclamped_knots_and_frame_defects(doc):
    doc["knots"]["s"][0] = "-1"
    doc["edges"]["horizontal"][1] = [1, 0, 5]
    with pytest.raises(ReadError) as info:
        json_format.from_dict(doc, source="t.json")
    message = str(info.value)
    assert "not clamped at the start" in message and "frame row 1" in message
    assert {d.kind for d in info.value.__cause__.defects} >= {"knots", "frame"}


def test_read_path_errors(tmp_path):
    with pytest.raises(ReadError, match="nothing.json: no such file"):
        tsplines.read(tmp_path / "nothing.json")
    (tmp_path / "d.json").mkdir()
    with pytest.raises(ReadError, match="is a directory"):
        tsplines.read(tmp_path / "d.json")
    with pytest.raises(ReadError, match=r"unknown file extension '\.stl' \(known: \.json, \.tsm\)"):
        tsplines.read(tmp_path / "mesh.stl")
    (tmp_path / "mesh").write_text("{}")
    with pytest.raises(ReadError, match="no file extension"):
        tsplines.read(tmp_path / "mesh")
    # a directory is said first; a missing file before "no file extension"
    with pytest.raises(ReadError, match="is a directory, not a file"):
        tsplines.read(tmp_path)
    with pytest.raises(ReadError, match="nothing: no such file"):
        tsplines.read(tmp_path / "nothing")
    with pytest.raises(ReadError, match=r"unknown file extension '\.stl'"):
        tsplines.read(tmp_path / "nothing.stl")
    with pytest.raises(ReadError, match="expected a file path"):
        tsplines.read(42)
    with pytest.raises(ReadError, match="no bundled example named 'nope'"):
        tsplines.io.example("nope")


def test_file_format_override(tmp_path):
    path = tmp_path / "surface.txt"
    tsplines.write(small_surface(), path, file_format="json")
    assert_identical(small_surface(), tsplines.read(path, file_format="json"))
    with pytest.raises(ReadError, match="unknown file format 'xml'"):
        tsplines.read(path, file_format="xml")


# ---------------------------------------------------------------------- writing
def test_write_unknown_extension_and_bad_arguments(tmp_path):
    with pytest.raises(WriteError, match=r"unknown file extension '\.obj'"):
        tsplines.write(small_surface(), tmp_path / "x.obj")
    with pytest.raises(WriteError, match="expected a TSpline"):
        tsplines.write({"format": "tsplines"}, tmp_path / "x.json")
    with pytest.raises(WriteError, match="name must be a string"):
        tsplines.write(small_surface(), tmp_path / "x.json", name=5)
    with pytest.raises(WriteError, match="format 'json'.*nme"):
        tsplines.write(small_surface(), tmp_path / "x.json", nme="typo")
    assert list(tmp_path.iterdir()) == []


def test_write_missing_directory(tmp_path):
    target = tmp_path / "missing" / "x.json"
    with pytest.raises(WriteError) as info:
        tsplines.write(small_surface(), target)
    assert "does not exist" in str(info.value) and "\n" not in str(info.value)
    assert not target.parent.exists()


def test_write_into_a_file_as_directory(tmp_path):
    (tmp_path / "plain").write_text("x")
    with pytest.raises(WriteError, match="not a directory"):
        tsplines.write(small_surface(), tmp_path / "plain" / "x.json")


def test_write_onto_a_directory(tmp_path):
    (tmp_path / "d.json").mkdir()
    with pytest.raises(WriteError, match="is a directory"):
        tsplines.write(small_surface(), tmp_path / "d.json")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root ignores directory permissions")
def test_write_permission_denied(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(WriteError, match="permission denied"):
            tsplines.write(small_surface(), locked / "x.json")
    finally:
        locked.chmod(0o700)
    assert list(locked.iterdir()) == []


def _fail_after(monkeypatch, calls: int):
    """Make json.dumps (used for every chunk the writer emits) fail with a disk-full
    error after ``calls`` successful calls, i.e. midway through the file."""
    real = json.dumps
    count = {"n": 0}

    def dumps(*args, **kwargs):
        count["n"] += 1
        if count["n"] > calls:
            raise OSError(28, "No space left on device")
        return real(*args, **kwargs)

    monkeypatch.setattr(json, "dumps", dumps)
    return count


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    target = tmp_path / "new.json"
    count = _fail_after(monkeypatch, 20)
    with pytest.raises(WriteError, match="No space left on device") as info:
        tsplines.write(small_surface(), target)
    assert count["n"] > 20  # it really failed midway
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_existing_file(tmp_path, monkeypatch):
    target = tmp_path / "old.json"
    tsplines.write(small_surface(), target)
    before = target.read_bytes()
    _fail_after(monkeypatch, 30)
    with pytest.raises(WriteError):
        tsplines.write(small_surface(rational=True), target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["old.json"]


def test_failed_write_other_exception_propagates_and_cleans_up(tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        tsplines.write(small_surface(), tmp_path / "x.json")
    assert list(tmp_path.iterdir()) == []


def test_write_replaces_and_keeps_mode(tmp_path):
    target = tmp_path / "s.json"
    target.write_text("old content")
    target.chmod(0o640)
    tsplines.write(small_surface(), target)
    assert target.stat().st_mode & 0o777 == 0o640
    assert_identical(small_surface(), tsplines.read(target))
    fresh = tmp_path / "fresh.json"
    tsplines.write(small_surface(), fresh)
    mask = os.umask(0)
    os.umask(mask)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~mask


def test_written_text_layout():
    text = json_format.dumps(small_surface(rational=True), name="small", description="d")
    lines = text.splitlines()
    assert lines[0] == "{" and lines[-1] == "}" and text.endswith("\n")
    assert lines[1:4] == ['  "format": "tsplines",', '  "version": 1,', '  "name": "small",']
    assert '    {"anchor": [2, 2], "point": ' in text
    assert json.loads(text)["knots"]["s"][4] == "1/2"


def test_write_permission_denied_simulated(tmp_path, monkeypatch):
    # runs as root too: the temporary file cannot be created in the directory
    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    with pytest.raises(WriteError, match=r"cannot write .*x\.json: permission denied in directory"):
        tsplines.write(small_surface(), tmp_path / "x.json")
    assert list(tmp_path.iterdir()) == []


def test_failed_rename_cleans_up(tmp_path, monkeypatch):
    def cross_device(*args, **kwargs):
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(os, "replace", cross_device)
    with pytest.raises(WriteError, match="Invalid cross-device link"):
        tsplines.write(small_surface(), tmp_path / "x.json")
    assert list(tmp_path.iterdir()) == []
