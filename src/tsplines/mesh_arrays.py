"""Array primitives of an index-space T-mesh, shared by :class:`~tsplines.tmesh.TMesh`
and its persistent tables (:mod:`tsplines.tables`): the unit edges of segments, the
point pass (the edge bits of every index point, docs/theory.md section 1), sorted-key
windows for local edits, and the anchor splice of an edit. Both the mesh and its tables
import them from here, so neither needs the other's module for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validity import DOWN, LEFT, RIGHT, UP

_KEY = np.int64(1) << 30  # packs (line, pos) into one sortable int64 key


def unit_edges(segs: np.ndarray) -> np.ndarray:
    """Unit segments ``(line, pos)`` (from ``pos`` to ``pos + 1``) of segments, sorted, unique."""
    if len(segs) == 0:
        return np.empty((0, 2), dtype=np.int64)
    lengths = segs[:, 2] - segs[:, 1]
    line = np.repeat(segs[:, 0], lengths)
    start = np.repeat(segs[:, 1], lengths)
    offs = np.arange(lengths.sum()) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    # sort and drop repeats: np.unique (hash based in numpy 2.4) is ~50x slower here
    keys = np.sort((line + _KEY) * (2 * _KEY) + (start + offs + _KEY))
    keys = keys[np.r_[True, keys[1:] != keys[:-1]]]
    return np.stack([keys // (2 * _KEY) - _KEY, keys % (2 * _KEY) - _KEY], axis=1)


def maximal_segments(segs: np.ndarray) -> np.ndarray:
    """The maximal segments ``(line, a, b)``, sorted, covering the same unit edges as the
    segments ``segs`` (k, 3), indices in ``(-2**30, 2**30)``: overlapping and touching
    segments of a line are merged, and those with ``a >= b`` (no unit edge) dropped.
    Equal to merging :func:`unit_edges`, in time O(k log k) instead of O(unit edges)."""
    segs = np.asarray(segs, dtype=np.int64).reshape(-1, 3)
    segs = segs[segs[:, 1] < segs[:, 2]]
    if len(segs) == 0:
        return np.empty((0, 3), dtype=np.int64)
    segs = segs[np.lexsort((segs[:, 1], segs[:, 0]))]
    line, a, b = segs[:, 0], segs[:, 1], segs[:, 2]
    # the largest end so far within each line: the lines are sorted, so one running
    # maximum of (line, end) packed into a key gives it
    base = (line + _KEY) * (2 * _KEY) + _KEY
    reach = np.maximum.accumulate(base + b) - base
    start = np.ones(len(segs), dtype=bool)
    start[1:] = (line[1:] != line[:-1]) | (a[1:] > reach[:-1])
    first = np.flatnonzero(start)
    return np.stack([line[first], a[first], np.maximum.reduceat(b, first)], axis=1)


DENSE = 4  # point_flags uses a dense grid when it has at most this many points per unit edge


def flag_grid(m: int, n: int, h: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """The edge bits of every index point as a dense (m + 1, n + 1) int8 grid ``[i, j]``
    of the segments ``h``, ``v`` (sorted, inside the range), or None when the grid would
    have more than :data:`DENSE` points per unit edge or segments of one line overlap or
    touch (then sort, :func:`point_flags`)."""
    m1, n1 = m + 1, n + 1
    units = int((h[:, 2] - h[:, 1]).sum() + (v[:, 2] - v[:, 1]).sum())
    if m1 * n1 > DENSE * (units + 1):
        return None
    for segs in (h, v):  # the coverage below needs segments that neither overlap nor touch
        if ((segs[1:, 0] == segs[:-1, 0]) & (segs[1:, 1] <= segs[:-1, 2])).any():
            return None
    grid = np.zeros((m1, n1), dtype=np.int8)
    # no index repeats below: segments of one line neither overlap nor touch
    d = np.zeros((m1 + 1, n1), dtype=np.int8)
    d[h[:, 1], h[:, 0]] = 1
    d[h[:, 2], h[:, 0]] = -1
    cover = np.cumsum(d, axis=0, dtype=np.int8)[:m]  # unit (i, j)-(i+1, j) on an edge
    grid[:m] |= cover * np.int8(RIGHT)
    grid[1:] |= cover * np.int8(LEFT)
    d = np.zeros((m1, n1 + 1), dtype=np.int8)
    d[v[:, 0], v[:, 1]] = 1
    d[v[:, 0], v[:, 2]] = -1
    cover = np.cumsum(d, axis=1, dtype=np.int8)[:, :n]
    grid[:, :n] |= cover * np.int8(UP)
    grid[:, 1:] |= cover * np.int8(DOWN)
    return grid


def point_flags(m: int, n: int, h: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every index point touched by an edge of the maximal segments ``h``, ``v`` (inside
    ``[0, m] x [0, n]``) and its edge bits: sorted keys ``i * (n + 1) + j`` and bits
    (int8). One vectorised pass: :func:`flag_grid` when it is dense enough (time and
    memory O(edges)), else by sorting the unit edges' ends."""
    grid = flag_grid(m, n, h, v)
    if grid is not None:
        flat = grid.ravel()
        keys = np.flatnonzero(flat)
        return keys, flat[keys]
    n1 = n + 1
    hu, vu = unit_edges(h), unit_edges(v)
    # horizontal unit (j, i): RIGHT at (i, j), LEFT at (i+1, j)
    # vertical unit (i, j): UP at (i, j), DOWN at (i, j+1)
    keys = np.concatenate([hu[:, 1] * n1 + hu[:, 0], (hu[:, 1] + 1) * n1 + hu[:, 0],
                           vu[:, 0] * n1 + vu[:, 1], vu[:, 0] * n1 + vu[:, 1] + 1])
    bits = np.concatenate([np.full(len(hu), RIGHT), np.full(len(hu), LEFT),
                           np.full(len(vu), UP), np.full(len(vu), DOWN)]).astype(np.int8)
    if len(keys):
        order = np.argsort(keys, kind="stable")
        keys, bits = keys[order], bits[order]
        first = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]])
        keys, bits = keys[first], np.bitwise_or.reduceat(bits, first)
    return keys, bits


