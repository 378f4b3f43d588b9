"""How far along the path a narrow sensor has seen it free, and where it has not.

A narrow sensor (the Evo 64px) sees a cone a few degrees wide: it flies faster than a
crawl only along path the map has seen free, the centre line and the sides of its tube
(radius + half the clearance across it), and it turns to face unseen path just ahead
before it crawls into it (looking at the tube's side, it would crawl blind into a wall
ahead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.live_map import LiveMap
from outcrop.flight.navigator_config import NavigatorConfig
from outcrop.flight.ned import wrap_rad

__all__ = ["SeenAhead", "in_view", "seen_ahead"]

_TURN_FIRST_FROM_M, _TURN_FIRST_M = 0.3, 1.0  # unseen path this near is faced first


@dataclass(frozen=True)
class SeenAhead:
    """The seen-free path ahead of the vehicle."""

    free_m: float
    """Path length to the first point of the path or of its tube's sides not seen free [m]
    (``look_ahead_m`` when all is seen)."""
    unseen_W: NDArray[np.float64] | None
    """That point (the sensor turns to it); None when all is seen."""
    next_W: NDArray[np.float64] | None
    """The first unseen point of the path itself between 0.3 and 1 m
    ahead (faced before the vehicle moves on); None when there is none."""


def seen_ahead(
    live_map: LiveMap,
    config: NavigatorConfig,
    offsets_m: NDArray[np.float64],
    points_W: NDArray[np.float64],
    tangents_W: NDArray[np.float64],
) -> SeenAhead:
    """The seen-free path from the path's ``points_W`` and unit ``tangents_W`` (N, 3) at
    ``offsets_m`` ahead of the vehicle."""
    across = np.column_stack([-tangents_W[:, 1], tangents_W[:, 0], np.zeros(len(offsets_m))])
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-6)
    side = config.vehicle_radius_m + 0.5 * config.clearance_m  # the tube's sides, seen too
    probes = np.stack([points_W, points_W + side * across, points_W - side * across], axis=1)
    unseen = live_map.is_unseen(probes.reshape(-1, 3)).reshape(-1, 3)
    unknown = np.any(unseen, axis=1)
    reach = (offsets_m >= _TURN_FIRST_FROM_M) & (offsets_m <= _TURN_FIRST_M)
    near = np.flatnonzero(unseen[:, 0] & reach)
    next_W = points_W[near[0]] if len(near) else None
    if not np.any(unknown):
        return SeenAhead(config.look_ahead_m, None, next_W)
    i = int(np.argmax(unknown))
    return SeenAhead(float(offsets_m[i]), probes[i, int(np.argmax(unseen[i]))], next_W)


def in_view(
    point_W: NDArray[np.float64], position_W: NDArray[np.float64], yaw_rad: float, hfov_rad: float
) -> bool:
    """Is ``point_W`` within the horizontal view of a sensor at ``position_W`` looking along
    ``yaw_rad`` (or straight above or below it, where turning does not help)?"""
    to = point_W - position_W
    if float(np.linalg.norm(to[:2])) < _TURN_FIRST_FROM_M:
        return True
    return abs(float(wrap_rad(math.atan2(to[1], to[0]) - yaw_rad))) <= 0.5 * hfov_rad
