"""An independent float64 reference tracer of RULES.md, in numpy.

It shares no code with either engine: its own small parser (valid scenes only, no error
messages), intersection of every ray with every sphere and with every triangle whose padded box
it passes through (found down a tree of boxes, 32 children each), vectorised over (ray,
primitive) pairs.
It is slowish (seconds for the bundled and torture scenes) and written to follow RULES.md
literally, operation by operation, so that a correct double-precision tracer agrees with it bit
for bit before truncation:

- dot products sum x, y, z left to right; normalize divides by the length;
- triangles: the watertight test of native/bvh.h (Woop, Benthin, Wald 2013: the ray sheared
  onto its largest axis, edge functions of the projected vertices, inclusive bounds) with
  exact edge signs: a sign is taken from double only where the edge function is above its
  rounding bound (a per-edge bound here, a looser per-ray one first in native: both certify the
  exact sign), else from exact integer arithmetic on the vertices; t is Moller-Trumbore's,
  only det == 0 rejected, t > 0; sphere: smallest positive root of the half-b quadratic;
- equally near hits go to the primitive that comes first in the file;
- powers use the C library's pow (``math.pow``): numpy's vectorised power differs from it
  in the last bit for a few percent of inputs, which truncation would turn into pixel flips.

API: ``render_reference(path, reflection_miss='background')`` -> HxWx3 float64 (before
truncation); ``to_8bit(image)``; ``parse(path)`` -> ``RefScene``; ``primary_rays(scene)``.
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


def exact_edge_sign(p, q, o, d):
    """The exact sign of d.((p - o) x (q - o)) for double 3-vectors, in integers (every double
    is an integer multiple of 2^-1074; the scale changes no sign)."""
    def big(x):
        n, den = float(x).as_integer_ratio()
        return n << (1100 - den.bit_length() + 1)
    p, q, o, d = ([big(c) for c in v] for v in (p, q, o, d))
    a = [p[k] - o[k] for k in range(3)]
    b = [q[k] - o[k] for k in range(3)]
    value = (d[0] * (a[1] * b[2] - a[2] * b[1]) + d[1] * (a[2] * b[0] - a[0] * b[2])
             + d[2] * (a[0] * b[1] - a[1] * b[0]))
    return (value > 0) - (value < 0)


class _Shear:
    """Per-ray constants of the watertight test, as native/bvh.h's TriRay (vectorised)."""

    def __init__(self, o, d):
        self.o, self.d = o, d
        ad = np.abs(d)
        kz = np.where(ad[:, 0] >= ad[:, 1], np.where(ad[:, 0] >= ad[:, 2], 0, 2),
                      np.where(ad[:, 1] >= ad[:, 2], 1, 2))
        kx, ky = (kz + 1) % 3, (kz + 2) % 3
        rows = np.arange(len(d))
        swap = d[rows, kz] < 0
        kx, ky = np.where(swap, ky, kx), np.where(swap, kx, ky)
        self.kx, self.ky, self.kz = kx, ky, kz
        self.ox, self.oy, self.oz = o[rows, kx], o[rows, ky], o[rows, kz]
        self.sx = d[rows, kx] / d[rows, kz]
        self.sy = d[rows, ky] / d[rows, kz]
        self.valid = np.isfinite(self.sx) & np.isfinite(self.sy)

    def project(self, v, rows):
        """(x, y, rounding size of x, of y) of vertex v (one per ray, (len(rows), 3)) seen from
        the rays ``rows``."""
        k = np.arange(len(rows))
        az = v[k, self.kz[rows]] - self.oz[rows]
        ax = v[k, self.kx[rows]] - self.ox[rows]
        ay = v[k, self.ky[rows]] - self.oy[rows]
        mx, my = self.sx[rows] * az, self.sy[rows] * az
        return ax - mx, ay - my, np.abs(ax) + np.abs(mx), np.abs(ay) + np.abs(my)

    @staticmethod
    def edge(p, q):
        """The edge function q.x p.y - q.y p.x (edge p -> q) and the sign it certainly has
        (0 where it is within its rounding bound, see native/bvh.h)."""
        e = q[0] * p[1] - q[1] * p[0]
        bound = 2e-15 * (q[2] * p[3] + q[3] * p[2])
        return e, np.where(e > bound, 1, np.where(e < -bound, -1, 0))

    def inside(self, verts, rows):
        """Whether each ray of ``rows`` passes through the closed triangle ``verts`` (exact
        edge signs); a vertex is a 3-vector, or one per ray ((len(rows), 3))."""
        verts = [np.broadcast_to(v, (len(rows), 3)) for v in verts]
        proj = [self.project(v, rows) for v in verts]
        edges = [(0, 1), (1, 2), (2, 0)]  # a -> b, b -> c, c -> a
        signs = [self.edge(proj[i], proj[j])[1] for i, j in edges]
        unsure = [s == 0 for s in signs]
        sure = np.stack(signs)
        # Where the certain signs already disagree the triangle is missed whatever the rest.
        valid = self.valid[rows]
        undecided = ~((sure > 0).any(axis=0) & (sure < 0).any(axis=0)) & valid
        for k, (i, j) in enumerate(edges):
            for r in np.flatnonzero(unsure[k] & undecided):
                ray = rows[r]
                signs[k][r] = exact_edge_sign(verts[j][r], verts[i][r], self.o[ray], self.d[ray])
        sw, su, sv = signs
        inside = ((sw >= 0) & (su >= 0) & (sv >= 0)) | ((sw <= 0) & (su <= 0) & (sv <= 0))
        return inside & ((sw != 0) | (su != 0) | (sv != 0)) & valid


