"""Property tests of the scene and mission loaders: whatever a file holds, the loader gives a
valid object or its own one-line error (SceneError, MissionError), never another exception.

Three kinds of input: any JSON value (random structure), a valid file with one key
replaced by any JSON value (random values where the loader looks), and any bytes.
Derandomised, so that a run is reproducible.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from property_settings import PROPERTY_SETTINGS

from outcrop.flight.mission import Mission, MissionError, load_mission
from outcrop.planning.obstacles import SceneError
from outcrop.planning.scene import Scene, load_scene

SETTINGS = settings(PROPERTY_SETTINGS, max_examples=300)

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([0, -1, 1e-12, 1e12, 1e308, -0.0, 0.35, 3]),
    st.text(max_size=8),
)
json_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=30,
)

VALID_SCENE: dict[str, Any] = {
    "bounds": {"min": [-5, -5, 0], "max": [20, 5, 10]},
    "start": [0, 0, 2],
    "goal": [10, 0, 2],
    "vehicle": {"radius_m": 0.35},
    "obstacles": [
        {"type": "box", "center": [5, 0, 3], "size": [1, 1, 6], "yaw_deg": 20},
        {"type": "cylinder", "center": [8, 2, 3], "radius": 0.5, "height": 6},
        {"type": "sphere", "center": [12, -2, 4], "radius": 1},
    ],
}
SCENE_PLACES = [
    ("bounds",), ("bounds", "min"), ("bounds", "max"), ("start",), ("goal",), ("vehicle",),
    ("vehicle", "radius_m"), ("obstacles",), ("obstacles", 0), ("obstacles", 0, "size"),
    ("obstacles", 0, "yaw_deg"), ("obstacles", 0, "type"), ("obstacles", 1, "radius"),
    ("obstacles", 1, "height"), ("obstacles", 2, "center"), ("name",), ("extra",),
]  # fmt: skip
VALID_MISSION: dict[str, Any] = {
    "waypoints": [[5, 0, 2], [5, 5, 3]],
    "return_home": True,
    "strategy": "sidestep",
    "cruise_speed_m_s": 2.0,
    "sidestep": {"safety_distance_m": 1.0, "step_m": 3.5, "side": "left"},
}
MISSION_PLACES = [
    ("waypoints",), ("waypoints", 0), ("return_home",), ("strategy",), ("cruise_speed_m_s",),
    ("sidestep",), ("sidestep", "side"), ("sidestep", "step_m"), ("clearance_m",),
    ("min_clearance_m",), ("extra",),
]  # fmt: skip


def _replaced(base: dict[str, Any], place: tuple, value: Any) -> dict[str, Any]:
    d = copy.deepcopy(base)
    target: Any = d
    for key in place[:-1]:
        target = target[key]
    target[place[-1]] = value
    return d


def _load_scene(path: Path) -> None:
    try:
        scene = load_scene(path)
    except SceneError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(scene, Scene)
    assert math.isfinite(scene.vehicle_radius_m) and scene.vehicle_radius_m > 0


def _load_mission(path: Path) -> None:
    try:
        mission = load_mission(path)
    except MissionError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(mission, Mission) and len(mission.waypoints_W) >= 1


# (file name, loader check, valid file, places in it where a value is replaced)
LOADERS = {
    "scene": ("s.json", _load_scene, VALID_SCENE, SCENE_PLACES),
    "mission": ("m.json", _load_mission, VALID_MISSION, MISSION_PLACES),
}
KINDS = pytest.mark.parametrize("kind", sorted(LOADERS))


@KINDS
@SETTINGS
@given(value=json_values)
def test_any_json_is_an_object_or_its_own_error(tmp_path: Path, kind: str, value: Any) -> None:
    name, load, _, _ = LOADERS[kind]
    (tmp_path / name).write_text(json.dumps(value))
    load(tmp_path / name)


@KINDS
@SETTINGS
@given(data=st.data())
def test_any_value_anywhere_in_a_valid_file(tmp_path: Path, kind: str, data: Any) -> None:
    name, load, valid, places = LOADERS[kind]
    place, value = data.draw(st.sampled_from(places)), data.draw(json_values)
    (tmp_path / name).write_text(json.dumps(_replaced(valid, place, value)))
    load(tmp_path / name)


@KINDS
@SETTINGS
@given(data=st.binary(max_size=200))
def test_any_bytes_as_a_file(tmp_path: Path, kind: str, data: bytes) -> None:
    name, load, _, _ = LOADERS[kind]
    names = (name, "s.yaml") if kind == "scene" else (name,)
    for file_name in names:
        (tmp_path / file_name).write_bytes(data)
        load(tmp_path / file_name)


def test_the_valid_files_load(tmp_path: Path) -> None:
    (tmp_path / "s.json").write_text(json.dumps(VALID_SCENE))
    assert len(load_scene(tmp_path / "s.json").obstacles) == 3
    (tmp_path / "m.json").write_text(json.dumps(VALID_MISSION))
    assert load_mission(tmp_path / "m.json").strategy == "sidestep"
