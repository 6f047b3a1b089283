"""Writes the watertightness torture scenes (scenes/torture/*.txt) from the definitions below.

Every scene lines triangle edges and vertices up with pixel centres (or with where the shadow
and mirror rays of pixel centres cross), so that rays pass within rounding of shared edges and
silhouette edges; README.md beside this file says what each one tests. Coordinates are written
as exact decimals (integer arithmetic, no float formatting). Run it again after editing:
`python scenes/torture/make_torture.py`.
"""

from fractions import Fraction
from pathlib import Path

HERE = Path(__file__).resolve().parent

# Camera A: from (0, 0, 10) straight down; at z = 0 the 200x200 pixels are 0.1 wide and pixel
# (i, j) looks at the centre (-9.95 + 0.1 i, 9.95 - 0.1 j).
CAMERA_A = """#Camera
0 0 10
0 0 -1
0 1 0
-1 1 -1 1
1
200 200
"""

# Distinct flat colours (ambient only, ambient light 1): the pixel's colour names the material.
PALETTE = [(200, 40, 40), (40, 200, 40), (40, 40, 200), (200, 200, 40), (120, 120, 120), (40, 200, 200)]


def num(x):
    """An exact decimal string for a Fraction whose denominator divides a power of ten."""
    x = Fraction(x)
    sign = "-" if x < 0 else ""
    x = abs(x)
    for digits in range(0, 12):
        scaled = x * 10 ** digits
        if scaled.denominator == 1:
            n = scaled.numerator
            if digits == 0:
                return f"{sign}{n}"
            whole, frac = divmod(n, 10 ** digits)
            return f"{sign}{whole}.{frac:0{digits}d}"
    raise ValueError(f"{x} is not a short decimal")


class Scene:
    def __init__(self, camera=CAMERA_A, background=(0, 0, 0), ambient=(1, 1, 1), depth=0, epsilon="1e-3"):
        self.camera, self.background, self.ambient = camera, background, ambient
        self.depth, self.epsilon = depth, epsilon
        self.materials, self.lights, self.vertices, self.meshes, self.spheres = [], [], [], [], []

    def material(self, ka, kd=(0, 0, 0), ks=(0, 0, 0), phong=1, km=(0, 0, 0)):
        self.materials.append((ka, kd, ks, phong, km))
        return len(self.materials)

    def vertex(self, x, y, z):
        self.vertices.append((x, y, z))
        return len(self.vertices)

    def mesh(self, material, faces):
        self.meshes.append((material, faces))

    def grid(self, corner, du, dv, nu, nv, materials, z_axis=False):
        """A grid of nu x nv quads spanned by du, dv from corner, each split along its diagonal
        (corner -> corner + du + dv); quad (a, b)'s two triangles get
        materials[(2 * ((a + b) % 2) + half) % len(materials)]: no two triangles that share an
        edge have the same material when there are 4."""
        index = {}
        for a in range(nu + 1):
            for b in range(nv + 1):
                p = [corner[k] + a * du[k] + b * dv[k] for k in range(3)]
                index[a, b] = self.vertex(*p)
        by_material = {}
        for a in range(nu):
            for b in range(nv):
                v00, v10, v11, v01 = index[a, b], index[a + 1, b], index[a + 1, b + 1], index[a, b + 1]
                for half, face in enumerate(((v00, v10, v11), (v00, v11, v01))):
                    m = materials[(2 * ((a + b) % 2) + half) % len(materials)]
                    by_material.setdefault(m, []).append(face)
        for m, faces in by_material.items():
            self.mesh(m, faces)

    def text(self):
        out = [f"#BackgroundColor\n{' '.join(map(str, self.background))}\n",
               f"#MaxRecursionDepth\n{self.depth}\n", f"#ShadowRayEpsilon\n{self.epsilon}\n",
               self.camera, f"#AmbientLight\n{' '.join(map(str, self.ambient))}\n"]
        for k, (ka, kd, ks, phong, km) in enumerate(self.materials, start=1):
            rows = [" ".join(num(c) for c in v) for v in (ka, kd, ks)]
            out.append(f"#Material\n{k}\n" + "\n".join(rows) + f"\n{phong}\n{' '.join(num(c) for c in km)}\n")
        for k, (pos, inten) in enumerate(self.lights, start=1):
            out.append(f"#PointLight\n{k}\n{' '.join(num(c) for c in pos)}\n{' '.join(num(c) for c in inten)}\n")
        out.append("#VertexList\n" + "".join(" ".join(num(c) for c in v) + "\n" for v in self.vertices))
        for k, (material, centre, radius) in enumerate(self.spheres, start=1):
            out.append(f"#Sphere\n{k}\n{material}\n{centre}\n{num(radius)}\n")
        for k, (material, faces) in enumerate(self.meshes, start=1):
            out.append(f"#Mesh\n{k}\n{material}\n" + "".join(f"{a} {b} {c}\n" for a, b, c in faces))
        return "\n".join(out)


