"""The two kinds of Dask job: build one submission, run one scene with one submission's build.

They run on the workers and take and return only plain values: paths on the filesystem every
worker sees (the gradebook's work folder), numbers and JSON-ready dicts. Each job ends by
writing its result to ``work/STUDENT/done/KEY.json`` (atomically) and appending a line to
``work/STUDENT/attempts/KEY.log``; a job whose result file exists returns it without running
again, so a job re-run after its worker died, or after the grader was killed between the job's
end and the database commit, never runs the student's code to completion twice.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import tarfile
import time
import zipfile
from pathlib import Path

from ..compare import native_runner
from ..compare.command import judge
from ..imageio import atomic_write, read_ppm, write_ppm

LOG_CHARS = 64 * 1024  # the end of make's output kept in the database
ARCHIVE_SUFFIXES = (".zip", ".tar.gz", ".tgz", ".tar")
DIAGNOSIS_UNAVAILABLE = "diagnosis unavailable"


def student_name(entry):
    """The entry's name without its archive extension: hw1_e1234567.tar.gz -> hw1_e1234567."""
    name = Path(entry).name
    for suffix in ARCHIVE_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


def build_key(student):
    return f"build/{student}"


def run_key(student, stem):
    return f"run/{student}/{stem}"


# ---- the build job ------------------------------------------------------------------------

def build_job(student, source, work, *, timeout_s, memory_bytes, sandboxed):
    """Unpack ``source`` into ``work/STUDENT/src``, run ``make`` there, find ``Raytracer``."""
    folder = Path(work) / student
    key = build_key(student)
    done = _done_result(folder, key)
    if done is not None:
        return done
    started = time.time()
    src = folder / "src"
    if src.exists():  # a build that did not finish (its worker died): start clean
        shutil.rmtree(src)
    result = {"submission": student, "status": "built", "reason": "", "log": "", "exe": None,
              "started": started}
    try:
        top = unpack(source, src)
    except SubmissionError as e:
        result.update(status="unpack failed", reason=str(e))
        return _finish(folder, key, result)
    outcome = (_sandbox(sandboxed, timeout_s, memory_bytes) or _Plain(timeout_s)).run(["make"],
                                                                                      top)
    log = (outcome.stdout + outcome.stderr).decode("utf-8", errors="replace")
    (folder / "build.log").write_text(log)
    result["log"] = log[-LOG_CHARS:]
    exe = find_raytracer(top)
    if outcome.limit:
        result.update(status="build failed", reason=f"make stopped: {outcome.limit}")
    elif outcome.returncode != 0:
        result.update(status="build failed", reason=f"make failed: exit status "
                                                    f"{outcome.returncode}")
    elif exe is None:
        result.update(status="no Raytracer", reason="make succeeded but built no Raytracer")
    else:
        result.update(exe=str(exe), reason=f"built {exe.relative_to(src)}")
    return _finish(folder, key, result)


def find_raytracer(top):
    """``top/Raytracer``, else the shallowest executable file named Raytracer below it."""
    top = Path(top)
    found = [p for p in sorted(top.rglob("Raytracer"), key=lambda p: (len(p.parts), str(p)))
             if p.is_file() and not p.is_symlink() and os.access(p, os.X_OK)]
    return found[0] if found else None


# ---- the run job ----------------------------------------------------------------------------

def run_job(build, scene, stem, expected, work, *, timeout_s, memory_bytes, sandboxed,
            tolerance, tolerance_off_by_1):
    """Run the build's Raytracer on ``scene`` as compare runs a tracer, compare its image
    with ``expected`` (ceng2mi's, a PPM) by compare's pass rule, and diagnose a failure."""
    student = build["submission"]
    folder = Path(work) / student
    key = run_key(student, stem)
    done = _done_result(folder, key)
    if done is not None:
        return done
    result = {"submission": student, "scene": stem, "started": time.time(), "stats": None,
              "diagnosis": None, "run": None, "image": None}
    if build["status"] != "built":
        result.update(status="not built", reason=build["reason"])
        return _finish(folder, key, result)
    sandbox = _sandbox(sandboxed, timeout_s, memory_bytes)
    run = _run_native(build["exe"], scene, timeout_s, sandbox)
    result["run"] = run.to_dict()
    result["tracer_s"] = run.wall_s
    if not run.ok:
        result.update(status=_failure_status(run), reason=run.failure)
        return _finish(folder, key, result)
    image_path = folder / "runs" / f"{stem}.ppm"
    image_path.parent.mkdir(parents=True, exist_ok=True)
    write_ppm(image_path, run.image)
    result["image"] = str(image_path.relative_to(folder))  # the gradebook may move
    passed, reason, stats = judge(read_ppm(expected), run.image, tolerance, tolerance_off_by_1)
    result.update(status="pass" if passed else "fail", reason=reason,
                  stats=stats.to_dict() if stats else None)
    if not passed and stats is not None:
        result["diagnosis"] = _diagnose(scene, run.image, build["exe"], timeout_s, sandbox)
    return _finish(folder, key, result)


