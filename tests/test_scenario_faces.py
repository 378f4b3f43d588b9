"""Tests of the scene families ``tall-face``, ``standoff`` and ``forest-dense``.

Distances are the real geometry's (``scene_from_dict(d).geometry``, what the planners and
the simulated sensors see) or the exact ones of ``test_scenarios``.

The families ``outcrop`` and ``forest`` share code with the new families; their scenes are
pinned by a digest of seeds 0–29 taken before that code was shared, so a refactor that
changes a single number of them fails here.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
from scipy import ndimage
from test_scenarios import (
    ENDPOINT_CENTRE_CLEARANCE_M,
    PATH_CENTRE_CLEARANCE_M,
    nearest_surface,
    segment_clearance,
    surface_distance,
)

from outcrop.planning.geometry import SceneGeometry
from outcrop.planning.planner import PlannerConfig, plan_scene
from outcrop.planning.result import PlanStatus
from outcrop.planning.scenario_faces import goal_standoff_m
from outcrop.planning.scenarios import (
    ENDPOINT_CLEARANCE_M,
    FAMILIES,
    FLIGHT_ONLY_FAMILIES,
    VEHICLE_RADIUS_M,
    generate,
)
from outcrop.planning.scene import scene_from_dict

PINNED_SHA256 = {
    "outcrop": "b5af5a5a7728625c720bb0cecf101c5d352155cd95ee3ff174530bdc087867cc",
    "forest": "6398f78bec931e891e516381b02facf1ddd023c086e5820a19769c2b6622936a",
}


def scenes_digest(family: str, seeds: range) -> str:
    """SHA-256 of the JSON of ``family``'s scenes for ``seeds``, keys sorted."""
    digest = hashlib.sha256()
    for seed in seeds:
        digest.update(json.dumps(generate(family, seed), sort_keys=True).encode())
    return digest.hexdigest()


@pytest.mark.parametrize("family", sorted(PINNED_SHA256))
def test_shared_code_leaves_the_older_families_unchanged(family: str) -> None:
    assert scenes_digest(family, range(30)) == PINNED_SHA256[family]


def test_digest_sees_a_change_of_one_seed() -> None:
    assert scenes_digest("outcrop", range(1, 31)) != PINNED_SHA256["outcrop"]


# ----------------------------------------------------------------------------------------
# The new families
# ----------------------------------------------------------------------------------------

SEEDS = range(30)
NEW_FAMILIES = ("tall-face", "standoff", "forest-dense")


def geometry(scene: dict) -> SceneGeometry:
    """The real distances of a generated scene (the planners' and the simulator's)."""
    return scene_from_dict(scene).geometry


def inside_margin(scene: dict, point: list[float]) -> float:
    """Smallest distance [m] from ``point`` to a face of the bounds (< 0 outside)."""
    lo, hi = np.asarray(scene["bounds"]["min"]), np.asarray(scene["bounds"]["max"])
    p = np.asarray(point)
    return float(min((p - lo).min(), (hi - p).min()))


def face_segments(scene: dict) -> list[dict]:
    """The face's boxes: those behind the face front (centre at y < 0, rock at y < 0)."""
    return [o for o in scene["obstacles"] if o["type"] == "box" and o["center"][1] < 0.0]


def standoff_kind(scene: dict) -> str:
    """``buttress`` or ``overhang``: the feature the goal stands off (the last obstacle)."""
    feature = scene["obstacles"][-1]
    bottom = feature["center"][2] - 0.5 * feature["size"][2]
    return "buttress" if bottom == pytest.approx(0.0) else "overhang"


@pytest.mark.parametrize("family", NEW_FAMILIES)
def test_new_families_are_deterministic_and_differ_by_seed(family: str) -> None:
    assert generate(family, 11) == generate(family, 11)
    scenes = {
        json.dumps({k: v for k, v in generate(family, s).items() if k != "name"}) for s in SEEDS
    }
    assert len(scenes) == len(SEEDS)


def test_standoff_is_generated_but_not_a_planner_bench_family() -> None:
    assert FLIGHT_ONLY_FAMILIES == ("standoff",)
    assert "standoff" not in FAMILIES
    assert "tall-face" in FAMILIES and "forest-dense" in FAMILIES
    assert generate("standoff", 4)["name"] == "standoff-004"


