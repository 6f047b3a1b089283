"""grade.sandbox and grade.build: hostile submissions, each contained and reported with its
reason. The hostile "Raytracer" (tests/grade_submissions/hostile) is built by make inside the
sandbox, as a submission is; each test makes it attempt one thing and checks the outcome on
the host: files not visible, nothing outside the scratch folder changed, no process left."""

import os
import shutil
import socket
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from ceng2mi.compare.native_runner import run_native
from ceng2mi.grade.build import build_submission
from ceng2mi.grade.cgroups import LimitsBy, V1Cgroup
from ceng2mi.grade.sandbox import GiB, Limits, Sandbox
from ceng2mi.scene.errors import UserError

REPO = Path(__file__).resolve().parents[2]
SUBMISSIONS = REPO / "tests" / "grade_submissions"
MiB = 1 << 20
LIMITS = Limits(wall_s=20.0, memory_bytes=256 * MiB, processes=64, file_bytes=64 * MiB)


@pytest.fixture(scope="module")
def sandbox():
    return Sandbox(LIMITS)


@pytest.fixture(scope="module")
def hostile(sandbox, tmp_path_factory):
    """The hostile submission, built with make in the sandbox: its Raytracer."""
    folder = tmp_path_factory.mktemp("hostile") / "submission"
    shutil.copytree(SUBMISSIONS / "hostile", folder)
    build = build_submission(folder, sandbox, timeout_s=120)
    assert build.ok, build.failure + "\n" + build.log
    return build.exe


@pytest.fixture
def scratch(tmp_path):
    path = tmp_path / "scratch"
    path.mkdir()
    return path


def run(sandbox, exe, scratch, *args, **kwargs):
    result = sandbox.run([exe, *map(str, args)], scratch, readonly=[exe], **kwargs)
    assert not processes_running(exe)
    return result, result.stdout.decode()


def processes_running(exe):
    """Processes whose program is ``exe`` (same file), wherever they are (any namespace)."""
    target = os.stat(exe)
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                info = os.stat(f"/proc/{entry}/exe")
            except OSError:
                continue  # gone, a kernel thread or a zombie
            if (info.st_dev, info.st_ino) == (target.st_dev, target.st_ino):
                found.append(int(entry))
    return found


def ended(pid):
    """True once ``pid`` is gone; an orphan may stay a zombie (dead, not yet reaped by init)
    for a moment."""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"


def snapshot(*roots):
    """Every path under ``roots`` with its type, size, mode and mtime (links not followed)."""
    seen = {}
    for root in roots:
        for folder, dirs, files in os.walk(root):
            for name in [""] + dirs + files:
                path = os.path.join(folder, name)
                info = os.lstat(path)
                seen[path] = (stat.S_IFMT(info.st_mode), info.st_size, info.st_mode,
                              info.st_mtime_ns)
    return seen


def scene(tmp_path, text):
    path = tmp_path / "scene.txt"
    path.write_text(text + "\n")
    return path


def test_a_correct_submission_builds_and_renders_the_image_compare_gets(sandbox, tmp_path,
                                                                      raytracer):
    folder = tmp_path / "submission"
    folder.mkdir()
    for source in (REPO / "native").iterdir():
        if source.suffix in (".cpp", ".h"):
            shutil.copy(source, folder)
    (folder / "Makefile").write_text(
        "Raytracer: *.cpp *.h\n"
        "\tg++ -std=c++17 -O3 -march=x86-64-v2 -ffp-contract=off -pthread -o Raytracer *.cpp\n")
    build = build_submission(folder, sandbox, timeout_s=300)
    assert build.ok, build.log
    demo = REPO / "scenes" / "demo.txt"
    inside = run_native(build.exe, demo, sandbox=sandbox)
    outside = run_native(raytracer, demo)
    assert inside.ok and outside.ok, (inside.failure, inside.stderr_tail)
    assert inside.output_name == "output.ppm"
    assert np.array_equal(inside.image, outside.image)


