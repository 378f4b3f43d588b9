"""Narrow sensors: look above and below an opening before passing it (a vertical nod).

A sensor with a narrow vertical view (the Evo 64px: 15°) sees ±d·tan 7.5° about its own
height at a distance d, ±0.66 m at its 5 m range: less than the vehicle's radius plus
clearance (1 m).  Flying level toward a window it maps the window's sides but not its
sill or lintel, and it would pass the opening at whatever height it arrived at.

So the path ahead is searched for a *gate*: a point with mapped obstacles on both sides
(across the path, within ``gate_half_width_m``, at its height or up to half the tube above
or below it: a descent along a wall maps an opening's sides down to the vehicle's height,
not the path's) whose vertical tube — radius + clearance above and below — the sensor has
not seen: going up or down from the point, the first voxel that is not free is unknown
rather than occupied.  The vehicle stops ``standoff_m`` short of the gate and nods while
looking at it: it rises and comes back, then sinks and comes back, until the band it sees
from that distance has covered each unseen side of the tube about the gate's own height
(a path descending to the gate has its tube below the anchor), as far as the mapped
obstacles and the bounds leave room.  What it sees goes into the map; a sill or lintel
found blocks the path, and the planner moves the path away from it.  A gate is looked at
once at each height
(``memory_m``, ``memory_dz_m``).

The nod is blind straight up and down (the sensor looks ahead): its room is taken from
the obstacles already mapped, and a gate closer than ``min_ahead_m`` is not looked at, so
the vehicle never nods inside the opening.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import Occupancy
from outcrop.planning.box_geometry import BoxGeometry

__all__ = ["LookConfig", "Nod", "VerticalLook"]

_STEP_M = 0.1  # sampling step along the path, across it and up and down


@dataclass(frozen=True)
class LookConfig:
    """When and how a narrow sensor looks above and below an opening.

    Attributes
    ----------
    gate_half_width_m : float
        Obstacles on both sides within this distance across the path make a gate [m].
    search_m, min_ahead_m : float
        Gates are searched from ``min_ahead_m`` to ``search_m`` ahead along the path [m].
    standoff_m : float
        The vehicle stops this far (along the path) short of the gate to look [m].
    nod_speed_m_s : float
        Peak vertical speed of the nod [m/s].
    margin_m : float
        How much beyond the tube the nod tries to see, for the voxels' size [m].
    memory_m, memory_dz_m : float
        A gate within ``memory_m`` across and ``memory_dz_m`` in height of one looked at
        is not looked at again [m]: a later path through the same opening at another
        height has another tube to see (the sill under a low pass).
    """

    gate_half_width_m: float = 2.0
    search_m: float = 5.0
    min_ahead_m: float = 1.0
    standoff_m: float = 3.5
    nod_speed_m_s: float = 1.0
    margin_m: float = 0.15
    memory_m: float = 1.0
    memory_dz_m: float = 0.3

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if self.min_ahead_m >= self.search_m:
            raise ValueError("min_ahead_m must be below search_m")


@dataclass(frozen=True)
class Nod:
    """One nod over ``anchor_W``: up by ``up_m`` and back, then down by ``down_m`` and back.

    Each excursion is a half sine, A sin(π τ / T), whose peak speed A π / T is ``speed_m_s``.
    """

    gate_W: NDArray[np.float64]
    anchor_W: NDArray[np.float64]
    start_s: float
    up_m: float
    down_m: float
    speed_m_s: float

    @property
    def duration_s(self) -> float:
        return math.pi * (self.up_m + self.down_m) / self.speed_m_s

    def offset(self, now_s: float) -> tuple[float, float]:
        """Vertical offset from the anchor [m] and its rate [m/s] at ``now_s``."""
        tau = now_s - self.start_s
        for sign, amplitude in ((1.0, self.up_m), (-1.0, self.down_m)):
            period = math.pi * amplitude / self.speed_m_s
            if 0.0 <= tau < period:
                phase = math.pi * tau / period
                return sign * amplitude * math.sin(phase), sign * self.speed_m_s * math.cos(phase)
            tau -= period
        return 0.0, 0.0

    def is_done(self, now_s: float) -> bool:
        return now_s - self.start_s >= self.duration_s


class VerticalLook:
    """Finds the next unseen gate on a path and plans the nod that looks at it.

    Parameters
    ----------
    seen : OccupancyMap
        What the sensor has looked at (no-return rays count as free up to the range).
    bounds_min_W, bounds_max_W : (3,) metres
        The geofence; tube points beyond it need no look.
    tube_m : float
        Half height of the tube that must be seen (vehicle radius + clearance) [m].
    keep_m : float
        Distance the nod keeps from mapped obstacles, centre to surface [m].
    half_vfov_rad : float
        Half the sensor's vertical field of view.
    config : LookConfig
    """

    def __init__(
        self,
        seen: OccupancyMap,
        bounds_min_W: NDArray[np.float64],
        bounds_max_W: NDArray[np.float64],
        tube_m: float,
        keep_m: float,
        half_vfov_rad: float,
        config: LookConfig | None = None,
    ) -> None:
        self.config = config or LookConfig()
        self.seen = seen
        self.bounds_min_W = bounds_min_W
        self.bounds_max_W = bounds_max_W
        self.tube_m = tube_m
        self.keep_m = keep_m
        self.tan_half_vfov = math.tan(half_vfov_rad)
        self.looked_W = np.zeros((0, 3))
        """Path samples of the gates looked at, (M, 3) [m]."""
        self.n_nods = 0

    def find_gate(
        self, points_W: NDArray[np.float64], tangents_W: NDArray[np.float64], geometry: BoxGeometry
    ) -> tuple[int, NDArray[np.float64]] | None:
        """The first of ``points_W`` (path samples ahead, in order) that is an unseen gate
        not looked at before: its index, and the run of gate samples from it on (the
        stretch of path between the same obstacles).  ``tangents_W`` are the path's
        directions at the samples."""
        if len(points_W) == 0:
            return None
        gates = self._between_obstacles(points_W, tangents_W, geometry)
        for i in np.flatnonzero(gates):
            q = points_W[i]
            if self._looked(q) or not any(self._tube_unseen(q)):
                continue
            after = np.flatnonzero(~gates[i:])
            end = i + (int(after[0]) if len(after) else len(gates) - i)
            return int(i), points_W[i:end]
        return None

    def _looked(self, q_W: NDArray[np.float64]) -> bool:
        d = self.looked_W - q_W
        near = (np.linalg.norm(d[:, :2], axis=1) < self.config.memory_m) & (
            np.abs(d[:, 2]) < self.config.memory_dz_m
        )
        return bool(np.any(near))

    def _between_obstacles(
        self, points_W: NDArray[np.float64], tangents_W: NDArray[np.float64], geometry: BoxGeometry
    ) -> NDArray[np.bool_]:
        """Which points have a mapped obstacle on both sides, across the path, at the
        path's height or up to half the tube above or below it (the side of an opening may
        be mapped only from a little above or below the path: a descent along a wall maps
        the sides of an opening down to its own height, not to the path's)."""
        across = np.stack([-tangents_W[:, 1], tangents_W[:, 0], np.zeros(len(tangents_W))], 1)
        norm = np.linalg.norm(across, axis=1, keepdims=True)
        across /= np.maximum(norm, 1e-6)  # a vertical tangent has no across: masked below
        k = np.arange(1, int(self.config.gate_half_width_m / _STEP_M) + 1) * _STEP_M
        heights = np.array([0.0, 0.5, -0.5]) * self.tube_m
        sides = []
        for sign in (1.0, -1.0):
            probes = (
                points_W[:, None, None, :]
                + sign * k[None, :, None, None] * across[:, None, None, :]
            )
            probes = probes + heights[None, None, :, None] * np.array([0.0, 0.0, 1.0])
            d = geometry.signed_distance(probes.reshape(-1, 3)).reshape(len(points_W), -1)
            sides.append(np.any(d < 0.5 * _STEP_M, axis=1))
        return sides[0] & sides[1] & (norm[:, 0] > 1e-6)

    def _tube_unseen(self, q_W: NDArray[np.float64]) -> tuple[bool, bool]:
        """Going up, and going down, ``tube_m`` from ``q_W`` (inside the bounds): is the
        first voxel that is not seen free an unknown one?"""
        k = np.arange(1, int(self.tube_m / _STEP_M) + 1) * _STEP_M
        unseen = []
        for sign in (1.0, -1.0):
            column = q_W + sign * k[:, None] * np.array([0.0, 0.0, 1.0])
            inside = (column[:, 2] > self.bounds_min_W[2]) & (column[:, 2] < self.bounds_max_W[2])
            states = self.seen.query(column[inside])
            not_free = np.flatnonzero(states != int(Occupancy.FREE))
            unseen.append(bool(len(not_free) and states[not_free[0]] == int(Occupancy.UNKNOWN)))
        return unseen[0], unseen[1]

    def plan_nod(
        self,
        now_s: float,
        anchor_W: NDArray[np.float64],
        run_W: NDArray[np.float64],
        geometry: BoxGeometry,
    ) -> Nod | None:
        """The nod from ``anchor_W`` that sees the tube of the gate ``run_W[0]``; None if
        there is no room.  The whole run (:meth:`find_gate`) counts as looked at either way.
        """
        cfg = self.config
        gate_W = run_W[0]
        self.looked_W = np.vstack([self.looked_W, run_W])
        distance = float(np.linalg.norm((gate_W - anchor_W)[:2]))
        # the band seen from the anchor must reach the tube's top and bottom, about the
        # gate's height (a path that descends to the gate has its tube below the anchor)
        need = self.tube_m + cfg.margin_m - self.tan_half_vfov * distance
        rise = float(gate_W[2] - anchor_W[2])
        need_up, need_down = need + rise, need - rise
        if max(need_up, need_down) <= 0:
            return None
        unseen_up, unseen_down = self._tube_unseen(gate_W)
        up = self._room(anchor_W, need_up, 1.0, geometry) if unseen_up and need_up > 0 else 0.0
        down = (
            self._room(anchor_W, need_down, -1.0, geometry)
            if unseen_down and need_down > 0
            else 0.0
        )
        if max(up, down) < _STEP_M:
            return None
        self.n_nods += 1
        return Nod(gate_W.copy(), anchor_W.copy(), now_s, up, down, cfg.nod_speed_m_s)

    def _room(
        self, anchor_W: NDArray[np.float64], need_m: float, sign: float, geometry: BoxGeometry
    ) -> float:
        """How far up (``sign`` +1) or down from the anchor the vehicle may go, up to
        ``need_m``: the mapped obstacles kept at ``keep_m``, the bounds at ``tube_m``."""
        k = np.arange(1, int(math.ceil(need_m / _STEP_M)) + 1) * _STEP_M
        k[-1] = need_m
        column = anchor_W + sign * k[:, None] * np.array([0.0, 0.0, 1.0])
        ok = (
            (geometry.signed_distance(column) >= self.keep_m)
            & (column[:, 2] >= self.bounds_min_W[2] + self.tube_m)
            & (column[:, 2] <= self.bounds_max_W[2] - self.tube_m)
        )
        bad = np.flatnonzero(~ok)
        if len(bad) == 0:
            return need_m
        return float(k[bad[0] - 1]) if bad[0] > 0 else 0.0
