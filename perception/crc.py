"""The two checksums of the TeraRanger Evo serial protocol.

- CRC-8 with polynomial 0x07, initial value 0, not reflected, no final XOR (the catalogue's
  CRC-8/SMBUS; check value of ``b"123456789"`` = 0xF4): commands, acks, Evo 60 m frames.
- CRC-32/MPEG-2: polynomial 0x04C11DB7, initial value 0xFFFFFFFF, not reflected, no final
  XOR (check value 0x0376E6E7): the Evo 64px frame checksum.

CRC-8 is table-driven.  CRC-32/MPEG-2 runs in C through :func:`binascii.crc32`: the
non-reflected CRC of some bytes equals the bit-reversed reflected CRC (same polynomial,
initial value 0xFFFFFFFF, no final XOR) of the same bytes with their bits reversed
(Williams, "A painless guide to CRC error detection algorithms", 1993, section 13).
"""

from __future__ import annotations

import binascii
import functools

Bytes = bytes | bytearray | memoryview


@functools.lru_cache(maxsize=1)
def _crc8_table() -> bytes:
    table = bytearray(256)
    for i in range(256):
        crc = i
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table[i] = crc
    return bytes(table)


@functools.lru_cache(maxsize=1)
def _bit_reversal_table() -> bytes:
    return bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))


def crc8(data: Bytes) -> int:
    """CRC-8 (poly 0x07, init 0, no reflection, no final XOR) of ``data``, in [0, 255]."""
    table = _crc8_table()
    crc = 0
    for byte in bytes(data):
        crc = table[crc ^ byte]
    return crc


def crc32_mpeg2(data: Bytes) -> int:
    """CRC-32/MPEG-2 (poly 0x04C11DB7, init 0xFFFFFFFF, no reflection, no final XOR).

    Returns
    -------
    int in [0, 2**32 - 1].
    """
    reverse = _bit_reversal_table()
    # binascii.crc32(d, 0) starts from 0xFFFFFFFF and XORs 0xFFFFFFFF at the end: undo that.
    reflected = binascii.crc32(bytes(data).translate(reverse), 0) ^ 0xFFFFFFFF
    # Reverse the 32 bits: reverse the byte order and the bits inside each byte.
    return int.from_bytes(reflected.to_bytes(4, "little").translate(reverse), "big")
