"""TSM (.tsm, T-Splines for Rhino, #TS0200) import and export.

The hand-written files in tests/data (tjunction.tsm, tjunction_rational.tsm) describe this
T-spline (s in [0, 1], t in [0, 2]; s intervals 1/3 and 2/3 written as floats, t intervals
1/2 and 3/2): the faces [0, 1/3] x [0, 1/2], [1/3, 1] x [0, 1/2] and the top face
[0, 1] x [1/2, 2], whose bottom side has a T-junction at (1/3, 1/2); Bézier end conditions
on every boundary vertex. Its index space, by hand: S = [0,0,0,0,1/3,1,1,1,1],
T = [0,0,0,0,1/2,2,2,2,2]; column 4 (s = 1/3) runs from row 0 to row 4 only; 23 anchors.
The evaluation below uses knot quintuples worked out by hand from that picture and the
naive B-spline of tests/reference.py, nothing of tsplines.
"""

from __future__ import annotations

import itertools
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tsplines
from tsplines import ReadError, TMesh, TSpline, UnsupportedModelError, WriteError
from tsplines.testing import random_tspline, same_tspline

from reference import basis_1d

DATA = Path(__file__).parent / "data"
S = [0, 0, 0, 0, Fraction(1, 3), 1, 1, 1, 1]
T = [0, 0, 0, 0, Fraction(1, 2), 2, 2, 2, 2]


def _point(i, j):  # the grip table the files were written from
    return (2.5 * i, 1.5 * j - 0.25 * i, (i * j) % 5 - 2)


def _weight(i, j):
    return (1.0, 1.25, 1.5)[(i + j) % 3]


def _hand_anchors():
    return [(i, j) for i in range(2, 7) for j in range(2, 7) if not (i == 4 and j >= 5)]


def _hand_quintuples(i, j):
    """Knot index quintuples by hand: rows 5 and 6 do not see column 4."""
    cols = [0, 1, 2, 3, 5, 6, 7, 8] if j >= 5 else list(range(9))
    k = cols.index(i)
    return cols[k - 2:k + 3], list(range(j - 2, j + 3))


def _hand_evaluate(params, rational):
    pts = np.zeros((len(params), 3))
    for r, (s, t) in enumerate(params):
        num, den = np.zeros(3), 0.0
        for i, j in _hand_anchors():
            si, ti = _hand_quintuples(i, j)
            ns, _ = basis_1d([S[a] for a in si], s, 1.0)
            nt, _ = basis_1d([T[b] for b in ti], t, 2.0)
            w = _weight(i, j) if rational else 1.0
            num += w * ns * nt * np.array(_point(i, j))
            den += w * ns * nt
        pts[r] = num / den
    return pts


def _diag(points):
    p = np.asarray(points, dtype=float)
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))


