"""Small homework scenes written as text, for the stability sweeps of ``ceng2mi bench``.

Each generator returns the scene file's text. The sweeps change one thing at a time (the
scene's scale, its distance from the origin, the shadow epsilon, the recursion depth, the view
angle, the size of the triangles) around a base scene that has what float32 can get wrong:
shadows on a ground plane, a mirror, spheres and triangles, two lights.

Written here rather than taken from ``procedural`` because the sweeps need transformed copies
of one exact scene (every point scaled and moved the same way), not large meshes.
"""

import math
from dataclasses import dataclass, field


def _num(x):
    # repr() round-trips a double exactly, so both engines read the very same value.
    return repr(float(x))


def _vec(v):
    return " ".join(_num(c) for c in v)


@dataclass
class Material:
    ambient: tuple = (0.1, 0.1, 0.1)
    diffuse: tuple = (0.6, 0.6, 0.6)
    specular: tuple = (0.3, 0.3, 0.3)
    phong: float = 20.0
    mirror: tuple = (0.0, 0.0, 0.0)


@dataclass
class SceneText:
    """The homework scene as lists; ``text()`` writes it in the order homework.txt shows."""

    width: int = 128
    height: int = 128
    background: tuple = (20, 30, 60)
    depth: int = 0
    epsilon: float = 1e-3
    eye: tuple = (0.0, 0.0, 5.0)
    gaze: tuple = (0.0, 0.0, -1.0)
    up: tuple = (0.0, 1.0, 0.0)
    near_plane: tuple = (-1.0, 1.0, -1.0, 1.0)
    near_distance: float = 1.0
    ambient_light: tuple = (25.0, 25.0, 25.0)
    materials: list = field(default_factory=list)
    lights: list = field(default_factory=list)  # (position, intensity)
    vertices: list = field(default_factory=list)
    spheres: list = field(default_factory=list)  # (material index 1.., centre vertex 1.., radius)
    triangles: list = field(default_factory=list)  # (material, (v1, v2, v3))
    meshes: list = field(default_factory=list)  # (material, [(v1, v2, v3), ...])

    def add_material(self, material):
        self.materials.append(material)
        return len(self.materials)

    def add_vertex(self, p):
        self.vertices.append(tuple(float(c) for c in p))
        return len(self.vertices)

    def add_sphere(self, material, centre, radius):
        self.spheres.append((material, self.add_vertex(centre), float(radius)))

    def add_triangle(self, material, a, b, c):
        self.triangles.append((material, (self.add_vertex(a), self.add_vertex(b),
                                          self.add_vertex(c))))

    def add_quad(self, material, a, b, c, d):
        """Two triangles a-b-c and a-c-d (counter-clockwise seen from the front)."""
        ia, ib, ic, id_ = (self.add_vertex(p) for p in (a, b, c, d))
        self.meshes.append((material, [(ia, ib, ic), (ia, ic, id_)]))

    def transform(self, scale=1.0, offset=(0.0, 0.0, 0.0), scale_epsilon=True, rotation=None):
        """The same scene with every point mapped to ``scale * R p + offset`` (``rotation`` R a
        3x3 row-major matrix, default none) and the gaze and up vectors rotated. Lengths (near
        plane, near distance, radii, and the epsilon when ``scale_epsilon``) scale, light
        intensities scale by scale^2 so that I/d^2 stays the same: in exact arithmetic the image
        does not change, so every pixel that does is a rounding error."""
        rot = rotation or ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

        def turn(v):
            return tuple(sum(r * c for r, c in zip(row, v)) for row in rot)

        def move(p):
            return tuple(scale * c + o for c, o in zip(turn(p), offset))

        out = SceneText(**{k: getattr(self, k) for k in (
            "width", "height", "background", "depth", "ambient_light")})
        out.gaze, out.up = turn(self.gaze), turn(self.up)
        out.epsilon = self.epsilon * scale if scale_epsilon else self.epsilon
        out.eye = move(self.eye)
        out.near_plane = tuple(scale * x for x in self.near_plane)
        out.near_distance = self.near_distance * scale
        out.materials = list(self.materials)
        out.lights = [(move(p), tuple(i * scale * scale for i in inten))
                      for p, inten in self.lights]
        out.vertices = [move(p) for p in self.vertices]
        out.spheres = [(m, c, r * scale) for m, c, r in self.spheres]
        out.triangles = list(self.triangles)
        out.meshes = list(self.meshes)
        return out

    def text(self):
        out = ["#BackgroundColor", _vec(self.background),
               "#MaxRecursionDepth", str(int(self.depth)),
               "#ShadowRayEpsilon", _num(self.epsilon),
               "#Camera", _vec(self.eye), _vec(self.gaze), _vec(self.up),
               _vec(self.near_plane), _num(self.near_distance),
               f"{self.width} {self.height}"]
        for i, m in enumerate(self.materials, 1):
            out += ["#Material", str(i), _vec(m.ambient), _vec(m.diffuse), _vec(m.specular),
                    _num(m.phong), _vec(m.mirror)]
        out += ["#AmbientLight", _vec(self.ambient_light)]
        for i, (p, inten) in enumerate(self.lights, 1):
            out += ["#PointLight", str(i), _vec(p), _vec(inten)]
        if self.vertices:
            out.append("#VertexList")
            out += [_vec(v) for v in self.vertices]
        for i, (m, c, r) in enumerate(self.spheres, 1):
            out += ["#Sphere", str(i), str(m), str(c), _num(r)]
        for i, (m, (a, b, c)) in enumerate(self.triangles, 1):
            out += ["#Triangle", str(i), str(m), f"{a} {b} {c}"]
        for i, (m, faces) in enumerate(self.meshes, 1):
            out += ["#Mesh", str(i), str(m)] + [f"{a} {b} {c}" for a, b, c in faces]
        return "\n".join(out) + "\n"


