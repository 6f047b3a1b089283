"""The bodies of ``#VertexList`` and ``#Mesh`` (millions of lines) read in bulk with numpy.

``regular_body`` reads the machine-written layout, ``bulk_body`` anything else ``np.loadtxt``
takes; either returns None for a body it cannot vouch for, which the block reader then reads
line by line (finding the exact error), so the fast paths never change a verdict.
"""

import io
import re

import numpy as np

from .lines import TO_SPACE

NUM, INT = "number", "integer"
INT32 = (-(2 ** 31), 2 ** 31 - 1)
NOT_BLANK = re.compile(rb"[^ \t\r\n]")
# Bytes a bulk body may contain; anything else sends the body to the line-by-line reader.
BULK_ALLOWED = {NUM: b"0123456789+-.eE \t\r\n", INT: b"0123456789+- \t\r\n"}

# The regular layout (regular_body): digits, '-', '.' (numbers only), single spaces, '\n'.
_REGULAR_ALLOWED = {NUM: b"0123456789-. \n", INT: b"0123456789- \n"}
_REGULAR_MAX_DIGITS = 15  # |mantissa| < 10**15 < 2**53: exact in a double
_POW10 = np.array([10 ** k for k in range(_REGULAR_MAX_DIGITS + 1)], dtype=np.float64)
# Bodies are checked and converted a piece of about this size at a time: the temporaries stay
# small, in the CPU cache and reused, instead of several new arrays of the body's size (fresh
# memory is dear: perf put a quarter of the 1M-triangle command's CPU time, before this, in
# the kernel zeroing new pages).
_REGULAR_CHUNK = 1 << 20


def regular_body(data, kind, count, start=0, end=None):
    """Parse the list body ``data[start:end]`` if it has the layout programs write, else None
    (then bulk_body decides).

    The layout: every line holds ``count`` tokens separated by single spaces and ends with
    ``\n``, no blank lines; integers are ``[-]digits``, numbers ``[-]digits.digits`` (one dot,
    1 to 15 digits in all, either side may be empty). That is checked with numpy array
    operations, and the values are read with ``np.fromstring`` as integers; a number is its
    digits without the dot, N, divided by 10**(digits after the dot). |N| < 2**53 and 10**k
    (k <= 15) are exact doubles and IEEE division rounds correctly, so N / 10**k is the double
    nearest to the decimal, bit for bit what strtod and the native parser's from_chars give.

    Faster than np.loadtxt (the 1M-face mesh here: 0.10 s against 0.15 s for its faces, 0.09 s
    against 0.11 s for its 500k vertices) and, piece by piece, without big temporaries. Float
    np.fromstring is no faster than np.loadtxt.
    """
    end = len(data) if end is None else end
    if end <= start or data[end - 1] != 10:  # (10: '\n')
        return None
    # At most this many rows: a line of the layout has count tokens of >= 1 byte, each followed
    # by one separator. Sized by that bound instead of counting the lines first (a pass over
    # the whole body, 10-15 ms for the 1M-triangle scene): the pages past the rows written are
    # never touched, so never backed by memory, and the shrinking resize gives them back.
    bound = (end - start) // (2 * count)
    out = np.empty((bound, count), dtype=np.float64 if kind == NUM else np.int64)
    row = 0
    while start < end:
        cut = data.rfind(b"\n", start, min(start + _REGULAR_CHUNK, end)) + 1
        if cut <= start:  # a line longer than a chunk
            cut = data.find(b"\n", start, end) + 1
        values = regular_chunk(data[start:cut], kind, count)
        if values is None or row + len(values) > bound:
            return None
        out[row:row + len(values)] = values
        row += len(values)
        start = cut
    out.resize((row, count), refcheck=False)  # (realloc: shrinks in place, no copy)
    return out


def regular_chunk(body, kind, count):
    """regular_body for whole lines (``body`` ends with '\n'): (rows, count) or None."""
    if body.translate(None, _REGULAR_ALLOWED[kind]):
        return None
    a = np.frombuffer(body, dtype=np.uint8)
    seps = np.flatnonzero(a <= 32)  # every ' ' and '\n' (no other byte is below '-')
    n = len(seps)
    if n % count or a[seps].tobytes() != (b" " * (count - 1) + b"\n") * (n // count):
        return None  # not count tokens a line, or a line end other than '\n'
    # Token lengths; 0 (two separators in a row, a blank line, a leading space) is not allowed.
    lengths = np.empty(n, dtype=np.int64)
    lengths[0] = seps[0]
    np.subtract(seps[1:], seps[:-1], out=lengths[1:])
    lengths[1:] -= 1
    negative = None
    if b"-" in body:
        negative = a[seps - lengths] == 45  # the first byte of each token
        # A '-' elsewhere than at the start of a token (or a lone '-') is not this layout.
        if np.count_nonzero(a == 45) != np.count_nonzero(negative):
            return None
        lengths -= negative  # now the digits (and the dot)
    if kind == NUM:
        dots = np.flatnonzero(a == 46)
        # Exactly one dot per token: the i-th dot lies between separators i-1 and i.
        if len(dots) != n or not ((dots < seps).all() and (dots[1:] > seps[:-1]).all()):
            return None
        lengths -= 1  # now the digits
        body = body.translate(None, b".")
    if lengths.min() < 1 or lengths.max() > _REGULAR_MAX_DIGITS:
        return None
    try:
        values = np.fromstring(body, dtype=np.int64, sep=" ")
    except ValueError:
        return None
    if len(values) != n:
        return None
    if kind == INT:
        if values.min() < INT32[0] or values.max() > INT32[1]:
            return None
        return values.reshape(-1, count)
    numbers = np.abs(values, out=values).astype(np.float64)
    numbers /= _POW10[seps - dots - 1]
    if negative is not None:
        np.negative(numbers, out=numbers, where=negative)  # (keeps the sign of "-0.0")
    return numbers.reshape(-1, count)


def bulk_body(body, kind, count):
    """Parse a list body with numpy; None when it needs the line-by-line reader."""
    if body.translate(None, BULK_ALLOWED[kind]):
        return None
    if NOT_BLANK.search(body) is None:  # blank lines only
        return np.zeros((0, count), dtype=np.float64 if kind == NUM else np.int64)
    if b"\t" in body or b"\r" in body:  # (memchr scans; the copy only where needed)
        body = body.translate(TO_SPACE)
    try:
        values = np.loadtxt(io.BytesIO(body), dtype=np.float64 if kind == NUM else np.int64,
                            ndmin=2, comments=None)
    except (ValueError, OverflowError):
        return None
    if values.shape[1] != count:
        return None
    if kind == NUM:
        if not np.isfinite(values).all():
            return None
    elif values.size and (values.min() < INT32[0] or values.max() > INT32[1]):
        return None
    return values
