"""Seeded random homework scenes: what ``ceng2mi bench --unseen`` renders with both engines
(bench.unseen), scenes no one on the project wrote.

``generate(seed)`` returns ``(text, features)``: the scene file's text, and what went into it
(for the results table). One ``random.Random(seed)``: the same seed gives the same file.

They vary the way a course's scenes vary: the camera (``up`` not always perpendicular to
``gaze``, the near plane sometimes off-centre, pixels sometimes not square), the background,
the ambient light, 1-4 point lights (sometimes on a surface, behind one, or very bright), 1-4
materials (some mirrors, phong exponents 1..2000), recursion depth 0..6, shadow epsilon among
0, 1e-6, 1e-3, 1e-2 and 0.5, and a handful of objects in view: spheres (intersecting, tiny,
huge), single triangles (some wound away from the camera), fans, quad grids, closed boxes and
knife edges (scene_pieces).

In about one scene of four ("aligned") the camera looks straight down at a floor grid whose
lines, fan spokes and knife edges run through the points pixel-centre rays hit; every
coordinate there is a dyadic number (exact in binary), so the ties are exact.
"""

import math
import random

from .scene_pieces import (Scene, add, add_box, add_fan, add_grid, add_knife, cross, dot, mul,
                           norm, random_material, rounded, rounded_vec, sub)

EPSILONS = (0.0, 1e-6, 1e-3, 1e-2, 0.5)
RESOLUTIONS = ((48, 36), (64, 48), (80, 60), (96, 72), (128, 96), (64, 64), (100, 60), (72, 54))


