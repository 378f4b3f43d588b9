"""Typed planner outcomes (STYLE.md §5): a status with a reason, never ``None`` or a bool."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


class PlanStatus(enum.Enum):
    """Outcome of a planning query; only ``EXACT`` means the goal was reached."""

    EXACT = "EXACT"
    APPROXIMATE = "APPROXIMATE"
    LOCAL_MINIMUM = "LOCAL_MINIMUM"
    TIMEOUT = "TIMEOUT"
    START_IN_COLLISION = "START_IN_COLLISION"
    GOAL_IN_COLLISION = "GOAL_IN_COLLISION"
    INVALID_SCENE = "INVALID_SCENE"


@dataclass(frozen=True)
class PlanResult:
    """What one planner returned.

    Attributes
    ----------
    status : PlanStatus
    planner : str
        Name of the planner that produced the result (``"safe-zone"``, ``"rrt-connect"``, ...).
    path_W : (N, 3) float64, metres, world ENU
        Way points from the start; ends at the goal only when ``status`` is EXACT.
        Empty (shape (0, 3)) when no path was produced.
    reason : str or None
        One line saying why the status is not EXACT (None when EXACT).
    fallback : str or None
        What the default planner fell back to: ``"grid"`` (the clearance grid) or the OMPL
        planner; None when the safe-zone planner alone found the path.
    time_ms : float
        Wall-clock planning time [ms].
    iterations : int
        Planner steps (gradient / safe-zone steps, OMPL validity checks, ...).
    """

    status: PlanStatus
    planner: str
    path_W: NDArray[np.float64]
    reason: str | None = None
    fallback: str | None = None
    time_ms: float = 0.0
    iterations: int = 0

    @property
    def is_exact(self) -> bool:
        """True when the path reaches the goal."""
        return self.status is PlanStatus.EXACT
