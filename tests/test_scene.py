"""Scene files: parsing, every validation path, round trip, and the bundled scenes."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from conftest import SCENES

from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    SceneError,
    SphereObstacle,
)
from outcrop.planning.result import PlanStatus
from outcrop.planning.scene import Scene, load_scene, scene_from_dict, scene_to_dict

BUNDLED = ["outcrop_face", "pillars", "window_wall", "mixed"]


def minimal() -> dict[str, Any]:
    """A valid scene with one of each primitive (no mesh)."""
    return {
        "bounds": {"min": [-5, -5, 0], "max": [55, 25, 20]},
        "start": [0, 0, 2],
        "goal": [50, 10, 4],
        "vehicle": {"radius_m": 0.4},
        "obstacles": [
            {"type": "box", "center": [10, 0, 3], "size": [2, 4, 6]},
            {"type": "box", "center": [20, 5, 3], "size": [2, 2, 6], "yaw_deg": 30},
            {"type": "cylinder", "center": [30, 2, 3], "radius": 0.6, "height": 6},
            {"type": "sphere", "center": [40, 8, 4], "radius": 1.5},
        ],
    }


def write_cube_obj(path: Path, center: tuple[float, float, float], half_m: float) -> None:
    """A closed, outward-wound cube as a Wavefront OBJ text file."""
    c = np.asarray(center)
    corners = [
        c + half_m * np.array([sx, sy, sz]) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)
    ]
    faces = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    lines = [f"v {x} {y} {z}" for x, y, z in corners]
    for a, b, cc, d in faces:
        lines += [f"f {a} {b} {cc}", f"f {a} {cc} {d}"]
    path.write_text("\n".join(lines) + "\n")


# --- parsing ---------------------------------------------------------------------------------


def test_parse_minimal_scene() -> None:
    scene = scene_from_dict(minimal(), name="demo")
    assert scene.name == "demo"
    np.testing.assert_array_equal(scene.bounds_min_W, [-5, -5, 0])
    np.testing.assert_array_equal(scene.goal_W, [50, 10, 4])
    assert scene.start_W.dtype == np.float64
    assert scene.vehicle_radius_m == 0.4
    kinds = [type(ob) for ob in scene.obstacles]
    assert kinds == [BoxObstacle, BoxObstacle, CylinderObstacle, SphereObstacle]
    assert scene.obstacles[0].yaw_deg == 0.0
    assert scene.obstacles[1].yaw_deg == 30.0
    np.testing.assert_array_equal(scene.obstacles[0].size_m, [2, 4, 6])


def test_defaults_and_name_key() -> None:
    d = minimal()
    del d["vehicle"]
    d["name"] = "from-file"
    scene = scene_from_dict(d, name="ignored")
    assert scene.vehicle_radius_m == 0.35
    assert scene.name == "from-file"


def test_scene_is_frozen_and_arrays_read_only() -> None:
    scene = scene_from_dict(minimal())
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.name = "x"  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        scene.start_W[0] = 1.0


def test_start_inside_obstacle_is_left_to_the_planner() -> None:
    d = minimal()
    d["start"] = [10, 0, 3]  # the centre of the first box
    scene = scene_from_dict(d)
    assert scene.geometry.signed_distance(scene.start_W[None])[0] < 0


def test_load_json_and_yaml(tmp_path: Path) -> None:
    (tmp_path / "a.json").write_text(json.dumps(minimal()))
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(minimal()))
    a, b = load_scene(tmp_path / "a.json"), load_scene(tmp_path / "b.yaml")
    assert (a.name, b.name) == ("a", "b")
    np.testing.assert_array_equal(a.goal_W, b.goal_W)
    assert len(a.obstacles) == len(b.obstacles) == 4


def test_mesh_path_is_relative_to_scene_file(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    write_cube_obj(tmp_path / "meshes" / "cube.obj", (20, 0, 3), 1.0)
    d = minimal()
    d["obstacles"] = [{"type": "mesh", "path": "meshes/cube.obj"}]
    (tmp_path / "s.json").write_text(json.dumps(d))
    scene = load_scene(tmp_path / "s.json")
    mesh = scene.obstacles[0]
    assert isinstance(mesh, MeshObstacle)
    assert mesh.vertices_W.shape == (8, 3) and mesh.triangles.shape == (12, 3)
    assert mesh.triangles.dtype == np.int64
    assert mesh.path == (tmp_path / "meshes" / "cube.obj").resolve()


# --- validation: every path raises SceneError naming the key -------------------------------


def _set(d: dict[str, Any], path: str, value: Any) -> None:
    """Set d[...] by a dotted path with list indices, e.g. 'obstacles.2.radius'."""
    keys: list[Any] = [int(k) if k.isdigit() else k for k in path.split(".")]
    for k in keys[:-1]:
        d = d[k]
    d[keys[-1]] = value


def _del(d: dict[str, Any], path: str) -> None:
    keys: list[Any] = [int(k) if k.isdigit() else k for k in path.split(".")]
    for k in keys[:-1]:
        d = d[k]
    del d[keys[-1]]


NAN = float("nan")
INF = float("inf")

BAD_VALUES = [
    ("colour", "red", r"^colour: unknown key"),
    ("obstacles.3.colour", "red", r"^obstacles\[3\]\.colour: unknown key"),
    ("obstacles.0.radius", 1.0, r"^obstacles\[0\]\.radius: unknown key"),
    ("obstacles.2.type", "cone", r"^obstacles\[2\]\.type: unknown obstacle type 'cone'"),
    ("vehicle.mass_kg", 1.5, r"^vehicle\.mass_kg: unknown key"),
    ("bounds.centre", [0, 0, 0], r"^bounds\.centre: unknown key"),
    ("start", [0, 0], r"^start: must have 3 elements, got 2"),
    ("goal", [1, 2, 3, 4], r"^goal: must have 3 elements, got 4"),
    ("obstacles.0.center", [1, 2], r"^obstacles\[0\]\.center: must have 3 elements"),
    ("obstacles.0.size", "2x4x6", r"^obstacles\[0\]\.size: must be a list of 3 numbers"),
    ("bounds.min", 5, r"^bounds\.min: must be a list of 3 numbers"),
    ("start", [NAN, 0, 2], r"^start\[0\]: must be finite, got nan"),
    ("goal", [50, INF, 4], r"^goal\[1\]: must be finite, got inf"),
    ("bounds.max", [55, 25, NAN], r"^bounds\.max\[2\]: must be finite"),
    ("obstacles.3.radius", INF, r"^obstacles\[3\]\.radius: must be finite"),
    ("obstacles.1.yaw_deg", NAN, r"^obstacles\[1\]\.yaw_deg: must be finite"),
    ("obstacles.2.center", [30, NAN, 3], r"^obstacles\[2\]\.center\[1\]: must be finite"),
    ("obstacles.3.radius", "1.5", r"^obstacles\[3\]\.radius: must be a number, got '1.5'"),
    ("obstacles.2.height", True, r"^obstacles\[2\]\.height: must be a number, got True"),
    ("obstacles.3.radius", -1.0, r"^obstacles\[3\]\.radius: must be > 0, got -1\.0"),
    ("obstacles.2.radius", 0, r"^obstacles\[2\]\.radius: must be > 0, got 0\.0"),
    ("obstacles.2.height", -6, r"^obstacles\[2\]\.height: must be > 0, got -6\.0"),
    ("obstacles.0.size", [2, 0, 6], r"^obstacles\[0\]\.size\[1\]: must be > 0, got 0\.0"),
    ("obstacles.1.size", [2, 2, -1], r"^obstacles\[1\]\.size\[2\]: must be > 0"),
    ("bounds.min", [-5, 25, 0], r"^bounds: min must be < max on every axis"),
    ("bounds.max", [-10, 25, 20], r"^bounds: min must be < max on every axis"),
    ("vehicle.radius_m", 0.0, r"^vehicle\.radius_m: must be > 0, got 0\.0"),
    ("vehicle.radius_m", -0.3, r"^vehicle\.radius_m: must be > 0"),
    ("start", [-6, 0, 2], r"^start: \[-6\.0, 0\.0, 2\.0\] leaves less than the vehicle's radius"),
    ("goal", [50, 10, 20.5], r"^goal: \[50\.0, 10\.0, 20\.5\] leaves less than the"),
    ("obstacles", {"type": "box"}, r"^obstacles: must be a list"),
    ("obstacles.1", [1, 2, 3], r"^obstacles\[1\]: must be a mapping"),
    ("bounds", [[0, 0, 0], [1, 1, 1]], r"^bounds: must be a mapping"),
    ("vehicle", 0.35, r"^vehicle: must be a mapping"),
    ("name", 7, r"^name: must be a string"),
]


@pytest.mark.parametrize(("key", "value", "match"), BAD_VALUES)
def test_bad_value_raises_scene_error(key: str, value: Any, match: str) -> None:
    d = minimal()
    _set(d, key, value)
    with pytest.raises(SceneError, match=match) as info:
        scene_from_dict(d)
    assert info.value.status is PlanStatus.INVALID_SCENE
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


MISSING = [
    ("bounds", r"^bounds: missing required key"),
    ("start", r"^start: missing required key"),
    ("goal", r"^goal: missing required key"),
    ("obstacles", r"^obstacles: missing required key"),
    ("bounds.max", r"^bounds\.max: missing required key"),
    ("obstacles.0.size", r"^obstacles\[0\]\.size: missing required key"),
    ("obstacles.2.height", r"^obstacles\[2\]\.height: missing required key"),
    ("obstacles.3.center", r"^obstacles\[3\]\.center: missing required key"),
    ("obstacles.1.type", r"^obstacles\[1\]\.type: missing required key"),
]


@pytest.mark.parametrize(("key", "match"), MISSING)
def test_missing_key_raises_scene_error(key: str, match: str) -> None:
    d = minimal()
    _del(d, key)
    with pytest.raises(SceneError, match=match):
        scene_from_dict(d)


def test_top_level_must_be_a_mapping() -> None:
    with pytest.raises(SceneError, match=r"^scene: must be a mapping"):
        scene_from_dict([1, 2, 3])  # type: ignore[arg-type]


def _with_mesh(path: str) -> dict[str, Any]:
    d = minimal()
    d["obstacles"].append({"type": "mesh", "path": path})
    return d


def test_missing_mesh_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"^obstacles\[4\]\.path: mesh file not found"):
        scene_from_dict(_with_mesh("nowhere.ply"), base_dir=tmp_path)


def test_mesh_path_must_be_a_string(tmp_path: Path) -> None:
    d = minimal()
    d["obstacles"].append({"type": "mesh", "path": 3})
    with pytest.raises(SceneError, match=r"^obstacles\[4\]\.path: must be a non-empty string"):
        scene_from_dict(d, base_dir=tmp_path)


def test_unreadable_mesh_file(tmp_path: Path) -> None:
    (tmp_path / "junk.ply").write_bytes(b"\x00\x01 this is not a ply file" * 10)
    with pytest.raises(SceneError, match=r"^obstacles\[4\]\.path: cannot use mesh file"):
        scene_from_dict(_with_mesh("junk.ply"), base_dir=tmp_path)


def test_mesh_file_of_unknown_type(tmp_path: Path) -> None:
    (tmp_path / "rock.txt").write_text("1 2 3\n")
    with pytest.raises(SceneError, match=r"^obstacles\[4\]\.path: .*suffix must be one of"):
        scene_from_dict(_with_mesh("rock.txt"), base_dir=tmp_path)


def test_mesh_without_triangles(tmp_path: Path) -> None:
    (tmp_path / "cloud.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
    )
    with pytest.raises(SceneError, match=r"^obstacles\[4\]\.path: .*has no triangles"):
        scene_from_dict(_with_mesh("cloud.ply"), base_dir=tmp_path)


def test_load_scene_file_errors(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"cannot read scene file"):
        load_scene(tmp_path / "absent.json")
    (tmp_path / "broken.json").write_text('{"bounds": ')
    with pytest.raises(SceneError, match=r"^broken\.json: invalid JSON at line 1"):
        load_scene(tmp_path / "broken.json")
    (tmp_path / "broken.yaml").write_text("bounds: [1, 2\n")
    with pytest.raises(SceneError, match=r"^broken\.yaml: invalid YAML"):
        load_scene(tmp_path / "broken.yaml")
    (tmp_path / "scene.toml").write_text("")
    with pytest.raises(SceneError, match=r"must be \.json, \.yaml or \.yml"):
        load_scene(tmp_path / "scene.toml")


def test_nan_literal_in_json_file(tmp_path: Path) -> None:
    text = json.dumps(minimal()).replace('"start": [0, 0, 2]', '"start": [0, NaN, 2]')
    (tmp_path / "nan.json").write_text(text)
    with pytest.raises(SceneError, match=r"^nan\.json: NaN at line 1 column \d+ is not JSON"):
        load_scene(tmp_path / "nan.json")


def test_dataclasses_validate_direct_construction() -> None:
    with pytest.raises(SceneError, match=r"SphereObstacle\.radius_m: must be > 0"):
        SphereObstacle(np.zeros(3), -1.0)
    with pytest.raises(SceneError, match=r"BoxObstacle\.center_W: must have shape \(3,\)"):
        BoxObstacle(np.zeros(2), np.ones(3))
    with pytest.raises(SceneError, match=r"MeshObstacle\.triangles: indices must lie in"):
        MeshObstacle(Path("x.ply"), np.zeros((3, 3)), np.array([[0, 1, 3]]))
    with pytest.raises(SceneError, match=r"^start: .* leaves less than the vehicle's radius"):
        Scene(np.zeros(3), np.ones(3), np.full(3, 2.0), np.full(3, 0.5))


# --- round trip and bundled scenes -----------------------------------------------------------


def _assert_same_scene(a: Scene, b: Scene) -> None:
    for attr in ("bounds_min_W", "bounds_max_W", "start_W", "goal_W"):
        np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
    assert (a.name, a.vehicle_radius_m) == (b.name, b.vehicle_radius_m)
    assert len(a.obstacles) == len(b.obstacles)
    for oa, ob in zip(a.obstacles, b.obstacles, strict=True):
        assert type(oa) is type(ob)
        for f in dataclasses.fields(oa):
            va, vb = getattr(oa, f.name), getattr(ob, f.name)
            if isinstance(va, np.ndarray):
                np.testing.assert_array_equal(va, vb)
            else:
                assert va == vb


def test_round_trip_through_json() -> None:
    original = load_scene(SCENES / "mixed.json")  # has every type, a yawed box and a mesh
    text = json.dumps(scene_to_dict(original))
    _assert_same_scene(original, scene_from_dict(json.loads(text)))


def test_round_trip_with_relative_mesh_path(tmp_path: Path) -> None:
    original = load_scene(SCENES / "mixed.json")
    d = scene_to_dict(original, base_dir=SCENES)
    assert d["obstacles"][-1]["path"] == "boulder.ply"
    _assert_same_scene(original, scene_from_dict(copy.deepcopy(d), base_dir=SCENES))


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scene_is_sensible(name: str) -> None:
    scene = load_scene(SCENES / f"{name}.json")
    assert scene.name == name
    margin = scene.vehicle_radius_m + 1.0
    ends = np.stack([scene.start_W, scene.goal_W])
    assert np.all(scene.geometry.signed_distance(ends) >= margin)
    assert np.all(ends > scene.bounds_min_W) and np.all(ends < scene.bounds_max_W)
    # The straight line is blocked for the vehicle: planning has something to do.
    line = scene.start_W + np.linspace(0.0, 1.0, 4001)[:, None] * (scene.goal_W - scene.start_W)
    assert scene.geometry.signed_distance(line).min() < scene.vehicle_radius_m
    # Obstacles lie (at least partly) inside the bounds.
    assert np.all(scene.geometry.obstacles_min_W < scene.bounds_max_W)
    assert np.all(scene.geometry.obstacles_max_W > scene.bounds_min_W)


def test_outcrop_face_is_a_small_watertight_wall() -> None:
    scene = load_scene(SCENES / "outcrop_face.json")
    face = scene.obstacles[0]
    assert isinstance(face, MeshObstacle)
    assert face.path.stat().st_size < 1_000_000
    lo, hi = face.vertices_W.min(axis=0), face.vertices_W.max(axis=0)
    assert math.isclose(hi[0] - lo[0], 40.0) and math.isclose(hi[2] - lo[2], 15.0)
    assert sum(isinstance(ob, SphereObstacle) for ob in scene.obstacles) >= 2
    # Inside the wall the distance is negative (watertight: signed).
    assert scene.geometry.signed_distance(np.array([[20.0, 4.0, 7.0]]))[0] < -1.0
    # The start is 3-4 m in front of the face.
    assert 3.0 <= scene.geometry.nearest_distance(scene.start_W) <= 4.0
