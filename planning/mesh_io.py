"""Open3D adapter for triangle meshes: loading files and distance queries.

This is the only module of the project that imports :mod:`open3d` (ARCHITECTURE.md,
"Layers"). Everything it returns is plain numpy. Importing open3d takes about a second, so
the rest of ``planning`` imports this module lazily, only when a scene has a mesh.

Distances come from ``open3d.t.geometry.RaycastingScene``, which works in float32. To keep
float32 rounding small for meshes far from the origin (the Trier mesh sits at z ≈ 130–227 m)
vertices and queries are shifted by the centre of the mesh's bounding box first, so the
distances are good to about 1e-5 of the mesh's extent.

Signed or unsigned
------------------
A *watertight* mesh (every edge shared by exactly two triangles that traverse it in
opposite directions) bounds a solid: :meth:`MeshDistance.signed_distance` is then negative
inside, with the sign from ``compute_signed_distance`` (ray-crossing parity). An *open* mesh
(a terrain patch, a scan with holes) has no inside: the distance is unsigned
(``compute_distance``), never negative, and zero only on the surface itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import open3d as o3d
from numpy.typing import ArrayLike, NDArray

#: File types read by :func:`load_triangle_mesh` (Open3D's triangle-mesh readers).
MESH_SUFFIXES = (".ply", ".obj", ".stl", ".off", ".gltf", ".glb")


def _tensor(array: NDArray[Any], dtype: o3d.core.Dtype) -> o3d.core.Tensor:
    """An Open3D CPU tensor holding a copy of ``array``."""
    return o3d.core.Tensor(array, dtype, o3d.core.Device("CPU:0"))


def load_triangle_mesh(path: str | Path) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Read a triangle mesh file.

    Parameters
    ----------
    path : str or Path
        A ``.ply``, ``.obj``, ``.stl``, ``.off``, ``.gltf`` or ``.glb`` file. Vertex
        coordinates are taken as they are stored (for scenes: metres, world ENU).

    Returns
    -------
    vertices : (V, 3) float64
        Vertex positions, in the file's units and frame.
    triangles : (T, 3) int64
        Vertex indices of each triangle, in the file's winding order.

    Raises
    ------
    FileNotFoundError
        When ``path`` does not exist.
    OSError
        When the file cannot be read.
    ValueError
        When the suffix is not a mesh type, or the file holds no triangles (e.g. a point
        cloud, or a file Open3D could not parse).
    """
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"mesh file {str(path)!r}: suffix must be one of {MESH_SUFFIXES}")
    if not path.is_file():
        raise FileNotFoundError(f"mesh file {str(path)!r} does not exist")
    with path.open("rb") as stream:  # raises PermissionError etc. with the OS's reason
        stream.read(1)
    # Open3D reports parse problems as log lines and returns an empty mesh; silence the
    # log (a missing .mtl beside an .obj is common and harmless) and check the result.
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        mesh = o3d.io.read_triangle_mesh(path)
    vertices = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3).copy()
    triangles = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1, 3).copy()
    if triangles.shape[0] == 0:
        raise ValueError(
            f"mesh file {str(path)!r} has no triangles ({vertices.shape[0]} vertices read)"
        )
    return vertices, triangles


def is_watertight(vertices: ArrayLike, triangles: ArrayLike) -> bool:
    """Whether a mesh is closed and consistently oriented.

    Vertices at identical positions are welded first (STL files store every triangle's
    corners separately). The mesh is watertight when every directed edge ``a → b`` occurs
    exactly once and its reverse ``b → a`` exactly once, i.e. every edge joins exactly two
    triangles with consistent winding.

    Parameters
    ----------
    vertices : array-like, (V, 3) float
    triangles : array-like, (T, 3) int

    Returns
    -------
    bool
        True when the mesh bounds a solid.
    """
    verts = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if tris.shape[0] < 4:
        return False
    _, weld = np.unique(verts, axis=0, return_inverse=True)
    tris = weld.reshape(-1)[tris]
    if np.any((tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 2] == tris[:, 0])):
        return False
    n = np.int64(tris.max() + 1)
    tail = tris.reshape(-1)
    head = np.roll(tris, -1, axis=1).reshape(-1)
    forward = np.sort(tail * n + head)
    if np.any(forward[1:] == forward[:-1]):
        return False
    backward = np.sort(head * n + tail)
    return bool(np.array_equal(forward, backward))


class MeshDistance:
    """Distance from points to one triangle mesh, through Open3D's ``RaycastingScene``.

    Parameters
    ----------
    vertices_W : array-like, (V, 3) float, metres, world ENU
    triangles : array-like, (T, 3) int
        Vertex indices; T >= 1.

    Attributes
    ----------
    is_watertight : bool
        True when distances are signed (negative inside); False for an open mesh, whose
        distances are unsigned. See the module docstring.
    """

    def __init__(self, vertices_W: ArrayLike, triangles: ArrayLike) -> None:
        verts = np.asarray(vertices_W, dtype=np.float64)
        tris = np.asarray(triangles, dtype=np.int64)
        if verts.ndim != 2 or verts.shape[1] != 3 or verts.shape[0] == 0:
            raise ValueError(f"vertices_W: expected shape (V, 3), got {verts.shape}")
        if tris.ndim != 2 or tris.shape[1] != 3 or tris.shape[0] == 0:
            raise ValueError(f"triangles: expected shape (T, 3) with T >= 1, got {tris.shape}")
        if tris.min() < 0 or tris.max() >= verts.shape[0]:
            raise ValueError(
                f"triangles: indices must lie in [0, {verts.shape[0]}), "
                f"got [{tris.min()}, {tris.max()}]"
            )
        self.is_watertight = is_watertight(verts, tris)
        self._offset_W = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            _tensor((verts - self._offset_W).astype(np.float32), o3d.core.float32),
            _tensor(tris.astype(np.uint32), o3d.core.uint32),
        )

    def signed_distance(self, points_W: ArrayLike, nsamples: int = 1) -> NDArray[np.float64]:
        """Distance from each point to the mesh surface.

        Parameters
        ----------
        points_W : array-like, (N, 3) float, metres, world ENU
        nsamples : int
            Rays cast per point to decide inside/outside (odd; only used when
            watertight). More rays guard against sign flips when a ray grazes an edge.

        Returns
        -------
        (N,) float64, metres
            Signed distance (negative inside) when the mesh is watertight, unsigned
            distance otherwise.
        """
        pts = np.asarray(points_W, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points_W: expected shape (N, 3), got {pts.shape}")
        if pts.shape[0] == 0:
            return np.empty(0, dtype=np.float64)
        query = _tensor((pts - self._offset_W).astype(np.float32), o3d.core.float32)
        if self.is_watertight:
            dist = self._scene.compute_signed_distance(query, nsamples=nsamples)
        else:
            dist = self._scene.compute_distance(query)
        return dist.numpy().astype(np.float64)

    def distance_at(self, x: float, y: float, z: float) -> float:
        """:meth:`signed_distance` for one point given as coordinates [m, world ENU]."""
        query = np.array(
            [[x - self._offset_W[0], y - self._offset_W[1], z - self._offset_W[2]]],
            dtype=np.float32,
        )
        tensor = _tensor(query, o3d.core.float32)
        if self.is_watertight:
            return float(self._scene.compute_signed_distance(tensor, nthreads=1).numpy()[0])
        return float(self._scene.compute_distance(tensor, nthreads=1).numpy()[0])
