"""Exact knot values and knot-vector checks.

Knot values are stored as :class:`fractions.Fraction`. Conversion rules:

* ``int`` (and numpy integers) and ``Fraction`` are taken as they are;
* ``str`` is parsed by ``Fraction`` (``"1/3"``, ``"0.25"``, ``"2"``);
* ``float`` (and numpy floats) is converted *from its shortest repr*, so ``0.1`` becomes
  ``1/10`` and equals the knot ``"1/10"``. This makes knots typed as decimals behave as
  the user wrote them; it also means ``float(knot)`` gives back the same float.

NaN, infinities and booleans are rejected with :class:`~tsplines.errors.KnotError`.
No topological decision ever compares floats: knot values are compared exactly.

Evaluation works in floats, so a knot vector must also be representable there
(:func:`float_knot_defect`): every value, as the nearest float, at most ``2**1022`` in
magnitude (then every difference of two knots or of a parameter and a knot is a finite
float), and distinct
values must stay distinct as floats (else evaluation would merge them into one knot).
"""

from __future__ import annotations

import math
import numbers
from fractions import Fraction
from typing import Iterable

import numpy as np

from .errors import KnotError

DEGREE = 3

# |knot| <= 2**1022 keeps every knot difference (at most 2**1023) a finite float
KNOT_MAX = Fraction(2) ** 1022
_KNOT_MAX_FLOAT = 2.0 ** 1022


def _as_float(value: Fraction) -> float:
    try:
        return float(value)
    except OverflowError:
        return math.inf


def show_knot(value: Fraction) -> str:
    """``str(value)``, or an approximation when that would be long (the digits of a huge
    integer are slow to print and limited to 4300)."""
    if value.numerator.bit_length() + value.denominator.bit_length() <= 256:
        return str(value)
    if abs(value) <= KNOT_MAX and float(value) != 0:
        return f"about {float(value)!r}"
    exponent = math.log10(abs(value.numerator)) - math.log10(value.denominator)
    return f"about {'-' if value < 0 else ''}1e{round(exponent)}"


def float_knot_defect(value: Fraction) -> str | None:
    """Why the exact knot ``value`` cannot be evaluated in floats, or ``None``."""
    if abs(_as_float(value)) <= _KNOT_MAX_FLOAT:  # the float is what evaluation uses
        return None
    return (f"knot value {show_knot(value)} is too large: evaluation works in floats and "
            "needs |knot| <= 2**1022 (about 4.5e307)")


def to_knot(value, *, where: str = "knot") -> Fraction:
    """Convert one knot value to an exact ``Fraction`` (rules in the module docstring)."""
    if isinstance(value, Fraction):
        return value
    if isinstance(value, bool):
        raise KnotError(f"{where}: a boolean is not a knot value")
    if isinstance(value, numbers.Integral):
        return Fraction(int(value))
    if isinstance(value, numbers.Real):
        f = float(value)
        if not math.isfinite(f):
            raise KnotError(f"{where}: knot value {f!r} is not finite")
        return Fraction(repr(f))
    if isinstance(value, str):
        try:
            return Fraction(value.strip())
        except (ValueError, ZeroDivisionError):
            raise KnotError(f"{where}: cannot read knot value {value!r}") from None
    raise KnotError(f"{where}: knot value of type {type(value).__name__} is not supported")


def to_knot_vector(values: Iterable, *, name: str) -> tuple[Fraction, ...]:
    """Convert a sequence of knot values (no checks beyond each value's conversion).

    A string (or bytes) is not accepted as a knot vector: it would otherwise be read as a
    sequence of one-character values (``"00001111"``).
    """
    if isinstance(values, (str, bytes)):
        raise KnotError(f"{name}: a knot vector must be a sequence of values, not a string "
                        f"({values!r})")
    try:
        items = list(values)
    except TypeError:
        raise KnotError(f"{name}: a knot vector must be a sequence of values") from None
    return tuple(to_knot(v, where=f"{name}[{k}]") for k, v in enumerate(items))


