"""Triangle mesh files: OBJ, STL (binary or ASCII), PLY (binary or ASCII), VTU and legacy VTK.

All writers are small and self-contained (no optional dependency); meshio is only used by
the tests to read the files back. Every write is atomic: the data goes to a temporary file
in the target directory which then replaces the target (:func:`tsplines.atomic.atomic_path`,
re-exported here), so a failed write never leaves a truncated file. Errors are
:class:`tsplines.WriteError` with a one-line message naming the file.

Precision: ASCII formats write the shortest repr of every float64 (exact round trip);
binary PLY stores float64; binary STL is float32 by definition of the format (relative
rounding error up to 6e-8) — use ``binary=False`` for exact coordinates.

Normals: OBJ (``vn``), PLY (``nx ny nz``), VTU (point data ``Normals``, marked as the
active normals) and legacy VTK (point data ``VECTORS Normals``) carry the vertex normals;
STL carries one facet normal per triangle (the geometric normal).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import WriteError
from .tessellation import TriangleMesh, tessellate

__all__ = ["MESH_FORMATS", "atomic_path", "write_mesh", "write_obj", "write_ply", "write_stl",
           "write_vtk", "write_vtu"]


def _write_bytes(path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def _fmt(rows) -> str:
    """Rows of floats, shortest round-trip repr, space separated, one row per line."""
    return "".join(" ".join(repr(float(x)) for x in row) + "\n"
                   for row in np.asarray(rows).tolist())


def _as_mesh(obj, resolution: int) -> TriangleMesh:
    if isinstance(obj, TriangleMesh):
        return obj
    if hasattr(obj, "tmesh") and hasattr(obj, "evaluate"):
        return tessellate(obj, resolution)
    raise WriteError(f"cannot write a {type(obj).__name__}: expected a TSpline or a TriangleMesh")


# ---------------------------------------------------------------- writers
def write_obj(mesh, path, *, resolution: int = 4) -> None:
    """Wavefront OBJ: ``v`` positions, ``vn`` vertex normals, ``f v//vn`` faces (1-based)."""
    m = _as_mesh(mesh, resolution)
    tri = m.triangles + 1
    out = ["# tsplines triangle mesh\n",
           f"# {m.n_vertices} vertices, {m.n_triangles} triangles\n"]
    out += ["v " + line for line in _fmt(m.points).splitlines(keepends=True)]
    out += ["vn " + line for line in _fmt(m.normals).splitlines(keepends=True)]
    out += [f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in tri.tolist()]
    _write_bytes(path, "".join(out).encode("ascii"))


def _facet_normals(m: TriangleMesh) -> np.ndarray:
    fn = m.face_normals()
    bad = ~np.isfinite(fn).all(axis=1)
    if bad.any():
        avg = m.normals[m.triangles].sum(axis=1)
        avg /= np.maximum(np.linalg.norm(avg, axis=1, keepdims=True), 1e-300)
        fn[bad] = avg[bad]
    return fn


def write_stl(mesh, path, *, binary: bool = True, resolution: int = 4) -> None:
    """STL with one geometric facet normal per triangle; binary (float32) or ASCII."""
    m = _as_mesh(mesh, resolution)
    fn = _facet_normals(m)
    corners = m.points[m.triangles]  # (t, 3, 3)
    if binary:
        rec = np.zeros(m.n_triangles, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                      ("attr", "<u2")]))
        rec["n"] = fn
        rec["v"] = corners
        header = b"tsplines binary STL".ljust(80, b" ")
        _write_bytes(path, header + struct.pack("<I", m.n_triangles) + rec.tobytes())
        return
    out = ["solid tsplines\n"]
    for k in range(m.n_triangles):
        out.append("facet normal " + _fmt([fn[k]]))
        out.append("outer loop\n")
        out += ["vertex " + line for line in _fmt(corners[k]).splitlines(keepends=True)]
        out.append("endloop\nendfacet\n")
    out.append("endsolid tsplines\n")
    _write_bytes(path, "".join(out).encode("ascii"))


def write_ply(mesh, path, *, binary: bool = True, resolution: int = 4) -> None:
    """PLY with double ``x y z nx ny nz`` per vertex and ``vertex_indices`` per face;
    ``binary_little_endian`` or ``ascii``."""
    m = _as_mesh(mesh, resolution)
    fmt = "binary_little_endian" if binary else "ascii"
    header = (f"ply\nformat {fmt} 1.0\ncomment tsplines triangle mesh\n"
              f"element vertex {m.n_vertices}\n"
              "property double x\nproperty double y\nproperty double z\n"
              "property double nx\nproperty double ny\nproperty double nz\n"
              f"element face {m.n_triangles}\nproperty list uchar int vertex_indices\n"
              "end_header\n").encode("ascii")
    if binary:
        vert = np.ascontiguousarray(np.hstack([m.points, m.normals]), dtype="<f8")
        face = np.zeros(m.n_triangles, dtype=np.dtype([("n", "u1"), ("v", "<i4", 3)]))
        face["n"] = 3
        face["v"] = m.triangles
        _write_bytes(path, header + vert.tobytes() + face.tobytes())
        return
    body = _fmt(np.hstack([m.points, m.normals]))
    body += "".join(f"3 {a} {b} {c}\n" for a, b, c in m.triangles.tolist())
    _write_bytes(path, header + body.encode("ascii"))


