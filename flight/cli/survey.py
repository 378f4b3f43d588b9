"""``outcrop survey FACE --out DIR``: plan a photo survey of a rock face at a stand-off.

The face is a mesh (``.ply``, ``.obj``, ``.stl``; world ENU metres): its part steeper than
``--min-slope-deg`` (default 60°), or the part in ``--region`` (:mod:`outcrop.planning.
survey_face`).  The plan (:mod:`outcrop.planning.survey_plan`) puts photo points at the
stand-off of ``--gsd-cm`` (head-on, with ``--camera``'s optics; default 0.5 cm) or at
``--standoff-m``, in strips spaced for ``--overlap FRONT,SIDE`` [%], clear of the rock by
vehicle radius + ``--min-clearance-m``.  Writes into ``--out``:

- ``survey.json``: a mission that ``outcrop fly --mission`` flies (the path as waypoints),
  with the photo points and camera directions under ``survey``
  (:mod:`outcrop.flight.survey_mission`; the camera is not triggered yet);
- ``survey.plan``: the same survey for QGroundControl and PX4's mission mode
  (:mod:`outcrop.flight.qgc_survey`), placed on the globe at ``--origin`` (default: PX4
  SITL's home, said in the summary);
- ``survey.png``: the face with the viewpoints and strips, from the front and from above;
- ``survey_report.json``: the planned coverage (:func:`outcrop.planning.survey_coverage.
  measure_coverage`: ≥ 3 views at ≤ the GSD and ≤ 60° incidence), path length, flight time
  and the planner's counts.

Progress goes to stderr, a short summary to stdout; failures are one line, exit 2.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from outcrop import strict_json
from outcrop.flight.cli.fly_args import add_force
from outcrop.flight.cli.options import number_in
from outcrop.output_files import claim_dir, staged_dir

if TYPE_CHECKING:
    from outcrop.flight.vehicle import GeodeticPoint

__all__ = ["add_survey_parser", "run_survey"]

OUTPUTS = ("survey.json", "survey.plan", "survey.png", "survey_report.json")
_DEFAULT_GSD_CM = 0.5


def add_survey_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``survey`` subcommand to ``subparsers`` and return it."""
    p = subparsers.add_parser(
        "survey",
        help="plan a photo survey of a rock face at a stand-off",
        description="Plan photo points along a rock face (a mesh) at a stand-off, in strips "
        "for the overlap, clear of the rock; write survey.json (a mission for outcrop fly), "
        "survey.plan (QGroundControl), survey.png and survey_report.json. Units: metres, "
        "world ENU; GSD in cm per pixel.",
    )
    p.add_argument("face", help="the face: a mesh file (.ply, .obj, .stl), world ENU metres")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--camera", metavar="F", help="camera file (.yaml/.json: image_px and "
                   "focal_mm + sensor_mm or fov_deg, gimbal_pitch_deg); default: a 20 MP "
                   "1-inch camera, 8.8 mm lens, gimbal -90..30°")  # fmt: skip
    reach = p.add_mutually_exclusive_group()
    reach.add_argument("--gsd-cm", type=number_in(0, 100, above=True), metavar="G",
                       help="ground sample distance on the face, head-on [cm/pixel] "
                       f"(default {_DEFAULT_GSD_CM:g}); the stand-off follows from the "
                       "camera and must lie in 1-30 m")  # fmt: skip
    reach.add_argument(
        "--standoff-m",
        type=number_in(1, 30),
        metavar="D",
        help="distance from the face [m] (1-30), instead of --gsd-cm",
    )
    p.add_argument("--overlap", default="80,70", metavar="F,S",
                   help="front (along a strip) and side (between strips) overlap [%%] "
                   "(default 80,70)")  # fmt: skip
    p.add_argument("--min-slope-deg", type=number_in(0, 180), metavar="A",
                   help="the face is the mesh steeper than this [deg from level; 90 = "
                   "vertical] (default 60; with --region: no slope limit)")  # fmt: skip
    p.add_argument(
        "--region",
        metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
        help="the face is the mesh inside this box [m, world ENU]",
    )
    p.add_argument("--strips", choices=("auto", "rows", "columns"), default="auto",
                   help="horizontal rows or vertical columns (default: rows when the face "
                   "is wider than tall)")  # fmt: skip
    p.add_argument("--flip-normals", action="store_true",
                   help="the rock is on the other side of the mesh than its orientation "
                   "rule found (see outcrop.planning.survey_face)")  # fmt: skip
    p.add_argument(
        "--radius-m",
        type=number_in(0, 5, above=True),
        default=0.35,
        metavar="R",
        help="vehicle radius [m] (default 0.35)",
    )
    p.add_argument("--min-clearance-m", type=number_in(0, 10), default=0.5, metavar="M",
                   help="clearance floor beyond the vehicle radius [m] (default 0.5): "
                   "viewpoints and legs closer to the rock are moved, planned around or "
                   "dropped")  # fmt: skip
    p.add_argument(
        "--speed-m-s",
        type=number_in(0, 10, above=True),
        default=2.0,
        metavar="V",
        help="cruise speed [m/s] (default 2)",
    )
    p.add_argument(
        "--photo-stop-s",
        type=number_in(0, 60),
        default=2.0,
        metavar="S",
        help="hold at each photo point [s] (default 2)",
    )
    p.add_argument("--origin", metavar="LAT,LON,ALT",
                   help="where world (0, 0, 0) is on the globe for survey.plan [deg, deg, m "
                   "AMSL] (default: PX4 SITL's home 47.397742,8.545594,488)")  # fmt: skip
    add_force(p)
    return p


