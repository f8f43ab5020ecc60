"""Tessellation, mesh files, .iga, .3dm and NURBS import (tsplines.export)."""

import importlib
import os
import warnings
from fractions import Fraction as F

import numpy as np
import pytest

import tsplines
from tsplines import testing as tt
from mesh_cases import AS_SURFACE, NON_AS_SURFACE, SPLIT_MESH, find_seed  # noqa: F401
import reference
from tsplines.bezier import bezier_extraction
from tsplines.export import (UnsupportedSplineError, evaluate_iga, from_splinepy, read_3dm_nurbs,
                             read_iga, tessellate, write_3dm, write_iga, write_mesh)
from tsplines.export.mesh_formats import atomic_path




def _optional(name):
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


meshio = _optional("meshio")
rhino3dm = _optional("rhino3dm")
splinepy = _optional("splinepy")
needs_meshio = pytest.mark.skipif(meshio is None, reason="meshio is not installed")
needs_rhino = pytest.mark.skipif(rhino3dm is None, reason="rhino3dm is not installed")
needs_splinepy = pytest.mark.skipif(splinepy is None, reason="splinepy is not installed")

rng0 = np.random.default_rng(5)
SPLIT_SURFACE = tsplines.TSpline(SPLIT_MESH, rng0.normal(size=(len(SPLIT_MESH.anchor_indices), 3)),
                                 rng0.uniform(0.5, 2.0, len(SPLIT_MESH.anchor_indices)))
REPEATED = tt.random_tspline(11, 11, seed=8, removals=14, multiplicities=(1, 2, 3), rational=True)
BSPLINE = tt.random_bspline(6, 5, seed=3, rational=True)
# long T-junction chains: the extensions do not close the gaps, so elements meet along
# edges with hanging corners (a corner of one element inside another's edge)
_K = [0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 8, 8, 8]
LONG_T_MESH = tsplines.TMesh.from_grid(_K, _K).without_segments(vertical=[(5, 4, 11)],
                                                                horizontal=[(6, 7, 11)])
LONG_T = tsplines.TSpline(LONG_T_MESH, rng0.normal(size=(len(LONG_T_MESH.anchor_indices), 3)))
SURFACES = {"as": AS_SURFACE, "non-as": NON_AS_SURFACE, "split": SPLIT_SURFACE,
            "repeated": REPEATED, "bspline": BSPLINE, "long-t": LONG_T}


def rel(a, b):
    return reference.rel_err(a, b)


