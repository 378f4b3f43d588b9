"""One frame type for every depth sensor: a depth image with its pinhole model and pose.

Every sensor outcrop reads — a RealSense D4xx, the TeraRanger Evo 64px (8 × 8), the Terabee
3Dcam (80 × 60), a single-beam Evo 60 m (1 × 1) — is a depth image with a pinhole camera
model.  Frames are in the camera's optical frame (x right, y down, z forward); depth is the
z coordinate in metres (0 or NaN = no reading).  Time-of-flight sensors measure distance
along the ray: :func:`radial_to_depth` converts where such a sensor is read.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole model of a depth image.

    Attributes
    ----------
    width, height : int
        Image size [pixels].
    fx, fy : float
        Focal lengths [pixels].
    cx, cy : float
        Principal point [pixels], from the top-left pixel's centre at (0, 0).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be >= 1 x 1, got {self.width} x {self.height}")
        for name in ("fx", "fy", "cx", "cy"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Intrinsics.{name} must be finite, got {getattr(self, name)!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be > 0, got fx={self.fx}, fy={self.fy}")

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float) -> Intrinsics:
        """Centred pinhole model with the given horizontal and vertical field of view."""
        fx = width / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))
        fy = height / (2.0 * math.tan(math.radians(vfov_deg) / 2.0))
        return cls(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view [rad] (what :meth:`from_fov` was given, in degrees)."""
        return 2.0 * math.atan(self.width / (2.0 * self.fx))

    @property
    def vfov_rad(self) -> float:
        """Vertical field of view [rad] (what :meth:`from_fov` was given, in degrees)."""
        return 2.0 * math.atan(self.height / (2.0 * self.fy))

    def rays_C(self) -> NDArray[np.float64]:
        """Ray direction of every pixel with z = 1, shape (height, width, 3), camera frame.

        Computed once per model and shared (read-only)."""
        return _rays(self)


@functools.lru_cache(maxsize=16)
def _rays(intr: Intrinsics) -> NDArray[np.float64]:
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1)
    rays.setflags(write=False)
    return rays


@functools.lru_cache(maxsize=16)
def _ray_slopes(intr: Intrinsics) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """x/z and y/z of every pixel's ray, flattened row-major, contiguous (read-only)."""
    rays = _rays(intr)
    rx, ry = np.ascontiguousarray(rays[..., 0].ravel()), np.ascontiguousarray(rays[..., 1].ravel())
    rx.setflags(write=False)
    ry.setflags(write=False)
    return rx, ry


@dataclass(frozen=True)
class SensorModel:
    """A depth sensor: its image, range limits and what its pixels measure.

    Attributes
    ----------
    name : str
    intrinsics : Intrinsics
    min_range_m, max_range_m : float
        Readings outside [min, max] are not trusted [m].
    depth_is_radial : bool
        True for time-of-flight sensors that report distance along the ray.
    """

    name: str
    intrinsics: Intrinsics
    min_range_m: float
    max_range_m: float
    depth_is_radial: bool

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise ValueError(
                f"{self.name}: need 0 <= min_range_m < max_range_m, "
                f"got {self.min_range_m}, {self.max_range_m}"
            )


SENSORS: dict[str, SensorModel] = {
    s.name: s
    for s in (
        SensorModel("realsense-d435", Intrinsics.from_fov(848, 480, 87.0, 58.0), 0.2, 10.0, False),
        SensorModel("teraranger-evo-64px", Intrinsics.from_fov(8, 8, 15.0, 15.0), 0.1, 5.0, True),
        SensorModel("terabee-3dcam", Intrinsics.from_fov(80, 60, 74.0, 57.0), 0.3, 4.0, True),
        SensorModel("teraranger-evo-60m", Intrinsics.from_fov(1, 1, 2.0, 2.0), 0.5, 60.0, True),
    )
}


def sensor_model(name: str) -> SensorModel:
    """The built-in model called ``name``, or ValueError listing the known ones."""
    try:
        return SENSORS[name]
    except KeyError:
        raise ValueError(f"unknown sensor model {name!r}; known: {', '.join(SENSORS)}") from None


