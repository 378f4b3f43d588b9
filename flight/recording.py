"""Record one flight as a dataset directory (ARCHITECTURE.md "Dataset directory").

What ``outcrop fly`` writes and ``outcrop replay`` reads back::

    flight-.../
      sensor.json, depth.txt, depth/*.png, groundtruth.txt   (DatasetWriter: the frames)
      telemetry.csv    one row per vehicle state, world ENU (header: TELEMETRY_HEADER)
      plans.jsonl      one JSON object per plan: start, goal, path, status, fallback, ...
      events.jsonl     one JSON object per failsafe event: time, kind, cause
      map.bt           the occupancy map at the end (OctoMap binary)
      flight.json      the flight summary (``outcrop fly --json``)
      flight_path.png, flight_xyz.png, flight_attitude.png   (drawn by the command that
                       finishes the flight: outcrop.flight.cli.flight_plots)
      flown.plan, flown.kml   the track on the globe, for QGroundControl and KML viewers
                       (outcrop fly, outcrop.flight.flown_path)
      INCOMPLETE       present until :meth:`FlightRecorder.finish` has written everything

Every line is flushed as it is written, so a killed process keeps what it recorded (and
leaves the INCOMPLETE marker, so readers report the recording as incomplete).

Precision of telemetry.csv: time 1 µs (as depth.txt), position 1 mm, velocity 1 mm/s,
angles 0.01 deg.  Angles are roll, pitch and yaw of the body (FLU) in the world (ENU), yaw
counter-clockwise from east.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop import strict_json
from outcrop.mapping.occupancy_types import check_points, check_vector
from outcrop.perception.dataset_writer import DatasetWriter
from outcrop.perception.frame import DepthFrame, SensorModel

if TYPE_CHECKING:
    from outcrop.mapping.occupancy import OccupancyMap

__all__ = [
    "EVENTS_FILE",
    "PLANS_FILE",
    "TELEMETRY_FILE",
    "TELEMETRY_HEADER",
    "FlightRecorder",
    "TelemetryLog",
    "TelemetryRow",
    "read_plans",
    "read_telemetry",
]

TELEMETRY_FILE = "telemetry.csv"
PLANS_FILE = "plans.jsonl"
EVENTS_FILE = "events.jsonl"
TELEMETRY_HEADER = (
    "t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
    "roll_deg", "pitch_deg", "yaw_deg", "sp_x_m", "sp_y_m", "sp_z_m", "mode",
)  # fmt: skip


def _check_label(value: str, name: str) -> str:
    """A non-empty one-line label without commas (it goes into CSV and JSON lines)."""
    if not isinstance(value, str) or not value or any(c in value for c in ",\n\r"):
        raise ValueError(
            f"{name} must be a non-empty string without commas or newlines, got {value!r}"
        )
    return value


def _check_finite(value: float, name: str) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


@dataclass(frozen=True, eq=False)
class TelemetryRow:
    """One vehicle state, as logged to telemetry.csv.

    Attributes
    ----------
    t_s : float
        Time [s] (same clock as the depth frames' timestamps).
    position_W : (3,) float64
        Vehicle (body origin) position [m], world ENU.
    velocity_W : (3,) float64
        Vehicle velocity [m/s], world ENU.
    roll_rad, pitch_rad, yaw_rad : float
        Attitude of the body (FLU) in the world (ENU) [rad]; yaw counter-clockwise from
        east.
    setpoint_W : (3,) float64 or None
        Position set point sent to the vehicle [m], world ENU; None when there is none.
    mode : str
        Flight mode or mission phase (``"TAKEOFF"``, ``"MISSION"``, ``"BRAKE"``, ...); no
        commas.
    """

    t_s: float
    position_W: NDArray[np.float64]
    velocity_W: NDArray[np.float64]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    setpoint_W: NDArray[np.float64] | None
    mode: str

    def __post_init__(self) -> None:
        for name in ("t_s", "roll_rad", "pitch_rad", "yaw_rad"):
            _check_finite(getattr(self, name), name)
        object.__setattr__(self, "position_W", check_vector(self.position_W, "position_W"))
        object.__setattr__(self, "velocity_W", check_vector(self.velocity_W, "velocity_W"))
        if self.setpoint_W is not None:
            object.__setattr__(self, "setpoint_W", check_vector(self.setpoint_W, "setpoint_W"))
        _check_label(self.mode, "mode")

    def to_csv(self) -> str:
        """The telemetry.csv line (with newline)."""
        rpy_deg = np.degrees([self.roll_rad, self.pitch_rad, self.yaw_rad])
        fields = [f"{self.t_s:.6f}"]
        fields += [f"{v:.3f}" for v in (*self.position_W, *self.velocity_W)]
        fields += [f"{v:.2f}" for v in rpy_deg]
        sp = self.setpoint_W
        fields += ["", "", ""] if sp is None else [f"{v:.3f}" for v in sp]
        fields.append(self.mode)
        return ",".join(fields) + "\n"


@dataclass(frozen=True, eq=False)
class TelemetryLog:
    """telemetry.csv read back: one entry per row, in file order.

    Attributes
    ----------
    t_s : (N,) float64, seconds
    position_W : (N, 3) float64, metres, world ENU
    velocity_W : (N, 3) float64, metres per second, world ENU
    rpy_deg : (N, 3) float64, degrees: roll, pitch, yaw (ENU, yaw ccw from east)
    setpoint_W : (N, 3) float64, metres, world ENU; NaN where no set point was logged
    mode : tuple of N str
    """

    t_s: NDArray[np.float64]
    position_W: NDArray[np.float64]
    velocity_W: NDArray[np.float64]
    rpy_deg: NDArray[np.float64]
    setpoint_W: NDArray[np.float64]
    mode: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.mode)


def _parse_telemetry_line(text: str, number: int, path: Path) -> tuple[list[float], str]:
    """The 13 numbers (NaN for empty set point fields) and the mode of one data line."""
    fields = text.split(",")
    if len(fields) != len(TELEMETRY_HEADER):
        raise ValueError(
            f"{path}: line {number}: expected {len(TELEMETRY_HEADER)} comma-separated fields, "
            f"got {len(fields)}"
        )
    setpoint = fields[10:13]
    if any(setpoint) and not all(setpoint):
        raise ValueError(
            f"{path}: line {number}: set point fields must be all empty or all numbers, "
            f"got {setpoint}"
        )
    try:
        numbers = [float(f) if f else math.nan for f in fields[:13]]
    except ValueError:
        raise ValueError(f"{path}: line {number}: not a number in {text[:80]!r}") from None
    if not all(math.isfinite(v) for v in numbers[:10]):
        raise ValueError(f"{path}: line {number}: state fields must be finite numbers")
    if not fields[13]:
        raise ValueError(f"{path}: line {number}: empty mode")
    return numbers, fields[13]


def read_telemetry(path: str | Path) -> TelemetryLog:
    """Read a telemetry.csv written by :class:`FlightRecorder`.

    Parameters
    ----------
    path : the CSV file (header row TELEMETRY_HEADER, then one row per state)

    Returns
    -------
    TelemetryLog (possibly empty).

    Raises
    ------
    ValueError
        Naming the file and the 1-based line of a wrong header, a wrong field count, a
        value that is not a number, a non-finite state or a partly empty set point.
    """
    path = Path(path)
    lines = path.read_text().splitlines()
    if not lines or lines[0].strip() != ",".join(TELEMETRY_HEADER):
        got = lines[0][:80] if lines else ""
        raise ValueError(
            f"{path}: line 1: expected the header {','.join(TELEMETRY_HEADER)!r}, got {got!r}"
        )
    rows: list[list[float]] = []
    modes: list[str] = []
    for number, text in enumerate(lines[1:], start=2):
        if text.strip():
            values, mode = _parse_telemetry_line(text.strip(), number, path)
            rows.append(values)
            modes.append(mode)
    table = np.asarray(rows, dtype=np.float64).reshape(len(rows), 13)
    return TelemetryLog(
        table[:, 0].copy(),
        table[:, 1:4].copy(),
        table[:, 4:7].copy(),
        table[:, 7:10].copy(),
        table[:, 10:13].copy(),
        tuple(modes),
    )


def read_plans(path: str | Path) -> list[dict]:
    """The plan objects of a plans.jsonl, in file order; ValueError naming a bad line."""
    return _read_jsonl(Path(path))


def _read_jsonl(path: Path) -> list[dict]:
    out: list[dict] = []
    for number, text in enumerate(path.read_text().splitlines(), start=1):
        if not text.strip():
            continue
        try:
            obj = strict_json.loads(text)
        except strict_json.JsonInputError as exc:
            raise ValueError(f"{path}: line {number}: {exc}") from None
        if not isinstance(obj, dict):
            raise ValueError(f"{path}: line {number}: expected a JSON object")
        out.append(obj)
    return out


def _mm(values: NDArray[np.float64]) -> list:
    """Nested lists of metres rounded to the millimetre (for JSON)."""
    return np.round(values, 3).tolist()


class FlightRecorder:
    """Write the recording of one flight, line by line, flushed as it goes.

    Use as a context manager or call :meth:`finish` / :meth:`abort` yourself.  Leaving the
    ``with`` block by an exception, or without :meth:`finish` having been called, aborts:
    the files are closed and the INCOMPLETE marker stays.

    Parameters
    ----------
    root : folder to create (must not exist or be empty)
    sensor : SensorModel
        The depth sensor; every frame must have its intrinsics.
    cam2body : (4, 4) float64
        Camera (optical frame) pose in the body frame (FLU), saved in sensor.json.
    """

    def __init__(self, root: str | Path, sensor: SensorModel, cam2body: ArrayLike) -> None:
        self.root = Path(root)
        self._writer = DatasetWriter(
            self.root, sensor, cam2body=np.asarray(cam2body, dtype=np.float64)
        )
        self._telemetry = self._open_text(TELEMETRY_FILE)
        self._plans = self._open_text(PLANS_FILE)
        self._events = self._open_text(EVENTS_FILE)
        self._write(self._telemetry, ",".join(TELEMETRY_HEADER) + "\n")
        self._open = True
        self.closed = False
        """Finished or aborted: nothing more is written."""

    def _open_text(self, name: str) -> IO[str]:
        return open(self.root / name, "w")  # closed in _close_files

    @staticmethod
    def _write(file: IO[str], line: str) -> None:
        file.write(line)
        file.flush()

    def _check_open(self) -> None:
        if not self._open:
            raise RuntimeError(f"{self.root}: FlightRecorder is closed")

    def add_frame(self, frame: DepthFrame) -> None:
        """Append one depth frame (PNG, depth.txt and groundtruth.txt lines)."""
        self._check_open()
        self._writer.write(frame)

    def add_telemetry(self, row: TelemetryRow) -> None:
        """Append one row to telemetry.csv."""
        self._check_open()
        self._write(self._telemetry, row.to_csv())

    def add_plan(
        self,
        t_s: float,
        start_W: ArrayLike,
        goal_W: ArrayLike,
        path_W: ArrayLike,
        status: str,
        fallback: str | None,
        time_ms: float,
        reason: str | None,
    ) -> None:
        """Append one plan to plans.jsonl.

        Parameters
        ----------
        t_s : float, time the plan was made [s]
        start_W, goal_W : (3,) float64, metres, world ENU
        path_W : (N, 3) float64, metres, world ENU (N may be 0 when planning failed)
        status : PlanStatus name (``"EXACT"``, ``"TIMEOUT"``, ...)
        fallback : name of the OMPL fallback planner used, or None
        time_ms : planning time [ms]
        reason : why the plan was made or failed (free text), or None
        """
        self._check_open()
        path = check_points(path_W, "path_W")
        if not np.all(np.isfinite(path)):
            raise ValueError("path_W must be finite, got NaN or inf")
        obj = {
            "t_s": round(_check_finite(t_s, "t_s"), 6),
            "start_W": _mm(check_vector(start_W, "start_W")),
            "goal_W": _mm(check_vector(goal_W, "goal_W")),
            "path_W": _mm(path),
            "status": _check_label(status, "status"),
            "fallback": fallback,
            "time_ms": round(_check_finite(time_ms, "time_ms"), 3),
            "reason": reason,
        }
        self._write(self._plans, strict_json.dumps(obj) + "\n")

    def add_event(self, t_s: float, kind: str, cause: str) -> None:
        """Append one failsafe event to events.jsonl.

        Parameters
        ----------
        t_s : float, time of the event [s]
        kind : what the supervisor did (``"BRAKE"``, ``"HOLD"``, ``"LAND"``, ...)
        cause : why, in words (``"depth stale for 0.62 s"``)
        """
        self._check_open()
        obj = {
            "t_s": round(_check_finite(t_s, "t_s"), 6),
            "kind": _check_label(kind, "kind"),
            "cause": cause,
        }
        self._write(self._events, strict_json.dumps(obj) + "\n")

    def finish(
        self, summary: dict, occupancy: OccupancyMap, draw: Callable[[Path], object] | None = None
    ) -> None:
        """Complete the recording: map.bt, flight.json, the pictures, then drop the marker.

        Parameters
        ----------
        summary : the ``outcrop fly --json`` summary, written as given (indent 1)
        occupancy : the map at the end of the flight, saved as map.bt
        draw : called with the recording's folder once its files are complete, before the
            marker goes: the pictures (``outcrop fly`` draws them with
            :func:`outcrop.flight.cli.flight_plots.plot_recording`).

        If anything fails the recording is aborted (marker kept) and the error re-raised.
        """
        self._check_open()
        try:
            occupancy.save(self.root / "map.bt")
            (self.root / "flight.json").write_text(strict_json.dumps(summary, indent=1) + "\n")
            self._close_files()
            if draw is not None:
                draw(self.root)
        except BaseException:
            self.abort()
            raise
        self._writer.close()  # everything else is closed: now the marker goes
        self.closed = True

    def abort(self, summary: dict | None = None, occupancy: OccupancyMap | None = None) -> None:
        """Close the files and keep the INCOMPLETE marker (the flight did not end cleanly);
        first, if given, what is known of the flight: ``summary`` as flight.json and
        ``occupancy`` as map.bt (best effort: the recording is incomplete either way)."""
        if summary is not None:
            with contextlib.suppress(Exception):
                (self.root / "flight.json").write_text(strict_json.dumps(summary, indent=1) + "\n")
        if occupancy is not None:
            with contextlib.suppress(Exception):
                occupancy.save(self.root / "map.bt")
        self._close_files()
        # DatasetWriter keeps its marker when its with-block is left by an exception.
        self._writer.__exit__(RuntimeError, None, None)
        self.closed = True

    def _close_files(self) -> None:
        self._open = False
        for file in (self._telemetry, self._plans, self._events):
            file.close()

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._open:
            self.abort()
