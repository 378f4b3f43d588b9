"""FlightRecorder: a synthetic flight written, finished and read back (the replay's view)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from outcrop.flight.cli.flight_plots import plot_recording
from outcrop.flight.recording import (
    EVENTS_FILE,
    PLANS_FILE,
    TELEMETRY_FILE,
    TELEMETRY_HEADER,
    FlightRecorder,
    TelemetryRow,
    read_plans,
    read_telemetry,
)
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.perception.dataset import DepthDataset
from outcrop.perception.dataset_format import INCOMPLETE_MARKER
from outcrop.perception.frame import SENSORS, DepthFrame

SENSOR = SENSORS["terabee-3dcam"]
# Forward-looking camera: optical z = body x (forward), optical x = -body y, optical y = -body z.
CAM2BODY = np.array(
    [[0.0, 0.0, 1.0, 0.1], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, -0.05], [0.0, 0.0, 0.0, 1.0]]
)
RADIUS_M = 8.0  # the vehicle flies a quarter circle of this radius [m] at 2 m height
N_ROWS = 200
DT_S = 0.05
OBST_LO = np.array([[3.0, 4.0, 0.0], [9.0, 1.0, 0.0]])
OBST_HI = np.array([[4.0, 5.0, 3.0], [10.0, 3.0, 4.0]])
WAYPOINTS = np.array([[5.66, 2.34, 2.0], [8.0, 8.0, 2.0]])
SUMMARY = {
    "status": "REACHED", "reason": None, "time_s": 9.95, "distance_m": 12.57,
    "min_clearance_m": 0.74, "replans": 2, "fallbacks": 1, "failsafes": ["BRAKE"],
    "recording": "out/flight-test",
}  # fmt: skip


def _state(i: int) -> TelemetryRow:
    """Row i of the synthetic flight: along the arc, heading tangent, set point 0.5 s ahead."""
    t = i * DT_S
    theta = 0.5 * math.pi * i / (N_ROWS - 1)
    ahead = min(theta + 0.05, 0.5 * math.pi)
    rate = 0.5 * math.pi / ((N_ROWS - 1) * DT_S)  # [rad/s]
    return TelemetryRow(
        t_s=t,
        position_W=np.array([RADIUS_M * math.sin(theta), RADIUS_M * (1 - math.cos(theta)), 2.0]),
        velocity_W=RADIUS_M * rate * np.array([math.cos(theta), math.sin(theta), 0.0]),
        roll_rad=0.05 * math.sin(3 * t),
        pitch_rad=-0.08,
        yaw_rad=theta,
        setpoint_W=None if i < 10 else np.array(
            [RADIUS_M * math.sin(ahead), RADIUS_M * (1 - math.cos(ahead)), 2.0]
        ),
        mode="TAKEOFF" if i < 10 else "MISSION",
    )  # fmt: skip


def _frame(row: TelemetryRow, depth_m: float) -> DepthFrame:
    """A constant-depth frame seen from the vehicle's pose (yaw only)."""
    c, s = math.cos(row.yaw_rad), math.sin(row.yaw_rad)
    body2world = np.eye(4)
    body2world[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    body2world[:3, 3] = row.position_W
    intr = SENSOR.intrinsics
    depth = np.full((intr.height, intr.width), depth_m, dtype=np.float32)
    return DepthFrame(depth, intr, body2world @ CAM2BODY, row.t_s, SENSOR.name)


def _record(root: Path, rec: FlightRecorder) -> tuple[list[DepthFrame], OccupancyMap]:
    """Write the synthetic flight: 200 rows, 3 frames, 2 plans, 1 event."""
    frames = []
    for i in range(N_ROWS):
        row = _state(i)
        rec.add_telemetry(row)
        if i in (40, 100, 160):
            frames.append(_frame(row, 2.0 + i / 100))
            rec.add_frame(frames[-1])
    start = _state(0).position_W
    rec.add_plan(0.5, start, WAYPOINTS[-1], np.array([start, WAYPOINTS[0], WAYPOINTS[1]]),
                 "EXACT", None, 3.2, None)  # fmt: skip
    rec.add_event(4.2, "BRAKE", "depth stale for 0.62 s")
    arc = np.array([_state(i).position_W for i in range(0, N_ROWS, 20)] + [WAYPOINTS[-1]])
    rec.add_plan(4.5, _state(90).position_W, WAYPOINTS[-1], arc, "APPROXIMATE", "RRTConnect",
                 12.5, "new obstacle on the path")  # fmt: skip
    occupancy = OccupancyMap(MappingConfig(resolution_m=0.2))
    for f in frames:
        occupancy.insert_points(f.points_W(), f.origin_W)
    return frames, occupancy


@pytest.fixture
def finished(tmp_path: Path) -> tuple[Path, list[DepthFrame], OccupancyMap]:
    root = tmp_path / "flight"
    with FlightRecorder(root, SENSOR, CAM2BODY) as rec:
        assert (root / INCOMPLETE_MARKER).exists()
        frames, occupancy = _record(root, rec)
        rec.finish(SUMMARY, occupancy, lambda r: plot_recording(r, OBST_LO, OBST_HI, WAYPOINTS))
    return root, frames, occupancy


def test_finish_removes_marker_and_writes_summary(finished) -> None:
    root, _, _ = finished
    assert not (root / INCOMPLETE_MARKER).exists()
    assert json.loads((root / "flight.json").read_text()) == SUMMARY


def test_telemetry_header_is_exact_and_round_trips(finished) -> None:
    root, _, _ = finished
    lines = (root / TELEMETRY_FILE).read_text().splitlines()
    assert lines[0] == (
        "t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,roll_deg,pitch_deg,yaw_deg,"
        "sp_x_m,sp_y_m,sp_z_m,mode"
    )
    assert lines[0].split(",") == list(TELEMETRY_HEADER)
    assert lines[1].split(",")[10:13] == ["", "", ""]  # no set point during take-off
    log = read_telemetry(root / TELEMETRY_FILE)
    assert len(log) == N_ROWS
    rows = [_state(i) for i in range(N_ROWS)]
    np.testing.assert_allclose(log.t_s, [r.t_s for r in rows], atol=1e-6)
    np.testing.assert_allclose(log.position_W, [r.position_W for r in rows], atol=5e-4)
    np.testing.assert_allclose(log.velocity_W, [r.velocity_W for r in rows], atol=5e-4)
    rpy_deg = np.degrees([[r.roll_rad, r.pitch_rad, r.yaw_rad] for r in rows])
    np.testing.assert_allclose(log.rpy_deg, rpy_deg, atol=5e-3)
    assert np.all(np.isnan(log.setpoint_W[:10]))
    setpoints = np.array([_state(i).setpoint_W for i in range(10, N_ROWS)], dtype=np.float64)
    np.testing.assert_allclose(log.setpoint_W[10:], setpoints, atol=5e-4)
    assert log.mode == tuple(r.mode for r in rows)


def test_plans_and_events_read_back(finished) -> None:
    root, _, _ = finished
    plans = read_plans(root / PLANS_FILE)
    assert [p["status"] for p in plans] == ["EXACT", "APPROXIMATE"]
    assert plans[0]["fallback"] is None and plans[1]["fallback"] == "RRTConnect"
    assert plans[1]["reason"] == "new obstacle on the path"
    assert plans[1]["time_ms"] == 12.5
    np.testing.assert_allclose(plans[0]["path_W"][-1], WAYPOINTS[-1])
    assert np.asarray(plans[1]["path_W"]).shape == (11, 3)
    events = [json.loads(line) for line in (root / EVENTS_FILE).read_text().splitlines()]
    assert events == [{"t_s": 4.2, "kind": "BRAKE", "cause": "depth stale for 0.62 s"}]


def test_map_loads_with_the_same_occupied_voxels(finished) -> None:
    root, _, occupancy = finished
    loaded = OccupancyMap.load(root / "map.bt")
    assert loaded.resolution_m == pytest.approx(0.2)
    expected = np.sort(occupancy.occupied_keys(), axis=0)
    assert len(expected) > 0
    np.testing.assert_array_equal(np.sort(loaded.occupied_keys(), axis=0), expected)


def test_pictures_are_written(finished) -> None:
    root, _, _ = finished
    for name in ("flight_path.png", "flight_xyz.png", "flight_attitude.png"):
        image = cv2.imread(str(root / name))
        assert image is not None, name
        assert image.shape[0] > 300 and image.shape[1] > 300
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # not a blank canvas


def test_depth_dataset_reads_frames_with_poses(finished) -> None:
    root, frames, _ = finished
    dataset = DepthDataset.open(root)
    assert not dataset.incomplete
    assert dataset.sensor.cam2body is not None
    np.testing.assert_allclose(dataset.sensor.cam2body, CAM2BODY)
    read = list(dataset)
    assert dataset.summary.n_read == len(frames) == len(read)
    for got, want in zip(read, frames, strict=True):
        assert got.timestamp_s == pytest.approx(want.timestamp_s, abs=1e-6)
        np.testing.assert_allclose(got.cam2world, want.cam2world, atol=1e-6)
        np.testing.assert_allclose(got.depth_m, want.depth_m, atol=5e-4)


def test_exception_in_with_block_aborts_and_keeps_marker(tmp_path: Path) -> None:
    root = tmp_path / "flight"
    with pytest.raises(RuntimeError, match="link lost"):
        with FlightRecorder(root, SENSOR, CAM2BODY) as rec:
            row = _state(40)
            rec.add_telemetry(row)
            rec.add_frame(_frame(row, 2.0))
            raise RuntimeError("link lost")
    assert (root / INCOMPLETE_MARKER).exists()
    assert not (root / "flight.json").exists()
    assert len(read_telemetry(root / TELEMETRY_FILE)) == 1  # what was written is kept
    dataset = DepthDataset.open(root)
    assert dataset.incomplete
    assert len(list(dataset)) == 1
    assert "INCOMPLETE" in dataset.summary.describe()
    with pytest.raises(RuntimeError, match="closed"):
        rec.add_telemetry(row)


def test_leaving_without_finish_aborts(tmp_path: Path) -> None:
    root = tmp_path / "flight"
    with FlightRecorder(root, SENSOR, CAM2BODY) as rec:
        rec.add_event(1.0, "HOLD", "operator")
    assert (root / INCOMPLETE_MARKER).exists()


def test_abort_keeps_marker(tmp_path: Path) -> None:
    rec = FlightRecorder(tmp_path / "flight", SENSOR, CAM2BODY)
    rec.add_frame(_frame(_state(0), 3.0))
    rec.abort()
    assert (tmp_path / "flight" / INCOMPLETE_MARKER).exists()
    assert DepthDataset.open(tmp_path / "flight").incomplete


def test_failed_finish_keeps_marker(tmp_path: Path) -> None:
    root = tmp_path / "flight"
    rec = FlightRecorder(root, SENSOR, CAM2BODY)
    rec.add_telemetry(_state(0))
    with pytest.raises(ValueError, match=r"obstacles_lo_W .* differ"):
        rec.finish(
            SUMMARY,
            OccupancyMap(MappingConfig()),
            lambda r: plot_recording(r, OBST_LO, OBST_HI[:1], WAYPOINTS),
        )
    assert (root / INCOMPLETE_MARKER).exists()


def test_refuses_a_folder_in_use(tmp_path: Path) -> None:
    (tmp_path / "flight").mkdir()
    (tmp_path / "flight" / "other.txt").write_text("x")
    with pytest.raises(ValueError, match="not an empty folder"):
        FlightRecorder(tmp_path / "flight", SENSOR, CAM2BODY)


def _write_telemetry(path: Path, *rows: str) -> Path:
    path.write_text("\n".join([",".join(TELEMETRY_HEADER), *rows]) + "\n")
    return path


GOOD_ROW = "0.000000,1.000,2.000,3.000,0.000,0.000,0.000,0.00,0.00,90.00,,,,HOLD"


@pytest.mark.parametrize(
    ("bad_row", "match"),
    [
        ("0.1,1,2,3,0,0,0,0,0,0,1,2,3", r"line 3: expected 14 comma-separated fields, got 13"),
        ("0.1,1,2,x,0,0,0,0,0,0,1,2,3,HOLD", r"line 3: not a number"),
        ("0.1,1,2,nan,0,0,0,0,0,0,1,2,3,HOLD", r"line 3: state fields must be finite"),
        ("0.1,1,2,3,0,0,0,0,0,0,1,,3,HOLD", r"line 3: set point fields must be all empty"),
        ("0.1,1,2,3,0,0,0,0,0,0,1,2,3,", r"line 3: empty mode"),
    ],
)
def test_malformed_telemetry_names_the_line(tmp_path: Path, bad_row: str, match: str) -> None:
    path = _write_telemetry(tmp_path / TELEMETRY_FILE, GOOD_ROW, bad_row)
    with pytest.raises(ValueError, match=match):
        read_telemetry(path)


def test_wrong_header_names_line_1(tmp_path: Path) -> None:
    path = tmp_path / TELEMETRY_FILE
    path.write_text("t,x,y,z\n" + GOOD_ROW + "\n")
    with pytest.raises(ValueError, match="line 1: expected the header"):
        read_telemetry(path)


def test_malformed_plans_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / PLANS_FILE
    path.write_text('{"status": "EXACT"}\n{"status": \n')
    with pytest.raises(ValueError, match="line 2: invalid JSON"):
        read_plans(path)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"position_W": np.zeros(2)}, r"position_W must have shape \(3,\), got \(2,\)"),
        ({"velocity_W": np.array([0.0, np.nan, 0.0])}, "velocity_W must be finite"),
        ({"setpoint_W": np.zeros((1, 3))}, r"setpoint_W must have shape \(3,\)"),
        ({"yaw_rad": math.inf}, "yaw_rad must be finite"),
        ({"mode": "A,B"}, "mode must be a non-empty string without commas"),
        ({"mode": ""}, "mode must be a non-empty string"),
    ],
)
def test_telemetry_row_validation(changes: dict, match: str) -> None:
    fields = {
        "t_s": 0.0, "position_W": np.zeros(3), "velocity_W": np.zeros(3), "roll_rad": 0.0,
        "pitch_rad": 0.0, "yaw_rad": 0.0, "setpoint_W": None, "mode": "HOLD",
    }  # fmt: skip
    with pytest.raises(ValueError, match=match):
        TelemetryRow(**(fields | changes))


def test_add_plan_validation(tmp_path: Path) -> None:
    with FlightRecorder(tmp_path / "flight", SENSOR, CAM2BODY) as rec:
        with pytest.raises(ValueError, match=r"path_W must have shape \(N, 3\), got \(4,\)"):
            rec.add_plan(0.0, np.zeros(3), np.ones(3), np.zeros(4), "EXACT", None, 1.0, None)
        with pytest.raises(ValueError, match=r"goal_W must have shape \(3,\)"):
            rec.add_plan(0.0, np.zeros(3), np.ones(2), np.zeros((0, 3)), "EXACT", None, 1.0, None)
        with pytest.raises(ValueError, match="time_ms must be finite"):
            rec.add_plan(0.0, np.zeros(3), np.ones(3), np.zeros((0, 3)), "EXACT", None, math.nan,
                         None)  # fmt: skip
        rec.add_plan(0.0, np.zeros(3), np.ones(3), np.zeros((0, 3)), "TIMEOUT", None, 1.0, "slow")
    assert read_plans(tmp_path / "flight" / PLANS_FILE)[0]["path_W"] == []
