"""STEP (ISO 10303-21) export through OpenCascade (optional extra ``tsplines[step]``).

* A tensor-product T-mesh (a full grid, no T-junctions) is one
  ``B_SPLINE_SURFACE_WITH_KNOTS`` on the surface's own knots (rational when a control
  weight differs from 1), in one face.
* Any other T-mesh is written as its Bézier elements (:mod:`tsplines.bezier`, see
  ``docs/theory.md``, Bézier extraction): one bicubic patch per element, on the element's
  parameter rectangle, so a patch evaluated at ``(s, t)`` is the T-spline at ``(s, t)``. A
  patch is rational whenever one of its Bézier weights differs from 1, which happens on
  non-analysis-suitable meshes even when every control weight is 1 (the blending
  functions do not sum to 1 there). The faces are sewn into one shell
  (``BRepBuilderAPI_Sewing``), so neighbouring elements share their edges, also at
  T-junctions.

Plane surfaces (dimension 2) get z = 0; dimension 1 and above 3 are refused. OpenCascade
(the ``OCP`` module of ``cadquery-ocp``) is imported only when a function runs. Reals are
printed (``StepData_StepWriter``) with 17 significant digits, not OpenCascade's default
12; reading the file back with ``STEPControl_Reader`` gives the surface to round-off
(tested to 1e-9 of the model size on every bundled example).
"""

from __future__ import annotations

import contextlib
import io
import os

import numpy as np

from ..atomic import atomic_path
from ..bezier import bezier_extraction
from ..errors import WriteError
from .rhino import pad_homogeneous

__all__ = ["is_tensor_grid", "step_bytes", "write_step"]


def _ocp(path=""):
    try:
        import OCP  # noqa: F401
    except ImportError:
        where = f" {os.fspath(path)}" if path else ""
        raise WriteError(f"cannot write{where}: STEP export needs OpenCascade "
                         "(pip install 'tsplines[step]')") from None


def _arrays():
    """OpenCascade's array classes: ``OCP.collections`` (cadquery-ocp 8) or the
    ``TColgp`` / ``TColStd`` typedefs (cadquery-ocp 7)."""
    try:
        from OCP.collections import Array1_double, Array1_int, Array2_double, Array2_gp_Pnt
        return Array2_gp_Pnt, Array1_int, Array1_double, Array2_double
    except ImportError:
        from OCP.TColgp import TColgp_Array2OfPnt
        from OCP.TColStd import (TColStd_Array1OfInteger, TColStd_Array1OfReal,
                                 TColStd_Array2OfReal)
        return TColgp_Array2OfPnt, TColStd_Array1OfInteger, TColStd_Array1OfReal, \
            TColStd_Array2OfReal


def _bspline_surface(s_knots, t_knots, hom: np.ndarray, rational: bool):
    """A ``Geom_BSplineSurface`` of degree 3 x 3 from full clamped knot vectors and
    homogeneous points ``hom[i, j] = (w x, w y, w z, w)``, ``i`` along s."""
    from OCP.Geom import Geom_BSplineSurface
    from OCP.gp import gp_Pnt
    TColgp_Array2OfPnt, TColStd_Array1OfInteger, TColStd_Array1OfReal, TColStd_Array2OfReal = \
        _arrays()

    def knot_arrays(knots):
        values, mults = [], []
        for k in knots:
            if values and k == values[-1]:
                mults[-1] += 1
            else:
                values.append(k)
                mults.append(1)
        kv = TColStd_Array1OfReal(1, len(values))
        km = TColStd_Array1OfInteger(1, len(values))
        for n, (v, m) in enumerate(zip(values, mults), start=1):
            kv.SetValue(n, float(v))
            km.SetValue(n, m)
        return kv, km

    nu, nv = hom.shape[:2]
    poles = TColgp_Array2OfPnt(1, nu, 1, nv)
    weights = TColStd_Array2OfReal(1, nu, 1, nv)
    for i in range(nu):
        for j in range(nv):
            x, y, z, w = (float(c) for c in hom[i, j])
            poles.SetValue(i + 1, j + 1, gp_Pnt(x / w, y / w, z / w))
            weights.SetValue(i + 1, j + 1, w)
    ku, mu = knot_arrays(s_knots)
    kv, mv = knot_arrays(t_knots)
    if rational:
        return Geom_BSplineSurface(poles, weights, ku, kv, mu, mv, 3, 3, False, False)
    return Geom_BSplineSurface(poles, ku, kv, mu, mv, 3, 3, False, False)


def _face(geom, tolerance: float):
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace
    maker = BRepBuilderAPI_MakeFace(geom, tolerance)
    if not maker.IsDone():
        raise WriteError("OpenCascade could not make a face of a patch")
    return maker.Face()


def _tolerance(surface) -> float:
    """Sewing and face tolerance: 1e-9 of the control points' bounding-box diagonal, but
    not below the float spacing of the coordinates (a translated model)."""
    p = np.asarray(surface.control_points, dtype=np.float64)
    diag = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    spacing = 16 * float(np.spacing(np.abs(p).max(initial=1.0)))
    return max(1e-9 * diag, spacing, 1e-300)


def is_tensor_grid(mesh) -> bool:
    """Whether a T-mesh is a full tensor-product grid (no T-junctions): then the surface is
    one B-spline surface on the mesh's knot vectors."""
    from ..tmesh import is_full_grid
    return is_full_grid(mesh)


