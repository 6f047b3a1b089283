"""The scene's primitives in double precision, in the file's own order and coordinates: what
the edge decisions (watertight, near_edges) and precise mode work from.

``Geometry`` is built by ceng2mi.render.translate from the scene model, or read back from the
geometry file an exact XML export carries (``write_file`` / ``read_file``: a binary PLY, whose
``double`` properties keep every coordinate exactly; Mitsuba's own shapes hold float32 copies
moved to the camera, from which the file's doubles cannot be recovered). Both give the same
arrays, so ``render scene.xml`` decides every edge as ``render scene.txt`` does.

``camera_frame`` and ``native_rays`` are the native tracer's camera, in its order of operations.
Pure numpy: no Dr.Jit, no Mitsuba.
"""

import functools
from types import SimpleNamespace

import numpy as np

from . import index_sets
from .formulas import self_test_unsure


class Geometry:
    """The scene's primitives in double precision, in file order, looked up only where the
    refinement needs them (a 1M-triangle scene keeps no copy): ``vertices`` ((N, 3) float64, the
    file's), ``objects`` (file order: ``("sphere", centre, radius)``, ``("triangle", (3,)
    vertex indices)`` or ``("mesh", (F, 3) vertex indices)``, indices 0-based, or 1-based with
    ``one_based``), ``by_shape`` (Mitsuba shape id -> (first primitive index of each run, file
    index it starts at): a shape's primitives are runs of consecutive file indices), the camera
    (a ceng2mi.scene.model.Camera), the translation's shift, the point lights' positions
    ((L, 3) float64, the file's) and the shadow epsilon (for the shadow rays)."""

    def __init__(self, vertices, objects, by_shape, camera, shift, one_based=True,
                 lights=(), epsilon=1e-3):
        self.vertices, self.objects, self.by_shape = vertices, objects, by_shape
        self.lights = np.asarray(lights, dtype=np.float64).reshape(-1, 3)
        self.epsilon = float(epsilon)
        self.camera, self.base = camera, 1 if one_based else 0
        self.shift = np.asarray(shift, dtype=np.float64)
        self.tables = None  # near_edges.Tables, built at the first refine
        self._incident = None  # _by_vertex's
        self.coplanar = None  # coplanar.Coplanar, built at the first use
        sizes = [1 if kind != "mesh" else len(data[0]) for kind, *data in objects]
        self.starts = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        # per object: 0 a triangle, 1 a sphere, 2 a mesh; a single primitive's corners, radius
        self.kinds = np.array([{"triangle": 0, "sphere": 1, "mesh": 2}[o[0]] for o in objects] or [0])
        self.single = np.zeros((len(objects) or 1, 3), dtype=np.int64)
        self.radius = np.zeros(len(objects) or 1)
        for k, (what, *data) in enumerate(objects):
            if what == "sphere":
                self.single[k], self.radius[k] = data[0] - self.base, data[1]
            elif what == "triangle":
                self.single[k] = np.asarray(data[0]) - self.base

    def camera_frame(self):
        return camera_frame(self.camera)

    @functools.cached_property
    def self_test_unsure(self):
        """Whether native's shadow rays test their own surface by rounding (formulas); once
        per scene, not per render and light."""
        size = np.abs(self.vertices).max(initial=0.0) + self.radius.max(initial=0.0)
        return self_test_unsure(self.epsilon, size)

    def file_index(self, shape_id, prim):
        """The file index of primitives ``prim`` of Mitsuba shape ``shape_id``."""
        local, first = self.by_shape[shape_id]
        run = np.searchsorted(local, prim, "right") - 1
        return first[run] + (prim - local[run])

    @functools.cached_property
    def _runs(self):
        """by_shape read backwards: per run of file indices (sorted), its first file index,
        its shape's number in by_shape's order and its first primitive there."""
        runs = [(first, number, local) for number, (locals_, firsts) in
                enumerate(self.by_shape.values()) for local, first in zip(locals_, firsts)]
        return tuple(np.array(x, dtype=np.int64).reshape(-1) for x in zip(*sorted(runs))) \
            if runs else (np.zeros(1, dtype=np.int64),) * 3

    def shape_prims(self, files):
        """(the shape's number in ``by_shape``'s order, the primitive's index in that shape)
        of file indices ``files``."""
        first, number, local = self._runs
        run = np.searchsorted(first, files, "right") - 1
        return number[run], local[run] + (files - first[run])

    def object_of(self, prims):
        """The file's object (0-based: its #Sphere, #Triangle or #Mesh) of file indices."""
        return np.searchsorted(self.starts, prims, "right") - 1

    def corners(self, prims):
        """(kind: 0 triangle, 1 sphere; (K, 3) 0-based vertex indices, a sphere's centre 3
        times; the object of each) of file indices ``prims``."""
        obj = self.object_of(prims)
        kind = (self.kinds[obj] == 1).astype(np.int64)
        corners = self.single[obj]
        meshes = self.kinds[obj] == 2
        for k in index_sets.unique(obj[meshes]).tolist():
            sel = obj == k
            corners[sel] = np.asarray(self.objects[k][1][prims[sel] - self.starts[k]]) - self.base
        return kind, corners, obj

    def prims(self, prims):
        """(kind, a, b, c) of file indices ``prims``: a triangle's vertices, a sphere's centre
        in ``a`` and radius in ``b[:, 0]``."""
        kind, corners, obj = self.corners(prims)
        a, b, c = (self.vertices[corners[:, k]] for k in range(3))
        sph = kind == 1
        b[sph] = 0.0
        b[sph, 0] = self.radius[obj[sph]]
        return kind, a, b, c

    def sharing(self, slots, prims):
        """For (slot, triangle) pairs: every (slot, triangle sharing a vertex with it) pair."""
        faces, start = self._by_vertex()
        _, corners, _ = self.corners(prims)
        v = corners.ravel()
        count = start[v + 1] - start[v]
        first = np.repeat(start[v], count)
        within = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        return np.repeat(np.repeat(slots, 3), count), faces[first + within]

    def across(self, prims):
        """(K, 3) file indices: the triangles sharing an edge (two vertices) with each of the
        triangles ``prims`` (numpy), -1 where fewer and for a sphere (where more than two
        triangles share an edge, the first three found)."""
        out = np.full((len(prims), 3), -1, dtype=np.int64)
        tri = np.flatnonzero(self.corners(prims)[0] == 0)
        at, faces = self.sharing(tri, prims[tri])
        # sharing names a triangle once per vertex shared: twice, an edge (three times: itself)
        count = int(self.starts[-1])
        key = np.sort(at * count + faces)
        if not len(key):
            return out
        first = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
        runs = np.diff(np.concatenate([first, [len(key)]]))
        row, face = np.divmod(key[first[runs == 2]], count)
        rank = np.arange(len(row)) - np.searchsorted(row, row)  # (rows sorted: k-th of its row)
        keep = rank < 3
        out[row[keep], rank[keep]] = face[keep]
        return out

    def _by_vertex(self):
        """(triangles, start): the triangles (file indices) at vertex v are
        triangles[start[v]:start[v + 1]] (built once, at the first use)."""
        if self._incident is None:
            kind, corners, _ = self.corners(np.arange(self.starts[-1], dtype=np.int64))
            tri = np.flatnonzero(kind == 0)
            v = corners[tri].ravel()
            bits = len(v).bit_length()
            if (len(self.vertices) + 1).bit_length() + bits <= 63:
                # (np.sort of (vertex, position) packed: 4x faster than argsort, same order)
                packed = np.sort(v << bits | np.arange(len(v)))
                order, v = packed & ((1 << bits) - 1), packed >> bits
            else:
                order = np.argsort(v, kind="stable")
                v = v[order]
            start = np.searchsorted(v, np.arange(len(self.vertices) + 1))
            self._incident = (np.repeat(tri, 3)[order], start)
        return self._incident


