"""The safe-zone planner of the thesis (§7.4.2.1, fig. 9), in 2-D and 3-D.

The safe zone is {x : U(x) < U_safe} of the sigmoid field (``outcrop.planning.field``).  At each
step k the point x_k moves toward the goal; when that step would leave the safe zone it
slides along the zone's boundary instead: with n = ∇U / ‖∇U‖ it steps along a tangent t ⟂ n
and is projected back onto the level set U = U_safe by Newton steps on ln U.  Points thus
settle on the boundary and the path slides around obstacles at the chosen clearance.

Which way to slide is chosen once on contact and held (hysteresis), so the path does not
oscillate: the tangent component of the goal direction when it is clear, otherwise the
perpendicular (2-D: V90 = (−n_y, n_x); 3-D: also the vertical tangent) whose probe ahead
meets the lowest field.  While sliding, the goal-ward tangent is followed only when it
agrees with the held direction.  The thesis's step budget N_steps is kept (TIMEOUT), and
being stuck is detected as LOCAL_MINIMUM: no progress toward the goal over a window of
steps, or oscillating in place (back where it was a few dozen steps before).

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

from outcrop.planning.field import SigmoidField, field_at, segment_clear
from outcrop.planning.result import PlanResult, PlanStatus

_EXACT, _NO_PROGRESS, _TIMEOUT, _OSCILLATING = 0, 1, 2, 3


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
    oscillation_window : int
        Steps after which being back within 2 α of the same place is LOCAL_MINIMUM.
    planar : bool
        2-D mode: the path stays at the start's altitude (the goal must share it).
    release_steps : int
        Free steps after which the held sliding side is forgotten.
    side_horizon : int
        Steps each candidate side is slid ahead on a fresh contact to choose between them.
    """

    step_m: float = 0.15
    max_stride_m: float = 2.0
    max_steps: int = 6000
    progress_window: int = 250
    progress_m: float = 0.05
    oscillation_window: int = 40
    planar: bool = False
    release_steps: int = 20
    side_horizon: int = 12

    def __post_init__(self) -> None:
        for name in ("step_m", "max_stride_m", "progress_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SafeZoneConfig.{name} must be finite and > 0, got {v!r}")
        for name in (
            "max_steps",
            "progress_window",
            "oscillation_window",
            "release_steps",
            "side_horizon",
        ):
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
        cfg.oscillation_window,
        cfg.release_steps,
        cfg.side_horizon,
        field.u_safe,
        field.config.offset_m,
        goal_distance_m,
        out,
        field.params(),
    )
    time_ms = (time.perf_counter() - t0) * 1e3
    path = out[:n].copy()
    if code == _EXACT:
        return PlanResult(PlanStatus.EXACT, "safe-zone", path, time_ms=time_ms, iterations=steps)
    if code == _OSCILLATING:
        reason = (
            f"oscillating in place {np.linalg.norm(goal - path[-1]):.2f} m from the goal "
            f"(back within {2 * cfg.step_m:g} m of where it was {cfg.oscillation_window} steps ago)"
        )
        return PlanResult(PlanStatus.LOCAL_MINIMUM, "safe-zone", path, reason, None, time_ms, steps)
    if code == _NO_PROGRESS:
        reason = (
            f"no progress toward the goal over {cfg.progress_window} steps, "
            f"stuck {np.linalg.norm(goal - path[-1]):.2f} m from it"
        )
        return PlanResult(PlanStatus.LOCAL_MINIMUM, "safe-zone", path, reason, None, time_ms, steps)
    reason = f"step budget of {cfg.max_steps} steps used up"
    return PlanResult(PlanStatus.TIMEOUT, "safe-zone", path, reason, None, time_ms, steps)


@numba.njit(cache=True, nogil=True)
def _norm(x, y, z):  # pragma: no cover - compiled
    return math.sqrt(x * x + y * y + z * z)