def radial_to_depth(range_m: ArrayLike, intrinsics: Intrinsics) -> NDArray[np.float32]:
    """Convert distances along each pixel's ray to depth along the optical axis.

    Parameters
    ----------
    range_m : (height, width), metres along the ray; 0 or NaN = no reading
    intrinsics : Intrinsics

    Returns
    -------
    (height, width) float32, metres along z (0 and NaN kept as they are).
    """
    r = np.asarray(range_m, dtype=np.float64)
    if r.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(
            f"range image must have shape {(intrinsics.height, intrinsics.width)}, got {r.shape}"
        )
    norm = np.linalg.norm(intrinsics.rays_C(), axis=-1)
    return (r / norm).astype(np.float32)


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One depth image with everything needed to put it in the world.

    Attributes
    ----------
    depth_m : (height, width) float32
        Depth along the optical axis [m]; 0 or NaN = no reading.
    intrinsics : Intrinsics
    cam2world : (4, 4) float64
        Pose of the camera (optical frame) in the world (ENU), homogeneous.
    timestamp_s : float
    sensor : str
        Name of the sensor model that produced the frame.
    """

    depth_m: NDArray[np.float32]
    intrinsics: Intrinsics
    cam2world: NDArray[np.float64]
    timestamp_s: float
    sensor: str

    def __post_init__(self) -> None:
        depth = np.asarray(self.depth_m)
        expected = (self.intrinsics.height, self.intrinsics.width)
        if depth.shape != expected:
            raise ValueError(f"depth image must have shape {expected}, got {depth.shape}")
        if not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth_m must be floating point metres, got dtype {depth.dtype}")
        if np.any(depth[np.isfinite(depth)] < 0):
            raise ValueError("depth_m must not be negative")
        pose = np.asarray(self.cam2world, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError(f"cam2world must be a finite (4, 4) matrix, got shape {pose.shape}")
        rot = pose[:3, :3]
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ValueError("cam2world must hold a rotation (orthonormal, det +1)")
        if not math.isfinite(self.timestamp_s):
            raise ValueError(f"timestamp_s must be finite, got {self.timestamp_s!r}")
        object.__setattr__(self, "depth_m", depth.astype(np.float32, copy=False))
        object.__setattr__(self, "cam2world", pose)

    @property
    def origin_W(self) -> NDArray[np.float64]:
        """The camera centre in the world, shape (3,) [m]."""
        return self.cam2world[:3, 3].copy()

    def valid_mask(self, min_range_m: float = 0.0, max_range_m: float = math.inf) -> NDArray:
        """True where a pixel has a reading with min_range_m <= depth <= max_range_m."""
        d = self.depth_m
        return np.isfinite(d) & (d > 0) & (d >= min_range_m) & (d <= max_range_m)

    def points_C(self, min_range_m: float = 0.0, max_range_m: float = math.inf) -> NDArray:
        """Back-projected readings in the camera frame, shape (N, 3) float64 [m]."""
        return self._back_project(np.eye(3), np.zeros(3), min_range_m, max_range_m)

    def points_W(self, min_range_m: float = 0.0, max_range_m: float = math.inf) -> NDArray:
        """Back-projected readings in the world frame (ENU), shape (N, 3) float64 [m]."""
        return self._back_project(
            self.cam2world[:3, :3], self.cam2world[:3, 3], min_range_m, max_range_m
        )

    def _back_project(
        self, rot: NDArray, t: NDArray, min_range_m: float, max_range_m: float
    ) -> NDArray:
        """rot · (depth · ray) + t for every valid pixel (compiled: one pass, no temporaries,
        and no BLAS threads fighting over the cores)."""
        rx, ry = _ray_slopes(self.intrinsics)
        depth = np.ascontiguousarray(self.depth_m).ravel()
        out = np.empty((depth.shape[0], 3))
        n = _back_project_kernel(
            depth, rx, ry, np.ascontiguousarray(rot, dtype=np.float64),
            np.ascontiguousarray(t, dtype=np.float64), float(min_range_m), float(max_range_m),
            out,
        )  # fmt: skip
        return out[:n]


@numba.njit(cache=True)
def _back_project_kernel(depth, rx, ry, rot, t, min_range, max_range, out):  # pragma: no cover
    n = 0
    for i in range(depth.shape[0]):
        z = np.float64(depth[i])
        if not (math.isfinite(z) and z > 0.0 and min_range <= z <= max_range):
            continue
        x = rx[i] * z
        y = ry[i] * z
        for row in range(3):
            out[n, row] = x * rot[row, 0] + y * rot[row, 1] + z * rot[row, 2] + t[row]
        n += 1
    return n