def _dot(x, y):
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def _cross(x, y):
    return np.stack([x[..., 1] * y[..., 2] - x[..., 2] * y[..., 1],
                     x[..., 2] * y[..., 0] - x[..., 0] * y[..., 2],
                     x[..., 0] * y[..., 1] - x[..., 1] * y[..., 0]], axis=-1)


def _normalize(x):
    return x / np.sqrt(_dot(x, x))[..., None]


def native_normals(kind, a, b, c, p):
    """Native's normals at points ``p`` of primitives (Geometry.prims' kind, a, b, c): a
    triangle's (b - a) x (c - a) normalized (file order), a sphere's (p - centre) / radius."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where((kind == 0)[:, None], _normalize(_cross(b - a, c - a)),
                        (p - a) / b[:, :1])


def camera_frame(camera):
    """The native tracer's camera (RULES.md), in its order of operations: the eye e, the image
    plane's axes u and v, its top-left corner q, and its width and height (r - l, t - b)."""
    e = np.asarray(camera.position, dtype=np.float64)
    w = -_normalize(np.asarray(camera.gaze, dtype=np.float64))
    u = _normalize(_cross(np.asarray(camera.up, dtype=np.float64), w))
    v = _cross(w, u)
    m = e - w * float(camera.near_distance)
    left, right, bottom, top = (float(x) for x in camera.near_plane)
    q = m + u * left + v * top
    return e, u, v, q, (right - left, top - bottom)


