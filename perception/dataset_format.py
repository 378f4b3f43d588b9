"""The dataset directory format as its reader and writer share it: sensor.json, the marker.

:class:`DatasetSensor` is the contents of sensor.json (:func:`read_sensor_json` reads it,
:func:`parse_sensor_json` validates it, :func:`check_rigid` its ``cam2body``);
``INCOMPLETE_MARKER`` names the file present while a recording is being written;
:class:`DatasetError` says that a dataset cannot be read at all.  The reader, with the
directory layout, is :mod:`outcrop.perception.dataset`; the writer is
:mod:`outcrop.perception.dataset_writer`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from outcrop.perception.frame import Intrinsics, SensorModel
from outcrop.strict_json import JsonInputError, read_json

__all__ = [
    "INCOMPLETE_MARKER",
    "MAX_IMAGE_PIXELS",
    "MAX_IMAGE_SIDE",
    "MAX_SENSOR_JSON_BYTES",
    "DatasetError",
    "DatasetSensor",
    "check_rigid",
    "parse_sensor_json",
    "read_sensor_json",
]

INCOMPLETE_MARKER = "INCOMPLETE"
MAX_RANGE_M = 1000.0
"""Longest sensor range a dataset may give [m] (rays are cast that far into the map)."""
MAX_SENSOR_JSON_BYTES = 1_000_000
"""Largest sensor.json read [bytes] (outcrop writes ~300)."""
MAX_IMAGE_SIDE = 8192
"""Widest and highest depth image read [pixels] (a RealSense D435 gives 1280 x 720)."""
MAX_IMAGE_PIXELS = 1 << 24
"""Most pixels in a depth image read (16.8 M: 4096 x 4096, 8192 x 2048)."""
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
    """Read and validate sensor.json; DatasetError naming the bad or unknown key.

    The JSON is read strictly (:func:`outcrop.strict_json.read_json`: no NaN / Infinity, no
    duplicate keys, at most :data:`MAX_SENSOR_JSON_BYTES`); see :func:`parse_sensor_json`
    for what it must hold.
    """
    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: sensor.json is missing")
    if not path.is_file():
        raise DatasetError(f"{path}: sensor.json is not a regular file")
    try:
        raw = read_json(path, MAX_SENSOR_JSON_BYTES, "sensor.json")
    except JsonInputError as exc:
        raise DatasetError(str(exc)) from None
    except ValueError:  # Python's int() refuses integers of more than 4300 digits
        raise DatasetError(f"{path}: invalid JSON: an integer too long to read") from None
    return parse_sensor_json(raw, path)


def parse_sensor_json(raw: object, path: str | Path) -> DatasetSensor:
    """Validate the sensor.json value ``raw`` (as read from ``path``, named in messages).

    Every key of :class:`DatasetSensor.to_json` is required (``cam2body`` optional), no
    other is allowed; the image may be at most :data:`MAX_IMAGE_SIDE` pixels wide and high
    and hold at most :data:`MAX_IMAGE_PIXELS`.  DatasetError naming the key otherwise.
    """
    path = Path(path)
    if not isinstance(raw, dict):
        raise DatasetError(f"{path}: must hold a JSON object, got {type(raw).__name__}")
    for key in raw:
        if key not in _REQUIRED_KEYS + _OPTIONAL_KEYS:
            raise DatasetError(f"{path}: unknown key {_show(key)}")
    for key in _REQUIRED_KEYS:
        if key not in raw:
            raise DatasetError(f"{path}: missing key {key!r}")
    model_name = raw["model"]
    if not isinstance(model_name, str) or not model_name or not model_name.isprintable():
        raise DatasetError(
            f"{path}: 'model' must be a non-empty string of printable characters, "
            f"got {_show(model_name)}"
        )
    if not isinstance(raw["depth_is_radial"], bool):
        raise DatasetError(
            f"{path}: 'depth_is_radial' must be true or false, got {_show(raw['depth_is_radial'])}"
        )
    units = _number(raw, "depth_units_per_m", path)
    if units <= 0:
        raise DatasetError(f"{path}: 'depth_units_per_m' must be > 0, got {units!r}")
    width, height = _image_size(raw, path)
    max_range = _number(raw, "max_range_m", path)
    if max_range > MAX_RANGE_M:
        raise DatasetError(
            f"{path}: 'max_range_m' is {max_range:g} m, more than the {MAX_RANGE_M:g} m of "
            "any depth sensor outcrop reads"
        )
    try:
        intr = Intrinsics(width, height, *(_number(raw, k, path) for k in ("fx", "fy", "cx", "cy")))
        model = SensorModel(
            model_name,
            intr,
            _number(raw, "min_range_m", path),
            max_range,
            raw["depth_is_radial"],
        )
    except ValueError as exc:
        if isinstance(exc, DatasetError):
            raise
        raise DatasetError(f"{path}: {exc}") from None
    cam2body = None
    if "cam2body" in raw:
        cam2body = check_rigid(raw["cam2body"], f"{path}: 'cam2body'")
    return DatasetSensor(model, float(units), cam2body)


def _show(value: object) -> str:
    """``repr(value)``, cut to 40 characters (messages stay one short line)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _number(raw: dict[str, object], key: str, path: Path) -> float:
    """``raw[key]`` as a finite number, or DatasetError."""
    v = raw[key]
    if isinstance(v, int | float) and not isinstance(v, bool) and _is_finite(v):
        return v
    raise DatasetError(f"{path}: {key!r} must be a finite number, got {_show(v)}")


def _is_finite(v: float) -> bool:
    """``math.isfinite``, False (not OverflowError) for an integer too large for a float."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _image_size(raw: dict[str, object], path: Path) -> tuple[int, int]:
    """``(width, height)`` of sensor.json, each in [1, MAX_IMAGE_SIDE], or DatasetError."""
    size = []
    for key in ("width", "height"):
        v = raw[key]
        if not isinstance(v, int) or isinstance(v, bool):
            raise DatasetError(f"{path}: {key!r} must be an integer, got {_show(v)}")
        if not 1 <= v <= MAX_IMAGE_SIDE:
            raise DatasetError(
                f"{path}: {key!r} must be in [1, {MAX_IMAGE_SIDE}] pixels, got {_show(v)}"
            )
        size.append(v)
    width, height = size
    if width * height > MAX_IMAGE_PIXELS:
        raise DatasetError(
            f"{path}: a {width}x{height} image has {width * height} pixels, more than the "
            f"{MAX_IMAGE_PIXELS} that outcrop reads"
        )
    return width, height


def check_rigid(value: object, what: str) -> NDArray[np.float64]:
    """``value`` as a (4, 4) float64 rigid transform, or DatasetError starting with ``what``."""
    try:
        m = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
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
