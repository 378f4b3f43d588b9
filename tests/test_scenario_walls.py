"""Tests of the ``wall-opening`` scenes (planning/scenario_walls.py).

The opening is found again from the four boxes in the wall's own frame (u across the
wall, v along it), and the path the docstring promises is checked with the exact surface
distances of tests/test_scenarios.py.  The generic promises (endpoints, bounds, seeds,
the scene-file keys) are tested there for every family.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_scenarios import is_solvable, nearest_surface

from outcrop.planning.scenario_walls import (
    MAX_OPENING_M,
    MIN_OPENING_M,
    OPENING_PATH_CLEARANCE_M,
)
from outcrop.planning.scenarios import VEHICLE_RADIUS_M, generate

SEEDS = range(200, 212)


def wall_frame(scene: dict) -> dict:
    """The wall's yaw, thickness, normal, opening centre (world) and opening size [m]."""
    walls = scene["obstacles"]
    assert len(walls) == 4 and all(w["type"] == "box" for w in walls)
    yaws = {w["yaw_deg"] for w in walls}
    thick = {w["size"][0] for w in walls}
    assert len(yaws) == 1 and len(thick) == 1  # one wall, in one piece
    yaw = math.radians(yaws.pop())
    normal = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    along = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    height = scene["bounds"]["max"][2]
    sides = sorted(
        (w for w in walls if math.isclose(w["size"][2], height, abs_tol=1e-4)),
        key=lambda w: float(along @ np.asarray(w["center"])),
    )
    sill, lintel = sorted((w for w in walls if w not in sides), key=lambda w: w["center"][2])
    assert len(sides) == 2
    v_lo = float(along @ np.asarray(sides[0]["center"])) + 0.5 * sides[0]["size"][1]
    v_hi = float(along @ np.asarray(sides[1]["center"])) - 0.5 * sides[1]["size"][1]
    z_lo = sill["center"][2] + 0.5 * sill["size"][2]
    z_hi = lintel["center"][2] - 0.5 * lintel["size"][2]
    u_wall = float(normal @ np.asarray(sides[0]["center"]))
    centre = u_wall * normal + 0.5 * (v_lo + v_hi) * along
    centre[2] = 0.5 * (z_lo + z_hi)
    return {
        "yaw_deg": math.degrees(yaw),
        "thickness_m": thick.pop(),
        "normal": normal,
        "centre": centre,
        "width_m": v_hi - v_lo,
        "height_m": z_hi - z_lo,
        "sill_top_m": z_lo,
        "lintel_bottom_m": z_hi,
    }


@pytest.mark.parametrize("seed", SEEDS)
def test_the_opening_is_within_the_promised_size(seed: int) -> None:
    w = wall_frame(generate("wall-opening", seed))
    for side in (w["width_m"], w["height_m"]):
        assert MIN_OPENING_M - 1e-3 <= side <= MAX_OPENING_M + 1e-3
    near_square = 0.85 - 1e-3 <= w["height_m"] / w["width_m"] <= 1.15 + 1e-3
    clipped = min(abs(w["height_m"] - MIN_OPENING_M), abs(w["height_m"] - MAX_OPENING_M)) < 1e-3
    assert near_square or clipped
    assert 0.3 - 1e-3 <= w["thickness_m"] <= 2.0 + 1e-3
    assert abs(w["yaw_deg"]) <= 8.0 + 1e-3


@pytest.mark.parametrize("seed", SEEDS)
def test_the_wall_spans_the_bounds_from_floor_to_ceiling(seed: int) -> None:
    scene = generate("wall-opening", seed)
    lo, hi = np.asarray(scene["bounds"]["min"]), np.asarray(scene["bounds"]["max"])
    w = wall_frame(scene)
    assert w["sill_top_m"] >= lo[2] + 0.3 - 1e-3 and w["lintel_bottom_m"] <= hi[2] - 0.3 + 1e-3
    # the y bounds are the wall's extent: it reaches both
    halves = []
    for ob in scene["obstacles"]:
        yaw = math.radians(ob["yaw_deg"])
        sx, sy = ob["size"][0], ob["size"][1]
        halves.append(0.5 * (abs(math.sin(yaw)) * sx + abs(math.cos(yaw)) * sy))
    ys = [
        (ob["center"][1] - h, ob["center"][1] + h)
        for ob, h in zip(scene["obstacles"], halves, strict=True)
    ]
    assert min(a for a, _ in ys) == pytest.approx(lo[1], abs=2e-4)
    assert max(b for _, b in ys) == pytest.approx(hi[1], abs=2e-4)


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_closing_the_opening_leaves_no_way_round(seed: int) -> None:
    scene = generate("wall-opening", seed)
    assert is_solvable(scene, centre_clearance_m=0.05)
    w = wall_frame(scene)
    plug = {
        "type": "box",
        "center": [float(v) for v in w["centre"]],
        "size": [w["thickness_m"], w["width_m"] + 0.1, w["height_m"] + 0.1],
        "yaw_deg": w["yaw_deg"],
    }
    scene["obstacles"].append(plug)
    assert not is_solvable(scene, centre_clearance_m=0.05)


@pytest.mark.parametrize("seed", SEEDS)
def test_the_path_through_the_opening_keeps_the_promised_clearance(seed: int) -> None:
    scene = generate("wall-opening", seed)
    w = wall_frame(scene)
    reach = 0.5 * w["thickness_m"] + 1.35
    start, goal = np.asarray(scene["start"]), np.asarray(scene["goal"])
    assert float(w["normal"] @ (start - w["centre"])) < -reach < reach
    assert float(w["normal"] @ (goal - w["centre"])) > reach
    corners = [start, w["centre"] - reach * w["normal"], w["centre"] + reach * w["normal"], goal]
    path = np.vstack(
        [np.linspace(a, b, 1000) for a, b in zip(corners[:-1], corners[1:], strict=True)]
    )
    lo, hi = np.asarray(scene["bounds"]["min"]), np.asarray(scene["bounds"]["max"])
    assert np.all(path >= lo + VEHICLE_RADIUS_M) and np.all(path <= hi - VEHICLE_RADIUS_M)
    assert nearest_surface(scene, path).min() >= VEHICLE_RADIUS_M + OPENING_PATH_CLEARANCE_M


def test_the_scenes_vary_in_size_and_place() -> None:
    scenes = [generate("wall-opening", seed) for seed in SEEDS]
    spans = np.array([np.subtract(s["bounds"]["max"], s["bounds"]["min"]) for s in scenes])
    assert np.ptp(spans, axis=0).min() > 2.0  # bounds of varied size on every axis
    heights = [wall_frame(s)["centre"][2] for s in scenes]
    assert np.ptp(heights) > 1.0  # openings at varied heights