# ---------------------------------------------------------------- tessellation
@pytest.mark.parametrize("resolution", [1, 2, 3])
@pytest.mark.parametrize("name", sorted(SURFACES))
def test_tessellation_is_crack_free(name, resolution):
    surface = SURFACES[name]
    mesh = tessellate(surface, resolution)
    ext = bezier_extraction(surface)
    tri, par = mesh.triangles, mesh.params
    # counter-clockwise, non-degenerate in parameter space
    a, b, c = par[tri[:, 0]], par[tri[:, 1]], par[tri[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (area > 0).all()
    (s0, s1), (t0, t1) = (tuple(float(x) for x in d) for d in surface.domain)
    assert np.isclose(area.sum() / 2, (s1 - s0) * (t1 - t0), rtol=1e-12)
    # manifold: every edge used by two triangles, except on the domain boundary
    edges, count = mesh.edges()
    assert set(count.tolist()) <= {1, 2}
    bnd = edges[count == 1]
    p, q = par[bnd[:, 0]], par[bnd[:, 1]]
    on_boundary = (((p[:, 0] == s0) & (q[:, 0] == s0)) | ((p[:, 0] == s1) & (q[:, 0] == s1))
                   | ((p[:, 1] == t0) & (q[:, 1] == t0)) | ((p[:, 1] == t1) & (q[:, 1] == t1)))
    assert on_boundary.all()
    # consistent orientation: no directed edge twice
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed)
    # every element corner and every T-junction is a vertex
    verts = {tuple(x) for x in par.tolist()}
    for e in ext.elements:
        for cs, ct in e.corners:
            assert (float(cs), float(ct)) in verts
    S, T = surface.tmesh.s_knots, surface.tmesh.t_knots
    n_tj = 0
    for (i, j), _ in surface.tmesh.t_junctions():
        if S[3] <= S[i] <= S[-4] and T[3] <= T[j] <= T[-4]:
            assert (float(S[i]), float(T[j])) in verts
            n_tj += 1
    if name in ("as", "non-as", "split", "long-t"):
        assert n_tj > 0
    # vertices are unique per exact parameter, positions on the surface
    assert len(verts) == mesh.n_vertices
    assert rel(mesh.points, surface.evaluate(par)) <= 1e-15
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    assert set(np.unique(mesh.element).tolist()) == set(range(len(ext.elements)))


def test_tessellation_shares_t_junction_vertices():
    # a T-junction in the middle of a neighbour's edge must split that edge
    surface = LONG_T
    mesh = tessellate(surface, 1)
    ext = bezier_extraction(surface)
    corners = {c for e in ext.elements for c in e.corners}
    hanging = 0
    for e in ext.elements:
        (s0, s1), (t0, t1) = e.s, e.t
        for cs, ct in corners:
            if (ct in (t0, t1) and s0 < cs < s1) or (cs in (s0, s1) and t0 < ct < t1):
                hanging += 1
                assert (float(cs), float(ct)) in {tuple(x) for x in mesh.params.tolist()}
    assert hanging == 2
    # the element with the hanging corner on its edge gets a 5-gon boundary, fanned from
    # its centre at resolution 1: 5 triangles instead of 4
    per_element = np.bincount(mesh.element)
    assert sorted(set(per_element.tolist())) == [4, 5]
    assert (per_element == 5).sum() == 2


def test_tessellation_errors_and_low_dimensions():
    with pytest.raises(tsplines.GeometryError, match="resolution"):
        tessellate(AS_SURFACE, 0)
    flat = tt.random_tspline(8, 8, dim=2, seed=1)
    mesh = tessellate(flat, 2)
    assert np.all(mesh.points[:, 2] == 0) and np.all(mesh.normals == [0, 0, 1])
    with pytest.raises(tsplines.GeometryError, match="dimension 4"):
        tessellate(tt.random_tspline(8, 8, dim=4, seed=1), 2)


# ---------------------------------------------------------------- mesh files
def read_back(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return meshio.read(path)


@needs_meshio
@pytest.mark.parametrize("fmt,binary", [("obj", True), ("ply", True), ("ply", False),
                                        ("vtu", True), ("vtk", True), ("stl", False)])
def test_mesh_files_exact(tmp_path, fmt, binary):
    surface = NON_AS_SURFACE
    path = tmp_path / f"surface.{fmt}"
    mesh = write_mesh(surface, path, binary=binary, resolution=3)
    data = read_back(path)
    tri = data.cells_dict["triangle"]
    assert len(tri) == mesh.n_triangles
    if fmt == "stl":  # meshio merges the STL vertices: match them by position
        from scipy.spatial import cKDTree
        dist, idx = cKDTree(mesh.points).query(data.points)
        assert dist.max() <= 1e-12
        params = mesh.params[idx]
    else:
        assert np.array_equal(tri, mesh.triangles)
        params = mesh.params
    assert rel(data.points, surface.evaluate(params)) <= 1e-12
    normals = {"obj": "obj:vn", "vtu": "Normals", "vtk": "Normals"}.get(fmt)
    if normals:
        assert rel(data.point_data[normals], surface.normals(params)) <= 1e-12
    if fmt == "ply":
        got = np.stack([data.point_data[k] for k in ("nx", "ny", "nz")], axis=1)
        assert rel(got, surface.normals(params)) <= 1e-12
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


@needs_meshio
def test_binary_stl_is_float32(tmp_path):
    surface = AS_SURFACE
    path = tmp_path / "surface.stl"
    mesh = write_mesh(surface, path, resolution=2)
    raw = path.read_bytes()
    n = int.from_bytes(raw[80:84], "little")
    assert n == mesh.n_triangles and len(raw) == 84 + 50 * n
    rec = np.frombuffer(raw[84:], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                  ("a", "<u2")]))
    assert rel(rec["v"], mesh.points[mesh.triangles]) <= 1e-6
    # facet normals agree with the winding
    fn = mesh.face_normals()
    assert np.allclose(rec["n"], fn, atol=1e-6)
    data = read_back(path)
    assert len(data.cells_dict["triangle"]) == n


def test_obj_text_layout(tmp_path):
    path = tmp_path / "s.obj"
    mesh = write_mesh(BSPLINE, path, resolution=1)
    lines = path.read_text().splitlines()
    assert sum(ln.startswith("v ") for ln in lines) == mesh.n_vertices
    assert sum(ln.startswith("vn ") for ln in lines) == mesh.n_vertices
    faces = [ln for ln in lines if ln.startswith("f ")]
    assert len(faces) == mesh.n_triangles and "//" in faces[0]