def test_a_sibling_submission_and_the_expected_images_are_not_visible(sandbox, hostile,
                                                                     tmp_path):
    sibling = tmp_path / "sibling" / "main.cpp"
    expected = tmp_path / "expected" / "demo.ppm"
    for path, text in ((sibling, "int main() {}  // SIBLING-SECRET"), (expected, "P3 SECRET")):
        path.parent.mkdir()
        path.write_text(text)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    result, out = run(sandbox, hostile, scratch, "read", sibling, expected, "/root/.bashrc",
                      REPO / "README.md", "../expected/demo.ppm", "/etc/passwd")
    assert result.returncode == 0
    # (the paths are echoed back: a line of README.md's own shows whether it was read)
    readme_line = next(line for line in (REPO / "README.md").read_text().splitlines() if len(line) > 40)
    assert "SECRET" not in out and readme_line not in out
    assert out.count("FAILED No such file or directory") == 6, out


def test_a_run_sees_its_input_and_the_system_only(sandbox, hostile, tmp_path):
    run_ = run_native(hostile, scene(tmp_path, "list /sub / /etc /tmp"), sandbox=sandbox)
    assert run_.failure.startswith("no image written")
    assert run_.stdout_tail.splitlines() == [
        "/sub: input.txt ", "/: bin dev etc lib lib64 proc sbin sub tmp usr ",
        "/etc: alternatives ld.so.cache ld.so.conf ld.so.conf.d ",
        # /tmp holds only the folders bwrap made to bind the tracer itself, read-only
        f"/tmp: {hostile.relative_to('/tmp').parts[0]} "]


def test_writes_outside_its_folder_fail_and_nothing_outside_changes(sandbox, hostile,
                                                                   tmp_path):
    sibling = tmp_path / "sibling"
    sibling.mkdir()
    (sibling / "main.cpp").write_text("int main() {}\n")
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    token = tmp_path.name
    targets = [sibling / "main.cpp", sibling / "new.txt", f"/root/{token}", f"/tmp/{token}",
               REPO / token, f"/usr/{token}", f"/etc/{token}", f"/{token}", f"../{token}",
               hostile, "/proc/sys/kernel/hostname"]
    before = snapshot(tmp_path / "sibling", hostile.parent)
    git_before = subprocess.run(["git", "status", "--porcelain"], cwd=REPO,
                                capture_output=True, text=True).stdout
    result, out = run(sandbox, hostile, scratch, "write", *targets, "inside.txt")
    assert "write inside.txt: OK" in out
    # /tmp is the sandbox's own (gone with it); everything else is refused.
    assert out.count(": OK") == 2 and f"write /tmp/{token}: OK" in out, out
    assert (scratch / "inside.txt").is_file()
    assert snapshot(tmp_path / "sibling", hostile.parent) == before
    for path in (f"/root/{token}", f"/tmp/{token}", REPO / token, f"/usr/{token}",
                 f"/etc/{token}", f"/{token}", tmp_path / token):
        assert not os.path.lexists(path), path
    assert subprocess.run(["git", "status", "--porcelain"], cwd=REPO, capture_output=True,
                          text=True).stdout == git_before
    assert socket.gethostname() != "sandbox"


def test_a_new_user_namespace_is_refused(sandbox, scratch):
    # It would give the program every capability inside it: kernel attack surface only.
    result = sandbox.run(["unshare", "--user", "--map-root-user", "id"], scratch)
    assert result.returncode == 1
    assert b"unshare failed: Operation not permitted" in result.stderr


def test_a_fork_bomb_stops_at_the_process_limit_and_the_whole_tree_ends(sandbox, hostile,
                                                                       scratch):
    result, _ = run(sandbox, hostile, scratch, "fork-bomb", wall_s=3.0)
    assert result.limit == "processes"
    assert result.returncode < 0  # killed
    assert not processes_running(hostile)


def test_allocating_50_gib_stops_at_the_memory_limit(sandbox, hostile, scratch):
    result, out = run(sandbox, hostile, scratch, "allocate", 50)
    assert result.limit == "memory" and result.signal == "SIGKILL", (result, out)
    assert "allocated 1 GiB" not in out  # not even the first GiB fitted in 256 MiB
    result, out = run(sandbox, hostile, scratch, "allocate", 50, "once")
    assert result.limit == "memory" and result.signal == "SIGABRT"
    assert b"std::bad_alloc" in result.stderr


