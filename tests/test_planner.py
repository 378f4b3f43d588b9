"""The default planner end to end: bundled scenes, the OMPL fallback, clearance, statuses."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import SCENES

from outcrop.planning.box_geometry import BoxGeometry, BoxProblem
from outcrop.planning.clearance_grid import GridConfig
from outcrop.planning.metrics import path_metrics
from outcrop.planning.planner import PlannerConfig, build_field, plan_scene
from outcrop.planning.result import PlanStatus
from outcrop.planning.scenarios import generate
from outcrop.planning.scene import load_scene, scene_from_dict

CLEARANCE = 0.5
NARROW_CLEARANCE = 0.3  # what a 1.6 m opening admits beside the 0.35 m radius (0.45 m)


def check_success(scene, outcome, clearance=CLEARANCE):
    r = outcome.result
    assert r.status is PlanStatus.EXACT, r.reason
    np.testing.assert_allclose(r.path_W[0], scene.start_W)
    np.testing.assert_allclose(r.path_W[-1], scene.goal_W)
    assert outcome.metrics.min_clearance_m >= clearance - 0.05
    assert np.all(r.path_W >= scene.bounds_min_W - 1e-9)
    assert np.all(r.path_W <= scene.bounds_max_W + 1e-9)


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENES.glob("*.json")))
def test_bundled_scenes_plan_with_the_requested_clearance(name):
    scene = load_scene(SCENES / f"{name}.json")
    check_success(scene, plan_scene(scene))


def test_a_u_trap_needs_a_fallback_and_gets_out():
    scene = scene_from_dict(generate("u-trap", 0))
    alone = plan_scene(scene, PlannerConfig(fallback=False, postprocess=False))
    assert alone.result.status in (PlanStatus.LOCAL_MINIMUM, PlanStatus.TIMEOUT)
    outcome = plan_scene(scene)
    assert outcome.result.fallback == "grid"
    check_success(scene, outcome)
    # a grid that gives up at once leaves it to OMPL
    no_grid = PlannerConfig(grid=GridConfig(max_expansions=1))
    outcome = plan_scene(scene, no_grid)
    assert outcome.result.fallback == "rrt-connect"
    check_success(scene, outcome)


@pytest.mark.parametrize("seed", [301, 302, 303])
def test_a_narrow_opening_is_passed_through_the_grid_as_scene_and_as_boxes(seed):
    scene = scene_from_dict(generate("wall-opening", seed))
    cfg = PlannerConfig(clearance_m=NARROW_CLEARANCE)
    alone = plan_scene(scene, replace(cfg, fallback=False, postprocess=False))
    assert not alone.result.is_exact  # the safe-zone planner is stuck at the wall
    outcome = plan_scene(scene, cfg)
    assert outcome.result.fallback == "grid"
    check_success(scene, outcome, clearance=NARROW_CLEARANCE)
    # the same wall as boxes of a map at 0.1 m, as the navigator plans it
    lo, hi = scene.geometry.field_boxes(0.1)
    reach = scene.vehicle_radius_m + NARROW_CLEARANCE + 1.0
    boxes = BoxProblem(
        scene.bounds_min_W, scene.bounds_max_W, scene.start_W, scene.goal_W,
        scene.vehicle_radius_m, BoxGeometry(lo, hi, reach),
    )  # fmt: skip
    outcome = plan_scene(boxes, cfg)
    assert outcome.result.fallback in (None, "grid")
    check_success(scene, outcome, clearance=NARROW_CLEARANCE)  # measured from the boxes
    wall = path_metrics(outcome.result.path_W, scene.geometry.signed_distance, 0.35)
    assert wall.min_clearance_m >= NARROW_CLEARANCE - 0.05  # and from the wall they cover


@pytest.mark.parametrize("family", ["forest", "window", "outcrop", "thesis-3d"])
def test_post_processing_never_loses_clearance_and_only_shortens(family):
    scene = scene_from_dict(generate(family, 1))
    raw_cfg = PlannerConfig(postprocess=False)
    fld = build_field(scene, raw_cfg)
    raw = plan_scene(scene, raw_cfg, fld)
    post = plan_scene(scene, PlannerConfig(), fld)
    check_success(scene, post)
    assert post.metrics.min_clearance_m >= min(raw.metrics.min_clearance_m, CLEARANCE - 0.025)
    assert post.metrics.length_m <= raw.metrics.length_m + 1e-9


def test_box_geometry_tells_which_segments_keep_a_distance():
    geometry = BoxGeometry(np.array([[4.0, -1.0, 0.0]]), np.array([[5.0, 1.0, 3.0]]), 1.5)
    path = np.array([[0.0, 0.0, 1.0], [3.5, 0.0, 1.0], [3.5, 2.0, 1.0], [6.0, 2.0, 1.0]])
    np.testing.assert_array_equal(geometry.segments_clear(path, 0.45), [True, True, True])
    np.testing.assert_array_equal(geometry.segments_clear(path, 0.6), [False, False, True])
    np.testing.assert_array_equal(geometry.segments_clear(path, 1.1), [False, False, False])
    with pytest.raises(ValueError, match="beyond reach"):
        geometry.segments_clear(path, 2.0)


def test_same_seed_gives_the_same_path():
    scene = scene_from_dict(generate("window", 3))
    a, b = plan_scene(scene), plan_scene(scene)
    np.testing.assert_array_equal(a.result.path_W, b.result.path_W)


def test_start_and_goal_too_close_to_an_obstacle_are_refused():
    d = generate("forest", 0)
    pillar = d["obstacles"][0]
    d_start = dict(d, start=[pillar["center"][0], pillar["center"][1], 1.0])
    out = plan_scene(scene_from_dict(d_start))
    assert out.result.status is PlanStatus.START_IN_COLLISION
    assert "start is" in out.result.reason and len(out.result.path_W) == 0
    beside = [pillar["center"][0] + pillar["radius"] + 0.6, pillar["center"][1], 1.0]
    out = plan_scene(scene_from_dict(dict(d, goal=beside)))  # outside the pillar, within 0.85 m
    assert out.result.status is PlanStatus.GOAL_IN_COLLISION
    assert "clearance 0.5 m" in out.result.reason


def test_clearance_is_a_parameter_in_metres():
    scene = scene_from_dict(generate("dense-forest", 2))
    wide = plan_scene(scene, PlannerConfig(clearance_m=0.8))
    check_success(scene, wide, clearance=0.8)


def test_baselines_report_their_failures_honestly():
    scene = scene_from_dict(generate("thesis-2d", 0))
    grad = plan_scene(scene, PlannerConfig(planner="gradient"))
    assert grad.result.status is PlanStatus.LOCAL_MINIMUM
    m = path_metrics(grad.result.path_W, scene.geometry.signed_distance, scene.vehicle_radius_m)
    assert grad.metrics == m


def test_planner_config_validates():
    with pytest.raises(ValueError, match="planner must be one of"):
        PlannerConfig(planner="a-star")
    with pytest.raises(ValueError, match="clearance_m"):
        PlannerConfig(clearance_m=float("nan"))


def test_plans_beside_the_real_trier_rock_wall(shared_data):
    # the real rock-slope mesh: a leg along the wall foot that the straight line grazes
    mesh = shared_data / "outcrop_trier" / "terrain_without_rock.obj"
    scene = scene_from_dict(
        {
            "bounds": {"min": [0, 40, 130.4], "max": [130, 152.4, 240]},
            "start": [95, 104.5, 167.0],
            "goal": [125, 94, 162.5],
            "obstacles": [{"type": "mesh", "path": str(mesh)}],
        },
        name="trier",
    )
    straight = scene.geometry.signed_distance(np.linspace(scene.start_W, scene.goal_W, 400))
    assert straight.min() < scene.vehicle_radius_m + CLEARANCE  # the planner has to deviate
    check_success(scene, plan_scene(scene))
