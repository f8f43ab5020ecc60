"""tsplines: cubic T-spline surfaces with exact local refinement and control point removal.

Main objects: :class:`TMesh` (index-space topology with exact knots) and
:class:`TSpline` (a T-mesh plus rational control points). See the README for a tour.
"""

from typing import TYPE_CHECKING

from .errors import (AnchorError, DomainError, FitError, GeometryError, InternalError,
                     KnotError, ParameterError, ReadError, RefinementError, RemovalError,
                     TMeshError, TSplineError, UnsupportedModelError, WriteError)
from .anchor import Anchor
from .surface import TSpline
from .tmesh import Defect, Extension, TMesh
from .io import read, write
from .refinement import Insertion, insert, insert_knot_line, refinement_matrix
from .removal import Removal, ResidueTerm, is_removable, removal_candidates, remove
from .simultaneous import remove_many
from .deviation import DeviationBound, deviation_bound
from .knot_lines import remove_knot_line
from .simplification import Progress, Round, Simplification, simplify

# Fitting (with scipy.sparse.linalg and scipy.linalg, a fifth of a second) and plotting
# are imported on first use (PEP 562), so that reading a file, e.g. `tsplines info`,
# does not pay for them.
_LAZY = {
    "fitting": ("Fit", "FitRound", "Refit", "fit", "interpolate_grid", "refit"),
    "plotting": ("plot",),  # matplotlib is imported only when plot() runs
}
_LAZY_NAMES = {name: module for module, names in _LAZY.items() for name in names}


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what the lazy names are, for type checkers
    from .fitting import Fit, FitRound, Refit, fit, interpolate_grid, refit
    from .plotting import plot
else:  # hidden from type checkers, which see the imports above
    def __getattr__(name: str):
        return _lazy(name)


def _lazy(name: str) -> object:
    import importlib
    import importlib.util
    module = _LAZY_NAMES.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
    elif not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f".{name}", __name__)  # e.g. tsplines.removal
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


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