F = Fraction


def flat_materials(scene, count):
    return [scene.material(PALETTE[k]) for k in range(count)]


def floor_grid():
    """The issue's scene: 20x20 unit quads filling the view; every diagonal runs through pixel
    centres (i + j = 9 mod 10)."""
    s = Scene()
    mats = flat_materials(s, 4)
    s.grid((-10, -10, 0), (1, 0, 0), (0, 1, 0), 20, 20, mats)
    return s


def ground_quad():
    """Course style: a 200x200 ground quad of two triangles split along its diagonal, a sphere
    on it, one light, 800x800, camera at (0, 5, 25) looking along -z; the diagonal runs away
    from the camera (float32 Embree, non-robust, showed 20 background pixels on it)."""
    camera = "#Camera\n0 5 25\n0 0 -1\n0 1 0\n-1 1 -1 1\n1.5\n800 800\n"
    s = Scene(camera=camera, background=(0, 0, 0), ambient=(25, 25, 25))
    ground = s.material((F(1, 10),) * 3, (F(6, 10),) * 3, (F(1, 10),) * 3, 10)
    ball = s.material((F(1, 10), F(2, 100), F(2, 100)), (F(7, 10), F(1, 10), F(1, 10)), (F(4, 10),) * 3, 30)
    s.lights.append(((10, 30, 20), (900000, 900000, 900000)))
    a = s.vertex(-100, 0, 100)
    b = s.vertex(100, 0, 100)
    c = s.vertex(100, 0, -100)
    d = s.vertex(-100, 0, -100)
    centre = s.vertex(0, 3, 0)
    s.mesh(ground, [(a, b, d), (b, c, d)])
    s.spheres.append((ball, centre, 3))
    return s


def fan():
    """72 triangles around one vertex on a pixel centre, spokes through pixel centres, over a
    floor of another colour."""
    s = Scene()
    m1, m2, floor = flat_materials(s, 3)
    cx, cy = F(5, 100), F(5, 100)
    centre = s.vertex(cx, cy, 0)
    ring = []  # the square ring of half-size 9 around the centre, one point per unit, counter-clockwise
    for k in range(18):
        ring.append((9, -9 + k))
    for k in range(18):
        ring.append((9 - k, 9))
    for k in range(18):
        ring.append((-9, 9 - k))
    for k in range(18):
        ring.append((-9 + k, -9))
    rim = [s.vertex(cx + x, cy + y, 0) for x, y in ring]
    faces1, faces2 = [], []
    for k in range(len(rim)):
        (faces1 if k % 2 == 0 else faces2).append((centre, rim[k], rim[(k + 1) % len(rim)]))
    s.mesh(m1, faces1)
    s.mesh(m2, faces2)
    f = [s.vertex(x, y, -1) for x, y in ((-20, -20), (20, -20), (20, 20), (-20, 20))]
    s.mesh(floor, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])
    return s


