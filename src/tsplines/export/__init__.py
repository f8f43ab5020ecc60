"""Exchange formats: triangle meshes, ``.iga`` Bézier extraction, Rhino ``.3dm``, imports.

* :func:`tessellate` -> :class:`TriangleMesh` (crack-free at T-junctions);
  :func:`write_mesh` (OBJ, STL, PLY, VTU, VTK by extension) and the per-format writers;
* :func:`write_iga`, :func:`read_iga`, :func:`evaluate_iga` (the Rhino T-spline plug-in's
  Bézier extraction format);
* :func:`write_3dm` (one rational bicubic patch per Bézier element; needs ``rhino3dm``);
* :func:`write_step` (STEP: one B-spline surface, or the Bézier elements sewn into one
  shell; needs OpenCascade, ``tsplines[step]``);
* :func:`from_splinepy`, :func:`read_3dm_nurbs` (bicubic NURBS in), :func:`to_splinepy` (out).

Optional dependencies (rhino3dm, splinepy objects) are only touched when a function runs.
See ``docs/exports.md``.
"""

from .iga import SIDE_SETS, IgaData, IgaDomain, IgaElement, evaluate_iga, read_iga, write_iga
from .mesh_formats import (MESH_FORMATS, write_mesh, write_obj, write_ply, write_stl, write_vtk,
                           write_vtu)
from .nurbs_import import (SplinepyElement, UnsupportedSplineError, from_splinepy, read_3dm_nurbs,
                           to_splinepy)
from .rhino import write_3dm
from .step import step_bytes, write_step
from .tessellation import TriangleMesh, tessellate

__all__ = [
    "IgaData", "IgaDomain", "IgaElement", "SIDE_SETS", "MESH_FORMATS", "SplinepyElement",
    "TriangleMesh",
    "UnsupportedSplineError", "to_splinepy",
    "evaluate_iga", "from_splinepy", "read_3dm_nurbs", "read_iga", "tessellate", "write_3dm",
    "write_iga", "write_mesh", "write_obj", "write_ply", "write_stl", "write_vtk", "write_vtu",
    "step_bytes", "write_step",
]
