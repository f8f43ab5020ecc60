"""A vectorised reader for the control points of a JSON file in the writer's layout.

:mod:`tsplines.io.json_format` writes one control point per line::

    {"anchor": [i, j], "point": [x, y, z]},

(``, "weight": w`` before the ``}`` on a rational surface). Parsing such a line with
:mod:`json` costs a dict, two lists and five numbers as Python objects; at 10^6 control
points that is most of the reading time. This module checks with array operations that
the ``control_points`` array is *exactly* that layout (the same skeleton of characters on
every line, a number exactly where the layout has one, each number a valid JSON number)
and converts the numbers with numpy. Anything else -- other whitespace, another key order,
``true``, a string, a number JSON does not allow -- makes :func:`control_point_table`
return ``None``, and the caller reads the document with the careful per-item reader, which
gives the exact error message. So the fast path changes the speed and nothing else; the
tests compare both paths on random and damaged documents.

Per chunk of about 1 MB of whole lines: ``bytes.translate`` gives each character its class
(skeleton, digit, '-', '+', '.', exponent letter); every neighbouring pair of classes must
be one the number grammar allows; the text with the number characters deleted must be the
layout's skeleton, line by line, and each run between numbers must have its piece's
length (so each run is its piece). The numbers' bounds are where the class changes
between skeleton and number. Each mantissa is read as one 24-byte window, three words of
8 digits by SWAR, and converted exactly (:func:`_decimal_values`); the anchors' columns,
small integers, as one word each.

Internal interface of :mod:`tsplines.io.json_format`: :func:`split_control_points` and
:func:`control_point_table`.
"""

from __future__ import annotations

import numpy as np

KEY = '"control_points": ['
_INDENT = "\n    "
_CHUNK = 1 << 20  # bytes of text per vectorised pass: the per-byte arrays stay in cache
_MAX_TOKEN = 1000  # longer numbers go the careful way (json limits integer digits)
_WEIGHT, _WEIGHT_MARK = b'"weight": ', b'"w#ight": '  # see control_point_table

# the class of each character, one code byte per character by ``bytes.translate``
_S, _D, _M, _P, _O, _E = range(6)  # skeleton, digit, '-', '+', '.', 'e' or 'E'
_NUMCHARS = b"0123456789-+.eE"
_CODE = bytes(_D if 48 <= b <= 57 else _M if b == 45 else _P if b == 43 else _O if b == 46
              else _E if b in (101, 69) else _S for b in range(256))
# the neighbouring pairs of classes (``prev << 3 | next``) that the JSON number grammar
# -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)? allows: a number starts with a digit or
# '-', ends with a digit, a sign follows an exponent letter (or starts the number), '.'
# and the exponent letter follow a digit, '.' and a sign are followed by a digit. What
# pairs cannot say (leading zeros, at most one '.' and one exponent, in that order) is
# checked per number.
_ALLOWED = bytes(a << 3 | b for a, b in (
    (_S, _S), (_S, _D), (_S, _M), (_D, _S), (_D, _D), (_D, _O), (_D, _E), (_M, _D),
    (_P, _D), (_O, _D), (_E, _D), (_E, _M), (_E, _P)))


def split_control_points(data):
    """``(head, body)`` of a document (``str`` or ``bytes``) whose last top-level field is
    ``"control_points": [ ... ]``: ``head`` is the document with that array emptied,
    ``body`` the array's text (ASCII bytes, or a memoryview of ``data``'s bytes);
    ``None`` when the text does not end so.

    The caller parses ``head`` as JSON; when that succeeds with ``control_points`` equal
    to ``[]``, the array emptied here was the top-level field (after the closing ``]``
    only ``}`` and whitespace follow).
    """
    key = KEY if isinstance(data, str) else KEY.encode()
    close = "]" if isinstance(data, str) else b"]"
    k = data.find(key)  # the first: a second one is inside the body and fails there
    e = data.rfind(close)
    if k < 0 or e < k + len(key):
        return None
    rest = data[e + 1:]
    if rest.strip() not in ("}", b"}"):
        return None
    start = k + len(key)
    stop = e
    while stop > start and data[stop - 1:stop] in (" ", "\n", b" ", b"\n"):
        stop -= 1
    if isinstance(data, str):
        body = data[start:stop]
        if not body.isascii():
            return None
        body = body.encode("ascii")
    else:
        body = memoryview(data)[start:stop]  # no copy of the largest part of the file
    if bytes(body[:len(_INDENT)]) != _INDENT.encode():
        return None
    return data[:start] + data[e:], body


