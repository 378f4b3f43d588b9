"""TeraRanger Evo frames as values: what one Evo 64px frame or Evo 60 m reading holds.

:class:`Evo64pxFrame` (8 × 8 distances, per-pixel :class:`PixelStatus`, ambient light in the
:class:`Evo64pxLayout` that carries it) and :class:`Evo60mReading` (one beam).

Both sensors report distance along the ray; ``to_depth_frame`` converts it to pinhole depth
with :func:`outcrop.perception.frame.radial_to_depth`.  Pixel (row 0, column 0) is taken as the
top-left of the image in the camera optical frame (x right, y down, z forward).

Plain Python and numpy; their bytes on the wire (encoders, parsers) are in
:mod:`outcrop.perception.teraranger_protocol`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.perception.frame import DepthFrame, radial_to_depth, sensor_model


class PixelStatus(enum.IntEnum):
    """Per-pixel (or per-beam) reading status; only OK pixels carry a distance."""

    OK = 0
    TOO_CLOSE = 1
    INVALID = 2
    OUT_OF_RANGE = 3


class Evo64pxLayout(enum.Enum):
    """Frame layout, by its length in bytes."""

    DISTANCE_AMBIENT = 269
    DISTANCE = 141


def _check_cam2world(cam2world: ArrayLike) -> NDArray[np.float64]:
    pose = np.asarray(cam2world, dtype=np.float64)
    if pose.shape != (4, 4):
        raise ValueError(f"cam2world must have shape (4, 4), got {pose.shape}")
    return pose


@dataclass(frozen=True, eq=False)
class Evo64pxFrame:
    """One Evo 64px frame.

    Attributes
    ----------
    distance_m : (8, 8) float32
        Distance along each pixel's ray [m], row-major; NaN = no reading (see ``status``).
    status : (8, 8) uint8
        :class:`PixelStatus` of each pixel.
    ambient : (8, 8) uint16 or None
        Ambient light [sensor counts]; None for distance-only frames.
    timestamp_s : float
        Host time at which the frame's last byte was read, or the replay time [s].
    """

    distance_m: NDArray[np.float32]
    status: NDArray[np.uint8]
    ambient: NDArray[np.uint16] | None = None
    timestamp_s: float = 0.0

    def __post_init__(self) -> None:
        arrays: dict[str, Any] = {"distance_m": np.float32, "status": np.uint8}
        if self.ambient is not None:
            arrays["ambient"] = np.uint16
        for name, dtype in arrays.items():
            value = np.array(getattr(self, name), dtype=dtype)
            if value.shape != (8, 8):
                raise ValueError(f"Evo64pxFrame.{name} must have shape (8, 8), got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if not np.all(self.status <= max(PixelStatus)):
            raise ValueError(f"status must hold PixelStatus codes, got {np.unique(self.status)}")
        no_reading = ~np.isfinite(self.distance_m)
        if np.any(no_reading != (self.status != PixelStatus.OK)):
            raise ValueError("distance_m must be NaN exactly where status is not OK")
        if np.any(self.distance_m[~no_reading] < 0):
            raise ValueError(f"distance_m must not be negative, got min {self.distance_m.min()}")
        if not math.isfinite(self.timestamp_s):
            raise ValueError(f"timestamp_s must be finite, got {self.timestamp_s!r}")

    @property
    def layout(self) -> Evo64pxLayout:
        """DISTANCE_AMBIENT when the frame carries ambient values, else DISTANCE."""
        return Evo64pxLayout.DISTANCE if self.ambient is None else Evo64pxLayout.DISTANCE_AMBIENT

    def to_depth_frame(self, cam2world: ArrayLike) -> DepthFrame:
        """The frame as pinhole depth (z along the optical axis, NaN = no reading).

        Parameters
        ----------
        cam2world : (4, 4) float64, pose of the sensor's optical frame in the world (ENU)
        """
        model = sensor_model("teraranger-evo-64px")
        depth = radial_to_depth(self.distance_m, model.intrinsics)
        return DepthFrame(
            depth, model.intrinsics, _check_cam2world(cam2world), self.timestamp_s, model.name
        )


@dataclass(frozen=True)
class Evo60mReading:
    """One Evo 60 m reading.

    Attributes
    ----------
    distance_m : float
        Distance along the beam [m]; NaN = no reading (see ``status``).
    status : PixelStatus
    timestamp_s : float
        Host time at which the frame's last byte was read, or the replay time [s].
    """

    distance_m: float
    status: PixelStatus
    timestamp_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", PixelStatus(self.status))
        if math.isfinite(self.distance_m) != (self.status is PixelStatus.OK):
            raise ValueError(
                f"distance_m must be NaN exactly when status is not OK, got "
                f"{self.distance_m!r} with {self.status.name}"
            )
        if self.distance_m < 0 or not math.isfinite(self.timestamp_s):
            raise ValueError(
                f"need distance_m >= 0 and a finite timestamp_s, got {self.distance_m!r}, "
                f"{self.timestamp_s!r}"
            )

    def to_depth_frame(self, cam2world: ArrayLike) -> DepthFrame:
        """The reading as a 1 × 1 pinhole depth image (NaN = no reading).

        Parameters
        ----------
        cam2world : (4, 4) float64, pose of the beam's optical frame (z along the beam) in ENU
        """
        model = sensor_model("teraranger-evo-60m")
        depth = radial_to_depth([[self.distance_m]], model.intrinsics)
        return DepthFrame(
            depth, model.intrinsics, _check_cam2world(cam2world), self.timestamp_s, model.name
        )


__all__ = [
    "Evo60mReading",
    "Evo64pxFrame",
    "Evo64pxLayout",
    "PixelStatus",
]
