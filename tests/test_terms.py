"""The integer coefficients of tsplines.blending.Terms (Combination: ints over a common
denominator) against the Fraction reference (FractionTerms): the same keys, the same
entries in the same order, the same exact values and the same floats, under random
sequences of additions, refinements and pops; and the read-only, hashable residue
combination of tsplines.removal.ResidueTerm."""

from __future__ import annotations

import math
import pickle
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from tsplines.blending import Combination, ExactCombination, Terms
from tsplines.removal import ResidueTerm
from tsplines.values import FrozenMapping

class FractionTerms(Terms):
    """The reference: :class:`Terms` with ``{k: Fraction}`` coefficients, one ``Fraction``
    operation per entry (its refinement is Terms', which only calls ``add``)."""

    __slots__ = ()

    def add(self, key, coef, factor=F(1)) -> None:
        own = self._d.setdefault(key, {})
        for k, v in coef.items():
            x = own.get(k, 0) + factor * v
            if x:
                own[k] = x
            else:
                own.pop(k, None)
        if not own:
            del self._d[key]

    def add_unit(self, key, k: int) -> None:
        self.add(key, {k: F(1)})


KNOTS = tuple(F(x) for x in (0, 0, 0, 0, 1, 2, 2, 3, 5, 8, 8, 8, 8))  # repeated values too
KNOTS_ODD = tuple(F(k, 10 ** 17) + F(k * k, 3) for k in range(13))  # non-dyadic, decimal

_fractions = st.one_of(
    st.fractions(max_denominator=10 ** 6),
    st.builds(lambda n, e: F(n, 2 ** e), st.integers(-2 ** 53, 2 ** 53), st.integers(0, 70)),
    st.builds(lambda n, d: F(n, d), st.integers(-10 ** 20, 10 ** 20),
              st.integers(1, 2 ** 64)),  # denominators past the reduction limit quickly
)
_keys = st.tuples(st.sampled_from([(0, 2, 4, 6, 8), (1, 3, 5, 7, 9), (2, 4, 6, 8, 10)]),
                  st.sampled_from([(0, 1, 2, 3, 4), (3, 5, 6, 8, 9)]))
_coefs = st.dictionaries(st.integers(0, 12), _fractions.filter(bool), max_size=6)
_ops = st.lists(st.one_of(
    st.tuples(st.just("add"), _keys, _coefs, _fractions),
    st.tuples(st.just("move"), _keys, _keys, _fractions),  # pop a term, add it scaled
    st.tuples(st.just("unit"), _keys, st.integers(0, 12)),  # add_unit: 1 x P_k
    st.tuples(st.just("refine"), _keys, st.integers(0, 1), st.integers(0, 12),
              st.booleans()),
), max_size=40)


def _same(a: Terms, b: FractionTerms) -> None:
    assert list(a._d) == list(b._d)  # the same keys in the same order
    for key in b:
        got, want = a.get(key), b.get(key)
        assert isinstance(got, Combination)
        assert got.items() == list(want.items())  # the same entries, in order, exact
        assert got.floats() == [(k, float(x)) for k, x in want.items()]  # the same floats
        assert got.den > 0


def _run(ops, terms):
    for op in ops:
        if op[0] == "add":
            _, key, coef, factor = op
            terms.add(key, coef, factor)
        elif op[0] == "unit":
            _, key, k = op
            if isinstance(terms, Terms):
                terms.add_unit(key, k)
            else:
                terms.add(key, {k: F(1)})
        elif op[0] == "move":
            _, src, dst, factor = op
            if src in terms:
                coef = terms.pop(src)
                terms.add(dst, coef, factor)
                terms.add(src, coef, F(1))  # the same coefficient object added twice
        else:
            _, key, axis, k, odd = op
            q = key[axis]
            if key in terms and q[0] < k < q[4] and k not in q:
                terms.refine(key, axis, k, KNOTS_ODD if odd else KNOTS)


@settings(max_examples=150, derandomize=True, deadline=None)
@given(_ops)
def test_terms_match_fraction_reference(ops):
    a, b = Terms(), FractionTerms()
    _run(ops, a)
    _run(ops, b)
    _same(a, b)


