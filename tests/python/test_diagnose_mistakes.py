"""The integrator's mistake switches, each against a hand calculation.

Most scenes are one pixel: the camera at the origin looks down -z through a 0.02 x 0.02 near
plane at distance 1, so the one ray is d = (0, 0, -1). It hits a plate (a triangle, normal
(0, 0, 1), or wound the other way) or a sphere at p = (0, 0, -2), wo = (0, 0, 1). The plate's
material: ka 0.1 (with #AmbientLight 105: an ambient term of 10.5), kd 0.503, ks 0.2, phong 2.
The light at (3, 0, 2): L - p = (3, 0, 4), dist 5, l = (0.6, 0, 0.8), n.l = 0.8,
l + wo = (0.6, 0, 1.8), |l + wo| = sqrt(3.6), n.h = 1.8 / sqrt(3.6), (n.h)^2 = 0.9.
With I = 2500: I / dist^2 = 100, and the correct colour is
10.5 + 100 * (0.503 * 0.8 + 0.2 * 0.9) = 10.5 + 100 * 0.5824 = 68.74 -> 68.
Every expected value is chosen away from an integer, so float32 cannot move it.
The camera mistakes are checked on the camera probe against the correct image of a camera
moved by hand (the same rays).
"""

import math

import numpy as np
import pytest

from ceng2mi.diagnose.variants import VariantRenderer
from render_helpers import REPO, bad_pixels

HEAD = """#BackgroundColor
40 40 40
#MaxRecursionDepth
{depth}
#ShadowRayEpsilon
{eps}
#Camera
0 0 0
0 0 -1
0 1 0
-0.01 0.01 -0.01 0.01
1
1 1
#AmbientLight
105 105 105
#Material
1
0.1 0.1 0.1
0.503 0.503 0.503
0.2 0.2 0.2
2
0 0 0
#Material
2
0 0 0
0 0 0
0 0 0
1
0.5 0.5 0.5
#Material
3
0.1 0.1 0.1
0.5 0.5 0.5
0 0 0
1
0 0 0
#VertexList
-5 -5 -2
5 -5 -2
0 5 -2
-5 -5 1
0 5 1
5 -5 1
0 0 -4
-1.5 0 0
4.2 0 3.6
0.6 0 -0.7
"""
LIGHT = "#PointLight\n{id}\n{x} {y} {z}\n{i} {i} {i}\n"
PLATE = "#Triangle\n1\n{material}\n1 2 3\n"  # normal (0, 0, 1): faces the camera
BACK_PLATE = "#Triangle\n1\n1\n1 3 2\n"  # normal (0, 0, -1)
WALL = "#Triangle\n2\n3\n4 5 6\n"  # z = 1, behind the camera, facing it (normal (0, 0, -1))
SPHERE = "#Sphere\n{id}\n{material}\n{centre}\n{radius}\n"


def pixel(tmp_path, text, mistakes=()):
    """The one pixel's red channel with these mistakes."""
    path = tmp_path / "scene.txt"
    path.write_text(text)
    return int(VariantRenderer(path).render(frozenset(mistakes))[0, 0, 0])


def plate_scene(intensity=2500, light=(3, 0, 2), depth=0, eps=0.001, extra=""):
    x, y, z = light
    return (HEAD.format(depth=depth, eps=eps) + LIGHT.format(id=1, x=x, y=y, z=z, i=intensity)
            + PLATE.format(material=1) + extra)


@pytest.mark.parametrize("mistake, expected", [
    (None, 68),
    # floor(68.74 + 0.5)
    ("round-not-truncate", 69),
    # 100 * 0.5824
    ("ambient-missing", 58),
    # r = reflect(-l, n) = 2 (n.l) n - l = (-0.6, 0, 0.8), r.wo = 0.8, 0.8^2 = 0.64:
    # 10.5 + 100 * (0.4024 + 0.2 * 0.64)
    ("phong-reflection-vector", 63),
    # l = (3, 0, 4): n.l = 4; h = normalize((3, 0, 5)), (n.h)^2 = 25/34:
    # 10.5 + 100 * (0.503 * 4 + 0.2 * 25/34) = 10.5 + 215.906
    ("light-dir-unnormalized", 226),
    # h = (0.6, 0, 1.8): n.h = 1.8, 3.24: 10.5 + 100 * (0.4024 + 0.648)
    ("half-vector-unnormalized", 115),
    # one light: ambient once, as it should be
    ("ambient-per-light", 68),
    # n.l > 0 here: nothing to gate
    ("specular-gated", 68),
])
def test_plate(tmp_path, mistake, expected):
    assert pixel(tmp_path, plate_scene(), [mistake] if mistake else []) == expected


