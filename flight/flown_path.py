"""The path a flight flew, on the globe, beside its recording: ``flown.plan``, a
QGroundControl plan through it (:func:`outcrop.flight.qgc_plan.plan_json`: a take-off to its
first point, then waypoints every few metres), and ``flown.kml``, the track as a KML
LineString (longitude, latitude, altitude above mean sea level) with PX4's home.

The track is the vehicle's position at every control tick, from the end of the take-off to
the start of the flight's ending (telemetry.csv's rows), placed on the globe about PX4's
home as PX4 places its local frame (:mod:`outcrop.flight.geodetic`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop import strict_json
from outcrop.flight.geodetic import enu2lat_lon_alt
from outcrop.flight.qgc_plan import plan_json
from outcrop.flight.vehicle import GeodeticPoint
from outcrop.output_files import write_file

__all__ = ["FLOWN_KML", "FLOWN_PLAN", "kml_text", "thin_track", "write_flown_path"]

FLOWN_PLAN = "flown.plan"
FLOWN_KML = "flown.kml"
_KML_NS = "http://www.opengis.net/kml/2.2"


def thin_track(track_W: ArrayLike, spacing_m: float) -> NDArray[np.float64]:
    """The track's first point, then each point at least ``spacing_m`` [m] from the last one
    kept, and its last point.

    Parameters
    ----------
    track_W : array-like, shape (N, 3), float64, N >= 1
        Positions in world ENU [m], in the order flown.
    spacing_m : float
        Least distance between the points kept (but the last) [m], > 0.
    """
    track = np.asarray(track_W, dtype=np.float64)
    if track.ndim != 2 or track.shape[1] != 3 or len(track) == 0:
        raise ValueError(f"track_W must have shape (N, 3) with N >= 1, got {track.shape}")
    if not np.all(np.isfinite(track)):
        raise ValueError("track_W must be finite, got NaN or inf")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be finite and > 0, got {spacing_m!r}")
    kept = [0]
    for i in range(1, len(track)):
        if np.linalg.norm(track[i] - track[kept[-1]]) >= spacing_m:
            kept.append(i)
    if kept[-1] != len(track) - 1:
        kept.append(len(track) - 1)
    return track[kept]


def kml_text(lat_lon_alt: ArrayLike, home: GeodeticPoint, name: str) -> str:
    """A KML document: the track as a LineString (altitudes above mean sea level), and home.

    Parameters
    ----------
    lat_lon_alt : array-like, shape (N, 3), float64
        Latitude, longitude [deg] and altitude above mean sea level [m], in the order flown.
    home : GeodeticPoint
        PX4's home, a Point.
    name : str
        The document's name.
    """
    points = np.asarray(lat_lon_alt, dtype=np.float64).reshape(-1, 3)
    ET.register_namespace("", _KML_NS)
    kml = ET.Element(f"{{{_KML_NS}}}kml")
    document = _sub(kml, "Document")
    _sub(document, "name", name)
    for label, geometry, coordinates in (
        ("flown path", "LineString", [(lon, lat, alt) for lat, lon, alt in points.tolist()]),
        ("PX4 home", "Point", [(home.lon_deg, home.lat_deg, home.alt_amsl_m)]),
    ):
        placemark = _sub(document, "Placemark")
        _sub(placemark, "name", label)
        shape = _sub(placemark, geometry)
        _sub(shape, "altitudeMode", "absolute")  # above mean sea level
        text = " ".join(f"{lon:.9f},{lat:.9f},{alt:.3f}" for lon, lat, alt in coordinates)
        _sub(shape, "coordinates", text)
    ET.indent(kml)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(kml, "unicode") + "\n"


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    element = ET.SubElement(parent, f"{{{_KML_NS}}}{tag}")
    element.text = text
    return element


def write_flown_path(
    root: str | Path,
    track_W: ArrayLike,
    home_W: ArrayLike | None,
    home: GeodeticPoint | None,
    cruise_speed_m_s: float,
    spacing_m: float = 2.0,
) -> list[Path]:
    """Write ``flown.plan`` and ``flown.kml`` in ``root``; the files written (none when
    there is no track, or PX4 never reported its home).

    Parameters
    ----------
    track_W : array-like, shape (N, 3), float64
        The positions flown, world ENU [m].
    home_W : array-like, shape (3,), float64, or None
        PX4's home in world ENU [m].
    home : GeodeticPoint or None
        PX4's home on the globe.
    cruise_speed_m_s : float
        The mission's cruise speed [m/s], the plan's speed.
    spacing_m : float
        The plan's waypoints are this far apart [m] (the KML keeps every position read).
    """
    track = np.asarray(track_W, dtype=np.float64).reshape(-1, 3)
    if len(track) == 0 or home_W is None or home is None:
        return []
    offsets = track - np.asarray(home_W, dtype=np.float64).reshape(1, 3)
    waypoints = enu2lat_lon_alt(thin_track(offsets, spacing_m), home)
    folder = Path(root)
    plan, kml = folder / FLOWN_PLAN, folder / FLOWN_KML
    plan_text = strict_json.dumps(plan_json(waypoints, home, cruise_speed_m_s), indent=1)
    write_file(plan, plan_text + "\n")
    moved = np.concatenate([[True], np.any(np.diff(offsets, axis=0) != 0.0, axis=1)])
    line = enu2lat_lon_alt(offsets[moved], home)  # a tick that read no new position: once
    write_file(kml, kml_text(line, home, f"outcrop {folder.name}"))
    return [plan, kml]
