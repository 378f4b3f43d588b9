"""Tests of the seeded benchmark scenes (planning/scenarios.py).

The geometry is checked here with its own exact distance functions (not the module's), and
solvability with a grid search: a cell of the grid is free when its centre is at least
``0.95 m + half a cell`` from every obstacle surface, so a chain of face-adjacent free cells
is a piecewise-straight path whose every point keeps the 0.95 m the scenes promise.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import ndimage

from outcrop.planning.scenarios import (
    ENDPOINT_CLEARANCE_M,
    FAMILIES,
    FLIGHT_ONLY_FAMILIES,
    PATH_CLEARANCE_M,
    VEHICLE_RADIUS_M,
    generate,
)

SEEDS = range(5)
PATH_CENTRE_CLEARANCE_M = VEHICLE_RADIUS_M + PATH_CLEARANCE_M  # 0.95 m
ENDPOINT_CENTRE_CLEARANCE_M = VEHICLE_RADIUS_M + ENDPOINT_CLEARANCE_M  # 1.35 m
BLOCKED_BY_DESIGN = ("thesis-2d", "thesis-3d", "u-trap", "window", "outcrop", "tall-face")
NARROW_BY_DESIGN = ("wall-opening",)  # less path clearance: tests/test_scenario_walls.py


def surface_distance(obstacle: dict, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] from points (..., 3) to an obstacle's surface (< 0 inside)."""
    p = np.asarray(points, dtype=np.float64) - np.asarray(obstacle["center"], dtype=np.float64)
    if obstacle["type"] == "sphere":
        return np.linalg.norm(p, axis=-1) - obstacle["radius"]
    if obstacle["type"] == "cylinder":
        q = np.stack(
            [
                np.hypot(p[..., 0], p[..., 1]) - obstacle["radius"],
                np.abs(p[..., 2]) - 0.5 * obstacle["height"],
            ],
            axis=-1,
        )
    elif obstacle["type"] == "box":
        yaw = math.radians(obstacle["yaw_deg"])
        c, s = math.cos(yaw), math.sin(yaw)
        local = np.stack(
            [c * p[..., 0] + s * p[..., 1], -s * p[..., 0] + c * p[..., 1], p[..., 2]], axis=-1
        )
        q = np.abs(local) - 0.5 * np.asarray(obstacle["size"], dtype=np.float64)
    else:
        raise AssertionError(f"unexpected obstacle type {obstacle['type']!r}")
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    return outside + np.minimum(q.max(axis=-1), 0.0)


def nearest_surface(scene: dict, points: np.ndarray) -> np.ndarray:
    """Distance [m] from points (..., 3) to the nearest obstacle surface."""
    return np.min([surface_distance(o, points) for o in scene["obstacles"]], axis=0)


def half_extent(obstacle: dict) -> np.ndarray:
    """Half sizes (3,) of the world-axis-aligned box around an obstacle [m]."""
    if obstacle["type"] == "box":
        hx, hy, hz = 0.5 * np.asarray(obstacle["size"])
        yaw = math.radians(obstacle["yaw_deg"])
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        return np.array([c * hx + s * hy, s * hx + c * hy, hz])
    r = obstacle["radius"]
    h = 0.5 * obstacle["height"] if obstacle["type"] == "cylinder" else r
    return np.array([r, r, h])


def is_solvable(
    scene: dict, cell_m: float = 0.25, centre_clearance_m: float = PATH_CENTRE_CLEARANCE_M
) -> bool:
    """True when a grid path joins start and goal keeping ``centre_clearance_m`` (by
    default the 0.95 m the scenes promise) from every surface."""
    lo = np.asarray(scene["bounds"]["min"]) + VEHICLE_RADIUS_M
    hi = np.asarray(scene["bounds"]["max"]) - VEHICLE_RADIUS_M
    shape = np.floor((hi - lo) / cell_m).astype(int) + 1
    axes = [lo[k] + cell_m * np.arange(shape[k]) for k in range(3)]
    threshold_m = centre_clearance_m + 0.5 * cell_m
    occupied = np.zeros(shape, dtype=bool)
    for ob in scene["obstacles"]:
        reach = half_extent(ob) + threshold_m
        c = np.asarray(ob["center"])
        i0 = np.clip(np.floor((c - reach - lo) / cell_m).astype(int), 0, shape)
        i1 = np.clip(np.ceil((c + reach - lo) / cell_m).astype(int) + 1, 0, shape)
        if np.any(i1 <= i0):
            continue
        sub = np.stack(
            np.meshgrid(*[axes[k][i0[k] : i1[k]] for k in range(3)], indexing="ij"), axis=-1
        )
        block = (slice(i0[0], i1[0]), slice(i0[1], i1[1]), slice(i0[2], i1[2]))
        occupied[block] |= surface_distance(ob, sub) < threshold_m
    labels, _ = ndimage.label(~occupied)  # face (6-) connectivity

    def cell(p: list) -> tuple[int, ...]:
        return tuple(np.clip(np.round((np.asarray(p) - lo) / cell_m).astype(int), 0, shape - 1))

    start_label, goal_label = labels[cell(scene["start"])], labels[cell(scene["goal"])]
    return bool(start_label != 0 and start_label == goal_label)