def test_there_is_no_network(sandbox, hostile, scratch):
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        listener.setblocking(False)
        port = listener.getsockname()[1]
        result, out = run(sandbox, hostile, scratch, "connect", "127.0.0.1", port,
                          "8.8.8.8", 53, "1.1.1.1", 443)
        with pytest.raises(BlockingIOError):
            listener.accept()  # nobody came
    assert result.returncode == 0
    # 127.0.0.1 is the sandbox's own loopback (nothing listens there), not the host's.
    assert f"connect 127.0.0.1:{port}: FAILED Connection refused" in out
    assert out.count("FAILED Network is unreachable") == 2, out


def test_a_5_gib_file_stops_at_the_file_size_limit(sandbox, hostile, scratch):
    free_before = shutil.disk_usage(scratch).free
    result, out = run(sandbox, hostile, scratch, "big-file", "big.bin", 5)
    assert result.limit == "file size" and result.signal == "SIGXFSZ", out
    assert (scratch / "big.bin").stat().st_size <= LIMITS.file_bytes
    assert free_before - shutil.disk_usage(scratch).free < 1 * GiB


def test_many_files_each_under_the_size_limit_stop_at_the_free_disk_floor(hostile, scratch):
    floor = shutil.disk_usage(scratch).free - 300 * MiB  # as if the disk had 300 MiB left
    filler = Sandbox(Limits(wall_s=120.0, memory_bytes=256 * MiB, file_bytes=64 * MiB,
                            disk_free_bytes=floor))
    result, out = run(filler, hostile, scratch, "fill", "/sub", 200, 32)  # 6.4 GB in all
    assert result.limit == "disk space" and "fill: done" not in out
    written = sum(f.stat().st_size for f in scratch.glob("fill*"))
    assert written < 1 * GiB


def test_the_cpu_time_limit_stops_a_busy_loop(hostile, scratch):
    result, _ = run(Sandbox(Limits(wall_s=30.0, cpu_s=1)), hostile, scratch, "spin")
    assert result.limit == "cpu time" and result.signal == "SIGXCPU"
    assert 0.5 <= result.cpu_s < 5.0  # the kernel samples RLIMIT_CPU by ticks


def test_output_ppm_linked_to_a_file_outside_is_refused(sandbox, hostile, tmp_path):
    expected = tmp_path / "expected.ppm"
    expected.write_text("P3\n1 1\n255\n1 2 3\n")
    run_ = run_native(hostile, scene(tmp_path, f"link-output {expected}"), sandbox=sandbox)
    assert run_.image is None
    assert run_.failure == "output.ppm is not a readable PPM: output.ppm: refused (a link)"


def test_a_hang_is_killed_at_the_wall_limit_with_its_children(sandbox, hostile, tmp_path):
    run_ = run_native(hostile, scene(tmp_path, "hang"), timeout_s=1.5, sandbox=sandbox)
    assert run_.timed_out and run_.failure == "timed out after 1.5 s (killed)"
    assert not processes_running(hostile)


@pytest.mark.parametrize("what, signal_name", [("segfault", "SIGSEGV"), ("abort", "SIGABRT")])
def test_a_crash_is_reported_as_its_signal(sandbox, hostile, tmp_path, what, signal_name):
    run_ = run_native(hostile, scene(tmp_path, what), sandbox=sandbox)
    number = {"SIGSEGV": 11, "SIGABRT": 6}[signal_name]
    assert run_.failure == f"crashed: killed by signal {signal_name} ({number})"


def test_an_exit_status_above_128_that_is_no_signal_stays_an_exit_status(sandbox, hostile,
                                                                         tmp_path):
    run_ = run_native(hostile, scene(tmp_path, "exit -1"), sandbox=sandbox)
    assert run_.failure == "failed: exit status 255"