def _shape(surface):
    """The OpenCascade shape of ``surface`` and its number of faces."""
    mesh = surface.tmesh
    tol = _tolerance(surface)
    if is_tensor_grid(mesh):
        nu, nv = mesh.M - 3, mesh.N - 3
        hom = pad_homogeneous(surface, surface.homogeneous_control_points)
        hom = hom.reshape(nu, nv, 4)
        geom = _bspline_surface(mesh.s_knots, mesh.t_knots, hom, surface.is_rational)
        return _face(geom, tol), 1
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing
    from OCP.TopAbs import TopAbs_SHELL
    from OCP.TopExp import TopExp_Explorer
    ext = bezier_extraction(surface)
    q = pad_homogeneous(surface, ext.bezier_points(surface))  # (e, 16, 4), index 4q + p
    sewing = BRepBuilderAPI_Sewing(tol)
    for e in ext.elements:
        pts = q[e.index].reshape(4, 4, 4).transpose(1, 0, 2)  # -> [p (along s), q]
        rational = bool(np.any(pts[..., 3] != 1.0))
        (s0, s1), (t0, t1) = e.s, e.t
        geom = _bspline_surface([s0] * 4 + [s1] * 4, [t0] * 4 + [t1] * 4, pts, rational)
        sewing.Add(_face(geom, tol))
    sewing.Perform()
    shape = sewing.SewedShape()
    explorer = TopExp_Explorer(shape, TopAbs_SHELL)
    if not explorer.More():
        raise WriteError(f"OpenCascade did not sew the {len(ext.elements)} Bézier patches "
                         "into a shell")
    shell = explorer.Current()
    explorer.Next()
    if explorer.More():
        raise WriteError(f"OpenCascade sewed the {len(ext.elements)} Bézier patches into "
                         "several shells, not one")
    return shell, len(ext.elements)


def _static(cls, name):
    """A static method of an OCP class: ``name_s`` (cadquery-ocp 7, and some classes in 8)
    or ``name``."""
    return getattr(cls, name + "_s", None) or getattr(cls, name)


@contextlib.contextmanager
def _quiet():
    """Silence OpenCascade's messenger (it prints transfer statistics on stdout)."""
    from OCP.Message import Message, Message_Gravity
    printers = _static(Message, "DefaultMessenger")().Printers()
    saved = []
    for printer in printers:
        saved.append((printer, printer.GetTraceLevel()))
        printer.SetTraceLevel(Message_Gravity.Message_Fail)
    try:
        yield
    finally:
        for printer, level in saved:
            printer.SetTraceLevel(level)


@contextlib.contextmanager
def _settings(**values):
    """Set OpenCascade's global ``Interface_Static`` string settings, then restore them."""
    from OCP.Interface import Interface_Static
    get, put = _static(Interface_Static, "CVal"), _static(Interface_Static, "SetCVal")
    saved = {key: get(key) for key in values}
    for key, value in values.items():
        put(key, value)
    try:
        yield
    finally:
        for key, value in saved.items():
            put(key, value)


def _step_data(surface, name: str | None, shown: str) -> tuple[bytes, int]:
    """The STEP file's bytes and its number of faces."""
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.TCollection import TCollection_HAsciiString
    from OCP.StepData import StepData_StepWriter
    from OCP.STEPControl import STEPControl_StepModelType, STEPControl_Writer
    if surface.dim not in (2, 3):
        # a 1D "surface" padded to 3D is a degenerate sheet, which OpenCascade's sewing
        # does not finish on
        raise WriteError(f"cannot write {shown}: STEP holds surfaces in the plane or in "
                         f"space (dimension 2 or 3), this one has dimension {surface.dim}")
    shape, count = _shape(surface)
    done = IFSelect_ReturnStatus.IFSelect_RetDone
    with _quiet(), _settings(**{"write.step.schema": "AP214IS"}):
        writer = STEPControl_Writer()
        if writer.Transfer(shape, STEPControl_StepModelType.STEPControl_AsIs) != done:
            raise WriteError(f"cannot write {shown}: OpenCascade could not translate the shape")
        header = APIHeaderSection_MakeHeader(writer.Model())
        header.SetName(TCollection_HAsciiString(name or "tsplines surface"))
        # STEPControl_Writer.Write prints reals with 12 digits; 17 keep every double
        out = StepData_StepWriter(writer.Model())
        floats = out.FloatWriter()
        floats.SetFormat("%.16E")
        floats.SetFormatForRange("%.16E", 0.0, 0.0)
        floats.SetZeroSuppress(False)  # True drops the exponent of "9.9E-01"
        out.SendModel(writer.WS().Protocol())
        buffer = io.BytesIO()
        if not out.Print(buffer):
            raise WriteError(f"cannot write {shown}: OpenCascade failed to print the model")
    return buffer.getvalue(), count


def write_step(surface, path, *, name: str | None = None) -> int:
    """Write ``surface`` to a STEP file (AP214), atomically.

    Parameters
    ----------
    surface : TSpline
        Dimension 2 (written with z = 0) or 3.
    path : str or os.PathLike
    name : str, optional
        The name in the file header's ``FILE_NAME`` (default ``"tsplines surface"``).

    Returns
    -------
    int
        Number of faces: 1 for a tensor-product mesh, else the number of Bézier elements.

    Raises
    ------
    WriteError
        OpenCascade missing, dimension not 2 or 3, or the file could not be written.
    """
    _ocp(path)
    data, count = _step_data(surface, name, os.fspath(path))
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as stream:
            stream.write(data)
    return count


def step_bytes(surface, *, name: str | None = None) -> bytes:
    """The content of the STEP file :func:`write_step` writes."""
    _ocp()
    return _step_data(surface, name, "a STEP file")[0]