def native_rays(camera, pixels):
    """(origin, direction) of the native tracer's primary rays for flat pixel indices, in its
    order of operations (RULES.md's camera), in the file's coordinates."""
    j, i = np.divmod(pixels, camera.width)
    return native_rays_at(camera, i, j)


def native_rays_at(camera, i, j):
    """native_rays of columns ``i`` and rows ``j`` (the centres of pixels outside the image
    too: -1, width, height)."""
    e, u, v, q, span = camera_frame(camera)
    su = (i + 0.5) * span[0] / camera.width
    sv = (j + 0.5) * span[1] / camera.height
    s = (q + u * su[:, None]) - v * sv[:, None]
    return np.tile(e, (len(i), 1)), _normalize(s - e)




# -- the geometry file (exact XML exports) --------------------------------------------------------
# A binary little-endian PLY: the file's vertices (``vertex``: double x y z), its objects in file
# order (``object``: kind 0 triangle / 1 sphere / 2 mesh, how many faces of ``face`` it owns, a
# sphere's centre vertex and radius), every triangle and mesh face (``face``: 0-based vertex
# indices, file order), ``run`` (Geometry.by_shape: shape number, first primitive of the run in
# that shape, file index it starts at; the shapes' ids are ``comment shape <number> <id>``
# lines), the lights (``light``) and ``scene`` (the camera, the translation's shift, the shadow
# epsilon). Every coordinate is the scene file's double, bit for bit.
KINDS = {"triangle": 0, "sphere": 1, "mesh": 2}
_LAYOUT = {
    "vertex": [("x", "<f8"), ("y", "<f8"), ("z", "<f8")],
    "object": [("kind", "u1"), ("faces", "<i4"), ("center", "<i4"), ("radius", "<f8")],
    "face": [("count", "u1"), ("vertex_indices", "<i4", (3,))],
    "run": [("shape", "<i4"), ("local", "<i8"), ("first", "<i8")],
    "light": [("x", "<f8"), ("y", "<f8"), ("z", "<f8")],
    "scene": [(n, "<f8") for n in ("px", "py", "pz", "gx", "gy", "gz", "ux", "uy", "uz", "left",
                                    "right", "bottom", "top", "near", "sx", "sy", "sz",
                                    "epsilon")] + [("width", "<i4"), ("height", "<i4")],
}
_PLY_TYPES = {"<f8": "double", "<i4": "int", "<i8": "int64", "u1": "uchar"}


def write_file(path, geometry):
    """``geometry`` (a Geometry) as the PLY file ``path``."""
    g, base = geometry, geometry.base
    objects = np.zeros(len(g.objects), dtype=_LAYOUT["object"])
    faces = []
    for k, (kind, *data) in enumerate(g.objects):
        objects[k]["kind"] = KINDS[kind]
        if kind == "sphere":
            objects[k]["center"], objects[k]["radius"] = int(data[0]) - base, data[1]
        else:
            f = np.asarray(data[0], dtype=np.int64).reshape(-1, 3) - base
            objects[k]["faces"] = len(f)
            faces.append(f)
    face = np.zeros(sum(len(f) for f in faces), dtype=_LAYOUT["face"])
    face["count"] = 3
    if faces:
        face["vertex_indices"] = np.concatenate(faces)
    names = list(g.by_shape)
    runs = [(s, lo, fi) for s, name in enumerate(names)
            for lo, fi in zip(*(np.asarray(x, dtype=np.int64) for x in g.by_shape[name]))]
    run = np.array(runs, dtype=_LAYOUT["run"])
    c = g.camera
    scene = np.array([(*c.position, *c.gaze, *c.up, *c.near_plane, c.near_distance, *g.shift,
                       g.epsilon, c.width, c.height)], dtype=_LAYOUT["scene"])
    vertex = np.ascontiguousarray(g.vertices, dtype=np.float64).view(_LAYOUT["vertex"]).ravel()
    light = np.ascontiguousarray(g.lights, dtype=np.float64).view(_LAYOUT["light"]).ravel()
    elements = {"vertex": vertex, "object": objects, "face": face, "run": run, "light": light,
                "scene": scene}
    lines = ["ply", "format binary_little_endian 1.0",
             "comment ceng2mi: the scene file's geometry in double precision, file order"]
    lines += [f"comment shape {s} {name}" for s, name in enumerate(names)]
    for name, array in elements.items():
        lines.append(f"element {name} {len(array)}")
        for field, kind, *shape in _LAYOUT[name]:
            if shape:
                lines.append(f"property list uchar {_PLY_TYPES[kind]} {field}")
            elif not (name == "face" and field == "count"):
                lines.append(f"property {_PLY_TYPES[kind]} {field}")
    with open(path, "wb") as out:
        out.write(("\n".join(lines + ["end_header"]) + "\n").encode("ascii"))
        for array in elements.values():
            out.write(array.tobytes())


