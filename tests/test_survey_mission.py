"""A survey as a mission (``survey.json``: the ``survey`` key, strictly read and kept on the
Mission) and as a QGroundControl plan (``survey.plan``: waypoints with headings and holds,
gimbal pitch and image capture, on the globe about an origin)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from outcrop.flight.geodetic import lat_lon_alt2enu
from outcrop.flight.mission import MissionError, mission_from_dict
from outcrop.flight.qgc_plan import NAV_TAKEOFF, NAV_WAYPOINT
from outcrop.flight.qgc_survey import (
    DO_GIMBAL_MANAGER_PITCHYAW,
    IMAGE_START_CAPTURE,
    survey_plan_json,
)
from outcrop.flight.survey_mission import SurveyPoints, survey_to_dict
from outcrop.flight.vehicle import GeodeticPoint
from outcrop.planning.survey_camera import DEFAULT_CAMERA
from outcrop.planning.survey_types import SurveyPhotos

WAYPOINTS = np.array([[0.0, -8.0, 3.0], [2.0, -8.5, 3.2], [4.0, -8.0, 3.0], [4.0, -8.0, 6.0]])
AT = np.array([0, 2, 3])  # waypoint 1 is a detour


def _points() -> SurveyPoints:
    photos = SurveyPhotos(WAYPOINTS[AT], np.radians([90.0, 90.0, 100.0]),
                          np.radians([0.0, -10.0, 20.0]), np.array([0, 0, 1]))  # fmt: skip
    targets = WAYPOINTS[AT] + [0.0, 8.0, 0.0]
    return SurveyPoints(photos, AT, targets, DEFAULT_CAMERA, 8.0, DEFAULT_CAMERA.gsd_m(8.0),
                        (0.8, 0.7), "rows", 2.0, "face.ply", {"photos": 3})  # fmt: skip


def _mission_dict() -> dict:
    return {"waypoints": WAYPOINTS.tolist(), "cruise_speed_m_s": 1.5, "clearance_m": 0.5,
            "min_clearance_m": 0.5, "survey": survey_to_dict(_points())}  # fmt: skip


def test_a_survey_mission_keeps_its_photo_points() -> None:
    mission = mission_from_dict(_mission_dict())
    np.testing.assert_allclose(mission.waypoints_W, WAYPOINTS)
    survey = mission.survey
    assert survey is not None
    np.testing.assert_array_equal(survey.waypoint, AT)
    np.testing.assert_allclose(survey.photos.positions_W, WAYPOINTS[AT], atol=1e-4)
    np.testing.assert_allclose(np.degrees(survey.photos.pitch_rad), [0.0, -10.0, 20.0])
    np.testing.assert_array_equal(survey.photos.strip, [0, 0, 1])
    assert survey.camera.width_px == DEFAULT_CAMERA.width_px
    assert survey.camera.fov_h_deg == pytest.approx(DEFAULT_CAMERA.fov_h_deg)
    assert survey.gsd_m == pytest.approx(DEFAULT_CAMERA.gsd_m(8.0))
    assert survey.overlap == pytest.approx((0.8, 0.7)) and survey.summary == {"photos": 3}
    assert mission_from_dict({"waypoints": WAYPOINTS.tolist()}).survey is None


def _edit(path: str, value):
    data = _mission_dict()
    keys = path.split(".")
    at = data
    for key in keys[:-1]:
        at = at[int(key)] if key.isdigit() else at[key]
    if value is KeyError:
        del at[keys[-1]]
    else:
        at[keys[-1]] = value
    return data


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_edit("survey.lens", 1), r"survey: unknown key 'lens'"),
        (_edit("survey.photos.0.roll_deg", 0.0), r"survey: photos\[0\]: unknown key 'roll_deg'"),
        (_edit("survey.photos.1.yaw_deg", KeyError), r"photos\[1\]: missing key 'yaw_deg'"),
        (_edit("survey.camera", KeyError), "survey: missing key 'camera'"),
        (_edit("survey.photos.1.waypoint", 9), r"photos\[1\]\.waypoint: expected an index in"),
        (_edit("survey.photos.1.position", [2.0, -8.5, 3.0]), r"is 2\.062 m from waypoint 2"),
        (_edit("survey.photos.2.pitch_deg", 45.0), r"45 is outside the gimbal's range \[-90, 30\]"),
        (_edit("survey.photos.0.strip", True), r"photos\[0\]\.strip: expected an integer"),
        (_edit("survey.photos", []), "photos: expected a list of one or more"),
        (_edit("survey.camera.fov_deg", [0.5, 50.0]), "camera.fov_h_deg"),
        (_edit("survey.overlap_pct", [100, 70]), "overlap_pct: expected two percentages"),
        (_edit("survey.gsd_cm", -1), "expected numbers > 0"),
        (_edit("survey.strips", "diagonal"), "strips: expected 'rows' or 'columns'"),
    ],
)
def test_a_survey_that_does_not_fit_its_mission_is_refused(data: dict, message: str) -> None:
    with pytest.raises(MissionError, match=message) as caught:
        mission_from_dict(data)
    assert "\n" not in str(caught.value)


def test_photos_out_of_order_or_on_the_globe_are_refused() -> None:
    data = _mission_dict()
    photos = data["survey"]["photos"]
    photos[0], photos[1] = copy.deepcopy(photos[1]), copy.deepcopy(photos[0])
    with pytest.raises(MissionError, match="waypoints must increase"):
        mission_from_dict(data)
    on_globe = _mission_dict()
    del on_globe["waypoints"]
    on_globe["waypoints_lla"] = [[47.0, 8.0, 10.0]]
    with pytest.raises(MissionError, match="survey: goes with waypoints"):
        mission_from_dict(on_globe)


ORIGIN = GeodeticPoint(-25.34436, 131.037, 520.0)


def test_the_qgc_plan_holds_gimbal_heading_and_capture_at_each_photo() -> None:
    p = _points().photos
    plan = survey_plan_json(WAYPOINTS, AT, p.yaw_rad, p.pitch_rad, ORIGIN, 1.5, 2.0)
    items = plan["mission"]["items"]
    commands = [item["command"] for item in items]
    photo = [DO_GIMBAL_MANAGER_PITCHYAW, NAV_WAYPOINT, IMAGE_START_CAPTURE]
    assert commands == [NAV_TAKEOFF, 178, *photo, NAV_WAYPOINT, *photo, *photo]
    assert [item["doJumpId"] for item in items] == list(range(1, len(items) + 1))
    waypoints = [item for item in items if item["command"] == NAV_WAYPOINT]
    lla = np.array([item["params"][4:7] for item in waypoints])
    np.testing.assert_allclose(lat_lon_alt2enu(lla, ORIGIN), WAYPOINTS, atol=1e-6)
    assert all(item["frame"] == 0 and item["AltitudeMode"] == 2 for item in waypoints)
    holds = [item["params"][0] for item in waypoints]
    headings = [item["params"][3] for item in waypoints]
    assert holds == [2.0, 0.0, 2.0, 2.0]
    assert headings[0] == pytest.approx(0.0) and headings[3] == pytest.approx(350.0)
    assert headings[1] is None  # a detour: PX4's own heading
    gimbal = [item["params"] for item in items if item["command"] == DO_GIMBAL_MANAGER_PITCHYAW]
    assert [g[0] for g in gimbal] == pytest.approx([0.0, -10.0, 20.0])
    assert all(g[4] == 8 for g in gimbal)  # pitch locked to the horizon
    capture = [item["params"] for item in items if item["command"] == IMAGE_START_CAPTURE]
    assert [c[2] for c in capture] == [1, 1, 1] and [c[3] for c in capture] == [1, 2, 3]
    assert plan["mission"]["plannedHomePosition"] == [ORIGIN.lat_deg, ORIGIN.lon_deg, 520.0]
    takeoff = items[0]["params"]
    assert takeoff[4:7] == pytest.approx(lla[0].tolist())
    assert not math.isnan(takeoff[6])


def test_a_qgc_plan_refuses_photos_that_are_not_waypoints() -> None:
    p = _points().photos
    with pytest.raises(ValueError, match="increasing indices"):
        survey_plan_json(WAYPOINTS, [0, 5, 6], p.yaw_rad, p.pitch_rad, ORIGIN, 1.5, 2.0)
    with pytest.raises(ValueError, match="cruise_speed_m_s"):
        survey_plan_json(WAYPOINTS, AT, p.yaw_rad, p.pitch_rad, ORIGIN, 0.0, 2.0)
