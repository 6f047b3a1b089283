"""The mistake switches of the native tracer (native/mistakes.h, build/mistakes/Raytracer-<ids>):
every id of the catalogue, built alone, changes the image (or the parse) the way that mistake
does, worked out by hand where that is feasible, and leaves alone a scene where the mistake plays
no part. The hand scenes are hand_scenes.py's 3x3 ones (centre pixel (1, 1)); others are the
bundled scenes/, the corpus' rewritten files and tests/native/mistake_scenes/."""

import math
import subprocess

import numpy as np
import pytest

from hand_scenes import (AMBIENT, BACKGROUND, BEHIND, LIGHT_AT_EYE, MIRROR, PLASTIC, TRIANGLE_VERTICES,
                         check_background, local, render, scene_text, truncate)
from native_tools import REPO, mistake_variant

SCENES = REPO / "scenes"
MISTAKE_SCENES = REPO / "tests" / "native" / "mistake_scenes"
VALID = REPO / "tests" / "corpus" / "valid"

# The catalogue's ids (TEAM.md, issue 12), each tested below.
IDS = [
    "round-not-truncate", "no-clamp", "clamp-per-light", "clamp-per-bounce", "specular-gated",
    "phong-reflection-vector", "light-dir-unnormalized", "half-vector-unnormalized",
    "sphere-normal-unnormalized", "inverse-distance", "ambient-per-light", "ambient-missing",
    "ambient-missing-in-reflections", "backface-culling", "two-sided-lighting", "nearest-not-taken",
    "hits-behind-origin", "not-watertight", "shadow-offset-normal", "no-shadow-offset",
    "shadow-beyond-light", "one-shadow-all-lights", "reflection-offset-normal", "no-pixel-half",
    "image-flipped", "image-mirrored", "basis-unnormalized", "square-pixels", "mirror-depth-off-by-one",
    "reflection-miss-black", "float-precision", "crlf-unsupported", "needs-final-newline",
    "needs-blank-lines", "tags-in-order", "tabs-unsupported", "ids-from-one", "singleton-required",
]

HEAD_ON = [(0, 0, -5)]  # a unit sphere 4 units ahead: hit (0,0,-4), n = (0,0,1)
OFF_AXIS = ((0, 3, -1), (1600, 1600, 1600))  # from (0,0,-4): L - p = (0,3,3), dist^2 = 18
LOW_SPECULAR = dict(PLASTIC, ks=(0.005, 0, 0.01))  # for mistakes that blow the specular term up


@pytest.fixture(scope="module", autouse=True)
def all_single_variants():
    # Built together first: two compilers at once (the tests then find them up to date).
    subprocess.run(["make", "-s", "-j", "2", "-C", str(REPO), "mistake-variants"], check=True,
                   capture_output=True)


def test_every_catalogue_id_is_a_switch():
    # The build with the switches lists them in its help; make finds them (MISTAKE_IDS) the same.
    listed = mistake_variant("ambient-missing").run("--help", check=True).stdout.split("from: ")[1].split()
    assert sorted(listed) == sorted(IDS)
    made = subprocess.run(["make", "-s", "-C", str(REPO), "--eval", "ids: ; @echo $(MISTAKE_IDS)", "ids"],
                          capture_output=True, text=True, check=True).stdout.split()
    assert made == listed


def centre(native, tmp_path, text, *options):
    image = render(native, tmp_path, text, *options)
    check_background(image)
    return tuple(int(c) for c in image[1, 1])


def both(release, id_, tmp_path, text, *options):
    """The centre pixel of a hand scene as the correct tracer and as the variant render it."""
    return centre(release, tmp_path, text, *options), centre(mistake_variant(id_), tmp_path, text, *options)


def lit(m, irradiance, n_dot_l, spec_base, ambient=1.0):
    """ka*Ia*ambient + E * (kd*n.l + ks*spec_base^phong): the shading formula with its inputs."""
    return [ambient * m["ka"][c] * AMBIENT[c] + irradiance * (m["kd"][c] * n_dot_l + m["ks"][c] * spec_base ** m["phong"])
            for c in range(3)]


def images(release, id_, scene, tmp_path, *options):
    """The image of a scene file as the correct tracer and as the variant render it."""
    return release.render(scene, tmp_path, *options), mistake_variant(id_).render(scene, tmp_path, *options)


def write(folder, text, name="scene.txt"):
    path = folder / name
    path.write_text(text)
    return path


# --- output ------------------------------------------------------------------------------------

