"""The simulated PX4 vehicle, lock-step: with a minimal pymavlink ground station, and in
process without a link (the MAVSDK flights are in test_sim_mavsdk.py)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from sim_gcs import CALM, DT_S, make_lockstep, run_for, run_until, start_offboard, take_off

from outcrop.flight.sim.dynamics import DynamicsConfig
from outcrop.flight.sim.state import (
    EARTH_RADIUS_M,
    GeodeticOrigin,
    LandedState,
    Px4Mode,
    SimSnapshot,
    SimVehicleConfig,
    SimVehicleStatus,
)
from outcrop.flight.sim.vehicle import SimVehicle


# ---------------------------------------------------------------------- lock-step tests
def test_offboard_refused_without_setpoint_stream() -> None:
    sim, gcs = make_lockstep()
    with sim:
        run_for(sim, 1.0)
        result = gcs.command(sim, mavlink.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
        assert result == mavlink.MAV_RESULT_DENIED
        assert sim.mode == Px4Mode.AUTO_LOITER
    gcs.close()


def test_offboard_loss_holds_then_lands_and_disarms() -> None:
    sim, gcs = make_lockstep()
    with sim:
        take_off(sim, gcs)
        position_ned = (0.0, 0.0, -3.0)
        start_offboard(sim, gcs, lambda: gcs.setpoint_ned(position_ned, yaw_deg=90.0))
        run_for(sim, 1.0, lambda: gcs.setpoint_ned(position_ned, yaw_deg=90.0))
        assert sim.mode == Px4Mode.OFFBOARD
        last_s = sim.last_offboard_setpoint_s
        loss_s = sim.params["COM_OF_LOSS_T"]
        run_until(sim, lambda: sim.mode != Px4Mode.OFFBOARD, limit_s=loss_s + 0.5)
        assert sim.mode == Px4Mode.AUTO_LOITER
        hold = sim.failsafes[0]
        assert hold.reason == "OFFBOARD_LOSS_HOLD"
        assert loss_s <= hold.time_s - last_s <= loss_s + 2 * DT_S
        run_until(sim, lambda: sim.mode == Px4Mode.AUTO_LAND, limit_s=10.0)
        land = sim.failsafes[1]
        assert land.reason == "OFFBOARD_LOSS_LAND"
        assert land.time_s - hold.time_s == pytest.approx(
            sim.config.failsafe_land_after_s, abs=0.05
        )
        run_until(sim, lambda: not sim.armed, limit_s=15.0)
        assert sim.landed_state == LandedState.ON_GROUND
        assert sim.errors == []
    gcs.close()


def test_a_land_commanded_while_moving_descends_where_it_was_commanded() -> None:
    """As PX4's Land mode: the vehicle brakes back to the spot and descends over it (it
    does not coast on toward whatever is beside it)."""
    sim, gcs = make_lockstep()
    with sim:
        take_off(sim, gcs)
        start_offboard(sim, gcs, lambda: gcs.setpoint_ned(velocity_ned=(2.0, 0.0, 0.0)))
        run_for(sim, 2.0, lambda: gcs.setpoint_ned(velocity_ned=(2.0, 0.0, 0.0)))
        assert sim.snapshot().velocity_W[1] > 1.5  # north at speed
        spot = sim.position_W.copy()
        assert gcs.command(sim, mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
        run_until(sim, lambda: sim.landed_state == LandedState.ON_GROUND, limit_s=30.0)
        assert np.linalg.norm(sim.position_W[:2] - spot[:2]) < 0.3
    gcs.close()


def test_arming_rules() -> None:
    sim, gcs = make_lockstep()
    with sim:
        run_for(sim, 0.5)
        sim.gps_fix_ok = False
        assert (
            gcs.command(sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink.MAV_RESULT_DENIED
        )
        sim.gps_fix_ok = True
        assert gcs.command(sim, mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_DENIED
        rtl = gcs.command(sim, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        assert rtl == mavlink.MAV_RESULT_DENIED  # on the ground
        manual = gcs.command(sim, mavlink.MAV_CMD_DO_SET_MODE, 129.0, 1.0, 0.0)
        assert manual == mavlink.MAV_RESULT_UNSUPPORTED  # no RC link
        take_off(sim, gcs, altitude_m=2.0)
        disarm = gcs.command(sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        assert disarm == mavlink.MAV_RESULT_DENIED
        assert sim.armed
        unknown = gcs.command(sim, mavlink.MAV_CMD_DO_SET_SERVO, 1.0, 1500.0)
        assert unknown == mavlink.MAV_RESULT_UNSUPPORTED
        # Return to launch from 4 m east: climbs to RTL_RETURN_ALT, comes home, lands.
        start_offboard(sim, gcs, lambda: gcs.setpoint_ned((0.0, 4.0, -2.0)))
        run_for(sim, 8.0, lambda: gcs.setpoint_ned((0.0, 4.0, -2.0)))
        # PX4 overshoots a step and settles slowly (its velocity integral): as PX4 SITL
        assert sim.position_W[0] == pytest.approx(4.0, abs=0.3)
        assert gcs.command(sim, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
        run_until(sim, lambda: not sim.armed, limit_s=40.0)
        np.testing.assert_allclose(sim.position_W, [0.0, 0.0, 0.0], atol=0.35)
        assert sim.errors == []
    gcs.close()


def test_velocity_setpoint_and_yaw_follow_the_type_mask() -> None:
    sim, gcs = make_lockstep()
    with sim:
        take_off(sim, gcs)

        def north_at_1_m_s_facing_east() -> None:
            gcs.setpoint_ned(velocity_ned=(1.0, 0.0, 0.0), yaw_deg=90.0)

        start_offboard(sim, gcs, north_at_1_m_s_facing_east)
        run_for(sim, 20.0, north_at_1_m_s_facing_east)
        # against drag, PX4's velocity integral takes seconds to close the last of it
        assert sim.dynamics.velocity_W == pytest.approx([0.0, 1.0, 0.0], abs=0.05)
        assert sim.dynamics.yaw_rad == pytest.approx(0.0, abs=1e-3)  # ENU yaw 0 = east
        assert abs(sim.position_W[0]) < 0.05
    gcs.close()


def test_crash_into_wall_is_recorded_and_stops_the_vehicle() -> None:
    wall_x_m = 6.0

    def wall(points_W: np.ndarray) -> np.ndarray:
        return wall_x_m - points_W[:, 0]

    sim, gcs = make_lockstep(signed_distance=wall)
    with sim:
        take_off(sim, gcs)
        beyond_wall = (0.0, 10.0, -3.0)
        start_offboard(sim, gcs, lambda: gcs.setpoint_ned(beyond_wall))
        run_until(
            sim,
            lambda: sim.status == SimVehicleStatus.CRASHED,
            limit_s=10.0,
            each=lambda: gcs.setpoint_ned(beyond_wall),
        )
        crash = sim.crash
        assert crash is not None
        assert crash.position_W[0] == pytest.approx(wall_x_m - sim.config.vehicle_radius_m, abs=0.1)
        assert crash.position_W[2] == pytest.approx(3.0, abs=0.2)
        assert not sim.armed
        stopped_at = sim.position_W
        run_for(sim, 1.0, lambda: gcs.setpoint_ned(beyond_wall))
        np.testing.assert_allclose(sim.position_W, stopped_at)
        assert (
            gcs.command(sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink.MAV_RESULT_DENIED
        )
        gcs.received.clear()
        run_for(sim, 1.1)
        beats = [m for m in gcs.drain() if m.get_type() == "HEARTBEAT"]
        assert beats and beats[-1].system_status == mavlink.MAV_STATE_EMERGENCY
    gcs.close()


def test_protocol_basics() -> None:
    sim, gcs = make_lockstep()
    with sim:
        run_for(sim, 1.05)
        beats = [m for m in gcs.drain() if m.get_type() == "HEARTBEAT"]
        assert len(beats) == 2  # 1 Hz: at t = 0 and t = 1 s
        beat = beats[-1]
        assert beat.type == mavlink.MAV_TYPE_QUADROTOR
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_PX4
        assert beat.base_mode == mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert beat.custom_mode == 4 << 16 | 3 << 24  # AUTO / LOITER (HOLD)
        assert beat.get_msgbuf()[0] == 0xFD  # MAVLink 2 start marker
        assert gcs.command(sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == 0
        gcs.received.clear()
        run_for(sim, 1.0)
        beat = [m for m in gcs.drain() if m.get_type() == "HEARTBEAT"][-1]
        assert beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        # PING request -> reply addressed to the sender, same seq and time.
        gcs.received.clear()
        gcs.mav.ping_send(123456, 7, 0, 0)
        sim.step(DT_S)
        pings = [m for m in gcs.drain() if m.get_type() == "PING"]
        assert [(p.time_usec, p.seq, p.target_system, p.target_component) for p in pings] == [
            (123456, 7, 245, 190)
        ]
        # AUTOPILOT_VERSION on request, with the MAVLink 2 capability bit.
        gcs.received.clear()
        assert gcs.command(sim, mavlink.MAV_CMD_REQUEST_MESSAGE, 148.0) == 0
        versions = [m for m in gcs.received if m.get_type() == "AUTOPILOT_VERSION"]
        assert versions and versions[0].capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert gcs.command(sim, mavlink.MAV_CMD_REQUEST_MESSAGE, 395.0) == (
            mavlink.MAV_RESULT_DENIED
        )
        # Parameters: PARAM_SET is echoed with PARAM_VALUE and changes the take-off height.
        gcs.received.clear()
        gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 4.0, mavlink.MAV_PARAM_TYPE_REAL32)
        sim.step(DT_S)
        values = [m for m in gcs.drain() if m.get_type() == "PARAM_VALUE"]
        assert [(v.param_id, v.param_value) for v in values] == [("MIS_TAKEOFF_ALT", 4.0)]
        assert gcs.command(sim, mavlink.MAV_CMD_NAV_TAKEOFF) == 0
        run_until(sim, lambda: sim.mode == Px4Mode.AUTO_LOITER, limit_s=10.0)
        assert sim.position_W[2] == pytest.approx(4.0, abs=0.1)
        assert all(m.get_srcSystem() == 1 for m in gcs.drain())
        assert sim.errors == []
    gcs.close()


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="max_speed_xy_m_s must be finite and > 0, got -1.0"):
        DynamicsConfig(max_speed_xy_m_s=-1.0)
    with pytest.raises(ValueError, match="gcs_port must be in 1..65535, got 0"):
        SimVehicleConfig(gcs_port=0)
    with pytest.raises(ValueError, match="offboard_loss_timeout_s must be finite"):
        SimVehicleConfig(gcs_port=14550, offboard_loss_timeout_s=math.nan)


def test_gusts_are_seeded() -> None:
    def hover_error(seed: int) -> np.ndarray:
        sim, gcs = make_lockstep(dynamics=DynamicsConfig(gust_std_m_s2=1.0, seed=seed))
        with sim:
            take_off(sim, gcs)
            run_for(sim, 2.0)
            position_W = sim.position_W
        gcs.close()
        return position_W

    np.testing.assert_array_equal(hover_error(3), hover_error(3))
    assert not np.allclose(hover_error(3), hover_error(4))


# ---------------------------------------------------------------------- in process, no link
def command_long(command: int, *params: float) -> Any:
    full = list(params) + [math.nan] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(1, 1, command, 0, *full)


def position_target_enu(x_m: float, y_m: float, z_m: float) -> Any:
    """SET_POSITION_TARGET_LOCAL_NED of a position only (ENU in, NED on the wire)."""
    mask = 8 | 16 | 32 | 64 | 128 | 256 | 1024 | 2048
    return mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, y_m, x_m, -z_m, *[0.0] * 8
    )


def test_lockstep_without_link_arms_takes_off_and_flies_offboard() -> None:
    with SimVehicle(SimVehicleConfig(gcs_port=0, link_enabled=False, dynamics=CALM)) as sim:
        with pytest.raises(RuntimeError, match="link is disabled"):
            _ = sim.local_address
        run_for(sim, 0.5)
        offboard = command_long(mavlink.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
        assert sim.deliver(offboard) == mavlink.MAV_RESULT_DENIED  # no set points yet
        assert sim.deliver(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)) == 0
        assert sim.deliver(command_long(mavlink.MAV_CMD_NAV_TAKEOFF)) == 0
        run_until(sim, lambda: sim.snapshot().mode == Px4Mode.AUTO_LOITER, limit_s=10.0)
        assert sim.snapshot().position_W[2] == pytest.approx(sim.config.takeoff_alt_m, abs=0.1)
        target = position_target_enu(3.0, 0.0, 2.5)
        assert sim.deliver(target) is None
        assert sim.deliver(offboard) == mavlink.MAV_RESULT_ACCEPTED
        to_the_right: list[SimSnapshot] = []
        run_for(sim, 10.0, lambda: (sim.deliver(target), to_the_right.append(sim.snapshot())))
        snap = sim.snapshot()
        assert snap.mode == Px4Mode.OFFBOARD and snap.armed and not snap.crashed
        assert snap.landed_state == LandedState.IN_AIR
        np.testing.assert_allclose(snap.position_W, [3.0, 0.0, 2.5], atol=0.15)
        assert snap.time_s == pytest.approx(sim.time_s)
        assert 0.0 < snap.battery_pct < 100.0
        assert snap.yaw_rad == pytest.approx(math.pi / 2)  # facing north, as it booted
        # Speeding up east = body right tilts the thrust right: FLU roll > 0 (right side
        # down); speeding up north = forward tips the nose down: FLU pitch > 0.
        assert max(s.roll_rad for s in to_the_right) > 0.05
        assert max(abs(s.pitch_rad) for s in to_the_right) < 0.01
        target = position_target_enu(3.0, 3.0, 2.5)
        forward: list[SimSnapshot] = []
        run_for(sim, 1.0, lambda: (sim.deliver(target), forward.append(sim.snapshot())))
        assert max(s.pitch_rad for s in forward) > 0.05
        assert max(abs(s.roll_rad) for s in forward) < 0.01
        with pytest.raises(ValueError, match="read-only"):
            snap.position_W[0] = 0.0
        # SET_MODE (the message) is DO_SET_MODE by another name: back to HOLD.
        hold = mavlink.MAVLink_set_mode_message(1, 1, int(Px4Mode.AUTO_LOITER))
        assert sim.deliver(hold) == mavlink.MAV_RESULT_ACCEPTED
        assert sim.snapshot().mode == Px4Mode.AUTO_LOITER
        assert sim.errors == []


def test_low_battery_start_and_config_validation() -> None:
    with SimVehicle(
        SimVehicleConfig(gcs_port=0, link_enabled=False, battery_start_pct=15.0)
    ) as sim:
        assert sim.snapshot().battery_pct == 15.0
    with pytest.raises(ValueError, match="battery_start_pct must be in \\(0, 100\\], got 0.0"):
        SimVehicleConfig(gcs_port=0, link_enabled=False, battery_start_pct=0.0)
    with pytest.raises(ValueError, match="spawn_xy_m must be 2 finite numbers"):
        SimVehicleConfig(gcs_port=14550, spawn_xy_m=(math.inf, 0.0))
    with pytest.raises(ValueError, match="home must be finite"):
        SimVehicleConfig(gcs_port=14550, home_alt_amsl_m=math.nan)


def test_spawn_point_is_home_in_the_world_frame() -> None:
    spawn_xy = (5.0, -3.0)
    sim, gcs = make_lockstep(spawn_xy_m=spawn_xy)
    with sim:
        run_for(sim, 0.05)
        local = [m for m in gcs.drain() if m.get_type() == "LOCAL_POSITION_NED"][-1]
        assert (local.x, local.y, local.z) == pytest.approx((-3.0, 5.0, 0.0))  # north, east
        assert gcs.command(sim, mavlink.MAV_CMD_GET_HOME_POSITION) == 0
        home = [m for m in gcs.received if m.get_type() == "HOME_POSITION"][-1]
        assert (home.x, home.y, home.z) == pytest.approx((-3.0, 5.0, 0.0))
        cfg = sim.config
        distance, bearing = _distance_bearing(
            cfg.home_lat_deg, cfg.home_lon_deg, home.latitude / 1e7, home.longitude / 1e7
        )
        assert distance == pytest.approx(math.hypot(5.0, -3.0), abs=0.02)
        assert bearing == pytest.approx(math.atan2(5.0, -3.0), abs=1e-2)
        assert home.altitude == round(cfg.home_alt_amsl_m * 1000)
        run_for(sim, 0.1)
        position = [m for m in gcs.drain() if m.get_type() == "GLOBAL_POSITION_INT"][-1]
        assert (position.lat, position.lon, position.relative_alt) == (
            home.latitude,
            home.longitude,
            0,
        )
        take_off(sim, gcs)
        np.testing.assert_allclose(sim.position_W, [5.0, -3.0, 3.0], atol=0.1)
        gcs.received.clear()
        run_for(sim, 0.2)
        position = [m for m in gcs.drain() if m.get_type() == "GLOBAL_POSITION_INT"][-1]
        assert position.relative_alt == pytest.approx(3000, abs=250)  # as PX4: a little over
        away_ned = (1.0, 9.0, -3.0)  # ENU (9, 1, 3)
        start_offboard(sim, gcs, lambda: gcs.setpoint_ned(away_ned))
        run_for(sim, 9.0, lambda: gcs.setpoint_ned(away_ned))
        np.testing.assert_allclose(sim.position_W, [9.0, 1.0, 3.0], atol=0.3)  # PX4 settles slowly
        assert gcs.command(sim, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
        run_until(sim, lambda: not sim.armed, limit_s=60.0)
        np.testing.assert_allclose(sim.position_W, [5.0, -3.0, 0.0], atol=0.35)
        assert sim.errors == []
    gcs.close()


def _distance_bearing(lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float):
    """Great-circle distance [m] on PX4's sphere and initial bearing [rad, clockwise from
    north] from the first point to the second (haversine; independent of the simulator's
    formula)."""
    p0, p1 = math.radians(lat0_deg), math.radians(lat_deg)
    dlat, dlon = p1 - p0, math.radians(lon_deg - lon0_deg)
    h = math.sin(dlat / 2) ** 2 + math.cos(p0) * math.cos(p1) * math.sin(dlon / 2) ** 2
    distance = 2 * EARTH_RADIUS_M * math.asin(math.sqrt(h))
    bearing = math.atan2(
        math.sin(dlon) * math.cos(p1),
        math.cos(p0) * math.sin(p1) - math.sin(p0) * math.cos(p1) * math.cos(dlon),
    )
    return distance, bearing


@pytest.mark.parametrize("east_north", [(1000.0, 1000.0), (-250.0, 40.0), (0.0, -3.0)])
def test_the_global_position_is_px4_s_projection_of_the_local_one(east_north) -> None:
    """PX4's map projection is azimuthal equidistant on a sphere of 6 371 km: the reported
    latitude and longitude lie at the local point's distance and bearing from the origin
    along the sphere (not a flat earth, nor the WGS-84 ellipsoid)."""
    origin = GeodeticOrigin(-25.3444, 131.0369, 863.0)
    east, north = east_north
    lat_e7, lon_e7, alt_mm = origin.to_geodetic(np.array([east, north, 2.0]))
    distance, bearing = _distance_bearing(-25.3444, 131.0369, lat_e7 / 1e7, lon_e7 / 1e7)
    assert distance == pytest.approx(math.hypot(east, north), abs=0.02)  # degE7: ~1 cm
    assert bearing == pytest.approx(math.atan2(east, north), abs=1e-4)
    assert alt_mm == 865_000
