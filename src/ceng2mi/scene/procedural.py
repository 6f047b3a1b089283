"""Procedural scenes too big to commit, and the native tracer's benchmark.

Everything is pure numpy (a 2M-triangle scene is written in a few seconds):

- ``uv_sphere(rows, cols)``: a closed triangle mesh of the unit sphere (outward, counter-clockwise);
- ``blob_mesh(triangles)``: a sphere with smooth bumps, about ``triangles`` faces;
- ``bunny_mesh()``: a course-sized "bunny" (body, head, ears, tail) of about 5k triangles;
- ``write_mesh_scene(path, triangles, width, height, lights)``: a blob on a floor, framed;
- ``write_bunny_scene(path)``: the bunny at 512x512 with one light;
- ``python -m ceng2mi.scene.procedural bench-native``: renders the large scenes with ./Raytracer and
  prints wall time, rays per second and peak memory.

Generated scenes go to ``scenes/generated/`` (git-ignored).
"""

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import REPO
from ..imageio import atomic_write

GENERATED = REPO / "scenes" / "generated"


# ---------------------------------------------------------------------------------------------
# meshes: (vertices float64 Vx3, faces int64 Fx3 with 0-based indices, counter-clockwise outside)

def uv_sphere(rows, cols):
    """Unit sphere with ``rows`` latitude bands and ``cols`` meridians: 2*cols*(rows-1) faces."""
    if rows < 2 or cols < 3:
        raise ValueError("uv_sphere needs rows >= 2 and cols >= 3")
    theta = np.linspace(0.0, math.pi, rows + 1)[1:-1]           # rings without the poles
    phi = np.linspace(0.0, 2.0 * math.pi, cols, endpoint=False)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack([st * np.cos(phi), np.broadcast_to(ct, (rows - 1, cols)), st * np.sin(phi)], axis=-1)
    verts = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    top, bottom = 0, len(verts) - 1
    c = np.arange(cols)
    cn = (c + 1) % cols

    def idx(r, k):  # vertex of ring r (0-based), meridian k
        return 1 + r * cols + k

    faces = [np.stack([np.full(cols, top), idx(0, cn), idx(0, c)], axis=1)]
    r = np.arange(rows - 2)[:, None]
    a, b = idx(r, c), idx(r, cn)
    a2, b2 = idx(r + 1, c), idx(r + 1, cn)
    faces.append(np.stack([a, b, b2], axis=-1).reshape(-1, 3))
    faces.append(np.stack([a, b2, a2], axis=-1).reshape(-1, 3))
    faces.append(np.stack([np.full(cols, bottom), idx(rows - 2, c), idx(rows - 2, cn)], axis=1))
    return verts, np.concatenate(faces).astype(np.int64)


def _rows_cols(triangles):
    """Rows and columns of a uv_sphere with about ``triangles`` faces (cols = 2 * (rows - 1))."""
    bands = max(2, round(math.sqrt(max(triangles, 16) / 4.0)))
    return bands + 1, 2 * bands


def blob_mesh(triangles):
    """A unit-sized sphere with smooth bumps (no self-intersections), about ``triangles`` faces."""
    verts, faces = uv_sphere(*_rows_cols(triangles))
    x, y, z = verts.T
    bump = 0.12 * np.sin(5 * x + 1.0) * np.sin(4 * y + 0.5) * np.sin(3 * z + 2.0) + 0.05 * np.sin(11 * x * y)
    return verts * (1.0 + bump)[:, None], faces


def _part(triangles, centre, radii, tilt_z=0.0):
    verts, faces = uv_sphere(*_rows_cols(triangles))
    verts = verts * np.asarray(radii)
    c, s = math.cos(tilt_z), math.sin(tilt_z)
    verts = verts @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return verts + np.asarray(centre), faces


def bunny_mesh():
    """A course-sized bunny-like mesh (~5k triangles): body, head, two ears, tail."""
    parts = [
        _part(2400, (0.0, -0.1, 0.0), (0.7, 0.52, 0.55)),
        _part(1250, (0.62, 0.32, 0.0), (0.3, 0.28, 0.27)),
        _part(520, (0.62, 0.82, 0.13), (0.07, 0.3, 0.05), tilt_z=-0.25),
        _part(520, (0.62, 0.82, -0.13), (0.07, 0.3, 0.05), tilt_z=-0.15),
        _part(290, (-0.72, 0.0, 0.0), (0.13, 0.13, 0.13)),
    ]
    verts, faces, offset = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(verts), np.concatenate(faces)


# ---------------------------------------------------------------------------------------------
# scene text

def _rows(fmt, array):
    """Format rows of ``array`` with the per-row ``fmt`` in one C-level % operation (fast)."""
    array = np.asarray(array)
    if len(array) == 0:
        return ""
    return (fmt * len(array)) % tuple(array.ravel().tolist())