def test_round_not_truncate(release, tmp_path):
    text = scene_text([PLASTIC], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "round-not-truncate", tmp_path, text) == ((80, 35, 77), (80, 35, 78))  # 77.8 rounds up


def test_no_clamp(release, tmp_path):
    hot = dict(ka=(0.01, 0.1, 0), kd=(3, 0.5, 2.6), ks=(0, 0, 0), phong=1, km=(0, 0, 0))
    text = scene_text([hot], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert [round(c, 6) for c in lit(hot, 100, 1, 1)] == [300.51, 55.1, 260]
    assert both(release, "no-clamp", tmp_path, text) == ((255, 55, 255), (300 - 256, 55, 260 - 256))


# --- shading -----------------------------------------------------------------------------------

def test_clamp_per_light(release, tmp_path):
    # Red: ambient -102, the light +350: 248 in all; the light clamped first: -102 + 255 = 153.
    dark = dict(ka=(-2, 0.1, 0.1), kd=(3.5, 0.5, 0.5), ks=(0, 0, 0), phong=1, km=(0, 0, 0))
    text = scene_text([dark], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "clamp-per-light", tmp_path, text) == ((248, 55, 55), (153, 55, 55))


def test_clamp_per_bounce(release, tmp_path):
    # A mirror sphere ahead sees a sphere behind the eye whose red is 310.2: the reflection adds
    # half of it, or half of 255 when each bounce is clamped.
    hot = dict(ka=(0.2, 0.2, 0.2), kd=(3, 0.3, 0.1), ks=(0, 0, 0), phong=1, km=(0, 0, 0))
    text = scene_text([MIRROR, hot], [LIGHT_AT_EYE], [(0, 0, -5), (0, 0, 5)], spheres=[(1, 1, 1), (2, 2, 1)], depth=1)
    front, behind = local(MIRROR), local(hot)
    correct = truncate([front[c] + 0.5 * behind[c] for c in range(3)])
    clamped = truncate([front[c] + 0.5 * min(behind[c], 255) for c in range(3)])
    assert (correct, clamped) == ((190, 65, 35), (162, 65, 35))
    assert both(release, "clamp-per-bounce", tmp_path, text) == (correct, clamped)


def test_specular_gated(release, tmp_path):
    # The light behind the triangle's plane: n.l < 0, only the (ungated) specular lights it.
    text = scene_text([PLASTIC], [((0, 3, -4.5), (1600, 1600, 1600))], TRIANGLE_VERTICES, triangles=[(1, (1, 2, 3))])
    ambient_only = truncate(lit(PLASTIC, 0, 0, 0))
    assert both(release, "specular-gated", tmp_path, text) == ((7, 10, 19), ambient_only)


def test_phong_reflection_vector(release, tmp_path):
    # l = (0,1,1)/sqrt2: r = reflect(-l, n) = (0,-1,1)/sqrt2, r.wo = 1/sqrt2; n.h = cos(22.5 deg).
    text = scene_text([PLASTIC], [OFF_AXIS], HEAD_ON, spheres=[(1, 1, 1)])
    a = 1 / math.sqrt(2)
    n_dot_h = (a + 1) / math.sqrt(a * a + (a + 1) ** 2)
    expected = (truncate(lit(PLASTIC, 1600 / 18, a, n_dot_h)), truncate(lit(PLASTIC, 1600 / 18, a, a)))
    assert expected == ((49, 25, 48), (38, 25, 27))
    assert both(release, "phong-reflection-vector", tmp_path, text) == expected


def test_light_dir_unnormalized(release, tmp_path):
    # l = L - p = (0,3,3): n.l = 3; h = normalize((0,3,3) + (0,0,1)) = (0,0.6,0.8), n.h = 0.8.
    text = scene_text([PLASTIC], [OFF_AXIS], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "light-dir-unnormalized", tmp_path, text) == ((49, 25, 48), truncate(lit(PLASTIC, 1600 / 18, 3, 0.8)))


def test_half_vector_unnormalized(release, tmp_path):
    # h = l + wo = (0, a, a + 1) unnormalised: n.h = 1 + 1/sqrt2.
    text = scene_text([LOW_SPECULAR], [OFF_AXIS], HEAD_ON, spheres=[(1, 1, 1)])
    a = 1 / math.sqrt(2)
    n_dot_h = (a + 1) / math.sqrt(a * a + (a + 1) ** 2)
    expected = truncate(lit(LOW_SPECULAR, 1600 / 18, a, n_dot_h)), truncate(lit(LOW_SPECULAR, 1600 / 18, a, a + 1))
    assert expected[0] != expected[1]
    assert both(release, "half-vector-unnormalized", tmp_path, text) == expected


def test_sphere_normal_unnormalized(release, tmp_path):
    # Radius 2 at (0,0,-6): n = p - c = (0,0,2), so n.l = n.h = 2 (and 2^7 on the specular).
    text = scene_text([LOW_SPECULAR], [LIGHT_AT_EYE], [(0, 0, -6)], spheres=[(1, 1, 2)])
    expected = truncate(lit(LOW_SPECULAR, 100, 1, 1)), truncate(lit(LOW_SPECULAR, 100, 2, 2))
    assert expected == ((55, 35, 28), (169, 60, 168))
    assert both(release, "sphere-normal-unnormalized", tmp_path, text) == expected
    # A unit sphere has no length to lose.
    text = scene_text([LOW_SPECULAR], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "sphere-normal-unnormalized", tmp_path, text) == (expected[0],) * 2


def test_inverse_distance(release, tmp_path):
    # 400 at distance 4: I/d^2 = 25, I/d = 100.
    text = scene_text([PLASTIC], [((0, 0, 0), (400, 400, 400))], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "inverse-distance", tmp_path, text) == ((23, 16, 30), (80, 35, 77))


def test_ambient_per_light(release, tmp_path):
    half = ((0, 0, 0), (800, 800, 800))
    text = scene_text([PLASTIC], [half, half], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "ambient-per-light", tmp_path, text) == ((80, 35, 77), truncate(lit(PLASTIC, 100, 1, 1, ambient=2)))
    text = scene_text([PLASTIC], [], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "ambient-per-light", tmp_path, text) == ((5, 10, 15), (0, 0, 0))  # no light, no ambient


def test_ambient_missing(release, tmp_path):
    text = scene_text([PLASTIC], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "ambient-missing", tmp_path, text) == ((80, 35, 77), (75, 25, 62))
    text = scene_text([PLASTIC], [], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "ambient-missing", tmp_path, text) == ((5, 10, 15), (0, 0, 0))  # lit by ambient only


def test_ambient_missing_in_reflections(release, tmp_path):
    # The mirror sphere ahead reflects the sphere behind the eye (hand_scenes' two mirrors).
    text = scene_text([MIRROR, BEHIND], [LIGHT_AT_EYE], [(0, 0, -5), (0, 0, 5)],
                      spheres=[(1, 1, 1), (2, 2, 1)], depth=1)
    behind = local(BEHIND)
    reflected_without_ambient = [behind[c] - BEHIND["ka"][c] * AMBIENT[c] for c in range(3)]
    expected = truncate([local(MIRROR)[c] + 0.5 * reflected_without_ambient[c] for c in range(3)])
    assert expected == (50, 50, 55)
    assert both(release, "ambient-missing-in-reflections", tmp_path, text) == ((55, 55, 60), expected)
    # No reflection, no change.
    text = scene_text([PLASTIC], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "ambient-missing-in-reflections", tmp_path, text) == ((80, 35, 77),) * 2


def test_two_sided_lighting(release, tmp_path):
    # The triangle's back faces the eye: by the rules only ambient; flipped, it is lit head-on.
    back = scene_text([PLASTIC], [LIGHT_AT_EYE], TRIANGLE_VERTICES, triangles=[(1, (1, 3, 2))])
    assert both(release, "two-sided-lighting", tmp_path, back) == ((5, 10, 15), (80, 35, 77))
    front = scene_text([PLASTIC], [LIGHT_AT_EYE], TRIANGLE_VERTICES, triangles=[(1, (1, 2, 3))])
    assert both(release, "two-sided-lighting", tmp_path, front) == ((80, 35, 77),) * 2


# --- intersection ------------------------------------------------------------------------------

def test_backface_culling(release, tmp_path):
    # The triangle's back faces the eye: by the rules it is hit (and lit by ambient only).
    back = scene_text([PLASTIC], [LIGHT_AT_EYE], TRIANGLE_VERTICES, triangles=[(1, (1, 3, 2))])
    assert both(release, "backface-culling", tmp_path, back) == ((5, 10, 15), BACKGROUND)
    front = scene_text([PLASTIC], [LIGHT_AT_EYE], TRIANGLE_VERTICES, triangles=[(1, (1, 2, 3))])
    assert both(release, "backface-culling", tmp_path, front) == ((80, 35, 77),) * 2


def test_nearest_not_taken(release, tmp_path):
    # The far sphere (0,0,-10) comes first in the file: the variant shows it, in the near one's
    # shadow (the light is at the eye): BEHIND's ambient only.
    text = scene_text([PLASTIC, BEHIND], [LIGHT_AT_EYE], [(0, 0, -10), (0, 0, -5)], spheres=[(2, 1, 1), (1, 2, 1)])
    assert both(release, "nearest-not-taken", tmp_path, text) == ((80, 35, 77), truncate(lit(BEHIND, 0, 0, 0)))
    # Listed near first, the first in the file is the nearest.
    text = scene_text([PLASTIC, BEHIND], [LIGHT_AT_EYE], [(0, 0, -5), (0, 0, -10)], spheres=[(1, 1, 1), (2, 2, 1)])
    assert both(release, "nearest-not-taken", tmp_path, text) == ((80, 35, 77),) * 2


def test_hits_behind_origin(release, tmp_path):
    # A sphere behind the eye at (0,0,5); the light at (0,0,10), beyond it. By the rules the
    # centre ray hits the sphere ahead, whose light the sphere behind blocks: ambient only.
    # Taking t < 0, the smallest t is the far side of the sphere behind, t = -6 at (0,0,6),
    # n = l = wo = (0,0,1), 4 from the light: 1600 / 16 = 100, lit head-on.
    text = scene_text([PLASTIC, BEHIND], [((0, 0, 10), (1600, 1600, 1600))], [(0, 0, -5), (0, 0, 5)],
                      spheres=[(1, 1, 1), (2, 2, 1)])
    assert both(release, "hits-behind-origin", tmp_path, text) == ((5, 10, 15), truncate(local(BEHIND)))
    # Nothing behind the eye: as the rules say.
    text = scene_text([PLASTIC], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    assert both(release, "hits-behind-origin", tmp_path, text) == ((80, 35, 77),) * 2


def test_not_watertight(release, tmp_path):
    # scenes/torture/floor-grid.txt: a floor of triangles whose shared edges run through pixel
    # centres covers the whole image; Moller-Trumbore lets some rays slip between two of them.
    correct, variant = images(release, "not-watertight", SCENES / "torture" / "floor-grid.txt", tmp_path)
    background = (0, 0, 0)
    assert not (correct == background).all(axis=2).any()
    assert (variant == background).all(axis=2).sum() > 10


# --- shadows -----------------------------------------------------------------------------------

def test_shadow_offset_normal(release, tmp_path):
    correct, variant = images(release, "shadow-offset-normal", SCENES / "large-epsilon.txt", tmp_path)
    assert not np.array_equal(correct, variant)
    correct, variant = images(release, "shadow-offset-normal", SCENES / "no-lights.txt", tmp_path)
    assert np.array_equal(correct, variant)


def test_no_shadow_offset(release, tmp_path):
    # Acne: a surface shadows itself here and there, so pixels only ever get darker.
    correct, variant = images(release, "no-shadow-offset", SCENES / "one-sphere.txt", tmp_path)
    assert (variant <= correct).all() and (variant < correct).any(axis=2).sum() > 1000


def test_shadow_beyond_light(release, tmp_path):
    # The light is at the eye; a sphere behind the eye is beyond it, seen from the lit point.
    text = scene_text([PLASTIC], [LIGHT_AT_EYE], [(0, 0, -5), (0, 0, 5)], spheres=[(1, 1, 1), (1, 2, 1)])
    assert both(release, "shadow-beyond-light", tmp_path, text) == ((80, 35, 77), (5, 10, 15))


def test_one_shadow_all_lights(release, tmp_path):
    # The light at the eye is unblocked; the off-axis one is blocked by a small sphere.
    text = scene_text([PLASTIC], [LIGHT_AT_EYE, OFF_AXIS], [(0, 0, -5), (0, 1.5, -2.5)],
                      spheres=[(1, 1, 1), (1, 2, 0.3)])
    assert both(release, "one-shadow-all-lights", tmp_path, text) == ((80, 35, 77), (5, 10, 15))
    text = scene_text([PLASTIC], [LIGHT_AT_EYE, OFF_AXIS], HEAD_ON, spheres=[(1, 1, 1)])
    correct, variant = both(release, "one-shadow-all-lights", tmp_path, text)
    assert correct == variant  # nothing blocked


# --- mirrors -----------------------------------------------------------------------------------

def test_reflection_offset_normal(release, tmp_path):
    correct, variant = images(release, "reflection-offset-normal", SCENES / "mirror-depth1.txt", tmp_path)
    assert not np.array_equal(correct, variant)
    correct, variant = images(release, "reflection-offset-normal", SCENES / "one-sphere.txt", tmp_path)
    assert np.array_equal(correct, variant)  # no mirror


@pytest.mark.parametrize("depth", [0, 1, 2])
def test_mirror_depth_off_by_one(release, tmp_path, depth):
    # hand_scenes' two mirror spheres: one bounce more than MaxRecursionDepth allows.
    text = scene_text([MIRROR, BEHIND], [LIGHT_AT_EYE], [(0, 0, -5), (0, 0, 5)],
                      spheres=[(1, 1, 1), (2, 2, 1)], depth=depth)
    by_depth = {0: (35, 45, 25), 1: (55, 55, 60), 2: (59, 60, 63), 3: (62, 62, 67)}
    assert both(release, "mirror-depth-off-by-one", tmp_path, text) == (by_depth[depth], by_depth[depth + 1])


def test_mirror_depths_by_hand():
    # The table above, by hand: bounce k adds km * colour while k < depth.
    def colour(k, which, depth):
        c = local([MIRROR, BEHIND][which])
        if k < depth:
            further = colour(k + 1, 1 - which, depth)
            c = [c[i] + [MIRROR, BEHIND][which]["km"][i] * further[i] for i in range(3)]
        return c
    assert [truncate(colour(0, 0, d)) for d in range(4)] == [(35, 45, 25), (55, 55, 60), (59, 60, 63), (62, 62, 67)]


def test_reflection_miss_black(release, tmp_path):
    text = scene_text([MIRROR], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)], depth=1)
    assert both(release, "reflection-miss-black", tmp_path, text) == ((40, 55, 40), (35, 45, 25))
    assert both(release, "reflection-miss-black", tmp_path, text, "--reflection-miss", "black") == ((35, 45, 25),) * 2


