"""Path metrics (thesis Table 5) and post-processing that never loses clearance."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.planning.field import FieldConfig, SigmoidField
from outcrop.planning.metrics import (
    oscillation_regions,
    path_length,
    path_metrics,
    sample_path,
    turn_angles_deg,
)
from outcrop.planning.postprocess import shortcut, smooth


def test_turn_angles_and_table5_counts():
    path = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 0], [2, 2, 0], [2, 2, 0], [3, 2, 0.0]])
    np.testing.assert_allclose(turn_angles_deg(path), [45, 45, 90], atol=1e-9)
    m = path_metrics(path, lambda p: np.full(len(p), 5.0), vehicle_radius_m=0.35)
    assert m.max_turn_deg == pytest.approx(90)
    assert m.turns_over_30deg == 3
    assert m.length_m == pytest.approx(1 + np.sqrt(2) + 1 + 1)
    assert m.min_clearance_m == pytest.approx(4.65)


def test_a_zigzag_is_one_oscillation_region_and_a_smooth_arc_none():
    zigzag = np.array([[i, (-1) ** i * 0.5, 0] for i in range(8)], dtype=float)
    assert oscillation_regions(zigzag) == 1
    t = np.linspace(0, np.pi, 30)
    arc = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    assert oscillation_regions(arc) == 0


def test_clearance_is_sampled_between_vertices():
    # a segment through a ball of radius 1 at the origin: the vertices are far, the middle is not
    path = np.array([[-5.0, 0, 0], [5.0, 0, 0]])
    m = path_metrics(path, lambda p: np.linalg.norm(p, axis=1) - 1.0, vehicle_radius_m=0.35)
    assert m.min_clearance_m == pytest.approx(-1.35, abs=0.06)
    assert not m.is_collision_free
    assert len(sample_path(path, 0.05)) >= 200
    assert path_length(path) == 10.0


def test_shortcut_and_smooth_keep_the_clearance():
    field = SigmoidField([[4.5, -0.5, 0]], [[5.5, 0.5, 4]], 0.7, FieldConfig())
    # a wiggly detour around the pillar
    rng = np.random.default_rng(0)
    x = np.linspace(0, 10, 101)
    y = 2.5 * np.sin(np.pi * x / 10) + rng.normal(0, 0.05, x.shape)
    y[0] = y[-1] = 0
    path = np.c_[x, y, np.full_like(x, 2.0)]
    keep = 0.85
    assert field.box_distance(sample_path(path, 0.02)).min() >= keep
    short = shortcut(path, field, keep)
    assert len(short) < 10
    np.testing.assert_array_equal(short[[0, -1]], path[[0, -1]])
    smoothed = smooth(short, field, keep)
    for p in (short, smoothed):
        assert field.box_distance(sample_path(p, 0.01)).min() >= keep - 0.01
    assert path_length(smoothed) <= path_length(short) <= path_length(path)
    assert turn_angles_deg(smoothed).max() < turn_angles_deg(short).max()


def test_post_processing_keeps_a_segment_it_cannot_improve():
    # a raw path that already grazes the obstacle stays as it is
    field = SigmoidField([[4.5, -0.5, 0]], [[5.5, 0.5, 4]], 0.7, FieldConfig())
    path = np.array([[0, 0.6, 2], [5, 0.6, 2], [10, 0.6, 2.0]])
    np.testing.assert_array_equal(shortcut(path, field, 0.85), path)
    np.testing.assert_array_equal(smooth(path, field, 0.85), path)
