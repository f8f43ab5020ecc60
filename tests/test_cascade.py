"""Removal that cascades and coarsening for analysis (issue 11).

* Round trip: for every successful ``insert(surface, s, t)`` on random B-splines and
  T-splines, the point at ``(s, t)`` is removed again by ``remove`` (its cascade takes the
  other end of the stem, the arms of L-corners and bare boundary stubs with it; as the
  last resort, the other anchors of its line piece go with it); where the
  insertion's refinement added no point, that gives back the original surface; and
  ``remove_many(inserted + added)`` always does. Also on translated and rescaled copies.
* ``keep_analysis_suitable=True``: every result on AS inputs is AS by an independent
  extension test written here, and nothing AS-keeping that the default finds is missed.

docs/removal.md ("Removal that cascades", "Coarsening for analysis") gives the numbers.
"""

from __future__ import annotations

from collections import Counter
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import tsplines
from reference import reference_surface
from tsplines.refinement import insert, insert_knot_line
from tsplines import remove_many
from tsplines.removal import remove
from tsplines.simplification import simplify
from tsplines.testing import (random_bspline, random_insertion_case, random_tspline,
                              sample_params)


# ---------------------------------------------------------------------- helpers
def _size(surface) -> float:
    """The tolerance unit: the bounding-box diagonal of the control points (the model's
    size), plus the coordinates' resolution where that is coarser (a model far from the
    origin: 64 ulps of its largest coordinate, so 1e-12 * _size is never below it)."""
    cp = surface.control_points
    diag = float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))
    return diag + 64 * np.finfo(float).eps * float(np.abs(cp).max()) * 1e12


def _moved(surface, offset=0.0, scale=1.0):
    return tsplines.TSpline(surface.tmesh, surface.control_points * scale + offset,
                            surface.weights if surface.is_rational else None)


def _functions(surface) -> dict:
    """Blending functions by their knot vectors (values) -> position."""
    S, T = surface.tmesh.s_knots, surface.tmesh.t_knots
    si, ti = surface.tmesh.anchor_knot_indices
    return {(tuple(S[q] for q in s), tuple(T[q] for q in t)): k
            for k, (s, t) in enumerate(zip(si.tolist(), ti.tolist()))}


def same_functions(a, b, size) -> bool:
    """The same blending functions with the same control points (1e-12 of ``size``) and
    weights (1e-12)."""
    fa, fb = _functions(a), _functions(b)
    if fa.keys() != fb.keys() or len(fa) != len(a) or len(fb) != len(b):
        return False
    ia = np.array(list(fa.values()))
    ib = np.array([fb[k] for k in fa])
    return bool(np.abs(a.control_points[ia] - b.control_points[ib]).max() <= 1e-12 * size
                and np.abs(a.weights[ia] - b.weights[ib]).max() <= 1e-12)


def _units(mesh) -> set:
    out = set()
    for tag, segs in (("h", mesh.horizontal), ("v", mesh.vertical)):
        for line, a, b in segs.tolist():
            out.update((tag, line, x) for x in range(a, b))
    return out


def mesh_outcome(got, want) -> str:
    """"==" when the T-meshes are equal; "extra edges" when ``got`` has the same knots
    and every edge of ``want`` plus edges that change no blending function (the
    insertion's refinement added them without a point; checked by the caller with
    :func:`same_functions`); "different" otherwise."""
    if got == want:
        return "=="
    if list(got.s_knots) == list(want.s_knots) and list(got.t_knots) == list(want.t_knots) \
            and _units(got) >= _units(want):
        return "extra edges"
    return "different"


def check_surface(before, after, size, n=200):
    """``after`` equals ``before`` at sample points to 1e-12 of the model's size, against
    the naive reference evaluator of ``before``."""
    p = sample_params(before, n, seed=5)
    want = reference_surface(before, p)[0]
    dev = float(np.abs(after.evaluate(p) - want).max())
    assert dev <= 1e-12 * size, dev
    return dev


def random_case(seed):
    return random_insertion_case(seed)


