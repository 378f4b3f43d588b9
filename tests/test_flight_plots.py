"""Flight pictures: written, non-blank, robust to empty logs; input checks."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from outcrop.flight.cli.flight_plots import (
    check_boxes,
    check_waypoints,
    plot_attitude_time,
    plot_flight_path,
    plot_position_time,
    plot_recording,
)
from outcrop.flight.recording import TELEMETRY_HEADER, TelemetryLog

LO = np.array([[2.0, -1.0, 0.0]])
HI = np.array([[3.0, 1.0, 2.5]])
WAYPOINTS = np.array([[2.5, 3.0, 1.5], [6.0, 0.0, 1.5]])


def _log(n: int) -> TelemetryLog:
    """n states of a seeded noisy flight east at 1.5 m, yaw turning through ±180 deg."""
    rng = np.random.default_rng(0)
    t = 0.1 * np.arange(n, dtype=np.float64)
    pos = np.column_stack([0.5 * t, np.sin(0.5 * t), np.full(n, 1.5)]) + rng.normal(0, 0.02, (n, 3))
    setpoint = np.column_stack([0.5 * t + 0.3, np.sin(0.5 * t), np.full(n, 1.5)])
    setpoint[: n // 10] = np.nan  # no set point before the mission starts
    yaw = (170.0 + 2.0 * t + 180.0) % 360.0 - 180.0
    rpy = np.column_stack([rng.normal(0, 1, n), rng.normal(-3, 1, n), yaw])
    return TelemetryLog(t, pos, np.zeros((n, 3)), rpy, setpoint, ("MISSION",) * n)


def _assert_picture(path: Path) -> None:
    image = cv2.imread(str(path))
    assert image is not None, path
    assert min(image.shape[:2]) > 300
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # lines, text, boxes: not blank


def test_plots_of_a_flight(tmp_path: Path) -> None:
    log = _log(120)
    plans: list[dict] = [{"path_W": [[0, 0, 1.5], [2.5, 3.0, 1.5], [6, 0, 1.5]]}, {"path_W": []}]
    written = [
        plot_flight_path(log, plans, LO, HI, WAYPOINTS, tmp_path / "a" / "path.png"),
        plot_position_time(log, tmp_path / "xyz.png"),
        plot_attitude_time(log, tmp_path / "att.png"),
    ]
    assert written == [tmp_path / "a" / "path.png", tmp_path / "xyz.png", tmp_path / "att.png"]
    for path in written:
        _assert_picture(path)


def test_empty_log_and_no_obstacles_still_plot(tmp_path: Path) -> None:
    log = _log(0)
    path = plot_flight_path(log, [], np.empty((0, 3)), np.empty((0, 3)), np.empty((0, 3)),
                            tmp_path / "path.png")  # fmt: skip
    assert path.is_file()
    assert plot_position_time(log, tmp_path / "xyz.png").is_file()
    assert plot_attitude_time(log, tmp_path / "att.png").is_file()


def test_plot_recording_writes_three_pictures(tmp_path: Path) -> None:
    (tmp_path / "telemetry.csv").write_text(
        ",".join(TELEMETRY_HEADER) + "\n"
        + "".join(f"{0.1 * i:.6f},{0.2 * i:.3f},0.000,1.500,2.000,0.000,0.000,0.00,-2.00,"
                  f"0.00,{0.2 * i + 0.5:.3f},0.000,1.500,MISSION\n" for i in range(50))
    )  # fmt: skip
    (tmp_path / "plans.jsonl").write_text('{"path_W": [[0, 0, 1.5], [10, 0, 1.5]]}\n')
    paths = plot_recording(tmp_path, LO, HI, WAYPOINTS)
    assert [p.name for p in paths] == ["flight_path.png", "flight_xyz.png", "flight_attitude.png"]
    for path in paths:
        assert path.parent == tmp_path
        _assert_picture(path)


@pytest.mark.parametrize(
    ("lo", "hi", "match"),
    [
        (np.zeros((2, 3)), np.ones((1, 3)), r"obstacles_lo_W \(2, 3\) and obstacles_hi_W \(1, 3\)"),
        (np.zeros((1, 2)), np.ones((1, 2)), r"obstacles_lo_W must have shape \(N, 3\)"),
        (np.full((1, 3), np.nan), np.ones((1, 3)), "must be finite"),
        (np.array([[0, 0, 0], [2, 0, 0]]), np.ones((2, 3)), "box 1 is not"),
    ],
)
def test_check_boxes_rejects(lo: np.ndarray, hi: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        check_boxes(lo, hi)


def test_check_waypoints_rejects() -> None:
    with pytest.raises(ValueError, match=r"waypoints_W must have shape \(N, 3\), got \(2, 2\)"):
        check_waypoints(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="waypoints_W must be finite"):
        check_waypoints([[0.0, np.inf, 0.0]])