def _layout(dim: int, rational: bool) -> tuple[list[bytes], int]:
    """The literal pieces of one line (a number between consecutive pieces; the weight's
    key spelled with the mark, see :func:`control_point_table`) and the number of
    numbers per line."""
    pieces = [_INDENT + '{"anchor": [', ", ", '], "point": [']
    pieces += [", "] * (dim - 1)
    pieces += ["], " + _WEIGHT_MARK.decode(), "},"] if rational else ["]},"]
    return [p.encode() for p in pieces], 2 + dim + int(rational)


class _Layout:
    """What every line of the layout must be: its skeleton (the pieces without numbers)
    and the length of the text between consecutive numbers."""

    def __init__(self, dim: int, rational: bool):
        pieces, self.width = _layout(dim, rational)
        self.line = b"".join(pieces)
        self.first, self.last = len(pieces[0]), len(pieces[-1])
        # between the numbers of a line, then from a line's last number to the next's first
        self.inner = np.array([len(p) for p in pieces[1:-1]], dtype=np.int64)
        self.between = self.last + self.first


# 10**k exact in the 64-bit significand of x87 extended precision for k <= 27
_POW10 = None
if np.finfo(np.longdouble).nmant == 63 and np.dtype(np.longdouble).itemsize == 16:
    _POW10 = np.ones(28, dtype=np.longdouble)
    for _k in range(1, 28):
        _POW10[_k] = _POW10[_k - 1] * np.longdouble(10)
# _LOW[k]: a uint64 of 8 text bytes with the first k (the low bytes) cleared
_LOW = np.array([(0xFFFFFFFFFFFFFFFF << (8 * k)) & 0xFFFFFFFFFFFFFFFF for k in range(9)],
                dtype=np.uint64)
_U10 = np.array([10 ** k for k in range(20)], dtype=np.uint64)
# _DOT[f]: what a '.' with f digits after it adds to the digits' value (its low nibble, 14,
# in place f), modulo 2**64; _DOT[24]: no '.'
_DOT = np.array([(14 * 10 ** f) % 2 ** 64 for f in range(24)] + [0], dtype=np.uint64)
_NIBBLES = np.uint64(0x0F0F0F0F0F0F0F0F)
_WORD_AT = np.array([[0], [8], [16]], dtype=np.int64)
# _KEEP[k]: the nibbles of the last k of 24 bytes, as three words
_KEEP = _LOW[np.clip(24 - np.arange(25)[:, None] - _WORD_AT[:, 0], 0, 8)] & _NIBBLES


def _words(padded: np.ndarray, size: int = 8) -> np.ndarray:
    """Every ``size`` bytes of ``padded``, one item per byte offset (a view); read by
    indexing and ``.view("<u8")``: a 24-byte item is three words (one gather, no
    per-word indexing)."""
    return np.ndarray((len(padded) - size + 1,), dtype=np.dtype((np.void, size)),
                      buffer=padded, strides=(1,))


def _swar(w: np.ndarray) -> np.ndarray:
    """Each uint64 of 8 nibbles (one per byte, the first byte most significant) as the
    decimal value sum(b_k * 10**(7 - k)), in place: pairs, then fours, then eights by one
    multiplication each. Exact for bytes up to 14 (a '.' is 14): no lane overflows."""
    w *= np.uint64(10 << 8 | 1)
    w >>= np.uint64(8)
    w &= np.uint64(0x00FF00FF00FF00FF)
    w *= np.uint64(100 << 16 | 1)
    w >>= np.uint64(16)
    w &= np.uint64(0x0000FFFF0000FFFF)
    w *= np.uint64(10000 << 32 | 1)
    w >>= np.uint64(32)
    return w


