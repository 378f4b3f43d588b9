"""What a flight did: the summary ``outcrop fly --json`` writes (and ``flight.json`` in the
recording, ARCHITECTURE.md "flight summary"), and the measurements the benchmark reads."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.vehicle import GeodeticPoint

__all__ = ["FlightResult"]


@dataclass
class FlightResult:
    """What happened: the summary of ``outcrop fly`` (``to_json``) and the measurements."""

    status: str
    reason: str | None
    time_s: float = 0.0
    distance_m: float = 0.0
    min_clearance_m: float | None = None
    replans: int = 0
    fallbacks: int = 0
    failsafes: list[dict] = field(default_factory=list)
    recording: str | None = None
    goal_error_m: float | None = None
    clearance_m: float | None = None
    clearance_floor_m: float | None = None
    time_below_clearance_s: float = 0.0
    low_clearance_legs: int = 0
    abandoned_plans: int = 0
    latencies_s: list[float] = field(default_factory=list)
    plan_ms: list[float] = field(default_factory=list)
    tick_ms: list[float] = field(default_factory=list)
    """Wall-clock work of each control tick (read telemetry, fuse, decide, send) [ms]: not
    the depth source's capture (a simulated sensor's rendering; a live sensor's frames
    arrive from its driver) nor lock-step's waits for the planner."""
    tick_period_ms: list[float] = field(default_factory=list)
    """Wall-clock time between set points [ms] (real-time flights only)."""
    depth: dict | None = None
    """A live sensor's counts (``LiveDepth.counts``); None for a simulated one."""
    legs_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    home_W: NDArray[np.float64] | None = None
    """PX4's home in world ENU [m]; None until the vehicle reported it."""
    home_geodetic: GeodeticPoint | None = None
    """PX4's home on the globe; None until the vehicle reported it."""
    track_W: list[NDArray[np.float64]] = field(default_factory=list)
    track_clearance_m: list[float] = field(default_factory=list)
    """The clearance the path flown at each tick was planned with [m] (NaN: none)."""
    track_true_clearance_m: list[float] = field(default_factory=list)
    """The clearance at each tick: the world's (simulated) or the final map's [m]."""

    def record_clearance(
        self, clearance_m: NDArray[np.float64], wanted_m: float, dt_s: float
    ) -> None:
        """The clearance at every tick of the track (``dt_s`` apart) [m]: its smallest, and
        the time spent below ``wanted_m`` (by more than 1 cm)."""
        self.track_true_clearance_m = clearance_m.tolist()
        d = float(np.min(clearance_m))
        self.min_clearance_m = d if math.isfinite(d) else None  # nothing to be near
        self.time_below_clearance_s = float(np.count_nonzero(clearance_m < wanted_m - 0.01)) * dt_s

    def to_json(self) -> dict:
        return {
            "status": self.status,
            "reason": self.reason,
            "time_s": round(self.time_s, 2),
            "distance_m": round(self.distance_m, 2),
            "min_clearance_m": _round(self.min_clearance_m, 3),
            "replans": self.replans,
            "fallbacks": self.fallbacks,
            "failsafes": self.failsafes,
            "recording": self.recording,
            "goal_error_m": _round(self.goal_error_m, 3),
            "clearance_m": _round(self.clearance_m, 3),
            "clearance_floor_m": _round(self.clearance_floor_m, 3),
            "time_below_clearance_s": round(self.time_below_clearance_s, 2),
            "low_clearance_legs": self.low_clearance_legs,
            "abandoned_plans": self.abandoned_plans,
            "tick_ms": _spread(self.tick_ms),
            "tick_period_ms": _spread(self.tick_period_ms),
            "depth": self.depth,
        }


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


def _spread(values_ms: list[float]) -> dict | None:
    """Median, 99th percentile and largest of some durations [ms]; None if there are none."""
    if not values_ms:
        return None
    v = np.asarray(values_ms)
    return {
        "p50": round(float(np.median(v)), 2),
        "p99": round(float(np.percentile(v, 99)), 2),
        "max": round(float(v.max()), 2),
    }
