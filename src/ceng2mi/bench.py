"""``ceng2mi bench``: speed against accuracy, where each method breaks, how cost grows.

    ceng2mi bench SCENE... -o DIR      results.csv + time-vs-error charts, one per scene
    ceng2mi bench --stability -o DIR   error against swept scale, distance, epsilon, depth, ...
    ceng2mi bench --scaling -o DIR     time against triangle count and pixel count

The reference is always the native tracer (double precision). Every timed run is a child
process (bench_methods); timings are medians over ``--repeat`` runs. Progress on stderr.
"""

import csv
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

from .errors import UserError

CSV_FIELDS = ["scene", "method", "setting", "repeats", "wall_s", "wall_s_min", "wall_s_max",
              "kernel_s", "compile_s", "peak_mem_mb", "pixels", "pixels_off_gt1",
              "pct_off_gt1", "max_diff", "psnr_db", "rmse", "mae", "note"]


def progress(message):
    print(f"bench: {message}", file=sys.stderr, flush=True)


def add_arguments(p):
    p.add_argument("scenes", nargs="*", type=Path, metavar="SCENE",
                   help="homework scene files (.txt) to time every method on")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                   help="folder for the CSV files and PNG charts")
    p.add_argument("--stability", action="store_true",
                   help="run the stability sweeps (generated scenes; with SCENE... too)")
    p.add_argument("--scaling", action="store_true",
                   help="time against triangle count and pixel count (generated scenes)")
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


def parse_spp(text):
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"--spp: expected comma-separated integers, found '{text}'") from None


def select_methods(args):
    from . import bench_methods as bm

    spp = parse_spp(args.spp)
    table = {
        "native": [bm.Native(args.raytracer, args.threads)],
        "native-1": [bm.Native(args.raytracer, 1)],
        "llvm-cold": [bm.Ceng2mi("llvm_ad_rgb", "cold", args.threads)],
        "llvm-warm": [bm.Ceng2mi("llvm_ad_rgb", "warm", args.threads)],
        "llvm-precise": [bm.Ceng2mi("llvm_ad_rgb", "warm", args.threads, precise="on")],
        "llvm-float32": [bm.Ceng2mi("llvm_ad_rgb", "warm", args.threads, precise="off")],
        "scalar": [bm.Ceng2mi("scalar_rgb", "warm", args.threads)],
        "mitsuba": [bm.StockMitsuba(n) for n in spp],
    }
    default = [n for n in table if n != "llvm-float32"]
    names = default if args.methods is None else [
        n.strip() for n in args.methods.split(",") if n.strip()]
    unknown = [n for n in names if n not in table]
    if unknown:
        raise UserError(f"--methods: unknown method '{unknown[0]}' (choose from "
                        f"{', '.join(table)})")
    return [m for n in names for m in table[n]]


def run(args):
    if args.repeat < 1:
        raise UserError("--repeat must be at least 1")
    modes = [m for m in ("stability", "scaling") if getattr(args, m)]
    if not modes and not args.scenes:
        raise UserError("bench: give SCENE files, --stability or --scaling")
    for scene in args.scenes:
        if not scene.is_file():
            raise UserError(f"{scene}: cannot read file: no such file")
    args.output.mkdir(parents=True, exist_ok=True)
    if args.scenes:
        bench_scenes(args)
    if args.stability:
        from .bench_stability import run_stability

        run_stability(args)
    if args.scaling:
        from .bench_scaling import run_scaling

        run_scaling(args)
    return 0


# ---- SCENE... : every method on every scene ----------------------------------------------------

def summarise(samples):
    """Median timings over the repeats (peak memory: the largest)."""
    def median(key):
        values = [getattr(s, key) for s in samples if getattr(s, key) is not None]
        return statistics.median(values) if values else None

    walls = [s.wall_s for s in samples]
    mems = [s.peak_mem_mb for s in samples if s.peak_mem_mb is not None]
    return {"repeats": len(samples), "wall_s": statistics.median(walls),
            "wall_s_min": min(walls), "wall_s_max": max(walls), "kernel_s": median("kernel_s"),
            "compile_s": median("compile_s"), "peak_mem_mb": max(mems) if mems else None}