def stem_only(ins) -> bool:
    """The insertion added no point beyond the end of its own stem: only that end (and,
    on a boundary strip line, its partner across the strip, by the frame rule)."""
    if ins.added_by_refinement or len(ins.added) > 2:
        return False
    if len(ins.added) == 2:
        (i, j), (k, l) = (a.index for a in ins.added)
        return (i == k and abs(j - l) == 1) or (j == l and abs(i - k) == 1)
    return True


STATS: Counter = Counter()


def round_trip(surf, pt, ins, label=""):
    """Check one insertion's round trip; returns the outcome of the plain ``remove``."""
    size = _size(surf)
    refined = ins.surface
    r = refined.anchor_at(*pt)
    res = remove(refined, r)
    alone = stem_only(ins)
    # every inserted point is removable again (issue 11), with its cascade or, as the
    # last resort, with the other anchors of its line piece
    assert res.removable, (label, pt, res.reason)
    assert r in res.removed
    check_surface(refined, res.surface, size)
    back = same_functions(res.surface, surf, size)
    outcome = mesh_outcome(res.surface.tmesh, surf.tmesh) if back else "other surface"
    if alone:
        # the round trip proper: the removal gives back the original
        assert outcome in ("==", "extra edges"), (label, pt, outcome)
    many = remove_many(refined, ins.inserted + ins.added)
    assert many.removable, (label, pt, many.reason)
    assert same_functions(many.surface, surf, size), (label, pt)
    many_mesh = mesh_outcome(many.surface.tmesh, surf.tmesh)
    assert many_mesh in ("==", "extra edges"), (label, pt, many_mesh)
    check_surface(refined, many.surface, size)
    # the undo with the insertion's own record of its edges: the original T-mesh always
    undo = remove_many(refined, ins.inserted + ins.added, edges=ins.added_edges)
    assert undo.removable, (label, pt, undo.reason)
    assert undo.surface.tmesh == surf.tmesh, (label, pt)
    assert same_functions(undo.surface, surf, size), (label, pt)
    check_surface(refined, undo.surface, size)
    STATS[("remove", "alone" if alone else "refined", outcome)] += 1
    STATS[("remove_many", many_mesh)] += 1
    return outcome


def _old_to_new(old_knots, new_knots) -> list[int]:
    """Old index -> new index when ``new`` is ``old`` with one more knot (the r-th copy
    of a value goes to the r-th copy)."""
    out, k = [], 0
    for x in old_knots:
        while new_knots[k] != x:
            k += 1
        out.append(k)
        k += 1
    return out


def check_insertion_report(surf, ins):
    """``Insertion.added`` is every new anchor but the inserted ones (anchors after minus
    anchors before, the old ones mapped into the new index space), and
    ``added_by_refinement`` those of them that are not the new edge's own end (and its
    partner across a boundary strip)."""
    smap = _old_to_new(surf.tmesh.s_knots, ins.surface.tmesh.s_knots)
    tmap = _old_to_new(surf.tmesh.t_knots, ins.surface.tmesh.t_knots)
    before = {(smap[i], tmap[j]) for i, j in surf.tmesh.anchor_indices.tolist()}
    after = {tuple(p) for p in ins.surface.tmesh.anchor_indices.tolist()}
    assert before <= after
    inserted = {a.index for a in ins.inserted}
    added = [a.index for a in ins.added]
    assert len(added) == len(set(added)) and set(added) == after - before - inserted
    by_loop = {a.index for a in ins.added_by_refinement}
    assert by_loop <= set(added)
    # the rest is the far end of the stem: on the inserted point's line, next to each
    # other (the end and its partner across a zero-width boundary strip)
    (p,) = inserted
    ends = set(added) - by_loop
    assert len(ends) <= 2
    assert all(q[0] == p[0] for q in ends) or all(q[1] == p[1] for q in ends)
    for a in ins.added:
        assert a.knots == (ins.surface.tmesh.s_knots[a.index[0]],
                           ins.surface.tmesh.t_knots[a.index[1]])


