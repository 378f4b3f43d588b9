"""The survey camera: image size, optics, and the ground sample distance (GSD) they give.

A camera file (``outcrop survey --camera camera.yaml``, YAML or JSON) gives the image size
in pixels and either the focal length and sensor size, or the field of view::

    image_px: [5472, 3648]       # width, height
    focal_mm: 8.8
    sensor_mm: [13.2, 8.8]       # width, height
    # or, instead of focal_mm and sensor_mm:
    # fov_deg: [73.7, 53.1]      # horizontal, vertical
    gimbal_pitch_deg: [-90, 30]  # the gimbal's pitch range (0 = level, negative = down)

Without a file the camera is :data:`DEFAULT_CAMERA`: a 20-megapixel 1-inch camera with an
8.8 mm lens (the class of camera on most survey quadrotors), a gimbal pitching from
straight down to 30° up.  The GSD of a pixel on a surface ``d`` metres away, seen head-on,
is ``d × sensor width / (focal × image width)`` (for a field of view: ``2 d tan(fov / 2) /
image width``); a surface seen at incidence θ (from its normal) stretches it by
``1 / cos θ``.  Unknown keys, keys given twice, non-numbers and out-of-range values are
:class:`CameraError`, one line naming the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from outcrop import strict_json, strict_yaml

__all__ = ["DEFAULT_CAMERA", "Camera", "CameraError", "load_camera"]

_KEYS = ("image_px", "focal_mm", "sensor_mm", "fov_deg", "gimbal_pitch_deg")


class CameraError(ValueError):
    """A camera file or camera that cannot be used; the message is one line."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera on a pitching gimbal.

    Attributes
    ----------
    width_px, height_px : image size [pixels]
    fov_h_deg, fov_v_deg : horizontal and vertical field of view [deg]
    gimbal_min_deg, gimbal_max_deg : the gimbal's pitch range [deg] (0 level, + up)
    """

    width_px: int
    height_px: int
    fov_h_deg: float
    fov_v_deg: float
    gimbal_min_deg: float = -90.0
    gimbal_max_deg: float = 30.0

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 1 <= value <= 100_000):
                raise CameraError(f"{name}: expected an integer in [1, 100000], got {value!r}")
        for name in ("fov_h_deg", "fov_v_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 1.0 <= value <= 170.0):
                raise CameraError(f"{name}: expected a field of view in [1, 170] deg, got {value}")
        lo, hi = self.gimbal_min_deg, self.gimbal_max_deg
        if not (math.isfinite(lo) and math.isfinite(hi) and -90.0 <= lo < hi <= 90.0):
            raise CameraError(
                f"gimbal_pitch_deg: expected [min, max] with -90 <= min < max <= 90, got "
                f"[{lo!r}, {hi!r}]"
            )

    @classmethod
    def from_optics(
        cls, width_px: int, height_px: int, focal_mm: float, sensor_w_mm: float,
        sensor_h_mm: float, gimbal_min_deg: float = -90.0, gimbal_max_deg: float = 30.0,
    ) -> Camera:  # fmt: skip
        """The camera of a lens of ``focal_mm`` on a sensor of ``sensor_w_mm × sensor_h_mm``."""
        for name, value in (("focal_mm", focal_mm), ("sensor_mm", sensor_w_mm),
                            ("sensor_mm", sensor_h_mm)):  # fmt: skip
            if not (math.isfinite(value) and 0.1 <= value <= 1000.0):
                raise CameraError(f"{name}: expected millimetres in [0.1, 1000], got {value!r}")
        fov_h = 2.0 * math.degrees(math.atan(sensor_w_mm / (2.0 * focal_mm)))
        fov_v = 2.0 * math.degrees(math.atan(sensor_h_mm / (2.0 * focal_mm)))
        return cls(width_px, height_px, fov_h, fov_v, gimbal_min_deg, gimbal_max_deg)

    @property
    def focal_px(self) -> float:
        """Focal length [pixels] (square pixels: from the horizontal field of view)."""
        return self.width_px / (2.0 * math.tan(math.radians(self.fov_h_deg) / 2.0))

    def gsd_m(self, distance_m: float, incidence_deg: float = 0.0) -> float:
        """Ground sample distance [m/pixel] on a surface ``distance_m`` away along the
        optical axis, seen at ``incidence_deg`` from its normal."""
        return distance_m / self.focal_px / math.cos(math.radians(incidence_deg))

    def standoff_for_gsd_m(self, gsd_m: float) -> float:
        """The distance [m] at which a surface seen head-on has ``gsd_m`` [m/pixel]."""
        return gsd_m * self.focal_px

    def footprint_m(self, distance_m: float) -> tuple[float, float]:
        """Width and height [m] of the image on a surface ``distance_m`` away, head-on."""
        w = 2.0 * distance_m * math.tan(math.radians(self.fov_h_deg) / 2.0)
        h = 2.0 * distance_m * math.tan(math.radians(self.fov_v_deg) / 2.0)
        return w, h


DEFAULT_CAMERA = Camera.from_optics(5472, 3648, 8.8, 13.2, 8.8)
"""20 MP, 1-inch sensor (13.2 × 8.8 mm), 8.8 mm lens: 73.7° × 53.1°, 3648 px focal length:
2 mm/pixel at 7.3 m, 1 cm/pixel at 36.5 m."""


def load_camera(path: str | Path) -> Camera:
    """The camera of the file ``path`` (see the module docstring); CameraError otherwise."""
    p = Path(path)
    try:
        data = strict_yaml.read_document(p, 1_000_000, "camera file")
    except (strict_json.JsonInputError, strict_yaml.YamlInputError) as exc:
        raise CameraError(str(exc)) from None
    try:
        return _from_dict(data)
    except CameraError as exc:
        raise CameraError(f"{p}: {exc}") from None


def _from_dict(data: Any) -> Camera:
    if not isinstance(data, dict):
        raise CameraError(f"expected a mapping with keys {', '.join(_KEYS)}")
    unknown = [k for k in data if k not in _KEYS]
    if unknown:
        raise CameraError(f"unknown key {str(unknown[0])!r} (known: {', '.join(_KEYS)})")
    if "image_px" not in data:
        raise CameraError("missing key 'image_px' ([width, height] in pixels)")
    w, h = _pair(data["image_px"], "image_px", integers=True)
    gimbal = _pair(data.get("gimbal_pitch_deg", [-90.0, 30.0]), "gimbal_pitch_deg")
    optics = "focal_mm" in data or "sensor_mm" in data
    if optics == ("fov_deg" in data):
        raise CameraError("give either focal_mm and sensor_mm, or fov_deg (not both, not neither)")
    if optics:
        if "focal_mm" not in data or "sensor_mm" not in data:
            raise CameraError("focal_mm and sensor_mm go together")
        focal = data["focal_mm"]
        if not _is_number(focal):
            raise CameraError(f"focal_mm: expected a number, got {focal!r}")
        sw, sh = _pair(data["sensor_mm"], "sensor_mm")
        return Camera.from_optics(int(w), int(h), float(focal), sw, sh, *gimbal)
    fh, fv = _pair(data["fov_deg"], "fov_deg")
    return Camera(int(w), int(h), fh, fv, *gimbal)


def _pair(value: Any, key: str, integers: bool = False) -> tuple[float, float]:
    kind = "integers" if integers else "numbers"
    ok = isinstance(value, list | tuple) and len(value) == 2 and all(map(_is_number, value))
    if ok and integers:
        ok = all(isinstance(v, int) for v in value)
    if not ok or not all(math.isfinite(float(v)) for v in value):
        raise CameraError(f"{key}: expected two {kind}, got {value!r}")
    return float(value[0]), float(value[1])


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