def rotation(ax, ay, az):
    """The rotation about x, then y, then z by the given angles (radians), row-major."""
    cx, sx, cy, sy, cz, sz = (math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay),
                              math.cos(az), math.sin(az))
    rx = ((1, 0, 0), (0, cx, -sx), (0, sx, cx))
    ry = ((cy, 0, sy), (0, 1, 0), (-sy, 0, cy))
    rz = ((cz, -sz, 0), (sz, cz, 0), (0, 0, 1))

    def mul(a, b):
        return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3))
                     for i in range(3))

    return mul(rz, mul(ry, rx))


# An arbitrary turn for the sweep scenes: an axis-aligned floor (y exactly 0 at every vertex)
# makes the intersection arithmetic exact and would hide the rounding the sweeps look for.
TILT = rotation(0.31, 0.53, 0.17)


def base_scene(size=128, tilted=True):
    """Ground plane, a diffuse and a mirror sphere, a triangle, two lights: every coordinate
    within about 5 of the origin; turned by ``TILT`` unless ``tilted`` is false."""
    s = SceneText(width=size, height=size, depth=2, epsilon=1e-3,
                  eye=(0.0, 1.5, 5.0), gaze=(0.0, -0.25, -1.0), up=(0.0, 1.0, 0.0),
                  near_plane=(-0.5, 0.5, -0.5, 0.5), near_distance=1.0)
    ground = s.add_material(Material(diffuse=(0.5, 0.5, 0.5), specular=(0.2, 0.2, 0.2)))
    red = s.add_material(Material(ambient=(0.1, 0.02, 0.02), diffuse=(0.8, 0.2, 0.2)))
    mirror = s.add_material(Material(ambient=(0.02, 0.02, 0.02), diffuse=(0.1, 0.1, 0.1),
                                     specular=(0.5, 0.5, 0.5), phong=80.0,
                                     mirror=(0.7, 0.7, 0.7)))
    blue = s.add_material(Material(diffuse=(0.2, 0.3, 0.8), specular=(0.6, 0.6, 0.6),
                                   phong=50.0))
    s.lights = [((3.0, 5.0, 3.0), (7000.0, 7000.0, 7000.0)),
                ((-4.0, 3.0, 1.0), (2500.0, 2000.0, 1600.0))]
    s.add_quad(ground, (-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4))
    s.add_sphere(red, (-0.9, 0.6, 0.0), 0.6)
    s.add_sphere(mirror, (0.8, 0.7, -0.6), 0.7)
    s.add_triangle(blue, (-0.2, 0.0, 1.2), (0.8, 0.0, 1.4), (0.3, 1.0, 1.0))
    return s.transform(rotation=TILT) if tilted else s


# ---- the sweeps: each is a list of (swept value, scene text) --------------------------------

