"""grade.cgroups: which kind of cgroup this machine gives, said in one line, and a cgroup v2
run's cgroup on the real unified hierarchy. On a hybrid host (cgroup v1 mounted, v2 at
/sys/fs/cgroup/unified with no memory or pids controller, as here) the v2 limits cannot be set,
but the parts of v2 that need no controller can be run: the run's cgroup made and removed, its
whole tree killed by cgroup.kill (a process that left the process group too), its CPU time
from cpu.stat."""

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ceng2mi.grade import cgroups
from ceng2mi.grade.cgroups import LimitsBy, Setup, V2Cgroup
from ceng2mi.grade.sandbox import Limits, Probe, Sandbox


def test_the_probe_says_in_one_line_what_holds_the_limits():
    found = Sandbox.probe(enabled=False)
    line = found.describe()
    assert "\n" not in line and line.startswith(f"sandbox limits: {found.limits_by.value}")
    if found.limits_by is not LimitsBy.CGROUP_V2:
        assert "not cgroup v2: " in line  # and why not
    rlimits = Sandbox.probe(enabled=False, cgroups=False)
    assert rlimits.limits_by is LimitsBy.RLIMITS
    assert rlimits.describe() == ("sandbox limits: rlimits only (memory by RLIMIT_AS, processes "
                                  "by RLIMIT_NPROC); cgroups not asked for")


def _v2_base():
    mount = cgroups._v2_mount()
    if mount is None or not os.access(mount / "cgroup.procs", os.W_OK):
        pytest.skip("no writable cgroup v2 hierarchy here")
    base = mount / f"ceng2mi-test-{os.getpid()}"
    base.mkdir(exist_ok=True)
    return base


@pytest.fixture
def v2_sandbox():
    """An unsandboxed (enabled=False) Sandbox whose runs get a cgroup v2 in a base folder of
    the unified hierarchy, without memory or process limits (no controller for them here)."""
    base = _v2_base()
    sandbox = Sandbox(Limits(wall_s=1.0, memory_bytes=None, processes=None, cpu_s=2),
                      enabled=False)
    real = Sandbox.probe(enabled=False)
    sandbox._probe = Probe(setup=Setup(LimitsBy.CGROUP_V2, str(base)), tools=real.tools)
    try:
        yield sandbox, base
    finally:
        V2Cgroup.remove_orphans(base)
        for _ in range(100):
            try:
                base.rmdir()
                break
            except OSError:
                time.sleep(0.05)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    return state != "Z"


def test_a_v2_cgroup_ends_a_process_that_left_the_process_group(v2_sandbox, tmp_path):
    sandbox, base = v2_sandbox
    escaped = tmp_path / "escaped.pid"
    result = sandbox.run(["/bin/sh", "-c", f"setsid sh -c 'echo $$ > {escaped}; "
                          "exec sleep 300' & sleep 300"], tmp_path)
    assert result.limit == "wall time"
    pid = int(escaped.read_text())
    deadline = time.monotonic() + 5
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(pid)  # cgroup.kill reached it; its process group's kill could not
    assert not list(base.glob("ceng2mi-*"))  # the run's cgroup is gone with the run


def test_a_v2_cgroup_counts_the_cpu_time_of_the_whole_tree(v2_sandbox, tmp_path):
    sandbox, _ = v2_sandbox
    # A busy child the shell never reaps (both are killed at the wall time): the shell's
    # rusage holds none of its time, cpu.stat counts the whole tree.
    result = sandbox.run(["/bin/sh", "-c", "(while :; do :; done) & wait"], tmp_path,
                         wall_s=1.5)
    assert result.limit == "wall time"
    assert result.cpu_s > 0.2, result


def test_orphaned_v2_cgroups_of_a_dead_grader_are_removed(tmp_path):
    base = _v2_base()
    try:
        dead = base / "ceng2mi-999999999-0123456789ab"  # no such process id
        alive = base / f"ceng2mi-{os.getpid()}-0123456789ab"
        dead.mkdir()
        alive.mkdir()
        V2Cgroup.remove_orphans(base)
        assert not dead.exists() and alive.exists()
        alive.rmdir()
    finally:
        base.rmdir()


