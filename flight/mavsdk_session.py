"""The MAVSDK connection under the vehicle link: connect, request, wait, close.

:class:`MavsdkSession` connects to the first autopilot that answers on a URL, awaits MAVSDK
requests with a timeout and polls for states, turning every failure into a
:class:`~outcrop.flight.vehicle.LinkError` that carries the name of the MAVSDK result that
caused it; :class:`outcrop.flight.link.VehicleLink` builds the vehicle's commands and
telemetry on it.  With ``link``, the only modules that import ``mavsdk``.

From the connection on, it watches the vehicle's LOCAL_POSITION_NED stream for a second
vehicle answering on the same link (two simulators on one port share system id 1, and
their streams mix into one): :meth:`MavsdkSession.check_alone`, before arming, refuses
when there are two autopilot system ids or the stream contradicts itself
(:class:`StreamCheck`).
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections import deque
from collections.abc import Awaitable, Callable, Coroutine
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.vehicle import TAKEOFF_TOLERANCE_M, LinkError

__all__ = ["ALONE_WINDOW_S", "LinkConfig", "MavsdkSession", "StreamCheck", "quiet_mavsdk_log"]

T = TypeVar("T")
S = TypeVar("S", bound="MavsdkSession")

ALONE_WINDOW_S = 1.0
"""How long the position stream is watched from the connection on before the first arm,
for a second vehicle on the link [s] (a flight warms up and waits for the vehicle's health
meanwhile: it starts no later)."""
_JUMP_M = 0.5  # a position further than the velocity takes it, by this, is a jump [m]
_RECENT = 20  # steps of the stream looked at (2 s of PX4's 10 Hz LOCAL_POSITION_NED)


def quiet_mavsdk_log() -> None:
    """Keep MAVSDK's debug and info lines off the terminal (warnings and errors stay)."""
    from mavsdk.logging import LogLevel, log_subscribe

    log_subscribe(lambda level, _message, _file, _line: level < LogLevel.WARN)


@dataclass(frozen=True)
class LinkConfig:
    """Parameters of a :class:`VehicleLink`.

    Attributes
    ----------
    command_timeout_s : float
        Longest wait for one MAVSDK request (arm, take-off, mode change ...), seconds.
    poll_period_s : float
        Period at which cached telemetry is re-read while waiting for a state, seconds.
    altitude_tolerance_m : float
        Take-off counts as done within this distance of the requested height, metres
        (PX4's barometer-driven height settles tenths of a metre off).
    mode_change_timeout_s : float
        Longest wait for the flight-mode telemetry to show a requested mode, seconds.
    """

    command_timeout_s: float = 10.0
    poll_period_s: float = 0.05
    altitude_tolerance_m: float = TAKEOFF_TOLERANCE_M
    mode_change_timeout_s: float = 3.0

    def __post_init__(self) -> None:
        for name in (
            "command_timeout_s",
            "poll_period_s",
            "altitude_tolerance_m",
            "mode_change_timeout_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")


def _result_name(error: Exception) -> str:
    """The MAVSDK result name an exception carries (``.result`` or a trailing token)."""
    result = getattr(error, "result", None)
    if result is not None:
        return str(getattr(result, "name", result))
    text = str(error)
    return text.rsplit(":", 1)[-1].strip() or type(error).__name__


class StreamCheck:
    """Whether one position stream comes from two vehicles: over its last ``_RECENT``
    steps, its time going back more than once (two clocks interleaved; a reboot goes back
    once), or its position jumping more than once farther than the velocity takes it in
    the time between (two places; an estimator's reset jumps once)."""

    def __init__(self) -> None:
        self._last: tuple[float, NDArray[np.float64], float] | None = None
        self._steps: deque[tuple[bool, float]] = deque(maxlen=_RECENT)  # (back, jump [m])

    def add(self, t_s: float, position: ArrayLike, velocity: ArrayLike) -> None:
        """One sample: the vehicle's time [s], position [m] and velocity [m/s] (any frame)."""
        p, speed = np.asarray(position, dtype=float), float(np.linalg.norm(velocity))
        if self._last is not None:
            t0, p0, speed0 = self._last
            d = float(np.linalg.norm(p - p0))
            jump = d if d > max(speed, speed0) * abs(t_s - t0) + _JUMP_M else 0.0
            self._steps.append((t_s < t0, jump))
        self._last = (t_s, p, speed)

    def verdict(self) -> str | None:
        """What says two vehicles answer, None while nothing does."""
        if sum(back for back, _ in self._steps) >= 2:
            return "its position stream's clock jumps back and forth"
        jumps = [jump for _, jump in self._steps if jump > 0.0]
        if len(jumps) >= 2:
            return f"its position jumps back and forth by {max(jumps):.1f} m"
        return None


