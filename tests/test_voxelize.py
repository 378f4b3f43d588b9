"""Field boxes: they cover every obstacle and stay within the resolution of its surface."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENES
from numpy.typing import NDArray

from outcrop.planning import mesh_voxels, voxelize
from outcrop.planning.geometry import SceneGeometry
from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SphereObstacle,
)
from outcrop.planning.scene import load_scene, scene_from_dict

Boxes = tuple[NDArray[np.float64], NDArray[np.float64]]


def covered(
    points: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64], tol: float = 1e-9
) -> NDArray[np.bool_]:
    """Whether each point lies in at least one closed box."""
    order = np.argsort(points[:, 0])
    xs = points[order, 0]
    inside = np.zeros(len(points), dtype=bool)
    for b_lo, b_hi in zip(lo, hi, strict=True):
        i0, i1 = np.searchsorted(xs, [b_lo[0] - tol, b_hi[0] + tol])
        idx = order[i0:i1]
        p = points[idx]
        inside[idx] |= np.all((p >= b_lo - tol) & (p <= b_hi + tol), axis=1)
    return inside


def box_samples(
    rng: np.random.Generator, lo: NDArray[np.float64], hi: NDArray[np.float64], per_box: int = 10
) -> NDArray[np.float64]:
    """Every corner of every box plus random points inside each box."""
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    at_corners = lo[:, None, :] + corners[None] * (hi - lo)[:, None, :]
    inside = lo[:, None, :] + rng.uniform(size=(len(lo), per_box, 3)) * (hi - lo)[:, None, :]
    return np.concatenate([at_corners, inside], axis=1).reshape(-1, 3)


def points_inside(rng: np.random.Generator, geo: SceneGeometry, n: int) -> NDArray[np.float64]:
    """n random points with signed distance < 0 (rejection sampling in the bounding box)."""
    found: list[NDArray[np.float64]] = []
    count = 0
    for _ in range(200):
        p = rng.uniform(geo.obstacles_min_W, geo.obstacles_max_W, (20 * n, 3))
        p = p[geo.signed_distance(p) < 0.0]
        found.append(p)
        count += len(p)
        if count >= n:
            break
    return np.concatenate(found)[:n]


def surface_samples(
    rng: np.random.Generator, verts: NDArray[np.float64], tris: NDArray[np.int64], per_tri: int = 5
) -> NDArray[np.float64]:
    """Random points on every triangle (barycentric), plus the vertices."""
    u, v = rng.uniform(size=(2, len(tris), per_tri))
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    on = a[:, None] + u[..., None] * (b - a)[:, None] + v[..., None] * (c - a)[:, None]
    return np.concatenate([on.reshape(-1, 3), verts])


def assert_cover_and_tight(
    geo: SceneGeometry, boxes: Boxes, inside: NDArray[np.float64], res: float, tol: float = 1e-9
) -> None:
    lo, hi = boxes
    assert lo.shape == hi.shape and lo.shape[1] == 3 and np.all(lo < hi)
    assert covered(inside, lo, hi).all(), "a point of an obstacle is outside every box"
    samples = box_samples(np.random.default_rng(1), lo, hi)
    worst = geo.signed_distance(samples).max()
    assert worst <= res + tol, f"a box point is {worst:.4f} m from the obstacle (res {res})"


def cube_mesh(
    center: NDArray[np.float64], half_m: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return center + half_m * v, np.array(tris, dtype=np.int64)


# --- primitives ----------------------------------------------------------------------------


def test_axis_aligned_box_is_itself() -> None:
    box = BoxObstacle(np.array([10.0, 0.3, 3.0]), np.array([2.0, 4.1, 6.0]))
    lo, hi = SceneGeometry([box]).field_boxes(0.3)
    np.testing.assert_allclose(lo, [[9.0, -1.75, 0.0]], atol=1e-12)
    np.testing.assert_allclose(hi, [[11.0, 2.35, 6.0]], atol=1e-12)


@pytest.mark.parametrize("yaw_deg", [90.0, -90.0, 180.0, 270.0, 360.0])
def test_quarter_turned_box_is_one_box(yaw_deg: float) -> None:
    lo, hi = voxelize.box_to_boxes([0.0, 0.0, 1.0], [4.0, 2.0, 2.0], yaw_deg, 0.5)
    swapped = round(yaw_deg / 90.0) % 2 == 1
    half = [1.0, 2.0, 1.0] if swapped else [2.0, 1.0, 1.0]
    np.testing.assert_allclose(lo, [[-half[0], -half[1], 0.0]])
    np.testing.assert_allclose(hi, [[half[0], half[1], 2.0]])


@pytest.mark.parametrize("yaw_deg", [35.0, -60.0, 89.0])
@pytest.mark.parametrize("res", [0.25, 1.0])
def test_yawed_box_cover_and_tight(yaw_deg: float, res: float) -> None:
    rng = np.random.default_rng(0)
    geo = SceneGeometry(
        [BoxObstacle(np.array([12.0, 2.0, 2.5]), np.array([3.0, 1.5, 5.0]), yaw_deg)]
    )
    boxes = geo.field_boxes(res)
    assert_cover_and_tight(geo, boxes, points_inside(rng, geo, 3000), res)
    extent = geo.obstacles_max_W[:2] - geo.obstacles_min_W[:2]
    assert len(boxes[0]) == math.ceil(extent.min() / res - 1e-9)


@pytest.mark.parametrize("res", [0.1, 0.3, 1.0, 5.0])
def test_cylinder_is_full_height_slabs(res: float) -> None:
    rng = np.random.default_rng(0)
    cyl = CylinderObstacle(np.array([30.0, 2.0, 3.0]), radius_m=0.6, height_m=6.0)
    geo = SceneGeometry([cyl])
    lo, hi = geo.field_boxes(res)
    assert len(lo) == math.ceil(2 * 0.6 / res - 1e-9)
    np.testing.assert_allclose(lo[:, 2], 0.0)
    np.testing.assert_allclose(hi[:, 2], 6.0)
    assert_cover_and_tight(geo, (lo, hi), points_inside(rng, geo, 3000), res)


@pytest.mark.parametrize("res", [0.2, 0.5, 2.0])
def test_sphere_cover_and_tight(res: float) -> None:
    rng = np.random.default_rng(0)
    geo = SceneGeometry([SphereObstacle(np.array([21.0, 2.0, 2.5]), 1.4)])
    assert_cover_and_tight(geo, geo.field_boxes(res), points_inside(rng, geo, 3000), res)


def test_random_primitives_cover_and_tight() -> None:
    rng = np.random.default_rng(0)
    obstacles: list[Obstacle] = []
    for i in range(12):
        c = rng.uniform([0, -10, 0], [40, 10, 8])
        if i % 3 == 0:
            obstacles.append(CylinderObstacle(c, rng.uniform(0.2, 1.5), rng.uniform(1, 10)))
        elif i % 3 == 1:
            obstacles.append(SphereObstacle(c, rng.uniform(0.2, 2.0)))
        else:
            obstacles.append(BoxObstacle(c, rng.uniform(0.2, 4.0, 3), rng.uniform(-180, 180)))
    geo = SceneGeometry(obstacles)
    assert_cover_and_tight(geo, geo.field_boxes(0.4), points_inside(rng, geo, 5000), 0.4)


def test_resolution_is_checked() -> None:
    with pytest.raises(ValueError, match=r"resolution_m: must be finite and > 0, got 0"):
        voxelize.cylinder_to_boxes([0, 0, 0], 1.0, 1.0, 0)
    with pytest.raises(ValueError, match=r"resolution_m: must be finite and > 0, got nan"):
        voxelize.sphere_to_boxes([0, 0, 0], 1.0, float("nan"))


# --- voxels and meshes ---------------------------------------------------------------------


def test_triangle_voxels_have_no_gaps_and_no_strays() -> None:
    rng = np.random.default_rng(0)
    verts = np.array([[0.13, 0.21, 0.07], [3.71, 1.02, 2.43], [1.17, 2.93, 0.61]])
    tris = np.array([[0, 1, 2]])
    voxel = 0.25
    occ = mesh_voxels.triangles_to_voxels(verts, tris, voxel, np.zeros(3), (16, 13, 11))
    on = surface_samples(rng, verts, tris, per_tri=20000)
    idx = np.floor(on / voxel).astype(int)
    assert occ[idx[:, 0], idx[:, 1], idx[:, 2]].all()
    geo = SceneGeometry([MeshObstacle(Path("tri.ply"), verts, tris)])
    centres = (np.argwhere(occ) + 0.5) * voxel
    assert geo.signed_distance(centres).max() <= 0.5 * math.sqrt(3) * voxel + 1e-5


def test_watertight_mesh_is_filled() -> None:
    rng = np.random.default_rng(0)
    verts, tris = cube_mesh(np.array([3.0, -1.0, 2.0]), 1.3)
    geo = SceneGeometry([MeshObstacle(Path("cube.ply"), verts, tris)])
    inside = np.concatenate([points_inside(rng, geo, 3000), surface_samples(rng, verts, tris)])
    assert_cover_and_tight(geo, geo.field_boxes(0.3), inside, 0.3, tol=1e-4)
    lo, hi = geo.field_boxes(0.3, fill_meshes=False)
    assert not covered(np.array([[3.0, -1.0, 2.0]]), lo, hi)[0]
    assert covered(surface_samples(rng, verts, tris), lo, hi).all()


def test_hollow_mesh_keeps_its_cavity_free() -> None:
    rng = np.random.default_rng(0)
    c = np.array([0.0, 0.0, 5.0])
    outer_v, outer_t = cube_mesh(c, 3.0)
    inner_v, inner_t = cube_mesh(c, 2.0)
    verts = np.concatenate([outer_v, inner_v])
    tris = np.concatenate([outer_t, inner_t[:, ::-1] + len(outer_v)])  # cavity faces inward
    geo = SceneGeometry([MeshObstacle(Path("hollow.ply"), verts, tris)])
    assert geo.nearest_distance(c) == pytest.approx(2.0, abs=1e-4)
    inside = np.concatenate([points_inside(rng, geo, 3000), surface_samples(rng, verts, tris)])
    lo, hi = geo.field_boxes(0.4)
    assert_cover_and_tight(geo, (lo, hi), inside, 0.4, tol=1e-4)
    assert not covered(np.array([c]), lo, hi)[0]


def test_open_mesh_surface_is_covered() -> None:
    rng = np.random.default_rng(0)
    xs, ys = np.meshgrid(np.linspace(0, 6, 13), np.linspace(0, 4, 9), indexing="ij")
    zs = 0.4 * np.sin(xs) * np.cos(ys)
    verts = np.column_stack([xs.ravel(), ys.ravel(), zs.ravel()])
    tris = []
    for i in range(12):
        for j in range(8):
            a, b, c, d = i * 9 + j, (i + 1) * 9 + j, (i + 1) * 9 + j + 1, i * 9 + j + 1
            tris += [(a, b, c), (a, c, d)]
    tri_arr = np.array(tris)
    geo = SceneGeometry([MeshObstacle(Path("terrain.ply"), verts, tri_arr)])
    on = surface_samples(rng, verts, tri_arr)
    assert_cover_and_tight(geo, geo.field_boxes(0.5), on, 0.5, tol=1e-4)


def test_chunked_voxelisation_matches_one_grid() -> None:
    rng = np.random.default_rng(0)
    scene = load_scene(SCENES / "mixed.json")
    rock = scene.obstacles[-1]
    assert isinstance(rock, MeshObstacle)
    geo = SceneGeometry([rock])
    fill = geo.signed_distance
    whole = mesh_voxels.mesh_to_boxes(rock.vertices_W, rock.triangles, 0.3, fill)
    chunked = mesh_voxels.mesh_to_boxes(
        rock.vertices_W, rock.triangles, 0.3, fill, max_grid_voxels=200
    )
    assert len(chunked[0]) > len(whole[0])

    def volume(b: Boxes) -> float:
        return float(np.prod(b[1] - b[0], axis=1).sum())

    assert volume(chunked) == pytest.approx(volume(whole))
    assert_cover_and_tight(geo, chunked, points_inside(rng, geo, 2000), 0.3, tol=1e-4)


def test_outcrop_face_boxes_cover_and_tight() -> None:
    rng = np.random.default_rng(0)
    scene = load_scene(SCENES / "outcrop_face.json")
    geo = scene.geometry
    boxes = geo.field_boxes(1.0)
    assert len(boxes[0]) < 1000
    assert_cover_and_tight(geo, boxes, points_inside(rng, geo, 5000), 1.0, tol=1e-4)


def test_real_outcrop_mesh_boxes(shared_data: Path) -> None:
    path = shared_data / "outcrop_trier" / "terrain_without_rock.obj"
    scene = scene_from_dict(
        {
            "bounds": {"min": [-40, -10, 125], "max": [175, 160, 235]},
            "start": [60, 70, 230],
            "goal": [100, 70, 230],
            "obstacles": [{"type": "mesh", "path": str(path)}],
        }
    )
    mesh = scene.obstacles[0]
    assert isinstance(mesh, MeshObstacle)
    lo, hi = scene.geometry.field_boxes(1.0)
    assert covered(mesh.vertices_W, lo, hi).all()
    rng = np.random.default_rng(0)
    pick = rng.choice(len(lo), 500, replace=False)
    samples = box_samples(rng, lo[pick], hi[pick], per_box=4)
    assert scene.geometry.signed_distance(samples).max() <= 1.0 + 1e-3
