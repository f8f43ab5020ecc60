"""`tsplines info` at scale: the fast paths it takes, against the code they replace.

* the number reader of ``tsplines.io.json_fast`` against ``float`` bit for bit on tokens
  around the edges of its exact path (19 and 20 mantissa characters, "0." prefixes,
  more digits than uint64 holds, exponents, halfway cases of the extended rounding);
* the rational layout's ``"weight"`` key (read under a mark) with the mark in the text;
* the element count from each cell's box against the graph components and against
  ``len(bezier_extraction)``;
* the report against ``validate()`` and ``bezier_extraction``;
* ``import tsplines`` without fitting and plotting, which are still there on first use.
"""

from __future__ import annotations

import random
import subprocess
import sys

import numpy as np
import pytest

import tsplines
from tsplines import TMesh, TSpline, bezier
from tsplines.cli import info
from tsplines.cli._common import Document
from tsplines.io import json_fast, json_format
from tsplines.testing import random_bspline, random_tspline


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def json_value(tok: str) -> float:
    """What json gives for a number token, as a float (an integer through int)."""
    return float(int(tok)) if tok.lstrip("-").isdigit() else float(tok)


def _token(r: random.Random) -> str:
    """A JSON number with a mantissa of 1-23 characters, often at the fast path's limits."""
    sign = "-" if r.random() < 0.5 else ""
    kind = r.randrange(6)
    digits = "".join(r.choice("0123456789") for _ in range(r.randrange(1, 23)))
    lead = str(r.randrange(1, 10))
    if kind == 0:  # an integer, up to 22 digits
        mant = lead + digits[:r.randrange(0, 21)]
    elif kind == 1:  # "0." and up to 21 fraction digits, some leading zeros
        mant = "0." + "0" * r.randrange(0, 4) + digits
    elif kind == 2:  # d.ddd with 17-20 characters (the u64 limit of the dot-as-digit)
        mant = lead + "." + (digits * 2)[:r.randrange(15, 19)]
    elif kind == 3:  # ipart of several digits and a fraction
        k = r.randrange(1, 12)
        mant = lead + digits[:k] + "." + (digits + "7" * 20)[k:k + r.randrange(1, 12)]
    elif kind == 4:  # repr of a random double, maybe scaled
        x = r.gauss(0, 1) * 10.0 ** r.randrange(-30, 30)
        return repr(x)
    else:  # a double's neighbourhood of a halfway case: 2**53 + 1 and scaled copies
        base = (2 ** 53 + 1) * 10 ** r.randrange(0, 4)
        return sign + str(base) + ("e" + str(r.randrange(-25, 5)) if r.random() < 0.5 else "")
    if r.random() < 0.4:
        mant += r.choice("eE") + r.choice(["", "+", "-"]) + str(r.randrange(0, 40)).zfill(
            r.randrange(1, 4))
    return sign + mant


@pytest.mark.parametrize("seed", range(4))
def test_number_reader_equals_float_at_its_limits(seed):
    r = random.Random(seed)
    toks = [_token(r) for _ in range(3000)]
    body = ("\n    " + ",\n    ".join(
        f'{{"anchor": [{2 + k % 5}, {k}], "point": [{t}, {toks[k - 1]}]}}'
        for k, t in enumerate(toks))).encode()
    table = json_fast.control_point_table(body, 2, False)
    assert table is not None
    assert bits(table[:, 2]).tolist() == bits([json_value(t) for t in toks]).tolist()
    assert bits(table[:, 3]).tolist() == bits([json_value(toks[k - 1])
                                               for k in range(len(toks))]).tolist()
    assert table[:, 0].tolist() == [2 + k % 5 for k in range(len(toks))]


@pytest.mark.parametrize("token", [
    "1.234567890123456789", "12345678901234567.8", "0.1234567890123456789",
    "-0.12345678901234567891", "0.0012345678901234567", "9999999999999999999",
    "99999999999999999999", "9.999999999999999999", "0.9999999999999999999e-5"])
def test_tokens_at_the_u64_limit(token):
    body = f'\n    {{"anchor": [2, 2], "point": [{token}]}}'.encode()
    table = json_fast.control_point_table(body, 1, False)
    assert bits(table[:, 2]).tolist() == bits([json_value(token)]).tolist()


def _outcome(text):
    try:
        return json_format.loads(text, "t.json")
    except tsplines.ReadError as exc:
        return str(exc)


def _careful(text):
    try:
        return json_format.document_from_dict(json_format._parse(text, "t.json"),
                                              source="t.json").surface
    except tsplines.ReadError as exc:
        return str(exc)