_LIGHTS = [  # positions and intensities of the lights a generated scene may have, in this order
    ((3.0, 4.0, 4.0), (3200.0, 3000.0, 2800.0)),
    ((-4.0, 2.5, 3.0), (900.0, 1100.0, 1600.0)),
    ((0.0, 5.0, -3.0), (1200.0, 900.0, 700.0)),
    ((-2.0, 6.0, 5.0), (800.0, 800.0, 800.0)),
]


def scene_text(verts, faces, width, height, lights, floor_y=None, camera=None):
    """Scene text for one mesh (material 1) on an optional floor (material 2), ``lights`` lights."""
    if not 0 <= lights <= len(_LIGHTS):
        raise ValueError(f"lights must be between 0 and {len(_LIGHTS)}")
    eye, gaze = camera or ((0.0, 0.6, 3.4), (0.0, -0.17, -1.0))
    aspect = width / height
    half_h = 0.45
    out = [
        "#BackgroundColor\n20 24 32\n",
        "#MaxRecursionDepth\n1\n",
        "#ShadowRayEpsilon\n1e-4\n",
        "#Camera\n%g %g %g\n%g %g %g\n0 1 0\n%.6f %.6f %.6f %.6f\n1\n%d %d\n"
        % (*eye, *gaze, -half_h * aspect, half_h * aspect, -half_h, half_h, width, height),
        "#AmbientLight\n25 25 25\n",
        "#Material\n1\n0.3 0.28 0.25\n0.75 0.7 0.62\n0.35 0.35 0.35\n24\n0 0 0\n",
        "#Material\n2\n0.2 0.2 0.22\n0.4 0.42 0.45\n0.1 0.1 0.1\n4\n0.25 0.25 0.25\n",
    ]
    for k in range(lights):
        pos, power = _LIGHTS[k]
        out.append("#PointLight\n%d\n%g %g %g\n%g %g %g\n" % (k + 1, *pos, *power))
    n = len(verts)
    out.append("#VertexList\n")
    out.append(_rows("%.6f %.6f %.6f\n", verts))
    if floor_y is not None:
        out.append(_rows("%.6f %.6f %.6f\n", [[-6, floor_y, -6], [6, floor_y, -6], [6, floor_y, 6], [-6, floor_y, 6]]))
        out.append("#Mesh\n2\n2\n%d %d %d\n%d %d %d\n" % (n + 1, n + 4, n + 3, n + 1, n + 3, n + 2))
    out.append("#Mesh\n1\n1\n")
    out.append(_rows("%d %d %d\n", faces + 1))
    return "".join(out)


def _write_atomic(path, text):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))
    return path


def write_mesh_scene(path, triangles, width=1024, height=1024, lights=2):
    """Write a bumpy blob of about ``triangles`` faces on a floor; returns the face count."""
    verts, faces = blob_mesh(triangles)
    floor_y = float(verts[:, 1].min()) - 0.05
    _write_atomic(path, scene_text(verts, faces, width, height, lights, floor_y=floor_y))
    return len(faces) + 2


def write_bunny_scene(path, width=512, height=512, lights=1):
    """Write the course-sized bunny scene (~5k triangles, 512x512, one light); returns the face count."""
    verts, faces = bunny_mesh()
    floor_y = float(verts[:, 1].min()) - 0.04
    camera = ((0.2, 0.7, 3.1), (-0.06, -0.2, -1.0))
    _write_atomic(path, scene_text(verts, faces, width, height, lights, floor_y=floor_y, camera=camera))
    return len(faces) + 2


# ---------------------------------------------------------------------------------------------
# benchmark

BENCH_SCENES = {  # name -> (writer, kwargs, target note)
    "bunny-5k": (write_bunny_scene, {}, "target < 0.25 s"),
    "mesh-100k": (write_mesh_scene, {"triangles": 100_000, "width": 1024, "height": 1024, "lights": 2}, ""),
    "mesh-1m": (write_mesh_scene, {"triangles": 1_000_000, "width": 1024, "height": 1024, "lights": 2},
                "target < 2 s, < 200 B/triangle"),
    "mesh-2m": (write_mesh_scene, {"triangles": 2_000_000, "width": 1024, "height": 1024, "lights": 2}, ""),
}

_SUMMARY = re.compile(r"(\d+)x(\d+), (\d+) triangles, (\d+) spheres, (\d+) lights, (\d+) threads, (\d+) rays"
                      r".*parse ([\d.]+) s, bvh ([\d.]+) s, render ([\d.]+) s, total ([\d.]+) s, peak (-?[\d.]+) MiB")


def generated_scene(name, regenerate=False):
    """Path of a benchmark scene, generating it first if needed."""
    writer, kwargs, _ = BENCH_SCENES[name]
    path = GENERATED / f"{name}.txt"
    if regenerate or not path.exists():
        t0 = time.perf_counter()
        count = writer(path, **kwargs)
        print(f"generated {path.relative_to(REPO)}: {count} triangles in {time.perf_counter() - t0:.1f} s",
              file=sys.stderr, flush=True)
    return path