def sweep_scale(values, size=128):
    """The whole scene (epsilon included) scaled: float32 is scale-invariant, so this should
    stay exact; a value where it does not is a bug, not rounding."""
    base = base_scene(size)
    return [(v, base.transform(scale=v).text()) for v in values]


def sweep_distance(values, size=128):
    """The scene moved to (D, D, D), the epsilon kept at 1e-3: the hit points' rounding
    grows with D while the epsilon does not."""
    base = base_scene(size)
    return [(v, base.transform(offset=(v, v, v)).text()) for v in values]


def set_epsilon(text, epsilon):
    """Scene text with its #ShadowRayEpsilon value replaced (the tag must be there)."""
    head, sep, rest = text.partition("#ShadowRayEpsilon")
    if not sep:
        raise ValueError("the scene has no #ShadowRayEpsilon")
    lines = rest.split("\n")
    k = next(i for i, line in enumerate(lines) if i > 0 and line.strip())
    lines[k] = _num(epsilon)
    return head + sep + "\n".join(lines)


def sweep_epsilon(values, text):
    """The shadow epsilon swept in one scene (given as text)."""
    return [(v, set_epsilon(text, v)) for v in values]


def bunny_text(size=128):
    """``procedural``'s course-sized bunny scene (about 5k triangles, one light)."""
    import tempfile

    from ..scene import procedural

    with tempfile.TemporaryDirectory() as tmp:
        path = f"{tmp}/bunny.txt"
        procedural.write_bunny_scene(path, width=size, height=size)
        with open(path) as f:
            return f.read()


def mirror_box(size=128, depth=0):
    """Four mirror spheres packed together above a checkered floor and under coloured walls:
    rays bounce between curved mirrors, which magnifies every rounding error at each bounce
    (the scene a recursion-depth sweep needs). Turned by ``TILT`` like every sweep scene."""
    s = SceneText(width=size, height=size, depth=depth, epsilon=1e-4,
                  eye=(0.0, 0.3, 3.2), gaze=(0.0, -0.05, -1.0), up=(0.0, 1.0, 0.0),
                  near_plane=(-0.35, 0.35, -0.35, 0.35), near_distance=1.0,
                  ambient_light=(30.0, 30.0, 30.0))
    mirror = s.add_material(Material(ambient=(0.0, 0.0, 0.0), diffuse=(0.02, 0.02, 0.02),
                                     specular=(0.2, 0.2, 0.2), phong=100.0,
                                     mirror=(1.0, 1.0, 1.0)))
    colours = [(0.9, 0.2, 0.2), (0.2, 0.9, 0.2), (0.2, 0.3, 0.9), (0.9, 0.9, 0.2),
               (0.9, 0.5, 0.1), (0.6, 0.2, 0.8)]
    walls = [s.add_material(Material(ambient=c, diffuse=c, specular=(0.0, 0.0, 0.0)))
             for c in colours]
    s.lights = [((0.0, 1.8, 1.5), (1500.0, 1500.0, 1500.0))]
    r = 0.5
    for c in [(-0.51, 0.0, -0.3), (0.51, 0.0, -0.3), (0.0, 0.0, -1.18), (0.0, 0.83, -0.6)]:
        s.add_sphere(mirror, c, r)
    b = 2.5  # a box of coloured walls around them (no front wall: the camera looks in)
    s.add_quad(walls[0], (-b, -b, -b), (-b, -b, b), (-b, b, b), (-b, b, -b))  # left
    s.add_quad(walls[1], (b, -b, -b), (b, b, -b), (b, b, b), (b, -b, b))  # right
    s.add_quad(walls[2], (-b, -b, -b), (-b, b, -b), (b, b, -b), (b, -b, -b))  # back
    s.add_quad(walls[3], (-b, b, -b), (-b, b, b), (b, b, b), (b, b, -b))  # top
    # The floor as a 6x6 checkerboard of two materials: edges for the rays to land near.
    n, lo = 6, -b
    step = 2 * b / n
    for i in range(n):
        for j in range(n):
            x0, z0 = lo + i * step, lo + j * step
            m = walls[4] if (i + j) % 2 else walls[5]
            s.add_quad(m, (x0, -0.5, z0), (x0, -0.5, z0 + step), (x0 + step, -0.5, z0 + step),
                       (x0 + step, -0.5, z0))
    return s.transform(rotation=TILT)