def closed_box():
    """A closed box (outward-wound, 12x12 quads on top with their diagonals on pixel centres,
    gridded sides, a bottom) over a floor: a crack shows the box's inside or the floor."""
    s = Scene()
    top1, top2, top3, top4, inside, floor = flat_materials(s, 6)
    n, h = 12, 4
    s.grid((-6, -6, 0), (1, 0, 0), (0, 1, 0), n, n, [top1, top2, top3, top4])
    # sides and bottom, wound outward (seen from outside counter-clockwise)
    s.grid((-6, -6, -h), (1, 0, 0), (0, 0, 1), n, h, [inside])        # y = -6, normal -y
    s.grid((6, 6, -h), (-1, 0, 0), (0, 0, 1), n, h, [inside])         # y = 6, normal +y
    s.grid((-6, 6, -h), (0, -1, 0), (0, 0, 1), n, h, [inside])        # x = -6, normal -x
    s.grid((6, -6, -h), (0, 1, 0), (0, 0, 1), n, h, [inside])         # x = 6, normal +x
    s.grid((-6, 6, -h), (1, 0, 0), (0, -1, 0), n, n, [inside])        # bottom, normal -z
    f = [s.vertex(x, y, -8) for x, y in ((-20, -20), (20, -20), (20, 20), (-20, 20))]
    s.mesh(floor, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])
    return s


def shadow_occluder():
    """A floor lit by a light at (20, 0, 10); out of the camera's view, an 18x18-quad occluder at
    z = 5 whose edges and diagonals lie where the floor's pixel-centre shadow rays cross z = 5
    ((x + 20) / 2, y / 2: a lattice of 0.05 starting at (5.025, 4.975)). A crack is a lit dot in
    the shadow."""
    s = Scene(ambient=(30, 30, 30))
    floor = s.material((1, 1, 1), (1, 1, 1), (0, 0, 0), 1)
    occluder = s.material((1, 0, 0), (1, 0, 0), (0, 0, 0), 1)
    s.lights.append(((20, 0, 10), (40000, 40000, 40000)))
    f = [s.vertex(x, y, 0) for x, y in ((-10, -10), (10, -10), (10, 10), (-10, 10))]
    s.mesh(floor, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])
    x0, y0 = F(5025, 1000) + F(1, 2), F(-4525, 1000)
    s.grid((x0, y0, 5), (F(1, 2), 0, 0), (0, F(1, 2), 0), 18, 18, [occluder])
    return s


def mirror_grid():
    """A mirror floor (two triangles) reflecting a 22x22-quad grid at z = 20 behind the camera,
    aligned with where the pixel-centre mirror rays cross z = 20 (3 x the floor point)."""
    s = Scene(depth=1)
    mirror = s.material((0, 0, 0), (0, 0, 0), (0, 0, 0), 1, (1, 1, 1))
    mats = flat_materials(s, 4)
    f = [s.vertex(x, y, 0) for x, y in ((-10, -10), (10, -10), (10, 10), (-10, 10))]
    s.mesh(mirror, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])
    x0, y0 = F(-2985, 100) - 3, F(-2985, 100) - 3
    s.grid((x0, y0, 20), (3, 0, 0), (0, 3, 0), 22, 22, mats)
    return s


def knife_edge():
    """Three small triangles at z = 2 whose edges run through pixel centres (at z = 2 pixel
    (i, j) looks at (-7.96 + 0.08 i, 7.96 - 0.08 j)), over a quad: each pixel on such an edge
    is decided by the exact geometry, not by rounding."""
    s = Scene()
    t1, t2, t3, floor = flat_materials(s, 4)

    def lattice(i, j):
        return s.vertex(F(-796, 100) + F(8, 100) * i, F(796, 100) - F(8, 100) * j, 2)

    s.mesh(t1, [(lattice(20, 20), lattice(80, 20), lattice(20, 80))])
    s.mesh(t2, [(lattice(100, 100), lattice(180, 120), lattice(120, 180))])
    s.mesh(t3, [(lattice(30, 120), lattice(90, 190), lattice(30, 190))])
    f = [s.vertex(x, y, 0) for x, y in ((-12, -12), (12, -12), (12, 12), (-12, 12))]
    s.mesh(floor, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])
    return s


