"""Whole-model simplification: ``tsplines.simplify`` (paper section 4; docs/simplification.md).

Every result is checked by :func:`check_result`: the surface is kept (dense sampling
against the input), the figures of the rounds add up, the mesh is valid and the input
is left untouched. The random cases are seeded; ``RECOVERY`` collects the figures of the
strategy comparison that docs/simplification.md quotes (printed with ``pytest -s``).
"""

from __future__ import annotations

import importlib.util
import math
from collections import Counter
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tsplines
import tsplines.testing as tt
from removal_cases import single_blas_thread
from tsplines import RefinementError, RemovalError, insert, insert_knot_line
from tsplines.testing import (max_relative_deviation, random_bspline, random_knot_vector,
                              random_tspline, sample_params)

STRATEGIES = ("sweep", "worklist")
ROOT = Path(__file__).resolve().parents[1]

# the bundled Fig. 7 model: (round, removed, added), as recorded in docs/simplification.md
# (python examples/make_paper_example.py --check prints the tables; update both together)
PAPER_FIG7 = {
    "sweep": [("sweep 1", 11, 0), ("sweep 2", 2, 0), ("sweep 3", 0, 0)],
    "worklist": [("skeleton", 2, 0), ("lines", 10, 0), ("worklist 1", 12, 0),
                 ("groups 1", 9, 0), ("worklist 2", 2, 0), ("groups 2", 0, 0)],
}


# ---------------------------------------------------------------------- helpers
@pytest.fixture(scope="module", autouse=True)
def one_blas_thread():
    """numpy's OpenBLAS at one thread: the small dense fits of the group phase only spin
    its threads on a loaded machine (see docs/removal.md)."""
    with single_blas_thread():
        yield


def snapshot(surface):
    m = surface.tmesh
    return (m.horizontal.copy(), m.vertical.copy(), list(m.s_knots), list(m.t_knots),
            surface.control_points.copy(), surface.weights.copy())


def assert_unchanged(surface, snap):
    now = snapshot(surface)
    for a, b in zip(now, snap):
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b)
        else:
            assert a == b


def same_surface(a, b, tol=1e-12):
    """Mesh equal and control points and weights equal to ``tol`` (relative)."""
    if a.tmesh != b.tmesh:
        return False
    allowed = tol * tt.model_size(b) + tt.resolution(b.control_points)
    return bool(np.abs(a.control_points - b.control_points).max() <= allowed
                and np.abs(a.weights - b.weights).max() <= tol)


def check_result(surface, res, strategy, *, tol=None):
    """The checks every simplification gets. Returns the measured deviation (absolute)."""
    assert res.strategy == strategy
    out = res.surface
    assert out.tmesh.is_valid(), out.tmesh.validate()
    assert out.domain == surface.domain and out.dim == surface.dim
    assert np.all(out.weights > 0)
    # the rounds add up
    assert sum(r.removed for r in res.rounds) == len(res.removed)
    assert sum(r.added for r in res.rounds) == len(res.added)
    assert len(out) == len(surface) - len(res.removed) + len(res.added)
    assert all(r.checked >= 0 and r.removed >= 0 and r.added >= 0 and r.seconds >= 0
               for r in res.rounds)
    names = [r.name for r in res.rounds]
    rounds = res.rounds
    if getattr(res, "path", "exact") != "exact":  # tolerance mode: exact rounds, then one
        assert names[-1] == res.path
        names, rounds = names[:-1], rounds[:-1]
    if names == ["exact: tensor screen"]:  # tolerance mode on a tensor grid: nothing exact
        assert not rounds[0].removed
    elif strategy == "sweep":
        assert names == [f"sweep {k}" for k in range(1, len(names) + 1)]
        assert rounds[-1].removed == 0 and all(r.removed > 0 for r in rounds[:-1])
    else:  # the skeleton and whole-line rounds, then worklist and group phases in turn
        head = names[:2] if names[:2] == ["skeleton", "lines"] else []
        k = (len(names) - len(head)) // 2
        assert names == head + [f"{kind} {p}" for p in range(1, k + 1)
                                for kind in ("worklist", "groups")], names
    # removed anchors: anchors of the input, or points a removal had added
    # (an index point removed twice was added back in between)
    count = Counter(a.index for a in surface.anchors) + Counter(a.index for a in res.added)
    assert not Counter(a.index for a in res.removed) - count
    # the surface is kept: dense sampling against the input
    params = sample_params(surface, 4000, seed=3)
    dev = float(np.linalg.norm(surface.evaluate(params) - out.evaluate(params), axis=1).max())
    if tol is None:
        # exact: an honest round-off bound, far below 1e-12 of the model's size
        size = float(np.linalg.norm(np.ptp(surface.control_points, axis=0)))
        assert 0 <= res.deviation_bound <= 1e-12 * size
        assert dev <= res.deviation_bound * (1 + 1e-9) + 1e-14 * size
        assert max_relative_deviation(surface, out, params) < 1e-12
        assert res.max_deviation < 1e-12 * size
    else:
        # exact removals are always taken, so their round-off bounds may pass a tiny tol
        size = float(np.linalg.norm(np.ptp(surface.control_points, axis=0)))
        assert res.deviation_bound <= max(tol, 1e-12 * size)
        assert dev <= res.deviation_bound * (1 + 1e-9) + 1e-14, (dev, res.deviation_bound)
        assert res.max_deviation <= res.deviation_bound * (1 + 1e-9) + 1e-14
    return dev