def test_insertion_report_seed_99():
    """Seed 99: the stem runs to the boundary strip line (its end (4, 8) and partner
    (4, 9)); the refinement crossed it at (4, 7). Before, ``added_by_refinement`` was
    empty (the loop's point lies on the new edge)."""
    surf, pt, ins = random_case(99)
    assert [a.index for a in ins.inserted] == [(4, 6)]
    assert [a.index for a in ins.added] == [(4, 7), (4, 8), (4, 9)]
    assert [a.index for a in ins.added_by_refinement] == [(4, 7)]
    check_insertion_report(surf, ins)


@given(seed=st.integers(0, 10**6))
@settings(max_examples=25, deadline=None, derandomize=True)
def test_insertion_report_random(seed):
    case = random_case(seed)
    if case is not None:
        check_insertion_report(case[0], case[2])


# ---------------------------------------------------------------------- the issue's seeds
def test_seed_7_the_mesh_is_not_determined_by_the_surface():
    """Seed 7: row 5 had the pieces 0..3 and 4..5 (and more); the refinement filled the
    gap 3..4 (in the new index space 3..5, across the new column 4) so that the stem's
    end (4, 6) meets row 5. The plain removal gives back the original T-spline with
    that unit edge kept. No rule on the refined surface alone can do better: the
    original *with* that unit inserts to the very same refined surface. The insertion's
    record of its edges gives the original back."""
    surf, pt, ins = random_case(7)
    size = _size(surf)
    assert ((3, 5), (5, 5)) in ins.added_edges
    res = remove(ins.surface, ins.surface.anchor_at(*pt))
    assert res.removable and same_functions(res.surface, surf, size)
    assert res.surface.tmesh == surf.tmesh.with_segments(horizontal=[(5, 3, 4)])
    other = tsplines.TSpline(res.surface.tmesh, surf.control_points)
    assert insert(other, *pt).surface.tmesh == ins.surface.tmesh
    for got in (remove_many(ins.surface, ins.inserted + ins.added, edges=ins.added_edges),
                remove_many(ins.surface, [(4, 7), (4, 6)],
                            edges=ins.added_edges)):
        assert got.removable and got.surface.tmesh == surf.tmesh
        assert same_functions(got.surface, surf, size)
        check_surface(ins.surface, got.surface, size)


INVERSE_CASES = (65, 243, 323, 449)  # bench_round_trip -n 400: the stem runs to the boundary


@pytest.mark.parametrize("seed", INVERSE_CASES)
@pytest.mark.parametrize("offset, scale", [(0.0, 1.0), (1e6, 1.0), (0.0, 1e-6)])
def test_remove_prefers_the_mesh_that_inserts_back(seed, offset, scale):
    """The refinement filled a gap next to the stem's line; the edit's result keeps that
    unit edge, and inserting the point into it would turn the stem the other way (up
    to the filled unit instead of down to the boundary). ``remove`` and ``remove_many``
    take the mesh without the idle unit, which inserts back to the refined mesh: the
    original (before, "extra edges")."""
    surf, pt, ins = random_case(seed)
    surf = _moved(surf, offset, scale)
    ins = insert(surf, *pt)
    size = _size(surf)
    assert not ins.added_by_refinement and len(ins.added) == 2
    res = remove(ins.surface, ins.surface.anchor_at(*pt))
    assert res.removable and len(res.removed) == 3
    assert res.surface.tmesh == surf.tmesh
    assert same_functions(res.surface, surf, size)
    check_surface(ins.surface, res.surface, size)
    # remove_many makes the same choice for its group (before: the edit's own result,
    # which keeps the filled unit and does not insert back)
    many = remove_many(ins.surface, ins.inserted + ins.added)
    assert many.removable and many.surface.tmesh == surf.tmesh
    assert same_functions(many.surface, surf, size)
    check_surface(ins.surface, many.surface, size)
    assert insert(many.surface, *pt).surface.tmesh == ins.surface.tmesh


