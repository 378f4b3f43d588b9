"""Latitude, longitude and altitude ↔ world ENU about PX4's home, as PX4 relates them.

PX4 puts its local frame on the globe with an azimuthal equidistant projection about its
reference point on a sphere of radius :data:`EARTH_RADIUS_M` (``MapProjection`` of its geo
library, ``CONSTANTS_RADIUS_OF_EARTH``): a point at great-circle distance d and azimuth α
(clockwise from north) from the reference is at

    east = d sin α,    north = d cos α,

and its local height is the altitude difference (no curvature drop).  Here the reference is
PX4's home, so that a point is placed where PX4 would place it about home; distance and
azimuth come from pymap3d's Vincenty solutions (:func:`pymap3d.vincenty.vdist` and
:func:`~pymap3d.vincenty.vreckon`) on that sphere, where they are exact great circles.

Against the WGS-84 tangent plane (:func:`pymap3d.geodetic2enu`) the sphere's scale differs
by the ratio of its radius to the ellipsoid's radii of curvature (up to ±0.5 %: metres at
a kilometre), which is PX4's own difference, not an error here.

The only module that imports ``pymap3d``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pymap3d import Ellipsoid
from pymap3d.vincenty import vdist, vreckon

from outcrop.flight.vehicle import GeodeticPoint

__all__ = ["EARTH_RADIUS_M", "check_lat_lon_alt", "enu2lat_lon_alt", "lat_lon_alt2enu"]

EARTH_RADIUS_M = 6_371_000.0
"""The sphere of PX4's map projection [m] (``CONSTANTS_RADIUS_OF_EARTH``)."""


_SPHERE = Ellipsoid(EARTH_RADIUS_M, EARTH_RADIUS_M, "PX4 sphere", "px4")


def check_lat_lon_alt(lat_lon_alt: ArrayLike, name: str = "lat_lon_alt") -> NDArray[np.float64]:
    """``lat_lon_alt`` as an (N, 3) float64 array of finite latitudes in [-90, 90] [deg],
    longitudes in [-180, 180] [deg] and altitudes [m]; else ValueError quoting it."""
    array = np.asarray(lat_lon_alt, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array[~np.all(np.isfinite(array), 1)][0]}")
    bad = np.flatnonzero((np.abs(array[:, 0]) > 90.0) | (np.abs(array[:, 1]) > 180.0))
    if len(bad):
        raise ValueError(
            f"{name}[{bad[0]}]: latitude must be in [-90, 90] and longitude in [-180, 180] "
            f"deg, got {array[bad[0], :2].tolist()}"
        )
    return array


def lat_lon_alt2enu(lat_lon_alt: ArrayLike, home: GeodeticPoint) -> NDArray[np.float64]:
    """Where points on the globe are from home, in world ENU axes, as PX4 projects them.

    Parameters
    ----------
    lat_lon_alt : array-like, shape (N, 3), float64
        Latitude [deg], longitude [deg] (WGS-84) and altitude above mean sea level [m].
    home : GeodeticPoint
        The reference (PX4's home).

    Returns
    -------
    ndarray, shape (N, 3), float64
        East, north and up of each point from home [m] (up: the altitude difference).
    """
    lla = check_lat_lon_alt(lat_lon_alt)
    n = len(lla)
    if n == 0:
        return np.zeros((0, 3))
    distance_m, azimuth_deg = vdist(
        np.full(n, home.lat_deg), np.full(n, home.lon_deg), lla[:, 0], lla[:, 1], _SPHERE
    )
    d = np.asarray(distance_m, dtype=np.float64).reshape(n)
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64).reshape(n))
    return np.column_stack([d * np.sin(az), d * np.cos(az), lla[:, 2] - home.alt_amsl_m])


def enu2lat_lon_alt(enu: ArrayLike, home: GeodeticPoint) -> NDArray[np.float64]:
    """The points on the globe at offsets from home, the inverse of :func:`lat_lon_alt2enu`.

    Parameters
    ----------
    enu : array-like, shape (N, 3), float64
        East, north and up from home [m], world ENU axes.
    home : GeodeticPoint
        The reference (PX4's home).

    Returns
    -------
    ndarray, shape (N, 3), float64
        Latitude [deg], longitude in [-180, 180] [deg] and altitude above mean sea level [m].
    """
    offsets = np.asarray(enu, dtype=np.float64)
    if offsets.ndim != 2 or offsets.shape[1] != 3 or not np.all(np.isfinite(offsets)):
        raise ValueError(f"enu must be finite, shape (N, 3), got shape {offsets.shape}")
    n = len(offsets)
    if n == 0:
        return np.zeros((0, 3))
    distance_m = np.hypot(offsets[:, 0], offsets[:, 1])
    azimuth_deg = np.degrees(np.arctan2(offsets[:, 0], offsets[:, 1])) % 360.0
    lat, lon = vreckon(
        np.full(n, home.lat_deg), np.full(n, home.lon_deg), distance_m, azimuth_deg, _SPHERE
    )
    lon = (np.asarray(lon, dtype=np.float64).reshape(n) + 180.0) % 360.0 - 180.0
    return np.column_stack([np.asarray(lat, dtype=np.float64).reshape(n), lon,
                            home.alt_amsl_m + offsets[:, 2]])  # fmt: skip
