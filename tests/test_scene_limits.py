"""Scene files are bounded by what the vehicle and the machine allow, and read strictly."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from outcrop.planning.limits import check_resolution_fits
from outcrop.planning.obstacles import SceneError
from outcrop.planning.scene import MAX_OBSTACLES, load_scene, scene_from_dict


def _scene(**edits: Any) -> dict[str, Any]:
    d: dict[str, Any] = {
        "bounds": {"min": [-5, -5, 0], "max": [20, 5, 10]},
        "start": [0, 0, 2],
        "goal": [10, 0, 2],
        "obstacles": [{"type": "box", "center": [5, 0, 3], "size": [1, 1, 6]}],
    }
    d.update(edits)
    return d


@pytest.mark.parametrize(
    ("edits", "match"),
    [
        ({"bounds": {"min": [-1e6, -1e6, 0], "max": [1e6, 1e6, 20]}},
         r"^bounds: 2e\+06 m along x, more than the 1000 m"),
        ({"obstacles": [{"type": "box", "center": [5, 0, 3], "size": [1e12, 1, 6]}]},
         r"^obstacles\[0\]: 1e\+12 m across, more than the 2000 m"),
        ({"obstacles": [{"type": "sphere", "center": [5e4, 0, 3], "radius": 1}]},
         r"^obstacles\[0\]: reaches more than 1000 m beyond the bounds"),
        ({"obstacles": [{"type": "cylinder", "center": [5, 0, 3], "radius": 1, "height": 1e5}]},
         r"^obstacles\[0\]: 100000 m across"),
        ({"vehicle": {"radius_m": 50}}, r"^vehicle\.radius_m: 50 m, more than the 5 m"),
        ({"start": [0, 0, 0.1]}, r"^start: .* leaves less than the vehicle's radius \(0\.35 m\)"),
        ({"goal": [19.9, 0, 2]}, r"^goal: .* leaves less than the vehicle's radius"),
        ({"obstacles": [{"type": "sphere", "center": [5, 0, 3], "radius": 1}]
          * (MAX_OBSTACLES + 1)},
         r"^obstacles: 100001 entries, more than the 100000"),
    ],
)  # fmt: skip
def test_sizes_beyond_the_limits_are_refused_with_the_limit(edits, match) -> None:
    with pytest.raises(SceneError, match=match):
        scene_from_dict(_scene(**edits))


def test_a_wall_past_the_bounds_is_a_scene() -> None:
    wall = {"type": "box", "center": [5, 0, 3], "size": [1, 200, 6], "yaw_deg": 10}
    assert len(scene_from_dict(_scene(obstacles=[wall])).obstacles) == 1


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('{"start": [0,0,2], "start": [1,0,2]}', r"^s\.json: duplicate key 'start'"),
        ('{"start": [0, Infinity, 2]}', r"^s\.json: Infinity at line 1 column 15 is not JSON"),
        ("[" * 1000 + "]" * 1000, r"^s\.json: nested 1000 deep, more than the 32 levels"),
    ],
)
def test_json_is_read_strictly(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "s.json").write_text(text)
    with pytest.raises(SceneError, match=match):
        load_scene(tmp_path / "s.json")


def test_yaml_is_read_strictly(tmp_path: Path) -> None:
    (tmp_path / "dup.yaml").write_text("start: [0, 0, 2]\nstart: [1, 0, 2]\n")
    with pytest.raises(SceneError, match=r"^dup\.yaml: invalid YAML: duplicate key 'start'"):
        load_scene(tmp_path / "dup.yaml")
    (tmp_path / "deep.yaml").write_text("[" * 5000 + "]" * 5000)
    with pytest.raises(SceneError, match=r"^deep\.yaml: nested too deep"):
        load_scene(tmp_path / "deep.yaml")


def test_a_huge_scene_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    path = tmp_path / "big.json"
    with path.open("w") as f:
        json.dump(_scene(), f)
        f.write(" " * 17_000_000)
    with pytest.raises(SceneError, match=r"big\.json: scene file is 17\.0 MB, more than the 16 MB"):
        load_scene(path)


@pytest.mark.parametrize(
    ("resolution", "match"),
    [
        (0.001, r"^--resolution-m 0\.001: finer than the 0\.01 m"),
        (0.05, r"^--resolution-m 0\.05: cuts the bounds \(2e\+05 m\^3\) into 1\.6e\+09 "
               r"voxels, more than 1e\+09; use 0\.059 m or coarser"),
        (float("nan"), r"^--resolution-m: must be a number > 0"),
    ],
)  # fmt: skip
def test_a_resolution_that_does_not_fit_names_the_finest_that_does(resolution, match) -> None:
    with pytest.raises(SceneError, match=match):
        check_resolution_fits(resolution, [0, 0, 0], [100, 100, 20], "--resolution-m")
    check_resolution_fits(0.059, [0, 0, 0], [100, 100, 20], "--resolution-m")


def test_a_huge_mesh_file_is_refused_before_it_is_read(tmp_path: Path) -> None:
    with (tmp_path / "rock.ply").open("wb") as f:
        f.truncate(1_100_000_000)  # sparse: no disk used
    mesh = {"type": "mesh", "path": "rock.ply"}
    (tmp_path / "s.json").write_text(json.dumps(_scene(obstacles=[mesh])))
    with pytest.raises(SceneError, match=r"rock\.ply' is 1100 MB, more than the 1000 MB"):
        load_scene(tmp_path / "s.json")