def test_seed_177_remove_many_gives_the_original():
    """Seed 177: the refinement added four points and filled column 6; the first edit of
    remove_many's search is the original mesh, which the fixed point does not show exact
    and the projection does with 50 unknowns (before: at most 48, "residue not zero")."""
    surf, pt, ins = random_case(177)
    size = _size(surf)
    many = remove_many(ins.surface, ins.inserted + ins.added)
    assert many.removable, many.reason
    assert many.surface.tmesh == surf.tmesh
    assert same_functions(many.surface, surf, size)
    check_surface(ins.surface, many.surface, size)
    round_trip(surf, pt, ins, label=177)


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (0.0, 1e-6)])
def test_issue_seeds_translated_and_rescaled(offset, scale):
    """Seeds 7, 99 and 177 on copies translated by 1e6 and scaled by 1e-6: the same
    verdicts, removed sets and meshes as at the origin, the surface kept to 1e-12 of the
    model's size (or the coordinates' resolution)."""
    for seed in (7, 99, 177):
        surf, pt, ins = random_case(seed)
        moved = _moved(surf, offset, scale)
        ins_moved = insert(moved, *pt)
        assert ins_moved.added_edges == ins.added_edges
        assert ins_moved.added == ins.added
        assert ins_moved.added_by_refinement == ins.added_by_refinement
        at_origin = remove(ins.surface, ins.surface.anchor_at(*pt))
        res = remove(ins_moved.surface, ins_moved.surface.anchor_at(*pt))
        assert res.removable and res.removed == at_origin.removed, (seed, res.reason)
        assert res.surface.tmesh == at_origin.surface.tmesh
        round_trip(moved, pt, ins_moved, label=(seed, offset, scale))


@given(seed=st.integers(0, 10**6))
@settings(max_examples=6, deadline=None, derandomize=True)
def test_undo_a_chain_of_insertions(seed):
    """Two insertions, undone last first, each with its own ``added_edges``: back to the
    previous T-mesh (``==``) and control points every time."""
    rng = np.random.default_rng(seed)
    surf = (random_bspline(6, 6, 3, seed=seed, multiplicities=(1,), rational=seed % 3 == 0)
            if seed % 2 else random_tspline(7, 7, 3, seed=seed, removals=8))
    chain = [surf]
    steps = []
    for _ in range(2):
        cur = chain[-1]
        S, T = sorted(set(cur.tmesh.s_knots)), sorted(set(cur.tmesh.t_knots))
        pt = ((S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 128)), 128))
              if rng.random() < 0.5 else
              (F(int(rng.integers(1, 128)), 128), T[int(rng.integers(1, len(T) - 1))]))
        try:
            ins = insert(cur, *pt)
        except tsplines.RefinementError:
            continue
        chain.append(ins.surface)
        steps.append(ins)
    for ins, before in zip(reversed(steps), reversed(chain[:-1])):
        undo = remove_many(ins.surface, ins.inserted + ins.added, edges=ins.added_edges)
        assert undo.removable, undo.reason
        assert undo.surface.tmesh == before.tmesh
        assert same_functions(undo.surface, before, _size(before))
        check_surface(ins.surface, undo.surface, _size(before), n=60)


def test_remove_many_edges_bad_input():
    surf, pt, ins = random_case(7)
    refined = ins.surface
    before = refined.control_points.copy()
    group = ins.inserted + ins.added
    for bad, match in [(5, "sequence of segments"), ([((3, 5), (5, 6))], "neither"),
                       ([((3, 5), (3, 5))], "neither"), ([((3, 5),)], "not a segment"),
                       ([((3.0, 5), (5, 5))], "not a segment"), ([("ab", "cd")], "not a segment"),
                       ([((3, 4), (5, 4), (6, 4))], "not a segment"),
                       ([((0, 99), (1, 99))], "not an edge"), ([((4, 5), (4, 6))], "not an edge")]:
        with pytest.raises(tsplines.RemovalError, match=match):
            remove_many(refined, group, edges=bad)
    # valid segments that take off other anchors than the given ones: not removable, why
    res = remove_many(refined, group[:1], edges=ins.added_edges)
    assert not res.removable and "not take off exactly" in res.reason
    res = remove_many(refined, group, edges=ins.added_edges[:1])
    assert not res.removable and "not take off exactly" in res.reason
    assert np.array_equal(refined.control_points, before)


