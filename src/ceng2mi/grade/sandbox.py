"""Run untrusted code (a student's ``make`` or ``Raytracer``) contained and limited.

With bubblewrap (``bwrap``) the program sees a read-only system (``/usr`` and its links, the
loader's files of ``/etc``), a private ``/tmp``, ``/proc`` and ``/dev``, its scratch folder at
``/sub`` (the only writable path) and the read-only paths it was given: nothing else of the
machine, no network, no other process. Run by root, it is uid 65534 ("nobody") on the host too,
so RLIMIT_NPROC binds and root's files stay closed to it. A cgroup (v2 in a subtree
delegated to the grader, else v1 nested in the grader's own: grade.cgroups) caps memory and
processes and ends the whole tree; rlimits cap CPU time and file size (and memory and processes
where there is no cgroup). ``enabled=False`` drops bubblewrap and the uid change, for people
who trust the code: the limits and the kill of the whole process group stay.

Constructing a Sandbox starts nothing: ``Sandbox.probe()`` finds out, once per process, whether
bwrap runs here and what holds the limits (cgroups.find: cgroup v2, cgroup v1 or rlimits only);
a Sandbox's first run asks it where the grader has not.
"""

import os
import platform
import re
import select
import shlex
import shutil
import signal
import struct
import subprocess
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from ..scene.errors import UserError
from .cgroups import LimitsBy, Setup, create as create_cgroup, find as find_cgroups
from .unpack import read_output

GiB = 1 << 30
SANDBOX_DIR = "/sub"  # where the scratch folder appears inside the sandbox
NOBODY = 65534
KEEP_OUTPUT = 256 * 1024  # bytes of stdout/stderr kept: the end, where the error is
SYSTEM_LINKS = ("/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32")
# What the loader, g++ and make need of /etc; nothing else of it (no passwd, hosts, ssh, ...).
ETC_PATHS = ("/etc/ld.so.cache", "/etc/ld.so.conf", "/etc/ld.so.conf.d", "/etc/alternatives")
SANDBOX_PATH = "/usr/local/bin:/usr/bin:/bin"
DISK_CHECK_S = 0.25  # how often a run's disk is checked for free space
_SIGNAL_NUMBERS = {int(s) for s in signal.valid_signals()}


def _seccomp_no_user_namespaces():
    """A classic-BPF seccomp filter (as Flatpak's): unshare/clone with CLONE_NEWUSER fail with
    EPERM, clone3 with ENOSYS (its flags are out of the filter's reach; glibc falls back to
    clone), x32 system calls with EPERM. A new user namespace would give the program every
    capability inside it: kernel attack surface it has no use for."""
    ld, jeq, jge, jset, ret = 0x20, 0x15, 0x35, 0x45, 0x06
    allow, eperm, enosys = 0x7FFF0000, 0x00050000 | 1, 0x00050000 | 38
    program = [
        (ld, 0, 0, 4),                  # 0: arch
        (jeq, 0, 7, 0xC000003E),        # 1: x86_64, else allow (9): other arches unfiltered
        (ld, 0, 0, 0),                  # 2: system call number
        (jge, 6, 0, 0x40000000),        # 3: x32 -> EPERM (10)
        (jeq, 6, 0, 435),               # 4: clone3 -> ENOSYS (11)
        (jeq, 1, 0, 272),               # 5: unshare -> check flags (7)
        (jeq, 0, 2, 56),                # 6: clone -> check flags (7), else allow (9)
        (ld, 0, 0, 16),                 # 7: flags (args[0], low 32 bits)
        (jset, 1, 0, 0x10000000),       # 8: CLONE_NEWUSER -> EPERM (10)
        (ret, 0, 0, allow),             # 9
        (ret, 0, 0, eperm),             # 10
        (ret, 0, 0, enosys),            # 11
    ]
    return b"".join(struct.pack("<HBBI", *insn) for insn in program)


SECCOMP_FILTER = _seccomp_no_user_namespaces() if platform.machine() == "x86_64" else None


