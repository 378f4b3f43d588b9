"""Obstacles known in advance: boxes, cylinders, spheres and meshes, and their checks.

The obstacle types of a scene file (see :mod:`outcrop.planning.scene`), world ENU metres, each
checked on construction: NaN/inf, wrong lengths or non-positive sizes raise
:class:`SceneError` with one line naming the key. The same value checks serve the scene
file parser.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from outcrop.planning.result import PlanStatus

__all__ = [
    "BoxObstacle",
    "CylinderObstacle",
    "MeshObstacle",
    "Obstacle",
    "SceneError",
    "SphereObstacle",
    "check_number",
    "check_positive",
    "check_vec3",
    "load_mesh_obstacle",
]


MAX_MESH_BYTES = 1_000_000_000
"""Largest mesh file read [bytes]."""


class SceneError(ValueError):
    """A scene that cannot be planned in; the message is one line naming the key.

    Attributes
    ----------
    status : PlanStatus
        The planner outcome this error maps to (``INVALID_SCENE``).
    """

    def __init__(self, message: str, status: PlanStatus = PlanStatus.INVALID_SCENE) -> None:
        super().__init__(message)
        self.status = status


# --- value checks shared by the dataclasses and the file parser ----------------------------


def check_number(value: Any, key: str) -> float:
    """A finite float from a JSON number; SceneError naming ``key`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(f"{key}: must be a number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise SceneError(f"{key}: must be finite, got {value!r}")
    return result


def check_positive(value: Any, key: str) -> float:
    result = check_number(value, key)
    if result <= 0.0:
        raise SceneError(f"{key}: must be > 0, got {result!r}")
    return result


def check_vec3(value: Any, key: str, positive: bool = False) -> NDArray[np.float64]:
    """A read-only (3,) float64 array from a list of 3 finite numbers."""
    if isinstance(value, np.ndarray):
        if value.shape != (3,):
            raise SceneError(f"{key}: must have shape (3,), got {value.shape}")
        items = value.tolist()
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        if len(value) != 3:
            raise SceneError(f"{key}: must have 3 elements, got {len(value)}: {value!r}")
        items = list(value)
    else:
        raise SceneError(f"{key}: must be a list of 3 numbers, got {value!r}")
    check = check_positive if positive else check_number
    out = np.array([check(item, f"{key}[{i}]") for i, item in enumerate(items)])
    out.setflags(write=False)
    return out


# --- obstacles -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BoxObstacle:
    """A box, optionally turned about the vertical axis.

    Attributes
    ----------
    center_W : (3,) float64, metres, world ENU
        Centre of the box.
    size_m : (3,) float64, metres
        Full edge lengths along the box's own x, y, z axes (all > 0).
    yaw_deg : float
        Rotation of the box's x axis from world +x (east), counter-clockwise about +z [deg].
    """

    center_W: NDArray[np.float64]
    size_m: NDArray[np.float64]
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_W", check_vec3(self.center_W, "BoxObstacle.center_W"))
        object.__setattr__(self, "size_m", check_vec3(self.size_m, "BoxObstacle.size_m", True))
        object.__setattr__(self, "yaw_deg", check_number(self.yaw_deg, "BoxObstacle.yaw_deg"))


@dataclass(frozen=True, eq=False)
class CylinderObstacle:
    """A vertical capped cylinder (a pillar, a tree trunk).

    Attributes
    ----------
    center_W : (3,) float64, metres, world ENU
        Middle of the axis (half the height above the bottom cap).
    radius_m : float
        Radius [m], > 0.
    height_m : float
        Full height [m], > 0.
    """

    center_W: NDArray[np.float64]
    radius_m: float
    height_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_W", check_vec3(self.center_W, "CylinderObstacle.center_W"))
        object.__setattr__(
            self, "radius_m", check_positive(self.radius_m, "CylinderObstacle.radius_m")
        )
        object.__setattr__(
            self, "height_m", check_positive(self.height_m, "CylinderObstacle.height_m")
        )


@dataclass(frozen=True, eq=False)
class SphereObstacle:
    """A ball (a boulder).

    Attributes
    ----------
    center_W : (3,) float64, metres, world ENU
    radius_m : float
        Radius [m], > 0.
    """

    center_W: NDArray[np.float64]
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_W", check_vec3(self.center_W, "SphereObstacle.center_W"))
        object.__setattr__(
            self, "radius_m", check_positive(self.radius_m, "SphereObstacle.radius_m")
        )


@dataclass(frozen=True, eq=False)
class MeshObstacle:
    """A triangle mesh (a rock face); a solid when watertight, a surface otherwise.

    Attributes
    ----------
    path : Path
        File the mesh was read from (kept so the scene can be written back).
    vertices_W : (V, 3) float64, metres, world ENU
    triangles : (T, 3) int64
        Vertex indices, T >= 1.
    """

    path: Path
    vertices_W: NDArray[np.float64]
    triangles: NDArray[np.int64]

    def __post_init__(self) -> None:
        verts = np.array(self.vertices_W, dtype=np.float64)
        tris = np.array(self.triangles, dtype=np.int64)
        if verts.ndim != 2 or verts.shape[1] != 3 or verts.shape[0] == 0:
            raise SceneError(f"MeshObstacle.vertices_W: expected shape (V, 3), got {verts.shape}")
        if not np.all(np.isfinite(verts)):
            raise SceneError(f"MeshObstacle.vertices_W: {np.sum(~np.isfinite(verts))} NaN/inf")
        if tris.ndim != 2 or tris.shape[1] != 3 or tris.shape[0] == 0:
            raise SceneError(f"MeshObstacle.triangles: expected (T, 3), T >= 1, got {tris.shape}")
        if tris.min() < 0 or tris.max() >= verts.shape[0]:
            raise SceneError(
                f"MeshObstacle.triangles: indices must lie in [0, {verts.shape[0]}), "
                f"got [{tris.min()}, {tris.max()}]"
            )
        verts.setflags(write=False)
        tris.setflags(write=False)
        object.__setattr__(self, "path", Path(self.path))
        object.__setattr__(self, "vertices_W", verts)
        object.__setattr__(self, "triangles", tris)


Obstacle = BoxObstacle | CylinderObstacle | SphereObstacle | MeshObstacle


def load_mesh_obstacle(path: str | Path) -> MeshObstacle:
    """Read a PLY/OBJ/STL mesh file into a :class:`MeshObstacle` (coordinates as stored).

    Raises
    ------
    SceneError
        When the file is missing, unreadable or holds no triangles.
    """
    from outcrop.planning.mesh_io import load_triangle_mesh  # imports open3d (~1 s): only if needed

    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError:
        size = 0  # missing or unreadable: said below
    if size > MAX_MESH_BYTES:
        raise SceneError(
            f"path: mesh file {str(path)!r} is {size / 1e6:.0f} MB, more than the "
            f"{MAX_MESH_BYTES / 1e6:g} MB outcrop reads (decimate it)"
        )
    try:
        vertices, triangles = load_triangle_mesh(path)
    except FileNotFoundError:
        raise SceneError(f"path: mesh file not found: {str(path)!r}") from None
    except (OSError, ValueError) as err:
        raise SceneError(f"path: cannot use mesh file {str(path)!r}: {err}") from err
    try:
        return MeshObstacle(path=path.resolve(), vertices_W=vertices, triangles=triangles)
    except SceneError as err:
        raise SceneError(f"path: mesh file {str(path)!r}: {err}") from err
