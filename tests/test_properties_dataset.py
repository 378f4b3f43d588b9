"""Property-based tests of the dataset reader (hypothesis): random dataset folders.

Whatever a folder holds — sensor.json of any structure (wrong types, NaN, missing and extra
keys, not JSON at all), depth.txt and groundtruth.txt lines of random tokens, PNGs that are
valid, the wrong size or format, truncated, bit-flipped or garbage, paths that escape the
folder — opening it the way ``outcrop replay`` does and iterating its frames either raises
:class:`DatasetError` with a one-line message or yields valid frames, and never reads a file
outside the folder.  Runs are reproducible (``derandomize=True``) and leave no example
database behind.
"""

from __future__ import annotations

import contextlib
import json
import math
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from unittest import mock

import cv2
import numpy as np
from hypothesis import event, given, settings
from hypothesis import strategies as st
from property_settings import PROPERTY_SETTINGS

from outcrop.perception import dataset as dataset_module
from outcrop.perception import depth_png as depth_png_module
from outcrop.perception.dataset import (
    DatasetSummary,
    DepthDataset,
    DepthImageError,
    SkipReason,
    read_depth_png,
)
from outcrop.perception.dataset_format import DatasetError

SETTINGS = PROPERTY_SETTINGS
N_SENSOR = 300
N_DATASET = 250
N_PNG = 400

WIDTH, HEIGHT = 4, 3
VALID_SENSOR: dict[str, Any] = {
    "model": "fuzz-cam", "width": WIDTH, "height": HEIGHT,
    "fx": 3.0, "fy": 3.0, "cx": 1.5, "cy": 1.0,
    "depth_units_per_m": 1000, "min_range_m": 0.1, "max_range_m": 10.0,
    "depth_is_radial": False,
}  # fmt: skip
TIMES = [0.0, 0.1, 0.2, 0.3, 0.30001, 0.5]
FRAME_FILES = [f"depth/f{i}.png" for i in range(4)]
HOSTILE_PATHS = [
    "../outside.png", "../../../../../../etc/passwd", "/etc/passwd", "depth/../../outside.png",
    "depth/link_out.png", "linked_dir/outside.png", "depth/loop.png", "depth", ".", "",
    "depth/missing.png", "a\x00b.png", "depth/f0.png/x", "depth/./f1.png", "depth/link_in.png",
]  # fmt: skip


# --------------------------------------------------------------------------- strategies ----


def weighted(*choices: tuple[int, st.SearchStrategy[Any]]) -> st.SearchStrategy[Any]:
    """One of the strategies, each ``n`` times as likely as a strategy of weight 1."""
    return st.one_of([strategy for n, strategy in choices for _ in range(n)])


json_scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.sampled_from([0, 1, -1, 8192, 8193, 10**400, 2**63])
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["NaN", "nan", "inf", "-Infinity", "1e400", "", "16", "true"])
    | st.text(max_size=8)
)
json_values = st.recursive(
    json_scalars,
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=20,
)
cam2body = st.sampled_from([np.eye(4).tolist(), (2 * np.eye(4)).tolist(), [[1, 0], [0, 1]]])


@st.composite
def sensor_json_bytes(draw: st.DrawFn) -> bytes:
    """A sensor.json file: valid, mutated (values, missing and extra keys) or not JSON."""
    kind = draw(st.sampled_from(["valid", "valid", "valid", "mutated", "mutated", "raw", "tricky"]))
    if kind == "raw":
        return draw(st.binary(max_size=64))
    if kind == "tricky":
        text = draw(
            st.sampled_from([
                '{"model": "a", "model": "b"}', "[" * 40 + "]" * 40, "NaN", "1e400", "null",
                "[]", '"sensor"', '{"width": ' + "9" * 5000 + "}", "\ufeff{}", "{} {}", "{",
            ])
        )  # fmt: skip
        return text.encode("utf-8")
    raw: dict[str, Any] = dict(VALID_SENSOR)
    raw["depth_is_radial"] = draw(st.booleans())
    if draw(st.booleans()):
        raw["cam2body"] = draw(cam2body) if kind == "mutated" else np.eye(4).tolist()
    if kind == "mutated":
        for key in draw(st.lists(st.sampled_from(sorted(raw)), max_size=4, unique=True)):
            if draw(st.booleans()):
                del raw[key]
            else:
                raw[key] = draw(json_values)
        if draw(st.integers(0, 3)) == 0:
            raw.update(draw(st.dictionaries(st.text(max_size=6), json_values, max_size=2)))
    return json.dumps(raw).encode("utf-8")  # NaN / Infinity written as such: strictly refused


def png_of(array: np.ndarray) -> bytes:
    ok, png = cv2.imencode(".png", array)
    assert ok
    return png.tobytes()