def write_vtu(mesh, path, *, resolution: int = 4) -> None:
    """VTK XML unstructured grid (ASCII data arrays), triangles (VTK type 5), point data
    ``Normals``."""
    m = _as_mesh(mesh, resolution)
    n, t = m.n_vertices, m.n_triangles
    conn = " ".join(str(x) for x in m.triangles.reshape(-1).tolist())
    offs = " ".join(str(3 * (k + 1)) for k in range(t))
    types = " ".join(["5"] * t)
    text = (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
        "<UnstructuredGrid>\n"
        f'<Piece NumberOfPoints="{n}" NumberOfCells="{t}">\n'
        "<Points>\n"
        '<DataArray type="Float64" NumberOfComponents="3" format="ascii">\n'
        f"{_fmt(m.points)}</DataArray>\n"
        "</Points>\n"
        "<Cells>\n"
        f'<DataArray type="Int64" Name="connectivity" format="ascii">\n{conn}\n</DataArray>\n'
        f'<DataArray type="Int64" Name="offsets" format="ascii">\n{offs}\n</DataArray>\n'
        f'<DataArray type="UInt8" Name="types" format="ascii">\n{types}\n</DataArray>\n'
        "</Cells>\n"
        '<PointData Normals="Normals">\n'
        '<DataArray type="Float64" Name="Normals" NumberOfComponents="3" format="ascii">\n'
        f"{_fmt(m.normals)}</DataArray>\n"
        "</PointData>\n"
        "</Piece>\n"
        "</UnstructuredGrid>\n"
        "</VTKFile>\n")
    _write_bytes(path, text.encode("ascii"))


def write_vtk(mesh, path, *, resolution: int = 4) -> None:
    """Legacy VTK (version 4.2, ASCII) unstructured grid of triangles; the vertex normals
    are the point data ``VECTORS Normals`` (meshio cannot read the ``NORMALS`` attribute;
    VTU marks them as the active normals)."""
    m = _as_mesh(mesh, resolution)
    n, t = m.n_vertices, m.n_triangles
    text = ("# vtk DataFile Version 4.2\ntsplines triangle mesh\nASCII\n"
            "DATASET UNSTRUCTURED_GRID\n"
            f"POINTS {n} double\n{_fmt(m.points)}"
            f"CELLS {t} {4 * t}\n"
            + "".join(f"3 {a} {b} {c}\n" for a, b, c in m.triangles.tolist())
            + f"CELL_TYPES {t}\n" + "5\n" * t
            + f"POINT_DATA {n}\nVECTORS Normals double\n{_fmt(m.normals)}")
    _write_bytes(path, text.encode("ascii"))


MESH_FORMATS = {"obj": write_obj, "stl": write_stl, "ply": write_ply, "vtu": write_vtu,
                "vtk": write_vtk}


def write_mesh(obj, path, *, format: str | None = None, resolution: int = 4,
               binary: bool = True) -> TriangleMesh:
    """Write a surface (tessellated with :func:`tessellate`) or a mesh to a mesh file.

    Parameters
    ----------
    obj : TSpline or TriangleMesh
    path : str or os.PathLike
    format : {"obj", "stl", "ply", "vtu", "vtk"}, optional
        Default: the path's extension.
    resolution : int
        Element subdivisions when ``obj`` is a surface.
    binary : bool
        For STL and PLY: binary (default) or ASCII.

    Returns
    -------
    TriangleMesh
        The mesh written.

    Raises
    ------
    WriteError
        Unknown format, unwritable path.
    """
    fmt = (format or Path(os.fspath(path)).suffix.lstrip(".")).lower()
    writer = MESH_FORMATS.get(fmt)
    if writer is None:
        known = ", ".join(sorted(MESH_FORMATS))
        raise WriteError(f"cannot write {os.fspath(path)}: unknown mesh format {fmt!r} "
                         f"(known: {known})")
    mesh = _as_mesh(obj, resolution)
    if fmt in ("stl", "ply"):
        writer(mesh, path, binary=binary)
    else:
        writer(mesh, path)
    return mesh
