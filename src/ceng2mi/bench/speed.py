"""``ceng2mi bench SCENE...``: every method on every scene, timed against the native reference."""

import math
import sys
import tempfile
import time
from pathlib import Path

from ..scene.errors import UserError
from . import charts
from .methods import MethodFailed, Native, error_stats, select_methods
from .tables import progress, summarise, write_csv

CSV_FIELDS = ["scene", "method", "setting", "repeats", "wall_s", "wall_s_min", "wall_s_max",
              "kernel_s", "compile_s", "peak_mem_mb", "pixels", "pixels_off_gt1",
              "pct_off_gt1", "max_diff", "psnr_db", "rmse", "mae", "note"]


def bench_scene(scene, methods, repeat, work, reference_method):
    """Rows for one scene: the reference rendered once, then each method ``repeat`` times."""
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
        charts.time_vs_error(chart, scene_rows, f"{scene.name}: speed against accuracy")
        progress(f"chart: {chart}")
    with open(args.output / "results.md", "w") as f:
        print_table(rows, f)
    print_table(rows)
    progress(f"results: {args.output / 'results.csv'} ({time.perf_counter() - start:.0f} s)")
    return rows