def locate_sorted(keys, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insertion positions of the sorted ``query`` in the sorted ``keys`` (an ndarray or
    a :class:`~tsplines.rope.Rope`) and whether each is present there."""
    pos = keys.searchsorted(query)
    if not len(keys):
        return pos, np.zeros(len(query), dtype=bool)
    return pos, (pos < len(keys)) & (keys.take(np.minimum(pos, len(keys) - 1)) == query)


def patch_window(keys, upd, pos, hit, keep, *columns):
    """Edit of the sorted ``keys``: the entries ``upd`` (sorted, located by ``pos`` and
    ``hit``) are deleted, then ``upd[keep]`` are put back; each ``(old, new)`` column pair
    gets the same edit, ``new`` holding the values of the ``upd`` entries (``old=None``
    stands for the positions ``0, 1, ...`` of ``keys``).

    Returns ``(lo, hi, windows)``: the edit replaces ``keys[lo:hi]`` (and the same rows of
    the columns) by ``windows[0]`` (and ``windows[1:]``). Only the window is computed.
    """
    if not len(upd):
        return 0, 0, [keys[:0]] + [keys[:0] if old is None else old[:0] for old, _ in columns]
    lo, hi = int(pos[0]), int(pos[-1] + hit[-1])
    stay = np.ones(hi - lo, dtype=bool)
    stay[pos[hit] - lo] = False
    at = (pos - lo - (np.cumsum(hit) - hit))[keep]  # positions after the deletions
    out = [np.insert(keys[lo:hi][stay], at, upd[keep])]
    for old, new in columns:
        old_win = np.arange(lo, hi) if old is None else old[lo:hi]  # None: the positions
        out.append(np.insert(old_win[stay], at, new[keep], axis=0))
    return lo, hi, out


@dataclass(frozen=True)
class AnchorSplice:
    """How the anchor list of an edited mesh follows from the base mesh's: base positions
    ``lo:hi`` are replaced by ``len(window)`` anchors whose base positions are ``window``
    (-1 for an anchor the edit created); every other anchor keeps its place (shifted by
    :attr:`shift` after the window). Internal: lets local edits copy arrays in blocks."""

    lo: int
    hi: int
    window: np.ndarray
    n_base: int

    @property
    def shift(self) -> int:
        return len(self.window) - (self.hi - self.lo)

    @property
    def n_new(self) -> int:
        return self.n_base + self.shift

    def new_positions(self, base_positions) -> np.ndarray:
        """New position of each base position (-1 for an anchor that is gone)."""
        p = np.asarray(base_positions, dtype=np.int64)
        out = np.where(p < self.lo, p, p + self.shift)
        inside = (p >= self.lo) & (p < self.hi)
        if inside.any():
            inv = np.full(self.hi - self.lo, -1, dtype=np.int64)
            kept = self.window >= 0
            inv[self.window[kept] - self.lo] = self.lo + np.flatnonzero(kept)
            out[inside] = inv[p[inside] - self.lo]
        return out

    def origins(self, a: int, b: int) -> np.ndarray:
        """Base positions of the new anchors ``a:b`` (-1 for new ones); ``a <= lo`` and
        ``b >= lo + len(window)``."""
        return np.concatenate([np.arange(a, self.lo), self.window,
                               np.arange(self.hi, b - self.shift)])

    def origin(self) -> np.ndarray:
        """Base position of every new anchor (-1 for new ones)."""
        return self.origins(0, self.n_new)

    @classmethod
    def identity(cls, n: int) -> "AnchorSplice":
        return cls(0, 0, np.empty(0, dtype=np.int64), n)
