"""The photo points of a survey mission: the ``survey`` key of a mission file.

``outcrop survey`` writes ``survey.json``, a mission (:mod:`outcrop.flight.mission`) whose
``waypoints`` are the survey path and whose ``survey`` key says where the photos are taken
(world ENU metres, angles in degrees)::

    "survey": {
      "photos": [{"waypoint": 0, "position": [x, y, z], "yaw_deg": 90.0,
                  "pitch_deg": -5.0, "strip": 0, "target": [x, y, z]}, ...],
      "camera": {"image_px": [5472, 3648], "fov_deg": [73.7, 53.1],
                 "gimbal_pitch_deg": [-90, 30]},
      "standoff_m": 18.2, "gsd_cm": 0.5, "overlap_pct": [80, 70], "strips": "rows",
      "photo_stop_s": 2.0, "face": "terrain.obj", "summary": {...}
    }

- ``photos`` (required): in the order they are taken; ``waypoint`` is the index of the
  waypoint the photo is taken at, and ``position`` must be that waypoint; ``yaw_deg`` is
  the vehicle's yaw (ENU, counter-clockwise from east), ``pitch_deg`` the gimbal's (0 level,
  positive up, within the camera's range), ``target`` where on the face it looks;
- ``camera`` (required): image size, field of view and gimbal range (as a camera file);
- ``standoff_m``, ``gsd_cm`` (required): the planned stand-off [m] and its head-on ground
  sample distance [cm/pixel]; ``overlap_pct``: front and side overlap [%];
- ``strips``, ``photo_stop_s``, ``face`` and ``summary`` (the planner's numbers, kept as
  they are) are optional.

Unknown keys, missing keys and values of the wrong kind are a ValueError naming the key
(the mission loader reports it as a MissionError).  ``outcrop fly --mission`` flies the
waypoints; triggering the camera at the photo points is a later step (issue 14, item 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop.planning.survey_camera import Camera
from outcrop.planning.survey_types import SurveyPhotos

__all__ = ["SurveyPoints", "survey_from_dict", "survey_to_dict"]

_KEYS = {"photos", "camera", "standoff_m", "gsd_cm", "overlap_pct", "strips", "photo_stop_s",
         "face", "summary"}  # fmt: skip
_REQUIRED = ("photos", "camera", "standoff_m", "gsd_cm")
_PHOTO_KEYS = {"waypoint", "position", "yaw_deg", "pitch_deg", "strip", "target"}
_CAMERA_KEYS = {"image_px", "fov_deg", "gimbal_pitch_deg"}
_POSITION_TOLERANCE_M = 1e-3


@dataclass(frozen=True)
class SurveyPoints:
    """Where a survey mission takes its photos.

    Attributes
    ----------
    photos : SurveyPhotos
        Camera centres [m, world ENU], yaw and gimbal pitch [rad], strip.
    waypoint : (N,) int64
        The mission waypoint each photo is taken at.
    targets_W : (N, 3) float64 [m]
        Where on the face each photo looks.
    camera : Camera
    standoff_m, gsd_m : float
        Planned stand-off [m] and its head-on GSD [m/pixel].
    overlap : (float, float)
        Front and side overlap, fractions.
    strips : str or None
    photo_stop_s : float or None
    face : str or None
        The face file the survey was planned on.
    summary : dict
        The planner's numbers, as written.
    """

    photos: SurveyPhotos
    waypoint: NDArray[np.int64]
    targets_W: NDArray[np.float64]
    camera: Camera
    standoff_m: float
    gsd_m: float
    overlap: tuple[float, float] = (0.8, 0.7)
    strips: str | None = None
    photo_stop_s: float | None = None
    face: str | None = None
    summary: dict[str, Any] = field(default_factory=dict)


def survey_from_dict(data: Any, waypoints_W: NDArray[np.float64]) -> SurveyPoints:
    """The ``survey`` key of a mission whose waypoints are ``waypoints_W`` (K, 3) [m]."""
    _check_keys(data, _KEYS, "")
    for key in _REQUIRED:
        if key not in data:
            raise ValueError(f"missing key {key!r}")
    raw = data["photos"]
    if not isinstance(raw, list) or not raw:
        raise ValueError("photos: expected a list of one or more photos")
    n = len(raw)
    position, target = np.zeros((n, 3)), np.zeros((n, 3))
    yaw, pitch = np.zeros(n), np.zeros(n)
    strip, waypoint = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    camera = _camera(data["camera"])
    lo, hi = camera.gimbal_min_deg, camera.gimbal_max_deg
    for i, photo in enumerate(raw):
        where = f"photos[{i}]"
        _check_keys(photo, _PHOTO_KEYS, where)
        for key in sorted(_PHOTO_KEYS):
            if key not in photo:
                raise ValueError(f"{where}: missing key {key!r}")
        wp, k = photo["waypoint"], photo["strip"]
        if not (_is_int(wp) and 0 <= wp < len(waypoints_W)):
            raise ValueError(f"{where}.waypoint: expected an index in [0, {len(waypoints_W)}), "
                             f"got {wp!r}")  # fmt: skip
        if not (_is_int(k) and k >= -1):
            raise ValueError(f"{where}.strip: expected an integer >= -1, got {k!r}")
        position[i] = _point(photo["position"], f"{where}.position")
        target[i] = _point(photo["target"], f"{where}.target")
        yaw[i] = _number(photo["yaw_deg"], f"{where}.yaw_deg")
        pitch[i] = _number(photo["pitch_deg"], f"{where}.pitch_deg")
        if not (lo - 1e-6 <= pitch[i] <= hi + 1e-6):
            raise ValueError(f"{where}.pitch_deg: {pitch[i]:g} is outside the gimbal's range "
                             f"[{lo:g}, {hi:g}]")  # fmt: skip
        gap = float(np.linalg.norm(position[i] - waypoints_W[int(wp)]))
        if gap > _POSITION_TOLERANCE_M:
            raise ValueError(f"{where}.position is {gap:.3f} m from waypoint {wp}, where the "
                             "photo is taken")  # fmt: skip
        strip[i], waypoint[i] = int(k), int(wp)
    if np.any(np.diff(waypoint) <= 0):
        raise ValueError("photos: their waypoints must increase (photos in flying order)")
    overlap = _overlap(data.get("overlap_pct", [80, 70]))
    strips = data.get("strips")
    if strips is not None and strips not in ("rows", "columns"):
        raise ValueError(f"strips: expected 'rows' or 'columns', got {strips!r}")
    stop = data.get("photo_stop_s")
    if stop is not None and not (_number(stop, "photo_stop_s") >= 0):
        raise ValueError(f"photo_stop_s: expected a number >= 0, got {stop!r}")
    face = data.get("face")
    if face is not None and not isinstance(face, str):
        raise ValueError(f"face: expected a file name, got {face!r}")
    summary = data.get("summary", {})
    if not isinstance(summary, dict):
        raise ValueError(f"summary: expected an object, got {summary!r:.60}")
    standoff, gsd_cm = _number(data["standoff_m"], "standoff_m"), _number(data["gsd_cm"], "gsd_cm")
    if not (standoff > 0 and gsd_cm > 0):
        raise ValueError(f"standoff_m, gsd_cm: expected numbers > 0, got {standoff}, {gsd_cm}")
    photos = SurveyPhotos(position, np.radians(yaw), np.radians(pitch), strip)
    stop_s = None if stop is None else float(stop)
    return SurveyPoints(photos, waypoint, target, camera, standoff, gsd_cm / 100.0, overlap,
                        strips, stop_s, face, dict(summary))  # fmt: skip


def survey_to_dict(points: SurveyPoints, decimals: int = 4) -> dict[str, Any]:
    """The ``survey`` key for ``points`` (positions rounded to ``decimals``, as the
    waypoints must be)."""
    p = points.photos
    cam = points.camera
    out: dict[str, Any] = {
        "photos": [
            {
                "waypoint": int(points.waypoint[i]),
                "position": [round(float(v), decimals) for v in p.positions_W[i]],
                "yaw_deg": round(math.degrees(float(p.yaw_rad[i])), 3),
                "pitch_deg": round(math.degrees(float(p.pitch_rad[i])), 3),
                "strip": int(p.strip[i]),
                "target": [round(float(v), decimals) for v in points.targets_W[i]],
            }
            for i in range(len(p))
        ],  # fmt: skip
        "camera": {
            "image_px": [cam.width_px, cam.height_px],
            "fov_deg": [cam.fov_h_deg, cam.fov_v_deg],
            "gimbal_pitch_deg": [cam.gimbal_min_deg, cam.gimbal_max_deg],
        },  # fmt: skip
        "standoff_m": points.standoff_m,
        "gsd_cm": points.gsd_m * 100.0,
        "overlap_pct": [round(points.overlap[0] * 100.0, 6), round(points.overlap[1] * 100.0, 6)],
    }
    for key, value in (("strips", points.strips), ("photo_stop_s", points.photo_stop_s),
                       ("face", points.face)):  # fmt: skip
        if value is not None:
            out[key] = value
    if points.summary:
        out["summary"] = points.summary
    return out


def _camera(data: Any) -> Camera:
    _check_keys(data, _CAMERA_KEYS, "camera")
    for key in sorted(_CAMERA_KEYS):
        if key not in data:
            raise ValueError(f"camera: missing key {key!r}")
    size = data["image_px"]
    if not (isinstance(size, list) and len(size) == 2 and all(_is_int(v) for v in size)):
        raise ValueError(f"camera.image_px: expected two integers, got {size!r}")
    fov = [_number(v, "camera.fov_deg") for v in _pair(data["fov_deg"], "camera.fov_deg")]
    gimbal = [_number(v, "camera.gimbal_pitch_deg")
              for v in _pair(data["gimbal_pitch_deg"], "camera.gimbal_pitch_deg")]  # fmt: skip
    try:
        return Camera(int(size[0]), int(size[1]), fov[0], fov[1], gimbal[0], gimbal[1])
    except ValueError as exc:
        raise ValueError(f"camera.{exc}") from None


def _overlap(value: Any) -> tuple[float, float]:
    front, side = (_number(v, "overlap_pct") for v in _pair(value, "overlap_pct"))
    if not (0 <= front < 100 and 0 <= side < 100):
        raise ValueError(f"overlap_pct: expected two percentages in [0, 100), got {value!r}")
    return front / 100.0, side / 100.0


def _pair(value: Any, key: str) -> list[Any]:
    if not (isinstance(value, list) and len(value) == 2):
        raise ValueError(f"{key}: expected two numbers, got {value!r}")
    return value


def _point(value: Any, key: str) -> NDArray[np.float64]:
    if not (isinstance(value, list) and len(value) == 3):
        raise ValueError(f"{key}: expected [x, y, z], got {value!r}")
    return np.array([_number(v, key) for v in value])


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{key}: expected a finite number, got {value!r}")
    return float(value)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_keys(value: Any, keys: set[str], where: str) -> None:
    prefix = f"{where}: " if where else ""
    if not isinstance(value, dict):
        raise ValueError(f"{prefix}expected an object, got {value!r:.60}")
    unknown = sorted(set(value) - keys)
    if unknown:
        raise ValueError(f"{prefix}unknown key {unknown[0]!r} (known: {', '.join(sorted(keys))})")