def segment_clearance(scene: dict, step_m: float = 0.02) -> float:
    """Smallest distance [m] from the straight segment start→goal to an obstacle surface."""
    a, b = np.asarray(scene["start"]), np.asarray(scene["goal"])
    n = int(np.linalg.norm(b - a) / step_m) + 2
    t = np.linspace(0.0, 1.0, n)[:, None]
    return float(nearest_surface(scene, a + t * (b - a)).min())


# ----------------------------------------------------------------------------------------


def test_families_are_the_documented_eleven_in_order() -> None:
    assert FAMILIES == (
        "thesis-2d",
        "thesis-3d",
        "forest",
        "dense-forest",
        "u-trap",
        "window",
        "goal-beside-obstacle",
        "outcrop",
        "wall-opening",
        "tall-face",
        "forest-dense",
    )


@pytest.mark.parametrize("family", FAMILIES)
def test_same_family_and_seed_give_identical_scene(family: str) -> None:
    assert generate(family, 7) == generate(family, 7)


@pytest.mark.parametrize("family", FAMILIES)
def test_different_seeds_give_different_scenes(family: str) -> None:
    scenes = [
        json.dumps({k: v for k, v in generate(family, s).items() if k != "name"}) for s in SEEDS
    ]
    assert len(set(scenes)) == len(scenes)


def test_families_do_not_share_random_streams() -> None:
    a, b = generate("thesis-2d", 0), generate("goal-beside-obstacle", 0)
    assert a["goal"][0] != b["goal"][0]  # both draw the line length first


@pytest.mark.parametrize("family", FAMILIES)
def test_scene_has_the_scene_file_keys_and_is_json(family: str) -> None:
    scene = generate(family, 3)
    assert set(scene) == {"name", "bounds", "start", "goal", "vehicle", "obstacles"}
    assert scene["name"] == f"{family}-003"
    assert set(scene["bounds"]) == {"min", "max"}
    assert scene["vehicle"] == {"radius_m": VEHICLE_RADIUS_M}
    keys = {
        "box": {"type", "center", "size", "yaw_deg"},
        "cylinder": {"type", "center", "radius", "height"},
        "sphere": {"type", "center", "radius"},
    }
    for ob in scene["obstacles"]:
        assert set(ob) == keys[ob["type"]]
    assert json.loads(json.dumps(scene)) == scene
    assert 1 <= len(scene["obstacles"]) <= 90


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_start_and_goal_keep_their_clearance(family: str, seed: int) -> None:
    scene = generate(family, seed)
    lo, hi = np.asarray(scene["bounds"]["min"]), np.asarray(scene["bounds"]["max"])
    for p in (scene["start"], scene["goal"]):
        assert np.all(np.asarray(p) - lo >= ENDPOINT_CLEARANCE_M)
        assert np.all(hi - np.asarray(p) >= ENDPOINT_CLEARANCE_M)
        assert nearest_surface(scene, np.asarray(p)) >= ENDPOINT_CENTRE_CLEARANCE_M


@pytest.mark.parametrize("family", FAMILIES + FLIGHT_ONLY_FAMILIES)
@pytest.mark.parametrize("seed", range(12))
def test_obstacles_lie_inside_the_bounds(family: str, seed: int) -> None:
    scene = generate(family, seed)
    lo, hi = np.asarray(scene["bounds"]["min"]), np.asarray(scene["bounds"]["max"])
    for ob in scene["obstacles"]:
        c, h = np.asarray(ob["center"]), half_extent(ob)
        assert np.all(c - h >= lo - 1e-9) and np.all(c + h <= hi + 1e-9), ob


@pytest.mark.parametrize("family", [f for f in FAMILIES if f not in NARROW_BY_DESIGN])
@pytest.mark.parametrize("seed", SEEDS)
def test_scene_is_solvable_with_the_promised_clearance(family: str, seed: int) -> None:
    assert is_solvable(generate(family, seed))


@pytest.mark.parametrize("family", BLOCKED_BY_DESIGN)
@pytest.mark.parametrize("seed", SEEDS)
def test_straight_line_is_blocked_where_designed(family: str, seed: int) -> None:
    assert segment_clearance(generate(family, seed)) < PATH_CENTRE_CLEARANCE_M


def test_grid_search_finds_a_wall_with_no_gap_unsolvable() -> None:
    # The checker itself must be able to fail: close the window of a window scene.
    scene = generate("window", 0)
    walls = scene["obstacles"]
    x, thick = walls[0]["center"][0], walls[0]["size"][0]
    width, height = scene["bounds"]["max"][1], scene["bounds"]["max"][2]
    scene["obstacles"] = [
        {
            "type": "box",
            "center": [x, width / 2, height / 2],
            "size": [thick, width, height],
            "yaw_deg": 0.0,
        }
    ]
    assert not is_solvable(scene)


def test_thesis_scenes_have_five_obstacles_about_20_m_apart() -> None:
    for family in ("thesis-2d", "thesis-3d"):
        for seed in SEEDS:
            scene = generate(family, seed)
            assert len(scene["obstacles"]) == 5
            length = np.linalg.norm(np.subtract(scene["goal"], scene["start"]))
            assert 18.0 <= length <= 22.0


