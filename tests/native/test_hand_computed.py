"""Pixel values worked out by hand (plain arithmetic in the test) for tiny scenes (the scenes
and their camera: hand_scenes.py)."""

import math

import pytest

from hand_scenes import (AMBIENT, BACKGROUND, BEHIND, LIGHT_AT_EYE, MIRROR, PLASTIC, TRIANGLE_VERTICES,
                         check_background, local, render, scene_text, truncate)


def test_ambient_diffuse_specular(native, tmp_path):
    # Unit sphere at (0,0,-5): the centre ray hits (0,0,-4) at t = 4, normal (0,0,1). The light is
    # at the eye: l = h = n, so n.l = n.h = 1 and pow(1, phong) = 1; I/d^2 = 1600/16 = 100.
    image = render(native, tmp_path, scene_text([PLASTIC], [LIGHT_AT_EYE], [(0, 0, -5)], spheres=[(1, 1, 1)]))
    m = PLASTIC
    expected = [m["ka"][c] * AMBIENT[c] + 100 * (m["kd"][c] * 1 + m["ks"][c] * 1) for c in range(3)]
    assert [round(e, 9) for e in expected] == [80.1, 35.2, 77.8]
    assert tuple(image[1, 1]) == (80, 35, 77)  # truncated, not rounded (77.8)
    check_background(image)


def test_light_off_axis_and_its_shadow(native, tmp_path):
    # Light at (0,3,-1): from p = (0,0,-4), l = (0,3,3)/sqrt(18), dist^2 = 18; wo = (0,0,1).
    light = ((0, 3, -1), (1600, 1600, 1600))
    image = render(native, tmp_path, scene_text([PLASTIC], [light], [(0, 0, -5)], spheres=[(1, 1, 1)]))
    n_dot_l = 3 / math.sqrt(18)
    h = (0, 3 / math.sqrt(18), 3 / math.sqrt(18) + 1)
    n_dot_h = h[2] / math.sqrt(h[1] ** 2 + h[2] ** 2)
    m = PLASTIC
    lit = [m["ka"][c] * AMBIENT[c] + 1600 / 18 * (m["kd"][c] * n_dot_l + m["ks"][c] * n_dot_h ** 7)
           for c in range(3)]
    assert tuple(image[1, 1]) == truncate(lit) == (49, 25, 48)

    # A small sphere halfway between p and the light (off the centre ray) shadows p: ambient only.
    image = render(native, tmp_path, scene_text([PLASTIC], [light], [(0, 0, -5), (0, 1.5, -2.5)],
                                                spheres=[(1, 1, 1), (1, 2, 0.3)]))
    assert tuple(image[1, 1]) == truncate([m["ka"][c] * AMBIENT[c] for c in range(3)]) == (5, 10, 15)
    check_background(image)


@pytest.mark.parametrize("depth", [0, 1, 2, 5])
def test_mirror_bounces_between_two_spheres(native, tmp_path, depth):
    # Mirror sphere at (0,0,-5) in front, a second mirror sphere at (0,0,5) behind the eye. The
    # centre ray reflects straight back (r = (0,0,1)), hits (0,0,4) head-on, reflects back again...
    # each hit is lit head-on by the light at the eye. Bounce k adds km * colour while k < depth.
    text = scene_text([MIRROR, BEHIND], [LIGHT_AT_EYE], [(0, 0, -5), (0, 0, 5)],
                      spheres=[(1, 1, 1), (2, 2, 1)], depth=depth)
    image = render(native, tmp_path, text)
    spheres = [MIRROR, BEHIND]

    def colour(k, which):
        c = local(spheres[which])
        if k < depth:
            further = colour(k + 1, 1 - which)
            c = [c[i] + spheres[which]["km"][i] * further[i] for i in range(3)]
        return c

    expected = truncate(colour(0, 0))
    assert tuple(image[1, 1]) == expected
    assert expected == {0: (35, 45, 25), 1: (55, 55, 60), 2: (59, 60, 63), 5: (62, 62, 68)}[depth]
    check_background(image)


