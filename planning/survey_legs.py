"""The survey's path: from photo point to photo point, straight where that keeps the
clearance floor, around the rock with outcrop's planner where it does not.

A straight leg a → b is *clear* when every point of it keeps ``required_m`` (vehicle radius
+ clearance floor) from the rock.  It is checked on samples ``sample_m`` apart: a distance
is 1-Lipschitz, so between two samples at distances d₁ and d₂ no point is closer than
(d₁ + d₂ − sample_m) / 2, and a leg passes when that bound reaches ``required_m`` on every
piece (a leg through the rock cannot pass: it crosses the surface, where the distance is
0).  A leg that is not clear is planned by :func:`outcrop.planning.planner.plan_scene` — the
safe-zone planner with its clearance-grid and OMPL fallbacks, the same one ``outcrop plan``
uses — in a scene cut from the rock around the leg (a box ``margin_m`` beyond both ends,
above the ground),
with the floor as its clearance; only an EXACT, collision-free plan is used, checked again
on the whole rock (to the planner's tolerance, 5 cm below the floor).  When the
planner finds none, the photo the leg leads to is dropped (reported as unreachable) and the
next one is tried from the same place.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from outcrop.planning.obstacles import MeshObstacle
from outcrop.planning.ompl_planner import OmplConfig
from outcrop.planning.planner import PlannerConfig, plan_scene
from outcrop.planning.scene import Scene

__all__ = ["Route", "RouteConfig", "connect_photos", "legs_are_clear"]

_PLANNER_TOLERANCE_M = PlannerConfig().tolerance_m
DistanceFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]


@dataclass(frozen=True)
class RouteConfig:
    """How legs are checked and planned.

    Attributes
    ----------
    vehicle_radius_m, min_clearance_m : float
        The floor: no point of the path closer than their sum to the rock [m].
    sample_m : float
        Spacing of the clearance samples along a leg [m], > 0.
    margin_m : float
        How far beyond a leg's ends the planner may go around the rock [m], > radius.
    max_plans : int
        Most legs planned around the rock; beyond, a leg that is not clear drops its photo.
    ground_z_m : float or None
        The planner's scene stops at this height [m] (its floor keeps the clearance from
        it, as from the rock); None: no ground.
    max_checks, restarts : int
        The OMPL fallback's budget of validity checks per run, and its runs from the start
        beside the spliced one (the planner's ``OmplConfig.max_checks`` and
        ``PlannerConfig.fallback_restarts``): a leg is short, and one without a path should
        not cost the survey seconds.
    """

    vehicle_radius_m: float = 0.35
    min_clearance_m: float = 0.5
    sample_m: float = 0.1
    margin_m: float = 10.0
    max_plans: int = 200
    ground_z_m: float | None = 0.0
    max_checks: int = 20_000
    restarts: int = 1

    def __post_init__(self) -> None:
        if not (self.sample_m > 0 and self.margin_m > self.vehicle_radius_m > 0):
            raise ValueError(
                f"RouteConfig: expected sample_m > 0 and margin_m > vehicle_radius_m > 0, got "
                f"{self.sample_m}, {self.margin_m}, {self.vehicle_radius_m}"
            )

    @property
    def required_m(self) -> float:
        """Smallest distance from the rock of any point of the path [m]."""
        return self.vehicle_radius_m + self.min_clearance_m


@dataclass(frozen=True)
class Route:
    """The path through the photo points that could be reached.

    Attributes
    ----------
    waypoints_W : (K, 3) float64 [m]
        Photo points and the points of the detours between them, in flying order.
    kept : (N',) int64
        Which of the given photo points are on the path, in order.
    photo_waypoint : (N',) int64
        The waypoint of each kept photo point.
    planned_legs : int
        Legs flown around the rock (planned), the rest are straight.
    unreachable : int
        Photo points dropped because no leg reached them.
    """

    waypoints_W: NDArray[np.float64]
    kept: NDArray[np.int64]
    photo_waypoint: NDArray[np.int64]
    planned_legs: int
    unreachable: int


def legs_are_clear(
    points_W: NDArray[np.float64], distance: DistanceFn, required_m: float, sample_m: float
) -> NDArray[np.bool_]:
    """(N − 1,) True where the straight leg points_W[k] → points_W[k + 1] keeps
    ``required_m`` [m] from the rock at every point (module docstring)."""
    p = np.asarray(points_W, dtype=np.float64)
    if len(p) < 2:
        return np.zeros(0, dtype=bool)
    seg = np.diff(p, axis=0)
    length = np.linalg.norm(seg, axis=1)
    pieces = np.maximum(1, np.ceil(length / sample_m).astype(np.int64))
    leg = np.repeat(np.arange(len(seg)), pieces + 1)
    first = np.r_[0, np.cumsum(pieces + 1)[:-1]]
    frac = (np.arange(len(leg)) - first[leg]) / pieces[leg]
    samples = p[leg] + frac[:, None] * seg[leg]
    d = distance(samples)
    step = length[leg] / pieces[leg]
    bound = 0.5 * (d[:-1] + d[1:] - step[:-1])
    same = leg[:-1] == leg[1:]
    worst = np.full(len(seg), np.inf)
    np.minimum.at(worst, leg[:-1][same], bound[same])
    return worst >= required_m


def connect_photos(
    points_W: NDArray[np.float64],
    distance: DistanceFn,
    rock_vertices_W: NDArray[np.float64],
    rock_triangles: NDArray[np.int64],
    config: RouteConfig,
    progress: Callable[[str], None] | None = None,
) -> Route:
    """The path through ``points_W`` (N, 3) [m] in order (module docstring).

    Parameters
    ----------
    points_W : (N, 3) float64 [m]
        Photo points, each already clear of the rock.
    distance : callable
        (M, 3) points → (M,) distance to the rock [m].
    rock_vertices_W, rock_triangles : the rock mesh, for the planner.
    config : RouteConfig
    progress : callable, optional
        Told one line per leg planned around the rock.
    """
    p = np.asarray(points_W, dtype=np.float64)
    if len(p) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return Route(np.zeros((0, 3)), empty, empty.copy(), 0, 0)
    clear = legs_are_clear(p, distance, config.required_m, config.sample_m)
    waypoints = [p[0]]
    kept, photo_wp = [0], [0]
    planned = unreachable = plans = 0
    at = 0  # the last photo reached
    nxt = 1
    while nxt < len(p):
        straight = (
            clear[at]
            if nxt == at + 1
            else bool(legs_are_clear(p[[at, nxt]], distance, config.required_m, config.sample_m)[0])
        )
        detour: NDArray[np.float64] | None = None
        if not straight and plans < config.max_plans:
            plans += 1
            detour = _plan_leg(p[at], p[nxt], rock_vertices_W, rock_triangles, config)
            if detour is not None and not np.all(
                legs_are_clear(detour, distance, config.required_m - _PLANNER_TOLERANCE_M,
                               config.sample_m)
            ):  # fmt: skip
                detour = None  # the planner's own check missed the rock beyond its cut
            if progress is not None:
                what = "planned around the rock" if detour is not None else "no path found"
                progress(f"leg to photo {nxt + 1}: {what}")
        if straight or detour is not None:
            if detour is not None:
                waypoints.extend(detour[1:-1])
                planned += 1
            waypoints.append(p[nxt])
            kept.append(nxt)
            photo_wp.append(len(waypoints) - 1)
            at = nxt
        else:
            unreachable += 1
        nxt += 1
    return Route(np.array(waypoints), np.array(kept, dtype=np.int64),
                 np.array(photo_wp, dtype=np.int64), planned, unreachable)  # fmt: skip


def _plan_leg(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    vertices: NDArray[np.float64],
    triangles: NDArray[np.int64],
    config: RouteConfig,
) -> NDArray[np.float64] | None:
    """outcrop's planner from a to b in the rock cut to a box around them; the path
    (P, 3) [m], or None when it finds no EXACT, collision-free one."""
    lo = np.minimum(a, b) - config.margin_m
    if config.ground_z_m is not None:
        lo[2] = max(lo[2], config.ground_z_m)
    hi = np.maximum(a, b) + config.margin_m
    pad = config.required_m + 1.0
    corners = vertices[triangles]  # (T, 3, 3)
    near = np.all((corners.max(axis=1) >= lo - pad) & (corners.min(axis=1) <= hi + pad), axis=1)
    obstacles: tuple[MeshObstacle, ...] = ()
    if near.any():
        used, local = np.unique(triangles[near], return_inverse=True)
        mesh = MeshObstacle(Path("survey-rock"), vertices[used], local.reshape(-1, 3))
        obstacles = (mesh,)
    scene = Scene(lo, hi, a, b, config.vehicle_radius_m, obstacles, name="survey-leg")
    resolution = max(0.1, min(1.0, float(np.max(hi - lo)) / 100.0))
    planner = PlannerConfig(
        clearance_m=config.min_clearance_m, resolution_m=resolution,
        fallback_restarts=config.restarts, ompl=OmplConfig(max_checks=config.max_checks),
    )  # fmt: skip
    outcome = plan_scene(scene, planner)
    if not outcome.is_success or not math.isfinite(outcome.metrics.min_clearance_m):
        return None
    return np.asarray(outcome.result.path_W, dtype=np.float64)
