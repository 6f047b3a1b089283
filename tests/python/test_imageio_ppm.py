"""PPM reading: P3 and P6, comments, maxval scaling, and values outside 0..maxval reported."""

import numpy as np
import pytest

from ceng2mi.imageio import PixelRangeError, read_ppm, write_ppm


def write(tmp_path, data):
    path = tmp_path / "image.ppm"
    path.write_bytes(data)
    return path


def test_p3_with_comments_reads_its_values(tmp_path):
    path = write(tmp_path, b"P3\n# a comment\n2 1 # width height\n255\n0 1 2  253 254 255\n")
    assert read_ppm(path).tolist() == [[[0, 1, 2], [253, 254, 255]]]


def test_p6_round_trip(tmp_path):
    image = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 13
    write_ppm(tmp_path / "x.ppm", image)
    assert (read_ppm(tmp_path / "x.ppm") == image).all()


def test_other_maxval_is_scaled_to_255(tmp_path):
    # 0, 1, 2 of maxval 2 are 0, 127.5 (rounds to 128), 255
    path = write(tmp_path, b"P3\n3 1\n2\n0 0 0 1 1 1 2 2 2\n")
    assert read_ppm(path)[0, :, 0].tolist() == [0, 128, 255]


@pytest.mark.parametrize("data, value, row, column", [
    (b"P3\n2 2\n255\n0 0 0 1 1 1 2 2 2 3 300 3\n", 300, 1, 1),  # an unclamped 300
    (b"P3\n1 1\n255\n-4 0 0\n", -4, 0, 0),                      # an unclamped negative
    (b"P6\n1 1\n100\n" + bytes([50, 101, 0]), 101, 0, 0),       # a byte above maxval
])
def test_values_outside_maxval_are_reported_not_clipped(tmp_path, data, value, row, column):
    with pytest.raises(PixelRangeError) as e:
        read_ppm(write(tmp_path, data))
    assert (e.value.value, e.value.row, e.value.column) == (value, row, column)
    assert f"pixel value {value} at row {row}, column {column} is outside 0.." in str(e.value)
