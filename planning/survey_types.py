"""The values a survey is made of: the face to cover, and the photos that cover it.

World frame ENU metres.  A photo is taken by a camera on a gimbal that pitches about the
vehicle's right axis and never rolls: its pose is the camera centre, the vehicle's yaw
(ENU, counter-clockwise from east) and the gimbal's pitch (0 level, positive up, -90
straight down).  :func:`camera_axes` gives its optical frame (x right in the image, y down
in the image, z along the optical axis), as everywhere in outcrop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Face", "SurveyPhotos", "camera_axes", "look_angles"]


@dataclass(frozen=True)
class Face:
    """A surface to photograph: a triangle mesh, each triangle's unit normal pointing to
    the side the camera may be on (out of the rock), and its area.

    Attributes
    ----------
    vertices_W : (V, 3) float64 [m]
    triangles : (T, 3) int64, indices into ``vertices_W``
    normals_W : (T, 3) float64, unit
    areas_m2 : (T,) float64
    """

    vertices_W: NDArray[np.float64]
    triangles: NDArray[np.int64]
    normals_W: NDArray[np.float64]
    areas_m2: NDArray[np.float64]

    @classmethod
    def from_mesh(cls, vertices_W: ArrayLike, triangles: ArrayLike) -> Face:
        """The face of a mesh, normals by the right-hand rule of each triangle's vertex
        order (flip them with :meth:`flipped` when the mesh winds the other way)."""
        v = np.asarray(vertices_W, dtype=np.float64)
        t = np.asarray(triangles, dtype=np.int64)
        cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        norm = np.linalg.norm(cross, axis=1)
        keep = norm > 1e-12  # degenerate triangles cover nothing
        return cls(v, t[keep], cross[keep] / norm[keep, None], 0.5 * norm[keep])

    def flipped(self) -> Face:
        return Face(self.vertices_W, self.triangles[:, ::-1].copy(), -self.normals_W, self.areas_m2)

    @property
    def centroids_W(self) -> NDArray[np.float64]:
        return np.asarray(self.vertices_W[self.triangles].mean(axis=1))

    @property
    def area_m2(self) -> float:
        return float(self.areas_m2.sum())


@dataclass(frozen=True)
class SurveyPhotos:
    """Photo poses, in the order they are taken.

    Attributes
    ----------
    positions_W : (N, 3) float64, camera centres [m]
    yaw_rad : (N,) float64, vehicle yaw, ENU
    pitch_rad : (N,) float64, gimbal pitch (0 level, + up)
    strip : (N,) int64, the strip each photo belongs to (-1: none)
    """

    positions_W: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    strip: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.positions_W)

    @property
    def directions_W(self) -> NDArray[np.float64]:
        """(N, 3) unit optical axes."""
        cp = np.cos(self.pitch_rad)
        return np.column_stack(
            [cp * np.cos(self.yaw_rad), cp * np.sin(self.yaw_rad), np.sin(self.pitch_rad)]
        )


def camera_axes(yaw_rad: float, pitch_rad: float) -> NDArray[np.float64]:
    """(3, 3) rotation whose columns are the optical frame's x (image right), y (image down)
    and z (optical axis) in world ENU, for a level vehicle at ``yaw_rad`` and a gimbal at
    ``pitch_rad``; image right stays horizontal, to the vehicle's right."""
    cy, sy, cp, sp = math.cos(yaw_rad), math.sin(yaw_rad), math.cos(pitch_rad), math.sin(pitch_rad)
    z = np.array([cp * cy, cp * sy, sp])
    x = np.array([sy, -cy, 0.0])
    return np.column_stack([x, np.cross(z, x), z])


def look_angles(direction_W: ArrayLike) -> tuple[float, float]:
    """Yaw and pitch [rad] that point the optical axis along ``direction_W`` (yaw 0 for a
    vertical direction)."""
    d = np.asarray(direction_W, dtype=np.float64)
    d = d / np.linalg.norm(d)
    horizontal = math.hypot(d[0], d[1])
    yaw = math.atan2(d[1], d[0]) if horizontal > 1e-9 else 0.0
    return yaw, math.atan2(d[2], horizontal)