@dataclass
class Limits:
    """What one build or run may use; None = no limit of that kind."""

    wall_s: float = 900.0  # the assignment's 15 minutes per input
    cpu_s: float = None
    memory_bytes: int = 4 * GiB
    processes: int = 512  # threads count too
    file_bytes: int = 1 * GiB  # per file written
    disk_free_bytes: int = 1 * GiB  # stop a run that leaves less free on its folder's disk


@dataclass
class RunResult:
    """How a sandboxed command ended."""

    returncode: int  # negative: killed by that signal (as subprocess reports it)
    wall_s: float
    cpu_s: float
    stdout: bytes  # the last KEEP_OUTPUT bytes
    stderr: bytes
    limit: str = None  # "wall time", "cpu time", "memory", "file size", "processes",
    #                    "disk space" or None
    max_rss_bytes: int = 0  # peak memory: the memory cgroup's, else the largest process's

    @property
    def signal(self):
        """The signal that killed it ("SIGSEGV"), or None."""
        if self.returncode is None or self.returncode >= 0:
            return None
        try:
            return signal.Signals(-self.returncode).name
        except ValueError:
            return f"signal {-self.returncode}"

    @property
    def ok(self):
        return self.returncode == 0 and self.limit is None

    def describe(self):
        """One line: how it ended."""
        if self.limit:
            return f"stopped at the {self.limit} limit"
        if self.signal:
            return f"crashed: killed by {self.signal}"
        return f"exit status {self.returncode}"


