"""``ceng2mi bench --scaling``: how the cost grows with triangles and with pixels.

Both engines render generated scenes (``procedural``): a mesh from 1k to 2M triangles at a
fixed resolution, and a course-sized scene from 64x64 to 1024x1024 pixels. With a BVH the
time per ray should grow with the log of the triangle count; the fit ``t = a + b log10(N)``
(least squares, per engine) says by how much, and the pixel sweep's fit ``t = c + d * pixels``
separates the fixed cost (start-up, parsing, compilation) from the cost per pixel.
"""

import json
import math
import tempfile
import time
from pathlib import Path

SCALING_FIELDS = ["sweep", "label", "method", "setting", "triangles", "pixels", "repeats",
                  "wall_s", "kernel_s", "compile_s", "peak_mem_mb", "ns_per_ray", "note"]

TRIANGLE_SIZE = 512  # pixels a side for the triangle sweep


def triangle_counts(max_triangles, quick=False):
    if quick:
        return [1000, 4000]
    counts, n = [], 1000
    while n <= max_triangles * 1.0001:
        counts.append(int(n))
        n *= math.sqrt(10.0)  # two points a decade
    if counts[-1] < max_triangles * 0.99:
        counts.append(int(max_triangles))
    return counts


def pixel_sides(max_pixels, quick=False):
    if quick:
        return [32, 64]
    sides, s = [], 64
    while s * s <= max_pixels:
        sides.append(s)
        s *= 2
    return sides


def write_mesh_scene(path, triangles, width, height):
    """``procedural``'s bumpy blob on a floor, about ``triangles`` faces, two lights; returns
    the face count."""
    from ..scene import procedural

    return procedural.write_mesh_scene(path, triangles, width=width, height=height, lights=2)


def write_course_scene(path, width, height):
    """``procedural``'s course-sized bunny (~5k faces, one light) at another resolution."""
    from ..scene import procedural

    return procedural.write_bunny_scene(path, width=width, height=height, lights=1)


def fit_log(xs, ys):
    """Least squares of y = a + b log10(x): {'a', 'b', 'r2'}."""
    return _fit([math.log10(x) for x in xs], ys)


def fit_linear(xs, ys):
    return _fit(list(xs), ys)


def _fit(xs, ys):
    n = len(xs)
    if n < 2:
        return None
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    if sxx == 0:
        return None
    b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
    a = my - b * mx
    ss_tot = sum((y - my) ** 2 for y in ys)
    ss_res = sum((y - a - b * x) ** 2 for x, y in zip(xs, ys))
    return {"a": a, "b": b, "r2": 1.0 - ss_res / ss_tot if ss_tot else 1.0}


def _scaling_methods(args):
    from .methods import Ceng2mi, Native

    return [Native(args.raytracer, args.threads), Ceng2mi("llvm_ad_rgb", "warm", args.threads)]


def _time(method, scene, work, repeat):
    from .tables import progress, summarise
    from .methods import MethodFailed

    try:
        method.prepare(scene, work)
        samples = [method.run(scene, work) for _ in range(repeat)]
    except MethodFailed as e:
        progress(f"scaling: {method.label} on {scene.name} failed: {e}")
        return {"note": f"failed: {e}".replace("\n", " | ")}
    finally:
        method.finish(work)
    return summarise(samples)


