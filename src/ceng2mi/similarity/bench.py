"""``python -m ceng2mi.similarity.bench``: the similarity check's cost on a generated class.

The class: ``--students`` submissions of about 2,000 lines each (4 files of random, plausible
C++, ``generate.program``), 10 of them disguised copies of classmates and 5 of corpus entries,
and a corpus of 20. Measured at each class size of ``--sizes`` (the first students of the
class, always with the whole corpus), each in a fresh process: wall time, the detector's CPU
time (its process and workers: what a shared machine's load does not inflate), its peak memory
and the caller's, the phases, and what was flagged. Writes
similarity-bench.csv and similarity-bench.png.
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .generate import disguised, program

COPIES = 10   # classmates' disguised copies
FROM_CORPUS = 5
CORPUS = 20
MEASURE = """
import json, resource, sys, time
from pathlib import Path
from ceng2mi.similarity.detect import compare_class
root, n = Path(sys.argv[1]), int(sys.argv[2])
students = sorted(p for p in (root / "class").iterdir())[:n]
corpus = {p.name: p for p in (root / "corpus").iterdir()}
t0 = time.perf_counter()
result = compare_class({p.name: p for p in students}, corpus)
wall = time.perf_counter() - t0
kib = lambda who: resource.getrusage(who).ru_maxrss
child = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"students": n, "pairs": len(result.pairs), "wall_s": round(wall, 1),
                  "detector_cpu_s": round(child.ru_utime + child.ru_stime, 1),
                  "detector_peak_mib": round(kib(resource.RUSAGE_CHILDREN) / 1024),
                  "caller_peak_mib": round(kib(resource.RUSAGE_SELF) / 1024),
                  **result.seconds, "flagged": sum(p.flagged for p in result.pairs),
                  "lines": sum(s.lines for s in result.submissions),
                  "top_unflagged": max((p.similarity for p in result.pairs if not p.flagged),
                                       default=0)}))
"""


def write_class(root, students):
    """root/class/student-NNN (the copies spread through it) and root/corpus/entry-NN."""
    for i in range(CORPUS):
        _write(root / "corpus" / f"entry-{i:02d}", program(10_000 + i))
    step = students // (COPIES + FROM_CORPUS)
    for i in range(students):
        k = i // step if i % step == step - 1 else None
        if k is not None and k < COPIES:
            files = disguised(program(i - 1), seed=i)  # the classmate just before
        elif k is not None and k < COPIES + FROM_CORPUS:
            files = disguised(program(10_000 + k), seed=i)
        else:
            files = program(i)
        _write(root / "class" / f"student-{i:03d}", files)


def _write(folder, files):
    folder.mkdir(parents=True)
    for name, text in files.items():
        (folder / name).write_text(text)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", default="docs/bench/similarity")
    parser.add_argument("--students", type=int, default=150)
    parser.add_argument("--sizes", type=int, nargs="+", default=[25, 50, 100, 150])
    args = parser.parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        write_class(Path(tmp), args.students)
        for n in args.sizes:
            load = os.getloadavg()[0]
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, "-c", MEASURE, tmp, str(n)], check=True,
                                  capture_output=True, text=True)
            row = json.loads(done.stdout)
            row.update(load_before=round(load, 1), load_after=round(os.getloadavg()[0], 1),
                       process_s=round(time.perf_counter() - t0, 1))
            rows.append(row)
            print(json.dumps(row), flush=True)
    with open(out / "similarity-bench.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    _chart(rows, out / "similarity-bench.png")


def chart_from_csv(folder):
    """The chart again from a run's CSV (the numbers are the run's; only the drawing is new)."""
    with open(Path(folder) / "similarity-bench.csv", newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    _chart(rows, Path(folder) / "similarity-bench.png")


def _chart(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    n = [r["students"] for r in rows]
    ax.plot(n, [r["wall_s"] for r in rows], "o-", label="wall time (s), on a shared machine")
    ax.plot(n, [r["detector_cpu_s"] for r in rows], "^-", label="detector's CPU time (s)")
    ax.plot(n, [r["detector_peak_mib"] / 10 for r in rows], "s--",
            label="detector's peak memory (10 MiB)")
    ax.axhline(300, color="grey", lw=0.8, ls=":", label="target: 5 minutes")
    ax.set_xlabel(f"students (each about 2,000 lines), with a corpus of {CORPUS}")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