# ---------------------------------------------------------------------- hand-built
def test_the_issue_case_stem_ending_on_a_new_t_junction():
    """The issue's example: the stem of the inserted point ends on a new T-junction
    (6, 5); the plain removal takes both and gives back the original."""
    surf, pt, ins = random_case(0)
    assert [a.index for a in ins.added] == [(6, 5)] and not ins.added_by_refinement
    res = remove(ins.surface, ins.surface.anchor_at(*pt))
    assert res.removable and res.topology == "drop-stem"
    assert sorted(a.index for a in res.removed) == sorted([ins.inserted[0].index, (6, 5)])
    assert res.surface.tmesh == surf.tmesh
    assert same_functions(res.surface, surf, _size(surf))
    # the forced topology cascades the same way
    forced = remove(ins.surface, ins.inserted[0], topology="drop-stem")
    assert forced.removed == res.removed and forced.surface.tmesh == surf.tmesh


def test_stem_to_the_boundary_takes_the_bare_stub():
    """A stem that ends on a boundary row brings a stub through the strip (frame rule)
    and its two strip anchors: removing the point takes the stub back too."""
    found = 0
    for seed in range(0, 60, 2):
        case = random_case(seed)
        if case is None:
            continue
        surf, pt, ins = case
        if len(ins.added) != 2 or not stem_only(ins):
            continue
        res = remove(ins.surface, ins.surface.anchor_at(*pt))
        assert res.removable and len(res.removed) == 3, (seed, res.reason)
        assert res.surface.tmesh == surf.tmesh
        assert same_functions(res.surface, surf, _size(surf))
        found += 1
    assert found >= 5


def test_l_corner_arm_goes_with_the_point():
    """A drop-horizontal whose retraction leaves an L-shaped corner: the corner's arms
    are retracted too and the corner point is removed with the anchor (before: "the
    edit leaves an L-shaped corner")."""
    surf, pt, ins = random_case(37)
    r = ins.surface.anchor_at(*pt)
    res = remove(ins.surface, r, topology="drop-horizontal")
    assert res.reason is None or "L-shaped" not in res.reason
    assert len(res.removed) > 1
    if res.removable:
        check_surface(ins.surface, res.surface, _size(surf))


def test_keep_stubs_variant_and_candidates_are_valid():
    """Every candidate mesh the cascade offers is a valid T-mesh."""
    from tsplines.removal import candidate_meshes, removal_candidates
    for seed in range(12):
        case = random_case(seed)
        if case is None:
            continue
        refined = case[2].surface
        for a in refined.anchors[::3]:
            try:
                names = removal_candidates(refined, a)
            except tsplines.RemovalError:
                continue  # corner anchor
            for name in names:
                for mesh in candidate_meshes(refined, a, name):
                    assert mesh.is_valid()


# ---------------------------------------------------------------------- round trips
@given(seed=st.integers(0, 10**6))
@settings(max_examples=8, deadline=None, derandomize=True)
def test_round_trip_of_random_insertions(seed):
    case = random_case(seed)
    if case is not None:
        round_trip(*case, label=seed)


SWEEP_SEEDS = range(20)


def test_round_trip_sweep_statistics():
    """The frozen sweep (docs/removal.md): how the plain removal of the inserted point
    ends, and that remove_many always gives back the original."""
    got = Counter()
    for seed in SWEEP_SEEDS:
        case = random_case(seed)
        if case is not None:
            got[(stem_only(case[2]), round_trip(*case, label=seed))] += 1
    assert got == MEASURED_SWEEP, got


# (insertion adds no point beyond its stem's end?, outcome of the plain remove)
MEASURED_SWEEP = Counter({(True, "=="): 12, (True, "extra edges"): 1,
                          (False, "other surface"): 4})


# The insertions whose point stayed before the last resort of ``remove`` (found with
# ``bench/bench_round_trip.py -n 100`` on main at d75eb0c: 4 of 100, "the residue is not
# zero"): the refinement put further points on the inserted point's new line, and they
# go only together; and seed 163 (found with -n 400), where a short piece that the
# refinement carried across the new line goes too. Outcome of the plain remove now
# (docs/removal.md).
LINE_PIECE_CASES = {5: "other surface", 13: "other surface", 55: "other surface", 99: "==",
                    163: "other surface"}


