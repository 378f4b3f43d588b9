"""TeraRanger Evo 64px and Evo 60 m emulators on real pseudo-terminals, seeing the scene
from the simulated vehicle's true pose.

Each emulator renders the scene (:class:`outcrop.flight.depth_sensor.SceneDepthSensor`,
through the mount's ``cam2body``) at the pose its ``pose`` callable returns at the moment
the frame is due — the simulator's true state, ``SimVehicle.snapshot`` — and speaks the
sensor's own protocol on a pseudo-terminal (:mod:`outcrop.flight.sim.serial_emulator`):
the frames are the real encoder's (:mod:`outcrop.perception.teraranger_protocol`, CRC
included) and the commands those of :mod:`outcrop.perception.teraranger_commands`.

**Evo 64px** (Terabee datasheet, sections 5.3-5.4; Terabee/terabee_api's driver and its
tests for the ack bytes):

- every well-formed command gets the 4-byte reply ``0x14, command >> 4, 0x00 | 0xFF,
  CRC-8``: ACK for the six documented commands, NACK (0xFF) for any other command with a
  good CRC; bytes that form no command get no reply;
- power-on state: distance + ambient output, close-range mode; on the USB backboard
  (default) nothing is sent until "activate output" (``00 52 02 01 DF``), on the UART
  backboard (``usb=False``) frames stream from power-on;
- close-range mode: 0.1-5 m; the datasheet says it merges two exposures "at a reduced
  sampling rate", taken here as half the fast rate (65 frames/s); fast mode: 0.5-5 m
  at the datasheet's 130 frames/s;
- per pixel, the distance along its ray [mm]; 0 when the target is nearer than the
  mode's minimum, 0x3FFF when nothing is within 5 m (no return), 1 when a target is in
  range but the pixel has no reading (a dropout of the noise model);
- ambient values: no light model — seeded counts of the size Terabee's real captures
  hold indoors (0-75).

**Evo 60 m** (user manual, section 4.4): free running from power-on in binary mode
(``'T'``, distance [mm] big-endian, CRC-8); ``00 11 01 45`` switches to text mode
(``"1234\\n"``, ``"-Inf\\n"`` too close, ``"+Inf\\n"`` too far, ``"-1\\n"`` no reading),
``00 11 02 4C`` back.  No reply to any command (none is documented; Terabee's drivers
read none).  0.5-60 m, one beam along the optical axis.  The manual gives no update rate:
240 readings/s is assumed (``rate_hz``).

The baud rate is not emulated: over USB the Evo's virtual serial port is not limited by
its nominal 115 200 baud.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.flight.depth_sensor import DepthSensorConfig, SceneDepthSensor
from outcrop.flight.sim.serial_emulator import SerialSensorEmulator, ack_reply
from outcrop.perception.mount import FORWARD_CAM2BODY
from outcrop.perception.synthetic import NoiseConfig
from outcrop.perception.teraranger_commands import (
    Evo60mCommand,
    Evo64pxCommand,
    Evo64pxRangeMode,
)
from outcrop.perception.teraranger_frames import Evo64pxLayout
from outcrop.perception.teraranger_protocol import encode_evo60m_frame, encode_evo64px_frame
from outcrop.planning.scene import Scene

__all__ = [
    "BodyPose",
    "Evo60mEmulator",
    "Evo60mEmulatorConfig",
    "Evo64pxEmulator",
    "Evo64pxEmulatorConfig",
    "PoseSample",
    "wire_distance_mm",
]


class BodyPose(Protocol):
    """The vehicle's true pose at one instant, as :class:`SimSnapshot` holds it: time [s],
    ``position_W`` (3,) [m] world ENU, roll and pitch of body FLU and the ENU yaw [rad]."""

    @property
    def time_s(self) -> float: ...
    @property
    def position_W(self) -> NDArray[np.float64]: ...
    @property
    def roll_rad(self) -> float: ...
    @property
    def pitch_rad(self) -> float: ...
    @property
    def yaw_rad(self) -> float: ...


@dataclass(frozen=True)
class PoseSample:
    """A fixed :class:`BodyPose` (for tests and a parked vehicle); ``position_W`` (3,) [m]."""

    time_s: float
    position_W: NDArray[np.float64]
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        position = np.array(self.position_W, dtype=np.float64)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ValueError(f"position_W must be 3 finite numbers, got {self.position_W!r}")
        object.__setattr__(self, "position_W", position)


def wire_distance_mm(
    range_m: ArrayLike,
    true_range_m: ArrayLike,
    *,
    min_range_m: float,
    max_range_m: float,
    too_far_code: int,
) -> NDArray[np.int64]:
    """The distance code a TeraRanger sends for each pixel [mm].

    Parameters
    ----------
    range_m : (H, W) measured distance along each ray [m]; 0 or NaN = no reading
    true_range_m : (H, W) noise-free distance along each ray [m]; inf = nothing hit
    min_range_m, max_range_m : the mode's limits [m]
    too_far_code : 0x3FFF (Evo 64px) or 0xFFFF (Evo 60 m)

    Returns
    -------
    (H, W) int64: a reading in [min, max] rounded to the millimetre; 0 (too close) for a
    reading below min or no reading with the target nearer than min; ``too_far_code`` for
    no reading with nothing within max; 1 (invalid) for no reading with a target in range.
    """
    measured = np.asarray(range_m, dtype=np.float64)
    truth = np.asarray(true_range_m, dtype=np.float64)
    if measured.shape != truth.shape:
        raise ValueError(f"range_m {measured.shape} and true_range_m {truth.shape} differ")
    reading = np.isfinite(measured) & (measured > 0) & (measured <= max_range_m)
    codes = np.ones(measured.shape, dtype=np.int64)
    codes[~reading & ~(truth <= max_range_m)] = too_far_code  # inf or NaN: nothing hit
    codes[~reading & (truth < min_range_m)] = 0
    mm = np.round(np.where(reading, measured, 0.0) * 1000.0).astype(np.int64)
    codes[reading] = np.clip(mm[reading], 2, too_far_code - 1)
    codes[reading & (measured < min_range_m)] = 0
    return codes


def _check_rate(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive rate [1/s], got {value!r}")


@dataclass(frozen=True)
class Evo64pxEmulatorConfig:
    """How the emulated Evo 64px behaves.

    Attributes
    ----------
    fast_rate_hz, close_range_rate_hz : float
        Frames per second of each mode, in simulated time (datasheet: 130 in fast mode;
        close range at half of it, see the module).
    fast_min_range_m : float
        Nearest reading in fast mode [m] (datasheet 0.5); close range goes down to the
        sensor model's 0.1 m.
    usb : bool
        USB backboard (output only after "activate output"); False: UART, streams at once.
    time_scale : float
        Simulated seconds per wall-clock second.
    seed : int
        Seed of the sensor noise and the ambient counts.
    noise : NoiseConfig or None
        None: the sensor's own time-of-flight noise.
    """

    fast_rate_hz: float = 130.0
    close_range_rate_hz: float = 65.0
    fast_min_range_m: float = 0.5
    usb: bool = True
    time_scale: float = 1.0
    seed: int = 0
    noise: NoiseConfig | None = None

    def __post_init__(self) -> None:
        _check_rate("fast_rate_hz", self.fast_rate_hz)
        _check_rate("close_range_rate_hz", self.close_range_rate_hz)
        if not (math.isfinite(self.fast_min_range_m) and 0 <= self.fast_min_range_m < 5.0):
            raise ValueError(f"fast_min_range_m must lie in [0, 5) m, got {self.fast_min_range_m}")


@dataclass(frozen=True)
class Evo60mEmulatorConfig:
    """How the emulated Evo 60 m behaves: ``rate_hz`` readings per second in simulated time
    (assumed, see the module), ``time_scale``, ``seed`` and ``noise`` as for the Evo 64px."""

    rate_hz: float = 240.0
    time_scale: float = 1.0
    seed: int = 0
    noise: NoiseConfig | None = None

    def __post_init__(self) -> None:
        _check_rate("rate_hz", self.rate_hz)


class _SceneEvo(SerialSensorEmulator):
    """An Evo that renders ``scene`` at ``pose()`` through ``cam2body``."""

    def __init__(
        self,
        model: str,
        scene: Scene,
        pose: Callable[[], BodyPose],
        cam2body: ArrayLike,
        seed: int,
        noise: NoiseConfig | None,
        time_scale: float,
        link_path: str | Path | None,
    ) -> None:
        self.sensor = SceneDepthSensor(
            scene, DepthSensorConfig(model=model, seed=seed), np.asarray(cam2body), noise
        )
        self._pose = pose
        self._ray_norm = np.linalg.norm(self.sensor.model.intrinsics.rays_C(), axis=-1)
        self._rng = np.random.default_rng(seed)
        super().__init__(time_scale=time_scale, link_path=link_path)

    def _ranges(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(measured, true) distance along each ray [m] at the pose of this instant."""
        p = self._pose()
        body = (np.asarray(p.position_W, dtype=np.float64), p.roll_rad, p.pitch_rad, p.yaw_rad)
        frame = self.sensor.capture(float(p.time_s), *body)
        if frame is None:
            raise RuntimeError(f"the {self.what} renderer returned no frame")
        return frame.depth_m.astype(np.float64) * self._ray_norm, self.sensor.true_range_m(*body)