# -- the two kinds of scene ------------------------------------------------------------------
def general_scene(rng, sc, feats):
    """A course-like scene: a floor, a few objects near the origin, a camera looking at them."""
    scale = rng.choice((1.0,) * 6 + (0.1, 10.0, 100.0))
    feats["scale"] = scale
    g = rng.choice((0.0, -1.0, rng.uniform(-1.5, 0.5)))  # floor height
    nx, ny = rng.choice(RESOLUTIONS)

    # camera
    dist = rng.uniform(5, 14)
    elev = math.radians(rng.uniform(5, 60))
    azim = rng.uniform(0, 2 * math.pi)
    target = (rng.uniform(-0.5, 0.5), g + rng.uniform(0.3, 1.2), rng.uniform(-0.5, 0.5))
    e = add(target, (dist * math.cos(elev) * math.sin(azim), dist * math.sin(elev),
                     dist * math.cos(elev) * math.cos(azim)))
    gaze = sub(target, e)
    if rng.random() < 0.5:
        gaze = norm(gaze)
    up = (0.0, 1.0, 0.0)
    if rng.random() < 0.35:  # not perpendicular to gaze (and sometimes rolled)
        up = norm(add(up, (rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4))))
    near = rng.choice((1.0, rng.uniform(0.1, 3.0)))
    half_w = near * math.tan(math.radians(rng.uniform(18, 35)))
    half_h = half_w * ny / nx if rng.random() < 0.8 else half_w  # sometimes non-square pixels
    l, r, b, t = -half_w, half_w, -half_h, half_h
    if rng.random() < 0.25:  # off-centre
        dx, dy = rng.uniform(-0.4, 0.4) * half_w, rng.uniform(-0.4, 0.4) * half_h
        l, r, b, t = l + dx, r + dx, b + dy, t + dy
    feats["asym"] = int(abs((l + r)) > 1e-9 or abs(b + t) > 1e-9)
    feats["up_tilt"] = int(up != (0.0, 1.0, 0.0))

    nmat = rng.randint(1, 4)
    sc.materials = [random_material(rng, 0.35) for _ in range(nmat)]
    if not any(m["km"][0] + m["km"][1] + m["km"][2] > 0 for m in sc.materials) \
            and rng.random() < 0.4:
        sc.materials[-1] = random_material(rng, 1.0)

    def mat():
        return rng.randint(1, nmat)

    # floor
    floor = rng.random()
    size = rng.uniform(4, 30)
    if floor < 0.45:  # one quad of two triangles (triangles or a mesh)
        corners = [sc.vertex((x, g, z)) for x, z in ((-size, size), (size, size),
                                                     (size, -size), (-size, -size))]
        m = mat()
        faces = [(corners[0], corners[1], corners[2]), (corners[0], corners[2], corners[3])]
        if rng.random() < 0.15:  # wound downward (the floor faces away from the camera)
            faces = [(a, c, b) for a, b, c in faces]
            sc.kinds.append("floor_down")
        if rng.random() < 0.5:
            sc.triangles += [(m, f) for f in faces]
        else:
            sc.meshes.append((m, faces))
        sc.kinds.append("floor")
    elif floor < 0.75:  # a grid floor
        n = rng.randint(2, 10)
        step = rng.uniform(0.4, 1.5)
        add_grid(sc, rng, mat(), mat() if nmat > 1 else None, (-n * step / 2, g, n * step / 2),
                 (step, 0.0, 0.0), (0.0, 0.0, -step), n, n)
    elif floor < 0.85:  # a huge sphere as the floor
        R = rng.choice((50.0, 500.0, 5000.0))
        sc.spheres.append((mat(), sc.vertex((0.0, g - R, 0.0)), R))
        sc.kinds.append("huge_sphere")
    # else no floor

    if rng.random() < 0.08:  # a huge sphere around everything (the camera inside)
        sc.spheres.append((mat(), sc.vertex((0.0, 0.0, 0.0)), dist * rng.uniform(1.5, 4)))
        sc.kinds.append("enclosing_sphere")

    # objects
    def spot(y0=0.0):
        return (rng.uniform(-2.5, 2.5), g + y0, rng.uniform(-2.5, 2.5))

    for _ in range(rng.randint(1, 5)):
        kind = rng.choice(("sphere", "sphere", "pair", "tiny", "triangle", "backface",
                           "fan", "grid", "box", "knife"))
        if kind == "sphere":
            rad = rng.uniform(0.3, 1.3)
            sc.spheres.append((mat(), sc.vertex(spot(rad * rng.choice((1.0, 0.7, 1.5)))), rad))
            sc.kinds.append("sphere")
        elif kind == "pair":  # two spheres that intersect
            rad = rng.uniform(0.4, 1.0)
            c = spot(rad + rng.uniform(0, 0.5))
            d = norm((rng.uniform(-1, 1), rng.uniform(-0.5, 0.5), rng.uniform(-1, 1)))
            sc.spheres.append((mat(), sc.vertex(c), rad))
            rad2 = rng.uniform(0.3, 1.0)
            m = mat()  # (drawn before the distance: the order of the draws is what a seed means)
            apart = (rad + rad2) * rng.uniform(0.3, 0.9)
            sc.spheres.append((m, sc.vertex(add(c, mul(d, apart))), rad2))
            sc.kinds.append("sphere_pair")
        elif kind == "tiny":
            sc.spheres.append((mat(), sc.vertex(spot(rng.uniform(0.05, 2))),
                               rng.choice((0.01, 0.03, 0.08))))
            sc.kinds.append("tiny_sphere")
        elif kind in ("triangle", "backface"):
            c = spot(rng.uniform(0.5, 2))
            pts = [add(c, (rng.uniform(-1.5, 1.5), rng.uniform(-1, 1), rng.uniform(-1.5, 1.5)))
                   for _ in range(3)]
            n = cross(sub(pts[1], pts[0]), sub(pts[2], pts[0]))
            facing = dot(n, sub(e, pts[0])) > 0
            if facing == (kind == "backface"):
                pts[1], pts[2] = pts[2], pts[1]
            sc.triangles.append((mat(), tuple(sc.vertex(p) for p in pts)))
            sc.kinds.append(kind)
        elif kind == "fan":
            k = rng.randint(3, 16)
            add_fan(sc, rng, mat(), spot(rng.choice((0.0, 0.01, rng.uniform(0.2, 1.0)))),
                    rng.uniform(0.5, 2.0), k, rng.choice((0.0, rng.uniform(-0.5, 1.5))))
        elif kind == "grid":  # a wall or a tilted panel
            n, m_ = rng.randint(1, 8), rng.randint(1, 8)
            step = rng.uniform(0.2, 0.6)
            yaw = rng.uniform(0, 2 * math.pi)
            tilt = rng.choice((math.pi / 2, rng.uniform(0.2, 1.4)))
            su = (step * math.cos(yaw), 0.0, -step * math.sin(yaw))
            sv = mul((math.sin(yaw) * math.cos(tilt), math.sin(tilt),
                      math.cos(yaw) * math.cos(tilt)), step)
            add_grid(sc, rng, mat(), mat() if nmat > 1 and rng.random() < 0.5 else None,
                     spot(rng.choice((0.0, 0.3))), su, sv, n, m_)
        elif kind == "box":
            dims = (rng.uniform(0.3, 2), rng.uniform(0.3, 2), rng.uniform(0.3, 2))
            add_box(sc, rng, mat(), spot(dims[1] / 2 + rng.choice((0.0, 0.0, 0.5))), dims,
                    rng.uniform(0, math.pi))
        else:
            add_knife(sc, rng, mat(), mat(), spot(0.0), rng.uniform(1, 3), rng.uniform(0.1, 0.6),
                      rng.choice((2.0, 5.0, 10.0, 20.0, 45.0)), rng.uniform(0, math.pi))

    # lights
    for _ in range(rng.randint(1, 4)):
        where = rng.random()
        if where < 0.65:
            p = (rng.uniform(-6, 6), g + rng.uniform(2, 8), rng.uniform(-6, 6))
            feats["light_kinds"].append("above")
        elif where < 0.8 and sc.vertices:  # at a surface: on a vertex or the floor plane
            if rng.random() < 0.5:
                p = rng.choice(sc.vertices)
            else:
                p = (rng.uniform(-2, 2), g, rng.uniform(-2, 2))
            feats["light_kinds"].append("at_surface")
        else:  # behind a surface (below the floor)
            p = (rng.uniform(-3, 3), g - rng.uniform(0.05, 2), rng.uniform(-3, 3))
            feats["light_kinds"].append("behind")
        d2 = max(dot(sub(p, target), sub(p, target)), 1.0)
        power = d2 * rng.uniform(200, 1000)
        if rng.random() < 0.12:
            power *= rng.choice((30, 300))
            feats["light_kinds"][-1] += "+bright"
        tint = (rng.uniform(0.5, 1), rng.uniform(0.5, 1), rng.uniform(0.5, 1))
        sc.lights.append((p, mul(tint, power)))

    # the global scale (course scenes come in units of 0.1 to 100)
    if scale != 1.0:
        sc.vertices = [mul(v, scale) for v in sc.vertices]
        sc.spheres = [(m, c, rad * scale) for m, c, rad in sc.spheres]
        sc.lights = [(mul(p, scale), mul(i, scale * scale)) for p, i in sc.lights]
        e = mul(e, scale)
        target = mul(target, scale)
        near, l, r, b, t = near * scale, l * scale, r * scale, b * scale, t * scale
        gaze = mul(gaze, scale) if rng.random() < 0.5 else gaze
    sc.digits = 6 if scale < 1 else 4
    return e, gaze, up, (l, r, b, t), near, (nx, ny)