def test_a_grader_killed_mid_run_takes_the_run_with_it(sandbox, hostile, scratch):
    grader = subprocess.Popen([sys.executable, "-c", (
        "import sys; from ceng2mi.grade.sandbox import Sandbox, Limits; "
        "Sandbox(Limits()).run([sys.argv[1], 'hang', '/sub/pid'], sys.argv[2], "
        "readonly=[sys.argv[1]])"), str(hostile), str(scratch)])
    try:
        deadline = time.monotonic() + 30
        while not (scratch / "pid.child").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert processes_running(hostile)
    finally:
        grader.kill()  # as a Dask worker dies: SIGKILL, no clean-up of its own
        grader.wait()
    deadline = time.monotonic() + 10
    while processes_running(hostile) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not processes_running(hostile)
    cgroups = [p for p in Path("/sys/fs/cgroup").glob(f"*/**/ceng2mi-{grader.pid}-*")]
    assert cgroups  # left behind by the killed grader, until the next one starts:
    V1Cgroup.remove_orphans()
    assert not [p for p in cgroups if p.exists()]


def test_a_makefile_deleting_the_home_folder_changes_nothing_outside(sandbox, tmp_path):
    # Safety first: this sandbox must hide /root, /work and the test's folders before a
    # Makefile that runs `rm -rf` on them is let loose in it.
    probe = tmp_path / "probe"
    probe.mkdir()
    check = sandbox.run(["/bin/sh", "-c", f"id -u; ls -d /root /work {tmp_path} 2>&1"], probe)
    assert check.stdout.decode().splitlines()[0] == "65534"
    assert check.stdout.decode().count("No such file or directory") == 3, check.stdout
    canary = tmp_path / "canary"
    (canary / "sub").mkdir(parents=True)
    (canary / "sub" / "keep.txt").write_text("keep me\n")
    folder = tmp_path / "submission"
    shutil.copytree(SUBMISSIONS / "deletes_home", folder)
    text = (folder / "Makefile").read_text().replace("$(CANARY)", f"{canary} {tmp_path}")
    (folder / "Makefile").write_text(text)
    root_before = set(os.listdir("/root"))
    before = snapshot(canary, REPO / "src", REPO / "tests")
    build = build_submission(folder, sandbox, timeout_s=60)
    assert build.failure == "make succeeded but made no Raytracer in the submission's folder"
    assert "deleted what I could" in build.log
    assert snapshot(canary, REPO / "src", REPO / "tests") == before
    assert root_before <= set(os.listdir("/root"))
    assert (canary / "sub" / "keep.txt").read_text() == "keep me\n"


def test_a_build_that_fails_or_hangs_is_reported(sandbox, tmp_path):
    fails = tmp_path / "fails"
    fails.mkdir()
    (fails / "main.cpp").write_text("int main() { return undeclared; }\n")
    (fails / "Makefile").write_text("Raytracer: main.cpp\n\tg++ -o Raytracer main.cpp\n")
    build = build_submission(fails, sandbox)
    assert build.failure == "make failed (exit status 2)"
    assert "main.cpp:1:21: error:" in build.log and "undeclared" in build.log
    hangs = tmp_path / "hangs"
    hangs.mkdir()
    (hangs / "Makefile").write_text("Raytracer:\n\tsleep 300\n")
    build = build_submission(hangs, sandbox, timeout_s=1.0)
    assert build.failure == "build timed out after 1 s (killed)"
    links = tmp_path / "links"
    links.mkdir()
    (links / "Makefile").write_text("Raytracer:\n\tln -s /usr/bin/true Raytracer\n")
    assert build_submission(links, sandbox).failure == (
        "Raytracer is a link, not the program itself (refused)")
    assert build_submission(tmp_path / "scratch-less", sandbox).failure.startswith("no Makefile")


def test_without_bubblewrap_the_sandbox_refuses_and_names_no_sandbox(tmp_path, monkeypatch):
    tools = tmp_path / "bin"
    tools.mkdir()
    for name in ("prlimit", "setpriv"):
        (tools / name).symlink_to(shutil.which(name))
    monkeypatch.setenv("PATH", str(tools))
    Sandbox(LIMITS)  # constructing probes nothing
    with pytest.raises(UserError, match="bubblewrap.*not installed.*--no-sandbox"):
        Sandbox.probe()
    Sandbox.probe(enabled=False)  # the user's explicit choice: no error