def test_inverse_distance(tmp_path):
    # I = 500: I/d^2 = 20 -> 10.5 + 20 * 0.5824 = 22.148; I/d = 100 -> 68.74
    assert pixel(tmp_path, plate_scene(500)) == 22
    assert pixel(tmp_path, plate_scene(500), ["inverse-distance"]) == 68


def test_no_clamp_wraps(tmp_path):
    # I = 12500: 10.5 + 500 * 0.5824 = 301.7: clamped 255, wrapped 301 - 256 = 45;
    # rounded first: 302 - 256 = 46
    assert pixel(tmp_path, plate_scene(12500)) == 255
    assert pixel(tmp_path, plate_scene(12500), ["no-clamp"]) == 45
    assert pixel(tmp_path, plate_scene(12500), ["no-clamp", "round-not-truncate"]) == 46


def test_ambient_per_light(tmp_path):
    no_lights = HEAD.format(depth=0, eps=0.001) + PLATE.format(material=1)
    assert pixel(tmp_path, no_lights) == 10  # 10.5
    assert pixel(tmp_path, no_lights, ["ambient-per-light"]) == 0
    # a second light mirrored at x = -3 adds the same 58.24: 10.5 + 116.48; twice the ambient:
    # 21 + 116.48
    two = plate_scene(extra=LIGHT.format(id=2, x=-3, y=0, z=2, i=2500))
    assert pixel(tmp_path, two) == 126
    assert pixel(tmp_path, two, ["ambient-per-light"]) == 137


def test_specular_gated(tmp_path):
    # The light behind the plate, at (3, 0, -2.5): n.l < 0, yet n.h > 0, and nothing blocks
    # the shadow ray (it leaves the plate's back): 10.5 + I/d^2 * ks * (n.h)^2.
    to_light = (3.0, 0.0, -0.5)
    dist2 = sum(c * c for c in to_light)
    l = [c / math.sqrt(dist2) for c in to_light]
    h = [l[0], l[1], l[2] + 1.0]
    n_dot_h = h[2] / math.sqrt(sum(c * c for c in h))
    lit = 10.5 + 2500 / dist2 * 0.2 * n_dot_h ** 2
    assert 33 < lit < 33.5
    scene = plate_scene(light=(3, 0, -2.5))
    assert pixel(tmp_path, scene) == 33
    assert pixel(tmp_path, scene, ["specular-gated"]) == 10


def test_sphere_normal_unnormalized(tmp_path):
    # A sphere of radius 2 round (0, 0, -4): the same p and n as the plate, 68. With n = p - c
    # = (0, 0, 2): n.l = 1.6, n.h = 2 * 1.8 / sqrt(3.6), (n.h)^2 = 3.6:
    # 10.5 + 100 * (0.503 * 1.6 + 0.2 * 3.6) = 10.5 + 152.48
    scene = (HEAD.format(depth=0, eps=0.001) + LIGHT.format(id=1, x=3, y=0, z=2, i=2500)
             + SPHERE.format(id=1, material=1, centre=7, radius=2))
    assert pixel(tmp_path, scene) == 68
    assert pixel(tmp_path, scene, ["sphere-normal-unnormalized"]) == 162


def test_back_faces(tmp_path):
    # The plate wound the other way: n = (0, 0, -1), n.l and n.h negative: ambient only.
    # Two-sided lighting flips n to the camera: 68. Culling lets the ray pass: background 40.
    scene = (HEAD.format(depth=0, eps=0.001) + LIGHT.format(id=1, x=3, y=0, z=2, i=2500)
             + BACK_PLATE)
    assert pixel(tmp_path, scene) == 10
    assert pixel(tmp_path, scene, ["two-sided-lighting"]) == 68
    assert pixel(tmp_path, scene, ["backface-culling"]) == 40


def test_shadows(tmp_path):
    # A second light at (-3, 0, 2), blocked by a sphere halfway to it (-1.5, 0, 0): only the
    # first light counts, 68; one blocked light leaving only the ambient: 10.
    blocked = plate_scene(extra=LIGHT.format(id=2, x=-3, y=0, z=2, i=2500)
                          + SPHERE.format(id=1, material=1, centre=8, radius=0.2))
    assert pixel(tmp_path, blocked) == 68
    assert pixel(tmp_path, blocked, ["one-shadow-all-lights"]) == 10
    # A sphere on the line from p through the light, 7 from p (the light is 5 away):
    # it shadows only when hits beyond the light count.
    beyond = plate_scene(extra=SPHERE.format(id=1, material=1, centre=9, radius=0.5))
    assert pixel(tmp_path, beyond) == 68
    assert pixel(tmp_path, beyond, ["shadow-beyond-light"]) == 10
    # Epsilon 0.5: the shadow ray starts at p + l*eps = (0.3, 0, -1.6); along the normal at
    # (0, 0, -1.5), whose ray to the light passes through (0.6, 0, -0.7). A sphere of radius
    # 0.05 there is 0.3 off the correct ray.
    normal = plate_scene(eps=0.5, extra=SPHERE.format(id=1, material=1, centre=10,
                                                      radius=0.05))
    assert pixel(tmp_path, normal) == 68
    assert pixel(tmp_path, normal, ["shadow-offset-normal"]) == 10


