"""ceng2mi's image against the native tracer's, scene by scene (RULES.md agreement).

Every scene in scenes/ (the generated big ones included; the torture scenes have their own
test_watertight_agreement.py) and the feature scenes in tests/python/data/: more than 1 level
off in at most 1 pixel per million (render_helpers.MAX_BAD_FRACTION). Where they disagree
the failure message says which side the float64 reference tracer takes.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from render_helpers import REPO, assert_agree, bad_pixels, native_image, ours

DATA = Path(__file__).parent / "data"
SCENES = sorted(p for p in (REPO / "scenes").rglob("*.txt") if "torture" not in p.parts)
FEATURE_SCENES = sorted(DATA.glob("*.txt"))


@pytest.mark.parametrize("scene", SCENES + FEATURE_SCENES,
                         ids=[str(p.relative_to(REPO)) for p in SCENES + FEATURE_SCENES])
def test_agrees_with_native(scene, raytracer, tmp_path, rendered):
    from ceng2mi.imageio import to_8bit

    assert_agree(to_8bit(rendered(scene)[0]), native_image(raytracer, scene, tmp_path), scene)


@pytest.mark.parametrize("scene", [DATA / "mirrors.txt", DATA / "camera_asym.txt"],
                         ids=["mirrors", "camera_asym"])
def test_black_reflection_miss_agrees(scene, raytracer, tmp_path, rendered):
    native = native_image(raytracer, scene, tmp_path, "--reflection-miss", "black")
    mine = ours(scene, reflection_miss="black")
    assert_agree(mine, native, scene, "black")
    # ...and the option changes the image where mirrors see the background.
    assert bad_pixels(mine, ours(scene, rendered)).sum() > 100


def map_values(scene_text, change):
    """The scene with each value line replaced by ``change(tag, field, tokens)`` (None keeps
    the line); ``field`` counts the value lines under the current tag from 0."""
    out, tag, field = [], None, 0
    for line in scene_text.splitlines():
        tokens = line.split()
        if tokens and tokens[0].startswith("#"):
            tag, field = tokens[0], 0
        elif tokens:
            line = change(tag, field, tokens) or line
            field += 1
        out.append(line)
    return "\n".join(out) + "\n"


def shifted(scene_text, offset):
    """The scene with every position moved by ``offset``: the same image, big coordinates."""
    def change(tag, field, tokens):
        if (tag == "#Camera" and field == 0) or (tag == "#PointLight" and field == 1) \
                or tag == "#VertexList":
            return " ".join(repr(float(t) + offset) for t in tokens)
    return map_values(scene_text, change)


@pytest.mark.parametrize("offset", [1e3, 1e5])
def test_big_coordinates_agree(offset, raytracer, tmp_path, rendered):
    # float32 has ~1e-2 absolute resolution at 1e5, far coarser than the shadow epsilon; the
    # translator recentres on the camera in double precision before Mitsuba rounds to float32.
    scene = tmp_path / "mirrors_shifted.txt"
    scene.write_text(shifted((DATA / "mirrors.txt").read_text(), offset))
    native = native_image(raytracer, scene, tmp_path)
    assert_agree(ours(scene, rendered), native, scene)
    # the shift really leaves the image as it was
    assert bad_pixels(native, native_image(raytracer, DATA / "mirrors.txt", tmp_path)).sum() < 5


def test_identical_material_params_stay_apart(raytracer, tmp_path, rendered):
    # Materials 1 and 3 have identical parameters (Mitsuba would merge identical BSDF dicts);
    # each sphere must still find a red material, the third its green one.
    scene = DATA / "same_params.txt"
    img = ours(scene, rendered)
    assert_agree(img, native_image(raytracer, scene, tmp_path), scene)
    row = img[25]
    left, middle, right = row[35], row[50], row[65]
    for red in (left, middle):
        assert red[0] > 50 and red[1] == 0 and red[2] == 0
    assert right[1] > 50 and right[0] == 0 and right[2] == 0


def test_scalar_variant_matches_native(raytracer, tmp_path):
    # In a child process: the test session keeps llvm_ad_rgb. At a quarter of its pixels (the
    # scalar variant is a Python loop over them: 7 s at 200x90).
    from ceng2mi.bench.kernel import _with_resolution

    scene = _with_resolution(DATA / "camera_asym.txt", tmp_path / "camera_asym.txt", 100, 45)
    out = tmp_path / "scalar.ppm"
    proc = subprocess.run([sys.executable, "-m", "ceng2mi", "render", str(scene), "-o", str(out),
                           "--variant", "scalar_rgb", "-q"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    from ceng2mi.imageio import read_ppm

    assert_agree(read_ppm(out), native_image(raytracer, scene, tmp_path), scene)


def test_thread_count_does_not_change_the_image(rendered):
    scene = DATA / "mirrors.txt"
    a = ours(scene, threads=1)
    import drjit as dr

    dr.set_thread_count(os.cpu_count() or 2)
    b = ours(scene, rendered)
    assert (a == b).all()


# Generated scenes (scenes/generated/ is git-ignored, so a clean clone has none): made here with
# ceng2mi.scene.procedural, at resolutions that keep the test time moderate.
GENERATED = {
    "bunny-5k-512": lambda p, proc: proc.write_bunny_scene(p),
    "blob-100k-400": lambda p, proc: proc.write_mesh_scene(p, 100_000, 400, 400, lights=2),
    "blob-1m-256": lambda p, proc: proc.write_mesh_scene(p, 1_000_000, 256, 256, lights=2),
}


@pytest.mark.parametrize("name", [  # (the 1M blob in `make test` only: 8.7 s)
    pytest.param(n, marks=[pytest.mark.slow] * (n == "blob-1m-256")) for n in sorted(GENERATED)])
def test_generated_scene_agrees(name, raytracer, tmp_path, rendered):
    procedural = pytest.importorskip("ceng2mi.scene.procedural")
    scene = tmp_path / f"{name}.txt"
    GENERATED[name](scene, procedural)
    assert_agree(ours(scene, rendered), native_image(raytracer, scene, tmp_path), scene)


def with_epsilon(scene_text, epsilon):
    lines = scene_text.splitlines()
    k = lines.index("#ShadowRayEpsilon")
    lines[k + 1] = epsilon
    return "\n".join(lines) + "\n"


def scaled(scene_text, factor):
    """Every position and the near plane/distance times ``factor``: the same image, a scene
    ``factor`` times bigger against the same shadow epsilon."""
    def change(tag, field, tokens):
        if (tag == "#Camera" and field in (0, 4)) or (tag == "#PointLight" and field == 1) \
                or tag == "#VertexList" or (tag == "#Sphere" and field == 3):
            return " ".join(repr(float(t) * factor) for t in tokens)
        if tag == "#PointLight" and field == 2:  # keep the irradiance: I / d^2
            return " ".join(repr(float(t) * factor * factor) for t in tokens)
    return map_values(scene_text, change)


@pytest.mark.parametrize("variant", ["eps1e-6", "eps1e-7", "scaled1e4"])
def test_precise_mode_where_float32_is_not_enough(variant, raytracer, tmp_path):
    """A shadow epsilon far below float32's resolution at the scene's size: the double-precision
    tracer has no acne, float32 alone has plenty; precise mode (auto here) agrees again."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render import render_file

    text = (DATA / "mirrors.txt").read_text()
    text = scaled(text, 1e4) if variant == "scaled1e4" else with_epsilon(text, variant[3:])
    scene = tmp_path / f"mirrors-{variant}.txt"
    scene.write_text(text)
    native = native_image(raytracer, scene, tmp_path)
    result = render_file(scene)
    assert result.precise
    assert_agree(to_8bit(result.image), native, scene)
    # (float32 alone: without the edge decisions too, which decide every shadow ray whose
    # epsilon is rounding, formulas.self_test_unsure)
    plain = to_8bit(render_file(scene, precise="off", watertight=False).image)
    assert bad_pixels(plain, native).mean() > 1e-3  # what precise mode fixes