def run(surface, strategy, **kw):
    snap = snapshot(surface)
    res = tsplines.simplify(surface, strategy=strategy, **kw)
    assert_unchanged(surface, snap)
    check_result(surface, res, strategy, tol=kw.get("tol"))
    return res


def random_edge_point(rng, surface):
    """An existing knot value in one direction, a random dyadic value (denominator 32 of
    the domain) in the other: a point on a knot line, usually on an edge."""
    (s0, s1), (t0, t1) = surface.domain
    axis = int(rng.integers(2))
    knots = surface.tmesh.s_knots if axis == 0 else surface.tmesh.t_knots
    lo, hi = (s0, s1) if axis == 0 else (t0, t1)
    olo, ohi = (t0, t1) if axis == 0 else (s0, s1)
    inner = sorted({x for x in knots if lo < x < hi})
    x = inner[int(rng.integers(len(inner)))]
    y = olo + (ohi - olo) * F(int(rng.integers(1, 32)), 32)
    return (x, y) if axis == 0 else (y, x)


def refined_case(seed, k=3, sizes=(5, 7), rational=False):
    """(B-spline, the B-spline after ``k`` successful random insertions)."""
    rng = np.random.default_rng(seed)
    b = random_bspline(int(rng.integers(*sizes)), int(rng.integers(*sizes)), 3, seed=rng,
                       rational=rational, multiplicities=(1,))
    s, done = b, 0
    while done < k:
        try:
            s = insert(s, *random_edge_point(rng, s)).surface
        except RefinementError:  # inside a face, already an anchor
            continue
        done += 1
    return b, s


def inserted_positions(original, refined):
    old = {a.knots for a in original.anchors}
    return [k for k, a in enumerate(refined.anchors) if a.knots not in old]


# ---------------------------------------------------------------------- 1. exact
EXACT_CASES = [("bspline", 0, False), ("bspline", 7, False), ("bspline", 5, True),
               ("tspline", 3, False), ("tspline", 11, True)]


def _exact_input(kind, seed, rational):
    if kind == "bspline":
        return refined_case(seed, k=4, rational=rational)[1]
    s = random_tspline(8, 8, 3, seed=seed, removals=10, rational=rational)
    rng = np.random.default_rng(seed)
    for _ in range(2):
        while True:
            try:
                s = insert(s, *random_edge_point(rng, s)).surface
                break
            except RefinementError:
                continue
    return s


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("kind, seed, rational", EXACT_CASES)
def test_exact_simplification_keeps_the_surface(kind, seed, rational, strategy):
    surface = _exact_input(kind, seed, rational)
    res = run(surface, strategy)
    if strategy == "worklist":
        assert res.removed, "every refined input has removable points"


def test_nothing_to_remove():
    """A B-spline: nothing goes, the result is the input."""
    b = random_bspline(5, 6, 3, seed=2, multiplicities=(1,))
    for strategy in STRATEGIES:
        res = run(b, strategy)
        assert res.removed == () and res.added == ()
        assert same_surface(res.surface, b, tol=0.0)


