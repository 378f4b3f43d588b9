"""Synthetic depth: render a triangle mesh at any pose, for any sensor model, with noise.

Open3D's ``RaycastingScene`` casts one ray per pixel.  With the ray direction R·(u', v', 1)
(z = 1 in the camera frame) the hit parameter t is the pixel's depth along the optical
axis; t·‖(u', v', 1)‖ is the distance along the ray, which time-of-flight sensors report.

Noise models (seeded, so a run is repeatable):

- ``realsense`` (active stereo): depth error growing with depth², σ_z = k·z² (k = 0.0037 /m
  is z²·σ_disparity/(f·b) for a D435: 0.08 px sub-pixel disparity, f ≈ 430 px, b = 50 mm),
  and holes at depth edges (pixels next to a depth jump are dropped with a probability),
  plus a few random dropouts.
- ``tof`` (TeraRanger, Terabee 3Dcam): noise on the distance along the ray, σ = a few cm,
  and a fraction of invalid pixels.
- ``none``.

Readings outside the sensor's [min, max] range are no reading (0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import ArrayLike, NDArray

from outcrop.perception.frame import DepthFrame, SensorModel

NOISE_KINDS = ("none", "realsense", "tof")


@dataclass(frozen=True)
class NoiseConfig:
    """How synthetic depth departs from the truth.

    Attributes
    ----------
    kind : str
        ``"none"``, ``"realsense"`` or ``"tof"``.
    depth_sq_coeff_per_m : float
        ``realsense``: σ_z = coeff · z² [1/m].
    edge_jump_m : float
        ``realsense``: a pixel whose neighbour is this much nearer or farther sits on a
        depth edge [m].
    edge_hole_prob : float
        ``realsense``: probability that an edge pixel has no reading.
    range_sigma_m : float
        ``tof``: σ of the distance along the ray [m].
    dropout_prob : float
        Probability that any pixel has no reading.
    """

    kind: str = "none"
    depth_sq_coeff_per_m: float = 0.0037
    edge_jump_m: float = 0.1
    edge_hole_prob: float = 0.5
    range_sigma_m: float = 0.02
    dropout_prob: float = 0.01

    def __post_init__(self) -> None:
        if self.kind not in NOISE_KINDS:
            raise ValueError(f"NoiseConfig.kind must be one of {NOISE_KINDS}, got {self.kind!r}")
        for name in ("depth_sq_coeff_per_m", "edge_jump_m", "range_sigma_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"NoiseConfig.{name} must be finite and >= 0, got {v!r}")
        for name in ("edge_hole_prob", "dropout_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"NoiseConfig.{name} must lie in [0, 1], got {v!r}")

    @classmethod
    def for_sensor(cls, sensor: SensorModel) -> NoiseConfig:
        """The default noise of a sensor: ``tof`` for radial sensors, else ``realsense``."""
        return cls(kind="tof" if sensor.depth_is_radial else "realsense")


def look_at(eye_W: ArrayLike, target_W: ArrayLike, up_W: ArrayLike = (0.0, 0.0, 1.0)) -> NDArray:
    """cam2world (4, 4) of a camera at ``eye_W`` whose optical axis points at ``target_W``.

    The optical frame is x right, y down, z forward; ``up_W`` (world ENU) ends up "up" in
    the image.  Raises ValueError when the view direction is parallel to ``up_W``.
    """
    eye = np.asarray(eye_W, dtype=np.float64)
    z = np.asarray(target_W, dtype=np.float64) - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("look_at needs target_W different from eye_W")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up_W, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: the view direction is parallel to up_W")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


class SyntheticDepthCamera:
    """Renders depth frames of a triangle mesh for one sensor model.

    Parameters
    ----------
    vertices_W : array-like, shape (V, 3), metres, world ENU
    triangles : array-like, shape (T, 3), int
    sensor : SensorModel
    noise : NoiseConfig, optional
        Defaults to the sensor's own model (:meth:`NoiseConfig.for_sensor`).
    seed : int
        Seed of the noise; the same seed and poses give the same frames.
    """

    def __init__(
        self,
        vertices_W: ArrayLike,
        triangles: ArrayLike,
        sensor: SensorModel,
        noise: NoiseConfig | None = None,
        seed: int = 0,
    ) -> None:
        v = np.ascontiguousarray(vertices_W, dtype=np.float32)
        t = np.ascontiguousarray(triangles, dtype=np.uint32)
        if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
            raise ValueError(
                f"need vertices (V, 3) and at least one triangle (T, 3), got {v.shape}, {t.shape}"
            )
        if t.max() >= len(v):
            raise ValueError(f"triangle index {int(t.max())} out of range for {len(v)} vertices")
        self.sensor = sensor
        self.noise = noise or NoiseConfig.for_sensor(sensor)
        self._rng = np.random.default_rng(seed)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor.from_numpy(v), o3d.core.Tensor.from_numpy(t))
        self._rays_C = sensor.intrinsics.rays_C()
        self._ray_norm = np.linalg.norm(self._rays_C, axis=-1)

    def true_depth(self, cam2world: ArrayLike) -> NDArray[np.float32]:
        """Noise-free depth along the optical axis, (H, W) float32 [m]; inf where no hit."""
        pose = np.asarray(cam2world, dtype=np.float64)
        dirs = self._rays_C @ pose[:3, :3].T
        origin = np.broadcast_to(pose[:3, 3], dirs.shape)
        rays = np.concatenate([origin, dirs], axis=-1).astype(np.float32)
        hit = self._scene.cast_rays(o3d.core.Tensor.from_numpy(rays))
        return hit["t_hit"].numpy()

    def render(self, cam2world: ArrayLike, timestamp_s: float = 0.0) -> DepthFrame:
        """One depth frame seen from ``cam2world`` (4, 4), with the configured noise."""
        depth = self.true_depth(cam2world).astype(np.float64)
        depth = self._add_noise(depth)
        s = self.sensor
        ranges = depth * self._ray_norm if s.depth_is_radial else depth
        depth[~np.isfinite(ranges) | (ranges < s.min_range_m) | (ranges > s.max_range_m)] = 0.0
        pose = np.asarray(cam2world, dtype=np.float64)
        return DepthFrame(depth.astype(np.float32), s.intrinsics, pose, timestamp_s, s.name)

    def _add_noise(self, depth: NDArray[np.float64]) -> NDArray[np.float64]:
        cfg, rng = self.noise, self._rng
        if cfg.kind == "none":
            return depth
        finite = np.isfinite(depth)
        if cfg.kind == "realsense":
            sigma = cfg.depth_sq_coeff_per_m * np.where(finite, depth, 0.0) ** 2
            noisy = depth + rng.standard_normal(depth.shape) * sigma
            edge = _depth_edges(depth, cfg.edge_jump_m)
            noisy[edge & (rng.random(depth.shape) < cfg.edge_hole_prob)] = 0.0
        else:
            ranges = depth * self._ray_norm + rng.standard_normal(depth.shape) * cfg.range_sigma_m
            noisy = ranges / self._ray_norm
        noisy[rng.random(depth.shape) < cfg.dropout_prob] = 0.0
        noisy[~finite] = np.inf
        return np.where(noisy < 0, 0.0, noisy)


def _depth_edges(depth: NDArray[np.float64], jump_m: float) -> NDArray[np.bool_]:
    """True where a 4-neighbour differs by more than ``jump_m`` (or has no hit)."""
    d = np.where(np.isfinite(depth), depth, 1e6)
    edge = np.zeros(d.shape, dtype=bool)
    dx = np.abs(np.diff(d, axis=1)) > jump_m
    dy = np.abs(np.diff(d, axis=0)) > jump_m
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    return edge
