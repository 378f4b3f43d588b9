"""`outcrop replay` and `outcrop plan --map` on recorded and synthetic datasets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from outcrop.flight.cli.main import main
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_compare import occupied_iou
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.perception.dataset import DepthDataset
from outcrop.perception.dataset_writer import DatasetWriter
from outcrop.perception.frame import sensor_model
from outcrop.perception.synthetic import NoiseConfig, SyntheticDepthCamera, look_at
from outcrop.planning.scene import scene_from_dict
from outcrop.planning.tessellate import scene_triangles

PLAN_KEYS = {"status", "planner", "fallback", "path", "length_m", "min_clearance_m", "time_ms",
             "metrics"}  # fmt: skip


@pytest.fixture
def wall_dataset(tmp_path):
    """Ten synthetic RealSense frames of a wall with a pillar before it, seen while sliding."""
    scene = scene_from_dict({
        "bounds": {"min": [-2, -6, 0], "max": [8, 6, 5]}, "start": [0, 0, 1.5],
        "goal": [1, 0, 1.5],
        "obstacles": [{"type": "box", "center": [6.0, 0, 2.5], "size": [0.5, 12, 5]},
                      {"type": "cylinder", "center": [3.0, 0.3, 2.5], "radius": 0.4,
                       "height": 5}],
    })  # fmt: skip
    v, t = scene_triangles(scene)
    cam = SyntheticDepthCamera(v, t, sensor_model("realsense-d435"), NoiseConfig(), seed=0)
    root = tmp_path / "wall"
    with DatasetWriter(root, sensor_model("realsense-d435")) as writer:
        for i, y in enumerate(np.linspace(-1.0, 1.0, 10)):
            writer.write(cam.render(look_at([0, y, 1.5], [6, y, 1.5]), timestamp_s=0.1 * i))
    return root


def test_replay_writes_map_obstacles_timings_picture_and_plan(wall_dataset, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["replay", str(wall_dataset), "--out", str(out), "--goal", "4.5,-2.0,1.5",
            "--resolution-m", "0.1"]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    for name in ("map.bt", "obstacles.json", "timings.json", "map.png", "plan.json"):
        assert (out / name).exists(), name
    obstacles = json.loads((out / "obstacles.json").read_text())
    lo = np.array([b["lo"] for b in obstacles["boxes"]])
    assert obstacles["n_boxes"] == len(lo) > 0
    assert lo[:, 0].min() >= 2.5 - 0.1  # the pillar's front face at x = 2.6 m and the wall
    timings = json.loads((out / "timings.json").read_text())
    assert timings["frames_used"] == 10 and timings["skipped"] == {}
    plan = json.loads((out / "plan.json").read_text())
    assert set(plan) == PLAN_KEYS and plan["status"] == "EXACT"
    assert "replayed 10 frames" in capsys.readouterr().out
    # the saved map plans again through `outcrop plan --map`
    args = ["plan", "--map", str(out / "map.bt"), "--start", "0,0,1.5", "--goal", "4.5,-2.0,1.5",
            "--unknown", "free", "--json", str(tmp_path / "p.json")]  # fmt: skip
    assert main(args) == 0
    again = json.loads((tmp_path / "p.json").read_text())
    assert again["status"] == "EXACT" and again["metrics"]["unknown_policy"] == "free"
    assert again["min_clearance_m"] >= 0.45


def test_replay_and_plan_map_refuse_bad_input_in_one_line(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not exist" in err
    out = tmp_path / "p.json"
    assert main(["plan", "--map", str(tmp_path / "no.bt"), "--start", "0,0,1", "--goal",
                 "1,0,1", "--json", str(out)]) == 1  # fmt: skip
    assert json.loads(out.read_text())["status"] == "INVALID_SCENE"
    assert main(["plan", "--map", str(tmp_path / "no.bt"), "--json", str(out), "--force"]) == 1
    assert "--start" in json.loads(out.read_text())["metrics"]["reason"]
    assert main(["plan", "--json", str(out)]) == 2
    capsys.readouterr()


def test_the_real_kitchen_sequence_replays_into_one_map(shared_data, tmp_path, capsys):
    out = tmp_path / "kitchen"
    assert main(["replay", str(shared_data / "kitchen_7scenes"), "--out", str(out)]) == 0
    timings = json.loads((out / "timings.json").read_text())
    assert timings["frames_used"] == 50
    assert timings["occupied_boxes"] > 100
    capsys.readouterr()


def test_the_kitchen_surfaces_stay_thin_when_fused_from_many_frames(shared_data):
    """Fused from 50 poses, a surface stays one surface: along each viewing ray, within
    ±0.3 m of the hit, the map has about as many occupied voxels as a surface one voxel thick
    crossed at an angle (median 3).  Shifting every other pose by 15 cm smears the surfaces
    (median 5, p90 8 measured) and fails this test."""
    from dataclasses import replace

    from outcrop.mapping.occupancy import OccupancyMap
    from outcrop.mapping.occupancy_types import MappingConfig, Occupancy, coords_to_keys
    from outcrop.perception.dataset import DepthDataset
    from outcrop.perception.filters import DepthFilterConfig, filter_depth

    res = 0.05
    occ = OccupancyMap(MappingConfig(resolution_m=res, max_range_m=5.0))
    filters = DepthFilterConfig(max_range_m=5.0)
    frames = []
    for frame in DepthDataset.open(shared_data / "kitchen_7scenes"):
        frame = replace(frame, depth_m=filter_depth(frame.depth_m, filters))
        occ.insert_points(frame.points_W(), frame.origin_W)
        frames.append(frame)
    steps = np.arange(-0.3, 0.3001, 0.02)
    counts = []
    for frame in frames[::10]:
        pts = frame.points_W()[::200]
        rays = pts - frame.origin_W
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        samples = (pts[:, None, :] + steps[None, :, None] * rays[:, None, :]).reshape(-1, 3)
        occupied = (occ.query(samples) == int(Occupancy.OCCUPIED)).reshape(len(pts), -1)
        keys = coords_to_keys(samples, res).reshape(len(pts), len(steps), 3)
        counts += [len({tuple(k) for k in keys[j][occupied[j]]}) for j in range(len(pts))]
    assert len(frames) == 50 and len(counts) > 1000
    assert np.median(counts) <= 3
    assert np.percentile(counts, 90) <= 5


def test_the_real_freiburg_octomap_is_plannable(shared_data, tmp_path, capsys):
    """fr_078_tidyup.bt (laser-built, 0.05 m): its 234k occupied voxels merge into boxes
    that the default planner plans through, with clearance measured against them."""
    out = tmp_path / "fr.json"
    args = ["plan", "--map", str(shared_data / "octomaps" / "fr_078_tidyup.bt"),
            "--start=-2.62,-2.82,1.5", "--goal=-0.93,-2.12,1.48", "--unknown", "free",
            "--json", str(out)]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    result = json.loads(out.read_text())
    assert result["status"] == "EXACT"
    assert result["metrics"]["map_resolution_m"] == 0.05
    assert result["metrics"]["occupied_boxes"] > 10000
    assert result["min_clearance_m"] >= 0.45


def test_no_filter_fuses_the_frames_as_recorded(shared_data, tmp_path, capsys):
    """With --no-filter the replay's map is a plain OctoMap fusion of the recorded frames
    (its fast insertion against OctoMap's own, on the real kitchen sequence)."""
    kitchen = shared_data / "kitchen_7scenes"
    assert main(["replay", str(kitchen), "--out", str(tmp_path / "r"), "--no-filter"]) == 0
    capsys.readouterr()
    replayed = OccupancyMap.load(tmp_path / "r" / "map.bt")
    source = DepthDataset.open(kitchen)
    config = MappingConfig(resolution_m=0.05, max_range_m=source.sensor.model.max_range_m)
    plain = OccupancyMap(config)
    for frame in source:
        plain.insert_points_plain(frame.points_W(), frame.origin_W)
    assert occupied_iou(replayed, plain) >= 0.97
    timings = json.loads((tmp_path / "r" / "timings.json").read_text())
    assert timings["filtered"] is False