def run_native(exe, scene, threads=None, output=None):
    """Run the tracer once: wall seconds, its summary line, and its peak memory in bytes.

    The peak is the tracer's own VmHWM (from its summary line): the child's ru_maxrss would
    include the pages of this Python process it was forked from.
    """
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(exe), "-o", str(output or Path(tmp) / "out.ppm"), str(scene)]
        if threads:
            cmd[1:1] = ["-j", str(threads)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        stderr = proc.stderr.read().decode()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {stderr.strip()}")
    m = _SUMMARY.search(stderr)
    if not m:
        raise RuntimeError(f"no summary line from {exe}: {stderr.strip()}")
    w, h, tris, spheres, lights, nthreads, rays = map(int, m.groups()[:7])
    parse, bvh, render, total, peak_mib = map(float, m.groups()[7:])
    peak = peak_mib * 2**20 if peak_mib >= 0 else usage.ru_maxrss * 1024
    return {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "peak_rss_bytes": peak, "width": w, "height": h,
            "triangles": tris, "spheres": spheres, "lights": lights, "threads": nthreads, "rays": rays,
            "parse_s": parse, "bvh_s": bvh, "render_s": render, "total_s": total}


def bench_native(names, repeat=3, threads=None, exe=REPO / "Raytracer", json_path=None, regenerate=False):
    """Render each named scene ``repeat`` times; print and return medians (see BENCH_SCENES).

    Other work on the machine slows wall times down; the CPU seconds (user + system of the
    tracer) and the load average printed with the table tell how much.
    """
    rows = []
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} CPUs")
    header = (f"{'scene':<10} {'triangles':>10} {'size':>9} {'lights':>6} {'thr':>3} {'wall s':>7} {'cpu s':>6} "
              f"{'parse':>6} {'bvh':>6} {'render':>6} {'Mrays/s':>8} {'peak MiB':>8} {'B/tri':>6}  note")
    print(header)
    for name in names:
        scene = generated_scene(name, regenerate)
        runs = [run_native(exe, scene, threads) for _ in range(repeat)]
        med = {k: statistics.median(r[k] for r in runs)
               for k in ("wall_s", "cpu_s", "parse_s", "bvh_s", "render_s", "peak_rss_bytes")}
        first = runs[0]
        mrays = first["rays"] / med["render_s"] * 1e-6 if med["render_s"] > 0 else float("nan")
        per_tri = med["peak_rss_bytes"] / max(1, first["triangles"])
        note = BENCH_SCENES[name][2]
        print(f"{name:<10} {first['triangles']:>10} {first['width']:>4}x{first['height']:<4} {first['lights']:>6} "
              f"{first['threads']:>3} {med['wall_s']:>7.3f} {med['cpu_s']:>6.2f} {med['parse_s']:>6.3f} {med['bvh_s']:>6.3f} "
              f"{med['render_s']:>6.3f} {mrays:>8.2f} {med['peak_rss_bytes'] / 2**20:>8.1f} {per_tri:>6.0f}  {note}",
              flush=True)
        rows.append({"scene": name, "repeat": repeat, "median": med, "rays": first["rays"],
                     "mrays_per_s_render": mrays, "wall_mrays_per_s": first["rays"] / med["wall_s"] * 1e-6,
                     "bytes_per_triangle": per_tri, "runs": runs})
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(rows, indent=2))
        print(f"wrote {json_path}")
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m ceng2mi.scene.procedural", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write one procedural scene")
    gen.add_argument("output")
    gen.add_argument("--triangles", type=int, default=1_000_000)
    gen.add_argument("--width", type=int, default=1024)
    gen.add_argument("--height", type=int, default=1024)
    gen.add_argument("--lights", type=int, default=2)
    gen.add_argument("--bunny", action="store_true", help="the ~5k-triangle bunny scene instead")
    bench = sub.add_parser("bench-native", help="time ./Raytracer on the generated scenes")
    bench.add_argument("--scenes", default="bunny-5k,mesh-100k,mesh-1m,mesh-2m",
                       help="comma-separated, from: " + ", ".join(BENCH_SCENES))
    bench.add_argument("--repeat", type=int, default=3)
    bench.add_argument("-j", "--threads", type=int, default=None)
    bench.add_argument("--exe", default=str(REPO / "Raytracer"))
    bench.add_argument("--json", default=str(REPO / "out" / "bench-native.json"))
    bench.add_argument("--regenerate", action="store_true")
    args = parser.parse_args(argv)
    if args.command == "generate":
        if args.bunny:
            n = write_bunny_scene(args.output, args.width, args.height, args.lights)
        else:
            n = write_mesh_scene(args.output, args.triangles, args.width, args.height, args.lights)
        print(f"wrote {args.output}: {n} triangles")
        return 0
    names = [s for s in args.scenes.split(",") if s]
    unknown = [s for s in names if s not in BENCH_SCENES]
    if unknown:
        parser.error(f"unknown scene(s): {', '.join(unknown)}")
    if not Path(args.exe).exists():
        parser.error(f"{args.exe} does not exist (run make)")
    bench_native(names, args.repeat, args.threads, args.exe, args.json, args.regenerate)
    return 0


if __name__ == "__main__":
    sys.exit(main())
