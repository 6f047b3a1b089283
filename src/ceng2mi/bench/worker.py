"""The child process of ``ceng2mi bench``: render scenes, print one JSON line per scene.

    python -m ceng2mi.bench.worker ceng2mi --variant llvm_ad_rgb [--precise auto|on|off]
                                   [--threads N] --out DIR SCENE...
    python -m ceng2mi.bench.worker mitsuba --variant llvm_ad_rgb --spp N --out DIR SCENE.xml...

Each line holds the scene, the image (a float32 HxWx3 .npy in 0..255 units, written to DIR),
the in-process wall time of that scene, the render's kernel and compile times (from Dr.Jit's
kernel history, or ``render_file``'s render phase on scalar_rgb) and the process's own peak
memory so far (VmHWM, MiB). A scene that fails gives a line
with ``error`` and the worker goes on with the next one. Nothing but those lines on stdout.
"""

import argparse
import json
import os
import sys
import time
import traceback
from pathlib import Path

import numpy as np


def peak_memory_mib():
    """This process's own peak resident memory (VmHWM), None without /proc. Not ru_maxrss:
    Linux carries the high-water mark of the memory a process had before exec (its parent's,
    for a child started by fork or vfork) into ru_maxrss, so a child of a big bench process
    would report the parent's size."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def kernel_times():
    """(execution s, compilation s) of the kernels launched since the last call."""
    import drjit as dr

    exec_ms = compile_ms = 0.0
    for k in dr.kernel_history():
        exec_ms += k.get("execution_time", 0.0) or 0.0
        compile_ms += (k.get("codegen_time", 0.0) or 0.0) + (k.get("backend_time", 0.0) or 0.0)
    return exec_ms / 1000.0, compile_ms / 1000.0


def render_ceng2mi(scene, args):
    """ceng2mi's own render path, exactly what ``ceng2mi render`` runs. On the JIT variants the
    kernel and compile times come from Dr.Jit's kernel history (execution, and codegen +
    backend compilation, summed over the kernels); on scalar_rgb the render phase is all
    kernel."""
    from ceng2mi.render import render_file

    result = render_file(scene, variant=args.variant, threads=args.threads,
                         precise=args.precise)
    render_s = (result.timings or {}).get("render")
    kernel = compile_ = None
    if args.variant != "scalar_rgb":
        kernel, compile_ = kernel_times()
    if not kernel:
        kernel = render_s
    return np.asarray(result.image, dtype=np.float32), kernel, compile_


def render_mitsuba(scene, args):
    """Stock Mitsuba on an exported physical scene: mi.load_file + mi.render, nothing of ours."""
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(args.variant)
    if args.variant.startswith(("llvm", "cuda")):
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()  # drop what came before
    loaded = mi.load_file(str(scene))
    image = mi.render(loaded, spp=args.spp)
    array = np.array(image)  # waits for the kernels
    dr.sync_thread()
    kernel, compile_ = kernel_times() if args.variant.startswith(("llvm", "cuda")) else (None,
                                                                                         None)
    array = array[..., :3] * args.film_scale
    return array.astype(np.float32), kernel, compile_


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ceng2mi.bench.worker")
    p.add_argument("engine", choices=["ceng2mi", "mitsuba"])
    p.add_argument("scenes", nargs="+", type=Path)
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--threads", type=int)
    p.add_argument("--precise", choices=("auto", "on", "off"), default="auto",
                   help="ceng2mi: render_file's precise mode (default auto)")
    p.add_argument("--spp", type=int, default=1)
    p.add_argument("--film-scale", type=float, default=1.0,
                   help="multiply stock Mitsuba's film values by this to get 0..255 units "
                        "(default 1: the physical export's film holds the homework colours)")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)

    if args.engine == "ceng2mi" and args.variant != "scalar_rgb":
        import drjit as dr

        dr.set_flag(dr.JitFlag.KernelHistory, True)
    render = render_ceng2mi if args.engine == "ceng2mi" else render_mitsuba
    for i, scene in enumerate(args.scenes):
        line = {"scene": str(scene)}
        start = time.perf_counter()
        try:
            if args.engine == "ceng2mi" and args.variant != "scalar_rgb":
                import drjit as dr

                dr.kernel_history()
            image, kernel, compile_ = render(scene, args)
            line["wall_s"] = time.perf_counter() - start
            path = args.out.resolve() / f"image-{i}.npy"
            np.save(path, image)
            line.update(image=str(path), kernel_s=kernel, compile_s=compile_,
                        peak_mem_mb=peak_memory_mib())
        except Exception as e:  # reported per scene; the parent decides what it means
            line["error"] = f"{type(e).__name__}: {e}"
            traceback.print_exc(file=sys.stderr)
        print(json.dumps(line), flush=True)
    if args.engine == "ceng2mi":
        # As `ceng2mi render` ends (cli._exit_without_teardown): every result is out, the
        # teardown of Mitsuba and Python would only free memory. Stock Mitsuba runs as a plain
        # user script would, teardown included.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