# --- camera ------------------------------------------------------------------------------------

def test_no_pixel_half(release, tmp_path):
    # 2x2 pixels over [-1, 1]^2: the centres' rays pass a small sphere on the axis; the variant's
    # ray of pixel (1, 1) goes through its corner (0, 0), straight at it.
    camera = "0 0 0\n0 0 -1\n0 1 0\n-1 1 -1 1\n1\n2 2"
    text = scene_text([PLASTIC], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 0.5)], camera=camera)
    correct, variant = images(release, "no-pixel-half", write(tmp_path, text), tmp_path)
    assert (correct == BACKGROUND).all()
    hit = truncate(lit(PLASTIC, 1600 / 4.5 ** 2, 1, 1))
    assert [tuple(p) for p in variant.reshape(-1, 3)] == [BACKGROUND, BACKGROUND, BACKGROUND, hit]


def test_image_flipped(release, tmp_path):
    correct, variant = images(release, "image-flipped", SCENES / "one-sphere.txt", tmp_path)
    assert np.array_equal(variant, correct[::-1]) and not np.array_equal(variant, correct)


def test_image_mirrored(release, tmp_path):
    correct, variant = images(release, "image-mirrored", SCENES / "one-sphere.txt", tmp_path)
    assert np.array_equal(variant, correct[:, ::-1]) and not np.array_equal(variant, correct)


