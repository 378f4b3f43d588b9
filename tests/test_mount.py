"""The sensor mount file: position and orientation in FRD or FLU, the cam2body it gives, its
errors, and its use for every frame in a flight."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, SCENES

from outcrop.flight.depth_sensor import SceneDepthSensor
from outcrop.perception.mount import (
    FORWARD_CAM2BODY,
    MountError,
    body_to_world,
    load_mount,
    mount_cam2body,
)
from outcrop.planning.scene import load_scene

MOUNTS = REPO / "datasets" / "mounts"


def _looks(cam2body: np.ndarray) -> np.ndarray:
    """The sensor's looking direction (optical z) in body FLU."""
    return cam2body[:3, 2]


def test_the_default_mount_looks_forward_from_the_body_origin(tmp_path: Path) -> None:
    np.testing.assert_array_equal(mount_cam2body([0, 0, 0], [0, 0, 0]), FORWARD_CAM2BODY)
    (tmp_path / "m.yaml").write_text("{}\n")
    np.testing.assert_array_equal(load_mount(tmp_path / "m.yaml"), FORWARD_CAM2BODY)


def test_frd_angles_are_px4_s_and_flu_the_mirror_of_them() -> None:
    s15 = np.sin(np.radians(15))
    up = _looks(mount_cam2body([0, 0, 0], [0, 15, 0], "FRD"))
    np.testing.assert_allclose(up, [np.cos(np.radians(15)), 0, s15], atol=1e-12)  # nose-up
    down = _looks(mount_cam2body([0, 0, 0], [0, 15, 0], "FLU"))
    np.testing.assert_allclose(down, [np.cos(np.radians(15)), 0, -s15], atol=1e-12)
    right = _looks(mount_cam2body([0, 0, 0], [0, 0, 90], "FRD"))
    np.testing.assert_allclose(right, [0, -1, 0], atol=1e-12)  # FLU y is left
    position = mount_cam2body([0.1, 0.2, -0.3], [0, 0, 0], "FRD")[:3, 3]
    np.testing.assert_allclose(position, [0.1, -0.2, 0.3])
    rolled = mount_cam2body([0, 0, 0], [90, 0, 0], "FLU")  # about forward: left goes up,
    np.testing.assert_allclose(rolled[:3, 0], [0, 0, -1], atol=1e-12)  # image right down


def test_the_bundled_mounts_load() -> None:
    front = load_mount(MOUNTS / "thesis_front.yaml")
    np.testing.assert_allclose(front[:3, 3], [0.17, 0.0, 0.03])
    np.testing.assert_allclose(_looks(front), [1, 0, 0], atol=1e-12)
    assert _looks(load_mount(MOUNTS / "tilted_up.yaml"))[2] > 0.25


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("m.yaml", "frame: NED\n", "frame: expected FLU or FRD, got 'NED'"),
        ("m.yaml", "position: [0, 0, 0]\n", "unknown key 'position' (known: frame,"),
        ("m.yaml", "rpy_deg: [0, 0, 0]\nrpy_deg: [0, 9, 0]\n", "duplicate key 'rpy_deg'"),
        ("m.yaml", "rpy_deg: [0, 400, 0]\n", "rpy_deg: [0.0, 400.0, 0.0]: each angle"),
        ("m.yaml", "position_m: [3, 0, 0]\n", "more than 2 m from the body origin"),
        ("m.yaml", "position_m: [0, zero, 0]\n", "position_m: expected three numbers"),
        ("m.yaml", "- 1\n", "expected a mapping"),
        ("m.json", '{"rpy_deg": [0, NaN, 0]}', "NaN at line 1 column 17 is not JSON"),
        ("m.txt", "frame: FRD\n", "a mount file is .yaml, .yml or .json"),
    ],
)
def test_bad_mount_files_name_the_key(tmp_path: Path, name: str, text: str, message: str):
    (tmp_path / name).write_text(text)
    with pytest.raises(MountError) as info:
        load_mount(tmp_path / name)
    assert message in str(info.value) and str(tmp_path / name) in str(info.value)
    assert "\n" not in str(info.value)


def test_every_frame_is_seen_through_the_mount() -> None:
    mount = load_mount(MOUNTS / "tilted_up.yaml")
    sensor = SceneDepthSensor(load_scene(SCENES / "pillars.json"), cam2body=mount)
    position = np.array([1.0, 2.0, 3.0])
    frame = sensor.capture(0.0, position, 0.05, -0.1, 0.7)
    assert frame is not None
    expected = body_to_world(position, 0.05, -0.1, 0.7) @ mount
    np.testing.assert_allclose(frame.cam2world, expected)


def test_fly_uses_the_mount_and_records_it(tmp_path: Path, capsys) -> None:
    from outcrop.flight.cli.main import main

    out = tmp_path / "flight"
    code = main(["fly", "--lockstep", "--sim", str(SCENES / "pillars.json"), "--goal", "12,0,3",
                 "--mount", str(MOUNTS / "tilted_up.yaml"), "--out", str(out)])  # fmt: skip
    summary = json.loads((out / "flight.json").read_text())
    assert code == 0, summary["reason"]
    recorded = np.array(json.loads((out / "sensor.json").read_text())["cam2body"])
    np.testing.assert_allclose(recorded, load_mount(MOUNTS / "tilted_up.yaml"), atol=1e-9)
    capsys.readouterr()
