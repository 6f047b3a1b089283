"""compare against genuinely different tracers: builds of our native tracer that each break
one rule of RULES.md (mistake variants, `make build/mistakes/Raytracer-<id>`). Each must be reported as failing, with numbers
in the JSON that match an independent count from the two images."""

import json
import math
import subprocess

import numpy as np
import pytest

from compare_scenes import VARIANT_SCENES, write_scene

VARIANTS = list(VARIANT_SCENES)


@pytest.fixture(scope="session")
def broken_variants(repo_root):
    targets = [f"build/mistakes/Raytracer-{name}" for name in VARIANTS]
    subprocess.run(["make", "-C", str(repo_root), *targets], check=True, capture_output=True)
    return {name: repo_root / target for name, target in zip(VARIANTS, targets)}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("variant-scenes")
    return {name: write_scene(folder, name, text) for name, text in VARIANT_SCENES.items()}


def compare(cmd, *args):
    proc = subprocess.run([*cmd, "compare", *map(str, args)], capture_output=True, text=True,
                          timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


def run_by_hand(exe, scene, folder):
    """The tracer run here as the assignment does, without compare's runner."""
    folder.mkdir()
    (folder / "input.txt").write_bytes(scene.read_bytes())
    subprocess.run([str(exe), "input.txt"], cwd=folder, check=True, capture_output=True)
    data = (folder / "output.ppm").read_bytes()
    magic, size, maxval, rest = data.split(b"\n", 3)
    w, h = map(int, size.split())
    assert magic == b"P6" and maxval == b"255"
    return np.frombuffer(rest, np.uint8, w * h * 3).reshape(h, w, 3)


def ceng2mi_image(scene):
    from ceng2mi.imageio import to_8bit
    from ceng2mi.render import render_file

    return to_8bit(render_file(scene).image)


def test_our_raytracer_passes_every_variant_scene(ceng2mi_cmd, raytracer, scenes):
    rc, out, err = compare(ceng2mi_cmd, *scenes.values())
    assert rc == 0, out + err
    assert f"{len(scenes)} of {len(scenes)} scenes pass" in out


@pytest.mark.parametrize("variant", VARIANTS)
def test_broken_variant_fails(ceng2mi_cmd, broken_variants, scenes, tmp_path, variant):
    scene, exe = scenes[variant], broken_variants[variant]
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, scene, "--native", exe, "--report", report)
    print(out)
    assert rc == 1, out + err
    data = json.loads((report / f"{variant}.json").read_text())
    assert data["verdict"] == "FAIL" and "FAIL" in out
    d = data["diff"]

    # The JSON numbers are those of the two images, counted here independently.
    ours = ceng2mi_image(scene).astype(np.int64)
    theirs = run_by_hand(exe, scene, tmp_path / "by_hand").astype(np.int64)
    signed = theirs - ours
    per_pixel = np.abs(signed).max(axis=2)
    assert d["identical"] == np.sum(per_pixel == 0)
    assert d["off_by_1"] == np.sum(per_pixel == 1)
    assert d["off_by_more"] == np.sum(per_pixel > 1)
    assert d["max_diff"] == per_pixel.max()
    assert d["mae"] == pytest.approx(np.abs(signed).mean())
    assert d["psnr_db"] == pytest.approx(10 * math.log10(255 ** 2 / np.mean(signed ** 2)))
    mask = (per_pixel > 1)
    assert np.array_equal(_read_png(report / data["files"]["mask"])[:, :, 0] > 0.5, mask)

    # And they show the rule the variant breaks.
    if variant == "round-not-truncate":
        # Rounding is never more than one step from truncating, and only ever up.
        assert d["max_diff"] == 1 and d["off_by_more"] == 0 and signed.min() >= 0
        assert d["off_by_1_pct"] > 5
        assert "off by 1" in data["reason"]
    elif variant == "shadow-offset-normal":
        # The shadow strip is lit: brighter there, nowhere darker.
        assert d["off_by_more_pct"] > 0.5 and signed.min() >= -1
    elif variant == "specular-gated":
        # The floor loses its specular: darker almost everywhere on it.
        assert d["off_by_more_pct"] > 20 and signed.max() <= 1
    elif variant == "reflection-miss-black":
        # Every mirror pixel loses exactly 0.5 * (200 100 50) (+-1 where ceng2mi's float32
        # lands on the other side of an integer).
        assert 99 <= d["max_diff"] <= 101 and d["off_by_more_pct"] > 10
        red = -signed[mask][:, 0]
        assert np.mean(red == 100) > 0.9 and red.min() >= 99


def test_black_miss_passes_with_the_black_option(ceng2mi_cmd, broken_variants, scenes):
    rc, out, err = compare(ceng2mi_cmd, scenes["reflection-miss-black"], "--native",
                           broken_variants["reflection-miss-black"], "--reflection-miss", "black")
    assert rc == 0, out + err


def _read_png(path):
    import matplotlib.image

    return matplotlib.image.imread(path)


def test_rounding_passes_when_off_by_1_is_tolerated(ceng2mi_cmd, broken_variants, scenes):
    # Rounding only ever moves a channel by one step: the off-by-more-than-1 rule alone
    # cannot see it, which is why the off-by-1 tolerance exists.
    rc, out, err = compare(ceng2mi_cmd, scenes["round-not-truncate"], "--native",
                           broken_variants["round-not-truncate"], "--tolerance-off-by-1", "100")
    assert rc == 0, out + err