@pytest.mark.parametrize("mode", ["background", "black"])
def test_reflected_miss(native, tmp_path, mode):
    # The reflected ray goes back past the eye into nothing: + km * background (or black).
    text = scene_text([MIRROR], [LIGHT_AT_EYE], [(0, 0, -5)], spheres=[(1, 1, 1)], depth=1)
    image = render(native, tmp_path, text, "--reflection-miss", mode)
    miss = BACKGROUND if mode == "background" else (0, 0, 0)
    expected = truncate([local(MIRROR)[c] + 0.5 * miss[c] for c in range(3)])
    assert tuple(image[1, 1]) == expected == {"background": (40, 55, 40), "black": (35, 45, 25)}[mode]
    check_background(image)  # a primary miss is the background in both modes


def test_clamping_and_negative_values(native, tmp_path):
    # Channel 0 goes negative (-51 ambient) -> 0; channel 2 goes far above 255 -> 255.
    hot = dict(ka=(-1, 0.1, 0.1), kd=(0, 0.5, 3.0), ks=(0, 0, 0), phong=1, km=(0, 0, 0))
    image = render(native, tmp_path, scene_text([hot], [LIGHT_AT_EYE], [(0, 0, -5)], spheres=[(1, 1, 1)]))
    assert tuple(image[1, 1]) == truncate(local(hot)) == (0, 55, 255)


def test_triangle_front_and_back(native, tmp_path):
    # Front: n = normalize(cross(v2-v1, v3-v1)) = (0,0,1), lit head-on like the sphere.
    image = render(native, tmp_path, scene_text([PLASTIC], [LIGHT_AT_EYE], TRIANGLE_VERTICES, triangles=[(1, (1, 2, 3))]))
    assert tuple(image[1, 1]) == truncate(local(PLASTIC)) == (80, 35, 77)
    check_background(image)
    # Back (clockwise): n = (0,0,-1) is not flipped: n.l = n.h = -1, max(0, .) = 0: ambient only.
    image = render(native, tmp_path, scene_text([PLASTIC], [LIGHT_AT_EYE], TRIANGLE_VERTICES, triangles=[(1, (1, 3, 2))]))
    assert tuple(image[1, 1]) == truncate([PLASTIC["ka"][c] * AMBIENT[c] for c in range(3)]) == (5, 10, 15)


def test_specular_is_not_gated_by_n_dot_l(native, tmp_path):
    # The light is behind the triangle's plane: n.l < 0 (no diffuse), but h = normalize(l + wo)
    # still has n.h > 0, and RULES.md does not gate the specular term. Nothing shadows p.
    light = ((0, 3, -4.5), (1600, 1600, 1600))
    image = render(native, tmp_path, scene_text([PLASTIC], [light], TRIANGLE_VERTICES, triangles=[(1, (1, 2, 3))]))
    dist2 = 3 ** 2 + 0.5 ** 2
    dist = math.sqrt(dist2)
    l = (0, 3 / dist, -0.5 / dist)
    h = (0, l[1], l[2] + 1)
    n_dot_h = h[2] / math.sqrt(h[1] ** 2 + h[2] ** 2)
    expected = [PLASTIC["ka"][c] * AMBIENT[c] + 1600 / dist2 * (PLASTIC["ks"][c] * n_dot_h ** 7) for c in range(3)]
    assert tuple(image[1, 1]) == truncate(expected) == (7, 10, 19)


def test_triangle_bounds_are_inclusive(native, tmp_path):
    # The centre ray passes exactly through the triangle's first vertex (u = v = 0): a hit.
    vertices = [(0, 0, -4), (2, 0, -4), (0, 2, -4)]
    image = render(native, tmp_path, scene_text([PLASTIC], [LIGHT_AT_EYE], vertices, triangles=[(1, (1, 2, 3))]))
    assert tuple(image[1, 1]) == (80, 35, 77)
