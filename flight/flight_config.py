"""How a flight is flown: rates, tolerances and time limits (:class:`FlightConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from outcrop.flight.supervisor import SupervisorConfig

__all__ = ["ON_INTERRUPT", "FlightConfig"]


ON_INTERRUPT = {
    "land": "braked and landed where it was",
    "rtl": "braked and handed over to PX4's return to launch",
    "hold": "braked; PX4 holds there",
}
"""What an interrupted flight may do (``FlightConfig.on_interrupt``), as its reason says."""


@dataclass(frozen=True)
class FlightConfig:
    """Timing and tolerances of a flight.

    Attributes
    ----------
    control_rate_hz : float
        Set points per second (PX4 needs more than 2; 20 is MAVSDK's own rate).
    goal_tolerance_m : float
        A waypoint is reached within this distance [m].
    health_timeout_s, land_timeout_s : float
        Longest waits for the vehicle [s].
    takeoff_timeout_s : float or None
        Longest wait for the take-off [s]; None: from the climb
        (:func:`~outcrop.flight.vehicle.takeoff_timeout_s`).
    timeout_s : float or None
        Longest mission time after take-off [s]; None: 30 s + 3 × (the legs' length +
        the bounds' horizontal diagonal, room to search for a way round) over the
        strategy's cruise speed.
    land_at_end : bool
        Land at the last waypoint (else hover there).
    on_interrupt : str
        What an interrupted flight (Ctrl-C, SIGTERM) does once it has braked: ``"land"``
        (where ``outcrop.flight.landing`` takes it: a column clear and seen all the way down),
        ``"rtl"`` (PX4's return to launch) or ``"hold"`` (PX4 holds there).
    settle_speed_m_s, settle_s : float
        The last waypoint is reached once the vehicle, within half ``goal_tolerance_m`` of
        it, is slower than ``settle_speed_m_s`` [m/s], or has been within half the
        tolerance for ``settle_s`` [s], or within the tolerance for twice that
        (``outcrop.flight.arrival``): it stops at the goal rather than passing it, and
        PX4's drifting estimate has time to come back to it.
    assist_gain_1_s, assist_limit_m_s : float
        The navigator's own position gain on top of PX4's, across the direction of motion
        [1/s], and the most it adds to the velocity feed-forward [m/s]
        (``outcrop.flight.position_assist``).
    drift_tau_s, drift_limit_m_s : float
        The estimate's drift (its position moving faster than its velocity says), low-passed
        over ``drift_tau_s`` [s] (0: not estimated) and fed forward against (across the
        motion; holding, all of it), up to ``drift_limit_m_s`` [m/s]
        (``outcrop.flight.position_assist``).
    """

    control_rate_hz: float = 20.0
    goal_tolerance_m: float = 0.5
    health_timeout_s: float = 30.0
    takeoff_timeout_s: float | None = None
    land_timeout_s: float = 60.0
    timeout_s: float | None = None
    land_at_end: bool = True
    on_interrupt: str = "land"
    settle_speed_m_s: float = 0.1
    settle_s: float = 3.0
    assist_gain_1_s: float = 1.5
    assist_limit_m_s: float = 0.5
    drift_tau_s: float = 1.0
    drift_limit_m_s: float = 0.8
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)

    def __post_init__(self) -> None:
        for name in ("assist_gain_1_s", "assist_limit_m_s", "drift_tau_s", "drift_limit_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if self.on_interrupt not in ON_INTERRUPT:
            raise ValueError(
                f"on_interrupt: expected {', '.join(ON_INTERRUPT)}, got {self.on_interrupt!r}"
            )

    def mission_time_s(
        self,
        start_W: ArrayLike,
        legs_W: ArrayLike,
        bounds_min_W: ArrayLike,
        bounds_max_W: ArrayLike,
        cruise_m_s: float,
    ) -> float:
        """The mission time of a flight from ``start_W`` along the waypoints ``legs_W``
        (N, 3) [s]: ``timeout_s``, or when it is None 30 s + 3 × (the legs' length + the
        bounds' horizontal diagonal) / the cruise speed.  The map is unknown at take-off,
        so a way round may have to be searched for, across as much as the bounds'
        horizontal extent."""
        if self.timeout_s is not None:
            return self.timeout_s
        points = np.vstack([np.asarray(start_W, dtype=float).reshape(1, 3), legs_W])
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        extent = np.asarray(bounds_max_W, dtype=float) - np.asarray(bounds_min_W, dtype=float)
        return 30.0 + 3.0 * (length + float(np.linalg.norm(extent[:2]))) / cruise_m_s