def mirror_corridor():
    """Two mirror planes facing each other, depth 5: a floor at z = 0 and a ceiling at z = 20,
    the camera between them at (0, 0, 10) looking down (100x100, window -0.5 0.5 at near 1).
    Pixel (i, j)'s ray meets the planes at (10 + 20 k) (u, v), k = 0..5 (u = -0.495 + 0.01 i,
    v = 0.495 - 0.01 j); both planes are unit quads on lines x, y = 0.05 + n with their
    diagonals, which bounces 0, 1, 3, 4 and 5 of some pixel centres cross. The quads' 4 mirror
    materials differ in ambient colour (km 0.8: the fifth bounce still adds tens of levels), so
    every bounce's pick of a triangle shows."""
    camera = "#Camera\n0 0 10\n0 0 -1\n0 1 0\n-0.5 0.5 -0.5 0.5\n1\n100 100\n"
    s = Scene(camera=camera, depth=5)
    mats = [s.material(PALETTE[k], km=(F(8, 10),) * 3) for k in range(4)]
    s.grid((F(-4495, 100), F(-4495, 100), 0), (1, 0, 0), (0, 1, 0), 90, 90, mats)
    s.grid((F(-5495, 100), F(-5495, 100), 20), (1, 0, 0), (0, 1, 0), 110, 110, mats[::-1])
    return s


def mirror_backface_knife():
    """A mirror floor at z = 0 (camera A) reflecting three small triangles at z = 20 seen from
    behind (their normals point up, away from the reflected rays), whose edges run where the
    pixel-centre mirror rays cross z = 20 ((30 u, 30 v): a lattice of 0.3 from (-29.85,
    29.85)), in front of a quad at z = 30. A light above them lights their back sides through
    the surface (RULES.md shades a back face with its front normal) and casts the shadow rays
    of reflected hits."""
    s = Scene(depth=1, ambient=(20, 20, 20))
    mirror = s.material((0, 0, 0), (0, 0, 0), (0, 0, 0), 1, (F(9, 10),) * 3)
    tris = [s.material((F(2, 10),) * 3, PALETTE[k], (F(3, 10),) * 3, 20) for k in range(3)]
    sky = s.material((F(5, 10),) * 3, (F(1, 10), F(1, 10), F(3, 10)), (0, 0, 0), 1)
    s.lights.append(((0, 0, 60), (900000, 900000, 900000)))
    f = [s.vertex(x, y, 0) for x, y in ((-10, -10), (10, -10), (10, 10), (-10, 10))]
    s.mesh(mirror, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])

    def lattice(i, j):
        return s.vertex(F(-2985, 100) + F(3, 10) * i, F(2985, 100) - F(3, 10) * j, 20)

    # counter-clockwise seen from above: normals +z, away from the reflected rays
    s.mesh(tris[0], [(lattice(20, 80), lattice(80, 20), lattice(20, 20))])
    s.mesh(tris[1], [(lattice(120, 180), lattice(180, 120), lattice(100, 100))])
    s.mesh(tris[2], [(lattice(30, 190), lattice(90, 190), lattice(30, 120))])
    q = [s.vertex(x, y, 30) for x, y in ((-60, -60), (60, -60), (60, 60), (-60, 60))]
    s.mesh(sky, [(q[0], q[2], q[1]), (q[0], q[3], q[2])])
    return s