def knot_vector_floats(values, *, name: str) -> tuple[tuple[Fraction, ...], np.ndarray | None]:
    """:func:`to_knot_vector` of ``values`` and, when ``values`` is a float or integer
    ndarray, the knots as floats (``float(knot)`` of each, a new read-only array), else
    ``None``.

    A 1D ndarray of finite floats (or of integers) is converted per distinct value,
    each as :func:`to_knot` would (a float from its shortest repr): the same knots.
    Anything else, a non-finite float included, goes through :func:`to_knot_vector`
    (and its messages).
    """
    arr = values if isinstance(values, np.ndarray) else None
    if (arr is None or arr.ndim != 1 or arr.dtype.kind not in "iuf"
            or arr.dtype.itemsize > 8):
        return to_knot_vector(values, name=name), None
    if arr.dtype.kind == "f":
        floats = arr.astype(np.float64)  # float(value) of each entry, as to_knot reads it
        floats += 0.0  # -0.0 becomes 0.0, the float of the knot Fraction(0)
        if not np.isfinite(floats).all():
            return to_knot_vector(values, name=name), None
        convert = _float_knot
    else:
        # to_knot takes int(value); the floats of those Fractions are rounded below
        floats = None
        convert = Fraction
    distinct, inverse = np.unique(arr, return_inverse=True)
    table = [convert(x) for x in distinct.tolist()]
    knots = tuple(table[k] for k in inverse.tolist())
    if floats is None:
        floats = np.array([_as_float(x) for x in table])[inverse]
    floats.flags.writeable = False
    return knots, floats


def _float_knot(x: float) -> Fraction:
    """``Fraction(repr(x))`` of a finite float (:func:`to_knot`), from the digits of the
    repr without Fraction's string parser (about twice as fast)."""
    text = repr(x)
    mantissa, _, exponent = text.partition("e")
    whole, _, frac = mantissa.partition(".")
    digits = int(whole + frac)
    shift = (int(exponent) if exponent else 0) - len(frac)
    return Fraction(digits * 10 ** shift) if shift >= 0 else Fraction(digits, 10 ** -shift)


def knot_vector_defects(knots: tuple[Fraction, ...], *, name: str,
                        floats: np.ndarray | None = None) -> list[str]:
    """Return a message for every defect of a clamped cubic knot vector.

    A knot vector ``K[0..M]`` is valid when it is non-decreasing, has at least 8 entries,
    is clamped (``K[0..3]`` equal, ``K[M-3..M]`` equal, boundary multiplicity exactly 4)
    and no interior value is repeated more than 3 times (multiplicity 4 inside would
    make the surface discontinuous). An interior run longer than 3 is reported once.
    """
    return [msg for msg, _ in knot_vector_defect_list(knots, name=name, floats=floats)]


def knot_vector_defect_list(knots: tuple[Fraction, ...], *, name: str,
                            floats: np.ndarray | None = None) -> list[tuple[str, int | None]]:
    """Like :func:`knot_vector_defects`, with the index each defect concerns.

    Returns ``(message, index)`` pairs; ``index`` is the first offending position in the
    knot vector, or ``None`` for a knot vector that is too short. The checks run in order
    and a failing stage stops the later ones (they would only repeat its findings).
    ``floats``, if given, must be ``float(knot)`` of every knot (it saves computing them).
    """
    if len(knots) < 2 * (DEGREE + 1):
        return [(f"{name} has {len(knots)} values; a clamped cubic knot vector needs at "
                 "least 8", None)]
    if _surely_valid(knots, floats):
        return []
    for stage in (_decreasing, _too_large, _merged_as_floats):
        out = stage(knots, name)
        if out:
            return out
    return _clamping(knots, name) + _interior_runs(knots, name)


_Defects = list[tuple[str, int | None]]


def knot_floats(knots) -> np.ndarray:
    """``float(knot)`` of every knot (``inf`` beyond the float range), a read-only array."""
    out = np.array([_as_float(v) for v in knots], dtype=np.float64)
    out.flags.writeable = False
    return out


def _surely_valid(knots, floats) -> bool:
    """A quick accept of :func:`knot_vector_defect_list` (8 or more knots): True only
    when every stage below finds nothing; False sends the vector through them.

    Rounding to floats is monotone, so ``floats[k] < floats[k + 1]`` implies ``knots[k]
    < knots[k + 1]``; only neighbours with equal floats are compared exactly, and once
    those are equal exactly, equality of any two knots is equality of their floats."""
    f = knot_floats(knots) if floats is None else floats
    n = len(f)
    if not (np.abs(f) <= _KNOT_MAX_FLOAT).all():  # first: no inf - inf below
        return False
    d = f[1:] - f[:-1]
    if not (d >= 0).all():
        return False
    if any(knots[k] != knots[k + 1] for k in np.flatnonzero(d == 0).tolist()):
        return False  # decreasing, or distinct knots merged as floats
    if not (f[0] == f[3] and f[4] != f[3] and f[n - 4] == f[n - 1] and f[n - 5] != f[n - 4]):
        return False  # clamping
    # an interior run of 4: knots[k - 3] == knots[k] for some k in 7 .. n - 5
    return not (f[7:n - 4] == f[4:n - 7]).any()


