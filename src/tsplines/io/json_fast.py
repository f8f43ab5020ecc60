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

Internal interface of :mod:`tsplines.io.json_format`: :func:`split_control_points` and
:func:`control_point_table`.
"""

from __future__ import annotations

import numpy as np

KEY = '"control_points": ['
_INDENT = "\n    "
_CHUNK = 1 << 22  # bytes of text per vectorised pass: bounds the temporaries (~30x)
_MAX_TOKEN = 1000  # longer numbers go the careful way (json limits integer digits)

# character classes: '0', '1'-'9', 'e'/'E', '-', '+', '.', '[' or ' ', anything else
_ZERO, _DIG, _EXP, _MINUS, _PLUS, _DOT, _OPEN, _OTHER = range(8)
_CLASS = np.full(256, _OTHER, dtype=np.uint16)
_CLASS[ord("0")] = _ZERO
_CLASS[ord("1"):ord("9") + 1] = _DIG
_CLASS[[ord("e"), ord("E")]] = _EXP
_CLASS[ord("-")], _CLASS[ord("+")], _CLASS[ord(".")] = _MINUS, _PLUS, _DOT
_CLASS[[ord("["), ord(" ")]] = _OPEN
_MASKED, _BAD, _SEP = 1, 2, 4


def _is_digit(c: int) -> bool:
    return c in (_ZERO, _DIG)


def _number_char(pp: int, p: int, c: int) -> bool:
    """Whether a character of class ``c`` after ``pp, p`` belongs to a number: only where
    the JSON number grammar allows it after its left neighbour (a sign after '[', ' '
    or an exponent letter, '.' and the exponent letter after a digit)."""
    if _is_digit(c):
        return True
    if c in (_EXP, _DOT):
        return _is_digit(p)
    if c == _MINUS:
        return p == _OPEN or (p == _EXP and _is_digit(pp))
    if c == _PLUS:
        return p == _EXP and _is_digit(pp)
    return False


def _window_rule(p2: int, p1: int, c: int, n1: int) -> int:
    """Bits of a character from the classes of its window (two left, one right):
    _MASKED (a number character), _BAD (a number that breaks the JSON grammar here:
    a sign, '.' or exponent not followed by what must follow, a leading zero, an end
    that is not a digit) and _SEP ('.' or an exponent letter of a number)."""
    if not _number_char(p2, p1, c):
        return 0
    nxt = n1 if _number_char(p1, c, n1) else _OTHER
    bad = False
    if c in (_MINUS, _PLUS, _DOT):
        bad = not _is_digit(nxt)
    elif c == _EXP:
        bad = not (_is_digit(nxt) or nxt in (_MINUS, _PLUS))
    elif c == _ZERO:
        # the first digit of the integer part (p1's own left neighbour is taken as a
        # digit: where that is wrong, p1 is no number character and the skeleton fails)
        lead = not _number_char(_DIG, p2, p1) or (p1 == _MINUS and p2 == _OPEN)
        bad = lead and _is_digit(nxt)
    if nxt == _OTHER and not _is_digit(c):
        bad = True
    return _MASKED | (_BAD if bad else 0) | (_SEP if c in (_EXP, _DOT) else 0)


_RULE = np.array([_window_rule(k >> 9, (k >> 6) & 7, (k >> 3) & 7, k & 7)
                  for k in range(4096)], dtype=np.uint8)


def split_control_points(data):
    """``(head, body)`` of a document (``str`` or ``bytes``) whose last top-level field is
    ``"control_points": [ ... ]``: ``head`` is the document with that array emptied,
    ``body`` the array's text (ASCII bytes); ``None`` when the text does not end so.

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
    body = data[start:stop]
    if isinstance(body, str):
        if not body.isascii():
            return None
        body = body.encode("ascii")
    if not body.startswith(_INDENT.encode()):
        return None
    return data[:start] + data[e:], body


def _layout(dim: int, rational: bool) -> tuple[list[str], int]:
    """The literal pieces of one line (a number between consecutive pieces) and the
    number of numbers per line."""
    pieces = [_INDENT + '{"anchor": [', ", ", '], "point": [']
    pieces += [", "] * (dim - 1)
    pieces += ['], "weight": ', "},"] if rational else ["]},"]
    return pieces, 2 + dim + int(rational)


