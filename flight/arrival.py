"""When the vehicle has arrived at its last waypoint.

Within half the goal tolerance and slower than the settle speed, it has stopped there.
PX4's drifting estimate can keep a holding vehicle moving: within half the tolerance for
``settle_s`` counts as arrived too, and so does anywhere within the tolerance for twice
that (where the hold cannot come nearer, e.g. a stand-off beside rock; the summary's
``goal_error_m`` says how near it came).  A timer restarts whenever the vehicle leaves its
distance, so passing the goal at speed never counts.
"""

from __future__ import annotations

__all__ = ["Arrival"]


class Arrival:
    """Arrival at the last waypoint, from the distance to it and the speed, tick by tick.

    Parameters
    ----------
    tolerance_m : float
        The goal tolerance [m].
    settle_speed_m_s, settle_s : float
        Slower than this within half the tolerance has stopped [m/s]; the time of the
        timed rules [s].
    """

    def __init__(self, tolerance_m: float, settle_speed_m_s: float, settle_s: float) -> None:
        self.tolerance_m = tolerance_m
        self.settle_speed_m_s = settle_speed_m_s
        self.settle_s = settle_s
        self._within_since: float | None = None
        self._near_since: float | None = None

    def reset(self) -> None:
        """A new waypoint: the timers start again."""
        self._within_since = self._near_since = None

    def update(self, now_s: float, distance_m: float, speed_m_s: float) -> bool:
        """Whether the vehicle, ``distance_m`` from the waypoint at ``speed_m_s``, has
        arrived at ``now_s`` [s]."""
        within = distance_m < self.tolerance_m
        near = distance_m < 0.5 * self.tolerance_m
        if not within:
            self._within_since = None
        elif self._within_since is None:
            self._within_since = now_s
        if not near:
            self._near_since = None
        elif self._near_since is None:
            self._near_since = now_s
        if near and speed_m_s < self.settle_speed_m_s:
            return True
        if self._near_since is not None and now_s - self._near_since >= self.settle_s:
            return True
        return self._within_since is not None and now_s - self._within_since >= 2 * self.settle_s
