"""Path geometry by arc length (``outcrop.flight.path_track``)."""

from __future__ import annotations

import math

import numpy as np

from outcrop.flight.path_track import (
    arc_lengths,
    chord_limit,
    level,
    point_at,
    project,
    tangent,
    turn_speed_limit,
)

# east 4 m, then north 2 m: one right-angle turn at s = 4
PATH = np.array([[0.0, 0.0, 1.0], [4.0, 0.0, 1.0], [4.0, 2.0, 1.0]])
S = arc_lengths(PATH)


def test_points_and_directions_along_the_path() -> None:
    assert np.allclose(S, [0.0, 4.0, 6.0])
    assert np.allclose(point_at(PATH, S, 5.0), [4.0, 1.0, 1.0])
    assert np.allclose(point_at(PATH, S, -1.0), PATH[0]) and np.allclose(
        point_at(PATH, S, 9), PATH[2]
    )
    assert np.allclose(tangent(PATH, S, 2.0), [1.0, 0.0, 0.0])
    assert np.allclose(tangent(PATH, S, 5.5), [0.0, 1.0, 0.0])
    assert np.allclose(tangent(np.array([PATH[0], PATH[0]]), np.zeros(2), 0.0), 0.0)


def test_projection_searches_near_the_last_one() -> None:
    assert math.isclose(project(PATH, S, np.array([2.0, 0.3, 1.0]), 0.0), 2.0)
    # a point as near the second leg as the first: the search window picks the leg ahead
    near_both = np.array([3.0, 1.0, 1.0])
    assert math.isclose(project(PATH, S, near_both, 4.0), 5.0)
    assert math.isclose(project(PATH, S, near_both, 0.0), 3.0)


def test_turns_are_braked_for() -> None:
    # right angle, shorter leg 2 m: radius 1 m, v = sqrt(1.5 * 1); from s = 0 braking 4 m
    v = turn_speed_limit(PATH, S, 0.0, 2.0, 1.5)
    assert math.isclose(v, math.sqrt(1.5 + 2.0 * 2.0 * 4.0))
    assert math.isclose(turn_speed_limit(PATH, S, 3.99, 2.0, 1.5), math.sqrt(1.5 + 4 * 0.01))
    assert turn_speed_limit(PATH, S, 4.5, 2.0, 1.5) == math.inf  # the turn is behind
    assert turn_speed_limit(PATH[:2], S[:2], 0.0, 2.0, 1.5) == math.inf


def test_the_reference_rounds_a_corner_within_a_chord_tolerance() -> None:
    # from s = 3 (1 m short of the corner) to s = 5 (1 m past it) the chord cuts the
    # corner by 1/sqrt(2) m; 0.1 m allows a reach of d past it where the chord from
    # (3, 0) to (4, d) passes 0.1 m from (4, 0): d / sqrt(1 + d^2) = 0.1
    reach = chord_limit(PATH, S, 3.0, 5.0, 0.1)
    d = reach - 4.0
    assert math.isclose(d / math.sqrt(1.0 + d * d), 0.1, abs_tol=0.005)
    assert chord_limit(PATH, S, 3.0, 5.0, 1.0) == 5.0  # a loose tolerance: as asked
    assert chord_limit(PATH, S, 1.0, 3.5, 0.01) == 3.5  # no corner in between
    assert chord_limit(PATH, S, 3.0, 5.0, 0.0) == 4.0  # never short of the corner itself
    # collinear vertices are no corner
    straight = np.column_stack([np.linspace(0.0, 4.0, 41), np.zeros(41), np.ones(41)])
    assert chord_limit(straight, arc_lengths(straight), 0.05, 3.0, 1e-6) == 3.0


def test_level_runs_the_height_straight_from_start_to_end() -> None:
    bumpy = np.array([[0.0, 0.0, 1.0], [3.0, 0.0, 5.0], [3.0, 1.0, 0.5], [3.0, 3.0, 3.0]])
    flat = level(bumpy)
    assert np.array_equal(flat[:, :2], bumpy[:, :2])
    assert np.allclose(flat[:, 2], [1.0, 2.0, 1.0 + 2.0 * 4.0 / 6.0, 3.0])  # legs 3, 1, 2 m
    assert np.allclose(level(np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 2.0]]))[:, 2], [1.0, 2.0])