def test_terms_reduce_large_denominators():
    """Many products of large denominators: the reduction keeps the values exact."""
    a, b = Terms(), FractionTerms()
    key = ((0, 2, 4, 6, 8), (0, 1, 2, 3, 4))
    rng = np.random.default_rng(5)
    for _ in range(60):
        coef = {int(k): F(int(rng.integers(1, 10 ** 9)), int(rng.integers(1, 10 ** 9)))
                for k in rng.integers(0, 8, size=3)}
        factor = F(int(rng.integers(-10 ** 12, 10 ** 12)), 3 ** 30)
        for t in (a, b):
            t.add(key, coef, factor)
            t.add(key, t.pop(key), F(7, 2 ** 61))
    _same(a, b)
    # a common denominator, and not the product of the 120 denominators (~10^4 bits)
    lcm = 1
    for _, x in b.get(key).items():
        lcm = lcm * x.denominator // math.gcd(lcm, x.denominator)
    den = a.get(key).den
    assert den % lcm == 0 and den.bit_length() <= lcm.bit_length() + 400


def test_terms_cancel_to_nothing():
    a = Terms()
    key = ((0, 2, 4, 6, 8), (0, 1, 2, 3, 4))
    a.add(key, {1: F(1, 3), 2: F(2, 7)})
    a.add(key, {1: F(1, 3), 2: F(2, 7)}, F(-1))
    assert key not in a and len(a) == 0
    a.add(key, {}, F(3))
    assert key not in a


def test_frozen_mapping_value_semantics():
    m = FrozenMapping({3: F(1, 2), 1: F(-3, 5)})
    assert m == {3: F(1, 2), 1: F(-3, 5)} and {3: F(1, 2), 1: F(-3, 5)} == m
    assert m == FrozenMapping({1: F(-3, 5), 3: F(1, 2)})
    assert hash(m) == hash(FrozenMapping({1: F(-3, 5), 3: F(1, 2)}))
    assert m != {3: F(1, 2)} and m != FrozenMapping({3: F(1, 3), 1: F(-3, 5)})
    assert list(m) == [3, 1] and m[1] == F(-3, 5) and len(m) == 2
    with pytest.raises(TypeError):
        m[3] = F(0)  # type: ignore[index]
    with pytest.raises(AttributeError):
        m._d = {}
    assert pickle.loads(pickle.dumps(m)) == m


def test_residue_term_combination_is_read_only_and_hashable():
    given_dict = {4: F(1), 7: F(-3, 5)}
    t = ResidueTerm((2, 3), ((F(0),) * 5, (F(1),) * 5), given_dict, np.array([1.0, 2.0, 1.0]))
    given_dict[4] = F(9)  # the term keeps its own copy
    assert t.combination == {4: F(1), 7: F(-3, 5)}
    with pytest.raises(TypeError):
        t.combination[4] = F(2)  # type: ignore[index]
    u = ResidueTerm((2, 3), ((F(0),) * 5, (F(1),) * 5), {7: F(-3, 5), 4: F(1)},
                    np.array([1.0, 2.0, 1.0]))
    assert t == u and hash(t) == hash(u) and len({t, u}) == 1
    assert t != ResidueTerm((2, 3), t.knots, {4: F(1)}, t.value)
    back = pickle.loads(pickle.dumps(t))
    assert back == t and isinstance(back.combination, FrozenMapping)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(_coefs, _coefs)
def test_exact_combination_value_semantics(a, b):
    ca, cb = ExactCombination(Combination.of(a)), ExactCombination(Combination.of(b))
    want_a = {k: v for k, v in a.items() if v}
    assert ca == want_a and want_a == ca and ca == FrozenMapping(want_a)
    assert hash(ca) == hash(FrozenMapping(want_a))
    assert list(ca) == list(want_a) and len(ca) == len(want_a)
    assert all(ca[k] == v for k, v in want_a.items())
    assert ca.floats() == [float(v) for v in want_a.values()]
    # an unreduced common denominator compares and hashes like the reduced one
    scaled = ExactCombination(Combination(Combination.of(a).den * 6,
                                          {k: n * 6 for k, n in Combination.of(a).nums.items()}))
    assert scaled == ca and hash(scaled) == hash(ca)
    assert (ca == cb) == ({k: v for k, v in b.items() if v} == want_a)
    assert pickle.loads(pickle.dumps(ca)) == ca
    with pytest.raises(TypeError):
        ca[0] = F(1)  # type: ignore[index]