def read_file(path):
    """The Geometry written by write_file (0-based indices)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if header[:2] != ["ply", "format binary_little_endian 1.0"]:
        raise ValueError(f"ceng2mi_whitted: {path}: not a ceng2mi geometry file")
    names, counts = {}, {}
    for line in header:
        words = line.split()
        if words[:2] == ["comment", "shape"]:
            names[int(words[2])] = " ".join(words[3:])
        elif words[0] == "element":
            counts[words[1]] = int(words[2])
    if list(counts) != list(_LAYOUT):
        raise ValueError(f"ceng2mi_whitted: {path}: unexpected elements {list(counts)}")
    arrays, at = {}, end
    for name, count in counts.items():
        dtype = np.dtype(_LAYOUT[name])
        arrays[name] = np.frombuffer(data, dtype=dtype, count=count, offset=at)
        at += dtype.itemsize * count
    vertices = arrays["vertex"].view("<f8").reshape(-1, 3).astype(np.float64)
    faces = arrays["face"]["vertex_indices"].astype(np.int64)
    objects, first = [], 0
    for kind, count, center, radius in arrays["object"].tolist():
        if kind == 1:
            objects.append(("sphere", center, radius))
        elif kind == 0:
            objects.append(("triangle", tuple(faces[first].tolist())))
        else:
            objects.append(("mesh", faces[first:first + count]))
        first += count
    by_shape = {}
    for s, name in sorted(names.items()):
        mine = arrays["run"][arrays["run"]["shape"] == s]
        by_shape[name] = (mine["local"].astype(np.int64), mine["first"].astype(np.int64))
    s = arrays["scene"][0]
    camera = SimpleNamespace(position=(s["px"], s["py"], s["pz"]), gaze=(s["gx"], s["gy"], s["gz"]),
                             up=(s["ux"], s["uy"], s["uz"]),
                             near_plane=(s["left"], s["right"], s["bottom"], s["top"]),
                             near_distance=float(s["near"]), width=int(s["width"]),
                             height=int(s["height"]))
    lights = arrays["light"].view("<f8").reshape(-1, 3).astype(np.float64)
    return Geometry(vertices, objects, by_shape, camera, (s["sx"], s["sy"], s["sz"]),
                    one_based=False, lights=lights, epsilon=float(s["epsilon"]))


def precise_tables(geometry):
    """The integrator's precise-mode geometry (``precise_geometry``: shape id -> ("mesh", a,
    b, c) or ("sphere", centre, radius), moved by the shift in double) from a Geometry: the
    same arrays ceng2mi.render.translate.scene_dict makes from the scene model."""
    g, out = geometry, {}
    for name, (local, first) in g.by_shape.items():
        obj = g.object_of(first)
        sizes = g.starts[obj + 1] - g.starts[obj]
        prims = np.concatenate([np.arange(f, f + n) for f, n in zip(first.tolist(), sizes.tolist())])
        kind, corners, _ = g.corners(prims)
        if kind[0] == 1:
            out[name] = ("sphere", g.vertices[corners[0, 0]] - g.shift, float(g.radius[obj[0]]))
        else:
            a = g.vertices[corners[:, 0]] - g.shift
            out[name] = ("mesh", a, g.vertices[corners[:, 1]] - g.shift - a,
                         g.vertices[corners[:, 2]] - g.shift - a)
    return out