def run_survey(args: argparse.Namespace) -> int:
    # imported here, not with the parser: pymap3d (geodetic) alone takes ~0.3 s
    from outcrop.flight.qgc_survey import survey_plan_json
    from outcrop.planning.survey_camera import DEFAULT_CAMERA, load_camera
    from outcrop.planning.survey_face import Region, load_face
    from outcrop.planning.survey_plan import SurveyConfig, plan_survey

    front, side = _overlap(args.overlap)
    origin = _origin(args.origin)
    region = Region.parse(args.region) if args.region else None
    camera = load_camera(args.camera) if args.camera else DEFAULT_CAMERA
    gsd_m = None if args.standoff_m is not None else (args.gsd_cm or _DEFAULT_GSD_CM) / 100.0
    config = SurveyConfig(camera, gsd_m, args.standoff_m, front, side, args.strips,
                          args.radius_m, args.min_clearance_m, cruise_speed_m_s=args.speed_m_s,
                          photo_stop_s=args.photo_stop_s)  # fmt: skip
    inputs = [p for p in (args.face, args.camera) if p]
    claim_dir(args.out, "--out", args.force, inputs)
    say = _progress
    selection = load_face(args.face, region, args.min_slope_deg, args.flip_normals)
    left = (
        f"; {selection.parts_left_out} smaller steep parts ({selection.left_out_area_m2:.0f}"
        " m²) left out: choose one with --region"
        if selection.parts_left_out
        else ""
    )
    say(f"face: {len(selection.face.triangles)} triangles, {selection.face_area_m2:.0f} m² of "
        f"{selection.mesh_area_m2:.0f} m² ({selection.orientation}){left}")  # fmt: skip
    rock = (selection.rock_vertices_W, selection.rock_triangles)
    plan = plan_survey(selection.face, config, rock, say)
    if len(plan.photos) == 0:
        raise ValueError("no photo point could be placed clear of the rock")
    say(f"planned {len(plan.photos)} photos in {plan.planning_s:.2f} s; measuring coverage")
    report = _coverage(selection.face, plan, config, rock)
    mission = _mission(plan, config, args.face)
    qgc = survey_plan_json(plan.waypoints_W, plan.photo_waypoint, plan.photos.yaw_rad,
                           plan.photos.pitch_rad, origin, config.cruise_speed_m_s,
                           config.photo_stop_s)  # fmt: skip
    from outcrop.flight.cli.survey_plots import plot_survey

    with staged_dir(args.out) as building:
        _write_json(building / "survey.json", mission)
        _write_json(building / "survey.plan", qgc)
        _write_json(building / "survey_report.json", report)
        title = (f"{Path(args.face).name}: {len(plan.photos)} photos, {plan.strips}, "
                 f"{plan.standoff_m:.1f} m ({plan.gsd_m * 100:.2f} cm/px)")  # fmt: skip
        plot_survey(selection.face, plan, rock, building / "survey.png", title)
    print(_summary(plan, report, args.origin is None, origin, args.out))
    return 0


