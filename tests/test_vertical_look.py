"""A narrow sensor's look above and below an opening (``outcrop.flight.vertical_look``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from outcrop.flight.vertical_look import LookConfig, Nod, VerticalLook
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_types import MappingConfig
from outcrop.planning.box_geometry import BoxGeometry

LO, HI = np.array([0.0, -10.0, 0.0]), np.array([20.0, 10.0, 8.0])
# two posts at x = 10, 1.5 m either side of the line y = 0 (an opening 3 m wide)
POSTS_LO = np.array([[9.8, 1.5, 0.0], [9.8, -2.0, 0.0]])
POSTS_HI = np.array([[10.2, 2.0, 8.0], [10.2, -1.5, 8.0]])
PATH = np.column_stack([np.linspace(7.0, 12.0, 26), np.zeros(26), np.full(26, 3.0)])
ALONG = np.tile([1.0, 0.0, 0.0], (26, 1))


def look(seen: OccupancyMap | None = None) -> VerticalLook:
    seen = seen if seen is not None else OccupancyMap(MappingConfig(resolution_m=0.2))
    return VerticalLook(seen, LO, HI, tube_m=1.0, keep_m=0.9, half_vfov_rad=math.radians(7.5))


def geometry(lo: np.ndarray = POSTS_LO, hi: np.ndarray = POSTS_HI) -> BoxGeometry:
    return BoxGeometry(lo, hi, 3.0)


def test_a_nod_rises_and_comes_back_then_sinks_and_comes_back() -> None:
    nod = Nod(np.zeros(3), np.zeros(3), 10.0, up_m=0.6, down_m=0.3, speed_m_s=1.0)
    assert math.isclose(nod.duration_s, math.pi * 0.9)
    t = np.linspace(10.0, 10.0 + nod.duration_s, 2001)
    dz, vz = np.array([nod.offset(v) for v in t]).T
    assert math.isclose(dz.max(), 0.6, abs_tol=1e-3) and math.isclose(dz.min(), -0.3, abs_tol=1e-3)
    assert np.argmax(dz) < np.argmin(dz)  # up first
    assert np.max(np.abs(vz)) <= 1.0 + 1e-9
    assert np.allclose(np.gradient(dz, t)[5:-5], vz[5:-5], atol=0.02)  # the rate is dz/dt
    assert nod.offset(9.0) == (0.0, 0.0) and nod.offset(20.0) == (0.0, 0.0)
    assert not nod.is_done(10.0 + nod.duration_s - 0.01) and nod.is_done(10.0 + nod.duration_s)
    only_down = Nod(np.zeros(3), np.zeros(3), 0.0, up_m=0.0, down_m=0.5, speed_m_s=1.0)
    assert only_down.offset(0.25 * only_down.duration_s)[0] < -0.3


def test_an_opening_between_obstacles_is_a_gate_until_looked_at() -> None:
    v = look()
    gate = v.find_gate(PATH, ALONG, geometry())
    assert gate is not None
    i, run = gate
    assert 9.7 <= PATH[i, 0] <= 10.0  # where the posts begin
    assert np.all((run[:, 0] >= 9.7) & (run[:, 0] <= 10.3))  # the stretch between them
    nod = v.plan_nod(0.0, np.array([6.5, 0.0, 3.0]), run, geometry())
    assert nod is not None and v.n_nods == 1
    # from 3.3 m the band reaches ±0.43 m: the nod makes up the rest of 1 m + margin
    need = 1.0 + v.config.margin_m - (PATH[i, 0] - 6.5) * math.tan(math.radians(7.5))
    assert math.isclose(nod.up_m, need) and math.isclose(nod.down_m, need)
    assert v.find_gate(PATH, ALONG, geometry()) is None  # looked at once
    # a later path through the same opening 0.6 m lower has another tube to see
    low = PATH - np.array([0.0, 0.0, 0.6])
    again = v.find_gate(low, ALONG, geometry())
    assert again is not None and math.isclose(low[again[0], 2], 2.4)
    assert v.find_gate(PATH - np.array([0.0, 0.0, 0.2]), ALONG, geometry()) is None


def test_an_obstacle_on_one_side_only_is_no_gate() -> None:
    one = geometry(POSTS_LO[:1], POSTS_HI[:1])
    assert look().find_gate(PATH, ALONG, one) is None


def _seen_column(seen: OccupancyMap, top_m: float, bottom_m: float | None) -> None:
    """Rays from the opening's line straight up and down, ending at those heights."""
    for x in np.arange(9.65, 10.4, 0.1):
        for z in (top_m, bottom_m) if bottom_m is not None else (top_m,):
            seen.insert_points(np.array([[x, 0.0, z]]), np.array([x, 0.0, 3.0]))


