"""Exact decisions anywhere: the same verdicts, removed sets and (relative) bounds when
the model is translated or its units change (tsplines.exactness, docs/theory.md)."""

from importlib.resources import files

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tsplines
from tsplines import remove, simplify
from tsplines.testing import sample_params

from test_simplify import refined_case

PLACEMENTS = [(1e3, 1.0), (1e6, 1.0), (1e9, 1.0), (1e12, 1.0), (0.0, 1e-12), (0.0, 1e-6),
              (0.0, 1e6), (0.0, 1e12), (-1e6, 1e3)]
EXAMPLES = ["tensor_grid", "t_junctions", "non_as", "rational", "paper_fig7"]


def placed(surface, shift, scale, axis=None):
    cp = np.array(surface.control_points) * scale
    if axis is None:
        cp = cp + shift
    else:
        cp[:, axis] += shift
    return surface.with_control_points(cp, surface.weights)


def size_of(surface) -> float:
    return float(np.linalg.norm(np.ptp(surface.control_points, axis=0)))


def resolution_of(surface) -> float:
    """The float spacing of the coordinates at the model's offset."""
    return float(np.spacing(np.abs(surface.control_points).max()))


def resolves(surface) -> bool:
    """The coordinates resolve the model finely enough for the verdicts to be the same as
    at the origin (the residues of these random models are far above 1e-6 of the size)."""
    return 1e4 * resolution_of(surface) <= 1e-6 * size_of(surface)


def moved(a, b, n=600) -> float:
    p = sample_params(a, n, seed=9)
    return float(np.abs(a.evaluate(p) - b.evaluate(p)).max())


@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10 ** 6), rational=st.booleans(),
       placement=st.sampled_from(PLACEMENTS))
def test_simplify_the_same_at_every_placement(seed, rational, placement):
    _, refined = refined_case(seed, k=3, rational=rational)
    at_origin = simplify(refined)
    shift, scale = placement
    model = placed(refined, shift, scale)
    res = simplify(model)
    size, resolution = size_of(model), resolution_of(model)
    # kept to 1e-12 of the size or to the coordinates' resolution, with an honest bound
    assert moved(model, res.surface) <= 1e-12 * size + 64 * resolution
    assert res.deviation_bound <= 1e-12 * size + 1e4 * resolution
    if resolves(model):
        assert res.surface.tmesh == at_origin.surface.tmesh
        assert len(res.removed) == len(at_origin.removed)
        # the same relative bound, up to the resolution (both are round-off)
        assert abs(res.deviation_bound / size - at_origin.deviation_bound / size_of(refined)) \
            <= 1e-13 + 1e4 * resolution / size
    else:  # coarse coordinates: refusals only ("cannot decide"), never an extra removal
        assert len(res.surface) >= len(at_origin.surface)


def _example(name):
    return tsplines.read(str(files("tsplines") / "examples" / f"{name}.json"))


@pytest.mark.parametrize("name", EXAMPLES)
@pytest.mark.parametrize("shift, scale, axis", [(1e6, 1.0, None), (1e9, 1.0, 0),
                                                (0.0, 1e-9, None), (1e4, 1e5, None)])
def test_bundled_examples_same_verdicts(name, shift, scale, axis):
    """``remove`` on (up to 16 of) the anchors of every bundled example gives the same
    verdicts and the same new meshes when the model is placed elsewhere."""
    surface = _example(name)
    model = placed(surface, shift, scale, axis)
    interior = [a for a in surface.anchors
                if 3 < a.index[0] < surface.tmesh.M - 3 and 3 < a.index[1] < surface.tmesh.N - 3]
    rng = np.random.default_rng(3)
    chosen = [interior[k] for k in rng.permutation(len(interior))[:16]]
    size, resolution = size_of(model), resolution_of(model)
    for anchor in chosen:
        ref = remove(surface, anchor.index)
        res = remove(model, anchor.index)
        assert res.removable == ref.removable, (anchor, res.reason, ref.reason)
        if res.removable:
            assert res.surface.tmesh == ref.surface.tmesh
            assert moved(model, res.surface, 300) <= 1e-12 * size + 64 * resolution


@pytest.mark.parametrize("name", ["tensor_grid", "rational"])
@pytest.mark.parametrize("shift, scale, axis", [(1e6, 1.0, 0), (1e6, 1.0, None),
                                                (0.0, 1e-10, None), (0.0, 1e10, None)])
def test_bundled_examples_simplify_the_same(name, shift, scale, axis):
    """The issue's cases: tensor_grid shifted by 1e6 removed 14 points instead of 6 and
    moved z by 1.2e-7; times 1e-10 it removed 24."""
    surface = _example(name)
    ref = simplify(surface)
    model = placed(surface, shift, scale, axis)
    res = simplify(model)
    assert res.surface.tmesh == ref.surface.tmesh
    assert moved(model, res.surface) <= 1e-12 * size_of(model) + 64 * resolution_of(model)
    assert res.deviation_bound >= 0


def test_one_huge_control_point_does_not_license_a_large_change():
    """One control point at 1e13, the others about 1: what is removed moves the surface by
    round-off of the local geometry, not by a fraction of its size."""
    surface = _example("tensor_grid")
    cp = np.array(surface.control_points)
    cp[len(cp) // 2] = [1e13, 1e13, 1e13]
    model = surface.with_control_points(cp, surface.weights)
    res = simplify(model)
    p = sample_params(model, 2000, seed=4)
    before, after = model.evaluate(p), res.surface.evaluate(p)
    local = np.abs(before).max(axis=1)  # the surface's own magnitude where it is sampled
    assert np.all(np.abs(before - after).max(axis=1) <= 1e-11 * np.maximum(local, 1.0) +
                  64 * np.spacing(local))


def test_inputs_unchanged():
    surface = _example("tensor_grid")
    model = placed(surface, 1e9, 1.0)
    cp = np.array(model.control_points)
    remove(model, model.anchors[len(model) // 2].index)
    simplify(model)
    assert np.array_equal(model.control_points, cp)


def test_typical_spread_one_residue_path_is_the_vectorised_one():
    """The single-residue path of the typical spread (plain Python for a few points) gives
    the vectorised path's value, repeated points (a zero median) included."""
    from tsplines import exactness as ex
    rng = np.random.default_rng(0)
    for m in (1, 2, 3, 5, 6, 16):
        for trial in range(20):
            x = rng.normal(size=(1, m, 3)) * rng.choice([1e-6, 1.0, 1e6])
            w = rng.uniform(0.5, 2.0, (1, m))
            if trial % 4 == 0:
                x[0, : m // 2 + 1] = x[0, 0]
            one = ex._typical_spread(x, w)
            two = ex._typical_spread(np.concatenate([x, x]), np.concatenate([w, w]))
            assert one.shape == (1,)
            assert one[0] == pytest.approx(two[0], rel=1e-14, abs=0)
