"""Top-down fitting (tsplines.fitting): the reference interpolant against scipy, the fit's
bound against dense measurement and deviation_bound, exact reproduction, re-fitting,
inputs unchanged, translated and scaled copies, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline, RectBivariateSpline

import tsplines
from tsplines import FitError, GeometryError, KnotError, TSpline
from tsplines.fitting import dense_deviation, fit, interpolate_grid, refit
from tsplines.testing import max_deviation


def peaks(x, y):
    return (3 * (1 - x) ** 2 * np.exp(-x ** 2 - (y + 1) ** 2)
            - 10 * (x / 5 - x ** 3 - y ** 5) * np.exp(-x ** 2 - y ** 2)
            - np.exp(-(x + 1) ** 2 - y ** 2) / 3)


def grid(n=12, m=None, offset=0.0, scale=1.0):
    m = n if m is None else m
    x = np.linspace(-3, 3, n)
    y = np.linspace(-3, 2, m)
    z = peaks(*np.meshgrid(x, y, indexing="ij"))
    z = (z - z.min()) / (z.max() - z.min())
    return x * scale, y * scale, z * scale + offset


def spread(surface):
    cp = surface.control_points
    return float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)))


# ---------------------------------------------------------------- the reference
@pytest.mark.parametrize("n, m", [(4, 4), (7, 11), (12, 12)])
def test_interpolate_grid_matches_scipy(n, m):
    x, y, z = grid(n, m)
    ref = interpolate_grid(x, y, z)
    assert len(ref) == n * m
    rng = np.random.default_rng(n * m)
    p = np.column_stack([rng.uniform(x[0], x[-1], 500), rng.uniform(y[0], y[-1], 500)])
    p = np.vstack([p, np.stack(np.meshgrid(x, y, indexing="ij"), -1).reshape(-1, 2)])
    got = ref.evaluate(p)
    tol = 1e-12 * spread(ref)
    # FITPACK's interpolating spline (s=0) is an independent oracle of the same spline
    oracle = RectBivariateSpline(x, y, z, kx=3, ky=3, s=0)
    np.testing.assert_allclose(got[:, 2], oracle.ev(p[:, 0], p[:, 1]), rtol=0, atol=tol)
    np.testing.assert_allclose(got[:, :2], p, rtol=0, atol=tol)  # x = s, y = t
    on_grid = ref.evaluate(np.stack(np.meshgrid(x, y, indexing="ij"), -1).reshape(-1, 2))
    np.testing.assert_allclose(on_grid[:, 2], z.reshape(-1), rtol=0, atol=tol)


@pytest.mark.parametrize("kw, error, fragment", [
    (dict(x=[0, 1, 2]), GeometryError, "at least 4"),
    (dict(x=[0, 1, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]), KnotError, "strictly increasing"),
    (dict(x=[0, 1, np.nan, 3, 4, 5, 6, 7, 8, 9, 10, 11]), KnotError, "not finite"),
    (dict(z=np.zeros((3, 3))), GeometryError, "shape"),
    (dict(z=np.full((12, 12), np.inf)), GeometryError, "not finite"),
])
def test_bad_grid(kw, error, fragment):
    x, y, z = grid(12)
    args = dict(x=x, y=y, z=z) | kw
    with pytest.raises(error, match=fragment):
        interpolate_grid(args["x"], args["y"], args["z"])
    with pytest.raises(error, match=fragment):
        fit(args["x"], args["y"], args["z"], tol=0.1)


@pytest.mark.parametrize("tol", [0, -1, np.nan, np.inf, "a", None, "1e-2", True])
def test_bad_tol(tol):
    x, y, z = grid(6)
    with pytest.raises(FitError, match="tol"):
        fit(x, y, z, tol=tol)


@pytest.mark.parametrize("kw", [dict(iterations=-1), dict(iterations=1.5), dict(max_rounds=0),
                                dict(fraction=0), dict(fraction=1.5), dict(final_fraction=True)])
def test_bad_options(kw):
    x, y, z = grid(6)
    with pytest.raises(tsplines.ParameterError):
        fit(x, y, z, tol=0.1, **kw)


def test_bad_call():
    x, y, z = grid(6)
    ref = interpolate_grid(x, y, z)
    with pytest.raises(FitError):
        fit(ref, y, tol=0.1)
    with pytest.raises(FitError):
        fit(x, tol=0.1)
    rational = ref.with_control_points(ref.control_points, np.linspace(1, 2, len(ref)))
    with pytest.raises(FitError, match="polynomial"):
        fit(rational, tol=0.1)


# ---------------------------------------------------------------- the fit
@pytest.mark.parametrize("tol", [1e-1, 1e-2, 1e-3])
def test_fit_within_tol_and_bound_holds(tol):
    x, y, z = grid(16, 14)
    f = fit(x, y, z, tol=tol)
    assert f.within_tol and f.bound <= tol
    assert f.max_deviation <= f.bound
    measured, _ = max_deviation(f.reference, f.surface)
    assert measured <= f.bound
    assert tsplines.deviation_bound(f.reference, f.surface).bound >= measured
    assert len(f.surface) < len(f.reference)
    assert f.surface.tmesh.is_analysis_suitable()
    # every knot of the result is a knot of the reference
    assert set(f.surface.tmesh.s_knots) <= set(f.reference.tmesh.s_knots)
    assert set(f.surface.tmesh.t_knots) <= set(f.reference.tmesh.t_knots)


def test_fit_bound_is_tight():
    x, y, z = grid(20)
    f = fit(x, y, z, tol=1e-2)
    assert f.max_deviation <= f.bound <= 2 * f.max_deviation


@settings(max_examples=12)
@given(n=st.integers(4, 9), m=st.integers(4, 9), seed=st.integers(0, 10 ** 6),
       tol=st.sampled_from([3e-1, 1e-1, 3e-2, 1e-2]))
def test_fit_random_grids(n, m, seed, tol):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.2, 1.0, n))
    y = np.cumsum(rng.uniform(0.2, 1.0, m))
    z = rng.random((n, m))
    f = fit(x, y, z, tol=tol)
    assert f.bound <= tol
    measured, _ = max_deviation(f.reference, f.surface, n=61)
    assert max(measured, f.max_deviation) <= f.bound


def bspline_grid(interior_x, interior_y, n=13, seed=0):
    """Samples on a grid of a random B-spline whose knots are among the interpolating
    spline's (so the interpolant is that B-spline)."""
    x = np.linspace(0, 1, n)
    tx = np.r_[[0.0] * 4, x[interior_x], [1.0] * 4]
    ty = np.r_[[0.0] * 4, x[interior_y], [1.0] * 4]
    c = np.random.default_rng(seed).random((len(tx) - 4, len(ty) - 4))
    bx = BSpline.design_matrix(x, tx, 3).toarray()
    by = BSpline.design_matrix(x, ty, 3).toarray()
    z = bx @ c @ by.T
    return x, x.copy(), z, (len(tx) - 4) * (len(ty) - 4)


