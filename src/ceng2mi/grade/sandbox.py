"""Run untrusted code (a student's ``make`` or ``Raytracer``) contained and limited.

With bubblewrap (``bwrap``) the program sees a read-only system (``/usr`` and its links, the
loader's files of ``/etc``), a private ``/tmp``, ``/proc`` and ``/dev``, its scratch folder at
``/sub`` (the only writable path) and the read-only paths it was given: nothing else of the
machine, no network, no other process. Run by root, it is uid 65534 ("nobody") on the host too,
so RLIMIT_NPROC binds and root's files stay closed to it. A cgroup (v1 memory and pids
controllers, nested in the grader's own cgroups, where they are writable) caps memory and
processes and ends the whole tree; rlimits cap CPU time and file size (and memory and processes
where there is no cgroup). ``enabled=False`` drops bubblewrap and the uid change, for people
who trust the code: the limits and the kill of the whole process group stay.
"""

import os
import shlex
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from ..scene.errors import UserError
from .unpack import read_output

GiB = 1 << 30
SANDBOX_DIR = "/sub"  # where the scratch folder appears inside the sandbox
NOBODY = 65534
KEEP_OUTPUT = 256 * 1024  # bytes of stdout/stderr kept: the end, where the error is
SYSTEM_LINKS = ("/bin", "/sbin", "/lib", "/lib32", "/lib64", "/libx32")
# What the loader, g++ and make need of /etc; nothing else of it (no passwd, hosts, ssh, ...).
ETC_PATHS = ("/etc/ld.so.cache", "/etc/ld.so.conf", "/etc/ld.so.conf.d", "/etc/alternatives")
SANDBOX_PATH = "/usr/local/bin:/usr/bin:/bin"


@dataclass
class Limits:
    """What one build or run may use; None = no limit of that kind."""

    wall_s: float = 900.0  # the assignment's 15 minutes per input
    cpu_s: float = None
    memory_bytes: int = 4 * GiB
    processes: int = 512  # threads count too
    file_bytes: int = 1 * GiB  # per file written