# ---------------------------------------------------------------------- 2. tol > 0
@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("seed", [1, 2, 5])
def test_tolerance_bound_holds(seed, strategy):
    """Inserted points moved by ~1e-6: exact simplification keeps them, ``tol = 1e-4``
    removes more (the default strategy: back to the B-spline's mesh); the measured
    deviation stays within the reported bound and the bound within tol. A tiny tol
    removes at least what the exact run removes, within its bound."""
    b, s = refined_case(seed, k=3)
    rng = np.random.default_rng(100 + seed)
    new = inserted_positions(b, s)
    pick = rng.choice(new, min(3, len(new)), replace=False)
    points = s.control_points.copy()
    points[pick] += 1e-6 * rng.normal(size=(len(pick), 3))
    moved = s.with_control_points(points)
    exact = run(moved, strategy)
    tight = run(moved, strategy, tol=1e-9)
    loose = run(moved, strategy, tol=1e-4)
    # tolerance mode runs exact mode first: never more points, a tiny bound
    assert len(tight.surface) <= len(exact.surface) and tight.deviation_bound <= 1e-9
    assert len(loose.surface) < len(exact.surface)
    assert 1e-7 < loose.deviation_bound <= 1e-4
    if strategy == "worklist":  # as few points as the B-spline's mesh (exact first, then
        assert len(loose.surface) <= len(b)  # approximately: not always the same mesh)


# ---------------------------------------------------------------------- 3. knot lines
LINE_CASES = [
    [("s", F(1, 3))],
    [("t", F(5, 8))],
    [("s", F(1, 2)), ("t", F(1, 2))],
    [("t", F(1, 5)), ("s", F(3, 4)), ("t", F(4, 5))],
]


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("rational", [False, True])
@pytest.mark.parametrize("lines", LINE_CASES, ids=["s", "t", "s+t", "t+s+t"])
def test_knot_lines_simplify_back_to_the_bspline(lines, rational, strategy):
    rng = np.random.default_rng(len(lines) + 10 * rational)
    ku = random_knot_vector(6, seed=rng, multiplicities=(1,))
    kv = random_knot_vector(5, seed=rng, multiplicities=(1,))
    w = rng.uniform(0.5, 2.0, size=(6, 5)) if rational else None
    b = tsplines.TSpline.from_bspline(ku, kv, rng.normal(size=(6, 5, 3)), w)
    s = b
    for axis, value in lines:
        assert value not in (ku if axis == "s" else kv)
        s = insert_knot_line(s, **{axis: value}).surface
    n_s = sum(axis == "s" for axis, _ in lines)
    assert len(s) == (6 + n_s) * (5 + len(lines) - n_s)
    res = run(s, strategy)
    assert res.surface.tmesh == b.tmesh
    assert same_surface(res.surface, b)
    assert res.added == ()


# ---------------------------------------------------------------------- 4. progress
@pytest.mark.parametrize("strategy", STRATEGIES)
def test_progress_callback(strategy):
    _, s = refined_case(9, k=4)
    calls = []
    res = run(s, strategy, progress=calls.append)
    assert calls
    checked = [p.checked for p in calls]
    assert all(a <= b for a, b in zip(checked, checked[1:])), "checked never decreases"
    assert checked[0] >= 1 and checked[-1] > checked[0]
    assert checked[-1] <= sum(r.checked for r in res.rounds)
    removed = [p.removed for p in calls]
    assert all(a <= b for a, b in zip(removed, removed[1:]))
    assert removed[-1] == len(res.removed)
    names = {r.name for r in res.rounds}
    assert all(p.round in names for p in calls)
    assert all(p.queued >= 0 and 0 < p.control_points <= len(s) + len(res.added) for p in calls)
    assert calls[-1].control_points == len(res.surface)


def test_progress_exception_propagates():
    _, s = refined_case(9, k=2)

    def stop(p):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tsplines.simplify(s, progress=stop)


# ---------------------------------------------------------------------- 5. strategies
RECOVERY: dict = {}  # per k: inserted, removed net and exact recoveries per strategy
COMPARE_SEEDS = range(12)
COMPARE_KS = (2, 4, 8)


