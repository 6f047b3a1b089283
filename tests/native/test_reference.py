"""The native tracer against the independent float64 reference (tests/reference_tracer.py),
pixel for pixel, on every bundled scene, every torture scene (scenes/torture/) and every valid
corpus file."""

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from reference_tracer import render_reference, to_8bit

REPO = Path(__file__).resolve().parents[2]
SCENES = sorted((REPO / "scenes").glob("*.txt"))
TORTURE = sorted((REPO / "scenes" / "torture").glob("*.txt"))
VALID = REPO / "tests" / "corpus" / "valid"
CORPUS_VALID = sorted(VALID / name for name in json.loads((VALID / "manifest.json").read_text()))
# The sanitizer build renders the small scenes only (the demo is big for -O1 + ASan).
SANITIZER_SCENES = [s for s in SCENES if s.name != "demo.txt"]
# The reference's slowest torture scenes (4-6 s each) run in `make test` only; native's agreement
# with ceng2mi on them stays in `make check` (test_watertight_agreement).
SLOW_TORTURE = {"mirror-corridor", "twice-mirrored-shadow-occluder"}


@functools.lru_cache(maxsize=None)
def reference(path, reflection_miss="background"):
    return to_8bit(render_reference(path, reflection_miss))


def assert_same(native_image, reference_image, what):
    assert native_image.shape == reference_image.shape, what
    differ = np.any(native_image != reference_image, axis=2)
    if differ.any():
        j, i = np.argwhere(differ)[0]
        pytest.fail(f"{what}: {int(differ.sum())} pixel(s) differ from the reference, first at column {i}, "
                    f"row {j}: native {tuple(native_image[j, i])}, reference {tuple(reference_image[j, i])}")


def test_there_are_scenes():
    assert len(SCENES) >= 15 and (REPO / "scenes" / "demo.txt") in SCENES
    assert len(TORTURE) >= 7


# (the demo's reference, 7 s, in `make test` only; its agreement with ceng2mi stays in check)
@pytest.mark.parametrize("scene", [pytest.param(s, marks=[pytest.mark.slow] * (s.stem == "demo"))
                                   for s in SCENES], ids=lambda p: p.stem)
def test_scene_matches_reference(release, scene, tmp_path):
    assert_same(release.render(scene, tmp_path), reference(scene), scene.name)


@pytest.mark.parametrize("scene", [
    pytest.param(s, marks=[pytest.mark.slow] * (s.stem in SLOW_TORTURE)) for s in TORTURE],
    ids=lambda p: p.stem)
def test_torture_scene_matches_reference(release, scene, tmp_path):
    assert_same(release.render(scene, tmp_path), reference(scene), scene.name)


@pytest.mark.parametrize("scene", SANITIZER_SCENES, ids=lambda p: p.stem)
def test_scene_matches_reference_sanitized(asan, scene, tmp_path):
    assert_same(asan.render(scene, tmp_path), reference(scene), scene.name)


@pytest.mark.parametrize("scene", CORPUS_VALID, ids=lambda p: p.stem)
def test_corpus_valid_matches_reference(native, scene, tmp_path):
    assert_same(native.render(scene, tmp_path), reference(scene), scene.name)


@pytest.mark.parametrize("name", ["mirror-depth1", "mirror-many", "no-lights"])
def test_black_reflection_miss_matches_reference(release, name, tmp_path):
    scene = REPO / "scenes" / f"{name}.txt"
    black = release.render(scene, tmp_path, "--reflection-miss", "black")
    assert_same(black, reference(scene, "black"), f"{name} (black)")
    assert not np.array_equal(black, reference(scene)), "the option must change these scenes"