@dataclass
class RunResult:
    """How a sandboxed command ended."""

    returncode: int  # negative: killed by that signal (as subprocess reports it)
    wall_s: float
    cpu_s: float
    stdout: bytes  # the last KEEP_OUTPUT bytes
    stderr: bytes
    limit: str = None  # "wall time", "cpu time", "memory", "file size", "processes" or None
    max_rss_bytes: int = 0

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
        self.use_cgroups = cgroups and _Cgroup.available()
        self._as_root = os.geteuid() == 0
        self._tools = {name: shutil.which(name) for name in ("prlimit", "bwrap", "setpriv")}
        if not self._tools["prlimit"]:
            raise UserError("prlimit (util-linux) not found: it sets the sandbox's limits")
        if enabled:
            problem = _bwrap_problem(self)
            if problem:
                raise UserError(
                    f"the sandbox cannot run: {problem}. Install bubblewrap (Debian: "
                    "apt-get install bubblewrap), or pass --no-sandbox to run the submissions "
                    "unsandboxed, only if you trust their code")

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
        cgroup = _Cgroup.create(self.limits) if self.use_cgroups else None
        try:
            with tempfile.TemporaryDirectory(prefix="ceng2mi-sandbox-") as logs:
                # The logs live outside the scratch folder, as regular files: RLIMIT_FSIZE
                # caps what a chatty program can write to them.
                out_path, err_path = Path(logs) / "stdout", Path(logs) / "stderr"
                with open(out_path, "wb") as out, open(err_path, "wb") as err:
                    result = self._run(self._command(argv, workdir, readonly, cgroup),
                                       workdir, cgroup, out, out if stderr_to_stdout else err,
                                       self.limits.wall_s if wall_s is None else wall_s)
                result.stdout = _tail_bytes(out_path)
                result.stderr = b"" if stderr_to_stdout else _tail_bytes(err_path)
            result.limit = _limit_hit(result, self.limits, cgroup)
            return result
        finally:
            if cgroup:
                cgroup.remove()

    def read_output(self, root, relative):
        """What a run wrote at ``root/relative``: a regular file reached through no link, at
        most the file-size limit (SubmissionError otherwise)."""
        return read_output(root, relative, max_bytes=self.limits.file_bytes or 16 * GiB)

    def _run(self, cmd, workdir, cgroup, out, err, wall_s):
        env = ({"PATH": SANDBOX_PATH, "HOME": "/tmp", "TMPDIR": "/tmp", "LANG": "C.UTF-8"}
               if self.enabled else
               {"PATH": os.environ.get("PATH", SANDBOX_PATH), "HOME": str(workdir),
                "LANG": "C.UTF-8"})
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=workdir, env=env, stdin=subprocess.DEVNULL,
                                stdout=out, stderr=err, start_new_session=True)
        lock, state = threading.Lock(), {"exited": False, "timed_out": False}

        def wall_limit():
            with lock:
                if not state["exited"]:
                    state["timed_out"] = True
                    _kill_all(proc.pid, cgroup)

        timer = threading.Timer(wall_s, wall_limit) if wall_s else None
        if timer:
            timer.daemon = True
            timer.start()
        try:
            # Wait without reaping first, so the timer never signals a reused process id.
            os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOWAIT)
            with lock:
                state["exited"] = True
        finally:
            if timer:
                timer.cancel()
            # Whatever it left behind (a background job, a daemon that left the group) ends
            # with it; on Ctrl-C this ends the run itself.
            _kill_all(proc.pid, cgroup)
            _, status, usage = os.wait4(proc.pid, 0)
            proc.returncode = os.waitstatus_to_exitcode(status)
        code = proc.returncode
        if self.enabled and code > 128 and not state["timed_out"]:
            code = 128 - code  # bwrap reports a command killed by signal N as 128 + N
        return RunResult(returncode=code, wall_s=time.perf_counter() - start,
                         cpu_s=usage.ru_utime + usage.ru_stime, stdout=b"", stderr=b"",
                         limit="wall time" if state["timed_out"] else None,
                         max_rss_bytes=usage.ru_maxrss * 1024)

    def _command(self, argv, workdir, readonly, cgroup):
        limits = self.limits
        cmd = [self._tools["prlimit"], "--core=0"]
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
            cmd += [self._tools["bwrap"], *self._bwrap_args(workdir, readonly), "--"]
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
        args += ["--proc", "/proc", "--dev", "/dev", "--perms", "1777", "--tmpfs", "/tmp",
                 "--bind", str(workdir), SANDBOX_DIR]
        made = {"/", "/tmp", SANDBOX_DIR}
        for path in readonly:
            path = Path(path).resolve()
            for parent in reversed(path.parents):
                if str(parent) not in made:
                    args += ["--perms", "0755", "--dir", str(parent)]
                    made.add(str(parent))
            args += ["--ro-bind", str(path), str(path)]
        return args + ["--chdir", SANDBOX_DIR]


