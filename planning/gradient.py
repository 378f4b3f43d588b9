"""Gradient descent on the artificial potential field: the thesis's baseline ("DG", eq. 29–32).

    x_{k+1} = x_k − α ∇J(x_k),      J(x) = w_g ‖x − x_goal‖² + U(x)

with U the sigmoid obstacle field (``outcrop.planning.field``), w_g [1/m²] the goal weight and α
[m² per field unit] the gain; a step is capped at ``max_step_m``.  Its known failures are
kept on purpose, it is the baseline the other planners must beat: it stops in local
minima where repulsion balances attraction (obstacles across the straight line), it does
not converge when the goal lies close to an obstacle, and it has no control of the
distance it keeps from obstacles.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from outcrop.planning.field import SigmoidField
from outcrop.planning.result import PlanResult, PlanStatus


@dataclass(frozen=True)
class GradientConfig:
    """Parameters of gradient descent.

    Attributes
    ----------
    alpha : float
        Gain α of the descent step [m² / field unit].
    goal_weight_per_m2 : float
        w_g, weight of the quadratic goal attraction [field units / m²].
    max_step_m : float
        Longest step [m].
    max_steps : int
        Step budget; exhausting it is TIMEOUT.
    goal_tolerance_m : float
        Converged when this close to the goal [m].
    stall_step_m : float
        A step shorter than this, far from the goal, is a LOCAL_MINIMUM [m].
    progress_window : int
        Steps without getting 0.05 m closer to the goal (oscillation) before LOCAL_MINIMUM.
    """

    alpha: float = 0.1
    goal_weight_per_m2: float = 0.05
    max_step_m: float = 0.3
    max_steps: int = 5000
    goal_tolerance_m: float = 0.1
    stall_step_m: float = 1e-3
    progress_window: int = 300

    def __post_init__(self) -> None:
        for name in (
            "alpha",
            "goal_weight_per_m2",
            "max_step_m",
            "goal_tolerance_m",
            "stall_step_m",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"GradientConfig.{name} must be finite and > 0, got {v!r}")
        for name in ("max_steps", "progress_window"):
            if getattr(self, name) < 1:
                raise ValueError(f"GradientConfig.{name} must be >= 1, got {getattr(self, name)}")


def plan_gradient(
    field: SigmoidField, start_W: ArrayLike, goal_W: ArrayLike, config: GradientConfig | None = None
) -> PlanResult:
    """Descend J from start; EXACT when within tolerance of the goal.

    Parameters
    ----------
    field : SigmoidField
    start_W, goal_W : array-like, shape (3,), metres, world ENU
    config : GradientConfig, optional

    Returns
    -------
    PlanResult
        EXACT (path ends at the goal), LOCAL_MINIMUM (stalled) or TIMEOUT.
    """
    cfg = config or GradientConfig()
    x = np.asarray(start_W, dtype=np.float64).reshape(3).copy()
    goal = np.asarray(goal_W, dtype=np.float64).reshape(3)
    t0 = time.perf_counter()
    path = [x.copy()]
    best, last_progress = float(np.linalg.norm(goal - x)), 0
    for k in range(cfg.max_steps):
        dist = float(np.linalg.norm(goal - x))
        if dist < best - 0.05:
            best, last_progress = dist, k
        if dist <= cfg.goal_tolerance_m:
            path.append(goal.copy())
            return PlanResult(
                PlanStatus.EXACT, "gradient", np.array(path), time_ms=_ms(t0), iterations=k
            )
        grad_j = 2.0 * cfg.goal_weight_per_m2 * (x - goal) + field.gradient(x)[0]
        delta = -cfg.alpha * grad_j
        length = float(np.linalg.norm(delta))
        if length > cfg.max_step_m:
            delta *= cfg.max_step_m / length
        if length < cfg.stall_step_m or k - last_progress > cfg.progress_window:
            reason = (
                f"local minimum {dist:.2f} m from the goal "
                f"(no progress over {k - last_progress} steps)"
            )
            return PlanResult(
                PlanStatus.LOCAL_MINIMUM, "gradient", np.array(path), reason, None, _ms(t0), k
            )
        x = x + delta
        path.append(x.copy())
    reason = (
        f"step budget of {cfg.max_steps} steps used up "
        f"{np.linalg.norm(goal - x):.2f} m from the goal"
    )
    return PlanResult(
        PlanStatus.TIMEOUT, "gradient", np.array(path), reason, None, _ms(t0), cfg.max_steps
    )


def _ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3
