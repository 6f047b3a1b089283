"""``ceng2mi bench``: speed against accuracy, where each method breaks, how cost grows.

    ceng2mi bench SCENE... -o DIR      results.csv + time-vs-error charts, one per scene
    ceng2mi bench --stability -o DIR   error against swept scale, distance, epsilon, depth, ...
    ceng2mi bench --scaling -o DIR     time against triangle count and pixel count
    ceng2mi bench --unseen N -o DIR    both engines on N random scenes: where they disagree

The reference is always the native tracer (double precision). Every timed run is a child
process (bench.methods); timings are medians over ``--repeat`` runs. Progress on stderr.
"""

from pathlib import Path

from ..scene.errors import UserError
from .scaling import run_scaling
from .speed import bench_scenes
from .stability import run_stability
from .unseen import run_unseen


def add_arguments(p):
    p.add_argument("scenes", nargs="*", type=Path, metavar="SCENE",
                   help="homework scene files (.txt) to time every method on")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                   help="folder for the CSV files and PNG charts")
    p.add_argument("--stability", action="store_true",
                   help="run the stability sweeps (generated scenes; with SCENE... too)")
    p.add_argument("--scaling", action="store_true",
                   help="time against triangle count and pixel count (generated scenes)")
    p.add_argument("--unseen", type=int, default=0, metavar="N",
                   help="render N random scenes (bench.random_scenes) with both engines and "
                        "tabulate where they disagree")
    p.add_argument("--first-seed", type=int, default=0, metavar="SEED",
                   help="--unseen: the first seed (default 0)")
    p.add_argument("--repeat", type=int, default=3,
                   help="timed runs per method and setting; the median is reported (default 3)")
    p.add_argument("--spp", default="1,4,16,64",
                   help="sample counts for stock Mitsuba on the physical export (default "
                        "1,4,16,64; empty: leave stock Mitsuba out)")
    p.add_argument("--threads", type=int, default=None,
                   help="threads for the multi-threaded methods (default: all cores)")
    p.add_argument("--methods", default=None,
                   help="comma-separated subset of: native, native-1, llvm-cold, llvm-warm, "
                        "llvm-precise, llvm-float32, scalar, mitsuba (default for SCENE...: "
                        "all but llvm-float32; for --stability: llvm-warm, llvm-float32, "
                        "scalar)")
    p.add_argument("--raytracer", type=Path, default=None,
                   help="the native tracer binary (default: ./Raytracer of this repository)")
    p.add_argument("--size", type=int, default=128,
                   help="--stability: image width and height of the sweep scenes (default 128)")
    p.add_argument("--max-triangles", type=float, default=2e6,
                   help="--scaling: the largest triangle count (default 2e6)")
    p.add_argument("--max-pixels", type=float, default=1024 * 1024,
                   help="--scaling: the largest pixel count (default 1024x1024)")
    p.add_argument("--sweeps", default=None,
                   help="--stability: comma-separated subset of the sweeps (default: all of "
                        "scale, distance, epsilon, depth, grazing, tiny-triangles, "
                        "huge-triangles)")
    p.add_argument("--quick", action="store_true",
                   help="fewer sweep points (what the tests run)")


def run(args):
    if args.repeat < 1:
        raise UserError("--repeat must be at least 1")
    modes = [m for m in ("stability", "scaling", "unseen") if getattr(args, m)]
    if not modes and not args.scenes:
        raise UserError("bench: give SCENE files, --stability, --scaling or --unseen N")
    for scene in args.scenes:
        if not scene.is_file():
            raise UserError(f"{scene}: cannot read file: no such file")
    args.output.mkdir(parents=True, exist_ok=True)
    if args.scenes:
        bench_scenes(args)
    if args.stability:
        run_stability(args)
    if args.scaling:
        run_scaling(args)
    if args.unseen:
        run_unseen(args)
    return 0