def test_basis_unnormalized(release, tmp_path):
    # up = (0,2,0) makes |u| = |v| = 2: the variant sees the near plane twice as large, exactly
    # (a factor of two rounds nothing): what the rules show for a plane of twice the size.
    scene = MISTAKE_SCENES / "long-up.txt"
    correct, variant = images(release, "basis-unnormalized", scene, tmp_path)
    doubled = write(tmp_path, scene.read_text().replace("-0.3 0.3 -0.225 0.225", "-0.6 0.6 -0.45 0.45"), "doubled.txt")
    correct_doubled, _ = images(release, "basis-unnormalized", doubled, tmp_path)
    assert np.array_equal(variant, correct_doubled) and not np.array_equal(variant, correct)


def test_square_pixels(release, tmp_path):
    # 64x32 pixels over a 4 x 1 plane: each pixel 1/16 wide and 1/32 tall. Taken as square, the
    # rows step 1/16: what the rules show for a plane 2 tall with the same top (exact: powers of 2).
    scene = MISTAKE_SCENES / "wide-pixels.txt"
    correct, variant = images(release, "square-pixels", scene, tmp_path)
    taller = write(tmp_path, scene.read_text().replace("-2 2 0 1", "-2 2 -1 1"), "taller.txt")
    correct_taller, _ = images(release, "square-pixels", taller, tmp_path)
    assert np.array_equal(variant, correct_taller) and not np.array_equal(variant, correct)


