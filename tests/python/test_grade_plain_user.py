"""grade run by a plain user (not root): bwrap in an unprivileged user namespace, no setpriv,
no cgroup v1 write. Whatever holds the limits here (a delegated cgroup v2 subtree, else the
rlimits; Sandbox.probe() says which), the hostile submissions are contained: a fork bomb,
50 GiB of memory, a 5 GiB file. The tests become uid PLAIN_UID with setpriv, so they need root;
the plain user's Python is Debian's /usr/bin/python3 in a venv of its own that sees the
project's installed packages (root's own Python may sit in a 0700 home)."""

import csv
import json
import os
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path

import pytest

from compare_scenes import LIT_SPHERE
from test_grade_sandbox import processes_running

REPO = Path(__file__).resolve().parents[2]
PLAIN_UID = 64100  # no one's: RLIMIT_NPROC counts this user's processes only
DEBIAN_PYTHON = Path("/usr/bin/python3")


class PlainUser:
    def __init__(self, home, python):
        self.home, self.python = home, python

    def run(self, argv, timeout=600, **kwargs):
        env = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": str(self.home),
               "LANG": "C.UTF-8"}
        return subprocess.run(["setpriv", f"--reuid={PLAIN_UID}", f"--regid={PLAIN_UID}",
                               "--clear-groups", "--", *map(str, argv)], env=env,
                              cwd=self.home, capture_output=True, text=True, timeout=timeout,
                              **kwargs)

    def own(self, path):
        for folder, dirs, files in os.walk(path):
            for name in [""] + dirs + files:
                os.lchown(os.path.join(folder, name), PLAIN_UID, PLAIN_UID)