class Sandbox:
    """Runs commands in a scratch folder under ``limits``; see the module's docstring."""

    def __init__(self, limits=None, *, enabled=True, cgroups=True):
        self.limits = limits or Limits()
        self.enabled = enabled
        self.cgroups = cgroups
        self._as_root = os.geteuid() == 0
        self._probe = None

    @classmethod
    def probe(cls, *, enabled=True, cgroups=True):
        """What this machine gives a sandbox (a Probe), found once per process: UserError,
        saying why, where it cannot run. It may remove dead graders' cgroups, and on a
        delegated cgroup v2 subtree move this process into a leaf of it (cgroups.find)."""
        tools = {name: shutil.which(name) for name in ("prlimit", "bwrap", "setpriv")}
        key = (enabled, cgroups, *tools.values())
        if key not in _PROBES:
            if not tools["prlimit"]:
                raise UserError("prlimit (util-linux) not found: it sets the sandbox's limits")
            setup = (find_cgroups() if cgroups else
                     Setup(LimitsBy.RLIMITS, "", "cgroups not asked for"))
            found = Probe(setup=setup, tools=tools, bwrap_problem=None)
            if enabled:
                found = Probe(setup=setup, tools=tools, bwrap_problem=_bwrap_problem(found))
            _PROBES[key] = found
        found = _PROBES[key]
        if found.bwrap_problem:
            raise UserError(
                f"the sandbox cannot run: {found.bwrap_problem}. Install bubblewrap (Debian: "
                "apt-get install bubblewrap), or pass --no-sandbox to run the submissions "
                "unsandboxed, only if you trust their code")
        return found

    @property
    def found(self):
        """This machine's Probe (probed on first use)."""
        if self._probe is None:
            self._probe = Sandbox.probe(enabled=self.enabled, cgroups=self.cgroups)
        return self._probe

    @property
    def use_cgroups(self):
        return self.found.setup.kind is not LimitsBy.RLIMITS

    @property
    def _tools(self):
        return self.found.tools

    def run(self, argv, workdir, *, readonly=(), stderr_to_stdout=False, wall_s=None):
        """Run ``argv`` in ``workdir`` (seen as /sub, the only writable path; ``readonly``
        paths appear read-only at their own paths) and return a RunResult. ``wall_s``
        replaces the limits' wall time for this run."""
        workdir = Path(workdir).resolve()
        if not workdir.is_dir():
            raise FileNotFoundError(f"scratch folder {workdir} does not exist")
        if self.enabled and self._as_root:
            _chown_tree(workdir, NOBODY)
            # bwrap's root has no CAP_DAC_OVERRIDE left when it enters the folder.
            workdir.chmod(workdir.stat().st_mode | 0o111)
        cgroup = (create_cgroup(self.found.setup, memory_bytes=self.limits.memory_bytes,
                                processes=self.limits.processes)
                  if self.use_cgroups else None)
        try:
            # The logs live outside the scratch folder, as (unnamed) regular files:
            # RLIMIT_FSIZE caps what a chatty program can write to them.
            with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
                result = self._run(argv, workdir, readonly, cgroup, out,
                                   out if stderr_to_stdout else err,
                                   self.limits.wall_s if wall_s is None else wall_s)
                result.stdout = _tail_bytes(out)
                result.stderr = b"" if stderr_to_stdout else _tail_bytes(err)
            if cgroup:
                # The whole tree's figures (rusage misses what bwrap's pid 1 reaped).
                result.cpu_s = cgroup.cpu_s() if cgroup.cpu_s() is not None else result.cpu_s
                result.max_rss_bytes = cgroup.peak_memory() or result.max_rss_bytes
            result.limit = _limit_hit(result, self.limits, cgroup)
            return result
        finally:
            if cgroup:
                cgroup.remove()

    def read_output(self, root, relative):
        """What a run wrote at ``root/relative``: a regular file reached through no link, at
        most the file-size limit (SubmissionError otherwise)."""
        return read_output(root, relative, max_bytes=self.limits.file_bytes or 16 * GiB)

    def _run(self, argv, workdir, readonly, cgroup, out, err, wall_s):
        env = ({"PATH": SANDBOX_PATH, "HOME": "/tmp", "TMPDIR": "/tmp", "LANG": "C.UTF-8"}
               if self.enabled else
               {"PATH": os.environ.get("PATH", SANDBOX_PATH), "HOME": str(workdir),
                "LANG": "C.UTF-8"})
        start = time.perf_counter()
        info_r, info_w = os.pipe()  # bwrap writes its pid 1's host pid there, at the start
        os.set_blocking(info_r, False)
        seccomp = None
        if self.enabled and SECCOMP_FILTER:
            seccomp = os.memfd_create("ceng2mi-seccomp")
            os.write(seccomp, SECCOMP_FILTER)
            os.lseek(seccomp, 0, os.SEEK_SET)
        cmd = self._command(argv, workdir, readonly, cgroup, info_w, seccomp)
        try:
            proc = subprocess.Popen(cmd, cwd=workdir, env=env, stdin=subprocess.DEVNULL,
                                    stdout=out, stderr=err, start_new_session=True,
                                    pass_fds=[fd for fd in (info_w, seccomp) if fd is not None]
                                    if self.enabled else ())
        finally:
            os.close(info_w)
            if seccomp is not None:
                os.close(seccomp)
        stopped = None
        try:
            # A pidfd turns readable when the process ends, and names that process only:
            # no thread, and no signal ever reaches a reused process id.
            pidfd = os.pidfd_open(proc.pid)
            try:
                stopped = self._watch(pidfd, workdir, start, wall_s)
            finally:
                os.close(pidfd)
        finally:
            # Whatever it left behind (a background job, a daemon that left the group) ends
            # with it; on timeout or Ctrl-C this ends the run itself.
            _kill_all(proc.pid, cgroup)
            _, status, usage = os.wait4(proc.pid, 0)
            proc.returncode = os.waitstatus_to_exitcode(status)
            with os.fdopen(info_r, "rb") as info:
                try:
                    _wait_namespace_gone(info.read() or b"")
                except BlockingIOError:
                    pass
        code = proc.returncode
        if self.enabled and not stopped and code - 128 in _SIGNAL_NUMBERS:
            # bwrap reports a command killed by signal N as 128 + N (main's `return -1`,
            # 255, is no signal and stays).
            code = 128 - code
        return RunResult(returncode=code, wall_s=time.perf_counter() - start,
                         cpu_s=usage.ru_utime + usage.ru_stime, stdout=b"", stderr=b"",
                         limit=stopped,
                         max_rss_bytes=usage.ru_maxrss * 1024)

    def _watch(self, pidfd, workdir, start, wall_s):
        """Wait for the process to end; None, or the limit that stops it first: "wall time",
        or "disk space" (many files, each under the size limit, can still fill a disk)."""
        deadline = start + wall_s if wall_s else None
        while True:
            step = DISK_CHECK_S if self.limits.disk_free_bytes else None
            if deadline is not None:
                left = max(0.0, deadline - time.perf_counter())
                step = left if step is None else min(step, left)
            if _wait_readable(pidfd, step):
                return None
            if deadline is not None and time.perf_counter() >= deadline:
                return "wall time"
            if (self.limits.disk_free_bytes
                    and shutil.disk_usage(workdir).free < self.limits.disk_free_bytes):
                return "disk space"

    def _command(self, argv, workdir, readonly, cgroup, info_fd, seccomp_fd):
        limits = self.limits
        # Killed with the grader (a Dask worker killed mid-job): bwrap then takes its pid
        # namespace with it.
        setpriv = self._tools["setpriv"]
        cmd = [setpriv, "--pdeathsig", "KILL", "--"] if setpriv else []
        cmd += [self._tools["prlimit"], "--core=0"]
        if limits.cpu_s:
            # SIGXCPU at the limit, SIGKILL a second later for a program that ignores it.
            soft = max(1, int(limits.cpu_s + 0.999))
            cmd.append(f"--cpu={soft}:{soft + 1}")
        if limits.file_bytes:
            cmd.append(f"--fsize={limits.file_bytes}")
        if limits.memory_bytes and not cgroup:
            cmd.append(f"--as={limits.memory_bytes}")
        if limits.processes and not cgroup:
            cmd.append(f"--nproc={limits.processes}")
        cmd.append("--")
        if self.enabled:
            cmd += [self._tools["bwrap"], "--info-fd", str(info_fd)]
            if seccomp_fd is not None:
                cmd += ["--add-seccomp-fd", str(seccomp_fd)]
            cmd += [*self._bwrap_args(workdir, readonly), "--"]
            if self._as_root:
                cmd += [self._tools["setpriv"], f"--reuid={NOBODY}", f"--regid={NOBODY}",
                        "--clear-groups", "--inh-caps=-all", "--bounding-set=-all", "--"]
        cmd += [str(a) for a in argv]
        if cgroup:
            # The shell joins the cgroups before anything starts, then becomes the command.
            joins = " && ".join(f"echo $$ > {shlex.quote(str(p))}" for p in cgroup.procs_files)
            cmd = ["/bin/sh", "-c", f'{joins} && exec "$@"', "sh", *cmd]
        return cmd

    def _bwrap_args(self, workdir, readonly):
        args = ["--unshare-net", "--unshare-pid", "--unshare-ipc", "--unshare-uts",
                "--unshare-cgroup-try", "--hostname", "sandbox", "--die-with-parent",
                "--new-session"]
        if self._as_root:
            # Root's bwrap keeps only what setpriv needs to become nobody, then drops it.
            args += ["--cap-drop", "ALL", "--cap-add", "CAP_SETUID", "--cap-add", "CAP_SETGID",
                     "--cap-add", "CAP_SETPCAP"]
        else:
            args += ["--unshare-user", "--disable-userns"]
        args += ["--ro-bind", "/usr", "/usr"]
        for path in SYSTEM_LINKS:
            if os.path.islink(path):
                args += ["--symlink", os.readlink(path), path]
            elif os.path.isdir(path):
                args += ["--ro-bind", path, path]
        args += ["--perms", "0755", "--dir", "/etc"]
        for path in ETC_PATHS:
            args += ["--ro-bind-try", path, path]
        args += ["--proc", "/proc", "--dev", "/dev", "--perms", "1777"]
        if self.limits.memory_bytes:
            # tmpfs lives in memory: at most the memory limit (the cgroup charges it too).
            args += ["--size", str(self.limits.memory_bytes)]
        args += ["--tmpfs", "/tmp", "--bind", str(workdir), SANDBOX_DIR]
        made = {"/", "/tmp", SANDBOX_DIR}
        for path in readonly:
            path = Path(path).resolve()
            for parent in reversed(path.parents):
                if str(parent) not in made:
                    args += ["--perms", "0755", "--dir", str(parent)]
                    made.add(str(parent))
            args += ["--ro-bind", str(path), str(path)]
        return args + ["--chdir", SANDBOX_DIR]