def _progress(line: str) -> None:
    print(f"outcrop survey: {line}", file=sys.stderr, flush=True)


def _overlap(text: str) -> tuple[float, float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 2 or not all(math.isfinite(v) and 0 <= v <= 95 for v in values):
        raise ValueError(f"--overlap expects FRONT,SIDE percentages in 0-95, got {text!r}")
    return values[0] / 100.0, values[1] / 100.0


def _origin(text: str | None) -> GeodeticPoint:
    from outcrop.flight.qgc_survey import DEFAULT_ORIGIN
    from outcrop.flight.vehicle import GeodeticPoint

    if text is None:
        return DEFAULT_ORIGIN
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
        return GeodeticPoint(lat, lon, alt)
    except ValueError:
        raise ValueError(
            f"--origin expects LAT,LON,ALT (degrees, degrees, metres above sea level), got {text!r}"
        ) from None


def _coverage(face, plan, config, rock) -> dict:
    """The plan's coverage report with the planner's numbers."""
    from outcrop.planning.survey_coverage import measure_coverage

    coverage = measure_coverage(face, plan.photos, config.camera, config.gsd, occluders=[rock])
    report = coverage.with_flight(plan.waypoints_W, config.cruise_speed_m_s, config.photo_stop_s)
    return {**report.to_json(), "plan": plan.summary()}


def _mission(plan, config, face: str) -> dict:
    """survey.json: waypoints, speed, the clearance floor and the photo points."""
    from outcrop.flight.survey_mission import SurveyPoints, survey_to_dict

    floor = config.min_clearance_m
    points = SurveyPoints(plan.photos, plan.photo_waypoint, plan.targets_W, config.camera,
                          plan.standoff_m, plan.gsd_m,
                          (config.front_overlap, config.side_overlap), plan.strips,
                          config.photo_stop_s, str(face), plan.summary())  # fmt: skip
    return {
        "waypoints": [[round(float(v), 4) for v in p] for p in plan.waypoints_W],
        "cruise_speed_m_s": config.cruise_speed_m_s,
        "clearance_m": floor,
        "min_clearance_m": floor,
        "survey": survey_to_dict(points),
    }


def _write_json(path: Path, obj: dict) -> None:
    path.write_text(strict_json.dumps(obj, indent=1) + "\n", encoding="utf-8")


def _summary(plan, report: dict, default_origin: bool, origin: GeodeticPoint, out: str) -> str:
    c = plan.counts
    changed = (f"{c['moved']} moved clear of the rock, "
               f"{c['dropped_in_rock'] + c['dropped_below_ground'] + c['dropped_unreachable']} "
               f"dropped, {c['legs_planned']} legs planned around the rock")  # fmt: skip
    lines = [
        f"{len(plan.photos)} photos on {c['strips']} {plan.strips} at {plan.standoff_m:.2f} m "
        f"({plan.gsd_m * 100:.2f} cm/px), path {plan.length_m:.0f} m, about "
        f"{plan.flight_time_s / 60:.0f} min; {changed}",
        f"coverage {report['coverage'] * 100:.1f} % of {report['face_area_m2']:.0f} m² "
        f"(≥ {report['min_views']} views at ≤ {plan.gsd_m * 100:.2f} cm/px, ≤ "
        f"{report['max_incidence_deg']:g}°)",
    ]
    if default_origin:
        lines.append(f"survey.plan: no --origin given, world (0, 0, 0) placed at the default "
                     f"{origin.lat_deg:g}, {origin.lon_deg:g}, {origin.alt_amsl_m:g} m AMSL "
                     "(PX4 SITL's home)")  # fmt: skip
    lines.append(f"wrote {out}")
    return "\n".join(lines)
