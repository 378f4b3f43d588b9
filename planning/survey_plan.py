"""The survey planner: photo points at a stand-off from a face, in strips, and the path
through them (issue 14, "The plan").

1. **Stand-off** d from the target GSD, so that rock turned up to ``design_incidence_deg``
   (45°) from the smoothed face is still seen at it (``d = gsd × focal_px × cos 45°``: rough
   rock is mostly seen obliquely, and a head-on stand-off would miss the target there), or
   given (``standoff_m``: the GSD is then the head-on one at d); it must
   lie within [``min_standoff_m``, ``max_standoff_m``] (default 1–30 m: closer than a metre
   a quadrotor cannot hold a photo point beside rock, beyond 30 m it is no longer a close
   survey) and beyond the clearance floor.  The footprint W × H at d sets the spacings:
   along a row W (1 − front), across rows H (1 − side); a column swaps W and H.
2. **The face smoothed** on its chart (:mod:`outcrop.planning.survey_chart`): positions
   with σ = min(W, H) / 4, normals with σ = min(W, H) / 2 (a footprint within ±σ): the
   vehicle follows the face's shape, not every bump, and its camera turns slowly.
3. **Strips** (:mod:`outcrop.planning.survey_strips`): rows when the face is wider than tall,
   else columns (``strips`` forces one); flown bottom to top (rows) or left to right
   (columns, facing the face), every other strip reversed (boustrophedon).
4. **Viewpoints** at d from each target along the smoothed normal, looking back at it: yaw
   from the look direction, gimbal pitch clamped to the camera's range — a clamped camera
   is placed at d along its clamped axis, so that it still looks at the target from d.
   A viewpoint lower than ``ground_z_m`` + floor is raised to that height, still aimed at
   its target from d (the world origin is the take-off point, on the ground).
5. **Clear of the rock**: a viewpoint closer than vehicle radius + clearance floor to the
   rock, or inside it (the first surface its line of sight meets is the back of a
   triangle), is moved out along its axis in ``move_step_m`` steps, up to
   ``max_move_fraction`` × d (its GSD at most that much coarser), else dropped.  All are
   counted.
6. **The path** (:mod:`outcrop.planning.survey_legs`): straight where clear, around the rock
   by outcrop's planner where not; its length, and the flight time at ``cruise_speed_m_s``
   with ``photo_stop_s`` at each photo.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from outcrop.planning.survey_camera import DEFAULT_CAMERA, Camera
from outcrop.planning.survey_chart import face_chart
from outcrop.planning.survey_coverage import flight_time_s, path_length_m
from outcrop.planning.survey_face import SurveyError
from outcrop.planning.survey_legs import RouteConfig, connect_photos
from outcrop.planning.survey_strips import STRIP_KINDS, lay_out_strips
from outcrop.planning.survey_types import Face, SurveyPhotos
from outcrop.planning.survey_views import ViewpointChecks, place_viewpoints

__all__ = ["MAX_PHOTOS", "SurveyConfig", "SurveyPlan", "plan_survey"]

MAX_PHOTOS = 10_000
"""Most photos of one survey: the waypoints a mission holds (``outcrop.flight.mission``)."""


@dataclass(frozen=True)
class SurveyConfig:
    """What shapes a survey; lengths [m], fractions in [0, 1).

    Give exactly one of ``gsd_m`` [m/pixel] and ``standoff_m`` [m].
    """

    camera: Camera = DEFAULT_CAMERA
    gsd_m: float | None = None
    standoff_m: float | None = None
    front_overlap: float = 0.8
    side_overlap: float = 0.7
    strips: str = "auto"
    vehicle_radius_m: float = 0.35
    min_clearance_m: float = 0.5
    min_standoff_m: float = 1.0
    max_standoff_m: float = 30.0
    max_move_fraction: float = 0.25
    move_step_m: float = 0.25
    ground_z_m: float | None = 0.0
    cruise_speed_m_s: float = 2.0
    photo_stop_s: float = 2.0
    design_incidence_deg: float = 45.0
    route: RouteConfig | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if (self.gsd_m is None) == (self.standoff_m is None):
            raise SurveyError("give either a GSD or a stand-off, not both and not neither")
        for name in ("front_overlap", "side_overlap"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 0.95):
                raise SurveyError(f"{name}: expected a fraction in [0, 0.95], got {v!r}")
        if self.strips not in ("auto", *STRIP_KINDS):
            raise SurveyError(f"strips: expected auto, rows or columns, got {self.strips!r}")
        positive = ("vehicle_radius_m", "min_standoff_m", "max_standoff_m", "move_step_m",
                    "cruise_speed_m_s")  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise SurveyError(f"{name}: expected a number > 0, got {v!r}")
        for name in ("min_clearance_m", "max_move_fraction", "photo_stop_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise SurveyError(f"{name}: expected a number >= 0, got {v!r}")
        if self.min_standoff_m >= self.max_standoff_m:
            raise SurveyError("min_standoff_m must be below max_standoff_m")
        tilt = self.design_incidence_deg
        if not (math.isfinite(tilt) and 0 <= tilt <= 60):
            raise SurveyError(f"design_incidence_deg: expected degrees in [0, 60], got {tilt!r}")
        d, floor = self.standoff, self.vehicle_radius_m + self.min_clearance_m
        lo, hi = self.min_standoff_m, self.max_standoff_m
        if not (lo <= d <= hi):
            cam, turned = self.camera, math.cos(math.radians(tilt))
            reach = f"{cam.gsd_m(lo) / turned * 100:.3g}–{cam.gsd_m(hi) / turned * 100:.3g} cm"
            asked = (
                f"a GSD of {self.gsd_m * 100:g} cm needs a stand-off of {d:.1f} m with this camera"
                if self.gsd_m is not None
                else f"a stand-off of {d:g} m is"
            )
            raise SurveyError(
                f"{asked}, outside the {lo:g}–{hi:g} m a survey flies at (this camera "
                f"reaches {reach} within them)"
            )  # fmt: skip
        if d <= floor:
            raise SurveyError(
                f"a stand-off of {d:.2f} m is inside the clearance floor (vehicle radius "
                f"{self.vehicle_radius_m:g} m + clearance {self.min_clearance_m:g} m)"
            )

    @property
    def standoff(self) -> float:
        """The stand-off d [m]."""
        if self.standoff_m is not None:
            return float(self.standoff_m)
        assert self.gsd_m is not None
        turned = math.cos(math.radians(self.design_incidence_deg))
        return self.camera.standoff_for_gsd_m(self.gsd_m) * turned

    @property
    def gsd(self) -> float:
        """The target GSD [m/pixel]: the one asked for, or the stand-off's at the design
        incidence (the head-on GSD at the stand-off is finer by cos(design incidence))."""
        if self.gsd_m is not None:
            return float(self.gsd_m)
        return self.camera.gsd_m(self.standoff, self.design_incidence_deg)

    def spacings_m(self, kind: str) -> tuple[float, float]:
        """(along a strip, across strips) [m] for ``kind`` rows or columns."""
        w, h = self.camera.footprint_m(self.standoff)
        along, across = (w, h) if kind == "rows" else (h, w)
        return along * (1.0 - self.front_overlap), across * (1.0 - self.side_overlap)

    def route_config(self) -> RouteConfig:
        if self.route is not None:
            return self.route
        return RouteConfig(self.vehicle_radius_m, self.min_clearance_m,
                           margin_m=max(10.0, self.standoff + 5.0),
                           ground_z_m=self.ground_z_m)  # fmt: skip


@dataclass(frozen=True)
class SurveyPlan:
    """A planned survey.

    Attributes
    ----------
    photos : SurveyPhotos
        Camera centres [m, world ENU], yaw and gimbal pitch [rad], strip, in flying order.
    targets_W : (N, 3) float64 [m]
        Where on the smoothed face each photo looks.
    distance_m : (N,) float64
        Each photo's distance from its target [m] (the stand-off, or more when moved).
    waypoints_W : (K, 3) float64 [m]
        The path: photo points and the detours between them.
    photo_waypoint : (N,) int64
        The waypoint of each photo.
    strips : str
        ``"rows"`` or ``"columns"``.
    counts : dict of str to int
        ``targets``, ``strips``, ``pitch_clamped``, ``raised`` (above the ground),
        ``moved``, ``dropped_in_rock`` (could not be moved clear), ``dropped_below_ground``,
        ``dropped_unreachable`` (no path to them), ``legs_planned`` (around the rock).
    standoff_m, gsd_m : float
        Stand-off [m] and its head-on GSD [m/pixel].
    spacing_m : (float, float)
        Photo spacing along a strip and strip spacing [m].
    length_m, flight_time_s : float
        Path length [m] and estimated flight time [s].
    planning_s : float
        Wall-clock time the planning took [s].
    """

    photos: SurveyPhotos
    targets_W: NDArray[np.float64]
    distance_m: NDArray[np.float64]
    waypoints_W: NDArray[np.float64]
    photo_waypoint: NDArray[np.int64]
    strips: str
    counts: dict[str, int]
    standoff_m: float
    gsd_m: float
    spacing_m: tuple[float, float]
    length_m: float
    flight_time_s: float
    planning_s: float

    def summary(self) -> dict:
        """The plan's numbers, JSON-ready."""
        return {
            "photos": len(self.photos),
            "strips": self.strips,
            "standoff_m": round(self.standoff_m, 3),
            "gsd_cm": round(self.gsd_m * 100.0, 4),
            "photo_spacing_m": round(self.spacing_m[0], 3),
            "strip_spacing_m": round(self.spacing_m[1], 3),
            "path_length_m": round(self.length_m, 2),
            "flight_time_s": round(self.flight_time_s, 1),
            "planning_s": round(self.planning_s, 3),
            **self.counts,
        }


