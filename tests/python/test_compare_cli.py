"""`ceng2mi compare` end to end: the real command, the real ./Raytracer, the fake tracers."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from compare_scenes import BRIGHT_SPHERE, LIT_SPHERE, MIRROR_SPHERE, write_scene

FAKES = Path(__file__).resolve().parent.parent / "fake_tracers"


def compare(cmd, *args, cwd=None):
    proc = subprocess.run([*cmd, "compare", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=600)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture
def sphere(tmp_path):
    return write_scene(tmp_path, "sphere", LIT_SPHERE)


@pytest.fixture
def native_ppm(tmp_path, raytracer, sphere):
    """The sphere as ./Raytracer renders it, run here by hand (not by compare's runner)."""
    work = tmp_path / "by_hand"
    work.mkdir()
    (work / "input.txt").write_bytes(sphere.read_bytes())
    subprocess.run([str(raytracer), "input.txt"], cwd=work, check=True, capture_output=True)
    return (work / "output.ppm").read_bytes()


def _p6_pixels(data):
    """The pixels of a comment-free P6 as ./Raytracer writes it: 'P6\\nW H\\n255\\n' + bytes."""
    magic, size, maxval, rest = data.split(b"\n", 3)
    w, h = map(int, size.split())
    assert magic == b"P6" and maxval == b"255"
    return w, h, np.frombuffer(rest, np.uint8, w * h * 3).reshape(h, w, 3)


def test_raytracer_agrees_on_two_scenes_with_summary(ceng2mi_cmd, raytracer, tmp_path, sphere):
    mirror = write_scene(tmp_path, "mirror", MIRROR_SPHERE)
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, sphere, mirror, "--report", report)
    assert rc == 0, out + err
    # Progress: one line per scene as it starts.
    assert "[1/2]" in err and "[2/2]" in err
    assert "summary" in out and "2 of 2 scenes pass" in out
    assert out.count("PASS") >= 4  # a verdict per scene, and a row each in the summary
    for stem in ("sphere", "mirror"):
        data = json.loads((report / f"{stem}.json").read_text())
        assert data["verdict"] == "PASS" and data["native"]["output_file"] == "output.ppm"
        assert data["native"]["returncode"] == 0 and data["native"]["wall_s"] > 0
        d = data["diff"]
        assert d["pixels"] == 64 * 48 == d["identical"] + d["off_by_1"] + d["off_by_more"]
        assert d["off_by_more_pct"] <= 0.05
        for kind in ("side_by_side", "heatmap", "mask", "ceng2mi_ppm", "native_ppm"):
            assert (report / data["files"][kind]).stat().st_size > 0
    rows = json.loads((report / "summary.json").read_text())
    assert [r["verdict"] for r in rows] == ["PASS", "PASS"]


@pytest.mark.parametrize("fake, message, tail", [
    ("segfault.sh", "crashed: killed by signal SIGSEGV", "rendering row 17 of 100"),
    ("abort.sh", "crashed: killed by signal SIGABRT", "Assertion"),
    ("writes_nothing.sh", "no image written", "done (but nothing written)"),
    ("exit_status.sh", "failed: exit status 3", "something went wrong"),
    ("garbage.sh", "output.ppm is not a readable PPM", None),
])
def test_failing_tracer_exits_1_with_its_stderr(ceng2mi_cmd, raytracer, tmp_path, sphere,
                                                fake, message, tail):
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, sphere, "--native", FAKES / fake, "--report", report)
    assert rc == 1, out + err
    assert "FAIL: native tracer " + message in out
    if tail:
        assert "last lines of its stderr:" in out and tail in out
    data = json.loads((report / "sphere.json").read_text())
    assert data["verdict"] == "FAIL" and data["diff"] is None
    assert data["native"]["failure"].startswith(message)


def test_hang_times_out(ceng2mi_cmd, tmp_path, sphere):
    rc, out, err = compare(ceng2mi_cmd, sphere, "--native", FAKES / "hang.sh", "--timeout", "1")
    assert rc == 1 and "FAIL: native tracer timed out after 1 s (killed)" in out, out + err
    assert "rendering..." in out  # its stderr tail


def test_image_under_another_name_is_compared(ceng2mi_cmd, raytracer, sphere):
    rc, out, err = compare(ceng2mi_cmd, sphere, "--native", FAKES / "other_name.sh")
    assert rc == 0, out + err
    assert "the native tracer wrote output0.ppm, not output.ppm" in out and "PASS" in out


