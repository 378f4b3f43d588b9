"""The default planner and the one entry point that plans a scene with any planner.

Default (``safe-zone``): the safe-zone planner on the sigmoid field; when it is stuck (no
progress over a window, or its step budget spent), or its path fails the final check, the
clearance grid (``outcrop.planning.clearance_grid``: A* over nodes whose true distances
prove every edge) plans the whole query, which finds narrow openings in milliseconds;
when the grid has no path either, OMPL plans from where the safe-zone planner got stuck
(the last point of its path that still has the requested true clearance) to the goal and
the two paths are spliced.  The result is shortcut and smoothed against boxes that cover
the true geometry, and finally checked against the true geometry itself; a path that
fails that check is replaced by an OMPL path from the start.  The JSON of ``outcrop plan`` is
:meth:`PlanOutcome.to_json`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from dataclasses import field as dc_field

import numpy as np
from numpy.typing import NDArray

from outcrop.planning.box_geometry import BoxProblem
from outcrop.planning.clearance_grid import GridConfig, plan_grid
from outcrop.planning.field import FieldConfig, SigmoidField, segments_clear
from outcrop.planning.gradient import GradientConfig, plan_gradient
from outcrop.planning.metrics import PathMetrics, path_length, path_metrics, sample_path
from outcrop.planning.moving_points import MovingPointsConfig, plan_moving_points
from outcrop.planning.ompl_planner import OmplConfig, plan_ompl
from outcrop.planning.postprocess import shortcut, smooth
from outcrop.planning.result import PlanResult, PlanStatus
from outcrop.planning.safe_zone import SafeZoneConfig, plan_safe_zone
from outcrop.planning.scene import Scene

PLANNERS = ("safe-zone", "moving-points", "gradient", "ompl")

Problem = Scene | BoxProblem
"""What a planner plans through: a scene known in advance, or boxes from a live map."""


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that shapes one planning query.

    Attributes
    ----------
    planner : str
        One of ``PLANNERS``; ``safe-zone`` is the default with OMPL fallback.
    clearance_m : float
        Distance to keep from every obstacle surface beyond the vehicle radius [m].
    resolution_m : float or None
        Voxel size of the boxes the field is built from [m]; None picks it from the size
        of the scene and ``max_boxes`` (see :func:`field_boxes`).
    max_boxes : int
        Box budget of the automatic resolution.
    fallback : bool
        ``safe-zone`` only: fall back to the clearance grid, then OMPL, when stuck (off =
        the thesis's planner alone).
    fallback_restarts : int
        OMPL runs from the start (consecutive seeds) beside the spliced one in a fallback;
        the shortest post-processed path wins.
    postprocess : bool
        Shortcut and smooth the default planner's path.
    tolerance_m : float
        How far below the requested clearance a path may dip before it is rejected [m].
    """

    planner: str = "safe-zone"
    clearance_m: float = 0.5
    resolution_m: float | None = None
    max_boxes: int = 3000
    fallback: bool = True
    fallback_restarts: int = 3
    postprocess: bool = True
    tolerance_m: float = 0.05
    field: FieldConfig = dc_field(default_factory=FieldConfig)
    safe_zone: SafeZoneConfig = dc_field(default_factory=SafeZoneConfig)
    gradient: GradientConfig = dc_field(default_factory=GradientConfig)
    moving_points: MovingPointsConfig = dc_field(default_factory=MovingPointsConfig)
    grid: GridConfig = dc_field(default_factory=GridConfig)
    ompl: OmplConfig = dc_field(default_factory=OmplConfig)

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {', '.join(PLANNERS)}; got {self.planner!r}")
        if not (math.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise ValueError(f"clearance_m must be finite and >= 0, got {self.clearance_m!r}")
        if self.fallback_restarts < 1:
            raise ValueError(f"fallback_restarts must be >= 1, got {self.fallback_restarts}")
        if self.resolution_m is not None and not (
            math.isfinite(self.resolution_m) and self.resolution_m > 0
        ):
            raise ValueError(f"resolution_m must be finite and > 0, got {self.resolution_m!r}")


@dataclass(frozen=True)
class PlanOutcome:
    """A planner's result with its metrics, as ``outcrop plan`` reports it."""

    result: PlanResult
    metrics: PathMetrics
    requested_clearance_m: float

    @property
    def is_success(self) -> bool:
        """EXACT, collision-free, and within tolerance of the requested clearance."""
        return self.result.is_exact and self.metrics.is_collision_free

    def to_json(self) -> dict:
        r, m = self.result, self.metrics
        return {
            "status": r.status.value,
            "planner": r.planner,
            "fallback": r.fallback,
            "path": [[round(float(v), 4) for v in p] for p in r.path_W],
            "length_m": round(m.length_m, 3),
            "min_clearance_m": None
            if math.isnan(m.min_clearance_m)
            else round(m.min_clearance_m, 3),
            "time_ms": round(r.time_ms, 3),
            "metrics": {
                "max_turn_deg": round(m.max_turn_deg, 2),
                "turns_over_30deg": m.turns_over_30deg,
                "oscillation_regions": m.oscillation_regions,
                "converged": r.is_exact,
                "requested_clearance_m": self.requested_clearance_m,
                "iterations": r.iterations,
                "reason": r.reason,
            },
        }


def field_boxes(scene: Problem, config: PlannerConfig) -> tuple[NDArray, NDArray]:
    """The obstacle boxes of ``scene`` for the field, (lo (K, 3), hi (K, 3)) [m].

    A :class:`BoxProblem`'s boxes are used as they are.

    With ``config.resolution_m`` unset the voxel size starts at the obstacles' extent / 400
    (0.1 m at least) and grows by half until at most ``max_boxes`` boxes remain (curved
    surfaces need many boxes, and every field query pays for the boxes near it), up to 1 m.
    """
    if isinstance(scene, BoxProblem):
        return scene.geometry.boxes
    if not scene.obstacles:
        return np.zeros((0, 3)), np.zeros((0, 3))
    if config.resolution_m is not None:
        return scene.geometry.field_boxes(config.resolution_m)
    extent = float(np.max(scene.geometry.obstacles_max_W - scene.geometry.obstacles_min_W))
    resolution = float(np.clip(extent / 400.0, 0.1, 1.0))
    lo, hi = scene.geometry.field_boxes(resolution)
    while len(lo) > config.max_boxes and resolution < 1.0:
        resolution = min(1.0, resolution * 1.5)
        lo, hi = scene.geometry.field_boxes(resolution)
    return lo, hi


def build_field(scene: Problem, config: PlannerConfig) -> SigmoidField:
    """The sigmoid field of ``scene``: its obstacle boxes plus six slabs that hold the bounds.

    The boxes are dilated by radius + clearance − offset.  The bound slabs start at the
    bounds, so the planner keeps the same clearance from the bounds (the ground, a ceiling)
    as from an obstacle.
    """
    dilation = max(scene.vehicle_radius_m + config.clearance_m - config.field.offset_m, 0.0)
    lo, hi = field_boxes(scene, config)
    slab_lo, slab_hi = _bound_slabs(scene.bounds_min_W, scene.bounds_max_W)
    return SigmoidField(np.vstack([lo, slab_lo]), np.vstack([hi, slab_hi]), dilation, config.field)


def obstacle_boxes(field_: SigmoidField) -> tuple[NDArray, NDArray]:
    """The obstacle boxes of a field made by :func:`build_field`, without the bound slabs."""
    return field_.lo_W[:-_N_SLABS], field_.hi_W[:-_N_SLABS]


_N_SLABS = 6


def _bound_slabs(bmin: NDArray, bmax: NDArray, thickness_m: float = 1.0) -> tuple[NDArray, NDArray]:
    los, his = [], []
    for axis in range(3):
        for side in (0, 1):
            lo, hi = bmin - thickness_m, bmax + thickness_m
            if side == 0:
                hi[axis] = bmin[axis]
            else:
                lo[axis] = bmax[axis]
            los.append(lo)
            his.append(hi)
    return np.array(los), np.array(his)


def plan_scene(
    scene: Problem, config: PlannerConfig | None = None, field_: SigmoidField | None = None
) -> PlanOutcome:
    """Plan from ``scene.start_W`` to ``scene.goal_W`` with the configured planner.

    Parameters
    ----------
    scene : Scene
    config : PlannerConfig, optional
    field_ : SigmoidField, optional
        A field already built for this scene and config (benchmarks reuse it).

    Returns
    -------
    PlanOutcome
        START_IN_COLLISION / GOAL_IN_COLLISION (no path) when the start or goal lies closer
        to an obstacle than vehicle radius + clearance; otherwise the planner's result.
    """
    cfg = config or PlannerConfig()
    required = scene.vehicle_radius_m + cfg.clearance_m
    name = cfg.ompl.planner if cfg.planner == "ompl" else cfg.planner
    ends = [scene.geometry.nearest_distance(p) for p in (scene.start_W, scene.goal_W)]
    for which, d, status in (
        ("start", ends[0], PlanStatus.START_IN_COLLISION),
        ("goal", ends[1], PlanStatus.GOAL_IN_COLLISION),
    ):
        if d < required:
            reason = (
                f"{which} is {d:.2f} m from an obstacle surface, closer than vehicle "
                f"radius {scene.vehicle_radius_m:g} m + clearance {cfg.clearance_m:g} m"
            )
            return _outcome(scene, cfg, PlanResult(status, name, np.zeros((0, 3)), reason))
    fld = field_ if field_ is not None else build_field(scene, cfg)
    t0 = time.perf_counter()
    if cfg.planner == "gradient":
        result = plan_gradient(fld, scene.start_W, scene.goal_W, cfg.gradient)
    elif cfg.planner == "moving-points":
        result = plan_moving_points(fld, scene.start_W, scene.goal_W, cfg.moving_points)
    elif cfg.planner == "ompl":
        result = _ompl(scene, scene.start_W, cfg, required)
    else:
        result = _default(scene, fld, cfg, required)
    return _outcome(scene, cfg, replace(result, time_ms=(time.perf_counter() - t0) * 1e3))


def _outcome(scene: Problem, cfg: PlannerConfig, result: PlanResult) -> PlanOutcome:
    metrics = path_metrics(result.path_W, scene.geometry.signed_distance, scene.vehicle_radius_m)
    return PlanOutcome(result, metrics, cfg.clearance_m)


def _ompl(scene: Problem, start: NDArray, cfg: PlannerConfig, required: float) -> PlanResult:
    return plan_ompl(
        start,
        scene.goal_W,
        scene.bounds_min_W,
        scene.bounds_max_W,
        scene.geometry.signed_distance,
        required,
        cfg.ompl,
        point_clearance_fn=lambda x, y, z: scene.geometry.nearest_distance((x, y, z)),
    )


def _default(scene: Problem, fld: SigmoidField, cfg: PlannerConfig, required: float) -> PlanResult:
    box_distance = required - 0.5 * cfg.tolerance_m
    raw = plan_safe_zone(fld, scene.start_W, scene.goal_W, box_distance, cfg.safe_zone)
    if not cfg.fallback:
        return raw
    if raw.is_exact:
        final = _postprocess(raw.path_W, fld, cfg, box_distance)
        if _clearance_ok(scene, fld, final, required - cfg.tolerance_m):
            return PlanResult(PlanStatus.EXACT, "safe-zone", final, None, None, 0.0, raw.iterations)
    grid = _grid(scene, cfg, box_distance)
    if grid.is_exact:
        final = _postprocess(grid.path_W, fld, cfg, box_distance)
        if not _clearance_ok(scene, fld, final, required - cfg.tolerance_m):
            final = grid.path_W  # the grid's own path has the clearance
        iterations = raw.iterations + grid.iterations
        return PlanResult(PlanStatus.EXACT, "safe-zone", final, None, "grid", 0.0, iterations)
    if raw.is_exact:
        # the field-following path grazed the true geometry: OMPL plans the whole query
        attempts = _restarts(scene, cfg, required)
    else:
        # stuck: OMPL from where it got stuck, spliced onto the way there; OMPL from the start
        # too (the way into a trap can be a detour), with a few seeds: the shortest path wins
        attempts = [_splice(scene, raw.path_W, cfg, required), *_restarts(scene, cfg, required)]
    exact = [a for a in attempts if a.is_exact]
    if not exact:
        return replace(attempts[-1], planner="safe-zone", fallback=cfg.ompl.planner)
    finals = []
    for attempt in exact:
        final = _postprocess(attempt.path_W, fld, cfg, box_distance)
        ok = _clearance_ok(scene, fld, final, required - cfg.tolerance_m)
        finals.append(final if ok else attempt.path_W)  # OMPL's own path has the clearance
    best = min(finals, key=path_length)
    iterations = raw.iterations + grid.iterations + sum(a.iterations for a in attempts)
    return PlanResult(PlanStatus.EXACT, "safe-zone", best, None, cfg.ompl.planner, 0.0, iterations)


def _grid(scene: Problem, cfg: PlannerConfig, min_distance_m: float) -> PlanResult:
    """The clearance grid over the obstacles' extent, on the problem's true distances."""
    if isinstance(scene, BoxProblem):
        lo, hi = scene.geometry.boxes
        none = (np.full(3, np.inf), np.full(3, -np.inf))
        extent = (lo.min(axis=0), hi.max(axis=0)) if len(lo) else none
    else:
        extent = (scene.geometry.obstacles_min_W, scene.geometry.obstacles_max_W)
    return plan_grid(
        scene.geometry.signed_distance, scene.start_W, scene.goal_W, scene.bounds_min_W,
        scene.bounds_max_W, min_distance_m, cfg.grid, extent,
    )  # fmt: skip


def _restarts(scene: Problem, cfg: PlannerConfig, required: float) -> list[PlanResult]:
    """OMPL from the start with ``cfg.fallback_restarts`` consecutive seeds."""
    return [
        _ompl(scene, scene.start_W, replace(cfg, ompl=replace(cfg.ompl, seed=cfg.ompl.seed + i)),
              required)
        for i in range(cfg.fallback_restarts)
    ]  # fmt: skip


def _splice(scene: Problem, raw_path: NDArray, cfg: PlannerConfig, required: float) -> PlanResult:
    """OMPL from the last raw point that has the required true clearance, spliced on."""
    d = scene.geometry.signed_distance(raw_path)
    ok = np.flatnonzero(d >= required)
    cut = int(ok[-1]) if len(ok) else 0
    tail = _ompl(scene, raw_path[cut], cfg, required)
    if not tail.is_exact:
        return tail
    return replace(tail, path_W=np.vstack([raw_path[: cut + 1], tail.path_W[1:]]))


def _postprocess(
    path: NDArray, fld: SigmoidField, cfg: PlannerConfig, box_distance: float
) -> NDArray:
    if not cfg.postprocess:
        return path
    return smooth(shortcut(path, fld, box_distance), fld, box_distance)


def _clearance_ok(scene: Problem, fld: SigmoidField, path: NDArray, min_centre_m: float) -> bool:
    """True when all of ``path`` keeps ``min_centre_m`` from the true geometry (sampled every
    0.05 m).  The boxes cover the geometry, so a segment clear of them needs no exact check."""
    clear = segments_clear(fld, path, min_centre_m)
    for i in np.flatnonzero(~clear):
        if (
            np.min(scene.geometry.signed_distance(sample_path(path[i : i + 2], 0.05)))
            < min_centre_m
        ):
            return False
    return True
