"""Scene files: bounds, start, goal, vehicle and obstacles known in advance.

The file format is the "Scene file" contract of ARCHITECTURE.md: JSON (or YAML with the
same keys), world ENU metres::

    {"bounds": {"min": [-5, -5, 0], "max": [55, 25, 20]},
     "start": [0, 0, 2], "goal": [50, 10, 4],
     "vehicle": {"radius_m": 0.35},
     "obstacles": [{"type": "box", "center": [10, 0, 3], "size": [2, 4, 6]},
                   {"type": "box", "center": [20, 5, 3], "size": [2, 2, 6], "yaw_deg": 30},
                   {"type": "cylinder", "center": [30, 2, 3], "radius": 0.6, "height": 6},
                   {"type": "sphere", "center": [40, 8, 4], "radius": 1.5},
                   {"type": "mesh", "path": "outcrop.ply"}]}

Cylinders are vertical with ``center`` the middle of the axis; a box's ``yaw_deg`` turns it
counter-clockwise about +z (ENU); a mesh path is relative to the scene file. Anything
malformed — unknown keys or types, wrong lengths, NaN/inf, duplicate keys, non-positive
sizes, empty bounds, a start or goal that leaves less than the vehicle's radius inside the
bounds, a missing or empty mesh, sizes beyond :mod:`outcrop.planning.limits` — raises
:class:`outcrop.planning.obstacles.SceneError` with one line naming the key. Start or goal *inside
an obstacle* is left to the planner (START_IN_COLLISION / GOAL_IN_COLLISION);
``scene.geometry`` gives the signed distance it needs. The obstacle types are in
:mod:`outcrop.planning.obstacles`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop import strict_json, strict_yaml
from outcrop.planning.geometry import SceneGeometry
from outcrop.planning.limits import MAX_VEHICLE_RADIUS_M, check_extent, check_obstacle
from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SceneError,
    SphereObstacle,
    check_number,
    check_positive,
    check_vec3,
    load_mesh_obstacle,
)

__all__ = [
    "Scene",
    "is_inside_bounds",
    "load_scene",
    "scene_from_dict",
    "scene_to_dict",
]


MAX_SCENE_BYTES = 16_000_000
"""Largest scene file read [bytes]."""
MAX_OBSTACLES = 100_000
"""Most obstacle entries in one scene."""

# --- the scene -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything a planner needs to know in advance.

    Attributes
    ----------
    bounds_min_W, bounds_max_W : (3,) float64, metres, world ENU
        Corners of the box the vehicle centre must stay in (min < max on every axis).
    start_W, goal_W : (3,) float64, metres, world ENU
        Inside the bounds (on the boundary counts as inside).
    vehicle_radius_m : float
        Radius of the sphere enclosing the vehicle [m], > 0.
    obstacles : tuple of Obstacle
    name : str
        The scene file's ``name``, else its stem.
    geometry : SceneGeometry
        True distances to the obstacles, built once on construction (not an init argument).
    """

    bounds_min_W: NDArray[np.float64]
    bounds_max_W: NDArray[np.float64]
    start_W: NDArray[np.float64]
    goal_W: NDArray[np.float64]
    vehicle_radius_m: float = 0.35
    obstacles: tuple[Obstacle, ...] = ()
    name: str = "scene"
    geometry: SceneGeometry = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lo = check_vec3(self.bounds_min_W, "bounds.min")
        hi = check_vec3(self.bounds_max_W, "bounds.max")
        if np.any(lo >= hi):
            raise SceneError(
                f"bounds: min must be < max on every axis, got min {lo.tolist()} max {hi.tolist()}"
            )
        check_extent(lo, hi)
        radius = check_positive(self.vehicle_radius_m, "vehicle.radius_m")
        if radius > MAX_VEHICLE_RADIUS_M:
            raise SceneError(
                f"vehicle.radius_m: {radius:g} m, more than the {MAX_VEHICLE_RADIUS_M:g} m of "
                "any quadrotor outcrop flies"
            )
        for key, attr in (("start", "start_W"), ("goal", "goal_W")):
            point = check_vec3(getattr(self, attr), key)
            if not is_inside_bounds(point, lo + radius, hi - radius):
                raise SceneError(
                    f"{key}: {point.tolist()} leaves less than the vehicle's radius "
                    f"({radius:g} m) inside bounds min {lo.tolist()} max {hi.tolist()}"
                )
            object.__setattr__(self, attr, point)
        obstacles = tuple(self.obstacles)
        for i, obstacle in enumerate(obstacles):
            if not isinstance(
                obstacle, (BoxObstacle, CylinderObstacle, SphereObstacle, MeshObstacle)
            ):
                raise SceneError(f"obstacles[{i}]: not an obstacle, got {type(obstacle).__name__}")
            check_obstacle(obstacle, lo, hi, f"obstacles[{i}]")
        object.__setattr__(self, "bounds_min_W", lo)
        object.__setattr__(self, "bounds_max_W", hi)
        object.__setattr__(self, "vehicle_radius_m", radius)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(
            self, "geometry", SceneGeometry(obstacles, domain_min_W=lo, domain_max_W=hi)
        )


