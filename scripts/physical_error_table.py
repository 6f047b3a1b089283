#!/usr/bin/env python3
"""How far the physical export renders from the exact image, for every scene in scenes/.

For each scene: the exact image (``ceng2mi`` render, RULES.md's semantics), then the
``--physical`` export rendered by plain Mitsuba (``mi.load_file`` + ``mi.render``, stock plugins
only) at a few settings, both as the homework's 8-bit image (film values are the 0..255 scale,
truncated).
Writes docs/physical-error.csv, docs/physical-error.md and docs/physical-error.png (exact |
physical | 4 x |difference| at the export's defaults, one row per scene), and puts the table
into docs/export.md. About 2 minutes.

    .venv/bin/python scripts/physical_error_table.py [SCENE.txt ...] [--out docs]
"""

import argparse
import csv
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "src"))

from ceng2mi import imageio  # noqa: E402
from ceng2mi.export import export_file  # noqa: E402
from ceng2mi.render import render_file  # noqa: E402

# (light factor, samples per pixel): the export's defaults first (they make the PNG).
SETTINGS = [(1000.0, 64), (1000.0, 16), (1.0, 64)]
OFF = 8  # a pixel is "off" when a channel differs by more than this (0..255)


def render_physical(xml_path):
    """The exported physical scene rendered as a Mitsuba user would: float32 (H, W, 3), 0..255."""
    import drjit as dr
    import mitsuba as mi

    scene = mi.load_file(str(xml_path))
    image = mi.render(scene)
    dr.sync_thread()
    return np.array(image, dtype=np.float32)


def resample_nearest(image, height, width):
    """Nearest-neighbour resampling (only for non-square pixels, where the film size differs)."""
    h, w, _ = image.shape
    rows = np.minimum((np.arange(height) + 0.5) * h / height, h - 1).astype(int)
    cols = np.minimum((np.arange(width) + 0.5) * w / width, w - 1).astype(int)
    return image[rows][:, cols]


def metrics(exact8, physical8):
    diff = np.abs(physical8.astype(np.int32) - exact8.astype(np.int32))
    signed = physical8.astype(np.float64) - exact8.astype(np.float64)
    return {"mae": float(diff.mean()), "off_pct": float((diff.max(axis=2) > OFF).mean() * 100),
            "max": int(diff.max()), "bias": float(signed.mean())}


def update_doc(doc, lines):
    """Put the table between the markers of docs/export.md, if it is there."""
    start, end = "<!-- physical-error table", "<!-- end of table -->"
    if not doc.exists():
        return
    text = doc.read_text()
    if start not in text or end not in text:
        return
    head, rest = text.split(start, 1)
    marker_line, _ = rest.split("\n", 1)
    _, tail = rest.split(end, 1)
    doc.write_text(head + start + marker_line + "\n" + "\n".join(lines) + "\n" + end + tail)


def write_chart(path, strips):
    """One row per scene: exact | physical | 4 x |difference|, titled with the figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(strips), 3, figsize=(9, 2.1 * len(strips)), squeeze=False)
    for row, (title, images) in zip(axes, strips):
        for ax, image, name in zip(row, images, ("exact", "physical", "4 x |difference|")):
            ax.imshow(image, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{title}\n{name}" if name == "physical" else name, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=75)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", type=Path,
                    help="scene files (default: every scenes/*.txt)")
    ap.add_argument("--out", type=Path, default=REPO / "docs", help="folder for CSV/MD/PNG")
    args = ap.parse_args(argv)
    scenes = args.scenes or sorted((REPO / "scenes").glob("*.txt"))
    rows, strips = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for scene_path in scenes:
            exact = render_file(scene_path)
            exact8 = imageio.to_8bit(exact.image)
            h, w, _ = exact8.shape
            for k, spp in SETTINGS:
                xml = Path(tmp) / f"{scene_path.stem}-{k:g}-{spp}" / "scene.xml"
                warnings = []
                export_file(scene_path, xml, physical=True, spp=spp, light_factor=k,
                            warn=warnings.append)
                t0 = time.perf_counter()
                image = render_physical(xml)
                seconds = time.perf_counter() - t0
                physical8 = imageio.to_8bit(image)
                resampled = physical8.shape[:2] != (h, w)
                if resampled:
                    physical8 = resample_nearest(physical8, h, w)
                m = metrics(exact8, physical8)
                rows.append({"scene": scene_path.name, "size": f"{w}x{h}", "light_factor": k,
                             "spp": spp, "mae": round(m["mae"], 3),
                             "pixels_off_pct": round(m["off_pct"], 2), "max_abs": m["max"],
                             "bias": round(m["bias"], 3), "render_s": round(seconds, 2),
                             "resampled": resampled,
                             "warnings": len([x for x in warnings if "warning:" in x])})
                print(f"{scene_path.name}: K={k:g} spp={spp}: MAE {m['mae']:.2f}, "
                      f"{m['off_pct']:.1f}% pixels off by >{OFF}, bias {m['bias']:+.2f}, "
                      f"{seconds:.1f} s", file=sys.stderr)
                if (k, spp) == SETTINGS[0]:
                    diff = np.abs(physical8.astype(np.int32) - exact8.astype(np.int32))
                    strips.append((f"{scene_path.stem}: MAE {m['mae']:.2f}, "
                                   f"{m['off_pct']:.1f} % off by > {OFF}",
                                   [exact8, physical8,
                                    np.clip(diff * 4, 0, 255).astype(np.uint8)]))
    args.out.mkdir(parents=True, exist_ok=True)
    fields = list(rows[0])
    with open(args.out / "physical-error.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| scene | size | light factor K | spp | MAE (0..255) | pixels off by > 8 | max |"
             " bias | render (s) |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['size']}{' (resampled)' if r['resampled'] else ''} "
                     f"| {r['light_factor']:g} | {r['spp']} | {r['mae']:.2f} "
                     f"| {r['pixels_off_pct']:.1f} % | {r['max_abs']} | {r['bias']:+.2f} "
                     f"| {r['render_s']:.1f} |")
    (args.out / "physical-error.md").write_text("\n".join(lines) + "\n")
    update_doc(args.out / "export.md", lines)
    write_chart(args.out / "physical-error.png", strips)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