class Evo64pxEmulator(_SceneEvo):
    """A TeraRanger Evo 64px on a pseudo-terminal (see the module for what it emulates).

    Parameters
    ----------
    scene : Scene
        The true world it sees.
    pose : callable () -> BodyPose
        The vehicle's true pose now (``SimVehicle.snapshot``, or a fixed :class:`PoseSample`).
    cam2body : (4, 4) float64
        The sensor's optical frame in body FLU (``load_mount``); default forward-looking.
    config : Evo64pxEmulatorConfig
    link_path : str or Path, optional
        A symbolic link that follows the pseudo-terminal across replugs.

    Use as a context manager after :meth:`start`: ``with Evo64pxEmulator(...).start() as evo:``
    and open ``evo.path`` with :class:`outcrop.perception.teraranger.Evo64px`.
    """

    what = "Evo 64px"

    def __init__(
        self,
        scene: Scene,
        pose: Callable[[], BodyPose],
        cam2body: ArrayLike = FORWARD_CAM2BODY,
        config: Evo64pxEmulatorConfig | None = None,
        link_path: str | Path | None = None,
    ) -> None:
        self.config = config or Evo64pxEmulatorConfig()
        c = self.config
        super().__init__(
            "teraranger-evo-64px", scene, pose, cam2body, c.seed, c.noise, c.time_scale, link_path
        )
        self._power_on()

    @property
    def layout(self) -> Evo64pxLayout:
        """The output the host last chose (distance + ambient at power-on)."""
        return self._layout

    @property
    def mode(self) -> Evo64pxRangeMode:
        """The measurement mode the host last chose (close range at power-on)."""
        return self._mode

    @property
    def is_streaming(self) -> bool:
        """True while output is activated."""
        return self._streaming

    def _power_on(self) -> None:
        self._layout = Evo64pxLayout.DISTANCE_AMBIENT
        self._mode = Evo64pxRangeMode.CLOSE_RANGE
        self._streaming = not self.config.usb

    def _rate_hz(self) -> float | None:
        if not self._streaming:
            return None
        fast = self._mode is Evo64pxRangeMode.FAST
        return self.config.fast_rate_hz if fast else self.config.close_range_rate_hz

    def _answer(self, command: bytes) -> bytes | None:
        effects = {
            Evo64pxCommand.OUTPUT_DISTANCE: ("_layout", Evo64pxLayout.DISTANCE),
            Evo64pxCommand.OUTPUT_DISTANCE_AMBIENT: ("_layout", Evo64pxLayout.DISTANCE_AMBIENT),
            Evo64pxCommand.CLOSE_RANGE_MODE: ("_mode", Evo64pxRangeMode.CLOSE_RANGE),
            Evo64pxCommand.FAST_MODE: ("_mode", Evo64pxRangeMode.FAST),
            Evo64pxCommand.START_OUTPUT: ("_streaming", True),
            Evo64pxCommand.STOP_OUTPUT: ("_streaming", False),
        }
        for known, (name, value) in effects.items():
            if command == known.encode():
                setattr(self, name, value)
                return ack_reply(command, accepted=True)
        return ack_reply(command, accepted=False)

    def _frame(self) -> bytes:
        measured, truth = self._ranges()
        fast = self._mode is Evo64pxRangeMode.FAST
        model = self.sensor.model
        mm = wire_distance_mm(
            measured,
            truth,
            min_range_m=self.config.fast_min_range_m if fast else model.min_range_m,
            max_range_m=model.max_range_m,
            too_far_code=0x3FFF,
        )
        ambient = None
        if self._layout is Evo64pxLayout.DISTANCE_AMBIENT:
            ambient = self._rng.integers(0, 76, size=(8, 8))
        return encode_evo64px_frame(mm, ambient)

    def _corrupted(self, frame: bytes) -> bytes:
        bad = bytearray(frame)
        bad[-2] ^= 0x01  # the last checksum nibble: still 0x80 | nibble, framing intact
        return bytes(bad)


