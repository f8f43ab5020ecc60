"""Persistent arrays for local edits: a :class:`Rope` is an immutable array made of pieces.

A local edit of a large mesh replaces a few rows of its tables. Copying whole arrays for
that makes every edit cost the mesh size; a rope instead shares the untouched pieces with
the array it came from and copies only the window it replaces, so an edit costs its
window plus the number of pieces. When the pieces get too many, the rope is compacted
into one array (an occasional full copy, amortised over many edits).

A piece may be *deferred* (:class:`Deferred`): its rows are computed when first read
and then kept, by every rope that shares the piece. The persistent tables use this for
the knot quintuples of a large mesh, which a local query needs only near the edit.

Internal: the mesh and surface keep their public arrays as plain read-only ndarrays and
build them from ropes on first use.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right

import numpy as np

from .errors import InternalError

MAX_PIECES = 256  # compaction bound: an edit copies at most this many piece references
SMALL = 4096  # rows: a rope this short stays one piece (a copy is cheaper than pieces)


class Deferred:
    """A rope piece of ``n`` rows computed by ``fill()`` on first read (then kept, and
    ``fill`` dropped). ``fill`` must give the same rows whenever it is called."""

    __slots__ = ("n", "_fill", "_value")

    def __init__(self, n: int, fill):
        self.n, self._fill, self._value = n, fill, None

    def __len__(self) -> int:
        return self.n

    def value(self) -> np.ndarray:
        if self._value is None:
            out = np.asarray(self._fill())
            if len(out) != self.n:
                raise InternalError(f"a deferred piece of {self.n} rows filled {len(out)}")
            out.flags.writeable = False
            self._value, self._fill = out, None
        return self._value


def _data(piece) -> np.ndarray:
    return piece.value() if type(piece) is Deferred else piece


class Rope:
    """An immutable array of rows stored as pieces (read-only ndarrays of one dtype and
    trailing shape). Positions are global row positions ``0 .. len - 1``."""

    __slots__ = ("pieces", "starts", "_starts", "_heads", "_array", "_empty")

    def __init__(self, pieces, empty: np.ndarray):
        self.pieces = tuple(p for p in pieces if len(p))
        self._empty = empty
        lengths = [len(p) for p in self.pieces]
        self.starts = [0]
        for n in lengths:
            self.starts.append(self.starts[-1] + n)
        self._heads = None
        self._starts = None
        self._array = None
        if len(self.pieces) == 1 and type(self.pieces[0]) is not Deferred:
            self._array = self.pieces[0]

    @classmethod
    def _assembled(cls, pieces: tuple, starts: list, empty: np.ndarray) -> "Rope":
        """A rope of non-empty ``pieces`` whose bounds ``starts`` are known (a splice)."""
        self = cls.__new__(cls)
        self.pieces, self.starts, self._empty = pieces, starts, empty
        self._heads = self._starts = self._array = None
        if len(pieces) == 1 and type(pieces[0]) is not Deferred:
            self._array = pieces[0]
        return self

    @classmethod
    def of(cls, array, *, share: bool = False) -> "Rope":
        """A one-piece rope; ``share=True`` adopts ``array`` without a copy (the caller
        never writes to it again)."""
        a = np.asarray(array)
        if a.flags.writeable and not share:
            a = a.copy()
            a.flags.writeable = False
        return cls((a,), a[:0])

    @classmethod
    def deferred(cls, n: int, block: int, fill, empty: np.ndarray) -> "Rope":
        """A rope of ``n`` rows in deferred pieces of ``block`` rows: ``fill(lo, hi)`` gives
        rows ``lo:hi`` (``empty``: a zero-row array of the rows' dtype and shape)."""
        pieces = [Deferred(min(lo + block, n) - lo, lambda lo=lo: fill(lo, min(lo + block, n)))
                  for lo in range(0, n, block)]
        return cls(pieces, empty)

    def n_deferred(self) -> int:
        """Number of pieces not computed yet."""
        return sum(type(p) is Deferred and p._value is None for p in self.pieces)

    def __len__(self) -> int:
        return self.starts[-1]

    @property
    def row_shape(self) -> tuple[int, ...]:
        return self._empty.shape[1:]

    @property
    def n_pieces(self) -> int:
        return len(self.pieces)

    def array(self) -> np.ndarray:
        """All rows as one read-only array (built once)."""
        if self._array is None:
            out = (np.concatenate([_data(p) for p in self.pieces]) if self.pieces
                   else self._empty.copy())
            out.flags.writeable = False
            # the same rows, now in one piece (readers walking pieces see one)
            self.pieces, self.starts = ((out,) if len(out) else ()), [0, len(out)]
            self._starts = self._heads = None
            self._array = out
        return self._array

    # ------------------------------------------------------------------ reading
    def _piece(self, p: int) -> int:
        return bisect_right(self.starts, p) - 1

    def at(self, p: int):
        """Row ``p`` (a numpy scalar or row)."""
        if self._array is not None:
            return self._array[p]
        k = self._piece(p)
        return _data(self.pieces[k])[p - self.starts[k]]

    def window(self, lo: int, hi: int) -> np.ndarray:
        """Rows ``lo:hi`` as an array (a view when they lie in one piece)."""
        lo, hi = max(lo, 0), min(hi, len(self))
        if hi <= lo:
            return self._empty
        if self._array is not None:
            return self._array[lo:hi]
        a, b = self._piece(lo), self._piece(hi - 1)
        if a == b:
            s = self.starts[a]
            return _data(self.pieces[a])[lo - s:hi - s]
        parts = [_data(self.pieces[a])[lo - self.starts[a]:]]
        parts += [_data(p) for p in self.pieces[a + 1:b]]
        parts.append(_data(self.pieces[b])[:hi - self.starts[b]])
        return np.concatenate(parts)

    def _starts_array(self) -> np.ndarray:
        if self._starts is None:
            self._starts = np.array(self.starts, dtype=np.int64)
        return self._starts

    def take(self, positions) -> np.ndarray:
        """Rows at the given positions (any order)."""
        p = np.asarray(positions, dtype=np.int64)
        if self._array is not None or not len(p):
            return self.array()[p] if len(p) else self._empty[:0]
        k = self._starts_array().searchsorted(p, side="right") - 1
        first = int(k[0])
        if (k == first).all():  # the common case: one piece
            return _data(self.pieces[first])[p - self.starts[first]]
        out = np.empty((len(p),) + self._empty.shape[1:], dtype=self._empty.dtype)
        for piece in np.unique(k).tolist():
            sel = k == piece
            out[sel] = _data(self.pieces[piece])[p[sel] - self.starts[piece]]
        return out

    # ------------------------------------------------------------------ sorted 1-D keys
    def _head_list(self) -> list:
        if self._heads is None:
            self._heads = [int(_data(p)[0]) for p in self.pieces]
        return self._heads

    def cursor(self, key: int, side: str = "left") -> tuple[int, int]:
        """``(piece, offset)`` of :meth:`search`'s position (the position just past the
        last piece is ``(n_pieces - 1, len(last piece))``); for walking the pieces."""
        if self._array is not None:
            return 0, int(self._array.searchsorted(key, side=side))
        heads = self._head_list()
        k = (bisect_left(heads, key) if side == "left" else bisect_right(heads, key)) - 1
        if k < 0:
            return 0, 0
        return k, int(_data(self.pieces[k]).searchsorted(key, side=side))

    def search(self, key: int, side: str = "left") -> int:
        """``searchsorted`` for one key in a sorted 1-D rope."""
        piece, off = self.cursor(key, side)
        return self.starts[piece] + off

    def searchsorted(self, keys, side: str = "left") -> np.ndarray:
        """``searchsorted`` for many keys in a sorted 1-D rope."""
        q = np.asarray(keys, dtype=np.int64)
        if self._array is not None:
            return self._array.searchsorted(q, side=side)
        heads = np.array(self._head_list(), dtype=np.int64)
        k = np.searchsorted(heads, q, side=side) - 1
        out = np.zeros(len(q), dtype=np.int64)
        for piece in np.unique(k).tolist():
            if piece < 0:
                continue
            sel = k == piece
            out[sel] = self.starts[piece] + _data(self.pieces[piece]).searchsorted(q[sel],
                                                                                  side=side)
        return out

    # ------------------------------------------------------------------ editing
    def spliced(self, lo: int, hi: int, window: np.ndarray) -> "Rope":
        """A new rope with rows ``lo:hi`` replaced by ``window`` (this one is unchanged)."""
        window = np.asarray(window, dtype=self._empty.dtype)
        if window.flags.writeable:
            window = window.copy()
            window.flags.writeable = False
        n = len(self)
        if not 0 <= lo <= hi <= n:
            raise IndexError(f"splice {lo}:{hi} outside a rope of length {n}")
        # the kept pieces' bounds come from ours: no piece is measured again
        pieces: list = []
        starts = [0]
        if lo > 0:
            a = self._piece(lo - 1)
            pieces += self.pieces[:a]
            pieces.append(_data(self.pieces[a])[:lo - self.starts[a]])
            starts = self.starts[:a + 1] + [lo]
        if len(window):
            pieces.append(window)
            starts.append(starts[-1] + len(window))
        if hi < n:
            b = self._piece(hi)
            shift = starts[-1] - hi
            pieces.append(_data(self.pieces[b])[hi - self.starts[b]:])
            pieces += self.pieces[b + 1:]
            starts += [x + shift for x in self.starts[b + 1:]]
        out = Rope._assembled(tuple(pieces), starts, self._empty)
        if out.n_pieces > MAX_PIECES or (out.n_pieces > 1 and len(out) <= SMALL):
            return Rope.of(out.array(), share=True)
        return out

    def with_rows(self, positions, rows) -> "Rope":
        """A new rope with the rows at ``positions`` (distinct) replaced by ``rows``."""
        p = np.asarray(positions, dtype=np.int64)
        if not len(p):
            return self
        lo, hi = int(p.min()), int(p.max()) + 1
        win = self.window(lo, hi).copy()
        win[p - lo] = rows
        return self.spliced(lo, hi, win)
