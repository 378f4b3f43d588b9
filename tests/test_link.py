"""VehicleLink against the simulated PX4 (real MAVSDK over UDP loopback, sim at 2x)."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator, Awaitable
from contextlib import asynccontextmanager
from dataclasses import astuple
from typing import TypeVar

import numpy as np
import pytest
from loopback import free_udp_port, poll, wait_within
from sim_gcs import CALM

from outcrop.flight.geodetic import lat_lon_alt2enu
from outcrop.flight.sim.lockstep import LockstepVehicle
from outcrop.flight.sim.state import Px4Mode, SimVehicleConfig, SimVehicleStatus
from outcrop.flight.sim.vehicle import SimVehicle

pytest.importorskip("mavsdk.asyncio")

from outcrop.flight.link import VehicleLink
from outcrop.flight.mavsdk_session import LinkConfig
from outcrop.flight.vehicle import LinkError

T = TypeVar("T")


async def within(awaitable: Awaitable[T], timeout_s: float = 20.0) -> T:
    return await wait_within(awaitable, timeout_s)


@asynccontextmanager
async def sim_and_link(**config: object) -> AsyncIterator[tuple[SimVehicle, VehicleLink]]:
    port = free_udp_port()
    config.setdefault("dynamics", CALM)
    with SimVehicle(SimVehicleConfig(gcs_port=port, **config)) as sim:  # type: ignore[arg-type]
        sim.start(time_scale=2.0)
        link = await within(VehicleLink.connect(f"udpin://127.0.0.1:{port}", timeout_s=10.0))
        async with link:
            yield sim, link


async def airborne(link: VehicleLink, altitude_m: float = 3.0) -> None:
    await within(link.wait_healthy(timeout_s=10.0))
    await within(link.arm())
    await within(link.takeoff(altitude_m, timeout_s=15.0))


def test_home_is_read_from_px4_not_taken_from_where_the_vehicle_is() -> None:
    async def fly() -> None:
        # spawned 5 m east and 3 m south of the local frame's origin
        async with sim_and_link(spawn_xy_m=(5.0, -3.0)) as (sim, link):
            np.testing.assert_allclose(await within(link.home_W(10.0)), [5.0, -3.0, 0.0])
            await airborne(link)
            await within(link.start_offboard(sim.position_W, 0.0))
            await within(link.set_position([9.0, 1.0, 3.0], 0.0))
            await poll(lambda: _away(link), 15.0, "4 m away from home")
            np.testing.assert_allclose(await within(link.home_W(1.0)), [5.0, -3.0, 0.0])

    async def _away(link: VehicleLink) -> bool:
        return float(np.linalg.norm((await link.telemetry()).position_W[:2] - [5.0, -3.0])) > 4.0

    asyncio.run(fly())


def test_home_on_the_globe_is_px4s_home_position_as_lock_step_gives_it() -> None:
    async def fly() -> None:
        async with sim_and_link(spawn_xy_m=(5.0, -3.0)) as (sim, link):
            home = await within(link.home_geodetic(10.0))
            offline = SimVehicle(SimVehicleConfig(gcs_port=0, link_enabled=False,
                                                  spawn_xy_m=(5.0, -3.0)))  # fmt: skip
            same = await LockstepVehicle(offline).home_geodetic(1.0)
            # MAVSDK's altitude is a float32: 6e-5 m steps at 863 m
            np.testing.assert_allclose(astuple(home), astuple(same), atol=1e-4, rtol=0)
            assert home.lat_deg == pytest.approx(same.lat_deg, abs=1e-9)
            assert home.lon_deg == pytest.approx(same.lon_deg, abs=1e-9)
            c = sim.config
            origin = [[c.home_lat_deg, c.home_lon_deg, c.home_alt_amsl_m]]
            # PX4's local origin, seen from home: back where home is from it (to 1e-7 deg)
            np.testing.assert_allclose(lat_lon_alt2enu(origin, home), [[-5.0, 3.0, 0.0]],
                                       atol=0.01)  # fmt: skip

    asyncio.run(fly())


def test_connect_arm_takeoff_offboard_in_enu_hold_land() -> None:
    async def fly() -> None:
        async with sim_and_link() as (sim, link):
            await airborne(link)
            tel = await link.telemetry()
            assert tel.relative_altitude_m == pytest.approx(3.0, abs=0.2)
            assert tel.position_W[2] == pytest.approx(3.0, abs=0.2)
            assert tel.is_armed and tel.is_in_air
            assert tel.landed_state == "IN_AIR"
            assert 0.0 < tel.battery_fraction <= 1.0
            with pytest.raises(ValueError, match="is read-only"):
                tel.position_W[0] = 1.0

            target_W = np.array([4.0, 2.0, 3.0])  # 4 m east, 2 m north, 3 m up
            facing_north = math.pi / 2
            await within(link.start_offboard(tel.position_W, facing_north))
            await within(link.set_position(target_W, facing_north))

            async def settled_at_target() -> bool:
                tel = await link.telemetry()
                return bool(
                    np.linalg.norm(tel.position_W - target_W) < 0.1
                    and np.linalg.norm(tel.velocity_W) < 0.1
                )

            await poll(settled_at_target, 15.0, "settled 4 m east, 2 m north")
            np.testing.assert_allclose(sim.position_W, target_W, atol=0.15)

            async def offboard_and_facing_north() -> bool:
                tel = await link.telemetry()
                return tel.flight_mode == "OFFBOARD" and abs(tel.yaw_enu_rad - facing_north) < 0.05

            await poll(offboard_and_facing_north, 3.0, "OFFBOARD, facing north")
            tel = await link.telemetry()
            assert abs(tel.roll_rad) < 0.1 and abs(tel.pitch_rad) < 0.1  # hovering level
            assert sim.mode == Px4Mode.OFFBOARD

            await within(link.stop_offboard())
            assert (await link.telemetry()).flight_mode == "HOLD"
            assert sim.mode == Px4Mode.AUTO_LOITER
            with pytest.raises(ValueError, match=r"position_W must be 3 finite numbers.*\[1, 2\]"):
                await link.set_position([1, 2], 0.0)

            await within(link.land(timeout_s=20.0))
            tel = await link.telemetry()
            assert tel.landed_state == "ON_GROUND"
            await within(link.disarm())

            async def disarmed() -> bool:
                return not (await link.telemetry()).is_armed

            await poll(disarmed, 3.0, "disarmed")
            assert not sim.armed
            np.testing.assert_allclose(sim.position_W[:2], target_W[:2], atol=0.2)
            assert sim.errors == []
            assert sim.status == SimVehicleStatus.OK

    asyncio.run(fly())


def test_velocity_setpoint_in_enu() -> None:
    async def fly() -> None:
        async with sim_and_link() as (sim, link):
            await airborne(link, altitude_m=2.0)
            facing_east = 0.0
            await within(link.start_offboard((await link.telemetry()).position_W, facing_east))
            north_1_m_s = np.array([0.0, 1.0, 0.0])
            await within(link.set_velocity(north_1_m_s, facing_east))

            rolls_rad: list[float] = []

            async def flying_north() -> bool:
                tel = await link.telemetry()
                rolls_rad.append(tel.roll_rad)
                return bool(np.linalg.norm(tel.velocity_W - north_1_m_s) < 0.1)

            await poll(flying_north, 10.0, "1 m/s north")
            # Facing east, speeding up to the north (body left) banks left: FLU roll < 0.
            assert min(rolls_rad) < -0.02
            assert max(rolls_rad) < 0.02
            np.testing.assert_allclose(sim.dynamics.velocity_W, north_1_m_s, atol=0.1)
            east_1_m_s = np.array([1.0, 0.0, 0.0])
            await within(link.set_velocity(east_1_m_s, facing_east))
            pitches_rad: list[float] = []

            async def flying_east() -> bool:
                tel = await link.telemetry()
                pitches_rad.append(tel.pitch_rad)
                return bool(np.linalg.norm(tel.velocity_W - east_1_m_s) < 0.1)

            await poll(flying_east, 10.0, "1 m/s east")
            # Speeding up forward (east) tips the nose down: FLU pitch > 0.
            assert max(pitches_rad) > 0.02
            await within(link.stop_offboard())

    asyncio.run(fly())


def test_connect_to_silent_port_times_out_with_reason() -> None:
    port = free_udp_port()
    url = f"udpin://127.0.0.1:{port}"

    async def connect() -> None:
        await within(VehicleLink.connect(url, timeout_s=2.0), 6.0)

    start_s = time.monotonic()
    with pytest.raises(LinkError, match=rf"^no autopilot answered on {url} within 2 s$") as info:
        asyncio.run(connect())
    assert info.value.result == "NO_AUTOPILOT"
    assert time.monotonic() - start_s < 4.0


def test_invalid_url_is_rejected_with_reason() -> None:
    async def connect() -> None:
        await within(VehicleLink.connect("udpin://:14540", timeout_s=2.0), 6.0)

    with pytest.raises(LinkError, match="CONNECTION_URL_INVALID.*udpin://0.0.0.0:PORT") as info:
        asyncio.run(connect())
    assert info.value.result == "CONNECTION_URL_INVALID"


def test_arm_refused_without_gps_names_the_reason() -> None:
    async def fly() -> None:
        async with sim_and_link() as (sim, link):
            sim.gps_fix_ok = False
            with pytest.raises(
                LinkError, match="^vehicle not healthy within 1 s: not OK: "
            ) as info:
                await within(link.wait_healthy(timeout_s=1.0))
            assert info.value.result == "NOT_HEALTHY"
            assert "global position" in str(info.value)
            with pytest.raises(LinkError, match="^arm failed: COMMAND_DENIED$") as info:
                await within(link.arm())
            assert info.value.result == "COMMAND_DENIED"
            assert not sim.armed
            sim.gps_fix_ok = True  # the GPS was the reason: with it, arming works
            await within(link.wait_healthy(timeout_s=10.0))
            await within(link.arm())
            assert sim.armed

    asyncio.run(fly())


class WithoutPrivatePlugin:
    """An OffboardAsync seen through its public methods only (no ``_plugin``)."""

    def __init__(self, inner: object) -> None:
        self._inner = inner

    def __getattr__(self, name: str) -> object:
        if name == "_plugin":
            raise AttributeError(name)
        return getattr(self._inner, name)


@pytest.mark.parametrize("how", ["destroy_offboard_plugin", "remove_connection_fallback"])
def test_cut_setpoint_stream_lets_px4_fail_safe(how: str) -> None:
    async def fly() -> None:
        async with sim_and_link() as (sim, link):
            await airborne(link, altitude_m=2.0)
            await within(link.start_offboard((await link.telemetry()).position_W, 0.0))
            await asyncio.sleep(0.5)  # MAVSDK streams: stays in OFFBOARD
            assert sim.mode == Px4Mode.OFFBOARD
            if how == "remove_connection_fallback":
                # A mavsdk without the private attribute: the plugin keeps re-sending until
                # the fallback removes the connection.
                link._offboard = WithoutPrivatePlugin(link._offboard)
            await within(link.cut_setpoint_stream())

            async def left_offboard() -> bool:
                return sim.mode != Px4Mode.OFFBOARD

            # COM_OF_LOSS_T = 1 s of sim time = 0.5 s of wall time at 2x; ~1.5 s is generous.
            await poll(left_offboard, 1.5, "offboard-loss failsafe")
            assert sim.failsafes[0].reason == "OFFBOARD_LOSS_HOLD"
            assert sim.mode == Px4Mode.AUTO_LOITER
            with pytest.raises(LinkError, match="set point stream was cut") as info:
                await link.set_position([0.0, 0.0, 2.0], 0.0)
            assert info.value.result == "STREAM_CUT"

    asyncio.run(fly())


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="poll_period_s must be finite and > 0, got 0.0"):
        LinkConfig(poll_period_s=0.0)
    with pytest.raises(ValueError, match="timeout_s must be finite and > 0, got -1"):
        asyncio.run(VehicleLink.connect("udpin://127.0.0.1:14540", timeout_s=-1))
