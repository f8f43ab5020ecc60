"""The T-spline surface: a T-mesh plus rational control points (docs/theory.md section 3).

In homogeneous form ``P_k = (w_k x_k, w_k y_k, w_k z_k, w_k)`` and
``P(s, t) = sum_k P_k B_k(s, t)``; the Cartesian point divides by the last coordinate.

Internal interface (names without an underscore but not public API, not in
``tsplines.__all__``), for the modules that make surfaces by local edits or from arrays
they already checked: :func:`trusted_surface` (no checks; the arrays copied or adopted),
:func:`surface_from_ropes` (arrays built from ropes on first use) and :func:`rope_of` (a
surface's array as a rope, without building it). No other module calls this module's
underscore names. :class:`Anchor` lives in :mod:`tsplines.anchor` (so that
:mod:`tsplines.hints` need not import this module) and is re-exported here.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import numbers
import warnings
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import Callable, ParamSpec, TypeVar

import numpy as np
import scipy.sparse as sp

from .anchor import Anchor
from .errors import (AnchorError, DomainError, GeometryError, KnotError, ParameterError,
                     TMeshError)
from .cells import BlockCells, surface_cells
from .extraction import CellExtraction, build_extraction
from .hints import AnchorRef, ArrayLike, KnotValue, KnotVector, Params
from .knots import knot_vector_defects, knot_vector_floats, to_knot
from .rope import Rope
from .tmesh import TMesh

P = ParamSpec("P")
R = TypeVar("R")


def _float_array(value, *, name: str) -> np.ndarray:
    """``value`` as a new float64 array (never sharing memory with ``value``); only real
    numbers are accepted (a complex, string, boolean or other object entry is a
    :class:`GeometryError`, never a silent cast)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise GeometryError(f"{name} must be an array of numbers (a regular nesting of "
                            "lists), got an irregular nesting") from None
    kind = arr.dtype.kind
    if kind == "O":
        for x in arr.flat:
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Real):
                raise GeometryError(f"{name} must hold real numbers, got {_what(x)}")
    elif kind not in "iuf":
        what = {"c": "complex numbers", "b": "booleans", "U": "strings",
                "S": "byte strings", "M": "dates",
                "m": "time differences"}.get(kind, str(arr.dtype))
        raise GeometryError(f"{name} must hold real numbers, got {what} (dtype {arr.dtype})")
    # nested lists or tuples: np.asarray made a new array, no second copy of it is needed
    copy = None if isinstance(value, (list, tuple)) else True
    try:
        with np.errstate(over="ignore"):
            return np.array(arr, dtype=np.float64, copy=copy)
    except OverflowError:  # an exact integer or Fraction beyond the float range
        raise GeometryError(f"{name} holds a number too large for a float") from None
    except (TypeError, ValueError):
        raise GeometryError(f"{name} must be an array of numbers") from None


def _what(x) -> str:
    if isinstance(x, (bool, np.bool_)):
        return f"a boolean ({x})"
    if isinstance(x, numbers.Complex):
        return f"the complex number {x!r}"
    text = repr(x) if len(repr(x)) <= 30 else repr(x)[:27] + "..."
    return f"{type(x).__name__} {text}"


# Evaluation forms sum_k w_k P_k B_k and sum_k w_k B_k, with 0 <= B_k <= 1 (a product of
# two univariate B-splines) and at most n terms; the Bézier extraction's coefficients lie
# in [0, 1] too. So no intermediate exceeds n max|w_k P_k| (or n max w_k): keeping that
# below half the float range (a factor 2 for round-off) rules out overflow to inf/NaN.
_FLOAT_MAX = float(np.finfo(np.float64).max)
# a weight at least 2**-969 keeps w_k B_k a normal float wherever B_k >= 2**-53 (a term
# that matters at double precision): smaller weights lose digits in the denominator
WEIGHT_MIN = 2.0 ** -969


