"""Shared helpers of the benchmarks: timing, machine description, JSON-lines output,
and a fast builder of large valid T-meshes with many T-junctions.

Not part of the library and not collected by pytest (the test suite lives in ``tests/``).
"""

from __future__ import annotations

import gc
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

_JSON_SINKS: list = []


def add_json_sink(path: str | os.PathLike) -> None:
    """Also append every JSON record to ``path``."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    _JSON_SINKS.append(open(path, "a", encoding="utf-8"))


_RECORDS: list[str] = []


def emit(record: dict) -> None:
    """Keep one machine-readable record; :func:`print_json` prints them as JSON lines."""
    line = json.dumps(record, sort_keys=True, default=_jsonable)
    _RECORDS.append(line)
    for f in _JSON_SINKS:
        f.write(line + "\n")
        f.flush()


def print_json(bench: str) -> None:
    """Print (and forget) the records kept so far, one JSON object per line, after a
    record of the load average at the end (other processes on a shared machine)."""
    load = [round(x, 2) for x in os.getloadavg()]
    print(f"\n# load average at end {load}")
    emit({"bench": bench, "record": "end", "loadavg_at_end": load})
    print("\n# machine-readable summary (JSON lines)")
    for line in _RECORDS:
        print(line)
    _RECORDS.clear()


def _jsonable(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def timeit(fn, *, repeats: int = 7, warmup: int = 1, setup=None) -> dict:
    """Median (and min, max) wall time of ``fn()`` over ``repeats`` runs after ``warmup``.

    With ``setup``, ``fn(setup())`` is timed and ``setup()`` is not (e.g. to get a fresh,
    uncached object for every run).
    """
    def once():
        arg = setup() if setup is not None else None
        gc.collect()
        t0 = time.perf_counter()
        fn(arg) if setup is not None else fn()
        return time.perf_counter() - t0

    for _ in range(warmup):
        once()
    times = [once() for _ in range(repeats)]
    return {"median": statistics.median(times), "min": min(times), "max": max(times),
            "repeats": repeats}


def time_group(fns: dict, *, repeats: int = 7, warmup: int = 1) -> dict:
    """Like :func:`timeit` for several functions, interleaved round-robin (run 1 of each,
    then run 2 of each, ...), so that a slow phase of a shared machine hits all alike."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            gc.collect()
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: {"median": statistics.median(t), "min": min(t), "max": max(t),
                   "repeats": repeats} for name, t in times.items()}


def fmt_s(t: float) -> str:
    """A duration in convenient units."""
    if t >= 1:
        return f"{t:.3f} s"
    if t >= 1e-3:
        return f"{t * 1e3:.1f} ms"
    return f"{t * 1e6:.0f} us"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _ram_gib() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                return round(int(line.split()[1]) / 2 ** 20, 1)
    except OSError:
        pass
    return None


def _blas() -> str:
    try:
        cfg = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        return f"{cfg.get('name')} {cfg.get('version')} ({cfg.get('openblas configuration', '')})"
    except Exception:  # noqa: BLE001 - informational only
        return "unknown"


def _openblas_runtime() -> list[dict]:
    """Core type and thread count OpenBLAS chose at run time (numpy's and scipy's copies),
    read through ctypes from the already loaded libraries; empty if not found."""
    import ctypes
    import glob

    import scipy
    out = []
    where = ((Path(np.__file__).parent.parent / "numpy.libs", "libscipy_openblas64_*.so", "64_"),
             (Path(scipy.__file__).parent.parent / "scipy.libs", "libscipy_openblas-*.so", ""))
    for folder, pattern, suffix in where:
        for path in glob.glob(str(folder / pattern)):
            try:
                lib = ctypes.CDLL(path)
                core = getattr(lib, "scipy_openblas_get_corename" + suffix)
                core.restype = ctypes.c_char_p
                threads = getattr(lib, "scipy_openblas_get_num_threads" + suffix)
                threads.restype = ctypes.c_int
                out.append({"library": Path(path).name, "core": core().decode(),
                            "threads": int(threads())})
            except (OSError, AttributeError):
                continue
    return out


