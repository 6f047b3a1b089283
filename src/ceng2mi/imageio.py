"""Images in and out: the homework PPM (8-bit, truncated), EXR (float), PNG (preview).

Every writer goes through a temporary file in the target folder that is renamed into place
only once complete, so a failed run never leaves a partial file or clobbers an old one.
"""

import os
import tempfile
from pathlib import Path

import numpy as np


def to_8bit(rgb):
    """RULES.md's output rule: floor(min(max(c, 0), 255)) per channel, as uint8."""
    # In the image's own float dtype (float32 from the renderer), one temporary: clamping only
    # selects values and the cast to uint8 truncates, which is floor for values >= 0, so no
    # float64 copy is needed. fmax returns 0 for NaN (the rule's NaN -> 0); -inf/inf clamp.
    rgb = np.asarray(rgb)
    if rgb.dtype not in (np.float32, np.float64):
        rgb = rgb.astype(np.float64)
    clamped = np.fmax(rgb, 0)
    np.minimum(clamped, 255, out=clamped)
    return clamped.astype(np.uint8)


def atomic_write(path, write_to):
    """Call ``write_to(tmp_path)`` on a temporary file beside ``path``, then rename it onto
    ``path``; on any error the temporary file is removed and ``path`` is left as it was."""
    path = Path(path)
    folder = path.parent
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=folder)
    os.close(fd)
    try:
        write_to(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_ppm(path, rgb8):
    """Write a binary PPM (P6, maxval 255) from an HxWx3 uint8 array."""
    rgb8 = np.ascontiguousarray(rgb8, dtype=np.uint8)
    h, w, _ = rgb8.shape

    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(b"P6\n%d %d\n255\n" % (w, h))
            f.write(rgb8.tobytes())

    atomic_write(path, write)


def _ppm_tokens(data):
    """Yield (token, end offset) of a PPM header, skipping '#' comments."""
    i, n = 0, len(data)
    while i < n:
        c = data[i:i + 1]
        if c.isspace():
            i += 1
        elif c == b"#":
            while i < n and data[i:i + 1] not in (b"\n", b"\r"):
                i += 1
        else:
            j = i
            while j < n and not data[j:j + 1].isspace() and data[j:j + 1] != b"#":
                j += 1
            yield data[i:j], j
            i = j


class PixelRangeError(ValueError):
    """A PPM whose pixel values lie outside 0..maxval: a tracer that wrote its values without
    clamping them. Reported, never clipped: clipping would hide the very mistake."""

    def __init__(self, value, row, column, maxval):
        self.value, self.row, self.column, self.maxval = value, row, column, maxval
        super().__init__(f"pixel value {value} at row {row}, column {column} is outside "
                         f"0..{maxval} (values written without clamping)")


def read_ppm(path):
    """Read a P3 or P6 PPM (any maxval, '#' comments) into an HxWx3 uint8 array (0..255).

    A value outside 0..maxval raises PixelRangeError (P3 can hold any integer; P6 with a
    maxval below 255 or 65535 can hold bytes above it). ``path`` may also be the file's
    bytes (read back safely from a sandboxed run)."""
    data = bytes(path) if isinstance(path, (bytes, bytearray)) else Path(path).read_bytes()
    tokens = _ppm_tokens(data)
    try:
        magic, _ = next(tokens)
        if magic not in (b"P3", b"P6"):
            raise ValueError(f"not a P3/P6 PPM (magic {magic[:8]!r})")
        header = [next(tokens) for _ in range(3)]
        w, h, maxval = (int(tok) for tok, _ in header)
    except StopIteration:
        raise ValueError("truncated PPM header") from None
    if w <= 0 or h <= 0 or not 0 < maxval < 65536:
        raise ValueError(f"bad PPM size {w}x{h} maxval {maxval}")
    count = w * h * 3
    if magic == b"P6":
        # The binary data starts after exactly one whitespace byte following maxval.
        offset = header[-1][1] + 1
        dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
        if len(data) < offset + count * dtype.itemsize:
            raise ValueError("truncated P6 pixel data")
        pixels = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
    else:
        values = [int(tok) for tok, _ in tokens][:count]
        if len(values) < count:
            raise ValueError("truncated P3 pixel data")
        pixels = np.array(values, dtype=np.int64)
    pixels = pixels.reshape(h, w, 3)
    bad = (pixels < 0) | (pixels > maxval)
    if bad.any():
        row, column, channel = (int(k) for k in np.argwhere(bad)[0])
        raise PixelRangeError(int(pixels[row, column, channel]), row, column, maxval)
    if maxval == 255:
        return pixels.astype(np.uint8)
    return np.round(pixels * (255.0 / maxval)).astype(np.uint8)


def write_exr(path, rgb):
    """Write the unclamped float values as a 32-bit float RGB OpenEXR."""
    import OpenEXR

    rgb = np.ascontiguousarray(rgb, dtype=np.float32)

    def write(tmp):
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        with OpenEXR.File(header, {"RGB": rgb}) as f:
            f.write(tmp)

    atomic_write(path, write)


def read_exr(path):
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return np.array(f.channels()["RGB"].pixels, dtype=np.float32)


def write_png(path, rgb8):
    """Write an 8-bit RGB PNG (a preview, the same values as the PPM)."""
    import matplotlib.image

    rgb8 = np.ascontiguousarray(rgb8, dtype=np.uint8)
    atomic_write(path, lambda tmp: matplotlib.image.imsave(tmp, rgb8, format="png"))