def sweep_depth(values, size=128):
    return [(v, mirror_box(size, depth=int(v)).text()) for v in values]


def checker_floor(size, angle_deg, n=40, half=20.0):
    """A large checkered floor seen at ``angle_deg`` above the horizon, with a sphere casting a
    shadow: at grazing angles each pixel covers a long strip of floor. Turned by ``TILT``."""
    s = SceneText(width=size, height=size, depth=0, epsilon=1e-3,
                  near_plane=(-0.3, 0.3, -0.3, 0.3), near_distance=1.0)
    a = math.radians(angle_deg)
    dist = 10.0
    s.eye = (0.0, dist * math.sin(a), dist * math.cos(a))
    s.gaze = (0.0, -math.sin(a), -math.cos(a))
    s.up = (0.0, 1.0, 0.0)
    light = s.add_material(Material(diffuse=(0.8, 0.8, 0.7)))
    dark = s.add_material(Material(diffuse=(0.2, 0.25, 0.4)))
    ball = s.add_material(Material(diffuse=(0.8, 0.3, 0.2), specular=(0.5, 0.5, 0.5)))
    s.lights = [((5.0, 8.0, 4.0), (20000.0, 20000.0, 20000.0))]
    step = 2 * half / n
    for i in range(n):
        for j in range(n):
            x0, z0 = -half + i * step, -half + j * step
            s.add_quad(light if (i + j) % 2 else dark, (x0, 0, z0), (x0, 0, z0 + step),
                       (x0 + step, 0, z0 + step), (x0 + step, 0, z0))
    s.add_sphere(ball, (0.0, 0.5, 0.0), 0.5)
    return s.transform(rotation=TILT)


def sweep_grazing(values, size=128):
    return [(v, checker_floor(size, v).text()) for v in values]


def sweep_tiny_triangles(values, size=128, epsilon=None):
    """The base scene shrunk to size h and placed at (1, 1, 1): its triangles are h wide with
    coordinates near 1, so float32 can only place their vertices to about 1e-7 / h of their
    size. The epsilon shrinks with the scene (1e-3 h) unless ``epsilon`` fixes it."""
    base = base_scene(size)
    out = []
    for v in values:
        s = base.transform(scale=v, offset=(1.0, 1.0, 1.0))
        if epsilon is not None:
            s.epsilon = epsilon
        out.append((v, s.text()))
    return out


def sweep_tiny_from_afar(values, size=128, distance=1.0):
    """The base scene shrunk to size h as in sweep_tiny_triangles, but seen from ``distance``
    away through a narrower near plane (a telephoto view of the same picture): now the
    scene's size against its distance from the camera is h, and ceng2mi's camera-centred
    float32 coordinates cannot resolve it below about 1e-7."""
    out = []
    for h in values:
        s = base_scene(size, tilted=False).transform(scale=h)
        target = (0.0, 0.6 * h, 0.0)  # about the middle of what the camera sees
        g = s.gaze
        norm = math.sqrt(sum(c * c for c in g))
        g = tuple(c / norm for c in g)
        old = math.sqrt(sum((e - t) ** 2 for e, t in zip(s.eye, target)))
        s.eye = tuple(e - c * (distance - old) for e, c in zip(s.eye, g))
        s.near_plane = tuple(x * old / distance for x in s.near_plane)
        out.append((h, s.transform(rotation=TILT, offset=(1.0, 1.0, 1.0)).text()))
    return out


def sweep_huge_triangles(values, size=128):
    """The base scene with its ground plane made of two triangles reaching +-H (H swept): the
    hit points on it are computed from vertices of magnitude H."""
    out = []
    for h in values:
        s = base_scene(size, tilted=False)
        ground = s.meshes[0][1]
        for idx in {i for face in ground for i in face}:
            x, y, z = s.vertices[idx - 1]
            s.vertices[idx - 1] = (math.copysign(h, x), y, math.copysign(h, z))
        out.append((h, s.transform(rotation=TILT).text()))
    return out


def decades(lo_exp, hi_exp, per_decade=1):
    """10^lo .. 10^hi with ``per_decade`` points per decade."""
    n = (hi_exp - lo_exp) * per_decade
    return [10.0 ** (lo_exp + k / per_decade) for k in range(n + 1)]