class Evo60mEmulator(_SceneEvo):
    """A single-beam TeraRanger Evo 60 m on a pseudo-terminal (parameters as
    :class:`Evo64pxEmulator`, with an :class:`Evo60mEmulatorConfig`)."""

    what = "Evo 60 m"

    def __init__(
        self,
        scene: Scene,
        pose: Callable[[], BodyPose],
        cam2body: ArrayLike = FORWARD_CAM2BODY,
        config: Evo60mEmulatorConfig | None = None,
        link_path: str | Path | None = None,
    ) -> None:
        self.config = config or Evo60mEmulatorConfig()
        c = self.config
        super().__init__(
            "teraranger-evo-60m", scene, pose, cam2body, c.seed, c.noise, c.time_scale, link_path
        )
        self._power_on()

    @property
    def is_binary(self) -> bool:
        """True in binary printout mode (the power-on mode), False in text mode."""
        return self._binary

    def _power_on(self) -> None:
        self._binary = True

    def _rate_hz(self) -> float | None:
        return self.config.rate_hz

    def _answer(self, command: bytes) -> bytes | None:
        if command == Evo60mCommand.BINARY_MODE.encode():
            self._binary = True
        elif command == Evo60mCommand.TEXT_MODE.encode():
            self._binary = False
        return None

    def _frame(self) -> bytes:
        measured, truth = self._ranges()
        model = self.sensor.model
        code = int(
            wire_distance_mm(
                measured,
                truth,
                min_range_m=model.min_range_m,
                max_range_m=model.max_range_m,
                too_far_code=0xFFFF,
            )[0, 0]
        )
        if self._binary:
            return encode_evo60m_frame(code)
        text = {0: "-Inf", 1: "-1", 0xFFFF: "+Inf"}.get(code, str(code))
        return f"{text}\n".encode("ascii")

    def _corrupted(self, frame: bytes) -> bytes:
        if not self._binary:
            return frame  # text output carries no checksum
        return frame[:3] + bytes([frame[3] ^ 0x01])
