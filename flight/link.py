"""The MAVSDK vehicle link: connect, arm, take off, fly offboard in world ENU, land.

With :mod:`outcrop.flight.mavsdk_session` (the connection it is built on), the only module
of the project that imports ``mavsdk``. Everything it hands out is plain Python / NumPy in
world ENU (x east, y north, z up, metres; yaw counter-clockwise from east, radians); PX4
local NED appears only inside, converted by :mod:`outcrop.flight.ned`.  Every failure is a
:class:`~outcrop.flight.vehicle.LinkError` carrying the name of the MAVSDK result that
caused it (``"COMMAND_DENIED"``, ``"TIMEOUT"``, ``"CONNECTION_URL_INVALID"``, ...).

The offboard set point stream: once offboard is started, MAVSDK re-sends the last set
point at 20 Hz by itself, so PX4's offboard-loss failsafe (``COM_OF_LOSS_T``) never sees a
dead control loop. :meth:`VehicleLink.cut_setpoint_stream` is the kill switch that stops
that re-sending so PX4 fails safe on its own.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.link_home import read_home_geodetic, read_home_W
from outcrop.flight.mavsdk_session import LinkConfig, MavsdkSession
from outcrop.flight.ned import (
    enu2ned,
    ned2enu,
    roll_pitch_frd_deg2flu_rad,
    yaw_enu_rad2ned_deg,
    yaw_ned_deg2enu_rad,
)
from outcrop.flight.pose_feed import POSE_RATE_HZ, feed_pose_history
from outcrop.flight.pose_history import PoseHistory
from outcrop.flight.vehicle import GeodeticPoint, LinkError, TakeoffWatch, VehicleTelemetry
from outcrop.flight.watchdog import Watchdog

__all__ = ["VehicleLink"]


def _frozen_vector(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=np.float64)
    array.flags.writeable = False
    return array


def _check_vector(values: ArrayLike, name: str) -> NDArray[np.float64]:
    array = np.asarray(values, dtype=np.float64)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be 3 finite numbers, shape (3,), got {values!r}")
    return array


def _check_yaw(yaw_enu_rad: float) -> float:
    if not math.isfinite(yaw_enu_rad):
        raise ValueError(f"yaw_enu_rad must be finite, got {yaw_enu_rad!r}")
    return float(yaw_enu_rad2ned_deg(yaw_enu_rad))


class VehicleLink(MavsdkSession):
    """An asyncio link to one PX4 autopilot through MAVSDK.

    Create it with :meth:`connect`; use it as an async context manager or call
    :meth:`close`. Positions, velocities and yaw are in world ENU (see the module
    docstring); the link converts to PX4 local NED with :mod:`outcrop.flight.ned`.
    """

    def __init__(
        self,
        mavsdk_instance: Any,
        system: Any,
        connection_handle: Any,
        url: str,
        config: LinkConfig,
    ) -> None:
        """Use :meth:`connect` instead; this wraps an already discovered system."""
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        super().__init__(mavsdk_instance, system, connection_handle, url, config)
        self._action = ActionAsync(system)
        self._telemetry = TelemetryAsync(system)
        self._offboard: Any = OffboardAsync(system)
        self._is_stream_cut = False
        self._watchdog: Watchdog | None = None

    def _release(self) -> None:
        self.stop_watchdog()
        self._offboard.destroy()

    async def __aenter__(self) -> VehicleLink:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def _flight_mode_name(self) -> str:
        return str((await self._telemetry.flight_mode()).name)

    # ------------------------------------------------------------------ actions
    async def wait_healthy(self, timeout_s: float) -> None:
        """Wait until PX4 reports global position OK, home position OK and armable.

        Raises
        ------
        LinkError
            ``result="NOT_HEALTHY"`` naming the checks still failing after ``timeout_s``.
        """
        missing: list[str] = []

        async def healthy() -> bool:
            health = await self._telemetry.health()
            missing[:] = [
                label
                for label, ok in (
                    ("global position", health.is_global_position_ok),
                    ("home position", health.is_home_position_ok),
                    ("armable", health.is_armable),
                )
                if not ok
            ]
            return not missing

        try:
            await self._wait_until(healthy, timeout_s, "health")
        except LinkError as error:
            raise LinkError(
                f"vehicle not healthy within {timeout_s:g} s: not OK: {', '.join(missing)}",
                "NOT_HEALTHY",
            ) from error

    async def request_telemetry_rate(self, rate_hz: float) -> None:
        """Ask the autopilot for position, velocity and attitude at ``rate_hz`` [Hz];
        LinkError with MAVSDK's result if it refuses."""
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be finite and > 0, got {rate_hz}")
        tel = self._telemetry
        await self._request("set position rate", tel.set_rate_position_velocity_ned(rate_hz))
        await self._request("set attitude rate", tel.set_rate_attitude_euler(rate_hz))
        await self._request("set attitude rate", tel.set_rate_attitude_quaternion(rate_hz))

    async def track_poses(self, history: PoseHistory, rate_hz: float = POSE_RATE_HZ) -> None:
        """Keep ``history`` fed with PX4's positions and attitudes, asked for at ``rate_hz``,
        until the link closes (:mod:`outcrop.flight.pose_feed`)."""
        await self.request_telemetry_rate(rate_hz)
        await self.watch(feed_pose_history(self._telemetry, history))

    async def home_W(self, timeout_s: float) -> NDArray[np.float64]:
        """Home as PX4 reports it (HOME_POSITION: where it armed, or booted), in its local
        frame, world ENU [m], not where the vehicle stands; LinkError ``"TIMEOUT"`` when
        none came within ``timeout_s``."""
        return await read_home_W(self._telemetry, self._wait_until, timeout_s)

    async def home_geodetic(self, timeout_s: float) -> GeodeticPoint:
        """Home's latitude, longitude [deg] and altitude AMSL [m] as PX4 reports it, as
        :meth:`home_W` (:mod:`outcrop.flight.link_home`)."""
        return await read_home_geodetic(self._telemetry, self._wait_until, timeout_s)

    async def arm(self) -> None:
        """Arm the motors, alone on the link (:meth:`check_alone`). Raises LinkError with
        MAVSDK's result (e.g. COMMAND_DENIED), or ``"TWO_VEHICLES"``."""
        await self.check_alone()
        await self._request("arm", self._action.arm())

    async def disarm(self) -> None:
        """Disarm the motors (PX4 refuses in the air). Raises LinkError on refusal."""
        await self._request("disarm", self._action.disarm())

    async def takeoff(self, altitude_m: float, timeout_s: float) -> bool:
        """Take off to ``altitude_m`` above home and wait until PX4 says it is done; True
        when PX4 ended it off that height (and the flight goes on from there).

        Parameters
        ----------
        altitude_m : float
            Take-off height above home, metres (> 0).
        timeout_s : float
            Longest wait until PX4 reports the take-off done (landed state IN_AIR, out of
            its take-off mode) with the height above home within
            ``config.altitude_tolerance_m`` of ``altitude_m``, or holding still where PX4
            ended it (see :class:`~outcrop.flight.vehicle.TakeoffWatch`), seconds.

        Raises
        ------
        LinkError
            If the take-off is refused (MAVSDK result) or not done in time (``"TIMEOUT"``).
        """
        if not (math.isfinite(altitude_m) and altitude_m > 0):
            raise ValueError(f"altitude_m must be finite and > 0, got {altitude_m}")
        await self._request(
            "set take-off altitude", self._action.set_takeoff_altitude(float(altitude_m))
        )
        await self._request("takeoff", self._action.takeoff())

        watch = TakeoffWatch(altitude_m, self.config.altitude_tolerance_m)

        async def reached() -> bool:
            return watch.done(time.monotonic(), await self.telemetry())

        await self._wait_until(reached, timeout_s, f"take-off to {altitude_m:.2f} m")
        return watch.off_height

    async def land(self, timeout_s: float) -> None:
        """Land where the vehicle is and wait until PX4 reports ON_GROUND."""
        await self._request("land", self._action.land())

        async def on_ground() -> bool:
            return bool((await self._telemetry.landed_state()).name == "ON_GROUND")

        await self._wait_until(on_ground, timeout_s, "landed state ON_GROUND")

    async def return_to_launch(self) -> None:
        """Switch PX4 to return-to-launch (does not wait for the landing)."""
        await self._request("return to launch", self._action.return_to_launch())

    async def hold(self) -> None:
        """Switch PX4 to HOLD (loiter at the current position)."""
        await self._request("hold", self._action.hold())

    # ------------------------------------------------------------------ offboard
    def _check_stream(self, what: str) -> None:
        if self._is_stream_cut:
            raise LinkError(f"{what} failed: the set point stream was cut", "STREAM_CUT")

    async def start_offboard(self, position_W: ArrayLike, yaw_enu_rad: float) -> None:
        """Send a first position set point, then switch PX4 to OFFBOARD.

        Parameters
        ----------
        position_W : array-like, shape (3,)
            Set point in world ENU, metres.
        yaw_enu_rad : float
            Heading in world ENU, radians, counter-clockwise from east.

        Raises
        ------
        LinkError
            With MAVSDK's result if PX4 refuses offboard.
        """
        await self.set_position(position_W, yaw_enu_rad)
        await self._request("start offboard", self._offboard.start())

    async def set_position(self, position_W: ArrayLike, yaw_enu_rad: float) -> None:
        """Set the offboard position target.

        Parameters
        ----------
        position_W : array-like, shape (3,)
            Target in world ENU, metres.
        yaw_enu_rad : float
            Heading in world ENU, radians, counter-clockwise from east.
        """
        from mavsdk.asyncio.plugins.offboard import PositionNedYaw

        north_m, east_m, down_m = enu2ned(_check_vector(position_W, "position_W"))
        yaw_ned_deg = _check_yaw(yaw_enu_rad)
        self._check_stream("set position")
        setpoint = PositionNedYaw(float(north_m), float(east_m), float(down_m), yaw_ned_deg)
        await self._request("set position", self._offboard.set_position_ned(setpoint))

    async def set_position_velocity(
        self, position_W: ArrayLike, velocity_W: ArrayLike, yaw_enu_rad: float
    ) -> None:
        """Set the offboard position target with a velocity feed-forward.

        Parameters
        ----------
        position_W : array-like, shape (3,)
            Target in world ENU, metres.
        velocity_W : array-like, shape (3,)
            Feed-forward velocity in world ENU, m/s.
        yaw_enu_rad : float
            Heading in world ENU, radians, counter-clockwise from east.
        """
        from mavsdk.asyncio.plugins.offboard import PositionNedYaw, VelocityNedYaw

        north_m, east_m, down_m = enu2ned(_check_vector(position_W, "position_W"))
        vn, ve, vd = enu2ned(_check_vector(velocity_W, "velocity_W"))
        yaw_ned_deg = _check_yaw(yaw_enu_rad)
        self._check_stream("set position and velocity")
        position = PositionNedYaw(float(north_m), float(east_m), float(down_m), yaw_ned_deg)
        velocity = VelocityNedYaw(float(vn), float(ve), float(vd), yaw_ned_deg)
        await self._request(
            "set position and velocity",
            self._offboard.set_position_velocity_ned(position, velocity),
        )

    async def set_velocity(self, velocity_W: ArrayLike, yaw_enu_rad: float) -> None:
        """Set the offboard velocity target.

        Parameters
        ----------
        velocity_W : array-like, shape (3,)
            Velocity in world ENU, m/s.
        yaw_enu_rad : float
            Heading in world ENU, radians, counter-clockwise from east.
        """
        from mavsdk.asyncio.plugins.offboard import VelocityNedYaw

        north_m_s, east_m_s, down_m_s = enu2ned(_check_vector(velocity_W, "velocity_W"))
        yaw_ned_deg = _check_yaw(yaw_enu_rad)
        self._check_stream("set velocity")
        setpoint = VelocityNedYaw(float(north_m_s), float(east_m_s), float(down_m_s), yaw_ned_deg)
        await self._request("set velocity", self._offboard.set_velocity_ned(setpoint))

    async def stop_offboard(self) -> None:
        """Leave OFFBOARD; PX4 switches to HOLD. Waits until telemetry shows HOLD."""
        self._check_stream("stop offboard")
        await self._request("stop offboard", self._offboard.stop())

        async def in_hold() -> bool:
            return await self._flight_mode_name() == "HOLD"

        await self._wait_until(in_hold, self.config.mode_change_timeout_s, "flight mode HOLD")

    async def cut_setpoint_stream(self) -> None:
        """Kill switch: stop MAVSDK's own 20 Hz re-sending of the last offboard set point.

        PX4 then no longer receives set points and, after ``COM_OF_LOSS_T``, applies its
        offboard-loss failsafe (HOLD, then land). Telemetry and actions keep working; the
        offboard commands of this link raise ``LinkError(result="STREAM_CUT")`` after it.

        Notes
        -----
        It destroys MAVSDK's Offboard plugin, reached through the private attribute
        ``OffboardAsync._plugin`` (mavsdk 4.1; there is no public way to stop the
        re-sending). If that attribute is missing (another mavsdk version), it falls back
        to ``Mavsdk.remove_connection``, which also ends telemetry and actions.
        """
        if not self._cut_stream_now():
            await self._request("remove connection", self._mavsdk.remove_connection(self._handle))

    def _cut_stream_now(self) -> bool:
        """Destroy the Offboard plugin (any thread); False when it cannot be reached."""
        self._is_stream_cut = True
        plugin = getattr(self._offboard, "_plugin", None)
        if plugin is not None and callable(getattr(plugin, "destroy", None)):
            plugin.destroy()
            return True
        return False

    def start_watchdog(self, timeout_s: float) -> None:
        """Cut the set point stream when :meth:`feed` is not called for ``timeout_s``.

        A control loop that hangs (a stuck computation, a blocked event loop) stops
        feeding; the watchdog thread then stops MAVSDK's re-sending, so PX4's own
        offboard-loss failsafe takes over ``COM_OF_LOSS_T`` later instead of the vehicle
        flying on toward a stale set point.  A dead process needs no watchdog: its MAVSDK
        dies with it.
        """
        self.stop_watchdog()
        self._watchdog = Watchdog(timeout_s, self._watchdog_cut)

    def _watchdog_cut(self) -> None:
        if not self._cut_stream_now():
            self._mavsdk.destroy()  # no plugin to destroy: end all traffic

    @property
    def watchdog_running(self) -> bool:
        return self._watchdog is not None and not self._watchdog.stopped

    @property
    def watchdog_fired(self) -> bool:
        return self._watchdog is not None and self._watchdog.fired

    def feed(self) -> None:
        """The control loop is alive (see :meth:`start_watchdog`)."""
        if self._watchdog is not None:
            self._watchdog.feed()

    def stop_watchdog(self) -> None:
        if self._watchdog is not None:
            self._watchdog.stop()

    # ------------------------------------------------------------------ telemetry
    async def telemetry(self) -> VehicleTelemetry:
        """The latest cached vehicle state, converted to world ENU.

        Raises
        ------
        LinkError
            ``result="LINK_LOST"`` once MAVSDK has heard no heartbeat from the autopilot
            for 3 s (its own timeout): the state would be stale.
        """
        if not await self._system.is_connected():
            raise LinkError(
                "no heartbeat from the autopilot for 3 s: the link is lost "
                "(PX4 is left to its own failsafe)",
                "LINK_LOST",
            )
        tel = self._telemetry
        pos_vel = await tel.position_velocity_ned()
        attitude = await tel.attitude_euler()
        battery = await tel.battery()
        position_ned = (pos_vel.position.north_m, pos_vel.position.east_m, pos_vel.position.down_m)
        velocity_ned = (
            pos_vel.velocity.north_m_s,
            pos_vel.velocity.east_m_s,
            pos_vel.velocity.down_m_s,
        )
        roll_rad, pitch_rad = roll_pitch_frd_deg2flu_rad(attitude.roll_deg, attitude.pitch_deg)
        return VehicleTelemetry(
            position_W=_frozen_vector(ned2enu(position_ned)),
            velocity_W=_frozen_vector(ned2enu(velocity_ned)),
            roll_rad=roll_rad,
            pitch_rad=pitch_rad,
            yaw_enu_rad=float(yaw_ned_deg2enu_rad(attitude.yaw_deg)),
            flight_mode=str((await tel.flight_mode()).name),
            is_armed=bool(await tel.armed()),
            is_in_air=bool(await tel.in_air()),
            landed_state=str((await tel.landed_state()).name),
            battery_fraction=float(battery.remaining_percent) / 100.0,
            relative_altitude_m=float((await tel.position()).relative_altitude_m),
        )