def aligned_scene(rng, sc, feats):
    """A camera looking straight down at a floor grid (y = 0) whose lines, fan spokes and
    knife edges run through pixel-centre hits. Dyadic coordinates: exact in binary."""
    sc.digits = None
    nx, ny = rng.choice(((64, 48), (64, 64), (128, 96), (96, 64), (64, 32)))
    near = rng.choice((0.5, 1.0, 2.0))
    pix = rng.choice((1 / 32, 1 / 64, 1 / 16)) * near  # pixel size on the near plane (square)
    height = rng.choice((4.0, 6.0, 8.0, 10.0, 12.0))
    shift_i, shift_j = rng.choice((0, 0, 0, 8, -4)), rng.choice((0, 0, 0, 4, -8))
    l, r = (-nx / 2 + shift_i) * pix, (nx / 2 + shift_i) * pix
    b, t = (-ny / 2 + shift_j) * pix, (ny / 2 + shift_j) * pix
    ex, ez = rng.choice((0.0, 0.0, 0.5, -1.25)), rng.choice((0.0, 0.0, 0.25, 1.5))
    e = (ex, height, ez)
    gaze = (0.0, rng.choice((-1.0, -2.0, -0.5)), 0.0)
    up = (0.0, 0.0, -1.0)  # u = +x, v = -z
    feats["asym"] = int(shift_i != 0 or shift_j != 0)
    feats["up_tilt"] = 0
    feats["scale"] = 1.0
    fp = pix * height / near  # a pixel's footprint on the floor

    def floor_x(i):  # where the rays of pixel column i / row j hit the floor
        return ex + (l / pix + i + 0.5) * fp

    def floor_z(j):  # row j: s = ... - (j + 0.5) * pix * v, v = -z
        return ez - (t / pix - j - 0.5) * fp

    nmat = rng.randint(2, 4)
    sc.materials = [random_material(rng, 0.3) for _ in range(nmat)]

    def mat():
        return rng.randint(1, nmat)

    # the floor grid, through pixel centres, its cells k pixels wide
    k = rng.choice((2, 3, 4, 6, 8))
    cells_u, cells_v = nx // k + 2, ny // k + 2
    i0, j0 = rng.choice((-k, -k + 1, -1)), rng.choice((-k, -k + 1, -1))
    origin = (floor_x(i0), 0.0, floor_z(j0))
    # step_u x step_v = x cross z = -y: reversed, the grid faces the camera (now and then not)
    down = rng.random() < 0.15
    add_grid(sc, rng, 1, 2, origin, (k * fp, 0.0, 0.0), (0.0, 0.0, k * fp), cells_u, cells_v,
             reverse=not down)
    if down:
        sc.kinds.append("floor_down")

    # objects above the floor
    for _ in range(rng.randint(1, 4)):
        kind = rng.choice(("sphere", "sphere", "fan", "knife", "box", "tile"))
        ci, cj = rng.randrange(4, nx - 4), rng.randrange(4, ny - 4)
        if kind == "sphere":
            rad = rng.choice((0.5, 0.75, 1.0, 0.25)) * fp * 8
            sc.spheres.append((mat(), sc.vertex((floor_x(ci), rad * rng.choice((1.0, 0.5, 2.0)),
                                                 floor_z(cj))), rad))
            sc.kinds.append("sphere")
        elif kind == "fan":
            # spokes along pixel-lattice directions, the centre on a pixel centre, at a
            # height y whose pixel-centre hits are dyadic too (y = height/2: footprint fp/2)
            y = rng.choice((0.0, height / 2, height / 4))
            f = fp * (height - y) / height
            cx, cz = ex + (l / pix + ci + 0.5) * f, ez - (t / pix - cj - 0.5) * f
            dirs = [(1, 0), (2, 1), (1, 1), (1, 2), (0, 1), (-1, 2), (-1, 1), (-2, 1),
                    (-1, 0), (-2, -1), (-1, -1), (-1, -2), (0, -1), (1, -2), (1, -1), (2, -1)]
            step = rng.choice((1, 2))
            dirs = dirs[::step]
            c = sc.vertex((cx, y, cz))
            span = rng.choice((2, 3, 4))
            ring = [sc.vertex((cx + a * span * f, y, cz - b_ * span * f)) for a, b_ in dirs]
            faces = [(c, ring[q], ring[(q + 1) % len(ring)]) for q in range(len(ring))]
            sc.meshes.append((mat(), faces))
            sc.kinds.append("fan")
        elif kind == "knife":
            # a ridge along x at height y over pixel row cj, its two faces falling steeply
            y = height / 2
            f = fp / 2
            cz = ez - (t / pix - cj - 0.5) * f
            x0, x1 = ex + (l / pix + ci - 3.5) * f, ex + (l / pix + ci + 4.5) * f
            w = f * rng.choice((1, 2))
            drop = rng.choice((1.0, 2.0, 0.5))
            r0, r1 = sc.vertex((x0, y, cz)), sc.vertex((x1, y, cz))
            a1 = sc.vertex((x1, y - drop, cz + w))
            b1 = sc.vertex((x1, y - drop, cz - w))
            sc.triangles.append((mat(), (r0, a1, r1)))
            sc.triangles.append((mat(), (r0, r1, b1)))
            sc.kinds.append("knife")
        elif kind == "box":
            s = k * fp * rng.choice((1, 2))
            c = (floor_x(ci) - 0.5 * fp, s / 2, floor_z(cj))
            add_box(sc, rng, mat(), c, (s, s, s), 0.0)
        else:  # a tile of 2x2 quads floating at half height: its edges on pixel centres too
            y = height / 2
            f = fp / 2
            x = ex + (l / pix + ci + 0.5) * f
            z = ez - (t / pix - cj - 0.5) * f
            add_grid(sc, rng, mat(), mat(), (x, y, z), (2 * f, 0.0, 0.0), (0.0, 0.0, 2 * f), 2, 2,
                     reverse=True)

    for _ in range(rng.randint(1, 3)):
        where = rng.random()
        if where < 0.75:
            p = (rng.choice((-4.0, -2.5, 1.5, 3.0, 0.0)), rng.choice((3.0, 5.0, 7.0, 2.0)),
                 rng.choice((-3.0, 0.5, 2.0, 4.0)))
            feats["light_kinds"].append("above")
        elif where < 0.88:
            p = rng.choice(sc.vertices)
            feats["light_kinds"].append("at_surface")
        else:
            p = (rng.choice((-1.0, 1.0)), -0.5, 0.25)
            feats["light_kinds"].append("behind")
        power = dot(p, p) * rng.choice((300.0, 600.0, 1200.0)) + 300.0
        if rng.random() < 0.1:
            power *= 100
            feats["light_kinds"][-1] += "+bright"
        sc.lights.append((p, (power, power * rng.choice((1.0, 0.75)), power * 0.875)))
    return e, gaze, up, (l, r, b, t), near, (nx, ny)


