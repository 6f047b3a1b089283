"""The pieces random_scenes builds its scenes from: a scene being written (``Scene``: vertices,
objects, materials, lights, written as the homework's text by bench.scenes.SceneText), random
materials, and the meshes a course's scenes hold: fans, quad grids, closed boxes and knife
edges.

Numbers are rounded for readability, then written with ``repr(float)``, so both engines read
the very same doubles.
"""

import math

from .scenes import Material, SceneText

PHONGS = (1, 2, 5, 10, 20, 50, 100, 300, 1000, 2000)


# -- small vector helpers --------------------------------------------------------------------
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def mul(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    n = math.sqrt(dot(a, a))
    return mul(a, 1.0 / n)


def rounded(x, digits=4):
    """A number as the file holds it: rounded to ``digits`` (None: as it is)."""
    x = float(round(x, digits)) if digits is not None else float(x)
    return x + 0.0  # (+0.0 turns -0.0 into 0.0)


def rounded_vec(v, digits=4):
    return tuple(rounded(x, digits) for x in v)


# -- the scene being built ---------------------------------------------------------------------
class Scene:
    def __init__(self):
        self.vertices = []
        self.spheres = []    # (material, vertex index, radius)
        self.triangles = []  # (material, (i, j, k))
        self.meshes = []     # (material, [(i, j, k), ...])
        self.materials = []  # dicts
        self.lights = []     # (position, intensity)
        self.digits = 4      # None: exact (aligned scenes, dyadic numbers)
        self.kinds = []      # what objects went in, for the features

    def vertex(self, p):
        self.vertices.append(tuple(float(x) for x in p))
        return len(self.vertices)

    def quad(self, faces, a, b, c, d):
        """Two counter-clockwise triangles of the quad a b c d (a..d counter-clockwise)."""
        faces.append((a, b, c))
        faces.append((a, c, d))

    def text(self, **camera):
        """The homework's text of the scene (SceneText), its numbers rounded to ``digits``;
        ``camera``: SceneText's other fields, rounded already."""
        d = self.digits
        out = SceneText(**camera)
        out.materials = [Material(*(rounded_vec(m[k]) for k in ("ka", "kd", "ks")),
                                  rounded(m["phong"]), rounded_vec(m["km"]))
                         for m in self.materials]
        out.lights = [(rounded_vec(p, d), rounded_vec(i, 1)) for p, i in self.lights]
        out.vertices = [rounded_vec(v, d) for v in self.vertices]
        out.spheres = [(m, c, rounded(r, d)) for m, c, r in self.spheres]
        out.triangles, out.meshes = self.triangles, self.meshes
        return out.text()


# -- pieces --------------------------------------------------------------------------------------
def random_material(rng, mirror_chance):
    base = [rng.uniform(0.25, 1.0) for _ in range(3)]
    ka = [b * rng.uniform(0.0, 0.3) for b in base]
    kd = [b * rng.uniform(0.3, 1.0) for b in base]
    s = rng.choice((0.0, rng.uniform(0.1, 1.0)))
    ks = [s] * 3 if rng.random() < 0.7 else [rng.uniform(0, 1) for _ in range(3)]
    km = [0.0] * 3
    if rng.random() < mirror_chance:
        g = rng.choice((1.0, rng.uniform(0.2, 0.9)))
        km = [g] * 3 if rng.random() < 0.7 else [rng.uniform(0.2, 1.0) for _ in range(3)]
        kd = [x * rng.uniform(0.0, 0.5) for x in kd]
    return {"ka": ka, "kd": kd, "ks": ks, "phong": rng.choice(PHONGS), "km": km}


def add_fan(sc, rng, mat, centre, radius, spokes, lift, angles=None):
    """``spokes`` triangles around ``centre`` in a horizontal plane, the centre raised by
    ``lift`` (a flat fan at 0, a pyramid roof otherwise); counter-clockwise seen from above."""
    c = sc.vertex(add(centre, (0.0, lift, 0.0)))
    if angles is None:
        start = rng.uniform(0, 2 * math.pi)
        angles = [start + 2 * math.pi * k / spokes for k in range(spokes)]
    ring = [sc.vertex(add(centre, (radius * math.cos(a), 0.0, -radius * math.sin(a))))
            for a in angles]
    faces = [(c, ring[k], ring[(k + 1) % len(ring)]) for k in range(len(ring))]
    sc.meshes.append((mat, faces))
    sc.kinds.append("fan")


def add_grid(sc, rng, mat_a, mat_b, origin, step_u, step_v, nu, nv, reverse=False):
    """A grid of nu x nv quads from ``origin`` along the vectors step_u, step_v, two
    triangles each (normal along step_u x step_v; the other way with ``reverse``), as one mesh
    per material (a checkerboard of two meshes when mat_b)."""
    idx = {}
    for a in range(nu + 1):
        for b in range(nv + 1):
            idx[a, b] = sc.vertex(add(origin, add(mul(step_u, a), mul(step_v, b))))
    faces = {mat_a: [], mat_b: []}
    flip = rng.random() < 0.3  # the other diagonal
    for a in range(nu):
        for b in range(nv):
            m = mat_a if (a + b) % 2 == 0 or mat_b is None else mat_b
            p, q, r, s = idx[a, b], idx[a + 1, b], idx[a + 1, b + 1], idx[a, b + 1]
            if flip:
                p, q, r, s = q, r, s, p
            if reverse:
                p, q, r, s = s, r, q, p
            sc.quad(faces[m], p, q, r, s)
    for m, f in faces.items():
        if f:
            sc.meshes.append((m, f))
    sc.kinds.append("grid")


def add_box(sc, rng, mat, centre, size, yaw):
    """A closed box of 12 outward-wound triangles, turned by ``yaw`` about y."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy, hz = (x / 2 for x in size)
    v = {}
    for i, dx in enumerate((-hx, hx)):
        for j, dy in enumerate((-hy, hy)):
            for k, dz in enumerate((-hz, hz)):
                v[i, j, k] = sc.vertex(add(centre, (c * dx + s * dz, dy, -s * dx + c * dz)))
    f = []
    # each face counter-clockwise seen from outside
    sc.quad(f, v[0, 0, 1], v[1, 0, 1], v[1, 1, 1], v[0, 1, 1])  # +z
    sc.quad(f, v[1, 0, 0], v[0, 0, 0], v[0, 1, 0], v[1, 1, 0])  # -z
    sc.quad(f, v[1, 0, 1], v[1, 0, 0], v[1, 1, 0], v[1, 1, 1])  # +x
    sc.quad(f, v[0, 0, 0], v[0, 0, 1], v[0, 1, 1], v[0, 1, 0])  # -x
    sc.quad(f, v[0, 1, 1], v[1, 1, 1], v[1, 1, 0], v[0, 1, 0])  # +y
    sc.quad(f, v[0, 0, 0], v[1, 0, 0], v[1, 0, 1], v[0, 0, 1])  # -y
    sc.meshes.append((mat, f))
    sc.kinds.append("box")


def add_knife(sc, rng, mat_a, mat_b, base, length, width, angle_deg, yaw):
    """Two triangles (or two quads) meeting along a ridge at a sharp angle: a thin roof."""
    half = math.radians(angle_deg) / 2
    c, s = math.cos(yaw), math.sin(yaw)
    h = width / math.tan(half) if half > 0 else width

    def at(x, y, z):
        return add(base, (c * x + s * z, y, -s * x + c * z))

    r0, r1 = sc.vertex(at(-length / 2, h, 0)), sc.vertex(at(length / 2, h, 0))
    a0, a1 = sc.vertex(at(-length / 2, 0, width)), sc.vertex(at(length / 2, 0, width))
    b0, b1 = sc.vertex(at(-length / 2, 0, -width)), sc.vertex(at(length / 2, 0, -width))
    if rng.random() < 0.5:  # two triangles only, sharing the ridge
        sc.triangles.append((mat_a, (r0, a1, r1)))
        sc.triangles.append((mat_b, (r0, r1, b1)))
    else:
        sc.meshes.append((mat_a, [(r0, a0, a1), (r0, a1, r1)]))
        sc.meshes.append((mat_b, [(r0, r1, b1), (r0, b1, b0)]))
    sc.kinds.append("knife")
