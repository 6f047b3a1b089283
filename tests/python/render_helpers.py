"""Helpers shared by the tests in tests/python: run the native tracer, compare images, scenes."""

import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
# A camera and one material: the start of the parser tests' generated scenes.
PARSER_TEST_HEAD = """#Camera
0 0 5
0 0 -1
0 1 0
-1 1 -1 1
1
8 8
#Material
1
0.1 0.1 0.1
0.5 0.5 0.5
0.2 0.2 0.2
10
0 0 0
"""
# RULES-level agreement: more than 1 level off in at most 1 pixel per million (issue 10's
# target; measured 2026-12-15: every bundled, probe, torture and generated scene 0).
MAX_BAD_FRACTION = 1e-6


def ours(scene, rendered=None, **kw):
    """ceng2mi's 8-bit image of ``scene``: conftest's shared render (``rendered``) where given
    and no option is, so that a scene the agreement, watertight and export tests all render
    is rendered once a run."""
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render import render_file

    return to_8bit(rendered(scene)[0] if rendered and not kw else render_file(scene, **kw).image)


def native_image(raytracer, scene, out_dir, *extra):
    """Render ``scene`` with ./Raytracer; the (H, W, 3) uint8 image."""
    from ceng2mi.imageio import read_ppm

    out = Path(out_dir) / (Path(scene).stem + ".native.ppm")
    proc = subprocess.run([str(raytracer), "-q", *extra, "-o", str(out), str(scene)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return read_ppm(out)


def bad_pixels(a, b):
    """Mask of pixels where some channel differs by more than 1 level."""
    return (np.abs(a.astype(np.int16) - b.astype(np.int16)) > 1).any(axis=2)


def assert_agree(ours, native, scene, reflection_miss="background"):
    """ours (uint8) vs native within the tolerance; if not, the float64 reference says who is
    wrong, and the failure message says so."""
    assert ours.shape == native.shape
    bad = bad_pixels(ours, native)
    allowed = int(MAX_BAD_FRACTION * bad.size)
    if bad.sum() <= allowed:
        return int(bad.sum())
    verdict = ""
    ref_path = REPO / "tests" / "reference_tracer.py"
    if ref_path.exists():
        sys.path.insert(0, str(ref_path.parent))
        try:
            from reference_tracer import render_reference
            from ceng2mi.imageio import to_8bit

            ref = to_8bit(render_reference(str(scene), reflection_miss))
            ys, xs = np.nonzero(bad)
            ours_right = int((~bad_pixels(ours, ref)[ys, xs]).sum())
            native_right = int((~bad_pixels(native, ref)[ys, xs]).sum())
            verdict = (f"; of those, the float64 reference agrees with ceng2mi on {ours_right} "
                       f"and with the native tracer on {native_right}")
        finally:
            sys.path.pop(0)
    raise AssertionError(f"{scene}: {int(bad.sum())} pixels more than 1 level off "
                         f"(allowed {allowed} of {bad.size}){verdict}")
