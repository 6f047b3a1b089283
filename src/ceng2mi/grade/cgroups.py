"""The cgroup that holds one sandboxed run's memory, processes and CPU time, and which kind of
cgroup this machine gives the grader.

``find()`` decides once per process, most precise first:

- **cgroup v2** (the unified hierarchy, Debian 12's systemd default): a run's cgroup is made in
  a subtree delegated to us, with ``memory.max`` (and ``memory.swap.max`` 0), ``pids.max`` and
  the tree's CPU time from ``cpu.stat``; ``cgroup.kill`` ends it. A delegated cgroup is one we
  may write whose ``cgroup.controllers`` has memory and pids: ``systemd-run --user --scope -p
  Delegate=yes ceng2mi grade ...`` gives one to a plain user. The kernel lets a cgroup with
  processes in it hand no controller down, so the grader first moves itself into a leaf
  ``ceng2mi-grader-PID`` of it (only when it is the cgroup's one process) and enables memory,
  pids (and cpu) below; its Dask workers, started from it, find that prepared parent.
- **cgroup v1**: the memory, pids (and cpuacct) controllers' own hierarchies, a run's cgroups
  nested in the grader's (so a cluster's limits on the grader still hold) where root may write.
- **rlimits only**: neither; the sandbox then caps memory with RLIMIT_AS and processes with
  RLIMIT_NPROC.

Run cgroups are named ``ceng2mi-PID-UUID`` after the grader that made them, so the next grader
removes those of one that died mid-run.
"""

import os
import signal
import time
import uuid
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

V1_ROOT = Path("/sys/fs/cgroup")
V1_CONTROLLERS = ("memory", "pids", "cpuacct")
V1_OPTIONAL = ("cpuacct",)
V2_NEEDED = ("memory", "pids")
V2_OPTIONAL = ("cpu",)
GRADER_LEAF = "ceng2mi-grader-"


class LimitsBy(Enum):
    """What holds a run's memory and process limits."""

    CGROUP_V2 = "cgroup v2"
    CGROUP_V1 = "cgroup v1"
    RLIMITS = "rlimits only"


@dataclass(frozen=True)
class Setup:
    """This machine's answer: the kind, where runs' cgroups go (v2: one folder; v1: per
    controller, the grader's own cgroups) and, below the best kind, why the better ones fail."""

    kind: LimitsBy
    where: str
    why_not_better: str = ""

    def describe(self):
        held = {LimitsBy.CGROUP_V2: "cgroup v2 (memory.max, pids.max; CPU time from cpu.stat)",
                LimitsBy.CGROUP_V1: "cgroup v1 (memory, pids; CPU time from cpuacct)",
                LimitsBy.RLIMITS: "rlimits only (memory by RLIMIT_AS, processes by "
                                  "RLIMIT_NPROC)"}[self.kind]
        line = held + (f" in {self.where}" if self.where else "")
        return line + (f"; {self.why_not_better}" if self.why_not_better else "")


def find():
    """The best kind of cgroup this process may use; removes dead graders' cgroups first."""
    v2 = _find_v2()
    if isinstance(v2, Path):
        return Setup(LimitsBy.CGROUP_V2, str(v2))
    own_v1 = _own_v1()
    try:
        V1Cgroup.remove_orphans(own_v1)
        probe = V1Cgroup.create(own_v1, memory_bytes=1 << 30, processes=64)
    except OSError:
        probe = None
    if probe:
        where = ", ".join(str(d.parent) for d in probe.dirs.values())
        probe.remove()
        return Setup(LimitsBy.CGROUP_V1, where, f"not cgroup v2: {v2}")
    return Setup(LimitsBy.RLIMITS, "", f"not cgroup v2: {v2}; not cgroup v1: no writable "
                                       f"memory and pids hierarchies under {V1_ROOT}")


def create(setup, *, memory_bytes, processes):
    """A new run's cgroup with these limits (None: no limit of that kind), or None."""
    try:
        if setup.kind is LimitsBy.CGROUP_V2:
            return V2Cgroup.create(Path(setup.where), memory_bytes, processes)
        if setup.kind is LimitsBy.CGROUP_V1:
            return V1Cgroup.create(_own_v1(), memory_bytes, processes)
    except OSError:
        return None
    return None


# ---- cgroup v2 -------------------------------------------------------------------------------

