"""The simulated PX4 vehicle: with real MAVSDK over UDP loopback, and lock-step with a
minimal pymavlink ground station."""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

import numpy as np
import pytest
from loopback import free_udp_port, poll, wait_within
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.sim.dynamics import DynamicsConfig
from outcrop.flight.sim.state import (
    EARTH_RADIUS_M,
    LandedState,
    Px4Mode,
    SimSnapshot,
    SimVehicleConfig,
    SimVehicleStatus,
)
from outcrop.flight.sim.vehicle import SimVehicle

T = TypeVar("T")
DT_S = 0.01


# ---------------------------------------------------------------------- lock-step helpers
class Gcs:
    """A tiny pymavlink ground station on its own loopback socket."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.target: tuple[str, int] | None = None
        self.mav = mavlink.MAVLink(self, srcSystem=245, srcComponent=190)
        self.received: list[Any] = []

    def write(self, data: bytes) -> None:
        assert self.target is not None
        self.sock.sendto(data, self.target)

    def drain(self) -> list[Any]:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                break
            self.received.extend(self.mav.parse_buffer(data) or [])
        return self.received

    def acks(self, command: int) -> list[int]:
        return [
            m.result for m in self.drain() if m.get_type() == "COMMAND_ACK" and m.command == command
        ]

    def command(self, sim: SimVehicle, command: int, *params: float) -> int:
        self.drain()  # make room: a full socket buffer drops the ACK
        self.received.clear()
        full = list(params) + [math.nan] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *full)
        sim.step(DT_S)
        results = self.acks(command)
        assert results, f"no COMMAND_ACK for {command}"
        return results[-1]

    def setpoint_ned(
        self,
        position_ned: tuple[float, float, float] | None = None,
        velocity_ned: tuple[float, float, float] | None = None,
        yaw_deg: float | None = None,
    ) -> None:
        mask = 64 | 128 | 256 | 2048  # ignore acceleration and yaw rate
        if position_ned is None:
            mask |= 1 | 2 | 4
        if velocity_ned is None:
            mask |= 8 | 16 | 32
        if yaw_deg is None:
            mask |= 1024
        pos = position_ned or (0.0, 0.0, 0.0)
        vel = velocity_ned or (0.0, 0.0, 0.0)
        yaw_rad = math.radians(yaw_deg) if yaw_deg is not None else 0.0
        self.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, 0.0, 0.0, 0.0, yaw_rad, 0.0
        )

    def close(self) -> None:
        self.sock.close()


def make_lockstep(**overrides: Any) -> tuple[SimVehicle, Gcs]:
    gcs = Gcs()
    signed_distance = overrides.pop("signed_distance", None)
    sim = SimVehicle(SimVehicleConfig(gcs_port=gcs.port, **overrides), signed_distance)
    gcs.target = sim.local_address
    return sim, gcs


def run_for(sim: SimVehicle, duration_s: float, each: Callable[[], None] | None = None) -> None:
    for _ in range(int(round(duration_s / DT_S))):
        if each is not None:
            each()
        sim.step(DT_S)


def run_until(
    sim: SimVehicle,
    predicate: Callable[[], bool],
    limit_s: float,
    each: Callable[[], None] | None = None,
) -> None:
    for _ in range(int(round(limit_s / DT_S))):
        if predicate():
            return
        if each is not None:
            each()
        sim.step(DT_S)
    raise AssertionError(f"condition not reached within {limit_s} s of simulation time")


def take_off(sim: SimVehicle, gcs: Gcs, altitude_m: float = 3.0) -> None:
    assert gcs.command(sim, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == 0
    amsl_m = sim.config.home_alt_amsl_m + altitude_m
    assert gcs.command(sim, mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, amsl_m) == 0
    run_until(sim, lambda: sim.mode == Px4Mode.AUTO_LOITER, limit_s=10.0)
    assert sim.position_W[2] == pytest.approx(altitude_m, abs=0.15)


def start_offboard(sim: SimVehicle, gcs: Gcs, send: Callable[[], None]) -> None:
    run_for(sim, 0.2, send)
    send()
    assert gcs.command(sim, mavlink.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0) == 0
    assert sim.mode == Px4Mode.OFFBOARD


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
        run_for(sim, 4.0, lambda: gcs.setpoint_ned((0.0, 4.0, -2.0)))
        assert sim.position_W[0] == pytest.approx(4.0, abs=0.1)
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
        run_for(sim, 3.0, north_at_1_m_s_facing_east)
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
    with SimVehicle(SimVehicleConfig(gcs_port=0, link_enabled=False)) as sim:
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
        run_for(sim, 6.0, lambda: (sim.deliver(target), to_the_right.append(sim.snapshot())))
        snap = sim.snapshot()
        assert snap.mode == Px4Mode.OFFBOARD and snap.armed and not snap.crashed
        assert snap.landed_state == LandedState.IN_AIR
        np.testing.assert_allclose(snap.position_W, [3.0, 0.0, 2.5], atol=0.05)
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
        lat_deg = cfg.home_lat_deg + math.degrees(-3.0 / EARTH_RADIUS_M)
        lon_deg = cfg.home_lon_deg + math.degrees(
            5.0 / (EARTH_RADIUS_M * math.cos(math.radians(cfg.home_lat_deg)))
        )
        assert home.latitude == pytest.approx(lat_deg * 1e7, abs=1)
        assert home.longitude == pytest.approx(lon_deg * 1e7, abs=1)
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
        assert position.relative_alt == pytest.approx(3000, abs=100)
        away_ned = (1.0, 9.0, -3.0)  # ENU (9, 1, 3)
        start_offboard(sim, gcs, lambda: gcs.setpoint_ned(away_ned))
        run_for(sim, 5.0, lambda: gcs.setpoint_ned(away_ned))
        np.testing.assert_allclose(sim.position_W, [9.0, 1.0, 3.0], atol=0.1)
        assert gcs.command(sim, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
        run_until(sim, lambda: not sim.armed, limit_s=60.0)
        np.testing.assert_allclose(sim.position_W, [5.0, -3.0, 0.0], atol=0.35)
        assert sim.errors == []
    gcs.close()


# ---------------------------------------------------------------------- real MAVSDK
mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")


async def within(awaitable: Awaitable[T], timeout_s: float = 10.0) -> T:
    return await wait_within(awaitable, timeout_s)


async def connect(port: int) -> tuple[Any, Any, Any]:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    mavsdk_instance = Mavsdk(cfg)
    handle = await within(mavsdk_instance.add_any_connection(f"udpin://127.0.0.1:{port}"))
    system = await within(mavsdk_instance.first_autopilot(timeout_s=10.0), 15.0)
    assert system is not None, "MAVSDK did not discover the simulated vehicle"
    return mavsdk_instance, system, handle


def test_mavsdk_flies_the_sim_vehicle() -> None:
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

    port = free_udp_port()

    async def fly() -> None:
        with SimVehicle(SimVehicleConfig(gcs_port=port)) as sim:
            sim.start(time_scale=2.0)
            mavsdk_instance, system, _ = await connect(port)
            try:
                telemetry = TelemetryAsync(system)
                action = ActionAsync(system)
                offboard = OffboardAsync(system)

                async def healthy() -> bool:
                    health = await telemetry.health()
                    return bool(
                        health.is_global_position_ok
                        and health.is_home_position_ok
                        and health.is_armable
                    )

                await poll(healthy, 10.0, "health all OK")
                await within(action.set_takeoff_altitude(3.0))
                assert await within(action.get_takeoff_altitude()) == pytest.approx(3.0)
                await within(action.arm())
                await within(action.takeoff())

                async def down_m() -> float:
                    return float((await telemetry.position_velocity_ned()).position.down_m)

                async def at_3_m() -> bool:
                    return abs(await down_m() + 3.0) < 0.15

                await poll(at_3_m, 15.0, "3 m up")
                assert (await telemetry.position()).relative_altitude_m == pytest.approx(
                    3.0, abs=0.2
                )
                await within(offboard.set_position_ned(PositionNedYaw(0.0, 5.0, -3.0, 90.0)))
                await within(offboard.start())

                async def five_m_east() -> bool:
                    pos = (await telemetry.position_velocity_ned()).position
                    return abs(pos.east_m - 5.0) < 0.1 and abs(pos.north_m) < 0.1

                await poll(five_m_east, 15.0, "5 m east")
                np.testing.assert_allclose(sim.position_W, [5.0, 0.0, 3.0], atol=0.15)

                async def in_offboard() -> bool:
                    return bool(await telemetry.flight_mode() == FlightMode.OFFBOARD)

                await poll(in_offboard, 3.0, "flight mode OFFBOARD")
                await within(offboard.stop())

                async def in_hold() -> bool:
                    return bool(await telemetry.flight_mode() == FlightMode.HOLD)

                await poll(in_hold, 3.0, "flight mode HOLD")
                await within(action.land())

                async def on_ground() -> bool:
                    return bool(await telemetry.landed_state() == LandedState.ON_GROUND)

                await poll(on_ground, 15.0, "landed state ON_GROUND")
                await within(action.disarm())

                async def disarmed() -> bool:
                    return not await telemetry.armed()

                await poll(disarmed, 3.0, "disarmed")
                assert sim.errors == []
                assert sim.status == SimVehicleStatus.OK
            finally:
                mavsdk_instance.destroy()

    asyncio.run(fly())


@pytest.mark.parametrize("how", ["destroy_offboard_plugin", "remove_connection"])
def test_stopping_the_mavsdk_setpoint_stream_triggers_the_failsafe(how: str) -> None:
    """MAVSDK re-sends the last set point at 20 Hz by itself; destroying the Offboard
    plugin (keeps telemetry) or removing the connection stops that, and the vehicle fails
    safe within COM_OF_LOSS_T."""
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    port = free_udp_port()

    async def fly() -> None:
        with SimVehicle(SimVehicleConfig(gcs_port=port)) as sim:
            sim.start(time_scale=2.0)
            mavsdk_instance, system, handle = await connect(port)
            try:
                telemetry = TelemetryAsync(system)
                action = ActionAsync(system)
                offboard = OffboardAsync(system)

                async def armable() -> bool:
                    return bool((await telemetry.health()).is_armable)

                await poll(armable, 10.0, "armable")
                await within(action.arm())
                await within(action.takeoff())

                async def hovering() -> bool:
                    return sim.mode == Px4Mode.AUTO_LOITER and sim.position_W[2] > 2.0

                await poll(hovering, 15.0, "take-off done")
                await within(offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -2.5, 90.0)))
                await within(offboard.start())
                await asyncio.sleep(0.5)  # streaming: stays in OFFBOARD
                assert sim.mode == Px4Mode.OFFBOARD
                if how == "destroy_offboard_plugin":
                    offboard._plugin.destroy()
                else:
                    await within(mavsdk_instance.remove_connection(handle))

                async def left_offboard() -> bool:
                    return sim.mode != Px4Mode.OFFBOARD

                await poll(left_offboard, 5.0, "offboard failsafe")
                hold = sim.failsafes[0]
                assert hold.reason == "OFFBOARD_LOSS_HOLD"
                loss_s = sim.params["COM_OF_LOSS_T"]
                assert loss_s <= hold.time_s - sim.last_offboard_setpoint_s <= loss_s + 0.05
                assert sim.mode == Px4Mode.AUTO_LOITER
            finally:
                mavsdk_instance.destroy()

    asyncio.run(fly())
