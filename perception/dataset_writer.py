"""Record a dataset directory (ARCHITECTURE.md "Dataset directory") frame by frame.

The reader is :mod:`outcrop.perception.dataset`; this writes the same format: sensor.json,
depth.txt, depth/*.png (uint16), groundtruth.txt, and an ``INCOMPLETE`` marker while the
recording is open.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from outcrop.perception.dataset_format import (
    INCOMPLETE_MARKER,
    DatasetError,
    DatasetSensor,
    check_rigid,
    parse_sensor_json,
)
from outcrop.perception.frame import DepthFrame, SensorModel
from outcrop.perception.poses import format_pose_line
from outcrop.strict_json import dumps

__all__ = ["DatasetWriter"]


class DatasetWriter:
    """Write a dataset directory frame by frame (what flights record, what tests replay).

    ``root`` must not exist or be an empty folder, and the sensor must be one that
    :func:`~outcrop.perception.dataset_format.read_sensor_json` accepts (finite range limits,
    an image within its size limits): DatasetError otherwise, before anything is written.
    On opening, the ``INCOMPLETE`` marker and sensor.json (by
    :func:`outcrop.strict_json.dumps`) are written; each :meth:`write` adds
    ``depth/<timestamp>.png`` (written to a temporary name, then renamed) and one line to
    depth.txt and groundtruth.txt (flushed, so a crash keeps every frame written so far).
    :meth:`close` — or leaving the ``with`` block without an exception — removes the marker;
    an exception inside the ``with`` block or a crash leaves it, and readers report the
    recording as incomplete.

    Depth is stored as z (DepthFrames hold z), so sensor.json says
    ``"depth_is_radial": false`` whatever the sensor measures.  Values are rounded to
    ``1 / depth_units_per_m``; NaN and depths that do not fit below the uint16 maximum (65535
    reads back as no reading: 65.534 m at 1000 units/m, 13.106 m at 5000) are stored as
    0 = no reading.

    Parameters
    ----------
    root : folder to create
    sensor : SensorModel
        Name, intrinsics (every frame must have exactly these) and range limits [m].
    depth_units_per_m : float
        PNG value of one metre (default 1000: millimetres).
    cam2body : (4, 4) float64 or None
        Camera (optical frame) pose in the body frame (FLU), saved in sensor.json.
    """

    def __init__(
        self,
        root: str | Path,
        sensor: SensorModel,
        *,
        depth_units_per_m: float = 1000.0,
        cam2body: NDArray[np.float64] | None = None,
    ) -> None:
        root = Path(root)
        if root.exists() and (not root.is_dir() or any(root.iterdir())):
            raise DatasetError(f"{root}: exists and is not an empty folder; refusing to write")
        if not (math.isfinite(depth_units_per_m) and depth_units_per_m > 0):
            raise ValueError(f"depth_units_per_m must be finite and > 0, got {depth_units_per_m!r}")
        if cam2body is not None:
            cam2body = check_rigid(cam2body, "cam2body")
        self.root = root
        self.sensor = DatasetSensor(
            SensorModel(
                sensor.name, sensor.intrinsics, sensor.min_range_m, sensor.max_range_m, False
            ),
            float(depth_units_per_m),
            cam2body,
        )
        try:  # what the reader would refuse (an infinite range, a huge image) is not recorded
            parse_sensor_json(self.sensor.to_json(), root / "sensor.json")
        except DatasetError as exc:
            raise DatasetError(f"{exc}; refusing to record a dataset that cannot be read") from None
        (root / "depth").mkdir(parents=True, exist_ok=True)
        (root / INCOMPLETE_MARKER).write_text("recording in progress; removed on a clean close\n")
        (root / "sensor.json").write_text(dumps(self.sensor.to_json(), indent=1) + "\n")
        self._depth_txt = open(root / "depth.txt", "w")  # closed in close() / __exit__
        self._gt_txt = open(root / "groundtruth.txt", "w")
        self._depth_txt.write("# depth maps\n# timestamp filename\n")
        self._gt_txt.write(
            "# camera (optical frame) pose in world\n# timestamp tx ty tz qx qy qz qw\n"
        )
        self._last_t = -math.inf
        self._open = True
        self.n_frames = 0

    def write(self, frame: DepthFrame) -> Path:
        """Append one frame; returns the PNG's path.  ValueError if it does not fit."""
        if not self._open:
            raise RuntimeError(f"{self.root}: DatasetWriter is closed")
        intr = self.sensor.model.intrinsics
        if frame.intrinsics != intr:
            raise ValueError(f"frame intrinsics {frame.intrinsics} differ from the sensor's {intr}")
        stamp = f"{frame.timestamp_s:.6f}"
        if float(stamp) <= self._last_t:
            raise ValueError(
                f"timestamps must increase (to the microsecond): got {stamp} s "
                f"after {self._last_t:.6f} s"
            )
        scaled = np.nan_to_num(frame.depth_m.astype(np.float64), nan=0.0, posinf=0.0)
        scaled = np.rint(scaled * self.sensor.depth_units_per_m)
        depth_u16 = np.where(scaled < 65535, scaled, 0).astype(np.uint16)
        ok, png = cv2.imencode(".png", depth_u16, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise RuntimeError(f"{self.root}: PNG encoding failed at {stamp} s")
        rel = f"depth/{stamp}.png"
        part = self.root / (rel + ".part")
        part.write_bytes(png.tobytes())
        part.replace(self.root / rel)
        self._depth_txt.write(f"{stamp} {rel}\n")
        self._gt_txt.write(format_pose_line(float(stamp), frame.cam2world))
        self._depth_txt.flush()
        self._gt_txt.flush()
        self._last_t = float(stamp)
        self.n_frames += 1
        return self.root / rel

    def close(self) -> None:
        """Finish the recording: close the files and remove the INCOMPLETE marker."""
        if self._open:
            self._close_files()
            (self.root / INCOMPLETE_MARKER).unlink(missing_ok=True)

    def _close_files(self) -> None:
        self._open = False
        self._depth_txt.close()
        self._gt_txt.close()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        elif self._open:
            self._close_files()  # keep the marker: the recording did not end cleanly