def _v2_mount():
    """Where the unified hierarchy is mounted (/sys/fs/cgroup, or .../unified on a hybrid
    host), or None."""
    try:
        for line in Path("/proc/self/mountinfo").read_text().splitlines():
            left, _, right = line.partition(" - ")
            if right.split(" ", 1)[0] == "cgroup2":
                return Path(left.split()[4])
    except OSError:
        pass
    return None


def _own_v2():
    try:
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            if line.startswith("0::"):
                return line[3:]
    except OSError:
        pass
    return None


def _words(path):
    try:
        return set(path.read_text().split())
    except OSError:
        return set()


def _writable(folder):
    return all(os.access(p, os.W_OK) for p in (folder, folder / "cgroup.procs",
                                                folder / "cgroup.subtree_control"))


def _find_v2():
    """The folder runs' cgroups go in, or why there is none (a string)."""
    mount, own = _v2_mount(), _own_v2()
    if mount is None or own is None:
        return "no cgroup v2 hierarchy mounted"
    here = mount / own.lstrip("/")
    # Started by a grader that prepared its delegated cgroup: the parent hands down memory+pids.
    if here.name.startswith(GRADER_LEAF) and set(V2_NEEDED) <= _words(
            here.parent / "cgroup.subtree_control") and _writable(here.parent):
        V2Cgroup.remove_orphans(here.parent)
        return here.parent
    missing = [c for c in V2_NEEDED if c not in _words(here / "cgroup.controllers")]
    if missing:
        return (f"{', '.join(missing)} not among the controllers of our cgroup {here} (held by "
                f"cgroup v1, or not delegated)")
    if not _writable(here):
        return f"our cgroup {here} is not delegated to uid {os.geteuid()} (not writable)"
    others = {int(p) for p in _words(here / "cgroup.procs")} - {os.getpid()}
    if others:
        return (f"our cgroup {here} holds {len(others)} other processes (run the grader in a "
                f"cgroup of its own: systemd-run --user --scope -p Delegate=yes ceng2mi grade ...)")
    leaf = here / f"{GRADER_LEAF}{os.getpid()}"
    try:
        leaf.mkdir(exist_ok=True)
        _write(leaf / "cgroup.procs", os.getpid())
        wanted = [c for c in V2_NEEDED + V2_OPTIONAL if c in _words(here / "cgroup.controllers")]
        _write(here / "cgroup.subtree_control", " ".join(f"+{c}" for c in wanted))
    except OSError as e:
        return f"cannot hand memory and pids down in {here}: {e}"
    V2Cgroup.remove_orphans(here)
    return here


class V2Cgroup:
    """One run's cgroup in a delegated cgroup v2 subtree."""

    def __init__(self, path):
        self.path = path

    @classmethod
    def create(cls, base, memory_bytes, processes):
        cgroup = cls(base / f"ceng2mi-{os.getpid()}-{uuid.uuid4().hex[:12]}")
        cgroup.path.mkdir()
        try:
            if memory_bytes:
                _write(cgroup.path / "memory.max", memory_bytes)
                if (cgroup.path / "memory.swap.max").exists():
                    _write(cgroup.path / "memory.swap.max", 0)
            if processes:
                _write(cgroup.path / "pids.max", processes)
        except OSError:
            cgroup.remove()
            raise
        return cgroup

    @classmethod
    def remove_orphans(cls, base):
        for path in base.glob("ceng2mi-*"):
            if _creator_alive(path.name):
                continue
            if path.name.startswith(GRADER_LEAF):
                _rmdir(path, tries=1)  # a dead grader's leaf: empty once its workers are gone
            else:
                cls(path).remove()

    @property
    def procs_files(self):
        return [self.path / "cgroup.procs"]

    def pids(self):
        return {int(p) for p in _words(self.path / "cgroup.procs")}

    def kill(self):
        try:
            _write(self.path / "cgroup.kill", 1)  # the whole tree, at once (Linux 5.14)
        except OSError:
            pass
        _kill_until_empty(self.pids)

    def peak_memory(self):
        return _read_int(self.path / "memory.peak") or 0

    def cpu_s(self):
        usage = _keyed(self.path / "cpu.stat", "usage_usec")
        return None if usage is None else usage / 1e6

    def oom_killed(self):
        return (_keyed(self.path / "memory.events", "oom_kill") or 0) > 0

    def pids_max_hit(self):
        return (_keyed(self.path / "pids.events", "max") or 0) > 0

    def remove(self):
        self.kill()
        _rmdir(self.path)


# ---- cgroup v1 -------------------------------------------------------------------------------

