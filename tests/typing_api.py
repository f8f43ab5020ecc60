"""Type-checked use of the public API (mypy, ``[tool.mypy]`` in pyproject.toml; not run by
pytest): the annotations must admit these ordinary calls and give these result types."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

import tsplines
from tsplines import (Anchor, DeviationBound, Fit, Insertion, Removal, Simplification, TMesh,
                      TSpline)


def use_the_api() -> None:
    knots = [0, 0, 0, 0, 1, 2, 3, 3, 3, 3]
    cp = np.zeros((6, 6, 3))
    surface: TSpline = TSpline.from_bspline(knots, knots, cp)
    mesh: TMesh = surface.tmesh
    points: np.ndarray = surface.evaluate([[0.5, 1.5]])
    first: Anchor = surface.anchors[0]
    index: np.ndarray = mesh.anchor_indices
    ins: Insertion = tsplines.insert(surface, 1, Fraction(1, 2))
    ins_line: Insertion = tsplines.insert_knot_line(surface, s="1/3")
    res: Removal = tsplines.remove(ins.surface, ins.inserted[0], tol=None)
    many: Removal = tsplines.remove_many(ins.surface, [(4, 4), first], tol=1e-6)
    ok: bool = tsplines.is_removable(surface, (4, 4)) and res == many
    bound: DeviationBound = tsplines.deviation_bound(surface, ins_line.surface, region=(0, 1, 0, 1))
    simple: Simplification = tsplines.simplify(surface, tol=None)
    fitted: Fit = tsplines.fit(np.arange(6.0), np.arange(6.0), np.zeros((6, 6)), tol=1e-3)
    again: TSpline = tsplines.read("surface.json")
    tsplines.write(again, "copy.json")
    residue: np.ndarray = res.residue
    after: TSpline | None = res.surface
    print(points, index, ok, bound.bound, simple.removed, fitted.bound, residue, after)
