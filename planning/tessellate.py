"""Triangle meshes of a scene's obstacles, for rendering synthetic depth of the scene.

Boxes (with yaw) become their 12 triangles, vertical cylinders a prism of ``segments``
sides with caps, spheres a UV sphere; meshes are taken as they are.  Curved surfaces are
approximated by chords whose vertices lie on the true surface.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from outcrop.planning.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    MeshObstacle,
    Obstacle,
    SphereObstacle,
)
from outcrop.planning.scene import Scene

_BOX_FACES = np.array(
    [
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ]
)


def obstacle_triangles(ob: Obstacle, segments: int = 48) -> tuple[NDArray, NDArray]:
    """(vertices (V, 3) float64 [m, world ENU], triangles (T, 3) int64) of one obstacle."""
    if isinstance(ob, BoxObstacle):
        h = np.asarray(ob.size_m) / 2.0
        corners = (
            np.array(
                [
                    [-1, -1, -1],
                    [1, -1, -1],
                    [1, 1, -1],
                    [-1, 1, -1],
                    [-1, -1, 1],
                    [1, -1, 1],
                    [1, 1, 1],
                    [-1, 1, 1],
                ]
            )
            * h
        )
        c, s = np.cos(np.radians(ob.yaw_deg)), np.sin(np.radians(ob.yaw_deg))
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return corners @ rot.T + ob.center_W, _BOX_FACES.copy()
    if isinstance(ob, CylinderObstacle):
        a = 2 * np.pi * np.arange(segments) / segments
        ring = np.c_[ob.radius_m * np.cos(a), ob.radius_m * np.sin(a)]
        half = ob.height_m / 2.0
        verts = (
            np.vstack(
                [
                    np.c_[ring, np.full(segments, -half)],
                    np.c_[ring, np.full(segments, half)],
                    [[0, 0, -half], [0, 0, half]],
                ]
            )
            + ob.center_W
        )
        i = np.arange(segments)
        j = (i + 1) % segments
        bottom, top = 2 * segments, 2 * segments + 1
        tris = np.vstack(
            [
                np.c_[i, j, segments + j],
                np.c_[i, segments + j, segments + i],
                np.c_[np.full(segments, bottom), j, i],
                np.c_[np.full(segments, top), segments + i, segments + j],
            ]
        )
        return verts, tris
    if isinstance(ob, SphereObstacle):
        n_lat, n_lon = max(segments // 2, 4), segments
        lat = np.pi * np.arange(1, n_lat) / n_lat
        lon = 2 * np.pi * np.arange(n_lon) / n_lon
        la, lo = np.meshgrid(lat, lon, indexing="ij")
        ring = np.c_[
            np.sin(la).ravel() * np.cos(lo).ravel(),
            np.sin(la).ravel() * np.sin(lo).ravel(),
            np.cos(la).ravel(),
        ]
        verts = np.vstack([[[0, 0, 1.0]], ring, [[0, 0, -1.0]]]) * ob.radius_m + ob.center_W
        faces = []
        for r in range(n_lat - 1):
            for k in range(n_lon):
                a0, a1 = 1 + r * n_lon + k, 1 + r * n_lon + (k + 1) % n_lon
                if r == 0:
                    faces.append([0, a0, a1])
                if r == n_lat - 2:
                    faces.append([len(verts) - 1, a1, a0])
                else:
                    b0, b1 = a0 + n_lon, a1 + n_lon
                    faces += [[a0, b0, b1], [a0, b1, a1]]
        return verts, np.array(faces)
    if isinstance(ob, MeshObstacle):
        return np.asarray(ob.vertices_W, dtype=np.float64), np.asarray(ob.triangles)
    raise TypeError(f"unknown obstacle type {type(ob).__name__}")


def scene_triangles(scene: Scene, segments: int = 48) -> tuple[NDArray, NDArray]:
    """All obstacles of ``scene`` as one triangle mesh: (vertices (V, 3), triangles (T, 3))."""
    verts, tris, offset = [], [], 0
    for ob in scene.obstacles:
        v, t = obstacle_triangles(ob, segments)
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.vstack(verts), np.vstack(tris).astype(np.int64)