# --- precision ---------------------------------------------------------------------------------

def test_float_precision(release, tmp_path):
    # float's rounding moves a few pixels across an integer (most by one step), never most of them.
    correct, variant = images(release, "float-precision", SCENES / "meshes.txt", tmp_path)
    off = np.abs(correct.astype(int) - variant).max(axis=2)
    assert 0 < np.count_nonzero(off) < off.size / 100


# --- input -------------------------------------------------------------------------------------

INPUT_CASES = {
    # id: (corpus file that must equal canonical.txt, how the variant fails on it)
    "crlf-unsupported": ("crlf.txt", "crlf.txt:1: unknown tag '#BackgroundColor\r'"),
    "needs-final-newline": ("no-final-newline.txt", "no-final-newline.txt:69: #Triangle: missing vertices"),
    "needs-blank-lines": ("no-blank-lines.txt",
                          "no-blank-lines.txt:47: #VertexList: expected 3 value(s) for vertex, found 1"),
    "tags-in-order": ("tags-out-of-order.txt",
                      "tags-out-of-order.txt:18: #VertexList after #Sphere: tags must come in the sample files' order"),
    "tabs-unsupported": ("tabs-and-spaces.txt", "tabs-and-spaces.txt:10: unknown tag '#Camera\t'"),
    "ids-from-one": ("other-ids.txt", "other-ids.txt:59: #Sphere 42: material -7 is not defined"),
    "singleton-required": ("defaults-missing.txt", "defaults-missing.txt: no #BackgroundColor in the scene"),
}