def plan_survey(
    face: Face,
    config: SurveyConfig,
    rock: tuple[NDArray[np.float64], NDArray[np.int64]] | None = None,
    progress: Callable[[str], None] | None = None,
) -> SurveyPlan:
    """Plan the survey of ``face`` (module docstring).

    Parameters
    ----------
    face : Face
        The surface to photograph, normals out of the rock, world ENU [m].
    config : SurveyConfig
    rock : (vertices_W (V, 3) [m], triangles (T, 3)), optional
        What the vehicle keeps clear of, oriented like the face (default: the face itself).
    progress : callable, optional
        Told one line at each stage.
    """
    t0 = time.perf_counter()
    say = progress or (lambda line: None)
    d = config.standoff
    w, h = config.camera.footprint_m(d)
    spacings = [config.spacings_m(kind) for kind in STRIP_KINDS]
    finest = min(min(pair) for pair in spacings)
    estimate = face.area_m2 / min(a * b for a, b in spacings)
    if estimate > MAX_PHOTOS:
        raise SurveyError(
            f"the face ({face.area_m2:.0f} m²) needs about {estimate:.0f} photos at "
            f"{d:.1f} m, more than the {MAX_PHOTOS} waypoints of a mission: cut it with "
            "--region or ask for a coarser GSD"
        )
    chart = face_chart(face, 0.5 * finest, 0.25 * min(w, h), 0.5 * min(w, h))
    kind = config.strips
    if kind == "auto":
        kind = "rows" if chart.width_m >= chart.height_m else "columns"
    along, across = config.spacings_m(kind)
    say(f"face {chart.width_m:.0f} m wide, {chart.height_m:.0f} m tall: {kind}, photos every "
        f"{along:.2f} m, strips every {across:.2f} m, stand-off {d:.2f} m")  # fmt: skip
    layout = lay_out_strips(chart, kind, along, across, merge_gap_m=0.5 * (w if kind == "rows"
                                                                            else h))  # fmt: skip
    if len(layout.targets_W) == 0:
        raise SurveyError("no photo point lies on the face (is it smaller than one cell?)")
    order = _boustrophedon(layout.strip)
    targets, normals, strip = layout.targets_W[order], layout.normals_W[order], layout.strip[order]
    verts, tris = rock if rock is not None else (face.vertices_W, face.triangles)
    checks = ViewpointChecks(verts, tris, config.vehicle_radius_m, config.min_clearance_m,
                             config.route_config().sample_m)  # fmt: skip
    views = place_viewpoints(
        targets, normals, d, (config.camera.gimbal_min_deg, config.camera.gimbal_max_deg), checks,
        config.ground_z_m, config.max_move_fraction * d, config.move_step_m,
    )  # fmt: skip
    say(f"{len(targets)} photo points on {layout.n_strips} strips: {views.counts['moved']} moved "
        f"clear of the rock, {views.counts['dropped_in_rock']} dropped in the rock")  # fmt: skip
    keep = views.valid
    route = connect_photos(views.positions_W[keep], checks.distance, verts, tris,
                           config.route_config(), say)  # fmt: skip
    sel = np.flatnonzero(keep)[route.kept]
    photos = SurveyPhotos(views.positions_W[sel], views.yaw_rad[sel], views.pitch_rad[sel],
                          strip[sel])  # fmt: skip
    counts = {
        "targets": len(targets),
        "strips": layout.n_strips,
        **views.counts,
        "dropped_unreachable": route.unreachable,
        "legs_planned": route.planned_legs,
    }
    length = path_length_m(route.waypoints_W) if len(route.waypoints_W) else 0.0
    seconds = (flight_time_s(route.waypoints_W, config.cruise_speed_m_s, len(sel),
                             config.photo_stop_s) if len(route.waypoints_W) else 0.0)  # fmt: skip
    return SurveyPlan(photos, targets[sel], views.distance_m[sel], route.waypoints_W,
                      route.photo_waypoint, kind, counts, d, config.gsd, (along, across),
                      length, seconds, time.perf_counter() - t0)  # fmt: skip


def _boustrophedon(strip: NDArray[np.int64]) -> NDArray[np.int64]:
    """Indices that fly strip 0 forward, strip 1 backward, ... (each strip's targets come
    in increasing chart order)."""
    order = []
    for n, k in enumerate(np.unique(strip)):
        idx = np.flatnonzero(strip == k)
        order.append(idx if n % 2 == 0 else idx[::-1])
    return np.concatenate(order)