@pytest.mark.parametrize("k", COMPARE_KS)
def test_default_removes_at_least_as_many_as_sweep(k):
    """Random B-splines (5..6 x 5..6, simple knots) plus ``k`` random insertions: the
    default strategy ends with no more control points than the paper's sweep, in every
    case, and with strictly fewer over all cases."""
    rows = []
    for seed in COMPARE_SEEDS:
        b, s = refined_case(1000 * k + seed, k=k, sizes=(5, 7))
        out = {}
        for strategy in STRATEGIES:
            res = run(s, strategy)
            out[strategy] = (len(s) - len(res.surface), same_surface(res.surface, b))
        rows.append((len(s) - len(b), out))
        assert len(s) - out["worklist"][0] <= len(s) - out["sweep"][0], (seed, out)
    inserted = sum(r[0] for r in rows)
    stats = {"cases": len(rows), "inserted": inserted}
    for strategy in STRATEGIES:
        stats[strategy] = {"removed": sum(r[1][strategy][0] for r in rows),
                           "recovered": sum(r[1][strategy][1] for r in rows)}
    RECOVERY[k] = stats
    print(f"\nk={k}: {len(rows)} cases, {inserted} inserted points; " + "; ".join(
        f"{st}: removed {stats[st]['removed']} ({stats[st]['removed'] / inserted:.0%}), "
        f"recovered the B-spline in {stats[st]['recovered']}/{len(rows)}" for st in STRATEGIES))
    assert stats["worklist"]["removed"] > stats["sweep"]["removed"]
    assert stats["worklist"]["removed"] <= inserted


@pytest.mark.parametrize("seed", [5, 8])
def test_tspline_start_recovers(seed):
    """A random T-spline (not a B-spline on its complete lines) plus three random
    insertions: the default strategy gives back the original T-spline, function by
    function. Both seeds failed before the skeleton levels and the repaired segment
    groups (seed 5 ended with 48 of 45 points, seed 8 with 52 of 44)."""
    from tsplines.testing import same_tspline
    original = random_tspline(7, 7, 3, seed=seed, removals=8, rational=bool(seed % 2))
    rng = np.random.default_rng(seed)
    s, done = original, 0
    while done < 3:
        try:
            s = insert(s, *random_edge_point(rng, s)).surface
        except RefinementError:
            continue
        done += 1
    assert len(s) > len(original)
    res = run(s, "worklist")
    assert same_tspline(res.surface, original)


# k = 10, case 3 of bench/bench_recovery.py --tspline-base (seed 20240611): the mesh of the
# random T-spline (double knots 11/32 and 47/64) and the ten insertions
_TEE_CASE = {
    "s": ["0", "0", "0", "0", "11/32", "11/32", "63/64", "1", "1", "1", "1"],
    "t": ["0", "0", "0", "0", "1/4", "47/64", "47/64", "1", "1", "1", "1"],
    "h": [[0, 0, 10], [1, 0, 10], [2, 0, 10], [3, 0, 10], [4, 0, 3], [4, 5, 10], [5, 0, 3],
          [5, 4, 10], [6, 0, 10], [7, 0, 10], [8, 0, 10], [9, 0, 10], [10, 0, 10]],
    "v": [[0, 0, 10], [1, 0, 10], [2, 0, 10], [3, 0, 10], [4, 0, 10], [5, 0, 5], [5, 7, 10],
          [6, 0, 3], [6, 4, 5], [6, 7, 10], [7, 0, 10], [8, 0, 10], [9, 0, 10], [10, 0, 10]],
    "insert": [("1/8", "47/64"), ("19/32", "1/4"), ("3/8", "1/4"), ("27/32", "1/4"),
               ("11/32", "25/32"), ("15/64", "25/32"), ("5/8", "1/4"), ("3/4", "1/4"),
               ("11/16", "1/4"), ("63/64", "1/2")],
}


def test_tspline_start_recovers_t_junctions_first():
    """Ten insertions into a T-spline with double knots: one inserted vertical piece runs
    beside the original's partial line at the same knot value. Removing the crossing on
    the original piece first is exact but leaves the inserted pieces irremovable (47 of
    46 points, a different T-spline); the worklist takes the T-junctions first and gives
    back the original."""
    from tsplines.testing import same_tspline
    c = _TEE_CASE
    mesh = tsplines.TMesh([F(x) for x in c["s"]], [F(x) for x in c["t"]],
                          np.array(c["h"]), np.array(c["v"]))
    rng = np.random.default_rng(3)
    k = len(mesh.anchor_indices)
    original = tsplines.TSpline(mesh, rng.normal(size=(k, 3)), rng.uniform(0.5, 2.0, size=k))
    s = original
    for x, y in c["insert"]:
        s = insert(s, F(x), F(y)).surface
    assert (len(original), len(s)) == (46, 101)
    res = run(s, "worklist")
    assert same_tspline(res.surface, original)


