"""The input-side rewrites: each a valid spelling of the same scene (RULES.md, "Input that is
not a valid scene"), checked by our parser and by the reference tracer's image."""

import numpy as np
import pytest

from ceng2mi.compare.native_runner import run_native
from ceng2mi.diagnose.inputs import (canonical_text, check_inputs, read_blocks, rewrites,
                                     scene_meaning)
from ceng2mi.scene.parser import parse_file, parse_text
from render_helpers import REPO

SCENES = ["scenes/demo.txt", "scenes/probes/shading.txt", "scenes/probes/mirrors.txt",
          "scenes/no-lights.txt"]


@pytest.mark.parametrize("scene", SCENES)
def test_rewrites_have_their_property_and_mean_the_same_scene(scene):
    path = REPO / scene
    found = {what: (mistake, text) for mistake, what, text in rewrites(path)}
    by_mistake = {mistake for mistake, _ in found.values()}
    assert by_mistake >= {"crlf-unsupported", "needs-final-newline", "needs-blank-lines",
                          "tags-in-order", "tabs-unsupported", "ids-from-one"}
    text = {mistake: t for mistake, t in found.values()}
    assert "\r\n" in text["crlf-unsupported"] and "\n" not in text["crlf-unsupported"].replace("\r\n", "")
    assert not text["needs-final-newline"].endswith("\n")
    assert "\t" in text["tabs-unsupported"]
    assert "\n\n" not in found["no blank lines between the tags"][1]
    assert "\n\n\n" in found["two blank lines between the tags"][1]
    tags = [b.tag for b in read_blocks(path)]
    reordered = [line for line in text["tags-in-order"].splitlines() if line.startswith("#")]
    assert sorted(reordered) == sorted(tags) and reordered != tags
    model = parse_text(text["ids-from-one"], path=str(path))
    assert 1 not in model.materials and min(model.materials) > 1
    original = scene_meaning(parse_file(path))
    for mistake, t in found.values():
        assert scene_meaning(parse_text(t, path=str(path))) == original, mistake


def test_a_defaulted_singleton_is_left_out_only_when_it_has_its_default():
    # The shading probe gives #MaxRecursionDepth 0, the default; the mirrors probe gives 1.
    shading = {m: t for m, _, t in rewrites(REPO / "scenes/probes/shading.txt")}
    assert "#MaxRecursionDepth" not in shading["singleton-required"]
    mirrors = {what for _, what, _ in rewrites(REPO / "scenes/probes/mirrors.txt")}
    assert not any("#MaxRecursionDepth" in what for what in mirrors)


@pytest.mark.parametrize("scene", SCENES[:2])
def test_reference_tracer_renders_every_rewrite_as_the_original(scene, raytracer, tmp_path):
    path = REPO / scene
    original = run_native(raytracer, path).image

    def tracer(p):
        return run_native(raytracer, p)

    assert check_inputs(path, tracer, original) == []
    canonical = tmp_path / "canonical.txt"
    canonical.write_text(canonical_text(path))
    assert np.array_equal(run_native(raytracer, canonical).image, original)
