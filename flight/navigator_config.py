"""How the vehicle maps, plans and follows: the navigator's parameters, in physical units."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["NavigatorConfig"]


@dataclass(frozen=True)
class NavigatorConfig:
    """How the vehicle maps, plans and follows, in physical units.

    Attributes
    ----------
    cruise_speed_m_s : float
        Speed along the path where nothing limits it [m/s].
    vehicle_radius_m, clearance_m : float
        Vehicle size and the distance to keep from every obstacle surface beyond it [m].
    map_resolution_m : float
        OctoMap voxel edge [m].
    accel_m_s2 : float
        Acceleration and braking the reference assumes [m/s²] (below the vehicle's limit).
    lateral_accel_m_s2 : float
        Lateral acceleration allowed in turns [m/s²].
    lead_m : float
        How far the reference may run ahead of the vehicle's projection on the path [m].
    min_replan_interval_s, refresh_s : float
        Shortest time between two plans (unless blocked), longest time without a plan [s].
    switch_gain : float
        Narrow sensors only: a refresh (not a blocked path) switches to the new path only
        if it is shorter than the rest of the current one by this fraction.  Switching
        between ways round an obstacle about as long as each other makes a vehicle that
        crawls into what it has not seen dither; a wide sensor sees the corridor, and takes
        the newest plan, which also keeps re-centring the path on what it maps.
    local_radius_m : float
        Boxes within this distance of the vehicle are planned around [m].
    stop_margin_m : float
        Distance short of the sensor's range at which the vehicle must be able to stop [m].
    narrow_fov_deg, narrow_speed_m_s, narrow_extra_clearance_m : float
        A sensor whose horizontal field of view is below ``narrow_fov_deg`` (the Evo 64px:
        15°) sees too little of the corridor ahead: the vehicle flies at most
        ``narrow_speed_m_s``, plans with ``narrow_extra_clearance_m`` more clearance (it
        sees obstacles late, and partly), goes around obstacles before it tries over or
        under (it barely sees above and below), and sweeps its yaw to widen what it sees.
    scan_amplitude_deg, scan_period_s : float
        That sweep: yaw = heading + amplitude · sin(2π t / period) (narrow sensors only).
    look_ahead_m, crawl_speed_m_s : float
        Narrow sensors only: the path up to ``look_ahead_m`` ahead must have been seen
        free for the vehicle to fly faster than it can stop before the first unseen point
        of it (never slower than ``crawl_speed_m_s``); the sensor turns to that point.
    unseen_pad_m : float
        Narrow sensors only: a mapped obstacle is planned as going on this far up (down)
        where the sensor has not looked above (below) it (``outcrop.mapping.unseen_pad``) [m].
    shadow_pad_m : float
        Narrow sensors only: and this far behind a side hidden from the vehicle, where the
        sensor has not looked beyond it (rock goes on behind what was seen of it) [m].
    around_checks : int
        Narrow sensors only: the OMPL budget (validity checks, one run) of the try at
        going around; a way round that is not found that cheaply (a wall across the whole
        bounds) gives way to a plan over or under.  Also the budget of a plan at a
        clearance above the floor (``outcrop.flight.replan``).
    min_clearance_m : float
        The clearance floor [m]: where no path keeps ``clearance_m`` (a narrow opening, a
        goal at a photo stand-off) paths are planned with less, down to this, and flown at
        ``low_clearance_speed_m_s`` where they pass closer than ``clearance_m``; where no
        path keeps even this, the goal is unreachable.  0 ≤ floor ≤ ``clearance_m``.
    low_clearance_speed_m_s : float
        Speed where the path passes closer to the map than ``clearance_m`` [m/s].
    tracking_margin_m : float
        Paths are planned with this much more clearance than they are said to keep (the
        floor excepted): PX4 tracks a path within 0.1–0.3 m, and a planner's path grazes
        its clearance wherever it turns round an obstacle [m].  Where the wanted
        clearance plus the margin fits nowhere, the path keeps less, down to the floor
        (``outcrop.flight.replan``).  A narrow sensor's ``narrow_extra_clearance_m`` is the
        same kind of allowance: the larger of the two is planned with.  0: no margin.
    plan_deadline_s : float
        A plan not done this long after it was started is abandoned [s].
    unreachable_after_s : float
        The goal is unreachable once no plan has kept the floor for this long [s].
    pace_planning : bool
        In lock-step (simulated mission time), run each plan in the planning process and
        let it take as much simulated time as it took wall-clock time (True, what the
        benchmark flies), or run it inline in the tick that starts it, taking no simulated
        time (False: the flight is reproducible bit for bit whatever the machine's load,
        what the tests fly).  In real time plans always run beside the tick.
    """

    cruise_speed_m_s: float = 2.0
    vehicle_radius_m: float = 0.35
    clearance_m: float = 0.5
    map_resolution_m: float = 0.2
    accel_m_s2: float = 2.0
    lateral_accel_m_s2: float = 1.5
    lead_m: float = 1.0
    min_replan_interval_s: float = 0.1
    refresh_s: float = 1.0
    switch_gain: float = 0.05
    local_radius_m: float = 15.0
    stop_margin_m: float = 1.5
    narrow_fov_deg: float = 30.0
    narrow_speed_m_s: float = 1.0
    narrow_extra_clearance_m: float = 0.15
    scan_amplitude_deg: float = 40.0
    scan_period_s: float = 3.0
    look_ahead_m: float = 3.0
    crawl_speed_m_s: float = 0.25
    unseen_pad_m: float = 0.4
    shadow_pad_m: float = 1.0
    around_checks: int = 3000
    min_clearance_m: float = 0.2
    low_clearance_speed_m_s: float = 0.5
    tracking_margin_m: float = 0.15
    plan_deadline_s: float = 1.0
    unreachable_after_s: float = 8.0
    pace_planning: bool = True

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if name in ("min_clearance_m", "tracking_margin_m", "pace_planning"):
                continue
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        margin = self.tracking_margin_m
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"tracking_margin_m must be finite and >= 0, got {margin!r}")
        floor = self.min_clearance_m
        if not (math.isfinite(floor) and 0.0 <= floor <= self.clearance_m):
            raise ValueError(
                f"min_clearance_m must be between 0 and clearance_m ({self.clearance_m:g}), "
                f"got {floor!r}"
            )
