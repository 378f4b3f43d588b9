"""The fixed-geometry baseline a survey is compared with, and contacts with the true face.

What a pilot flies today with QGroundControl's Structure Scan or a facade scan (UgCS): the
face replaced by one vertical plane, photos on horizontal strips at one fixed distance from
it, the camera level and square to the plane, spaced for the same overlaps and stand-off
for the same GSD as the face-following survey.  It does not follow the face's curvature,
buttresses or ledges — that is the point of the comparison: where the face bulges out of
the plane the vehicle comes closer (contacts), where it recedes the GSD gets coarser and
the incidence steeper.

The plane: normal n = the face's facing direction
(:func:`~outcrop.planning.survey_faces.facing_direction_W`, the horizontal part of its
area-weighted mean normal); position either the least-squares fit along n (``"fit"``: the
area-weighted mean of the triangles' centroids, what a surveyor fitting a facade would
take), the face's front-most vertex (``"front"``: a footprint drawn round the whole
structure, as Structure Scan asks for: no point of the face is nearer than the stand-off
along n, the GSD is coarser wherever it recedes) or its rear-most vertex (``"back"``: the
target GSD reached head-on everywhere, the vehicle as much nearer the face as it stands
out).  Strips: rows from the face's bottom (or
``min_z_m``) to its top, columns from end to end of the face along the plane, both evenly
spaced at most footprint × (1 − overlap) apart (the footprint at the stand-off, head-on),
flown boustrophedon from the bottom row up.

Contacts (:func:`measure_contacts`) are measured for any plan: the exact distance from
each photo point and from samples along the path to the face's triangles (Open3D's
point-to-triangle distance, :class:`outcrop.planning.mesh_io.MeshDistance`; unsigned for
an open face, negative inside a closed one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning.survey_camera import Camera
from outcrop.planning.survey_faces import facing_direction_W
from outcrop.planning.survey_types import Face, SurveyPhotos

__all__ = [
    "BaselineConfig",
    "BaselinePlan",
    "ContactReport",
    "fixed_distance_baseline",
    "measure_contacts",
]

PLANES = ("fit", "front", "back")


@dataclass(frozen=True)
class BaselineConfig:
    """Parameters of the fixed-distance baseline.

    Attributes
    ----------
    target_gsd_m : float
        GSD on the plane, head-on [m/pixel]; sets the stand-off unless ``standoff_m`` does.
    front_overlap, side_overlap : float
        Overlap of neighbouring photos along a strip and of neighbouring strips, in [0, 0.95].
    standoff_m : float or None
        Distance from the plane [m]; None: the distance at which ``target_gsd_m`` is reached.
    plane : str
        ``"fit"`` (least squares), ``"front"`` or ``"back"`` (through the front-most or the
        rear-most vertex along the plane's normal).
    min_z_m : float
        Lowest strip height [m, world ENU] (a floor above the ground; default: the face's
        bottom).
    """

    target_gsd_m: float
    front_overlap: float = 0.8
    side_overlap: float = 0.7
    standoff_m: float | None = None
    plane: str = "fit"
    min_z_m: float = -math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.target_gsd_m) and self.target_gsd_m > 0.0):
            raise ValueError(
                f"target_gsd_m: expected a GSD > 0 [m/pixel], got {self.target_gsd_m!r}"
            )
        for name in ("front_overlap", "side_overlap"):
            value = getattr(self, name)
            if not (0.0 <= value <= 0.95):
                raise ValueError(f"{name}: expected a fraction in [0, 0.95], got {value!r}")
        if self.standoff_m is not None and not (
            math.isfinite(self.standoff_m) and self.standoff_m > 0.0
        ):
            raise ValueError(f"standoff_m: expected a distance > 0 [m], got {self.standoff_m!r}")
        if self.plane not in PLANES:
            raise ValueError(f"plane: expected one of {', '.join(PLANES)}, got {self.plane!r}")
        if math.isnan(self.min_z_m) or self.min_z_m == math.inf:
            raise ValueError(f"min_z_m: expected a height [m] or -inf, got {self.min_z_m!r}")


@dataclass(frozen=True)
class BaselinePlan:
    """The baseline's photos and path.

    Attributes
    ----------
    photos : SurveyPhotos
        In flight order; ``strip`` is the row (0 at the bottom).
    path_W : (P, 3) float64 [m, world ENU]
        The photo points in order: straight along each row, straight up to the next.
    plane_point_W, plane_normal_W : (3,) float64
        A point of the fitted plane [m] and its horizontal unit normal, out of the rock.
    standoff_m : float
        Distance of the strips from the plane [m].
    rows, columns : int
        Strips, and photos per strip.
    """

    photos: SurveyPhotos
    path_W: NDArray[np.float64]
    plane_point_W: NDArray[np.float64]
    plane_normal_W: NDArray[np.float64]
    standoff_m: float
    rows: int
    columns: int


def fixed_distance_baseline(face: Face, camera: Camera, config: BaselineConfig) -> BaselinePlan:
    """Planar strips at one distance from a vertical plane fitted to ``face`` (see the
    module docstring), the camera level and looking along the plane's normal.

    Raises
    ------
    ValueError
        When the face has no horizontal facing direction, when ``min_z_m`` is above the
        face's top, or when the camera's gimbal cannot look level.
    """
    if not camera.gimbal_min_deg <= 0.0 <= camera.gimbal_max_deg:
        raise ValueError(
            f"camera: its gimbal pitches in [{camera.gimbal_min_deg}, {camera.gimbal_max_deg}] "
            "deg and cannot look level, as the baseline does"
        )
    normal = facing_direction_W(face)
    along = np.array([normal[1], -normal[0], 0.0])
    v = face.vertices_W[np.unique(face.triangles)]
    if config.plane == "fit":
        offset = float(face.areas_m2 @ (face.centroids_W @ normal) / face.area_m2)
    elif config.plane == "front":
        offset = float((v @ normal).max())
    else:
        offset = float((v @ normal).min())
    standoff = (
        camera.standoff_for_gsd_m(config.target_gsd_m)
        if config.standoff_m is None
        else config.standoff_m
    )
    z_top = float(v[:, 2].max())
    z_low = max(float(v[:, 2].min()), config.min_z_m)
    if z_low > z_top:
        raise ValueError(f"min_z_m: {config.min_z_m} m is above the face's top ({z_top:.2f} m)")
    s = v @ along
    width, height = camera.footprint_m(standoff)
    cols = _stations(float(s.min()), float(s.max()), width * (1.0 - config.front_overlap))
    rows = _stations(z_low, z_top, height * (1.0 - config.side_overlap))
    points = []
    strip = []
    for r, z in enumerate(rows):
        for s_i in cols if r % 2 == 0 else cols[::-1]:
            points.append(s_i * along + (offset + standoff) * normal + [0.0, 0.0, z])
            strip.append(r)
    positions = np.array(points)
    yaw = math.atan2(-normal[1], -normal[0])
    photos = SurveyPhotos(
        positions, np.full(len(positions), yaw), np.zeros(len(positions)),
        np.array(strip, dtype=np.int64),
    )  # fmt: skip
    plane_point = offset * normal + [0.0, 0.0, 0.5 * (z_low + z_top)]
    return BaselinePlan(
        photos, positions.copy(), plane_point, normal, float(standoff), len(rows), len(cols)
    )


def _stations(lo: float, hi: float, spacing: float) -> NDArray[np.float64]:
    """Evenly spaced stations from ``lo`` to ``hi`` inclusive, at most ``spacing`` apart."""
    if hi - lo <= 1e-9:
        return np.array([0.5 * (lo + hi)])
    return np.linspace(lo, hi, math.ceil((hi - lo) / spacing - 1e-9) + 1)


@dataclass(frozen=True)
class ContactReport:
    """How close a plan comes to the true face.

    Attributes
    ----------
    clearance_m : float
        Closer than this is a contact [m] (vehicle radius plus margin, from its centre).
    min_distance_m : float
        Closest approach of the photo points and the path to the face [m].
    photo_distances_m : (N,) float64
        Distance of each photo point to the face [m].
    photo_contacts : int
        Photo points closer than ``clearance_m``.
    path_contacts : int
        Path samples closer than ``clearance_m``.
    path_samples : int
    contact_length_m : float
        Length of path closer than ``clearance_m`` [m] (to one sample spacing).
    """

    clearance_m: float
    min_distance_m: float
    photo_distances_m: NDArray[np.float64]
    photo_contacts: int
    path_contacts: int
    path_samples: int
    contact_length_m: float

    @property
    def contacts(self) -> int:
        """Photo points and path samples closer than the clearance."""
        return self.photo_contacts + self.path_contacts

    def to_json(self) -> dict[str, Any]:
        return {
            "clearance_m": self.clearance_m,
            "min_distance_m": self.min_distance_m,
            "photo_contacts": self.photo_contacts,
            "path_contacts": self.path_contacts,
            "path_samples": self.path_samples,
            "contact_length_m": self.contact_length_m,
        }


def measure_contacts(
    face: Face,
    photos: SurveyPhotos,
    path_W: ArrayLike,
    clearance_m: float,
    *,
    sample_m: float = 0.25,
    obstacles: Sequence[tuple[ArrayLike, ArrayLike]] = (),
) -> ContactReport:
    """Photo points and path samples closer than ``clearance_m`` to the face.

    Parameters
    ----------
    face : Face
        The true face, world ENU.
    photos : SurveyPhotos
    path_W : array-like, (P, 3) float, metres, world ENU
        The flown or planned path; each segment is sampled at its midpoints every
        ≤ ``sample_m`` [m] (P = 0 or 1: no path samples).
    clearance_m : float
        [m], ≥ 0.
    obstacles : sequence of (vertices_W (V, 3) float [m], triangles (T, 3) int)
        Other true geometry (terrain, boulders) whose distance counts too.
    """
    if not (math.isfinite(clearance_m) and clearance_m >= 0.0):
        raise ValueError(f"clearance_m: expected a distance >= 0 [m], got {clearance_m!r}")
    if not (math.isfinite(sample_m) and sample_m > 0.0):
        raise ValueError(f"sample_m: expected a spacing > 0 [m], got {sample_m!r}")
    path = np.asarray(path_W, dtype=np.float64)
    if path.size == 0:
        path = np.empty((0, 3))
    if path.ndim != 2 or path.shape[1] != 3 or not np.all(np.isfinite(path)):
        raise ValueError(f"path_W: expected finite points of shape (P, 3), got {path.shape}")
    from outcrop.planning.mesh_io import MeshDistance  # imports open3d: ~1 s

    meshes = [MeshDistance(face.vertices_W, face.triangles)]
    meshes += [MeshDistance(v, t) for v, t in obstacles]

    def distance(points: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.min([m.signed_distance(points) for m in meshes], axis=0)

    samples, lengths = _path_samples(path, sample_m)
    d_photo = distance(np.asarray(photos.positions_W, dtype=np.float64).reshape(-1, 3))
    d_path = distance(samples)
    near = d_path < clearance_m
    return ContactReport(
        float(clearance_m),
        float(np.min(np.concatenate([d_photo, d_path]), initial=math.inf)),
        d_photo,
        int(np.count_nonzero(d_photo < clearance_m)),
        int(np.count_nonzero(near)),
        len(samples),
        float(lengths[near].sum()),
    )


def _path_samples(
    path: NDArray[np.float64], sample_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Midpoints of pieces ≤ ``sample_m`` long along each segment, and each piece's length."""
    if len(path) < 2:
        return np.empty((0, 3)), np.empty(0)
    seg = np.diff(path, axis=0)
    length = np.linalg.norm(seg, axis=1)
    pieces = np.maximum(1, np.ceil(length / sample_m)).astype(np.int64)
    which = np.repeat(np.arange(len(seg)), pieces)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    t = (np.arange(len(which)) - first + 0.5) / pieces[which]
    return path[which] + t[:, None] * seg[which], (length / pieces)[which]
