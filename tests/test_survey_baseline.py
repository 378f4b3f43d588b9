"""The fixed-distance (Structure-Scan-style) baseline, and contacts with the true face."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.planning.survey_baseline import (
    BaselineConfig,
    fixed_distance_baseline,
    measure_contacts,
)
from outcrop.planning.survey_camera import DEFAULT_CAMERA, Camera
from outcrop.planning.survey_coverage import measure_coverage
from outcrop.planning.survey_faces import curved_face, flat_wall
from outcrop.planning.survey_types import Face, SurveyPhotos


def test_flat_wall_is_covered_from_the_target_standoff() -> None:
    wall = flat_wall(30.0, 15.0, 0.25)
    gsd = 0.002
    plan = fixed_distance_baseline(wall, DEFAULT_CAMERA, BaselineConfig(gsd))
    standoff = DEFAULT_CAMERA.standoff_for_gsd_m(gsd)
    width, height = DEFAULT_CAMERA.footprint_m(standoff)
    assert plan.standoff_m == pytest.approx(standoff)
    assert plan.columns == math.ceil(30.0 / (0.2 * width)) + 1
    assert plan.rows == math.ceil(15.0 / (0.3 * height)) + 1
    photos = plan.photos
    assert len(photos) == plan.rows * plan.columns
    np.testing.assert_allclose(photos.positions_W[:, 1], standoff)
    np.testing.assert_allclose(photos.yaw_rad, -0.5 * math.pi)
    np.testing.assert_allclose(photos.pitch_rad, 0.0)
    np.testing.assert_allclose(plan.plane_normal_W, [0.0, 1.0, 0.0], atol=1e-12)
    # boustrophedon from the bottom: row r flies +x when r is even, −x when odd
    assert np.all(np.diff(photos.strip) >= 0)
    for r in range(plan.rows):
        x = photos.positions_W[photos.strip == r, 0]
        assert np.all(np.diff(x) > 0) if r % 2 == 0 else np.all(np.diff(x) < 0)
        assert x.min() == pytest.approx(-15.0) and x.max() == pytest.approx(15.0)
    np.testing.assert_array_equal(plan.path_W, photos.positions_W)
    report = measure_coverage(wall, photos, DEFAULT_CAMERA, gsd)
    assert report.coverage == 1.0
    np.testing.assert_allclose(report.best_gsd_m, gsd, rtol=1e-9)
    contacts = measure_contacts(wall, photos, plan.path_W, clearance_m=standoff - 0.01)
    assert contacts.contacts == 0 and contacts.contact_length_m == 0.0
    assert contacts.min_distance_m == pytest.approx(standoff, abs=1e-4)


def test_the_plane_follows_the_way_the_wall_faces() -> None:
    turn = math.radians(30.0)
    rotation = np.array(
        [[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0], [0, 0, 1]]
    )
    base = flat_wall(20.0, 8.0, 0.5)
    wall = Face.from_mesh(base.vertices_W @ rotation.T + [3.0, -2.0, 1.0], base.triangles)
    plan = fixed_distance_baseline(wall, DEFAULT_CAMERA, BaselineConfig(0.002, plane="front"))
    out = rotation @ [0.0, 1.0, 0.0]
    np.testing.assert_allclose(plan.plane_normal_W, out, atol=1e-12)
    np.testing.assert_allclose(plan.photos.yaw_rad, math.atan2(-out[1], -out[0]))
    np.testing.assert_allclose((plan.photos.positions_W - [3.0, -2.0, 1.0]) @ out, plan.standoff_m)
    assert measure_coverage(wall, plan.photos, DEFAULT_CAMERA, 0.002).coverage == 1.0


def test_min_z_lifts_the_bottom_row() -> None:
    wall = flat_wall(20.0, 10.0, 0.5)
    plan = fixed_distance_baseline(wall, DEFAULT_CAMERA, BaselineConfig(0.002, min_z_m=3.0))
    z = plan.photos.positions_W[:, 2]
    assert z.min() == pytest.approx(3.0) and z.max() == pytest.approx(10.0)
    with pytest.raises(ValueError, match="min_z_m: 12.0 m is above the face's top"):
        fixed_distance_baseline(wall, DEFAULT_CAMERA, BaselineConfig(0.002, min_z_m=12.0))


def test_baseline_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="target_gsd_m: expected a GSD > 0"):
        BaselineConfig(0.0)
    with pytest.raises(ValueError, match=r"side_overlap: expected a fraction in \[0, 0.95\]"):
        BaselineConfig(0.002, side_overlap=1.0)
    with pytest.raises(ValueError, match="standoff_m: expected a distance > 0"):
        BaselineConfig(0.002, standoff_m=-1.0)
    with pytest.raises(ValueError, match="plane: expected one of fit, front, back"):
        BaselineConfig(0.002, plane="mean")
    down_only = Camera(4000, 3000, 70.0, 55.0, gimbal_min_deg=-90.0, gimbal_max_deg=-10.0)
    with pytest.raises(ValueError, match="cannot look level"):
        fixed_distance_baseline(flat_wall(4.0, 4.0), down_only, BaselineConfig(0.002))


@pytest.mark.parametrize("seed", [0, 1])
def test_on_a_curved_face_the_fixed_plane_loses_gsd_where_the_face_recedes(seed: int) -> None:
    face = curved_face(np.random.default_rng(seed)).face
    gsd = 0.002
    plan = fixed_distance_baseline(face, DEFAULT_CAMERA, BaselineConfig(gsd))
    report = measure_coverage(face, plan.photos, DEFAULT_CAMERA, gsd)
    # every camera looks along −n from the plane at offset + stand-off: a triangle behind the
    # fitted plane is deeper than the stand-off in every photo, so coarser than the target
    depth_behind = face.centroids_W @ plan.plane_normal_W - plan.plane_point_W @ plan.plane_normal_W
    behind = depth_behind < -1e-6
    behind_area = face.areas_m2[behind].sum() / face.area_m2
    assert np.all(report.views[behind] == 0)
    assert np.all(report.best_gsd_m[behind] > gsd)
    assert behind_area > 0.2  # a least-squares plane has much of a curved face behind it
    assert report.coverage <= 1.0 - behind_area + 1e-12
    flat = flat_wall(40.0, 20.0, 0.5)
    flat_plan = fixed_distance_baseline(flat, DEFAULT_CAMERA, BaselineConfig(gsd))
    assert measure_coverage(flat, flat_plan.photos, DEFAULT_CAMERA, gsd).coverage == 1.0


@pytest.mark.parametrize("seed", [0, 1])
def test_on_a_curved_face_the_fixed_plane_comes_closer_where_the_face_bulges(seed: int) -> None:
    face = curved_face(np.random.default_rng(seed)).face
    plan = fixed_distance_baseline(face, DEFAULT_CAMERA, BaselineConfig(0.001))
    n = plan.plane_normal_W
    bulge = float((face.vertices_W @ n).max() - plan.plane_point_W @ n)
    assert bulge > 1.0  # the buttresses stand out of the fitted plane
    clearance = 1.0
    contacts = measure_contacts(face, plan.photos, plan.path_W, clearance)
    # no point of the face is nearer to the camera plane than stand-off − bulge; the path
    # passes within half a row spacing of the most protruding vertex's projection
    row_gap = np.diff(np.unique(plan.photos.positions_W[:, 2])).max()
    lower = plan.standoff_m - bulge
    upper = math.hypot(lower, 0.5 * row_gap)  # the distance to that vertex itself
    assert lower - 1e-3 <= contacts.min_distance_m <= upper + 1e-3
    assert contacts.min_distance_m < plan.standoff_m - 0.5 * bulge
    assert (contacts.contacts > 0) == (contacts.min_distance_m < clearance)


def test_front_plane_keeps_the_standoff_and_pays_in_gsd() -> None:
    face = curved_face(np.random.default_rng(0)).face
    gsd = 0.002
    plan = fixed_distance_baseline(face, DEFAULT_CAMERA, BaselineConfig(gsd, plane="front"))
    contacts = measure_contacts(face, plan.photos, plan.path_W, 1.0)
    assert contacts.contacts == 0
    assert contacts.min_distance_m >= plan.standoff_m - 1e-3
    report = measure_coverage(face, plan.photos, DEFAULT_CAMERA, gsd)
    assert report.to_json()["best_gsd_m"]["median"] > gsd
    assert report.coverage < 0.05


def test_contacts_of_a_path_through_and_along_a_wall() -> None:
    wall = flat_wall(10.0, 10.0, 0.5)
    photos = SurveyPhotos(
        np.array([[0.0, 2.0, 5.0], [0.0, 0.5, 5.0]]),
        np.zeros(2),
        np.zeros(2),
        np.zeros(2, dtype=np.int64),
    )
    along = measure_contacts(wall, photos, [[-4.0, 2.0, 5.0], [4.0, 2.0, 5.0]], 3.0, sample_m=0.5)
    assert along.path_samples == 16 and along.path_contacts == 16
    assert along.contact_length_m == pytest.approx(8.0)
    assert along.photo_contacts == 2 and along.contacts == 18
    np.testing.assert_allclose(along.photo_distances_m, [2.0, 0.5], atol=1e-5)
    assert along.min_distance_m == pytest.approx(0.5, abs=1e-5)
    through = measure_contacts(wall, photos, [[0.0, 3.0, 5.0], [0.0, -3.0, 5.0]], 0.3, sample_m=0.1)
    assert through.path_contacts == 6 and through.contact_length_m == pytest.approx(0.6)
    assert through.min_distance_m < 0.1
    rock = flat_wall(10.0, 10.0, 0.5, y_m=2.5)
    beside = measure_contacts(
        wall, photos, np.zeros((0, 3)), 1.0, obstacles=[(rock.vertices_W, rock.triangles)]
    )
    assert beside.path_samples == 0 and beside.photo_contacts == 2
    np.testing.assert_allclose(beside.photo_distances_m, [0.5, 0.5], atol=1e-5)
    assert beside.to_json()["photo_contacts"] == 2
    with pytest.raises(ValueError, match="clearance_m: expected a distance >= 0"):
        measure_contacts(wall, photos, np.zeros((0, 3)), -1.0)
    with pytest.raises(ValueError, match=r"path_W: expected finite points of shape \(P, 3\)"):
        measure_contacts(wall, photos, [[0.0, 1.0]], 1.0)
