"""grade --slurm against the embedded LocalCluster, side by side: the class of
tests/python/test_grade_slurm.py (10 submissions x 3 scenes, prebuilt tracers) graded on 2
local workers and on 2 Slurm worker jobs of a one-node Slurm started here, interleaved,
into fresh gradebooks. Prints each run's wall time, the time to the first result, and the
medians; overhead per job = (median Slurm - median local) / jobs.

    .venv/bin/python scripts/grade_slurm_overhead.py [--repeats 3]
"""

import argparse
import sqlite3
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "python"))

import slurm_node  # noqa: E402
import test_grade_slurm as slurm_class  # noqa: E402


def grade(argv, env, out):
    start = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    first = None
    while proc.poll() is None:
        if first is None and (out / "results.sqlite").exists():
            try:
                with sqlite3.connect(out / "results.sqlite", timeout=1) as db:
                    if db.execute("SELECT count(*) FROM builds").fetchone()[0]:
                        first = time.perf_counter() - start
            except sqlite3.Error:
                pass
        time.sleep(0.05)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr.read())
    return time.perf_counter() - start, first


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="ceng2mi-slurm-overhead-"))
    node = slurm_node.start(root / "slurm")
    try:
        subs = slurm_class.write_slurm_class(root / "subs", REPO / "Raytracer")
        scenes = slurm_class.write_scenes(root / "scenes")
        jobs = len(slurm_class.SLURM_CLASS) * (1 + len(scenes))
        # The reference images once, shared by every run (a fixed cost of both).
        base = [str(REPO / ".venv" / "bin" / "ceng2mi"), "grade", str(subs), "--scenes",
                *map(str, scenes), "--timeout", "5", "--threads", "1", "--memory", "512M",
                "--workers", "2"]
        times = {"local": [], "slurm": []}
        for i in range(args.repeats):
            for kind in ("local", "slurm"):
                out = root / f"{kind}-{i}"
                expected = root / "local-0" / "expected"
                if expected.exists():
                    out.mkdir()
                    subprocess.run(["cp", "-r", str(expected), str(out / "expected")],
                                   check=True)
                wall, first = grade([*base, "-o", str(out)] + (["--slurm"] if kind == "slurm"
                                                                else []), node.env, out)
                times[kind].append(wall)
                print(f"{kind} run {i + 1}: {wall:.1f} s, first result after {first:.1f} s",
                      flush=True)
        local, slurm = (statistics.median(times[k]) for k in ("local", "slurm"))
        print(f"median local {local:.1f} s, slurm {slurm:.1f} s over {jobs} jobs: "
              f"{(slurm - local) / jobs * 1000:.0f} ms a job ({slurm / local:.2f}x)")
    finally:
        slurm_node.stop(node)
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
