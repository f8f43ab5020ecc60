""".iga: domain blocks and sets read (a GeoPDEs-style annotated sample written for these
tests), boundary side sets written and read back, volume elements refused."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import tsplines
from tsplines import ReadError, TSpline, UnsupportedModelError
from tsplines.bezier import bezier_extraction
from tsplines.export import SIDE_SETS, evaluate_iga, read_iga, write_iga
from tsplines.testing import random_tspline

DATA = Path(__file__).parent / "data"
SAMPLE = DATA / "square_2x2_annotated.iga"


def _sample_surface():
    """The B-spline the sample file describes (see its header comment), built by hand."""
    k = [0, 0, 0, 0, Fraction(1, 2), 1, 1, 1, 1]
    cp = np.array([[[x, y] for y in (0, 1 / 6, 1 / 2, 5 / 6, 1)]
                   for x in (0, 1 / 6, 1 / 2, 5 / 6, 1)])
    cp[2, 2] = [0.55, 0.45]
    return TSpline.from_bspline(k, k, cp)


def test_sample_with_domain_blocks_reads():
    data = read_iga(SAMPLE)
    assert data.type == "plane"
    assert data.nodes.shape == (25, 4) and len(data.elements) == 4
    # five domain blocks; each one's connectivity gives its elements' ids
    assert [d.elements.tolist() for d in data.domains] == [[3], [0], [2], [1], [0, 1]]
    for d in data.domains:
        for k, conn in zip(d.elements, d.connectivity):
            assert d.dofs[conn].tolist() == data.elements[k].functions.tolist()
    assert len(data.domains[4].dofs) == 20
    assert data.side_sets == {"Left_side": ((0, "LEFT"), (2, "LEFT")),
                              "Right_side": ((1, "RIGHT"), (3, "RIGHT")),
                              "Bottom_side": ((0, "BOTTOM"), (1, "BOTTOM")),
                              "Top_side": ((2, "TOP"), (3, "TOP"))}
    assert len(data.sets) == 6  # node, four side and one element set lines
    # and the geometry is the hand-built B-spline
    surface = _sample_surface()
    ext = bezier_extraction(surface)
    rng = np.random.default_rng(0)
    for e in ext.elements:
        xi = rng.uniform(-1, 1, (6, 2))
        want = surface.evaluate(e.to_parameter((xi + 1) / 2))
        got = evaluate_iga(data, e.index, xi)[:, :2]
        assert np.abs(got - want).max() <= 1e-12 * np.sqrt(2)


def _side_points(data, element, position, n=5):
    x = np.linspace(-1, 1, n)
    fixed = {"LEFT": (0, -1.0), "RIGHT": (0, 1.0), "BOTTOM": (1, -1.0), "TOP": (1, 1.0)}
    axis, value = fixed[position]
    xi = np.zeros((n, 2))
    xi[:, axis] = value
    xi[:, 1 - axis] = x
    return xi


@pytest.mark.parametrize("name", tsplines.io.example_names() + ["random0", "random1"])
def test_written_side_sets_match_the_boundary(tmp_path, name):
    surface = (tsplines.io.example(name) if not name.startswith("random")
               else random_tspline(9, 8, seed=int(name[-1]), removals=14, rational=True))
    path = tmp_path / "s.iga"
    write_iga(surface, path)
    data = read_iga(path)
    assert list(data.side_sets) == [name for name, *_ in SIDE_SETS]
    ext = bezier_extraction(surface)
    (s_lo, s_hi), (t_lo, t_hi) = surface.tmesh.domain
    ends = {"LEFT": (0, s_lo), "RIGHT": (0, s_hi), "BOTTOM": (1, t_lo), "TOP": (1, t_hi)}
    p = surface.control_points
    tol = 1e-12 * float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    for set_name, items in data.side_sets.items():
        positions = {pos for _, pos in items}
        assert len(positions) == 1
        (position,) = positions
        axis, value = ends[position]
        # exactly the elements with a side on that boundary, in element order
        expect = [e.index for e in ext.elements if (e.s, e.t)[axis][position in ("RIGHT", "TOP")]
                  == value]
        assert [k for k, _ in items] == expect
        # their sides cover the boundary once: lengths add up to the domain's side
        other = 1 - axis
        length = sum((ext.elements[k].s, ext.elements[k].t)[other][1]
                     - (ext.elements[k].s, ext.elements[k].t)[other][0] for k, _ in items)
        assert length == ((s_hi - s_lo), (t_hi - t_lo))[other]
        # and the file's element evaluated on that side lies on the surface's boundary
        for k, pos in items:
            e = ext.elements[k]
            xi = _side_points(data, k, pos)
            st = e.to_parameter((xi + 1) / 2)
            assert np.all(st[:, axis] == float(value))
            got = evaluate_iga(data, k, xi)[:, :surface.dim]
            assert np.abs(got - surface.evaluate(st)).max() <= tol


def test_set_lines_layout(tmp_path):
    surface = tsplines.io.example("t_junctions")
    write_iga(surface, tmp_path / "s.iga")
    lines = (tmp_path / "s.iga").read_text().splitlines()
    tail = [ln for ln in lines if ln.startswith("set ")]
    assert len(tail) == 4 and lines[-4:] == tail  # right after the rows (nligaStruct)
    for ln, (name, position, _, _) in zip(tail, SIDE_SETS):
        words = ln.split(" ")
        assert words[2:4] == ["side", name]
        assert len(words) == 4 + 2 * int(words[1])
        assert set(words[5::2]) == {position}
    write_iga(surface, tmp_path / "n.iga", sets=False)
    assert "set " not in (tmp_path / "n.iga").read_text()


@pytest.mark.parametrize("text, line, fragment", [
    ("type volume\nnodeN 0\nelemN 0\n", 1, "volume elements are not supported"),
    ("# solid\ntype thickened_surface\n", 2, "volume elements are not supported"),
    ("type surface\nnodeN 1\nelemN 1\nnode 0 0 0 1\nbelem 1 3 3 3\n0\n" + "1 " * 63 + "1\n",
     5, "three degrees is a volume element"),
])
def test_volumes_refused_with_line(tmp_path, text, line, fragment):
    path = tmp_path / "v.iga"
    path.write_text(text)
    with pytest.raises(UnsupportedModelError) as info:
        read_iga(path)
    assert f"line {line}" in str(info.value) and fragment in str(info.value)
    assert isinstance(info.value, ReadError)


@pytest.mark.parametrize("edit, fragment", [
    (("set 2 side Top_side 2 TOP 3 TOP", "set 3 side Top_side 2 TOP 3 TOP"),
     "says 3 sides and lists 2"),
    (("set 2 side Top_side 2 TOP 3 TOP", "set 2 side Top_side 2 TOP 9 TOP"),
     "names element 9"),
    (("set 2 side Top_side 2 TOP 3 TOP", "set 2 side Top_side 2 TOP 3 UP"), "unknown side 'UP'"),
    (("domain 2 20\n0 1\n", "domain 2 20\n0\n"), "lists 1 elements"),
    (("domain 2 20\n0 1\n", "domain 2 20\n1 0\n"), "does not give its control point ids"),
    (("domain 2 20\n0 1\n", "domain 2 20\n0 7\n"), "domain 4 names element 7"),
])
def test_bad_sets_and_domains(tmp_path, edit, fragment):
    text = SAMPLE.read_text()
    assert edit[0] in text
    path = tmp_path / "b.iga"
    path.write_text(text.replace(edit[0], edit[1]))
    with pytest.raises(ReadError, match="line [0-9]+") as info:
        read_iga(path)
    assert fragment in str(info.value)
