"""The homework scene format (docs/scene-format.md) into the scene model.

The contract is the native parser's: the same files accepted, the same first error reported with
the same ``FILE:LINE: message``. The file is read line by line, except that the bodies of
``#VertexList`` and ``#Mesh`` (which can hold millions of lines) are first tried in bulk with
numpy: the machine-written layout by ``_regular_body``, anything else by ``_bulk_body``
(``np.loadtxt``); a body that passes neither check is re-read line by line, which finds the
exact error, so the fast paths never change a verdict.
"""

import io
import math
import mmap
import os
import re

import numpy as np

from .errors import SceneError
from .scene import Camera, Material, Mesh, PointLight, Scene, Sphere, Triangle

NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
INTEGER = re.compile(r"[+-]?\d+")
INT32 = (-(2 ** 31), 2 ** 31 - 1)
MAX_PIXELS = 2 ** 26

NUM, INT = "number", "integer"
# Files from this size are mapped instead of read: the parser reads the OS's cached pages of
# the file in place, where a read() would first copy them all into fresh memory (a 35 MB
# file: 20-25 ms less here). Nothing of the file outlives the parse.
MAP_FROM_BYTES = 1 << 20

# tag -> fixed fields (name, kind, count), one line each
FIELDS = {
    "#BackgroundColor": [("colour", NUM, 3)],
    "#MaxRecursionDepth": [("depth", INT, 1)],
    "#ShadowRayEpsilon": [("epsilon", NUM, 1)],
    "#Camera": [("position", NUM, 3), ("gaze", NUM, 3), ("up", NUM, 3), ("near plane", NUM, 4),
                ("near distance", NUM, 1), ("resolution", INT, 2)],
    "#Material": [("id", INT, 1), ("ambient", NUM, 3), ("diffuse", NUM, 3), ("specular", NUM, 3),
                  ("phong exponent", NUM, 1), ("mirror", NUM, 3)],
    "#AmbientLight": [("intensity", NUM, 3)],
    "#PointLight": [("id", INT, 1), ("position", NUM, 3), ("intensity", NUM, 3)],
    "#VertexList": [],
    "#Sphere": [("id", INT, 1), ("material", INT, 1), ("center", INT, 1), ("radius", NUM, 1)],
    "#Triangle": [("id", INT, 1), ("material", INT, 1), ("vertices", INT, 3)],
    "#Mesh": [("id", INT, 1), ("material", INT, 1)],
}
# tags followed by any number of further lines: tag -> (field name, kind, count)
LIST_BODY = {"#VertexList": ("vertex", NUM, 3), "#Mesh": ("face", INT, 3)}
# missing optional singletons: tag -> (scene attribute, default, as the warning prints it)
DEFAULTS = {
    "#BackgroundColor": ("background", (0.0, 0.0, 0.0), "0 0 0"),
    "#MaxRecursionDepth": ("max_depth", 0, "0"),
    "#ShadowRayEpsilon": ("shadow_epsilon", 1e-3, "1e-3"),
    "#AmbientLight": ("ambient", (0.0, 0.0, 0.0), "0 0 0"),
}
SINGLETONS = set(DEFAULTS) | {"#Camera"}

# Bytes a bulk body may contain; anything else sends the body to the line-by-line reader.
_TO_SPACE = bytes.maketrans(b"\t\r", b"  ")
_NOT_BLANK = re.compile(rb"[^ \t\r\n]")
_BULK_ALLOWED = {NUM: b"0123456789+-.eE \t\r\n", INT: b"0123456789+- \t\r\n"}


def _count_newlines(data, start, end):
    """``data.count(b"\\n", start, end)`` for bytes and for an mmap (which has no count)."""
    if not isinstance(data, mmap.mmap):
        return data.count(b"\n", start, end)
    step = 1 << 20
    return sum(data[at:min(at + step, end)].count(b"\n") for at in range(start, end, step))


class _Lines:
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
            tokens = line.translate(_TO_SPACE).split(b" ")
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
        self.lineno += _count_newlines(self.data, self.pos, end) if lines is None else lines
        self.pos = end


# The regular layout (_regular_body): digits, '-', '.' (numbers only), single spaces, '\n'.
_REGULAR_ALLOWED = {NUM: b"0123456789-. \n", INT: b"0123456789- \n"}
_REGULAR_MAX_DIGITS = 15  # |mantissa| < 10**15 < 2**53: exact in a double
_POW10 = np.array([10 ** k for k in range(_REGULAR_MAX_DIGITS + 1)], dtype=np.float64)
# Bodies are checked and converted a piece of about this size at a time: the temporaries stay
# small, in the CPU cache and reused, instead of several new arrays of the body's size (fresh
# memory is dear: perf put a quarter of the 1M-triangle command's CPU time, before this, in
# the kernel zeroing new pages).
_REGULAR_CHUNK = 1 << 20


