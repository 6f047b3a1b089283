"""``ceng2mi bench --unseen N``: both engines on N random scenes (random_scenes), geometry no
one on the project chose: how many agree, and what those that do not have in common.

Per seed: the scene, the native tracer's image (the reference) and ceng2mi's (rendered in this
process, so each kernel compiles once), and the pixels more than 1 level apart. Writes
``unseen.csv`` (a row per seed: what went into the scene and the result), ``unseen.md`` (per
feature, how many scenes disagree), ``unseen.png`` (the same as a chart) and, for every seed
that disagrees, ``unseen/seed-N.txt`` with compare's report images beside it.
"""

import time
import traceback
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..compare.image_diff import diff_stats, write_report_images
from ..imageio import atomic_write, to_8bit
from ..scene.errors import UserError
from .methods import MethodFailed, Native
from .random_scenes import generate
from .tables import progress, write_csv

FIELDS = ["seed", "status", "off_by_more", "max_diff", "native_s", "ceng2mi_s", "scene",
          "aligned", "eps", "depth", "res", "scale", "asym", "up_tilt", "materials", "mirrors",
          "lights", "light_kinds", "spheres", "triangles", "meshes", "faces", "kinds", "error"]
# What the table and the chart split the scenes by; "kinds" and "light_kinds" hold several
# values joined by "+", and a scene counts under each.
FEATURES = ("scene", "eps", "depth", "mirrors", "kinds", "light_kinds")


def run_unseen(args):
    native = Native(args.raytracer, args.threads)
    if native.missing():
        raise UserError(f"bench: the reference is the native tracer: {native.missing()}")
    if args.unseen < 1:
        raise UserError("--unseen must be at least 1")
    folder = args.output / "unseen"
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, seed in enumerate(range(args.first_seed, args.first_seed + args.unseen), 1):
        row = render_seed(native, seed, folder)
        rows.append(row)
        progress(f"unseen {k}/{args.unseen}: seed {seed} {row['status']}"
                 + (f", {row['off_by_more']} pixels off" if row["status"] == "differs" else ""))
    write_csv(args.output / "unseen.csv", rows, FIELDS)
    table = by_feature(rows)
    text = markdown(rows, table)
    atomic_write(args.output / "unseen.md", lambda tmp: Path(tmp).write_text(text))
    chart(args.output / "unseen.png", table, len(rows))
    agree = sum(r["status"] == "agrees" for r in rows)
    progress(f"unseen: {agree} of {len(rows)} scenes agree -> {args.output / 'unseen.md'}")
    return rows


def render_seed(native, seed, folder):
    """One seed's row: its features, both engines' times, the pixels off; the scene and the
    report images kept in ``folder`` where the engines disagree or ceng2mi failed."""
    from ..render.engine import render_file

    text, features = generate(seed)
    scene = folder / f"seed-{seed}.txt"
    scene.write_text(text)
    row = dict(features, status="agrees", scene=scene_class(features))
    try:
        reference = native.run(scene, folder)
    except MethodFailed as e:  # (the reference's own failure: nothing to compare)
        scene.unlink()
        return dict(row, status="native failed", error=str(e).splitlines()[0])
    finally:
        (folder / "native.ppm").unlink(missing_ok=True)
    row["native_s"] = reference.wall_s
    t0 = time.perf_counter()
    try:
        ours = to_8bit(render_file(scene).image)
    except Exception as e:  # noqa: BLE001 (a crash is a finding, and the sweep goes on)
        last = traceback.extract_tb(e.__traceback__)[-1]
        return dict(row, status="failed", error=f"{type(e).__name__}: {e} ({last.name}, "
                                                 f"line {last.lineno})")
    row["ceng2mi_s"] = time.perf_counter() - t0
    stats = diff_stats(reference.image, ours)
    row.update(off_by_more=stats.off_by_more, max_diff=stats.max_diff)
    if stats.off_by_more:
        row["status"] = "differs"
        write_report_images(folder, f"seed-{seed}", reference.image, ours,
                            f"seed {seed}: {stats.off_by_more} pixels off by more than 1",
                            ref_label="native", other_label="ceng2mi")
    else:
        scene.unlink()
    return row


def scene_class(features):
    """What kind of scene a seed gave: one with a light on a surface (its shadow rays run along
    that surface), an aligned one (edges through pixel-centre rays), or a general one."""
    if "at_surface" in features["light_kinds"]:
        return "light on a surface"
    return "aligned" if features["aligned"] else "general"


def by_feature(rows):
    """{feature: {value: (scenes, scenes that disagree or failed)}}."""
    table = {f: defaultdict(lambda: [0, 0]) for f in FEATURES}
    for r in rows:
        if r["status"] == "native failed":
            continue
        for f in FEATURES:
            for value in set(str(r[f]).split("+")) if f.endswith("kinds") else {str(r[f])}:
                table[f][value][0] += 1
                table[f][value][1] += r["status"] != "agrees"
    return {f: dict(sorted(values.items())) for f, values in table.items()}


def markdown(rows, table):
    compared = [r for r in rows if r["status"] != "native failed"]
    agree = sum(r["status"] == "agrees" for r in compared)
    lines = [f"# Both engines on {len(rows)} random scenes (seeds {rows[0]['seed']}.."
             f"{rows[-1]['seed']})", "",
             f"{agree} of {len(compared)} scenes agree (no pixel more than 1 level off); "
             f"{sum(r['status'] == 'failed' for r in compared)} failed to render.", ""]
    for f, values in table.items():
        lines += [f"## {f}", "", "| value | scenes | disagree |", "| --- | --- | --- |"]
        lines += [f"| {v} | {n} | {bad} ({100 * bad / n:.0f} %) |"
                  for v, (n, bad) in values.items()]
        lines.append("")
    off = sorted((r for r in compared if r["status"] != "agrees"),
                 key=lambda r: -(r.get("off_by_more") or 0))
    if off:
        lines += ["## The scenes that disagree", "",
                  "| seed | pixels off | largest difference | scene | features |",
                  "| --- | --- | --- | --- | --- |"]
        lines += [f"| {r['seed']} | {r.get('off_by_more', r['status'])} | "
                  f"{r.get('max_diff', '')} | {r['scene']} | eps {r['eps']}, depth "
                  f"{r['depth']}, {r['kinds']}, lights {r['light_kinds']} |" for r in off]
        lines.append("")
    return "\n".join(lines)


def chart(path, table, count):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels, shares = [], []
    for f, values in table.items():
        for v, (n, bad) in values.items():
            labels.append(f"{f} = {v} ({n})")
            shares.append(100.0 * bad / n)
    fig, ax = plt.subplots(figsize=(8.0, 0.22 * len(labels) + 1.2))
    y = np.arange(len(labels))
    ax.barh(y, shares, color="#c0504d")
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("scenes where the engines disagree (%)")
    ax.set_title(f"ceng2mi against the native tracer, {count} random scenes", fontsize=9)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
