"""Moving independent points (thesis §7.4.3, fig. 17–18), both of its readings.

``independent`` (the text, fig. 17): way points start evenly on the segment start→goal;
every interior point inside the unsafe zone U ≥ U_safe moves along its own frozen
direction −∇U / ‖∇U‖ (taken where it started) in steps of α until it reaches the safe
zone.  Points do not interact, so the update is one vectorised step for all of them.

``ring`` (the algorithm listing, fig. 18): at each step a ring of N_s candidates at
distance r ahead of the vehicle — r along the heading and r across it, in the plane
perpendicular to the heading — plus the straight-ahead point are scored with

    J(x) = U(x) + w ‖x − x_goal‖²                          (thesis eq. 33)

and the vehicle moves to the cheapest (w ≈ 1e−5 … 1.4e−4 in the thesis).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning.field import SigmoidField
from outcrop.planning.result import PlanResult, PlanStatus

VARIANTS = ("ring", "independent")


@dataclass(frozen=True)
class MovingPointsConfig:
    """Parameters of the moving-points planners.

    Attributes
    ----------
    variant : str
        ``"ring"`` (candidate ring, the listing) or ``"independent"`` (segment points).
    spacing_m : float
        ``independent``: spacing of the points on the segment [m].
    step_m : float
        ``independent``: step α of a point along its direction [m].
    max_moves : int
        ``independent``: steps a point may take before it counts as stuck.
    ring_radius_m : float
        ``ring``: distance r of the candidates ahead and across [m].
    ring_points : int
        ``ring``: N_s, candidates on the ring.
    goal_weight_per_m2 : float
        ``ring``: w of eq. 33 [field units / m²].
    max_steps : int
        ``ring``: step budget.
    """

    variant: str = "ring"
    spacing_m: float = 0.25
    step_m: float = 0.05
    max_moves: int = 400
    ring_radius_m: float = 0.5
    ring_points: int = 8
    goal_weight_per_m2: float = 1e-4
    max_steps: int = 2000

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(
                f"MovingPointsConfig.variant must be one of {VARIANTS}, got {self.variant!r}"
            )
        for name in ("spacing_m", "step_m", "ring_radius_m", "goal_weight_per_m2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"MovingPointsConfig.{name} must be finite and > 0, got {v!r}")
        for name in ("max_moves", "ring_points", "max_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"MovingPointsConfig.{name} must be >= 1")


def plan_moving_points(
    field: SigmoidField,
    start_W: ArrayLike,
    goal_W: ArrayLike,
    config: MovingPointsConfig | None = None,
) -> PlanResult:
    """Plan with moving points; see the module docstring for the two variants.

    Parameters
    ----------
    field : SigmoidField
    start_W, goal_W : array-like, shape (3,), metres, world ENU
    config : MovingPointsConfig, optional

    Returns
    -------
    PlanResult
        ``independent``: EXACT when every point reached the safe zone, else LOCAL_MINIMUM.
        ``ring``: EXACT on reaching the goal, LOCAL_MINIMUM when it revisits a point
        (a cycle), TIMEOUT when the budget runs out.
    """
    cfg = config or MovingPointsConfig()
    start = np.asarray(start_W, dtype=np.float64).reshape(3)
    goal = np.asarray(goal_W, dtype=np.float64).reshape(3)
    t0 = time.perf_counter()
    if cfg.variant == "independent":
        status, path, reason, iters = _independent(field, start, goal, cfg)
    else:
        status, path, reason, iters = _ring(field, start, goal, cfg)
    time_ms = (time.perf_counter() - t0) * 1e3
    return PlanResult(status, f"moving-points-{cfg.variant}", path, reason, None, time_ms, iters)


def _independent(
    field: SigmoidField, start: NDArray, goal: NDArray, cfg: MovingPointsConfig
) -> tuple[PlanStatus, NDArray, str | None, int]:
    n = max(2, int(math.ceil(np.linalg.norm(goal - start) / cfg.spacing_m)) + 1)
    points = start + np.linspace(0.0, 1.0, n)[:, None] * (goal - start)
    u, grad = field.value_and_gradient(points[1:-1])
    norm = np.linalg.norm(grad, axis=1)
    # frozen direction: down the field; where it is flat (deep inside a box) sideways
    side = np.cross(goal - start, [0.0, 0.0, 1.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0, 0])
    direction = np.where(norm[:, None] > 1e-9, -grad / np.maximum(norm, 1e-12)[:, None], side)
    inner = points[1:-1]
    moving = u >= field.u_safe
    moves = 0
    while np.any(moving) and moves < cfg.max_moves:
        inner[moving] += cfg.step_m * direction[moving]
        moving[moving] = field.value(inner[moving]) >= field.u_safe
        moves += 1
    if np.any(moving):
        reason = f"{int(moving.sum())} points did not reach the safe zone in {cfg.max_moves} moves"
        return PlanStatus.LOCAL_MINIMUM, points, reason, moves
    return PlanStatus.EXACT, points, None, moves


def _ring(
    field: SigmoidField, start: NDArray, goal: NDArray, cfg: MovingPointsConfig
) -> tuple[PlanStatus, NDArray, str | None, int]:
    r = cfg.ring_radius_m
    theta = 2.0 * np.pi * np.arange(cfg.ring_points) / cfg.ring_points
    x = start.copy()
    path = [x.copy()]
    visited = {tuple(np.round(x / (0.5 * r)).astype(int))}
    for k in range(cfg.max_steps):
        to_goal = goal - x
        dist = float(np.linalg.norm(to_goal))
        if dist <= r:
            path.append(goal.copy())
            return PlanStatus.EXACT, np.array(path), None, k
        h = to_goal / dist
        u_axis = np.cross(h, [0.0, 0.0, 1.0])
        if np.linalg.norm(u_axis) < 1e-9:
            u_axis = np.array([1.0, 0.0, 0.0])
        u_axis /= np.linalg.norm(u_axis)
        v_axis = np.cross(h, u_axis)
        ring = x + r * h + r * (np.cos(theta)[:, None] * u_axis + np.sin(theta)[:, None] * v_axis)
        cands = np.vstack([x + r * h, ring])
        cost = field.value(cands) + cfg.goal_weight_per_m2 * np.sum((cands - goal) ** 2, axis=1)
        x = cands[int(np.argmin(cost))]
        path.append(x.copy())
        key = tuple(np.round(x / (0.5 * r)).astype(int))
        if key in visited and float(np.linalg.norm(goal - x)) >= dist:
            reason = f"cycle {float(np.linalg.norm(goal - x)):.2f} m from the goal"
            return PlanStatus.LOCAL_MINIMUM, np.array(path), reason, k + 1
        visited.add(key)
    reason = f"step budget of {cfg.max_steps} steps used up"
    return PlanStatus.TIMEOUT, np.array(path), reason, cfg.max_steps
