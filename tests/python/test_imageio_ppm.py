"""PPM reading: P3 and P6, comments, maxval scaling, values outside 0..maxval kept and counted,
and a specific reason for a file that is no PPM, truncated or garbled."""

import numpy as np
import pytest

from ceng2mi.imageio import read_ppm, read_ppm_file, write_ppm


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


# Golden by hand: the values above maxval (or below 0) clamp to maxval (0), then scale to 255.
@pytest.mark.parametrize("data, pixels, largest, smallest, over, under", [
    (b"P3\n3 1\n255\n529 255 0  256 10 20  254 1 2\n",  # a tracer without its clamp
     [[[255, 255, 0], [255, 10, 20], [254, 1, 2]]], 529, 0, 2, 0),
    (b"P3\n2 1\n255\n-4 0 0  300 -1 7\n", [[[0, 0, 0], [255, 0, 7]]], 300, -4, 1, 2),
    (b"P6\n1 1\n100\n" + bytes([50, 101, 0]), [[[128, 255, 0]]], 101, 0, 1, 0),  # 50 -> 127.5
])
def test_values_outside_maxval_are_kept_counted_and_clamped(tmp_path, data, pixels, largest,
                                                            smallest, over, under):
    f = read_ppm_file(write(tmp_path, data))
    assert f.pixels.tolist() == pixels and f.pixels.dtype == np.uint8
    assert (f.largest, f.smallest, f.over_maxval, f.below_zero) == (largest, smallest, over, under)
    assert f.out_of_range == over + under and f.format == data[:2].decode()
    assert (read_ppm(write(tmp_path, data)) == f.pixels).all()


def test_the_missing_clamp_is_one_sentence_with_the_largest_value(tmp_path):
    f = read_ppm_file(write(tmp_path, b"P3\n3 1\n255\n529 255 0  256 10 20  254 1 2\n"))
    assert f.clamp_finding.startswith("your P3 file has 2 channel values above the maxval 255 "
                                      "(the largest is 529): the values are written without "
                                      "clamping")
    assert f.to_json() == {"format": "P3", "maxval": 255, "largest": 529, "smallest": 0,
                           "over_maxval": 2, "below_zero": 0, "finding": f.clamp_finding}
    assert f.unclamped.tolist() == [[True, True, False]]  # pixels with a value above 255
    assert f.short_finding == "values written without clamping (2 above maxval 255, the largest 529)"
    ok = read_ppm_file(write(tmp_path, b"P3\n1 1\n255\n0 255 7\n"))
    assert ok.clamp_finding is None and ok.out_of_range == 0 and ok.largest == 255


@pytest.mark.parametrize("data, reason", [
    (b"", "empty file"),
    (b"  # only a comment\n", "no PPM header (only whitespace and comments)"),
    (b"\x89PNG\r\n", "not a P3/P6 PPM (magic b'\\x89PNG')"),
    (b"P3\n2 2\n", "truncated PPM header: no maxval"),
    (b"P3\n2 x\n255\n", "PPM header: height 'x' is not an integer"),
    (b"P3\n0 2\n255\n", "bad PPM size 0x2 maxval 255"),
    (b"P3\n1 1\n255\n1 2\n", "truncated P3 pixel data: 2 of 3 values (1x1x3)"),
    (b"P3\n1 1\n255\n1 two 3\n", "P3 pixel data: value 2 ('two') is not an integer"),
    (b"P3\n1 1\n255\n1 99999999999999999999 3\n", "P3 pixel data: a value does not fit in 64 bits"),
    (b"P6\n2 1\n255\n" + bytes(5), "truncated P6 pixel data: 5 of 6 values (2x1x3)"),
])
def test_a_broken_file_gets_a_specific_reason(tmp_path, data, reason):
    with pytest.raises(ValueError) as e:
        read_ppm_file(write(tmp_path, data))
    assert str(e.value) == reason