class MavsdkSession:
    """One MAVSDK instance connected to one autopilot.

    Create it with :meth:`connect`; call :meth:`close` when done.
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
        self._mavsdk = mavsdk_instance
        self._system = system
        self._handle = connection_handle
        self._url = url
        self.config = config
        self._is_closed = False
        self._stream = StreamCheck()
        self._watches: list[asyncio.Task[None]] = []
        self._watch_since = time.monotonic()

    # ------------------------------------------------------------------ lifecycle
    @classmethod
    async def connect(
        cls: type[S], url: str, timeout_s: float, config: LinkConfig | None = None
    ) -> S:
        """Connect to the first autopilot that answers on ``url``.

        Parameters
        ----------
        url : str
            MAVSDK connection URL, e.g. ``"udpin://0.0.0.0:14540"`` (an explicit address
            is required: ``"udpin://:14540"`` is rejected), ``"serial:///dev/ttyACM0:57600"``.
        timeout_s : float
            Longest wait for an autopilot heartbeat, seconds (> 0).
        config : LinkConfig, optional
            Link parameters; defaults to ``LinkConfig()``.

        Returns
        -------
        A connected session (of the class it is called on, e.g. ``VehicleLink``).

        Raises
        ------
        LinkError
            ``result="CONNECTION_URL_INVALID"`` (or another MAVSDK connection result) if
            the URL is refused, ``"NO_AUTOPILOT"`` if none answered within ``timeout_s``.
        ValueError
            If ``timeout_s`` is not finite and > 0.
        """
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError

        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be finite and > 0, got {timeout_s}")
        config = config or LinkConfig()
        cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        mavsdk_instance = Mavsdk(cfg)
        try:
            try:
                handle = await asyncio.wait_for(
                    mavsdk_instance.add_any_connection(url), config.command_timeout_s
                )
            except MavsdkConnectionError as error:
                result = _result_name(error)
                hint = " (give an address, e.g. udpin://0.0.0.0:PORT)" if "://:" in url else ""
                raise LinkError(
                    f"MAVSDK rejected connection URL {url!r}: {result}{hint}", result
                ) from error
            system = await asyncio.wait_for(
                mavsdk_instance.first_autopilot(timeout_s=timeout_s), timeout_s + 2.0
            )
            if system is None:
                raise LinkError(
                    f"no autopilot answered on {url} within {timeout_s:g} s", "NO_AUTOPILOT"
                )
        except BaseException as error:
            mavsdk_instance.destroy()
            if isinstance(error, asyncio.TimeoutError):
                raise LinkError(
                    f"no autopilot answered on {url} within {timeout_s:g} s", "NO_AUTOPILOT"
                ) from error
            raise
        session = cls(mavsdk_instance, system, handle, url, config)
        await session.watch(session._watch_positions())
        return session

    async def watch(self, stream: Coroutine[Any, Any, None]) -> None:
        """Run ``stream`` (a coroutine that consumes MAVSDK subscriptions) until :meth:`close`;
        it has subscribed when this returns."""
        self._watches.append(asyncio.ensure_future(stream))
        await asyncio.sleep(0)

    async def close(self) -> None:
        """Release MAVSDK (stops all traffic to the vehicle). Idempotent."""
        if self._is_closed:
            return
        self._is_closed = True
        for task in self._watches:  # their subscriptions end before MAVSDK goes
            task.cancel()
        if self._watches:
            await asyncio.wait(self._watches)
        self._release()
        self._mavsdk.destroy()

    async def _watch_positions(self) -> None:
        """Feed the LOCAL_POSITION_NED stream to the session's :class:`StreamCheck`."""
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync

        self._watch_since = time.monotonic()
        async for msg in MavlinkDirectAsync(self._system).subscribe_message("LOCAL_POSITION_NED"):
            try:
                f = json.loads(msg.fields_json)
                sample = (f["x"], f["y"], f["z"]), (f["vx"], f["vy"], f["vz"])
                self._stream.add(float(f["time_boot_ms"]) / 1e3, *sample)
            except (ValueError, KeyError, TypeError):
                continue  # not a sample: no evidence either way

    async def check_alone(self) -> None:
        """Raise LinkError ``"TWO_VEHICLES"`` when a second vehicle answers on the link:
        two autopilot system ids, or a position stream that contradicts itself, watched
        for ``ALONE_WINDOW_S`` since the connection (the rest of it is waited for)."""
        if not self._watches:  # not connected through connect(): nothing watched
            return
        await asyncio.sleep(max(0.05, self._watch_since + ALONE_WINDOW_S - time.monotonic()))
        systems = await self._mavsdk.get_systems()
        ids = [await s.get_system_id() for s in systems if await s.has_autopilot()]
        why = f"system ids {', '.join(map(str, sorted(ids)))}" if len(ids) > 1 else None
        why = why or self._stream.verdict()
        if why is not None:
            raise LinkError(
                f"two vehicles answer on {self._url} ({why}): stop one or give each its own "
                "port", "TWO_VEHICLES",
            )  # fmt: skip

    def _release(self) -> None:
        """Let go of what is built on the session, before MAVSDK is destroyed."""

    # ------------------------------------------------------------------ helpers
    async def _request(self, what: str, awaitable: Awaitable[T]) -> T:
        """Await one MAVSDK request; map its failure or a timeout to LinkError."""
        from mavsdk.exceptions import MavsdkError

        if self._is_closed:
            raise LinkError(f"{what} failed: the link is closed", "CLOSED")
        try:
            return await asyncio.wait_for(awaitable, self.config.command_timeout_s)
        except asyncio.TimeoutError as error:
            raise LinkError(
                f"{what} failed: no answer within {self.config.command_timeout_s:g} s",
                "TIMEOUT",
            ) from error
        except MavsdkError as error:
            result = _result_name(error)
            raise LinkError(f"{what} failed: {result}", result) from error

    async def _wait_until(
        self, check: Callable[[], Awaitable[bool]], timeout_s: float, what: str
    ) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be finite and > 0, got {timeout_s}")

        async def loop() -> None:
            while not await check():
                await asyncio.sleep(self.config.poll_period_s)

        try:
            await asyncio.wait_for(loop(), timeout_s)
        except asyncio.TimeoutError as error:
            raise LinkError(
                f"timed out after {timeout_s:g} s waiting for {what}", "TIMEOUT"
            ) from error
