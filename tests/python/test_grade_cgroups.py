"""grade.cgroups: which kind of cgroup this machine gives, said in one line, and a cgroup v2
run's cgroup on the real unified hierarchy. On a hybrid host (cgroup v1 mounted, v2 at
/sys/fs/cgroup/unified with no memory or pids controller, as here) the v2 limits cannot be set,
but the parts of v2 that need no controller can be run: the run's cgroup made and removed, its
whole tree killed by cgroup.kill (a process that left the process group too), its CPU time
from cpu.stat."""

import os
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
