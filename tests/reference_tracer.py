"""An independent float64 reference tracer of RULES.md, in numpy.

It shares no code with either engine: its own small parser (valid scenes only, no error
messages), brute-force intersection of every ray with every primitive, vectorised over rays.
It is slow (fine for the small scenes in ``scenes/`` and the corpus) and written to follow
RULES.md literally, operation by operation, so that a correct double-precision tracer agrees
with it bit for bit before truncation:

- dot products sum x, y, z left to right; normalize divides by the length;
- Moller-Trumbore with inclusive bounds, only det == 0 rejected, t > 0; sphere: smallest
  positive root of the half-b quadratic;
- equally near hits go to the primitive that comes first in the file;
- powers use the C library's pow (``math.pow``): numpy's vectorised power differs from it
  in the last bit for a few percent of inputs, which truncation would turn into pixel flips.

API: ``render_reference(path, reflection_miss='background')`` -> HxWx3 float64 (before
truncation); ``to_8bit(image)``; ``parse(path)`` -> ``RefScene``.
"""

import math
from dataclasses import dataclass, field

import numpy as np

SINGLETON_DEFAULTS = {
    "#BackgroundColor": [0.0, 0.0, 0.0],
    "#MaxRecursionDepth": [0.0],
    "#ShadowRayEpsilon": [1e-3],
    "#AmbientLight": [0.0, 0.0, 0.0],
}

# Number of fixed lines after each tag; None: then any number of further lines.
FIXED_LINES = {
    "#BackgroundColor": 1, "#MaxRecursionDepth": 1, "#ShadowRayEpsilon": 1, "#Camera": 6,
    "#Material": 6, "#AmbientLight": 1, "#PointLight": 3, "#VertexList": 0, "#Sphere": 4,
    "#Triangle": 3, "#Mesh": 2,
}


@dataclass
class RefScene:
    background: np.ndarray
    max_depth: int
    epsilon: float
    ambient: np.ndarray
    eye: np.ndarray
    gaze: np.ndarray
    up: np.ndarray
    near_plane: tuple
    near_distance: float
    width: int
    height: int
    materials: dict = field(default_factory=dict)   # id -> dict of arrays
    lights: list = field(default_factory=list)      # (position, intensity), file order
    vertices: list = field(default_factory=list)
    prims: list = field(default_factory=list)       # ("sphere", mat, centre index, r) / ("tri", mat, (i, j, k))


def _blocks(path):
    """(tag, [value lines as token lists]) in file order."""
    with open(path, "rb") as f:
        text = f.read().decode("utf-8")
    blocks = []
    for raw in text.split("\n"):
        tokens = raw.replace("\r", " ").replace("\t", " ").split(" ")
        tokens = [t for t in tokens if t]
        if not tokens:
            continue
        if tokens[0].startswith("#"):
            blocks.append((tokens[0], []))
        else:
            blocks[-1][1].append(tokens)
    return blocks


def parse(path):
    """Read a scene that is known to be valid (no checks, no messages)."""
    singletons = dict(SINGLETON_DEFAULTS)
    camera = None
    materials, lights, vertices, prims = {}, [], [], []
    for tag, lines in _blocks(path):
        nums = [[float(t) for t in line] for line in lines]
        if tag in SINGLETON_DEFAULTS:
            singletons[tag] = nums[0]
        elif tag == "#Camera":
            camera = nums
        elif tag == "#Material":
            materials[int(lines[0][0])] = {
                "ka": np.array(nums[1]), "kd": np.array(nums[2]), "ks": np.array(nums[3]),
                "phong": nums[4][0], "km": np.array(nums[5]),
            }
        elif tag == "#PointLight":
            lights.append((np.array(nums[1]), np.array(nums[2])))
        elif tag == "#VertexList":
            vertices.extend(nums)
        elif tag == "#Sphere":
            prims.append(("sphere", int(lines[1][0]), int(lines[2][0]), nums[3][0]))
        elif tag == "#Triangle":
            prims.append(("tri", int(lines[1][0]), tuple(int(t) for t in lines[2])))
        elif tag == "#Mesh":
            for face in lines[2:]:
                prims.append(("tri", int(lines[1][0]), tuple(int(t) for t in face)))
        else:
            raise ValueError(f"{path}: unknown tag {tag}")
    return RefScene(
        background=np.array(singletons["#BackgroundColor"]),
        max_depth=int(singletons["#MaxRecursionDepth"][0]),
        epsilon=singletons["#ShadowRayEpsilon"][0],
        ambient=np.array(singletons["#AmbientLight"]),
        eye=np.array(camera[0]), gaze=np.array(camera[1]), up=np.array(camera[2]),
        near_plane=tuple(camera[3]), near_distance=camera[4][0],
        width=int(camera[5][0]), height=int(camera[5][1]),
        materials=materials, lights=lights, vertices=vertices, prims=prims,
    )


