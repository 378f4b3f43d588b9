"""Pictures of a recorded flight: desired versus flown path, position and attitude in time.

Three PNGs, written into the recording by :func:`plot_recording` (``outcrop fly`` hands it
to :meth:`outcrop.flight.recording.FlightRecorder.finish`; it reads the recording back):

- ``flight_path.png``: the flown track, the set points and the last plan over the obstacle
  boxes, from above (x–y) and from the side (x–z), equal aspect;
- ``flight_xyz.png``: x, y, z against time, set points dashed;
- ``flight_attitude.png``: roll, pitch, yaw against time.

Obstacles are drawn with :func:`outcrop.planning.plot.draw_boxes` (shaded by height from above).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from numpy.typing import ArrayLike, NDArray  # noqa: E402

from outcrop.flight.recording import (  # noqa: E402
    PLANS_FILE,
    TELEMETRY_FILE,
    TelemetryLog,
    read_plans,
    read_telemetry,
)
from outcrop.mapping.occupancy_types import check_points  # noqa: E402
from outcrop.planning.plot import draw_boxes  # noqa: E402

__all__ = [
    "ATTITUDE_PNG",
    "PATH_PNG",
    "XYZ_PNG",
    "check_boxes",
    "check_waypoints",
    "plot_attitude_time",
    "plot_flight_path",
    "plot_position_time",
    "plot_recording",
]

PATH_PNG = "flight_path.png"
XYZ_PNG = "flight_xyz.png"
ATTITUDE_PNG = "flight_attitude.png"
_AXIS_LABELS = ("x east [m]", "y north [m]", "z up [m]")


def check_boxes(
    lo_W: ArrayLike, hi_W: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Obstacle box corners as two finite (K, 3) float64 arrays, lo <= hi; else ValueError.

    Parameters
    ----------
    lo_W, hi_W : (K, 3) float64, metres, world ENU (K may be 0)
    """
    lo, hi = check_points(lo_W, "obstacles_lo_W"), check_points(hi_W, "obstacles_hi_W")
    if lo.shape != hi.shape:
        raise ValueError(f"obstacles_lo_W {lo.shape} and obstacles_hi_W {hi.shape} differ")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("obstacle corners must be finite, got NaN or inf")
    inverted = np.flatnonzero(np.any(lo > hi, axis=1))
    if len(inverted):
        raise ValueError(f"obstacles_lo_W must be <= obstacles_hi_W; box {inverted[0]} is not")
    return lo, hi


def check_waypoints(waypoints_W: ArrayLike) -> NDArray[np.float64]:
    """Waypoints as a finite (M, 3) float64 array (M may be 0); else ValueError."""
    wp = check_points(waypoints_W, "waypoints_W")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints_W must be finite, got NaN or inf")
    return wp


def _last_plan_path(plans: list[dict]) -> NDArray[np.float64]:
    """The path of the last plan that has one, (N, 3) metres (N = 0 if none)."""
    for plan in reversed(plans):
        path = np.asarray(plan.get("path_W", []), dtype=np.float64).reshape(-1, 3)
        if len(path):
            return path
    return np.empty((0, 3))