def _numbers(chunk: bytes, lay: _Layout, last: bool):
    """The numbers of the whole lines of ``chunk`` by column, shape (width, lines);
    ``None`` unless the text is exactly the layout with valid JSON numbers."""
    c = np.frombuffer(chunk.translate(_CODE), dtype=np.uint8)
    n = len(c)
    if n < 2 or c[0] != _S or c[-1] != _S:
        return None
    # every neighbouring pair of characters one the grammar allows
    if (c[:-1] * np.uint8(8) | c[1:]).tobytes().translate(None, _ALLOWED):
        return None
    nz = c != _S
    edge = np.flatnonzero(nz[1:] != nz[:-1]) + 1  # a number's start, its end, the next start..
    width = lay.width
    if len(edge) % (2 * width):
        return None
    lines = len(edge) // (2 * width)
    # the text outside the numbers is the layout's skeleton, line by line, and each run of
    # it has its piece's length: so each run is its piece
    line_text = lay.line * lines
    if chunk.translate(None, _NUMCHARS) != (line_text[:-1] if last else line_text):
        return None
    starts, ends = edge[0::2], edge[1::2]
    st, en = starts.reshape(lines, width), ends.reshape(lines, width)
    if (st[0, 0] != lay.first or n - en[-1, -1] != lay.last - last
            or not np.array_equal(st[:, 1:] - en[:, :-1], np.broadcast_to(lay.inner,
                                                                          (lines, width - 1)))
            or (st[1:, 0] - en[:-1, -1] != lay.between).any()):
        return None
    if (ends - starts).max(initial=0) > _MAX_TOKEN:
        return None
    neg = c[starts] == _M
    first = starts + neg  # the first digit: no leading zero before a digit
    a = np.frombuffer(chunk, dtype=np.uint8)
    zero = a[first] == 48
    if (zero & (c[first + 1] == _D)).any():
        return None
    # at most one '.' and one exponent letter per number, the '.' first
    sep = np.flatnonzero(c >= _O)
    run = np.searchsorted(starts, sep, side="right") - 1
    is_dot = c[sep] == _O
    same = run[1:] == run[:-1]
    if same.any() and not (is_dot[:-1][same] & ~is_dot[1:][same]).all():
        return None
    dot = np.full(len(starts), -1, dtype=np.int64)
    dot[run[is_dot]] = sep[is_dot]
    mend = ends.copy()  # end of the mantissa: the exponent letter or the end
    mend[run[~is_dot]] = sep[~is_dot]
    padded = np.concatenate([np.zeros(24, dtype=np.uint8), a])
    words, windows = _words(padded).view("<u8"), _words(padded, 24)
    out = np.empty((width, lines))  # by column: each column's tokens contiguous
    # the anchors' columns: small integers, as one word each when all are plain digits
    for col, small in ((slice(0, 2), True), (slice(2, None), False)):
        part = [x.reshape(lines, width).T[col].ravel() for x in (starts, ends, mend, dot, neg,
                                                                 zero)]
        s_, e_ = part[0], part[1]
        if small and ((e_ - s_).max() <= 8 and (part[2] == e_).all() and (part[3] < 0).all()
                      and not part[4].any()):
            w = words[e_ + 16] & _LOW.take(8 - (e_ - s_)) & _NIBBLES
            out[col] = _swar(w).astype(np.float64).reshape(-1, lines)
        else:
            out[col] = _decimal_values(a, chunk, windows, words, *part).reshape(-1, lines)
    return out