def _regular_body(data, kind, count, start=0, end=None):
    """Parse the list body ``data[start:end]`` if it has the layout programs write, else None
    (then _bulk_body decides).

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
        values = _regular_chunk(data[start:cut], kind, count)
        if values is None or row + len(values) > bound:
            return None
        out[row:row + len(values)] = values
        row += len(values)
        start = cut
    out.resize((row, count), refcheck=False)  # (realloc: shrinks in place, no copy)
    return out


def _regular_chunk(body, kind, count):
    """_regular_body for whole lines (``body`` ends with '\n'): (rows, count) or None."""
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


def _bulk_body(body, kind, count):
    """Parse a list body with numpy; None when it needs the line-by-line reader."""
    if body.translate(None, _BULK_ALLOWED[kind]):
        return None
    if _NOT_BLANK.search(body) is None:  # blank lines only
        return np.zeros((0, count), dtype=np.float64 if kind == NUM else np.int64)
    if b"\t" in body or b"\r" in body:  # (memchr scans; the copy only where needed)
        body = body.translate(_TO_SPACE)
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


class _Parser:
    def __init__(self, path, data):
        self.path = str(path)
        self.lines = _Lines(data)
        self.singleton_lines = {}
        self.ids = {}  # (tag, id) -> line of the first definition's id
        self.camera = None
        self.values = {}  # singleton attribute -> value
        self.materials = {}
        self.lights = []
        self.vertex_blocks = []
        self.spheres, self.triangles, self.meshes = [], [], []
        self.tokens = {}  # object -> {field: tokens} for messages that print the file's tokens

    def error(self, line, message):
        raise SceneError(self.path, line, message)

    # -- values -------------------------------------------------------------------------------
    def convert(self, tag, field_name, kind, count, lineno, tokens):
        if len(tokens) != count:
            self.error(lineno, f"{tag}: expected {count} value(s) for {field_name}, "
                               f"found {len(tokens)}")
        values = []
        for tok in tokens:
            if kind == NUM:
                ok = NUMBER.fullmatch(tok) is not None and math.isfinite(float(tok))
                if not ok:
                    self.error(lineno, f"{tag}: '{tok}' is not a number ({field_name})")
                values.append(float(tok))
            else:
                ok = INTEGER.fullmatch(tok) is not None and INT32[0] <= int(tok) <= INT32[1]
                if not ok:
                    self.error(lineno, f"{tag}: '{tok}' is not an integer ({field_name})")
                values.append(int(tok))
        return values

    def read_fields(self, tag, tag_line):
        """{field: (values, line, tokens)} for the tag's fixed fields."""
        got = {}
        for name, kind, count in FIELDS[tag]:
            nxt = self.lines.peek_nonblank()
            if nxt is None or nxt[1][0].startswith("#"):
                self.error(tag_line, f"{tag}: missing {name}")
            lineno, tokens = self.lines.next_nonblank()
            got[name] = (self.convert(tag, name, kind, count, lineno, tokens), lineno, tokens)
            self.check_field(tag, name, got)
        return got

    def check_field(self, tag, name, got):
        """Range checks that belong to the line just read."""
        values, lineno, tokens = got[name]
        if tag == "#MaxRecursionDepth" and values[0] < 0:
            self.error(lineno, f"#MaxRecursionDepth: depth must be >= 0, found {tokens[0]}")
        elif tag == "#ShadowRayEpsilon" and values[0] < 0:
            self.error(lineno, f"#ShadowRayEpsilon: epsilon must be >= 0, found {tokens[0]}")
        elif tag == "#Sphere" and name == "radius" and values[0] <= 0:
            sid = got["id"][2][0]
            self.error(lineno, f"#Sphere {sid}: radius must be positive, found {tokens[0]}")
        elif tag == "#Camera":
            if name == "gaze" and all(c == 0 for c in values):
                self.error(lineno, "#Camera: gaze is zero")
            elif name == "up":
                # As the native parser: u = normalize(cross(up, w)) must exist.
                g = got["gaze"][0]
                g_len = math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
                w = (-(g[0] / g_len), -(g[1] / g_len), -(g[2] / g_len))
                u = values
                c = (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                     u[0] * w[1] - u[1] * w[0])
                if not math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) > 0:
                    self.error(lineno, "#Camera: up is parallel to gaze")
            elif name == "near plane":
                left, right, bottom, top = values
                if left == right or bottom == top:
                    self.error(lineno, "#Camera: the near plane is empty "
                                       "(left == right or bottom == top)")
            elif name == "near distance" and values[0] <= 0:
                self.error(lineno, f"#Camera: near distance must be positive, found {tokens[0]}")
            elif name == "resolution":
                w, h = values
                if w <= 0 or h <= 0:
                    self.error(lineno, f"#Camera: resolution must be positive, found "
                                       f"{tokens[0]} x {tokens[1]}")
                if w * h > MAX_PIXELS:
                    self.error(lineno, f"#Camera: resolution {tokens[0]} x {tokens[1]} is too "
                                       f"large (at most {MAX_PIXELS} pixels)")
        elif name == "id":
            key = (tag, values[0])
            if key in self.ids:
                self.error(lineno, f"{tag}: id {tokens[0]} already defined at line "
                                   f"{self.ids[key]}")
            self.ids[key] = lineno

    def read_body(self, tag):
        """The list lines after a #VertexList / #Mesh: ((N, 3) array, first line, line numbers)."""
        name, kind, count = LIST_BODY[tag]
        start, end = self.lines.body_extent()
        first_line = self.lines.lineno + 1
        data = self.lines.data
        # The regular layout has no blank lines, but blank lines before the next tag are
        # common: they are cut off first (``cut``: the end of the last non-blank line).
        cut = end
        while cut > start and data[cut - 1] in b" \t\r\n":
            cut -= 1
        newline = data.find(b"\n", cut, end)
        cut = newline + 1 if newline >= 0 else end
        values = _regular_body(data, kind, count, start, cut)
        if values is not None:  # one line per row: no need to count the lines
            self.lines.skip_to(end, lines=len(values) + _count_newlines(data, cut, end))
            return values, None, first_line
        values = _bulk_body(data[start:end], kind, count)
        if values is not None:
            self.lines.skip_to(end)
            return values, None, first_line
        rows, line_numbers = [], []
        while True:
            nxt = self.lines.peek_nonblank()
            if nxt is None or nxt[1][0].startswith("#"):
                break
            lineno, tokens = self.lines.next_nonblank()
            rows.append(self.convert(tag, name, kind, count, lineno, tokens))
            line_numbers.append(lineno)
        dtype = np.float64 if kind == NUM else np.int64
        values = np.array(rows, dtype=dtype).reshape(-1, count)
        return values, np.array(line_numbers, dtype=np.int64), first_line

    # -- the file -----------------------------------------------------------------------------
    def parse(self):
        while True:
            got = self.lines.next_nonblank()
            if got is None:
                break
            lineno, tokens = got
            tag = tokens[0]
            if not tag.startswith("#"):
                self.error(lineno, f"expected a tag, found '{tag}'")
            if tag not in FIELDS:
                self.error(lineno, f"unknown tag '{tag}'")
            if len(tokens) > 1:
                self.error(lineno, f"unexpected '{tokens[1]}' after {tag}")
            if tag in SINGLETONS:
                if tag in self.singleton_lines:
                    self.error(lineno, f"{tag} given twice (first at line "
                                       f"{self.singleton_lines[tag]})")
                self.singleton_lines[tag] = lineno
            self.read_tag(tag, lineno)
        self.resolve_references()
        if self.camera is None:
            self.error(None, "no #Camera in the scene")
        return self.build()

    def read_tag(self, tag, lineno):
        f = self.read_fields(tag, lineno)

        def v(name):
            return f[name][0]

        if tag in DEFAULTS:
            attr = DEFAULTS[tag][0]
            self.values[attr] = tuple(v(FIELDS[tag][0][0])) if FIELDS[tag][0][2] == 3 \
                else v(FIELDS[tag][0][0])[0]
        elif tag == "#Camera":
            self.camera = Camera(tuple(v("position")), tuple(v("gaze")), tuple(v("up")),
                                 tuple(v("near plane")), v("near distance")[0],
                                 v("resolution")[0], v("resolution")[1], lineno)
        elif tag == "#Material":
            m = Material(v("id")[0], tuple(v("ambient")), tuple(v("diffuse")),
                         tuple(v("specular")), v("phong exponent")[0], tuple(v("mirror")),
                         f["id"][1])
            self.materials[m.id] = m
        elif tag == "#PointLight":
            self.lights.append(PointLight(v("id")[0], tuple(v("position")),
                                          tuple(v("intensity")), f["id"][1]))
        elif tag == "#VertexList":
            values, _, _ = self.read_body(tag)
            self.vertex_blocks.append(values)
        elif tag == "#Sphere":
            s = Sphere(v("id")[0], v("material")[0], v("center")[0], v("radius")[0], lineno,
                       f["material"][1], f["center"][1])
            self.spheres.append(s)
            self.tokens[id(s)] = {k: f[k][2] for k in f}
        elif tag == "#Triangle":
            t = Triangle(v("id")[0], v("material")[0], tuple(v("vertices")), lineno,
                         f["material"][1], f["vertices"][1])
            self.triangles.append(t)
            self.tokens[id(t)] = {k: f[k][2] for k in f}
        elif tag == "#Mesh":
            faces, face_lines, first_line = self.read_body(tag)
            m = Mesh(v("id")[0], v("material")[0], faces, lineno, f["material"][1], face_lines)
            m._first_face_line = first_line
            self.meshes.append(m)
            self.tokens[id(m)] = {k: f[k][2] for k in f}

    # -- references ---------------------------------------------------------------------------
    def resolve_references(self):
        """The first reference error in file order, if any."""
        n = sum(len(b) for b in self.vertex_blocks)
        errors = []  # (line, message): the first error of each object

        def material_error(tag, obj):
            toks = self.tokens[id(obj)]
            if obj.material not in self.materials:
                return (obj.material_line, f"{tag} {toks['id'][0]}: material "
                                           f"{toks['material'][0]} is not defined")
            return None

        def vertex_message(tag, obj, token):
            return (f"{tag} {self.tokens[id(obj)]['id'][0]}: vertex {token} does not exist "
                    f"(the scene has {n} vertices)")

        for s in self.spheres:
            e = material_error("#Sphere", s)
            if e is None and not 1 <= s.center <= n:
                e = (s.center_line, vertex_message("#Sphere", s, self.tokens[id(s)]["center"][0]))
            if e:
                errors.append(e)
        for t in self.triangles:
            e = material_error("#Triangle", t)
            if e is None:
                for tok, k in zip(self.tokens[id(t)]["vertices"], t.vertices):
                    if not 1 <= k <= n:
                        e = (t.vertices_line, vertex_message("#Triangle", t, tok))
                        break
            if e:
                errors.append(e)
        for m in self.meshes:
            e = material_error("#Mesh", m)
            # min/max first: two passes over the faces and no temporaries; the masks only on
            # the error path (a 1M-face mesh: ~3 ms instead of ~10).
            if e is None and len(m.faces) and (m.faces.min() < 1 or m.faces.max() > n):
                bad = (m.faces < 1) | (m.faces > n)
                if bad.any():
                    k = int(np.flatnonzero(bad.any(axis=1))[0])
                    line, tokens = self.face_line(m, k)
                    col = int(np.flatnonzero(bad[k])[0])
                    e = (line, vertex_message("#Mesh", m, tokens[col]))
            if e:
                errors.append(e)
        if errors:
            line, message = min(errors)
            self.error(line, message)

    def face_line(self, mesh, k):
        """(line number, tokens) of the mesh's k-th face (error path only)."""
        saved = self.lines.pos, self.lines.lineno
        self.lines.pos, self.lines.lineno = 0, 0
        try:
            if mesh.face_lines is not None:
                target = int(mesh.face_lines[k])
                while True:
                    lineno, tokens = self.lines.next_nonblank()
                    if lineno == target:
                        return lineno, tokens
            while self.lines.lineno + 1 < mesh._first_face_line:
                self.lines._raw_line()
            for _ in range(k + 1):
                lineno, tokens = self.lines.next_nonblank()
            return lineno, tokens
        finally:
            self.lines.pos, self.lines.lineno = saved

    def build(self):
        scene = Scene(camera=self.camera)
        for tag, (attr, default, shown) in DEFAULTS.items():
            if attr in self.values:
                setattr(scene, attr, self.values[attr])
            else:
                setattr(scene, attr, default)
                scene.warnings.append(f"warning: no {tag}, using {shown}")
        scene.materials = self.materials
        scene.lights = self.lights
        if len(self.vertex_blocks) == 1:  # the usual one #VertexList: no 12 MB copy for 500k
            scene.vertices = self.vertex_blocks[0]
        else:
            scene.vertices = (np.concatenate(self.vertex_blocks) if self.vertex_blocks
                              else np.zeros((0, 3)))
        scene.spheres, scene.triangles, scene.meshes = self.spheres, self.triangles, self.meshes
        for m in scene.meshes:
            if m.face_lines is None:
                # The bulk path keeps no per-face lines; faces are consecutive non-blank lines.
                del m._first_face_line
        return scene


def parse_file(path):
    """Parse a scene file; raises SceneError with the first error, as the native parser does.

    Warnings for missing optional singletons are in ``scene.warnings`` (without the file name);
    print them as ``f"{path}: {w}"``.
    """
    try:
        with open(path, "rb") as f:
            if os.fstat(f.fileno()).st_size < MAP_FROM_BYTES:
                data = f.read()
            else:
                data = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as e:
        raise SceneError(path, None, f"cannot read file: {e.strerror or e}") from None
    try:
        return _Parser(path, data).parse()
    finally:
        if isinstance(data, mmap.mmap):
            data.close()


def parse_text(text, path="<string>"):
    """Parse a scene given as a string (tests and tools)."""
    return _Parser(path, text.encode() if isinstance(text, str) else text).parse()
