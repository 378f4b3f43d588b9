"""Helpers of the TeraRanger Evo tests: random frames and acks as sent, a frame's wire values."""

from __future__ import annotations

import numpy as np

from outcrop.perception.crc import crc8
from outcrop.perception.teraranger_frames import Evo64pxFrame, Evo64pxLayout, PixelStatus
from outcrop.perception.teraranger_protocol import encode_evo64px_frame

CODE_OF_STATUS = {
    PixelStatus.TOO_CLOSE: 0,
    PixelStatus.INVALID: 1,
    PixelStatus.OUT_OF_RANGE: 0x3FFF,
}


def frame_mm(frame: Evo64pxFrame) -> np.ndarray:
    """The raw wire values [mm] back from a decoded frame."""
    mm = np.round(np.nan_to_num(frame.distance_m) * 1000).astype(np.int64)
    for status, code in CODE_OF_STATUS.items():
        mm[frame.status == status] = code
    return mm


def key(frame: Evo64pxFrame) -> tuple[bytes, bytes | None]:
    return frame_mm(frame).tobytes(), None if frame.ambient is None else frame.ambient.tobytes()


def random_mm(rng: np.random.Generator) -> np.ndarray:
    """(8, 8) wire values with every special code likely to appear."""
    mm = rng.integers(2, 0x3FFF, size=(8, 8))
    specials = rng.random((8, 8))
    mm[specials < 0.1] = 0
    mm[(specials >= 0.1) & (specials < 0.15)] = 1
    mm[specials > 0.9] = 0x3FFF
    return mm


def random_frame(rng: np.random.Generator, layout: Evo64pxLayout | None = None) -> bytes:
    if layout is None:
        layout = Evo64pxLayout.DISTANCE if rng.random() < 0.4 else Evo64pxLayout.DISTANCE_AMBIENT
    ambient = (
        rng.integers(0, 4096, size=(8, 8)) if layout is Evo64pxLayout.DISTANCE_AMBIENT else None
    )
    return encode_evo64px_frame(random_mm(rng), ambient)


def ack_reply(command: bytes, status: int = 0x00) -> bytes:
    body = bytes([0x14, command[1] >> 4, status])
    return body + bytes([crc8(body)])
