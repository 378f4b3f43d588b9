"""A survey as a QGroundControl plan (``survey.plan``), for a pilot who flies it with PX4's
mission mode.

The plan is in the format :mod:`outcrop.flight.qgc_plan` reads and writes (QGroundControl's
"Plan File Format"), on the globe: world ENU [m] is placed about a geodetic ``origin`` (the
point at world (0, 0, 0)) as PX4 places its local frame (:mod:`outcrop.flight.geodetic`),
and altitudes are above mean sea level (MAV_FRAME_GLOBAL, QGroundControl's "AMSL" altitude
mode), so that the photo points stay where the rock is whatever the take-off place.  Items,
numbered from 1 as QGroundControl shows them:

1. MAV_CMD_NAV_TAKEOFF (22) towards the first photo point (PX4 climbs to its take-off
   altitude, then flies straight there: take off where that line is clear of the rock);
2. MAV_CMD_DO_CHANGE_SPEED (178): the cruise speed;
3. for each waypoint of the path — a photo point, or a point of a detour around the rock:

   - before a photo point, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000): the gimbal's pitch
     [deg, + up] against the horizon (flags GIMBAL_MANAGER_FLAGS_PITCH_LOCK), yaw 0 (with
     the vehicle), so that it turns on the way there;
   - MAV_CMD_NAV_WAYPOINT (16): at a photo point it holds ``photo_stop_s`` [s] at the
     photo's heading (param 4, degrees clockwise from north), elsewhere it passes at PX4's
     own heading;
   - after a photo point, MAV_CMD_IMAGE_START_CAPTURE (2000): one image (param 3 = 1) from
     every camera (param 1 = 0), numbered from 1 (param 4).

PX4's multicopter mission mode supports all of these (PX4 user guide, "Mission Mode (MC)",
its list of mission commands).  The mission ends at the last photo point, where PX4 holds:
the pilot flies it home (PX4's return climbs first, which under an overhang is not safe).
``outcrop fly`` flies ``survey.json``, not this plan (its plan reader refuses camera and
gimbal items and headings).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from outcrop.flight.geodetic import enu2lat_lon_alt
from outcrop.flight.ned import yaw_enu_rad2ned_deg
from outcrop.flight.qgc_plan import (
    DO_CHANGE_SPEED,
    FRAME_MISSION,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    plan_document,
)
from outcrop.flight.vehicle import GeodeticPoint

__all__ = ["DEFAULT_ORIGIN", "DO_GIMBAL_MANAGER_PITCHYAW", "IMAGE_START_CAPTURE",
           "survey_plan_json"]  # fmt: skip

DO_GIMBAL_MANAGER_PITCHYAW, IMAGE_START_CAPTURE = 1000, 2000
FRAME_GLOBAL = 0  # MAV_FRAME_GLOBAL: altitude above mean sea level
_ALTITUDE_MODE_AMSL = 2  # QGroundControl's AltitudeModeAbsolute
_PITCH_LOCK = 8  # GIMBAL_MANAGER_FLAGS_PITCH_LOCK: pitch against the horizon

DEFAULT_ORIGIN = GeodeticPoint(47.397742, 8.545594, 488.0)
"""Where world (0, 0, 0) is put without ``--origin``: PX4 SITL's default home (Zürich), so
that the plan opens in QGroundControl and flies in simulation as it is."""


def survey_plan_json(
    waypoints_W: ArrayLike,
    photo_waypoint: ArrayLike,
    yaw_rad: ArrayLike,
    pitch_rad: ArrayLike,
    origin: GeodeticPoint,
    cruise_speed_m_s: float,
    photo_stop_s: float,
) -> dict[str, Any]:
    """The QGroundControl plan of a survey path (module docstring).

    Parameters
    ----------
    waypoints_W : array-like, (K, 3) float64 [m, world ENU], K >= 1
    photo_waypoint : array-like, (N,) int
        The waypoint index of each photo, increasing.
    yaw_rad, pitch_rad : array-like, (N,) float64
        Each photo's vehicle yaw (ENU) and gimbal pitch (0 level, + up) [rad].
    origin : GeodeticPoint
        Where world (0, 0, 0) is on the globe (``plannedHomePosition`` too).
    cruise_speed_m_s : float
        In (0, 10] [m/s].
    photo_stop_s : float
        Hold at each photo point [s], >= 0.
    """
    points = np.asarray(waypoints_W, dtype=np.float64)
    at = np.asarray(photo_waypoint, dtype=np.int64).reshape(-1)
    yaw = np.asarray(yaw_rad, dtype=np.float64).reshape(-1)
    pitch = np.asarray(pitch_rad, dtype=np.float64).reshape(-1)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"waypoints_W: expected shape (K, 3), K >= 1, got {points.shape}")
    if not (len(at) == len(yaw) == len(pitch)):
        raise ValueError(f"photo_waypoint, yaw_rad, pitch_rad: lengths {len(at)}, {len(yaw)}, "
                         f"{len(pitch)} differ")  # fmt: skip
    if len(at) and (at.min() < 0 or at.max() >= len(points) or np.any(np.diff(at) <= 0)):
        raise ValueError("photo_waypoint: expected increasing indices into waypoints_W")
    if not (math.isfinite(cruise_speed_m_s) and 0.0 < cruise_speed_m_s <= 10.0):
        raise ValueError(f"cruise_speed_m_s must be in (0, 10], got {cruise_speed_m_s!r}")
    if not (math.isfinite(photo_stop_s) and photo_stop_s >= 0.0):
        raise ValueError(f"photo_stop_s must be >= 0, got {photo_stop_s!r}")
    lla = enu2lat_lon_alt(points, origin)
    photo_of = {int(k): i for i, k in enumerate(at.tolist())}
    items: list[dict[str, Any]] = []

    def add(command: int, params: list[float | None], alt_m: float | None = None) -> None:
        item: dict[str, Any] = {"autoContinue": True, "command": command,
                                "doJumpId": len(items) + 1,
                                "frame": FRAME_MISSION if alt_m is None else FRAME_GLOBAL,
                                "params": params, "type": "SimpleItem"}  # fmt: skip
        if alt_m is not None:
            item.update(AltitudeMode=_ALTITUDE_MODE_AMSL, Altitude=alt_m, AMSLAltAboveTerrain=None)
        items.append(item)

    lat0, lon0, alt0 = (float(v) for v in lla[0])
    add(NAV_TAKEOFF, [0.0, 0.0, 0.0, None, lat0, lon0, alt0], alt0)
    add(DO_CHANGE_SPEED, [1.0, cruise_speed_m_s, -1.0, 0.0, 0, 0, 0])
    for k, (lat, lon, alt) in enumerate(lla.tolist()):
        photo = photo_of.get(k)
        if photo is None:
            add(NAV_WAYPOINT, [0.0, 0.0, 0.0, None, lat, lon, alt], alt)
            continue
        add(DO_GIMBAL_MANAGER_PITCHYAW,
            [round(math.degrees(pitch[photo]), 3), 0.0, None, None, _PITCH_LOCK, 0, 0])  # fmt: skip
        heading = round(float(yaw_enu_rad2ned_deg(float(yaw[photo]))) % 360.0, 3)
        add(NAV_WAYPOINT, [photo_stop_s, 0.0, 0.0, heading, lat, lon, alt], alt)
        add(IMAGE_START_CAPTURE, [0, 0, 1, photo + 1, 0, 0, None])
    return plan_document(items, origin, cruise_speed_m_s, _ALTITUDE_MODE_AMSL)