def _params(n=60, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.random((n, 2)) * [1.0, 2.0]
    corners = [[0, 0], [1, 0], [0, 2], [1, 2], [1 / 3, 0.5], [0.5, 2]]
    return np.vstack([p, corners])


def _transform(text, scale=1.0, shift=0.0):
    """The file with every grip's coordinates mapped to x * scale + shift."""
    def fix(m):
        x, y, z, w = (float(v) for v in m.group(1).split())
        return "0g " + " ".join(repr(c * scale + shift) for c in (x, y, z)) + f" {w!r}"
    return re.sub(r"^0g (.*)$", fix, text, flags=re.M)


def _read_text(tmp_path, text, name="x.tsm"):
    path = tmp_path / name
    path.write_text(text)
    return tsplines.read(path)


# ------------------------------------------------------------------ hand-written files
@pytest.mark.parametrize("name, rational", [("tjunction", False), ("tjunction_rational", True)])
def test_hand_file_index_space(name, rational):
    s = tsplines.read(DATA / f"{name}.tsm")
    expected = TMesh(S, T, [(j, 0, 8) for j in range(9)],
                     [(i, 0, 8) for i in (0, 1, 2, 3, 5, 6, 7, 8)] + [(4, 0, 4)])
    assert s.tmesh == expected
    assert s.tmesh.s_knots[4] == Fraction(1, 3)  # 0.3333333333333333 in the file, snapped
    assert [tuple(a) for a in s.tmesh.anchor_indices.tolist()] == sorted(_hand_anchors())
    for (i, j), p, w in zip(s.tmesh.anchor_indices.tolist(), s.control_points, s.weights):
        assert tuple(p) == _point(i, j)
        assert w == (_weight(i, j) if rational else 1.0)
    assert s.is_rational == rational


@pytest.mark.parametrize("name, rational", [("tjunction", False), ("tjunction_rational", True)])
@pytest.mark.parametrize("scale, shift", [(1.0, 0.0), (1.0, 1e6), (1.0, 1e9), (1e-6, 0.0),
                                          (1e6, 0.0)])
def test_hand_file_against_hand_evaluation(tmp_path, name, rational, scale, shift):
    text = _transform((DATA / f"{name}.tsm").read_text(), scale, shift)
    s = _read_text(tmp_path, text)
    params = _params()
    want = _hand_evaluate(params, rational) * scale + shift
    got = s.evaluate(params)
    diag = _diag(s.control_points)
    # 1e-12 of the spread, plus the rounding floor of coordinates that far from 0 (a
    # translated copy's coordinates themselves carry eps * |P|)
    floor = 8 * np.finfo(float).eps * float(np.abs(s.control_points).max())
    assert np.abs(got - want).max() <= 1e-12 * diag + floor


def test_hand_file_partition_of_unity():
    # the T-spline is standard: the hand basis sums to 1 (a check on the hand quintuples)
    s = tsplines.read(DATA / "tjunction.tsm")
    flat = TSpline(s.tmesh, np.ones((len(s), 1)))
    assert np.allclose(flat.evaluate(_params()), 1.0, rtol=0, atol=1e-14)


# ------------------------------------------------------------------ generated grids
def grid_tsm(na, nb, faces=None, *, ds=None, dt=None, grips=True, header=None):
    """A TSM file of unit faces (a, b) of an na x nb grid (all, or the set ``faces``),
    written independently of tsplines.io.tsm; intervals ds[a], dt[b] (default 1)."""
    faces = sorted(faces if faces is not None else itertools.product(range(na), range(nb)))
    fset = set(faces)
    ds = ds or [1] * na
    dt = dt or [1] * nb
    step = ((1, 0), (0, 1), (-1, 0), (0, -1))

    def left_face(p, d):  # the unit face on the left of the unit link from p in direction d
        a, b = p
        return {0: (a, b), 1: (a - 1, b), 2: (a - 1, b - 1), 3: (a, b - 1)}[d]

    links = {}  # (p, d) -> face or -1
    for a, b in faces:
        corners = [(a, b), (a + 1, b), (a + 1, b + 1), (a, b + 1)]
        for k, d in enumerate((0, 1, 2, 3)):
            p = corners[k]
            q = (p[0] + step[d][0], p[1] + step[d][1])
            links[p, d] = (a, b)
            if (q, (d + 2) % 4) not in links:
                links[q, (d + 2) % 4] = -1
    for key in list(links):
        p, d = key
        f = left_face(p, d)
        links[key] = f if f in fset else -1
    verts = sorted({p for p, _ in links})
    vid = {p: n for n, p in enumerate(verts)}
    order = sorted(links, key=lambda k: (k[0], k[1]))
    lid = {k: n for n, k in enumerate(order)}
    face_id = {f: n for n, f in enumerate(faces)}
    nxt, flag = {}, {}
    for (p, d) in order:
        q = (p[0] + step[d][0], p[1] + step[d][1])
        for turn, fl in ((1, 0), (0, 1), (3, 2)):
            nd = (d + turn) % 4
            if (q, nd) in links and links[q, nd] == links[p, d]:
                nxt[p, d] = (q, nd)
                flag[q, nd] = fl
                break
    prev = {v: k for k, v in nxt.items()}
    edges = []
    for (p, d) in order:
        if d in (0, 1):
            edges.append((p, d))
    eid = {}
    for n, (p, d) in enumerate(edges):
        q = (p[0] + step[d][0], p[1] + step[d][1])
        eid[p, d] = eid[q, (d + 2) % 4] = n
    out = header or ["#TS0200", "degree 3", "force-bezier-end-conditions 1"]
    out = list(out)
    for f in faces:
        p = (f[0], f[1])
        out.append(f"f {lid[p, 0]} 0")
    for p, d in edges:
        x = ds[p[0]] if d == 0 else dt[p[1]]
        out.append(f"e {lid[p, d]} {x}")
    for p in verts:
        d = next(d for d in range(4) if (p, d) in links)
        out.append(f"v {lid[p, d]} {('EAST', 'NORTH', 'WEST', 'SOUTH')[d]}")
    for k in order:
        p, d = k
        q = (p[0] + step[d][0], p[1] + step[d][1])
        face = links[k]
        out.append(f"l {lid[prev[k]]} {lid[nxt[k]]} {lid[q, (d + 2) % 4]} {vid[p]} "
                   f"{face_id[face] if face != -1 else -1} {eid[k]} {flag[k]}")
    if grips:
        lines, cgs, pts = [], [], []
        for v, (a, b) in enumerate(verts):
            inward = {"N": b == 0, "W": a == na, "S": b == nb, "E": a == 0}
            dims = [int(inward[c]) for c in "NWSE"]
            offs = []
            unit = {"N": (0, 1), "W": (-1, 0), "S": (0, -1), "E": (1, 0)}
            for k, c in enumerate("NWSE"):
                if dims[k]:
                    offs.append(unit[c])
                    if dims[(k + 1) % 4]:
                        c2 = "NWSE"[(k + 1) % 4]
                        offs.append((unit[c][0] + unit[c2][0], unit[c][1] + unit[c2][1]))
            lines.append(f"0m gvp {v}")
            pts.append((a, b, 0.0))
            extra = []
            for o in offs:
                extra.append(len(pts))
                lines.append(f"0m gv {v}")
                pts.append((a + 0.25 * o[0], b + 0.25 * o[1], 0.0))
            if extra:
                cgs.append(f"0m cg {v} 4 {' '.join(map(str, dims))} {' '.join(map(str, extra))}")
        out += lines + cgs + [f"0g {x} {y} {z} 1" for x, y, z in pts]
    return "\n".join(out) + "\n"


def test_generated_grid_is_the_bspline(tmp_path):
    s = _read_text(tmp_path, grid_tsm(3, 2, ds=[1, 2, 0.5], dt=[0.25, 4]))
    ku = [0, 0, 0, 0, 1, 3, Fraction(7, 2), Fraction(7, 2), Fraction(7, 2), Fraction(7, 2)]
    kv = [0, 0, 0, 0, Fraction(1, 4), Fraction(17, 4), Fraction(17, 4), Fraction(17, 4),
          Fraction(17, 4)]
    assert s.tmesh == TMesh.from_grid(ku, kv)


# ------------------------------------------------------------------ refusals
def _expect(tmp_path, text, error, *fragments):
    with pytest.raises(error) as info:
        _read_text(tmp_path, text)
    msg = str(info.value)
    assert "x.tsm" in msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_refuses_hole(tmp_path):
    faces = [f for f in itertools.product(range(3), range(3)) if f != (1, 1)]
    _expect(tmp_path, grid_tsm(3, 3, faces), UnsupportedModelError, "2 boundary loops",
            "holes or several regions")


def test_refuses_several_regions(tmp_path):
    _expect(tmp_path, grid_tsm(3, 1, [(0, 0), (2, 0)]), UnsupportedModelError,
            "2 boundary loops", "several regions")


def test_refuses_l_shaped_domain(tmp_path):
    _expect(tmp_path, grid_tsm(2, 2, [(0, 0), (1, 0), (0, 1)]), UnsupportedModelError,
            "boundary is not a rectangle")


def test_refuses_star_point(tmp_path):
    text = (DATA / "tjunction.tsm").read_text()
    # link 6 (from vertex 6, the T-junction) claims a corner: three corners at vertex 6
    text = text.replace("l 4 16 7 6 2 3 1\n", "l 4 16 7 6 2 3 0\n")
    _expect(tmp_path, text, UnsupportedModelError, "vertex 6", "star point", "valence 3",
            "line 27")


def test_refuses_inconsistent_knot_intervals(tmp_path):
    text = (DATA / "tjunction.tsm").read_text().replace("e 8 1\n", "e 8 1.25\n")
    _expect(tmp_path, text, UnsupportedModelError, "do not add up")


@pytest.mark.parametrize("edit, error, fragments", [
    (("degree 3", "degree 2"), UnsupportedModelError, ("line 3", "only cubic")),
    (("force-bezier-end-conditions 1", "force-bezier-end-conditions 0"), UnsupportedModelError,
     ("Bézier end conditions",)),
    (("ver 904", "crease 3 1"), UnsupportedModelError, ("record 'crease'",)),
    (("#TS0200", "#TS0100"), ReadError, ("not a TSM file",)),
    (("e 8 1\n", "e 8 x\n"), ReadError, ("line 15", "expected a number")),
    (("e 8 1\n", "e 8 -1\n"), ReadError, ("negative knot interval",)),
    (("l 11 18 1 0 0 0 0", "l 11 18 1 0 0 0 7"), UnsupportedModelError, ("corner flag 7",)),
    (("l 11 18 1 0 0 0 0", "l 11 18 40 0 0 0 0"), ReadError, ("link 40 does not exist",)),
    (("l 11 18 1 0 0 0 0", "l 11 18 2 0 0 0 0"), ReadError, ("does not point back",)),
    (("0m cg 1 4 1 0 0 0 6", "0m cg 1 4 0 0 0 0"), UnsupportedModelError,
     ("vertex 1", "end-condition grip rows [0, 0, 0, 0]")),
    (("ec 7 0", "ec 9 0"), UnsupportedModelError, ("interior edge 9",)),
    (("ec 7 0", "ec 7 1"), UnsupportedModelError, ("edge condition 1",)),
    (("0m gvp 6\n", ""), ReadError, ("23 grips", "22 grip-to-vertex")),
    (("v 16 NORTH", "v 16 UP"), ReadError, ("unknown direction 'UP'",)),
    (("v 16 NORTH", "v 16 SOUTH"), UnsupportedModelError, ("vertex 7", "runs NORTH")),
])
def test_refusals_name_what_and_where(tmp_path, edit, error, fragments):
    text = (DATA / "tjunction.tsm").read_text()
    assert edit[0] in text
    _expect(tmp_path, text.replace(edit[0], edit[1], 1), error, *fragments)


def test_refuses_a_grip_less_weight(tmp_path):
    text = (DATA / "tjunction_rational.tsm").read_text()
    text = re.sub(r"^(0g \S+ \S+ \S+) 1\.25$", r"\1 0", text, count=1, flags=re.M)
    _expect(tmp_path, text, ReadError, "weight 0.0 must be positive")


@settings(max_examples=80)
@given(data=st.data())
def test_damaged_files_raise_read_errors_only(tmp_path_factory, data):
    # any damage to a valid file either still reads or raises a ReadError (never a bare
    # KeyError, IndexError, ...)
    lines = (DATA / "tjunction_rational.tsm").read_text().splitlines()
    k = data.draw(st.integers(1, len(lines) - 1))
    words = lines[k].split()
    kind = data.draw(st.sampled_from(["drop line", "drop word", "change word", "duplicate"]))
    if kind == "drop line":
        del lines[k]
    elif kind == "duplicate":
        lines.insert(k, lines[k])
    elif words:
        w = data.draw(st.integers(0, len(words) - 1))
        if kind == "drop word":
            del words[w]
        else:
            words[w] = data.draw(st.sampled_from(["-1", "0", "1", "2", "7", "99", "0.5", "x",
                                                  "NORTH", "nan", "1e308"]))
        lines[k] = " ".join(words)
    path = tmp_path_factory.mktemp("dmg") / "d.tsm"
    path.write_text("\n".join(lines) + "\n")
    try:
        tsplines.read(path)
    except ReadError as exc:
        assert "d.tsm" in str(exc)


def test_errors_are_read_errors():
    assert issubclass(UnsupportedModelError, ReadError)


# ------------------------------------------------------------------ export and round trip
def _round_trip(surface, tmp_path):
    path = tmp_path / "rt.tsm"
    tsplines.write(surface, path)
    return tsplines.read(path)


@pytest.mark.parametrize("name", ["non_as", "rational", "t_junctions", "tensor_grid"])
def test_examples_round_trip_exactly(tmp_path, name):
    s = tsplines.io.example(name)
    back = _round_trip(s, tmp_path)
    assert back.tmesh == s.tmesh
    assert np.array_equal(back.control_points[:, :s.dim], s.control_points)
    assert np.array_equal(back.weights, s.weights)


def test_paper_fig7_round_trip_same_surface(tmp_path):
    # its column 9 ends on frame row 2; a .tsm has no boundary strip, the reader continues
    # strip lines to the outer frame line: the same blending functions, another tmesh
    s = tsplines.io.example("paper_fig7")
    back = _round_trip(s, tmp_path)
    assert same_tspline(back, s)
    assert back.tmesh != s.tmesh


def test_hand_file_round_trip(tmp_path):
    for name in ("tjunction", "tjunction_rational"):
        s = tsplines.read(DATA / f"{name}.tsm")
        back = _round_trip(s, tmp_path)
        assert back.tmesh == s.tmesh
        assert np.array_equal(back.control_points, s.control_points)
        assert np.array_equal(back.weights, s.weights)


def test_origin_kept(tmp_path):
    s = tsplines.io.example("t_junctions")
    shifted = TSpline(TMesh([k + Fraction(5, 3) for k in s.tmesh.s_knots],
                            [k - 7 for k in s.tmesh.t_knots],
                            s.tmesh.horizontal, s.tmesh.vertical), s.control_points, s.weights)
    back = _round_trip(shifted, tmp_path)
    assert back.tmesh == shifted.tmesh


@settings(max_examples=25)
@given(seed=st.integers(0, 10**6), rational=st.booleans(), mult=st.booleans())
def test_random_round_trip_exact(tmp_path_factory, seed, rational, mult):
    s = random_tspline(8, 9, seed=seed, removals=14, rational=rational,
                       multiplicities=(1, 1, 2, 3) if mult else (1,))
    tmp = tmp_path_factory.mktemp("rt")
    if mult:
        try:
            back = _round_trip(s, tmp)
        except WriteError as exc:  # refused rather than read back as another T-spline
            assert "repeated-knot line" in str(exc)
            assert not (tmp / "rt.tsm").exists()
            return
    else:
        back = _round_trip(s, tmp)
    assert same_tspline(back, s)
    if not mult:
        assert back.tmesh == s.tmesh
        assert np.array_equal(back.control_points, s.control_points)
        assert np.array_equal(back.weights, s.weights)


def test_repeated_knot_piece_not_joined_reads_on_the_first_line(tmp_path):
    # column 5 (s = 1/8, like column 4) has a piece on rows 7..8 that no zero-length edge
    # joins to column 4: a .tsm cannot tell the two lines apart there, the reader puts it
    # on column 4; the blending functions (and so the surface) are the same
    s = random_tspline(8, 9, seed=26166, removals=14, multiplicities=(1, 1, 2, 3))
    assert s.tmesh.s_knots[4] == s.tmesh.s_knots[5]
    back = _round_trip(s, tmp_path)
    assert [5, 7, 8] in s.tmesh.vertical.tolist()
    assert [4, 7, 8] in back.tmesh.vertical.tolist()
    assert same_tspline(back, s)


def test_repeated_knot_piece_that_would_change_the_surface_is_refused(tmp_path):
    # row 5 (t = 23/64, like row 4) has a piece on columns 4..6 joined to nothing; column 5
    # ends on it, and anchor (7, 5) sees column 5 only if the piece stays on row 5
    s = random_tspline(8, 9, seed=117, removals=14, rational=True, multiplicities=(1, 1, 2, 3))
    assert s.tmesh.t_knots[4] == s.tmesh.t_knots[5] and [5, 4, 6] in s.tmesh.horizontal.tolist()
    with pytest.raises(WriteError, match="repeated-knot line"):
        tsplines.write(s, tmp_path / "x.tsm")
    assert not (tmp_path / "x.tsm").exists()


def test_lower_dimension_padded_and_too_high_refused(tmp_path):
    s = tsplines.io.example("t_junctions")
    flat = TSpline(s.tmesh, s.control_points[:, :2], s.weights)
    back = _round_trip(flat, tmp_path)
    assert np.array_equal(back.control_points[:, :2], flat.control_points)
    assert not back.control_points[:, 2].any()
    four = TSpline(s.tmesh, np.hstack([s.control_points, s.control_points[:, :1]]))
    with pytest.raises(WriteError, match="dimension 4"):
        tsplines.write(four, tmp_path / "four.tsm")
    assert not (tmp_path / "four.tsm").exists()


def test_cli_convert_tsm(tmp_path, capsys):
    from tsplines.cli import main
    out = tmp_path / "tj.json"
    assert main(["convert", str(DATA / "tjunction_rational.tsm"), str(out)]) == 0
    s = tsplines.read(out)
    assert s.tmesh == tsplines.read(DATA / "tjunction_rational.tsm").tmesh
    back = tmp_path / "tj.tsm"
    assert main(["convert", str(out), str(back)]) == 0
    again = tsplines.read(back)
    assert again.tmesh == s.tmesh and np.array_equal(again.weights, s.weights)
    assert tsplines.io.json_format.read_document(out).name == "tjunction_rational"
    assert main(["convert", str(out), str(tmp_path / "n.tsm"), "--name", "x"]) == 2
    assert "apply to .json output only" in capsys.readouterr().err
    assert not (tmp_path / "n.tsm").exists()
    bad = tmp_path / "hole.tsm"
    bad.write_text(grid_tsm(3, 3, [f for f in itertools.product(range(3), range(3))
                                   if f != (1, 1)]))
    assert main(["convert", str(bad), str(tmp_path / "hole.json")]) == 2
    assert "holes or several regions" in capsys.readouterr().err
    assert not (tmp_path / "hole.json").exists()