# --- vector helpers on (..., 3) arrays, each written out in the order RULES.md reads --------

def dot(a, b):
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def normalize(a):
    return a / np.sqrt(dot(a, a))[..., None]


def positive_part(x):
    """max(0, x) as C++'s std::max(0.0, x) computes it (a NaN gives 0)."""
    return np.where(x > 0, x, 0.0)


def c_pow(base, exponent):
    """The C library's pow (see the module docstring); pow(0, negative) is +inf as in C."""
    try:
        return math.pow(base, exponent)
    except (ValueError, OverflowError):
        return math.inf


class _Geometry:
    """The primitives of a scene in file order, with their per-primitive constants."""

    def __init__(self, scene):
        verts = np.array(scene.vertices, dtype=np.float64).reshape(-1, 3)
        self.kinds, self.material, self.data = [], [], []
        for p in scene.prims:
            if p[0] == "sphere":
                _, mat, centre, radius = p
                self.kinds.append("sphere")
                self.data.append((verts[centre - 1], radius))
            else:
                _, mat, (i, j, k) = p
                v0, v1, v2 = verts[i - 1], verts[j - 1], verts[k - 1]
                e1, e2 = v1 - v0, v2 - v0
                self.kinds.append("tri")
                self.data.append((v0, e1, e2, normalize(cross(e1, e2))))
            self.material.append(mat)

    def hit_t(self, index, o, d):
        """t of primitive ``index`` along each ray, or -1 where it is missed."""
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.kinds[index] == "sphere":
                centre, radius = self.data[index]
                oc = o - centre
                a = dot(d, d)
                b = dot(d, oc)
                c = dot(oc, oc) - radius * radius
                disc = b * b - a * c
                ok = disc >= 0
                sq = np.sqrt(np.where(ok, disc, 0.0))
                t1 = (-b - sq) / a
                t2 = (-b + sq) / a
                t = np.where(t1 > 0, t1, t2)
                return np.where(ok & (t > 0), t, -1.0)
            v0, e1, e2, _ = self.data[index]
            pvec = cross(d, e2)
            det = dot(e1, pvec)
            tvec = o - v0
            u = dot(tvec, pvec) / det
            qvec = cross(tvec, e1)
            v = dot(d, qvec) / det
            t = dot(e2, qvec) / det
            ok = (det != 0) & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1) & (t > 0)
            return np.where(ok, t, -1.0)

    def closest(self, o, d):
        """(t, primitive index) of the nearest hit per ray; index -1 where nothing is hit."""
        best_t = np.full(len(o), np.inf)
        best = np.full(len(o), -1)
        for index in range(len(self.kinds)):
            t = self.hit_t(index, o, d)
            nearer = (t > 0) & (t < best_t)  # strict: an equally near later primitive loses
            best_t = np.where(nearer, t, best_t)
            best = np.where(nearer, index, best)
        return best_t, best

    def occluded(self, o, d, tmax):
        blocked = np.zeros(len(o), dtype=bool)
        for index in range(len(self.kinds)):
            t = self.hit_t(index, o, d)
            blocked |= (t > 0) & (t < tmax)
        return blocked


