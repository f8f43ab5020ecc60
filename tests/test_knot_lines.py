"""Knot-line removal (tsplines.remove_knot_line; remove_many of a whole line; the CLI).

Oracles: scipy's BSpline / NdBSpline of the original B-spline (insertion by
scipy.interpolate.insert or tsplines.insert_knot_line, then removal must give the original
back), the naive reference evaluator of tests/reference.py for T-meshes and rational
surfaces, dense sampling for the deviation bound, and splinepy's remove_knots where its
own result is right. Tolerances are relative to the bounding-box diagonal of the control
points.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import BSpline, NdBSpline, insert as scipy_insert

import tsplines
from tsplines import RemovalError, remove_knot_line
from tsplines import testing as tt
from tsplines.removal import ResidueTerm, _judge_term, residues_are_roundoff

from reference import reference_surface

EXACT = 1e-12


def size(surface) -> float:
    return float(np.linalg.norm(np.ptp(surface.control_points, axis=0)))


def grid_of(surface):
    """(S, T, homogeneous control net (n_u, n_v, dim + 1)) of a tensor-grid surface."""
    m = surface.tmesh
    S = np.array([float(x) for x in m.s_knots])
    T = np.array([float(x) for x in m.t_knots])
    h = surface.homogeneous_control_points.reshape(m.M - 3, m.N - 3, -1)
    return S, T, h


def scipy_eval(S, T, h, pts):
    """The (rational) B-spline with homogeneous net ``h`` at ``pts``, by scipy."""
    out = NdBSpline((S, T), h, 3)(pts)
    return out[:, :-1] / out[:, -1:]


def cell_points(S, T, k=4):
    """``k x k`` points inside every cell of the knot grid: they determine a bicubic
    B-spline (its 16 Bernstein coefficients on each cell)."""
    f = (np.arange(k) + 0.5) / k
    def along(U):
        a, b = U[3:-4], U[4:-3]
        keep = b > a
        return (a[keep, None] + (b - a)[keep, None] * f[None, :]).ravel()
    return np.stack(np.meshgrid(along(S), along(T)), -1).reshape(-1, 2)


def sample(surface, n=600, seed=0):
    return tt.sample_params(surface, n, seed=seed)


def interior_value(knots, rng, *, existing: bool):
    """A knot value strictly inside the domain: an existing interior knot of multiplicity
    below 3, or a new value (denominator 128)."""
    lo, hi = knots[3], knots[-4]
    if existing:
        vals = [v for v in sorted(set(knots[4:-4])) if knots.count(v) < 3]
        if vals:
            return vals[int(rng.integers(len(vals)))]
    while True:
        v = lo + (hi - lo) * F(int(rng.integers(1, 128)), 128)
        if v not in knots:
            return v


def scipy_refine(surface, axis, value):
    """``surface`` (a B-spline) with the knot ``value`` inserted along ``axis`` by scipy,
    as a TSpline (knot vectors and the homogeneous net)."""
    S, T, h = grid_of(surface)
    net = h if axis == 0 else h.transpose(1, 0, 2)
    U = S if axis == 0 else T
    b = scipy_insert(float(value), BSpline(U, net, 3))
    new = b.c[:len(b.t) - 4]
    if axis == 1:
        new = new.transpose(1, 0, 2)
    ks = [list(surface.tmesh.s_knots), list(surface.tmesh.t_knots)]
    ks[axis] = sorted(ks[axis] + [F(value)])
    w = new[..., -1]
    return tsplines.TSpline.from_bspline(ks[0], ks[1], new[..., :-1] / w[..., None], w)


def moved(surface, shift=0.0, scale=1.0):
    return surface.with_control_points(surface.control_points * scale + shift)


# ---------------------------------------------------------------------- exact removal
@settings(max_examples=25)
@given(seed=st.integers(0, 10**6), axis=st.integers(0, 1), existing=st.booleans(),
       rational=st.booleans(), by_scipy=st.booleans())
def test_inserted_line_comes_back(seed, axis, existing, rational, by_scipy):
    rng = np.random.default_rng(seed)
    base = tt.random_bspline(int(rng.integers(5, 9)), int(rng.integers(5, 9)), seed=rng,
                             rational=rational)
    knots = list(base.tmesh.s_knots if axis == 0 else base.tmesh.t_knots)
    value = interior_value(knots, rng, existing=existing)
    kw = {"st"[axis]: value}
    refined = (scipy_refine(base, axis, value) if by_scipy
               else tsplines.insert_knot_line(base, **kw).surface)
    before = refined.control_points.copy()
    res = remove_knot_line(refined, **kw)
    assert res.removable, res.reason
    assert np.array_equal(refined.control_points, before)  # input unchanged
    assert 0 <= res.deviation_bound <= 1e-13 * size(refined)  # an honest round-off bound
    n_line = (refined.tmesh.N if axis == 0 else refined.tmesh.M) - 3
    assert len(res.removed) == n_line and len(res.residue_terms) == n_line
    assert all(a.knots[axis] == value for a in res.removed)
    new = res.surface
    assert new.tmesh == base.tmesh
    S, T, h = grid_of(base)
    pts = sample(base, seed=seed)
    scale = size(base)
    assert np.abs(new.evaluate(pts) - scipy_eval(S, T, h, pts)).max() <= EXACT * scale
    assert np.abs(new.control_points - base.control_points).max() <= EXACT * scale
    assert np.abs(new.weights - base.weights).max() <= EXACT


@settings(max_examples=15)
@given(seed=st.integers(0, 10**6), axis=st.integers(0, 1), rational=st.booleans())
def test_original_line_is_refused(seed, axis, rational):
    rng = np.random.default_rng(seed)
    base = tt.random_bspline(int(rng.integers(6, 9)), int(rng.integers(6, 9)), seed=rng,
                             rational=rational)
    knots = base.tmesh.s_knots if axis == 0 else base.tmesh.t_knots
    value = sorted(set(knots[4:-4]))[int(rng.integers(len(set(knots[4:-4]))))]
    res = remove_knot_line(base, **{"st"[axis]: value})
    assert not res.removable
    assert res.surface is None
    assert "residue is not zero" in res.reason or "non-positive weight" in res.reason
    assert res.deviation_bound == np.inf
    # the same verdict wherever the model sits and whatever its unit
    for shift, scale in ((1e6, 1.0), (1e9, 1.0), (0.0, 1e-6), (0.0, 1e6)):
        again = remove_knot_line(moved(base, shift, scale), **{"st"[axis]: value})
        assert not again.removable, (shift, scale)


@pytest.mark.parametrize("shift,scale", [(1e6, 1.0), (1e9, 1.0), (0.0, 1e-6), (0.0, 1e6),
                                         (-1e6, 1e-3)])
@pytest.mark.parametrize("rational", [False, True])
def test_translated_and_rescaled_copies(shift, scale, rational):
    base = tt.random_bspline(7, 6, seed=3, rational=rational)
    value = F(1, 3) * base.tmesh.s_knots[-1]
    copy = moved(base, shift, scale)
    refined = tsplines.insert_knot_line(copy, s=value).surface
    res = remove_knot_line(refined, s=value)
    assert res.removable, res.reason
    pts = sample(base)
    spread = size(copy)
    assert np.abs(res.surface.evaluate(pts) - copy.evaluate(pts)).max() <= EXACT * spread \
        + 64 * np.spacing(abs(shift) + spread)


def test_repeated_knot_removes_one_copy():
    knots = [0, 0, 0, 0, 1, 2, 2, 3, 4, 4, 4, 4]  # 2 has multiplicity 2
    base = tsplines.TSpline.from_bspline(knots, knots, np.random.default_rng(2).random((8, 8, 3)))
    up = tsplines.insert_knot_line(base, t=2).surface  # multiplicity 3
    res = remove_knot_line(up, t=2)
    assert res.removable, res.reason
    assert res.surface.tmesh == base.tmesh
    assert {a.index[1] for a in res.removed} == {7}  # the last copy (indices 5, 6, 7)
    S, T, h = grid_of(base)
    pts = sample(base)
    assert np.abs(res.surface.evaluate(pts) - scipy_eval(S, T, h, pts)).max() <= EXACT * size(base)
    # multiplicity 2 of the original: not removable (random control points)
    assert not remove_knot_line(base, t=2).removable


@pytest.mark.parametrize("rational", [False, True])
def test_residue_terms_are_the_identity(rational):
    """old = new + sum_k R_k B_k (homogeneous), with R_k = sum rho_i P_i exactly."""
    for seed in range(20):  # a rational case whose new weights stay positive
        base = tt.random_bspline(7, 6, seed=seed, rational=rational, multiplicities=(1, 2))
        approx = remove_knot_line(base, s=base.tmesh.s_knots[5], tol=1e9)
        if approx.removable:
            break
    assert approx.removable, approx.reason
    res = remove_knot_line(base, s=base.tmesh.s_knots[5])
    assert not res.removable and len(res.residue_terms) == base.tmesh.N - 3
    h_old = base.homogeneous_control_points
    pts = sample(base, 300)
    # the residue functions, by the naive reference (one anchor surface per term)
    from reference import basis_1d
    extra = np.zeros((len(pts), base.dim + 1))
    for term in res.residue_terms:
        combo = sum(float(r) * h_old[k] for k, r in term.combination.items())
        assert np.allclose(combo, term.value, rtol=0, atol=1e-13 * np.abs(h_old).max())
        (_, s1), (_, t1) = base.domain
        bs = np.array([basis_1d(term.knots[0], p, float(s1))[0] for p in pts[:, 0]])
        bt = np.array([basis_1d(term.knots[1], p, float(t1))[0] for p in pts[:, 1]])
        extra += (bs * bt)[:, None] * term.value[None, :]
    new = approx.surface
    B_new = new.basis_matrix(pts, rational=False)
    B_old = base.basis_matrix(pts, rational=False)
    lhs = B_old @ h_old
    rhs = B_new @ new.homogeneous_control_points + extra
    assert np.abs(lhs - rhs).max() <= EXACT * np.abs(h_old).max() * 10


# ---------------------------------------------------------------------- approximate
@settings(max_examples=12)
@given(seed=st.integers(0, 10**6), axis=st.integers(0, 1), rational=st.booleans(),
       noise=st.sampled_from([1e-6, 1e-3, 1e-1]), shift=st.sampled_from([0.0, 1e3]),
       existing=st.booleans())
def test_deviation_bound_holds(seed, axis, rational, noise, shift, existing):
    """An inserted line, then the points perturbed: the bound is at least the measured
    deviation (dense sampling), and a tol just below the bound refuses."""
    rng = np.random.default_rng(seed)
    base = tt.random_bspline(int(rng.integers(5, 8)), int(rng.integers(5, 8)), seed=rng,
                             rational=rational)
    knots = list(base.tmesh.s_knots if axis == 0 else base.tmesh.t_knots)
    value = interior_value(knots, rng, existing=existing)  # multiplicity 1..3 after
    kw = {"st"[axis]: value}
    up = tsplines.insert_knot_line(moved(base, shift), **kw).surface
    spread = size(up)
    cp = up.control_points + rng.normal(size=up.control_points.shape) * noise * spread
    w = up.weights * (1 + rng.uniform(-noise, noise, size=len(up)) * rational) \
        if rational else None
    up = up.with_control_points(cp, w)
    res = remove_knot_line(up, **kw, tol=1e9)
    assert res.removable and 0 < res.deviation_bound < np.inf, res.reason
    pts = np.vstack([sample(up, 4000, seed=seed), tt.sample_params(up, 50, seed=1)])
    measured = np.linalg.norm(res.surface.evaluate(pts) - up.evaluate(pts), axis=1).max()
    assert res.deviation_bound >= measured
    tight = remove_knot_line(up, **kw, tol=res.deviation_bound * 0.999)
    assert not tight.removable and "exceeds tol" in tight.reason


# ---------------------------------------------------------------------- T-meshes
@pytest.mark.parametrize("seed,axis,rational", [(0, 0, False), (1, 1, True), (2, 0, True),
                                                 (3, 1, False), (60743, 1, True)])
def test_tmesh_general_path(seed, axis, rational):
    rng = np.random.default_rng(seed)
    base = tt.random_tspline(8, 8, seed=rng, removals=8, rational=rational)
    knots = list(base.tmesh.s_knots if axis == 0 else base.tmesh.t_knots)
    value = interior_value(knots, rng, existing=False)
    kw = {"st"[axis]: value}
    ins = tsplines.insert_knot_line(base, **kw)
    res = remove_knot_line(ins.surface, **kw)
    assert res.removable, res.reason
    if all(a.knots[axis] == value for a in ins.inserted + ins.added):
        assert res.surface.tmesh == base.tmesh  # else: the points refinement added stay
    pts = sample(base, 300, seed=seed)
    ref = reference_surface(base, pts)[0]
    assert np.abs(res.surface.evaluate(pts) - ref).max() <= EXACT * size(base)
    # every anchor of the line (the edit may take others with it: dangling stems)
    line = {a for a in ins.surface.anchors if a.knots[axis] == value}
    assert line <= set(res.removed)


def test_tmesh_original_line_refused_or_exact():
    """A complete line of a random T-spline: refused (random points), or, when removed,
    the surface is unchanged."""
    checked = 0
    for seed in range(6):
        base = tt.random_tspline(8, 8, seed=seed, removals=8)
        m = base.tmesh
        full = set(m.vertical[(m.vertical[:, 1] == 0) & (m.vertical[:, 2] == m.N), 0].tolist())
        for i in sorted(full):
            if 4 <= i <= m.M - 4:
                res = remove_knot_line(base, s=m.s_knots[i])
                checked += 1
                if res.removable:
                    pts = sample(base, 300)
                    assert np.abs(res.surface.evaluate(pts) - base.evaluate(pts)).max() \
                        <= EXACT * size(base)
                else:
                    assert res.reason
    assert checked


def test_keep_analysis_suitable():
    base = tt.random_bspline(7, 7, seed=4)
    up = tsplines.insert_knot_line(base, s=F(1, 3) * base.tmesh.s_knots[-1]).surface
    res = remove_knot_line(up, s=F(1, 3) * base.tmesh.s_knots[-1], keep_analysis_suitable=True)
    assert res.removable and res.surface.tmesh.is_analysis_suitable()
    found = 0
    for seed in range(12):
        t = tt.random_tspline(8, 8, seed=seed, removals=10)
        if not t.tmesh.is_analysis_suitable():
            continue
        value = interior_value(list(t.tmesh.s_knots), np.random.default_rng(seed), existing=False)
        up = tsplines.insert_knot_line(t, s=value).surface
        a = remove_knot_line(up, s=value)
        b = remove_knot_line(up, s=value, keep_analysis_suitable=True)
        if a.removable and up.tmesh.is_analysis_suitable():
            found += 1
            assert b.removable == a.surface.tmesh.is_analysis_suitable()
            if b.removable:
                assert b.surface.tmesh.is_analysis_suitable()
            else:
                assert "analysis-suitable" in b.reason
    assert found


# ---------------------------------------------------------------------- remove_many
def test_remove_many_accepts_a_whole_line():
    base = tt.random_bspline(6, 7, seed=8, rational=True)
    value = F(1, 5) * base.tmesh.t_knots[-1]
    up = tsplines.insert_knot_line(base, t=value).surface
    line = [a for a in up.anchors if a.knots[1] == value]
    many = tsplines.remove_many(up, line)
    one = remove_knot_line(up, t=value)
    assert many.removable and many.surface.tmesh == base.tmesh
    assert set(many.removed) == set(one.removed) == set(line)
    assert np.array_equal(many.surface.control_points, one.surface.control_points)
    # a part of the line is still a group removal (not the knot-line path)
    part = tsplines.remove_many(up, line[2:4])
    assert part.topology is None or "knot-line" not in part.topology


# ---------------------------------------------------------------------- against splinepy
def test_against_splinepy():
    """Our control points equal splinepy's remove_knots result wherever that result is
    right. splinepy 0.2.1 returns wrong control points (still [True]) on a spline fresh
    from its constructor (docs/removal.md); with the workaround used there it is right,
    but each of its results is still checked against scipy on 4 x 4 points of every cell
    first, and most must be right."""
    splinepy = pytest.importorskip("splinepy")
    agreed = tried = 0
    for seed in range(8):
        rng = np.random.default_rng(seed)
        n_u, n_v = int(rng.integers(6, 12)), int(rng.integers(6, 12))
        base = tt.random_bspline(n_u, n_v, seed=rng, multiplicities=(1,))
        value = interior_value(list(base.tmesh.s_knots), rng, existing=False)
        up = tsplines.insert_knot_line(base, s=value).surface
        ours = remove_knot_line(up, s=value).surface.control_points.reshape(n_u, n_v, -1)
        S, T, _ = grid_of(up)
        cp = np.ascontiguousarray(up.control_points.reshape(n_u + 1, n_v, -1)
                                  .transpose(1, 0, 2).reshape(-1, base.dim))
        S0, T0, h0 = grid_of(base)
        pts = cell_points(S0, T0)
        truth = scipy_eval(S0, T0, h0, pts)
        for _ in range(3):
            sp = splinepy.BSpline(degrees=[3, 3], knot_vectors=[S.tolist(), T.tolist()],
                                  control_points=cp.copy())
            # the workaround of docs/removal.md: a dummy knot in the other direction
            sp.insert_knots(1, [float((T[3] + T[4]) / 2)])
            sp.remove_knots(1, [float((T[3] + T[4]) / 2)], tolerance=1e-10)
            ok = sp.remove_knots(0, [float(value)], tolerance=1e-10)
            theirs = np.array(sp.control_points).reshape(n_v, n_u, -1).transpose(1, 0, 2)
            tried += 1
            if all(ok) and np.abs(NdBSpline((S0, T0), theirs, 3)(pts) - truth).max() \
                    <= EXACT * size(base):
                agreed += 1
                assert np.abs(ours - theirs).max() <= EXACT * size(base)
    assert agreed >= tried // 2, (agreed, tried)


# ---------------------------------------------------------------------- the round-off rule
def test_batch_roundoff_rule_is_the_rule():
    """residues_are_roundoff (one judge_many call for terms sharing coefficients) gives
    what the per-term rule of remove gives, on residues around the threshold, at
    several offsets and scales."""
    rng = np.random.default_rng(0)
    rho = [F(1), F(-3, 4), F(-1, 4), F(1, 6), F(-1, 6)]
    r = np.array([float(x) for x in rho])
    seen = set()
    for trial in range(30):
        offset, scale = rng.choice([0.0, 1e6, 1e9]), rng.choice([1e-6, 1.0, 1e6])
        x = offset + scale * rng.normal(size=(60, 3))
        w = rng.uniform(0.5, 2.0, size=60) if trial % 2 else np.ones(60)
        terms = []
        for b in range(12):
            pos = rng.choice(60, size=len(rho), replace=False)
            # make the combination vanish up to a random relative size
            miss = (r[:-1] * w[pos[:-1]]) @ x[pos[:-1]] / (-r[-1] * w[pos[-1]])
            x[pos[-1]] = miss * (1 + 10.0 ** rng.uniform(-17, -9))
            w[pos[-1]] = (r[:-1] @ w[pos[:-1]]) / -r[-1] if (r[:-1] @ w[pos[:-1]]) / -r[-1] > 0 \
                else w[pos[-1]]
            terms.append(ResidueTerm((b, b), ((), ()), dict(zip(pos.tolist(), rho)),
                                     np.zeros(4)))
        h = np.hstack([x * w[:, None], w[:, None]])
        zero, undecidable = residues_are_roundoff(terms, h)
        single = [_judge_term(t, h) for t in terms]
        assert np.array_equal(zero, [j.zero for j in single]), trial
        assert np.array_equal(undecidable, [j.undecidable for j in single]), trial
        seen |= set(zero.tolist())
    assert seen == {True, False}  # both verdicts occurred
    zero, undecidable = residues_are_roundoff([], np.zeros((1, 4)))
    assert zero.shape == undecidable.shape == (0,)


# ---------------------------------------------------------------------- errors
@pytest.fixture
def grid():
    return tt.random_bspline(7, 7, seed=11)


def test_errors(grid):
    S = grid.tmesh.s_knots
    inner = S[5]
    with pytest.raises(RemovalError, match="exactly one"):
        remove_knot_line(grid)
    with pytest.raises(RemovalError, match="exactly one"):
        remove_knot_line(grid, s=inner, t=inner)
    with pytest.raises(RemovalError, match="not a knot"):
        remove_knot_line(grid, s=(S[4] + S[5]) / 2 if S[4] != S[5] else (S[5] + S[6]) / 2)
    with pytest.raises(RemovalError, match="outside the domain"):
        remove_knot_line(grid, s=S[-1] + 1)
    with pytest.raises(RemovalError, match="domain boundary"):
        remove_knot_line(grid, t=0)
    with pytest.raises(RemovalError, match="domain boundary"):
        remove_knot_line(grid, s=S[-1])
    with pytest.raises(RemovalError, match="cannot read"):
        remove_knot_line(grid, s="one half")
    with pytest.raises(RemovalError, match="tol"):
        remove_knot_line(grid, s=inner, tol=-1)
    with pytest.raises(RemovalError, match="tol"):
        remove_knot_line(grid, s=inner, tol=float("nan"))
    with pytest.raises(RemovalError, match="keep_analysis_suitable"):
        remove_knot_line(grid, s=inner, keep_analysis_suitable="yes")


def test_values_in_every_form():
    base = tsplines.TSpline.from_bspline([0] * 4 + [1, 2, 3] + [4] * 4, [0] * 4 + [1, 2] + [3] * 4,
                                         np.random.default_rng(0).random((7, 6, 2)))
    up = tsplines.insert_knot_line(base, s=F(1, 2)).surface
    for v in (F(1, 2), 0.5, "1/2", "0.5", np.float64(0.5)):
        res = remove_knot_line(up, s=v)
        assert res.removable and res.surface.tmesh == base.tmesh, v
    up = tsplines.insert_knot_line(base, t=1).surface
    assert remove_knot_line(up, t=1).removable


def test_incomplete_line_is_refused():
    base = tt.random_bspline(8, 8, seed=2, multiplicities=(1,))
    m = base.tmesh
    i = 5
    cut = m.without_segments(vertical=[(i, 4, 5)])
    assert cut.is_valid()
    t = tsplines.TSpline(cut, np.random.default_rng(0).random((len(cut.anchor_indices), 3)))
    with pytest.raises(RemovalError, match=f"no complete index line.*column {i} covers"):
        remove_knot_line(t, s=m.s_knots[i])


def test_result_is_immutable_and_input_untouched(grid):
    up = tsplines.insert_knot_line(grid, s=F(1, 3)).surface
    mesh_before = up.tmesh
    cp = up.control_points.copy()
    res = remove_knot_line(up, s=F(1, 3))
    assert res.removable
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.removable = False  # type: ignore[misc]
    assert not res.surface.control_points.flags.writeable
    assert up.tmesh is mesh_before and np.array_equal(up.control_points, cp)


# ---------------------------------------------------------------------- CLI
def _cli(capsys, *args):
    from tsplines.cli import main
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_knot_line(tmp_path, capsys):
    pytest.importorskip("click")
    import json
    base = tt.random_bspline(6, 6, seed=9)
    up = tsplines.insert_knot_line(base, s=F(1, 2)).surface
    src = tmp_path / "up.json"
    tsplines.write(up, src)
    raw = src.read_bytes()
    out = tmp_path / "back.json"
    code, text, err = _cli(capsys, "remove", src, "--knot-line", "s=1/2", "-o", out)
    assert code == 0, err
    assert "removable: knot line s=1/2" in text and "wrote" in text
    back = tsplines.read(out)
    assert back.tmesh == base.tmesh
    assert np.abs(back.control_points - base.control_points).max() <= EXACT * size(base)
    assert src.read_bytes() == raw
    # JSON report; t= and a float spelling
    up_t = tsplines.insert_knot_line(base, t=F(1, 4)).surface
    tsplines.write(up_t, src)
    code, text, err = _cli(capsys, "remove", src, "--knot-line", "t=0.25", "--json")
    assert code == 0, err
    rep = json.loads(text)
    assert rep["removable"] and rep["knot_line"] == "t=1/4"
    assert len(rep["removed"]) == up_t.tmesh.M - 3
    assert rep["control_points_after"] == len(base)
    # not removable: exit 1 with the reason, nothing written
    tsplines.write(base, src)
    code, text, err = _cli(capsys, "remove", src, "--knot-line", f"s={base.tmesh.s_knots[5]}",
                           "-o", tmp_path / "no.json")
    assert code == 1 and "residue is not zero" in text and not (tmp_path / "no.json").exists()
    code, text, err = _cli(capsys, "remove", src, "--knot-line", "s=0")
    assert code == 1 and "domain boundary" in text


@pytest.mark.parametrize("args,where", [
    (["--knot-line", "u=1/2"], "s=VALUE"),
    (["--knot-line", "s="], "s=VALUE"),
    (["--knot-line", "s=abc"], "cannot read"),
    (["--knot-line", "s=1/3"], "no index line has the knot"),
    (["--knot-line", "s=1/2", "--anchor", "4,4"], "without --anchor"),
    (["--knot-line", "s=1/2", "--topology", "drop-stem"], "--topology"),
])
def test_cli_knot_line_usage_errors(tmp_path, capsys, args, where):
    pytest.importorskip("click")
    base = tt.random_bspline(6, 6, seed=9)
    src = tmp_path / "up.json"
    tsplines.write(tsplines.insert_knot_line(base, s=F(1, 2)).surface, src)
    code, text, err = _cli(capsys, "remove", src, *args)
    assert code == 2, (code, text, err)
    assert where in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