@pytest.mark.parametrize("seed", sorted(LINE_PIECE_CASES))
def test_line_piece_last_resort(seed):
    """No single cascaded candidate removes the point; the last resort removes it with
    the other anchors of its line piece, all brought by the insertion, keeping the
    surface; the rest of the insertion's points then go by remove_many, back to the
    original."""
    from tsplines.removal import removal_candidates
    surf, pt, ins = random_case(seed)
    refined, size = ins.surface, _size(surf)
    r = refined.anchor_at(*pt)
    for name in removal_candidates(refined, r):
        assert not remove(refined, r, topology=name).removable, name
    res = remove(refined, r)
    assert res.removable and res.topology.startswith("line piece"), res.reason
    assert ("with crossing pieces" in res.topology) == (seed == 163), res.topology
    removed = {a.index for a in res.removed}
    new = {a.index for a in ins.inserted + ins.added}
    assert r.index in removed and len(removed) >= 4 and removed <= new, removed
    check_surface(refined, res.surface, size)
    assert round_trip(surf, pt, ins, label=seed) == LINE_PIECE_CASES[seed]
    # what the insertion brought and the last resort left goes by remove_many
    left = {a.knots for a in ins.inserted + ins.added if a.index not in removed}
    rest = [a for a in res.surface.anchors if a.knots in left]
    back = remove_many(res.surface, rest) if rest else res
    assert back.removable, back.reason
    assert same_functions(back.surface, surf, size)
    check_surface(refined, back.surface, size)


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (0.0, 1e-6), (-1e9, 1e3)])
def test_line_piece_last_resort_translated_and_rescaled(offset, scale):
    """The same verdict and removed set on moved copies of two of the cases."""
    for seed in (13, 55):
        surf, pt, ins = random_case(seed)
        at_origin = remove(ins.surface, ins.surface.anchor_at(*pt))
        moved = _moved(surf, offset, scale)
        refined = insert(moved, *pt).surface
        res = remove(refined, refined.anchor_at(*pt))
        assert res.removable and res.topology == at_origin.topology, (seed, res.reason)
        assert res.removed == at_origin.removed
        check_surface(refined, res.surface, _size(moved))


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (0.0, 1e-6), (-1e6, 1e6)])
def test_round_trip_translated_and_rescaled(offset, scale):
    """The same round trips on moved copies: the same decisions, the surface kept to
    1e-12 of the model's size."""
    for seed in range(0, 3):
        case = random_case(seed)
        if case is None:
            continue
        surf, pt, ins = case
        at_origin = round_trip(surf, pt, ins, label=seed)
        moved = _moved(surf, offset, scale)
        ins_moved = insert(moved, *pt)
        assert round_trip(moved, pt, ins_moved, label=(seed, offset, scale)) == at_origin


def test_multi_anchor_insertions():
    """Several insertions, then remove_many of every new anchor; and a knot line."""
    for seed in range(8):
        surf = random_bspline(6, 6, 3, seed=seed, multiplicities=(1,), rational=seed % 2 == 1)
        rng = np.random.default_rng(seed)
        cur, new = surf, []
        for _ in range(2):
            S = sorted(set(cur.tmesh.s_knots))
            pt = (S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 128)), 128))
            try:
                ins = insert(cur, *pt)
            except tsplines.RefinementError:
                continue
            new = [a.knots for a in ins.inserted + ins.added] + new
            cur = ins.surface
        if cur is surf:
            continue
        group = [a for a in cur.anchors if a.knots in set(new)]
        res = remove_many(cur, group)
        assert res.removable, (seed, res.reason)
        assert same_functions(res.surface, surf, _size(surf))
        check_surface(cur, res.surface, _size(surf))
    surf = random_bspline(6, 7, 3, seed=3, multiplicities=(1,))
    ins = insert_knot_line(surf, s=F(37, 64))
    res = remove_many(ins.surface, ins.inserted + ins.added)
    assert res.removable and res.surface.tmesh == surf.tmesh
    assert same_functions(res.surface, surf, _size(surf))