@pytest.mark.parametrize("id_", sorted(INPUT_CASES))
def test_input_mistake(release, tmp_path, id_):
    name, message = INPUT_CASES[id_]
    variant = mistake_variant(id_)
    # The canonical file reads as it should...
    correct, image = images(release, id_, VALID / "canonical.txt", tmp_path)
    assert np.array_equal(correct, image)
    # ...its rewritten twin is refused, as the sloppy parser does, with nothing written.
    # (bytes: a text-mode pipe would turn the '\r' the message quotes into a newline)
    result = subprocess.run([variant.exe, "-o", tmp_path / "out.ppm", name], cwd=VALID, capture_output=True)
    assert (result.returncode, result.stderr) == (2, (message + "\n").encode())
    assert not (tmp_path / "out.ppm").exists()


def test_ids_from_one_swaps_materials(release, tmp_path):
    # Dense ids in another order: id 2 first in the file is taken as the first material.
    text = scene_text([PLASTIC, MIRROR], [LIGHT_AT_EYE], HEAD_ON, spheres=[(1, 1, 1)])
    swapped = text.replace("#Material\n1\n", "#Material\nX\n").replace("#Material\n2\n", "#Material\n1\n")
    swapped = swapped.replace("#Material\nX\n", "#Material\n2\n")
    assert both(release, "ids-from-one", tmp_path, swapped) == (truncate(local(MIRROR)), truncate(local(PLASTIC)))


# --- combinations ------------------------------------------------------------------------------

def test_two_switches_at_once(release, tmp_path):
    # Both mistakes, each exactly as alone: the flip of the ambient-free image.
    _, no_ambient = images(release, "ambient-missing", SCENES / "one-sphere.txt", tmp_path)
    both_ = mistake_variant("ambient-missing", "image-flipped").render(SCENES / "one-sphere.txt", tmp_path)
    assert np.array_equal(both_, no_ambient[::-1])


@pytest.mark.parametrize("target, message", [
    ("Raytracer-image-flipped+ambient-missing", "ids must be sorted and distinct: Raytracer-ambient-missing+image-flipped"),
    ("Raytracer-nearest-is-taken", "unknown mistake 'nearest-is-taken'"),
    ("Raytracer-ambient-missing+ambient-per-light", "ambient-missing excludes ambient-per-light"),
    ("Raytracer-no-shadow-offset+shadow-offset-normal", "shadow-offset-normal and no-shadow-offset exclude each other"),
])
def test_bad_variant_names_are_refused(target, message):
    proc = subprocess.run(["make", "-s", "-C", str(REPO), f"build/mistakes/{target}"], capture_output=True, text=True)
    assert proc.returncode != 0 and message in proc.stderr
    assert not (REPO / "build" / "mistakes" / target).exists()
