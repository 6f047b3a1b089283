"""The two kinds of Dask job: build one submission, run one scene with one submission's build.

They run on the workers and take and return only plain values: paths on the filesystem every
worker sees (the gradebook's work folder), numbers and JSON-ready dicts. Each job ends by
writing its result to ``work/STUDENT/done/JOB.json`` (atomically) and appending a line to
``work/STUDENT/attempts/JOB.log`` (JOB: ``build`` or ``run-SCENE``); a job whose result file exists returns it without running
again, so a job re-run after its worker died, or after the grader was killed between the job's
end and the database commit, never runs the student's code to completion twice.
"""

import json
import os
import shutil
import socket
import time
from pathlib import Path

from ..compare import native_runner
from ..compare.command import judge
from ..imageio import atomic_write, read_ppm, write_ppm
from ..similarity.sources import ARCHIVE_SUFFIXES, student_name  # one home for both stages
from . import gradebook
from .build import build_submission
from .sandbox import Limits, Sandbox
from .unpack import SubmissionError, unpack_submission

# A course's submission is sources and a Makefile: a few MB. Far more is an archive bomb.
UNPACK_MAX_BYTES = 512 << 20
UNPACK_MAX_FILES = 10000
DIAGNOSIS_UNAVAILABLE = "diagnosis unavailable"


def build_key(student):
    return f"build/{student}"


def run_key(student, stem):
    return f"run/{student}/{stem}"


# ---- the build job ------------------------------------------------------------------------

def build_job(student, source, work, *, timeout_s, memory_bytes, sandboxed):
    """Unpack ``source`` into ``work/STUDENT/src``, run ``make`` there in the sandbox, find
    ``Raytracer``."""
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
        top = unpack_submission(source, src, max_bytes=UNPACK_MAX_BYTES,
                                max_files=UNPACK_MAX_FILES)
    except SubmissionError as e:
        result.update(status="unpack failed", reason=e.reason)
        return _finish(folder, key, result)
    sandbox = _sandbox(sandboxed, timeout_s, memory_bytes)
    build = build_submission(top, sandbox, timeout_s=timeout_s)
    # What held the limits on this worker (a cluster's nodes may differ from the grader's).
    result.update(log=build.log, make_s=build.wall_s, limits=sandbox.found.describe())
    if build.ok:
        result.update(exe=str(build.exe), reason=f"built {build.exe.relative_to(src)}")
    else:
        made = build.returncode == 0 and build.limit is None
        result.update(status="no Raytracer" if made else "build failed", reason=build.failure)
    return _finish(folder, key, result)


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
    if not run.ok:
        result.update(status=_failure_status(run), reason=run.failure)
        return _finish(folder, key, result)
    image_path = folder / "runs" / f"{stem}.ppm"
    image_path.parent.mkdir(parents=True, exist_ok=True)
    write_ppm(image_path, run.image)
    result["image"] = str(image_path.relative_to(folder))  # the gradebook may move
    ours = read_ppm(expected)
    passed, reason, stats = judge(ours, run.image, tolerance, tolerance_off_by_1, run.ppm)
    result.update(status="pass" if passed else "fail", reason=reason,
                  stats=stats.to_dict() if stats else None)
    # The gradebook's pictures of this run, made here on the worker, not all at the end.
    gradebook.run_images(Path(work).parent, student, stem, run.image, ours,
                         gradebook.heatmap_title(student, Path(scene).name), not passed)
    if not passed and stats is not None:
        result["diagnosis"] = diagnose_run(
            scene, run, build["exe"], timeout_s, sandbox,
            pictures=gradebook.checkup_folder(Path(work).parent, student))
    return _finish(folder, key, result)


def _run_native(exe, scene, timeout_s, sandbox):
    return native_runner.run_native(exe, scene, timeout_s=timeout_s, sandbox=sandbox)


def _failure_status(run):
    if run.timed_out:
        return "timed out"
    if run.returncode not in (0, None):
        return "crashed"
    return "no image"


def diagnose_run(scene, run, exe, timeout_s, sandbox, pictures=None):
    """diagnose()'s findings on a failed ``run`` (a NativeRun) as JSON, or why there are none:
    never a guess of ours. Each check-up finding's picture goes into the folder ``pictures``
    where one is given (a grade writes them before the job's result file: a resumed grade that
    skips this job still has them)."""
    try:
        import ceng2mi.diagnose.checkup.explain  # noqa: F401 (numpy, the native reference)
    except ImportError as e:
        return {"unavailable": f"{DIAGNOSIS_UNAVAILABLE} ({e})"}

    def tracer(rewritten_scene):  # the input-side checks run the student's tracer again
        return _run_native(exe, rewritten_scene, timeout_s, sandbox)

    try:
        from ..diagnose.checkup.explain import checkup_for, diagnose_scene
        from ..diagnose.checkup.run import write_pictures

        checkup = checkup_for(exe, tracer)  # once per student binary and worker
        # The same files from every failing scene's job (atomic writes): names in the findings.
        if checkup.findings and pictures is not None:  # (no empty folder where none)
            Path(pictures).mkdir(parents=True, exist_ok=True)
            write_pictures(pictures, checkup)
        d = diagnose_scene(scene, run.image, checkup)
        d.output_file = run.ppm
        return d.to_json()
    except Exception as e:  # a bug in diagnose must not lose the run's verdict
        return {"unavailable": f"{DIAGNOSIS_UNAVAILABLE}: diagnose failed: "
                               f"{type(e).__name__}: {e}"}


# ---- results: written once, read back instead of running again -----------------------------

def _job_name(key):
    """build/STUDENT -> "build", run/STUDENT/SCENE -> "run-SCENE": a scene named build.txt
    cannot take the build's file."""
    kind, rest = key.split("/", 1)
    return "build" if kind == "build" else "run-" + rest.split("/", 1)[1]


def forget(work, key):
    """Remove a job's result file, so that the job runs again (its attempts log keeps the
    first run's line)."""
    student = key.split("/", 2)[1]
    (Path(work) / student / "done" / f"{_job_name(key)}.json").unlink(missing_ok=True)


def _done_result(folder, key):
    path = folder / "done" / f"{_job_name(key)}.json"
    if path.is_file():
        return json.loads(path.read_text())
    return None


def _finish(folder, key, result):
    result["finished"] = time.time()
    result["wall_s"] = result["finished"] - result["started"]
    done = folder / "done" / f"{_job_name(key)}.json"
    done.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, sort_keys=True)
    atomic_write(done, lambda tmp: Path(tmp).write_text(text))
    # One line per completed run of the job, for an audit that nothing ran twice.
    attempts = folder / "attempts" / f"{_job_name(key)}.log"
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


# ---- the sandbox -----------------------------------------------------------------------------

def _sandbox(sandboxed, wall_s, memory_bytes):
    """One build's or run's sandbox; with --no-sandbox (``sandboxed`` false) the same limits
    and the kill of the whole process tree, without bubblewrap."""
    return Sandbox(Limits(wall_s=wall_s, memory_bytes=memory_bytes), enabled=sandboxed)