# ---------------------------------------------------------------------- analysis suitability
def independent_is_as(mesh) -> bool:
    """Analysis suitability from the segments alone (primer section 3 / docs/theory.md):
    every T-junction whose missing edge lies in the anchor region gets its face extension
    (two perpendicular lines met across the missing direction) and edge extension (one
    backward) as a closed segment; AS iff no horizontal extension meets a vertical one."""
    M, N = mesh.M, mesh.N
    units = _units(mesh)

    def flags(i, j):
        return (("h", j, i - 1) in units, ("h", j, i) in units,
                ("v", i, j - 1) in units, ("v", i, j) in units)

    def meets_v(i, j):  # a vertical edge (closed) passes through or ends at (i, j)
        return ("v", i, j - 1) in units or ("v", i, j) in units

    def meets_h(i, j):
        return ("h", j, i - 1) in units or ("h", j, i) in units

    horizontal, vertical = [], []
    for i in range(M + 1):
        for j in range(N + 1):
            left, right, down, up = flags(i, j)
            if left + right + down + up != 3:
                continue
            if not right and 2 <= i and i + 1 <= M - 2 and 2 <= j <= N - 2 or \
                    not left and 2 <= i - 1 and i <= M - 2 and 2 <= j <= N - 2:
                sgn = 1 if not right else -1
                ahead, back = i, i
                for _ in range(2):
                    ahead += sgn
                    while 0 < ahead < M and not meets_v(ahead, j):
                        ahead += sgn
                back -= sgn
                while 0 < back < M and not meets_v(back, j):
                    back -= sgn
                horizontal.append((j, min(ahead, back), max(ahead, back)))
            if not up and 2 <= j and j + 1 <= N - 2 and 2 <= i <= M - 2 or \
                    not down and 2 <= j - 1 and j <= N - 2 and 2 <= i <= M - 2:
                sgn = 1 if not up else -1
                ahead, back = j, j
                for _ in range(2):
                    ahead += sgn
                    while 0 < ahead < N and not meets_h(i, ahead):
                        ahead += sgn
                back -= sgn
                while 0 < back < N and not meets_h(i, back):
                    back -= sgn
                vertical.append((i, min(ahead, back), max(ahead, back)))
    return not any(a <= i <= b and c <= j <= d
                   for j, a, b in horizontal for i, c, d in vertical)


def test_independent_as_check_agrees_with_the_mesh():
    from mesh_cases import AS_SURFACE, NON_AS_SURFACE, SPLIT_MESH
    from reference import hand_mesh_crossing, hand_mesh_crossing_as
    meshes = [AS_SURFACE.tmesh, NON_AS_SURFACE.tmesh, SPLIT_MESH, hand_mesh_crossing(), hand_mesh_crossing_as()]
    meshes += [random_tspline(10, 10, seed=seed, removals=5).tmesh for seed in range(20)]
    meshes += [random_tspline(9, 9, seed=seed, removals=30, multiplicities=(1, 1, 2)).tmesh
               for seed in range(10)]
    meshes += [surf.tmesh for surf in as_cases(3)]
    kinds = Counter()
    for mesh in meshes:
        kinds[mesh.is_analysis_suitable()] += 1
        assert independent_is_as(mesh) == mesh.is_analysis_suitable()
    assert kinds[True] >= 5 and kinds[False] >= 5


def as_cases(count):
    """Refined AS surfaces: AS random T-splines and B-splines with up to three
    AS-keeping insertions."""
    out = []
    seed = 0
    while len(out) < count:
        seed += 1
        rng = np.random.default_rng(seed)
        k = int(rng.integers(6, 9))
        surf = (random_tspline(k, k, 3, seed=seed, removals=int(rng.integers(2, 10)),
                               rational=seed % 3 == 0) if seed % 2 else
                random_bspline(k, k + 1, 3, seed=seed, multiplicities=(1,)))
        if not surf.tmesh.is_analysis_suitable():
            continue
        for _ in range(int(rng.integers(1, 4))):
            S = sorted(set(surf.tmesh.s_knots))
            pt = (S[int(rng.integers(1, len(S) - 1))], F(int(rng.integers(1, 128)), 128))
            try:
                surf = insert(surf, *(pt if rng.random() < 0.5 else pt[::-1]),
                              keep_analysis_suitable=True).surface
            except tsplines.RefinementError:
                pass
        out.append(surf)
    return out