def _decimal_values(a, chunk, windows, words, starts, ends, mend, dot, neg, zero) -> np.ndarray:
    """float(token) of every number (runs ``starts:ends`` of ``a``; ``mend`` the end of
    its mantissa, ``dot`` its '.' or -1, ``neg`` a '-' first, ``zero`` its first digit 0;
    ``windows``, ``words`` its 24 and 8 bytes at every byte offset after 24 zero bytes,
    see :func:`_words`), bit for bit as
    json reads them (an integer token through int, so ``-0`` is +0.0).

    Correctly rounded without a per-token parse: the mantissa's digits (with its '.' at
    most 19 characters, or at most 19 digits after "0.") are an exact uint64 ``m`` read
    from the text as three words of 8 bytes (the '.' read as a digit 14 and taken out
    again), so the token is ``m * 10**q``; for
    ``|q| <= 27`` that is one correctly rounded multiplication or division in the 64-bit
    significand of extended precision, and rounding it to double gives the correctly
    rounded double unless its 11 extra bits lie within one unit of the halfway pattern;
    those tokens, and all others, go through ``float``.
    """
    n = len(starts)
    has_dot = dot >= 0
    places = mend - starts - neg  # the mantissa's characters, '.' included
    frac = np.where(has_dot, mend - dot - 1, 0)
    # the digits (the '.' a digit 14) below 10**19, or after "0." the fraction below 10**19
    slow = ~((places <= 19) | (zero & (dot == starts + neg + 1) & (places <= 21)))
    # the 24 bytes before the mantissa's end as three words, only the mantissa kept
    w = windows[mend].view("<u8").reshape(n, 3)
    w &= _KEEP.take(np.minimum(places, 24), axis=0)
    w = _swar(w)
    v = w[:, 0] * np.uint64(10 ** 16) + w[:, 1] * np.uint64(10 ** 8) + w[:, 2]
    m = v
    if has_dot.any():
        v -= _DOT.take(np.where(has_dot, np.minimum(frac, 23), 24))
        # v = ipart * 10**(frac + 1) + fraction; m = ipart * 10**frac + fraction
        up = frac + 1
        ipart = v // _U10.take(np.minimum(up, 19))
        ipart[(up > 19) | ~has_dot] = 0  # more places: ipart is 0 (the "0." case)
        m = v - np.uint64(9) * ipart * _U10.take(np.minimum(frac, 19))
    q = -frac
    has_exp = mend < ends
    if has_exp.any():
        xs = np.flatnonzero(has_exp)
        xsign = a[mend[xs] + 1]
        xcount = ends[xs] - mend[xs] - 1 - ((xsign == 45) | (xsign == 43))
        xw = words[ends[xs] + 16] & _LOW.take(8 - np.minimum(xcount, 4)) & _NIBBLES
        xval = _swar(xw).astype(np.int64)
        q[xs] += np.where(xsign == 45, -xval, xval)
        slow[xs] |= xcount > 4
    slow |= (np.abs(q) > 27) & (m != 0)
    is_int = ~has_dot & ~has_exp
    if _POW10 is None:
        out = np.empty(n)
        slow[:] = True
    else:
        ld = m.astype(np.longdouble)
        div_k = np.minimum(np.maximum(-q, 0), 27)  # beyond 27: slow, see above
        if div_k.any():
            ld /= _POW10.take(div_k)  # / 1 is exact
        mul_k = np.minimum(np.maximum(q, 0), 27)
        if mul_k.any():
            ld *= _POW10.take(mul_k)
        low = ld.view(np.uint64).reshape(n, -1)[:, 0] & np.uint64(0x7FF)
        slow |= (low >= 0x3FF) & (low <= 0x401)
        out = ld.astype(np.float64)
        out.view(np.uint64)[:] |= neg.astype(np.uint64) << np.uint64(63)  # the sign bit
        out[is_int & (m == 0)] = 0.0  # json: the integer 0 (also "-0"), float +0.0
    for k in np.flatnonzero(slow).tolist():
        tok = chunk[starts[k]:ends[k]]
        try:
            out[k] = float(int(tok)) if is_int[k] else float(tok)
        except OverflowError:  # an integer beyond float: the careful reader reports it
            out[k] = np.inf
    return out


def control_point_table(body, dim: int, rational: bool):
    """The numbers of the control point lines in ``body`` (the text of the
    ``control_points`` array, ``bytes`` or a memoryview), shape (n, 2 + dim (+ 1 if
    rational)): anchor i, anchor j, the coordinates, the weight; ``None`` unless ``body``
    is exactly the writer's layout of that shape with valid JSON numbers (then the
    careful reader decides). The array is the transpose of a C-ordered one: each column
    is contiguous.

    The 'e' of ``"weight"`` would read as an exponent letter: a rational text without
    '#' has the key spelled ``"w#ight"`` first (one-to-one, so exactness is kept)."""
    if dim < 1:
        return None
    if rational:
        body = bytes(body)
        if b"#" in body:
            return None
        body = body.replace(_WEIGHT, _WEIGHT_MARK)
    lay = _Layout(dim, rational)
    # an untouched allocation freed at once raises glibc's dynamic mmap (and trim)
    # threshold, so the chunks' temporaries reuse heap pages instead of faulting in fresh
    # ones (a third of the time at 10^6 points); elsewhere it costs nothing
    _untouched = np.empty(1 << 24, dtype=np.uint8)
    del _untouched
    out = []
    pos, size = 0, len(body)
    while pos < size:
        # whole lines: up to the last line break in the next _CHUNK bytes (or more)
        window = _CHUNK
        while True:
            chunk = bytes(body[pos:pos + window])
            last = pos + len(chunk) == size
            cut = len(chunk) if last else chunk.rfind(b"\n")
            if cut > 0:
                break
            window *= 2
        got = _numbers(chunk if last else chunk[:cut], lay, last)
        if got is None:
            return None
        out.append(got)
        pos += cut
    return np.concatenate(out, axis=1).T if out else None  # columns contiguous
