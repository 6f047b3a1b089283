"""Reading a scene file: its lines by byte offset, their tokens and 1-based line numbers.

Tokens are separated by spaces, tabs and carriage returns, so CRLF files read like LF ones.
The list bodies of ``#VertexList`` and ``#Mesh`` are found here (``body_extent``) and read in
bulk by ``list_bodies``.
"""

import mmap

TO_SPACE = bytes.maketrans(b"\t\r", b"  ")


def count_newlines(data, start, end):
    """``data.count(b"\\n", start, end)`` for bytes and for an mmap (which has no count)."""
    if not isinstance(data, mmap.mmap):
        return data.count(b"\n", start, end)
    step = 1 << 20
    return sum(data[at:min(at + step, end)].count(b"\n") for at in range(start, end, step))


class Lines:
    """The file's lines by offset, with 1-based line numbers and the bulk-body lookahead."""

    def __init__(self, data):
        self.data = data
        self.pos = 0
        self.lineno = 0  # number of the line last returned

    def _raw_line(self):
        if self.pos >= len(self.data):
            return None
        end = self.data.find(b"\n", self.pos)
        if end < 0:
            end = len(self.data)
        line = self.data[self.pos:end]
        self.pos = end + 1
        self.lineno += 1
        return line

    def next_nonblank(self):
        """(line number, tokens) of the next non-blank line, or None at the end."""
        while True:
            line = self._raw_line()
            if line is None:
                return None
            # Tokens are separated by spaces, tabs and carriage returns (CRLF reads like LF).
            tokens = line.translate(TO_SPACE).split(b" ")
            tokens = [t.decode("utf-8", "replace") for t in tokens if t]
            if tokens:
                return self.lineno, tokens

    def peek_nonblank(self):
        pos, lineno = self.pos, self.lineno
        got = self.next_nonblank()
        self.pos, self.lineno = pos, lineno
        return got

    def body_extent(self):
        """Byte range from here to the next tag line (or the end of the file)."""
        data, at = self.data, self.pos
        while True:
            # memchr-fast find of the next '#', then: is it the first token of its line?
            at = data.find(b"#", at)
            if at < 0:
                return self.pos, len(data)
            start = max(data.rfind(b"\n", self.pos, at) + 1, self.pos)
            if not data[start:at].translate(None, b" \t\r"):
                return self.pos, start
            at += 1

    def skip_to(self, end, lines=None):
        """Move to byte ``end``, ``lines`` lines further on (counted when not given)."""
        self.lineno += count_newlines(self.data, self.pos, end) if lines is None else lines
        self.pos = end