def mirrored_shadow_occluder():
    """shadow-occluder seen through a mirror: the camera at (0, 0, 9) looks along +z at a pure
    mirror quad at z = 9.5, whose reflected pixel-centre rays are camera A's primary rays (the
    virtual eye at (0, 0, 10)), depth 1. The floor's shadow rays from the reflected hits graze
    the occluder's edges: the shadow rays of reflected hits, decided at knife edges."""
    s = shadow_occluder()
    s.camera = CAMERA_A.replace("0 0 10\n0 0 -1\n", "0 0 9\n0 0 1\n")
    s.depth = 1
    mirror = s.material((0, 0, 0), km=(1, 1, 1))
    corner = F(7, 10)
    q = [s.vertex(x, y, F(95, 10)) for x, y in ((-corner, -corner), (corner, -corner),
                                                 (corner, corner), (-corner, corner))]
    s.mesh(mirror, [(q[0], q[1], q[2]), (q[0], q[2], q[3])])
    return s


def twice_mirrored_shadow_occluder():
    """shadow-occluder seen through two mirrors, so that the floor's shadow rays leave bounce
    2's hits. The camera at (0, 0, 9) looks along +z at a pure mirror quad at z = 9.5 (as in
    mirrored-shadow-occluder); its reflected rays, camera A's lines, meet a pure mirror floor at
    z = 0 and go up along the lines from (0, 0, -10). The shaded surface is shadow-occluder's
    scene under x, y -> 3x, 3y and z -> 20 - 3z (a similarity: it keeps every line and
    crossing): its floor becomes a ceiling at z = 20, lit from (60, 0, -10), whose shadow rays
    graze the moved occluder's edges at z = 5. Depth 2 (the few centre rays that meet the
    first mirror again end there)."""
    base = shadow_occluder()
    s = Scene(ambient=(30, 30, 30), depth=2)
    s.camera = CAMERA_A.replace("0 0 10\n0 0 -1\n", "0 0 9\n0 0 1\n")
    s.materials = list(base.materials)
    s.vertices = [(3 * F(x), 3 * F(y), 20 - 3 * F(z)) for x, y, z in base.vertices]
    # (a reflection turns the windings over: swapped back, the normals face the light)
    s.meshes = [(m, [(a, c, b) for a, b, c in faces]) for m, faces in base.meshes]
    (x, y, z), intensity = base.lights[0]
    s.lights.append(((3 * x, 3 * y, 20 - 3 * z), tuple(9 * c for c in intensity)))  # (3x as far)
    mirror = s.material((0, 0, 0), km=(1, 1, 1))
    corner = F(55, 100)  # (the camera's rays cross z = 9.5 within 0.5 of the axis)
    q = [s.vertex(x, y, F(95, 10)) for x, y in ((-corner, -corner), (corner, -corner),
                                                 (corner, corner), (-corner, corner))]
    s.mesh(mirror, [(q[0], q[1], q[2]), (q[0], q[2], q[3])])
    f = [s.vertex(x, y, 0) for x, y in ((-11, -11), (11, -11), (11, 11), (-11, 11))]
    s.mesh(mirror, [(f[0], f[1], f[2]), (f[0], f[2], f[3])])
    return s


SCENES = {
    "floor-grid": floor_grid,
    "ground-quad": ground_quad,
    "fan": fan,
    "closed-box": closed_box,
    "shadow-occluder": shadow_occluder,
    "mirror-grid": mirror_grid,
    "knife-edge": knife_edge,
    "mirror-corridor": mirror_corridor,
    "mirror-backface-knife": mirror_backface_knife,
    "mirrored-shadow-occluder": mirrored_shadow_occluder,
    "twice-mirrored-shadow-occluder": twice_mirrored_shadow_occluder,
}


def main():
    for name, make in SCENES.items():
        (HERE / f"{name}.txt").write_text(make().text())
        print(f"wrote {name}.txt")


if __name__ == "__main__":
    main()