@pytest.fixture(scope="session")
def plain_user():
    if os.geteuid() != 0 or not DEBIAN_PYTHON.exists() or not shutil.which("setpriv"):
        pytest.skip("needs root (to become a plain user), setpriv and /usr/bin/python3")
    # Not under pytest's folders (0700, root's): the user must reach its home.
    home = Path(tempfile.mkdtemp(prefix="ceng2mi-plain-user-"))
    try:
        venv = home / "venv"
        subprocess.run([str(DEBIAN_PYTHON), "-m", "venv", "--without-pip", str(venv)],
                       check=True)
        # The project's packages as installed for the tests (the same CPython minor version).
        ours = sysconfig.get_paths()["purelib"]
        theirs = subprocess.run([str(venv / "bin" / "python"), "-c",
                                 "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                capture_output=True, text=True, check=True).stdout.strip()
        Path(theirs, "ceng2mi-test-packages.pth").write_text(
            f"import site; site.addsitedir({ours!r})\n")
        user = PlainUser(home, venv / "bin" / "python")
        user.own(home)
        home.chmod(0o755)
        check = user.run([user.python, "-c", "import ceng2mi.grade.sandbox, numpy, dask"])
        if check.returncode != 0:
            pytest.skip(f"the plain user cannot import the project's packages ({ours}): "
                        + (check.stderr.strip().splitlines() or ["?"])[-1])
        yield user
    finally:
        shutil.rmtree(home, ignore_errors=True)


HOSTILE_SCRIPT = """
import json, sys
from pathlib import Path
from ceng2mi.grade.build import build_submission
from ceng2mi.grade.sandbox import Limits, Sandbox
folder, scratch = Path(sys.argv[1]), Path(sys.argv[2])
sandbox = Sandbox(Limits(wall_s=20.0, memory_bytes=256 << 20, processes=64,
                         file_bytes=64 << 20))
print(json.dumps({"probe": sandbox.found.describe(), "kind": sandbox.found.limits_by.value}))
build = build_submission(folder, sandbox, timeout_s=120)
print(json.dumps({"built": build.ok, "log": build.log[-500:]}))
for attempt, wall in ((["fork-bomb"], 3.0), (["allocate", "50"], None),
                      (["allocate", "50", "once"], None), (["big-file", "big.bin", "5"], None)):
    r = sandbox.run([str(build.exe), *attempt], scratch, readonly=[build.exe], wall_s=wall)
    size = (scratch / "big.bin").stat().st_size if (scratch / "big.bin").exists() else 0
    print(json.dumps({"attempt": attempt[0], "limit": r.limit, "signal": r.signal,
                      "stdout": r.stdout.decode()[-200:], "file": size}))
"""


def test_a_plain_users_sandbox_contains_the_fork_bomb_50_gib_and_a_5_gib_file(plain_user):
    folder = plain_user.home / "hostile"
    shutil.copytree(REPO / "tests" / "grade_submissions" / "hostile", folder)
    scratch = plain_user.home / "scratch"
    scratch.mkdir()
    plain_user.own(folder)
    plain_user.own(scratch)
    out = plain_user.run([plain_user.python, "-c", HOSTILE_SCRIPT, folder, scratch])
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    probe, build, (bomb, *memory, file) = lines[0], lines[1], lines[2:]
    assert build["built"], build["log"]
    if probe["kind"] == "cgroup v2":  # pids.max and memory.max: the kernel stops them
        assert bomb["limit"] == "processes"
        assert [m["limit"] for m in memory] == ["memory", "memory"], memory
        assert memory[0]["signal"] == "SIGKILL"  # the OOM killer, inside the cgroup
    else:
        # No cgroup of its own (here: cgroup v1 is root's, v2 has no controllers): RLIMIT_NPROC
        # stops the forks and the wall time ends the spinning tree with its pid namespace;
        # RLIMIT_AS makes the allocation fail (std::bad_alloc, SIGABRT).
        assert probe["kind"] == "rlimits only", probe
        assert bomb["limit"] == "wall time", bomb
        assert [(m["limit"], m["signal"]) for m in memory] == [("memory", "SIGABRT")] * 2, memory
        assert "allocated 1 GiB" not in memory[0]["stdout"]
    assert file["limit"] == "file size" and file["signal"] == "SIGXFSZ", file
    assert file["file"] <= 64 << 20
    assert not processes_running(folder / "Raytracer")
    # Nothing of it runs as root, and the user could write nowhere but its folders.
    assert {p.stat().st_uid for p in scratch.iterdir()} == {PLAIN_UID}


# Small submissions that attack as the assignment runs them (`./Raytracer input.txt`).
BOMB = "#include <unistd.h>\nint main() { for (;;) fork(); }\n"
MEMORY = ("#include <cstring>\nint main() { for (int i = 0; i < 50; ++i) "
          "std::memset(new char[1 << 30], 1, 1 << 30); }\n")
BIG_FILE = ('#include <cstdio>\n#include <vector>\nint main() { std::vector<char> mib(1 << 20); '
            'FILE* f = std::fopen("output.ppm", "wb"); '
            'for (int i = 0; i < 5 * 1024; ++i) std::fwrite(mib.data(), 1, mib.size(), f); }\n')


@pytest.mark.slow
def test_grade_as_a_plain_user_grades_and_says_which_limits_held(plain_user, raytracer):
    submissions = plain_user.home / "submissions"
    for student in ("correct-1", "correct-2"):
        (submissions / student).mkdir(parents=True)
        shutil.copy(raytracer, submissions / student / "prebuilt")
        (submissions / student / "Makefile").write_text(
            "Raytracer: prebuilt\n\tcp prebuilt Raytracer\n")
    for student, source in (("fork-bomb", BOMB), ("50-gib", MEMORY), ("5-gib-file", BIG_FILE)):
        (submissions / student).mkdir()
        (submissions / student / "main.cpp").write_text(source)
        (submissions / student / "Makefile").write_text(
            "Raytracer: main.cpp\n\tg++ -O1 -o Raytracer main.cpp\n")
    scenes = [plain_user.home / "scenes" / "sphere.txt"]
    scenes[0].parent.mkdir()
    scenes[0].write_text(LIT_SPHERE)
    plain_user.own(submissions)
    plain_user.own(plain_user.home / "scenes")
    gradebook = plain_user.home / "gradebook"
    out = plain_user.run([plain_user.python, "-m", "ceng2mi", "grade", submissions,
                          "--scenes", *scenes, "-o", gradebook, "--timeout", "15",
                          "--memory", "256M", "--workers", "2", "--threads", "1"])
    assert out.returncode == 0, out.stderr
    probe_lines = [line for line in out.stderr.splitlines() if "sandbox limits:" in line]
    assert len(probe_lines) == 1, out.stderr
    kind = "cgroup v2" if ": cgroup v2" in probe_lines[0] else "rlimits only"
    assert f"sandbox limits: {kind}" in probe_lines[0]
    index = (gradebook / "index.html").read_text()
    assert f"Grader's machine: sandbox limits: {kind}" in index
    with open(gradebook / "grades.csv", newline="") as f:
        rows = {r["student"]: r for r in csv.DictReader(f)}
    runs = {p.parents[1].name: json.loads(p.read_text())
            for p in gradebook.glob("work/*/done/run-sphere.json")}
    assert {s: r["scenes_passed"] for s, r in rows.items()} == {
        "correct-1": "1", "correct-2": "1", "fork-bomb": "0", "50-gib": "0", "5-gib-file": "0"}, \
        {s: (r["status"], r.get("reason")) for s, r in runs.items()}
    assert "file size limit" in runs["5-gib-file"]["reason"], runs["5-gib-file"]
    assert "memory limit" in runs["50-gib"]["reason"], runs["50-gib"]
    bomb = runs["fork-bomb"]["reason"]
    assert ("processes limit" in bomb) if kind == "cgroup v2" else ("timed out" in bomb), bomb
    if kind == "rlimits only":  # the uid's RLIMIT_NPROC is shared: failures run again alone
        def attempts(student):
            return len((gradebook / "work" / student / "attempts" / "run-sphere.log")
                       .read_text().splitlines())
        assert attempts("5-gib-file") == 2 and attempts("50-gib") == 2  # crashed: once more
        assert attempts("fork-bomb") == 1  # timed out: the submission's own doing
        # (a correct one runs twice where the bomb starved its build, once where it did not)
    assert (gradebook / "work" / "5-gib-file" / "src").stat().st_uid == PLAIN_UID
    for student in ("fork-bomb", "50-gib", "5-gib-file"):
        assert not processes_running(gradebook / "work" / student / "src" / "Raytracer")
