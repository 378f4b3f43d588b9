"""Seeded rock-face scene families, for :mod:`outcrop.planning.scenarios`.

The pieces of an outcrop — a face of box segments along x (rock at y < 0), buttresses
across the flight line, an overhang, boulders at the foot — shared by ``outcrop`` (in
:mod:`outcrop.planning.scenarios`) and the families here:

- ``tall-face``: a cliff that fills the bounds up to their ceiling, so the way past its
  buttresses is round them, never over;
- ``standoff``: the goal at photo stand-off, 0.6–1.0 m from a buttress or under an
  overhang. Its goal is closer than the 1.35 m every scene of ``FAMILIES`` promises, so it
  is planned or flown with the clearance lowered to fit (:func:`goal_standoff_m`).

Each family draws one scene from the generator it is given.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from outcrop.planning.scenario_shapes import Layout, Obstacle, aabb, box, mm, sphere
from outcrop.planning.scene import scene_from_dict

__all__ = [
    "Face",
    "buttress_box",
    "buttress_row",
    "face_wall",
    "foot_boulders",
    "goal_standoff_m",
    "overhang_box",
    "overhang_over_line",
    "standoff",
    "tall_face",
]

LineY = Callable[[float], float]
"""y of the flight line at a given x [m]."""


@dataclass(frozen=True)
class Face:
    """A rock face: its box segments and, per segment, (x from, x to, height) [m]."""

    segments: list[Obstacle]
    spans: list[tuple[float, float, float]]

    def height_between(self, x_from: float, x_to: float) -> float:
        """Height of the lowest segment overlapping x ∈ (x_from, x_to) [m]."""
        return min(h for a, b, h in self.spans if b > x_from and a < x_to)


def face_wall(
    rng: np.random.Generator,
    x_from: float,
    x_to: float,
    height_m: Callable[[], float],
    *,
    flush_ends: bool = False,
) -> Face:
    """Consecutive face segments from ``x_from`` to ``x_to``, front at y ≈ 0, rock at y < 0.

    Segments are 5–9 m long (the last one what is left, with ``flush_ends`` ≥ 1 m: up to
    10 m), 2.5 m thick, ``height_m()`` high,
    their fronts at y ∈ [−0.3, 0.3] and turned ≤ 2°; neighbours overlap by 0.6 m. With
    ``flush_ends`` the segment ends are drawn to the millimetre and the two end segments
    are not turned and end exactly at ``x_from`` and ``x_to`` (a face that closes the
    bounds from end to end without leaving them).
    """
    segments: list[Obstacle] = []
    spans: list[tuple[float, float, float]] = []
    x_from, x_to = (mm(x_from), mm(x_to)) if flush_ends else (x_from, x_to)
    x_a, thick_m = x_from, 2.5
    while x_a < x_to:
        step_m = rng.uniform(5.0, 9.0)
        x_b = min(mm(x_a + step_m) if flush_ends else x_a + step_m, x_to)
        if flush_ends and x_to - x_b < 1.0:  # no sliver: a turned neighbour would stick out
            x_b = x_to
        h = height_m()
        front_y = rng.uniform(-0.3, 0.3)
        yaw_deg = rng.uniform(-2.0, 2.0)
        is_end = flush_ends and (x_a == x_from or x_b == x_to)
        grow_a = 0.0 if flush_ends and x_a == x_from else 0.3
        grow_b = 0.0 if flush_ends and x_b == x_to else 0.3
        center = (0.5 * (x_a + x_b) + 0.5 * (grow_b - grow_a), front_y - 0.5 * thick_m, 0.5 * h)
        size = (x_b - x_a + (grow_a + grow_b), thick_m, h)
        segments.append(box(center, size, 0.0 if is_end else yaw_deg))
        spans.append((x_a - grow_a, x_b + grow_b, h))
        x_a = x_b
    return Face(segments, spans)


def buttress_box(
    x_root: float, tilt_rad: float, reach_m: float, width_m: float, height_m: float
) -> Obstacle:
    """A buttress rooted on the face at (x_root, 0), standing on the ground.

    It reaches ``reach_m`` out from the face along (−sin tilt, cos tilt) and 1 m into it;
    ``width_m`` across, ``height_m`` high [m, rad].
    """
    out = np.array([-math.sin(tilt_rad), math.cos(tilt_rad)])  # from the face outward
    cx, cy = np.array([x_root, 0.0]) + 0.5 * (reach_m - 1.0) * out
    size = (reach_m + 1.0, width_m, height_m)
    return box((cx, cy, 0.5 * height_m), size, 90.0 + math.degrees(tilt_rad))


def buttress_row(
    rng: np.random.Generator,
    n: int,
    x_lo: float,
    x_hi: float,
    line_y: LineY,
    height_m: Callable[[float], float],
) -> list[Obstacle]:
    """``n`` buttresses across the flight line, one per slot of [x_lo, x_hi].

    Each is rooted in the middle 60 % of its slot, turned ≤ 20° from the face normal,
    sticks out 1.2–2.5 m past the line, is 1.5–3 m wide and ``height_m(x_root)`` high.
    """
    edges = np.linspace(x_lo, x_hi, n + 1)
    row = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        x_root = rng.uniform(a + 0.2 * (b - a), b - 0.2 * (b - a))
        tilt = math.radians(rng.uniform(-20.0, 20.0))
        reach_m = (line_y(x_root) + rng.uniform(1.2, 2.5)) / math.cos(tilt)
        h = height_m(x_root)
        row.append(buttress_box(x_root, tilt, reach_m, rng.uniform(1.5, 3.0), h))
    return row


def overhang_box(
    x_center: float, length_m: float, top_m: float, thick_m: float, jut_m: float
) -> Obstacle:
    """An overhang: a slab from 1 m inside the face to ``jut_m`` in front of it [m]."""
    center = (x_center, 0.5 * (jut_m - 1.0), top_m - 0.5 * thick_m)
    return box(center, (length_m, jut_m + 1.0, thick_m))


def overhang_over_line(
    rng: np.random.Generator, x_lo: float, x_hi: float, face: Face, line_y: LineY
) -> Obstacle:
    """An overhang centred in x ∈ [x_lo, x_hi], high on the face, jutting over the line.

    4–8 m long, 1–2 m thick, its top 0.5–1.5 m below the face's, jutting 0.5–2 m past
    the line.
    """
    x_o, len_o = rng.uniform(x_lo, x_hi), rng.uniform(4.0, 8.0)
    top_m = face.height_between(x_o - 0.5 * len_o, x_o + 0.5 * len_o) - rng.uniform(0.5, 1.5)
    thick_o = rng.uniform(1.0, 2.0)
    return overhang_box(x_o, len_o, top_m, thick_o, line_y(x_o) + rng.uniform(0.5, 2.0))


def foot_boulders(
    rng: np.random.Generator, n: int, x_lo: float, x_hi: float, line_y: LineY
) -> list[Obstacle]:
    """``n`` boulders resting on the ground between the face and the line.

    Spheres of radius 0.8–1.8 m inside x ∈ [x_lo, x_hi], centres at y ∈ [0.3, line + 0.3].
    """
    boulders = []
    for _ in range(n):
        r = mm(rng.uniform(0.8, 1.8))
        x = rng.uniform(x_lo + r, x_hi - r)
        y = rng.uniform(0.3, line_y(x) + 0.3)
        boulders.append(sphere((x, y, r), r))
    return boulders


# --------------------------------------------------------------------------------------
# Families
# --------------------------------------------------------------------------------------


def tall_face(rng: np.random.Generator) -> Layout:
    """A cliff that fills the bounds to their ceiling: the way is round, never over.

    Ceiling H ∈ [8, 14] m. The face (see :func:`face_wall`, flush ends) runs from x = −3
    to x = L + 3, the ends of the bounds, every segment H high; start (0, y_s, z_s), goal
    (L, y_g, z_g), L ∈ [20, 40] m, y ∈ [2.5, 4.5] m (2–5 m from the face front),
    z ∈ [2, 3.5] m. Two or three buttresses, also H high, stick out 1.2–2.5 m past the
    flight line in x ∈ [0.25 L, 0.75 L] (:func:`buttress_row`); one overhang in
    x ∈ [0.3 L, 0.7 L] (:func:`overhang_over_line`, bottom ≥ 4.5 m); 3–6 boulders at
    the foot in x ∈ [0.2 L, 0.8 L]. The face seals x ∈ [−3, L + 3] from floor to ceiling,
    so nothing gets over or behind it; the bounds leave 4.5 m of free space beyond the
    farthest obstacle from the face, a corridor of full height along it: solvable by
    design, round the buttresses.
    """
    length_m = mm(rng.uniform(20.0, 40.0))
    height_m = mm(rng.uniform(8.0, 14.0))
    start = (0.0, rng.uniform(2.5, 4.5), rng.uniform(2.0, 3.5))
    goal = (length_m, rng.uniform(2.5, 4.5), rng.uniform(2.0, 3.5))

    def line_y(x_m: float) -> float:
        return float(start[1] + (goal[1] - start[1]) * x_m / length_m)

    face = face_wall(rng, -3.0, length_m + 3.0, lambda: height_m, flush_ends=True)
    obstacles = list(face.segments)
    n_buttress = int(rng.integers(2, 4))
    obstacles += buttress_row(
        rng, n_buttress, 0.25 * length_m, 0.75 * length_m, line_y, lambda x: height_m
    )
    obstacles.append(overhang_over_line(rng, 0.3 * length_m, 0.7 * length_m, face, line_y))
    n_boulders = int(rng.integers(3, 7))
    obstacles += foot_boulders(rng, n_boulders, 0.2 * length_m, 0.8 * length_m, line_y)
    lo, hi = aabb(obstacles)
    return Layout(
        bounds_min=(-3.0, float(lo[1]), 0.0),
        bounds_max=(length_m + 3.0, float(hi[1]) + 4.5, height_m),
        start=start,
        goal=goal,
        obstacles=obstacles,
    )


def standoff(rng: np.random.Generator) -> Layout:
    """The goal at photo stand-off: 0.6–1.0 m from a buttress or under an overhang.

    An outcrop face (:func:`face_wall`: 9–13 m high) from x = −3 to X + 6, X ∈ [19, 24] m;
    start (0, y_s, z_s), y_s ∈ [3, 4], z_s ∈ [2, 3.5] m. On the way, in
    x ∈ [0.25 X, 0.5 X]: a buttress 1.2–2.5 m past the line y = y_s, an overhang jutting
    over it and 2–4 boulders, as in ``outcrop``. At x = X the feature the goal is beside,
    a coin toss between:

    - a buttress turned ≤ 15°, reaching 4–5.5 m out, 1.5–3 m wide, 5–9 m high (≤ the
      face); the goal in front of one of its side faces (2.5 m to reach − 0.8 m out from
      the face) or of its end face (≥ 0.3 m inside its edges), at z ∈ [1.2, h − 1.5] m;
    - an overhang 5–8 m long, jutting 3–4.5 m, 1–2 m thick, its bottom b ∈ [3, 5] m; the
      goal 1 m inside its ends, either below it (y ∈ [1.8, jut − 0.8] m, z = b − d) or in
      front of the face under it (≥ 1.6 m inside a face segment's ends,
      z ∈ [1.2, b − 1.6] m).

    The goal's distance d to that surface is drawn in [0.61, 0.99] m and its projection
    falls inside the surface, so d is exact (0.6–1.0 m after rounding); every other
    surface is ≥ 1 m away. Goal 15–30 m from the start, ≥ 1 m inside the bounds; start
    ≥ 1.35 m from every surface. Reachable by design: from the goal straight away from
    its surface the clearance passes 0.95 m within 0.4 m; the target feature's
    footprint starts ≥ 2.3 m beyond everything on the way (x ≤ 0.5 X + 4), whose
    overhang hangs ≥ 5.5 m up; and the bounds leave 4.5 m of free space beyond the
    farthest obstacle from the face, as in ``outcrop``.
    """
    x_t = rng.uniform(19.0, 24.0)
    start = (0.0, rng.uniform(3.0, 4.0), rng.uniform(2.0, 3.5))

    def line_y(x_m: float) -> float:
        return start[1]

    face = face_wall(rng, -3.0, x_t + 6.0, lambda: mm(rng.uniform(9.0, 13.0)))

    def buttress_height(x_m: float) -> float:
        return mm(min(rng.uniform(4.0, 9.0), face.height_between(x_m - 2.0, x_m + 2.0)))

    obstacles = list(face.segments)
    obstacles += buttress_row(rng, 1, 0.25 * x_t, 0.5 * x_t, line_y, buttress_height)
    obstacles.append(overhang_over_line(rng, 0.25 * x_t, 0.5 * x_t, face, line_y))
    obstacles += foot_boulders(rng, int(rng.integers(2, 5)), 0.25 * x_t, 0.5 * x_t, line_y)
    d_m = rng.uniform(0.61, 0.99)
    if rng.random() < 0.5:
        feature, goal = _beside_buttress(rng, x_t, face, d_m)
    else:
        feature, goal = _under_overhang(rng, x_t, face, d_m)
    obstacles.append(feature)
    lo, hi = aabb(obstacles)
    return Layout(
        bounds_min=(min(float(lo[0]), -3.0), float(lo[1]), 0.0),
        bounds_max=(max(float(hi[0]), x_t + 6.0), float(hi[1]) + 4.5, 16.0),
        start=start,
        goal=goal,
        obstacles=obstacles,
    )


def goal_standoff_m(scene: dict[str, Any]) -> float:
    """Distance from the goal to the nearest obstacle surface of a scene dict [m].

    The flight bench flies a ``standoff`` scene with the clearance lowered to fit it,
    ``min(0.5, goal_standoff_m(scene) - vehicle radius - 0.05)``.
    """
    return scene_from_dict(scene).geometry.nearest_distance(scene["goal"])


def _box_point(ob: Obstacle, u_m: float, v_m: float, z_m: float) -> tuple[float, float, float]:
    """World point at (u, v) in the frame of box ``ob`` (its size axes), height ``z_m``."""
    yaw = math.radians(ob["yaw_deg"])
    c, s = math.cos(yaw), math.sin(yaw)
    x0, y0 = ob["center"][0], ob["center"][1]
    return (x0 + c * u_m - s * v_m, y0 + s * u_m + c * v_m, z_m)


def _beside_buttress(
    rng: np.random.Generator, x_t: float, face: Face, d_m: float
) -> tuple[Obstacle, tuple[float, float, float]]:
    """The target buttress at x_t and a goal ``d_m`` in front of a side or its end face."""
    tilt = math.radians(rng.uniform(-15.0, 15.0))
    reach_m, width_m = rng.uniform(4.0, 5.5), rng.uniform(1.5, 3.0)
    h = mm(min(rng.uniform(5.0, 9.0), face.height_between(x_t - 2.0, x_t + 2.0)))
    ob = buttress_box(x_t, tilt, reach_m, width_m, h)
    length_m, half_w = ob["size"][0], 0.5 * ob["size"][1]
    yaw = math.radians(ob["yaw_deg"])
    # The box's first axis points out of the face or into it (its yaw is reduced mod 180°).
    sign = 1.0 if math.cos(yaw) * -math.sin(tilt) + math.sin(yaw) * math.cos(tilt) > 0 else -1.0
    z_m = rng.uniform(1.2, h - 1.5)
    if rng.random() < 2.0 / 3.0:  # a side face, either side
        u_out = rng.uniform(2.5, length_m - 1.0 - 0.8)  # from the face root outward
        v_m = (half_w + d_m) * (1.0 if rng.random() < 0.5 else -1.0)
        return ob, _box_point(ob, sign * (u_out + 1.0 - 0.5 * length_m), v_m, z_m)
    v_m = rng.uniform(-(half_w - 0.3), half_w - 0.3)
    return ob, _box_point(ob, sign * (0.5 * length_m + d_m), v_m, z_m)


def _under_overhang(
    rng: np.random.Generator, x_t: float, face: Face, d_m: float
) -> tuple[Obstacle, tuple[float, float, float]]:
    """The target overhang at x_t and a goal ``d_m`` below it or in front of the face."""
    len_o, jut_m = rng.uniform(5.0, 8.0), rng.uniform(3.0, 4.5)
    thick_m, bottom_m = rng.uniform(1.0, 2.0), rng.uniform(3.0, 5.0)
    ob = overhang_box(x_t, len_o, bottom_m + thick_m, thick_m, jut_m)
    bottom_m = ob["center"][2] - 0.5 * ob["size"][2]
    x_lo, x_hi = x_t - 0.5 * ob["size"][0] + 1.0, x_t + 0.5 * ob["size"][0] - 1.0
    if rng.random() < 0.5:  # below the overhang
        y_m = rng.uniform(1.8, jut_m - 0.8)
        return ob, (rng.uniform(x_lo, x_hi), y_m, bottom_m - d_m)
    z_m = rng.uniform(1.2, bottom_m - 1.6)
    for _ in range(200):  # a point of the window ≥ 1.6 m inside one face segment's ends
        x_m = rng.uniform(x_lo, x_hi)
        for seg, (a, b, _h) in zip(face.segments, face.spans, strict=True):
            if a + 1.6 <= x_m <= b - 1.6:
                v_m = 0.5 * seg["size"][1] + d_m
                return ob, _box_point(seg, x_m - seg["center"][0], v_m, z_m)
    raise RuntimeError("standoff: no face segment under the overhang")  # pragma: no cover
