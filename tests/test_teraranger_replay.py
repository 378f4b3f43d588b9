"""TeraRanger recorded byte streams: Terabee's real Evo 64px captures decoded, and replays.

Real captures from Terabee's API tests (../shared/data/terabee_evo64px) give the facts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evo_wire import frame_mm, key

from outcrop.perception.crc import crc32_mpeg2
from outcrop.perception.teraranger import TerarangerError, replay_evo60m, replay_evo64px
from outcrop.perception.teraranger_frames import Evo64pxLayout, PixelStatus
from outcrop.perception.teraranger_protocol import (
    Evo64pxParser,
    decode_evo64px_frame,
    encode_evo60m_frame,
    encode_evo64px_frame,
)

CAPTURES = ("normal_range", "close_range", "out_of_range", "garbage")


def capture(shared_data: Path, name: str) -> bytes:
    return (shared_data / "terabee_evo64px" / f"distance_ambient_{name}.bin").read_bytes()


# --------------------------------------------------------------------- real captures ----


def test_real_normal_range_capture(shared_data: Path) -> None:
    frame = decode_evo64px_frame(capture(shared_data, "normal_range"), timestamp_s=3.5)
    assert frame.layout is Evo64pxLayout.DISTANCE_AMBIENT and frame.timestamp_s == 3.5
    assert frame.distance_m.shape == (8, 8) and frame.distance_m.dtype == np.float32
    ok = frame.status == PixelStatus.OK
    mm = frame_mm(frame)[ok]
    assert ok.any() and mm.min() == 500 and mm.max() == 725
    assert frame.distance_m.ravel()[62] == pytest.approx(0.600)
    assert frame.ambient is not None and frame.ambient.dtype == np.uint16
    assert frame.ambient.ravel()[0] == 9
    assert np.isnan(frame.distance_m[~ok]).all()


def test_real_close_range_capture_is_all_too_close(shared_data: Path) -> None:
    frame = decode_evo64px_frame(capture(shared_data, "close_range"))
    assert (frame.status == PixelStatus.TOO_CLOSE).all() and np.isnan(frame.distance_m).all()


def test_real_out_of_range_capture_is_all_out_of_range(shared_data: Path) -> None:
    frame = decode_evo64px_frame(capture(shared_data, "out_of_range"))
    assert (frame.status == PixelStatus.OUT_OF_RANGE).all() and np.isnan(frame.distance_m).all()


def test_real_garbage_capture_fails_the_checksum_and_is_counted(shared_data: Path) -> None:
    data = capture(shared_data, "garbage")
    received = int("".join(f"{b & 0xF:X}" for b in data[260:268]), 16)
    assert crc32_mpeg2(data[:260]) != received
    parser = Evo64pxParser()
    assert parser.feed(data) == []
    assert parser.stats.bad_checksum == 1 and parser.stats.frames == 0
    assert parser.stats.garbage_bytes == 269 and parser.pending_bytes == 0
    with pytest.raises(ValueError, match="1 bad checksum"):
        decode_evo64px_frame(data)


def test_encoder_reproduces_the_real_captures_byte_for_byte(shared_data: Path) -> None:
    for name in ("normal_range", "close_range", "out_of_range"):
        data = capture(shared_data, name)
        frame = decode_evo64px_frame(data)
        assert encode_evo64px_frame(frame_mm(frame), frame.ambient) == data


def test_real_captures_in_one_stream_and_replay(shared_data: Path, tmp_path: Path) -> None:
    stream = b"".join(capture(shared_data, name) for name in CAPTURES)
    path = tmp_path / "evo64px.bin"
    path.write_bytes(stream)
    replay = replay_evo64px(path, rate_hz=10.0, start_s=100.0)
    assert len(replay) == 3
    assert [f.timestamp_s for f in replay] == pytest.approx([100.0, 100.1, 100.2])
    expected = [decode_evo64px_frame(capture(shared_data, n)) for n in CAPTURES[:3]]
    assert [key(f) for f in replay] == [key(f) for f in expected]
    assert replay.stats.frames == 3 and replay.stats.bad_checksum == 1
    assert replay.stats.garbage_bytes == 269 and replay.stats.rejected == 1


def test_replay_of_nothing_but_garbage_is_an_error(shared_data: Path, tmp_path: Path) -> None:
    path = tmp_path / "garbage.bin"
    path.write_bytes(capture(shared_data, "garbage"))
    with pytest.raises(TerarangerError, match="no valid frame .* 1 bad checksum"):
        replay_evo64px(path, rate_hz=10.0)


# ---------------------------------------------------------------------------- replay ----


def test_evo60m_replay(tmp_path: Path) -> None:
    path = tmp_path / "evo60m.bin"
    path.write_bytes(b"xx" + b"".join(encode_evo60m_frame(mm) for mm in (1000, 2000, 0xFFFF)))
    replay = replay_evo60m(path, rate_hz=4.0, start_s=1.0)
    assert [r.timestamp_s for r in replay] == [1.0, 1.25, 1.5]
    assert [r.status for r in replay] == [PixelStatus.OK, PixelStatus.OK, PixelStatus.OUT_OF_RANGE]
    assert replay.stats.garbage_bytes == 2


def test_replay_errors(tmp_path: Path) -> None:
    with pytest.raises(TerarangerError, match="cannot read TeraRanger recording .*missing.bin"):
        replay_evo64px(tmp_path / "missing.bin", rate_hz=10.0)
    with pytest.raises(TerarangerError, match="cannot read TeraRanger recording") as info:
        replay_evo60m(tmp_path, rate_hz=10.0)
    assert "\n" not in str(info.value)
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    with pytest.raises(TerarangerError, match="no valid frame .* 0 bytes"):
        replay_evo64px(empty, rate_hz=10.0)
    with pytest.raises(ValueError, match="rate_hz must be a positive frame rate, got 0"):
        replay_evo64px(empty, rate_hz=0)
    with pytest.raises(ValueError, match="start_s must be finite"):
        replay_evo64px(empty, rate_hz=1.0, start_s=float("nan"))
