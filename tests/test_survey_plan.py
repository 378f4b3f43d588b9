"""The survey planner on faces with known geometry: a convex cylinder sector (stand-off,
strip and photo spacing, boustrophedon order), an overhanging plane (gimbal clamp), a wall
standing on the ground (raised viewpoints), rock in front of a wall (viewpoints moved or
dropped, legs planned around it), and the real Trier slope (skipped when absent)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from survey_shapes import box, box_distance, cylinder_sector, merge, plane, sampled, wall

from outcrop.planning.survey_camera import DEFAULT_CAMERA
from outcrop.planning.survey_face import SurveyError, select_face
from outcrop.planning.survey_legs import RouteConfig, connect_photos
from outcrop.planning.survey_plan import SurveyConfig, plan_survey
from outcrop.planning.survey_types import Face

RADIUS_M, STANDOFF_M = 30.0, 10.0
FLOOR_M = 0.35 + 0.5  # default vehicle radius + clearance floor


@pytest.fixture(scope="module")
def cylinder_plan():
    face = Face.from_mesh(*cylinder_sector(RADIUS_M, 45.0, 135.0, 2.0, 22.0))
    return face, plan_survey(face, SurveyConfig(standoff_m=STANDOFF_M))


def _ray_to_cylinder(p: np.ndarray, u: np.ndarray, r: float) -> np.ndarray:
    """Distance along each ray (from outside) to the cylinder of radius r about z."""
    a = u[:, 0] ** 2 + u[:, 1] ** 2
    b = 2 * (p[:, 0] * u[:, 0] + p[:, 1] * u[:, 1])
    c = p[:, 0] ** 2 + p[:, 1] ** 2 - r * r
    return (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)


def test_photos_look_at_a_convex_face_from_the_standoff(cylinder_plan) -> None:
    face, plan = cylinder_plan
    photos = plan.photos
    assert len(photos) > 50 and plan.strips == "rows"
    error = np.abs(_ray_to_cylinder(photos.positions_W, photos.directions_W, RADIUS_M) - STANDOFF_M)
    # the face's smoothed copy keeps its radius (twicing): the bulk is on the stand-off, and
    # where the smoothing runs off the face's edges the cameras turn a little, still close
    assert np.median(error) < 0.03 and np.max(error) < 0.15, (np.median(error), error.max())
    # each photo looks at its target, which lies on the face
    aim = photos.positions_W + plan.distance_m[:, None] * photos.directions_W
    np.testing.assert_allclose(aim, plan.targets_W, atol=1e-9)
    radial = np.hypot(plan.targets_W[:, 0], plan.targets_W[:, 1])
    assert np.max(np.abs(radial - RADIUS_M)) < 0.15
    assert np.all(np.abs(np.degrees(photos.pitch_rad)) < 1.0)  # a vertical face, looked at level


def test_strips_are_spaced_for_the_side_overlap_and_photos_for_the_front(cylinder_plan) -> None:
    _, plan = cylinder_plan
    w, h = DEFAULT_CAMERA.footprint_m(STANDOFF_M)
    along, across = w * (1 - 0.8), h * (1 - 0.7)
    assert plan.spacing_m == pytest.approx((along, across))
    strip = plan.photos.strip
    heights = np.array([plan.targets_W[strip == k, 2].mean() for k in np.unique(strip)])
    for k in np.unique(strip):  # a row keeps its height on a vertical face
        assert np.ptp(plan.targets_W[strip == k, 2]) < 0.05
    gaps = np.diff(heights)
    assert np.all(gaps <= across + 1e-9) and np.all(gaps >= 0.85 * across), gaps
    assert heights[0] == pytest.approx(2.0, abs=0.3) and heights[-1] == pytest.approx(22.0, abs=0.3)
    for k in np.unique(strip):
        steps = np.linalg.norm(np.diff(plan.targets_W[strip == k], axis=0), axis=1)
        assert np.all(steps <= along + 1e-9) and np.all(steps >= 0.85 * along), (k, steps)
    # every row runs from one end of the face (azimuth 45°) to the other (135°), to within
    # the chart's cell (half the finer spacing)
    cell_deg = math.degrees(0.5 * min(along, across) / RADIUS_M)
    for k in np.unique(strip):
        t = plan.targets_W[strip == k]
        azimuth = np.degrees(np.arctan2(t[:, 1], t[:, 0]))
        assert sorted([azimuth[0], azimuth[-1]]) == pytest.approx([45.0, 135.0], abs=cell_deg)


def test_strips_are_flown_bottom_up_and_back_and_forth(cylinder_plan) -> None:
    _, plan = cylinder_plan
    strip = plan.photos.strip
    assert np.all(np.diff(strip) >= 0) and strip[0] == 0
    # across the face from left to right, facing it (it faces +y here: right is -x)
    across = -plan.targets_W[:, 0]
    directions = []
    for k in np.unique(strip):
        step = np.sign(np.diff(across[strip == k]))
        assert np.all(step == step[0])
        directions.append(step[0])
    assert directions[0] == 1.0
    assert all(a == -b for a, b in zip(directions[:-1], directions[1:], strict=True))
    # the path visits the photos in that order: each photo is a waypoint, in order
    np.testing.assert_array_equal(plan.waypoints_W[plan.photo_waypoint], plan.photos.positions_W)
    assert plan.photo_waypoint[0] == 0 and np.all(np.diff(plan.photo_waypoint) >= 1)
    assert plan.length_m >= np.linalg.norm(np.diff(plan.photos.positions_W, axis=0), axis=1).sum()


def test_an_overhang_is_looked_at_within_the_gimbals_range() -> None:
    lean = math.radians(40.0)  # 40° past vertical: the face's normal points 40° down
    up_the_face = 10.0 * np.array([0.0, -math.sin(lean), math.cos(lean)])
    face = Face.from_mesh(*plane(np.array([0.0, 0.0, 12.0]), np.array([20.0, 0, 0]), up_the_face))
    assert face.normals_W[0, 2] < -0.6
    plan = plan_survey(face, SurveyConfig(standoff_m=8.0))
    pitch = np.degrees(plan.photos.pitch_rad)
    assert np.all(pitch <= DEFAULT_CAMERA.gimbal_max_deg + 1e-9)
    assert plan.counts["pitch_clamped"] == len(plan.photos) and np.allclose(pitch, 30.0)
    # a clamped camera still looks at its target from the stand-off
    aim = plan.photos.positions_W + 8.0 * plan.photos.directions_W
    np.testing.assert_allclose(aim, plan.targets_W, atol=1e-9)
    assert np.all(np.abs(plan.distance_m - 8.0) < 1e-9)


def test_viewpoints_below_the_ground_are_raised_and_still_aimed() -> None:
    face = Face.from_mesh(*wall(0.0, 20.0, 0.0, 10.0))
    plan = plan_survey(face, SurveyConfig(standoff_m=6.0))
    lowest = FLOOR_M + RouteConfig().sample_m  # the floor, and the legs' sampling margin
    assert plan.counts["raised"] > 0 and plan.counts["dropped_below_ground"] == 0
    assert np.min(plan.photos.positions_W[:, 2]) >= lowest - 1e-9
    aim = plan.photos.positions_W + plan.distance_m[:, None] * plan.photos.directions_W
    np.testing.assert_allclose(aim, plan.targets_W, atol=1e-9)
    assert np.min(np.degrees(plan.photos.pitch_rad)) < -5.0  # looking down at the foot


@pytest.mark.parametrize(
    ("outer_y", "what"), [(-8.6, "moved"), (-12.0, "dropped_in_rock")], ids=["moved", "dropped"]
)
def test_viewpoints_in_the_rock_are_moved_out_or_dropped(outer_y: float, what: str) -> None:
    """A block of rock stands in front of a wall, across the viewpoint surface (y = −8, the
    stand-off): a thin one lets its viewpoints be moved out past it (within a quarter of
    the stand-off), a thick one does not."""
    lo, hi = [12.0, outer_y, 6.0], [18.0, -7.0, 11.0]
    verts, tris = merge(wall(0.0, 30.0, 2.0, 17.0), box(lo, hi))
    selection = select_face(verts, tris, min_slope_deg=60.0, part_gap_m=0.5)
    assert selection.face.area_m2 == pytest.approx(30 * 15, rel=1e-6)  # the wall, not the box
    rock = (selection.rock_vertices_W, selection.rock_triangles)
    plan = plan_survey(selection.face, SurveyConfig(standoff_m=8.0), rock)
    assert plan.counts[what] > 0
    p = plan.photos.positions_W
    assert np.all(box_distance(p, lo, hi) >= FLOOR_M - 1e-9)
    assert np.all(-p[:, 1] >= FLOOR_M)  # clear of the wall at y = 0
    path = sampled(plan.waypoints_W, 0.05)
    assert np.min(box_distance(path, lo, hi)) >= FLOOR_M - 0.05  # the planner's tolerance
    moved = plan.distance_m > 8.0 + 1e-9
    assert np.all(plan.distance_m[moved] <= 8.0 * 1.25 + 1e-9)
    if what == "moved":
        assert plan.counts["dropped_in_rock"] == 0 and np.count_nonzero(moved) > 0
    else:
        shadow = (p[:, 0] > lo[0]) & (p[:, 0] < hi[0]) & (p[:, 2] > lo[2]) & (p[:, 2] < hi[2])
        assert not np.any(shadow)  # nothing left where the block stands


def test_a_leg_through_the_rock_is_planned_around_it() -> None:
    lo, hi = [4.0, -5.0, 0.0], [6.0, -1.0, 8.0]
    rock = box(lo, hi)
    points = np.array([[0.0, -3.0, 4.0], [10.0, -3.0, 4.0], [12.0, -3.0, 4.0]])

    def distance(q):
        return box_distance(q, lo, hi)

    route = connect_photos(points, distance, *rock, RouteConfig())
    assert route.planned_legs == 1 and route.unreachable == 0
    np.testing.assert_array_equal(route.kept, [0, 1, 2])
    assert len(route.waypoints_W) > 3
    assert np.min(distance(sampled(route.waypoints_W, 0.02))) >= FLOOR_M - 0.05
    np.testing.assert_array_equal(route.waypoints_W[route.photo_waypoint], points)


def test_a_photo_no_leg_reaches_is_dropped() -> None:
    """A wall wider and taller than the planner may go around (its margin) stands between
    the first photo and the second; the third is beside the first."""
    lo, hi = [-50.0, -0.5, 0.0], [50.0, 0.5, 50.0]
    points = np.array([[0.0, -3.0, 4.0], [0.0, 3.0, 4.0], [1.0, -3.0, 4.0]])
    config = RouteConfig(margin_m=2.0, max_checks=2000)
    route = connect_photos(points, lambda q: box_distance(q, lo, hi), *box(lo, hi), config)
    assert route.unreachable == 1 and route.planned_legs == 0
    np.testing.assert_array_equal(route.kept, [0, 2])
    np.testing.assert_array_equal(route.waypoints_W, points[[0, 2]])


def test_the_standoff_follows_from_the_gsd_and_unreachable_ones_are_refused() -> None:
    config = SurveyConfig(gsd_m=0.005)
    # seen head-on at 0.005 * cos 45° from the stand-off: 0.005 where the rock turns 45° away
    assert config.standoff == pytest.approx(0.005 * DEFAULT_CAMERA.focal_px * math.sqrt(0.5))
    assert config.gsd == pytest.approx(0.005)
    assert SurveyConfig(gsd_m=0.005, design_incidence_deg=0.0).standoff == pytest.approx(18.24)
    given = SurveyConfig(standoff_m=10.0)
    assert given.gsd == pytest.approx(10.0 / DEFAULT_CAMERA.focal_px / math.sqrt(0.5))
    with pytest.raises(SurveyError, match=r"a GSD of 5 cm needs a stand-off of 129\.0 m.*1–30 m"):
        SurveyConfig(gsd_m=0.05)
    with pytest.raises(SurveyError, match="either a GSD or a stand-off"):
        SurveyConfig(gsd_m=0.005, standoff_m=10.0)
    with pytest.raises(SurveyError, match="inside the clearance floor"):
        SurveyConfig(standoff_m=1.5, vehicle_radius_m=1.0, min_clearance_m=1.0)
    with pytest.raises(SurveyError, match="front_overlap"):
        SurveyConfig(standoff_m=10.0, front_overlap=0.99)


def test_a_face_that_needs_more_photos_than_a_mission_holds_is_refused() -> None:
    face = Face.from_mesh(*wall(0.0, 900.0, 0.0, 200.0, step_m=50.0))
    with pytest.raises(SurveyError, match=r"needs about \d+ photos.*10000 waypoints"):
        plan_survey(face, SurveyConfig(standoff_m=2.0))


def test_the_trier_slope_is_planned_clear_of_the_rock(shared_data) -> None:
    from outcrop.planning.mesh_io import MeshDistance
    from outcrop.planning.survey_face import load_face

    path = shared_data / "outcrop_trier" / "terrain_without_rock.obj"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    selection = load_face(path)
    rock = (selection.rock_vertices_W, selection.rock_triangles)
    plan = plan_survey(selection.face, SurveyConfig(gsd_m=0.005), rock)
    print(f"Trier: {len(plan.photos)} photos planned in {plan.planning_s:.2f} s: {plan.summary()}")
    assert len(plan.photos) > 200 and plan.strips == "rows"
    d = MeshDistance(*rock).signed_distance(plan.photos.positions_W)
    assert np.min(d) >= FLOOR_M
    pitch = np.degrees(plan.photos.pitch_rad)
    assert np.all((pitch >= -90.0 - 1e-9) & (pitch <= 30.0 + 1e-9))
    assert np.all(np.diff(plan.photos.strip) >= 0)