ZERO_EPSILON = [REPO / "tests" / "corpus" / "valid" / "zero-epsilon-and-depth.txt",
                REPO / "scenes" / "probes" / "shading.txt", REPO / "scenes" / "meshes.txt"]


@pytest.mark.parametrize("scene", ZERO_EPSILON, ids=[p.stem for p in ZERO_EPSILON])
def test_zero_epsilon_shadows_are_natives(scene, raytracer, tmp_path, rendered):
    """At epsilon 0 a shadow ray starts on its own surface and native's test of that surface
    is rounding (acne on 5-60 % of the pixels, as a student's tracer shows it): every lit
    pixel's shadow rays are decided as native decides them (mirrors off: depth 0)."""
    depth0 = lambda tag, field, tokens: "0" if tag == "#MaxRecursionDepth" else None  # noqa: E731
    text = map_values(with_epsilon(scene.read_text(), "0"), depth0)
    at_zero = tmp_path / f"{scene.stem}-eps0.txt"
    at_zero.write_text(text)
    native = native_image(raytracer, at_zero, tmp_path)
    assert_agree(ours(at_zero, rendered), native, at_zero)
    # native's image has the acne that the test is about
    (tmp_path / "eps.txt").write_text(with_epsilon(text, "0.001"))
    assert bad_pixels(native, native_image(raytracer, tmp_path / "eps.txt", tmp_path)).mean() > 0.03


