"""The TeraRanger Evo commands and their acks: the command set, its encoding, ack parsing.

After the Terabee datasheets and Terabee/terabee_api:

- Commands: address, ``(command << 4) | len(data)``, data, CRC-8 of the previous bytes.
  Acks (Evo 64px): ``0x14``, command byte >> 4, ``0x00`` ack / ``0xFF`` refused, CRC-8.

Also the Evo 64px measurement modes the commands select.  Plain Python; the frames are in
:mod:`outcrop.perception.teraranger_frames` and :mod:`outcrop.perception.teraranger_protocol`, the
serial devices in :mod:`outcrop.perception.teraranger`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from outcrop.perception.crc import crc8


def build_command(command: int, data: bytes = b"", *, address: int = 0x00) -> bytes:
    """A command frame: ``address, (command << 4) | len(data), *data, CRC-8``.

    Parameters
    ----------
    command : int in [0, 15], the command nibble
    data : bytes, at most 15
    address : int in [0, 255]
    """
    if not 0 <= command <= 0xF:
        raise ValueError(f"command nibble must be in [0, 15], got {command!r}")
    if len(data) > 0xF:
        raise ValueError(f"a command carries at most 15 data bytes, got {len(data)}")
    if not 0 <= address <= 0xFF:
        raise ValueError(f"address must be in [0, 255], got {address!r}")
    body = bytes([address, (command << 4) | len(data)]) + bytes(data)
    return body + bytes([crc8(body)])


class Evo64pxCommand(enum.Enum):
    """The documented Evo 64px commands as (command nibble, data)."""

    OUTPUT_DISTANCE = (0x1, b"\x02")  # 00 11 02 4C, 141-byte frames
    OUTPUT_DISTANCE_AMBIENT = (0x1, b"\x03")  # 00 11 03 4B, 269-byte frames (default)
    CLOSE_RANGE_MODE = (0x2, b"\x01")  # 00 21 01 BC, 0.1-5 m
    FAST_MODE = (0x2, b"\x02")  # 00 21 02 B5, 0.5-5 m, up to 130 frames/s
    START_OUTPUT = (0x5, b"\x02\x01")  # 00 52 02 01 DF, needed over USB
    STOP_OUTPUT = (0x5, b"\x02\x00")  # 00 52 02 00 D8

    def encode(self, address: int = 0x00) -> bytes:
        """The command's bytes, CRC-8 included."""
        return build_command(self.value[0], self.value[1], address=address)


class Evo60mCommand(enum.Enum):
    """Printout-mode commands of the single-beam Evo (user manual, UART commands)."""

    BINARY_MODE = (0x1, b"\x02")  # 00 11 02 4C (the default mode)
    TEXT_MODE = (0x1, b"\x01")  # 00 11 01 45

    def encode(self, address: int = 0x00) -> bytes:
        """The command's bytes, CRC-8 included."""
        return build_command(self.value[0], self.value[1], address=address)


class AckStatus(enum.Enum):
    """What a command got back. Only ACK means the sensor applied it."""

    ACK = "ack"
    REFUSED = "refused"
    BAD_CHECKSUM = "bad checksum"
    UNEXPECTED = "unexpected reply"  # not 0x14, or the ack of another command
    NO_REPLY = "no reply"  # set by the devices on timeout, never by parse_ack


@dataclass(frozen=True)
class AckResult:
    """The reply to ``command``: status, the 4 reply bytes (fewer if none came) and why."""

    status: AckStatus
    command: bytes
    reply: bytes
    reason: str

    @property
    def is_ack(self) -> bool:
        """True when the sensor acknowledged the command."""
        return self.status is AckStatus.ACK


def parse_ack(reply: bytes, command: bytes) -> AckResult:
    """Judge a 4-byte Evo 64px reply ``0x14, command[1] >> 4, 0x00 | 0xFF, CRC-8``."""
    reply, command = bytes(reply), bytes(command)
    if len(reply) != 4:
        raise ValueError(f"an ack is 4 bytes, got {len(reply)}: {reply.hex(' ')!r}")
    if len(command) < 3:
        raise ValueError(f"a command is at least 3 bytes, got {command.hex(' ')!r}")
    got = reply.hex(" ").upper()

    def result(status: AckStatus, reason: str) -> AckResult:
        return AckResult(status, command, reply, f"{reason} (reply {got})")

    if reply[0] != 0x14:
        return result(AckStatus.UNEXPECTED, f"header 0x{reply[0]:02X} is not 0x14")
    if reply[3] != crc8(reply[:3]):
        return result(
            AckStatus.BAD_CHECKSUM, f"CRC-8 of the first 3 bytes is 0x{crc8(reply[:3]):02X}"
        )
    if reply[1] != command[1] >> 4:
        return result(
            AckStatus.UNEXPECTED, f"acknowledges command 0x{reply[1]:X}, not 0x{command[1] >> 4:X}"
        )
    if reply[2] == 0x00:
        return result(AckStatus.ACK, "acknowledged")
    if reply[2] == 0xFF:
        return result(AckStatus.REFUSED, "refused by the sensor")
    return result(AckStatus.UNEXPECTED, f"status byte 0x{reply[2]:02X} is neither 0x00 nor 0xFF")


class Evo64pxRangeMode(enum.Enum):
    """Measurement mode: close range (0.1-5 m) or fast (0.5-5 m, up to 130 frames/s)."""

    CLOSE_RANGE = "close-range"
    FAST = "fast"


__all__ = [
    "AckResult",
    "AckStatus",
    "Evo60mCommand",
    "Evo64pxCommand",
    "Evo64pxRangeMode",
    "build_command",
    "parse_ack",
]
