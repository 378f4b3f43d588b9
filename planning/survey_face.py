"""The face to survey, cut from a mesh file: its steep part or a region, normals out of rock.

:func:`load_face` reads a ``.ply``, ``.obj`` or ``.stl`` mesh (world ENU metres, through
:func:`outcrop.planning.mesh_io.load_triangle_mesh`), orients the whole mesh so that every
triangle's normal points away from the rock, and selects the face:

- with ``--region`` (a box ``xmin,ymin,zmin,xmax,ymax,zmax`` [m]): the triangles whose
  centroid lies in the box, all of them unless a minimum slope is given as well;
- without: the triangles steeper than the minimum slope (default 60°), and of those the
  largest part (triangles closer than ``part_gap_m`` joined; the rest is reported, not
  planned: choose it with ``--region``).

The *slope* of a triangle is the angle of its outward normal from straight up: 0° flat
ground, 90° a vertical wall, above 90° an overhang (180°: a roof seen from below).

Which side is out of the rock
-----------------------------
Vertices at the same position are welded first (an STL stores each triangle's corners
apart).  Then, for each connected part of the mesh (triangles sharing edges):

1. the winding is made consistent: a triangle whose shared edge runs the same way as its
   neighbour's is turned over (breadth-first from one triangle of the part);
2. the side is chosen: a *closed* part (every edge shared by two triangles) faces outward
   (positive enclosed volume); an *open* part — a terrain, a scan of a slope — faces the
   side its area-weighted mean normal points up to (a terrain's rock lies below its
   surface; its walls and overhangs follow by the consistent winding); an open part that is
   vertical on average (|mean normal z| < 0.05: a wall alone, without ground) keeps the
   file's own winding (right-hand rule), and ``flip`` (``--flip-normals``) turns the whole
   mesh over when that is the wrong side.

Errors are :class:`SurveyError`, one line: a file that cannot be read, a region or slope
that selects no surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from outcrop.planning.survey_types import Face

__all__ = ["FaceSelection", "Region", "SurveyError", "load_face", "orient_mesh", "select_face"]

DEFAULT_MIN_SLOPE_DEG = 60.0
_LEVEL_MEAN_Z = 0.05  # |area-weighted mean normal z| below this: no up side to choose


class SurveyError(ValueError):
    """A survey that cannot be planned as asked; the message is one line."""


@dataclass(frozen=True)
class Region:
    """An axis-aligned box [m, world ENU] that cuts the face: lo (3,) < hi (3,)."""

    lo_W: NDArray[np.float64]
    hi_W: NDArray[np.float64]

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo_W, dtype=np.float64).reshape(-1)
        hi = np.asarray(self.hi_W, dtype=np.float64).reshape(-1)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(np.r_[lo, hi])):
            raise SurveyError(f"region: expected two finite corners, got {lo} and {hi}")
        if np.any(lo >= hi):
            raise SurveyError(
                f"region: min must be below max on every axis, got min {lo.tolist()} max "
                f"{hi.tolist()}"
            )
        object.__setattr__(self, "lo_W", lo)
        object.__setattr__(self, "hi_W", hi)

    @classmethod
    def parse(cls, text: str) -> Region:
        """``"xmin,ymin,zmin,xmax,ymax,zmax"`` [m] → Region; SurveyError otherwise."""
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            values = []
        if len(values) != 6 or not all(math.isfinite(v) for v in values):
            raise SurveyError(
                f"--region expects xmin,ymin,zmin,xmax,ymax,zmax (six numbers in metres), got "
                f"{text!r}"
            )
        return cls(np.array(values[:3]), np.array(values[3:]))

    def contains(self, points_W: NDArray[np.float64]) -> NDArray[np.bool_]:
        """(N,) True where ``points_W`` (N, 3) lies in the closed box."""
        return np.all((points_W >= self.lo_W) & (points_W <= self.hi_W), axis=1)

    def __str__(self) -> str:
        return ",".join(f"{v:g}" for v in (*self.lo_W, *self.hi_W))


@dataclass(frozen=True)
class FaceSelection:
    """A face and the rock it belongs to.

    Attributes
    ----------
    face : Face
        The triangles to photograph, normals out of the rock.
    rock_vertices_W : (V, 3) float64 [m]
    rock_triangles : (T, 3) int64
        The whole mesh, oriented the same way: what the vehicle must keep clear of.
    orientation : str
        How the side out of the rock was chosen (see the module docstring).
    flipped_triangles : int
        Triangles turned over to make the winding consistent.
    mesh_area_m2, face_area_m2, left_out_area_m2 : float
        The whole mesh's area, the face's, and the area of the steep parts left out.
    parts_left_out : int
        Steep parts other than the largest (without a region).
    """

    face: Face
    rock_vertices_W: NDArray[np.float64]
    rock_triangles: NDArray[np.int64]
    orientation: str
    flipped_triangles: int
    mesh_area_m2: float
    face_area_m2: float
    left_out_area_m2: float = 0.0
    parts_left_out: int = 0


def load_face(
    path: str | Path,
    region: Region | None = None,
    min_slope_deg: float | None = None,
    flip: bool = False,
    part_gap_m: float = 3.0,
) -> FaceSelection:
    """Read a mesh file and select its face (see the module docstring).

    Parameters
    ----------
    path : str or Path
        ``.ply``, ``.obj`` or ``.stl`` (any suffix :mod:`outcrop.planning.mesh_io` reads).
    region : Region, optional
    min_slope_deg : float, optional
        Keep triangles steeper than this [deg, 0–180]; default 60 without a region, none
        with one.
    flip : bool
        Turn the oriented mesh over (the rock is on the other side).
    part_gap_m : float
        Without a region: steep triangles closer than this [m] belong to one part.
    """
    from outcrop.planning.mesh_io import load_triangle_mesh  # imports open3d (~1 s)

    try:
        vertices, triangles = load_triangle_mesh(path)
    except (OSError, ValueError) as exc:
        raise SurveyError(f"cannot read the face {str(path)!r}: {_one_line(exc)}") from None
    if not np.all(np.isfinite(vertices)):
        raise SurveyError(f"cannot read the face {str(path)!r}: vertices with NaN or inf")
    return select_face(vertices, triangles, region, min_slope_deg, flip, part_gap_m, str(path))


def select_face(
    vertices_W: ArrayLike,
    triangles: ArrayLike,
    region: Region | None = None,
    min_slope_deg: float | None = None,
    flip: bool = False,
    part_gap_m: float = 3.0,
    name: str = "the mesh",
) -> FaceSelection:
    """:func:`load_face` on a mesh in memory: ``vertices_W`` (V, 3) [m], ``triangles``
    (T, 3) int."""
    if min_slope_deg is not None and not (0.0 <= min_slope_deg < 180.0):
        raise SurveyError(f"--min-slope-deg: expected degrees in [0, 180), got {min_slope_deg}")
    verts, tris, orientation, flipped = orient_mesh(vertices_W, triangles)
    if flip:
        tris = tris[:, ::-1].copy()
        orientation += ", then flipped (--flip-normals)"
    rock = Face.from_mesh(verts, tris)
    slope_deg = np.degrees(np.arccos(np.clip(rock.normals_W[:, 2], -1.0, 1.0)))
    keep = np.ones(len(rock.triangles), dtype=bool)
    what = []
    if region is not None:
        keep &= region.contains(rock.centroids_W)
        what.append(f"in the region {region}")
    slope = DEFAULT_MIN_SLOPE_DEG if (region is None and min_slope_deg is None) else min_slope_deg
    if slope is not None:
        keep &= slope_deg > slope
        what.append(f"steeper than {slope:g}°")
    if not np.any(keep):
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        raise SurveyError(
            f"no surface of {name} is {' and '.join(what)} (the mesh spans "
            f"{_span(lo, hi)}, steepest {slope_deg.max():.0f}°)"
        )
    left_out, parts = 0.0, 0
    if region is None:
        keep, left_out, parts = _largest_part(rock, keep, part_gap_m)
    face = Face(verts, rock.triangles[keep], rock.normals_W[keep], rock.areas_m2[keep])
    return FaceSelection(face, verts, rock.triangles, orientation, flipped, rock.area_m2,
                         face.area_m2, left_out, parts)  # fmt: skip


def orient_mesh(
    vertices_W: ArrayLike, triangles: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.int64], str, int]:
    """Weld, wind consistently and orient each part out of the rock (module docstring).

    Returns
    -------
    vertices_W : (V', 3) float64, welded
    triangles : (T', 3) int64, degenerate ones removed, oriented
    orientation : str
        The rules used, e.g. ``"open part: normals up (terrain)"``.
    flipped : int
        Triangles turned over for a consistent winding.
    """
    v = np.asarray(vertices_W, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    v, weld = np.unique(v, axis=0, return_inverse=True)
    t = weld.reshape(-1)[t]
    t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 2] != t[:, 0])]
    if len(t) == 0:
        raise SurveyError("the mesh has no triangle of non-zero area")
    n = len(t)
    tail = t.reshape(-1)
    head = np.roll(t, -1, axis=1).reshape(-1)
    owner = np.repeat(np.arange(n), 3)
    key = np.minimum(tail, head) * len(v) + np.maximum(tail, head)
    forward = tail < head
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    count = np.diff(np.r_[start, len(k)])
    pair = start[count == 2]  # edges shared by exactly two triangles
    a, b = order[pair], order[pair + 1]
    same_way = forward[a] == forward[b]  # a consistent winding runs a shared edge both ways
    graph = coo_matrix((np.where(same_way, 2, 1), (owner[a], owner[b])), shape=(n, n)).tocsr()
    graph = graph + graph.T
    n_parts, part = connected_components(graph, directed=False)
    flip = np.zeros(n, dtype=bool)
    if np.any(same_way):
        flip = _consistent_flips(graph, part, n_parts)
    t = np.where(flip[:, None], t[:, ::-1], t)
    closed = np.ones(n_parts, dtype=bool)
    boundary = owner[order[start[count != 2]]]  # triangles on an open or non-manifold edge
    closed[np.unique(part[boundary])] = False
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    cross = np.cross(p1 - p0, p2 - p0)
    volume = np.bincount(part, np.einsum("ij,ij->i", p0, cross), n_parts)
    up = np.bincount(part, cross[:, 2], n_parts) / np.maximum(
        np.bincount(part, np.linalg.norm(cross, axis=1), n_parts), 1e-300
    )
    turn = np.where(closed, volume < 0.0, up < -_LEVEL_MEAN_Z)
    t = np.where(turn[part][:, None], t[:, ::-1], t)
    rules = []
    if np.any(closed):
        rules.append("closed parts: outward")
    if np.any(~closed & (np.abs(up) >= _LEVEL_MEAN_Z)):
        rules.append("open parts: normals up (terrain)")
    if np.any(~closed & (np.abs(up) < _LEVEL_MEAN_Z)):
        rules.append("vertical open parts: the file's winding")
    return v, t, "; ".join(rules), int(np.count_nonzero(flip))


def _consistent_flips(graph, part: NDArray[np.int64], n_parts: int) -> NDArray[np.bool_]:
    """Which triangles to turn over so that every shared edge runs both ways: breadth-first
    from one triangle of each part (a root joined to them), each triangle taking its
    parent's flip, inverted across an edge run the same way (weight 2)."""
    n = graph.shape[0]
    first = np.unique(part, return_index=True)[1]
    rooted = graph.tocoo()
    rows = np.r_[rooted.row, np.full(n_parts, n), first]
    cols = np.r_[rooted.col, first, np.full(n_parts, n)]
    data = np.r_[rooted.data, np.ones(2 * n_parts, dtype=rooted.data.dtype)]
    tree = coo_matrix((data, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    order, parent = breadth_first_order(tree, n, directed=False, return_predecessors=True)
    flip = np.zeros(n + 1, dtype=bool)
    nodes = order[1:]
    weights = np.asarray(tree[nodes, parent[nodes]]).reshape(-1)
    inverted = dict(zip(nodes.tolist(), (weights == 2).tolist(), strict=True))
    for node in nodes.tolist():  # parents come before their children in breadth-first order
        flip[node] = flip[parent[node]] ^ inverted[node]
    return flip[:n]


def _largest_part(
    rock: Face, keep: NDArray[np.bool_], gap_m: float
) -> tuple[NDArray[np.bool_], float, int]:
    """``keep`` cut to its largest part: triangles in cells of ``gap_m`` that touch (26
    neighbours) are one part.  Returns the cut mask, the area and the number of the parts
    left out."""
    idx = np.flatnonzero(keep)
    cells = np.floor((rock.centroids_W[idx] - rock.centroids_W[idx].min(axis=0)) / gap_m)
    cells = cells.astype(np.int64)
    occupied = np.zeros(tuple(cells.max(axis=0) + 1), dtype=bool)
    occupied[tuple(cells.T)] = True
    labels, n_parts = ndimage.label(occupied, structure=np.ones((3, 3, 3)))
    of = labels[tuple(cells.T)] - 1
    area = np.bincount(of, rock.areas_m2[idx], n_parts)
    best = int(np.argmax(area))
    cut = np.zeros_like(keep)
    cut[idx[of == best]] = True
    return cut, float(area.sum() - area[best]), n_parts - 1


def _span(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> str:
    return ", ".join(f"{a} {lo[i]:.1f}..{hi[i]:.1f}" for i, a in enumerate("xyz"))


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
