"""The error hierarchy: every error the library raises on bad input derives from
:class:`TSplineError`."""

from __future__ import annotations


class TSplineError(Exception):
    """Base class of all errors raised by tsplines."""


class KnotError(TSplineError, ValueError):
    """A knot value or knot vector is malformed (NaN, decreasing, not clamped, ...)."""


class TMeshError(TSplineError, ValueError):
    """The T-mesh topology is invalid (dangling edge, segment out of range, ...).

    ``defects`` holds the :class:`tsplines.tmesh.Defect` records when the error comes
    from a validity check.
    """

    def __init__(self, message: str, defects: tuple = ()):
        super().__init__(message)
        self.defects = tuple(defects)


class GeometryError(TSplineError, ValueError):
    """Control points or weights are malformed (wrong shape, NaN, weight <= 0, ...)."""


class DomainError(TSplineError, ValueError):
    """A parameter lies outside the surface's parameter domain (or is not finite)."""


class ReadError(TSplineError):
    """A file could not be read as a T-spline (malformed, wrong version, ...)."""


class UnsupportedModelError(ReadError):
    """A well-formed file whose model tsplines cannot represent (a TSM file with star points,
    holes or several regions, ...); the message names the record and line."""


class WriteError(TSplineError):
    """A file could not be written."""


class RefinementError(TSplineError, ValueError):
    """A requested insertion is not possible (point already a vertex, outside, ...)."""


class RemovalError(TSplineError, ValueError):
    """A removal request is malformed (unknown anchor, bad tolerance, ...)."""


class InternalError(TSplineError, RuntimeError):
    """An internal invariant failed (a bounded loop exceeded its bound). Please report."""


class AnchorError(TSplineError, ValueError):
    """An anchor was asked for that the surface does not have (or not uniquely)."""


class ParameterError(TSplineError, ValueError):
    """An option of a function has a bad value (a negative budget, a ratio below 1, ...)."""


class FitError(TSplineError, ValueError):
    """A fitting request is malformed (bad tolerance, rational reference, ...)."""