def test_several_scenes_one_failing_tracer(ceng2mi_cmd, tmp_path, sphere):
    other = write_scene(tmp_path, "other", LIT_SPHERE)
    rc, out, _ = compare(ceng2mi_cmd, sphere, other, "--native", FAKES / "writes_nothing.sh")
    assert rc == 1 and "0 of 2 scenes pass" in out
    assert out.count("FAIL (native tracer no image written") == 2


def _as_p3_with_comments(w, h, pixels):
    rows = [" ".join(map(str, row.reshape(-1))) for row in pixels]
    return ("P3\n# written by a student tracer\n%d %d # width height\n# max:\n255\n" % (w, h)
            + "\n".join(rows) + "\n").encode()


def _as_p6_with_comments(w, h, pixels):
    return b"P6 # binary\n# a comment line\n%d %d\n# another\n255\n" % (w, h) + pixels.tobytes()


@pytest.mark.parametrize("writer", [_as_p3_with_comments, _as_p6_with_comments])
def test_given_image_p3_and_p6_with_comments(ceng2mi_cmd, tmp_path, sphere, native_ppm, writer):
    w, h, pixels = _p6_pixels(native_ppm)
    given = tmp_path / "given.ppm"
    given.write_bytes(writer(w, h, pixels))
    plain = tmp_path / "plain.ppm"
    plain.write_bytes(native_ppm)
    results = []
    for image in (given, plain):
        report = tmp_path / f"report-{image.stem}"
        rc, out, err = compare(ceng2mi_cmd, sphere, "--image", image, "--report", report)
        assert rc == 0, out + err
        data = json.loads((report / "sphere.json").read_text())
        assert data["native"]["image"] == str(image)
        results.append(data["diff"])
    assert results[0] == results[1]  # the same pixels whichever way they were written


def test_given_image_of_another_size_fails_cleanly(ceng2mi_cmd, tmp_path, sphere):
    small = tmp_path / "small.ppm"
    small.write_bytes(b"P6\n3 2\n255\n" + bytes(18))
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, sphere, "--image", small, "--report", report)
    assert rc == 1, out + err
    assert "FAIL: image sizes differ: ceng2mi 64 x 48, native 3 x 2" in out
    assert "Traceback" not in err
    data = json.loads((report / "sphere.json").read_text())
    assert data["verdict"] == "FAIL" and data["native"]["size"] == [3, 2]
    assert (report / "sphere-side-by-side.png").exists()


def test_invalid_scene_exits_2_with_file_and_line(ceng2mi_cmd, tmp_path, sphere):
    bad = tmp_path / "bad.txt"
    bad.write_text(LIT_SPHERE.replace("#AmbientLight", "#AmbientLigth"))
    line = LIT_SPHERE.splitlines().index("#AmbientLight") + 1
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, sphere, bad, "--report", report)
    assert rc == 2
    assert err.strip().splitlines()[-1] == f"{bad}:{line}: unknown tag '#AmbientLigth'"
    assert "[1/2]" not in err and not report.exists()  # refused before anything ran


@pytest.mark.parametrize("args, message", [
    (["--image", "IMG"], "--image compares with one scene, 2 given"),
    (["--native", "/nonexistent/Raytracer"], "--native /nonexistent/Raytracer: no such file"),
    (["--tolerance", "-1"], "--tolerance is a percentage (0..100), found -1"),
    (["--timeout", "0"], "--timeout must be positive, found 0"),
])
def test_usage_errors_exit_2(ceng2mi_cmd, tmp_path, sphere, args, message):
    image = tmp_path / "img.ppm"
    image.write_bytes(b"P6\n1 1\n255\n\0\0\0")
    args = [str(image) if a == "IMG" else a for a in args]
    rc, out, err = compare(ceng2mi_cmd, sphere, sphere, *args)
    assert rc == 2 and err.strip() == f"ceng2mi: {message}", err


