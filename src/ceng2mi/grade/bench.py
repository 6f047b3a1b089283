"""``python -m ceng2mi.grade.bench``: ``ceng2mi grade`` on a generated class, 1 and 2 workers.

The class: copies of our native/ sources with a student's Makefile (-O2), a few built with a
rule broken, one that does not compile and one that crashes. The scenes: course-sized (the
demo scene at 640x480, the bunny and a 20k-triangle mesh at 800x800). Measured per worker
count: grade's wall time, jobs per minute, the students' own time (make's and the tracer's wall
times, from the database) and grade's overhead over it; and the sandbox's own cost per run.
ceng2mi's reference renders are made once, timed apart, and given to every grade run (they are
a fixed cost per scene, not per student). Writes grade-bench.csv and grade-bench.png.
"""

import argparse
import csv
import json
import shutil
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from argparse import Namespace
from pathlib import Path

from .. import REPO

STUDENT_FLAGS = "-std=c++17 -O2 -pthread"
# name suffix -> the switch of native/mistakes.h compiled in: 1 in 20 rounds, 1 in 20 gives black
# on a reflected miss
MISTAKES = {"rounds": "round_not_truncate", "black-miss": "reflection_miss_black"}
_SWITCHES_OFF = "constexpr Mistakes mistakes{};"


def copy_native_sources(dest, mistakes=()):
    """Our native/ sources (a correct student's code) into the new folder ``dest``, with the
    switches ``mistakes`` (fields of native/mistakes.h's Mistakes) compiled in."""
    dest.mkdir(parents=True)
    for f in sorted((REPO / "native").glob("*.[ch]*")):
        shutil.copy(f, dest / f.name)
    if mistakes:
        header = dest / "mistakes.h"
        text = header.read_text()
        if text.count(_SWITCHES_OFF) != 1:
            raise RuntimeError(f"native/mistakes.h: no single '{_SWITCHES_OFF}' to turn switches on in")
        on = "".join(f" m.{name} = true;" for name in mistakes)
        header.write_text(text.replace(_SWITCHES_OFF, f"constexpr Mistakes mistakes = [] {{ Mistakes m;{on} return m; }}();"))


def write_submission(folder, student, *, flags=STUDENT_FLAGS, mistakes=()):
    """A submission: our native/ sources and a Makefile building Raytracer with ``flags``."""
    src = folder / student
    copy_native_sources(src, mistakes)
    (src / "Makefile").write_text(f"Raytracer: *.cpp *.h\n\tg++ {flags} -o Raytracer *.cpp\n")
    return src


def write_class(folder, count):
    folder.mkdir(parents=True)
    for i in range(count):
        name = f"student{i + 1:03d}"
        if i % 20 == 5:
            write_submission(folder, name + "-rounds", mistakes=[MISTAKES["rounds"]])
        elif i % 20 == 15:
            write_submission(folder, name + "-black-miss", mistakes=[MISTAKES["black-miss"]])
        elif i == count - 1:
            src = write_submission(folder, name + "-no-build")
            (src / "main.cpp").write_text("int main( {\n")
        elif i == count - 2:
            src = folder / (name + "-crashes")
            src.mkdir()
            (src / "Makefile").write_text("Raytracer:\n\tprintf '#!/bin/sh\\nkill -SEGV $$$$\\n'"
                                          " > Raytracer\n\tchmod +x Raytracer\n")
        else:
            write_submission(folder, name)
    return folder


def course_scenes(folder):
    """The demo scene, the bunny and a 20k-triangle mesh (800x800, 2 lights)."""
    folder.mkdir(parents=True, exist_ok=True)
    procedural = [sys.executable, "-m", "ceng2mi.scene.procedural", "generate"]
    bunny, mesh = folder / "bunny.txt", folder / "mesh-20k.txt"
    subprocess.run([*procedural, str(bunny), "--bunny", "--width", "800", "--height", "800",
                    "--lights", "2"], check=True, capture_output=True)
    subprocess.run([*procedural, str(mesh), "--triangles", "20000", "--width", "800",
                    "--height", "800", "--lights", "2"], check=True, capture_output=True)
    demo = folder / "demo.txt"
    shutil.copy(REPO / "scenes" / "demo.txt", demo)
    return [demo, bunny, mesh]


def render_references(folder, scenes):
    """ceng2mi's images, as grade renders them (GRADEBOOK/expected/STEM.ppm), and the time."""
    from ..grade.command import render_expected
    from ..compare.command import _report_stems

    start = time.perf_counter()
    stems = list(zip(_report_stems([str(s) for s in scenes]), [str(s) for s in scenes]))
    render_expected(folder, stems, Namespace(threads=None))
    return time.perf_counter() - start


def sandbox_cost(runs=40):
    """Median wall time of /bin/true in the sandbox minus that of a plain subprocess, in ms."""
    from .sandbox import Limits, Sandbox

    sandbox = Sandbox(Limits(wall_s=60))
    sandboxed, plain = [], []
    with tempfile.TemporaryDirectory() as work:
        for _ in range(runs):
            sandboxed.append(sandbox.run(["/bin/true"], work).wall_s)
            start = time.perf_counter()
            subprocess.run(["/bin/true"], cwd=work, check=True)
            plain.append(time.perf_counter() - start)
    return 1000 * (statistics.median(sandboxed) - statistics.median(plain)), \
        1000 * statistics.median(sandboxed)