GRADER_SCRIPT = """
import json, subprocess, sys
from ceng2mi.grade import cgroups
# hugetlb stands in for memory and pids, the controllers this host's v2 does not have.
cgroups.V2_NEEDED, cgroups.V2_OPTIONAL = ("hugetlb",), ()
sys.stdin.readline()  # the test has put this process in the delegated cgroup
setup = cgroups.find()
worker = subprocess.run([sys.executable, "-c", sys.argv[1]], capture_output=True, text=True)
run = cgroups.create(setup, memory_bytes=None, processes=None)
print(json.dumps({"kind": setup.kind.value, "where": setup.where, "why": setup.why_not_better,
                  "own": open("/proc/self/cgroup").read(), "worker": worker.stdout.strip(),
                  "run": str(run.path.parent) if isinstance(run, cgroups.V2Cgroup) else None}))
run and run.remove()
"""
WORKER_SCRIPT = """
from ceng2mi.grade import cgroups
cgroups.V2_NEEDED, cgroups.V2_OPTIONAL = ("hugetlb",), ()
print(cgroups.find().where)
"""


@contextlib.contextmanager
def delegated_cgroup():
    """A cgroup of the real unified hierarchy with hugetlb available in it (the one controller
    this host's v2 has), as a delegated one would have memory and pids; removed afterwards."""
    mount = cgroups._v2_mount()
    if (mount is None or os.geteuid() != 0
            or "hugetlb" not in (mount / "cgroup.controllers").read_text().split()):
        pytest.skip("needs root and a cgroup v2 hierarchy with a controller of its own")
    root_control = mount / "cgroup.subtree_control"
    enabled_before = "hugetlb" in root_control.read_text().split()
    delegated = mount / f"ceng2mi-test-delegated-{os.getpid()}"
    started = []
    try:
        if not enabled_before:
            root_control.write_text("+hugetlb")
        delegated.mkdir()
        yield delegated, started
    finally:
        for proc in started:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
        for path in [*delegated.glob("*/"), delegated]:
            for _ in range(100):
                try:
                    path.rmdir()
                    break
                except FileNotFoundError:
                    break
                except OSError:
                    time.sleep(0.05)
        if not enabled_before:
            root_control.write_text("-hugetlb")


def _grader_in(delegated, started):
    grader = subprocess.Popen([sys.executable, "-c", GRADER_SCRIPT, WORKER_SCRIPT],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    started.append(grader)
    (delegated / "cgroup.procs").write_text(str(grader.pid))
    out, _ = grader.communicate("go\n", timeout=60)
    return grader.pid, json.loads(out)


def test_a_delegated_v2_cgroup_is_prepared_by_the_grader_and_found_by_its_workers():
    # The delegation steps on the real unified hierarchy: the grader, alone in its cgroup,
    # moves into a leaf and hands the controller down; a worker it starts finds the parent.
    with delegated_cgroup() as (delegated, started):
        pid, found = _grader_in(delegated, started)
        assert found["kind"] == "cgroup v2" and found["where"] == str(delegated), found
        assert f"0::/{delegated.name}/ceng2mi-grader-{pid}" in found["own"].splitlines()
        assert "hugetlb" in (delegated / "cgroup.subtree_control").read_text().split()
        assert found["worker"] == str(delegated)  # born in the leaf: the prepared parent
        assert found["run"] == str(delegated)  # a run's cgroup goes beside the leaf


def test_a_v2_cgroup_shared_with_another_process_is_not_taken():
    with delegated_cgroup() as (delegated, started):
        other = subprocess.Popen(["sleep", "60"])
        started.append(other)
        (delegated / "cgroup.procs").write_text(str(other.pid))
        _, found = _grader_in(delegated, started)
        assert found["kind"] != "cgroup v2"
        assert f"our cgroup {delegated} holds 1 other processes" in found["why"], found
        assert (delegated / "cgroup.subtree_control").read_text().split() == []
