"""``ceng2mi grade SUBMISSIONS --scenes FILES... -o GRADEBOOK``: grade a whole class.

SUBMISSIONS holds one folder, .zip, .tar or .tar.gz per student (the student's name is the
entry's name without extension). ceng2mi renders each scene once, here; Dask runs one build
job per submission and one run job per (submission, scene), on an embedded LocalCluster or an
existing cluster (--scheduler). Each result goes to GRADEBOOK/results.sqlite as it arrives; a
grader killed and started again skips what is there. The gradebook is written at the end.
"""

import logging
import os
import sys
from pathlib import Path
from urllib.parse import quote

from ..scene.errors import UserError, make_output_folder
from ..similarity import command as similarity
from . import jobs, lms, slurm
from .cgroups import LimitsBy
from .gradebook import write_gradebook
from .store import Store

DEFAULT_BUILD_TIMEOUT_S = 5 * 60
DEFAULT_MEMORY = "4G"


def add_arguments(parser):
    from ..compare import native_runner
    from ..compare.command import DEFAULT_OFF_BY_1_PCT, DEFAULT_TOLERANCE_PCT

    parser.add_argument("submissions", metavar="SUBMISSIONS",
                        help="folder with one folder, .zip, .tar or .tar.gz per student")
    parser.add_argument("--scenes", nargs="+", required=True, metavar="FILE",
                        help="the scenes (.txt) every submission renders")
    parser.add_argument("-o", "--output", required=True, metavar="GRADEBOOK",
                        help="the gradebook folder (created; an existing one is resumed)")
    parser.add_argument("--timeout", metavar="S", type=float,
                        default=native_runner.DEFAULT_TIMEOUT_S,
                        help="wall time per scene and submission, in seconds (default "
                             "%(default)s, the assignment's 15 minutes per input)")
    parser.add_argument("--build-timeout", metavar="S", type=float, dest="build_timeout",
                        default=DEFAULT_BUILD_TIMEOUT_S,
                        help="wall time for one make, in seconds (default %(default)s)")
    parser.add_argument("--memory", metavar="SIZE", default=DEFAULT_MEMORY,
                        help="memory limit of one build or run: bytes, or with K/M/G "
                             "(default %(default)s)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="workers of the embedded Dask cluster (default: the cores)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="send the jobs to this Dask scheduler (tcp://host:8786) instead "
                             "of an embedded cluster; GRADEBOOK and SUBMISSIONS must be on a "
                             "filesystem every worker sees")
    parser.add_argument("--no-sandbox", action="store_true", dest="no_sandbox",
                        help="run the submissions' make and Raytracer unconfined: only for "
                             "code you trust")
    parser.add_argument("--tolerance", metavar="PCT", type=float, default=DEFAULT_TOLERANCE_PCT,
                        help="as compare's --tolerance (default %(default)s)")
    parser.add_argument("--tolerance-off-by-1", metavar="PCT", type=float,
                        default=DEFAULT_OFF_BY_1_PCT, dest="tolerance_off_by_1",
                        help="as compare's --tolerance-off-by-1 (default %(default)s)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="threads for ceng2mi's renders of the scenes (default: all cores)")
    lms.add_arguments(parser)
    slurm.add_arguments(parser)
    similarity.add_grade_arguments(parser)


def run(args):
    memory_bytes = parse_size(args.memory)
    _check_usage(args)
    similarity.check_grade(args)
    submissions = find_submissions(Path(args.submissions))
    lms_plan = lms.plan(args, submissions)
    scenes = _scene_stems(args.scenes)
    probe = _check_sandbox(not args.no_sandbox)
    limits = probe.describe()
    out = Path(args.output)
    make_output_folder(out, "-o")
    work = out / "work"
    work.mkdir(exist_ok=True)
    store = Store(out / "results.sqlite")
    try:
        _check_settings(store, args, scenes)
        print(f"ceng2mi: {limits}", file=sys.stderr, flush=True)  # usage is fine: say it now
        expected = render_expected(out / "expected", scenes, args)
        _import_finished(store, work)
        grade_all(store, submissions, scenes, expected, work, args, memory_bytes,
                  shared_processes=probe.limits_by == LimitsBy.RLIMITS)
        builds, runs = store.builds(), store.runs()
    finally:
        store.close()
    similar = similarity.compare_for_grade(submissions, args) if args.similarity else None
    rows = write_gradebook(out, [(stem, Path(s).name) for stem, s in scenes],
                           list(submissions), builds, runs, expected, limits=limits,
                           similarity=similar and similarity.student_pairs(similar))
    if similar:
        similarity.write_report(out, similar, student_page=lambda name: (
            f"students/{quote(name)}.html" if name in submissions else None))
    _print_summary(rows, out)
    for line in lms.write(out, rows, lms_plan) if lms_plan else ():
        print(line)
    return 0


# ---- the inputs -----------------------------------------------------------------------------

def parse_size(text):
    units = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    unit = t[-1:] if t[-1:] in units else ""
    try:
        value = float(t[: len(t) - len(unit)]) * units[unit]
    except ValueError:
        raise UserError(f"--memory {text}: not a size (bytes, or a number with K, M or G)")
    if value <= 0:
        raise UserError(f"--memory {text}: must be positive")
    return int(value)


def _check_usage(args):
    for name in ("timeout", "build_timeout"):
        if not getattr(args, name) > 0:
            raise UserError(f"--{name.replace('_', '-')} must be positive, "
                            f"found {getattr(args, name):g}")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be at least 1, found {args.workers}")
    if args.workers is not None and args.scheduler:
        raise UserError("--workers sizes the embedded cluster; an existing one (--scheduler) "
                        "has its own workers")
    slurm.check_usage(args)
    if not Path(args.submissions).is_dir():
        raise UserError(f"{args.submissions}: not a folder of submissions")
    for scene in args.scenes:
        if Path(scene).suffix.lower() == ".xml":
            raise UserError(f"{scene}: a student's tracer reads the text format, not "
                            f"Mitsuba XML")


def find_submissions(folder):
    """{student: path}: every folder and archive in ``folder`` (hidden entries skipped)."""
    found = {}
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if not (entry.is_dir() or entry.name.lower().endswith(jobs.ARCHIVE_SUFFIXES)):
            print(f"ceng2mi: skipping {entry}: not a folder, .zip or .tar(.gz)",
                  file=sys.stderr)
            continue
        name = jobs.student_name(entry)
        if name in found:
            raise UserError(f"{folder}: two submissions of {name}: {found[name].name} and "
                            f"{entry.name}")
        found[name] = entry.resolve()
    if not found:
        raise UserError(f"{folder}: no submissions (folders, .zip, .tar or .tar.gz files)")
    return found


def _scene_stems(scene_files):
    from ..compare.command import _report_stems, parse_scenes

    parse_scenes(scene_files)  # an invalid scene: FILE:LINE: message, before anything runs
    return list(zip(_report_stems(scene_files), [str(Path(s).resolve()) for s in scene_files]))


def _check_sandbox(enabled):
    """What holds the limits here, a sandbox.Probe (UserError, saying why, where bubblewrap
    cannot run)."""
    from .sandbox import Sandbox

    return Sandbox.probe(enabled=enabled)


def _check_settings(store, args, scenes):
    """A resumed gradebook must have been started with the same scenes and rules."""
    settings = {"scenes": [[stem, Path(path).read_text()] for stem, path in scenes],
                "tolerance": args.tolerance, "tolerance_off_by_1": args.tolerance_off_by_1,
                "timeout": args.timeout}
    try:
        store.check_meta("settings", settings)
    except ValueError:
        raise UserError(f"{args.output}: this gradebook was started with other scenes, "
                        f"tolerances or timeout; grade into a new folder") from None


def render_expected(folder, scenes, args):
    """ceng2mi's image of every scene, rendered once for the whole class (kept in GRADEBOOK/
    expected/, so a resumed grade does not render again)."""
    from argparse import Namespace

    from ..compare.command import render_ceng2mi
    from ..imageio import write_ppm

    folder.mkdir(exist_ok=True)
    options = Namespace(variant="llvm_ad_rgb", threads=args.threads,
                        reflection_miss="background")
    expected = {}
    for stem, scene in scenes:
        path = folder / f"{stem}.ppm"
        if not path.is_file():
            print(f"ceng2mi: rendering {Path(scene).name}", file=sys.stderr, flush=True)
            image, _, _ = render_ceng2mi(scene, options)
            write_ppm(path, image)
        expected[stem] = str(path.resolve())
    return expected


def _import_finished(store, work):
    """Results jobs wrote after the last commit of a grader that was killed."""
    builds, runs = store.builds(), store.runs()
    for result in jobs.done_results(work):
        if "scene" in result:
            if (result["submission"], result["scene"]) not in runs:
                store.record(result)
        elif result["submission"] not in builds:
            store.record(result)


# ---- the jobs -------------------------------------------------------------------------------

def grade_all(store, submissions, scenes, expected, work, args, memory_bytes, *,
              shared_processes=False):
    """Every build and run not in the store yet, on the cluster, each result stored as it
    comes. ``shared_processes``: the process limit is the uid's (RLIMIT_NPROC, no cgroup), so
    one submission's fork bomb starves the jobs beside it; what failed so is run again alone."""
    from dask.distributed import as_completed

    builds, runs = store.builds(), store.runs()
    todo_builds = [s for s in submissions if s not in builds]
    todo_runs = [(s, stem, scene) for s in submissions for stem, scene in scenes
                 if (s, stem) not in runs]
    total = len(submissions) + len(submissions) * len(scenes)
    if not todo_builds and not todo_runs:
        return
    submit = _submitter(submissions, expected, work, args, memory_bytes)
    with _client(args) as client, _progress(total, total - len(todo_builds) - len(todo_runs)) as bar:
        build_of = {s: submit.build(client, s) for s in todo_builds}
        futures = list(build_of.values())
        for student, stem, scene in todo_runs:
            build = build_of.get(student) or builds[student]  # a future, or the stored row
            futures.append(submit.run(client, build, student, stem, scene))
        results = []
        for future in as_completed(futures):
            results.append(_result(future))
            store.record(results[-1])
            bar.update(1)
        if shared_processes and len(client.scheduler_info()["workers"]) > 1:
            _again_alone(client, store, submit, *maybe_starved(results), dict(scenes), work)


# Failures a starved fork gives (make cannot start a compiler, a tracer cannot start its
# threads); a timeout or a wrong image is the submission's own.
RETRIED_BUILDS = {"build failed"}
RETRIED_RUNS = {"crashed", "no image", "not built"}
AGAIN = "again/"  # a key of its own: the cluster still holds the first result under the first


def maybe_starved(results):
    """The builds (students) and runs ((student, scene)) of ``results`` whose failure a fork
    starved by another job could explain, with every run of a build to do again."""
    builds = [r["submission"] for r in results
              if "scene" not in r and r["status"] in RETRIED_BUILDS]
    runs = [(r["submission"], r["scene"]) for r in results if "scene" in r
            and (r["status"] in RETRIED_RUNS or r["submission"] in builds)]
    return builds, runs


def _again_alone(client, store, submit, builds, runs, scene_of, work):
    """Each of ``builds`` and ``runs`` once more, one job at a time (nothing else runs beside
    it now), its new result stored in place of the first."""
    stored = store.builds()
    for student in builds:
        jobs.forget(work, jobs.build_key(student))
        stored[student] = _result(submit.build(client, student, AGAIN))
        store.record(stored[student])
    for student, stem in runs:
        jobs.forget(work, jobs.run_key(student, stem))
        store.record(_result(submit.run(client, stored[student], student, stem,
                                        scene_of[stem], AGAIN)))


class _submitter:
    """The two kinds of job as this grade submits them (its paths, limits and pass rule)."""

    def __init__(self, submissions, expected, work, args, memory_bytes):
        self.submissions, self.expected, self.work, self.args = submissions, expected, work, args
        self.common = {"memory_bytes": memory_bytes, "sandboxed": not args.no_sandbox}

    def build(self, client, student, prefix=""):
        return client.submit(jobs.build_job, student, str(self.submissions[student]),
                             str(self.work.resolve()), timeout_s=self.args.build_timeout,
                             key=prefix + jobs.build_key(student), **self.common)

    def run(self, client, build, student, stem, scene, prefix=""):
        a = self.args
        return client.submit(jobs.run_job, build, scene, stem, self.expected[stem],
                             str(self.work.resolve()), timeout_s=a.timeout,
                             tolerance=a.tolerance, tolerance_off_by_1=a.tolerance_off_by_1,
                             key=prefix + jobs.run_key(student, stem), **self.common)


def _result(future):
    """The job's result; a job Dask gave up on (it killed its worker every time it ran) is
    recorded as such, not retried again by the next grade."""
    try:
        return future.result()
    except Exception as e:
        kind, rest = future.key.removeprefix(AGAIN).split("/", 1)
        reason = f"the job failed on the cluster: {type(e).__name__}: {e}"
        if kind == "build":
            return {"submission": rest, "status": "worker lost", "reason": reason, "log": ""}
        student, stem = rest.rsplit("/", 1)
        return {"submission": student, "scene": stem, "status": "worker lost",
                "reason": reason}


class _client:
    """A Dask client: on the scheduler given, else on an embedded LocalCluster with a
    single-threaded worker process per core (a tracer run is one process; its own threads are
    the student's business)."""

    def __init__(self, args):
        self.args = args
        self.cluster = None
        self.config = None

    def __enter__(self):
        import dask
        from dask.distributed import Client, LocalCluster

        if self.args.scheduler:
            try:
                self.client = Client(self.args.scheduler, timeout=30)
            except OSError as e:
                raise UserError(f"--scheduler {self.args.scheduler}: cannot connect: {e}")
            return self.client
        # A lost worker's jobs run again only while allowed-failures >= 1 (Dask's default 3).
        # Set for the cluster's life only (restored on exit).
        failures = max(1, dask.config.get("distributed.scheduler.allowed-failures"))
        self.config = dask.config.set({"distributed.scheduler.allowed-failures": failures})
        if getattr(self.args, "slurm", False):
            self.cluster = slurm.start_cluster(self.args, parse_size(self.args.memory))
            self.client = Client(self.cluster)
            return self.client
        self.cluster = LocalCluster(n_workers=self.args.workers or os.cpu_count() or 1,
                                    threads_per_worker=1, processes=True,
                                    dashboard_address=None, memory_limit=0,
                                    silence_logs=logging.ERROR)
        self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        if self.config is not None:
            self.config.__exit__(*exc)


def _progress(total, done):
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="job", desc="grading", file=sys.stderr,
                dynamic_ncols=True, disable=None if sys.stderr.isatty() else False,
                mininterval=0.5)


def _print_summary(rows, out):
    built = sum(r["build_status"] == "built" for r in rows)
    mean = sum(r["score"] for r in rows) / len(rows)
    print(f"{len(rows)} submissions, {built} built, mean score {mean:.1f} %")
    print(f"gradebook: {out / 'index.html'}, {out / 'grades.csv'}")
