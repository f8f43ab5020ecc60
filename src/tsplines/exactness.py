"""When is a float residue zero? The one exactness rule of ``tol=None`` (docs/theory.md,
"Exact decisions anywhere").

Every exact decision of the library (a removal's residue, a local projection's fit) ends
in a float quantity that is zero in exact arithmetic exactly when the surface is kept. The
rule judges it about a local centre ``c`` (the centroid of the points involved), one
Cartesian coordinate at a time and the weight apart, so that the verdict is the same when
the model is translated or its units change:

- *round-off at the geometry's scale*: ``ROUNDOFF * sum_i |rho_i| w_i |x_i - c|`` (the
  Euclidean distance, for every coordinate: a refined model's own rounding mixes its
  coordinates' magnitudes), capped at ``EXACT`` times the local spread ``w_max max_i
  |x_i - c|``, so that an exact decision never moves the surface by more than 1e-12 of
  the local spread;
- *the float resolution of the stored coordinates*: ``RESOLUTION * sum_i |rho_i| w_i
  ulp(x_i)`` -- a model far from the origin is only known to the float spacing at its
  offset, and its exact decisions are exact to that resolution;
- *undecidable*: a residue above ``EXACT`` of the *typical* spread (the median distance
  of the points from their median) that is accepted only because the allowance is above
  ``UNDECIDABLE`` of that typical spread is refused -- the coordinates cannot tell a
  zero residue from a genuine one (a model far from the origin for its size, or one far
  point whose float spacing is coarse for the geometry around it), never taken silently.

The weight residue ``sum_i rho_i w_i`` is dimensionless and judged against ``ROUNDOFF *
sum_i |rho_i| w_i`` (plus the weights' resolution).

The inputs' own rounding (e.g. after hundreds of float insertions: measured up to 242 eps
of the absolute scale on 10^5 anchors, against >= 3.7e9 eps for a genuine residue) sits in
the first two terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ROUNDOFF = 1024 * np.finfo(float).eps
EXACT = 1e-12
RESOLUTION = 16.0
UNDECIDABLE = 1e-4


@dataclass(frozen=True)
class Judgement:
    """The verdict on one residue ``sum_i rho_i P_i`` (homogeneous ``P_i``)."""

    zero: bool
    undecidable: bool
    centred: np.ndarray  # the Cartesian residue about ``centre``, sum rho_i w_i (x_i - c)
    weight: float  # the weight residue sum rho_i w_i
    centre: np.ndarray

    @property
    def size(self) -> float:
        """A translation-invariant size of the residue (Cartesian and weight parts)."""
        return float(np.hypot(np.linalg.norm(self.centred), self.weight))


def judge(keys: np.ndarray, rho: np.ndarray, h: np.ndarray) -> Judgement:
    """Judge ``sum_i rho[i] h[keys[i]]`` (``h`` homogeneous rows ``(w x, w)``)."""
    zero, undecidable, centred, weight, centre = judge_many(keys[None, :], rho, h)
    return Judgement(bool(zero[0]), bool(undecidable[0]), centred[0], float(weight[0]),
                     centre[0])


def judge_many(keys: np.ndarray, rho: np.ndarray, h: np.ndarray):
    """:func:`judge` for residues that share their coefficients ``rho`` (shape (m,)) over
    other points, ``keys`` of shape (n, m) (e.g. the rows of a knot line): arrays
    ``zero``, ``undecidable`` (n,), ``centred`` (n, dim), ``weight`` (n,), ``centre``
    (n, dim)."""
    rows = h[keys]  # (n, m, dim + 1)
    w = rows[..., -1]
    x = rows[..., :-1] / w[..., None]
    centre = x.mean(axis=1)
    d = x - centre[:, None, :]
    g = w[..., None] * d
    arw = (np.abs(rho) * w)[:, None, :]  # (n, 1, m)
    centred = np.matmul(rho, g)
    weight = w @ rho
    w_max = w.max(axis=1)
    spread = np.sqrt((d * d).sum(axis=2)).max(axis=1) * w_max
    # the round-off of a coordinate follows the size of the whole local geometry (the
    # inputs' own history mixes the coordinates' magnitudes), not that coordinate's spread
    dist = np.sqrt((g * g).sum(axis=2))  # (n, m): w_i |x_i - c|
    noise = np.minimum(ROUNDOFF * np.matmul(arw, dist[..., None])[:, 0],
                       EXACT * spread[:, None])
    allowance = noise + RESOLUTION * np.matmul(arw, np.spacing(np.abs(x)))[:, 0]
    w_noise = ROUNDOFF * arw.sum(axis=2)[:, 0] + RESOLUTION * (np.spacing(w) @ np.abs(rho))
    size = np.abs(centred)
    zero = np.all(size <= allowance, axis=1) & (np.abs(weight) <= w_noise)
    undecidable = np.zeros_like(zero)
    if zero.any():  # only an accepted residue can be undecidable
        typical = _typical_spread(x, w)
        undecidable = zero & np.any(size > EXACT * typical[:, None], axis=1) & np.any(
            allowance > UNDECIDABLE * typical[:, None], axis=1)
    return zero & ~undecidable, undecidable, centred, weight, centre


def _typical_spread(x: np.ndarray, w: np.ndarray):
    """The median distance of the points from their median, times the largest weight: the
    scale of the geometry most of them describe (one far point, whose float spacing is
    coarse, does not set it). Over the last two axes of ``x`` (points, coordinates)."""
    m = x.shape[-2]
    if x.ndim == 3 and x.shape[0] == 1 and m <= 16:  # one residue of a few points: in Python
        pts = x[0].tolist()
        med = [_median(sorted(col)) for col in zip(*pts)]
        dist = [math.dist(p, med) for p in pts]
        typical = _median(sorted(dist)) or max(dist, default=0.0)
        return np.array([typical * float(w.max(initial=0.0))])
    med = _middle(np.sort(x, axis=-2), m, axis=-2)
    dist = np.sqrt(((x - med[..., None, :]) ** 2).sum(axis=-1))
    typical = _middle(np.sort(dist, axis=-1), m, axis=-1)
    typical = np.where(typical > 0, typical, dist.max(axis=-1, initial=0.0))
    return typical * w.max(axis=-1, initial=0.0)


def _median(ordered: list) -> float:
    m = len(ordered)
    return ordered[(m - 1) // 2] if m % 2 else 0.5 * (ordered[m // 2 - 1] + ordered[m // 2])


def _middle(ordered: np.ndarray, m: int, *, axis: int) -> np.ndarray:
    """The median of ``m`` values sorted along ``axis`` (np.median costs more on the
    handful of points of a residue)."""
    lo = np.take(ordered, (m - 1) // 2, axis=axis)
    return lo if m % 2 else 0.5 * (lo + np.take(ordered, m // 2, axis=axis))


def fit_allowance(h: np.ndarray, centre: np.ndarray, *, rel: float) -> np.ndarray:
    """The largest residual per column that :func:`fit_is_exact` accepts: ``rel`` times the
    local spread (the weight column: ``rel`` times the largest weight) plus the
    coordinates' resolution."""
    w = h[:, -1]
    x = h[:, :-1] / w[:, None]
    d = x - centre
    w_max = float(w.max(initial=0.0))
    spread = float(np.sqrt((d * d).sum(axis=1)).max(initial=0.0)) * w_max
    base = np.append(np.full(x.shape[1], rel * spread), rel * w_max)
    resolution = RESOLUTION * np.append((w[:, None] * np.spacing(np.abs(x))).max(axis=0),
                                        float(np.spacing(w).max()))
    return base + resolution


def fit_is_exact(residual: np.ndarray, h: np.ndarray, centre: np.ndarray, *,
                 rel: float) -> bool:
    """Whether the residual of a fit to values ``sum_k B_k h_k`` is zero, the values having
    been computed about ``centre`` (columns ``w (x - c)`` and ``w``): per column below
    ``rel`` times the local spread (the weight column: ``rel`` times the largest weight),
    plus the coordinates' resolution; undecidable (``False``) when it needs the resolution
    term while that term exceeds :data:`UNDECIDABLE` of the spread."""
    w = h[:, -1]
    x = h[:, :-1] / w[:, None]
    err = np.abs(residual).max(axis=0, initial=0.0)
    allowance = fit_allowance(h, centre, rel=rel)
    if not np.all(err <= allowance):
        return False
    typical = float(_typical_spread(x, w))
    return not (np.any(err[:-1] > rel * typical) and
                np.any(allowance[:-1] > UNDECIDABLE * typical))
