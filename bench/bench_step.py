"""STEP export of the bundled examples: faces, file size, write time, and the largest
deviation of the file read back by OpenCascade (STEPControl_Reader) from
TSpline.evaluate, relative to the control points' bounding-box diagonal (each face
sampled on a 9 x 9 grid of its parameter rectangle). Needs ``tsplines[step]``.

    .venv/bin/python bench/bench_step.py     # a few seconds
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import tsplines  # noqa: E402
from tsplines.export.step import write_step  # noqa: E402
import scipy.sparse.csgraph  # noqa: E402,F401  (bezier loads it on first use: not in the timings)
from test_step import diagonal, face_error, read_back  # noqa: E402


def main() -> None:
    print("| example | faces | shells | file size | write (s) | read-back deviation / diagonal |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for name in tsplines.io.example_names():
            surface = tsplines.io.example(name)
            path = Path(folder) / f"{name}.step"
            t0 = time.perf_counter()
            count = write_step(surface, path)
            seconds = time.perf_counter() - t0
            faces, shells, _ = read_back(path)
            assert len(faces) == count
            err, _ = face_error(surface, faces, n=9)
            size = path.stat().st_size
            print(f"| {name} | {count} | {shells} | {size / 1024:.0f} KiB | {seconds:.2f} | "
                  f"{err / diagonal(surface):.1e} |")
    print(f"\nnumpy {np.__version__}, tsplines {tsplines.__version__}")


if __name__ == "__main__":
    main()