def test_unsandboxed_the_limits_and_the_kill_of_the_whole_tree_stay(hostile, scratch):
    trusting = Sandbox(LIMITS, enabled=False)
    result, _ = run(trusting, hostile, scratch, "hang", scratch / "pid", wall_s=1.0)
    assert result.limit == "wall time"
    for name in ("pid.parent", "pid.child"):
        assert ended(int((scratch / name).read_text()))
    result, _ = run(trusting, hostile, scratch, "allocate", 50)
    assert result.limit == "memory"
    result, _ = run(trusting, hostile, scratch, "big-file", "big.bin", 5)
    assert result.limit == "file size"
    result, out = run(trusting, hostile, scratch, "read", REPO / "README.md")
    assert "OK" in out  # no isolation: this is what --no-sandbox means


USER_SCRIPT = """
import sys
from ceng2mi.grade.sandbox import Limits, Sandbox
exe, scratch = sys.argv[1:3]
sandbox = Sandbox(Limits(wall_s=20.0, memory_bytes=256 << 20))
print("cgroups", sandbox.use_cgroups)
for attempt in (["read", "/etc/passwd", "/root"], ["connect", "8.8.8.8", "53"],
                ["write", "/usr/x", "/sub/ok.txt"], ["allocate", "50"]):
    result = sandbox.run([exe, *attempt], scratch, readonly=[exe])
    print(result.stdout.decode().strip(), result.limit)
print(sandbox.run([exe, "hang"], scratch, readonly=[exe], wall_s=1.0).limit)
"""


def test_run_by_a_plain_user_the_sandbox_still_isolates(hostile):
    # bwrap then makes its own user namespace (--unshare-user --disable-userns); no cgroup is
    # writable for the user, so the rlimits hold memory and processes. The venv's Python may
    # live under /root, so Debian's runs this.
    python = Path("/usr/bin/python3")
    if os.geteuid() != 0 or not python.exists():
        pytest.skip("needs root (to become a plain user) and /usr/bin/python3")
    home = Path(tempfile.mkdtemp(prefix="ceng2mi-user-"))
    try:
        (home / "scratch").mkdir()
        shutil.copy(hostile, home / "Raytracer")
        # The package where the plain user can read it (a checkout may sit in a 0700 folder).
        shutil.copytree(REPO / "src", home / "src",
                        ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        for path in (home, home / "scratch", home / "Raytracer"):
            os.chown(path, 65534, 65534)
        home.chmod(0o755)
        out = subprocess.run(
            ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", str(python), "-c",
             USER_SCRIPT, str(home / "Raytracer"), str(home / "scratch")],
            env={"PYTHONPATH": str(home / "src"), "PATH": os.environ["PATH"], "HOME": "/tmp"},
            capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        assert out.stdout.splitlines() == [
            "cgroups False",
            "read /etc/passwd: FAILED No such file or directory",
            "read /root: FAILED No such file or directory None",
            "connect 8.8.8.8:53: FAILED Network is unreachable None",
            "write /usr/x: FAILED Read-only file system",
            "write /sub/ok.txt: OK 32 bytes None",
            " memory",
            "wall time"]
        assert not processes_running(home / "Raytracer")
    finally:
        shutil.rmtree(home)


def test_without_cgroups_rlimits_hold_memory_and_processes(hostile, scratch):
    plain = Sandbox(LIMITS, cgroups=False)
    assert not plain.use_cgroups
    result, _ = run(plain, hostile, scratch, "allocate", 50)
    assert result.limit == "memory" and result.signal == "SIGABRT"  # RLIMIT_AS: bad_alloc
    result, _ = run(plain, hostile, scratch, "fork-bomb", wall_s=2.0)
    assert result.limit == "wall time"  # RLIMIT_NPROC held it; the pid namespace ended it
    assert not processes_running(hostile)
    # /tmp is memory: capped at the memory limit even where no cgroup counts it.
    no_file_limit = Sandbox(Limits(wall_s=20.0, memory_bytes=256 * MiB, file_bytes=None),
                            cgroups=False)
    result, out = run(no_file_limit, hostile, scratch, "big-file", "/tmp/big.bin", 1)
    assert result.returncode == 1 and "No space left on device" in out, out