def grade_once(submissions, scenes, expected, out, workers):
    out.mkdir(parents=True)
    shutil.copytree(expected, out / "expected")
    argv = [sys.executable, "-m", "ceng2mi", "grade", str(submissions), "--scenes",
            *map(str, scenes), "-o", str(out), "--workers", str(workers)]
    start = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"grade failed:\n{proc.stderr}")
    with sqlite3.connect(out / "results.sqlite") as db:
        make_s = db.execute("SELECT coalesce(sum(make_s), 0) FROM builds").fetchone()[0]
        builds = db.execute("SELECT count(*) FROM builds").fetchone()[0]
        runs = [json.loads(r[0]) for r in db.execute("SELECT run FROM runs WHERE run IS NOT NULL")]
        n_runs = db.execute("SELECT count(*) FROM runs").fetchone()[0]
        passed = db.execute("SELECT count(*) FROM runs WHERE status = 'pass'").fetchone()[0]
    tracer_s = sum(r["wall_s"] for r in runs)
    student_s = make_s + tracer_s
    ideal = student_s / workers  # the students' own time, spread over the workers
    return {"workers": workers, "submissions": builds, "scenes": len(scenes),
            "jobs": builds + n_runs, "runs_passed": passed, "wall_s": round(wall, 2),
            "jobs_per_min": round(60 * (builds + n_runs) / wall, 1),
            "make_s": round(make_s, 2), "tracer_s": round(tracer_s, 2),
            "student_s_per_worker": round(ideal, 2),
            "overhead_s": round(wall - ideal, 2),
            "overhead_pct": round(100 * (wall - ideal) / ideal, 1),
            "overhead_per_job_s": round((wall - ideal) * workers / (builds + n_runs), 3)}


def write_chart(path, rows, title):
    from matplotlib.figure import Figure

    from ..imageio import atomic_write

    fig = Figure(figsize=(9, 3.8), dpi=100)
    ax1, ax2 = fig.subplots(1, 2)
    labels = [f"{r['workers']} worker{'s' if r['workers'] > 1 else ''}" for r in rows]
    make = [r["make_s"] / r["workers"] for r in rows]
    tracer = [r["tracer_s"] / r["workers"] for r in rows]
    over = [r["overhead_s"] for r in rows]
    ax1.bar(labels, make, label="students' make", color="#7a9cc6")
    ax1.bar(labels, tracer, bottom=make, label="students' Raytracer", color="#3b6ea5")
    ax1.bar(labels, over, bottom=[m + t for m, t in zip(make, tracer)],
            label="grade's overhead", color="#e0a040")
    for i, r in enumerate(rows):
        ax1.text(i, r["wall_s"], f"{r['wall_s']:.0f} s\n(+{r['overhead_pct']:.0f} %)",
                 ha="center", va="bottom", fontsize=8)
    ax1.set_ylabel("wall time (s)")
    ax1.set_ylim(0, max(r["wall_s"] for r in rows) * 1.25)
    ax1.legend(fontsize=7, loc="upper right")
    ax1.set_title("wall time: students' own time per worker + grade's", fontsize=9)
    ax2.bar(labels, [r["jobs_per_min"] for r in rows], color="#5a9a5a")
    ax2.set_ylabel("jobs per minute")
    ax2.set_title("throughput (a job: one build, or one run of a scene)", fontsize=9)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m ceng2mi.grade.bench",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default=str(REPO / "docs" / "bench" / "grade"))
    parser.add_argument("--submissions", type=int, default=40)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--work", help="scratch folder (default: a temporary one)")
    args = parser.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ceng2mi-grade-bench-", dir=args.work) as tmp:
        tmp = Path(tmp)
        submissions = write_class(tmp / "submissions", args.submissions)
        scenes = course_scenes(tmp / "scenes")
        print("rendering ceng2mi's reference images", file=sys.stderr, flush=True)
        render_s = render_references(tmp / "expected", scenes)
        cost_ms, sandboxed_ms = sandbox_cost()
        rows = []
        for workers in args.workers:
            print(f"grading {args.submissions} submissions x {len(scenes)} scenes on "
                  f"{workers} worker(s)", file=sys.stderr, flush=True)
            row = grade_once(submissions, scenes, tmp / "expected", tmp / f"gb-{workers}",
                             workers)
            row.update(reference_render_s=round(render_s, 2),
                       sandbox_cost_ms=round(cost_ms, 1), sandboxed_true_ms=round(sandboxed_ms, 1))
            rows.append(row)
            print(json.dumps(row), flush=True)
    with open(out / "grade-bench.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    write_chart(out / "grade-bench.png", rows,
                f"ceng2mi grade: {args.submissions} submissions x {len(scenes)} scenes "
                f"(demo 640x480, bunny and 20k-triangle mesh 800x800), sandboxed")
    print(f"wrote {out / 'grade-bench.csv'}, {out / 'grade-bench.png'}")


if __name__ == "__main__":
    main()
