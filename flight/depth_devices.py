"""The live depth sensors ``outcrop fly --depth SOURCE`` can read, opened as frame streams.

SOURCE is one of

- ``realsense`` or ``realsense:SERIAL`` — an Intel RealSense camera through pyrealsense2
  (``pip install 'outcrop[realsense]'``), the first one found or the one with that serial;
- ``bag:FILE.bag`` — a RealSense recording played through the same pipeline at its recorded
  rate, as if live (it ends when the recording does);
- ``evo64px:PORT`` — a TeraRanger Evo 64px on a serial port (``/dev/ttyACM0``), configured
  with acknowledged commands (distance + ambient output, close-range mode);
- ``evo60m:PORT`` — a single-beam TeraRanger Evo 60 m (``/dev/ttyUSB0``), for the
  ``sidestep`` strategy.

:func:`open_device` opens one as a :class:`DeviceStream`: ``frames()`` yields DepthFrames
with the identity pose, stamped with the host's monotonic time at which they were taken
(the TeraRangers report none: the time the frame's last byte was read, minus
:data:`EVO_LATENCY_S`); ``rejected_fraction()`` is the share of the frames it received that
failed their checks (CRC, framing) since the last call.  Every failure is a
:class:`DepthDeviceError` with a one-line reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from outcrop.perception.frame import DepthFrame, Intrinsics, sensor_model
from outcrop.perception.realsense_live import (
    RealSenseLiveError,
    RealSenseStream,
    RealSenseStreamConfig,
)
from outcrop.perception.teraranger import (
    Evo60m,
    Evo64px,
    TerarangerError,
    TerarangerSerialConfig,
)
from outcrop.perception.teraranger_protocol import ParserStats

__all__ = [
    "EVO_LATENCY_S",
    "KINDS",
    "DepthDevice",
    "DepthDeviceError",
    "DeviceStream",
    "open_device",
    "parse_depth_source",
]

EVO_LATENCY_S = 0.01
"""A TeraRanger frame's last byte read to the moment it measured [s]: the Evo's datasheets
give no latency; this is the transfer of a frame over USB CDC plus part of its
integration, an estimate (at 1 m/s it is 1 cm)."""
FRAME_TIMEOUT_S = 0.5
"""No valid frame for this long is a silent sensor [s] (the supervisor brakes on stale
depth after the same time)."""
KINDS = {
    "realsense": "realsense-d435",
    "bag": "realsense-d435",
    "evo64px": "teraranger-evo-64px",
    "evo60m": "teraranger-evo-60m",
}
"""SOURCE kind → the sensor model its frames are."""


class DepthDeviceError(RuntimeError):
    """A live depth sensor cannot be opened or read; the message is one line."""


@dataclass(frozen=True)
class DepthDevice:
    """A parsed ``--depth SOURCE``: ``kind`` (a key of :data:`KINDS`) and its ``target``
    (serial number, file or port; None for the first RealSense)."""

    kind: str
    target: str | None

    @property
    def model(self) -> str:
        return KINDS[self.kind]

    def __str__(self) -> str:
        return self.kind if self.target is None else f"{self.kind}:{self.target}"


def parse_depth_source(text: str) -> DepthDevice:
    """``--depth`` SOURCE → DepthDevice; ValueError (one line) naming what is wrong."""
    kind, _, target = text.partition(":")
    if kind not in KINDS:
        raise ValueError(
            f"--depth {text!r}: expected realsense[:SERIAL], bag:FILE, evo64px:PORT or "
            "evo60m:PORT"
        )
    if kind == "realsense":
        return DepthDevice(kind, target or None)
    if not target:
        what = "FILE" if kind == "bag" else "PORT"
        raise ValueError(f"--depth {text!r}: {kind} needs a {what} ({kind}:{what})")
    if kind == "bag" and not Path(target).is_file():
        raise ValueError(f"--depth {text!r}: no such file {target!r}")
    return DepthDevice(kind, target)


class DeviceStream(Protocol):
    """An open sensor (see the module docstring); ``intrinsics`` those of its frames (None:
    not known, a recording without frames)."""

    name: str
    intrinsics: Intrinsics | None

    def frames(self) -> Iterator[DepthFrame]: ...
    def rejected_fraction(self) -> float: ...
    def close(self) -> None: ...


def open_device(device: DepthDevice) -> DeviceStream:
    """Open ``device`` and check that it answers (the Evo 64px acknowledges its set-up);
    DepthDeviceError otherwise."""
    if device.kind in ("realsense", "bag"):
        return _RealSense(device)
    return _Evo(device)


class _RealSense:
    def __init__(self, device: DepthDevice) -> None:
        serial = device.target if device.kind == "realsense" else None
        bag = device.target if device.kind == "bag" else None
        try:
            self._stream = RealSenseStream(serial, bag, RealSenseStreamConfig(), FRAME_TIMEOUT_S)
        except RealSenseLiveError as exc:
            raise DepthDeviceError(str(exc)) from None
        self._frames = self._stream.frames()
        try:
            self._first: DepthFrame | None = next(self._frames, None)  # started, and answers
        except RealSenseLiveError as exc:
            self._stream.close()
            raise DepthDeviceError(str(exc)) from None
        self.name = self._stream.name
        self.intrinsics = None if self._first is None else self._first.intrinsics

    def frames(self) -> Iterator[DepthFrame]:
        try:
            if self._first is not None:
                first, self._first = self._first, None
                yield first
            yield from self._frames
        except RealSenseLiveError as exc:
            raise DepthDeviceError(str(exc)) from None

    def rejected_fraction(self) -> float:
        return 0.0  # librealsense drops bad frames itself

    def close(self) -> None:
        self._stream.close()


class _Evo:
    def __init__(self, device: DepthDevice) -> None:
        assert device.target is not None
        config = TerarangerSerialConfig(frame_timeout_s=FRAME_TIMEOUT_S)
        self._sensor: Evo64px | Evo60m
        try:
            self._sensor = (Evo64px if device.kind == "evo64px" else Evo60m)(device.target, config)
        except TerarangerError as exc:
            raise DepthDeviceError(str(exc)) from None
        try:
            self._sensor.start()
        except TerarangerError as exc:
            self._sensor.close()
            raise DepthDeviceError(str(exc)) from None
        self.name = KINDS[device.kind]
        self.intrinsics: Intrinsics | None = sensor_model(self.name).intrinsics
        self._seen = ParserStats()

    def frames(self) -> Iterator[DepthFrame]:
        sensor = self._sensor
        readings = sensor.frames() if isinstance(sensor, Evo64px) else sensor.readings()
        try:
            for reading in readings:
                frame = reading.to_depth_frame(np.eye(4))
                yield dataclasses.replace(frame, timestamp_s=frame.timestamp_s - EVO_LATENCY_S)
        except TerarangerError as exc:
            raise DepthDeviceError(str(exc)) from None

    def rejected_fraction(self) -> float:
        now, before = self._sensor.stats, self._seen
        self._seen = now
        good, bad = now.frames - before.frames, now.rejected - before.rejected
        return bad / (good + bad) if good + bad > 0 else 0.0

    def close(self) -> None:
        self._sensor.close()
