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


LABEL_HEIGHT = 16  # pixels of the text band above each labelled image
LABEL_BAND = 235  # its grey


def label_band(text, width, height=LABEL_HEIGHT):
    """(height, width, 3) uint8: ``text`` in black on light grey, left-aligned (drawn by
    matplotlib's Agg renderer; cut at the right edge where it does not fit)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi,
                 facecolor=(LABEL_BAND / 255,) * 3)
    fig.text(2 / width, 0.5, text, fontsize=height * 0.5, va="center", ha="left",
             family="DejaVu Sans")
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    band = np.asarray(canvas.buffer_rgba())[:, :, :3]
    return np.ascontiguousarray(band[:height, :width])


def as_rgb(image):
    """A mask (HxW bool: white where True) or an HxWx3 uint8 image, as HxWx3 uint8."""
    image = np.asarray(image)
    if image.ndim == 2:
        return np.repeat((image.astype(bool) * 255).astype(np.uint8)[:, :, None], 3, axis=2)
    return image


def labelled_row(panels, scale=1):
    """The images of ``[(label, image)]`` side by side (GAP grey pixels apart, each scaled
    up ``scale`` times without resampling), each under a band naming it. The image pixels
    start at row LABEL_HEIGHT."""
    blocks = []
    for label, image in panels:
        image = as_rgb(image)
        if scale > 1:
            image = image.repeat(scale, axis=0).repeat(scale, axis=1)
        blocks.append(np.vstack([label_band(label, image.shape[1]), image]))
    out = blocks[0]
    for block in blocks[1:]:
        out = side_by_side(out, block)
    return out


def write_panels(path, panels, title=None, min_width=240):
    """PNG of ``[(label, image)]`` in a row, each labelled, small images scaled up to about
    ``min_width`` pixels (whole multiples: single pixels stay visible), ``title`` above."""
    width = max(as_rgb(image).shape[1] for _, image in panels)
    scale = max(1, -(-min_width // width))
    row = labelled_row(panels, scale)
    if title:
        row = np.vstack([label_band(title, row.shape[1]), row])
    write_png(path, row)


def mask_off_by_more(ref, other):
    """White where a pixel is off by more than 1, black elsewhere (HxWx3 uint8)."""
    off = pixel_diff(ref, other) > 1
    return np.repeat((off * 255).astype(np.uint8)[:, :, None], 3, axis=2)


def write_unclamped(path, ppm, label):
    """PNG of the missing clamp: the image as read (clamped) beside a mask of the pixels with
    a value outside 0..maxval (``ppm``: imageio.PpmFile), titled with the largest value."""
    mask = np.repeat((ppm.unclamped * 255).astype(np.uint8)[:, :, None], 3, axis=2)
    write_panels(path, [(f"{label} (clamped)", ppm.pixels),
                        (f"white: values outside 0..{ppm.maxval}", mask)],
                 title=ppm.short_finding)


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


def write_report_images(folder, stem, ref, other, title, ref_label="ceng2mi",
                        other_label="native"):
    """Write STEM-side-by-side.png (ref left, other right), and when the sizes match
    STEM-heatmap.png and STEM-mask.png, each image under a band naming it (the pixels start
    at row LABEL_HEIGHT). Returns {kind: file name} of what was written."""
    written = {"side_by_side": f"{stem}-side-by-side.png"}
    write_png(folder / written["side_by_side"],
              labelled_row([(f"{ref_label} (expected)", ref), (f"{other_label}", other)]))
    if ref.shape == other.shape:
        written["heatmap"] = f"{stem}-heatmap.png"
        write_heatmap(folder / written["heatmap"], ref, other, title)
        written["mask"] = f"{stem}-mask.png"
        write_png(folder / written["mask"],
                  labelled_row([(f"white: {other_label} off by > 1", mask_off_by_more(ref, other))]))
    return written