def test_weight_mark_in_the_text_is_not_taken_for_the_key():
    s = random_bspline(4, 4, 2, seed=3, rational=True)
    text = json_format.dumps(s)
    assert json_format._fast_document(text, "t.json") is not None  # the mark path works
    for edit in (text.replace('"weight": ', '"w#ight": ', 1),
                 text.replace('"weight": ', '"w#ight": '),
                 text.replace('"weight": ', '"weight": #', 1)):
        assert json_format._fast_document(edit, "t.json") is None
        a, b = _outcome(edit), _careful(edit)
        assert isinstance(a, str) and a == b


def _cases():
    out = [tsplines.io.example(k) for k in tsplines.io.example_names()]
    out += [random_tspline(6 + k % 7, 5 + k % 5, 1, seed=k, removals=k % 25) for k in range(40)]
    out += [random_bspline(5, 6, 1, seed=k) for k in range(4)]  # repeated knots
    return out


CASES = _cases()


@pytest.mark.parametrize("k", range(len(CASES)))
def test_faces_from_cell_boxes_equal_graph_components(k):
    for mesh in (CASES[k].tmesh, bezier.extended_tmesh(CASES[k].tmesh)):
        grids = bezier._rectangle_faces(mesh)
        assert grids is not None
        corner, right, above = grids
        a, b = np.nonzero(corner)
        got = zip(a.tolist(), right[a, b].tolist(), b.tolist(), above[a, b].tolist())
        assert sorted(got) == sorted(map(tuple, bezier._faces(mesh).tolist()))


@pytest.mark.parametrize("k", range(len(CASES)))
def test_element_count_and_report_equal_the_extraction(k):
    s = CASES[k]
    assert bezier.element_count(s) == len(bezier.bezier_extraction(s))
    r = info._report(Document("x", s, None, None))
    assert r["bezier_elements"] == len(bezier.bezier_extraction(s))
    assert r["valid"] and r["defects"] == [] and s.tmesh.validate() == []
    ranks = bezier._sorted_ranks(s.tmesh.s_knots)
    assert np.array_equal(ranks, bezier._value_ranks(s.tmesh.s_knots))


def test_an_l_shaped_face_is_left_to_the_graph():
    n = 9
    knots = list(range(n + 1))
    h = [(j, i, i + 1) for j in range(n + 1) for i in range(n) if (j, i) != (5, 4)]
    v = [(i, j, j + 1) for i in range(n + 1) for j in range(n) if (i, j) != (5, 4)]
    mesh = TMesh(knots, knots, h, v)  # cells (4, 4), (5, 4), (4, 5) form one L-shaped face
    assert "corner" in [d.kind for d in mesh.validate()]
    assert bezier._rectangle_faces(mesh) is None
    with pytest.raises(tsplines.TMeshError, match="non-rectangular face"):
        bezier._faces(mesh)
    assert bezier._sorted_ranks([0, 1, 1, 0]) is None


def test_import_leaves_fitting_for_later():
    code = ("import sys, tsplines; heavy = [m for m in ('tsplines.fitting', 'tsplines.plotting', "
            "'scipy.sparse.linalg', 'scipy.linalg') if m in sys.modules]; print(heavy); "
            "print(tsplines.simplify.__module__, tsplines.removal.__name__, "
            "tsplines.fit.__module__, len(set(tsplines.__all__) - set(dir(tsplines))))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "tsplines.simplification tsplines.removal tsplines.fitting 0"
    with pytest.raises(AttributeError):
        tsplines.no_such_name  # noqa: B018
    assert isinstance(tsplines.TSpline, type) and TSpline is tsplines.TSpline


def test_small_chunks_same_table_and_outcomes(monkeypatch):
    """Whole lines per chunk at any chunk size (windows that end inside a line, lines
    longer than the window), and damaged texts cut into many chunks: the same table, or
    the same error, as in one chunk."""
    import test_json_fast as tj
    s = random_tspline(9, 8, 3, seed=7, removals=10, rational=True)
    s = s.with_control_points(s.control_points * 1e-7)  # longer numbers
    text = json_format.dumps(s)
    body = json_fast.split_control_points(text.encode())[1]
    whole = json_fast.control_point_table(body, 3, True)
    assert whole is not None
    rng = random.Random(11)
    for chunk in (1, 7, 50, 64, 100, 333):
        monkeypatch.setattr(json_fast, "_CHUNK", chunk)
        got = json_fast.control_point_table(body, 3, True)
        assert got is not None and np.array_equal(bits(got), bits(whole)), chunk
        for _ in range(25):
            tj.assert_same_outcome(tj._damaged(rng))
