"""Seeded scene families of obstacles strewn across the flight line, for
:mod:`outcrop.planning.scenarios`.

The layouts of published tests: the thesis's 2-D and 3-D layouts (``thesis-2d``,
``thesis-3d``) and the random-pillar forests of EGO-Planner (``forest``, ``forest-dense``,
``dense-forest``).
Each family draws one scene from the generator it is given; the promises every scene keeps
are in :mod:`outcrop.planning.scenarios`.
"""

from __future__ import annotations

import math

import numpy as np

from outcrop.planning.scenario_shapes import (
    Layout,
    Obstacle,
    Vec,
    box,
    cylinder,
    half_extent,
    is_separated,
    mm,
    q,
    sphere,
)

__all__ = ["dense_forest", "forest", "forest_dense", "thesis_2d", "thesis_3d"]


def _random_prism(
    rng: np.random.Generator,
    center: Vec,
    height_m: float,
) -> Obstacle:
    """A floor-to-ceiling box (random size and yaw) or cylinder at ``center`` [m]."""
    if rng.random() < 0.5:
        size = (rng.uniform(1.0, 2.4), rng.uniform(1.6, 4.0), height_m)
        return box(center, size, rng.uniform(-35.0, 35.0))
    return cylinder(center, rng.uniform(0.7, 1.6), height_m)


def thesis_2d(rng: np.random.Generator) -> Layout:
    """Thesis 2-D layout: 5 floor-to-ceiling prisms staggered across a ~20 m line.

    Start (0, 0, 2), goal (L, 0, 2) with L ∈ [18, 22] m; bounds x ∈ [−3, L + 3],
    y ∈ [−9, 9], z ∈ [0, 4]. Obstacle i sits at x = t_i L, t_i ≈ 0.28 … 0.72; the middle
    one is centred on the line, the others alternate sides with a lateral offset of
    0.3–1.3 × their half width, so most overlap the line. Their footprints stay within
    |y| ≤ 4.5 m, which leaves a 4.5 m corridor on each side: solvable by design.
    """
    length_m = rng.uniform(18.0, 22.0)
    height_m, z_m = 4.0, 2.0
    side = 1.0 if rng.random() < 0.5 else -1.0
    ts = np.linspace(0.28, 0.72, 5) + rng.uniform(-0.03, 0.03, 5)
    obstacles: list[Obstacle] = []
    for i, t in enumerate(ts):
        ob = _random_prism(rng, (t * length_m, 0.0, z_m), height_m)
        half_y = half_extent(ob)[1]
        if i != 2:
            offset = rng.uniform(0.3, 1.3) * half_y
            offset = min(offset, 4.5 - half_y)
            ob["center"][1] = q(side * (-1.0) ** i * offset)
        obstacles.append(ob)
    return Layout(
        bounds_min=(-3.0, -9.0, 0.0),
        bounds_max=(length_m + 3.0, 9.0, height_m),
        start=(0.0, 0.0, z_m),
        goal=(length_m, 0.0, z_m),
        obstacles=obstacles,
    )


def thesis_3d(rng: np.random.Generator) -> Layout:
    """Thesis 3-D layout: 5 boxes/spheres staggered around a ~20 m line at mid height.

    Start (0, 0, 6), goal (L, 0, 6), L ∈ [18, 22] m; bounds x ∈ [−3, L + 3], y ∈ [−8, 8],
    z ∈ [0, 12]. The middle obstacle is centred on the line; the others are offset in the
    plane across the line, each a quarter turn further round it. Footprints stay within
    |y| ≤ 4 m and 2.5 ≤ z ≤ 9.5 m, so there is free space beside, above and below.
    """
    length_m = rng.uniform(18.0, 22.0)
    z_m = 6.0
    ts = np.linspace(0.28, 0.72, 5) + rng.uniform(-0.03, 0.03, 5)
    phase = rng.uniform(0.0, 2.0 * math.pi)
    obstacles: list[Obstacle] = []
    for i, t in enumerate(ts):
        center = [t * length_m, 0.0, z_m]
        if rng.random() < 0.5:
            size = (rng.uniform(1.0, 2.4), rng.uniform(2.0, 4.5), rng.uniform(2.0, 4.5))
            ob = box(center, size, rng.uniform(-35.0, 35.0))
        else:
            ob = sphere(center, rng.uniform(1.2, 2.2))
        _, half_y, half_z = half_extent(ob)
        if i != 2:
            angle = phase + i * 0.5 * math.pi + rng.uniform(-0.4, 0.4)
            magnitude = rng.uniform(0.3, 1.2) * min(half_y, half_z)
            dy = float(np.clip(magnitude * math.cos(angle), half_y - 4.0, 4.0 - half_y))
            dz = float(np.clip(magnitude * math.sin(angle), half_z - 3.5, 3.5 - half_z))
            ob["center"][1] = q(dy)
            ob["center"][2] = q(z_m + dz)
        obstacles.append(ob)
    return Layout(
        bounds_min=(-3.0, -8.0, 0.0),
        bounds_max=(length_m + 3.0, 8.0, 12.0),
        start=(0.0, 0.0, z_m),
        goal=(length_m, 0.0, z_m),
        obstacles=obstacles,
    )