def _own_v1():
    """{controller: path} of the cgroups this process is in (v1 lines of /proc/self/cgroup)."""
    own = {}
    try:
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            _, controllers, path = line.split(":", 2)
            for controller in controllers.split(","):
                own[controller] = path
    except (OSError, ValueError):
        pass
    return own


class V1Cgroup:
    """One run's cgroups (v1 memory, pids and, where mounted, cpuacct), nested in the grader's
    own."""

    def __init__(self, dirs):
        self.dirs = dirs

    @classmethod
    def remove_orphans(cls, own=None):
        """End what runs in, and remove, the cgroups of graders that died mid-run (a killed
        Dask worker): their names carry the creator's process id."""
        own = _own_v1() if own is None else own
        for controller in V1_CONTROLLERS:
            parent = V1_ROOT / controller / own.get(controller, "/").lstrip("/")
            for path in parent.glob("ceng2mi-*-*"):
                if not _creator_alive(path.name):
                    cls({controller: path}).remove()

    @classmethod
    def create(cls, own, memory_bytes, processes):
        name = f"ceng2mi-{os.getpid()}-{uuid.uuid4().hex[:12]}"
        cgroup = cls({})
        try:
            for controller in V1_CONTROLLERS:
                parent = V1_ROOT / controller / own.get(controller, "/").lstrip("/")
                if not (parent / "cgroup.procs").exists():
                    if controller in V1_OPTIONAL:
                        continue
                    cgroup.remove()
                    return None
                path = parent / name
                path.mkdir()
                cgroup.dirs[controller] = path
            if memory_bytes:
                _write(cgroup.dirs["memory"] / "memory.limit_in_bytes", memory_bytes)
                swap = cgroup.dirs["memory"] / "memory.memsw.limit_in_bytes"
                if swap.exists():
                    _write(swap, memory_bytes)
            if processes:
                _write(cgroup.dirs["pids"] / "pids.max", processes)
        except OSError:
            cgroup.remove()
            return None
        return cgroup

    @property
    def procs_files(self):
        return [d / "cgroup.procs" for d in self.dirs.values()]

    def pids(self):
        found = set()
        for path in self.procs_files:
            found.update(int(p) for p in _words(path))
        return found

    def kill(self):
        _kill_until_empty(self.pids)

    def peak_memory(self):
        """Peak memory of the whole tree in bytes (page cache included), or 0."""
        return _read_int(self.dirs.get("memory", Path("/-")) / "memory.max_usage_in_bytes") or 0

    def cpu_s(self):
        """CPU time of the whole tree (rusage misses what bwrap's pid 1 reaped), or None."""
        usage = _read_int(self.dirs.get("cpuacct", Path("/-")) / "cpuacct.usage")
        return None if usage is None else usage / 1e9

    def oom_killed(self):
        path = self.dirs.get("memory", Path("/-")) / "memory.oom_control"
        return (_keyed(path, "oom_kill") or 0) > 0

    def pids_max_hit(self):
        return (_keyed(self.dirs.get("pids", Path("/-")) / "pids.events", "max") or 0) > 0

    def remove(self):
        self.kill()
        for path in self.dirs.values():
            _rmdir(path)
        self.dirs = {}


# ---- shared ----------------------------------------------------------------------------------

def _creator_alive(name):
    """Whether the grader named in ceng2mi-PID-UUID or ceng2mi-grader-PID still runs (True
    where that cannot be told)."""
    parts = name.split("-")
    try:
        os.kill(int(parts[2] if name.startswith(GRADER_LEAF) else parts[1]), 0)
    except ProcessLookupError:
        return False
    except (ValueError, IndexError, PermissionError):
        return True
    return True


def _kill_until_empty(pids):
    """SIGKILL everything in the cgroup until it is empty (a fork bomb is capped by pids.max)."""
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        found = pids()
        if not found:
            return
        for pid in found:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.002)


def _rmdir(path, tries=200):
    for _ in range(tries):  # the kernel releases a cgroup a moment after its last task
        try:
            path.rmdir()
            return
        except FileNotFoundError:
            return
        except OSError:
            time.sleep(0.005)


def _write(path, value):
    with open(path, "w") as f:
        f.write(str(value))


def _read_int(path):
    try:
        return int(path.read_text())
    except (OSError, ValueError):
        return None


def _keyed(path, key):
    """The number after ``key`` in a flat-keyed cgroup file, or None."""
    try:
        text = path.read_text()
    except OSError:
        return None
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[0] == key:
            return int(parts[1])
    return None
