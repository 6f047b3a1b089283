"""VariantRenderer, and the point of two implementations of every mistake: the integrator's
switch and the native tracer's -DMISTAKE_ variant render the same image of every probe."""

import numpy as np
import pytest

from ceng2mi.diagnose.catalogue import ids, variant_name
from ceng2mi.diagnose.probes import probe_scenes
from ceng2mi.diagnose.variants import VariantRenderer
from ceng2mi.imageio import to_8bit
from ceng2mi.render import render_file
from render_helpers import MAX_BAD_FRACTION, REPO, assert_agree, bad_pixels, native_image

PROBES = probe_scenes()


@pytest.fixture(scope="module")
def probe_renderers():
    return [VariantRenderer(p, native_root=REPO) for p in PROBES]


def test_the_probes_exist():
    assert [p.stem for p in PROBES] == ["backfaces", "camera", "cracks", "far", "mirrors", "offsets", "shading"]


def test_correct_image_is_the_render(probe_renderers):
    r = probe_renderers[0]
    image = r.render()
    assert image.dtype == np.uint8 and image is r.render(frozenset())  # cached
    assert np.array_equal(image, to_8bit(render_file(r.scene_path).image))
    # a variant leaves the scene's integrator as it was
    r.render(frozenset({"ambient-missing"}))
    assert r.integrator.mistakes == frozenset()
    assert np.array_equal(to_8bit(render_file(r.scene_path).image), image)


@pytest.mark.parametrize("probe", PROBES, ids=lambda p: p.stem)
def test_probe_agrees_with_the_native_tracer(raytracer, probe, tmp_path):
    assert_agree(VariantRenderer(probe).render(), native_image(raytracer, probe, tmp_path), probe)


def test_a_set_with_a_native_only_id_renders_natively(probe_renderers):
    r = probe_renderers[-1]  # shading: the floor comes first in the file
    both = frozenset({"ambient-missing", "nearest-not-taken"})
    image = r.render(both)
    assert (REPO / "build" / "mistakes" / variant_name(both)).exists()
    for single in both:
        assert not np.array_equal(image, r.render(frozenset({single})))


def test_unknown_id_is_refused(probe_renderers):
    with pytest.raises(ValueError, match="no-such"):
        probe_renderers[0].render(frozenset({"no-such"}))


@pytest.mark.parametrize("mistake", ids("integrator"))
def test_switch_agrees_with_native_variant(probe_renderers, mistake):
    # RULES-level agreement over the suite: more than 1 level off in at most 0.01 % of pixels.
    bad, total, per_probe = 0, 0, []
    for r in probe_renderers:
        ours = r.render(frozenset({mistake}))
        native = r.render_native(frozenset({mistake}))
        off = int(bad_pixels(ours, native).sum())
        bad += off
        total += ours.shape[0] * ours.shape[1]
        per_probe.append(f"{r.scene_path.stem} {off}")
    assert bad <= MAX_BAD_FRACTION * total, f"{mistake}: pixels off: {', '.join(per_probe)}"