def _decreasing(knots, name: str) -> _Defects:
    return [(f"{name} decreases at index {k + 1}: {show_knot(knots[k])} > "
             f"{show_knot(knots[k + 1])}", k + 1)
            for k in range(len(knots) - 1) if knots[k + 1] < knots[k]]


def _too_large(knots, name: str) -> _Defects:
    return [(f"{name}[{k}]: {float_knot_defect(v)}", k) for k, v in enumerate(knots)
            if not abs(_as_float(v)) <= _KNOT_MAX_FLOAT]


def _merged_as_floats(knots, name: str) -> _Defects:
    floats = [_as_float(v) for v in knots]
    return [(f"{name}[{k}] = {show_knot(knots[k])} and {name}[{k + 1}] = "
             f"{show_knot(knots[k + 1])} are distinct but equal as floats ({floats[k]!r}): "
             "evaluation would merge them into one knot", k + 1)
            for k in range(len(knots) - 1)
            if floats[k + 1] == floats[k] and knots[k + 1] != knots[k]]


def _clamping(knots, name: str) -> _Defects:
    out: _Defects = []
    m = len(knots) - 1
    if not knots[0] == knots[1] == knots[2] == knots[3]:
        first = next(k for k in range(1, 4) if knots[k] != knots[0])
        out.append((f"{name} is not clamped at the start: {name}[0..3] = "
                    f"{[str(x) for x in knots[:4]]} must be equal", first))
    elif knots[4] == knots[3]:
        out.append((f"{name} has start multiplicity above 4 ({name}[4] = {name}[3])", 4))
    if not knots[m - 3] == knots[m - 2] == knots[m - 1] == knots[m]:
        first = next(k for k in range(m - 3, m) if knots[k] != knots[m])
        out.append((f"{name} is not clamped at the end: {name}[{m - 3}..{m}] = "
                    f"{[str(x) for x in knots[m - 3:]]} must be equal", first))
    elif knots[m - 4] == knots[m - 3]:
        out.append((f"{name} has end multiplicity above 4 ({name}[{m - 4}] = {name}[{m - 3}])",
                    m - 4))
    return out


def _interior_runs(knots, name: str) -> _Defects:
    out: _Defects = []
    run = 1
    for k in range(5, len(knots) - 4):
        run = run + 1 if knots[k] == knots[k - 1] else 1
        if run == DEGREE + 1:
            out.append((f"{name} repeats the interior value {knots[k]} more than 3 times "
                        f"(at index {k})", k))
    return out


# Knots that went through a float (a .3dm file, a .tsm knot interval) come back as the
# nearest double: 1/3 as 3333333333333333/10^16. A double within SNAP_RTOL * scale of a
# rational with denominator <= SNAP_MAX_DENOMINATOR is taken as that rational; a double
# carries about 1.1e-16 relative error, so the tolerance leaves room for a few roundings
# while a random double lands that close to such a rational with probability ~1e-5.
SNAP_MAX_DENOMINATOR = 10_000
SNAP_RTOL = 1e-13


def snap_knot(value, *, scale, where: str = "knot") -> Fraction:
    """An exact knot for a float that may be a rounded small-denominator rational.

    Parameters
    ----------
    value : float
        The value as read (finite).
    scale : float
        The length the tolerance is relative to (a knot vector's span, a knot interval);
        positive. A value is snapped to ``p/q`` (``q <= SNAP_MAX_DENOMINATOR``) when
        ``|value - p/q| <= SNAP_RTOL * scale``; otherwise it is converted from its
        shortest repr like :func:`to_knot`. Documented in ``docs/exports.md``.
    """
    exact = to_knot(value, where=where)
    if exact.denominator <= SNAP_MAX_DENOMINATOR:
        return exact
    near = exact.limit_denominator(SNAP_MAX_DENOMINATOR)
    if abs(float(near - exact)) <= SNAP_RTOL * float(scale):
        return near
    return exact


def snap_knot_vector(values, *, name: str) -> tuple[Fraction, ...]:
    """:func:`snap_knot` on every value, relative to the vector's span (1 if it is 0)."""
    vals = [float(v) for v in values]
    span = (max(vals) - min(vals)) if vals else 0.0
    scale = span if span > 0 else 1.0
    return tuple(snap_knot(v, scale=scale, where=f"{name}[{k}]") for k, v in enumerate(vals))
