"""``run_autograder``'s work, in Gradescope's container, for one submission.

Reads ``/autograder/source/config.json`` (written by ``ceng2mi autograder``), builds
``/autograder/submission`` with make as grade does (unpacked with grade's checks, ``make`` in the
sandbox, ``Raytracer`` found), runs it on every scene as grade does (``run_native`` in the
sandbox, compare's pass rule against ceng2mi's image rendered when the autograder was made,
grade's diagnosis of a failure), and writes ``/autograder/results/results.json``. That file is
written whatever happens: a failure of the autograder itself gives a results.json that says so.

``CENG2MI_AUTOGRADER_ROOT`` moves ``/autograder`` (the tests run it in a temporary folder);
``CENG2MI_AUTOGRADER_ISOLATION`` overrides the isolation the zip was made with.
"""

import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from ..compare import native_runner
from ..compare.command import judge
from ..grade import jobs
from ..grade.build import build_submission
from ..grade.sandbox import Limits
from ..grade.unpack import SubmissionError, unpack_submission
from ..imageio import atomic_write, read_ppm
from . import isolation, results

ROOT_ENV = "CENG2MI_AUTOGRADER_ROOT"
ISOLATION_ENV = "CENG2MI_AUTOGRADER_ISOLATION"


def main():
    root = Path(os.environ.get(ROOT_ENV, "/autograder"))
    start = time.monotonic()
    try:
        config = json.loads((root / "source" / "config.json").read_text())
        kind = isolation.choose(os.environ.get(ISOLATION_ENV) or config["isolation"])
        print(f"ceng2mi autograder: isolation: {kind.value}", flush=True)
        outcome = grade(root, config, kind)
        outcome = results.results_json(*outcome, time.monotonic() - start, kind.value)
    except Exception as e:  # results.json must exist whatever went wrong (best practices)
        print(f"ceng2mi autograder: failed: {type(e).__name__}: {e}", file=sys.stderr)
        outcome = results.grader_failure_json(e, time.monotonic() - start)
    write_results(root, outcome)
    print(f"ceng2mi autograder: score {outcome['score']}", flush=True)
    return 0


def grade(root, config, kind):
    """(build result, [test]) for the submission in ``root/submission``."""
    if kind is not isolation.Isolation.BUBBLEWRAP:
        isolation.protect(root)
    work = Path(tempfile.mkdtemp(prefix="ceng2mi-autograder-"))
    try:
        build = _build(root / "submission", work, config, kind)
        tests = [results.scene_test(i + 1, scene, _run(build, root, scene, config, kind),
                                    _catalogue())
                 for i, scene in enumerate(config["scenes"])]
        return build, tests
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _build(submission, work, config, kind):
    build = {"status": "built", "reason": "", "log": "", "exe": None}
    try:
        top = unpack_submission(submission, work / "src", max_bytes=jobs.UNPACK_MAX_BYTES,
                                max_files=jobs.UNPACK_MAX_FILES)
    except SubmissionError as e:
        return dict(build, status="unpack failed", reason=e.reason)
    made = build_submission(top, _sandbox(kind, config["build_timeout"], config),
                            timeout_s=config["build_timeout"])
    build["log"] = made.log
    if made.ok:
        return dict(build, exe=str(made.exe), reason=f"built {made.exe.name}")
    ran = made.returncode == 0 and made.limit is None
    return dict(build, status="no Raytracer" if ran else "build failed", reason=made.failure)


def _run(build, root, scene, config, kind):
    """One scene, as grade's run job runs, judges and diagnoses it."""
    result = {"status": "", "reason": "", "stats": None, "diagnosis": None, "run": None}
    if build["status"] != "built":
        return dict(result, status="not built", reason="the submission did not build (see "
                                                        "the build's output above)")
    scene_path = root / "source" / "scenes" / f"{scene['stem']}.txt"
    sandbox = _sandbox(kind, config["timeout"], config)
    run = native_runner.run_native(build["exe"], scene_path, timeout_s=config["timeout"],
                                   sandbox=sandbox)
    result["run"] = run.to_dict()
    if not run.ok:
        return dict(result, status=jobs._failure_status(run), reason=run.failure)
    ours = read_ppm(root / "source" / "expected" / f"{scene['stem']}.ppm")
    passed, reason, stats = judge(ours, run.image, config["tolerance"],
                                  config["tolerance_off_by_1"])
    result.update(status="pass" if passed else "fail", reason=reason,
                  stats=stats.to_dict() if stats else None)
    if not passed and stats is not None:
        result["diagnosis"] = jobs.diagnose_run(str(scene_path), run, build["exe"],
                                                config["timeout"], sandbox)
    return result


def _sandbox(kind, wall_s, config):
    return isolation.make_sandbox(kind, Limits(wall_s=wall_s,
                                               memory_bytes=config["memory_bytes"]))


def _catalogue():
    """{mistake id: Mistake}, for each finding's summary and fix; {} without diagnose."""
    try:
        from ..diagnose.catalogue import CATALOGUE
    except ImportError:
        return {}
    return CATALOGUE


def write_results(root, outcome):
    folder = Path(root) / "results"
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps(outcome, indent=2, sort_keys=True)
    atomic_write(folder / "results.json", lambda tmp: Path(tmp).write_text(text))


if __name__ == "__main__":
    sys.exit(main())