def positive_part(x):
    """max(0, x) as C++'s std::max(0.0, x) computes it (a NaN gives 0)."""
    return np.where(x > 0, x, 0.0)


def c_pow(base, exponent):
    """The C library's pow (see the module docstring); pow(0, negative) is +inf as in C."""
    try:
        return math.pow(base, exponent)
    except (ValueError, OverflowError):
        return math.inf


BRANCH = 32           # children per box of the broad phase's tree (triangles per leaf box)
BATCH = 1 << 18       # (ray, box) pairs tested at a time: bounds the memory (~100 MB)


def _through_box(lo, hi, o, d):
    """Whether the rays (o, d) pass through the boxes [lo, hi] (xyz last): the slab test, NaN
    slabs ignored (fmax/fmin: nanmax/nanmin of the three axes, without their all-NaN warning)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = [((lo[:, k] - o[:, k]) / d[:, k], (hi[:, k] - o[:, k]) / d[:, k]) for k in range(3)]
    near = np.fmax(np.fmax(np.minimum(*t[0]), np.minimum(*t[1])), np.minimum(*t[2]))
    far = np.fmin(np.fmin(np.maximum(*t[0]), np.maximum(*t[1])), np.maximum(*t[2]))
    return ~((near > far) | (far < 0))


def _tree_order(centre):
    """Triangle indices ordered so that each run of BRANCH (and of BRANCH^2, ...) is a compact
    group: median splits along the widest axis, cut at multiples of BRANCH."""
    order = np.arange(len(centre))
    todo = [(0, len(order))]
    while todo:
        a, b = todo.pop()
        if b - a <= BRANCH:
            continue
        c = centre[order[a:b]]
        axis = np.argmax(c.max(axis=0) - c.min(axis=0))
        order[a:b] = order[a:b][np.argsort(c[:, axis], kind="stable")]
        m = a + math.ceil((b - a) / 2 / BRANCH) * BRANCH
        todo += [(a, m), (m, b)]
    return order


class _Geometry:
    """The primitives of a scene in file order, their per-primitive constants and shading
    arrays, and a tree of boxes over the triangles for the broad phase."""

    def __init__(self, scene):
        verts = np.array(scene.vertices, dtype=np.float64).reshape(-1, 3)
        prims = scene.prims
        self.is_sphere = np.array([p[0] == "sphere" for p in prims], dtype=bool)
        self.spheres, self.tris = np.flatnonzero(self.is_sphere), np.flatnonzero(~self.is_sphere)
        self.centre, self.radius = np.zeros((len(prims), 3)), np.ones(len(prims))
        for i in self.spheres:
            self.centre[i], self.radius[i] = verts[prims[i][2] - 1], prims[i][3]
        corners = np.array([prims[i][2] for i in self.tris], dtype=np.intp).reshape(-1, 3) - 1
        v0, v1, v2 = verts[corners[:, 0]], verts[corners[:, 1]], verts[corners[:, 2]]
        e1, e2 = v1 - v0, v2 - v0
        self.tri = [v0, v1, v2, e1, e2]  # per triangle, in self.tris order
        self.normal = np.zeros((len(prims), 3))
        self.normal[self.tris] = normalize(cross(e1, e2))
        mats = [scene.materials[p[1]] for p in prims]
        self.ka, self.kd, self.ks, self.km = (np.array([m[k] for m in mats]).reshape(-1, 3)
                                              for k in ("ka", "kd", "ks", "km"))
        self.phong = np.array([m["phong"] for m in mats], dtype=np.float64)
        # Each triangle's box padded by 1e-7 of its size (far more than any rounding: the boxes
        # only skip work, like native's BVH); levels[0]: these in tree order, levels[k + 1]: the
        # boxes of BRANCH consecutive boxes of levels[k], up to at most BRANCH boxes on top. A
        # box holds its children and the slab test is monotone in the box (correctly rounded
        # - and /), so it never rejects a ray one of its triangles' boxes lets through.
        lo, hi = np.minimum(np.minimum(v0, v1), v2), np.maximum(np.maximum(v0, v1), v2)
        pad = 1e-7 * (1.0 + np.abs(np.concatenate([lo, hi], axis=1)).max(axis=1))
        self.order = _tree_order((v0 + v1 + v2) / 3)
        self.levels = [((lo - pad[:, None])[self.order], (hi + pad[:, None])[self.order])]
        while len(self.levels[-1][0]) > BRANCH:
            runs = np.arange(0, len(self.levels[-1][0]), BRANCH)
            self.levels.append((np.minimum.reduceat(self.levels[-1][0], runs, axis=0),
                                np.maximum.reduceat(self.levels[-1][1], runs, axis=0)))

    def candidates(self, o, d):
        """Batches of (rays, triangles (indices into self.tris)): the pairs whose ray passes
        through the triangle's padded box."""
        top = len(self.levels[-1][0])
        step = max(1, BATCH // max(1, top))
        for start in range(0, len(o), step):
            rays = np.arange(start, min(start + step, len(o)))
            rows, box = np.repeat(rays, top), np.tile(np.arange(top), len(rays))
            yield from self._descend(len(self.levels) - 1, rows, box, o, d)

    def _descend(self, level, rows, box, o, d):
        """candidates' batches under the (ray rows[k], box box[k] of levels[level]) pairs."""
        lo, hi = self.levels[level]
        through = _through_box(lo[box], hi[box], o[rows], d[rows])
        rows, box = rows[through], box[through]
        if level == 0:
            yield rows, self.order[box]
            return
        for k in range(0, len(rows), BATCH // BRANCH):  # each pair to the pairs of the children
            child = (box[k:k + BATCH // BRANCH, None] * BRANCH + np.arange(BRANCH)).ravel()
            r = np.repeat(rows[k:k + BATCH // BRANCH], BRANCH)
            real = child < len(self.levels[level - 1][0])
            yield from self._descend(level - 1, r[real], child[real], o, d)

    def sphere_t(self, index, o, d):
        """t of sphere ``index`` along every ray, or -1 where it is missed."""
        with np.errstate(divide="ignore", invalid="ignore"):
            centre, radius = self.centre[index], self.radius[index]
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

    def triangle_t(self, tri, o, d, shear, rows):
        """t of triangle ``tri[k]`` (an index into self.tris) along ray ``rows[k]``, or -1
        where it is missed (``shear``: all rays' _Shear)."""
        o, d = o[rows], d[rows]
        v0, v1, v2, e1, e2 = (a[tri] for a in self.tri)
        with np.errstate(divide="ignore", invalid="ignore"):
            inside = shear.inside((v0, v1, v2), rows)
            det = dot(e1, cross(d, e2))
            qvec = cross(o - v0, e1)
            t = dot(e2, qvec) / det
            ok = inside & (det != 0) & (t > 0)
            return np.where(ok, t, -1.0)

    def hits(self, o, d):
        """Batches of (rays, primitive indices, t): every sphere with every ray, every triangle
        with its candidate rays; t is -1 where missed."""
        shear = _Shear(o, d)
        everyone = np.arange(len(o))
        for index in self.spheres:
            yield everyone, np.full(len(o), index), self.sphere_t(index, o, d)
        for rows, tri in self.candidates(o, d):
            yield rows, self.tris[tri], self.triangle_t(tri, o, d, shear, rows)

    def closest(self, o, d):
        """(t, primitive index) of the nearest hit per ray; index -1 where nothing is hit."""
        rows, prim, t = [np.empty(0, dtype=np.intp)], [np.empty(0, dtype=np.intp)], [np.empty(0)]
        for r, p, tr in self.hits(o, d):
            ok = (tr > 0) & (tr < np.inf)  # a t of inf never beat the initial inf
            rows.append(r[ok]), prim.append(p[ok]), t.append(tr[ok])
        rows, prim, t = np.concatenate(rows), np.concatenate(prim), np.concatenate(t)
        # Per ray the smallest t, and of equally near ones the primitive first in the file.
        order = np.lexsort((prim, t, rows))
        rows, prim, t = rows[order], prim[order], t[order]
        first = np.flatnonzero(np.diff(rows, prepend=-1))
        best_t = np.full(len(o), np.inf)
        best = np.full(len(o), -1)
        best_t[rows[first]] = t[first]
        best[rows[first]] = prim[first]
        return best_t, best

    def occluded(self, o, d, tmax):
        blocked = np.zeros(len(o), dtype=bool)
        for rows, _, t in self.hits(o, d):
            blocked[rows[(t > 0) & (t < tmax[rows])]] = True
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
    n = geo.normal[prim]
    sphere = geo.is_sphere[prim]
    n[sphere] = (p[sphere] - geo.centre[prim[sphere]]) / geo.radius[prim[sphere], None]
    ka, kd, ks, km, phong = geo.ka[prim], geo.kd[prim], geo.ks[prim], geo.km[prim], geo.phong[prim]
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
    o, d = primary_rays(scene)
    return _trace(scene, geo, o, d, 0, scene.background).reshape(scene.height, scene.width, 3)


def primary_rays(scene):
    """(origins, directions), (H*W, 3) each, row by row from the top: RULES.md's camera."""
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
    return np.tile(e, (len(d), 1)), d


def to_8bit(image):
    """RULES.md's output rule: floor(min(max(c, 0), 255)), NaN as 0."""
    image = np.nan_to_num(np.asarray(image, dtype=np.float64), nan=0.0)
    return np.floor(np.clip(image, 0.0, 255.0)).astype(np.uint8)
