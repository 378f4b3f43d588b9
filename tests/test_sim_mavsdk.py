"""The simulated PX4 vehicle flown by real MAVSDK over UDP loopback."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable
from typing import Any, TypeVar

import numpy as np
import pytest
from loopback import free_udp_port, poll, wait_within
from sim_gcs import CALM

from outcrop.flight.sim.state import Px4Mode, SimVehicleConfig, SimVehicleStatus
from outcrop.flight.sim.vehicle import SimVehicle

T = TypeVar("T")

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
        with SimVehicle(SimVehicleConfig(gcs_port=port, dynamics=CALM)) as sim:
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
        with SimVehicle(SimVehicleConfig(gcs_port=port, dynamics=CALM)) as sim:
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
