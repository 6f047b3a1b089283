"""The command line of ./Raytracer: the assignment's form, the options, usage errors."""

import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest

from native_tools import read_ppm

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "scenes" / "one-sphere.txt"
MIRRORS = REPO / "scenes" / "mirror-depth1.txt"


def test_assignment_form_writes_output_ppm_in_cwd(native, tmp_path):
    result = native.run(SCENE, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(os.listdir(tmp_path)) == ["output.ppm"]  # and no temporary file left
    image = read_ppm(tmp_path / "output.ppm")
    assert image.shape == (240, 320, 3)
    mode = stat.S_IMODE(os.stat(tmp_path / "output.ppm").st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask


def test_summary_line(native, tmp_path):
    result = native.run("-o", tmp_path / "x.ppm", "-j", "2", SCENE)
    assert result.returncode == 0
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert re.fullmatch(r"Raytracer: 320x240, 2 triangles, 1 spheres, 1 lights, 2 threads, \d+ rays "
                        r"\([\d.]+ Mrays/s\), parse [\d.]+ s, bvh [\d.]+ s, render [\d.]+ s, total [\d.]+ s, "
                        r"peak [\d.]+ MiB -> .*x\.ppm", lines[0]), lines[0]


def test_quiet(native, tmp_path):
    result = native.run("-q", "-o", tmp_path / "x.ppm", SCENE)
    assert result.returncode == 0 and result.stderr == "" and result.stdout == ""


def test_output_option_and_existing_file_replaced(native, tmp_path):
    out = tmp_path / "sub" / "image.ppm"
    out.parent.mkdir()
    out.write_bytes(b"old")
    assert native.run("-q", "-o", out, SCENE).returncode == 0
    assert read_ppm(out).shape == (240, 320, 3)
    assert sorted(os.listdir(out.parent)) == ["image.ppm"]


@pytest.mark.parametrize("threads", ["1", "3", "7"])
def test_thread_count_does_not_change_the_image(release, tmp_path, threads):
    default = release.render(MIRRORS, tmp_path)
    out = tmp_path / f"j{threads}.ppm"
    assert release.run("-q", "-j", threads, "-o", out, MIRRORS).returncode == 0
    assert np.array_equal(read_ppm(out), default)
    assert release.run("-q", f"--threads={threads}", "-o", out, MIRRORS).returncode == 0
    assert np.array_equal(read_ppm(out), default)


def test_reflection_miss_forms(release, tmp_path):
    background = release.render(MIRRORS, tmp_path)
    explicit = release.render(MIRRORS, tmp_path, "--reflection-miss", "background")
    black = release.render(MIRRORS, tmp_path, "--reflection-miss=black")
    assert np.array_equal(background, explicit)
    assert not np.array_equal(background, black)


def test_help(native, tmp_path):
    for flag in ("--help", "-h"):
        result = native.run(flag, cwd=tmp_path)
        assert result.returncode == 0
        assert result.stdout.startswith("usage: Raytracer") and "--reflection-miss" in result.stdout
        assert result.stderr == ""
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("args, message", [
    ([], "no input file"),
    (["--frobnicate", SCENE], "unknown option '--frobnicate'"),
    (["-j", "0", SCENE], "-j needs a positive number of threads"),
    (["-j", "two", SCENE], "-j needs a positive number of threads"),
    ([SCENE, "-j"], "-j needs a positive number of threads"),
    (["--reflection-miss", "grey", SCENE], "--reflection-miss must be background or black, not 'grey'"),
    ([SCENE, "-o"], "-o needs a file name"),
    ([SCENE, SCENE], "more than one input file"),
])
def test_usage_errors(native, tmp_path, args, message):
    result = native.run(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith(f"Raytracer: {message}"), result.stderr
    assert os.listdir(tmp_path) == []


def test_missing_and_unreadable_input(native, tmp_path):
    result = native.run("nope.txt", cwd=tmp_path)
    assert (result.returncode, result.stderr) == (2, "nope.txt: cannot read file: No such file or directory\n")
    (tmp_path / "folder.txt").mkdir()
    result = native.run("folder.txt", cwd=tmp_path)
    assert (result.returncode, result.stderr) == (2, "folder.txt: cannot read file: Is a directory\n")
    assert sorted(os.listdir(tmp_path)) == ["folder.txt"]


def test_resolution_too_large_is_refused_before_rendering(native, tmp_path):
    text = SCENE.read_text().replace("320 240", "16384 16384")
    (tmp_path / "big.txt").write_text(text)
    line = text.splitlines().index("16384 16384") + 1
    result = native.run("big.txt", cwd=tmp_path, timeout=20)
    assert result.returncode == 2
    assert result.stderr == (f"big.txt:{line}: #Camera: resolution 16384 x 16384 is too large "
                             "(at most 67108864 pixels)\n")
    assert os.listdir(tmp_path) == ["big.txt"]


def test_unwritable_output(native, tmp_path):
    result = native.run("-o", tmp_path / "missing" / "x.ppm", SCENE)
    assert result.returncode == 1
    assert result.stderr.startswith("Raytracer: cannot write ") and "No such file or directory" in result.stderr
    (tmp_path / "taken").mkdir()
    result = native.run("-q", "-o", tmp_path / "taken", SCENE)  # a folder: the rename fails
    assert result.returncode == 1 and "cannot write" in result.stderr
    assert os.listdir(tmp_path / "taken") == [] and os.listdir(tmp_path) == ["taken"]
