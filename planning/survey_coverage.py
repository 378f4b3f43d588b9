"""Coverage of a face by a set of photos: which triangles each photo sees, how sharply, and
how obliquely — the survey's measure of success (issue 14, "Coverage, measured").

A photo *sees* a triangle when the triangle's centroid X (one sample per triangle; the
face's triangles should be small next to a photo's footprint, as a scan's are: Trier's
are ~0.6 m, a footprint at survey range ~10 m) is

1. in front of the camera and inside the image: its optical-frame coordinates
   ``(x, y, z) = axesᵀ (X − C)`` (:func:`~outcrop.planning.survey_types.camera_axes`) have
   ``z > 0``, ``|f x / z| ≤ W / 2`` and ``|f y / z| ≤ H / 2`` (pinhole, principal point in
   the image centre, ``f`` = :attr:`Camera.focal_px`, ``W × H`` the image in pixels);
2. facing it: the incidence θ, the angle between the triangle's normal n and the direction
   from X to the camera, is below 90°;
3. not occluded: the ray from C towards X hits nothing — neither the face nor an
   ``occluders`` mesh — more than ``occlusion_tol_m`` before X (a hit on the triangle itself
   always counts as seen).

Its ground sample distance there is the longest side of one pixel's footprint on the
triangle's plane: the largest singular value of the Jacobian of pixel → surface,

    ∂X/∂u_k = (z / f) · (a_k − (n·a_k) / (n·D) · D),   k ∈ {x, y},   D = X − C,

with ``a_x, a_y`` the image's right and down axes in the world.  For a wall seen head-on it
is ``z / f`` at every pixel (the image plane is parallel to it); on the optical axis at
incidence θ it is ``z / (f cos θ)`` — :meth:`Camera.gsd_m`'s form.  (``range / (f cos θ)``
would overstate it off the axis: an image corner of a wall seen head-on is no coarser than
its centre.)

A view *counts* when it sees the triangle with GSD ≤ the target (to a relative 1e-9, so a
wall flown exactly at the target's stand-off is not lost to rounding) and θ ≤
``max_incidence_deg``.  Coverage is the fraction of the face's *area* whose triangles have
at least ``min_views`` counting views.

Speed: photos are taken one at a time, each a few NumPy passes over the centroids plus one
batch of rays (Open3D's ``RaycastingScene``, :mod:`outcrop.planning.mesh_rays`) for the
triangles in its frustum.  Measured on the 2-core bench machine with ``threads=1``: the steep
part (> 60°) of the Trier face in x ∈ [−20, 80] m, y ∈ [60, 120] m (36 676 triangles, the
whole 180 716-triangle mesh occluding) took 0.6 s for 315 photos and 1.1 s for 816; all
48 357 steep triangles with 1 620 photos 2.5 s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning.survey_camera import Camera
from outcrop.planning.survey_types import Face, SurveyPhotos, camera_axes

if TYPE_CHECKING:
    from outcrop.planning.mesh_rays import MeshRaycaster

__all__ = ["CoverageReport", "flight_time_s", "measure_coverage", "path_length_m"]

_GSD_REL_TOL = 1e-9


@dataclass(frozen=True)
class CoverageReport:
    """How well a set of photos covers a face.

    Attributes
    ----------
    target_gsd_m : float
        The GSD a view must reach to count [m/pixel].
    max_incidence_deg : float
        The largest incidence at which a view counts [deg].
    min_views : int
        The number of counting views a triangle needs to be covered.
    areas_m2 : (T,) float64
        Area of each face triangle [m²].
    views : (T,) int64
        Counting views of each triangle (seen, GSD ≤ target, incidence ≤ max).
    visible_views : (T,) int64
        Photos that see each triangle at all (any GSD, incidence < 90°).
    best_gsd_m : (T,) float64
        Finest GSD among the photos that see the triangle [m/pixel]; ``inf`` when none does.
    best_incidence_deg : (T,) float64
        Smallest incidence among the photos that see the triangle [deg]; NaN when none does.
    photo_triangles : (N,) int64
        Triangles each photo sees as a counting view.
    path_length_m, flight_time_s : float or None
        The survey path's length [m] and estimated flight time [s], when a path was given.
    """

    target_gsd_m: float
    max_incidence_deg: float
    min_views: int
    areas_m2: NDArray[np.float64]
    views: NDArray[np.int64]
    visible_views: NDArray[np.int64]
    best_gsd_m: NDArray[np.float64]
    best_incidence_deg: NDArray[np.float64]
    photo_triangles: NDArray[np.int64]
    path_length_m: float | None = None
    flight_time_s: float | None = None

    @property
    def photos(self) -> int:
        return len(self.photo_triangles)

    @property
    def area_m2(self) -> float:
        return float(self.areas_m2.sum())

    def area_fraction(self, min_views: int) -> float:
        """Fraction of the face's area with at least ``min_views`` counting views."""
        return float(self.areas_m2[self.views >= min_views].sum() / self.areas_m2.sum())

    @property
    def coverage(self) -> float:
        """Fraction of the face's area covered: ≥ ``min_views`` counting views."""
        return self.area_fraction(self.min_views)

    @property
    def seen_fraction(self) -> float:
        """Fraction of the face's area that at least one photo sees, at any GSD."""
        return float(self.areas_m2[self.visible_views >= 1].sum() / self.areas_m2.sum())

    def with_flight(
        self, path_W: ArrayLike, cruise_speed_m_s: float, photo_stop_s: float = 0.0
    ) -> CoverageReport:
        """This report with the path's length and estimated flight time
        (:func:`path_length_m`, :func:`flight_time_s`)."""
        return replace(
            self,
            path_length_m=path_length_m(path_W),
            flight_time_s=flight_time_s(path_W, cruise_speed_m_s, self.photos, photo_stop_s),
        )

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON-ready dict (``survey_report.json``): the totals, the area
        fractions by number of counting views, and GSD / incidence over the seen area."""
        seen = self.visible_views >= 1
        return {
            "coverage": self.coverage,
            "min_views": self.min_views,
            "target_gsd_m": self.target_gsd_m,
            "max_incidence_deg": self.max_incidence_deg,
            "area_fraction_by_views": {
                str(k): self.area_fraction(k) for k in sorted({1, 2, 3, self.min_views})
            },
            "seen_fraction": self.seen_fraction,
            "face_area_m2": self.area_m2,
            "triangles": len(self.areas_m2),
            "photos": self.photos,
            "photos_seeing_nothing": int(np.count_nonzero(self.photo_triangles == 0)),
            "best_gsd_m": _weighted_stats(self.best_gsd_m[seen], self.areas_m2[seen]),
            "best_incidence_deg": _weighted_stats(
                self.best_incidence_deg[seen], self.areas_m2[seen]
            ),
            "path_length_m": self.path_length_m,
            "flight_time_s": self.flight_time_s,
        }


def measure_coverage(
    face: Face,
    photos: SurveyPhotos,
    camera: Camera,
    target_gsd_m: float,
    max_incidence_deg: float = 60.0,
    min_views: int = 3,
    *,
    occluders: Sequence[tuple[ArrayLike, ArrayLike]] = (),
    occlusion_tol_m: float = 0.05,
    max_range_m: float = math.inf,
    threads: int = 0,
) -> CoverageReport:
    """Which triangles of ``face`` each photo sees, at what GSD and incidence (see the
    module docstring for the tests and the GSD formula).

    Parameters
    ----------
    face : Face
        The surface to cover, world ENU; its normals point to the side photos are taken
        from.  It occludes itself.
    photos : SurveyPhotos
        Camera centres [m, world ENU], yaw and gimbal pitch [rad]; planned or flown.
    camera : Camera
    target_gsd_m : float
        GSD a view must reach to count [m/pixel], > 0.
    max_incidence_deg : float
        Largest incidence of a counting view [deg], in (0, 90].
    min_views : int
        Counting views a triangle needs to be covered, ≥ 1.
    occluders : sequence of (vertices_W (V, 3) float [m], triangles (T, 3) int)
        Other meshes that block the view (the terrain the face was cut from, obstacles).
        A copy of the face's own triangles among them does not hide the face: hits within
        ``occlusion_tol_m`` of the point do not count.
    occlusion_tol_m : float
        A ray blocked less than this before the point still sees it [m], ≥ 0.
    max_range_m : float
        Points farther than this from the camera are not seen [m] (default: no limit).
    threads : int
        Threads for the ray casting (0: as many as Open3D likes).

    Returns
    -------
    CoverageReport
        Without path length and flight time (add them with :meth:`CoverageReport.with_flight`).
    """
    _check(face, photos, target_gsd_m, max_incidence_deg, min_views, occlusion_tol_m,
           max_range_m)  # fmt: skip
    for k, (v, t) in enumerate(occluders):
        if np.ndim(v) != 2 or np.shape(v)[1] != 3 or np.ndim(t) != 2 or np.shape(t)[1] != 3:
            raise ValueError(
                f"occluders[{k}]: expected vertices (V, 3) and triangles (T, 3), got "
                f"{np.shape(v)} and {np.shape(t)}"
            )
    from outcrop.planning.mesh_rays import MeshRaycaster  # imports open3d: ~1 s

    n_tri, n_photo = len(face.triangles), len(photos)
    views = np.zeros(n_tri, dtype=np.int64)
    visible_views = np.zeros(n_tri, dtype=np.int64)
    best_gsd = np.full(n_tri, np.inf)
    best_inc = np.full(n_tri, np.inf)
    photo_triangles = np.zeros(n_photo, dtype=np.int64)
    if n_photo:
        rays = MeshRaycaster([(face.vertices_W, face.triangles), *occluders])
        centroids = face.centroids_W
        cos_max = math.cos(math.radians(max_incidence_deg))
        for i in range(n_photo):
            seen, gsd, cos_inc = _one_photo(
                face, centroids, photos, i, camera, rays, occlusion_tol_m, max_range_m, threads
            )
            counts = (gsd <= target_gsd_m * (1.0 + _GSD_REL_TOL)) & (cos_inc >= cos_max - 1e-12)
            visible_views[seen] += 1
            views[seen[counts]] += 1
            photo_triangles[i] = np.count_nonzero(counts)
            best_gsd[seen] = np.minimum(best_gsd[seen], gsd)
            inc = np.degrees(np.arccos(np.clip(cos_inc, -1.0, 1.0)))
            best_inc[seen] = np.minimum(best_inc[seen], inc)
    best_inc[visible_views == 0] = np.nan
    return CoverageReport(
        float(target_gsd_m), float(max_incidence_deg), int(min_views), face.areas_m2.copy(),
        views, visible_views, best_gsd, best_inc, photo_triangles,
    )  # fmt: skip


def _one_photo(
    face: Face,
    centroids_W: NDArray[np.float64],
    photos: SurveyPhotos,
    i: int,
    camera: Camera,
    rays: MeshRaycaster,
    tol_m: float,
    max_range_m: float,
    threads: int,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """The triangles photo ``i`` sees, with the GSD [m/pixel] and cos(incidence) of each."""
    c = photos.positions_W[i]
    axes = camera_axes(float(photos.yaw_rad[i]), float(photos.pitch_rad[i]))
    cam = centroids_W @ axes - c @ axes  # (T, 3): optical-frame x, y, z of each centroid
    f = camera.focal_px
    z = cam[:, 2]
    inside = (z > 0.0) & (np.abs(cam[:, 0]) * f <= 0.5 * camera.width_px * z)
    inside &= np.abs(cam[:, 1]) * f <= 0.5 * camera.height_px * z
    idx = np.flatnonzero(inside)
    d = centroids_W[idx] - c  # (M, 3) camera → point
    n_dot_d = np.einsum("ij,ij->i", face.normals_W[idx], d)
    dist = np.linalg.norm(d, axis=1)
    keep = (n_dot_d < 0.0) & (dist <= max_range_m) & (dist > 0.0)  # facing, in range
    idx, d, n_dot_d, dist = idx[keep], d[keep], n_dot_d[keep], dist[keep]
    hits = rays.first_hits(np.broadcast_to(c, d.shape), d / dist[:, None], threads=threads)
    own = (hits.mesh == 0) & (hits.triangle == idx)
    seen = own | (hits.t_hit_m >= dist - tol_m)
    idx, d, n_dot_d, dist = idx[seen], d[seen], n_dot_d[seen], dist[seen]
    n, z = face.normals_W[idx], cam[idx, 2]
    cols = []
    for k in (0, 1):  # image right, image down
        a = axes[:, k]
        cols.append(a[None, :] - (n @ a / n_dot_d)[:, None] * d)
    g11 = np.einsum("ij,ij->i", cols[0], cols[0])
    g22 = np.einsum("ij,ij->i", cols[1], cols[1])
    g12 = np.einsum("ij,ij->i", cols[0], cols[1])
    sigma_sq = 0.5 * (g11 + g22) + np.sqrt((0.5 * (g11 - g22)) ** 2 + g12**2)
    gsd = z / f * np.sqrt(sigma_sq)
    return idx, gsd, -n_dot_d / dist


def path_length_m(path_W: ArrayLike) -> float:
    """Length of a polyline [m].

    Parameters
    ----------
    path_W : array-like, (P, 3) float, metres, world ENU
    """
    p = np.asarray(path_W, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"path_W: expected shape (P, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("path_W: expected finite coordinates, got NaN or inf")
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def flight_time_s(
    path_W: ArrayLike, cruise_speed_m_s: float, photos: int = 0, photo_stop_s: float = 0.0
) -> float:
    """Estimated time to fly a path [s]: its length at ``cruise_speed_m_s`` [m/s] plus
    ``photo_stop_s`` [s] at each of ``photos`` photo points.  A lower estimate: it ignores
    acceleration, turns and the transit to and from the face."""
    if not (math.isfinite(cruise_speed_m_s) and cruise_speed_m_s > 0.0):
        raise ValueError(f"cruise_speed_m_s: expected a speed > 0, got {cruise_speed_m_s!r}")
    if not (math.isfinite(photo_stop_s) and photo_stop_s >= 0.0) or photos < 0:
        raise ValueError(f"photo_stop_s, photos: expected >= 0, got {photo_stop_s!r}, {photos!r}")
    return path_length_m(path_W) / cruise_speed_m_s + photos * photo_stop_s


def _weighted_stats(values: NDArray[np.float64], weights: NDArray[np.float64]) -> dict:
    """Area-weighted median and 95th percentile, and the minimum and maximum."""
    if len(values) == 0:
        return {"min": None, "median": None, "p95": None, "max": None}
    order = np.argsort(values)
    v, cum = values[order], np.cumsum(weights[order])
    at = np.searchsorted(cum, [0.5 * cum[-1], 0.95 * cum[-1]])
    at = np.minimum(at, len(v) - 1)
    return {"min": float(v[0]), "median": float(v[at[0]]), "p95": float(v[at[1]]),
            "max": float(v[-1])}  # fmt: skip


def _check(
    face: Face,
    photos: SurveyPhotos,
    target_gsd_m: float,
    max_incidence_deg: float,
    min_views: int,
    occlusion_tol_m: float,
    max_range_m: float,
) -> None:
    if len(face.triangles) == 0:
        raise ValueError("face: expected at least one triangle, got 0")
    n = len(photos.positions_W)
    shapes = {
        "positions_W": (np.shape(photos.positions_W), (n, 3)),
        "yaw_rad": (np.shape(photos.yaw_rad), (n,)),
        "pitch_rad": (np.shape(photos.pitch_rad), (n,)),
    }
    for name, (got, want) in shapes.items():
        if got != want:
            raise ValueError(f"photos.{name}: expected shape {want}, got {got}")
    if not all(np.all(np.isfinite(getattr(photos, k))) for k in shapes):
        raise ValueError("photos: expected finite positions and angles, got NaN or inf")
    if not (math.isfinite(target_gsd_m) and target_gsd_m > 0.0):
        raise ValueError(f"target_gsd_m: expected a GSD > 0 [m/pixel], got {target_gsd_m!r}")
    if not (0.0 < max_incidence_deg <= 90.0):
        raise ValueError(f"max_incidence_deg: expected (0, 90] deg, got {max_incidence_deg!r}")
    if isinstance(min_views, bool) or not isinstance(min_views, int) or min_views < 1:
        raise ValueError(f"min_views: expected an integer >= 1, got {min_views!r}")
    if not (math.isfinite(occlusion_tol_m) and occlusion_tol_m >= 0.0):
        raise ValueError(f"occlusion_tol_m: expected a distance >= 0, got {occlusion_tol_m!r}")
    if not max_range_m > 0.0:
        raise ValueError(f"max_range_m: expected a distance > 0, got {max_range_m!r}")
