"""STEP export (tsplines.export.step), read back by OpenCascade's STEPControl_Reader.

Every face of the file read back is evaluated by OpenCascade on a grid of its parameter
rectangle and compared with TSpline.evaluate at the same (s, t), relative to the control
points' bounding-box diagonal. The faces must tile the domain exactly as the Bézier
elements do (one face for a tensor-product grid), and the faces of a T-spline must form
one shell whose only free edges lie on the domain boundary.
"""

import sys
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from tsplines import testing as tt
from tsplines.bezier import bezier_extraction
from tsplines.export.step import is_tensor_grid, step_bytes, write_step

OCP = pytest.importorskip("OCP")


def _static(cls, name):
    return getattr(cls, name + "_s", None) or getattr(cls, name)


def read_back(path):
    """(faces, shells, edge face counts) of a STEP file, read by OpenCascade."""
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPControl import STEPControl_Reader
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.BRep import BRep_Tool
    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_ReturnStatus.IFSelect_RetDone
    assert reader.TransferRoots() >= 1
    shape = reader.OneShape()
    faces = []
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    to_face = _static(TopoDS, "Face")
    while explorer.More():
        faces.append(_static(BRep_Tool, "Surface")(to_face(explorer.Current())))
        explorer.Next()
    shells = 0
    explorer = TopExp_Explorer(shape, TopAbs_SHELL)
    while explorer.More():
        shells += 1
        explorer.Next()
    # faces per distinct edge (IsSame: same edge, whatever its orientation)
    buckets = {}
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        edges = TopExp_Explorer(explorer.Current(), TopAbs_EDGE)
        while edges.More():
            edge = edges.Current()
            bucket = buckets.setdefault(hash(edge), [])
            for entry in bucket:
                if entry[0].IsSame(edge):
                    entry[1] += 1
                    break
            else:
                bucket.append([edge, 1])
            edges.Next()
        explorer.Next()
    counts = [n for bucket in buckets.values() for _, n in bucket]
    return faces, shells, counts


def diagonal(surface):
    p = np.asarray(surface.control_points)
    return float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))


def face_error(surface, faces, n=5):
    """Max |OpenCascade - evaluate| over an n x n grid of every face, and the face boxes."""
    err, boxes = 0.0, []
    for g in faces:
        u0, u1, v0, v1 = g.Bounds()
        boxes.append((u0, u1, v0, v1))
        params = np.array([(u, v) for v in np.linspace(v0, v1, n) for u in np.linspace(u0, u1, n)])
        ref = surface.evaluate(params)
        got = np.array([[c for c in (q.X(), q.Y(), q.Z())] for q in
                        (g.Value(float(u), float(v)) for u, v in params)])
        assert np.all(got[:, surface.dim:] == 0.0)  # z = 0 for plane surfaces
        err = max(err, float(np.abs(got[:, :surface.dim] - ref).max()))
    return err, boxes


def check(surface, tmp_path, tol=1e-9, name="s.step"):
    """Write, read back, compare; returns (relative error, STEP text)."""
    path = tmp_path / name
    before = surface.control_points.copy()
    count = write_step(surface, path)
    assert np.array_equal(surface.control_points, before)
    faces, shells, edge_counts = read_back(path)
    assert len(faces) == count
    err, boxes = face_error(surface, faces)
    rel = err / diagonal(surface)
    assert rel <= tol, rel
    text = path.read_text()
    if is_tensor_grid(surface.tmesh):
        assert count == 1
        mesh = surface.tmesh
        (s0, s1), (t0, t1) = mesh.domain
        assert np.allclose(boxes[0], [float(s0), float(s1), float(t0), float(t1)], rtol=0, atol=0)
        assert ("RATIONAL_B_SPLINE_SURFACE" in text) == surface.is_rational
    else:
        ext = bezier_extraction(surface)
        assert count == len(ext.elements)
        want = sorted((float(e.s[0]), float(e.s[1]), float(e.t[0]), float(e.t[1]))
                      for e in ext.elements)
        assert sorted(boxes) == want  # the faces are the elements, on their own rectangles
        assert shells == 1
        # sewn: inner edges have two faces, the free ones are the element sides on the
        # domain boundary (T-junction edges are cut by the sewing)
        (S0, S1), (T0, T1) = surface.tmesh.domain
        on_boundary = sum((e.s[0] == S0) + (e.s[1] == S1) + (e.t[0] == T0) + (e.t[1] == T1)
                          for e in ext.elements)
        assert max(edge_counts) == 2
        assert edge_counts.count(1) == on_boundary
        w = ext.bezier_points(surface)[..., -1]
        # rational when a Bézier weight differs from 1 (OpenCascade itself drops weights
        # that differ from each other by round-off only)
        if np.all(w == 1.0):
            assert "RATIONAL_B_SPLINE_SURFACE" not in text
        elif np.any(np.abs(w - 1.0) > 1e-9):
            assert "RATIONAL_B_SPLINE_SURFACE" in text
    assert "B_SPLINE_SURFACE_WITH_KNOTS" in text
    return rel, text


@pytest.mark.parametrize("name", tsplines.io.example_names())
def test_every_bundled_example_reads_back(tmp_path, name):
    check(tsplines.io.example(name), tmp_path)


