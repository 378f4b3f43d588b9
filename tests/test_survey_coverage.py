"""Coverage of a face by photos: frustum, facing, occlusion, GSD, incidence, area fractions."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from outcrop.planning.survey_camera import Camera
from outcrop.planning.survey_coverage import flight_time_s, measure_coverage, path_length_m
from outcrop.planning.survey_faces import flat_wall, shifted_face
from outcrop.planning.survey_types import Face, SurveyPhotos, camera_axes, look_angles

# f = 500 px; at 5 m the image covers 10 m × 5 m of a wall seen head-on
CAMERA = Camera(1000, 500, 90.0, 2.0 * math.degrees(math.atan(0.5)))
SOUTH = -0.5 * math.pi  # yaw looking along −y, at a wall facing +y


def photos_at(positions: list[list[float]], yaw: float = SOUTH, pitch: float = 0.0) -> SurveyPhotos:
    n = len(positions)
    return SurveyPhotos(
        np.array(positions, dtype=np.float64).reshape(n, 3),
        np.full(n, yaw),
        np.full(n, pitch),
        np.zeros(n, dtype=np.int64),
    )


def joined(*faces: Face) -> Face:
    vertices, triangles, start = [], [], 0
    for f in faces:
        vertices.append(f.vertices_W)
        triangles.append(f.triangles + start)
        start += len(f.vertices_W)
    return Face.from_mesh(np.vstack(vertices), np.vstack(triangles))


def test_flat_wall_views_and_gsd_are_the_analytic_ones() -> None:
    wall = flat_wall(20.0, 10.0, 0.25)
    grid = [[x, 5.0, z] for x in (-4.0, -2.0, 0.0, 2.0, 4.0) for z in (4.0, 5.0, 6.0)]
    far = [[-3.0, 10.0, 5.0], [3.0, 10.0, 5.0]]
    photos = photos_at(grid + far)
    report = measure_coverage(wall, photos, CAMERA, 0.01, min_views=3)

    c = wall.centroids_W
    cams = np.array(grid + far)
    depth = cams[:, 1]  # the wall is at y = 0
    # inside image i: within half the footprint (depth × tan(fov / 2)) of its centre
    inside = (np.abs(c[:, None, 0] - cams[None, :, 0]) < depth * 1.0) & (
        np.abs(c[:, None, 2] - cams[None, :, 2]) < depth * 0.5
    )
    near = depth == 5.0
    np.testing.assert_array_equal(report.visible_views, inside.sum(axis=1))
    np.testing.assert_array_equal(report.views, inside[:, near].sum(axis=1))  # GSD 0.01 only
    seen_near, seen_far_only = (
        inside[:, near].any(axis=1),
        ~inside[:, near].any(axis=1) & inside.any(axis=1),
    )
    assert seen_near.sum() > 0 and seen_far_only.sum() > 0
    np.testing.assert_allclose(report.best_gsd_m[seen_near], 5.0 / CAMERA.focal_px, rtol=1e-12)
    np.testing.assert_allclose(report.best_gsd_m[seen_far_only], 10.0 / CAMERA.focal_px, rtol=1e-12)
    assert np.all(np.isinf(report.best_gsd_m[~inside.any(axis=1)]))
    to_cam = cams[None, :, :] - c[:, None, :]
    inc = np.degrees(np.arccos(to_cam[..., 1] / np.linalg.norm(to_cam, axis=2)))
    best = np.where(inside, inc, np.inf).min(axis=1)
    seen = inside.any(axis=1)
    np.testing.assert_allclose(report.best_incidence_deg[seen], best[seen], atol=1e-9)
    assert np.all(np.isnan(report.best_incidence_deg[~seen]))
    np.testing.assert_array_equal(report.photo_triangles, inside[:, :].sum(axis=0) * np.r_[near])
    expected = wall.areas_m2[inside[:, near].sum(axis=1) >= 3].sum() / wall.area_m2
    assert report.coverage == pytest.approx(expected, rel=1e-12)


def test_nothing_outside_the_frustum_or_behind_the_wall_is_seen() -> None:
    wall = flat_wall(20.0, 10.0, 0.5)
    looking_away = photos_at([[0.0, 5.0, 5.0]], yaw=0.5 * math.pi)
    beside = photos_at([[50.0, 5.0, 5.0]])
    behind = photos_at([[0.0, -5.0, 5.0]], yaw=0.5 * math.pi)  # sees the back of the wall
    above = photos_at([[0.0, 5.0, 30.0]])  # the image spans z 27.5–32.5 m at the wall
    for photos in (looking_away, beside, behind, above):
        report = measure_coverage(wall, photos, CAMERA, 0.01, min_views=1)
        assert report.visible_views.sum() == 0 and report.coverage == 0.0
        assert report.photo_triangles.tolist() == [0]


def test_a_second_wall_in_front_hides_the_first() -> None:
    wall = flat_wall(20.0, 10.0, 0.25)
    photo = photos_at([[0.0, 5.0, 5.0]])
    screen = flat_wall(30.0, 20.0, 1.0, y_m=2.0, z0_m=-5.0)
    hidden = measure_coverage(
        wall, photo, CAMERA, 0.02, occluders=[(screen.vertices_W, screen.triangles)]
    )
    assert hidden.visible_views.sum() == 0

    # a half screen over x < 0: the ray to (x, 0, z) crosses y = 2 at 0.6 x, so x < 0 is hidden
    half = shifted_face(flat_wall(15.0, 20.0, 1.0, y_m=2.0, z0_m=-5.0), [-7.5, 0.0, 0.0])
    report = measure_coverage(
        wall, photo, CAMERA, 0.02, occluders=[(half.vertices_W, half.triangles)]
    )
    c = wall.centroids_W
    in_image = (np.abs(c[:, 0]) < 5.0) & (np.abs(c[:, 2] - 5.0) < 2.5)
    np.testing.assert_array_equal(report.visible_views, in_image & (c[:, 0] > 0.0))

    # the screen as part of the face: it is seen, and still hides the wall behind it
    both = joined(wall, half)
    report = measure_coverage(both, photo, CAMERA, 0.02)
    on_wall = both.centroids_W[:, 1] < 1.0
    np.testing.assert_array_equal(report.visible_views[on_wall], in_image & (c[:, 0] > 0.0))
    screen_seen = report.visible_views[~on_wall] > 0
    assert screen_seen.any()
    assert np.all(both.centroids_W[~on_wall][screen_seen, 0] < 0.0)


def test_a_copy_of_the_face_among_the_occluders_hides_nothing() -> None:
    wall = flat_wall(20.0, 10.0, 0.25)
    photo = photos_at([[1.0, 6.0, 4.0], [-2.0, 4.0, 6.0]])
    alone = measure_coverage(wall, photo, CAMERA, 0.02)
    copied = measure_coverage(
        wall, photo, CAMERA, 0.02, occluders=[(wall.vertices_W, wall.triangles)]
    )
    assert alone.visible_views.sum() > 0
    np.testing.assert_array_equal(copied.visible_views, alone.visible_views)
    np.testing.assert_array_equal(copied.views, alone.views)


def test_incidence_limits_which_views_count() -> None:
    wall = flat_wall(30.0, 10.0, 0.25)
    phi = math.radians(70.0)  # the image centre is seen 70° from the wall's normal
    centre = np.array([0.0, 0.0, 5.0])
    eye = centre + 6.0 * np.array([-math.sin(phi), math.cos(phi), 0.0])
    yaw, pitch = look_angles(centre - eye)
    photo = photos_at([eye.tolist()], yaw=yaw, pitch=pitch)
    report = measure_coverage(wall, photo, CAMERA, 1.0, max_incidence_deg=60.0, min_views=1)
    seen = report.visible_views == 1
    to_cam = eye - wall.centroids_W
    inc = np.degrees(np.arccos(to_cam[:, 1] / np.linalg.norm(to_cam, axis=1)))
    np.testing.assert_allclose(report.best_incidence_deg[seen], inc[seen], atol=1e-9)
    assert np.any(seen & (inc <= 60.0)) and np.any(seen & (inc > 60.0))
    np.testing.assert_array_equal(report.views == 1, seen & (inc <= 60.0))  # GSD never limits
    at_90 = measure_coverage(wall, photo, CAMERA, 1.0, max_incidence_deg=90.0, min_views=1)
    np.testing.assert_array_equal(at_90.views, at_90.visible_views)


def _finite_difference_gsd(
    x_W: NDArray[np.float64], normal_W: NDArray[np.float64], eye_W: NDArray[np.float64],
    axes: NDArray[np.float64], f: float,
) -> float:  # fmt: skip
    """Largest distance [m] on the plane through x_W between the points of two pixels one
    pixel apart, by intersecting rays through nearby pixels with the plane."""
    p = axes.T @ (x_W - eye_W)
    u, v = f * p[0] / p[2], f * p[1] / p[2]
    delta, largest = 1e-3, 0.0
    for theta in np.linspace(0.0, math.pi, 361):
        ray = axes @ np.array([u + delta * math.cos(theta), v + delta * math.sin(theta), f])
        hit = eye_W + ray * (normal_W @ (x_W - eye_W)) / (normal_W @ ray)
        largest = max(largest, float(np.linalg.norm(hit - x_W)) / delta)
    return largest


def test_gsd_is_the_longest_side_of_a_pixel_on_the_surface() -> None:
    # a wall tilted back 30° and turned, seen from above and aside: nothing is head-on
    wall = flat_wall(16.0, 8.0, 0.5)
    tilt, turn = math.radians(30.0), math.radians(25.0)
    tilt_x = np.array(
        [[1, 0, 0], [0, math.cos(tilt), -math.sin(tilt)], [0, math.sin(tilt), math.cos(tilt)]]
    )
    turn_z = np.array(
        [[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0], [0, 0, 1]]
    )
    rotation = turn_z @ tilt_x
    face = Face.from_mesh(wall.vertices_W @ rotation.T, wall.triangles)
    eye = np.array([-8.0, 5.0, 3.0])
    yaw, pitch = look_angles(face.centroids_W.mean(axis=0) - eye)
    photo = photos_at([eye.tolist()], yaw=yaw, pitch=pitch)
    report = measure_coverage(face, photo, CAMERA, 1.0, max_incidence_deg=90.0, min_views=1)
    seen = np.flatnonzero(report.visible_views)
    assert len(seen) > 50
    axes = camera_axes(yaw, pitch)
    for t in seen[:: max(1, len(seen) // 25)]:
        expected = _finite_difference_gsd(
            face.centroids_W[t], face.normals_W[t], eye, axes, CAMERA.focal_px
        )
        assert report.best_gsd_m[t] == pytest.approx(expected, rel=2e-3)
    # on the optical axis it is Camera.gsd_m(depth, incidence)
    n = face.normals_W[0]
    axis_hit = eye + axes[:, 2] * (n @ (face.vertices_W[0] - eye)) / (n @ axes[:, 2])
    depth = float(axes[:, 2] @ (axis_hit - eye))
    incidence = math.degrees(math.acos(-n @ axes[:, 2]))
    assert incidence > 20.0
    on_axis = _finite_difference_gsd(axis_hit, n, eye, axes, CAMERA.focal_px)
    assert CAMERA.gsd_m(depth, incidence) == pytest.approx(on_axis, rel=1e-4)


def test_area_fractions_weigh_triangles_by_area() -> None:
    # left half in fine triangles, right half in coarse ones: 3 views left, 1 view right
    fine = shifted_face(flat_wall(10.0, 5.0, 0.25, z0_m=2.5), [-5.0, 0.0, 0.0])
    coarse = shifted_face(flat_wall(10.0, 5.0, 1.0, z0_m=2.5), [5.0, 0.0, 0.0])
    face = joined(fine, coarse)
    photos = photos_at([[-5.0, 5.0, 5.0]] * 3 + [[5.0, 5.0, 5.0]])
    report = measure_coverage(face, photos, CAMERA, 0.01)
    assert len(fine.triangles) == 16 * len(coarse.triangles)
    assert report.coverage == pytest.approx(0.5) and report.area_fraction(2) == pytest.approx(0.5)
    assert report.area_fraction(1) == pytest.approx(1.0) and report.seen_fraction == pytest.approx(
        1.0
    )
    out = json.loads(json.dumps(report.to_json()))
    assert out["coverage"] == pytest.approx(0.5) and out["min_views"] == 3
    assert out["area_fraction_by_views"] == pytest.approx({"1": 1.0, "2": 0.5, "3": 0.5})
    assert out["photos"] == 4 and out["triangles"] == len(face.triangles)
    assert out["face_area_m2"] == pytest.approx(100.0)
    assert out["best_gsd_m"]["median"] == pytest.approx(0.01)
    assert out["path_length_m"] is None and out["photos_seeing_nothing"] == 0
    flown = report.with_flight(
        [[0, 0, 0], [3, 4, 0], [3, 4, 12]], cruise_speed_m_s=2.0, photo_stop_s=1.5
    )
    assert flown.path_length_m == pytest.approx(17.0)
    assert flown.flight_time_s == pytest.approx(17.0 / 2.0 + 4 * 1.5)
    assert flown.to_json()["flight_time_s"] == pytest.approx(14.5)


def test_path_helpers() -> None:
    assert path_length_m(np.zeros((0, 3))) == 0.0
    assert path_length_m([[0, 0, 0], [1, 0, 0], [1, 2, 2]]) == pytest.approx(1.0 + math.sqrt(8.0))
    assert flight_time_s([[0, 0, 0], [10, 0, 0]], 5.0) == pytest.approx(2.0)
    with pytest.raises(ValueError, match=r"path_W: expected shape \(P, 3\)"):
        path_length_m([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="cruise_speed_m_s: expected a speed > 0"):
        flight_time_s([[0, 0, 0], [10, 0, 0]], 0.0)


def test_measure_coverage_rejects_bad_input() -> None:
    wall = flat_wall(4.0, 2.0, 0.5)
    photo = photos_at([[0.0, 5.0, 1.0]])
    with pytest.raises(ValueError, match="target_gsd_m: expected a GSD > 0"):
        measure_coverage(wall, photo, CAMERA, 0.0)
    with pytest.raises(ValueError, match=r"max_incidence_deg: expected \(0, 90\] deg"):
        measure_coverage(wall, photo, CAMERA, 0.01, max_incidence_deg=95.0)
    with pytest.raises(ValueError, match="min_views: expected an integer >= 1"):
        measure_coverage(wall, photo, CAMERA, 0.01, min_views=0)
    with pytest.raises(ValueError, match="occlusion_tol_m: expected a distance >= 0"):
        measure_coverage(wall, photo, CAMERA, 0.01, occlusion_tol_m=-1.0)
    bad = SurveyPhotos(np.zeros((2, 3)), np.zeros(1), np.zeros(2), np.zeros(2, dtype=np.int64))
    with pytest.raises(ValueError, match=r"photos.yaw_rad: expected shape \(2,\), got \(1,\)"):
        measure_coverage(wall, bad, CAMERA, 0.01)
    with pytest.raises(ValueError, match=r"occluders\[0\]: expected vertices \(V, 3\)"):
        measure_coverage(wall, photo, CAMERA, 0.01, occluders=[(np.zeros((3, 2)), [[0, 1, 2]])])
    none = measure_coverage(wall, photos_at([]), CAMERA, 0.01)
    assert none.photos == 0 and none.coverage == 0.0 and none.to_json()["best_gsd_m"]["min"] is None


def test_trier_face_is_measured(shared_data: Path) -> None:
    from outcrop.planning.mesh_io import load_triangle_mesh
    from outcrop.planning.survey_baseline import BaselineConfig, fixed_distance_baseline
    from outcrop.planning.survey_camera import DEFAULT_CAMERA

    v, t = load_triangle_mesh(shared_data / "outcrop_trier" / "terrain_without_rock.obj")
    terrain = Face.from_mesh(v, t)
    c = terrain.centroids_W
    steep = np.abs(terrain.normals_W[:, 2]) < math.cos(math.radians(60.0))
    keep = steep & (c[:, 0] > 20.0) & (c[:, 0] < 60.0) & (c[:, 1] > 60.0) & (c[:, 1] < 120.0)
    face = Face(v, terrain.triangles[keep], terrain.normals_W[keep], terrain.areas_m2[keep])
    assert len(face.triangles) > 10_000
    plan = fixed_distance_baseline(face, DEFAULT_CAMERA, BaselineConfig(0.003))
    assert 100 <= len(plan.photos) <= 1000
    report = measure_coverage(
        face, plan.photos, DEFAULT_CAMERA, 0.003, occluders=[(v, t)], threads=1
    )
    open_sky = measure_coverage(face, plan.photos, DEFAULT_CAMERA, 0.003, threads=1)
    assert 0.0 < report.coverage < 1.0
    assert (
        report.seen_fraction
        >= report.area_fraction(1)
        >= report.area_fraction(2)
        >= report.coverage
    )
    assert np.all(report.visible_views >= report.views)
    assert report.photo_triangles.sum() == report.views.sum()
    seen = report.visible_views > 0
    assert np.all(np.isfinite(report.best_gsd_m[seen])) and np.all(report.best_gsd_m[seen] > 0.0)
    assert np.all(
        (report.best_incidence_deg[seen] >= 0.0) & (report.best_incidence_deg[seen] < 90.0)
    )
    # the terrain can only hide what the face alone would show
    assert np.all(open_sky.visible_views >= report.visible_views)
    assert np.all(open_sky.views >= report.views)
    assert json.dumps(report.to_json())
