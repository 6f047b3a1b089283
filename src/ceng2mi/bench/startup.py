"""The whole ``ceng2mi render`` process against the floor (a benchmark, not a test):
``python -m ceng2mi.bench.startup [SCENE]``.

Issue 17 measures ceng2mi's whole process above a bare ``import mitsuba; set_variant``. To
tell our cost from what any Mitsuba render of the scene pays, the same run also times numpy's
import on top of the floor and stock Mitsuba rendering the physical export of the scene: with
its exported integrator, and with ``depth`` (one ray a pixel, no shading: the least a render
can do). Every command is a fresh process with a warm kernel cache; they run in rounds, each
round in another order, and each is read as its median excess over the floor's run in the
same round. Figures go to ``startup.json`` and ``startup.png`` in ``--out``.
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
from .charts import _figure, _save

FLOOR = "import mitsuba; mitsuba.set_variant('llvm_ad_rgb')"
TARGET_S = 0.1  # issue 17: ceng2mi render within 0.1 s of the floor
# stock Mitsuba on an XML file: argv[1] the XML, argv[2] "depth" or "own" (its integrator)
STOCK = ("import sys, mitsuba as mi; mi.set_variant('llvm_ad_rgb'); "
         "s = mi.load_file(sys.argv[1], parallel=False); "
         "i = mi.load_dict({'type': 'depth'}) if sys.argv[2] == 'depth' else s.integrator(); "
         "mi.Bitmap(mi.render(s, integrator=i)).write(sys.argv[3])")


def commands(scene, work):
    """name -> argv of each process timed, the physical export written into ``work``."""
    py = sys.executable
    xml = Path(work) / "physical" / "scene.xml"
    subprocess.run([py, "-m", "ceng2mi", "export", str(scene), "-o", str(xml), "--physical",
                    "--spp", "1"], check=True, capture_output=True)
    exr = str(Path(work) / "stock.exr")
    return {"floor": [py, "-c", FLOOR],
            "floor + numpy": [py, "-c", "import numpy; " + FLOOR],
            "stock depth": [py, "-c", STOCK, str(xml), "depth", exr],
            "stock physical, 1 spp": [py, "-c", STOCK, str(xml), "own", exr],
            "ceng2mi render": [py, "-m", "ceng2mi", "render", str(scene), "-q",
                               "-o", str(Path(work) / "o.ppm")]}


def _wall(argv):
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    return time.perf_counter() - t0


def measure(cmds, rounds):
    """name -> wall seconds of each round; the first three runs of each warm the caches
    (stock Mitsuba's first two processes on a scene compile different kernels)."""
    for argv in cmds.values():
        for _ in range(3):
            _wall(argv)
    names, walls = list(cmds), {n: [] for n in cmds}
    for k in range(rounds):
        order = names[k % len(names):] + names[:k % len(names)]
        for name in (order if k % 2 else order[::-1]):
            walls[name].append(_wall(cmds[name]))
        print(f"  round {k + 1}/{rounds}", file=sys.stderr)
    return walls


def summary(walls):
    """name -> median wall and median excess over the floor of the same round, in seconds."""
    floor = walls["floor"]
    return {n: {"median_s": statistics.median(w),
                "above_floor_s": statistics.median(a - f for a, f in zip(w, floor)),
                "all_s": w} for n, w in walls.items()}


def chart(path, rows, scene):
    fig = _figure(8.0, 4.0)
    ax = fig.add_subplot()
    names = [n for n in rows if n != "floor"]
    above = [1e3 * rows[n]["above_floor_s"] for n in names]
    ax.barh(names[::-1], above[::-1], color=["#d62728" if n.startswith("ceng2mi") else
                                             "#7f7f7f" for n in names[::-1]])
    for y, v in enumerate(above[::-1]):
        ax.text(v, y, f" {v:.0f} ms", va="center")
    ax.axvline(1e3 * TARGET_S, color="#1f77b4", linestyle="--", linewidth=1)
    ax.text(1e3 * TARGET_S, len(names) - 0.5, " issue 17's target", color="#1f77b4", va="top")
    ax.set_xlabel(f"whole process above the floor ({1e3 * rows['floor']['median_s']:.0f} ms), "
                  "ms: medians of per-round differences")
    ax.set_title(f"{Path(scene).name}: one fresh process each, warm kernel cache")
    ax.set_xlim(0, 1.25 * max(above + [1.0]))
    _save(fig, path)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m ceng2mi.bench.startup", description=__doc__)
    p.add_argument("scene", nargs="?", default=None,
                   help="scene file (default: the course bunny, scene.procedural)")
    p.add_argument("--rounds", type=int, default=9)
    p.add_argument("--out", type=Path, default=REPO / "out" / "startup")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        scene = args.scene
        if scene is None:
            from ..scene.procedural import write_bunny_scene

            scene = Path(work) / "bunny.txt"
            write_bunny_scene(scene)
        rows = summary(measure(commands(Path(scene).resolve(), work), args.rounds))
    for name, row in rows.items():
        print(f"  {name:24s} {row['median_s']:.3f} s, above the floor "
              f"{1e3 * row['above_floor_s']:+.0f} ms")
    label = args.scene or "the course bunny (scene.procedural.write_bunny_scene, 512x512)"
    result = {"scene": label, "rounds": args.rounds, "cpus": os.cpu_count(),
              "load_average": os.getloadavg(), "commands": rows}
    (args.out / "startup.json").write_text(json.dumps(result, indent=2))
    chart(args.out / "startup.png", rows, scene)
    print(f"figures: {args.out / 'startup.json'}, {args.out / 'startup.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