def mirror_scene(depth=1, wall=True):
    # The plate as a mirror (km 0.5, black itself); behind the camera a wall at z = 1 facing
    # it (ka 0.1, kd 0.5), lit by a light at (0, 0, -1) of 2400: dist 2, n.l = 1, 600 * 0.5 =
    # 300, the wall's colour 10.5 + 300 = 310.5. The reflected ray from p goes straight back
    # to the wall's (0, 0, 1).
    return (HEAD.format(depth=depth, eps=0.001) + LIGHT.format(id=1, x=0, y=0, z=-1, i=2400)
            + PLATE.format(material=2) + (WALL if wall else ""))


@pytest.mark.parametrize("mistake, expected", [
    (None, 155),  # 0.5 * 310.5
    ("clamp-per-light", 132),  # 0.5 * (10.5 + min(300, 255))
    ("clamp-per-bounce", 127),  # 0.5 * min(310.5, 255)
    ("ambient-missing-in-reflections", 150),  # 0.5 * 300
    ("ambient-missing", 150),
])
def test_mirror(tmp_path, mistake, expected):
    assert pixel(tmp_path, mirror_scene(), [mistake] if mistake else []) == expected


def test_mirror_depth_and_miss(tmp_path):
    # Depth 0: no reflection (the mirror is black); one bounce too many reflects anyway.
    assert pixel(tmp_path, mirror_scene(depth=0)) == 0
    assert pixel(tmp_path, mirror_scene(depth=0), ["mirror-depth-off-by-one"]) == 155
    # No wall: the reflected ray misses, 0.5 * background 40, or black.
    assert pixel(tmp_path, mirror_scene(wall=False)) == 20
    assert pixel(tmp_path, mirror_scene(wall=False), ["reflection-miss-black"]) == 0


CAMERA_PROBE = REPO / "scenes" / "probes" / "camera.txt"
NEAR_PLANE = "-1 1 -0.5 0.5\n"  # the camera probe's, at 80x50: su = 0.025, sv = 0.02


def camera_moved(tmp_path, left, right, bottom, top):
    """The camera probe with another near plane: its correct image."""
    text = CAMERA_PROBE.read_text()
    assert text.count(NEAR_PLANE) == 1
    path = tmp_path / "moved.txt"
    path.write_text(text.replace(NEAR_PLANE, f"{left!r} {right!r} {bottom!r} {top!r}\n"))
    return VariantRenderer(path).render()


def assert_same_rays(a, b):
    # The same rays, built with other roundings: RULES-level agreement.
    assert a.shape == b.shape and bad_pixels(a, b).sum() <= 1e-4 * a.shape[0] * a.shape[1]


def test_camera_mistakes(tmp_path):
    probe = VariantRenderer(CAMERA_PROBE)
    correct = probe.render()
    # Rows and columns walked the other way: the image itself flipped, ray for ray.
    assert np.array_equal(probe.render(frozenset({"image-flipped"})), correct[::-1])
    assert np.array_equal(probe.render(frozenset({"image-mirrored"})), correct[:, ::-1])
    # Pixel corners: the centres of a near plane moved by half a pixel left and up.
    assert_same_rays(probe.render(frozenset({"no-pixel-half"})),
                     camera_moved(tmp_path, -1 - 0.0125, 1 - 0.0125, -0.5 + 0.01, 0.5 + 0.01))
    # Square pixels: rows 0.025 apart, so the image spans 50 * 0.025 = 1.25 down from the top.
    assert_same_rays(probe.render(frozenset({"square-pixels"})),
                     camera_moved(tmp_path, -1, 1, 0.5 - 1.25, 0.5))
    # u = cross(up, w) = (2, -0.3, 0) for up (0.3, 2, -0.5), w = (0, 0, 1): the near plane
    # scaled by |u| = sqrt(4.09).
    k = math.sqrt(4.09)
    assert_same_rays(probe.render(frozenset({"basis-unnormalized"})),
                     camera_moved(tmp_path, -k, k, -0.5 * k, 0.5 * k))
