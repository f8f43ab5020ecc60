"""The sample files of ``docs/cli.md`` and ``docs/tutorial.md``, written on demand.

``python -c "import tsplines; tsplines.io.write_examples('.')"`` writes, into a folder,

* the bundled examples (``tensor_grid.json``, ``t_junctions.json``, ...);
* ``grid6.json``: a 6 x 6 clamped bicubic B-spline on [0, 3]^2 (36 control points);
* ``refined.json``: ``grid6`` with the control point (s, t) = (3/2, 1) inserted (39);
* ``line5.json``: a 5 x 5 B-spline with the knot line s = 1/2 inserted (30 points, 5 of
  them removable);
* ``heights.npz``: MATLAB's ``peaks`` on a 30 x 30 grid of [0, 1]^2, heights normalised to
  [0, 1] (arrays ``x``, ``y``, ``z``; the ``peaks`` grid of ``bench/bench_approx.py``);
* ``patch.3dm``: ``grid6`` as one Rhino NURBS surface (only when rhino3dm is installed).
"""

from __future__ import annotations

import os
import shutil
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import WriteError

__all__ = ["sample", "write_examples"]


def _bspline(n: int):
    """A clamped bicubic B-spline with n x n control points on [0, n - 3]^2 (seed 0)."""
    from ..surface import TSpline
    knots = [0] * 4 + list(range(1, n - 3)) + [n - 3] * 4
    cp = np.random.default_rng(0).random((n, n, 3))
    return TSpline.from_bspline(knots, knots, cp)


def peaks_grid(n: int = 30):
    """``(x, y, z)``: MATLAB's peaks on an n x n grid of [0, 1]^2 (z[i, j] at x[i], y[j]),
    heights normalised to [0, 1]."""
    x = np.linspace(0.0, 1.0, n)
    y = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(6 * x - 3, 6 * y - 3, indexing="ij")
    z = (3 * (1 - X) ** 2 * np.exp(-X ** 2 - (Y + 1) ** 2)
         - 10 * (X / 5 - X ** 3 - Y ** 5) * np.exp(-X ** 2 - Y ** 2)
         - np.exp(-(X + 1) ** 2 - Y ** 2) / 3)
    return x, y, (z - z.min()) / (z.max() - z.min())


def sample(name: str):
    """One of the samples ``"grid6"``, ``"refined"``, ``"line5"`` as a :class:`TSpline`."""
    from ..refinement import insert, insert_knot_line
    if name == "grid6":
        return _bspline(6)
    if name == "refined":
        return insert(_bspline(6), Fraction(3, 2), 1).surface
    if name == "line5":
        return insert_knot_line(_bspline(5), s=Fraction(1, 2)).surface
    raise WriteError(f"no sample named {name!r} (available: grid6, refined, line5)")


def write_examples(folder=".") -> list[Path]:
    """Write the sample files (see the module docstring) into ``folder``.

    Existing files of the same names are replaced. Returns the paths written.

    Raises
    ------
    WriteError
        If ``folder`` is not an existing directory or a file cannot be written.
    """
    from . import example_names, example_path, write
    try:
        folder = Path(os.fspath(folder))
    except TypeError:
        raise WriteError(f"expected a folder path, got {type(folder).__name__}") from None
    if not folder.is_dir():
        raise WriteError(f"cannot write the examples: {folder} is not an existing directory")
    out = []
    for name in example_names():
        target = folder / f"{name}.json"
        try:
            shutil.copyfile(example_path(name), target)
        except OSError as exc:
            raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from None
        out.append(target)
    for name in ("grid6", "refined", "line5"):
        target = folder / f"{name}.json"
        write(sample(name), target, name=name)
        out.append(target)
    target = folder / "heights.npz"
    x, y, z = peaks_grid(30)
    try:
        with open(target, "wb") as fh:
            np.savez(fh, x=x, y=y, z=z)
    except OSError as exc:
        raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from None
    out.append(target)
    try:
        import rhino3dm  # noqa: F401
    except ImportError:
        return out
    from ..export.rhino import write_3dm
    write_3dm(sample("grid6"), folder / "patch.3dm", as_elements=False)
    out.append(folder / "patch.3dm")
    return out
