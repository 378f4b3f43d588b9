"""Synthetic rock faces with known geometry for the survey planner's tests: a vertical
cylinder sector, a plane, a box of rock, and an ASCII PLY writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def grid_triangles(n_a: int, n_b: int) -> NDArray[np.int64]:
    """Triangles of an (n_a × n_b) vertex grid, index a * n_b + b, wound so that the
    normal is (∂P/∂a) × (∂P/∂b)."""
    idx = np.arange(n_a * n_b).reshape(n_a, n_b)
    q = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(),
                         idx[:-1, 1:].ravel()])  # fmt: skip
    return np.vstack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]).astype(np.int64)


def cylinder_sector(
    radius_m: float, from_deg: float, to_deg: float, z0_m: float, z1_m: float, step_m: float = 0.5
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The outside of a vertical cylinder about the z axis between two azimuths [deg, ENU]
    and two heights [m]: normals point away from the axis."""
    n_a = int(np.ceil(np.radians(to_deg - from_deg) * radius_m / step_m)) + 1
    n_z = int(np.ceil((z1_m - z0_m) / step_m)) + 1
    a = np.radians(np.linspace(from_deg, to_deg, n_a))
    z = np.linspace(z0_m, z1_m, n_z)
    aa, zz = np.meshgrid(a, z, indexing="ij")
    v = np.column_stack([radius_m * np.cos(aa).ravel(), radius_m * np.sin(aa).ravel(), zz.ravel()])
    return v, grid_triangles(n_a, n_z)  # (∂/∂a × ∂/∂z) points outward


def plane(
    origin_W: NDArray[np.float64],
    u_W: NDArray[np.float64],
    v_W: NDArray[np.float64],
    step_m: float = 0.5,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The parallelogram origin + a u + b v, a, b in [0, 1], normal u × v."""
    n_a = int(np.ceil(np.linalg.norm(u_W) / step_m)) + 1
    n_b = int(np.ceil(np.linalg.norm(v_W) / step_m)) + 1
    a, b = np.meshgrid(np.linspace(0, 1, n_a), np.linspace(0, 1, n_b), indexing="ij")
    v = origin_W + a.reshape(-1, 1) * u_W + b.reshape(-1, 1) * v_W
    return v, grid_triangles(n_a, n_b)


def wall(x0: float, x1: float, z0: float, z1: float, y: float = 0.0, step_m: float = 0.5):
    """A vertical wall in the plane y = ``y``, facing −y (the rock is at +y)."""
    along, up = np.array([x1 - x0, 0.0, 0.0]), np.array([0.0, 0.0, z1 - z0])
    return plane(np.array([x0, y, z0]), along, up, step_m)


def box(lo: list[float], hi: list[float]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A closed box [lo, hi] [m], 12 triangles wound outward."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)  # fmt: skip
    t = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])  # fmt: skip
    return v, t.astype(np.int64)


def merge(*meshes: tuple[NDArray[np.float64], NDArray[np.int64]]):
    """One mesh of several: vertices stacked, triangle indices shifted."""
    verts, tris, offset = [], [], 0
    for v, t in meshes:
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    return np.vstack(verts), np.vstack(tris)


def box_distance(points_W: NDArray[np.float64], lo: list[float], hi: list[float]) -> NDArray:
    """Signed distance [m] from points (N, 3) to the box [lo, hi] (negative inside)."""
    c = 0.5 * (np.asarray(lo) + np.asarray(hi))
    h = 0.5 * (np.asarray(hi) - np.asarray(lo))
    q = np.abs(points_W - c) - h
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0)


def write_ply(path: Path, vertices: NDArray[np.float64], triangles: NDArray[np.int64]) -> Path:
    """An ASCII PLY file of a triangle mesh."""
    lines = ["ply", "format ascii 1.0", f"element vertex {len(vertices)}", "property float x",
             "property float y", "property float z", f"element face {len(triangles)}",
             "property list uchar int vertex_indices", "end_header"]  # fmt: skip
    lines += [f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices.tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in triangles.tolist()]
    path.write_text("\n".join(lines) + "\n")
    return path


def sampled(path_W: NDArray[np.float64], step_m: float) -> NDArray[np.float64]:
    """Points along a polyline (P, 3) at most ``step_m`` apart, its corners included."""
    out = [path_W[:1]]
    for a, b in zip(path_W[:-1], path_W[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step_m)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.vstack(out)
