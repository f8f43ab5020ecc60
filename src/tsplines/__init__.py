"""tsplines: cubic T-spline surfaces with exact local refinement and control point removal.

Main objects: :class:`TMesh` (index-space topology with exact knots) and
:class:`TSpline` (a T-mesh plus rational control points). See the README for a tour.
"""

from .errors import (AnchorError, DomainError, GeometryError, InternalError, KnotError,
                     ParameterError, ReadError, RefinementError, RemovalError, TMeshError,
                     TSplineError, UnsupportedModelError, WriteError)
from .surface import Anchor, TSpline
from .tmesh import Defect, Extension, TMesh
from .io import read, write
from .refinement import Insertion, insert, insert_knot_line, refinement_matrix
from .removal import (Removal, ResidueTerm, is_removable, removal_candidates, remove,
                      remove_many)
from .deviation import DeviationBound, deviation_bound
from .knot_lines import remove_knot_line
from .simplification import Progress, Round, Simplification, simplify
from .errors import FitError
from .fitting import Fit, FitRound, Refit, fit, interpolate_grid, refit

__version__ = "0.1.0"

__all__ = [
    "Anchor", "AnchorError", "Defect", "DomainError", "Extension", "GeometryError",
    "InternalError", "KnotError", "ParameterError", "ReadError", "RefinementError",
    "RemovalError", "TMesh", "TMeshError", "TSpline", "TSplineError", "UnsupportedModelError",
    "WriteError", "__version__",
    "read", "write",
    "Insertion", "insert", "insert_knot_line", "refinement_matrix",
    "Removal", "ResidueTerm", "is_removable", "removal_candidates", "remove", "remove_many",
    "DeviationBound", "deviation_bound",
    "remove_knot_line",
    "Progress", "Round", "Simplification", "simplify", "plot",
    "FitError", "Fit", "FitRound", "Refit", "fit", "interpolate_grid", "refit",
]
from .plotting import plot  # noqa: E402  (matplotlib is imported only when plot() runs)