@numba.njit(cache=True, nogil=True)
def _run(
    start, goal, planar, step, max_stride, max_steps, window, progress_m, osc_window,
    release_steps, horizon, u_safe, offset, goal_distance, out, prm,
):  # fmt: skip  # pragma: no cover - compiled
    x = start.copy()
    out[0] = x
    n = 1
    best = _norm(goal[0] - x[0], goal[1] - x[1], goal[2] - x[2])
    last_progress = 0
    held = np.zeros(3)
    has_side = False
    free_steps = 0
    in_contact = False
    for k in range(max_steps):
        tx, ty, tz = goal[0] - x[0], goal[1] - x[1], goal[2] - x[2]
        dist = _norm(tx, ty, tz)
        _, gx, gy, gz, nearest = field_at(x[0], x[1], x[2], prm)
        # final approach: the goal may sit closer to an obstacle than the field boundary
        if dist <= max(max_stride, 1.0) and segment_clear(
            x[0], x[1], x[2], goal[0], goal[1], goal[2], goal_distance, 0.02, prm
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
            u1, _, _, _, _ = field_at(px, py, pz, prm)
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
            # 2. slide along the boundary on the held side
            in_contact = True
            free_steps = 0
            if not has_side:
                held[:] = _choose_side(x, gx, gy, gz, goal, planar, step, u_safe, horizon, prm)
                has_side = True
            px, py, pz, hx, hy, hz = _slide(
                x[0], x[1], x[2], gx, gy, gz, held[0], held[1], held[2], gdx, gdy, gdz,
                planar, step, u_safe, prm,
            )  # fmt: skip
            x[0], x[1], x[2] = px, py, pz
            held[0], held[1], held[2] = hx, hy, hz
        out[n] = x
        n += 1
        d = _norm(goal[0] - x[0], goal[1] - x[1], goal[2] - x[2])
        if d < best - progress_m:
            best = d
            last_progress = k
        elif k - last_progress > window:
            return n, 1, k + 1
        if n > osc_window:  # oscillating in place: back where it was osc_window steps ago
            back = out[n - 1 - osc_window]
            if _norm(x[0] - back[0], x[1] - back[1], x[2] - back[2]) < 2.0 * step:
                return n, 3, k + 1
    return n, 2, max_steps


@numba.njit(cache=True, nogil=True)
def _slide(
    x, y, z, gx, gy, gz, hx, hy, hz, gdx, gdy, gdz, planar, step, u_safe, prm
):  # pragma: no cover - compiled
    """One step α along the boundary from (x, y, z), where ∇U = (gx, gy, gz).

    The held direction h is projected on the tangent plane; the goal-ward tangent replaces
    it when the two agree.  The new point is pulled back onto U = U_safe by Newton steps on
    ln U.  Returns the new point and the new held direction.
    """
    if planar:
        gz = 0.0
    gn = _norm(gx, gy, gz)
    if gn < 1e-12:  # flat field (deep inside a box): no tangent plane, keep the direction
        nx, ny, nz = 0.0, 0.0, 0.0
    else:
        nx, ny, nz = gx / gn, gy / gn, gz / gn
    dot = gdx * nx + gdy * ny + gdz * nz
    tx, ty, tz = gdx - dot * nx, gdy - dot * ny, gdz - dot * nz
    tn = _norm(tx, ty, tz)
    dot = hx * nx + hy * ny + hz * nz
    hx, hy, hz = hx - dot * nx, hy - dot * ny, hz - dot * nz
    hn = _norm(hx, hy, hz)
    if tn > 0.2 and (tx * hx + ty * hy + tz * hz) > 0.0:
        hx, hy, hz = tx / tn, ty / tn, tz / tn
    elif hn > 1e-9:
        hx, hy, hz = hx / hn, hy / hn, hz / hn
    elif tn > 1e-9:
        hx, hy, hz = tx / tn, ty / tn, tz / tn
    px, py, pz = x + step * hx, y + step * hy, z + step * hz
    log_target = math.log(u_safe * 0.98)
    for _ in range(10):
        u1, qx, qy, qz, _ = field_at(px, py, pz, prm)
        if u1 < u_safe:
            break
        if planar:
            qz = 0.0
        g2 = (qx * qx + qy * qy + qz * qz) / (u1 * u1)
        if g2 < 1e-18:
            break
        phi = math.log(u1) - log_target
        px -= phi * qx / u1 / g2
        py -= phi * qy / u1 / g2
        pz -= phi * qz / u1 / g2
    return px, py, pz, hx, hy, hz


@numba.njit(cache=True, nogil=True)
def _choose_side(x, gx, gy, gz, goal, planar, step, u_safe, horizon, prm):  # pragma: no cover
    """The sliding direction for a fresh contact, by looking ahead.

    Candidates: the goal-ward tangent and its opposite (and, in 3-D, the two tangents
    across them); head-on, the horizontal perpendiculars ±V90 = ±(−n_y, n_x, 0) and, in
    3-D, the vertical tangent up and down.  Each is slid for up to ``horizon`` steps, until
    the goal lies away from the obstacle; the one with the least distance slid plus
    straight-line distance left to the goal wins (ties: the first).
    """
    if planar:
        gz = 0.0
    gn = max(_norm(gx, gy, gz), 1e-12)
    nx, ny, nz = gx / gn, gy / gn, gz / gn
    dx, dy, dz = goal[0] - x[0], goal[1] - x[1], goal[2] - x[2]
    dn = max(_norm(dx, dy, dz), 1e-12)
    dx, dy, dz = dx / dn, dy / dn, dz / dn
    dot = dx * nx + dy * ny + dz * nz
    tx, ty, tz = dx - dot * nx, dy - dot * ny, dz - dot * nz
    tn = _norm(tx, ty, tz)
    cands = np.zeros((4, 3))
    count = 0
    if tn > 0.05:
        tx, ty, tz = tx / tn, ty / tn, tz / tn
        cands[0, 0], cands[0, 1], cands[0, 2] = tx, ty, tz
        cands[1, 0], cands[1, 1], cands[1, 2] = -tx, -ty, -tz
        count = 2
        if not planar:  # across: n × t
            bx, by, bz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
            bn = _norm(bx, by, bz)
            if bn > 1e-6:
                cands[2, 0], cands[2, 1], cands[2, 2] = bx / bn, by / bn, bz / bn
                cands[3, 0], cands[3, 1], cands[3, 2] = -bx / bn, -by / bn, -bz / bn
                count = 4
    else:
        hn = math.sqrt(nx * nx + ny * ny)
        if hn > 1e-6:
            cands[0, 0], cands[0, 1] = -ny / hn, nx / hn
            cands[1, 0], cands[1, 1] = ny / hn, -nx / hn
            count = 2
        if not planar:
            vx, vy, vz = -nz * nx, -nz * ny, 1.0 - nz * nz
            vn = _norm(vx, vy, vz)
            if vn > 1e-6:
                cands[count, 0], cands[count, 1], cands[count, 2] = vx / vn, vy / vn, vz / vn
                cands[count + 1, 0] = -vx / vn
                cands[count + 1, 1] = -vy / vn
                cands[count + 1, 2] = -vz / vn
                count += 2
    if count == 0:
        return np.array([1.0, 0.0, 0.0])
    best_i = 0
    best_score = np.inf
    for i in range(count):
        px, py, pz = x[0], x[1], x[2]
        hx, hy, hz = cands[i, 0], cands[i, 1], cands[i, 2]
        qx, qy, qz = gx, gy, gz
        slid = 0.0
        for j in range(horizon):
            if j > 0:
                _, qx, qy, qz, _ = field_at(px, py, pz, prm)
            ex, ey, ez = goal[0] - px, goal[1] - py, goal[2] - pz
            en = max(_norm(ex, ey, ez), 1e-12)
            ex, ey, ez = ex / en, ey / en, ez / en
            if j > 0 and (ex * qx + ey * qy + (0.0 if planar else ez * qz)) < 0.0:
                break  # released: from here the goal lies away from the obstacle
            px, py, pz, hx, hy, hz = _slide(
                px, py, pz, qx, qy, qz, hx, hy, hz, ex, ey, ez, planar, step, u_safe, prm
            )
            slid += step
        score = slid + _norm(goal[0] - px, goal[1] - py, goal[2] - pz)
        if score < best_score - 1e-9:
            best_score = score
            best_i = i
    return cands[best_i].copy()