class _Cgroup:
    """One run's cgroups (v1 memory and pids), nested in the grader's own."""

    ROOT = Path("/sys/fs/cgroup")
    CONTROLLERS = ("memory", "pids")
    _works = None

    def __init__(self, dirs):
        self.dirs = dirs

    @classmethod
    def available(cls):
        if cls._works is None:
            cgroup = cls.create(Limits())
            cls._works = cgroup is not None
            if cgroup:
                cgroup.remove()
        return cls._works

    @classmethod
    def create(cls, limits):
        own = _own_cgroups()
        name = f"ceng2mi-{os.getpid()}-{uuid.uuid4().hex[:12]}"
        cgroup = cls({})
        try:
            for controller in cls.CONTROLLERS:
                parent = cls.ROOT / controller / own.get(controller, "/").lstrip("/")
                if not (parent / "cgroup.procs").exists():
                    return None
                path = parent / name
                path.mkdir()
                cgroup.dirs[controller] = path
            if limits.memory_bytes:
                _write(cgroup.dirs["memory"] / "memory.limit_in_bytes", limits.memory_bytes)
                swap = cgroup.dirs["memory"] / "memory.memsw.limit_in_bytes"
                if swap.exists():
                    _write(swap, limits.memory_bytes)
            if limits.processes:
                _write(cgroup.dirs["pids"] / "pids.max", limits.processes)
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
            try:
                found.update(int(p) for p in path.read_text().split())
            except OSError:
                pass
        return found

    def kill(self):
        """SIGKILL everything in it, until it is empty (a fork bomb is capped by pids.max)."""
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            pids = self.pids()
            if not pids:
                return
            for pid in pids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.002)

    def counter(self, controller, filename, key):
        try:
            text = (self.dirs[controller] / filename).read_text()
        except (KeyError, OSError):
            return 0
        for line in text.splitlines():
            parts = line.split()
            if len(parts) == 2 and parts[0] == key:
                return int(parts[1])
        return 0

    def remove(self):
        self.kill()
        for path in self.dirs.values():
            for _ in range(200):  # the kernel releases a cgroup a moment after its last task
                try:
                    path.rmdir()
                    break
                except FileNotFoundError:
                    break
                except OSError:
                    time.sleep(0.005)
        self.dirs = {}


def _own_cgroups():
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


def _write(path, value):
    with open(path, "w") as f:
        f.write(str(value))


def _kill_all(pgid, cgroup):
    """End the whole tree: its process group (bwrap's pid namespace goes with bwrap) and
    everything in its cgroup (a process that left the group)."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    if cgroup:
        cgroup.kill()


def _limit_hit(result, limits, cgroup):
    """The limit that ended the run, or None."""
    sig = -result.returncode if result.returncode is not None and result.returncode < 0 else 0
    if cgroup and cgroup.counter("memory", "memory.oom_control", "oom_kill") > 0:
        return "memory"
    if sig == signal.SIGABRT and b"std::bad_alloc" in result.stderr[-4096:]:
        return "memory"  # C++'s way to say an allocation failed (RLIMIT_AS, or too big)
    processes_hit = cgroup and cgroup.counter("pids", "pids.events", "max") > 0
    if result.limit == "wall time":
        # A fork bomb spins at the process limit until the wall limit ends it.
        return "processes" if processes_hit else "wall time"
    if sig == signal.SIGXCPU or (limits.cpu_s and sig == signal.SIGKILL
                                 and result.cpu_s >= limits.cpu_s):
        return "cpu time"
    if sig == signal.SIGXFSZ:
        return "file size"
    if processes_hit and result.returncode != 0:
        return "processes"
    return None


def _tail_bytes(path, keep=KEEP_OUTPUT):
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - keep))
        return f.read()


def _chown_tree(root, uid):
    """Give the scratch folder to the sandbox's user (links are changed, never followed)."""
    os.lchown(root, uid, uid)
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            os.lchown(os.path.join(folder, name), uid, uid)


_BWRAP_CHECKED = {}


def _bwrap_problem(sandbox):
    """Why bwrap cannot run here (one line), or None; tried once per process."""
    key = sandbox._as_root
    if key not in _BWRAP_CHECKED:
        if not sandbox._tools["bwrap"]:
            _BWRAP_CHECKED[key] = "bubblewrap (bwrap) is not installed"
        elif sandbox._as_root and not sandbox._tools["setpriv"]:
            _BWRAP_CHECKED[key] = "setpriv (util-linux) is not installed"
        else:
            with tempfile.TemporaryDirectory(prefix="ceng2mi-sandbox-check-") as scratch:
                result = sandbox.run(["/bin/true"], scratch, wall_s=30.0)
            if result.returncode == 0:
                _BWRAP_CHECKED[key] = None
            else:
                lines = (result.stderr or result.stdout).decode(errors="replace").splitlines()
                _BWRAP_CHECKED[key] = ("bwrap fails: "
                                       + (lines[-1].strip() if lines else result.describe()))
    return _BWRAP_CHECKED[key]