def machine() -> dict:
    """A description of the machine and the software stack."""
    import scipy
    info = {
        "cpu": _cpu_model(),
        "logical_cpus": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "ram_gib": _ram_gib(),
        "os": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numpy_blas": _blas(),
        "loadavg_at_start": [round(x, 2) for x in os.getloadavg()],
    }
    try:
        import splinepy
        import splinepy.settings
        info["splinepy"] = splinepy.__version__
        info["splinepy_NTHREADS_default"] = splinepy.settings.NTHREADS
    except ImportError:
        info["splinepy"] = None
    info["openblas_runtime"] = _openblas_runtime()
    for var in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                "MKL_NUM_THREADS"):
        info[var] = os.environ.get(var)
    try:
        from threadpoolctl import threadpool_info
        info["threadpools"] = [{k: d.get(k) for k in ("internal_api", "version",
                                                        "num_threads", "architecture")}
                               for d in threadpool_info()]
    except ImportError:
        info["threadpools"] = "threadpoolctl not installed"
    return info


def print_machine(bench: str) -> dict:
    info = machine()
    print(f"# machine: {info['cpu']}, {info['logical_cpus']} logical CPUs "
          f"({info['usable_cpus']} usable), {info['ram_gib']} GiB RAM")
    print(f"# python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, "
          f"splinepy {info.get('splinepy')}; numpy BLAS (build): {info['numpy_blas']}")
    print(f"# OPENBLAS_CORETYPE={info['OPENBLAS_CORETYPE']} "
          f"OPENBLAS_NUM_THREADS={info['OPENBLAS_NUM_THREADS']} "
          f"OMP_NUM_THREADS={info['OMP_NUM_THREADS']}; OpenBLAS at run time: "
          + (", ".join(f"{d['library']} core {d['core']} threads {d['threads']}"
                       for d in info["openblas_runtime"]) or "not found")
          + f"; load average at start {info['loadavg_at_start']}")
    emit({"bench": bench, "record": "machine", **info})
    return info


# ---------------------------------------------------------------------- test surfaces
def random_bspline(n_cp: int, seed: int, dim: int = 3):
    """A bicubic clamped B-spline with ``n_cp`` x ``n_cp`` control points: seeded random
    non-uniform interior knots on [0, 1] and normal random points; ``(ku, kv, cp)``, with
    ``cp`` of shape ``(n_cp, n_cp, dim)``. Needs numpy only (child processes that measure
    memory import nothing else)."""
    rng = np.random.default_rng(seed)
    knots = []
    for _ in range(2):
        while True:
            inner = np.sort(rng.random(n_cp - 4))
            if np.all(np.diff(inner) > 0) and inner[0] > 0:
                break
        knots.append(np.concatenate([np.zeros(4), inner, np.ones(4)]))
    return knots[0], knots[1], rng.normal(size=(n_cp, n_cp, dim))


# ---------------------------------------------------------------------- shared start-up
ROOT = Path(__file__).resolve().parent.parent


