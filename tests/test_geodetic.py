"""Latitude, longitude and altitude ↔ world ENU about home, as PX4 relates them: against the
simulated PX4's own map projection, against the WGS-84 tangent plane, and round trips."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from outcrop.flight.geodetic import EARTH_RADIUS_M, enu2lat_lon_alt, lat_lon_alt2enu
from outcrop.flight.sim.state import EARTH_RADIUS_M as SIM_EARTH_RADIUS_M
from outcrop.flight.sim.state import GeodeticOrigin
from outcrop.flight.vehicle import GeodeticPoint

ULURU = GeodeticPoint(-25.3444, 131.0369, 863.0)
LSB_M = 0.5e-7 * math.pi / 180.0 * EARTH_RADIUS_M  # half a step of 1e-7 deg [m]: 5.6 mm


def offsets(n: int, reach_m: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    e = rng.uniform(-reach_m, reach_m, (n, 3))
    e[:, 2] = rng.uniform(-20.0, 120.0, n)
    return e


def test_the_sphere_is_the_simulated_px4s() -> None:
    assert EARTH_RADIUS_M == SIM_EARTH_RADIUS_M == 6_371_000.0


@pytest.mark.parametrize("home", [ULURU, GeodeticPoint(47.397742, 8.545594, 488.0)])
def test_points_go_where_the_simulated_px4_puts_them(home: GeodeticPoint) -> None:
    """The simulator's inverse map projection (PX4's ``reproject``), in its MAVLink units
    (1e-7 deg, mm): ours gives the same values to within their rounding, and back."""
    origin = GeodeticOrigin(home.lat_deg, home.lon_deg, home.alt_amsl_m)
    e = offsets(300, 1000.0)
    ours = enu2lat_lon_alt(e, home)
    sim = np.array([origin.to_geodetic(p) for p in e], dtype=np.float64)
    np.testing.assert_allclose(ours[:, 0] * 1e7, sim[:, 0], atol=0.5 + 1e-3, rtol=0)
    np.testing.assert_allclose(ours[:, 1] * 1e7, sim[:, 1], atol=0.5 + 1e-3, rtol=0)
    np.testing.assert_allclose(ours[:, 2] * 1e3, sim[:, 2], atol=0.5 + 1e-6, rtol=0)
    back = lat_lon_alt2enu(np.column_stack([sim[:, :2] / 1e7, sim[:, 2] / 1e3]), home)
    error_m = np.linalg.norm(back[:, :2] - e[:, :2], axis=1)
    assert np.max(error_m) <= math.sqrt(2) * LSB_M  # millimetres: the 1e-7 deg rounding
    np.testing.assert_allclose(back[:, 2], e[:, 2], atol=0.5e-3)


@pytest.mark.parametrize("reach_m", [1.0, 1000.0, 50_000.0])
def test_round_trip(reach_m: float) -> None:
    e = offsets(200, reach_m, seed=1)
    np.testing.assert_allclose(lat_lon_alt2enu(enu2lat_lon_alt(e, ULURU), ULURU), e, atol=1e-6)


@pytest.mark.parametrize("lat_deg", [-25.3444, 0.0, 60.0])
def test_against_the_wgs84_tangent_plane_the_difference_is_the_spheres(lat_deg: float) -> None:
    """pymap3d's ENU on WGS-84 (a tangent plane at the ellipsoid): ours is the same up to
    the sphere's scale (its radius over the ellipsoid's radii of curvature at home, with
    the altitude: metres at a kilometre) and the tangent plane's drop below the altitude
    (d^2 / 2R, 8 cm at a kilometre); past those, within 1 mm over ±1 km."""
    home = GeodeticPoint(lat_deg, 131.0369, 863.0)
    e = offsets(300, 1000.0, seed=2)
    lla = enu2lat_lon_alt(e, home)
    east, north, up = pymap3d.geodetic2enu(lla[:, 0], lla[:, 1], lla[:, 2], lat_deg,
                                           home.lon_deg, home.alt_amsl_m)  # fmt: skip
    wgs84 = pymap3d.Ellipsoid.from_name("wgs84")
    e2 = wgs84.eccentricity**2
    w = 1.0 - e2 * math.sin(math.radians(lat_deg)) ** 2
    n_m, m_m = wgs84.semimajor_axis / math.sqrt(w), wgs84.semimajor_axis * (1 - e2) / w**1.5
    assert np.max(np.abs(north - e[:, 1])) > 1.0  # the difference is real: metres
    np.testing.assert_allclose(east * EARTH_RADIUS_M / (n_m + lla[:, 2]), e[:, 0], atol=1e-3)
    np.testing.assert_allclose(north * EARTH_RADIUS_M / (m_m + lla[:, 2]), e[:, 1], atol=1e-3)
    drop = (e[:, 0] ** 2 + e[:, 1] ** 2) / (2 * EARTH_RADIUS_M)
    np.testing.assert_allclose(up, e[:, 2] - drop, atol=1e-3)


def test_across_the_antimeridian_and_near_a_pole() -> None:
    home = GeodeticPoint(10.0, 179.9995, 0.0)
    lla = enu2lat_lon_alt([[200.0, 0.0, 5.0]], home)
    assert -180.0 <= lla[0, 1] < -179.99  # wrapped, east of home
    np.testing.assert_allclose(lat_lon_alt2enu(lla, home), [[200.0, 0.0, 5.0]], atol=1e-6)
    polar = GeodeticPoint(89.9995, 0.0, 0.0)
    e = np.array([[30.0, 40.0, 1.0], [-50.0, 20.0, 2.0]])
    np.testing.assert_allclose(lat_lon_alt2enu(enu2lat_lon_alt(e, polar), polar), e, atol=1e-6)


def test_home_itself_and_no_points() -> None:
    at_home = [[ULURU.lat_deg, ULURU.lon_deg, ULURU.alt_amsl_m + 2.0]]
    np.testing.assert_array_equal(lat_lon_alt2enu(at_home, ULURU), [[0.0, 0.0, 2.0]])
    assert lat_lon_alt2enu(np.zeros((0, 3)), ULURU).shape == (0, 3)
    assert enu2lat_lon_alt(np.zeros((0, 3)), ULURU).shape == (0, 3)


def test_bad_input_is_refused_quoting_it() -> None:
    with pytest.raises(ValueError, match=r"lat_lon_alt must have shape \(N, 3\), got \(3,\)"):
        lat_lon_alt2enu([1.0, 2.0, 3.0], ULURU)
    with pytest.raises(ValueError, match=r"lat_lon_alt\[1\]: latitude must be in \[-90, 90\]"):
        lat_lon_alt2enu([[0.0, 0.0, 0.0], [91.0, 0.0, 0.0]], ULURU)
    with pytest.raises(ValueError, match="longitude in \\[-180, 180\\] deg, got \\[0.0, 181.0\\]"):
        lat_lon_alt2enu([[0.0, 181.0, 0.0]], ULURU)
    with pytest.raises(ValueError, match="lat_lon_alt must be finite"):
        lat_lon_alt2enu([[0.0, math.nan, 0.0]], ULURU)
    with pytest.raises(ValueError, match=r"enu must be finite, shape \(N, 3\), got shape \(2,\)"):
        enu2lat_lon_alt([1.0, 2.0], ULURU)
    for bad in ((91.0, 0.0, 0.0), (0.0, -180.5, 0.0), (0.0, 0.0, math.inf), (math.nan, 0, 0)):
        with pytest.raises(ValueError, match="expected finite latitude in \\[-90, 90\\] deg"):
            GeodeticPoint(*bad)
