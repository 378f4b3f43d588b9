"""The safety supervisor: decides, every control tick, whether the mission may go on.

Checks, in order of severity:

- low battery (below ``low_battery_fraction``) → return to launch (the mission ends);
- geofence: the vehicle outside the scene's bounds → brake, then land (the mission ends);
- the depth stream stale for more than ``depth_stale_s``, the planner without a safe
  path, or the map lagging (a frame took longer than ``map_lag_s`` to fuse) → brake to a
  stop (stopping distance from the current speed) and hold there; the mission resumes by
  itself once every check passes again.  A brake that lasts ``give_up_s`` ends the
  mission (land).

Every change of verdict is a :class:`SafetyEvent` with its cause, in ``events``; so is the
vehicle coming closer to mapped rock than the clearance floor (``TOO_CLOSE``; the navigator
pushes it away) and its getting clear again (``CLEAR``, once it keeps the floor plus
``clear_margin_m``), which change no verdict.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["SafetyEvent", "Supervisor", "SupervisorConfig", "Verdict"]


class Verdict(enum.Enum):
    OK = "OK"
    BRAKE = "BRAKE"
    LAND = "LAND"
    RTL = "RTL"


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of the supervisor, in physical units."""

    depth_stale_s: float = 0.5
    map_lag_s: float = 0.5
    low_battery_fraction: float = 0.2
    give_up_s: float = 20.0
    brake_decel_m_s2: float = 2.5
    clear_margin_m: float = 0.05


@dataclass(frozen=True)
class SafetyEvent:
    """A verdict change: when, what, why."""

    time_s: float
    kind: str
    cause: str

    def to_json(self) -> dict:
        return {"time_s": round(self.time_s, 3), "kind": self.kind, "cause": self.cause}


@dataclass
class Supervisor:
    """Tracks the checks of one flight; see the module docstring."""

    bounds_min_W: NDArray[np.float64]
    bounds_max_W: NDArray[np.float64]
    config: SupervisorConfig = field(default_factory=SupervisorConfig)
    floor_m: float = math.nan
    """The clearance floor [m]: closer to mapped rock is TOO_CLOSE (NaN: no such check)."""
    events: list[SafetyEvent] = field(default_factory=list)
    verdict: Verdict = Verdict.OK
    cause: str = ""
    brake_since_s: float | None = None
    stop_point_W: NDArray[np.float64] | None = None
    _key: str = ""
    too_close: bool = False

    def note_clearance(self, now_s: float, clearance_m: float, floor_m: float) -> None:
        """An event when the vehicle's clearance from mapped rock (beyond its radius, [m];
        NaN: unknown) falls below the floor ``floor_m``, and one when it is clear again."""
        if not math.isfinite(clearance_m):
            return
        if not self.too_close and clearance_m < floor_m:
            self.too_close = True
            self.events.append(SafetyEvent(
                now_s, "TOO_CLOSE",
                f"{max(clearance_m, 0.0):.2f} m from mapped rock, below the {floor_m:g} m "
                "clearance floor: pushing away",
            ))  # fmt: skip
        elif self.too_close and clearance_m >= floor_m + self.config.clear_margin_m:
            self.too_close = False
            self.events.append(
                SafetyEvent(now_s, "CLEAR", f"{clearance_m:.2f} m from mapped rock again")
            )

    def check(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        velocity_W: NDArray[np.float64],
        battery_fraction: float,
        last_frame_s: float,
        fuse_s: float,
        path_ok: bool,
        path_reason: str,
        mapped_clearance_m: float = math.nan,
    ) -> Verdict:
        """The verdict for this tick (and an event when the verdict or its reason changes,
        or when ``mapped_clearance_m``, the vehicle's clearance from mapped rock beyond its
        radius, crosses the floor: :meth:`note_clearance`)."""
        self.note_clearance(now_s, mapped_clearance_m, self.floor_m)
        verdict, key, cause = self._verdict(
            now_s, position_W, battery_fraction, last_frame_s, fuse_s, path_ok, path_reason
        )
        if verdict == Verdict.BRAKE:
            if self.brake_since_s is None:
                self.brake_since_s = now_s
                self.stop_point_W = self._stop_point(position_W, velocity_W)
            elif now_s - self.brake_since_s > self.config.give_up_s:
                verdict, key = Verdict.LAND, "give up"
                cause = f"braked for {self.config.give_up_s:g} s: {cause}"
        else:
            self.brake_since_s = None
            self.stop_point_W = None
        if (verdict, key) != (self.verdict, self._key):
            if verdict == Verdict.OK:
                self.events.append(
                    SafetyEvent(now_s, "RESUME", f"healthy again after: {self.cause}")
                )
            else:
                self.events.append(SafetyEvent(now_s, verdict.value, cause))
        self.verdict, self._key, self.cause = verdict, key, cause or self.cause
        return verdict

    def _verdict(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        battery_fraction: float,
        last_frame_s: float,
        fuse_s: float,
        path_ok: bool,
        path_reason: str,
    ) -> tuple[Verdict, str, str]:
        """(verdict, a stable key of its reason, the reason in words) of the checks now."""
        cfg = self.config
        stale = now_s - last_frame_s
        low = cfg.low_battery_fraction
        if math.isfinite(battery_fraction) and battery_fraction < low:
            return Verdict.RTL, "battery", f"battery {battery_fraction:.0%} below {low:.0%}"
        if np.any(position_W < self.bounds_min_W) or np.any(position_W > self.bounds_max_W):
            where = np.round(position_W, 2).tolist()
            return Verdict.LAND, "geofence", f"geofence: {where} is outside the scene's bounds"
        if stale > cfg.depth_stale_s:
            return Verdict.BRAKE, "depth", f"depth stale for {stale:.2f} s"
        if fuse_s > cfg.map_lag_s:
            return Verdict.BRAKE, "map", f"map lagging: the last frame took {fuse_s:.2f} s"
        if not path_ok:
            return Verdict.BRAKE, "path", f"no safe path: {path_reason}"
        return Verdict.OK, "", ""

    def _stop_point(
        self, position_W: NDArray[np.float64], velocity_W: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Where the vehicle comes to rest braking at ``brake_decel_m_s2`` from now."""
        speed = float(np.linalg.norm(velocity_W))
        if speed < 1e-3:
            return position_W.copy()
        return position_W + velocity_W * (speed / (2.0 * self.config.brake_decel_m_s2))
