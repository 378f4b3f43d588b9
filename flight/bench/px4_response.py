"""``outcrop bench response``: the embedded simulator's answer to set points against PX4's.

With ``--px4 BUILD`` every script of :mod:`outcrop.flight.bench.response_scripts` is flown
on a fresh PX4 SITL (the SIH quadrotor, default parameters): take off to 5 m, hold in
OFFBOARD, then the script's set points at the navigator's 20 Hz with position, velocity
and attitude telemetry asked for at 50 Hz; each trace is written as ``<script>.csv``.
Without it, the traces (by default the committed ones, ``datasets/px4_response/``) are
replayed through the embedded simulator's dynamics from the state PX4 was in, and the
position error against PX4's trace is reported per script: RMS and max, with the targets.

A trace's columns (world ENU, positions relative to where the script started, yaw
relative to the heading then): ``t_s`` (when PX4's state was read, host clock), the set
point sent right after (``sp_e sp_n sp_u`` [m], ``sp_ve sp_vn sp_vu`` [m/s], ``sp_yaw``
[rad]) and the state PX4 reported then (``e n u``, ``ve vn vu``, ``yaw``).  Lines starting
with ``#`` say where the trace came from.
"""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.bench.response_scripts import SCRIPTS, Script
from outcrop.flight.ned import wrap_rad
from outcrop.flight.px4_sitl import check_build
from outcrop.flight.sim.dynamics import DynamicsConfig, PointMassQuad, Setpoint

__all__ = [
    "COLUMNS",
    "MAX_TARGET_M",
    "RMS_TARGET_M",
    "TRACES_DIR",
    "ResponseTrace",
    "estimate_drift",
    "read_trace",
    "record_px4_response",
    "replay_embedded",
    "run_response_bench",
    "trace_errors",
    "write_trace",
]

RMS_TARGET_M = 0.15
"""The embedded simulator's position trace may differ from PX4's by this RMS [m] ..."""
MAX_TARGET_M = 0.4
"""... and by at most this anywhere in a script [m]."""
TRACES_DIR = Path(__file__).resolve().parents[2] / "datasets" / "px4_response"
"""The committed PX4 SITL traces (in a source checkout)."""
COLUMNS = ("t_s sp_e sp_n sp_u sp_ve sp_vn sp_vu sp_yaw e n u ve vn vu yaw").split()
TICK_S = 0.05  # the navigator's set-point period
TELEMETRY_HZ = 50.0
TAKEOFF_M = 5.0
SETTLE_S = 3.0  # hover in OFFBOARD before a script starts
_SIM_DT_S = 0.01  # the embedded simulator's physics step


@dataclass(frozen=True)
class ResponseTrace:
    """One recorded script: times (N,), set points and PX4's reported state."""

    name: str
    t_s: NDArray[np.float64]
    sp_position: NDArray[np.float64]  # (N, 3) m
    sp_velocity: NDArray[np.float64]  # (N, 3) m/s
    sp_yaw: NDArray[np.float64]  # (N,) rad
    position: NDArray[np.float64]  # (N, 3) m
    velocity: NDArray[np.float64]  # (N, 3) m/s
    yaw: NDArray[np.float64]  # (N,) rad


def read_trace(path: Path) -> ResponseTrace:
    """Read a trace written by :func:`write_trace`."""
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    header = lines[0].split(",") if lines else []
    values = np.array([[float(v) for v in line.split(",")] for line in lines[1:]]).reshape(
        -1, len(COLUMNS)
    )
    if header != list(COLUMNS):
        raise ValueError(f"{path}: expected the columns {' '.join(COLUMNS)}")
    return ResponseTrace(
        path.stem, values[:, 0], values[:, 1:4], values[:, 4:7], values[:, 7],
        values[:, 8:11], values[:, 11:14], values[:, 14],
    )  # fmt: skip


