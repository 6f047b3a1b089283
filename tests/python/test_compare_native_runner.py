"""native_runner: a tracer run as the assignment runs it, with the fake tracers of
tests/fake_tracers/ standing in for the ways student tracers go wrong."""

import time
from pathlib import Path

import numpy as np
import pytest

from ceng2mi.compare.native_runner import run_native

FAKES = Path(__file__).resolve().parent.parent / "fake_tracers"

# Any file will do as the scene for fakes that never read it.
TINY_SCENE = """#Camera
0 0 0
0 0 -1
0 1 0
-1 1 -1 1
1
2 2
"""


@pytest.fixture
def scene(tmp_path):
    path = tmp_path / "scene.txt"
    path.write_text(TINY_SCENE)
    return path


def test_runs_in_a_fresh_folder_with_the_scene_as_input_txt(tmp_path, scene):
    # A tracer that proves where it ran: copies input.txt into its image's comment.
    exe = tmp_path / "echo_tracer.sh"
    exe.write_text('#!/bin/sh\n[ "$1" = input.txt ] || exit 9\n'
                   '{ printf "P3\\n"; sed "s/^/# /" input.txt; printf "1 1\\n255\\n1 2 3\\n"; }'
                   ' > output.ppm\npwd >&2\n')
    exe.chmod(0o755)
    run = run_native(exe, scene)
    assert run.ok and run.returncode == 0 and run.output_name == "output.ppm"
    assert np.array_equal(run.image, [[[1, 2, 3]]])
    ran_in = Path(run.stderr_tail.strip())
    assert ran_in != scene.parent and not ran_in.exists()  # a temporary folder, removed after


def test_image_under_another_name_is_found(raytracer, scene):
    run = run_native(FAKES / "other_name.sh", scene)
    assert run.ok, run.failure
    assert run.output_name == "output0.ppm" and run.image.shape == (2, 2, 3)


@pytest.mark.parametrize("script, signal_name", [("segfault.sh", "SIGSEGV"),
                                                 ("abort.sh", "SIGABRT")])
def test_crash_is_reported_with_the_signal_and_stderr(scene, script, signal_name):
    run = run_native(FAKES / script, scene)
    assert not run.ok and run.image is None
    assert run.failure.startswith("crashed: killed by signal " + signal_name)
    assert run.returncode < 0
    assert ("rendering row 17" if script == "segfault.sh" else "Assertion") in run.stderr_tail


def test_hang_is_killed_at_the_timeout_with_its_children(tmp_path, scene, monkeypatch):
    pid_file = tmp_path / "sleep.pid"
    monkeypatch.setenv("FAKE_PID_FILE", str(pid_file))
    start = time.monotonic()
    run = run_native(FAKES / "hang.sh", scene, timeout_s=1.0)
    assert time.monotonic() - start < 30
    assert run.timed_out and not run.ok and run.failure == "timed out after 1 s (killed)"
    assert run.wall_s >= 1.0 and "rendering..." in run.stderr_tail
    # The sleep the script started is dead too (gone, or a zombie where init does not reap).
    status = Path(f"/proc/{int(pid_file.read_text())}/status")
    assert not status.exists() or "State:\tZ" in status.read_text()


def test_nothing_written(scene):
    run = run_native(FAKES / "writes_nothing.sh", scene)
    assert run.returncode == 0 and not run.ok
    assert run.failure.startswith("no image written")
    assert "nothing written" in run.stderr_tail


def test_several_ppms_but_no_output_ppm(scene):
    run = run_native(FAKES / "several_ppms.sh", scene)
    assert not run.ok and "first.ppm, second.ppm" in run.failure


def test_nonzero_exit_fails_even_with_an_image(raytracer, scene):
    run = run_native(FAKES / "exit_status.sh", scene)
    assert not run.ok and run.returncode == 3
    assert run.failure == "failed: exit status 3 (after writing output.ppm)"
    assert "something went wrong" in run.stderr_tail


def test_unreadable_image(scene):
    run = run_native(FAKES / "garbage.sh", scene)
    assert not run.ok and run.failure.startswith("output.ppm is not a readable PPM")


def test_shell_status_of_a_killed_child_is_explained(tmp_path, scene):
    exe = tmp_path / "wrapper.sh"
    exe.write_text("#!/bin/sh\nexit 139\n")
    exe.chmod(0o755)
    run = run_native(exe, scene)
    assert run.failure.startswith("failed: exit status 139") and "SIGSEGV (11)" in run.failure


def test_real_raytracer(raytracer, scene):
    run = run_native(raytracer, scene)
    assert run.ok, run.failure + run.stderr_tail
    # 2x2, nothing in the scene, no #BackgroundColor: black (RULES.md default).
    assert np.array_equal(run.image, np.zeros((2, 2, 3), np.uint8))


def test_stderr_tail_is_the_last_lines_of_a_chatty_tracer(tmp_path, scene):
    exe = tmp_path / "chatty.sh"
    exe.write_text("#!/bin/sh\nseq 1 200000 >&2\nexit 1\n")
    exe.chmod(0o755)
    run = run_native(exe, scene)
    assert run.failure == "failed: exit status 1"
    assert run.stderr_tail.splitlines() == [str(i) for i in range(199981, 200001)]


def test_the_one_ppm_may_be_in_a_subfolder(tmp_path, scene):
    exe = tmp_path / "subfolder.sh"
    exe.write_text("#!/bin/sh\nmkdir out\nprintf 'P6\\n1 1\\n255\\n\\001\\002\\003' > out/Input.PPM\n")
    exe.chmod(0o755)
    run = run_native(exe, scene)
    assert run.ok and run.output_name == "out/Input.PPM"
    assert np.array_equal(run.image, [[[1, 2, 3]]])


def test_values_above_maxval_are_read_clamped_and_counted(raytracer, tmp_path):
    from compare_scenes import BRIGHT_SPHERE, write_scene

    scene = write_scene(tmp_path, "bright", BRIGHT_SPHERE)
    correct = run_native(raytracer, scene)
    run = run_native(FAKES / "unclamped_p3.sh", scene)
    assert run.ok and run.ppm.format == "P3" and run.ppm.largest == 529
    assert run.ppm.over_maxval == int((correct.image == 255).sum()) > 1000
    assert np.array_equal(run.image, correct.image)  # 529 clamps to 255
    assert run.to_dict()["output_file_values"]["over_maxval"] == run.ppm.over_maxval
    assert correct.ppm.out_of_range == 0 and correct.ppm.format == "P6"