@pytest.mark.parametrize("interior_x, interior_y", [([], []), ([6], [6]), ([3, 6, 9], [6])])
def test_fit_reproduces_a_bspline(interior_x, interior_y):
    x, y, z, count = bspline_grid(interior_x, interior_y)
    f = fit(x, y, z, tol=1e-11)
    assert f.bound <= 1e-11
    got = f.surface.evaluate(np.stack(np.meshgrid(x, y, indexing="ij"), -1).reshape(-1, 2))
    np.testing.assert_allclose(got[:, 2], z.reshape(-1), rtol=0, atol=1e-12 * spread(f.reference))
    np.testing.assert_allclose(got[:, :2], np.stack(np.meshgrid(x, y, indexing="ij"), -1)
                               .reshape(-1, 2), rtol=0, atol=1e-12 * spread(f.reference))
    assert len(f.surface) <= count or len(f.surface) < len(f.reference)
    if not interior_x:
        assert len(f.surface) == 16  # one Bezier patch: found in the first round


def test_fit_of_a_surface_and_inputs_unchanged():
    x, y, z = grid(10)
    keep = (x.copy(), y.copy(), z.copy())
    f = fit(x, y, z, tol=1e-2)
    for a, b in zip((x, y, z), keep):
        np.testing.assert_array_equal(a, b)
    ref = f.reference
    mesh, cp = ref.tmesh, ref.control_points.copy()
    g = fit(ref, tol=1e-2)
    assert ref.tmesh == mesh
    np.testing.assert_array_equal(ref.control_points, cp)
    assert len(g.surface) == len(f.surface) and g.bound == pytest.approx(f.bound, rel=1e-9)