def write_trace(path: Path, rows: list[list[float]], comment: str) -> None:
    """Write rows of :data:`COLUMNS` as CSV, to the millimetre and milliradian, under a
    comment."""
    lines = [f"# {line}" for line in comment.splitlines()] + [",".join(COLUMNS)]
    lines += [",".join(f"{v:.3f}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def estimate_drift(trace: ResponseTrace, window_s: float = 1.0) -> NDArray[np.float64]:
    """PX4's estimate drift along a trace (N, 3) [m/s]: how much faster its position
    estimate moved than its velocity estimate said, averaged over ``window_s``."""
    drift = np.gradient(trace.position, trace.t_s, axis=0) - trace.velocity
    width = max(1, round(window_s / float(np.median(np.diff(trace.t_s)))))
    kernel = np.ones(width) / width
    padded = np.pad(drift, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in range(3)], axis=1)


def replay_embedded(
    trace: ResponseTrace, config: DynamicsConfig | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The embedded simulator's positions (N, 3) and yaws (N,) at the trace's times, fed
    the trace's set points (each held until the next) from PX4's state at the start, with
    PX4's own estimate drift (:func:`estimate_drift`) in place of the simulator's random
    one: what is compared is the control and the airframe."""
    up = np.array([0.0, 0.0, TAKEOFF_M])  # the simulator's ground is at z = 0
    drift = estimate_drift(trace)
    quad = PointMassQuad(
        replace(config or DynamicsConfig(), drift_std_xy_m_s=0.0, drift_std_z_m_s=0.0),
        position_W=trace.position[0] + up,
        velocity_W=trace.velocity[0].copy(),
        yaw_rad=float(trace.yaw[0]),
    )
    positions, yaws = [quad.position_W - up], [quad.yaw_rad]
    for i in range(len(trace.t_s) - 1):
        setpoint = Setpoint(trace.sp_position[i] + up, trace.sp_velocity[i], float(trace.sp_yaw[i]))
        steps = max(1, round((trace.t_s[i + 1] - trace.t_s[i]) / _SIM_DT_S))
        dt_s = (trace.t_s[i + 1] - trace.t_s[i]) / steps
        quad.drift_W = drift[i]
        for _ in range(steps):
            quad.step(dt_s, setpoint, motors_on=True)
        positions.append(quad.position_W - up)
        yaws.append(quad.yaw_rad)
    return np.array(positions), np.array(yaws)


def trace_errors(trace: ResponseTrace, config: DynamicsConfig | None = None) -> dict[str, float]:
    """Position error of the embedded simulator against PX4 over a trace: RMS and max [m],
    and the yaw error RMS and max [°]."""
    positions, yaws = replay_embedded(trace, config)
    error = np.linalg.norm(positions - trace.position, axis=1)
    yaw_error = np.degrees(np.abs(wrap_rad(yaws - trace.yaw)))
    return {
        "rms_m": float(np.sqrt(np.mean(error**2))),
        "max_m": float(np.max(error)),
        "yaw_rms_deg": float(np.sqrt(np.mean(yaw_error**2))),
        "yaw_max_deg": float(np.max(yaw_error)),
    }


async def _record_script(url: str, script: Script) -> list[list[float]]:
    from outcrop.flight.link import VehicleLink
    from outcrop.flight.vehicle import takeoff_timeout_s

    link = await VehicleLink.connect(url, 30.0)
    try:
        await link.wait_healthy(60.0)
        await link.request_telemetry_rate(TELEMETRY_HZ)
        await link.arm()
        await link.takeoff(TAKEOFF_M, takeoff_timeout_s(TAKEOFF_M))
        tel = await link.telemetry()
        origin, yaw0 = np.array(tel.position_W), tel.yaw_enu_rad
        await link.start_offboard(origin, yaw0)
        rows: list[list[float]] = []
        start = time.monotonic() + SETTLE_S
        for k in range(-round(SETTLE_S / TICK_S), round(script.duration_s / TICK_S) + 1):
            await asyncio.sleep(max(0.0, start + k * TICK_S - time.monotonic()))
            tel = await link.telemetry()
            t_s = time.monotonic() - start  # when PX4's state was read, as sent on
            offset, velocity, yaw = script.setpoint(max(t_s, 0.0))
            await link.set_position_velocity(origin + offset, velocity, yaw0 + yaw)
            if t_s >= 0.0:
                measured_yaw = float(wrap_rad(tel.yaw_enu_rad - yaw0))
                rows.append(
                    [t_s, *offset, *velocity, yaw, *(tel.position_W - origin),
                     *tel.velocity_W, measured_yaw]
                )  # fmt: skip
        return rows
    finally:
        await link.close()


def record_px4_response(build_dir: Path, out_dir: Path, names: list[str] | None = None) -> None:
    """Fly every script (or those ``names``) on a fresh PX4 SITL from ``build_dir``; write
    ``out_dir/<name>.csv``."""
    from outcrop.flight.mavsdk_session import quiet_mavsdk_log
    from outcrop.flight.px4_sitl import Px4Sitl

    quiet_mavsdk_log()
    out_dir.mkdir(parents=True, exist_ok=True)
    for script in SCRIPTS:
        if names is not None and script.name not in names:
            continue
        with Px4Sitl(build_dir) as px4:
            rows = asyncio.run(_record_script(px4.url, script))
        comment = (
            f"{script.name}: PX4 SITL (SIH quadrotor, default parameters), "
            f"outcrop bench response --px4, {time.strftime('%Y-%m-%d')}\n"
            f"set points every {TICK_S:g} s in OFFBOARD after take-off to {TAKEOFF_M:g} m; "
            f"telemetry asked for at {TELEMETRY_HZ:g} Hz"
        )
        write_trace(out_dir / f"{script.name}.csv", rows, comment)
        print(f"recorded {script.name}: {len(rows)} rows")


def run_response_bench(out_dir: Path, build_dir: Path | None, traces_dir: Path | None) -> int:
    """Record PX4's traces (``build_dir``) or compare the embedded simulator with them;
    returns the exit code (1 when a target is missed)."""
    if build_dir is not None:
        problem = check_build(build_dir)
        if problem is not None:
            raise ValueError(problem)
        record_px4_response(build_dir, out_dir)
        traces_dir = out_dir
    traces_dir = traces_dir or TRACES_DIR
    paths = [traces_dir / f"{script.name}.csv" for script in SCRIPTS]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise ValueError(f"no PX4 trace {', '.join(missing)} in {traces_dir}")
    print(f"{'script':18s} {'rms m':>7s} {'max m':>7s} {'yaw rms°':>8s} {'yaw max°':>8s}")
    worst_rms = worst_max = 0.0
    for path in paths:
        errors = trace_errors(read_trace(path))
        worst_rms, worst_max = max(worst_rms, errors["rms_m"]), max(worst_max, errors["max_m"])
        print(
            f"{path.stem:18s} {errors['rms_m']:7.3f} {errors['max_m']:7.3f} "
            f"{errors['yaw_rms_deg']:8.1f} {errors['yaw_max_deg']:8.1f}"
        )
    ok = worst_rms <= RMS_TARGET_M and worst_max <= MAX_TARGET_M
    print(
        f"embedded simulator against PX4 SITL: worst RMS {worst_rms:.3f} m, worst max "
        f"{worst_max:.3f} m (target RMS <= {RMS_TARGET_M} m, max <= {MAX_TARGET_M} m) "
        f"{'PASS' if ok else 'FAIL'}"
    )
    return 0 if ok else 1