def is_inside_bounds(point_W: ArrayLike, bounds_min_W: ArrayLike, bounds_max_W: ArrayLike) -> bool:
    """True when ``point_W`` (3,) lies in the closed box [bounds_min_W, bounds_max_W] [m]."""
    p = np.asarray(point_W, dtype=np.float64)
    return bool(np.all(p >= np.asarray(bounds_min_W)) and np.all(p <= np.asarray(bounds_max_W)))


# --- files ---------------------------------------------------------------------------------


def _check_keys(
    d: Any, where: str, required: Sequence[str], optional: Sequence[str] = ()
) -> Mapping[str, Any]:
    """``d`` as a mapping with exactly the allowed keys, else SceneError naming the key."""
    if not isinstance(d, Mapping):
        raise SceneError(f"{where or 'scene'}: must be a mapping, got {type(d).__name__} {d!r}")
    prefix = f"{where}." if where else ""
    allowed = list(required) + list(optional)
    for key in d:
        if key not in allowed:
            shown = key if isinstance(key, str) and key.isidentifier() else repr(key)
            raise SceneError(f"{prefix}{shown}: unknown key (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in d:
            raise SceneError(f"{prefix}{key}: missing required key")
    return d


def _obstacle_from_dict(d: Any, i: int, base_dir: Path) -> Obstacle:
    where = f"obstacles[{i}]"
    if not isinstance(d, Mapping):
        raise SceneError(f"{where}: must be a mapping, got {type(d).__name__} {d!r}")
    kind = d.get("type")
    if kind == "box":
        _check_keys(d, where, ("type", "center", "size"), ("yaw_deg",))
        return BoxObstacle(
            check_vec3(d["center"], f"{where}.center"),
            check_vec3(d["size"], f"{where}.size", positive=True),
            check_number(d.get("yaw_deg", 0.0), f"{where}.yaw_deg"),
        )
    if kind == "cylinder":
        _check_keys(d, where, ("type", "center", "radius", "height"))
        return CylinderObstacle(
            check_vec3(d["center"], f"{where}.center"),
            check_positive(d["radius"], f"{where}.radius"),
            check_positive(d["height"], f"{where}.height"),
        )
    if kind == "sphere":
        _check_keys(d, where, ("type", "center", "radius"))
        return SphereObstacle(
            check_vec3(d["center"], f"{where}.center"),
            check_positive(d["radius"], f"{where}.radius"),
        )
    if kind == "mesh":
        _check_keys(d, where, ("type", "path"))
        if not isinstance(d["path"], str) or not d["path"]:
            raise SceneError(f"{where}.path: must be a non-empty string, got {d['path']!r}")
        try:
            return load_mesh_obstacle(base_dir / d["path"])
        except SceneError as err:
            raise SceneError(f"{where}.{err}") from err
    if "type" not in d:
        raise SceneError(f"{where}.type: missing required key")
    raise SceneError(
        f"{where}.type: unknown obstacle type {kind!r} (allowed: box, cylinder, sphere, mesh)"
    )


def scene_from_dict(
    d: Mapping[str, Any], base_dir: Path | None = None, name: str = "scene"
) -> Scene:
    """Build a :class:`Scene` from the keys of a scene file.

    Parameters
    ----------
    d : Mapping
        Parsed JSON/YAML with keys ``bounds``, ``start``, ``goal``, ``obstacles`` and
        optionally ``vehicle`` (``radius_m``, default 0.35 m) and ``name``.
    base_dir : Path, optional
        Directory that relative mesh paths are resolved against (default: the current
        working directory).
    name : str
        Scene name used when ``d`` has no ``name`` key.

    Raises
    ------
    SceneError
        With a one-line reason naming the offending key, e.g.
        ``obstacles[2].radius: must be > 0, got -1.0``.
    """
    _check_keys(d, "", ("bounds", "start", "goal", "obstacles"), ("vehicle", "name"))
    bounds = _check_keys(d["bounds"], "bounds", ("min", "max"))
    vehicle = _check_keys(d.get("vehicle", {}), "vehicle", (), ("radius_m",))
    radius_m = check_positive(vehicle.get("radius_m", 0.35), "vehicle.radius_m")
    scene_name = d.get("name", name)
    if not isinstance(scene_name, str):
        raise SceneError(f"name: must be a string, got {scene_name!r}")
    entries = d["obstacles"]
    if isinstance(entries, (str, bytes, Mapping)) or not isinstance(entries, Sequence):
        raise SceneError(f"obstacles: must be a list, got {type(entries).__name__} {entries!r}")
    if len(entries) > MAX_OBSTACLES:
        raise SceneError(
            f"obstacles: {len(entries)} entries, more than the {MAX_OBSTACLES} a scene may hold "
            "(many small shapes go in a mesh file)"
        )
    base = Path.cwd() if base_dir is None else Path(base_dir)
    obstacles = tuple(_obstacle_from_dict(entry, i, base) for i, entry in enumerate(entries))
    return Scene(
        bounds_min_W=check_vec3(bounds["min"], "bounds.min"),
        bounds_max_W=check_vec3(bounds["max"], "bounds.max"),
        start_W=check_vec3(d["start"], "start"),
        goal_W=check_vec3(d["goal"], "goal"),
        vehicle_radius_m=radius_m,
        obstacles=obstacles,
        name=scene_name,
    )


def load_scene(path: str | Path) -> Scene:
    """Read a scene file (``.json``, ``.yaml`` or ``.yml``).

    Mesh paths in the file are relative to the file's directory. The scene's name is the
    file's ``name`` key, else the file stem.

    Raises
    ------
    SceneError
        When the file is missing, unparsable, or its content is invalid (see
        :func:`scene_from_dict`).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".yaml", ".yml"):
        raise SceneError(f"{path.name}: scene file must be .json, .yaml or .yml, got {suffix!r}")
    try:
        text = strict_json.read_text(path, MAX_SCENE_BYTES, "scene file")
    except strict_json.JsonInputError as err:
        raise SceneError(str(err)) from None
    if suffix == ".json":
        try:
            data = strict_json.loads(text)
        except strict_json.JsonInputError as err:
            raise SceneError(f"{path.name}: {err}") from None
    else:
        try:
            data = strict_yaml.loads(text)
        except strict_yaml.YamlInputError as err:
            raise SceneError(f"{path.name}: {err}") from None
    return scene_from_dict(data, base_dir=path.parent, name=path.stem)


def scene_to_dict(scene: Scene, base_dir: Path | None = None) -> dict[str, Any]:
    """The scene as JSON-serialisable scene-file keys; inverse of :func:`scene_from_dict`.

    Parameters
    ----------
    scene : Scene
    base_dir : Path, optional
        When given, mesh paths under it are written relative to it (for a file saved
        there); otherwise mesh paths are absolute.
    """
    obstacles: list[dict[str, Any]] = []
    for ob in scene.obstacles:
        if isinstance(ob, BoxObstacle):
            obstacles.append(
                {
                    "type": "box",
                    "center": ob.center_W.tolist(),
                    "size": ob.size_m.tolist(),
                    "yaw_deg": ob.yaw_deg,
                }
            )
        elif isinstance(ob, CylinderObstacle):
            obstacles.append(
                {
                    "type": "cylinder",
                    "center": ob.center_W.tolist(),
                    "radius": ob.radius_m,
                    "height": ob.height_m,
                }
            )
        elif isinstance(ob, SphereObstacle):
            obstacles.append(
                {"type": "sphere", "center": ob.center_W.tolist(), "radius": ob.radius_m}
            )
        else:
            path = ob.path.resolve()
            if base_dir is not None and path.is_relative_to(Path(base_dir).resolve()):
                path = path.relative_to(Path(base_dir).resolve())
            obstacles.append({"type": "mesh", "path": path.as_posix()})
    return {
        "name": scene.name,
        "bounds": {"min": scene.bounds_min_W.tolist(), "max": scene.bounds_max_W.tolist()},
        "start": scene.start_W.tolist(),
        "goal": scene.goal_W.tolist(),
        "vehicle": {"radius_m": scene.vehicle_radius_m},
        "obstacles": obstacles,
    }