def _view_limits(
    points: list[NDArray[np.float64]], boxes: tuple[NDArray[np.float64], NDArray[np.float64]]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper corner (3,) of the view [m], world ENU.

    The view holds every finite point, the boxes within 2 m of them (seen from above) and
    the ground (z = 0), with a margin of at least 1 m around.
    """
    stacked = np.concatenate([p for p in points if len(p)] or [np.zeros((1, 3))])
    stacked = stacked[np.all(np.isfinite(stacked), axis=1)]
    if len(stacked) == 0:
        stacked = np.zeros((1, 3))
    lo, hi = stacked.min(axis=0), stacked.max(axis=0)
    box_lo, box_hi = boxes
    near = np.all((box_lo[:, :2] <= hi[:2] + 2.0) & (box_hi[:, :2] >= lo[:2] - 2.0), axis=1)
    lo = np.min([lo, *box_lo[near]], axis=0)
    hi = np.max([hi, *box_hi[near]], axis=0)
    margin = np.maximum(1.0, 0.05 * (hi - lo))
    lo, hi = lo - margin, hi + margin
    lo[2] = min(lo[2], 0.0)
    return lo, hi


def _draw_path_view(
    ax: Axes,
    axes: tuple[int, int],
    log: TelemetryLog,
    plan_path: NDArray[np.float64],
    boxes: tuple[NDArray[np.float64], NDArray[np.float64]],
    waypoints: NDArray[np.float64],
    limits: tuple[NDArray, NDArray],
    below: NDArray[np.bool_],
) -> None:
    a, b = axes
    lo, hi = boxes
    draw_boxes(ax, lo, hi, axes, (float(limits[0][2]), float(limits[1][2])))
    if len(plan_path):
        ax.plot(plan_path[:, a], plan_path[:, b], "-", color="tab:red", lw=1.2, label="last plan")
    pos, sp = log.position_W, log.setpoint_W
    ax.plot(pos[:, a], pos[:, b], "-", color="tab:blue", lw=2.5, label="flown")
    n = min(len(below), len(pos))
    if np.any(below[:n]):
        low = np.where(below[:n], 1.0, np.nan)[:, None] * pos[:n]  # breaks between stretches
        ax.plot(low[:, a], low[:, b], "-", color="red", lw=3.5, label="below the wanted clearance")
    ax.plot(sp[:, a], sp[:, b], "--", color="tab:orange", lw=1.5, label="set points (desired)")
    if len(pos):
        ax.plot(pos[0, a], pos[0, b], "o", color="tab:green", ms=8, label="take-off")
    if len(waypoints):
        wp = waypoints[:-1]
        ax.plot(wp[:, a], wp[:, b], "s", color="black", mfc="none", ms=7, label="waypoints")
        ax.plot(waypoints[-1, a], waypoints[-1, b], "*", color="tab:red", ms=14, label="goal")
    ax.set_xlim(limits[0][a], limits[1][a])
    ax.set_ylim(limits[0][b], limits[1][b])
    ax.set_aspect("equal")
    ax.set_xlabel(_AXIS_LABELS[a])
    ax.set_ylabel(_AXIS_LABELS[b])
    ax.grid(alpha=0.3)


def plot_flight_path(
    log: TelemetryLog,
    plans: list[dict],
    obstacles_lo_W: ArrayLike,
    obstacles_hi_W: ArrayLike,
    waypoints_W: ArrayLike,
    out_png: str | Path,
    below: ArrayLike = (),
) -> Path:
    """Write the desired-versus-flown picture: from above (x–y) and from the side (x–z).

    Parameters
    ----------
    log : TelemetryLog
        Flown track (positions) and set points, world ENU.
    plans : plan objects of plans.jsonl; the last one with a path is drawn
    obstacles_lo_W, obstacles_hi_W : (K, 3) float64, metres, world ENU
    waypoints_W : (M, 3) float64, metres, world ENU; the last one is the goal
    out_png : PNG to write (folders are created)
    below : (N,) bool, optional
        Per telemetry row: closer to an obstacle than the wanted clearance (drawn in red).

    Returns
    -------
    The PNG's path.  The view spans the flight, the plan, the waypoints, the obstacles
    within 2 m of them and the ground; obstacles farther away are cut off.
    """
    boxes = check_boxes(obstacles_lo_W, obstacles_hi_W)
    waypoints = check_waypoints(waypoints_W)
    plan_path = _last_plan_path(plans)
    limits = _view_limits([log.position_W, log.setpoint_W, plan_path, waypoints], boxes)
    span = limits[1] - limits[0]
    ratios = [span[1], span[2]]  # equal aspect: both views equally wide
    fig, (top, side) = plt.subplots(2, 1, figsize=(10, 11), gridspec_kw={"height_ratios": ratios})
    low = np.asarray(below, dtype=bool).reshape(-1)
    _draw_path_view(top, (0, 1), log, plan_path, boxes, waypoints, limits, low)
    _draw_path_view(side, (0, 2), log, plan_path, boxes, waypoints, limits, low)
    top.set_title("Desired versus flown path\nfrom above (x–y)")
    side.set_title("from the side (x–z, looking north)")
    top.legend(loc="best", fontsize=8, framealpha=0.85)
    return _save(fig, out_png)


def _save(fig: plt.Figure, out_png: str | Path) -> Path:
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_position_time(log: TelemetryLog, out_png: str | Path) -> Path:
    """Write x, y, z against time (three stacked axes), set points dashed; returns the path.

    Parameters
    ----------
    log : TelemetryLog (positions and set points in metres, world ENU; time in seconds)
    out_png : PNG to write (folders are created)
    """
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(log.t_s, log.position_W[:, i], "-", color="tab:blue", lw=1.8, label="flown")
        ax.plot(log.t_s, log.setpoint_W[:, i], "--", color="tab:orange", label="set point")
        ax.set_ylabel(_AXIS_LABELS[i])
        ax.grid(alpha=0.3)
    axes[0].set_title("Position against time (world ENU)")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, out_png)


def plot_attitude_time(log: TelemetryLog, out_png: str | Path) -> Path:
    """Write roll, pitch and yaw [deg] against time (three stacked axes); returns the path.

    Yaw (ENU, counter-clockwise from east) is unwrapped, so a turn through ±180° reads as
    one continuous line.

    Parameters
    ----------
    log : TelemetryLog (angles in degrees, time in seconds)
    out_png : PNG to write (folders are created)
    """
    yaw = np.degrees(np.unwrap(np.radians(log.rpy_deg[:, 2])))
    series = (
        (log.rpy_deg[:, 0], "roll [deg]"),
        (log.rpy_deg[:, 1], "pitch [deg]"),
        (yaw, "yaw from east, ccw [deg]\n(unwrapped)"),
    )
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for ax, (values, label) in zip(axes, series, strict=True):
        ax.plot(log.t_s, values, "-", color="tab:purple", lw=1.5)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title("Attitude against time (body FLU in world ENU)")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, out_png)


def plot_recording(
    root: str | Path,
    obstacles_lo_W: ArrayLike,
    obstacles_hi_W: ArrayLike,
    waypoints_W: ArrayLike,
    below: ArrayLike = (),
) -> list[Path]:
    """Write flight_path.png, flight_xyz.png and flight_attitude.png into a recording.

    Parameters
    ----------
    root : recording folder holding telemetry.csv and plans.jsonl
    obstacles_lo_W, obstacles_hi_W : (K, 3) float64, metres, world ENU
    waypoints_W : (M, 3) float64, metres, world ENU; the last one is the goal
    below : (N,) bool, optional
        Per telemetry row: closer to an obstacle than the wanted clearance.

    Returns
    -------
    The three PNG paths, in that order.
    """
    root = Path(root)
    log = read_telemetry(root / TELEMETRY_FILE)
    plans = read_plans(root / PLANS_FILE)
    return [
        plot_flight_path(
            log, plans, obstacles_lo_W, obstacles_hi_W, waypoints_W, root / PATH_PNG, below
        ),
        plot_position_time(log, root / XYZ_PNG),
        plot_attitude_time(log, root / ATTITUDE_PNG),
    ]
