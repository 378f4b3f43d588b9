"""The dataset directory format as its reader and writer share it: sensor.json, the marker.

:class:`DatasetSensor` is the contents of sensor.json (:func:`read_sensor_json` reads and
validates it, :func:`check_rigid` its ``cam2body``); ``INCOMPLETE_MARKER`` names the file
present while a recording is being written; :class:`DatasetError` says that a dataset cannot
be read at all.  The reader, with the directory layout, is :mod:`outcrop.perception.dataset`; the
writer is :mod:`outcrop.perception.dataset_writer`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from outcrop.perception.frame import Intrinsics, SensorModel

__all__ = [
    "INCOMPLETE_MARKER",
    "DatasetError",
    "DatasetSensor",
    "check_rigid",
    "read_sensor_json",
]

INCOMPLETE_MARKER = "INCOMPLETE"
_REQUIRED_KEYS = (
    "model", "width", "height", "fx", "fy", "cx", "cy",
    "depth_units_per_m", "min_range_m", "max_range_m", "depth_is_radial",
)  # fmt: skip
_OPTIONAL_KEYS = ("cam2body",)


class DatasetError(ValueError):
    """The dataset cannot be read at all; the message is a one-line reason."""


@dataclass(frozen=True, eq=False)
class DatasetSensor:
    """The contents of sensor.json.

    Attributes
    ----------
    model : SensorModel
        Name (``"realsense-d435"``, ``"kinect-v1"``, ...), intrinsics, range limits [m] and
        whether the PNG values are distances along the ray.
    depth_units_per_m : float
        PNG value of one metre (TUM 5000, outcrop 1000).
    cam2body : (4, 4) float64 or None
        Pose of the camera (optical frame) in the body frame (FLU), when recorded.
    """

    model: SensorModel
    depth_units_per_m: float
    cam2body: NDArray[np.float64] | None = None

    def to_json(self) -> dict[str, object]:
        """The sensor.json object."""
        m, intr = self.model, self.model.intrinsics
        out: dict[str, object] = {
            "model": m.name, "width": intr.width, "height": intr.height,
            "fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy,
            "depth_units_per_m": self.depth_units_per_m,
            "min_range_m": m.min_range_m, "max_range_m": m.max_range_m,
            "depth_is_radial": m.depth_is_radial,
        }  # fmt: skip
        if self.cam2body is not None:
            out["cam2body"] = np.asarray(self.cam2body).tolist()
        return out


def read_sensor_json(path: str | Path) -> DatasetSensor:
    """Read and validate sensor.json; DatasetError naming the bad or unknown key."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: sensor.json is missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(raw, dict):
        raise DatasetError(f"{path}: must hold a JSON object, got {type(raw).__name__}")
    for key in raw:
        if key not in _REQUIRED_KEYS + _OPTIONAL_KEYS:
            raise DatasetError(f"{path}: unknown key {key!r}")
    for key in _REQUIRED_KEYS:
        if key not in raw:
            raise DatasetError(f"{path}: missing key {key!r}")

    def number(key: str, integer: bool = False) -> float:
        v = raw[key]
        ok = isinstance(v, int) if integer else isinstance(v, int | float)
        if isinstance(v, bool) or not ok or not math.isfinite(v):
            kind = "an integer" if integer else "a finite number"
            raise DatasetError(f"{path}: {key!r} must be {kind}, got {v!r}")
        return v

    if not isinstance(raw["model"], str) or not raw["model"]:
        raise DatasetError(f"{path}: 'model' must be a non-empty string, got {raw['model']!r}")
    if not isinstance(raw["depth_is_radial"], bool):
        raise DatasetError(
            f"{path}: 'depth_is_radial' must be true or false, got {raw['depth_is_radial']!r}"
        )
    units = number("depth_units_per_m")
    if units <= 0:
        raise DatasetError(f"{path}: 'depth_units_per_m' must be > 0, got {units!r}")
    try:
        intr = Intrinsics(
            int(number("width", True)),
            int(number("height", True)),
            number("fx"),
            number("fy"),
            number("cx"),
            number("cy"),
        )
        model = SensorModel(
            raw["model"], intr, number("min_range_m"), number("max_range_m"), raw["depth_is_radial"]
        )
    except ValueError as exc:
        if isinstance(exc, DatasetError):
            raise
        raise DatasetError(f"{path}: {exc}") from None
    cam2body = None
    if "cam2body" in raw:
        cam2body = check_rigid(raw["cam2body"], f"{path}: 'cam2body'")
    return DatasetSensor(model, float(units), cam2body)


def check_rigid(value: object, what: str) -> NDArray[np.float64]:
    """``value`` as a (4, 4) float64 rigid transform, or DatasetError starting with ``what``."""
    try:
        m = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DatasetError(f"{what} must be a 4x4 matrix of numbers") from None
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise DatasetError(f"{what} must be a finite 4x4 matrix, got shape {m.shape}")
    rot = m[:3, :3]
    if (
        not np.allclose(m[3], [0, 0, 0, 1])
        or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6)
        or np.linalg.det(rot) < 0
    ):
        raise DatasetError(f"{what} must be a rigid transform (rotation, translation, 0 0 0 1)")
    return m