def evaluation_limit(n: int) -> float:
    """The largest ``|w_k x_k|`` and ``w_k`` a surface with ``n`` control points may have
    so that its evaluation cannot overflow (see the comment above)."""
    return _FLOAT_MAX / (2 * max(int(n), 1))


def control_point_defect(points: np.ndarray, weights: np.ndarray):
    """The first control point (or weight) that evaluation cannot handle, or ``None``.

    ``points`` (n, dim) and ``weights`` (n,) are float arrays. Returns ``(what, k,
    message)`` with ``what`` ``"point"`` or ``"weight"``, ``k`` the row and a message
    saying why (not finite, not positive, too large for float evaluation, too small).
    """
    if _within_limits(points, weights):
        return None
    # whole-array tests first: a reduction along the short axis is slow in numpy
    limit = evaluation_limit(len(weights))
    if not np.isfinite(points).all():
        k = int(np.flatnonzero(~np.isfinite(points).all(axis=1))[0])
        return "point", k, f"is not finite: {points[k].tolist()}"
    if len(weights) and not (np.isfinite(weights).all() and weights.min() > 0):
        k = int(np.flatnonzero(~(np.isfinite(weights) & (weights > 0)))[0])
        return "weight", k, f"must be positive and finite, got {float(weights[k])}"
    if len(weights) and weights.max() > limit:
        k = int(np.flatnonzero(weights > limit)[0])
        return "weight", k, (f"is too large: {float(weights[k])!r} > {limit:.3e} (float max / "
                             f"(2 n), n = {len(weights)}), evaluation could overflow")
    if len(weights) and weights.min() < WEIGHT_MIN:
        k = int(np.flatnonzero(weights < WEIGHT_MIN)[0])
        return "weight", k, (f"is too small: {float(weights[k])!r} < 2**-969 (about 4.0e-292), "
                             "evaluation would lose precision; scale all weights up")
    if not points.size:
        return None
    with np.errstate(over="ignore"):
        # enough when it holds: rounding is monotone, so no row's |w x| rounds above it
        if max(float(points.max()), -float(points.min())) * float(weights.max()) <= limit:
            return None
        homogeneous = np.abs(points * weights[:, None])
        if not homogeneous.max(initial=0.0) <= limit:
            size = homogeneous.max(axis=1)
            k = int(np.flatnonzero(~(size <= limit))[0])
            return "point", k, (f"is too large: |w x| = {size[k]:.3e} > {limit:.3e} (float max "
                                f"/ (2 n), n = {len(weights)}), evaluation could overflow")
    return None


def _within_limits(points: np.ndarray, weights: np.ndarray) -> bool:
    """A quick accept of :func:`control_point_defect` by four reductions: True only when
    it finds nothing (every value finite, every weight in ``[2**-969, limit]`` and
    ``max |x| max w <= limit``, which bounds every ``|w_k x_k|``); False sends the
    arrays through its tests."""
    if not (len(weights) and points.size):
        return False
    limit = evaluation_limit(len(weights))
    hi, lo = float(points.max()), float(points.min())  # NaN propagates through max, min
    w_hi, w_lo = float(weights.max()), float(weights.min())
    if not all(np.isfinite((hi, lo, w_hi, w_lo))):
        return False
    with np.errstate(over="ignore"):
        return WEIGHT_MIN <= w_lo and w_hi <= limit and max(hi, -lo) * w_hi <= limit


