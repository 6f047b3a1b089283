"""The deliberately broken tracers (`make broken-variants`, used by the compare tests): each
one breaks exactly its rule, so it differs from the real tracer on the scene made to show that
rule and agrees with it where the rule plays no part."""

import numpy as np
import pytest

from native_tools import REPO, Native, build

# variant -> (a scene it must get wrong, a scene it must still get right)
VARIANTS = {
    "rounding": ("one-sphere", None),
    "normal-offset": ("large-epsilon", "no-lights"),
    "gated-specular": ("light-behind-surface", "one-sphere"),
    "black-miss": ("mirror-depth1", "mirror-depth0"),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_broken_variant(release, variant, tmp_path):
    broken = Native(variant, build(f"build/Raytracer-{variant}"), sanitized=False)
    wrong, right = VARIANTS[variant]
    scene = REPO / "scenes" / f"{wrong}.txt"
    assert not np.array_equal(broken.render(scene, tmp_path), release.render(scene, tmp_path))
    if right:
        scene = REPO / "scenes" / f"{right}.txt"
        assert np.array_equal(broken.render(scene, tmp_path), release.render(scene, tmp_path))
