"""A live depth sensor as the mission runner's depth source: frames placed where they were taken.

:class:`LiveDepth` reads a sensor (:mod:`outcrop.flight.depth_devices`) on its own thread.
The runner takes the frames that came since its last tick, in order (at most
:data:`MAX_WAITING` wait; older ones are dropped and counted); each frame's pose is the
vehicle's at the frame's capture time, from the telemetry history (:class:`PoseHistory`,
interpolated, SLERP for attitude) composed with the sensor mount.  A frame with no telemetry within
``pose_tolerance_s`` of its time is dropped and counted, and counts as stale depth.

Faults.  A sensor that fails to open, errors (port closed, USB gone), goes silent for
:data:`~outcrop.flight.depth_devices.FRAME_TIMEOUT_S` or returns more than
``max_rejected`` of its frames with bad checksums over :data:`CHECK_FRAMES` frames is
closed and reopened every ``reopen_s`` until it answers again.  Meanwhile no frames come:
the supervisor's stale-depth rule brakes and holds the vehicle within its 0.5 s, and the
flight resumes when frames are back.  Each fault (``SENSOR_FAULT``) and each recovery
(``SENSOR_BACK``) is an event, and the end of a played bag is ``SENSOR_END`` (it is not
reopened).
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.depth_devices import (
    DepthDevice,
    DepthDeviceError,
    DeviceStream,
    open_device,
)
from outcrop.flight.pose_history import PoseHistory
from outcrop.flight.vehicle import SensorEvent
from outcrop.perception.frame import DepthFrame, SensorModel, sensor_model

__all__ = ["CHECK_FRAMES", "MAX_WAITING", "LiveDepth"]

CHECK_FRAMES = 30
"""Frames over which the share with bad checksums is checked."""
MAX_WAITING = 8
"""Frames kept for the runner, oldest first; an older one is dropped when more come (the
Evo 64px gives about three per control tick, the RealSense one)."""


class LiveDepth:
    """The on-board sensor ``device`` (see the module docstring).

    Parameters
    ----------
    device : DepthDevice
    history : the vehicle's pose history, fed from telemetry by the flight
    cam2body : (4, 4) sensor mount (optical frame in body FLU)
    pose_tolerance_s : farthest a frame may be from a telemetry sample [s]
    reopen_s : wait between attempts to reopen a failed sensor [s]
    max_rejected : largest share of frames with bad checksums before the sensor is reset
    opener : opens the device (default :func:`open_device`; tests give their own)

    :meth:`open` opens the sensor in the caller's thread (DepthDeviceError before
    take-off when it does not answer) and starts the reader (a bag's when the first frame
    is asked for, so that it plays in the cruise); :meth:`close` stops it.
    """

    def __init__(
        self,
        device: DepthDevice,
        history: PoseHistory,
        cam2body: NDArray[np.float64],
        *,
        pose_tolerance_s: float = 0.05,
        reopen_s: float = 0.5,
        max_rejected: float = 0.2,
        opener: Callable[[DepthDevice], DeviceStream] = open_device,
    ) -> None:
        self.device, self.history = device, history
        self.cam2body = np.asarray(cam2body, dtype=np.float64)
        self.model: SensorModel = sensor_model(device.model)
        self.pose_tolerance_s, self.reopen_s = pose_tolerance_s, reopen_s
        self.max_rejected = max_rejected
        self._opener = opener
        self._lock = threading.Lock()
        self._waiting: deque[DepthFrame] = deque()
        self._events: list[SensorEvent] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._deferred = False
        self._tick_s, self._offset_s, self._last_stamp_s = math.nan, 0.0, -math.inf
        self.n_frames = self.n_taken = self.n_superseded = self.n_no_pose = self.n_faults = 0
        self.n_other_size = 0

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        stream: DeviceStream | None = self._opener(self.device)
        if stream is not None and stream.intrinsics is not None:  # the device's own
            self.model = dataclasses.replace(self.model, intrinsics=stream.intrinsics)
        if self.device.kind == "bag" and stream is not None:
            stream.close()  # it answers; it plays from the first frame asked for, as if live
            self._deferred = True
            return
        self._start(stream)

    def _start(self, stream: DeviceStream | None) -> None:
        self._deferred = False
        self._thread = threading.Thread(
            target=self._read, args=(stream,), name=f"depth-{self.device.kind}", daemon=True
        )
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
            self._thread = None

    def counts(self) -> dict:
        """What the sensor delivered, for the flight summary's ``depth``."""
        return {
            "source": str(self.device), "frames": self.n_frames, "fused": self.n_taken,
            "superseded": self.n_superseded, "no_pose": self.n_no_pose,
            "other_size": self.n_other_size, "faults": self.n_faults,
        }  # fmt: skip

    # ------------------------------------------------------------------ DepthSource
    def due(self, time_s: float) -> bool:
        """A frame is waiting (a bag starts playing when first asked)."""
        if self._deferred:
            self._start(None)
        return bool(self._waiting)

    def capture(
        self,
        time_s: float,
        position_W: NDArray[np.float64],
        roll_rad: float,
        pitch_rad: float,
        yaw_rad: float,
    ) -> DepthFrame | None:
        """The oldest frame waiting, at the vehicle's pose when it was taken and stamped in
        mission time (``time_s`` is now); None when telemetry does not cover that moment.
        The pose given (the vehicle's now) is not used: the frame is older than it."""
        with self._lock:
            if not self._waiting:
                return None
            frame = self._waiting.popleft()
        if frame.intrinsics != self.model.intrinsics:  # reopened in another mode
            self.n_other_size += 1
            return None
        body = self.history.body_to_world(frame.timestamp_s, self.pose_tolerance_s)
        if body is None:
            self.n_no_pose += 1
            return None
        self.n_taken += 1
        if time_s != self._tick_s:  # host time -> mission time, once per tick
            self._tick_s, self._offset_s = time_s, time_s - time.monotonic()
        stamp = max(frame.timestamp_s + self._offset_s, self._last_stamp_s + 1e-6)
        self._last_stamp_s = stamp  # in order, as the recording wants, whatever the clocks do
        return dataclasses.replace(frame, cam2world=body @ self.cam2body, timestamp_s=stamp)

    def drain_events(self, time_s: float) -> list[SensorEvent]:
        """The events since the last call, stamped in mission time (``time_s`` is now)."""
        with self._lock:
            events, self._events = self._events, []
        offset = time_s - time.monotonic()
        return [dataclasses.replace(e, time_s=round(e.time_s + offset, 3)) for e in events]

    # ------------------------------------------------------------------ the reader thread
    def _event(self, kind: str, cause: str) -> None:
        with self._lock:
            self._events.append(SensorEvent(time.monotonic(), kind, cause))

    def _read(self, stream: DeviceStream | None) -> None:
        failed: str | None = None
        while not self._stop.is_set():
            if stream is None:
                try:
                    stream = self._opener(self.device)
                except DepthDeviceError as exc:
                    self._stop.wait(self.reopen_s)
                    failed = failed or str(exc)
                    continue
            if failed is not None:
                self._event("SENSOR_BACK", f"{self.device} answers again after: {failed}")
                failed = None
            try:
                ended = self._stream_frames(stream)
            except DepthDeviceError as exc:
                failed = str(exc)
                self.n_faults += 1
                self._event("SENSOR_FAULT", f"{self.device}: {failed}; reopening")
                ended = False
            finally:
                stream.close()
                stream = None
            if ended:
                self._event("SENSOR_END", f"{self.device}: the recording ended")
                return
            self._stop.wait(self.reopen_s)

    def _stream_frames(self, stream: DeviceStream) -> bool:
        """Pass frames on until stopped (False) or the stream ends (True); DepthDeviceError
        on a fault."""
        count = 0
        for frame in stream.frames():
            if self._stop.is_set():
                return False
            with self._lock:
                if len(self._waiting) == MAX_WAITING:
                    self._waiting.popleft()
                    self.n_superseded += 1
                self._waiting.append(frame)
            self.n_frames += 1
            count += 1
            if count % CHECK_FRAMES == 0:
                bad = stream.rejected_fraction()
                if bad > self.max_rejected:
                    raise DepthDeviceError(
                        f"{bad:.0%} of its frames failed their checksum (more than "
                        f"{self.max_rejected:.0%})"
                    )
        return not self._stop.is_set()