@pytest.mark.parametrize("family", NEW_FAMILIES)
@pytest.mark.parametrize("seed", SEEDS)
def test_start_and_goal_keep_their_promised_clearance(family: str, seed: int) -> None:
    scene = generate(family, seed)
    geo = geometry(scene)
    assert geo.nearest_distance(scene["start"]) >= ENDPOINT_CENTRE_CLEARANCE_M
    assert inside_margin(scene, scene["start"]) >= ENDPOINT_CLEARANCE_M
    assert inside_margin(scene, scene["goal"]) >= ENDPOINT_CLEARANCE_M
    d_goal = geo.nearest_distance(scene["goal"])
    if family == "standoff":
        assert 0.6 <= d_goal <= 1.0
        assert goal_standoff_m(scene) == d_goal
    else:
        assert d_goal >= ENDPOINT_CENTRE_CLEARANCE_M


@pytest.mark.parametrize("seed", SEEDS)
def test_tall_face_seals_the_bounds_from_floor_to_ceiling(seed: int) -> None:
    scene = generate("tall-face", seed)
    (x0, _, _), (x1, _, ceiling) = scene["bounds"]["min"], scene["bounds"]["max"]
    assert 8.0 <= ceiling <= 14.0
    face = face_segments(scene)
    assert all(o["center"][2] + 0.5 * o["size"][2] >= ceiling - 1e-9 for o in face)
    # A sheet 1 m into the rock, over the whole x range of the bounds and every height,
    # lies inside the face: nothing passes over, through or round its ends.
    xs, zs = np.linspace(x0 + 1e-3, x1 - 1e-3, 400), np.linspace(1e-3, ceiling - 1e-3, 40)
    xx, zz = np.meshgrid(xs, zs, indexing="ij")
    sheet = np.stack([xx, np.full_like(xx, -1.0), zz], axis=-1)
    assert geometry(scene).signed_distance(sheet).max() < 0.0
    # The buttresses reach the ceiling too: the way past them is round, never over.
    buttresses = [o for o in scene["obstacles"] if o["type"] == "box" and o["center"][1] > 0]
    tall = [o for o in buttresses if o["center"][2] + 0.5 * o["size"][2] >= ceiling - 1e-9]
    assert len(tall) >= 2


@pytest.mark.parametrize("seed", SEEDS)
def test_tall_face_endpoints_are_in_front_of_the_face_and_far_apart(seed: int) -> None:
    scene = generate("tall-face", seed)
    face = {"obstacles": face_segments(scene)}
    for p in (scene["start"], scene["goal"]):
        assert 2.0 <= nearest_surface(face, np.asarray(p)) <= 5.0
    along = scene["goal"][0] - scene["start"][0]
    assert 20.0 <= along <= 40.0
    assert segment_clearance(scene) < PATH_CENTRE_CLEARANCE_M  # the line is blocked


@pytest.mark.parametrize("seed", SEEDS)
def test_standoff_goal_is_beside_its_feature_and_far_from_the_start(seed: int) -> None:
    scene = generate("standoff", seed)
    start, goal = np.asarray(scene["start"]), np.asarray(scene["goal"])
    assert 15.0 <= np.linalg.norm(goal - start) <= 30.0
    near = [float(surface_distance(o, goal)) for o in scene["obstacles"]]
    # The nearest surface is the feature at x = X or, under an overhang, the face.
    close = [i for i, d in enumerate(near) if d <= 1.0]
    assert len(close) == 1
    assert close[0] == len(near) - 1 or (
        standoff_kind(scene) == "overhang" and scene["obstacles"][close[0]]["center"][1] < 0
    )
    assert sorted(near)[1] >= 1.0  # every other surface


def test_standoff_goals_are_beside_buttresses_and_under_overhangs() -> None:
    kinds = [standoff_kind(generate("standoff", s)) for s in SEEDS]
    assert 8 <= kinds.count("buttress") <= 22
    assert 8 <= kinds.count("overhang") <= 22


def test_forest_dense_is_the_forest_three_times_as_dense() -> None:
    for seed in SEEDS:
        scene = generate("forest-dense", seed)
        pillars = scene["obstacles"]
        assert len(pillars) == 90
        assert all(p["type"] == "cylinder" for p in pillars)
        assert scene["bounds"] == {"min": [0.0, 0.0, 0.0], "max": [50.0, 50.0, 10.0]}
        xy = np.array([p["center"][:2] for p in pillars])
        r = np.array([p["radius"] for p in pillars])
        h = np.array([p["height"] for p in pillars])
        assert np.all((r >= 0.3) & (r <= 0.8)) and np.all((h >= 3.0) & (h <= 7.0))
        assert np.allclose([p["center"][2] for p in pillars], h / 2)  # standing on the floor
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) - r[:, None] - r[None]
        assert gaps[~np.eye(len(r), dtype=bool)].min() >= 1.0 - 1e-3
        # Over the top is always open: 0.95 m above the tallest pillar, under the ceiling.
        assert h.max() + PATH_CENTRE_CLEARANCE_M <= 10.0 - VEHICLE_RADIUS_M


