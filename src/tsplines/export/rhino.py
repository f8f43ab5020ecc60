"""Rhino ``.3dm`` export through ``rhino3dm`` (optional extra ``tsplines[rhino]``).

Each Bézier element (:mod:`tsplines.bezier`) becomes one bicubic NURBS surface with 4 x 4
control points (rational when a Bézier weight differs from 1), whose domain is the element's
parameter rectangle, so that ``PointAt(s, t)`` of the element equals the T-spline at
``(s, t)``. rhino3dm conventions (checked by the tests):

* knot vectors hold ``order + count - 2`` values, without the two superfluous end knots
  of the textbook form: a cubic Bézier span on ``[a, b]`` is ``[a, a, a, b, b, b]``;
* ``surface.Points[i, j] = Point4d(w x, w y, w z, w)`` takes *homogeneous* coordinates
  (``GetPoint`` returns the Euclidean point), ``i`` along u (= s), ``j`` along v (= t).

``rhino3dm`` is imported when a function runs, never by ``import tsplines``.
"""

from __future__ import annotations

import os

import numpy as np

from ..atomic import atomic_path
from ..bezier import bezier_extraction
from ..errors import WriteError

__all__ = ["UNIT_WEIGHT_TOL", "nurbs_surface", "write_3dm"]

UNIT_WEIGHT_TOL = 64 * np.finfo(float).eps  # a Bézier weight this close to 1 is 1


def _rhino3dm(error=WriteError, path=""):
    try:
        import rhino3dm
    except ImportError:
        raise error(f"cannot handle {os.fspath(path)}: rhino3dm is not installed "
                    "(pip install 'tsplines[rhino]')") from None
    return rhino3dm


def nurbs_surface(knots_u, knots_v, homogeneous, *, rational: bool = True):
    """A ``rhino3dm.NurbsSurface`` of degree 3 x 3.

    Parameters
    ----------
    knots_u, knots_v : sequence of float
        Full clamped knot vectors (textbook form, ``count + 4`` values); the superfluous
        first and last values are dropped for rhino3dm.
    homogeneous : array_like, shape (count_u, count_v, 4)
        ``(w x, w y, w z, w)`` per control point, ``[i, j]`` with i along u.
    rational : bool
        Create a rational surface (weights are kept); otherwise the weights must be 1.
    """
    rhino3dm = _rhino3dm()
    h = np.asarray(homogeneous, dtype=np.float64)
    nu, nv = h.shape[:2]
    ku = [float(x) for x in knots_u][1:-1]
    kv = [float(x) for x in knots_v][1:-1]
    if len(ku) != nu + 2 or len(kv) != nv + 2:
        raise WriteError(f"knot vectors of lengths {len(ku) + 2} and {len(kv) + 2} do not fit "
                         f"{nu} x {nv} cubic control points")
    srf = rhino3dm.NurbsSurface.Create(3, bool(rational), 4, 4, nu, nv)
    for k, x in enumerate(ku):
        srf.KnotsU[k] = x
    for k, x in enumerate(kv):
        srf.KnotsV[k] = x
    for i in range(nu):
        for j in range(nv):
            x, y, z, w = h[i, j].tolist()
            srf.Points[i, j] = rhino3dm.Point4d(x, y, z, w)
    return srf


def pad_homogeneous(surface, hom: np.ndarray) -> np.ndarray:
    """Pad homogeneous points (..., dim + 1) of a 1D/2D surface to (..., 4)."""
    dim = surface.dim
    if dim == 3:
        return hom
    pad = np.zeros(hom.shape[:-1] + (3 - dim,))
    return np.concatenate([hom[..., :dim], pad, hom[..., dim:]], axis=-1)


def write_3dm(surface, path, *, as_elements: bool = True, version: int = 7) -> int:
    """Write ``surface`` to a Rhino ``.3dm`` file.

    Parameters
    ----------
    surface : TSpline
        Dimension 1 to 3 (padded with zeros to 3D).
    path : str or os.PathLike
    as_elements : bool
        ``True`` (default): one bicubic Bézier patch per Bézier element, named
        ``"tsplines element <k>"``; a patch is rational when the surface is or when one of
        its Bézier weights differs from 1 (blending functions that do not sum to 1).
        ``False``: the surface must be a tensor-product B-spline (its T-mesh a full grid)
        and is written as one NURBS surface.
    version : int
        The 3dm file version passed to ``File3dm.Write``.

    Returns
    -------
    int
        Number of NURBS surfaces written.

    Raises
    ------
    WriteError
        rhino3dm missing, surface not writable, or the file could not be written.
    """
    rhino3dm = _rhino3dm(WriteError, path)
    if surface.dim > 3:
        raise WriteError(f"cannot write {os.fspath(path)}: a surface of dimension "
                         f"{surface.dim} does not fit a 3dm file")
    model = rhino3dm.File3dm()
    rational = surface.is_rational
    if as_elements:
        ext = bezier_extraction(surface)
        q = pad_homogeneous(surface, ext.bezier_points(surface))  # (e, 16, 4), index 4q + p
        # unit control weights do not make unit Bézier weights where the blending functions
        # do not sum to 1 (non-AS meshes): such a patch must be rational; a sum of 1 in
        # floating point may differ from 1 by rounding (UNIT_WEIGHT_TOL), not by more
        patch_rational = rational | np.any(np.abs(q[:, :, 3] - 1.0) > UNIT_WEIGHT_TOL, axis=1)
        for e in ext.elements:
            pts = q[e.index].reshape(4, 4, 4).transpose(1, 0, 2)  # -> [p, q]
            (s0, s1), (t0, t1) = e.s, e.t
            ku = [float(s0)] * 4 + [float(s1)] * 4
            kv = [float(t0)] * 4 + [float(t1)] * 4
            attr = rhino3dm.ObjectAttributes()
            attr.Name = f"tsplines element {e.index}"
            model.Objects.AddSurface(nurbs_surface(ku, kv, pts,
                                                   rational=bool(patch_rational[e.index])), attr)
        count = len(ext.elements)
    else:
        from ..tmesh import TMesh
        mesh = surface.tmesh
        if mesh != TMesh.from_grid(mesh.s_knots, mesh.t_knots):
            raise WriteError(f"cannot write {os.fspath(path)} as one NURBS surface: the "
                             "T-mesh is not a full tensor grid (use as_elements=True)")
        nu, nv = mesh.M - 3, mesh.N - 3
        hom = pad_homogeneous(surface, surface.homogeneous_control_points).reshape(nu, nv, 4)
        attr = rhino3dm.ObjectAttributes()
        attr.Name = "tsplines surface"
        model.Objects.AddSurface(nurbs_surface(mesh.s_knots, mesh.t_knots, hom,
                                               rational=rational), attr)
        count = 1
    with atomic_path(path) as tmp:
        if not model.Write(tmp, int(version)):
            raise WriteError(f"cannot write {os.fspath(path)}: rhino3dm refused to write the "
                             f"file (version {version})")
    return count
