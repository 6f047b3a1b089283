"""Each tag's block: its fixed fields (one line each) with their range checks, and the list body
of ``#VertexList`` / ``#Mesh``, collected into the parts the scene is built from.
"""

import math
import re

import numpy as np

from .errors import SceneError
from .lines import count_newlines
from .list_bodies import INT, INT32, NUM, bulk_body, regular_body
from .model import Camera, Material, Mesh, PointLight, Sphere, Triangle

NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
INTEGER = re.compile(r"[+-]?\d+")
MAX_PIXELS = 2 ** 26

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


class BlockReader:
    """Reads the blocks of one file from ``lines``, one tag at a time, into its lists."""

    def __init__(self, path, lines):
        self.path = str(path)
        self.lines = lines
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
        values = regular_body(data, kind, count, start, cut)
        if values is not None:  # one line per row: no need to count the lines
            self.lines.skip_to(end, lines=len(values) + count_newlines(data, cut, end))
            return values, None, first_line
        values = bulk_body(data[start:end], kind, count)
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