def test_non_as_example_is_rational_although_its_weights_are_one(tmp_path):
    surface = tsplines.io.example("non_as")
    assert not surface.is_rational and not surface.tmesh.is_analysis_suitable()
    _, text = check(surface, tmp_path)
    assert "RATIONAL_B_SPLINE_SURFACE" in text


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (0.0, 1e-6), (0.0, 1e6), (-1e6, 1e6)])
@pytest.mark.parametrize("name", ["t_junctions", "rational", "non_as"])
def test_translated_and_rescaled_copies(tmp_path, name, offset, scale):
    s = tsplines.io.example(name)
    moved = s.with_control_points(s.control_points * scale + offset,
                                  s.weights if s.is_rational else None)
    check(moved, tmp_path)


def test_far_translation_is_limited_by_the_coordinates_float_spacing(tmp_path):
    # at +1e9 the coordinates themselves carry 1e9 * 2^-53 ~ 1e-7 of rounding: the file
    # is exact to a few units of that, not to 1e-9 of a model of size ~5
    s = tsplines.io.example("t_junctions")
    moved = s.with_control_points(s.control_points + 1e9)
    spacing = float(np.spacing(1e9 + diagonal(s)))
    write_step(moved, tmp_path / "x.step")
    faces, _, _ = read_back(tmp_path / "x.step")
    err, _ = face_error(moved, faces)
    assert err <= 8 * spacing, (err, spacing)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans(),
       mult=st.sampled_from([(1,), (1, 2), (1, 3)]))
def test_random_tsplines(tmp_path_factory, seed, rational, mult):
    s = tt.random_tspline(6, 6, 3, seed=seed, removals=8, rational=rational,
                          multiplicities=mult)
    check(s, tmp_path_factory.mktemp("step"))


@pytest.mark.parametrize("name", ["t_junctions", "non_as", "rational"])
def test_plane_surfaces_get_z_zero(tmp_path, name):
    # the examples' (x, y) do not fold over; the sewing matches edges geometrically, so a
    # plane surface that overlaps itself may keep some inner edges free
    s = tsplines.io.example(name)
    flat = s.with_control_points(s.control_points[:, :2], s.weights if s.is_rational else None)
    check(flat, tmp_path)


def test_random_bspline_is_one_surface(tmp_path):
    s = tt.random_bspline(6, 7, seed=4, rational=True)
    _, text = check(s, tmp_path)
    assert text.count("B_SPLINE_SURFACE_WITH_KNOTS") == 1


def test_registry_and_step_bytes(tmp_path):
    s = tsplines.io.example("rational")
    tsplines.write(s, tmp_path / "a.stp", name="my part")
    text = (tmp_path / "a.stp").read_text()
    assert "FILE_NAME('my part'" in text
    faces, _, _ = read_back(tmp_path / "a.stp")
    assert face_error(s, faces)[0] <= 1e-9 * diagonal(s)
    data = step_bytes(s)
    assert data.startswith(b"ISO-10303-21;") and b"FILE_NAME('tsplines surface'" in data
    with pytest.raises(tsplines.ReadError, match="cannot be read"):
        tsplines.read(tmp_path / "a.stp")
    with pytest.raises(tsplines.WriteError, match="unexpected keyword"):
        tsplines.write(s, tmp_path / "b.step", resolution=3)
    assert not (tmp_path / "b.step").exists()


def test_refusals(tmp_path, monkeypatch):
    for dim in (1, 4):
        with pytest.raises(tsplines.WriteError, match=f"has dimension {dim}"):
            write_step(tt.random_tspline(5, 5, dim, seed=1), tmp_path / "x.step")
    with pytest.raises(tsplines.WriteError, match="does not exist"):
        write_step(tsplines.io.example("tensor_grid"), tmp_path / "no" / "x.step")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setitem(sys.modules, "OCP", None)  # import OCP raises ImportError
    with pytest.raises(tsplines.WriteError, match=r"tsplines\[step\]"):
        write_step(tsplines.io.example("tensor_grid"), tmp_path / "x.step")
    assert list(tmp_path.iterdir()) == []


def test_cli_export_step(tmp_path, capsys):
    pytest.importorskip("click")
    import shutil
    from tsplines.cli import main
    src = tmp_path / "tj.json"
    shutil.copy(tsplines.io.example_path("t_junctions"), src)
    assert main(["export", str(src), "-o", str(tmp_path / "tj.step")]) == 0
    out = capsys.readouterr().out
    assert "64 Bezier patches sewn into one shell" in out
    faces, shells, _ = read_back(tmp_path / "tj.step")
    assert len(faces) == 64 and shells == 1
    assert main(["export", str(src), "-o", str(tmp_path / "tj.step")]) == 2  # exists
    assert "exists" in capsys.readouterr().err


def test_cli_export_step_without_opencascade(tmp_path, capsys, monkeypatch):
    pytest.importorskip("click")
    from tsplines.cli import main
    monkeypatch.setitem(sys.modules, "OCP", None)
    code = main(["export", str(tsplines.io.example_path("tensor_grid")), "-o",
                 str(tmp_path / "g.step")])
    err = capsys.readouterr().err
    assert code == 2 and "tsplines[step]" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "g.step").exists()


def test_exact_knots_survive(tmp_path):
    # a knot of 1/3 is written as the nearest double, read back as that double
    knots = [0, 0, 0, 0, F(1, 3), F(2, 3), 1, 1, 1, 1]
    cp = np.random.default_rng(2).random((6, 6, 3))
    s = tsplines.TSpline.from_bspline(knots, knots, cp)
    s = tsplines.insert(s, F(1, 2), F(1, 3)).surface
    _, text = check(s, tmp_path)
    assert "3.3333333333333331E-01" in text


def test_import_tsplines_does_not_import_opencascade():
    import subprocess
    code = ("import sys, tsplines, tsplines.export, tsplines.io; "
            "assert 'OCP' not in sys.modules, 'OCP imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
