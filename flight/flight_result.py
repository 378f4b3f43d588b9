"""What a flight did: the summary ``outcrop fly --json`` writes (and ``flight.json`` in the
recording, ARCHITECTURE.md "flight summary"), and the measurements the benchmark reads."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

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
    latencies_s: list[float] = field(default_factory=list)
    plan_ms: list[float] = field(default_factory=list)
    legs_W: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    track_W: list[NDArray[np.float64]] = field(default_factory=list)

    def to_json(self) -> dict:
        return {
            "status": self.status,
            "reason": self.reason,
            "time_s": round(self.time_s, 2),
            "distance_m": round(self.distance_m, 2),
            "min_clearance_m": None
            if self.min_clearance_m is None
            else round(self.min_clearance_m, 3),
            "replans": self.replans,
            "fallbacks": self.fallbacks,
            "failsafes": self.failsafes,
            "recording": self.recording,
        }
