"""Bicubic tensor-product NURBS in (splinepy, Rhino ``.3dm``) and out (splinepy).

* :func:`to_splinepy` hands a T-spline to splinepy: one ``BSpline``/``NURBS`` for a full
  tensor grid, ``Bezier``/``RationalBezier`` elements otherwise.

* :func:`from_splinepy` takes a ``splinepy`` ``BSpline``, ``NURBS``, ``Bezier`` or
  ``RationalBezier`` with two parametric dimensions and degrees (3, 3). splinepy orders the
  control points with the first parametric direction running fastest.
* :func:`read_3dm_nurbs` reads every bicubic NURBS surface of a Rhino ``.3dm`` file
  (``rhino3dm``, optional extra ``tsplines[rhino]``). rhino3dm's knot vectors lack the
  superfluous end knots, so the first and last values are repeated once more; its control
  points are homogeneous ``Point4d``.

Both return :meth:`TSpline.from_bspline` surfaces, which reproduce the input exactly. Knot
values are floats there; :func:`tsplines.knots.snap_knot_vector` recovers rationals with
small denominators (1/3 comes back as 1/3, not 3333333333333333/10^16; tolerance relative
to the knot vector's span, ``docs/exports.md``), other values come from their float repr.
Unsupported input raises :class:`UnsupportedSplineError`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, KnotError, ReadError, TMeshError
from ..knots import knot_vector_defects, snap_knot_vector
from ..surface import TSpline

__all__ = ["SplinepyElement", "UnsupportedSplineError", "from_splinepy", "read_3dm_nurbs",
           "to_splinepy"]


class UnsupportedSplineError(GeometryError):
    """A spline that is not a clamped bicubic tensor-product surface (other degrees,
    another parametric dimension, periodic or unclamped knot vectors)."""


def _checked_knots(knots, *, name: str, where: str):
    try:
        kv = snap_knot_vector(knots, name=name)
    except (TypeError, ValueError):
        raise UnsupportedSplineError(f"{where}: {name} is not a sequence of numbers") from None
    defects = knot_vector_defects(kv, name=name)
    if defects:
        raise UnsupportedSplineError(f"{where}: {defects[0]} (only clamped cubic knot "
                                     "vectors are supported)")
    return kv


def from_splinepy(obj) -> TSpline:
    """Convert a splinepy bicubic surface to a :class:`~tsplines.TSpline`.

    Parameters
    ----------
    obj : splinepy.BSpline, splinepy.NURBS, splinepy.Bezier or splinepy.RationalBezier
        Parametric dimension 2, degrees (3, 3), clamped knot vectors.

    Returns
    -------
    TSpline
        Anchor ``(i + 2, j + 2)`` carries control point ``i + n_u * j`` of ``obj``.

    Raises
    ------
    UnsupportedSplineError
        For another parametric dimension, other degrees or unclamped knots.
    """
    kind = type(obj).__name__
    where = f"splinepy {kind}"
    try:
        para_dim = int(obj.para_dim)
        degrees = [int(d) for d in np.asarray(obj.degrees).ravel()]
        cp = np.asarray(obj.control_points, dtype=np.float64)
    except AttributeError:
        raise UnsupportedSplineError(f"{where} is not a splinepy spline") from None
    if para_dim != 2:
        raise UnsupportedSplineError(f"{where} has parametric dimension {para_dim}; only "
                                     "surfaces (2) are supported")
    if degrees != [3, 3]:
        raise UnsupportedSplineError(f"{where} has degrees {tuple(degrees)}; only bicubic "
                                     "(3, 3) surfaces are supported")
    kvs = getattr(obj, "knot_vectors", None)
    if kvs is not None:
        kvs = [list(k) for k in kvs]
    else:  # Bezier / RationalBezier on [0, 1]^2
        kvs = [[0.0] * 4 + [1.0] * 4] * 2
    ku = _checked_knots(kvs[0], name="knots_u", where=where)
    kv = _checked_knots(kvs[1], name="knots_v", where=where)
    nu, nv = len(ku) - 4, len(kv) - 4
    if cp.shape[0] != nu * nv:
        raise UnsupportedSplineError(f"{where} has {cp.shape[0]} control points, its knot "
                                     f"vectors need {nu} x {nv}")
    grid = cp.reshape(nv, nu, -1).transpose(1, 0, 2)
    w = getattr(obj, "weights", None)
    weights = None
    if w is not None:
        weights = np.asarray(w, dtype=np.float64).reshape(nv, nu).T
    return TSpline.from_bspline(ku, kv, grid, weights)


def _rhino_to_tspline(srf, where: str) -> TSpline:
    if srf.OrderU != 4 or srf.OrderV != 4:
        raise UnsupportedSplineError(f"{where} has degrees ({srf.OrderU - 1}, "
                                     f"{srf.OrderV - 1}); only bicubic surfaces are supported")
    if srf.IsPeriodic(0) or srf.IsPeriodic(1):
        raise UnsupportedSplineError(f"{where} is periodic; only clamped surfaces are supported")
    nu, nv = srf.Points.CountU, srf.Points.CountV
    full = []
    for knots in (srf.KnotsU, srf.KnotsV):
        vals = [float(knots[k]) for k in range(len(knots))]
        full.append([vals[0]] + vals + [vals[-1]])
    ku = _checked_knots(full[0], name="knots_u", where=where)
    kv = _checked_knots(full[1], name="knots_v", where=where)
    hom = np.empty((nu, nv, 4))
    for i in range(nu):
        for j in range(nv):
            p = srf.Points[i, j]
            hom[i, j] = (p.X, p.Y, p.Z, p.W)
    w = hom[:, :, 3]
    if not np.all(w > 0):
        raise UnsupportedSplineError(f"{where} has non-positive weights")
    cp = hom[:, :, :3] / w[:, :, None]
    return TSpline.from_bspline(ku, kv, cp, w if srf.IsRational else None)


def read_3dm_nurbs(path, *, skip_unsupported: bool = False) -> list[TSpline]:
    """Read the bicubic NURBS surfaces of a Rhino ``.3dm`` file as T-splines.

    Parameters
    ----------
    path : str or os.PathLike
    skip_unsupported : bool
        Skip NURBS surfaces that are not clamped bicubic instead of raising.

    Returns
    -------
    list of TSpline
        One per NURBS surface object (other surface objects are converted with
        ``ToNurbsSurface``; curves, meshes, breps and the rest are ignored), in file order.

    Raises
    ------
    ReadError
        rhino3dm missing, file missing or unreadable.
    UnsupportedSplineError
        A surface that is not clamped bicubic (unless ``skip_unsupported``).
    """
    name = os.fspath(path)
    try:
        import rhino3dm
    except ImportError:
        raise ReadError(f"cannot read {name}: rhino3dm is not installed "
                        "(pip install 'tsplines[rhino]')") from None
    if not os.path.isfile(name):
        raise ReadError(f"cannot read {name}: no such file")
    model = rhino3dm.File3dm.Read(name)
    if model is None:
        raise ReadError(f"cannot read {name}: not a readable 3dm file")
    out = []
    for k, obj in enumerate(model.Objects):
        geo = obj.Geometry
        if not isinstance(geo, rhino3dm.NurbsSurface):
            if isinstance(geo, rhino3dm.Surface):
                geo = geo.ToNurbsSurface()
            else:
                continue
        label = obj.Attributes.Name or f"object {k}"
        try:
            out.append(_rhino_to_tspline(geo, f"{name}: NURBS surface {label!r}"))
        except (UnsupportedSplineError, KnotError, TMeshError):
            if not skip_unsupported:
                raise
    return out


# ------------------------------------------------------------------------- to splinepy
@dataclass(frozen=True, eq=False)
class SplinepyElement:
    """One Bézier element of a T-spline as a splinepy patch.

    Attributes
    ----------
    element : tsplines.bezier.BezierElement
        The element (exact parameter ranges ``s``, ``t``; ``to_local`` maps ``(s, t)`` to
        the patch's ``(u, v)`` in [0, 1]^2).
    spline : splinepy.Bezier or splinepy.RationalBezier
        Bicubic, on [0, 1]^2, control points with u fastest.
    """

    element: object
    spline: object

    def evaluate(self, params) -> np.ndarray:
        """The patch at parameters ``(s, t)`` of the element, shape (n, dim)."""
        local = self.element.to_local(np.asarray(params, dtype=np.float64).reshape(-1, 2))
        return np.asarray(self.spline.evaluate(local))


def _splinepy():
    try:
        import splinepy
    except ImportError:
        raise GeometryError("to_splinepy needs splinepy (pip install splinepy)") from None
    return splinepy


def to_splinepy(surface: TSpline, *, elements: bool | None = None):
    """Hand ``surface`` to splinepy.

    Parameters
    ----------
    surface : TSpline
    elements : bool, optional
        ``None`` (default): one spline for a tensor-product mesh (a full grid), Bézier
        elements otherwise. ``True``: Bézier elements always. ``False``: one spline, and
        :class:`UnsupportedSplineError` when the mesh is not a full grid.

    Returns
    -------
    splinepy.BSpline or splinepy.NURBS
        For a full grid: knot vectors ``S`` and ``T`` (as floats), control point
        ``(i, j)`` at position ``(i - 2) + n_u (j - 2)``; NURBS when the surface is rational.
    tuple of SplinepyElement
        Otherwise: one bicubic ``Bezier`` per element of :func:`tsplines.bezier.bezier_extraction`,
        ``RationalBezier`` when the surface is rational or a Bézier weight differs from 1
        (blending functions that do not sum to 1, on non-analysis-suitable meshes).
    """
    from ..bezier import bezier_extraction
    from ..tmesh import TMesh
    from .rhino import UNIT_WEIGHT_TOL
    splinepy = _splinepy()
    if not isinstance(surface, TSpline):
        raise GeometryError(f"to_splinepy expects a TSpline, got {type(surface).__name__}")
    mesh = surface.tmesh
    grid = mesh == TMesh.from_grid(mesh.s_knots, mesh.t_knots)
    if elements is False and not grid:
        raise UnsupportedSplineError("the T-mesh is not a full tensor grid: one splinepy "
                                     "spline cannot hold it (use elements=True)")
    if grid and not elements:
        nu, nv = mesh.M - 3, mesh.N - 3
        order = np.lexsort((mesh.anchor_indices[:, 0], mesh.anchor_indices[:, 1]))  # i fastest
        cp = surface.control_points[order]
        kvs = [[float(x) for x in mesh.s_knots], [float(x) for x in mesh.t_knots]]
        if len(cp) != nu * nv:  # pragma: no cover - a full grid has these anchors
            raise UnsupportedSplineError("the grid's anchors do not form a tensor grid")
        if surface.is_rational:
            return splinepy.NURBS(degrees=[3, 3], knot_vectors=kvs, control_points=cp,
                                  weights=surface.weights[order].reshape(-1, 1))
        return splinepy.BSpline(degrees=[3, 3], knot_vectors=kvs, control_points=cp)
    ext = bezier_extraction(surface)
    q = ext.bezier_points(surface)  # (e, 16, dim + 1), u fastest, homogeneous
    out = []
    for e in ext.elements:
        h = q[e.index]
        w = h[:, -1]
        if surface.is_rational or np.any(np.abs(w - 1.0) > UNIT_WEIGHT_TOL):
            spline = splinepy.RationalBezier(degrees=[3, 3], control_points=h[:, :-1] / w[:, None],
                                             weights=w.reshape(-1, 1))
        else:
            spline = splinepy.Bezier(degrees=[3, 3], control_points=h[:, :-1])
        out.append(SplinepyElement(e, spline))
    return tuple(out)
