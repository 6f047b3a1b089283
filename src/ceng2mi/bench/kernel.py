"""Render speed figures for issue 3 (a benchmark, not a test): ``python -m ceng2mi.bench.kernel``.

1. kernel: the whole render kernel against a kernel that casts the same rays (primary
   ray_intersect, one ray_test per light, the same mirror rays) and does nothing else, both
   measured in this run, warm (compiled), median of N; and the render with the edge
   decisions (custom_plugins/watertight.py) against Embree's alone, on the course scene and
   the 1M-triangle mesh;
2. command: ``ceng2mi render`` on an 800x800 course-sized scene with a cold kernel cache (an
   empty DRJIT_CACHE_DIR) and a warm one, wall time of the whole process, median of N;
3. mesh: an 800x800 render of the 1M-triangle scene, ``ceng2mi render`` and ``./Raytracer``
   side by side (whole commands, interleaved in pairs, medians of at least 5: wall and CPU
   seconds, and the median of the per-pair wall ratio).

Figures go to stdout and to ``out/render_bench/render_bench.json``. Wall times on a shared
machine are noisy: the medians and the ratios measured side by side are what to read.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .. import REPO


def _with_resolution(src, dst, width, height):
    """Copy a scene file with the #Camera resolution replaced."""
    lines = Path(src).read_text().splitlines()
    out, in_camera, field = [], False, 0
    for line in lines:
        tokens = line.split()
        if tokens and tokens[0].startswith("#"):
            in_camera, field = tokens[0] == "#Camera", 0
        elif tokens and in_camera:
            field += 1
            if field == 6:
                line = f"{width} {height}"
        out.append(line)
    Path(dst).write_text("\n".join(out) + "\n")
    return dst


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def bench_kernel(scene_path, repeats=7, threads=None):
    """(full render kernel, cast-only kernel) seconds, warm, and the ray count."""
    import drjit as dr

    from ..render.engine import load_scene

    scene, model, _, _ = load_scene(scene_path, threads=threads)
    integrator = scene.integrator()
    sensor = scene.sensors()[0]

    def run(cast_only):
        integrator.cast_only = cast_only
        img = integrator.render(scene, sensor)
        dr.eval(img)
        dr.sync_thread()

    for mode in (False, True):  # compile both first
        run(mode)
    # Interleaved, so that a change in the machine's load hits both alike.
    full_all, cast_all = [], []
    for _ in range(repeats):
        full_all.append(_median_time(lambda: run(False), 1)[0])
        cast_all.append(_median_time(lambda: run(True), 1)[0])
    full, cast = statistics.median(full_all), statistics.median(cast_all)
    integrator.cast_only = False
    w, h = model.camera.width, model.camera.height
    return {"scene": str(scene_path), "pixels": w * h, "lights": len(model.lights),
            "max_depth": model.max_depth, "kernel_s": full, "cast_only_s": cast,
            "ratio": full / cast, "kernel_all_s": full_all, "cast_only_all_s": cast_all}


def render_times(scene_path, edges, repeats, threads=None):
    """Wall and process CPU seconds of each of ``repeats`` warm renders of one scene, with or
    without the edge decisions (a process renders one scene, as ``ceng2mi render`` does), and
    how many rays of each kind the edge decisions took to the host."""
    import drjit as dr

    from ..render.engine import load_scene

    scene = load_scene(scene_path, threads=threads, watertight=edges)[0]
    integrator, sensor = scene.integrator(), scene.sensors()[0]
    times = []
    for k in range(repeats + 2):  # (the first two compile and warm)
        t0, c0 = time.perf_counter(), time.process_time()
        dr.eval(integrator.render(scene, sensor))
        dr.sync_thread()
        times.append((time.perf_counter() - t0, time.process_time() - c0))
    return {"times": times[2:], "host_rays": integrator.edge_counts}