def bench_scene(scene, methods, repeat, work, reference_method):
    """Rows for one scene: the reference rendered once, then each method ``repeat`` times."""
    from .bench_methods import MethodFailed, error_stats

    progress(f"{scene.name}: reference ({reference_method.label})")
    try:
        ref = reference_method.run(scene, work).image
    except MethodFailed as e:
        raise UserError(f"bench: no reference image: {e}") from None
    rows = []
    for k, method in enumerate(methods, 1):
        row = {"scene": scene.name, "method": method.name, "setting": method.setting,
               "pixels": ref.shape[0] * ref.shape[1]}
        why = method.missing()
        if why:
            progress(f"{scene.name}: [{k}/{len(methods)}] {method.label}: skipped, {why}")
            rows.append({**row, "note": f"skipped: {why}"})
            continue
        try:
            method.prepare(scene, work)
            samples = []
            for i in range(repeat):
                s = method.run(scene, work)
                samples.append(s)
                progress(f"{scene.name}: [{k}/{len(methods)}] {method.label} run {i + 1}/"
                         f"{repeat}: {s.wall_s:.3f} s")
        except MethodFailed as e:
            progress(f"{scene.name}: [{k}/{len(methods)}] {method.label}: FAILED: {e}")
            rows.append({**row, "note": f"failed: {e}".replace("\n", " | ")})
            continue
        rows.append({**row, **summarise(samples), **error_stats(ref, samples[-1].image),
                     "note": ""})
    return rows


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isinf(value):
            return "inf"
        return f"{value:.6g}"
    return str(value)


def write_csv(path, rows, fields):
    from .imageio import atomic_write

    def write(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({k: _fmt(r.get(k)) for k in fields})

    atomic_write(path, write)


def read_csv(path):
    """results.csv back as dicts with numbers as floats (empty cells: None)."""
    out = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row = {}
            for k, v in r.items():
                try:
                    row[k] = None if v == "" else float(v)
                except ValueError:
                    row[k] = v
            out.append(row)
    return out


def print_table(rows, out=sys.stdout):
    """The results as a Markdown table, with each method's wall time as a ratio of the native
    tracer's (all threads) on the same scene: the side-by-side figure a noisy machine allows."""
    base = {r["scene"]: r["wall_s"] for r in rows
            if r["method"] == "native" and r.get("wall_s") and not r["setting"].startswith("1 ")}
    print("| scene | method | setting | wall s (median) | x native | kernel s | compile s | "
          "peak MiB | px off >1 | max diff | PSNR dB |", file=out)
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|", file=out)
    for r in rows:
        if r.get("wall_s") is None:
            print(f"| {r['scene']} | {r['method']} | {r['setting']} | {r.get('note', '')} "
                  "| | | | | | | |", file=out)
            continue
        ratio = r["wall_s"] / base[r["scene"]] if base.get(r["scene"]) else None
        pct = r["pct_off_gt1"]
        psnr = "identical" if math.isinf(r["psnr_db"]) else f"{r['psnr_db']:.1f}"
        cells = [r["scene"], r["method"], r["setting"], f"{r['wall_s']:.3f}",
                 f"{ratio:.2f}" if ratio else "",
                 "" if r.get("kernel_s") is None else f"{r['kernel_s']:.3f}",
                 "" if r.get("compile_s") is None else f"{r['compile_s']:.3f}",
                 "" if r.get("peak_mem_mb") is None else f"{r['peak_mem_mb']:.0f}",
                 f"{int(r['pixels_off_gt1'])} ({pct:.3g} %)", f"{int(r['max_diff'])}", psnr]
        print("| " + " | ".join(cells) + " |", file=out)


def bench_scenes(args):
    from . import bench_charts
    from .bench_methods import Native

    methods = select_methods(args)
    reference = Native(args.raytracer, args.threads)
    why = reference.missing()
    if why:
        raise UserError(f"bench: the reference is the native tracer: {why}")
    rows = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ceng2mi-bench-") as tmp:
        for n, scene in enumerate(args.scenes, 1):
            work = Path(tmp) / f"scene{n}"
            work.mkdir()
            progress(f"scene {n}/{len(args.scenes)}: {scene}")
            rows += bench_scene(scene, methods, args.repeat, work, reference)
            for m in methods:
                m.finish(work)
            write_csv(args.output / "results.csv", rows, CSV_FIELDS)  # partial results kept
    for scene in args.scenes:
        scene_rows = [r for r in rows if r["scene"] == scene.name and r.get("wall_s")]
        chart = args.output / f"time-vs-error-{scene.stem}.png"
        bench_charts.time_vs_error(chart, scene_rows, f"{scene.name}: speed against accuracy")
        progress(f"chart: {chart}")
    with open(args.output / "results.md", "w") as f:
        print_table(rows, f)
    print_table(rows)
    progress(f"results: {args.output / 'results.csv'} ({time.perf_counter() - start:.0f} s)")
    return rows
