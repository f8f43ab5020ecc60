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

def _classify(chunk: bytes):
    """Per character: whether it belongs to a number (digits, '-', '+', '.', and 'e' or
    'E' after a digit: the 'e' of "weight" is no number character), whether it breaks
    the JSON number grammar -?(0|[1-9][0-9]*)(.[0-9]+)?([eE][+-]?[0-9]+)? locally (a
    sign not after '[', ' ' or an exponent letter, a '+' not after one, a '.' not
    between digits, an exponent letter not followed by a digit or sign, a sign not
    followed by a digit, a number not ending with a digit; leading zeros are checked per
    number), and whether it is a number's '.' or exponent letter. Element-wise
    operations on shifted views (no table lookups: they cost more here)."""
    x = np.frombuffer(b"\n\n" + chunk + b"\n", dtype=np.uint8)
    n = len(chunk)
    dig = (x - np.uint8(48)) < 10
    exp1 = ((x[1:] | np.uint8(32)) == 101) & dig[:-1]  # exp1[k - 1]: an exponent letter at k
    minus, plus, dot = x == 45, x == 43, x == 46
    num1 = dig[1:] | exp1 | minus[1:] | plus[1:] | dot[1:]  # num1[k - 1]: number char at k
    cur, prev, nxt = slice(2, n + 2), slice(1, n + 1), slice(3, n + 3)
    mask, mask_next = num1[1:n + 1], num1[2:n + 2]
    e_cur, e_prev = exp1[1:n + 1], exp1[0:n]
    x_prev, x_next, d_prev, d_next = x[prev], x[nxt], dig[prev], dig[nxt]
    bad = minus[cur] & ~((x_prev == 91) | (x_prev == 32) | e_prev)
    bad |= (minus[cur] | plus[cur] | dot[cur]) & ~d_next
    bad |= plus[cur] & ~e_prev
    bad |= dot[cur] & ~d_prev
    bad |= e_cur & ~(d_next | (x_next == 43) | (x_next == 45))
    bad |= mask & ~mask_next & ~dig[cur]
    return mask, bad, e_cur | dot[cur]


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
    mask, bad, sep_at = _classify(chunk)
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
    if bad.any():
        return None
    starts = skel_pos[:-1][slot[1:]] + 1
    ends = skel_pos[slot]
    if (ends - starts).max(initial=0) > _MAX_TOKEN:
        return None
    first = starts + (a[starts] == 45)  # the first digit: no leading zero before a digit
    if ((a[first] == 48) & (first + 1 < ends) & (a[np.minimum(first + 1, len(a) - 1)] - np.uint8(48)
                                                 < 10)).any():
        return None
    sep = np.flatnonzero(sep_at)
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
