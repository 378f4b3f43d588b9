"""The mapping bench: accuracy measures with known answers, fly-by poses, tables, targets."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from outcrop.flight.bench.mapping import run_mapping_bench
from outcrop.flight.bench.mapping_cases import (
    VGA_SENSOR,
    Flyby,
    bench_sensors,
    flyby_for_scene,
    flyby_poses,
    render_flyby,
)
from outcrop.flight.bench.mapping_report import (
    evaluate_targets,
    format_accuracy_table,
    format_targets_table,
    format_timing_table,
)
from outcrop.flight.bench.surface_accuracy import surface_accuracy, thin_points, voxel_tolerance_m
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig, keys_to_coords
from outcrop.perception.frame import sensor_model
from outcrop.perception.synthetic import NoiseConfig, SyntheticDepthCamera
from outcrop.planning.scene import scene_from_dict
from outcrop.planning.tessellate import scene_triangles


def wall_sd(p):
    """Signed distance to the plane x = 3 m."""
    return np.asarray(p)[:, 0] - 3.0


def test_tolerance_is_half_a_diagonal_plus_one_voxel():
    assert voxel_tolerance_m(0.1) == pytest.approx(0.1 * (1 + math.sqrt(3) / 2))
    with pytest.raises(ValueError, match="resolution_m"):
        voxel_tolerance_m(0.0)


def test_precision_and_recall_on_a_wall_with_known_answers():
    res = 0.1
    on_wall = np.c_[np.full(10, 3.05), -0.95 + 0.1 * np.arange(10), np.full(10, 0.05)]
    outliers = np.array([[3.55, 0.0, 0.05], [2.5, -0.5, 0.05]])  # 0.55 m and 0.5 m off
    occupied = np.vstack([on_wall, outliers])
    # samples at y = -0.5 and -0.05 lie beside occupied voxels; y = 0.5 and 1.0 do not
    surface = np.c_[np.full(4, 3.0), [-0.5, -0.05, 0.5, 1.0], np.full(4, 0.05)]
    acc = surface_accuracy(occupied, surface, wall_sd, voxel_tolerance_m(res))
    assert acc.precision == pytest.approx(10 / 12)
    assert acc.recall == pytest.approx(0.5)
    assert (acc.n_occupied, acc.n_surface) == (12, 4)


def test_accuracy_of_an_empty_map_is_not_a_number_and_shapes_are_checked():
    surface = np.array([[3.0, 0.0, 0.0]])
    acc = surface_accuracy(np.zeros((0, 3)), surface, wall_sd, 0.2)
    assert math.isnan(acc.precision) and acc.recall == 0.0
    assert math.isnan(surface_accuracy(surface, np.zeros((0, 3)), wall_sd, 0.2).recall)
    with pytest.raises(ValueError, match=r"occupied_W must have shape \(N, 3\), got \(3,\)"):
        surface_accuracy(np.zeros(3), surface, wall_sd, 0.2)
    with pytest.raises(ValueError, match="tolerance_m"):
        surface_accuracy(surface, surface, wall_sd, -1.0)


def test_a_noise_free_wall_is_mapped_with_full_precision_and_recall():
    # off the voxel faces (x = 3.03), so that no point ties with the strict half diagonal
    y, z = np.meshgrid(np.linspace(-0.99, 0.99, 67), np.linspace(-0.99, 0.99, 67))
    wall = np.c_[np.full(y.size, 3.03), y.ravel(), z.ravel()]
    occ = OccupancyMap(MappingConfig(resolution_m=0.1))
    occ.insert_points(wall, np.zeros(3))
    centres = keys_to_coords(occ.occupied_keys(), 0.1)
    np.testing.assert_allclose(centres[:, 0], 3.05)
    acc = surface_accuracy(centres, wall, lambda p: p[:, 0] - 3.03, voxel_tolerance_m(0.1))
    assert acc.precision == 1.0 and acc.recall == 1.0
    strict = surface_accuracy(centres, wall, lambda p: p[:, 0] - 3.03, 0.1 * math.sqrt(3) / 2)
    assert strict.precision == 1.0 and strict.recall == 1.0


def test_thinning_keeps_one_point_per_cell_in_order():
    pts = np.array([[0.01, 0, 0], [0.02, 0, 0], [0.31, 0, 0], [0.03, 0.0, 0], [-0.05, 0, 0]])
    np.testing.assert_array_equal(thin_points(pts, 0.1), pts[[0, 2, 4]])
    assert thin_points(np.zeros((0, 3)), 0.1).shape == (0, 3)
    with pytest.raises(ValueError, match="cell_m"):
        thin_points(pts, 0.0)


def test_flyby_poses_run_evenly_from_start_to_end_looking_at_the_face():
    fb = Flyby((2.0, -4.5, 4.0), (38.0, -4.5, 4.0), (0.0, 2.0, 0.0))
    poses = flyby_poses(fb, 5)
    assert poses.shape == (5, 4, 4)
    np.testing.assert_allclose(poses[0, :3, 3], [2.0, -4.5, 4.0])
    np.testing.assert_allclose(poses[-1, :3, 3], [38.0, -4.5, 4.0])
    np.testing.assert_allclose(np.diff(poses[:, 0, 3]), 9.0)
    for p in poses:
        np.testing.assert_allclose(p[:3, :3] @ p[:3, :3].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(p[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)  # optical axis +y
        assert p[2, 1] < 0  # image y (down) points to world -z
    np.testing.assert_allclose(flyby_poses(fb, 1)[0, :3, 3], [20.0, -4.5, 4.0])
    with pytest.raises(ValueError, match="n_frames"):
        flyby_poses(fb, 0)


def test_flyby_validation_and_bundled_flybys():
    with pytest.raises(ValueError, match="not vertical"):
        Flyby((0, 0, 0), (1, 0, 0), (0, 0, -1))
    with pytest.raises(ValueError, match="start_W"):
        Flyby((0, 0), (1, 0, 0), (0, 1, 0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no scripted fly-by"):
        flyby_for_scene("moon")
    assert flyby_for_scene("outcrop_face").look_dir_W == (0.0, 1.0, 0.0)


def test_bench_sensors_include_the_vga_camera():
    sensors = bench_sensors()
    vga = sensors[VGA_SENSOR].intrinsics
    assert (vga.width, vga.height, vga.fx, vga.fy) == (640, 480, 585.0, 585.0)
    assert {"realsense-d435", "teraranger-evo-64px", "terabee-3dcam", "teraranger-evo-60m"} <= set(
        sensors
    )


def test_rendered_surface_samples_are_the_true_hits_within_range():
    scene = scene_from_dict({
        "bounds": {"min": [-10, -20, -10], "max": [20, 20, 20]}, "start": [0, 0, 0],
        "goal": [1, 0, 0],
        "obstacles": [{"type": "box", "center": [3.5, 0, 0], "size": [1, 40, 40]}],
    })  # fmt: skip
    v, t = scene_triangles(scene)
    cam = SyntheticDepthCamera(
        v, t, sensor_model("teraranger-evo-64px"), NoiseConfig(kind="tof", dropout_prob=0.0), seed=0
    )
    poses = flyby_poses(Flyby((0, -1, 0), (0, 1, 0), (1, 0, 0)), 3)
    seq = render_flyby(cam, poses, max_range_m=5.0)
    assert len(seq.frames) == 3 and seq.surface_W.shape == (3 * 64, 3)
    np.testing.assert_allclose(seq.surface_W[:, 0], 3.0, atol=1e-5)
    assert render_flyby(cam, poses, max_range_m=2.9).surface_W.shape == (0, 3)


def timing_row(sensor, res, fast_ms, speedup, iou, pixels=307200):
    return {
        "sensor": sensor, "pixels": pixels, "resolution_m": res, "n_frames": 20,
        "points_per_frame": 250000, "fast_ms": {"median": fast_ms, "p95": 2 * fast_ms},
        "plain_ms": {"median": fast_ms * speedup, "p95": 2 * fast_ms * speedup},
        "speedup_median": speedup, "iou_occupied": iou,
    }  # fmt: skip


def test_timing_table_has_a_line_per_row_with_its_numbers():
    rows = [
        timing_row(VGA_SENSOR, 0.1, 12.345, 25.0, 0.995),
        timing_row("teraranger-evo-64px", 0.05, 0.25, 4.0, 1.0, pixels=64),
    ]
    lines = format_timing_table(rows).splitlines()
    assert len(lines) == 4 and "fast med" in lines[0] and "IoU" in lines[0]
    assert lines[2].startswith(VGA_SENSOR)
    assert "12.35ms" in lines[2] and "308.6ms" in lines[2] and "25.0x" in lines[2]
    assert lines[2].rstrip().endswith("0.995")
    assert "0.05" in lines[3] and "0.25ms" in lines[3]


def accuracy_row(scene, sensor, filtered, precision, recall):
    return {
        "scene": scene, "sensor": sensor, "filtered": filtered, "precision": precision,
        "recall": recall, "n_occupied": 100, "n_surface_samples": 200,
        "precision_strict": precision, "recall_strict": recall,
    }  # fmt: skip


def test_targets_pass_fail_and_skip():
    report = {
        "timing": {"rows": [timing_row(VGA_SENSOR, 0.1, 15.0, 8.0, 0.99),
                            timing_row("teraranger-evo-64px", 0.05, 0.4, 3.0, 1.0, 64),
                            timing_row("teraranger-evo-64px", 0.1, 1.5, 3.0, 1.0, 64)]},
        "accuracy": {
            "pipeline_filtered": {"realsense-d435": True, "teraranger-evo-64px": False},
            "rows": [accuracy_row("outcrop_face", "realsense-d435", False, 0.80, 0.99),
                     accuracy_row("outcrop_face", "realsense-d435", True, 0.97, 0.95),
                     accuracy_row("outcrop_face", "teraranger-evo-64px", False, 0.99,
                                  float("nan"))],
        },
        "kitchen": {"rows": [{"resolution_m": 0.1, "n_frames": 50, "total_s": 2.5}],
                    "note": ""},
    }  # fmt: skip
    status = {t["name"]: t["status"] for t in evaluate_targets(report)}
    assert status["VGA 640x480 @ 0.1 m: fast path median"] == "PASS"
    assert status["VGA 640x480 @ 0.1 m: speed-up over plain insertPointCloud"] == "FAIL"
    assert status["VGA 640x480 @ 0.1 m: occupied IoU fast vs plain"] == "PASS"
    assert status["Evo 64px: fast path median (worst resolution)"] == "FAIL"  # 1.5 ms at 0.1
    assert status["outcrop fly-by @ 0.1 m, realsense-d435: precision"] == "PASS"  # filtered
    assert status["outcrop fly-by @ 0.1 m, realsense-d435: recall"] == "PASS"
    assert status["outcrop fly-by @ 0.1 m, teraranger-evo-64px: precision"] == "PASS"
    assert status["outcrop fly-by @ 0.1 m, teraranger-evo-64px: recall"] == "SKIP"  # NaN
    assert status["kitchen replay (50 frames) @ 0.1 m: total"] == "FAIL"
    assert status["kitchen replay (50 frames) @ 0.05 m: total"] == "SKIP"  # not measured
    text = format_targets_table(evaluate_targets(report))
    assert "FAIL" in text and ">= 10x" in text
    acc_text = format_accuracy_table(report["accuracy"]["rows"])
    assert "filtered" in acc_text and "0.970" in acc_text and "-" in acc_text.splitlines()[-1]


def test_quick_run_writes_mapping_json(tmp_path, capsys):
    assert run_mapping_bench(tmp_path, quick=True) == 0
    report = json.loads((tmp_path / "mapping.json").read_text())
    assert {"timing", "accuracy", "kitchen", "targets", "machine", "runtime_s"} <= set(report)
    assert report["quick"] is True
    sensors = {r["sensor"] for r in report["timing"]["rows"]}
    assert sensors == set(bench_sensors())
    row = report["timing"]["rows"][0]
    assert {"fast_ms", "plain_ms", "speedup_median", "iou_occupied"} <= set(row)
    assert {"median", "p95"} <= set(row["fast_ms"])
    scenes = {r["scene"] for r in report["accuracy"]["rows"]}
    assert scenes == {"outcrop_face", "pillars"}
    acc = report["accuracy"]["rows"][0]
    assert {"precision", "recall", "tolerance_m", "n_occupied", "n_surface_samples"} <= set(acc)
    assert all(t["status"] in ("PASS", "FAIL", "SKIP") for t in report["targets"])
    assert report["kitchen"]["rows"] or report["kitchen"]["note"].startswith("skipped")
    out = capsys.readouterr().out
    assert "targets:" in out and "mapping.json" in out
