"""image_diff: the numbers compare reports, checked against values worked out by hand."""

import math

import matplotlib.image
import numpy as np
import pytest

from ceng2mi.compare import image_diff


@pytest.fixture
def pair():
    """A 2x2 pair: one pixel identical, one off by 1, one off by 3 (mixed signs), one same."""
    ref = np.zeros((2, 2, 3), np.uint8)
    ref[1, 0] = (10, 10, 10)
    other = ref.copy()
    other[0, 1] = (1, 0, 0)  # off by 1
    other[1, 0] = (10, 7, 11)  # off by 3 (-3 and +1)
    return ref, other


def test_counts_and_errors_by_hand(pair):
    s = image_diff.diff_stats(*pair)
    assert (s.width, s.height, s.pixels) == (2, 2, 4)
    assert (s.identical, s.off_by_1, s.off_by_more, s.max_diff) == (2, 1, 1, 3)
    # 12 channel differences: +1, -3, +1, the rest 0.
    assert s.mae == pytest.approx(5 / 12)
    assert s.mean_signed == pytest.approx(-1 / 12)
    assert s.psnr_db == pytest.approx(10 * math.log10(255 ** 2 / (11 / 12)))
    d = s.to_dict()
    assert (d["identical_pct"], d["off_by_1_pct"], d["off_by_more_pct"]) == (50.0, 25.0, 25.0)


def test_identical_images_have_infinite_psnr_and_null_in_json():
    a = np.full((3, 5, 3), 77, np.uint8)
    s = image_diff.diff_stats(a, a.copy())
    assert (s.identical, s.off_by_1, s.off_by_more, s.max_diff, s.mae) == (15, 0, 0, 0, 0.0)
    assert math.isinf(s.psnr_db) and s.to_dict()["psnr_db"] is None


def test_full_scale_difference():
    s = image_diff.diff_stats(np.zeros((1, 1, 3), np.uint8), np.full((1, 1, 3), 255, np.uint8))
    assert s.max_diff == 255 and s.mae == 255.0 and s.psnr_db == pytest.approx(0.0)


def test_size_mismatch_is_a_value_error():
    with pytest.raises(ValueError, match="image sizes differ: 4 x 2 against 2 x 4"):
        image_diff.diff_stats(np.zeros((2, 4, 3), np.uint8), np.zeros((4, 2, 3), np.uint8))


def test_report_images(tmp_path, pair):
    ref, other = pair
    files = image_diff.write_report_images(tmp_path, "x", ref, other, "title")
    assert files == {"side_by_side": "x-side-by-side.png", "heatmap": "x-heatmap.png",
                     "mask": "x-mask.png"}
    side = (matplotlib.image.imread(tmp_path / files["side_by_side"])[:, :, :3] * 255).round()
    assert side.shape == (2, 2 + image_diff.GAP + 2, 3)
    assert np.array_equal(side[:, :2], ref) and np.array_equal(side[:, -2:], other)
    assert np.all(side[:, 2:2 + image_diff.GAP] == image_diff.GAP_GREY)
    mask = matplotlib.image.imread(tmp_path / files["mask"])[:, :, :3]
    # Only the pixel off by 3 is white.
    assert np.array_equal(mask[:, :, 0] == 1.0, [[False, False], [True, False]])
    heat = (matplotlib.image.imread(tmp_path / files["heatmap"])[:, :, :3] * 255).round()
    assert heat.shape[0] > 100 and heat.shape[1] > heat.shape[0]  # scaled up, with a colour bar
    # The pixel at the top of the scale is drawn in the colour map's top colour.
    top = np.round(np.array(matplotlib.colormaps["inferno"](1.0)[:3]) * 255)
    assert np.any(np.all(np.abs(heat - top) <= 1, axis=2))


def test_side_by_side_of_different_sizes_pads_with_grey():
    left, right = np.zeros((2, 3, 3), np.uint8), np.full((4, 1, 3), 9, np.uint8)
    out = image_diff.side_by_side(left, right)
    assert out.shape == (4, 3 + image_diff.GAP + 1, 3)
    assert np.all(out[2:, :3] == image_diff.GAP_GREY) and np.all(out[:, -1:] == 9)
