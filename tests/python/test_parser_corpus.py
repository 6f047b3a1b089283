"""The Python parser against the native one over the whole shared corpus (tests/corpus/).

valid/*.txt: both accept, with the same warnings. invalid/NAME.txt: NAME.err holds
``LINE: message`` (or ``-: message`` where no line applies); the Python parser raises exactly
that, and the real ./Raytracer prints exactly ``FILE:LINE: message`` and exits 2.
"""

import subprocess
from pathlib import Path

import pytest

from ceng2mi.scene.errors import SceneError
from ceng2mi.scene.parser import parse_file

CORPUS = Path(__file__).resolve().parents[1] / "corpus"
VALID = sorted((CORPUS / "valid").glob("*.txt"))
INVALID = sorted((CORPUS / "invalid").glob("*.txt"))


def expected_error(scene):
    text = scene.with_suffix(".err").read_text().strip()
    line, message = text.split(": ", 1)
    return (None if line == "-" else int(line)), message


def run_native(raytracer, scene, tmp_path):
    out = tmp_path / "out.ppm"
    proc = subprocess.run([str(raytracer), "-o", str(out), str(scene)], capture_output=True,
                          text=True, errors="replace")
    return proc, out


def test_corpus_is_there():
    assert len(VALID) >= 5 and len(INVALID) >= 20
    missing = [p.name for p in INVALID if not p.with_suffix(".err").exists()]
    assert not missing, f"invalid scenes without .err: {missing}"


@pytest.mark.parametrize("scene", VALID, ids=[p.name for p in VALID])
def test_valid_scene(scene, raytracer, tmp_path):
    model = parse_file(str(scene))
    assert model.camera.width > 0 and model.camera.height > 0
    proc, out = run_native(raytracer, scene, tmp_path)
    assert proc.returncode == 0, proc.stderr
    native_warnings = [l for l in proc.stderr.splitlines() if ": warning: " in l]
    assert [f"{scene}: {w}" for w in model.warnings] == native_warnings
    # and both engines draw the same picture from it, unless the scene is outside the range
    # float32 renders exactly (a zero shadow epsilon: acne that depends on double rounding),
    # which `ceng2mi render` then says
    from ceng2mi.render.exactness import check_float32_range
    from ceng2mi.imageio import read_ppm, to_8bit
    from ceng2mi.render import render_file
    from render_helpers import assert_agree

    if check_float32_range(model):
        assert model.shadow_epsilon == 0
        return
    assert_agree(to_8bit(render_file(str(scene), model=model).image), read_ppm(out), scene)


@pytest.mark.parametrize("scene", INVALID, ids=[p.name for p in INVALID])
def test_invalid_scene(scene, raytracer, tmp_path):
    line, message = expected_error(scene)
    with pytest.raises(SceneError) as err:
        parse_file(str(scene))
    assert (err.value.line, err.value.message) == (line, message)
    where = f"{scene}:{line}" if line is not None else f"{scene}"
    assert str(err.value) == f"{where}: {message}"
    proc, out = run_native(raytracer, scene, tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == f"{where}: {message}"
    assert not out.exists()
