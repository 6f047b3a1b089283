"""How far apart two 8-bit images are: pixel counts, PSNR, MAE, and the report images.

A pixel's difference is the largest of its three channel differences, in the 0..255 steps of
the PPM: "off by 1" means some channel differs by exactly one step and none by more. That is the
scale on which float32 against double precision shows up (a value landing on the other side of
an integer before truncation), while a broken rule shows up as pixels off by more than 1.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..imageio import atomic_write, write_png


@dataclass
class DiffStats:
    """The numbers compare prints and writes to JSON (``other`` measured against ``ref``)."""

    width: int
    height: int
    pixels: int
    identical: int
    off_by_1: int
    off_by_more: int  # off by more than 1
    max_diff: int  # largest channel difference anywhere (0..255)
    psnr_db: float  # inf for identical images
    mae: float  # mean absolute channel difference (0..255 scale)
    mean_signed: float  # mean of other - ref over all channels: > 0 means other is brighter

    def pct(self, count):
        return 100.0 * count / self.pixels

    def to_dict(self):
        d = asdict(self)
        # JSON has no infinity: identical images get psnr_db null.
        d["psnr_db"] = None if math.isinf(self.psnr_db) else self.psnr_db
        for name in ("identical", "off_by_1", "off_by_more"):
            d[name + "_pct"] = self.pct(getattr(self, name))
        return d


def pixel_diff(ref, other):
    """HxW array: per pixel, the largest absolute channel difference (0..255)."""
    check_same_size(ref, other)
    d = np.abs(np.asarray(ref, dtype=np.int16) - np.asarray(other, dtype=np.int16))
    return d.max(axis=2).astype(np.uint8)


def check_same_size(ref, other):
    if ref.shape != other.shape:
        raise ValueError(f"image sizes differ: {size_text(ref)} against {size_text(other)}")


def size_text(image):
    return f"{image.shape[1]} x {image.shape[0]}"


def diff_stats(ref, other):
    """Compare two HxWx3 uint8 images of the same size."""
    check_same_size(ref, other)
    ref64 = np.asarray(ref, dtype=np.float64)
    signed = np.asarray(other, dtype=np.float64) - ref64
    per_pixel = pixel_diff(ref, other)
    mse = float(np.mean(signed * signed))
    h, w = per_pixel.shape
    return DiffStats(
        width=w,
        height=h,
        pixels=w * h,
        identical=int(np.count_nonzero(per_pixel == 0)),
        off_by_1=int(np.count_nonzero(per_pixel == 1)),
        off_by_more=int(np.count_nonzero(per_pixel > 1)),
        max_diff=int(per_pixel.max()),
        psnr_db=math.inf if mse == 0 else 10.0 * math.log10(255.0 ** 2 / mse),
        mae=float(np.mean(np.abs(signed))),
        mean_signed=float(np.mean(signed)),
    )


# ---- report images ----------------------------------------------------------------------

GAP = 4  # grey pixels between the two images of the side-by-side picture
GAP_GREY = 128


def side_by_side(left, right):
    """The two images next to each other at their own pixel size (no resampling, so single
    pixels can be inspected); the shorter one is padded with grey when the sizes differ."""
    h = max(left.shape[0], right.shape[0])
    out = np.full((h, left.shape[1] + GAP + right.shape[1], 3), GAP_GREY, dtype=np.uint8)
    out[: left.shape[0], : left.shape[1]] = left
    out[: right.shape[0], left.shape[1] + GAP:] = right
    return out


def mask_off_by_more(ref, other):
    """White where a pixel is off by more than 1, black elsewhere (HxWx3 uint8)."""
    off = pixel_diff(ref, other) > 1
    return np.repeat((off * 255).astype(np.uint8)[:, :, None], 3, axis=2)


def write_heatmap(path, ref, other, title):
    """PNG of the per-pixel difference with a colour bar; 0 is black, so every pixel that
    differs at all stands out."""
    from matplotlib.figure import Figure  # object API: no pyplot state, no GUI backend

    diff = pixel_diff(ref, other)
    h, w = diff.shape
    # About one screen pixel per image pixel for usual sizes; small images are scaled up.
    scale = max(1.0, 300.0 / max(w, h))
    dpi = 100
    fig = Figure(figsize=(w * scale / dpi + 1.5, h * scale / dpi + 0.6), dpi=dpi)
    ax = fig.subplots()
    image = ax.imshow(diff, cmap="inferno", vmin=0, vmax=max(1, int(diff.max())),
                      interpolation="nearest")
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    bar = fig.colorbar(image, ax=ax, fraction=0.05, pad=0.02)
    bar.set_label("largest channel difference (0..255)", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi,
                                                  bbox_inches="tight"))


def write_report_images(folder, stem, ref, other, title):
    """Write STEM-side-by-side.png (ref left, other right), and when the sizes match
    STEM-heatmap.png and STEM-mask.png. Returns {kind: file name} of what was written."""
    written = {"side_by_side": f"{stem}-side-by-side.png"}
    write_png(folder / written["side_by_side"], side_by_side(ref, other))
    if ref.shape == other.shape:
        written["heatmap"] = f"{stem}-heatmap.png"
        write_heatmap(folder / written["heatmap"], ref, other, title)
        written["mask"] = f"{stem}-mask.png"
        write_png(folder / written["mask"], mask_off_by_more(ref, other))
    return written