# ----------------------------------------------------------------------------------------
# Solvability
# ----------------------------------------------------------------------------------------


def is_standoff_reachable(scene: dict, cell_m: float = 0.1) -> bool:
    """True when a grid path joins start and goal keeping the stand-off promise.

    A node is free when its centre is at least ``required + cell/2`` from every surface,
    ``required`` 0.95 m but 0.55 m within 1.5 m of the goal; a chain of face-adjacent
    free nodes is then a piecewise-straight path keeping the promise (distance is
    1-Lipschitz). The grid is laid through the goal and cropped at 9 m up, which can only
    make the check harder.
    """
    goal = np.asarray(scene["goal"])
    lo = np.asarray(scene["bounds"]["min"]) + VEHICLE_RADIUS_M
    hi = np.minimum(np.asarray(scene["bounds"]["max"]) - VEHICLE_RADIUS_M, [np.inf, np.inf, 9.0])
    k_lo, k_hi = np.ceil((lo - goal) / cell_m), np.floor((hi - goal) / cell_m)
    axes = [goal[a] + cell_m * np.arange(k_lo[a], k_hi[a] + 1) for a in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    near_goal = np.linalg.norm(nodes - goal, axis=-1) <= 1.5
    required = np.where(near_goal, 0.55, PATH_CENTRE_CLEARANCE_M) + 0.5 * cell_m
    free = geometry(scene).signed_distance(nodes) >= required
    labels, _ = ndimage.label(free)  # face (6-) connectivity
    shape = np.array(free.shape)

    def node(p: np.ndarray) -> tuple[int, ...]:
        k = np.round((p - goal) / cell_m) - k_lo
        return tuple(np.clip(k, 0, shape - 1).astype(int))

    start_label, goal_label = labels[node(np.asarray(scene["start"]))], labels[node(goal)]
    return bool(goal_label != 0 and start_label == goal_label)


def first_seed(kind: str) -> int:
    return next(s for s in SEEDS if standoff_kind(generate("standoff", s)) == kind)


@pytest.mark.parametrize("kind", ["buttress", "overhang"])
def test_standoff_goal_is_reachable_with_the_promised_clearance(kind: str) -> None:
    scene = generate("standoff", first_seed(kind))
    assert is_standoff_reachable(scene)


def test_standoff_reachability_check_can_fail() -> None:
    # Wall the goal in: a box round it, 1.2 m from it on every side, hollow inside.
    scene = generate("standoff", first_seed("buttress"))
    g = scene["goal"]
    shell = [
        {"type": "box", "center": c, "size": s, "yaw_deg": 0.0}
        for c, s in [
            ([g[0] - 1.7, g[1], g[2]], [1.0, 4.4, 4.4]),
            ([g[0] + 1.7, g[1], g[2]], [1.0, 4.4, 4.4]),
            ([g[0], g[1] - 1.7, g[2]], [4.4, 1.0, 4.4]),
            ([g[0], g[1] + 1.7, g[2]], [4.4, 1.0, 4.4]),
            ([g[0], g[1], g[2] - 1.7], [4.4, 4.4, 1.0]),
            ([g[0], g[1], g[2] + 1.7], [4.4, 4.4, 1.0]),
        ]
    ]
    scene["obstacles"] = scene["obstacles"] + shell
    assert not is_standoff_reachable(scene)


@pytest.mark.parametrize(("family", "seed"), [("tall-face", 0), ("forest-dense", 0)])
def test_default_planner_solves_the_new_bench_families(family: str, seed: int) -> None:
    scene = scene_from_dict(generate(family, seed))
    outcome = plan_scene(scene, PlannerConfig(clearance_m=0.5))
    assert outcome.result.status == PlanStatus.EXACT and outcome.is_success


@pytest.mark.parametrize("kind", ["buttress", "overhang"])
def test_default_planner_reaches_the_standoff_goal_with_the_lowered_clearance(kind: str) -> None:
    d = generate("standoff", first_seed(kind))
    clearance_m = goal_standoff_m(d) - VEHICLE_RADIUS_M - 0.05
    outcome = plan_scene(scene_from_dict(d), PlannerConfig(clearance_m=clearance_m))
    assert outcome.result.status == PlanStatus.EXACT and outcome.is_success
    assert np.allclose(outcome.result.path_W[-1], d["goal"])
