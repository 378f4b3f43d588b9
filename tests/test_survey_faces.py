"""Generated survey faces: a flat wall, curved faces with buttresses and ledges, shifts."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.planning.survey_faces import (
    curved_face,
    facing_direction_W,
    flat_wall,
    prior_shift_W,
    shifted_face,
)
from outcrop.planning.survey_types import Face


def test_flat_wall_is_the_rectangle_it_says() -> None:
    wall = flat_wall(20.0, 10.0, 0.25, y_m=3.0, z0_m=1.0)
    assert len(wall.triangles) == 2 * 80 * 40
    assert wall.area_m2 == pytest.approx(200.0, rel=1e-12)
    np.testing.assert_allclose(wall.normals_W, np.tile([0.0, 1.0, 0.0], (len(wall.triangles), 1)))
    np.testing.assert_allclose(wall.vertices_W.min(axis=0), [-10.0, 3.0, 1.0])
    np.testing.assert_allclose(wall.vertices_W.max(axis=0), [10.0, 3.0, 11.0])
    np.testing.assert_allclose(facing_direction_W(wall), [0.0, 1.0, 0.0], atol=1e-12)
    with pytest.raises(ValueError, match="resolution_m: expected a length > 0"):
        flat_wall(20.0, 10.0, 0.0)


def test_curved_face_is_seeded() -> None:
    a = curved_face(np.random.default_rng(0))
    b = curved_face(np.random.default_rng(0))
    c = curved_face(np.random.default_rng(1))
    np.testing.assert_array_equal(a.face.vertices_W, b.face.vertices_W)
    assert a.features == b.features
    assert a.face.vertices_W.shape != c.face.vertices_W.shape or not np.allclose(
        a.face.vertices_W, c.face.vertices_W
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_curved_face_faces_out_of_the_rock(seed: int) -> None:
    made = curved_face(np.random.default_rng(seed), length_m=30.0, height_m=15.0)
    face = made.face
    # A graph over the base surface: every triangle looks to the +y side (the cameras' side).
    assert np.all(face.normals_W[:, 1] > 0.0)
    np.testing.assert_allclose(facing_direction_W(face), [0.0, 1.0, 0.0], atol=0.05)
    lo, hi = face.vertices_W.min(axis=0), face.vertices_W.max(axis=0)
    assert lo[0] == pytest.approx(-15.0, abs=1.0) and hi[0] == pytest.approx(15.0, abs=1.0)
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(15.0)
    # Columns and rows resampled by arc length: edges within twice the resolution.
    v = face.vertices_W[face.triangles]
    edges = np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2)
    assert edges.max() < 2.0 * 0.5


def test_buttress_stands_out_by_its_jut() -> None:
    with_rib = curved_face(np.random.default_rng(4), buttresses=1, ledges=0)
    without = curved_face(np.random.default_rng(4), buttresses=0, ledges=0)
    (rib,) = with_rib.features
    assert rib.kind == "buttress" and 1.5 <= rib.jut_m <= 3.0
    centre_x = 0.5 * (rib.along_m[0] + rib.along_m[1]) - 20.0  # s → x (length 40 m)

    def front_y(face: Face) -> float:  # how far out the face stands at the rib's foot
        v = face.vertices_W
        near = (np.abs(v[:, 0] - centre_x) < 0.5) & (v[:, 2] < 1.0)
        return float(v[near, 1].max())

    # the same seed draws the same curvature and roughness: the difference is the rib
    assert front_y(with_rib.face) - front_y(without.face) > 0.8 * rib.jut_m


def test_ledge_is_an_overhang_and_nothing_else_is() -> None:
    made = curved_face(np.random.default_rng(5), buttresses=2, ledges=1)
    ledge = next(f for f in made.features if f.kind == "ledge")
    face = made.face
    down = face.normals_W[:, 2] < -0.6  # facing down: the roof under the ledge
    assert down.any()
    s = face.centroids_W[down, 0] + 20.0
    z = face.centroids_W[down, 2]
    assert np.all((s > ledge.along_m[0] - 1.0) & (s < ledge.along_m[1] + 1.0))
    assert np.all(np.abs(z - ledge.z_m[0]) < 1.0)
    plain = curved_face(np.random.default_rng(5), buttresses=2, ledges=0).face
    assert not np.any(plain.normals_W[:, 2] < -0.6)


def test_curved_face_rejects_bad_parameters() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="length_m: expected a length >= 8 m"):
        curved_face(rng, length_m=5.0)
    with pytest.raises(ValueError, match=r"resolution_m: expected \(0, 2\] m"):
        curved_face(rng, resolution_m=3.0)
    with pytest.raises(ValueError, match="buttresses: expected an integer >= 0"):
        curved_face(rng, buttresses=-1)


def test_shifted_face_moves_only_the_vertices() -> None:
    wall = flat_wall(4.0, 2.0, 0.5)
    moved = shifted_face(wall, [0.5, -1.5, 0.25])
    np.testing.assert_allclose(
        moved.vertices_W - wall.vertices_W, np.tile([0.5, -1.5, 0.25], (45, 1))
    )
    np.testing.assert_array_equal(moved.triangles, wall.triangles)
    np.testing.assert_array_equal(moved.normals_W, wall.normals_W)
    np.testing.assert_array_equal(moved.areas_m2, wall.areas_m2)
    with pytest.raises(ValueError, match="offset_W: expected 3 finite numbers"):
        shifted_face(wall, [1.0, 2.0])


def test_prior_shift_is_one_to_two_metres_mostly_across_the_face() -> None:
    rng = np.random.default_rng(0)
    face = curved_face(np.random.default_rng(0)).face
    shifts = np.array([prior_shift_W(rng, face) for _ in range(200)])
    size = np.linalg.norm(shifts, axis=1)
    assert np.all((size >= 1.0) & (size <= 2.0))
    across = shifts @ facing_direction_W(face)
    assert np.all(np.abs(across) >= 0.85 * size)  # along ≤ 0.5, up ≤ 0.3 of across
    assert np.any(across > 0) and np.any(across < 0)  # too near and too far both happen
    with pytest.raises(ValueError, match="min_m, max_m: expected 0 <= min_m <= max_m"):
        prior_shift_W(rng, face, 2.0, 1.0)


def test_a_floor_has_no_facing_direction() -> None:
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    floor = Face.from_mesh(v, [[0, 1, 2]])
    with pytest.raises(ValueError, match="no horizontal direction"):
        facing_direction_W(floor)
