"""Knot inference by ray casting (docs/theory.md section 2): the one rule, in one place.

A *crossing table* of one ray direction is a sorted 1-D array of keys
``line * width + position``, one per index point that lies on a perpendicular edge
(closed segments), padded with two sentinels ``-2**62`` at the start and two ``2**62`` at
the end. Keys of one line are contiguous, so the lines a ray meets from a point are the
neighbours of the point's key in the table, as long as they stay on the line.

* :func:`quintuples` applies the rule row-wise to many points (a whole mesh's anchors,
  or the anchors an edit re-infers);
* :func:`walk` is the same rule for one ray, walking the table from the point; it can
  pass over lines that an edit session has changed (the session adds their own
  crossings, :class:`~tsplines.workspace.Workspace`).

A table is an ndarray or a :class:`~tsplines.rope.Rope` (both have ``searchsorted`` and
``take``). ``TMesh`` uses index keys (``width`` the number of lines across), the persistent
tables label keys (``width = 2**31``); positions come back in the table's own terms.
"""

from __future__ import annotations

import numpy as np

from .errors import TMeshError

SENTINEL = np.int64(1) << 62


def with_sentinels(keys: np.ndarray) -> np.ndarray:
    """The sorted unique ``keys`` of a crossing table with its two sentinels at each end."""
    big = np.array([SENTINEL, SENTINEL], dtype=np.int64)
    return np.concatenate([-big, np.asarray(keys, dtype=np.int64), big])


def quintuples(table, keys, line, width: int, pts, axis: str) -> np.ndarray:
    """Row-wise ray casting: for each query key ``line * width + pos`` (any order), the
    positions ``[p0, p1, pos, p3, p4]`` of the two lines met toward lower positions and
    the two toward higher ones, shape (n, 5).

    ``pts`` (the index points, for the message) and ``axis`` (``"s"`` or ``"t"``) only
    name a failure: a ray that meets fewer than two lines (only on an invalid mesh)
    raises :class:`~tsplines.errors.TMeshError`.
    """
    keys = np.asarray(keys, dtype=np.int64)
    lo = table.searchsorted(keys, side="left")
    r = lo + (table.take(lo) == keys)  # keys are unique in a table
    near = table.take(np.concatenate([lo - 2, lo - 1, r, r + 1])).reshape(4, -1)
    cand = np.stack([near[0], near[1], keys, near[2], near[3]], axis=1)
    pos = cand - np.asarray(line, dtype=np.int64)[:, None] * width
    ok = (pos >= 0) & (pos < width)
    if not ok.all():
        bad = int(np.flatnonzero(~ok.all(axis=1))[0])
        raise TMeshError(f"knot inference at index point {tuple(np.asarray(pts)[bad].tolist())}: "
                         f"a ray along {axis} meets fewer than two perpendicular lines")
    return pos


def walk(table, line: int, pos: int, width: int, step: int, count: int = 2,
         index_of=None, skip=()) -> list[int]:
    """One ray: the first ``count`` lines met from ``pos`` on ``line`` toward ``step``
    (+1: higher positions, -1: lower), nearest first.

    ``index_of`` maps a table position to the value returned (a dict; ``None``: the
    position itself); lines whose value is in ``skip`` are passed over. Fewer than
    ``count`` values come back when the ray leaves the line's crossings first.
    """
    base = line * width
    top = base + width
    key = base + pos
    side = "right" if step > 0 else "left"
    found: list[int] = []
    pieces = table.pieces if hasattr(table, "pieces") else (table,)
    # the table ends in sentinels, so a walk stops on the line. One piece (every table
    # of a constructed mesh) skips the piece-boundary checks of the general walk: about
    # 10% of a ray, the hot path of refinement
    if len(pieces) == 1:
        arr = pieces[0]
        p = int(arr.searchsorted(key, side=side)) - (step < 0)
        while len(found) < count:
            v = int(arr[p])
            if not base <= v < top:
                break
            p += step
            c = v - base if index_of is None else index_of[v - base]
            if c not in skip:
                found.append(c)
        return found
    k, off = table.cursor(key, side=side)
    arr = pieces[k]
    off -= step < 0
    while len(found) < count:
        if off < 0:
            k -= 1
            arr = pieces[k]
            off = len(arr) - 1
        elif off >= len(arr):
            k += 1
            arr = pieces[k]
            off = 0
        v = int(arr[off])
        if not base <= v < top:
            break
        off += step
        c = v - base if index_of is None else index_of[v - base]
        if c not in skip:
            found.append(c)
    return found