@st.composite
def depth_png_bytes(draw: st.DrawFn, shape: tuple[int, int] = (HEIGHT, WIDTH)) -> bytes:
    """A depth PNG: valid, wrong size or format, truncated, bit-flipped, bombed, garbage."""
    kind = draw(
        st.sampled_from(["valid"] * 5 + ["size", "8bit", "rgb16", "cut", "flip", "ihdr", "junk"])
    )
    if kind == "junk":
        return draw(st.binary(max_size=120))
    h, w = shape
    if kind == "size":
        h, w = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    raw = draw(st.binary(min_size=2 * h * w, max_size=2 * h * w))
    image = np.frombuffer(raw, np.uint16).reshape(h, w)
    if kind == "8bit":
        return png_of(image.astype(np.uint8))
    if kind == "rgb16":
        return png_of(np.dstack([image] * 3))
    data = bytearray(png_of(image))
    if kind == "cut":
        return bytes(data[: draw(st.integers(0, len(data) - 1))])
    if kind == "flip":
        for _ in range(draw(st.integers(1, 3))):
            data[draw(st.integers(0, len(data) - 1))] ^= draw(st.integers(1, 255))
    if kind == "ihdr":  # the header claims another (possibly huge) size; the data is unchanged
        data[16:24] = draw(st.binary(min_size=8, max_size=8))
    return bytes(data)


number_token = weighted(
    (6, st.sampled_from([str(t) for t in TIMES])),
    (1, st.floats(allow_nan=True, allow_infinity=True).map(repr)),
    (1, st.sampled_from(["nan", "inf", "-inf", "1e400", "0x10", "1_0", "", "--1", "٣"])),
    (1, st.text(max_size=5)),
)
path_token = weighted(
    (4, st.sampled_from(FRAME_FILES)),
    (3, st.sampled_from(HOSTILE_PATHS)),
    (1, st.text(max_size=12)),
)


@st.composite
def depth_txt(draw: st.DrawFn) -> str:
    """depth.txt: random lines, or (half the time) increasing timestamps with random paths
    and a few random lines between them, so that frames are reached."""
    if draw(st.booleans()):
        times = sorted(draw(st.lists(st.sampled_from(TIMES), max_size=6, unique=True)))
        lines = [f"{t} {draw(path_token)}" for t in times]
        for _ in range(draw(st.integers(0, 2))):
            lines.insert(draw(st.integers(0, len(lines))), draw(depth_line()))
    else:
        lines = [draw(depth_line()) for _ in range(draw(st.integers(0, 8)))]
    return "\n".join(lines) + draw(st.sampled_from(["\n", "", "\r\n"]))


@st.composite
def depth_line(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["frame"] * 6 + ["comment", "blank", "junk"]))
    if kind == "frame":
        return f"{draw(number_token)} {draw(path_token)}"
    if kind == "comment":
        return "# " + draw(st.text(max_size=10))
    return "" if kind == "blank" else draw(st.text(max_size=20))


@st.composite
def groundtruth_txt(draw: st.DrawFn) -> str:
    lines = []
    for _ in range(draw(st.integers(0, 8))):
        if draw(st.integers(0, 4)) == 0:
            lines.append(draw(st.text(max_size=30)))
            continue
        t = draw(st.sampled_from(TIMES).map(str) | number_token)
        xyz = draw(st.lists(number_token, min_size=3, max_size=3))
        q = draw(
            st.sampled_from(
                [["0", "0", "0", "1"], ["0.5", "0.5", "0.5", "0.5"], ["0", "0", "0", "2"]]
            )
            | st.lists(number_token, min_size=4, max_size=4)
        )
        extra = draw(st.lists(number_token, max_size=1))
        lines.append(" ".join([t, *xyz, *q, *extra]))
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ helpers ----


@contextlib.contextmanager
def dataset_folder(
    sensor: bytes, depth: str | None, groundtruth: str | None, pngs: list[bytes]
) -> Iterator[Path]:
    """A folder ``seq`` (with hostile neighbours: a valid PNG outside, symlinks out, a loop)."""
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        root = base / "seq"
        (root / "depth").mkdir(parents=True)
        good = png_of(np.full((HEIGHT, WIDTH), 4242, np.uint16))  # a frame, were it inside
        (base / "outside.png").write_bytes(good)
        (root / "sensor.json").write_bytes(sensor)
        if depth is not None:
            (root / "depth.txt").write_text(depth, encoding="utf-8", errors="surrogatepass")
        if groundtruth is not None:
            (root / "groundtruth.txt").write_text(
                groundtruth, encoding="utf-8", errors="surrogatepass"
            )
        for name, data in zip(FRAME_FILES, pngs, strict=False):
            (root / name).write_bytes(data)
        (root / "depth" / "link_out.png").symlink_to(base / "outside.png")
        (root / "depth" / "link_in.png").symlink_to(root / FRAME_FILES[0])
        (root / "linked_dir").symlink_to(base, target_is_directory=True)
        (root / "depth" / "loop.png").symlink_to(root / "depth" / "loop2.png")
        (root / "depth" / "loop2.png").symlink_to(root / "depth" / "loop.png")
        yield root


def check_frame(frame: Any, dataset: DepthDataset, previous_t: float) -> None:
    intr = dataset.sensor.model.intrinsics
    assert frame.intrinsics == intr
    assert frame.depth_m.shape == (intr.height, intr.width)
    assert frame.depth_m.dtype == np.float32
    assert np.all(np.isfinite(frame.depth_m)) and np.all(frame.depth_m >= 0)
    pose = np.asarray(frame.cam2world)
    assert pose.shape == (4, 4) and np.all(np.isfinite(pose))
    rot = pose[:3, :3]
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-6)
    assert math.isfinite(frame.timestamp_s) and frame.timestamp_s > previous_t


