"""The sigmoid box field: closed-form gradient, analytic cases, detection radius."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.planning.field import (
    FieldConfig,
    SigmoidField,
    is_segment_clear,
    offset_for_threshold,
    threshold_for_offset,
)

CFG = FieldConfig()


def sigmoid(t):
    return 1.0 / (1.0 + np.exp(-t))


def random_field(rng, n=40, dilation=0.3):
    lo = rng.uniform(-5, 5, (n, 3))
    hi = lo + rng.uniform(0.0, 2.0, (n, 3))
    return SigmoidField(lo, hi, dilation, CFG)


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    field = random_field(rng)
    pts = rng.uniform(-6, 8, (200, 3))
    _, grad = field.value_and_gradient(pts)
    h = 1e-6
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = h
        numeric = (field.value(pts + e) - field.value(pts - e)) / (2 * h)
        np.testing.assert_allclose(grad[:, axis], numeric, rtol=1e-5, atol=1e-7)


def test_wall_at_x3_repels_toward_minus_x():
    # a wall whose face is at x = 3 m: in front of it the descent direction -grad U is -x
    field = SigmoidField([[3.0, -50, -50]], [[4.0, 50, 50]], 0.0, CFG)
    pts = np.array([[2.2, 0, 0], [2.5, 3, 1], [2.3, -7, 4], [2.9, 0, 0]])  # within the radius
    grad = field.gradient(pts)
    descent = -grad / np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(descent, np.tile([-1.0, 0, 0], (4, 1)), atol=1e-9)
    # and the field grows toward the wall
    assert np.all(np.diff(field.value(np.c_[np.linspace(2.1, 3, 5), np.zeros((5, 2))])) > 0)


def test_point_obstacle_is_the_box_with_lo_equal_hi():
    o = np.array([1.0, 2.0, 3.0])
    field = SigmoidField([o], [o], 0.0, CFG)
    pts = o + np.random.default_rng(1).uniform(-0.55, 0.55, (50, 3))  # within the radius
    g, b = CFG.gamma_per_m, CFG.beta
    thesis = b * np.prod(sigmoid(g * (pts - o)) * sigmoid(-g * (pts - o)), axis=1)  # eq. (12)
    np.testing.assert_allclose(field.value(pts), thesis, rtol=1e-9, atol=1e-9)


def test_box_field_is_symmetric_about_its_centre():
    lo, hi = np.array([-1.0, -2.0, 0.0]), np.array([3.0, 1.0, 2.0])
    c = (lo + hi) / 2
    field = SigmoidField([lo], [hi], 0.2, CFG)
    v = np.random.default_rng(2).uniform(-4, 4, (100, 3))
    u1, g1 = field.value_and_gradient(c + v)
    u2, g2 = field.value_and_gradient(c - v)
    np.testing.assert_allclose(u1, u2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(g1, -g2, rtol=1e-10, atol=1e-15)


def test_threshold_and_offset_convert_both_ways():
    for d in (0.05, 0.15, 0.4):
        u = threshold_for_offset(d, 8.0, 1.0)
        assert offset_for_threshold(u, 8.0, 1.0) == pytest.approx(d)
    with pytest.raises(ValueError, match="u_safe must lie"):
        offset_for_threshold(0.7, 8.0, 1.0)


def test_safe_zone_boundary_lies_at_the_offset_outside_the_dilated_face():
    dil = 0.7
    field = SigmoidField([[3.0, -50, -50]], [[4.0, 50, 50]], dil, CFG)
    x = np.linspace(0.5, 3.0 - dil, 20001)
    u = field.value(np.c_[x, np.zeros((len(x), 2))])
    boundary = x[np.argmax(u >= CFG.u_safe)]
    assert boundary == pytest.approx(3.0 - dil - CFG.offset_m, abs=1e-3)


def test_boxes_beyond_the_detection_radius_do_not_count():
    near = SigmoidField([[0.0, 0, 0]], [[1.0, 1, 1]], 0.0, CFG)
    rng = np.random.default_rng(3)
    far_lo = rng.uniform(20, 200, (2000, 3))
    both = SigmoidField(
        np.vstack([[0.0, 0, 0], far_lo]), np.vstack([[1.0, 1, 1], far_lo + 1]), 0.0, CFG
    )
    pts = rng.uniform(-2, 3, (100, 3))
    np.testing.assert_array_equal(near.value(pts), both.value(pts))
    # the query looks at one grid cell, which lists only the nearby box
    ix = both.index
    cell = tuple(np.floor((np.array([0.5, 0.5, 0.5]) - ix.origin) / ix.cell_m).astype(int))
    c = (cell[0] * ix.dims[1] + cell[1]) * ix.dims[2] + cell[2]
    assert list(ix.cell_items[ix.cell_start[c] : ix.cell_start[c + 1]]) == [0]


def test_box_distance_and_segment_clearance():
    field = SigmoidField([[3.0, -1, -1]], [[4.0, 1, 1]], 0.5, FieldConfig(detection_radius_m=3.0))
    d = field.box_distance([[0.0, 0, 0], [3.5, 0, 0], [3.5, 4, 0], [5.0, 3, 1], [9.0, 9, 9]])
    # capped at dilation + detection radius beyond which boxes are not seen
    np.testing.assert_allclose(d, [3.0, 0.0, 3.0, math.sqrt(1 + 4), 3.5], atol=1e-12)
    assert is_segment_clear(field, [0, 0, 0], [2, 0, 0], 0.9)
    assert not is_segment_clear(field, [0, 0, 0], [2.2, 0, 0], 0.9)
    assert not is_segment_clear(field, [0, -3, 0], [7, 3, 0], 0.5)  # passes through the box
    assert is_segment_clear(field, [0, -3, 0], [7, -3, 0], 1.9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gamma_per_m": 0.0}, "gamma_per_m"),
        ({"beta": float("nan")}, "beta"),
        ({"detection_radius_m": 0.2}, "detection_radius_m"),
        ({"offset_m": -1.0}, "offset_m"),
    ],
)
def test_field_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FieldConfig(**kwargs)


def test_field_rejects_bad_boxes_and_points():
    with pytest.raises(ValueError, match="hi >= lo"):
        SigmoidField([[1.0, 0, 0]], [[0.0, 1, 1]], 0.0, CFG)
    field = SigmoidField([[0.0, 0, 0]], [[1.0, 1, 1]], 0.0, CFG)
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \(4, 2\)"):
        field.value(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="finite"):
        field.value([[np.nan, 0, 0]])