def forest(rng: np.random.Generator, n_pillars: int = 30) -> Layout:
    """EGO-Planner-style forest: ``n_pillars`` (30) pillars in a 50 × 50 × 10 m box.

    Pillars: vertical cylinders standing on the floor, radius 0.3–0.8 m, height 3–7 m,
    ≥ 1 m apart surface to surface, centres in x ∈ [4, 46] m; 3–5 of them are placed
    within (radius + 0.5) m of the straight line. Start (1.5, y_s, z_s), goal
    (48.5, y_g, z_g), y_s ∈ [15, 35], |y_g − y_s| ≤ 6, z ∈ [1.5, 2] m. Flying over every
    pillar (z ≥ 7.95 m, ceiling 10 m) always works: solvable by design, however many.
    Pillars are placed by darts, 50 per pillar.
    """
    gap_m, side_m = 1.0, 50.0
    y_s = rng.uniform(15.0, 35.0)
    y_g = float(np.clip(y_s + rng.uniform(-6.0, 6.0), 10.0, 40.0))
    start = np.array([1.5, y_s, rng.uniform(1.5, 2.0)])
    goal = np.array([side_m - 1.5, y_g, rng.uniform(1.5, 2.0)])
    line_dir = (goal[:2] - start[:2]) / np.linalg.norm(goal[:2] - start[:2])
    line_normal = np.array([-line_dir[1], line_dir[0]])
    n_near = int(rng.integers(3, 6))
    disks: list[tuple[float, float, float]] = []
    for _ in range(50 * n_pillars):
        if len(disks) == n_pillars:
            break
        r = rng.uniform(0.3, 0.8)
        if len(disks) < n_near:
            t = rng.uniform(0.12, 0.88)
            xy = start[:2] + t * (goal[:2] - start[:2])
            xy = xy + rng.uniform(-(r + 0.5), r + 0.5) * line_normal
        else:
            xy = np.array([rng.uniform(4.0, side_m - 4.0), rng.uniform(0.8, side_m - 0.8)])
        if is_separated(xy, r, disks, gap_m):
            disks.append((float(xy[0]), float(xy[1]), r))
    if len(disks) < n_pillars:  # pragma: no cover - the pillars cover < 15 % of the floor
        raise RuntimeError(f"forest: placed only {len(disks)} of {n_pillars} pillars")
    obstacles = []
    for x, y, r in disks:
        h = mm(rng.uniform(3.0, 7.0))
        obstacles.append(cylinder((x, y, 0.5 * h), r, h))
    return Layout(
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(side_m, side_m, 10.0),
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1]), float(goal[2])),
        obstacles=obstacles,
    )


def forest_dense(rng: np.random.Generator) -> Layout:
    """:func:`forest` three times as dense: 90 pillars in the same 50 × 50 × 10 m box.

    Every range and promise is the forest's: pillars ≥ 1 m apart surface to surface (the
    90 disks, each with its 1 m margin, cover about 15 % of the floor, so 4500 darts place
    them with room to spare), at most 7 m high under a 10 m ceiling. A gap of 1 m is too
    narrow for the vehicle, and many gaps are; flying over every pillar (z ≥ 7.95 m)
    always works: solvable by design. Unlike ``dense-forest`` (floor-to-ceiling pillars
    on a lattice whose every gap is passable) the way may have to go over.
    """
    return forest(rng, n_pillars=90)


def dense_forest(rng: np.random.Generator) -> Layout:
    """Dense forest of floor-to-ceiling pillars: 60–70 in a 40 × 26 × 4 m box.

    Pillars sit on a triangular lattice of spacing 3.6 m, turned by 8–22° against the
    flight direction (so no lattice row is a straight corridor) and shifted at random,
    each jittered by ≤ 0.3 m; radius 0.2–0.4 m. Centres are ≥ 3.0 m apart, so pillars are
    ≥ 2.2 m apart surface to surface: wider than the 2 × 0.95 m the vehicle centre needs,
    so every gap is passable (solvable by design). Centres in x ∈ [4.5, 35.5] m; start
    (1.5, y_s, 2), goal (38.5, y_g, 2), y_s, y_g ∈ [4, 22] m.
    """
    spacing_m, jitter_m, height_m = 3.6, 0.3, 4.0
    lo, hi = np.array([4.8, 0.8]), np.array([35.2, 25.2])
    theta = math.radians(rng.uniform(8.0, 22.0) * (1.0 if rng.random() < 0.5 else -1.0))
    a1 = spacing_m * np.array([math.cos(theta), math.sin(theta)])
    a2 = spacing_m * np.array([math.cos(theta + math.pi / 3), math.sin(theta + math.pi / 3)])
    origin = 0.5 * (lo + hi) + rng.uniform(0.0, 1.0) * a1 + rng.uniform(0.0, 1.0) * a2
    k = np.arange(-12, 13)
    ii, jj = np.meshgrid(k, k, indexing="ij")
    lattice = origin + ii.reshape(-1, 1) * a1 + jj.reshape(-1, 1) * a2
    inside = np.all((lattice >= lo) & (lattice <= hi), axis=1)
    lattice = lattice[inside]
    n_keep = min(len(lattice), int(rng.integers(60, 81)))
    lattice = lattice[np.sort(rng.permutation(len(lattice))[:n_keep])]
    angles = rng.uniform(0.0, 2.0 * math.pi, len(lattice))
    radii = jitter_m * np.sqrt(rng.uniform(0.0, 1.0, len(lattice)))
    centers = lattice + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    obstacles = [
        cylinder((x, y, 0.5 * height_m), rng.uniform(0.2, 0.4), height_m) for x, y in centers
    ]
    return Layout(
        bounds_min=(0.0, 0.0, 0.0),
        bounds_max=(40.0, 26.0, height_m),
        start=(1.5, rng.uniform(4.0, 22.0), 0.5 * height_m),
        goal=(38.5, rng.uniform(4.0, 22.0), 0.5 * height_m),
        obstacles=obstacles,
    )
