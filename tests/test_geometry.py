"""True signed distances: analytic cases, exactness of the candidate grid, meshes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENES
from numpy.typing import NDArray

from outcrop.planning.geometry import SceneGeometry
from outcrop.planning.mesh_io import MeshDistance, is_watertight, load_triangle_mesh
from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SphereObstacle,
)
from outcrop.planning.scene import load_scene, scene_from_dict


def rot_z(yaw_deg: float) -> NDArray[np.float64]:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def reference_sd(ob: Obstacle, p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Plain numpy signed distance of (N, 3) points to one primitive, for comparison."""
    if isinstance(ob, SphereObstacle):
        return np.linalg.norm(p - ob.center_W, axis=1) - ob.radius_m
    if isinstance(ob, CylinderObstacle):
        q = np.column_stack(
            [
                np.linalg.norm(p[:, :2] - ob.center_W[:2], axis=1) - ob.radius_m,
                np.abs(p[:, 2] - ob.center_W[2]) - 0.5 * ob.height_m,
            ]
        )
    elif isinstance(ob, BoxObstacle):
        local = (p - ob.center_W) @ rot_z(ob.yaw_deg)  # world -> box frame
        q = np.abs(local) - 0.5 * ob.size_m
    else:
        raise TypeError(ob)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def cube_mesh(
    center: NDArray[np.float64], half_m: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Closed outward-wound cube: 8 vertices, 12 triangles."""
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return center + half_m * v, np.array(tris, dtype=np.int64)


# --- analytic cases ------------------------------------------------------------------------


def test_sphere_is_hit_at_radius() -> None:
    rng = np.random.default_rng(0)
    c, r = np.array([1.0, -2.0, 3.0]), 1.5
    geo = SceneGeometry([SphereObstacle(c, r)])
    u = rng.normal(size=(100, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    for delta in (-0.5, -0.01, 0.0, 0.01, 0.5, 7.0):
        np.testing.assert_allclose(geo.signed_distance(c + (r + delta) * u), delta, atol=1e-12)
    assert geo.nearest_distance(c) == pytest.approx(-r)


def test_box_face_edge_corner_and_inside() -> None:
    box = BoxObstacle(np.array([10.0, 0.0, 3.0]), np.array([2.0, 4.0, 6.0]))
    geo = SceneGeometry([box])
    points = np.array(
        [
            [11.7, 0.5, 3.0],  # 0.7 m in front of the +x face
            [10.0, -2.25, 1.0],  # 0.25 m beyond the −y face
            [10.0, 0.0, 6.4],  # 0.4 m above the top
            [12.0, 3.0, 3.0],  # beyond the (+x, +y) edge: (1, 1) -> √2
            [12.0, 3.0, 8.0],  # beyond the corner: (1, 1, 2) -> √6
            [10.0, 0.0, 3.0],  # centre: 1 m to the ±x faces
            [10.8, 0.0, 3.0],  # 0.2 m inside the +x face
        ]
    )
    expected = [0.7, 0.25, 0.4, math.sqrt(2), math.sqrt(6), -1.0, -0.2]
    np.testing.assert_allclose(geo.signed_distance(points), expected, atol=1e-12)


def test_yawed_box() -> None:
    c = np.array([20.0, 5.0, 3.0])
    box = BoxObstacle(c, np.array([4.0, 2.0, 2.0]), yaw_deg=30.0)
    geo = SceneGeometry([box])
    rot = rot_z(30.0)
    local = np.array(
        [
            [2.5, 0.0, 0.0],
            [0.0, 1.3, 0.0],
            [2.3, 1.4, 0.0],
            [-2.3, -1.4, 1.6],
            [1.9, 0.0, 0.0],
            [0.0, 0.0, 0.0],
        ]
    )
    expected = [0.5, 0.3, 0.5, math.sqrt(0.09 + 0.16 + 0.36), -0.1, -1.0]
    np.testing.assert_allclose(geo.signed_distance(c + local @ rot.T), expected, atol=1e-12)
    # Inside the unrotated 4 x 2 footprint, but outside the turned one.
    assert geo.nearest_distance(c + np.array([1.9, -0.9, 0.0])) > 0.0


def test_cylinder_side_cap_rim_and_inside() -> None:
    cyl = CylinderObstacle(np.array([30.0, 2.0, 3.0]), radius_m=0.6, height_m=6.0)
    geo = SceneGeometry([cyl])
    points = np.array(
        [
            [31.1, 2.0, 3.0],  # side: 0.5 m out radially at mid height
            [30.0, 2.4, 6.3],  # cap: 0.3 m above the top, inside the radius
            [30.0, 2.0, -0.8],  # below the bottom cap
            [31.0, 2.0, 6.3],  # rim: radial 0.4, axial 0.3 -> 0.5
            [30.0, 2.0, 3.0],  # on the axis: −radius
            [30.0, 2.0, 5.9],  # near the top, inside: −0.1
        ]
    )
    expected = [0.5, 0.3, 0.8, 0.5, -0.6, -0.1]
    np.testing.assert_allclose(geo.signed_distance(points), expected, atol=1e-12)


def random_primitives(rng: np.random.Generator, n: int) -> list[Obstacle]:
    obstacles: list[Obstacle] = []
    for i in range(n):
        c = rng.uniform([0, -10, 0], [40, 10, 8])
        if i % 3 == 0:
            obstacles.append(CylinderObstacle(c, rng.uniform(0.2, 1.5), rng.uniform(1, 10)))
        elif i % 3 == 1:
            obstacles.append(SphereObstacle(c, rng.uniform(0.2, 2.0)))
        else:
            obstacles.append(BoxObstacle(c, rng.uniform(0.2, 4.0, 3), rng.uniform(-180, 180)))
    return obstacles


@pytest.mark.parametrize("hash_cells", [1, 64, 32768])
def test_candidate_grid_is_exact(hash_cells: int) -> None:
    rng = np.random.default_rng(0)
    obstacles = random_primitives(rng, 40)
    geo = SceneGeometry(
        obstacles, domain_min_W=[-5, -15, 0], domain_max_W=[45, 15, 10], hash_cells=hash_cells
    )
    # Inside the grid, near surfaces, and far outside it.
    points = np.concatenate(
        [
            rng.uniform([-5, -15, 0], [45, 15, 10], (20000, 3)),
            rng.uniform([-200, -200, -200], [200, 200, 200], (2000, 3)),
        ]
    )
    expected = np.min([reference_sd(ob, points) for ob in obstacles], axis=0)
    np.testing.assert_allclose(geo.signed_distance(points), expected, atol=1e-9)
    single = np.array([geo.nearest_distance(p) for p in points[::20]])
    np.testing.assert_allclose(single, expected[::20], atol=1e-9)


def test_signed_distance_keeps_leading_shape() -> None:
    geo = SceneGeometry([SphereObstacle(np.zeros(3), 1.0)])
    grid = np.zeros((4, 5, 3))
    grid[..., 0] = 2.0
    out = geo.signed_distance(grid)
    assert out.shape == (4, 5)
    np.testing.assert_allclose(out, 1.0)


def test_empty_scene_is_infinitely_far() -> None:
    geo = SceneGeometry([])
    assert np.all(np.isinf(geo.signed_distance(np.zeros((3, 3)))))
    assert geo.nearest_distance((1.0, 2.0, 3.0)) == math.inf
    lo, hi = geo.field_boxes(0.5)
    assert lo.shape == hi.shape == (0, 3)


def test_bad_points_raise() -> None:
    geo = SceneGeometry([SphereObstacle(np.zeros(3), 1.0)])
    with pytest.raises(ValueError, match=r"points_W: expected shape \(N, 3\), got \(4, 2\)"):
        geo.signed_distance(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"points_W: every coordinate must be finite"):
        geo.signed_distance([[0.0, np.nan, 0.0]])
    with pytest.raises(ValueError, match=r"point_W: expected 3 numbers, got \[1.0, 2.0\]"):
        geo.nearest_distance([1.0, 2.0])
    with pytest.raises(ValueError, match=r"point_W: every coordinate must be finite"):
        geo.nearest_distance((0.0, math.inf, 0.0))
    with pytest.raises(ValueError, match=r"resolution_m: must be finite and > 0, got -1"):
        geo.field_boxes(-1)


def test_obstacle_extent() -> None:
    box = BoxObstacle(np.array([0.0, 0.0, 1.0]), np.array([2.0, 2.0, 2.0]), yaw_deg=45.0)
    cyl = CylinderObstacle(np.array([5.0, 0.0, 2.0]), radius_m=0.5, height_m=4.0)
    geo = SceneGeometry([box, cyl])
    np.testing.assert_allclose(geo.obstacles_min_W, [-math.sqrt(2), -math.sqrt(2), 0.0])
    np.testing.assert_allclose(geo.obstacles_max_W, [5.5, math.sqrt(2), 4.0])


# --- meshes --------------------------------------------------------------------------------


def test_watertight_cube_mesh_matches_box() -> None:
    rng = np.random.default_rng(0)
    c = np.array([3.0, -1.0, 2.0])
    verts, tris = cube_mesh(c, 1.0)
    assert is_watertight(verts, tris)
    mesh_geo = SceneGeometry([MeshObstacle(Path("cube.ply"), verts, tris)])
    box = BoxObstacle(c, np.full(3, 2.0))
    points = c + rng.uniform(-4, 4, (5000, 3))
    np.testing.assert_allclose(
        mesh_geo.signed_distance(points), reference_sd(box, points), atol=1e-4
    )
    assert mesh_geo.nearest_distance(c) == pytest.approx(-1.0, abs=1e-4)


def test_open_mesh_distance_is_unsigned() -> None:
    verts = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 2.0, 0.0], [0.0, 2.0, 0.0]])
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    assert not is_watertight(verts, tris)
    geo = SceneGeometry([MeshObstacle(Path("plate.ply"), verts, tris)])
    d = geo.signed_distance([[1.0, 1.0, 0.5], [1.0, 1.0, -0.5], [3.0, 1.0, 0.0]])
    np.testing.assert_allclose(d, [0.5, 0.5, 1.0], atol=1e-5)


def test_mesh_and_primitives_combine() -> None:
    rng = np.random.default_rng(0)
    verts, tris = cube_mesh(np.array([10.0, 0.0, 2.0]), 1.0)
    sphere = SphereObstacle(np.array([0.0, 0.0, 2.0]), 1.0)
    geo = SceneGeometry(
        [sphere, MeshObstacle(Path("cube.ply"), verts, tris)],
        domain_min_W=[-5, -5, 0],
        domain_max_W=[15, 5, 5],
    )
    points = rng.uniform([-8, -8, -2], [18, 8, 8], (5000, 3))
    cube = BoxObstacle(np.array([10.0, 0.0, 2.0]), np.full(3, 2.0))
    expected = np.minimum(reference_sd(sphere, points), reference_sd(cube, points))
    np.testing.assert_allclose(geo.signed_distance(points), expected, atol=1e-4)
    single = [geo.nearest_distance(p) for p in points[:300]]
    np.testing.assert_allclose(single, expected[:300], atol=1e-4)


def test_mesh_readers_and_stl_welding(tmp_path: Path) -> None:
    verts, tris = cube_mesh(np.zeros(3), 0.5)
    facets = []
    for a, b, c in tris:
        facets.append(
            "facet normal 0 0 0\nouter loop\n"
            + "".join(f"vertex {x} {y} {z}\n" for x, y, z in verts[[a, b, c]])
            + "endloop\nendfacet\n"
        )
    (tmp_path / "cube.stl").write_text("solid cube\n" + "".join(facets) + "endsolid cube\n")
    v_stl, t_stl = load_triangle_mesh(tmp_path / "cube.stl")
    assert t_stl.shape == (12, 3) and t_stl.dtype == np.int64 and v_stl.dtype == np.float64
    assert is_watertight(v_stl, t_stl)  # corners stored per facet, welded for the check
    dist = MeshDistance(v_stl, t_stl).signed_distance(np.array([[0.0, 0.0, 0.0], [0, 0, 2.0]]))
    np.testing.assert_allclose(dist, [-0.5, 1.5], atol=1e-5)
    with pytest.raises(FileNotFoundError):
        load_triangle_mesh(tmp_path / "absent.obj")


def test_bundled_boulder_is_signed() -> None:
    scene = load_scene(SCENES / "mixed.json")
    rock = scene.obstacles[-1]
    assert isinstance(rock, MeshObstacle)
    centre = rock.vertices_W.mean(axis=0)
    assert scene.geometry.nearest_distance(centre) < -0.8


def test_real_outcrop_mesh(shared_data: Path) -> None:
    path = shared_data / "outcrop_trier" / "terrain_without_rock.obj"
    scene = scene_from_dict(
        {
            "bounds": {"min": [-40, -10, 125], "max": [175, 160, 235]},
            "start": [60, 70, 230],
            "goal": [100, 70, 230],
            "obstacles": [{"type": "mesh", "path": str(path)}],
        },
        name="trier",
    )
    mesh = scene.obstacles[0]
    assert isinstance(mesh, MeshObstacle)
    assert mesh.vertices_W.shape == (90762, 3) and mesh.triangles.shape == (180716, 3)
    np.testing.assert_allclose(mesh.vertices_W.min(axis=0), [-34.0, -3.8, 130.5], atol=0.05)
    np.testing.assert_allclose(mesh.vertices_W.max(axis=0), [170.4, 152.4, 226.7], atol=0.05)
    rng = np.random.default_rng(0)
    on_surface = mesh.vertices_W[rng.choice(len(mesh.vertices_W), 2000, replace=False)]
    assert np.all(np.abs(scene.geometry.signed_distance(on_surface)) < 1e-3)
    # An open terrain: distances are unsigned; 10 m above a vertex is at most 10 m away.
    above = scene.geometry.signed_distance(on_surface + [0.0, 0.0, 10.0])
    assert np.all(above > 0.0) and np.all(above <= 10.0 + 1e-3)
    d_start = scene.geometry.nearest_distance(scene.start_W)
    assert d_start == pytest.approx(scene.geometry.signed_distance(scene.start_W[None])[0])
