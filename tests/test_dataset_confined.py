"""outcrop.perception.dataset on hostile datasets: files outside the folder are never read,
and what a file makes the reader allocate is bounded.

A depth.txt entry that resolves outside the dataset folder (``../``, an absolute path, a
symlink pointing out) is a bad frame like the others: skipped, counted as OUTSIDE_DATASET,
its detail naming the depth.txt line and the file.
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_dataset import INTR, N_FRAMES, SENSOR, depth_lines, png_of

from outcrop.perception import dataset as dataset_module
from outcrop.perception.dataset import (
    DepthDataset,
    DepthImageError,
    SkipReason,
    read_dataset,
    read_depth_png,
)
from outcrop.perception.dataset_format import DatasetError
from outcrop.perception.dataset_writer import DatasetWriter
from outcrop.perception.frame import SensorModel


def set_path(root: Path, i: int, path: str) -> int:
    """Make the i-th depth.txt entry name ``path``; returns its line number (1-based)."""
    text = (root / "depth.txt").read_text().splitlines()
    data = [n for n, ln in enumerate(text) if not ln.startswith("#")]
    n = data[i]
    text[n] = f"{text[n].split()[0]} {path}"
    (root / "depth.txt").write_text("\n".join(text) + "\n")
    return n + 1


def outside_png(tmp_path: Path) -> Path:
    """A PNG that would be a perfectly good frame, outside the dataset folder."""
    path = tmp_path / "outside.png"
    cv2.imwrite(str(path), np.full((INTR.height, INTR.width), 1500, np.uint16))
    return path


def only_outside(root: Path, line: int, shown: str) -> str:
    frames, summary = read_dataset(root)
    assert dict(summary.skipped) == {SkipReason.OUTSIDE_DATASET: 1}, summary.describe()
    assert len(frames) == summary.n_read == N_FRAMES - 1
    assert "path outside the dataset folder: 1" in summary.describe()
    (skip,) = summary.skipped_frames
    assert skip.line == line
    assert f"depth.txt line {line}: {shown!r} is " in skip.detail
    assert f"outside the dataset folder {root.resolve()}" in skip.detail
    assert "\n" not in skip.detail
    assert summary.describe().endswith(f"; not read: {skip.detail}")  # what replay prints
    return skip.detail


# --- escapes: skipped and counted, never read --------------------------------------------


def test_dot_dot_escape(dataset_dir: Path, tmp_path: Path) -> None:
    outside_png(tmp_path)
    line = set_path(dataset_dir, 2, "../outside.png")
    detail = only_outside(dataset_dir, line, "../outside.png")
    assert str(tmp_path.resolve() / "outside.png") in detail


def test_dot_dot_escape_from_a_subfolder_to_etc_passwd(dataset_dir: Path) -> None:
    line = set_path(dataset_dir, 0, "depth/../../../../../../../../etc/passwd")
    only_outside(dataset_dir, line, "depth/../../../../../../../../etc/passwd")


def test_absolute_path(dataset_dir: Path, tmp_path: Path) -> None:
    target = str(outside_png(tmp_path))
    line = set_path(dataset_dir, 3, target)
    only_outside(dataset_dir, line, target)
    line = set_path(dataset_dir, 3, "/etc/passwd")
    only_outside(dataset_dir, line, "/etc/passwd")


def test_symlink_inside_pointing_outside(dataset_dir: Path, tmp_path: Path) -> None:
    (dataset_dir / "depth" / "link.png").symlink_to(outside_png(tmp_path))
    line = set_path(dataset_dir, 1, "depth/link.png")
    detail = only_outside(dataset_dir, line, "depth/link.png")
    assert "outside.png" in detail  # where the link points


def test_symlinked_folder_inside_pointing_outside(dataset_dir: Path, tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir()
    cv2.imwrite(str(tmp_path / "elsewhere" / "f.png"), np.full((12, 16), 900, np.uint16))
    (dataset_dir / "more").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    line = set_path(dataset_dir, 4, "more/f.png")
    only_outside(dataset_dir, line, "more/f.png")


def test_a_sibling_folder_with_the_same_prefix_is_outside(dataset_dir: Path) -> None:
    sibling = dataset_dir.parent / (dataset_dir.name + "-other")  # "seq-other" vs "seq"
    sibling.mkdir()
    cv2.imwrite(str(sibling / "f.png"), np.full((12, 16), 900, np.uint16))
    line = set_path(dataset_dir, 2, f"../{sibling.name}/f.png")
    only_outside(dataset_dir, line, f"../{sibling.name}/f.png")


def test_escape_counts_towards_no_readable_frame(dataset_dir: Path, tmp_path: Path) -> None:
    outside_png(tmp_path)
    for i in range(N_FRAMES):
        set_path(dataset_dir, i, "../outside.png")
    with pytest.raises(
        DatasetError, match=r"no readable frame .*outside the dataset folder: 6.* \(and 5 more\)\)$"
    ):
        read_dataset(dataset_dir)


# --- what stays allowed ------------------------------------------------------------------


def test_links_and_dot_dot_that_stay_inside_are_read(dataset_dir: Path) -> None:
    first = png_of(dataset_dir, 0)
    (dataset_dir / "depth" / "alias.png").symlink_to(first)
    set_path(dataset_dir, 0, "depth/alias.png")
    set_path(dataset_dir, 1, "depth/../" + depth_lines(dataset_dir)[1].split()[1])
    frames, summary = read_dataset(dataset_dir)
    assert summary.n_skipped == 0 and len(frames) == N_FRAMES


def test_dataset_folder_reached_through_a_symlink(dataset_dir: Path, tmp_path: Path) -> None:
    link = tmp_path / "link-to-seq"
    link.symlink_to(dataset_dir, target_is_directory=True)
    frames, summary = read_dataset(link)
    assert summary.n_skipped == 0 and len(frames) == N_FRAMES


# --- odd files and names -----------------------------------------------------------------


def test_fifo_is_not_waited_on(dataset_dir: Path) -> None:
    os.mkfifo(dataset_dir / "depth" / "pipe.png")
    set_path(dataset_dir, 2, "depth/pipe.png")
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.MISSING_FILE: 1}
    assert "not a regular file" in summary.skipped_frames[0].detail


def test_directory_listed_as_a_frame(dataset_dir: Path) -> None:
    set_path(dataset_dir, 2, "depth")
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.MISSING_FILE: 1}


def test_symlink_loop(dataset_dir: Path) -> None:
    (dataset_dir / "a.png").symlink_to(dataset_dir / "b.png")
    (dataset_dir / "b.png").symlink_to(dataset_dir / "a.png")
    line = set_path(dataset_dir, 2, "a.png")
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.MISSING_FILE: 1}
    assert f"depth.txt line {line}: 'a.png' cannot be resolved" in summary.skipped_frames[0].detail


def test_nul_in_a_file_name_is_a_malformed_line(dataset_dir: Path) -> None:
    set_path(dataset_dir, 2, "depth/a\x00b.png")
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.MALFORMED_LINE: 1}


def test_a_path_longer_than_the_os_allows_is_a_malformed_line(dataset_dir: Path) -> None:
    set_path(dataset_dir, 2, "x" * 5000)
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.MALFORMED_LINE: 1}
    assert len(summary.describe()) < 200


def test_text_files_that_are_not_regular_files(dataset_dir: Path) -> None:
    (dataset_dir / "groundtruth.txt").unlink()
    os.mkfifo(dataset_dir / "groundtruth.txt")
    with pytest.raises(DatasetError, match=r"groundtruth.txt is not readable text \(not a regular"):
        DepthDataset.open(dataset_dir)
    (dataset_dir / "depth.txt").unlink()
    (dataset_dir / "depth.txt").mkdir()
    with pytest.raises(DatasetError, match=r"depth.txt is not readable text \(Is a directory\)"):
        DepthDataset.open(dataset_dir)


# --- bounded allocation ------------------------------------------------------------------


def png_chunk(kind: bytes, data: bytes) -> bytes:
    body = kind + data
    return len(data).to_bytes(4, "big") + body + zlib.crc32(body).to_bytes(4, "big")


def test_png_header_size_is_checked_before_decoding(dataset_dir: Path, tmp_path: Path) -> None:
    """A few kB of zeros that would decode to a 40000 x 40000 image (3.2 GB)."""
    rows = zlib.compressobj(9)
    raw = rows.compress(bytes(2 * 40000 + 1) * 100) + rows.flush()  # 100 rows are enough
    ihdr = (40000).to_bytes(4, "big") * 2 + bytes([16, 0, 0, 0, 0])
    bomb = (
        b"\x89PNG\r\n\x1a\n"
        + png_chunk(b"IHDR", ihdr)
        + png_chunk(b"IDAT", raw)
        + png_chunk(b"IEND", b"")
    )
    png_of(dataset_dir, 2).write_bytes(bomb)
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.WRONG_SIZE: 1}
    assert "got 40000x40000, sensor.json says 16x12" in summary.skipped_frames[0].detail
    with pytest.raises(DepthImageError, match=r"40000x40000 is more than the 8192 pixels a side"):
        read_depth_png(png_of(dataset_dir, 2), 1000)


def test_png_header_format_is_checked_before_decoding(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((12, 16, 3), np.uint8))
    with pytest.raises(DepthImageError, match=r"8-bit RGB PNG, need 16-bit grayscale") as info:
        read_depth_png(tmp_path / "rgb.png", 1000, (12, 16))
    assert info.value.reason is SkipReason.WRONG_PIXEL_FORMAT


def test_png_with_more_bytes_than_its_image_can_need(dataset_dir: Path) -> None:
    png = png_of(dataset_dir, 1)
    data = png.read_bytes()
    padded = data[:-12] + png_chunk(b"tEXt", b"junk\x00" + bytes(2 << 20)) + data[-12:]
    png.write_bytes(padded)
    frames, summary = read_dataset(dataset_dir)
    assert dict(summary.skipped) == {SkipReason.UNREADABLE_PNG: 1}
    assert "bytes a 16-bit PNG of this size can need" in summary.skipped_frames[0].detail


def test_text_files_are_bounded(dataset_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(dataset_module, "MAX_LIST_BYTES", 200)
    with pytest.raises(DatasetError, match=r"depth.txt is larger than the 0.0002 MB"):
        DepthDataset.open(dataset_dir)
    monkeypatch.setattr(dataset_module, "MAX_LIST_BYTES", 10_000)
    (dataset_dir / "groundtruth.txt").write_text("0 0 0 0 0 0 0 1\n" * 1000)
    with pytest.raises(DatasetError, match=r"groundtruth.txt is larger than the 0.01 MB that"):
        DepthDataset.open(dataset_dir)


def test_frame_lines_are_bounded(dataset_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(dataset_module, "MAX_FRAMES", N_FRAMES)
    assert len(DepthDataset.open(dataset_dir)) == N_FRAMES
    with (dataset_dir / "depth.txt").open("a") as f:
        f.write("x\n")
    with pytest.raises(DatasetError, match=r"depth.txt lists more than 6 frames, the most outcrop"):
        DepthDataset.open(dataset_dir)


def test_writer_refuses_a_sensor_its_reader_would_refuse(tmp_path: Path) -> None:
    unbounded = SensorModel("lidar", INTR, 0.1, float("inf"), False)
    with pytest.raises(
        DatasetError,
        match=r"'max_range_m' must be a finite number, got inf; refusing to record a dataset",
    ):
        DatasetWriter(tmp_path / "rec", unbounded)
    assert not (tmp_path / "rec").exists()
    with DatasetWriter(tmp_path / "ok", SENSOR):
        pass
    assert "NaN" not in (tmp_path / "ok" / "sensor.json").read_text()