@pytest.mark.parametrize("offset, scale", [(1e6, 1.0), (1e9, 1.0), (0.0, 1e-6), (0.0, 1e6)])
def test_translated_and_scaled_copies(offset, scale):
    x, y, z = grid(14)
    base = fit(x, y, z, tol=1e-2)
    xs, ys, zs = grid(14, offset=offset, scale=scale)
    f = fit(xs, ys, zs, tol=1e-2 * scale)
    assert len(f.surface) == len(base.surface)
    assert f.bound <= 1e-2 * scale
    assert f.bound == pytest.approx(base.bound * scale, rel=1e-3)
    assert f.max_deviation <= f.bound


def test_progress_and_rounds():
    x, y, z = grid(12)
    seen = []
    f = fit(x, y, z, tol=1e-2, progress=seen.append)
    assert seen == list(f.rounds) and seen[0].control_points == 16
    assert seen[-1].bound >= f.bound - 1e-15


# ---------------------------------------------------------------- re-fitting
def test_refit_never_increases_the_bound():
    x, y, z = grid(12)
    f = fit(x, y, z, tol=1e-2)
    full = f.full_surface
    rng = np.random.default_rng(3)
    for k in range(4):
        noisy = full.with_control_points(full.control_points
                                         + 1e-2 * k * rng.normal(size=full.control_points.shape))
        before, _ = max_deviation(f.reference, noisy)
        r = refit(noisy, f.reference)
        after = dense_deviation(f.reference, r.surface)
        assert r.bound <= r.bound_before
        assert after <= r.bound and before <= r.bound_before
        if not r.improved:
            assert r.surface is noisy
    # an exact surface stays (nothing to gain)
    same = refit(f.reference, f.reference)
    assert same.bound <= same.bound_before
    assert dense_deviation(f.reference, same.surface) <= 1e-12 * spread(f.reference)