def test_partial_line_levels():
    """The levels run over the partial lines' coverages, coarsest (the skeleton) first,
    each one a subset of the one before."""
    from tsplines.removal_steps import partial_line_levels
    s = random_tspline(7, 7, 3, seed=2, removals=8)
    levels = partial_line_levels(s.tmesh)
    assert levels, "a T-spline has partial lines"
    mesh = s.tmesh
    partial = {(0, j) for j in set(mesh.horizontal[:, 0].tolist())
               if not any(a == 0 and b == mesh.M for jj, a, b in mesh.horizontal.tolist() if jj == j)}
    partial |= {(1, i) for i in set(mesh.vertical[:, 0].tolist())
                if not any(a == 0 and b == mesh.N for ii, a, b in mesh.vertical.tolist() if ii == i)}
    assert set(levels[0]) == partial
    for a, b in zip(levels, levels[1:]):
        assert set(b) < set(a)


# ---------------------------------------------------------------------- 6. bad input
@pytest.mark.parametrize("kw, fragment", [
    ({"strategy": "x"}, "strategy"),
    ({"strategy": "Sweep"}, "strategy"),
    ({"strategy": None}, "strategy"),
    ({"tol": -1e-6}, "tol"),
    ({"tol": float("nan")}, "tol"),
    ({"tol": float("inf")}, "tol"),
    ({"tol": "small"}, "tol"),
])
def test_bad_input(kw, fragment):
    _, s = refined_case(1, k=1)
    snap = snapshot(s)
    with pytest.raises(RemovalError, match=fragment):
        tsplines.simplify(s, **kw)
    assert_unchanged(s, snap)


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_zero_tol_is_allowed(strategy):
    """``tol=0.0`` is valid input and never does less than ``tol=None``: the removals that
    are exact up to round-off are taken, with their (round-off) bounds."""
    _, s = refined_case(2, k=2)
    res = run(s, strategy, tol=0.0)
    exact = run(s, strategy)
    size = float(np.linalg.norm(np.ptp(s.control_points, axis=0)))
    assert res.deviation_bound <= 1e-12 * size
    assert len(res.surface) == len(exact.surface)
    assert res.surface.tmesh == exact.surface.tmesh


# ---------------------------------------------------------------------- 7. the Fig. 7 model
@pytest.fixture(scope="module")
def paper_model():
    return tsplines.io.example("paper_fig7")


@pytest.fixture(scope="module")
def paper_results(paper_model):
    return {strategy: run(paper_model, strategy) for strategy in STRATEGIES}


def test_paper_example_is_bundled(paper_model, tmp_path):
    import json

    import jsonschema
    from tsplines.io import json_format
    assert "paper_fig7" in tsplines.io.example_names()
    assert len(paper_model) == 94
    assert paper_model.tmesh.is_valid() and paper_model.tmesh.t_junctions()
    assert paper_model.dim == 3 and not paper_model.is_rational
    path = tsplines.io.example_path("paper_fig7")
    jsonschema.Draft202012Validator(tsplines.io.schema()).validate(json.loads(path.read_text()))
    doc = json_format.read_document(path)
    assert doc.name == "paper_fig7" and "Fig. 7" in doc.description
    out = tmp_path / "paper_fig7.json"
    tsplines.write(doc.surface, out, name=doc.name, description=doc.description)
    assert out.read_bytes() == path.read_bytes()  # exactly what the writer writes


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_paper_example_history(paper_model, paper_results, strategy):
    res = paper_results[strategy]
    history = [(r.name, r.removed, r.added) for r in res.rounds]
    assert history == PAPER_FIG7[strategy], "simplify changed: re-record docs/simplification.md"
    assert len(res.surface) == 94 - sum(r[1] for r in PAPER_FIG7[strategy]) \
        + sum(r[2] for r in PAPER_FIG7[strategy])
    # the two edited control points stay (their functions, and so their points, may
    # change as neighbours go)
    kept = {a.knots for a in res.surface.anchors}
    assert {(F(5, 2), F(3)), (F(11, 4), F(3))} <= kept


def test_paper_example_default_beats_sweep(paper_results):
    assert len(paper_results["worklist"].surface) < len(paper_results["sweep"].surface)


