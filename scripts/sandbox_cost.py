"""The sandbox's own cost per run: a command run bare and in grade's Sandbox, interleaved.

    .venv/bin/python scripts/sandbox_cost.py [--repeat 30] [--scene scenes/asymmetric-near-plane.txt]

Prints the median wall time of /bin/true and of ./Raytracer on a small scene (the way compare
runs it: run_native), bare and sandboxed (with and without the cgroup), and the differences.
"""

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from ceng2mi.compare.native_runner import run_native
from ceng2mi.grade.sandbox import Limits, Sandbox

REPO = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--scene", default=str(REPO / "scenes" / "asymmetric-near-plane.txt"))
    args = parser.parse_args()
    sandboxes = {"sandbox": Sandbox(Limits()), "sandbox, no cgroup": Sandbox(Limits(), cgroups=False)}
    exe = REPO / "Raytracer"
    with tempfile.TemporaryDirectory() as scratch:
        runs = {
            "/bin/true bare": lambda: subprocess.run(["/bin/true"], check=True),
            **{f"/bin/true {name}": (lambda s=s: s.run(["/bin/true"], scratch))
               for name, s in sandboxes.items()},
            "Raytracer bare": lambda: run_native(exe, args.scene),
            **{f"Raytracer {name}": (lambda s=s: run_native(exe, args.scene, sandbox=s))
               for name, s in sandboxes.items()},
        }
        times = {name: [] for name in runs}
        for _ in range(args.repeat):  # interleaved: a load change hits every variant alike
            for name, run in runs.items():
                start = time.perf_counter()
                run()
                times[name].append(time.perf_counter() - start)
    medians = {name: statistics.median(t) * 1000 for name, t in times.items()}
    for name, ms in medians.items():
        print(f"{name:32s} {ms:8.1f} ms (median of {args.repeat})")
    for what in ("/bin/true", "Raytracer"):
        for name in sandboxes:
            cost = medians[f"{what} {name}"] - medians[f"{what} bare"]
            print(f"cost of the {name} on {what}: {cost:.1f} ms")


if __name__ == "__main__":
    main()