def _inside(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """True when every parameter of ``p`` (n, 2) is finite and inside ``[lo, hi]``, by the
    minimum and maximum of each column (NaN propagates through them; a reduction per
    column is several times faster than the masks of the per-parameter tests); False
    sends ``p`` through those tests, which name the first bad parameter."""
    s, t = p[:, 0], p[:, 1]
    ends = np.array([s.min(), t.min(), s.max(), t.max()])
    return bool(np.isfinite(ends).all() and (ends[:2] >= lo).all() and (ends[2:] <= hi).all())


def _put(out: np.ndarray, rows, values: np.ndarray) -> None:
    """``out[rows] = values`` for a slice or an index array ``rows``; with an index array,
    column by column when there are few columns (a 1D scatter per column is about three
    times faster than numpy's 2D one at 10^6 rows of 3)."""
    if isinstance(rows, slice) or out.shape[1] > 8:
        out[rows] = values
        return
    for c in range(out.shape[1]):
        out[:, c][rows] = values[:, c]


def _renamed_keywords(**renames: str) -> Callable[[Callable[P, R]], Callable[P, R]]:
    """Accept the old keyword names ``renames`` (old -> new) with a DeprecationWarning."""
    def decorate(func: Callable[P, R]) -> Callable[P, R]:
        names = list(inspect.signature(func).parameters)

        @functools.wraps(func)
        def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
            for old, new in renames.items():
                if old in kwargs:
                    if new in kwargs or len(args) > names.index(new):
                        raise ParameterError(f"{func.__name__}: give {new} or {old} (its old "
                                             "name), not both")
                    warnings.warn(f"{func.__name__}: the keyword {old} is renamed {new}",
                                  DeprecationWarning, stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)
        return wrapper
    return decorate


@dataclass(frozen=True, eq=False)
class TSpline:
    """A cubic T-spline surface.

    Parameters
    ----------
    tmesh : TMesh
        A valid T-mesh (checked with :meth:`TMesh.check`).
    control_points : array_like, shape (n, dim)
        One point per anchor, in the order of ``tmesh.anchor_indices``; ``dim >= 1``; real
        numbers (complex, string or boolean entries are refused).
    weights : array_like, shape (n,), optional
        Positive finite weights; default all ones.

    Evaluation must not overflow: every ``|w_k x_k|`` and ``w_k`` is at most
    :func:`evaluation_limit` (float max / (2 n)), and every weight at least ``2**-969``
    (:func:`control_point_defect`); a :class:`GeometryError` names the first control
    point that is not.

    The object is immutable: arrays are copied and made read-only. Derive new surfaces
    with ``dataclasses.replace(surface, control_points=...)`` or the library functions.
    Derived evaluation data (per-block Bézier coefficients) is built as evaluation needs
    it and cached within a fixed memory budget (:mod:`tsplines.cells`).
    ``==`` compares the T-mesh, control points and weights by value.

    Examples
    --------
    >>> import numpy as np, tsplines
    >>> knots = [0, 0, 0, 0, 1, 2, 2, 2, 2]
    >>> cp = np.random.default_rng(0).random((5, 5, 3))
    >>> surface = tsplines.TSpline.from_bspline(knots, knots, cp)
    >>> surface.evaluate([[0.5, 1.5]]).shape
    (1, 3)
    """

    tmesh: TMesh
    control_points: np.ndarray
    weights: np.ndarray | None = None

    def __post_init__(self):
        self._set_arrays(self.control_points, self.weights, private=False)

    @classmethod
    def _from_private(cls, tmesh: TMesh, control_points: np.ndarray,
                      weights: np.ndarray | None) -> "TSpline":
        """Internal: the constructor's checks on float64 arrays made by the caller for
        this surface (shared with nothing else), which are adopted instead of copied."""
        self = cls.__new__(cls)
        object.__setattr__(self, "tmesh", tmesh)
        self._set_arrays(control_points, weights, private=True)
        return self

    def _set_arrays(self, control_points, weights, *, private: bool) -> None:
        """Check the mesh and the arrays (the constructor's rules, in its order) and
        store them read-only; ``private``: float64 arrays no one else holds."""
        if not isinstance(self.tmesh, TMesh):
            raise TMeshError(f"tmesh must be a TMesh, not {type(self.tmesh).__name__}")
        self.tmesh.check()
        n = self.tmesh.anchor_count
        cp = control_points if private else _float_array(control_points, name="control_points")
        if cp.ndim != 2 or cp.shape[1] < 1:
            raise GeometryError(f"control_points must have shape (n, dim), got {cp.shape}")
        if cp.shape[0] != n:
            raise GeometryError(f"got {cp.shape[0]} control points for the {n} anchors of "
                                "the T-mesh")
        if weights is None:
            w = np.ones(n)
        else:
            w = weights if private else _float_array(weights, name="weights")
            if w.shape != (n,):
                raise GeometryError(f"weights must have shape ({n},), got {w.shape}")
        problem = control_point_defect(cp, w)
        if problem:
            what, k, message = problem
            anchor = tuple(self.tmesh.anchor_indices[k].tolist())
            name = "control point" if what == "point" else "weight"
            raise GeometryError(f"{name} {k} (anchor {anchor}) {message}")
        cp.flags.writeable = False
        w.flags.writeable = False
        object.__setattr__(self, "control_points", cp)
        object.__setattr__(self, "weights", w)

    @classmethod
    def _trusted(cls, tmesh: TMesh, control_points: np.ndarray, weights: np.ndarray, *,
                 copy: bool = True) -> "TSpline":
        """Internal fast path: no checks. With ``copy=False`` the float arrays are adopted
        (made read-only); the caller must not keep writing to them."""
        self = cls.__new__(cls)
        as_array = np.array if copy else np.asarray
        cp = as_array(control_points, dtype=np.float64)
        w = as_array(weights, dtype=np.float64)
        cp.flags.writeable = False
        w.flags.writeable = False
        object.__setattr__(self, "tmesh", tmesh)
        object.__setattr__(self, "control_points", cp)
        object.__setattr__(self, "weights", w)
        return self

    @classmethod
    def _from_ropes(cls, tmesh: TMesh, control_points: Rope, weights: Rope,
                    homogeneous: Rope) -> "TSpline":
        """Internal: a surface whose arrays are built from ropes on first use (local
        edits share the untouched rows with the surface they came from)."""
        self = cls.__new__(cls)
        object.__setattr__(self, "tmesh", tmesh)
        object.__setattr__(self, "_ropes", {"control_points": control_points,
                                            "weights": weights,
                                            "homogeneous_control_points": homogeneous})
        return self

    def _rope(self, name: str) -> Rope:
        """``control_points``, ``weights`` or ``homogeneous_control_points`` as a rope
        (without building the array when the surface was made from ropes)."""
        ropes = self.__dict__.get("_ropes")
        if ropes is not None and name not in self.__dict__:
            return ropes[name]
        return Rope.of(getattr(self, name), share=True)

    def built_arrays(self) -> frozenset[str]:
        """Internal: which of ``control_points``, ``weights`` and
        ``homogeneous_control_points`` exist as arrays (a surface made by a local edit
        builds them from ropes on first read); for tests, instead of ``__dict__``."""
        names = ("control_points", "weights", "homogeneous_control_points")
        return frozenset(n for n in names if n in self.__dict__)

    def __eq__(self, other) -> bool:
        """Equal T-meshes, control points and weights (by value, exactly)."""
        if not isinstance(other, TSpline):
            return NotImplemented
        return self is other or (self.tmesh == other.tmesh
                                 and np.array_equal(self.control_points, other.control_points)
                                 and np.array_equal(self.weights, other.weights))

    def __hash__(self) -> int:
        # the mesh and the shape only: cheap, and equal surfaces have equal ones
        return hash((self.tmesh, self.dim))

    def __getstate__(self) -> dict:
        # a pickle holds the arrays, not the ropes (or cached evaluation data)
        return {"tmesh": self.tmesh, "control_points": self.control_points,
                "weights": self.weights}

    @classmethod
    @_renamed_keywords(knots_u="knots_s", knots_v="knots_t")
    def from_bspline(cls, knots_s: KnotVector, knots_t: KnotVector, control_points: ArrayLike,
                     weights: ArrayLike | None = None) -> "TSpline":
        """The T-spline of a clamped cubic tensor-product B-spline (or NURBS) surface.

        Parameters
        ----------
        knots_s, knots_t : sequence of knot values
            Clamped cubic knot vectors of lengths ``n_s + 4`` and ``n_t + 4`` (the old
            keywords ``knots_u``, ``knots_v`` still work, with a DeprecationWarning).
        control_points : array_like, shape (n_s, n_t, dim)
        weights : array_like, shape (n_s, n_t), optional

        The result reproduces that surface exactly: anchor ``(i, j)`` carries
        ``control_points[i - 2, j - 2]``.

        Raises :class:`KnotError` (naming ``knots_s`` / ``knots_t``) for a knot vector that
        is not clamped cubic, before the shapes are checked (:class:`GeometryError`).
        """
        su, fu = knot_vector_floats(knots_s, name="knots_s")
        sv, fv = knot_vector_floats(knots_t, name="knots_t")
        for name, knots, floats in (("knots_s", su, fu), ("knots_t", sv, fv)):
            problems = knot_vector_defects(knots, name=name, floats=floats)
            if problems:
                raise KnotError("; ".join(problems))
        cp = _float_array(control_points, name="control_points")
        shape = (len(su) - 4, len(sv) - 4)
        if cp.ndim != 3 or cp.shape[:2] != shape or cp.shape[2] < 1:
            raise GeometryError(f"knot vectors of lengths {len(su)} and {len(sv)} need "
                                f"control_points of shape ({shape[0]}, {shape[1]}, dim) with "
                                f"dim >= 1, got {cp.shape}")
        w = None
        if weights is not None:
            w = _float_array(weights, name="weights")
            if w.shape != cp.shape[:2]:
                raise GeometryError(f"weights must have shape {cp.shape[:2]}, got {w.shape}")
            w = w.reshape(-1)
        tmesh = TMesh.from_grid_knots(su, sv, None if fu is None or fv is None else (fu, fv))
        # cp and w are this call's own arrays (_float_array copies): adopted, not copied
        return cls._from_private(tmesh, cp.reshape(-1, cp.shape[2]), w)

    # ------------------------------------------------------------------ data access
    def __len__(self) -> int:
        return len(self._rope("control_points"))

    def __repr__(self) -> str:
        (s0, s1), (t0, t1) = self.domain
        return (f"TSpline({len(self)} control points, dim={self.dim}, "
                f"domain=[{s0}, {s1}] x [{t0}, {t1}], rational={self.is_rational})")

    @property
    def dim(self) -> int:
        """Dimension of the control points."""
        return self._rope("control_points").row_shape[0]

    @property
    def domain(self) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
        """``((s_min, s_max), (t_min, t_max))``, exact."""
        return self.tmesh.domain

    @property
    def is_rational(self) -> bool:
        """``True`` unless every weight is 1."""
        return not bool(np.all(self.weights == 1.0))

    @cached_property
    def homogeneous_control_points(self) -> np.ndarray:
        """``(w x, w y, ..., w)``, shape (n, dim + 1), read-only."""
        ropes = self.__dict__.get("_ropes")
        if ropes is not None:
            return ropes["homogeneous_control_points"].array()
        h = np.hstack([self.control_points * self.weights[:, None], self.weights[:, None]])
        h.flags.writeable = False
        return h

    def homogeneous_rows(self) -> "np.ndarray | HomogeneousRows":
        """Internal: rows of :attr:`homogeneous_control_points` (``rows[k]``,
        ``rows[keys]``, ``rows.shape``) for a local decision (:func:`tsplines.remove`),
        which reads a few: the array itself when it is built or the surface has at most
        ``HomogeneousRows.ARRAY_UP_TO`` points, else rows on demand (the same values)."""
        if ("homogeneous_control_points" in self.built_arrays()
                or len(self) <= HomogeneousRows.ARRAY_UP_TO):
            return self.homogeneous_control_points
        return HomogeneousRows(self)

    @cached_property
    def anchors(self) -> tuple[Anchor, ...]:
        """The anchors, in control point order."""
        s, t = self.tmesh.s_knots, self.tmesh.t_knots
        return tuple(Anchor((i, j), (s[i], t[j])) for i, j in self.tmesh.anchor_indices.tolist())

    def anchor(self, position: int) -> Anchor:
        """The :class:`Anchor` of control point ``position`` (without building all of them)."""
        i, j = self.tmesh.anchor_point(position)
        return Anchor((i, j), (self.tmesh.s_knots[i], self.tmesh.t_knots[j]))

    def anchor_at(self, s: KnotValue, t: KnotValue) -> Anchor:
        """The anchor with knot values ``(s, t)`` (compared exactly).

        Raises
        ------
        AnchorError
            If no anchor has these values, or several do (on the clamped boundary the
            zero-width strip gives two anchors per boundary value; use the index then).
        """
        s, t = to_knot(s, where="s"), to_knot(t, where="t")
        hits = [a for a in self.anchors if a.knots == (s, t)]
        if not hits:
            raise AnchorError(f"no anchor has knot values (s, t) = ({s}, {t})")
        if len(hits) > 1:
            raise AnchorError(f"{len(hits)} anchors share knot values ({s}, {t}): "
                              f"index points {[a.index for a in hits]}; select one by index")
        return hits[0]

    def position(self, anchor: AnchorRef) -> int:
        """Position (control point row) of an :class:`Anchor` or an index pair ``(i, j)``.

        The index entries must be integers (Python or numpy; not bool, not float).
        """
        index = anchor.index if isinstance(anchor, Anchor) else anchor
        try:
            vals = tuple(index) if not isinstance(index, (str, bytes)) else ()
        except TypeError:
            vals = ()
        if len(vals) != 2 or any(isinstance(x, bool) or not isinstance(x, numbers.Integral)
                                 for x in vals):
            raise AnchorError(f"expected an Anchor or an index pair (i, j) of integers, "
                              f"got {anchor!r}")
        i, j = (int(x) for x in vals)
        pos = self.tmesh.anchor_position(i, j)
        if pos is None:
            raise AnchorError(f"index point {(i, j)} is not an anchor of this T-mesh")
        if isinstance(anchor, Anchor) and self.anchor(pos).knots != anchor.knots:
            raise AnchorError(f"anchor {anchor} does not belong to this surface (its knot "
                              f"values here are {self.anchor(pos).knots})")
        return pos

    # ------------------------------------------------------------------ evaluation
    @cached_property
    def _cells(self) -> BlockCells:
        """Evaluation data: per-block Bézier coefficients built as points need them
        (:mod:`tsplines.cells`), without the whole-surface extraction matrix."""
        return surface_cells(self.tmesh, self.control_points, self.weights)

    @cached_property
    def _extraction(self) -> CellExtraction:
        si, ti = self.tmesh.anchor_knot_indices
        return build_extraction(self.tmesh.s_knots, self.tmesh.t_knots, si, ti)

    @cached_property
    def _cell_bezier(self) -> np.ndarray:
        """Homogeneous Bézier coefficients per cell, shape (n_cells, 4, 4 * (dim + 1))."""
        q = self._extraction.matrix @ self.homogeneous_control_points
        return q.reshape(-1, 4, 4 * (self.dim + 1))

    def min_denominator(self) -> float:
        """A guaranteed lower bound of the denominator ``sum_k w_k B_k`` over the domain:
        its smallest Bernstein coefficient on the Bézier cells (convex hull property;
        docs/theory.md, "Deviation bounds")."""
        return self._cells.min_weight_coefficient()

    def _params(self, params) -> tuple[np.ndarray, tuple]:
        try:
            p = np.asarray(params, dtype=np.float64)
        except (TypeError, ValueError):
            raise DomainError("params must be an array of numbers with last axis 2") from None
        if p.ndim == 0 or p.shape[-1] != 2:
            raise DomainError(f"params must have shape (..., 2), got {p.shape}")
        lead = p.shape[:-1]
        p = p.reshape(-1, 2)
        (s0, s1), (t0, t1) = self.domain
        lo = np.array([float(s0), float(t0)])
        hi = np.array([float(s1), float(t1)])

        def where(k):  # "#k" on the flattened params, plus the index for nested shapes
            if len(lead) <= 1:
                return f"#{k}"
            return f"#{k} (params{[int(x) for x in np.unravel_index(k, lead)]})"

        if len(p) and _inside(p, lo, hi):  # the usual case: four reductions, no masks
            return p, lead
        bad = np.flatnonzero(~np.isfinite(p).all(axis=1))
        if len(bad):
            k = int(bad[0])
            raise DomainError(f"parameter {where(k)} = {tuple(p[k].tolist())} is not finite "
                              f"({len(bad)} such parameters)")
        bad = np.flatnonzero(~((p >= lo) & (p <= hi)).all(axis=1))
        if len(bad):
            k = int(bad[0])
            raise DomainError(f"parameter {where(k)} = {tuple(p[k].tolist())} lies outside the "
                              f"domain [{s0}, {s1}] x [{t0}, {t1}] ({len(bad)} such parameters)")
        return p, lead

    def _homogeneous(self, p: np.ndarray, order: int) -> list[np.ndarray]:
        """Homogeneous value (and first partials if order 1) at params (n, 2)."""
        # kernel and its layout: BlockCells.contract (sparse u-contraction, einsum in v)
        return self._cells.contract(p, order)

    def evaluate(self, params: Params) -> np.ndarray:
        """Surface points at parameters ``params`` (shape (..., 2)); returns (..., dim).

        Raises :class:`DomainError` for a parameter outside the closed domain or not
        finite. On an interior knot line the cell to the right (above) is used.
        """
        p, lead = self._params(params)
        out = np.empty((len(p), self.dim))

        def finish(rows, res):  # points part by part: no (n, dim + 1) homogeneous array
            h = res[0]
            _put(out, rows, h[:, :-1] / h[:, -1:])
        self._cells.contract(p, 0, finish)
        return out.reshape(lead + (self.dim,))

    def derivatives(self, params: Params) -> tuple[np.ndarray, np.ndarray]:
        """First partial derivatives ``(dP/ds, dP/dt)``, each of shape (..., dim).

        Rational surfaces use the quotient rule on the homogeneous form. At a C0 knot line
        the one-sided derivative from the right (above) is returned.
        """
        p, lead = self._params(params)
        ds = np.empty((len(p), self.dim))
        dt = np.empty((len(p), self.dim))

        def finish(rows, res):
            h, hs, ht = res
            w = h[:, -1:]
            x = h[:, :-1] / w
            _put(ds, rows, (hs[:, :-1] - x * hs[:, -1:]) / w)
            _put(dt, rows, (ht[:, :-1] - x * ht[:, -1:]) / w)
        self._cells.contract(p, 1, finish)
        shape = lead + (self.dim,)
        return ds.reshape(shape), dt.reshape(shape)

    def normals(self, params: Params) -> np.ndarray:
        """Unit normals ``dP/ds x dP/dt / |...|``, shape (..., 3); only for ``dim == 3``.

        Where the tangent plane is degenerate (zero cross product) the row is NaN.
        """
        if self.dim != 3:
            raise GeometryError(f"normals need 3D control points, this surface has dim={self.dim}")
        ds, dt = self.derivatives(params)
        n = np.cross(ds, dt)
        length = np.linalg.norm(n, axis=-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(length > 0, n / length, np.nan)

    def basis_matrix(self, params: Params, *, rational: bool = True) -> sp.csr_array:
        """Sparse matrix ``R`` (n_params, n_control_points) with ``evaluate = R @ control_points``.

        Entries are the rational basis functions ``w_k B_k / sum_l w_l B_l``; for a
        standard T-spline with unit weights they are the blending functions ``B_k``.
        With ``rational=False`` the entries are the blending functions ``B_k`` themselves
        (then ``R @ homogeneous_control_points`` is the homogeneous surface).
        """
        p, lead = self._params(params)
        if len(lead) > 1:
            raise DomainError(f"basis_matrix takes params of shape (n, 2), got {lead + (2,)}")
        # per cell: the anchors supported there and their (separable) Bernstein
        # coefficients, in dense zero-padded blocks; see CellExtraction.blending
        ext = self._extraction
        cell, vals = ext.blending(p)  # (n, width): B_k for the anchors of each cell
        cols = ext.cell_blocks[0][cell]
        if rational:
            if self.is_rational:
                vals *= self.weights[cols]
            vals *= (1.0 / vals.sum(axis=1))[:, None]
        keep = vals != 0  # drops the padding (exactly 0) and vanishing functions
        if keep.all():
            indptr = np.arange(0, vals.size + 1, vals.shape[1], dtype=np.int64)
            return sp.csr_array((vals.reshape(-1), cols.reshape(-1), indptr),
                                shape=(len(p), len(self)))
        indptr = np.zeros(len(p) + 1, dtype=np.int64)
        np.cumsum(keep.sum(axis=1), out=indptr[1:])
        return sp.csr_array((vals[keep], cols[keep], indptr), shape=(len(p), len(self)))

    # ------------------------------------------------------------------ new objects
    def with_control_points(self, control_points: ArrayLike,
                            weights: ArrayLike | None = None) -> "TSpline":
        """A new surface on the same mesh with other control points (and weights)."""
        return dataclasses.replace(self, control_points=control_points,
                                   weights=self.weights if weights is None else weights)


# the internal interface (module docstring)
trusted_surface = TSpline._trusted
surface_from_ropes = TSpline._from_ropes
rope_of = TSpline._rope


class _FromRopes:
    """The array field ``name`` of a surface made by :meth:`TSpline._from_ropes`, built
    on first read and then stored in the instance (a plain lookup from then on)."""

    def __init__(self, name: str):
        self.name = name

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        ropes = obj.__dict__.get("_ropes")
        if ropes is None:
            raise AttributeError(self.name)
        value = ropes[self.name].array()
        obj.__dict__[self.name] = value
        return value


# after the dataclass is made: its __init__ keeps the default of weights (None)
TSpline.control_points = _FromRopes("control_points")
TSpline.weights = _FromRopes("weights")


class HomogeneousRows:
    """Rows of a large surface's ``homogeneous_control_points`` computed when indexed (an
    int or an int array), without the (n, dim + 1) array: from the ropes of a surface
    made by a local edit, else from the rows of the control points and weights (the same
    products, so the same values). See :meth:`TSpline.homogeneous_rows`."""

    ARRAY_UP_TO = 1 << 16  # below this many points the array is cheaper than row reads

    __slots__ = ("_surface", "_rope", "_rows", "shape")

    def __init__(self, surface: TSpline):
        self._surface = surface
        ropes = surface.__dict__.get("_ropes")
        self._rope = None if ropes is None else ropes["homogeneous_control_points"]
        self._rows: dict[int, np.ndarray] = {}
        self.shape = (len(surface), surface.dim + 1)

    def __getitem__(self, k):
        if isinstance(k, (int, np.integer)):
            row = self._rows.get(int(k))
            if row is None:
                row = self._rows[int(k)] = self._get(int(k))
            return row
        return self._get(k)

    def _get(self, k):
        if self._rope is not None:
            if isinstance(k, int):
                return self._rope.at(k if k >= 0 else k + self.shape[0])
            idx = np.asarray(k, dtype=np.int64)
            rows = self._rope.take(np.where(idx < 0, idx + self.shape[0], idx).reshape(-1))
            return rows.reshape(idx.shape + rows.shape[1:])
        s = self._surface
        cp, w = s.control_points[k], np.asarray(s.weights[k])
        return np.concatenate([cp * w[..., None], w[..., None]], axis=-1)
