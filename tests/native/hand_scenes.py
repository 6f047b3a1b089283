"""Tiny scenes whose pixels can be worked out by hand (used by test_hand_computed and
test_mistakes).

Every scene has the camera at the origin looking down -z, a 3x3 image over the near plane
[-3, 3] x [-3, 3] at distance 1 (unless another camera is given): the centre pixel's ray is
exactly (0, 0, -1) and the eight others miss everything (their rays pass over 4 units from the
objects on the z axis), so they show the background. The objects sit on the z axis, so every
quantity along the way is exact or nearly so, and the expected values are chosen well away from
integers (truncation).
"""

import math

BACKGROUND = (10, 20, 30)
AMBIENT = (51, 51, 51)
LIGHT_AT_EYE = ((0, 0, 0), (1600, 1600, 1600))  # 1600 / 4^2 = 100 at the hit point (0, 0, -4)

PLASTIC = dict(ka=(0.1, 0.2, 0.3), kd=(0.5, 0.25, 0.125), ks=(0.25, 0, 0.5), phong=7, km=(0, 0, 0))


def fmt(values):
    return " ".join(repr(float(v)) if isinstance(v, float) else str(v) for v in values)


CAMERA = "0 0 0\n0 0 -1\n0 1 0\n-3 3 -3 3\n1\n3 3"  # position, gaze, up, near plane, distance, resolution


def scene_text(materials, lights, vertices, spheres=(), triangles=(), depth=0, eps=1e-3, camera=CAMERA):
    """spheres: (material, vertex, radius); triangles: (material, (i, j, k)); 1-based vertices."""
    out = [f"#BackgroundColor\n{fmt(BACKGROUND)}\n", f"#MaxRecursionDepth\n{depth}\n",
           f"#ShadowRayEpsilon\n{eps}\n",
           f"#Camera\n{camera}\n", f"#AmbientLight\n{fmt(AMBIENT)}\n"]
    for i, m in enumerate(materials, 1):
        out.append(f"#Material\n{i}\n{fmt(m['ka'])}\n{fmt(m['kd'])}\n{fmt(m['ks'])}\n{m['phong']}\n{fmt(m['km'])}\n")
    for i, (pos, power) in enumerate(lights, 1):
        out.append(f"#PointLight\n{i}\n{fmt(pos)}\n{fmt(power)}\n")
    out.append("#VertexList\n" + "".join(f"{fmt(v)}\n" for v in vertices))
    for i, (mat, centre, radius) in enumerate(spheres, 1):
        out.append(f"#Sphere\n{i}\n{mat}\n{centre}\n{radius}\n")
    for i, (mat, idx) in enumerate(triangles, 1):
        out.append(f"#Triangle\n{i}\n{mat}\n{fmt(idx)}\n")
    return "\n".join(out)


def render(native, tmp_path, text, *options):
    path = tmp_path / "scene.txt"
    path.write_text(text)
    return native.render(path, tmp_path, *options)


def truncate(colour):
    return tuple(int(math.floor(min(max(c, 0.0), 255.0))) for c in colour)


def check_background(image):
    for j in range(3):
        for i in range(3):
            if (i, j) != (1, 1):
                assert tuple(image[j, i]) == BACKGROUND, (i, j)


MIRROR = dict(ka=(0.1, 0.1, 0.1), kd=(0.2, 0.3, 0.1), ks=(0.1, 0.1, 0.1), phong=3, km=(0.5, 0.5, 0.5))
BEHIND = dict(ka=(0.2, 0.2, 0.2), kd=(0.3, 0.1, 0.6), ks=(0, 0, 0), phong=1, km=(0.25, 0.25, 0.25))


def local(m):
    """Colour of a hit lit head-on by the light at the eye, 4 units away (n.l = n.h = 1)."""
    return [m["ka"][c] * AMBIENT[c] + 100 * (m["kd"][c] + m["ks"][c]) for c in range(3)]


TRIANGLE_VERTICES = [(-2, -2, -4), (2, -2, -4), (0, 2, -4)]  # counter-clockwise seen from the eye