def _skeleton(pieces: list[str], lines: int, last: bool) -> tuple[np.ndarray, np.ndarray]:
    """Expected skeleton bytes of ``lines`` lines (the last without its comma when
    ``last``) and whether a number comes right before each skeleton byte."""
    line = "".join(pieces).encode()
    slot = np.zeros(len(line), dtype=bool)
    at = 0
    for piece in pieces:
        slot[at] = at > 0
        at += len(piece)
    sk = np.frombuffer(line * lines, dtype=np.uint8)
    sl = np.tile(slot, lines)
    if last:
        sk, sl = sk[:-1], sl[:-1]
    return sk, sl


def _shift(x: np.ndarray, fill=False) -> np.ndarray:
    """``x`` moved one place to the right (``out[k] = x[k - 1]``)."""
    out = np.empty_like(x)
    out[0] = fill
    out[1:] = x[:-1]
    return out


def _next(x: np.ndarray, fill=False) -> np.ndarray:
    """``x`` moved one place to the left (``out[k] = x[k + 1]``)."""
    out = np.empty_like(x)
    out[-1] = fill
    out[:-1] = x[1:]
    return out


def _numbers(chunk: bytes, pieces: list[str], lines: int, last: bool, width: int):
    """The numbers of ``lines`` whole lines, shape (lines, width); ``None`` unless the
    text is exactly the layout with valid JSON numbers."""
    a = np.frombuffer(chunk, dtype=np.uint8)
    cls = np.full(len(a) + 3, _OTHER, dtype=np.uint16)
    np.take(_CLASS, a, out=cls[2:-1])  # take: faster than fancy indexing
    rule = np.take(_RULE, (cls[:-3] << 9) | (cls[1:-2] << 6) | (cls[2:-1] << 3) | cls[3:])
    mask = (rule & _MASKED).view(bool)
    # everything else is the skeleton, which must be the layout's, with a number
    # exactly before the layout's slots
    skel_pos = np.flatnonzero(~mask)
    sk, slot = _skeleton(pieces, lines, last)
    if len(skel_pos) != len(sk) or skel_pos[-1] != len(a) - 1:
        return None
    if not np.array_equal(a[skel_pos], sk):
        return None
    if skel_pos[0] != 0 or not np.array_equal((skel_pos[1:] - skel_pos[:-1]) > 1, slot[1:]):
        return None
    # each number -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)?: the window rules, and
    # at most one '.' and one exponent per number, the '.' first
    if (rule & _BAD).any():
        return None
    starts = skel_pos[:-1][slot[1:]] + 1
    ends = skel_pos[slot]
    if (ends - starts).max(initial=0) > _MAX_TOKEN:
        return None
    sep = np.flatnonzero(rule & _SEP)
    run = np.searchsorted(starts, sep, side="right") - 1
    same = run[1:] == run[:-1]
    if same.any() and not ((a[sep[:-1]][same] == 46) & (a[sep[1:]][same] != 46)).all():
        return None
    if len(starts) != lines * width:
        return None
    values = _decimal_values(a, chunk, starts, ends, sep, run)
    return values.reshape(lines, width)


# 10**k exact in the 64-bit significand of x87 extended precision for k <= 27
_POW10 = None
if np.finfo(np.longdouble).nmant == 63 and np.dtype(np.longdouble).itemsize == 16:
    _POW10 = np.ones(28, dtype=np.longdouble)
    for _k in range(1, 28):
        _POW10[_k] = _POW10[_k - 1] * np.longdouble(10)
# _LOW[k]: a uint64 of 8 digit bytes with the first k (the low bytes) cleared
_LOW = np.array([(0xFFFFFFFFFFFFFFFF << (8 * k)) & 0xFFFFFFFFFFFFFFFF for k in range(9)],
                dtype=np.uint64)


_U10 = np.array([10 ** k for k in range(20)], dtype=np.uint64)
_ZEROS = np.uint64(0x3030303030303030)