# ---------------------------------------------------------------- command line
def test_cli_fit_grid_and_surface(tmp_path, capsys):
    import json

    from tsplines.cli import main
    x, y, z = grid(12)
    np.savez(tmp_path / "h.npz", x=x, y=y, z=z)
    code = main(["fit", str(tmp_path / "h.npz"), "--tol", "0.01", "-o", str(tmp_path / "f.json"),
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["within_tol"] and out["control_points_reference"] == 144
    assert out["max_deviation"] <= out["bound"] <= 0.01
    fitted = tsplines.read(tmp_path / "f.json")
    assert len(fitted) == out["control_points"] < 144
    ref = interpolate_grid(x, y, z)
    assert max_deviation(ref, fitted)[0] <= out["bound"]
    tsplines.write(ref, tmp_path / "ref.json")
    code = main(["fit", str(tmp_path / "ref.json"), "--tol", "0.01", "-o",
                 str(tmp_path / "g.json")])
    text = capsys.readouterr().out
    assert code == 0 and "deviation bound" in text and "measured maximum" in text
    np.savez(tmp_path / "bad.npz", x=x, y=y)
    code = main(["fit", str(tmp_path / "bad.npz"), "--tol", "0.01", "-o", str(tmp_path / "b.json")])
    err = capsys.readouterr().err
    assert code == 2 and "missing z" in err and not (tmp_path / "b.json").exists()
    code = main(["fit", str(tmp_path / "h.npz"), "--tol", "-1", "-o", str(tmp_path / "b.json")])
    assert code == 2 and "tol" in capsys.readouterr().err


# ---------------------------------------------------------------- the coarse system
def _dense_lsq(E, target, weights=None):
    """Oracle: dense least squares of the full extraction (numpy lstsq, no normal equations)."""
    sw = np.ones(E.shape[0]) if weights is None else np.sqrt(weights.reshape(-1))
    c = np.linalg.lstsq(E.toarray() * sw[:, None], target * sw[:, None], rcond=None)[0]
    return c, E @ c - target


@settings(max_examples=8, derandomize=True, deadline=None)
@given(seed=st.integers(0, 10 ** 6), rounds=st.integers(1, 6),
       mult=st.sampled_from([(1,), (1, 1, 2), (1, 2, 3)]))
def test_coarse_system_matches_dense_least_squares(seed, rounds, mult):
    """The normal equations on coarse cells (restricted to the reference's cells) have the
    minimiser of the full extraction's least squares, plain and weighted."""
    from tsplines.extraction import build_extraction
    from tsplines.fitting import _Cells, _fit_points, _System
    from tsplines.testing import random_bspline
    ref = random_bspline(9, 8, seed=seed, multiplicities=mult)
    f = fit(ref, tol=1e-9, max_rounds=rounds, iterations=0, measure=False)
    mesh = f.full_surface.tmesh
    cells = _Cells(ref)
    system = _System(cells, mesh)
    E = build_extraction(mesh.s_knots, mesh.t_knots, *mesh.anchor_knot_indices).matrix
    scale = float(np.abs(cells.target).max())
    w = np.random.default_rng(seed).uniform(1e-3, 1.0, (len(system.Ru), len(system.Rv), 4, 4))
    for weights in (None, w):
        c = system.solve(weights)
        _, r_ref = _dense_lsq(E, cells.target, weights)
        res = system.residual(c).reshape(-1, cells.target.shape[1])
        # the coarse residual is the full extraction's, and the minimiser is the oracle's
        # (normal equations: the condition number squared, hence 1e-9 and not 1e-12)
        np.testing.assert_allclose(res, E @ c - cells.target, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(res, r_ref, rtol=0, atol=1e-9 * scale)
    # Lawson keeps its best iterate: never worse than plain least squares
    lsq = _fit_points(system, 0)[2].max()
    assert _fit_points(system, 10)[2].max() <= lsq


@settings(max_examples=6, derandomize=True, deadline=None)
@given(seed=st.integers(0, 10 ** 6), rounds=st.integers(2, 6),
       tol=st.sampled_from([1e-1, 3e-2, 1e-2]))
def test_fit_of_random_tsplines(seed, rounds, tol):
    """fit(surface) of a random polynomial T-spline that is not a tensor grid (an
    analysis-suitable mesh of an early fit round, random control points): the bound
    holds against dense measurement and deviation_bound, within tol."""
    from tsplines.testing import random_bspline
    rng = np.random.default_rng(seed)
    base = random_bspline(10, 9, seed=seed)
    mesh = fit(base, tol=1e-9, max_rounds=rounds, iterations=0, measure=False) \
        .full_surface.tmesh
    ref = TSpline(mesh, rng.normal(size=(len(mesh.anchor_indices), 3)))
    keep = ref.control_points.copy()
    f = fit(ref, tol=tol * spread(ref))
    np.testing.assert_array_equal(ref.control_points, keep)
    assert f.bound <= tol * spread(ref)
    measured, _ = max_deviation(ref, f.surface, n=81)
    assert max(measured, f.max_deviation) <= f.bound
    assert tsplines.deviation_bound(ref, f.surface).bound >= measured


def test_coarsening_takes_points_away_within_tol():
    x, y, z = grid(20)
    plain = fit(x, y, z, tol=1e-3, coarsen=False)
    f = fit(x, y, z, tol=1e-3)
    assert len(f.surface) < len(plain.surface)  # 291 against 304
    for g in (plain, f):
        assert g.max_deviation <= g.bound <= 1e-3
        assert g.surface.tmesh.is_analysis_suitable()
    assert len(f.rounds) == len(plain.rounds) + 1  # the coarsening round
    assert f.rounds[-1].control_points == len(f.surface)
    with pytest.raises(tsplines.errors.ParameterError, match="coarsen"):
        fit(x, y, z, tol=1e-3, coarsen=1)
