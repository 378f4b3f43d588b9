"""The depth sensor on the simulated vehicle: the true scene rendered at the vehicle's pose.

The sensor looks forward along the body x axis (FLU).  Its optical frame (x right, y down,
z forward) sits at the body origin, so ``cam2body`` maps optical axes to body axes:
z_C = x_B, x_C = −y_B, y_C = −z_B.  The body pose in the world is built from the ENU yaw and
the FLU roll and pitch (``R = Rz(yaw) Ry(pitch) Rx(roll)``), which is what the link and the
simulator report, so the camera tilts with the vehicle as a fixed mount does.

The RealSense D435 is rendered with its hardware decimation (factor 2: 424 × 240, the
sensor's own low-resolution mode); the recorded ``sensor.json`` holds those intrinsics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from outcrop.perception.frame import DepthFrame, Intrinsics, SensorModel, sensor_model
from outcrop.perception.mount import FORWARD_CAM2BODY, body_to_world
from outcrop.perception.synthetic import NoiseConfig, SyntheticDepthCamera
from outcrop.planning.scene import Scene
from outcrop.planning.tessellate import scene_triangles

if TYPE_CHECKING:
    from outcrop.flight.vehicle import SensorEvent

__all__ = ["DepthSensorConfig", "SceneDepthSensor"]

DEFAULT_RATE_HZ = {"realsense-d435": 15.0, "teraranger-evo-64px": 15.0}


@dataclass(frozen=True)
class DepthSensorConfig:
    """Which sensor, how fast, how coarse.

    Attributes
    ----------
    model : str
        A name from ``outcrop.perception.frame.SENSORS``.
    rate_hz : float or None
        Frames per second; None takes the model's usual rate (15 Hz, else 10 Hz).
    decimation : int or None
        Image size divided by this (RealSense decimation); None: 2 for the D435, else 1.
    seed : int
        Seed of the sensor noise.
    """

    model: str = "realsense-d435"
    rate_hz: float | None = None
    decimation: int | None = None
    seed: int = 0

    def sensor(self) -> SensorModel:
        """The sensor model with the decimated intrinsics."""
        base = sensor_model(self.model)
        factor = self.decimation_factor
        if factor == 1:
            return base
        i = base.intrinsics
        w, h = i.width // factor, i.height // factor
        scaled = Intrinsics(w, h, i.fx / factor, i.fy / factor, (w - 1) / 2.0, (h - 1) / 2.0)
        return replace(base, intrinsics=scaled)

    @property
    def decimation_factor(self) -> int:
        if self.decimation is not None:
            if self.decimation < 1:
                raise ValueError(f"decimation must be >= 1, got {self.decimation}")
            return int(self.decimation)
        return 2 if self.model == "realsense-d435" else 1

    @property
    def period_s(self) -> float:
        rate = self.rate_hz if self.rate_hz is not None else DEFAULT_RATE_HZ.get(self.model, 10.0)
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"rate_hz must be finite and > 0, got {rate}")
        return 1.0 / rate


class SceneDepthSensor:
    """Renders the scene's true geometry as the on-board sensor would see it.

    Parameters
    ----------
    scene : Scene
        The true world (obstacles; the ground is not rendered).
    config : DepthSensorConfig
    cam2body : (4, 4) float64
        Sensor mount; default forward-looking at the body origin.
    noise : NoiseConfig, optional
        How readings depart from the truth; default the sensor's own model
        (:meth:`NoiseConfig.for_sensor`).
    """

    def __init__(
        self,
        scene: Scene,
        config: DepthSensorConfig | None = None,
        cam2body: NDArray[np.float64] = FORWARD_CAM2BODY,
        noise: NoiseConfig | None = None,
    ) -> None:
        self.config = config or DepthSensorConfig()
        self.model = self.config.sensor()
        self.cam2body = np.asarray(cam2body, dtype=np.float64)
        self.period_s = self.config.period_s
        vertices, triangles = scene_triangles(scene)
        if len(triangles) == 0:  # an empty scene: one far-away triangle nobody sees
            vertices = np.array([[1e6, 1e6, -1e6], [1e6 + 1, 1e6, -1e6], [1e6, 1e6 + 1, -1e6]])
            triangles = np.array([[0, 1, 2]])
        self._camera = SyntheticDepthCamera(
            vertices, triangles, self.model, noise, seed=self.config.seed
        )
        self._next_s = -math.inf

    def drain_events(self, time_s: float) -> list[SensorEvent]:
        """None: the simulated sensor never fails."""
        return []

    def due(self, time_s: float) -> bool:
        """True when a frame is due at ``time_s`` (the sensor's own rate)."""
        return time_s >= self._next_s

    def capture(
        self,
        time_s: float,
        position_W: NDArray[np.float64],
        roll_rad: float,
        pitch_rad: float,
        yaw_rad: float,
    ) -> DepthFrame | None:
        """The frame seen from this body pose at ``time_s``; the next one is due a period on."""
        if not time_s - self._next_s < self.period_s:  # first frame, or the clock jumped
            self._next_s = time_s
        self._next_s += self.period_s
        cam2world = body_to_world(position_W, roll_rad, pitch_rad, yaw_rad) @ self.cam2body
        return self._camera.render(cam2world, time_s)

    def true_range_m(
        self,
        position_W: NDArray[np.float64],
        roll_rad: float,
        pitch_rad: float,
        yaw_rad: float,
    ) -> NDArray[np.float64]:
        """Noise-free distance along each pixel's ray from this body pose, (H, W) float64
        [m], inf where the ray hits nothing; no range limits applied (a time-of-flight
        emulator tells "too close" from "too far" with it)."""
        cam2world = body_to_world(position_W, roll_rad, pitch_rad, yaw_rad) @ self.cam2body
        depth = self._camera.true_depth(cam2world).astype(np.float64)
        return depth * np.linalg.norm(self.model.intrinsics.rays_C(), axis=-1)