def replay(root: Path) -> None:
    """Open and iterate as ``outcrop replay`` does; assert the outcome is clean.

    Every file the reader opens for a frame must lie inside the (resolved) folder.
    """
    inside = root.resolve()
    read_file = depth_png_module.read_regular_file

    def spy(path: Path, max_bytes: int) -> bytes | None:
        assert Path(path).resolve().is_relative_to(inside), f"read outside the dataset: {path}"
        return read_file(path, max_bytes)

    dataset = None
    with (
        mock.patch.object(dataset_module, "read_regular_file", spy),
        mock.patch.object(depth_png_module, "read_regular_file", spy),
    ):
        try:
            dataset = DepthDataset.open(root)
            frames, previous_t = [], -math.inf
            for frame in dataset:
                check_frame(frame, dataset, previous_t)
                previous_t = frame.timestamp_s
                frames.append(frame)
        except DatasetError as exc:
            assert str(exc) and "\n" not in str(exc), repr(exc)
            event(f"refused: {str(exc).split(': ', 1)[-1][:25]}")
            if dataset is not None:
                check_summary(dataset.summary)
            return
    assert dataset is not None
    event(f"read {len(frames)} frames")
    units = dataset.sensor.depth_units_per_m
    for frame in frames:  # the valid PNG outside the folder (all 4242) is never fused
        radial = dataset.sensor.model.depth_is_radial
        assert radial or not np.allclose(frame.depth_m * units, 4242, rtol=1e-5)
    summary = dataset.summary
    assert frames and summary.n_read == len(frames)
    check_summary(summary)


def check_summary(summary: DatasetSummary) -> None:
    """Every listed frame is read or skipped with a one-line reason."""
    assert summary.n_read + summary.n_skipped == summary.n_listed
    assert sum(summary.skipped.values()) == summary.n_skipped
    assert "\n" not in summary.describe()
    for skip in summary.skipped_frames:
        event(f"skipped: {skip.reason.name}")
        assert "\n" not in skip.detail
        if skip.reason is SkipReason.OUTSIDE_DATASET:
            assert f"depth.txt line {skip.line}: " in skip.detail


VALID_DEPTH = "\n".join(f"{t} {p}" for t, p in zip(TIMES, FRAME_FILES, strict=False)) + "\n"
VALID_GT = "".join(f"{t} 0 0 0 0 0 0 1\n" for t in TIMES)


# -------------------------------------------------------------------------------- tests ----


@settings(SETTINGS, max_examples=N_SENSOR)
@given(sensor=sensor_json_bytes())
def test_any_sensor_json_is_read_or_refused_cleanly(sensor: bytes) -> None:
    valid_png = png_of(np.full((HEIGHT, WIDTH), 1500, np.uint16))
    with dataset_folder(sensor, VALID_DEPTH, VALID_GT, [valid_png] * 4) as root:
        replay(root)


@settings(SETTINGS, max_examples=N_DATASET)
@given(
    sensor=sensor_json_bytes(),
    depth=weighted((1, st.none()), (5, depth_txt())),
    groundtruth=weighted((1, st.none()), (5, groundtruth_txt())),
    pngs=st.lists(depth_png_bytes(), max_size=4),
)
def test_any_dataset_folder_replays_or_is_refused_cleanly(
    sensor: bytes, depth: str | None, groundtruth: str | None, pngs: list[bytes]
) -> None:
    with dataset_folder(sensor, depth, groundtruth, pngs) as root:
        replay(root)


@settings(SETTINGS, max_examples=N_DATASET)
@given(
    depth=depth_txt(),
    pngs=st.lists(depth_png_bytes(), min_size=4, max_size=4),
)
def test_a_valid_sensor_with_random_lists_and_images(depth: str, pngs: list[bytes]) -> None:
    """As above with sensor.json and poses valid, so that the frame paths are reached."""
    with dataset_folder(json.dumps(VALID_SENSOR).encode(), depth, VALID_GT, pngs) as root:
        replay(root)


@settings(SETTINGS, max_examples=N_PNG)
@given(data=depth_png_bytes(), expect_shape=st.booleans())
def test_read_depth_png_returns_metres_or_a_depth_image_error(
    data: bytes, expect_shape: bool
) -> None:
    shape = (HEIGHT, WIDTH) if expect_shape else None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.png"
        path.write_bytes(data)
        try:
            depth = read_depth_png(path, 1000.0, shape)
        except DepthImageError as exc:
            assert isinstance(exc.reason, SkipReason) and "\n" not in str(exc)
            event(f"refused: {exc.reason.name}")
            return
    event("read")
    assert depth.dtype == np.float32 and depth.ndim == 2
    assert shape is None or depth.shape == shape
    assert np.all(np.isfinite(depth)) and np.all((depth >= 0) & (depth <= 65.535))
