"""The safe-zone planner and the two baselines on fields with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.planning.field import FieldConfig, SigmoidField
from outcrop.planning.gradient import GradientConfig, plan_gradient
from outcrop.planning.metrics import oscillation_regions, path_length
from outcrop.planning.moving_points import MovingPointsConfig, plan_moving_points
from outcrop.planning.result import PlanStatus
from outcrop.planning.safe_zone import SafeZoneConfig, plan_safe_zone

CFG = FieldConfig()
KEEP = 0.85  # vehicle radius 0.35 m + clearance 0.5 m


def make_field(lo, hi):
    return SigmoidField(lo, hi, KEEP - CFG.offset_m, CFG)


def head_on_pillar():
    # a square pillar right on the straight line from (0, 0, 2) to (10, 0, 2)
    return make_field([[4.5, -0.5, 0.0]], [[5.5, 0.5, 4.0]])


def u_trap():
    # walls open toward the start (at -x), goal behind the closed end
    lo = [[4.0, -3.0, -10], [4.0, 2.6, -10], [7.6, -3.0, -10]]
    hi = [[8.0, -2.6, 10], [8.0, 3.0, 10], [8.0, 3.0, 10]]
    return make_field(lo, hi)


def test_slides_around_a_head_on_pillar_at_the_clearance_without_oscillating():
    field = head_on_pillar()
    res = plan_safe_zone(field, [0, 0, 2], [10, 0, 2], KEEP)
    assert res.status is PlanStatus.EXACT
    np.testing.assert_array_equal(res.path_W[-1], [10, 0, 2])
    d = field.box_distance(res.path_W)
    assert d.min() >= KEEP - 0.02  # settles on the boundary, not inside it
    assert d.min() <= KEEP + 0.1  # and hugs it rather than detouring far
    assert oscillation_regions(res.path_W) == 0
    assert path_length(res.path_W) < 10 + 2.5


def test_same_inputs_give_the_same_path():
    field = head_on_pillar()
    a = plan_safe_zone(field, [0, 0, 2], [10, 0, 2], KEEP)
    b = plan_safe_zone(field, [0, 0, 2], [10, 0, 2], KEEP)
    np.testing.assert_array_equal(a.path_W, b.path_W)


def test_planar_mode_stays_at_the_start_altitude():
    field = make_field([[4.5, -0.5, 0.0]], [[5.5, 0.5, 2.5]])  # low enough to overfly in 3-D
    res = plan_safe_zone(field, [0, 0, 2], [10, 0, 2], KEEP, SafeZoneConfig(planar=True))
    assert res.status is PlanStatus.EXACT
    np.testing.assert_allclose(res.path_W[:, 2], 2.0)
    with pytest.raises(ValueError, match="one altitude"):
        plan_safe_zone(field, [0, 0, 2], [10, 0, 3], KEEP, SafeZoneConfig(planar=True))


def test_detects_being_stuck_in_a_u_trap():
    res = plan_safe_zone(u_trap(), [0, 0, 2], [12, 0, 2], KEEP, SafeZoneConfig(planar=True))
    assert res.status is PlanStatus.LOCAL_MINIMUM
    assert "oscillating in place" in res.reason
    # with oscillation detection off, the no-progress window catches it
    patient = SafeZoneConfig(planar=True, oscillation_window=100000)
    res = plan_safe_zone(u_trap(), [0, 0, 2], [12, 0, 2], KEEP, patient)
    assert res.status is PlanStatus.LOCAL_MINIMUM
    assert "no progress" in res.reason
    assert np.linalg.norm(res.path_W[-1] - [12, 0, 2]) > 3.0


def test_step_budget_is_a_timeout():
    res = plan_safe_zone(
        head_on_pillar(),
        [0, 0, 2],
        [10, 0, 2],
        KEEP,
        SafeZoneConfig(max_steps=5, max_stride_m=0.15),
    )
    assert res.status is PlanStatus.TIMEOUT
    assert "budget" in res.reason


def test_gradient_descent_is_caught_by_a_head_on_obstacle_but_converges_in_free_space():
    stuck = plan_gradient(head_on_pillar(), [0, 0, 2], [10, 0, 2])
    assert stuck.status is PlanStatus.LOCAL_MINIMUM
    free = plan_gradient(make_field(np.zeros((0, 3)), np.zeros((0, 3))), [0, 0, 2], [10, 0, 2])
    assert free.status is PlanStatus.EXACT


@pytest.mark.parametrize("variant", ["ring", "independent"])
def test_moving_points_reach_the_goal_past_an_offset_obstacle(variant):
    field = make_field([[4.5, -1.5, 0.0]], [[5.5, 0.2, 4.0]])
    res = plan_moving_points(field, [0, 0, 2], [10, 0, 2], MovingPointsConfig(variant=variant))
    assert res.status is PlanStatus.EXACT
    np.testing.assert_allclose(res.path_W[-1], [10, 0, 2])
    assert field.value(res.path_W).max() < field.u_safe * 1.01


@pytest.mark.parametrize(
    ("factory", "kwargs", "match"),
    [
        (SafeZoneConfig, {"step_m": 0.0}, "step_m"),
        (SafeZoneConfig, {"max_steps": 0}, "max_steps"),
        (GradientConfig, {"alpha": -1.0}, "alpha"),
        (MovingPointsConfig, {"variant": "swarm"}, "variant"),
    ],
)
def test_configs_reject_bad_values(factory, kwargs, match):
    with pytest.raises(ValueError, match=match):
        factory(**kwargs)