def test_missing_default_tracer_says_to_run_make(tmp_path, repo_root, sphere):
    # A copy of the package outside any checkout: no ./Raytracer beside it or in the cwd.
    shutil.copytree(repo_root / "src" / "ceng2mi", tmp_path / "src" / "ceng2mi")
    proc = subprocess.run([sys.executable, "-m", "ceng2mi", "compare", str(sphere)],
                          cwd=tmp_path, capture_output=True, text=True,
                          env={"PYTHONPATH": str(tmp_path / "src"), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"ceng2mi: no native tracer: {tmp_path}/Raytracer does not "
                                   f"exist; run `make` in {tmp_path} to build it, or name one "
                                   f"with --native PATH")


def test_scenes_of_the_same_name_get_their_own_report_files(ceng2mi_cmd, raytracer, tmp_path):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        write_scene(tmp_path / sub, "input", LIT_SPHERE)
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, tmp_path / "a" / "input.txt",
                           tmp_path / "b" / "input.txt", "--report", report)
    assert rc == 0, out + err
    scenes = [json.loads((report / f"input-{i}.json").read_text())["scene"] for i in (1, 2)]
    assert scenes == [str(tmp_path / "a" / "input.txt"), str(tmp_path / "b" / "input.txt")]


def test_given_image_that_is_not_a_ppm_exits_2(ceng2mi_cmd, tmp_path, sphere):
    image = tmp_path / "notes.ppm"
    image.write_text("P5\n1 1\n255\n")  # a greyscale PGM, not a colour PPM
    rc, out, err = compare(ceng2mi_cmd, sphere, "--image", image)
    assert rc == 2
    assert err.strip().splitlines()[-1] == (f"ceng2mi: {image}: not a readable PPM: not a "
                                            f"P3/P6 PPM (magic b'P5')")


def test_a_report_folder_that_cannot_be_made_is_one_line_exit_2(ceng2mi_cmd, tmp_path, sphere):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    report = blocker / "report"
    rc, out, err = compare(ceng2mi_cmd, sphere, "--report", report)
    assert rc == 2
    assert err.strip() == f"ceng2mi: --report {report}: cannot create the folder: Not a directory"



def _clamped_channels(raytracer, scene, tmp_path):
    """How many channels ./Raytracer's own image of the scene has at 255 (run by hand)."""
    out = tmp_path / "by_hand.ppm"
    subprocess.run([str(raytracer), "-q", "-o", str(out), str(scene)], check=True)
    return int((_p6_pixels(out.read_bytes())[2] == 255).sum())


def test_values_above_maxval_fail_as_the_missing_clamp_and_the_rest_is_compared(
        ceng2mi_cmd, raytracer, tmp_path):
    scene = write_scene(tmp_path, "bright", BRIGHT_SPHERE)
    over = _clamped_channels(raytracer, scene, tmp_path)  # the fake writes each as 529
    assert over > 1000
    report = tmp_path / "report"
    rc, out, err = compare(ceng2mi_cmd, scene, "--native", FAKES / "unclamped_p3.sh",
                           "--report", report)
    assert rc == 1, out + err
    finding = (f"your P3 file has {over} channel values above the maxval 255 (the largest is "
               f"529): the values are written without clamping")
    assert f"  output: {finding}" in out
    assert (f"FAIL: values written without clamping ({over} above maxval 255, the largest "
            f"529)") in out
    # Clamped, the image is ./Raytracer's: nothing else differs, and the diagnosis says so.
    assert "diagnosis: 0 of 3072 pixels differ: explained" in out
    assert f"    output: {finding}" in out
    data = json.loads((report / "bright.json").read_text())
    assert data["verdict"] == "FAIL" and data["diff"]["off_by_more"] == 0
    values = data["native"]["output_file_values"]
    assert (values["format"], values["maxval"], values["largest"]) == ("P3", 255, 529)
    assert (values["over_maxval"], values["below_zero"]) == (over, 0)
    assert values["finding"].startswith(finding)
    picture = matplotlib.image.imread(report / data["files"]["unclamped"])
    assert picture.shape[1] >= 2 * 64  # the image and the mask of the 481 unclamped pixels


def test_a_given_p3_above_maxval_fails_as_the_missing_clamp(ceng2mi_cmd, tmp_path, native_ppm,
                                                           sphere):
    w, h, pixels = _p6_pixels(native_ppm)
    bumped = pixels.astype(int)
    bumped[0, 0] = [300, 529, 256]  # a background pixel: clamped it no longer matches
    image = tmp_path / "given.ppm"
    image.write_bytes(_as_p3_with_comments(w, h, bumped))
    rc, out, err = compare(ceng2mi_cmd, sphere, "--image", image, "--no-diagnose")
    assert rc == 1, out + err
    assert "your P3 file has 3 channel values above the maxval 255 (the largest is 529)" in out
    assert "FAIL: values written without clamping (3 above maxval 255, the largest 529)" in out
    assert re.search(r"off by more than 1 +1 ", out)  # the one bumped pixel, clamped