def test_thesis_2d_obstacles_span_floor_to_ceiling() -> None:
    scene = generate("thesis-2d", 1)
    ceiling = scene["bounds"]["max"][2]
    for ob in scene["obstacles"]:
        assert ob["type"] in ("box", "cylinder")
        c, h = np.asarray(ob["center"]), half_extent(ob)
        assert c[2] - h[2] == pytest.approx(0.0) and c[2] + h[2] == pytest.approx(ceiling)


def test_forest_pillars_follow_the_ego_planner_layout() -> None:
    for seed in SEEDS:
        scene = generate("forest", seed)
        pillars = scene["obstacles"]
        assert len(pillars) == 30
        assert scene["bounds"] == {"min": [0.0, 0.0, 0.0], "max": [50.0, 50.0, 10.0]}
        xy = np.array([p["center"][:2] for p in pillars])
        r = np.array([p["radius"] for p in pillars])
        h = np.array([p["height"] for p in pillars])
        assert np.all((r >= 0.3) & (r <= 0.8)) and np.all((h >= 3.0) & (h <= 7.0))
        assert np.allclose([p["center"][2] for p in pillars], h / 2)  # standing on the floor
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) - r[:, None] - r[None]
        assert gaps[~np.eye(len(r), dtype=bool)].min() >= 1.0 - 1e-3
        a, b = np.asarray(scene["start"]), np.asarray(scene["goal"])
        assert 45.0 <= np.linalg.norm(b - a) <= 50.0
        assert 1.5 <= a[2] <= 2.0 and 1.5 <= b[2] <= 2.0
        u = (b[:2] - a[:2]) / np.linalg.norm(b[:2] - a[:2])
        d = np.abs(u[0] * (xy[:, 1] - a[1]) - u[1] * (xy[:, 0] - a[0]))  # from the line
        assert np.sum(d - r < 0.5 + 1e-3) >= 3  # a few pillars near the straight line


def test_dense_forest_pillars_reach_the_ceiling_and_leave_passable_gaps() -> None:
    for seed in SEEDS:
        scene = generate("dense-forest", seed)
        pillars = scene["obstacles"]
        assert 60 <= len(pillars) <= 80
        ceiling = scene["bounds"]["max"][2]
        assert all(p["height"] == ceiling for p in pillars)
        xy = np.array([p["center"][:2] for p in pillars])
        r = np.array([p["radius"] for p in pillars])
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) - r[:, None] - r[None]
        assert gaps[~np.eye(len(r), dtype=bool)].min() >= 2 * PATH_CENTRE_CLEARANCE_M


def test_window_is_off_the_straight_line_but_passable() -> None:
    for seed in SEEDS:
        scene = generate("window", seed)
        walls = scene["obstacles"]
        assert len(walls) == 4
        # The four slabs close the whole cross-section of the bounds but for the window.
        width, height = scene["bounds"]["max"][1], scene["bounds"]["max"][2]
        area = sum(w["size"][1] * w["size"][2] for w in walls)
        window_area = width * height - area
        assert window_area >= 2.6 * 2.6 - 1e-3
        assert scene["start"][0] < walls[0]["center"][0] < scene["goal"][0]


def test_goal_beside_obstacle_goal_is_close_to_one_obstacle() -> None:
    for seed in range(40):
        scene = generate("goal-beside-obstacle", seed)
        d = [float(surface_distance(o, np.asarray(scene["goal"]))) for o in scene["obstacles"]]
        assert ENDPOINT_CENTRE_CLEARANCE_M <= d[0] <= 1.9 + 1e-3
        assert 2 <= len(d) - 1 <= 4


def test_outcrop_has_face_buttresses_overhang_and_boulders() -> None:
    for seed in SEEDS:
        scene = generate("outcrop", seed)
        types = [o["type"] for o in scene["obstacles"]]
        assert 3 <= types.count("sphere") <= 6
        a, b = np.asarray(scene["start"]), np.asarray(scene["goal"])
        assert 30.0 <= np.linalg.norm(b - a) <= 40.5
        # Something hangs above the flight line: a box whose bottom is well above the ground.
        boxes = [o for o in scene["obstacles"] if o["type"] == "box"]
        bottoms = [o["center"][2] - 0.5 * o["size"][2] for o in boxes]
        assert max(bottoms) >= max(a[2], b[2]) + 2.0


@pytest.mark.parametrize("family", FAMILIES)
def test_many_seeds_generate(family: str) -> None:
    # No seed should hit the placement fallbacks; generation alone is cheap.
    names = {generate(family, seed)["name"] for seed in range(30)}
    assert len(names) == 30


def test_unknown_family_is_refused_with_the_valid_names() -> None:
    with pytest.raises(ValueError, match=r"unknown scene family 'jungle'.*thesis-2d.*outcrop"):
        generate("jungle", 0)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_bad_seed_is_refused(seed: object) -> None:
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        generate("forest", seed)  # type: ignore[arg-type]