def test_a_tube_seen_free_or_closed_needs_no_look() -> None:
    free = OccupancyMap(MappingConfig(resolution_m=0.2))
    _seen_column(free, 4.6, 1.4)  # free 1.6 m up and down
    assert look(free).find_gate(PATH, ALONG, geometry()) is None
    sill = OccupancyMap(MappingConfig(resolution_m=0.2))
    _seen_column(sill, 4.6, 2.4)  # a sill 0.6 m below: seen, the planner keeps off it
    assert look(sill).find_gate(PATH, ALONG, geometry()) is None
    half = OccupancyMap(MappingConfig(resolution_m=0.2))
    _seen_column(half, 4.6, None)  # seen above only
    v = look(half)
    gate = v.find_gate(PATH, ALONG, geometry())
    assert gate is not None
    nod = v.plan_nod(0.0, np.array([6.5, 0.0, 3.0]), gate[1], geometry())
    assert nod is not None and nod.up_m == 0.0 and nod.down_m > 0.5  # down only


def test_the_nod_keeps_off_mapped_obstacles_and_the_bounds() -> None:
    anchor = np.array([6.5, 0.0, 1.5])  # 1.5 m up: the bounds leave 0.5 m down
    roof_lo, roof_hi = np.array([[6.0, -1.0, 2.9]]), np.array([[7.0, 1.0, 3.5]])
    low_lo, low_hi = np.array([[6.0, -1.0, 1.95]]), np.array([[7.0, 1.0, 2.5]])
    lo, hi = np.vstack([POSTS_LO, roof_lo]), np.vstack([POSTS_HI, roof_hi])
    v = look()
    run = np.array([[10.0, 0.0, 1.5]])
    nod = v.plan_nod(0.0, anchor, run, geometry(lo, hi))
    assert nod is not None
    assert nod.up_m <= 2.9 - 0.9 - 1.5 + 1e-9  # keeps 0.9 m below the roof
    assert nod.down_m <= 0.5 + 1e-9  # keeps the tube (1 m) above the floor
    low = geometry(np.vstack([POSTS_LO, low_lo]), np.vstack([POSTS_HI, low_hi]))
    blocked = v.plan_nod(0.0, np.array([6.5, 0.0, 1.0]), run + [0, 5, 0], low)
    assert blocked is None  # no room either way: a roof 0.95 m up, the floor's 1 m below


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="standoff_m"):
        LookConfig(standoff_m=0.0)
    with pytest.raises(ValueError, match="min_ahead_m"):
        LookConfig(min_ahead_m=6.0)


def test_a_gate_below_the_anchor_is_looked_at_about_its_own_height() -> None:
    # the path descends 1 m to the opening: its tube is below the anchor, so the nod goes
    # down by the tube's depth below the anchor less what the band already reaches
    v = look()
    anchor, run = np.array([6.5, 0.0, 4.0]), np.array([[10.0, 0.0, 3.0]])
    nod = v.plan_nod(0.0, anchor, run, geometry())
    assert nod is not None
    band = 3.5 * math.tan(math.radians(7.5))
    assert math.isclose(nod.down_m, 1.0 + 1.0 + v.config.margin_m - band)
    assert nod.up_m == 0.0  # the band from 1 m above the gate reaches over its tube


def test_an_opening_whose_sides_are_mapped_from_just_above_the_path_is_a_gate() -> None:
    # the posts seen only from 3.3 m up (a descent along the wall mapped them to its height)
    lo, hi = POSTS_LO + np.array([0.0, 0.0, 3.3]), POSTS_HI
    assert look().find_gate(PATH, ALONG, geometry(lo, hi)) is not None
    high = POSTS_LO + np.array([0.0, 0.0, 4.0])  # a metre up: beside something else
    assert look().find_gate(PATH, ALONG, geometry(high, hi)) is None
