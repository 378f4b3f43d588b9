"""Which way the vehicle looks along its path: toward where the path goes, the way it
goes now kept in view, and a narrow sensor's sweep about it.

Functions of a polyline path by arc length (``outcrop.flight.path_track``); angles are
ENU yaw in radians, counter-clockwise from east.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from outcrop.flight.ned import wrap_rad
from outcrop.flight.path_track import point_at, tangent

__all__ = ["HEADING_M", "heading_along", "swept"]

HEADING_M = 0.5
"""The heading turns toward path at least this far off horizontally [m]."""
_SEARCH_M = 6.0  # ... searched this far on from 2 m ahead
_VIEW_MARGIN_RAD = math.radians(10.0)  # the way ahead stays this far inside the view


def heading_along(
    path_W: NDArray[np.float64],
    s: NDArray[np.float64],
    s_ref: float,
    position_W: NDArray[np.float64],
    current_rad: float,
    hfov_rad: float | None,
) -> float:
    """The heading toward where the path goes from the reference at ``s_ref``: its point
    2 m ahead, or, on a steep stretch, the first point further on that lies ``HEADING_M``
    off horizontally (a path climbing along a wall drifts toward it: the sensor must look
    that way); ``current_rad`` on a vertical path.  With a wide sensor's ``hfov_rad``
    (None for a narrow one, which sweeps), as near that heading as keeps the way the
    vehicle goes now (the path's tangent) in view: round a pillar, the path 2 m on is
    behind it, and looking there the vehicle would move blind into its unseen side."""
    ahead = np.arange(2.0, 2.0 + _SEARCH_M, 0.25)  # from 2 m on, every 0.25 m
    for at in ahead[ahead <= max(2.0, s[-1] - s_ref) + 1e-9]:
        look = point_at(path_W, s, s_ref + float(at)) - position_W
        if float(np.linalg.norm(look[:2])) > HEADING_M:
            heading = math.atan2(look[1], look[0])
            way = tangent(path_W, s, s_ref)
            if hfov_rad is None or float(np.linalg.norm(way[:2])) < 0.2:
                return heading
            going = math.atan2(way[1], way[0])
            room = max(0.5 * hfov_rad - _VIEW_MARGIN_RAD, 0.0)
            return going + float(np.clip(wrap_rad(heading - going), -room, room))
    return current_rad


def swept(heading_rad: float, now_s: float, amplitude_deg: float, period_s: float) -> float:
    """``heading_rad`` swept by ± ``amplitude_deg`` over ``period_s`` [s] (a narrow sensor
    looks about the way it goes)."""
    sweep = math.radians(amplitude_deg) * math.sin(2.0 * math.pi * now_s / period_s)
    return float(wrap_rad(heading_rad + sweep))