# (scene, resolution or None): the demo's mirror sphere sends rays through itself (a ray that
# hits its own surface reflects back into the sphere); mirrors.txt has two mirror planes at
# depth 1, no-lights.txt ambient and mirrors at depth 2
ZERO_EPSILON_MIRRORS = [(REPO / "scenes" / "demo.txt", "160 120"),
                        (REPO / "scenes" / "probes" / "mirrors.txt", None),
                        (REPO / "scenes" / "no-lights.txt", None)]


@pytest.mark.parametrize("scene, size", ZERO_EPSILON_MIRRORS,
                         ids=[p.stem for p, _ in ZERO_EPSILON_MIRRORS])
def test_zero_epsilon_mirrors_are_natives(scene, size, raytracer, tmp_path, rendered):
    """At epsilon 0 a reflected ray starts on its mirror too, and native's test of that
    surface is rounding: where it says hit (t ~ 1e-16), native shades the mirror again and
    reflects back through it. Every mirror pixel's chain is decided as native decides it,
    the surface each ray leaves among the candidates (deep_bounces.decide); without that,
    3,052-5,770 pixels of these were off (measured 2026-12-18)."""
    from ceng2mi.render.engine import load_scene, render_loaded
    from ceng2mi.imageio import to_8bit

    resize = lambda tag, field, tokens: size if tag == "#Camera" and field == 5 else None  # noqa: E731
    at_zero = tmp_path / f"{scene.stem}-eps0.txt"
    at_zero.write_text(map_values(with_epsilon(scene.read_text(), "0"), resize))
    native = native_image(raytracer, at_zero, tmp_path)
    assert_agree(ours(at_zero, rendered), native, at_zero)
    # what deciding the mirrors fixes: without it the chains are float32's (no self-hits)
    mi_scene = load_scene(at_zero)[0]
    mi_scene.integrator().edge_decisions = mi_scene.integrator().edge_decisions - {"mirror"}
    assert bad_pixels(to_8bit(render_loaded(mi_scene)[0]), native).sum() > 1000


@pytest.mark.parametrize("scene", FEATURE_SCENES + [REPO / "scenes" / "demo.txt"],
                         ids=[p.name for p in FEATURE_SCENES] + ["demo.txt"])
def test_precise_mode_forced_on_agrees_too(scene, raytracer, tmp_path):
    assert_agree(ours(scene, precise="on"), native_image(raytracer, scene, tmp_path), scene)


SMALL = [DATA / "backface.txt", DATA / "same_params.txt", DATA / "mirrors.txt",
         REPO / "tests" / "corpus" / "valid" / "canonical.txt"]


@pytest.mark.parametrize("scene", SMALL, ids=[p.name for p in SMALL])
@pytest.mark.parametrize("precise", ["off", "on"])
def test_agrees_with_float64_reference(scene, precise):
    """The independent float64 numpy tracer (tests/reference_tracer.py) as the oracle."""
    sys.path.insert(0, str(REPO / "tests"))
    try:
        from reference_tracer import render_reference
    finally:
        sys.path.pop(0)
    from ceng2mi.imageio import to_8bit

    assert_agree(ours(scene, precise=precise), to_8bit(render_reference(str(scene))), scene)