def _run_native(exe, scene, timeout_s, sandbox):
    if sandbox is None:
        return native_runner.run_native(exe, scene, timeout_s=timeout_s)
    return native_runner.run_native(exe, scene, timeout_s=timeout_s, sandbox=sandbox)


def _failure_status(run):
    if run.timed_out:
        return "timed out"
    if run.returncode not in (0, None):
        return "crashed"
    return "no image"


def _diagnose(scene, image, exe, timeout_s, sandbox):
    """diagnose()'s findings as JSON, or why there are none: never a guess of ours."""
    try:
        from ..diagnose.search import diagnose
    except ImportError as e:
        return {"unavailable": f"{DIAGNOSIS_UNAVAILABLE} ({e})"}

    def tracer(rewritten_scene):  # the input-side checks run the student's tracer again
        return _run_native(exe, rewritten_scene, timeout_s, sandbox).image

    try:
        return diagnose(scene, image, tracer=tracer).to_json()
    except Exception as e:  # a bug in diagnose must not lose the run's verdict
        return {"unavailable": f"{DIAGNOSIS_UNAVAILABLE}: diagnose failed: "
                               f"{type(e).__name__}: {e}"}


# ---- results: written once, read back instead of running again -----------------------------

def _done_path(folder, key):
    return folder / "done" / (key.split("/", 2)[-1] if key.startswith("run/") else "build")


def _done_result(folder, key):
    path = _done_path(folder, key).with_suffix(".json")
    if path.is_file():
        return json.loads(path.read_text())
    return None


def _finish(folder, key, result):
    result["finished"] = time.time()
    result["wall_s"] = result["finished"] - result["started"]
    done = _done_path(folder, key).with_suffix(".json")
    done.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, sort_keys=True)
    atomic_write(done, lambda tmp: Path(tmp).write_text(text))
    # One line per completed run of the job, for an audit that nothing ran twice.
    attempts = folder / "attempts" / (done.stem + ".log")
    attempts.parent.mkdir(parents=True, exist_ok=True)
    with open(attempts, "a") as f:
        f.write(f"{socket.gethostname()} {os.getpid()}\n")
    return result


def done_results(work):
    """Every result a job left in the work folder (read by a restarted grader)."""
    for path in sorted(Path(work).glob("*/done/*.json")):
        try:
            yield json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # not possible with atomic writes; a hand-edited file is ignored


# ---- unpacking and running (plain, until the sandbox branch lands) ---------------------------

class SubmissionError(Exception):
    """A submission that cannot be unpacked; the message is the reason."""


def unpack(source, dest):
    """Unpack a folder or archive into ``dest``; the folder make runs in (a single top folder
    of an archive is entered, as a student zipping their folder expects)."""
    source, dest = Path(source), Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        if source.is_dir():
            shutil.copytree(source, dest, symlinks=True)
        elif source.name.lower().endswith(".zip"):
            with zipfile.ZipFile(source) as z:
                for info in z.infolist():
                    target = (dest / info.filename).resolve()
                    if not target.is_relative_to(dest.resolve()):
                        raise SubmissionError(f"{info.filename}: a path outside the folder")
                z.extractall(dest)
        else:
            with tarfile.open(source) as t:
                t.extractall(dest, filter="data")
    except (OSError, zipfile.BadZipFile, tarfile.TarError) as e:
        raise SubmissionError(f"cannot unpack {source.name}: {e}") from None
    entries = [p for p in dest.iterdir() if p.name != "__MACOSX"]
    if len(entries) == 1 and entries[0].is_dir() and not (dest / "Makefile").exists():
        return entries[0]
    return dest


class _Outcome:
    def __init__(self, returncode, stdout, stderr, limit):
        self.returncode, self.stdout, self.stderr, self.limit = returncode, stdout, stderr, limit


class _Plain:
    """Runs a command unconfined (--no-sandbox), its whole process group ended at the limit."""

    def __init__(self, wall_s):
        self.wall_s = wall_s

    def run(self, argv, workdir):
        proc = subprocess.Popen(argv, cwd=workdir, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                start_new_session=True)
        limit = None
        try:
            out, _ = proc.communicate(timeout=self.wall_s)
        except subprocess.TimeoutExpired:
            limit = f"wall time limit of {self.wall_s:g} s"
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        return _Outcome(proc.returncode, out, b"", limit)


def _sandbox(sandboxed, wall_s, memory_bytes):
    """The sandbox for one build or run, None when the user trusts the code (--no-sandbox)."""
    if not sandboxed:
        return None
    from .sandbox import Limits, Sandbox

    return Sandbox(Limits(wall_s=wall_s, memory_bytes=memory_bytes))
