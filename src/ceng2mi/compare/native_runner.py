"""Run a native tracer the way the assignment grades it, and pick up the image it wrote.

The assignment copies the scene as ``input.txt`` into the program's folder, runs
``./Raytracer input.txt`` there with 15 minutes per input, and reads ``output.ppm``. Student
tracers often write another name (``output0.ppm``, a name taken from the input, ...), so the
image is ``output.ppm`` when it exists, else the one PPM file the run created.
"""

import os
import shutil
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ..imageio import read_ppm_file

DEFAULT_TIMEOUT_S = 15 * 60
TAIL_LINES = 20
TAIL_CHARS = 4000


@dataclass
class NativeRun:
    """What one run gave: an image, or ``failure`` saying why there is none to compare."""

    image: object  # HxWx3 uint8 array (clamped to 0..255), or None
    wall_s: float
    failure: str = None  # None when the run succeeded and its image was read
    output_name: str = None  # the file the image came from, relative to the run folder
    returncode: int = None
    timed_out: bool = False
    stderr_tail: str = ""
    stdout_tail: str = ""
    ppm: object = None  # imageio.PpmFile: what the file held (values above maxval, ...)

    @property
    def ok(self):
        return self.failure is None

    def to_dict(self):
        return {
            "wall_s": self.wall_s,
            "failure": self.failure,
            "output_file": self.output_name,
            "returncode": self.returncode,
            "timed_out": self.timed_out,
            "stderr_tail": self.stderr_tail,
            "stdout_tail": self.stdout_tail,
            "output_file_values": self.ppm.to_json() if self.ppm else None,
        }


def run_native(exe, scene, timeout_s=DEFAULT_TIMEOUT_S, sandbox=None):
    """Run ``exe input.txt`` in a fresh temporary folder holding a copy of ``scene``.

    With ``sandbox`` (a ``ceng2mi.grade.sandbox.Sandbox``) the tracer runs inside it: it sees
    that folder and itself (read-only) only, and its image is read back only as a regular file
    under the sandbox's file-size limit."""
    exe = Path(exe).resolve()
    with tempfile.TemporaryDirectory(prefix="ceng2mi-native-",
                                     ignore_cleanup_errors=True) as root:
        # The logs live beside the run folder, not in it, so the folder holds only what the
        # tracer wrote (the one-PPM rule looks at everything in it).
        work = Path(root) / "run"
        work.mkdir()
        shutil.copyfile(scene, work / "input.txt")
        if sandbox is None:
            run = _run_here(exe, work, Path(root), timeout_s)
            read = read_ppm_file
        else:
            run = _run_sandboxed(sandbox, exe, work, timeout_s)
            read = lambda path: read_ppm_file(sandbox.read_output(work, path.relative_to(work)))
        if run.failure or run.timed_out:
            return run
        image_path, problem = _find_image(work, links=sandbox is not None)
        if run.returncode != 0:
            run.failure = _exit_text(run.returncode)
            if image_path is not None:
                run.failure += f" (after writing {image_path.relative_to(work)})"
            return run
        if problem:
            run.failure = problem
            return run
        run.output_name = str(image_path.relative_to(work))
        try:
            run.ppm = read(image_path)
            run.image = run.ppm.pixels
        except (ValueError, OSError) as e:
            run.failure = f"{run.output_name} is not a readable PPM: {e}"
        return run


def _run_here(exe, work, logs, timeout_s):
    out_log, err_log = logs / "stdout", logs / "stderr"
    with open(out_log, "wb") as out, open(err_log, "wb") as err:
        start = time.perf_counter()
        try:
            proc = subprocess.Popen([str(exe), "input.txt"], cwd=work,
                                    stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                    start_new_session=True)
        except OSError as e:
            return NativeRun(None, 0.0, failure=f"cannot run {exe}: {e.strerror or e}")
        timed_out = False
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:
            # Its own session: this ends the tracer and anything it started (a wrapper
            # script's child, a forgotten background job), on timeout or Ctrl-C.
            _kill_group(proc.pid)
            proc.wait()
            _wait_group_gone(proc.pid)
        wall_s = time.perf_counter() - start
    run = NativeRun(None, wall_s, returncode=proc.returncode, timed_out=timed_out,
                    stderr_tail=_tail(err_log), stdout_tail=_tail(out_log))
    if timed_out:
        run.returncode = None
        run.failure = f"timed out after {_seconds(timeout_s)} (killed)"
    return run


def _run_sandboxed(sandbox, exe, work, timeout_s):
    result = sandbox.run([str(exe), "input.txt"], work, readonly=[exe], wall_s=timeout_s)
    run = NativeRun(None, result.wall_s, returncode=result.returncode,
                    timed_out=result.limit == "wall time",
                    stderr_tail=_tail_text(result.stderr),
                    stdout_tail=_tail_text(result.stdout))
    if run.timed_out:
        run.returncode = None
        run.failure = f"timed out after {_seconds(timeout_s)} (killed)"
    elif result.limit:
        run.failure = (f"stopped at the sandbox's {result.limit} limit "
                       f"({_exit_text(result.returncode)})")
    return run


def _kill_group(pgid):
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass  # the group is already gone


def _wait_group_gone(pgid, limit_s=1.0):
    """A SIGKILLed process dies when next scheduled, not at once: wait (a moment, on a loaded
    machine) until the group is gone, so "killed" is true when we return. An orphan that
    init is slow to reap stays a member (a zombie) until the limit."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except (ProcessLookupError, PermissionError):
            return
        time.sleep(0.005)


def _find_image(work, links=False):
    """(path, None) for the image to compare, or (None, reason) when there is none.
    ``links``: an ``output.ppm`` that is a link counts (to be refused when read)."""
    main = work / "output.ppm"
    if main.is_file() or (links and main.is_symlink()):
        return main, None
    ppms = sorted(p for p in work.rglob("*") if p.is_file() and p.suffix.lower() == ".ppm")
    if len(ppms) == 1:
        return ppms[0], None
    if not ppms:
        return None, "no image written (no output.ppm, and no other .ppm file in its folder)"
    names = ", ".join(str(p.relative_to(work)) for p in ppms)
    return None, f"no output.ppm, and {len(ppms)} other .ppm files ({names}): which is the image?"


def _exit_text(code):
    if code < 0:
        return f"crashed: killed by signal {_signal_name(-code) or -code}"
    text = f"failed: exit status {code}"
    if code > 128 and _signal_name(code - 128):
        # What a shell wrapper returns when the program it ran was killed by a signal.
        text += f" (as a shell reports a program killed by {_signal_name(code - 128)})"
    return text


def _signal_name(number):
    try:
        return f"{signal.Signals(number).name} ({number})"
    except ValueError:
        return None


def _seconds(s):
    return f"{s:g} s"


def _tail(path):
    """The last lines of a log, as text."""
    with open(path, "rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - TAIL_CHARS))  # a chatty tracer may print megabytes
        return _tail_text(f.read())


def _tail_text(data):
    lines = data[-TAIL_CHARS:].decode("utf-8", errors="replace").splitlines()
    return "\n".join(lines[-TAIL_LINES:])
