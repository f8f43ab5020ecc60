"""Exact algebra of blending-function terms, shared by refinement and removal.

A *term* is ``coefficient x N[S[si]](s) N[T[ti]](t)`` where ``si`` and ``ti`` are index
quintuples (strictly increasing index lines, centre at position 2) and the coefficient is
an exact linear combination of the original control points (a :class:`Combination`:
integer numerators over a common denominator, ``{k: Fraction}`` in value). Terms with
identical quintuples are the same function; their coefficients add.

Quintuples are ordered by index; coefficients are computed from the exact knot values
(docs/theory.md section 9, pitfall 4), with 0/0 = 0.

The kernels (:func:`refine_1d`, :func:`reverse_1d`) run on integer-scaled knots: every
coefficient is a ratio of knot differences (or of products of two), so scaling all knots
of a line by the common denominator of their values leaves it unchanged; the numerator
and denominator are then Python ints and one ``Fraction`` is made per coefficient, not
one per arithmetic step. The results are the same Fractions as the direct formulas
(:func:`refine_1d_fraction`, :func:`reverse_1d_fraction`, kept as the reference).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Iterator, Mapping, Sequence

Quint = tuple[int, int, int, int, int]
Key = tuple[Quint, Quint]
Coef = dict[int, Fraction]

_ZERO = Fraction(0)
_ONE = Fraction(1)


def ratio(num: Fraction, den: Fraction) -> Fraction:
    """``num / den`` with the Cox-de Boor convention ``x / 0 = 0``."""
    return _ZERO if den == 0 else num / den


class _Scaled:
    """A knot sequence scaled to integers (``ints[i] = knots[i] * den``), with a memo of
    the kernels' results on it (the knots of a mesh are shared by all its edits)."""

    __slots__ = ("knots", "ints", "memo")

    def __init__(self, knots: Sequence):
        if not all(type(x) is Fraction for x in knots):
            raise TypeError("only Fraction knots are scaled")
        den = math.lcm(*(v.denominator for v in knots)) if knots else 1
        self.knots = knots
        self.ints = tuple(v.numerator * (den // v.denominator) for v in knots)
        self.memo: dict = {}


_SCALED: dict[int, _Scaled] = {}
_SCALED_MAX = 64  # knot tuples remembered (a few meshes' s and t knots)
_MEMO_MAX = 1 << 16  # results remembered per knot tuple (then the memo starts afresh)


def _scaled(knots: Sequence) -> _Scaled | None:
    """The integer-scaled form of a knot tuple, remembered (a tuple is immutable, so the
    object held here keeps its value and its id); ``None`` for other sequences (one-off
    calls: the direct formulas are as cheap) and for values that are not all Fractions
    (the direct formulas then keep their arithmetic, e.g. floats)."""
    if type(knots) is not tuple:
        return None
    got = _SCALED.get(id(knots))
    if got is not None and got.knots is knots:
        return got
    try:
        got = _Scaled(knots)
    except TypeError:  # not all Fractions: no fast path
        return None
    if len(_SCALED) >= _SCALED_MAX:
        _SCALED.clear()
    _SCALED[id(knots)] = got
    return got


def _q(num: int, den: int) -> Fraction:
    """``num / den`` of ints with ``x / 0 = 0``."""
    return _ZERO if den == 0 or num == 0 else Fraction(num, den)


def refine_1d(knots: Sequence[Fraction], q: Quint, k: int) -> list[tuple[Fraction, Quint]]:
    """Insert index line ``k`` (``q[0] < k < q[4]``, not in ``q``) into ``N[knots[q]]``.

    Returns ``[(c, first), (d, second)]`` (zero coefficients dropped) with
    ``N[q] = c N[first] + d N[second]`` exactly (docs/theory.md section 4); computed on
    integer-scaled knots (module docstring), equal to :func:`refine_1d_fraction`.
    """
    s0, s1, _, s3, s4 = q
    if not (s0 < k < s4) or k in q:
        raise ValueError(f"refine_1d: index {k} is not strictly inside {q} or already in it")
    sc = _scaled(knots)
    if sc is None:
        return refine_1d_fraction(knots, q, k)
    memo_key = (q, k)
    got = sc.memo.get(memo_key)
    if got is not None:
        return list(got)
    K = sc.ints
    c = _q(K[k] - K[s0], K[s3] - K[s0]) if k < s3 else _ONE
    d = _q(K[s4] - K[k], K[s4] - K[s1]) if k > s1 else _ONE
    out = _refined_pair(q, k, c, d)
    if len(sc.memo) >= _MEMO_MAX:
        sc.memo.clear()
    sc.memo[memo_key] = tuple(out)
    return out


def refine_1d_fraction(knots: Sequence[Fraction], q: Quint, k: int) -> list[tuple[Fraction, Quint]]:
    """:func:`refine_1d` by direct ``Fraction`` arithmetic (the reference for tests).

    Insert index line ``k`` (``q[0] < k < q[4]``, not in ``q``) into ``N[knots[q]]``.

    Returns ``[(c, first), (d, second)]`` (zero coefficients dropped) with
    ``N[q] = c N[first] + d N[second]`` exactly (docs/theory.md section 4).
    """
    s0, s1, _, s3, s4 = q
    if not (s0 < k < s4) or k in q:
        raise ValueError(f"refine_1d: index {k} is not strictly inside {q} or already in it")
    c = ratio(knots[k] - knots[s0], knots[s3] - knots[s0]) if k < s3 else _ONE
    d = ratio(knots[s4] - knots[k], knots[s4] - knots[s1]) if k > s1 else _ONE
    return _refined_pair(q, k, c, d)


def _refined_pair(q: Quint, k: int, c: Fraction, d: Fraction) -> list[tuple[Fraction, Quint]]:
    """``[(c, first), (d, second)]`` of the refinement of ``q`` at ``k``: the first and
    the last five of the six indices, zero coefficients dropped."""
    m = sorted(q + (k,))
    out = []
    if c != 0:
        out.append((c, tuple(m[:5])))
    if d != 0:
        out.append((d, tuple(m[1:])))
    return out


class NoIdentity(ValueError):
    """:func:`reverse_1d` has no identity for these knots (four equal knots with the new
    one): a genuine outcome a caller may turn into a verdict, unlike a misuse of the
    arguments (a plain ``ValueError``)."""


def reverse_1d(knots: Sequence[Fraction], q: Quint, drop: int,
               a: int) -> list[tuple[Fraction, Quint]]:
    """Reverse transformation (paper eqs. 5-8, docs/theory.md section 5) on integer-scaled
    knots (module docstring); the same contract, results and errors as
    :func:`reverse_1d_fraction`.
    """
    sc = _scaled(knots)
    if sc is None:
        return reverse_1d_fraction(knots, q, drop, a)
    memo_key = (q, drop, a)
    got = sc.memo.get(memo_key)
    if got is not None:
        return list(got)
    if drop not in (0, 1, 3, 4) or (drop < 2 and not a < q[0]) or (drop > 2 and not a > q[4]):
        return reverse_1d_fraction(knots, q, drop, a)  # raises the contract's ValueError
    K = sc.ints
    i0, i1, i2, i3, i4 = q
    s0, s1, s3, s4, av = K[i0], K[i1], K[i3], K[i4], K[a]
    dens = {0: (s3 - av,), 1: (s4 - s1, s3 - av), 3: (s3 - s0, s1 - av), 4: (s1 - av,)}[drop]
    if any(d == 0 for d in dens):
        return reverse_1d_fraction(knots, q, drop, a)  # raises NoIdentity with the values
    if drop == 0:
        pairs = [(_ONE, (a, i1, i2, i3, i4)), (_q(av - s0, s3 - av), (a, i0, i1, i2, i3))]
    elif drop == 1:
        pairs = [(_q(s4 - s0, s4 - s1), (a, i0, i2, i3, i4)),
                 (_q((av - s1) * (s4 - s0), (s3 - av) * (s4 - s1)), (a, i0, i1, i2, i3))]
    elif drop == 4:
        pairs = [(_ONE, (i0, i1, i2, i3, a)), (_q(av - s4, s1 - av), (i1, i2, i3, i4, a))]
    else:
        pairs = [(_q(s4 - s0, s3 - s0), (i0, i1, i2, i4, a)),
                 (_q((av - s3) * (s4 - s0), (s1 - av) * (s3 - s0)), (i1, i2, i3, i4, a))]
    out = [(c, k) for c, k in pairs if c != 0]
    if len(sc.memo) >= _MEMO_MAX:
        sc.memo.clear()
    sc.memo[memo_key] = tuple(out)
    return out


def reverse_1d_fraction(knots: Sequence[Fraction], q: Quint, drop: int,
                        a: int) -> list[tuple[Fraction, Quint]]:
    """Reverse transformation (paper eqs. 5-8, docs/theory.md section 5).

    Replace the non-centre knot at position ``drop`` (0, 1, 3 or 4) of ``q`` by index line
    ``a`` outside the support (``a < q[0]`` for drop 0 or 1, ``a > q[4]`` for 3 or 4).
    Returns ``[(c, first), (d, second)]``: the first quintuple lacks the dropped knot,
    the second is centred one knot closer to it; zero coefficients dropped.

    Raises :class:`NoIdentity` when the identity does not exist: the dropped knot is one of
    four equal knots of the support (with the new one), where ``N[q]`` jumps and no
    functions without that knot can sum to it. A valid T-mesh never asks for this (an
    interior knot has multiplicity at most 3, the clamped ends are frame lines). Raises
    ``ValueError`` for arguments outside the contract (a wrong side or position).
    """
    s0, s1, s2, s3, s4 = (knots[x] for x in q)
    av = knots[a]
    i0, i1, i2, i3, i4 = q
    if drop in (0, 1):
        if not a < i0:
            raise ValueError("reverse_1d: the new knot must lie left of the support")
        second = (a, i0, i1, i2, i3)
        if drop == 0:
            pairs = [(_ONE, (a, i1, i2, i3, i4)), (ratio(av - s0, s3 - av), second)]
        else:
            pairs = [(ratio(s4 - s0, s4 - s1), (a, i0, i2, i3, i4)),
                     (ratio((av - s1) * (s4 - s0), (s3 - av) * (s4 - s1)), second)]
    elif drop in (3, 4):
        if not a > i4:
            raise ValueError("reverse_1d: the new knot must lie right of the support")
        second = (i1, i2, i3, i4, a)
        if drop == 4:
            pairs = [(_ONE, (i0, i1, i2, i3, a)), (ratio(av - s4, s1 - av), second)]
        else:
            pairs = [(ratio(s4 - s0, s3 - s0), (i0, i1, i2, i4, a)),
                     (ratio((av - s3) * (s4 - s0), (s1 - av) * (s3 - s0)), second)]
    else:
        raise ValueError("reverse_1d: only a non-centre knot (position 0, 1, 3, 4) can be dropped")
    dens = {0: (s3 - av,), 1: (s4 - s1, s3 - av), 3: (s3 - s0, s1 - av), 4: (s1 - av,)}[drop]
    if any(d == 0 for d in dens):
        raise NoIdentity(f"reverse_1d: dropping knot {drop} of {(s0, s1, s2, s3, s4)} "
                         f"(new knot {av}) leaves no identity: four equal knots")
    return [(c, k) for c, k in pairs if c != 0]


class Combination:
    """An exact combination ``sum_k (nums[k] / den) P_k``: Python ints over one common
    denominator (``den > 0``; not necessarily in lowest terms). The coefficients of
    :class:`Terms` (ours; docs/theory.md section 9): adding two combinations scales both
    to the least common multiple of their denominators once, then adds ints, instead of
    one ``Fraction`` operation (a gcd each) per entry. The entries keep their insertion
    order, as the ``{k: Fraction}`` dicts did, so float sums over them are the same."""

    __slots__ = ("den", "nums", "_limit")

    def __init__(self, den: int = 1, nums: dict[int, int] | None = None):
        self.den = den
        self.nums: dict[int, int] = {} if nums is None else nums
        self._limit = _REDUCE_BITS

    @classmethod
    def of(cls, coef: "Mapping[int, Fraction] | Combination") -> "Combination":
        """A new combination equal to ``coef`` (a ``{k: Fraction}`` mapping or one)."""
        if isinstance(coef, Combination):
            return cls(coef.den, dict(coef.nums))
        values = [v if type(v) is Fraction else Fraction(v) for v in coef.values()]
        den = math.lcm(*(v.denominator for v in values)) if values else 1
        nums = {}
        for k, v in zip(coef, values):
            if v:
                nums[k] = v.numerator * (den // v.denominator)
        return cls(den, nums)

    def __len__(self) -> int:
        return len(self.nums)

    def __iter__(self) -> Iterator[int]:
        return iter(self.nums)

    def items(self) -> list[tuple[int, Fraction]]:
        """``[(k, Fraction)]`` in order (exact; for results and tests, not hot loops)."""
        d = self.den
        return [(k, Fraction(n, d)) for k, n in self.nums.items()]

    def fractions(self) -> dict[int, Fraction]:
        return dict(self.items())

    def floats(self) -> list[tuple[int, float]]:
        """``[(k, float)]`` in order, each the correctly rounded value (int true division
        rounds correctly, as ``float(Fraction)`` does: the same floats)."""
        d = self.den
        return [(k, n / d) for k, n in self.nums.items()]

    def _reduce(self) -> None:
        """Lowest common terms once the denominator has grown past the limit (it grows
        by products of knot differences; the gcd is then taken once, not per entry)."""
        g = math.gcd(self.den, *self.nums.values())
        if g > 1:
            self.den //= g
            for k in self.nums:
                self.nums[k] //= g
        self._limit = self.den.bit_length() + _REDUCE_BITS


_REDUCE_BITS = 96  # a combination's denominator is reduced when it passes this many bits


class ExactCombination(Mapping):
    """A read-only snapshot of a :class:`Combination` as a mapping ``{k: Fraction}``
    (the residue terms' ``combination``): the Fractions are made only when read;
    ``==`` and ``hash`` by value, equal to any mapping with the same items."""

    __slots__ = ("_den", "_nums", "_hash")

    def __init__(self, comb: Combination):
        self._den = comb.den
        self._nums = dict(comb.nums)
        self._hash: int | None = None

    def __getitem__(self, k: int) -> Fraction:
        return Fraction(self._nums[k], self._den)

    def __iter__(self) -> Iterator[int]:
        return iter(self._nums)

    def __len__(self) -> int:
        return len(self._nums)

    def __contains__(self, k: object) -> bool:
        return k in self._nums

    def floats(self) -> list[float]:
        """The coefficients as floats, in order (correctly rounded: the same floats as
        ``float(Fraction)``)."""
        d = self._den
        return [n / d for n in self._nums.values()]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ExactCombination):
            return (self._nums.keys() == other._nums.keys() and
                    all(n * other._den == other._nums[k] * self._den
                        for k, n in self._nums.items()))
        if isinstance(other, Mapping):
            return dict(self.items()) == dict(other.items())
        return NotImplemented

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(frozenset(self.items()))
        return self._hash

    def __repr__(self) -> str:
        return f"{type(self).__name__}({dict(self.items())!r})"

    def __reduce__(self) -> tuple:
        return (_exact_combination, (self._den, self._nums))


def _exact_combination(den: int, nums: dict) -> ExactCombination:
    return ExactCombination(Combination(den, nums))


class Terms:
    """A sum of terms: ``{(si, ti): Combination}`` with addition on insert (exact
    integer arithmetic: :class:`Combination`; tests/test_terms.py holds a ``Fraction``
    reference)."""

    __slots__ = ("_d",)

    def __init__(self):
        self._d: dict[Key, Combination] = {}

    def __contains__(self, key: Key) -> bool:
        return key in self._d

    def __len__(self) -> int:
        return len(self._d)

    def __iter__(self) -> Iterator[Key]:
        return iter(list(self._d))

    def get(self, key: Key) -> Combination | None:
        return self._d.get(key)

    def items(self):
        return list(self._d.items())

    def add(self, key: Key, coef: "Coef | Combination", factor: Fraction = _ONE) -> None:
        """Add ``factor * coef`` to the term ``key`` (dropping exact zeros); ``coef`` is a
        :class:`Combination` or a ``{k: Fraction}`` mapping, and is not changed."""
        if not isinstance(coef, Combination):
            coef = Combination.of(coef)
        p, q = factor.numerator, factor.denominator
        if not p:
            return
        e = coef.den * q  # the incoming entries are n * p / e
        own = self._d.get(key)
        if own is None:
            if not coef.nums:
                return
            own = Combination(e, {k: n * p for k, n in coef.nums.items()}
                              if p != 1 else dict(coef.nums))
            if e.bit_length() > own._limit:
                own._reduce()
            self._d[key] = own
            return
        d = own.den
        nums = own.nums
        if d == e:
            mult = p
        else:
            g = math.gcd(d, e)
            scale, mult = e // g, p * (d // g)
            if scale != 1:
                for k in nums:
                    nums[k] *= scale
            own.den = d * scale
        for k, n in coef.nums.items():
            x = nums.get(k, 0) + n * mult
            if x:
                nums[k] = x
            else:
                nums.pop(k, None)
        if not nums:
            del self._d[key]
        elif own.den.bit_length() > own._limit:
            own._reduce()

    def add_unit(self, key: Key, k: int) -> None:
        """``add(key, {k: 1})`` without building the coefficient."""
        own = self._d.get(key)
        if own is None:
            self._d[key] = Combination(1, {k: 1})
            return
        nums = own.nums
        x = nums.get(k, 0) + own.den
        if x:
            nums[k] = x
        else:
            nums.pop(k, None)
            if not nums:
                del self._d[key]

    def pop(self, key: Key) -> Combination:
        return self._d.pop(key)

    def refine(self, key: Key, axis: int, k: int, knots: Sequence[Fraction]) -> list[Key]:
        """Replace term ``key`` by its refinement at index ``k`` along ``axis`` (0 = s)."""
        coef = self._d.pop(key)
        si, ti = key
        out = []
        for c, q in refine_1d(knots, si if axis == 0 else ti, k):
            new = (q, ti) if axis == 0 else (si, q)
            self.add(new, coef, c)
            out.append(new)
        return out