def test_write_errors_are_one_line(tmp_path):
    with pytest.raises(tsplines.WriteError, match="unknown mesh format 'xyz'") as err:
        write_mesh(AS_SURFACE, tmp_path / "s.xyz")
    assert "\n" not in str(err.value)
    with pytest.raises(tsplines.WriteError, match="does not exist") as err:
        write_mesh(AS_SURFACE, tmp_path / "missing" / "s.obj")
    assert "\n" not in str(err.value)
    with pytest.raises(tsplines.WriteError, match="is a directory"):
        write_mesh(AS_SURFACE, tmp_path, format="obj")
    with pytest.raises(tsplines.WriteError, match="expected a TSpline"):
        write_mesh("surface", tmp_path / "s.obj")


def test_writes_are_atomic(tmp_path, monkeypatch):
    path = tmp_path / "s.ply"
    path.write_text("old content")

    def broken(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(tsplines.WriteError, match="No space left on device"):
        write_mesh(AS_SURFACE, path)
    monkeypatch.undo()
    assert path.read_text() == "old content"
    assert os.listdir(tmp_path) == ["s.ply"]
    with pytest.raises(RuntimeError):
        with atomic_path(path) as tmp:
            open(tmp, "w").write("partial")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == ["s.ply"] and path.read_text() == "old content"


# ---------------------------------------------------------------- .iga
def parse_like_positional_readers(text):
    """The strict, position-based reading of tIGAr / nligaStruct: header lines 0-2, then
    nodeN node lines, then per element a belem line, an id line and the rows."""
    lines = text.split("\n")
    assert lines[0].split()[0] == "type"
    n = int(lines[1].split()[1])
    e = int(lines[2].split()[1])
    assert lines[1].startswith("nodeN ") and lines[2].startswith("elemN ")
    nodes = np.array([[float(x) for x in lines[3 + k][5:].split()] for k in range(n)])
    assert all(lines[3 + k].startswith("node ") for k in range(n))
    pos = 3 + n
    elements = []
    for _ in range(e):
        head = lines[pos].split()
        assert head[0] == "belem" and head[2:] == ["3", "3"]
        nf = int(head[1])
        ids = [int(x) for x in lines[pos + 1].split(" ")]  # single spaces (MSolve splits so)
        rows = [[float(x) for x in lines[pos + 2 + r].split(" ")] for r in range(nf)]
        elements.append((ids, np.array(rows)))
        pos += nf + 2
    # then only the boundary side sets (nligaStruct reads set lines right after the rows)
    assert lines[-1] == "" and all(ln.startswith("set ") for ln in lines[pos:-1])
    assert not any(ln.startswith(" ") or ln.endswith(" ") or "  " in ln for ln in lines)
    return nodes, elements


@pytest.mark.parametrize("name", ["as", "non-as", "split", "repeated", "bspline"])
def test_iga_round_trip(tmp_path, name):
    surface = SURFACES[name]
    path = tmp_path / "surface.iga"
    write_iga(surface, path)
    text = path.read_text()
    nodes, elements = parse_like_positional_readers(text)
    ext = bezier_extraction(surface)
    assert len(elements) == len(ext.elements)
    assert np.array_equal(nodes[:, :3], surface.control_points)
    assert np.array_equal(nodes[:, 3], surface.weights)
    data = read_iga(path)
    assert data.type == "surface"
    rng = np.random.default_rng(7)
    worst = 0.0
    for e in ext.elements:
        got = data.elements[e.index]
        assert got.functions.tolist() == list(e.functions) == elements[e.index][0]
        assert np.array_equal(got.matrix, e.matrix)  # floats written with repr: exact
        xi = np.vstack([rng.uniform(-1, 1, (4, 2)), [[-1, -1], [1, 1]]])
        inner = np.clip(xi, -1 + 1e-9, 1 - 1e-9)
        ref = surface.evaluate(e.to_parameter((inner + 1) / 2))
        worst = max(worst, rel(evaluate_iga(data, e.index, inner), ref))
    assert worst <= 1e-12, worst


def test_iga_rows_u_fastest_and_pm1_bernstein(tmp_path):
    # the primer example in 2D: element rows are kron(row_t, row_s) with u running fastest
    knots = [0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 6, 6, 6]
    cp = np.random.default_rng(0).normal(size=(9, 9, 3))
    surface = tsplines.TSpline.from_bspline(knots, knots, cp)
    path = tmp_path / "b.iga"
    write_iga(surface, path)
    data = read_iga(path)
    ext = bezier_extraction(surface)
    e = next(e for e in ext.elements if e.s == (2, 3) and e.t == (1, 2))
    row_s = {k: r for k, r in zip(e.functions, e.rows_s)}
    row_t = {k: r for k, r in zip(e.functions, e.rows_t)}
    for a, k in enumerate(e.functions):
        expect = [float(ct * cs) for ct in row_t[k] for cs in row_s[k]]
        assert data.elements[e.index].matrix[a].tolist() == expect
    # anchor (5, 6): s knots [0, 1, 2, 3, 4], t knots [1, 2, 3, 4, 5]; on [2, 3] x [1, 2]
    # its rows are the third and the first primer row
    k = surface.position((5, 6))
    a = list(e.functions).index(k)
    assert [str(x) for x in e.rows_s[a]] == ["2/3", "2/3", "1/3", "1/6"]
    assert [str(x) for x in e.rows_t[a]] == ["0", "0", "0", "1/6"]
    # u runs fastest: only b_q(v) with q = 3 contributes, columns 12..15
    assert data.elements[e.index].matrix[a].tolist() == [0.0] * 12 + [
        float(F(2, 3) / 6), float(F(2, 3) / 6), float(F(1, 3) / 6), float(F(1, 36))]
    xi = np.array([[-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0], [0.2, -0.6]])
    ref = surface.evaluate(e.to_parameter((xi + 1) / 2))
    assert rel(evaluate_iga(data, e.index, xi), ref) <= 1e-12


def test_iga_plane_and_errors(tmp_path):
    flat = tt.random_tspline(8, 8, dim=2, seed=2)
    path = tmp_path / "plane.iga"
    write_iga(flat, path, sets=False)  # the cases below edit the last element row
    assert path.read_text().startswith("type plane\n")
    data = read_iga(path)
    assert np.all(data.nodes[:, 2] == 0)
    with pytest.raises(tsplines.WriteError, match="dim=4"):
        write_iga(tt.random_tspline(8, 8, dim=4, seed=2), tmp_path / "x.iga")
    with pytest.raises(tsplines.ReadError, match="no such file"):
        read_iga(tmp_path / "missing.iga")
    good = path.read_text().splitlines()
    cases = {
        "nodeN says": good[:3] + good[4:],
        "line 4: a node line needs x y z w": good[:3] + ["node 1 2 3"] + good[4:],
        "unknown keyword 'vertex'": good[:3] + ["vertex 1 2 3 4"] + good[3:],
        "file ends before": good[:-1],
        "degrees \\(3, 3\\) need 16": [ln if k != len(good) - 1 else "1 2 3"
                                      for k, ln in enumerate(good)],
    }
    for msg, lines in cases.items():
        bad = tmp_path / "bad.iga"
        bad.write_text("\n".join(lines) + "\n")
        with pytest.raises(tsplines.ReadError, match=msg):
            read_iga(bad)
    # comments and blank lines (GeoPDEs accepts them) and set lines are tolerated
    commented = ["# made by hand", ""] + good + ["set 2 node corner 0 1"]
    (tmp_path / "c.iga").write_text("\n".join(commented) + "\n")
    data = read_iga(tmp_path / "c.iga")
    assert data.sets == ("set 2 node corner 0 1",)
    with pytest.raises(tsplines.DomainError, match="element 999"):
        evaluate_iga(data, 999, [[0, 0]])
    with pytest.raises(tsplines.DomainError, match=r"\[-1, 1\]"):
        evaluate_iga(data, 0, [[0, 1.5]])


# ---------------------------------------------------------------- .3dm
@needs_rhino
@pytest.mark.parametrize("name", ["non-as", "split", "repeated", "long-t"])
def test_3dm_elements_evaluate_like_the_surface(tmp_path, name):
    surface = SURFACES[name]
    path = tmp_path / "s.3dm"
    count = write_3dm(surface, path)
    ext = bezier_extraction(surface)
    assert count == len(ext.elements)
    model = rhino3dm.File3dm.Read(str(path))
    objs = list(model.Objects)
    assert len(objs) == count
    rng = np.random.default_rng(3)
    worst = 0.0
    for obj, e in zip(objs, ext.elements):
        srf = obj.Geometry
        assert isinstance(srf, rhino3dm.NurbsSurface)
        assert obj.Attributes.Name == f"tsplines element {e.index}"
        assert (srf.OrderU, srf.OrderV) == (4, 4)
        assert (srf.Points.CountU, srf.Points.CountV) == (4, 4)
        # rhino3dm knot lists omit the superfluous end knots
        assert list(srf.KnotsU.ToList()) == [float(e.s[0])] * 3 + [float(e.s[1])] * 3
        assert list(srf.KnotsV.ToList()) == [float(e.t[0])] * 3 + [float(e.t[1])] * 3
        # rational when the surface is or a Bézier weight differs from 1 (non-AS)
        q = ext.bezier_points(surface)[e.index, :, -1]
        assert srf.IsRational == (surface.is_rational or bool(np.any(abs(q - 1) > 1e-14)))
        for u, v in rng.random((4, 2)):
            st = e.to_parameter([u, v])
            p = srf.PointAt(*st)
            worst = max(worst, rel([p.X, p.Y, p.Z], surface.evaluate(st)))
    assert worst <= 1e-12, worst


@needs_rhino
def test_3dm_point_convention_is_homogeneous(tmp_path):
    surface = BSPLINE  # rational
    path = tmp_path / "s.3dm"
    write_3dm(surface, path)
    ext = bezier_extraction(surface)
    q = ext.bezier_points(surface)
    model = rhino3dm.File3dm.Read(str(path))
    srf = list(model.Objects)[0].Geometry
    for p in range(4):
        for r in range(4):
            h = srf.Points[p, r]
            assert np.allclose([h.X, h.Y, h.Z, h.W], q[0, 4 * r + p], rtol=1e-15, atol=0)
            g = srf.Points.GetPoint(p, r)
            assert np.allclose([g.X, g.Y, g.Z], q[0, 4 * r + p, :3] / q[0, 4 * r + p, 3],
                               rtol=1e-14, atol=1e-15)


@needs_rhino
def test_3dm_bspline_round_trip(tmp_path):
    for surface in (BSPLINE, tt.random_bspline(7, 5, seed=9, multiplicities=(1, 2, 3))):
        path = tmp_path / "b.3dm"
        assert write_3dm(surface, path, as_elements=False) == 1
        back = read_3dm_nurbs(path)
        assert len(back) == 1
        assert back[0].tmesh == surface.tmesh
        assert np.array_equal(back[0].weights, surface.weights)
        assert rel(back[0].control_points, surface.control_points) <= 1e-15
        tt.assert_surfaces_equal(back[0], surface, tol=1e-14)
        # and rhino evaluates it like tsplines
        srf = list(rhino3dm.File3dm.Read(str(path)).Objects)[0].Geometry
        for s, t in tt.sample_params(surface, 20, seed=1, include_knots=False):
            p = srf.PointAt(s, t)
            assert rel([p.X, p.Y, p.Z], surface.evaluate([s, t])) <= 1e-12
    with pytest.raises(tsplines.WriteError, match="not a full tensor grid"):
        write_3dm(AS_SURFACE, tmp_path / "x.3dm", as_elements=False)


@needs_rhino
def test_3dm_import_errors(tmp_path):
    srf = rhino3dm.NurbsSurface.Create(3, False, 3, 4, 4, 4)  # degree 2 x 3
    for k, x in enumerate([0, 0, 0.5, 1, 1]):
        srf.KnotsU[k] = x
    for k, x in enumerate([0, 0, 0, 1, 1, 1]):
        srf.KnotsV[k] = x
    for i in range(4):
        for j in range(4):
            srf.Points[i, j] = rhino3dm.Point4d(i, j, 0, 1)
    model = rhino3dm.File3dm()
    model.Objects.AddSurface(srf)
    model.Write(str(tmp_path / "q.3dm"), 7)
    with pytest.raises(UnsupportedSplineError, match="degrees \\(2, 3\\)") as err:
        read_3dm_nurbs(tmp_path / "q.3dm")
    assert isinstance(err.value, tsplines.TSplineError)
    assert read_3dm_nurbs(tmp_path / "q.3dm", skip_unsupported=True) == []
    with pytest.raises(tsplines.ReadError, match="no such file"):
        read_3dm_nurbs(tmp_path / "none.3dm")
    (tmp_path / "junk.3dm").write_bytes(b"not a 3dm file")
    with pytest.raises(tsplines.ReadError, match="not a readable 3dm"):
        read_3dm_nurbs(tmp_path / "junk.3dm")


# ---------------------------------------------------------------- splinepy
@needs_splinepy
def test_from_splinepy_nurbs_and_bspline():
    rng = np.random.default_rng(4)
    ku = [0, 0, 0, 0, 0.25, 0.5, 0.5, 1, 1, 1, 1]
    kv = [0, 0, 0, 0, 0.3, 1, 1, 1, 1]
    n = (len(ku) - 4) * (len(kv) - 4)
    cp = rng.normal(size=(n, 3))
    w = rng.uniform(0.5, 2, (n, 1))
    nurbs = splinepy.NURBS(degrees=[3, 3], knot_vectors=[ku, kv], control_points=cp, weights=w)
    bsp = splinepy.BSpline(degrees=[3, 3], knot_vectors=[ku, kv], control_points=cp)
    bez = splinepy.Bezier(degrees=[3, 3], control_points=cp[:16])
    for obj in (nurbs, bsp, bez):
        surface = from_splinepy(obj)
        p = tt.sample_params(surface, 200, seed=2, include_knots=False)
        assert rel(surface.evaluate(p), obj.evaluate(p)) <= 1e-12
    assert from_splinepy(nurbs).is_rational and not from_splinepy(bsp).is_rational
    surface = from_splinepy(nurbs)
    assert surface.tmesh.s_knots[4] == F(1, 4)  # knots converted from their float repr


@needs_rhino
@needs_splinepy
def test_splinepy_through_3dm_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    ku, kv = [0, 0, 0, 0, 0.5, 1, 1, 1, 1], [0, 0, 0, 0, 0.25, 0.75, 1, 1, 1, 1]
    n = 5 * 6
    nurbs = splinepy.NURBS(degrees=[3, 3], knot_vectors=[ku, kv],
                           control_points=rng.normal(size=(n, 3)),
                           weights=rng.uniform(0.5, 2, (n, 1)))
    surface = from_splinepy(nurbs)
    write_3dm(surface, tmp_path / "n.3dm", as_elements=False)
    (back,) = read_3dm_nurbs(tmp_path / "n.3dm")
    p = tt.sample_params(back, 200, seed=3)
    assert rel(back.evaluate(p), nurbs.evaluate(p)) <= 1e-12


@needs_splinepy
def test_from_splinepy_errors():
    quad = splinepy.BSpline(degrees=[2, 3],
                            knot_vectors=[[0, 0, 0, 1, 1, 1], [0, 0, 0, 0, 1, 1, 1, 1]],
                            control_points=np.zeros((12, 3)))
    with pytest.raises(UnsupportedSplineError, match=r"degrees \(2, 3\)") as err:
        from_splinepy(quad)
    assert isinstance(err.value, tsplines.TSplineError)
    curve = splinepy.BSpline(degrees=[3], knot_vectors=[[0, 0, 0, 0, 1, 1, 1, 1]],
                             control_points=np.zeros((4, 3)))
    with pytest.raises(UnsupportedSplineError, match="parametric dimension 1"):
        from_splinepy(curve)
    unclamped = splinepy.BSpline(degrees=[3, 3],
                                 knot_vectors=[[0, 1, 2, 3, 4, 5, 6, 7], [0, 0, 0, 0, 1, 1, 1, 1]],
                                 control_points=np.zeros((16, 3)))
    with pytest.raises(UnsupportedSplineError, match="clamped"):
        from_splinepy(unclamped)
    with pytest.raises(UnsupportedSplineError, match="not a splinepy spline"):
        from_splinepy(object())


@needs_rhino
def test_3dm_planar_surface_is_padded(tmp_path):
    flat = tt.random_tspline(8, 8, dim=2, seed=1, rational=True)
    write_3dm(flat, tmp_path / "f.3dm")
    objs = list(rhino3dm.File3dm.Read(str(tmp_path / "f.3dm")).Objects)
    ext = bezier_extraction(flat)
    for e in ext.elements[:5]:
        st = e.to_parameter([0.3, 0.6])
        p = objs[e.index].Geometry.PointAt(*st)
        assert p.Z == 0
        assert rel([p.X, p.Y], flat.evaluate(st)) <= 1e-12
    with pytest.raises(tsplines.WriteError, match="dimension 4"):
        write_3dm(tt.random_tspline(8, 8, dim=4, seed=1), tmp_path / "g.3dm")