def test_paper_example_is_regenerable():
    """examples/make_paper_example.py builds exactly the bundled model."""
    spec = importlib.util.spec_from_file_location(
        "make_paper_example", ROOT / "examples" / "make_paper_example.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    original, refined, model, edited = mod.build()
    bundled = tsplines.io.example("paper_fig7")
    assert bundled.tmesh == model.tmesh
    assert np.array_equal(bundled.control_points, model.control_points)
    assert np.array_equal(bundled.weights, model.weights)
    assert len(original) == 49 and len(refined) == 94
    assert {a.knots for a in edited} == {(F(5, 2), F(3)), (F(11, 4), F(3))}
    # refined and model differ exactly at the edited points
    diff = np.flatnonzero(np.any(refined.control_points != model.control_points, axis=1))
    assert sorted(refined.anchor(int(k)).knots for k in diff) == sorted(a.knots for a in edited)
    assert max_relative_deviation(original, refined) < 1e-12
    assert not math.isclose(max_relative_deviation(original, model), 0.0)


# ---------------------------------------------------------------------- 8. known defect
def stray_frame_edges(mesh):
    """Edge segments that lie wholly beyond a domain boundary line, in the frame (the
    stub of a line through the boundary strips always starts at the boundary)."""
    out = []
    for segs, n_pos, kind in ((mesh.horizontal, mesh.M, "h"), (mesh.vertical, mesh.N, "v")):
        for line, a, b in segs.tolist():
            if (a, b) != (0, n_pos) and (a > n_pos - 3 or b < 3):
                out.append((kind, line, a, b))
    return out


def test_no_stray_frame_edges_after_groups():
    """A segment group that ends on the last frame line but one must not leave a stub
    between the two outer frame lines (it would keep an index line alive)."""
    knots = [0, 0, 0, 0, 1, 2, 3, 4, 4, 4, 4]
    b = tsplines.TSpline.from_bspline(knots, knots,
                                      np.random.default_rng(0).normal(size=(7, 7, 3)))
    s = insert_knot_line(b, t=F(5, 2)).surface
    points = s.control_points.copy()
    points[[a.knots for a in s.anchors].index((F(2), F(5, 2)))] += 0.1
    res = run(s.with_control_points(points), "worklist")
    assert stray_frame_edges(res.surface.tmesh) == []


# ---------------------------------------------------------------------- 8. tolerance mode
def _spread(surface):
    cp = surface.control_points
    return float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))


def _check_superset(surface, exact, res, tol):
    """Tolerance mode keeps nothing that exact mode removed, has at most as many points,
    and its bound is guaranteed (above the dense measurement) and within tol."""
    assert set(exact.removed) <= set(res.removed)
    assert len(res.surface) <= len(exact.surface)
    gone = {a.knots for a in exact.removed} - {a.knots for a in exact.surface.anchors}
    assert not gone & {a.knots for a in res.surface.anchors}
    measured, _ = tt.max_deviation(surface, res.surface)
    assert measured <= res.deviation_bound <= tol
    assert res.max_deviation <= res.deviation_bound


@pytest.mark.parametrize("name", ["tensor_grid", "rational"])
def test_tolerance_superset_of_exact_on_examples(name):
    surface = tsplines.io.example(name)
    exact = run(surface, "worklist")
    tol = 1e-3 * _spread(surface)
    res = run(surface, "worklist", tol=tol)
    _check_superset(surface, exact, res, tol)
    if name == "tensor_grid":  # polynomial: the fit of the exact result is taken
        assert res.path in ("fit", "fit+coarsen", "coarsen")
        assert len(res.surface) < len(exact.surface)


@settings(max_examples=4)
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans(),
       rel=st.sampled_from([1e-3, 3e-2]))
def test_tolerance_superset_of_exact_random(seed, rational, rel):
    _, s = refined_case(seed, k=2, rational=rational)
    rng = np.random.default_rng(seed)
    s = s.with_control_points(s.control_points + 1e-3 * rng.normal(size=s.control_points.shape))
    exact = run(s, "worklist")
    tol = rel * _spread(s)
    res = run(s, "worklist", tol=tol)
    _check_superset(s, exact, res, tol)


def test_tolerance_mode_fits_a_height_grid():
    """The interpolating spline of a 12 x 12 grid: nothing is exactly removable, the fit
    path takes most points away within the guaranteed bound."""
    x = np.linspace(-3, 3, 12)
    X, Y = np.meshgrid(x, x, indexing="ij")
    z = np.sin(X) * np.cos(0.7 * Y)
    ref = tsplines.interpolate_grid(x, x, (z - z.min()) / (z.max() - z.min()))
    seen = []
    res = run(ref, "worklist", tol=1e-2)
    assert res.path in ("fit", "fit+coarsen", "coarsen") and len(res.surface) < len(ref) // 2
    assert res.max_deviation <= res.deviation_bound <= 1e-2
    assert res.deviation_bound <= 2 * res.max_deviation  # tight
    tsplines.simplify(ref, tol=1e-2, progress=seen.append)
    assert any(p.round.startswith("fit") for p in seen)
