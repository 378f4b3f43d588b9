"""Depth PNGs as datasets hold them: one uint16 channel, 0 = no reading; read with every size
checked before anything is decoded, and why a frame is skipped (:class:`SkipReason`).

The dataset reader (:mod:`outcrop.perception.dataset`) skips and counts a frame whose PNG
raises :class:`DepthImageError`.
"""

from __future__ import annotations

import enum
import errno
import math
import os
import stat
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from outcrop.perception.dataset_format import MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE

__all__ = ["DepthImageError", "SkipReason", "read_depth_png", "read_regular_file"]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_IHDR = b"\x00\x00\x00\x0dIHDR"  # the first chunk: length 13, type IHDR
_PNG_SLACK_BYTES = 1 << 20  # metadata chunks allowed beyond the image data
_PNG_COLOUR_TYPES = {0: "grayscale", 2: "RGB", 3: "palette", 4: "grayscale+alpha", 6: "RGBA"}
_UINT16_NO_READING = 65535  # saturated / invalid marker (7-Scenes, some Kinect tools)


class SkipReason(enum.Enum):
    """Why one depth frame was skipped; the value is a short human-readable phrase."""

    MALFORMED_LINE = "malformed depth.txt line"
    UNORDERED_TIMESTAMP = "timestamp not after an earlier frame's"
    NO_POSE = "no pose within tolerance"
    NON_UNIT_QUATERNION = "non-unit quaternion"
    NON_FINITE_POSE = "non-finite pose"
    OUTSIDE_DATASET = "path outside the dataset folder"
    MISSING_FILE = "depth file missing"
    UNREADABLE_PNG = "unreadable or truncated PNG"
    WRONG_PIXEL_FORMAT = "not a single-channel 16-bit image"
    WRONG_SIZE = "image size differs from sensor.json"


class DepthImageError(ValueError):
    """One depth image cannot be used; ``reason`` says why (a :class:`SkipReason`)."""

    def __init__(self, reason: SkipReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


def read_depth_png(
    path: str | Path, depth_units_per_m: float, expected_shape: tuple[int, int] | None = None
) -> NDArray[np.float32]:
    """Read one uint16 depth PNG and convert it to metres.

    Parameters
    ----------
    path : PNG file, single channel, 16 bit, 0 = no reading
    depth_units_per_m : PNG value of one metre (TUM 5000, outcrop 1000)
    expected_shape : (height, width) the image must have, or None (then at most
        ``MAX_IMAGE_SIDE`` x ``MAX_IMAGE_SIDE`` and ``MAX_IMAGE_PIXELS`` pixels, as for
        sensor.json)

    Returns
    -------
    (H, W) float32, metres (0 = no reading); distance as stored (z or along the ray).
    The value 65535 is also "no reading": Microsoft 7-Scenes and other Kinect tools mark
    invalid pixels with it (the real kitchen sequence holds 38 such pixels).

    Raises
    ------
    DepthImageError
        With ``reason`` MISSING_FILE (absent, or not a regular file), UNREADABLE_PNG (not a
        PNG, truncated, corrupt, or more bytes than such an image can need),
        WRONG_PIXEL_FORMAT or WRONG_SIZE.  Format and size are checked in the PNG header
        before decoding, so a small file cannot make the reader allocate a huge image.
    """
    if not (math.isfinite(depth_units_per_m) and depth_units_per_m > 0):
        raise ValueError(f"depth_units_per_m must be finite and > 0, got {depth_units_per_m!r}")
    data = _read_png_bytes(Path(path), expected_shape)
    if not data.startswith(_PNG_SIGNATURE):
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: not a PNG file")
    if b"IEND" not in data[-64:]:
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: truncated (no IEND chunk)")
    _check_png_header(path, data, expected_shape)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: corrupt PNG data")
    if image.dtype != np.uint16 or image.ndim != 2:
        raise DepthImageError(
            SkipReason.WRONG_PIXEL_FORMAT,
            f"{path}: got {image.dtype} with shape {image.shape}, need uint16 (H, W)",
        )
    if expected_shape is not None and image.shape != tuple(expected_shape):
        raise _wrong_size(path, image.shape[1], image.shape[0], expected_shape)
    depth = image.astype(np.float32) / np.float32(depth_units_per_m)
    depth[image == _UINT16_NO_READING] = 0.0
    return depth


def _read_png_bytes(path: Path, expected_shape: tuple[int, int] | None) -> bytes:
    """The PNG file's bytes, at most twice the raw image (the worst case of zlib's stored
    blocks) plus 1 MB of metadata; DepthImageError otherwise."""
    height, width = expected_shape or (MAX_IMAGE_SIDE, MAX_IMAGE_PIXELS // MAX_IMAGE_SIDE)
    limit = 2 * height * (2 * width + 1) + _PNG_SLACK_BYTES
    try:
        data = read_regular_file(path, limit)
    except OSError as exc:
        raise DepthImageError(SkipReason.MISSING_FILE, f"{path}: {exc.strerror or exc}") from None
    if data is None:
        raise DepthImageError(
            SkipReason.UNREADABLE_PNG,
            f"{path}: more than the {limit} bytes a 16-bit PNG of this size can need",
        )
    return data


def _check_png_header(
    path: str | Path, data: bytes, expected_shape: tuple[int, int] | None
) -> None:
    """DepthImageError unless the IHDR chunk says 16-bit grayscale of the expected size."""
    if len(data) < 33 or data[8:16] != _PNG_IHDR:
        raise DepthImageError(SkipReason.UNREADABLE_PNG, f"{path}: no IHDR chunk first")
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    bit_depth, colour = data[24], data[25]
    if bit_depth != 16 or colour != 0:
        kind = _PNG_COLOUR_TYPES.get(colour, f"colour type {colour}")
        raise DepthImageError(
            SkipReason.WRONG_PIXEL_FORMAT,
            f"{path}: {bit_depth}-bit {kind} PNG, need 16-bit grayscale (uint16 (H, W))",
        )
    if expected_shape is not None:
        if (height, width) != tuple(expected_shape):
            raise _wrong_size(path, width, height, expected_shape)
    elif max(width, height) > MAX_IMAGE_SIDE or width * height > MAX_IMAGE_PIXELS:
        raise DepthImageError(
            SkipReason.WRONG_SIZE,
            f"{path}: {width}x{height} is more than the {MAX_IMAGE_SIDE} pixels a side, "
            f"{MAX_IMAGE_PIXELS} pixels that outcrop reads",
        )


def _wrong_size(
    path: str | Path, width: int, height: int, expected_shape: tuple[int, int]
) -> DepthImageError:
    return DepthImageError(
        SkipReason.WRONG_SIZE,
        f"{path}: got {width}x{height}, sensor.json says {expected_shape[1]}x{expected_shape[0]}",
    )


def read_regular_file(path: Path, max_bytes: int) -> bytes | None:
    """The bytes of the regular file ``path``, or None when it holds more than ``max_bytes``.

    Opened without blocking (a FIFO is refused, not waited on); OSError when it cannot be
    read or is not a regular file.
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    with open(os.open(path, flags), "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        data = f.read(max_bytes + 1)
    return None if len(data) > max_bytes else data
