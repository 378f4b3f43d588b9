"""A tiny pymavlink ground station and lock-step helpers for the simulated PX4's tests."""

from __future__ import annotations

import math
import socket
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.sim.dynamics import DynamicsConfig
from outcrop.flight.sim.state import Px4Mode, SimVehicleConfig
from outcrop.flight.sim.vehicle import SimVehicle

DT_S = 0.01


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


CALM = DynamicsConfig(drift_std_xy_m_s=0.0, drift_std_z_m_s=0.0)
"""A vehicle whose estimate does not drift: for tests of the emulator's modes and
messages, which check where it went."""


def make_lockstep(**overrides: Any) -> tuple[SimVehicle, Gcs]:
    overrides.setdefault("dynamics", CALM)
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