def source_state() -> dict:
    """Revision and uncommitted changes of the library (read-only git queries)."""
    def git(*args):
        try:
            return subprocess.run(["git", "-C", str(ROOT), *args], check=True,
                                  capture_output=True, text=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return None
    head = git("rev-parse", "--short", "HEAD")
    dirty = git("status", "--short", "--", "src/tsplines")
    info = {"head": head, "src_changes": dirty.splitlines() if dirty else []}
    print(f"# library: git HEAD {head}; uncommitted changes under src/tsplines: "
          + (", ".join(info["src_changes"]) if info["src_changes"] else "none"))
    return info


def add_common_options(ap) -> None:
    """``--seed`` and ``--json``, shared by the benchmarks."""
    ap.add_argument("--seed", type=int, default=20240611)
    ap.add_argument("--json", help="also append the JSON records to this file")


def begin(bench: str, args) -> float:
    """Start a benchmark run: the JSON sink of ``--json``, the machine and the library
    revision (printed and recorded). Returns the start time (``time.perf_counter``)."""
    if args.json:
        add_json_sink(args.json)
    t0 = time.perf_counter()
    print_machine(bench)
    emit({"bench": bench, "record": "source", **source_state()})
    return t0


# ---------------------------------------------------------------------- T-mesh builder
def _runs(mask: np.ndarray) -> np.ndarray:
    """Maximal runs of True per row of ``mask`` (lines x units): rows ``(line, a, b)``."""
    lines, units = mask.shape
    padded = np.zeros((lines, units + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    d = np.diff(padded, axis=1)
    sl, sa = np.nonzero(d == 1)
    el, eb = np.nonzero(d == -1)
    # both come in row-major order, so starts and ends pair up
    assert np.array_equal(sl, el)
    return np.stack([sl, sa, eb], axis=1).astype(np.int64)


def tjunction_mesh_arrays(side: int, *, margin: int = 6):
    """Segments of a T-mesh on a ``(side + 3) x (side + 3)`` cell index grid, so with
    about ``side**2`` anchors, half of whose interior points are T-junctions.

    Pattern, period 4 in both directions (offset ``margin`` from the frame): delete the
    vertical unit edges ``(4a+1, 4b..4b+1)`` and ``(4a+3, 4b..4b+1)`` and the horizontal
    unit edges ``(4b+3, 4a..4a+1)`` and ``(4b+3, 4a+2..4a+3)``. No two deleted edges share
    an end point and the merged cell pairs are disjoint, so every face is a rectangle, no
    edge dangles, and each end point of a deleted edge becomes a T-junction (of all four
    orientations). The frame and the zero-width boundary strips are untouched.

    Returns ``(S, T, horizontal, vertical)`` ready for :class:`tsplines.TMesh`.
    """
    m = n = side + 3
    vert = np.ones((m + 1, n), dtype=bool)   # vert[i, j]: unit (i, j..j+1)
    hor = np.ones((n + 1, m), dtype=bool)    # hor[j, i]: unit (j, i..i+1)
    lo, hi = margin, m - margin              # all touched points stay in [lo, hi]
    base = np.arange(lo, hi - 3, 4)
    a, b = np.meshgrid(base, base, indexing="ij")
    a, b = a.ravel(), b.ravel()
    for di in (1, 3):
        vert[a + di, b] = False
    for di in (0, 2):
        hor[b + 3, a + di] = False
    knots = [0, 0, 0] + list(range(0, m - 5)) + [m - 6] * 3
    assert len(knots) == m + 1
    return knots, knots, _runs(hor), _runs(vert)


def tjunction_mesh(side: int, *, margin: int = 6):
    """:func:`tjunction_mesh_arrays` as a :class:`tsplines.TMesh` (not validated)."""
    from tsplines import TMesh
    s, t, h, v = tjunction_mesh_arrays(side, margin=margin)
    return TMesh(s, t, h, v)


def brute_force_knot_indices(mesh, points) -> tuple[np.ndarray, np.ndarray]:
    """Knot inference by marching unit steps (primer section 2), for spot checks."""
    vunits = {(int(i), int(j0 + k)) for i, j0, j1 in mesh.vertical.tolist() for k in range(j1 - j0)}
    hunits = {(int(j), int(i0 + k)) for j, i0, i1 in mesh.horizontal.tolist() for k in range(i1 - i0)}

    def on_vertical(i, j):  # a vertical edge touches point (i, j) (closed segments)
        return (i, j) in vunits or (i, j - 1) in vunits

    def on_horizontal(i, j):
        return (j, i) in hunits or (j, i - 1) in hunits

    si, ti = [], []
    for i, j in np.asarray(points).tolist():
        right, left, up, down = [], [], [], []
        x = i
        while len(right) < 2 and x < mesh.M:
            x += 1
            if on_vertical(x, j):
                right.append(x)
        x = i
        while len(left) < 2 and x > 0:
            x -= 1
            if on_vertical(x, j):
                left.append(x)
        y = j
        while len(up) < 2 and y < mesh.N:
            y += 1
            if on_horizontal(i, y):
                up.append(y)
        y = j
        while len(down) < 2 and y > 0:
            y -= 1
            if on_horizontal(i, y):
                down.append(y)
        si.append([left[1], left[0], i, right[0], right[1]])
        ti.append([down[1], down[0], j, up[0], up[1]])
    return np.array(si), np.array(ti)
