"""Every file of the shared corpus (tests/corpus/) through the native tracer.

Broken files: exactly `PATH:LINE: message` (or `PATH: message`) on stderr with PATH as given on
the command line, exit status 2, no output written and an existing output.ppm left untouched.
Valid-but-unusual files: they render, with exactly the expected warnings, to the same image as
the file named in manifest.json.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from native_tools import read_ppm

REPO = Path(__file__).resolve().parents[2]
INVALID = REPO / "tests" / "corpus" / "invalid"
VALID = REPO / "tests" / "corpus" / "valid"
MANIFEST = json.loads((VALID / "manifest.json").read_text())
BROKEN = sorted(INVALID.glob("*.txt"))


def expected_error(path_as_given, err_file):
    where, message = err_file.read_text().rstrip("\n").split(": ", 1)
    return f"{path_as_given}: {message}\n" if where == "-" else f"{path_as_given}:{where}: {message}\n"


def test_corpus_is_complete():
    assert len(BROKEN) >= 80
    for scene in BROKEN:
        assert scene.with_suffix(".err").exists(), scene
    assert sorted(MANIFEST) == sorted(p.name for p in VALID.glob("*.txt"))


@pytest.mark.parametrize("scene", BROKEN, ids=lambda p: p.stem)
def test_broken_scene(native, scene, tmp_path):
    sentinel = b"P6\n1 1\n255\n\x01\x02\x03"
    (tmp_path / "output.ppm").write_bytes(sentinel)
    before = os.stat(tmp_path / "output.ppm")
    # The path exactly as given: relative to the working folder, then absolute.
    for given in (os.path.relpath(scene, tmp_path), str(scene)):
        result = native.run(given, cwd=tmp_path)
        assert result.returncode == 2, result.stderr
        assert result.stderr == expected_error(given, scene.with_suffix(".err"))
        assert result.stdout == ""
    assert sorted(os.listdir(tmp_path)) == ["output.ppm"]  # no temporary file left behind either
    after = os.stat(tmp_path / "output.ppm")
    assert (tmp_path / "output.ppm").read_bytes() == sentinel
    assert after.st_mtime_ns == before.st_mtime_ns


@pytest.mark.parametrize("name", sorted(MANIFEST), ids=lambda n: n[:-4])
def test_valid_scene(native, name, tmp_path):
    entry = MANIFEST[name]
    scene = VALID / name
    out = tmp_path / "out.ppm"
    result = native.run("-q", "-o", out, scene)
    assert result.returncode == 0, result.stderr
    assert result.stderr == "".join(f"{scene}: {w}\n" for w in entry["warnings"])
    image = read_ppm(out)
    if entry["same_as"]:
        other = native.render(VALID / entry["same_as"], tmp_path)
        assert np.array_equal(image, other), f"{name} must render like {entry['same_as']}"
    if name == "only-camera.txt":
        assert image.shape == (6, 8, 3) and not image.any()  # defaults: black background, nothing in view


def test_valid_scenes_are_not_all_alike(release, tmp_path):
    # The equivalence checks above mean something only if the canonical image has content.
    image = release.render(VALID / "canonical.txt", tmp_path)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50
