"""The set point along the path: where the vehicle should be, how fast, looking where.

A reference point runs along the path at a speed limited by the cruise speed, braking for
the goal and for turns (lateral acceleration), and the heading error (the sensor must look
where the vehicle goes); it leads the vehicle's own projection on the path by at most
``lead_m``.  Position plus velocity feed-forward is what PX4's offboard position control
tracks best.  A narrow sensor flies faster than a crawl only along path it has seen free
(the centre line and the tube's sides, radius + half the clearance across it),
sweeps its yaw, turns to face unseen path just ahead before it crawls into it (looking at
the tube's side, it would crawl blind into a wall ahead), and stops short of an opening
whose sill and lintel it has not seen to look above and below it
(``outcrop.flight.vertical_look``).  A wide sensor stops short of where the path descends
more steeply than it sees into space it has not seen, and backs off to look at it
(``outcrop.flight.blind_look``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.blind_look import BackOff, BlindLook
from outcrop.flight.braking import PX4_LAG_S, stopping_limit_m_s, stopping_speed_m_s
from outcrop.flight.heading import HEADING_M, heading_along, swept
from outcrop.flight.live_map import LiveMap
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.ned import wrap_rad
from outcrop.flight.path_track import (
    arc_lengths,
    chord_limit,
    point_at,
    project,
    tangent,
    turn_speed_limit,
)
from outcrop.flight.seen_ahead import in_view, seen_ahead
from outcrop.flight.strategy import Command, PlanEvent
from outcrop.flight.vertical_look import Nod, VerticalLook
from outcrop.perception.frame import SensorModel
from outcrop.planning.box_geometry import BoxGeometry

__all__ = ["PathFollower"]

_GATE_STEP_M = 0.2  # spacing of the path samples searched for openings
_HOLD_SHORT_M = 0.5  # how far short of a blocked stretch of path the vehicle stops
_LOW_BEHIND_M = 0.3  # a low-clearance stretch is still slow just behind the vehicle
_MIN_LEAD_M, _LEAD_S = 0.3, 0.5  # the reference's lead: at least this, or this much time
_CHORD_SHARE = 0.2  # the chord to the reference cuts a corner by at most this x clearance
_END_SHORT_M = 0.25  # the reference comes to rest this short of the end ...
_HOLD_END_M, _HOLD_SLOW_M_S = 0.5, 0.5  # ... and holds it from this near, this slow
_APPROACH_M, _APPROACH_MIN_M_S = 1.0, 0.15  # the final approach to an end close to rock
_OVERSHOOT_M = 0.5  # PX4 SITL overshoots a stop from cruise by up to this much
_MOVING_M_S = 0.3  # slower, the way the vehicle goes is the path's, and it is at rest
_REST_S = 2.0  # or it is at rest this long after the reference stopped
_AWAY_M = 0.5  # a back-off turns from the first path point at least this far sideways
_STEEP_RAD = math.radians(60.0)  # a path steeper than this has no heading to stop for

_Blind = tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]
"""The next blind point ahead (``outcrop.flight.blind_look``): its arc length, the point,
the end of its steep stretch, where the path goes on past it, and whether it was looked
at already (then it is crawled through)."""


class PathFollower:
    """The path being flown and the reference point running along it.

    Parameters
    ----------
    config : NavigatorConfig
    sensor : SensorModel
        The depth sensor (its range limits the speed).
    cruise_speed_m_s : float
        The speed flown where nothing else limits it [m/s].
    is_narrow : bool
        The sensor sees too little of the corridor (see ``NavigatorConfig``).
    live_map : LiveMap
        What has been seen (a narrow sensor's look-ahead asks it what was looked at).
    look : VerticalLook or None
        How a narrow sensor looks above and below an opening; None for a wide sensor.
    blind : BlindLook or None
        How a wide sensor backs off to look where a steep path goes; None for a narrow one.
    """

    def __init__(
        self,
        config: NavigatorConfig,
        sensor: SensorModel,
        cruise_speed_m_s: float,
        is_narrow: bool,
        live_map: LiveMap,
        look: VerticalLook | None,
        blind: BlindLook | None = None,
    ) -> None:
        self.config = config
        self.sensor = sensor
        self.cruise_speed_m_s = cruise_speed_m_s
        self.is_narrow = is_narrow
        self.map = live_map
        self._look = look
        self._gate: tuple[float, NDArray[np.float64]] | None = None  # arc length, run
        self._nod: Nod | None = None
        self._blind_look = blind
        self._blind: _Blind | None = None
        self._backoff: BackOff | None = None
        self.wants_plan = False
        """A back-off has ended: plan again from here (the replanner resets it)."""
        self.holding_end = False
        """The set point is the path's end (a refresh would only restart the approach)."""
        self.path_W = np.zeros((0, 3))
        self._s = np.zeros(0)
        self._low_s = np.zeros(0)
        self._hold_s: float | None = None
        self._approach_m_s: float | None = None
        self._s_ref = 0.0
        self._s_proj = 0.0
        self._v_ref = 0.0
        self._rest_since: float | None = None
        self._fresh = False
        self._heading = 0.0
        self._unseen_W: NDArray[np.float64] | None = None
        self._unseen_next_W: NDArray[np.float64] | None = None  # the path's, within reach

    def set_path(
        self,
        path_W: NDArray[np.float64],
        low_s: NDArray[np.float64] | None = None,
        end_clearance_m: float = math.inf,
    ) -> None:
        """Follow ``path_W`` (N, 3) [m, world ENU] from its start; ``low_s`` are the arc
        lengths [m] along it where it passes closer to the map than the wanted clearance
        (flown at ``low_clearance_speed_m_s``); ``end_clearance_m`` is the clearance at its
        end [m]: an end closer to rock than the wanted clearance and PX4's overshoot of a
        stop (``_OVERSHOOT_M``) is approached at half of it per second (between
        ``_APPROACH_MIN_M_S`` and the low-clearance speed), braked into harder by as much
        as the vehicle runs faster than the braking curve, so a lag cannot overshoot."""
        self.path_W = path_W
        self._s = arc_lengths(path_W)
        self._s_ref = 0.0
        self._s_proj = 0.0
        self._fresh = True
        self._low_s = np.zeros(0) if low_s is None else np.sort(low_s)
        self._hold_s = None
        self.holding_end = False
        cfg = self.config
        slow = np.clip(0.5 * end_clearance_m, _APPROACH_MIN_M_S, cfg.low_clearance_speed_m_s)
        near = end_clearance_m < cfg.clearance_m + _OVERSHOOT_M
        self._approach_m_s = float(slow) if near else None

    def clear(self) -> None:
        """No path (until one is set)."""
        self.path_W = np.zeros((0, 3))
        self._s = np.zeros(0)
        self._low_s = np.zeros(0)
        self._hold_s = None

    def hold_short(self, blocked_m: float | None) -> None:
        """Stop short of ``blocked_m`` metres ahead along the rest of the path (where the
        newest map blocks it, while a new plan is made); None: no need."""
        self._hold_s = None if blocked_m is None else self._s_proj + blocked_m - _HOLD_SHORT_M

    def brake(self) -> None:
        """Forget the reference speed (after braking the vehicle starts again from rest)."""
        self._v_ref = 0.0

    def rest_of_path(self, position_W: NDArray[np.float64]) -> NDArray[np.float64]:
        """The path from ``position_W`` on: the points past the vehicle's projection (the
        end, at least: past it, the vehicle overshot)."""
        i = min(int(np.searchsorted(self._s, self._s_proj, side="right")), len(self._s) - 1)
        return np.vstack([position_W, self.path_W[i:]])

    def _point_at(self, s: float) -> NDArray[np.float64]:
        return point_at(self.path_W, self._s, s)

    def _tangent(self, s: float) -> NDArray[np.float64]:
        return tangent(self.path_W, self._s, s)

    def _speed_limit(self, position_W: NDArray[np.float64], yaw_rad: float, along: float) -> float:
        cfg = self.config
        s_end = float(self._s[-1])
        a = cfg.accel_m_s2
        # stop at the end, braking gently from where the vehicle is (the reference leads it);
        # the last _APPROACH_M to an end close to rock at no more than the approach speed
        to_end = max(s_end - self._s_proj, 0.0)  # to rest short of it: the vehicle lags
        limit = min(self.cruise_speed_m_s, math.sqrt(a * max(to_end - _END_SHORT_M, 0.0)))
        if self._approach_m_s is not None:  # PX4 lags: its excess speed is braked late
            v_app, a_app = self._approach_m_s, 0.5 * a
            free = max(to_end - _APPROACH_M, 0.0) + v_app * PX4_LAG_S + v_app**2 / (2 * a_app)
            brake = stopping_speed_m_s(free, a_app, PX4_LAG_S)
            brake -= max(along - brake, 0.0)  # PX4 lags a braking reference: lower it as much
            limit = min(limit, max(brake, 0.0))
        sensing = max(self.sensor.max_range_m - cfg.stop_margin_m, 0.5)
        limit = min(limit, math.sqrt(2.0 * a * sensing))
        # turns ahead: v_i <= sqrt(a_lat / curvature_i), reachable by braking from here
        turns = turn_speed_limit(self.path_W, self._s, self._s_ref, a, cfg.lateral_accel_m_s2)
        limit = min(limit, turns)
        ahead = self._low_s[self._low_s >= self._s_proj - _LOW_BEHIND_M]
        if len(ahead):  # slow where the path passes closer than the wanted clearance
            slow = cfg.low_clearance_speed_m_s
            limit = min(limit, math.sqrt(slow**2 + 2.0 * a * max(ahead[0] - self._s_proj, 0.0)))
        if self._hold_s is not None:
            limit = min(limit, math.sqrt(2.0 * a * max(self._hold_s - self._s_ref, 0.0)))
        if self.is_narrow:  # only as fast as the seen-free path ahead allows stopping
            offsets = np.arange(0.0, cfg.look_ahead_m + 1e-9, 0.5 * cfg.map_resolution_m)
            view = seen_ahead(self.map, cfg, offsets, *self._samples(self._s_proj + offsets))
            self._unseen_W, self._unseen_next_W, seen = view.unseen_W, view.next_W, view.free_m
            limit = min(limit, max(cfg.crawl_speed_m_s, math.sqrt(2.0 * a * max(seen - 0.5, 0.0))))
            hfov = self.sensor.intrinsics.hfov_rad
            nxt = self._unseen_next_W
            if nxt is not None and not in_view(nxt, position_W, yaw_rad, hfov):
                limit = 0.0  # the path just ahead is unseen and out of view: turn to it first
            if self._gate is not None:  # stop short of an opening not looked at
                assert self._look is not None
                short = self._gate[0] - self._look.config.standoff_m - self._s_ref
                limit = min(limit, math.sqrt(2.0 * a * max(short, 0.0)))
        if self._blind is not None:  # stop short of a blind point, or crawl through it
            s_blind, _, _, _, looked = self._blind
            if looked:
                crawl = cfg.crawl_speed_m_s
                limit = min(limit, math.sqrt(crawl**2 + 2.0 * a * max(s_blind - self._s_proj, 0.0)))
            else:
                assert self._blind_look is not None
                short = s_blind - self._blind_look.config.stop_short_m - self._s_ref
                limit = min(limit, math.sqrt(2.0 * a * max(short, 0.0)))
        # the sensor must look where the vehicle goes: a wide one stops to turn when it
        # does not see that way; not where the rest of the path stays within HEADING_M
        # across (the heading stays put there: ``heading_along``), nor on a path steeper
        # than _STEEP_RAD, whose way across wavers with every bend
        heading = self._tangent(self._s_ref)
        rest = np.vstack([self.path_W[self._s > self._s_ref], self.path_W[-1]])
        across = float(np.max(np.linalg.norm(rest[:, :2] - position_W[:2], axis=1)))
        if float(np.linalg.norm(heading[:2])) > math.cos(_STEEP_RAD) and across > HEADING_M:
            error = abs(float(wrap_rad(math.atan2(heading[1], heading[0]) - yaw_rad)))
            if self.is_narrow:  # the sweep looks that far to either side anyway
                error = max(0.0, error - math.radians(cfg.scan_amplitude_deg))
            elif error > 0.5 * self.sensor.intrinsics.hfov_rad:
                return 0.0
            limit *= max(0.15, math.cos(min(error, math.pi / 2)))
        return limit

    def _ahead(self, from_m: float, to_m: float) -> NDArray[np.float64]:
        """Arc lengths from ``from_m`` to ``to_m`` ahead of the vehicle's projection, every
        ``_GATE_STEP_M``, short of the path's end."""
        s = self._s_proj + np.arange(from_m, to_m + 1e-9, _GATE_STEP_M)
        return s[s < self._s[-1]]

    def _samples(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The path's points and unit tangents, (N, 3) each, at arc lengths ``s``."""
        points = np.array([self._point_at(v) for v in s]).reshape(-1, 3)
        tangents = np.array([self._tangent(v) for v in s]).reshape(-1, 3)
        return points, tangents

    def _next_gate(self, geometry: BoxGeometry | None) -> tuple[float, NDArray[np.float64]] | None:
        """Arc length and points of the next opening ahead whose sill and lintel the
        sensor has not seen (``outcrop.flight.vertical_look``), if any."""
        assert self._look is not None and geometry is not None
        look = self._look.config
        s = self._ahead(look.min_ahead_m, look.search_m)
        points, tangents = self._samples(s)
        gate = self._look.find_gate(points, tangents, geometry)
        return None if gate is None else (float(s[gate[0]]), gate[1])

    def _next_blind(self, position_W: NDArray[np.float64]) -> _Blind | None:
        """The next blind point ahead (``outcrop.flight.blind_look``), if any."""
        assert self._blind_look is not None
        s = self._ahead(0.0, self._blind_look.config.search_m)
        if len(s) == 0:
            return None
        points, tangents = self._samples(s)
        found = self._blind_look.find_blind(points, tangents)
        if found is None:
            return None
        i, looked = found
        flat = np.flatnonzero(~self._blind_look.steep(tangents[i:]))
        end = points[i + int(flat[0])] if len(flat) else points[-1]
        # where the path goes on: its first vertex past the blind point off to the side
        later = self.path_W[self._s > s[i]]
        aside = np.linalg.norm(later[:, :2] - position_W[:2], axis=1) >= _AWAY_M
        toward = later[int(np.argmax(aside))] if np.any(aside) else points[i]
        return float(s[i]), points[i], end, toward, looked

    def scan(self, now_s: float, heading_rad: float) -> float:
        """The yaw set point about ``heading_rad``: swept for a narrow sensor."""
        if not self.is_narrow:
            return heading_rad
        return swept(heading_rad, now_s, self.config.scan_amplitude_deg, self.config.scan_period_s)

    def follow(
        self,
        now_s: float,
        position_W: NDArray[np.float64],
        velocity_W: NDArray[np.float64],
        yaw_rad: float,
        dt_s: float,
        geometry: BoxGeometry | None,
        plan: PlanEvent | None,
    ) -> Command:
        """The set point for the next ``dt_s`` seconds along the path (at least 2 points),
        at the vehicle's state (world ENU); ``geometry`` is the map's boxes near the vehicle
        (where a narrow sensor looks for openings and keeps its nods clear), ``plan`` the
        planning call made in this update, if any."""
        cfg = self.config
        if self._nod is not None:
            return self._nodding(now_s, position_W, plan)
        if self._backoff is not None:
            return self._backing_off(now_s, position_W, plan)
        self._s_proj = project(self.path_W, self._s, position_W, self._s_proj)
        self._gate = self._next_gate(geometry) if self.is_narrow else None
        self._blind = self._next_blind(position_W) if self._blind_look is not None else None
        speed = float(np.linalg.norm(velocity_W))
        along = float(velocity_W @ self._tangent(self._s_proj))  # the vehicle's speed its way
        if self._fresh:  # a new path runs on only as fast as the vehicle already goes its way
            # and its reference starts where the vehicle is; later the vehicle does not drag
            # it along when it runs ahead (lagging a braking reference): PX4's position
            # loop then pulls it back, braking it harder than its velocity loop alone
            self._s_ref = max(self._s_ref, self._s_proj)
            self._v_ref, self._fresh = min(self._v_ref, max(along, 0.0)), False
        limit = self._speed_limit(position_W, yaw_rad, along)
        if geometry is not None:  # stop short of rock the way it goes (or the path goes)
            way = velocity_W / speed if speed > _MOVING_M_S else self._tangent(self._s_ref)
            stop = stopping_limit_m_s(geometry, position_W, way, cfg, self.cruise_speed_m_s)
            limit = min(limit, stop)
        self._v_ref = min(limit, self._v_ref + cfg.accel_m_s2 * dt_s)
        end = (
            self._s[-1]
            if self._hold_s is None
            else max(self._s_proj, min(self._hold_s, self._s[-1]))
        )
        # the reference leads by what the vehicle covers in _LEAD_S (at least _MIN_LEAD_M):
        # short near the end of the path and where it is slow past rock, not to overshoot
        lead = min(cfg.lead_m, max(_MIN_LEAD_M, self._v_ref * _LEAD_S))
        s_ref = min(self._s_ref + self._v_ref * dt_s, self._s_proj + lead, end)
        # round a corner the vehicle heads straight for the reference: not past the
        # vertex by more than keeps the path's chord within a share of the clearance
        chord = _CHORD_SHARE * cfg.clearance_m
        self._s_ref = chord_limit(self.path_W, self._s, self._s_proj, s_ref, chord)
        # the last of it, or slow near an end clear of rock: hold the end (PX4 and the
        # position assist then close the whole error, along the path too: PX4's drift
        # stalls a slow approach; one close to rock stays slow)
        to_end = end - self._s_proj
        slow = speed < _HOLD_SLOW_M_S and self._approach_m_s is None
        holding = to_end <= _MIN_LEAD_M or (to_end <= _HOLD_END_M and slow)
        if holding:
            self._s_ref = end
        self.holding_end = holding and self._hold_s is None
        target = self._point_at(self._s_ref)
        # at rest to look: the reference stopped, and the vehicle too (or as near as PX4's
        # drifting estimate lets it come: its velocity holding a set point stays tenths)
        if self._v_ref >= 0.05:
            self._rest_since = None
        elif self._rest_since is None:
            self._rest_since = now_s
        since = self._rest_since
        at_rest = since is not None and (speed < _MOVING_M_S or now_s - since >= _REST_S)
        if self._gate is not None and at_rest:
            assert self._look is not None and geometry is not None
            self._nod = self._look.plan_nod(now_s, target, self._gate[1], geometry)
            self._gate = None
            if self._nod is not None:
                return self._nodding(now_s, position_W, plan)
        if (
            self._blind is not None
            and not self._blind[4]
            and at_rest
            and geometry is not None
        ):
            assert self._blind_look is not None
            _, blind_W, end_W, toward_W, _ = self._blind
            self._backoff = self._blind_look.plan_backoff(
                now_s, position_W, blind_W, end_W, toward_W, geometry
            )
            self._blind = None
            if self._backoff is not None:
                return self._backing_off(now_s, position_W, plan)
        velocity = np.zeros(3) if holding else self._v_ref * self._tangent(self._s_ref)
        hfov = None if self.is_narrow else self.sensor.intrinsics.hfov_rad
        self._heading = heading_along(
            self.path_W, self._s, self._s_ref, position_W, self._heading, hfov
        )
        yaw = self.scan(now_s, self._heading)
        unseen = self._unseen_next_W if self._unseen_next_W is not None else self._unseen_W
        unseen = self._gate[1][0] if self._gate is not None else unseen
        if unseen is not None:  # a narrow sensor looks at the opening, or the unseen path
            to_unseen = unseen - position_W
            if float(np.linalg.norm(to_unseen[:2])) > 0.3:
                yaw = math.atan2(to_unseen[1], to_unseen[0])
        return Command(target, velocity, yaw, True, plan)

    def _nodding(
        self, now_s: float, position_W: NDArray[np.float64], plan: PlanEvent | None
    ) -> Command:
        """Hold over the nod's anchor, rising and sinking, looking at the opening."""
        nod = self._nod
        assert nod is not None
        dz, vz = nod.offset(now_s)
        if nod.is_done(now_s):
            self._nod = None
            self._v_ref, self._rest_since = 0.0, None
        to_gate = nod.gate_W - position_W
        yaw = math.atan2(to_gate[1], to_gate[0])
        up = np.array([0.0, 0.0, 1.0])
        return Command(nod.anchor_W + dz * up, vz * up, yaw, True, plan)

    def _backing_off(
        self, now_s: float, position_W: NDArray[np.float64], plan: PlanEvent | None
    ) -> Command:
        """Back off level, looking at the blind point; then ask for a plan from there."""
        back = self._backoff
        assert back is not None
        target, velocity = back.point(now_s)
        if back.is_done(now_s, position_W):
            self._backoff = None
            self._v_ref, self._rest_since = 0.0, None
            self.wants_plan = True
        to_blind = back.blind_W - position_W
        if float(np.linalg.norm(to_blind[:2])) > 0.3:
            self._heading = math.atan2(to_blind[1], to_blind[0])
        return Command(target, velocity, self._heading, True, plan)
