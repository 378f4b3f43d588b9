"""Wide sensors: never descend or climb steeply into space the camera has not seen.

A forward camera sees ±α about the horizontal (the RealSense D435: 29°).  The planner takes
unknown space for free (it has to, to explore), so close to a wall it plans paths that
descend more steeply than that: under a lintel, down toward a sill the camera never saw,
the vehicle lowers itself onto it.  So the path ahead is searched for a *blind point*: a
sample where the path descends more steeply than α − ``margin_deg`` and the vehicle's
underside (its radius below the path) is unknown in the map.  The vehicle stops short of
it and backs off, level, away from where the path goes on, until the end of the steep
stretch lies within α − ``margin_deg`` below the horizontal, looking at the blind point on
the way; the back-off goes through space seen free only (it looks the other way).  The
new plan from there runs shallower, through space the camera has seen.  A blind point is
looked at once (``memory_m``); one that cannot be looked at (no room to back off, or
looked at already) is flown at a crawl.

Climbs likewise, but judged by what the camera has looked at rather than by the map's free
voxels (``outcrop.flight.looked_at``): a steep climb whose top side (the vehicle's radius
above the path) the camera has not had in view — under an overhang it climbs toward, seen
from below at more than α — is a blind point too.  Above a forest's pillars the camera has
looked from afar (no reading there is open sky, and nothing stood in the way), so climbing
over them is no blind point: backing off before each such climb, judged by free voxels
(which open sky never becomes), doubled the time of a forest flight.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import Occupancy
from outcrop.planning.box_geometry import BoxGeometry

__all__ = ["BackOff", "BlindConfig", "BlindLook"]

_STEP_M = 0.1  # spacing of the back-off's shortening


@dataclass(frozen=True)
class BlindConfig:
    """When and how a wide sensor backs off to look at space a steep descent or climb runs
    into.

    Attributes
    ----------
    margin_deg : float
        A path steeper than the view's edge less this is steep [°].
    search_m : float
        Blind points are searched this far ahead along the path [m].
    stop_short_m : float
        The vehicle stops this far (along the path) short of a blind point [m].
    max_back_m : float
        The longest back-off [m].
    speed_m_s : float
        Speed of the back-off [m/s].
    memory_m : float
        A blind point within this distance of one looked at is not looked at again [m].
    """

    margin_deg: float = 9.0
    search_m: float = 3.0
    stop_short_m: float = 0.3
    max_back_m: float = 4.0
    speed_m_s: float = 0.5
    memory_m: float = 1.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class BackOff:
    """A level back-off from ``from_W`` to ``to_W``, looking at ``blind_W``."""

    from_W: NDArray[np.float64]
    to_W: NDArray[np.float64]
    blind_W: NDArray[np.float64]
    start_s: float
    speed_m_s: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.to_W - self.from_W))

    def point(self, now_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Set point [m] and velocity [m/s] at ``now_s``."""
        length = self.length_m
        u = (self.to_W - self.from_W) / max(length, 1e-9)
        s = min(self.speed_m_s * max(now_s - self.start_s, 0.0), length)
        v = self.speed_m_s if s < length else 0.0
        return self.from_W + s * u, v * u

    def is_done(self, now_s: float, position_W: NDArray[np.float64]) -> bool:
        run_s = self.length_m / self.speed_m_s
        arrived = float(np.linalg.norm(position_W - self.to_W)) < 0.15
        return now_s - self.start_s >= run_s and (arrived or now_s - self.start_s >= run_s + 3.0)