def _trace(scene, geo, o, d, depth, miss_colour):
    """Colour along each ray (o, d: Nx3) at bounce count ``depth``."""
    colour = np.tile(miss_colour, (len(o), 1)).astype(np.float64)
    t, prim = geo.closest(o, d)
    hit = prim >= 0
    if not hit.any():
        return colour
    o, d, t, prim = o[hit], d[hit], t[hit], prim[hit]
    p = o + d * t[:, None]
    n = np.empty_like(p)
    ka, kd, ks, km = (np.empty_like(p) for _ in range(4))
    phong = np.empty(len(p))
    for index in np.unique(prim):
        sel = prim == index
        if geo.kinds[index] == "sphere":
            centre, radius = geo.data[index]
            n[sel] = (p[sel] - centre) / radius
        else:
            n[sel] = geo.data[index][3]
        mat = scene.materials[geo.material[index]]
        ka[sel], kd[sel], ks[sel], km[sel], phong[sel] = mat["ka"], mat["kd"], mat["ks"], mat["km"], mat["phong"]
    wo = -d
    c = ka * scene.ambient
    for position, intensity in scene.lights:
        to_light = position - p
        dist = np.sqrt(dot(to_light, to_light))
        l = to_light / dist[:, None]
        lit = ~geo.occluded(p + l * scene.epsilon, l, dist)
        if not lit.any():
            continue
        h = normalize(l[lit] + wo[lit])
        n_dot_l = positive_part(dot(n[lit], l[lit]))
        n_dot_h = positive_part(dot(n[lit], h))
        spec = np.array([c_pow(b, e) for b, e in zip(n_dot_h.tolist(), phong[lit].tolist())], dtype=np.float64)
        irradiance = intensity / (dist[lit] * dist[lit])[:, None]
        brdf = kd[lit] * n_dot_l[:, None] + ks[lit] * spec[:, None]
        c[lit] = c[lit] + irradiance * brdf
    mirror = (km != 0).any(axis=1) & (depth < scene.max_depth)
    if mirror.any():
        dm, nm = d[mirror], n[mirror]
        r = dm - nm * (2 * dot(dm, nm))[:, None]
        reflected = _trace(scene, geo, p[mirror] + r * scene.epsilon, r, depth + 1, scene.reflection_miss)
        c[mirror] = c[mirror] + km[mirror] * reflected
    colour[hit] = c
    return colour


def render_reference(path, reflection_miss="background"):
    """The image of a valid scene as HxWx3 float64, before truncation (row 0 = top)."""
    if reflection_miss not in ("background", "black"):
        raise ValueError("reflection_miss must be 'background' or 'black'")
    scene = parse(path)
    scene.reflection_miss = scene.background if reflection_miss == "background" else np.zeros(3)
    geo = _Geometry(scene)
    nx, ny = scene.width, scene.height
    left, right, bottom, top = scene.near_plane
    e = scene.eye
    w = -normalize(scene.gaze)
    u = normalize(cross(scene.up, w))
    v = cross(w, u)
    m = e - w * scene.near_distance
    q = m + u * left + v * top
    i = np.arange(nx, dtype=np.float64)
    j = np.arange(ny, dtype=np.float64)
    su = (i + 0.5) * (right - left) / nx
    sv = (j + 0.5) * (top - bottom) / ny
    s = (q + u * su[None, :, None]) - v * sv[:, None, None]      # (ny, nx, 3)
    d = normalize((s - e).reshape(-1, 3))
    o = np.tile(e, (len(d), 1))
    return _trace(scene, geo, o, d, 0, scene.background).reshape(ny, nx, 3)


def to_8bit(image):
    """RULES.md's output rule: floor(min(max(c, 0), 255)), NaN as 0."""
    image = np.nan_to_num(np.asarray(image, dtype=np.float64), nan=0.0)
    return np.floor(np.clip(image, 0.0, 255.0)).astype(np.uint8)
