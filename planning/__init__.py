"""Obstacle boxes → sigmoid potential field → planners → path and metrics.

Modules: ``obstacles`` (the obstacle types), ``scene`` (the scene file), ``geometry`` (true
signed distances), ``candidate_grid`` (its numba kernels), ``mesh_io`` (the Open3D adapter),
``voxelize`` (obstacles → field boxes), ``mesh_voxels`` (meshes → field boxes, through
voxels), ``tessellate`` (obstacles → triangles), ``map_scene`` (an occupancy map as a
scene), ``field`` (the sigmoid field), ``gradient`` / ``safe_zone`` / ``moving_points`` (the
thesis's planners), ``clearance_grid`` (A* over clearance-checked nodes, for narrow
passages), ``ompl_planner`` (the OMPL adapter), ``validity`` (its state and segment
checks, without ompl), ``postprocess`` (shortcut and smoothing), ``planner`` (the default
planner and the one entry point, :func:`outcrop.planning.planner.plan_scene`), ``metrics``,
``scenarios`` (the seeded scenes of ``outcrop bench planners``) with ``scenario_shapes``
(their building blocks), ``scenario_clutter`` (the thesis layouts and the forests) and
``scenario_walls`` (a wall with a narrow opening),
``plot``.
"""

from outcrop.planning.result import PlanResult, PlanStatus

__all__ = ["PlanResult", "PlanStatus"]
