"""The integer-scaled knot-ratio kernels (tsplines.blending.refine_1d, reverse_1d) against
the direct Fraction formulas (refine_1d_fraction, reverse_1d_fraction): the same
Fractions, the same errors, on random knot vectors (small, huge and tiny dyadic, repeated,
arbitrary doubles, non-dyadic Fractions) and on the knots of bundled files."""

from __future__ import annotations

import itertools
from fractions import Fraction as F
from importlib.resources import files

import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from tsplines.blending import (NoIdentity, refine_1d, refine_1d_fraction, reverse_1d,
                               reverse_1d_fraction)

N = 9  # knots per vector: a support (5) and room for new knots on both sides


def _dyadic(lo_exp, hi_exp):
    return st.builds(lambda m, e: F(m) * F(2) ** e, st.integers(-2 ** 53, 2 ** 53),
                     st.integers(lo_exp, hi_exp))


_values = st.one_of(
    st.integers(0, 16).map(lambda k: F(k, 4)),                          # small dyadics
    _dyadic(900, 970),                                                   # huge dyadics
    _dyadic(-1074, -1000),                                               # tiny dyadics
    st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False).map(F),  # any double
    st.fractions(max_denominator=10 ** 6),                               # non-dyadic
    st.integers(0, 10 ** 17).map(lambda k: F(k, 10 ** 17)),              # decimal, as in files
)


@st.composite
def knot_vectors(draw):
    """Sorted tuples of N knots; often with repeated values (a few drawn, then reused)."""
    pool = draw(st.lists(_values, min_size=1, max_size=N))
    vals = draw(st.lists(st.sampled_from(pool), min_size=N, max_size=N))
    return tuple(sorted(vals))


def _outcome(f, *args):
    try:
        return "ok", f(*args)
    except (NoIdentity, ValueError) as exc:
        return type(exc), str(exc)


def _all_reverse_args():
    for q in itertools.combinations(range(N), 5):
        for drop in (0, 1, 2, 3, 4):
            for a in range(N):
                yield q, drop, a


def _all_refine_args():
    for q in itertools.combinations(range(N), 5):
        for k in range(N):
            yield q, k


@settings(max_examples=60, derandomize=True, deadline=None)
@given(knots=knot_vectors(), data=st.data())
def test_reverse_1d_matches_fraction_formulas(knots, data):
    args = data.draw(st.sampled_from(list(_all_reverse_args())))
    got = _outcome(reverse_1d, knots, *args)
    want = _outcome(reverse_1d_fraction, knots, *args)
    assert got == want
    if got[0] == "ok":
        assert all(type(c) is F for c, _ in got[1])
        assert _outcome(reverse_1d, knots, *args) == want  # the remembered result


@settings(max_examples=60, derandomize=True, deadline=None)
@given(knots=knot_vectors(), data=st.data())
def test_refine_1d_matches_fraction_formulas(knots, data):
    q, k = data.draw(st.sampled_from(list(_all_refine_args())))
    got = _outcome(refine_1d, knots, q, k)
    want = _outcome(refine_1d_fraction, knots, q, k)
    assert got == want
    if got[0] == "ok":
        assert all(type(c) is F for c, _ in got[1])
        assert _outcome(refine_1d, knots, q, k) == want


@settings(max_examples=25, derandomize=True, deadline=None)
@given(knots=knot_vectors())
def test_every_argument_on_one_vector(knots):
    """All index arguments on one vector: the memo of one knot tuple serves every call."""
    for args in _all_reverse_args():
        assert _outcome(reverse_1d, knots, *args) == _outcome(reverse_1d_fraction, knots, *args)
    for q, k in _all_refine_args():
        assert _outcome(refine_1d, knots, q, k) == _outcome(refine_1d_fraction, knots, q, k)


@pytest.mark.parametrize("name", ["t_junctions.json"])
def test_knots_of_a_bundled_example(name):
    """The knot tuples of a file (shared by the mesh: the path the fixed point takes)."""
    mesh = tsplines.read(str(files("tsplines") / "examples" / name)).tmesh
    for knots in (mesh.s_knots, mesh.t_knots):
        n = len(knots)
        for i in range(n - 4):
            q = tuple(range(i, i + 5))
            for drop, a in itertools.product((0, 1, 3, 4), range(n)):
                args = (q, drop, a)
                assert _outcome(reverse_1d, knots, *args) == \
                    _outcome(reverse_1d_fraction, knots, *args)
            for k in range(n):
                assert _outcome(refine_1d, knots, q, k) == \
                    _outcome(refine_1d_fraction, knots, q, k)


def test_decimal_knots_of_an_interpolant():
    """Non-dyadic knots (decimal fractions of 10^17, as interpolate_grid makes them)."""
    x = [i / 29 for i in range(30)]
    z = [[(i * j) % 7 / 7 for j in range(30)] for i in range(30)]
    knots = tsplines.interpolate_grid(x, x, z).tmesh.s_knots
    assert any(v.denominator % 5 == 0 for v in knots)  # really not dyadic
    for i in range(0, len(knots) - 6, 3):
        q = tuple(range(i + 1, i + 6))
        for drop, a in ((0, i), (1, i), (3, i + 6), (4, i + 6)):
            assert reverse_1d(knots, q, drop, a) == reverse_1d_fraction(knots, q, drop, a)
        with pytest.raises(ValueError, match="already in it"):
            refine_1d(knots, q, i + 3)  # i + 3 is in q
        for k in (i + 1, i + 5):
            assert _outcome(refine_1d, knots, q, k) == _outcome(refine_1d_fraction, knots, q, k)


def test_lists_and_non_rationals_take_the_direct_formulas():
    """A list (mutable: no memo) and knots that are not Fractions give the reference's
    results and errors."""
    knots = [F(v) for v in range(N)]
    q = (2, 3, 4, 5, 6)
    assert reverse_1d(knots, q, 1, 0) == reverse_1d_fraction(knots, q, 1, 0)
    knots[0] = F(-5)  # a changed list is not answered from a memo
    assert reverse_1d(knots, q, 1, 0) == reverse_1d_fraction(knots, q, 1, 0)
    # floats and ints keep the direct formulas' float arithmetic (same values and types)
    for other in (tuple(float(v) for v in range(N)), tuple(range(N)),
                  (float("-inf"),) + tuple(float(v) for v in range(1, N))):
        for args in ((q, 1, 0), (q, 3, 8)):
            assert repr(_outcome(reverse_1d, other, *args)) == \
                repr(_outcome(reverse_1d_fraction, other, *args))
        assert repr(_outcome(refine_1d, other, (0, 2, 3, 4, 5), 1)) == \
            repr(_outcome(refine_1d_fraction, other, (0, 2, 3, 4, 5), 1))