AS_STATS: Counter = Counter()


def test_keep_analysis_suitable_remove():
    """Every flagged result is AS (independent check); whenever the default removal is
    removable with an AS result, the flagged one is removable too."""
    for surf in as_cases(5):
        assert independent_is_as(surf.tmesh)
        for a in surf.anchors[::3]:
            try:
                default = remove(surf, a)
            except tsplines.RemovalError:
                continue  # corner anchor
            flagged = remove(surf, a, keep_analysis_suitable=True)
            if flagged.removable:
                assert independent_is_as(flagged.surface.tmesh)
                check_surface(surf, flagged.surface, _size(surf), n=60)
            default_as = default.removable and independent_is_as(default.surface.tmesh)
            if default_as:
                assert flagged.removable, (a, flagged.reason)
            AS_STATS[(default.removable, default_as, flagged.removable)] += 1
    assert AS_STATS[(True, True, True)] > 0


def test_keep_analysis_suitable_remove_many_and_simplify():
    removed = 0
    for k, surf in enumerate(as_cases(3)):
        if k < 1:
            res = simplify(surf, keep_analysis_suitable=True)
            assert independent_is_as(res.surface.tmesh)
            assert res.max_deviation <= 1e-12 * _size(surf)
            removed += len(res.removed)
        for a, b in zip(surf.anchors[4::9], surf.anchors[5::9]):
            try:
                flagged = remove_many(surf, [a, b], keep_analysis_suitable=True)
                plain = remove_many(surf, [a, b])
            except tsplines.RemovalError:
                continue
            if flagged.removable:
                assert independent_is_as(flagged.surface.tmesh)
            if plain.removable and independent_is_as(plain.surface.tmesh):
                assert flagged.removable
    # a refined B-spline with AS-keeping insertions: the flagged simplification coarsens
    surf = random_bspline(6, 6, 3, seed=2, multiplicities=(1,))
    for pt in [(F(1, 3), surf.tmesh.t_knots[4]), (surf.tmesh.s_knots[5], F(2, 3))]:
        surf = insert(surf, *pt, keep_analysis_suitable=True).surface
    res = simplify(surf, keep_analysis_suitable=True)
    assert independent_is_as(res.surface.tmesh) and len(res.removed) + removed > 0
    assert res.max_deviation <= 1e-12 * _size(surf)


def test_keep_analysis_suitable_on_non_as_input_is_an_error():
    from mesh_cases import NON_AS_SURFACE
    surf = NON_AS_SURFACE
    before = surf.control_points.copy()
    a = surf.anchors[len(surf) // 2]
    for call in (lambda: remove(surf, a, keep_analysis_suitable=True),
                 lambda: remove_many(surf, [a], keep_analysis_suitable=True),
                 lambda: simplify(surf, keep_analysis_suitable=True)):
        with pytest.raises(tsplines.RemovalError, match="analysis-suitable input"):
            call()
    with pytest.raises(tsplines.RemovalError, match="True or False"):
        remove(surf, a, keep_analysis_suitable="yes")
    assert np.array_equal(surf.control_points, before)


def test_cli_keep_as(tmp_path, capsys):
    pytest.importorskip("click")
    from mesh_cases import NON_AS_SURFACE
    from tsplines.cli import main
    surf = as_cases(1)[0]
    path = tmp_path / "as.json"
    tsplines.write(surf, path)
    out = tmp_path / "out.json"
    code = main(["simplify", str(path), "-o", str(out), "--keep-as", "--json", "-q"])
    text, _ = capsys.readouterr()
    assert code == 0 and '"analysis_suitable": true' in text
    assert independent_is_as(tsplines.read(out).tmesh)
    a = surf.anchors[len(surf) // 2]
    code = main(["remove", str(path), "--anchor", f"{a.index[0]},{a.index[1]}", "--keep-as"])
    capsys.readouterr()
    assert code in (0, 1)
    bad = tmp_path / "non_as.json"
    tsplines.write(NON_AS_SURFACE, bad)
    code = main(["remove", str(bad), "--anchor", "5,5", "--keep-as"])
    _, err = capsys.readouterr()
    assert code == 1 and "analysis-suitable input" in err