def generate(seed):
    """(scene text, features) for ``seed``."""
    rng = random.Random(seed)
    sc = Scene()
    aligned = rng.random() < 0.25
    feats = {"seed": seed, "aligned": int(aligned), "light_kinds": []}
    e, gaze, up, plane, near, res = (aligned_scene if aligned else general_scene)(rng, sc, feats)
    depth = rng.choice((0, 1, 1, 2, 3, 4, 6))
    eps = rng.choice(EPSILONS)
    background = [rng.choice((0, rng.randint(0, 90))) for _ in range(3)]
    ambient = [rng.choice((0.0, rng.uniform(0, 40)))] * 3
    d = sc.digits
    d6 = None if d is None else 6
    text = sc.text(width=res[0], height=res[1], background=background, depth=depth, epsilon=eps,
                   eye=rounded_vec(e, d), gaze=rounded_vec(gaze, d6), up=rounded_vec(up, d6),
                   near_plane=rounded_vec(plane, d6), near_distance=rounded(near, d),
                   ambient_light=rounded_vec(ambient, 2))
    feats.update({
        "eps": eps, "depth": depth, "res": "%dx%d" % res,
        "materials": len(sc.materials),
        "mirrors": sum(1 for m in sc.materials if sum(m["km"]) > 0),
        "lights": len(sc.lights), "spheres": len(sc.spheres), "triangles": len(sc.triangles),
        "meshes": len(sc.meshes), "faces": len(sc.triangles) + sum(len(f) for _, f in sc.meshes),
        "kinds": "+".join(sorted(set(sc.kinds))),
        "light_kinds": "+".join(feats["light_kinds"]),
    })
    return text, feats