def bench_edges(scene_path, rounds=3, repeats=15):
    """The edge decisions' cost (custom_plugins/watertight.py): the scene rendered with them and
    without (Embree's alone), each in its own process, ``rounds`` processes of each alternating,
    ``repeats`` warm renders each; medians of wall and process CPU seconds."""
    times, host_rays = {True: [], False: []}, {}
    for k in range(rounds):
        for edges in ((True, False) if k % 2 else (False, True)):
            code = ("import json, sys; from ceng2mi.bench.kernel import render_times; "
                    f"print(json.dumps(render_times(sys.argv[1], {edges}, {repeats})))")
            proc = subprocess.run([sys.executable, "-c", code, str(scene_path)],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                raise RuntimeError(f"render_times failed: {proc.stderr.strip()}")
            answer = json.loads(proc.stdout.strip().splitlines()[-1])
            times[edges] += answer["times"]
            host_rays = answer["host_rays"] or host_rays
    med = statistics.median
    out = {"scene": str(scene_path), "host_rays": host_rays}
    for edges, name in ((True, "with"), (False, "without")):
        out[f"{name}_wall_s"] = med(w for w, _ in times[edges])
        out[f"{name}_cpu_s"] = med(c for _, c in times[edges])
    out["ratio_wall"] = out["with_wall_s"] / out["without_wall_s"]
    out["ratio_cpu"] = out["with_cpu_s"] / out["without_cpu_s"]
    return out


def _print_edges(label, e):
    print(f"  {label}: with edge decisions {e['with_wall_s'] * 1e3:.1f} ms wall "
          f"({e['with_cpu_s'] * 1e3:.0f} ms CPU), Embree's alone {e['without_wall_s'] * 1e3:.1f} "
          f"ms ({e['without_cpu_s'] * 1e3:.0f} ms CPU): {e['ratio_wall']:.2f}x wall, "
          f"{e['ratio_cpu']:.2f}x CPU; rays decided on the host: "
          + ", ".join(f"{n} {kind}" for kind, n in e["host_rays"].items()))


CPU_TIMES = []  # (wall, user + sys) of every command run, for the JSON


def _run_command(cmd, env=None, cpu=False):
    """Wall seconds of a whole command, or (wall, CPU) seconds with ``cpu`` (CPU seconds also
    go to CPU_TIMES: less sensitive to other work on the machine than the wall time)."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed: {proc.stderr.strip()}")
    cpu_s = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    CPU_TIMES.append((Path(str(cmd[0])).name, elapsed, cpu_s))
    return (elapsed, cpu_s) if cpu else elapsed


def bench_command(scene_path, repeats=5):
    """Whole `ceng2mi render` wall time, cold (empty kernel cache) and warm."""
    exe = [sys.executable, "-m", "ceng2mi", "render", str(scene_path), "-q"]
    cold, warm = [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = ["-o", os.path.join(tmp, "o.ppm")]
        for k in range(repeats):
            cache = os.path.join(tmp, f"cold{k}")
            cold.append(_run_command(exe + out, dict(os.environ, DRJIT_CACHE_DIR=cache)))
        env = dict(os.environ, DRJIT_CACHE_DIR=os.path.join(tmp, "warm"))
        _run_command(exe + out, env)  # fills the cache
        for _ in range(repeats):
            warm.append(_run_command(exe + out, env))
    return {"scene": str(scene_path), "cold_s": statistics.median(cold),
            "warm_s": statistics.median(warm), "cold_all_s": cold, "warm_all_s": warm}


def bench_vs_native(scene_path, repeats=5):
    """Both whole commands, side by side: interleaved in pairs (which goes first alternates),
    so that a change in the machine's load hits both alike; medians of wall and CPU seconds
    and of the per-pair wall ratio."""
    raytracer = REPO / "Raytracer"
    ours, native, ratios = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "o.ppm")
        cmd_ours = [sys.executable, "-m", "ceng2mi", "render", str(scene_path), "-q", "-o", out]
        cmd_native = [str(raytracer), "-q", "-o", out, str(scene_path)]
        _run_command(cmd_ours)  # warm kernel cache and page cache for both
        _run_command(cmd_native)
        for k in range(repeats):
            if k % 2:
                n = _run_command(cmd_native, cpu=True)
                o = _run_command(cmd_ours, cpu=True)
            else:
                o = _run_command(cmd_ours, cpu=True)
                n = _run_command(cmd_native, cpu=True)
            ours.append(o)
            native.append(n)
            ratios.append(o[0] / n[0])
    med = statistics.median
    o, n = med(w for w, _ in ours), med(w for w, _ in native)
    return {"scene": str(scene_path), "ceng2mi_s": o, "native_s": n, "ratio": med(ratios),
            "ceng2mi_cpu_s": med(c for _, c in ours), "native_cpu_s": med(c for _, c in native),
            "ceng2mi_all_s": [w for w, _ in ours], "native_all_s": [w for w, _ in native]}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ceng2mi.bench.kernel", description=__doc__)
    p.add_argument("--scene", default=str(REPO / "scenes" / "demo.txt"),
                   help="course-sized scene, rendered at 800x800 (default scenes/demo.txt)")
    p.add_argument("--mesh", default=None,
                   help="the 1M-triangle scene, rendered at 800x800 (default: "
                        "scenes/generated/mesh-1m.txt, generated with ceng2mi.scene.procedural)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default=str(REPO / "out" / "render_bench"))
    p.add_argument("--skip-mesh", action="store_true")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scene800 = _with_resolution(args.scene, out / "course-800.txt", 800, 800)
    results = {"machine": {"cpus": os.cpu_count(), "load_average": os.getloadavg()}}

    print("kernel vs cast-only (warm, 800x800)...", file=sys.stderr)
    k = results["kernel"] = bench_kernel(scene800, repeats=max(args.repeats, 5))
    print(f"  render kernel {k['kernel_s'] * 1e3:.1f} ms, same rays cast only "
          f"{k['cast_only_s'] * 1e3:.1f} ms: ratio {k['ratio']:.2f} (target <= 1.25)")

    print("edge decisions against Embree's alone (warm, 800x800, separate processes)...",
          file=sys.stderr)
    results["edges"] = bench_edges(scene800)
    _print_edges("course scene", results["edges"])

    print("whole command, cold and warm kernel cache...", file=sys.stderr)
    c = results["command"] = bench_command(scene800, repeats=args.repeats)
    print(f"  ceng2mi render 800x800: cold cache {c['cold_s']:.2f} s (target < 1.2), "
          f"warm {c['warm_s']:.2f} s (target < 0.6)")

    if not args.skip_mesh and args.mesh is None:
        from ..scene.procedural import generated_scene

        args.mesh = str(generated_scene("mesh-1m"))
    if not args.skip_mesh:
        print("1M-triangle mesh vs native...", file=sys.stderr)
        mesh800 = _with_resolution(args.mesh, out / "mesh-1m-800.txt", 800, 800)
        results["mesh_edges"] = bench_edges(mesh800, repeats=7)
        _print_edges("1M triangles", results["mesh_edges"])
        m = results["mesh"] = bench_vs_native(mesh800, repeats=max(5, args.repeats))
        print(f"  1M triangles 800x800: ceng2mi {m['ceng2mi_s']:.2f} s (CPU "
              f"{m['ceng2mi_cpu_s']:.2f} s), native {m['native_s']:.2f} s (CPU "
              f"{m['native_cpu_s']:.2f} s): ratio {m['ratio']:.2f} (target <= 1)")
    results["commands_wall_cpu_s"] = CPU_TIMES
    results["machine"]["load_average_after"] = os.getloadavg()
    (out / "render_bench.json").write_text(json.dumps(results, indent=2))
    print(f"figures: {out / 'render_bench.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
