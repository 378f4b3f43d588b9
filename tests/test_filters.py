"""outcrop.perception.filters: synthetic depth images with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.perception.filters import DepthFilterConfig, filter_depth

ONLY_EDGES = DepthFilterConfig(remove_speckles=False, median=False)
ONLY_SPECKLES = DepthFilterConfig(remove_edge_flyers=False, median=False)
ONLY_MEDIAN = DepthFilterConfig(remove_edge_flyers=False, remove_speckles=False)


def two_planes(flyer_depth_m: float = 2.0) -> np.ndarray:
    """128 × 128: foreground at 1 m (columns < 64), flyers in column 64, background at 3 m."""
    d = np.full((128, 128), 3.0, np.float32)
    d[:, :64] = 1.0
    d[:, 64] = flyer_depth_m
    return d


def tilted_plane(h: int = 128, w: int = 128) -> np.ndarray:
    """Depth of a plane seen at an angle: z = 1 / (a u + b v + c), 1.5 … 2.6 m."""
    v, u = np.mgrid[0:h, 0:w]
    return (1.0 / (0.4 + 0.0019 * u + 0.0008 * v)).astype(np.float32)


def test_flying_pixel_between_two_planes_is_removed() -> None:
    out = filter_depth(two_planes(), DepthFilterConfig())
    assert np.all(out[:, 64] == 0), "the flyers"
    np.testing.assert_array_equal(out[:, :64], 1.0)  # the foreground is untouched
    assert np.all(out[:, 65] == 0), "the background rim next to a flyer goes too"
    np.testing.assert_array_equal(out[:, 66:], 3.0)


def test_edge_stage_keeps_the_nearer_side_of_every_jump() -> None:
    # Without flyers: the foreground edge stays, the background loses a one-pixel rim.
    d = two_planes(flyer_depth_m=3.0)
    out = filter_depth(d, ONLY_EDGES)
    np.testing.assert_array_equal(out[:, :64], 1.0)
    assert np.all(out[:, 64] == 0)
    np.testing.assert_array_equal(out[:, 65:], 3.0)


def test_one_pixel_pole_in_front_of_a_wall_survives_every_stage() -> None:
    d = np.full((128, 128), 4.0, np.float32)
    d[:, 40] = 1.2  # a wire or branch, one pixel wide
    out = filter_depth(d, DepthFilterConfig())
    np.testing.assert_array_equal(out[:, 40], np.float32(1.2))


def test_a_jump_below_the_threshold_is_not_an_edge() -> None:
    d = np.full((128, 128), 2.0, np.float32)
    d[:, 64:] = 2.07  # 3.5 % of 2 m < 4 %
    np.testing.assert_array_equal(filter_depth(d, ONLY_EDGES), d)
    d[:, 64:] = 2.09  # 4.5 %
    assert np.all(filter_depth(d, ONLY_EDGES)[:, 64] == 0)


def test_isolated_speckles_are_removed_large_blobs_kept() -> None:
    d = np.full((128, 128), 2.0, np.float32)
    d[10:13, 10:13] = 0.8  # 9-pixel speckle
    d[50, 90] = 1.3  # single-pixel speckle
    d[70:90, 20:40] = 1.0  # 400-pixel object: larger than speckle_max_px = 100
    out = filter_depth(d, ONLY_SPECKLES)
    assert np.all(out[10:13, 10:13] == 0)
    assert out[50, 90] == 0
    np.testing.assert_array_equal(out[70:90, 20:40], 1.0)
    keep = np.ones(d.shape, bool)
    keep[10:13, 10:13] = keep[50, 90] = False
    np.testing.assert_array_equal(out[keep], d[keep])


def test_speckles_in_a_scene_deeper_than_int16_millimetres() -> None:
    d = np.full((128, 128), 45.0, np.float32)  # 45 m does not fit in int16 mm
    d[60, 60] = 20.0
    out = filter_depth(d, ONLY_SPECKLES)
    assert out[60, 60] == 0
    assert np.count_nonzero(out) == d.size - 1


def test_smooth_tilted_plane_is_unchanged() -> None:
    d = tilted_plane()
    out = filter_depth(d, DepthFilterConfig())
    np.testing.assert_array_equal(out[1:-1, 1:-1], d[1:-1, 1:-1])  # exactly, inside
    step = max(np.abs(np.diff(d, axis=0)).max(), np.abs(np.diff(d, axis=1)).max())
    assert np.abs(out - d).max() <= step  # one-sided windows at the border
    assert np.all(out > 0)


def test_holes_stay_holes_and_nothing_is_invented() -> None:
    rng = np.random.default_rng(0)
    d = tilted_plane() + rng.normal(0.0, 0.005, (128, 128)).astype(np.float32)
    d[rng.random(d.shape) < 0.15] = 0.0
    d[30:50, 30:50] = 0.0
    out = filter_depth(d, DepthFilterConfig())
    assert np.all(out[d == 0] == 0)
    assert np.all(np.isin(out[out > 0], d[d > 0])), "every output is an input reading"


def test_median_uses_readings_only() -> None:
    # Compare with a direct loop: lower median of the readings in each 3×3 window.
    rng = np.random.default_rng(1)
    d = rng.uniform(1.0, 3.0, (100, 101)).astype(np.float32)
    d[rng.random(d.shape) < 0.3] = 0.0
    out = filter_depth(d, ONLY_MEDIAN)
    expected = np.zeros_like(d)
    for y, x in zip(*np.nonzero(d), strict=True):
        win = d[max(y - 1, 0) : y + 2, max(x - 1, 0) : x + 2]
        vals = np.sort(win[win > 0])
        expected[y, x] = vals[(vals.size - 1) // 2]
    np.testing.assert_array_equal(out, expected)


def test_median_reduces_noise_on_a_plane() -> None:
    rng = np.random.default_rng(2)
    clean = tilted_plane()
    noisy = clean + rng.normal(0.0, 0.01, clean.shape).astype(np.float32)
    for k in (3, 5):
        out = filter_depth(noisy, DepthFilterConfig(median_kernel_px=k, remove_edge_flyers=False))
        inner = (slice(k, -k), slice(k, -k))
        assert np.std(out[inner] - clean[inner]) < 0.7 * np.std(noisy[inner] - clean[inner])


def test_range_clipping() -> None:
    d = np.array([[0.05, 0.3, 5.0, 12.0]], np.float32)
    out = filter_depth(d, DepthFilterConfig(min_range_m=0.2, max_range_m=10.0))
    np.testing.assert_array_equal(out, np.array([[0.0, 0.3, 5.0, 0.0]], np.float32))


def test_nan_and_inf_become_no_reading_input_untouched() -> None:
    d = np.array([[np.nan, 1.0], [np.inf, 2.0]], np.float64)
    copy = d.copy()
    out = filter_depth(d, DepthFilterConfig())
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, [[0.0, 1.0], [0.0, 2.0]])
    np.testing.assert_array_equal(d, copy)


def test_tiny_images_get_only_range_clipping() -> None:
    # TeraRanger Evo 64px: an 8×8 image where one pixel is an obstacle.
    d = np.full((8, 8), 4.0, np.float32)
    d[3, 4] = 1.0
    d[0, 0] = 0.0
    np.testing.assert_array_equal(filter_depth(d, DepthFilterConfig()), d)
    out = filter_depth(d, DepthFilterConfig(max_range_m=3.0))
    assert out[3, 4] == 1.0 and np.count_nonzero(out) == 1
    np.testing.assert_array_equal(filter_depth(np.ones((1, 1)), DepthFilterConfig()), [[1.0]])
    # Lowering min_image_px deliberately turns the spatial stages on.
    assert filter_depth(d, DepthFilterConfig(min_image_px=1, speckle_max_px=1))[3, 4] == 0


def test_bad_images_are_rejected() -> None:
    with pytest.raises(ValueError, match="must not be negative, got 1 negative"):
        filter_depth(np.array([[1.0, -0.5]]), DepthFilterConfig())
    with pytest.raises(ValueError, match=r"2-D image \(H, W\), got shape \(4,\)"):
        filter_depth(np.ones(4), DepthFilterConfig())
    with pytest.raises(ValueError, match="floating-point metres, got dtype uint16"):
        filter_depth(np.ones((4, 4), np.uint16), DepthFilterConfig())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"min_range_m": -1.0}, r"min_range_m must be finite and >= 0, got -1.0"),
        ({"min_range_m": 2.0, "max_range_m": 1.0}, r"max_range_m must be > min_range_m"),
        ({"max_range_m": math.nan}, r"max_range_m must be > min_range_m"),
        ({"edge_jump_rel": 0.0}, r"edge_jump_rel must be finite and > 0, got 0.0"),
        ({"speckle_max_px": 0}, r"speckle_max_px must be >= 1, got 0"),
        ({"speckle_max_px": 2.5}, r"speckle_max_px must be an integer, got 2.5"),
        ({"speckle_max_diff_m": -0.1}, r"speckle_max_diff_m must be finite and > 0"),
        ({"median_kernel_px": 4}, r"median_kernel_px must be 3 or 5, got 4"),
        ({"min_image_px": 0}, r"min_image_px must be >= 1, got 0"),
        ({"median": 1}, r"median must be True or False, got 1"),
        ({"remove_speckles": "no"}, r"remove_speckles must be True or False, got 'no'"),
    ],
)
def test_config_validation(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DepthFilterConfig(**kwargs)