def _digits_value(padded: np.ndarray, end: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The integer of the ``count[r] <= 19`` ASCII digits ending before ``end[r]``,
    exact in uint64 (``padded`` is the text after 24 zero bytes): 24-byte windows as
    three words of 8 digits, the bytes before the digits cleared, each word converted by
    the SWAR reduction (pairs, then fours, then eights)."""
    w = np.lib.stride_tricks.sliding_window_view(padded, 24)[end].view("<u8")
    keep = _LOW[np.clip(24 - count[:, None] - np.array([0, 8, 16]), 0, 8)]
    w = (w & keep) - (_ZEROS & keep)  # digits only in the kept bytes: no borrow
    w = (w * 10 + (w >> 8)) & 0x00FF00FF00FF00FF
    w = (w * 100 + (w >> 16)) & 0x0000FFFF0000FFFF
    w = (w * 10000 + (w >> 32)) & 0x00000000FFFFFFFF
    return w[:, 0] * 10 ** 16 + w[:, 1] * 10 ** 8 + w[:, 2]


def _decimal_values(a, chunk, starts, ends, sep, run) -> np.ndarray:
    """float(token) of every number (runs ``starts:ends`` of ``a``), bit for bit as json
    reads them (an integer token through int, so ``-0`` is +0.0).

    Correctly rounded without a per-token parse: a token of at most 19 digits is
    ``m * 10**q`` with ``m`` exact in uint64; ``m * 10**q`` (or ``m / 10**-q``) for
    ``|q| <= 27`` is one correctly rounded operation in the 64-bit significand of
    extended precision, and rounding that to double gives the correctly rounded double
    unless its 11 extra bits lie within one unit of the halfway pattern; those tokens,
    and all others, go through ``float``.
    """
    n = len(starts)
    neg = a[starts] == 45
    is_dot = a[sep] == 46
    dot = np.full(n, -1, dtype=np.int64)
    dot[run[is_dot]] = sep[is_dot]
    mend = ends.copy()  # end of the mantissa: the exponent letter or the end
    mend[run[~is_dot]] = sep[~is_dot]
    has_dot, has_exp = dot >= 0, mend < ends
    count = mend - starts - neg - has_dot
    frac = np.where(has_dot, mend - dot - 1, 0)
    slow = count > 19
    padded = np.concatenate([np.zeros(24, dtype=np.uint8), a])
    # integer part and fraction as two integers (no copy of the digits)
    ipart = np.where(has_dot, dot, mend)
    fcount = np.where(has_dot, frac, 0)
    m = _digits_value(padded, ipart, np.minimum(ipart - starts - neg, 19))
    if has_dot.any():
        m = m * _U10[np.minimum(fcount, 19)] + _digits_value(padded, mend, np.minimum(fcount, 19))
    q = -frac
    if has_exp.any():
        xs = np.flatnonzero(has_exp)
        xsign = a[mend[xs] + 1]
        xcount = ends[xs] - mend[xs] - 1 - ((xsign == 45) | (xsign == 43))
        xval = _digits_value(padded, ends[xs], np.minimum(xcount, 4)).astype(np.int64)
        q[xs] += np.where(xsign == 45, -xval, xval)
        slow[xs] |= xcount > 4
    slow |= (np.abs(q) > 27) & (m != 0)
    is_int = ~has_dot & ~has_exp
    out = np.empty(n)
    if _POW10 is None:
        slow[:] = True
    else:
        qq = np.clip(q, -27, 27)
        ld = m.astype(np.longdouble)
        ld = np.where(qq >= 0, ld * _POW10[np.maximum(qq, 0)], ld / _POW10[np.maximum(-qq, 0)])
        low = ld.view(np.uint64).reshape(n, -1)[:, 0] & np.uint64(0x7FF)
        slow |= (low >= 0x3FF) & (low <= 0x401)
        out[:] = ld.astype(np.float64)
        out[neg] = -out[neg]
        out[is_int & (m == 0)] = 0.0  # json: the integer 0 (also "-0"), float +0.0
    for k in np.flatnonzero(slow).tolist():
        tok = chunk[starts[k]:ends[k]]
        try:
            out[k] = float(int(tok)) if is_int[k] else float(tok)
        except OverflowError:  # an integer beyond float: the careful reader reports it
            out[k] = np.inf
    return out


def control_point_table(body: bytes, dim: int, rational: bool):
    """The numbers of the control point lines in ``body`` (the text of the
    ``control_points`` array), shape (n, 2 + dim (+ 1 if rational)): anchor i, anchor j,
    the coordinates, the weight; ``None`` unless ``body`` is exactly the writer's layout
    of that shape with valid JSON numbers (then the careful reader decides)."""
    if dim < 1:
        return None
    pieces, width = _layout(dim, rational)
    out = []
    pos = 0
    while pos < len(body):
        end = body.find(b"\n", pos + _CHUNK)
        end = len(body) if end < 0 else end
        chunk = body[pos:end]
        got = _numbers(chunk, pieces, chunk.count(b"\n"), end == len(body), width)
        if got is None:
            return None
        out.append(got)
        pos = end
    return np.concatenate(out) if out else None
