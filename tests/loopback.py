"""Helpers of the MAVLink / MAVSDK tests on UDP loopback: a free port, bounded awaits."""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Awaitable, Callable
from typing import TypeVar

T = TypeVar("T")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


async def wait_within(awaitable: Awaitable[T], timeout_s: float) -> T:
    """``awaitable``'s result, or asyncio.TimeoutError after ``timeout_s`` [s]."""
    return await asyncio.wait_for(awaitable, timeout_s)


async def poll(check: Callable[[], Awaitable[bool]], timeout_s: float, what: str) -> None:
    """Wait until ``check()`` is true, polling every 50 ms; AssertionError after timeout_s."""

    async def loop() -> None:
        while not await check():
            await asyncio.sleep(0.05)

    try:
        await asyncio.wait_for(loop(), timeout_s)
    except asyncio.TimeoutError as error:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}") from error
