"""PX4 SITL's answers to set-point scripts, and ``outcrop bench response`` replaying them
through the embedded simulator (issue 11)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from outcrop.flight.bench.px4_response import (
    COLUMNS,
    MAX_TARGET_M,
    RMS_TARGET_M,
    TICK_S,
    TRACES_DIR,
    estimate_drift,
    read_trace,
    record_px4_response,
    run_response_bench,
    trace_errors,
    write_trace,
)
from outcrop.flight.bench.response_scripts import SCRIPTS, Script
from outcrop.flight.cli.main import main
from outcrop.flight.px4_sitl import PX4_SITL_ENV, check_build
from outcrop.flight.sim.dynamics import DynamicsConfig, PointMassQuad, Setpoint

TRACES = [TRACES_DIR / f"{script.name}.csv" for script in SCRIPTS]


def test_every_script_has_a_committed_px4_trace_made_of_its_own_set_points() -> None:
    for script, path in zip(SCRIPTS, TRACES, strict=True):
        trace = read_trace(path)
        assert trace.t_s[-1] == pytest.approx(script.duration_s, abs=0.06)
        assert np.all(np.diff(trace.t_s) > 0.0)
        for i in range(0, len(trace.t_s), 7):
            offset, velocity, yaw = script.setpoint(float(trace.t_s[i]))
            np.testing.assert_allclose(trace.sp_position[i], offset, atol=2e-3)
            np.testing.assert_allclose(trace.sp_velocity[i], velocity, atol=2e-3)
            assert trace.sp_yaw[i] == pytest.approx(yaw, abs=2e-3)


def test_the_scripts_move_as_they_say() -> None:
    by_name = {script.name: script for script in SCRIPTS}
    offset, velocity, _ = by_name["stop-from-2ms"].setpoint(0.5)
    assert np.all(offset == 0.0) and np.all(velocity == 0.0)  # holds first
    offset, velocity, _ = by_name["stop-from-2ms"].setpoint(2.0)
    np.testing.assert_allclose(offset, [2.0, 0.0, 0.0])
    np.testing.assert_allclose(velocity, [2.0, 0.0, 0.0])
    offset, velocity, _ = by_name["stop-from-2ms"].setpoint(9.0)
    np.testing.assert_allclose(offset, [8.0, 0.0, 0.0])
    assert np.all(velocity == 0.0)
    offset, velocity, _ = by_name["corner-90-2ms"].setpoint(4.5)  # 7 m along: 2 m north
    np.testing.assert_allclose(offset, [5.0, 2.0, 0.0])
    np.testing.assert_allclose(velocity, [0.0, 2.0, 0.0])
    offset, _, _ = by_name["curve-r3m-1.5ms"].setpoint(20.0)
    np.testing.assert_allclose(offset, [0.0, 6.0, 0.0], atol=1e-9)  # half a circle


def _simulated_trace(script: Script, drift_W: np.ndarray) -> list[list[float]]:
    """What the embedded simulator (drifting by ``drift_W``) does on ``script``, as a trace."""
    calm = DynamicsConfig(drift_std_xy_m_s=0.0, drift_std_z_m_s=0.0)
    quad = PointMassQuad(calm, position_W=np.array([0.0, 0.0, 5.0]), yaw_rad=0.0)
    quad.drift_W = drift_W
    rows = []
    for k in range(round(script.duration_s / TICK_S) + 1):
        t_s = k * TICK_S
        offset, velocity, yaw = script.setpoint(t_s)
        up = quad.position_W - [0.0, 0.0, 5.0]
        rows.append([t_s, *offset, *velocity, yaw, *up, *quad.velocity_W, quad.yaw_rad])
        setpoint = Setpoint(offset + [0.0, 0.0, 5.0], velocity, yaw)
        for _ in range(5):
            quad.step(TICK_S / 5, setpoint, motors_on=True)
    return rows


def test_a_trace_of_the_simulator_itself_is_matched_drift_and_all(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    drift = np.array([0.3, -0.2, 0.05])  # a drift the replay must read off the trace
    for script in SCRIPTS:
        write_trace(tmp_path / f"{script.name}.csv", _simulated_trace(script, drift), "test")
        errors = trace_errors(read_trace(tmp_path / f"{script.name}.csv"))
        assert errors["rms_m"] < 0.01 and errors["yaw_max_deg"] < 0.5, script.name
    assert run_response_bench(tmp_path / "out", None, tmp_path) == 0
    assert "PASS" in capsys.readouterr().out


def test_a_trace_unlike_the_simulator_fails_the_bench(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for script in SCRIPTS:
        rows = _simulated_trace(script, np.zeros(3))
        for row in rows:  # a vehicle half a metre east of where the simulator goes
            row[8] += 0.5 * min(row[0], 1.0)
        write_trace(tmp_path / f"{script.name}.csv", rows, "test")
    assert run_response_bench(tmp_path / "out", None, tmp_path) == 1
    assert "FAIL" in capsys.readouterr().out


def test_missing_traces_or_a_wrong_header_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "response", "--traces", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("outcrop bench: no PX4 trace step-north-5m.csv") and "\n" not in err
    bad = tmp_path / "bad.csv"
    bad.write_text("# x\n" + ",".join(reversed(COLUMNS)) + "\n")
    with pytest.raises(ValueError, match="expected the columns t_s sp_e"):
        read_trace(bad)
    assert main(["bench", "response", "--px4", str(tmp_path)]) == 2
    assert "not a PX4 SITL build folder" in capsys.readouterr().err


@pytest.mark.parametrize("path", TRACES, ids=[p.stem for p in TRACES])
def test_the_embedded_simulator_tracks_as_px4_sitl_did(path: Path) -> None:
    errors = trace_errors(read_trace(path))
    assert errors["rms_m"] <= RMS_TARGET_M
    assert errors["max_m"] <= MAX_TARGET_M


def test_the_embedded_simulator_drifts_no_less_than_px4_sitl_did() -> None:
    drift = np.concatenate([estimate_drift(read_trace(p)) for p in TRACES])
    config = DynamicsConfig()
    measured_xy = float(np.sqrt(np.mean(drift[:, :2] ** 2)))
    measured_z = float(np.sqrt(np.mean(drift[:, 2] ** 2)))
    assert measured_xy > 0.05  # PX4's estimate does drift: the traces show it
    assert config.drift_std_xy_m_s >= 0.9 * measured_xy
    assert config.drift_std_z_m_s >= 0.9 * measured_z


def test_a_five_metre_step_overshoots_as_px4s_velocity_integral_makes_it() -> None:
    config = DynamicsConfig(drift_std_xy_m_s=0.0, drift_std_z_m_s=0.0)
    quad = PointMassQuad(config, position_W=np.array([0.0, 0.0, 5.0]))
    target = Setpoint(np.array([0.0, 5.0, 5.0]), np.zeros(3), np.pi / 2.0)
    north = []
    for _ in range(800):
        quad.step(0.01, target, motors_on=True)
        north.append(quad.position_W[1])
    assert 5.1 < max(north) < 5.6  # PX4 SITL: 5.3 m, and 5.2 m 8 s after the step
    assert north[-1] == pytest.approx(5.0, abs=0.25)
    assert np.hypot(*quad.velocity_W[:2]) < 0.2


def test_the_horizontal_speed_limit_keeps_the_way_to_the_set_point_first() -> None:
    config = DynamicsConfig(max_speed_xy_m_s=1.0, drift_std_xy_m_s=0.0, drift_std_z_m_s=0.0)
    quad = PointMassQuad(config, position_W=np.array([0.0, 0.0, 5.0]))
    # far east of the set point, pushed north by the feed-forward: it goes back west first
    setpoint = Setpoint(np.array([-10.0, 0.0, 5.0]), np.array([0.0, 3.0, 0.0]), 0.0)
    for _ in range(1000):
        quad.step(0.01, setpoint, motors_on=True)
    assert quad.velocity_W[0] == pytest.approx(-1.0, abs=0.1)
    assert abs(quad.velocity_W[1]) < 0.05


def test_bad_gains_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="tilt_time_constant_s must be finite and > 0"):
        DynamicsConfig(tilt_time_constant_s=0.0)
    with pytest.raises(ValueError, match="hover_thrust"):
        DynamicsConfig(hover_thrust=0.05)


@pytest.mark.skipif(
    check_build(os.environ.get(PX4_SITL_ENV, "")) is not None,
    reason=f"needs a PX4 SITL build named by {PX4_SITL_ENV}",
)
def test_px4_sitl_records_a_script_as_the_committed_trace_did(tmp_path: Path) -> None:
    build = Path(os.environ[PX4_SITL_ENV])
    record_px4_response(build, tmp_path, names=["stop-from-2ms"])
    fresh = read_trace(tmp_path / "stop-from-2ms.csv")
    committed = read_trace(TRACES_DIR / "stop-from-2ms.csv")
    n = min(len(fresh.t_s), len(committed.t_s))
    gap = np.linalg.norm(fresh.position[:n, 0] - committed.position[:n, 0])
    assert gap / np.sqrt(n) < 0.5  # the same script: the same 8 m east and stop, ± drift
