"""The safe-zone planner of the thesis (§7.4.2.1, fig. 9), in 2-D and 3-D.

The safe zone is {x : U(x) < U_safe} of the sigmoid field (``planning.field``).  At each
step k the point x_k moves toward the goal; when that step would leave the safe zone it
slides along the zone's boundary instead: with n = ∇U / ‖∇U‖ it steps along a tangent t ⟂ n
and is projected back onto the level set U = U_safe by Newton steps on ln U.  Points thus
settle on the boundary and the path slides around obstacles at the chosen clearance.

Which way to slide is chosen once on contact and held (hysteresis), so the path does not
oscillate: the tangent component of the goal direction when it is clear, otherwise the
perpendicular (2-D: V90 = (−n_y, n_x); 3-D: also the vertical tangent) whose probe ahead
meets the lowest field.  While sliding, the goal-ward tangent is followed only when it
agrees with the held direction.  The thesis's step budget N_steps is kept, and being stuck
is detected: no progress toward the goal over a window of steps is LOCAL_MINIMUM.

In free space the planner strides farther than α: up to the distance to the nearest
dilated box minus the boundary offset (sphere tracing), capped at ``max_stride_m``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

from planning.field import SigmoidField, field_at, segment_clear
from planning.result import PlanResult, PlanStatus

_EXACT, _LOCAL_MINIMUM, _TIMEOUT = 0, 1, 2


@dataclass(frozen=True)
class SafeZoneConfig:
    """Parameters of the safe-zone planner.

    Attributes
    ----------
    step_m : float
        Step α along the boundary and near obstacles [m].
    max_stride_m : float
        Longest step in free space [m].
    max_steps : int
        Step budget N_steps; exhausting it is TIMEOUT.
    progress_window : int
        Steps without getting ``progress_m`` closer to the goal before LOCAL_MINIMUM.
    progress_m : float
        What counts as progress toward the goal [m].
    planar : bool
        2-D mode: the path stays at the start's altitude (the goal must share it).
    release_steps : int
        Free steps after which the held sliding side is forgotten.
    """

    step_m: float = 0.1
    max_stride_m: float = 2.0
    max_steps: int = 6000
    progress_window: int = 250
    progress_m: float = 0.05
    planar: bool = False
    release_steps: int = 20

    def __post_init__(self) -> None:
        for name in ("step_m", "max_stride_m", "progress_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SafeZoneConfig.{name} must be finite and > 0, got {v!r}")
        for name in ("max_steps", "progress_window", "release_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"SafeZoneConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.max_stride_m < self.step_m:
            raise ValueError("SafeZoneConfig.max_stride_m must be >= step_m")


def plan_safe_zone(
    field: SigmoidField,
    start_W: ArrayLike,
    goal_W: ArrayLike,
    goal_distance_m: float,
    config: SafeZoneConfig | None = None,
) -> PlanResult:
    """Slide from start to goal along the safe-zone boundary of ``field``.

    Parameters
    ----------
    field : SigmoidField
        Obstacle boxes dilated by vehicle radius + clearance − offset.
    start_W, goal_W : array-like, shape (3,), metres, world ENU
    goal_distance_m : float
        Centre distance to keep from the undilated boxes on the final approach to the
        goal, which may lie closer to an obstacle than the field's boundary [m].
    config : SafeZoneConfig, optional

    Returns
    -------
    PlanResult
        EXACT with the path ending at the goal, or LOCAL_MINIMUM / TIMEOUT with the path
        up to where it got stuck (its last point is where a fallback should start).
    """
    cfg = config or SafeZoneConfig()
    start = np.asarray(start_W, dtype=np.float64).reshape(3)
    goal = np.asarray(goal_W, dtype=np.float64).reshape(3)
    if cfg.planar and abs(goal[2] - start[2]) > 1e-9:
        raise ValueError(
            f"planar mode needs start and goal at one altitude, got {start[2]}, {goal[2]}"
        )
    t0 = time.perf_counter()
    out = np.empty((cfg.max_steps + 2, 3))
    n, code, steps = _run(
        start,
        goal,
        cfg.planar,
        cfg.step_m,
        cfg.max_stride_m,
        cfg.max_steps,
        cfg.progress_window,
        cfg.progress_m,
        cfg.release_steps,
        field.u_safe,
        field.config.offset_m,
        goal_distance_m,
        out,
        *field.params(),
    )
    time_ms = (time.perf_counter() - t0) * 1e3
    path = out[:n].copy()
    if code == _EXACT:
        return PlanResult(PlanStatus.EXACT, "safe-zone", path, time_ms=time_ms, iterations=steps)
    if code == _LOCAL_MINIMUM:
        reason = (
            f"no progress toward the goal over {cfg.progress_window} steps, "
            f"stuck {np.linalg.norm(goal - path[-1]):.2f} m from it"
        )
        return PlanResult(PlanStatus.LOCAL_MINIMUM, "safe-zone", path, reason, None, time_ms, steps)
    reason = f"step budget of {cfg.max_steps} steps used up"
    return PlanResult(PlanStatus.TIMEOUT, "safe-zone", path, reason, None, time_ms, steps)


@numba.njit(cache=True)
def _norm(x, y, z):  # pragma: no cover - compiled
    return math.sqrt(x * x + y * y + z * z)


@numba.njit(cache=True)
def _run(
    start,
    goal,
    planar,
    step,
    max_stride,
    max_steps,
    window,
    progress_m,
    release_steps,
    u_safe,
    offset,
    goal_distance,
    out,
    lo,
    hi,
    dil,
    origin,
    cell_m,
    dims,
    cell_start,
    cell_items,
    gamma,
    beta,
    radius,
):  # pragma: no cover - compiled
    prm = (lo, hi, dil, origin, cell_m, dims, cell_start, cell_items, gamma, beta, radius)
    x = start.copy()
    out[0] = x
    n = 1
    best = _norm(goal[0] - x[0], goal[1] - x[1], goal[2] - x[2])
    last_progress = 0
    held = np.zeros(3)
    has_side = False
    free_steps = 0
    in_contact = False
    log_u_target = math.log(u_safe * 0.98)
    for k in range(max_steps):
        tx, ty, tz = goal[0] - x[0], goal[1] - x[1], goal[2] - x[2]
        dist = _norm(tx, ty, tz)
        u0, gx, gy, gz, nearest = field_at(x[0], x[1], x[2], *prm)
        # final approach: the goal may sit closer to an obstacle than the field boundary
        if dist <= max(max_stride, 1.0) and segment_clear(
            x[0], x[1], x[2], goal[0], goal[1], goal[2], goal_distance, 0.02, *prm
        ):
            out[n] = goal
            return n + 1, 0, k
        gdx, gdy, gdz = tx / dist, ty / dist, tz / dist
        # leave the boundary only once the goal lies away from the obstacle (g · ∇U < 0):
        # stepping off it earlier would zig-zag between goal steps and slides
        if in_contact and (gdx * gx + gdy * gy + (0.0 if planar else gdz * gz)) < 0.0:
            in_contact = False
        # 1. a step toward the goal: a long stride in free space, else α
        stride = min(dist, max(step, min(max_stride, nearest - offset)))
        moved = False
        for attempt in range(0 if in_contact else 2):
            s = stride if attempt == 0 else min(step, dist)
            px, py, pz = x[0] + s * gdx, x[1] + s * gdy, x[2] + s * gdz
            u1, _, _, _, _ = field_at(px, py, pz, *prm)
            if u1 < u_safe:
                x[0], x[1], x[2] = px, py, pz
                moved = True
                break
            if s <= step:
                break
        if moved:
            free_steps += 1
            if free_steps >= release_steps:
                has_side = False
        else:
            # 2. slide along the boundary: tangent to the level set, side held
            in_contact = True
            free_steps = 0
            if planar:
                gz = 0.0
            gn = _norm(gx, gy, gz)
            if gn < 1e-12:  # flat field (deep inside a box): push along the goal direction
                nx, ny, nz = gdx, gdy, gdz
            else:
                nx, ny, nz = gx / gn, gy / gn, gz / gn
            dot = gdx * nx + gdy * ny + gdz * nz
            ttx, tty, ttz = gdx - dot * nx, gdy - dot * ny, gdz - dot * nz
            tn = _norm(ttx, tty, ttz)
            if has_side:
                dot = held[0] * nx + held[1] * ny + held[2] * nz
                hx, hy, hz = held[0] - dot * nx, held[1] - dot * ny, held[2] - dot * nz
                hn = _norm(hx, hy, hz)
                if hn < 1e-9:
                    has_side = False
                elif tn > 0.2 and (ttx * hx + tty * hy + ttz * hz) > 0:
                    hx, hy, hz = ttx / tn, tty / tn, ttz / tn
                else:
                    hx, hy, hz = hx / hn, hy / hn, hz / hn
            if not has_side:
                if tn > 0.3:
                    hx, hy, hz = ttx / tn, tty / tn, ttz / tn
                else:
                    hx, hy, hz = _choose_side(x, nx, ny, nz, goal, planar, prm)
                has_side = True
            held[0], held[1], held[2] = hx, hy, hz
            px, py, pz = x[0] + step * hx, x[1] + step * hy, x[2] + step * hz
            # Newton steps on ln U back onto the level set U = U_safe
            for _ in range(10):
                u1, qx, qy, qz, _ = field_at(px, py, pz, *prm)
                if u1 < u_safe:
                    break
                if planar:
                    qz = 0.0
                g2 = (qx * qx + qy * qy + qz * qz) / (u1 * u1)
                if g2 < 1e-18:
                    break
                phi = math.log(u1) - log_u_target
                px -= phi * qx / u1 / g2
                py -= phi * qy / u1 / g2
                pz -= phi * qz / u1 / g2
            x[0], x[1], x[2] = px, py, pz
        out[n] = x
        n += 1
        d = _norm(goal[0] - x[0], goal[1] - x[1], goal[2] - x[2])
        if d < best - progress_m:
            best = d
            last_progress = k
        elif k - last_progress > window:
            return n, 1, k + 1
    return n, 2, max_steps


@numba.njit(cache=True)
def _choose_side(x, nx, ny, nz, goal, planar, prm):  # pragma: no cover - compiled
    """Head-on contact: the perpendicular whose probe ahead meets the lowest field."""
    hn = math.sqrt(nx * nx + ny * ny)
    cands = np.zeros((4, 3))
    count = 0
    if hn > 1e-6:  # horizontal perpendiculars ±V90 = ±(−n_y, n_x, 0)
        cands[0, 0], cands[0, 1] = -ny / hn, nx / hn
        cands[1, 0], cands[1, 1] = ny / hn, -nx / hn
        count = 2
    if not planar:  # the vertical tangent, up and down
        vx, vy, vz = -nz * nx, -nz * ny, 1.0 - nz * nz
        vn = _norm(vx, vy, vz)
        if vn > 1e-6:
            for a, v in enumerate((vx / vn, vy / vn, vz / vn)):
                cands[count, a] = v
                cands[count + 1, a] = -v
            count += 2
    if count == 0:
        return 1.0, 0.0, 0.0
    best_i = 0
    best_cost = np.inf
    for i in range(count):
        cost = 0.0
        for probe in (1.0, 2.0, 4.0):
            u, _, _, _, _ = field_at(
                x[0] + probe * cands[i, 0],
                x[1] + probe * cands[i, 1],
                x[2] + probe * cands[i, 2],
                *prm,
            )
            cost += u
        px, py, pz = x[0] + cands[i, 0], x[1] + cands[i, 1], x[2] + cands[i, 2]
        cost += 1e-3 * _norm(goal[0] - px, goal[1] - py, goal[2] - pz)
        if cost < best_cost - 1e-12:
            best_cost = cost
            best_i = i
    return cands[best_i, 0], cands[best_i, 1], cands[best_i, 2]