class BlindLook:
    """Finds the next blind point on a path and plans the back-off that looks at it.

    Parameters
    ----------
    occupancy : OccupancyMap
        The live map (a wide sensor's free voxels are what it has seen).
    is_looked_at : callable
        (N, 3) points → (N,) bool: has the camera had them in view (a climb's top side)?
    bounds_min_W, bounds_max_W : (3,) metres
        The geofence.
    radius_m : float
        The vehicle's radius [m].
    keep_m : float
        Distance the back-off keeps from mapped obstacles, centre to surface [m].
    half_vfov_rad : float
        Half the sensor's vertical field of view.
    config : BlindConfig
    """

    def __init__(
        self,
        occupancy: OccupancyMap,
        is_looked_at: Callable[[NDArray[np.float64]], NDArray[np.bool_]],
        bounds_min_W: NDArray[np.float64],
        bounds_max_W: NDArray[np.float64],
        radius_m: float,
        keep_m: float,
        half_vfov_rad: float,
        config: BlindConfig | None = None,
    ) -> None:
        self.config = cfg = config or BlindConfig()
        self.occupancy = occupancy
        self.is_looked_at = is_looked_at
        self.bounds_min_W, self.bounds_max_W = bounds_min_W, bounds_max_W
        self.radius_m, self.keep_m = radius_m, keep_m
        edge = half_vfov_rad - math.radians(cfg.margin_deg)
        if edge <= 0.0:
            raise ValueError("margin_deg must be less than half the vertical field of view")
        self.tan_steep = math.tan(edge)
        self.looked_W = np.zeros((0, 3))
        """Blind points looked at, (M, 3) [m]."""
        self.n_backoffs = 0

    def steep(self, tangents_W: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which directions (N, 3) descend or climb more steeply than the view allows."""
        horizontal = np.linalg.norm(tangents_W[:, :2], axis=1)
        return np.abs(tangents_W[:, 2]) > self.tan_steep * horizontal

    def find_blind(
        self, points_W: NDArray[np.float64], tangents_W: NDArray[np.float64]
    ) -> tuple[int, bool] | None:
        """The first of ``points_W`` (path samples ahead, in order, with the path's
        directions ``tangents_W``) that is a blind point: its index, and whether it was
        looked at before (then it is crawled through, not looked at again)."""
        if len(points_W) == 0:
            return None
        steep = self.steep(tangents_W)
        if not np.any(steep):
            return None
        up = tangents_W[:, 2] > 0.0
        lead = points_W + np.where(up, 1.0, -1.0)[:, None] * self.radius_m * np.eye(3)[2]
        inside = (lead[:, 2] > self.bounds_min_W[2]) & (lead[:, 2] < self.bounds_max_W[2])
        check = np.flatnonzero(steep & inside)
        if len(check) == 0:
            return None
        blind = np.zeros(len(check), dtype=bool)  # a descent's underside unknown in the map,
        down, climb = ~up[check], up[check]  # a climb's top side never in the camera's view
        blind[down] = self.occupancy.query(lead[check[down]]) == int(Occupancy.UNKNOWN)
        blind[climb] = ~self.is_looked_at(lead[check[climb]])
        if not np.any(blind):
            return None
        i = int(check[int(np.argmax(blind))])
        d = np.linalg.norm(self.looked_W - points_W[i], axis=1)
        return i, bool(len(d) and np.min(d) < self.config.memory_m)

    def plan_backoff(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        blind_W: NDArray[np.float64],
        end_W: NDArray[np.float64],
        toward_W: NDArray[np.float64],
        geometry: BoxGeometry,
    ) -> BackOff | None:
        """A level back-off from ``position_W``, horizontally away from ``toward_W`` (where
        the path goes on past the steep stretch), until ``end_W``, the end of the steep
        stretch, lies within the steep limit of the horizontal; shortened to what the map
        and the bounds leave room for (keeping ``keep_m`` from the map, or, from closer,
        coming no closer); None when there is too little room (the blind point
        ``blind_W`` is then remembered anyway: it is crawled through)."""
        cfg = self.config
        self.looked_W = np.vstack([self.looked_W, blind_W])
        away = position_W[:2] - toward_W[:2]
        norm = float(np.linalg.norm(away))
        if norm < 0.1:
            return None
        u = np.array([away[0] / norm, away[1] / norm, 0.0])
        need = abs(float(end_W[2] - position_W[2])) / self.tan_steep
        have = float(np.linalg.norm(end_W[:2] - position_W[:2]))
        back = min(need - have, cfg.max_back_m)
        lo, hi = self.bounds_min_W + self.keep_m, self.bounds_max_W - self.keep_m
        keep = min(self.keep_m, geometry.nearest_distance(position_W) - 0.01)  # no closer
        while back >= 2 * _STEP_M:
            target = position_W + back * u
            inside = bool(np.all(target >= lo) and np.all(target <= hi))
            leg = np.vstack([position_W, target])
            if (
                inside
                and np.all(geometry.segments_clear(leg, keep))
                and self._seen_free(position_W, u, back)
            ):
                self.n_backoffs += 1
                return BackOff(position_W.copy(), target, blind_W.copy(), now_s, cfg.speed_m_s)
            back -= _STEP_M
        return None

    def _seen_free(
        self, position_W: NDArray[np.float64], u: NDArray[np.float64], back: float
    ) -> bool:
        """Is the space the vehicle sweeps backing off ``back`` metres along ``u`` seen free?
        (It backs off looking the other way: behind a wall it has just passed, the wall's
        back face may never have been seen.)"""
        across = np.array([-u[1], u[0], 0.0])
        r = self.radius_m
        centres = position_W + np.arange(0.0, back + 1e-9, _STEP_M)[:, None] * u
        probes = np.vstack([centres + r * u, centres + r * across, centres - r * across])
        return bool(np.all(self.occupancy.query(probes) == int(Occupancy.FREE)))