def _kill_all(pgid, cgroup):
    """End the whole tree: its process group (bwrap's pid namespace goes with bwrap) and
    everything in its cgroup (a process that left the group)."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    if cgroup:
        cgroup.kill()


def _wait_namespace_gone(info):
    """Wait until bwrap's pid 1 has ended: the kernel ends every process of a pid namespace
    before its pid 1, so then the whole tree is gone (a killed bwrap returns before that)."""
    match = re.search(rb'"child-pid"\s*:\s*(\d+)', info)
    if not match:
        return
    try:
        pidfd = os.pidfd_open(int(match.group(1)))
    except ProcessLookupError:
        return
    try:
        _wait_readable(pidfd, 10.0)
    finally:
        os.close(pidfd)


def _wait_readable(fd, timeout_s):
    """True when ``fd`` turned readable within ``timeout_s`` (None: no limit)."""
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    return bool(poller.poll(None if timeout_s is None else timeout_s * 1000))


def _limit_hit(result, limits, cgroup):
    """The limit that ended the run, or None."""
    sig = -result.returncode if result.returncode is not None and result.returncode < 0 else 0
    if cgroup and cgroup.oom_killed():
        return "memory"
    if sig == signal.SIGABRT and b"std::bad_alloc" in result.stderr[-4096:]:
        return "memory"  # C++'s way to say an allocation failed (RLIMIT_AS, or too big)
    processes_hit = cgroup and cgroup.pids_max_hit()
    if result.limit == "wall time":
        # A fork bomb spins at the process limit until the wall limit ends it.
        return "processes" if processes_hit else "wall time"
    if result.limit:
        return result.limit
    if sig == signal.SIGXCPU or (limits.cpu_s and sig == signal.SIGKILL
                                 and result.cpu_s >= 0.9 * limits.cpu_s):
        return "cpu time"
    if sig == signal.SIGXFSZ:
        return "file size"
    if processes_hit and result.returncode != 0:
        return "processes"
    return None


def _tail_bytes(f, keep=KEEP_OUTPUT):
    f.seek(0, os.SEEK_END)
    f.seek(max(0, f.tell() - keep))
    return f.read()


def _chown_tree(root, uid):
    """Give the scratch folder to the sandbox's user (links are changed, never followed)."""
    os.lchown(root, uid, uid)
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            os.lchown(os.path.join(folder, name), uid, uid)


_PROBES = {}


@dataclass(frozen=True)
class Probe:
    """What this machine gives the sandbox: what holds the limits, the tools, and why bwrap
    cannot run (None: it can)."""

    setup: Setup
    tools: dict
    bwrap_problem: str = None

    @property
    def limits_by(self):
        return self.setup.kind

    def describe(self):
        """The start-up line: which limits hold, and how."""
        return f"sandbox limits: {self.setup.describe()}"


def _bwrap_problem(found):
    """Why bwrap cannot run here (one line), or None: tried with /bin/true."""
    bwrap = found.tools["bwrap"]
    if not bwrap:
        return "bubblewrap (bwrap) is not installed"
    if os.geteuid() == 0 and not found.tools["setpriv"]:
        return "setpriv (util-linux) is not installed"
    sandbox = Sandbox(Limits())
    sandbox._probe = found
    with tempfile.TemporaryDirectory(prefix="ceng2mi-sandbox-check-") as scratch:
        result = sandbox.run(["/bin/true"], scratch, wall_s=30.0)
    if result.returncode == 0:
        return None
    lines = (result.stderr or result.stdout).decode(errors="replace").splitlines()
    return "bwrap fails: " + (lines[-1].strip() if lines else result.describe())
