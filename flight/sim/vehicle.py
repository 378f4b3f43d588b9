"""A simulated PX4 quadrotor that speaks MAVLink 2 over UDP (pymavlink), for MAVSDK.

The vehicle sends to one ground station address (``udpout``: MAVSDK listens with
``udpin://127.0.0.1:PORT``) from its own ephemeral loopback socket and answers on it; the
encoding lives in :mod:`outcrop.flight.sim.telemetry`. With ``link_enabled=False`` there is no
socket at all: a lock-step driver hands messages to :meth:`SimVehicle.deliver` and reads
:meth:`SimVehicle.snapshot`.

Time is simulation time. :meth:`SimVehicle.step` advances it by ``dt_s`` and pumps the
MAVLink I/O in the same call, so a test can drive it lock-step; :meth:`SimVehicle.run`
paces the same loop against the wall clock (optionally sped up) and :meth:`SimVehicle.start`
runs it in a thread.

Frames: world ENU, whose origin is the geodetic point ``home_lat_deg`` / ``home_lon_deg`` /
``home_alt_amsl_m`` and is PX4's local NED origin too; the vehicle boots on the ground at
``spawn_xy_m``, which is its home (HOME_POSITION, RTL, relative altitude).

The PX4 behaviour itself (modes, commands, failsafes, crash) is :class:`Px4Model`'s
(:mod:`outcrop.flight.sim.px4`); this module puts it on its link and in time.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from outcrop.flight.sim.commands import decode_command, decode_setpoint, param_name
from outcrop.flight.sim.px4 import Px4Model, SignedDistance
from outcrop.flight.sim.state import GeodeticOrigin, SimSnapshot, SimVehicleConfig, take_snapshot
from outcrop.flight.sim.telemetry import TelemetryLink, telemetry_command

__all__ = ["SimVehicle"]


class SimVehicle(Px4Model):
    """Simulated PX4 quadrotor on a MAVLink 2 UDP link.

    Parameters and attributes are :class:`Px4Model`'s; ``config`` also says where the
    link sends (``gcs_host``, ``gcs_port``) and whether there is one (``link_enabled``).
    Use as a context manager (or call :meth:`close`) to release the socket and thread.
    """

    def __init__(
        self, config: SimVehicleConfig, signed_distance: SignedDistance | None = None
    ) -> None:
        super().__init__(config, signed_distance)
        self.received_commands: list[tuple[float, int, tuple[float, ...]]] = []
        self.errors: list[str] = []
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._link: TelemetryLink | None = None
        if config.link_enabled:
            origin = GeodeticOrigin(
                config.home_lat_deg, config.home_lon_deg, config.home_alt_amsl_m
            )
            self._link = TelemetryLink(
                (config.gcs_host, config.gcs_port), config.system_id, config.component_id, origin
            )

    # ------------------------------------------------------------------ public API
    @property
    def local_address(self) -> tuple[str, int]:
        """(host, port) of the vehicle's own UDP socket (where it receives)."""
        if self._link is None:
            raise RuntimeError("the MAVLink link is disabled (link_enabled=False)")
        return self._link.local_address

    @property
    def position_W(self) -> NDArray[np.float64]:
        """True position, (3,) float64, metres, world ENU."""
        with self._lock:
            return self.dynamics.position_W.copy()

    def snapshot(self) -> SimSnapshot:
        """The true state now (world ENU, body FLU), taken under the lock."""
        with self._lock:
            return take_snapshot(self)

    def deliver(self, msg: Any) -> int | None:
        """Handle one pymavlink message object as if it had arrived on the link.

        Returns
        -------
        int or None
            The MAV_RESULT of a COMMAND_LONG / COMMAND_INT / SET_MODE (also sent as
            COMMAND_ACK when the link is enabled), None for any other message.
        """
        with self._lock:
            return self._handle_safely(msg)

    def step(self, dt_s: float) -> None:
        """Advance simulation time by ``dt_s`` seconds: read MAVLink, run the flight modes
        and the dynamics, check for a crash, send the telemetry that is due."""
        if not math.isfinite(dt_s) or dt_s <= 0.0:
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        with self._lock:
            if self._link is not None:
                for msg in self._link.receive():
                    self._handle_safely(msg)
            self._advance(dt_s)
            if self._link is not None:
                self._link.send_due(self)

    def run(
        self,
        time_scale: float = 1.0,
        dt_s: float = 0.01,
        keep_going: Callable[[], bool] | None = None,
    ) -> None:
        """Call :meth:`step` in this thread, ``time_scale`` simulated seconds per
        wall-clock second, until :meth:`stop` is called or ``keep_going()`` (asked after
        every step) returns False."""
        if not math.isfinite(time_scale) or time_scale <= 0.0:
            raise ValueError(f"time_scale must be finite and > 0, got {time_scale}")
        start_wall = time.monotonic()
        start_sim = self.time_s
        while not self._stop.is_set():
            self.step(dt_s)
            if keep_going is not None and not keep_going():
                return
            lag_s = (self.time_s - start_sim) / time_scale - (time.monotonic() - start_wall)
            if lag_s > 0.0:
                time.sleep(lag_s)

    def start(self, time_scale: float = 1.0, dt_s: float = 0.01) -> None:
        """Run :meth:`run` in a background thread."""
        if self._thread is not None:
            raise RuntimeError("SimVehicle is already running")
        if not math.isfinite(time_scale) or time_scale <= 0.0:
            raise ValueError(f"time_scale must be finite and > 0, got {time_scale}")
        self._stop.clear()
        self._thread = threading.Thread(
            target=self.run, args=(time_scale, dt_s), name="sim-vehicle", daemon=True
        )
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread (if any)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=5.0)
            self._thread = None

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self.stop()
        if self._link is not None:
            self._link.close()

    def __enter__(self) -> SimVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ handlers
    def _handle_safely(self, msg: Any) -> int | None:
        try:
            return self._handle(msg)
        except Exception as error:  # noqa: BLE001 - keep the vehicle alive, record it
            self.errors.append(f"{msg.get_type()}: {error!r}")
            return None

    def _is_for_me(self, msg: Any) -> bool:
        return int(getattr(msg, "target_system", 0)) in (0, self.config.system_id)

    def _handle(self, msg: Any) -> int | None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT", "SET_MODE") and self._is_for_me(msg):
            command, params = decode_command(msg)
            self.received_commands.append((self.time_s, command, params))
            result = mavlink.MAV_RESULT_FAILED
            try:
                result = self._command(command, params)
            finally:
                if self._link is not None:
                    self._link.ack(msg, command, result)
            return result
        if kind == "SET_POSITION_TARGET_LOCAL_NED" and self._is_for_me(msg):
            self._offboard_setpoint(decode_setpoint(msg, self.dynamics.yaw_rad))
        elif kind == "PARAM_SET" and self._is_for_me(msg):
            name = param_name(msg.param_id)
            if name in self.params:
                self.params[name] = float(msg.param_value)
            if self._link is not None:
                self._link.send_param(self.params, name)
        elif self._link is not None:
            self._link.answer(msg, self.time_s, self.params)
        return None

    def _statustext(self, severity: int, text: str) -> None:
        if self._link is not None:
            self._link.statustext(severity, text)

    def _telemetry_command(self, command: int, p: tuple[float, ...]) -> int | None:
        return telemetry_command(self._link, command, p, self)