def run_scaling(args):
    from . import charts
    from .tables import progress, write_csv
    from ..scene.errors import UserError

    methods = _scaling_methods(args)
    for m in methods:
        if m.missing():
            if m.name == "native":
                raise UserError(f"bench: {m.missing()}")
            progress(f"scaling: {m.label} skipped, {m.missing()}")
    methods = [m for m in methods if not m.missing()]
    repeat = min(args.repeat, 3)
    rows, out = [], args.output
    start = time.perf_counter()
    size = 64 if args.quick else TRIANGLE_SIZE
    plan = [("triangles", n, size, size) for n in triangle_counts(args.max_triangles, args.quick)]
    plan += [("pixels", None, s, s) for s in pixel_sides(args.max_pixels, args.quick)]
    with tempfile.TemporaryDirectory(prefix="ceng2mi-scaling-") as tmp:
        for k, (sweep, n, w, h) in enumerate(plan, 1):
            work = Path(tmp) / f"{sweep}-{k}"
            work.mkdir()
            scene = work / "scene.txt"
            triangles = (write_mesh_scene(scene, n, w, h) if sweep == "triangles"
                         else write_course_scene(scene, w, h))
            for m in methods:
                row = {"sweep": sweep, "label": m.label, "method": m.name, "setting": m.setting,
                       "triangles": triangles, "pixels": w * h}
                row.update(_time(m, scene, work, repeat))
                if row.get("wall_s") is not None:
                    t = row["kernel_s"] if row.get("kernel_s") else row["wall_s"]
                    row["ns_per_ray"] = 1e9 * t / (w * h)
                rows.append(row)
                progress(f"scaling: [{k}/{len(plan)}] {sweep}: {triangles} triangles, {w}x{h}, "
                         f"{m.label}: {_secs(row.get('wall_s'))} wall, "
                         f"{_secs(row.get('kernel_s'))} render")
            scene.unlink()
            write_csv(out / "scaling.csv", rows, SCALING_FIELDS)
    fits = fit_rows(rows)
    (out / "scaling-fit.json").write_text(json.dumps(fits, indent=1) + "\n")
    charts.scaling(out / "scaling-triangles.png",
                         [r for r in rows if r["sweep"] == "triangles"], "triangles",
                         f"triangles (log scale; {size}x{size} pixels)",
                         {label: {"a_ns": f["a"], "b_ns": f["b"]}
                          for label, f in fits["triangles"].items() if f},
                         "time against triangle count")
    charts.scaling(out / "scaling-pixels.png", [r for r in rows if r["sweep"] == "pixels"],
                         "pixels", "pixels (log scale; the course-sized scene)", None,
                         "time against pixel count")
    with open(out / "scaling.md", "w") as f:
        print_fits(fits, f)
    print_fits(fits)
    progress(f"scaling: done in {time.perf_counter() - start:.0f} s; {out / 'scaling.csv'}")
    return rows, fits


def fit_rows(rows):
    """Per engine: time per ray (ns) against log10(triangles), and wall time against pixels."""
    fits = {"triangles": {}, "pixels": {}}
    for label in sorted({r["label"] for r in rows}):
        tri = [r for r in rows if r["label"] == label and r["sweep"] == "triangles"
               and r.get("ns_per_ray") is not None]
        fits["triangles"][label] = fit_log([r["triangles"] for r in tri],
                                           [r["ns_per_ray"] for r in tri])
        pix = [r for r in rows if r["label"] == label and r["sweep"] == "pixels"
               and r.get("wall_s") is not None]
        f = fit_linear([r["pixels"] for r in pix], [r["wall_s"] for r in pix])
        fits["pixels"][label] = None if f is None else {
            "fixed_s": f["a"], "ns_per_pixel": 1e9 * f["b"], "r2": f["r2"]}
    return fits


def print_fits(fits, out=None):
    print("| engine | time per ray against triangles | wall time against pixels |", file=out)
    print("|---|---|---|", file=out)
    for label in fits["triangles"]:
        t, p = fits["triangles"][label], fits["pixels"].get(label)
        tt = "" if not t else (f"{t['a']:.0f} + {t['b']:.1f} log10(N) ns (R^2 {t['r2']:.2f})")
        pp = "" if not p else (f"{p['fixed_s']:.3f} s + {p['ns_per_pixel']:.0f} ns/pixel "
                               f"(R^2 {p['r2']:.2f})")
        print(f"| {label} | {tt} | {pp} |", file=out)


def _secs(v):
    return "-" if v is None else f"{v:.3f} s"
