"""The face laid out on a chart for the survey: a raster over (s, z), smoothed.

s is the arc length along the face's *centreline* — the area-weighted mean of the face in
plan, taken in bins along the face's mean horizontal direction t = ẑ × n̄ (n̄: the mean
horizontal normal, so s runs left to right for a camera facing the face) — and z is
height.  Each face point gets s from its nearest point on the centreline, so a curved face
(a bay, a promontory, a cylinder sector) is charted by its own length, not by its shadow on
a plane.  The chart is valid for a face that is one sheet seen from the front and turns
through less than about 180° in plan; a face that turns further (a pinnacle, all round) is
refused: plan it in parts with ``--region``.

The raster has cells of ``cell_m``.  Each cell holds the area-weighted mean position P,
chart coordinates and normal of the face inside it (triangles are first cut until no edge
is longer than half a cell).  With Gaussians G_P of ``smoothing_m`` and G_n of
``normal_smoothing_m`` (a wider one: the camera's direction and the offset to the
viewpoints turn slowly, so that the viewpoints of a bay between buttresses do not fold
over each other):

    n̄ = unit(G_n * (a n)),

    P̄ = the intercept of a local linear fit P ≈ P̄ + B (x − x₀), weighted by G_P a,

a fit rather than a weighted mean (normalised convolution), so that a plane is not pulled
in at the face's edges and holes; and the smoothing's remaining bias on a curved face (a
circle of radius R shrinks by about σ²/2R) is taken out by smoothing the residual along
the normal once more (Tukey's "twicing"):

    P̃ = P̄ + (G_P * (a e) / G_P * a) n̄,   e = (P − P̄) · n̄,

so that a cylinder keeps its radius while bumps smaller than the kernel are averaged away.
A cell belongs to the face where the smoothed area G * a reaches half its median over the
cells that hold face.  ``along_m`` and ``up_m`` are the 3-D arc lengths of P̃ along the two
chart directions (from the chart's middle): iso-lines of ``up_m`` are rows at constant
height on the face, iso-lines of ``along_m`` columns.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from outcrop.planning.survey_face import SurveyError
from outcrop.planning.survey_types import Face

__all__ = ["FaceChart", "face_chart", "face_samples"]

MAX_CELLS = 4_000_000
MAX_SAMPLES = 8_000_000


@dataclass(frozen=True)
class FaceChart:
    """The smoothed face on its (s, z) raster; index [i, j] is the cell at s = s0 + i·cell,
    z = z0 + j·cell.

    Attributes
    ----------
    s0_m, z0_m, cell_m : float
        The chart's first cell centre and cell size [m].
    position_W : (Ns, Nz, 3) float64 [m]
        The smoothed face P̃ (NaN beyond the smoothing's reach).
    normal_W : (Ns, Nz, 3) float64, unit
        The smoothed normal n̄, out of the rock (NaN beyond the smoothing's reach).
    is_face : (Ns, Nz) bool
        The cells that belong to the face.
    along_m, up_m : (Ns, Nz) float64 [m]
        Arc length along s and along z on P̃ from the chart's middle column / row.
    along_W : (3,) float64
        The face's mean horizontal direction t (left to right facing the face).
    """

    s0_m: float
    z0_m: float
    cell_m: float
    position_W: NDArray[np.float64]
    normal_W: NDArray[np.float64]
    is_face: NDArray[np.bool_]
    along_m: NDArray[np.float64]
    up_m: NDArray[np.float64]
    along_W: NDArray[np.float64]

    @property
    def width_m(self) -> float:
        """Extent of the face along its rows [m]."""
        return float(np.ptp(self.along_m[self.is_face])) if self.is_face.any() else 0.0

    @property
    def height_m(self) -> float:
        """Extent of the face along its columns [m]."""
        return float(np.ptp(self.up_m[self.is_face])) if self.is_face.any() else 0.0


def face_chart(
    face: Face, cell_m: float, smoothing_m: float, normal_smoothing_m: float | None = None
) -> FaceChart:
    """Chart and smooth ``face`` (module docstring).

    Parameters
    ----------
    face : Face
        Normals out of the rock.
    cell_m : float
        Raster cell [m], > 0.
    smoothing_m : float
        Standard deviation of the positions' Gaussian [m], > 0.
    normal_smoothing_m : float, optional
        Standard deviation of the normals' Gaussian [m] (default ``smoothing_m``).
    """
    if not (cell_m > 0 and smoothing_m > 0):
        raise ValueError(f"cell_m and smoothing_m must be > 0, got {cell_m}, {smoothing_m}")
    points, normals, areas = face_samples(face, 0.5 * cell_m)
    along = _along_direction(normals, areas)
    centreline = _centreline(points, areas, along, max(4.0 * cell_m, 2.0 * smoothing_m))
    s = _arc_length_on(centreline, points[:, :2], 0.1 * cell_m)
    z = points[:, 2]
    margin = 2.0 * cell_m
    s0, z0 = float(s.min() - margin), float(z.min() - margin)
    dims = (int(math.ceil((s.max() + margin - s0) / cell_m)) + 1,
            int(math.ceil((z.max() + margin - z0) / cell_m)) + 1)  # fmt: skip
    if dims[0] * dims[1] > MAX_CELLS:
        raise SurveyError(
            f"the face is {s.max() - s.min():.0f} m × {np.ptp(z):.0f} m: more than "
            f"{MAX_CELLS} cells of {cell_m:.2f} m; cut it with --region or raise the GSD"
        )
    i = np.clip(np.rint((s - s0) / cell_m).astype(np.int64), 0, dims[0] - 1)
    j = np.clip(np.rint((z - z0) / cell_m).astype(np.int64), 0, dims[1] - 1)
    flat = i * dims[1] + j
    size = dims[0] * dims[1]

    def grid(values: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.bincount(flat, values, size).astype(np.float64).reshape(dims)

    weight = grid(areas)
    has = weight > 0
    mean = np.where(has, weight, 1.0)
    s_mid, z_mid = s0 + 0.5 * cell_m * dims[0], z0 + 0.5 * cell_m * dims[1]
    coords = (grid(areas * (s - s_mid)) / mean, grid(areas * (z - z_mid)) / mean)
    raw = np.stack([grid(areas * points[:, k]) for k in range(3)], axis=-1) / mean[..., None]
    sums_n = np.stack([grid(areas * normals[:, k]) for k in range(3)], axis=-1)
    centres = np.meshgrid(s0 - s_mid + cell_m * np.arange(dims[0]),
                          z0 - z_mid + cell_m * np.arange(dims[1]), indexing="ij")  # fmt: skip

    def smooth(field: NDArray[np.float64], sigma_m: float = smoothing_m) -> NDArray[np.float64]:
        return ndimage.gaussian_filter(
            field, sigma_m / cell_m, mode="constant", cval=0.0, truncate=3.0
        )

    g_weight = smooth(weight)
    reach = g_weight > 1e-9 * g_weight.max()
    with np.errstate(invalid="ignore", divide="ignore"):
        fitted = _local_linear(weight, coords, centres, raw, smooth, smoothing_m)
        n_sum = np.stack([smooth(sums_n[..., k], normal_smoothing_m or smoothing_m)
                          for k in range(3)], axis=-1)  # fmt: skip
        n_bar = n_sum / np.linalg.norm(n_sum, axis=-1, keepdims=True)
        e = np.where(has, np.einsum("ijk,ijk->ij", raw - fitted, n_bar), 0.0)
        e_bar = smooth(weight * np.nan_to_num(e)) / g_weight
    position = fitted + e_bar[..., None] * n_bar
    position[~reach] = np.nan
    n_bar[~reach] = np.nan
    is_face = reach & (g_weight >= 0.5 * float(np.median(g_weight[has])))
    along_m = _arc_lengths(position, cell_m, axis=0)
    up_m = _arc_lengths(position, cell_m, axis=1)
    return FaceChart(s0, z0, cell_m, position, n_bar, is_face, along_m, up_m, along)


def _local_linear(
    weight: NDArray[np.float64],
    coords: tuple[NDArray[np.float64], NDArray[np.float64]],
    centres: Sequence[NDArray[np.float64]],
    values: NDArray[np.float64],
    smooth: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    smoothing_m: float,
) -> NDArray[np.float64]:
    """Local linear regression of ``values`` (Ns, Nz, 3) over the chart, Gaussian-weighted:
    at each cell centre c the intercept of X ≈ a + B (x − c) fitted to the cells' values at
    their mean chart coordinates x (``coords``, weights ``weight``).  Unlike a weighted mean
    it does not pull a plane in at the face's edges and holes."""
    cs, cz = coords
    s0, z0 = centres
    m = smooth(weight)
    ms, mz = smooth(weight * cs), smooth(weight * cz)
    mss, msz, mzz = smooth(weight * cs * cs), smooth(weight * cs * cz), smooth(weight * cz * cz)
    a = np.empty(weight.shape + (3, 3))
    a[..., 0, 0] = m
    a[..., 0, 1] = a[..., 1, 0] = ms - s0 * m
    a[..., 0, 2] = a[..., 2, 0] = mz - z0 * m
    ridge = 1e-3 * m * smoothing_m**2  # keeps a one-row face solvable; slopes → 0 there
    a[..., 1, 1] = mss - 2.0 * s0 * ms + s0 * s0 * m + ridge
    a[..., 1, 2] = a[..., 2, 1] = msz - s0 * mz - z0 * ms + s0 * z0 * m
    a[..., 2, 2] = mzz - 2.0 * z0 * mz + z0 * z0 * m + ridge
    rhs = np.empty(weight.shape + (3, 3))
    for k in range(3):
        b0 = smooth(weight * values[..., k])
        rhs[..., 0, k] = b0
        rhs[..., 1, k] = smooth(weight * values[..., k] * cs) - s0 * b0
        rhs[..., 2, k] = smooth(weight * values[..., k] * cz) - z0 * b0
    out = np.full(weight.shape + (3,), np.nan)
    ok = m > 1e-9 * m.max()
    out[ok] = np.linalg.solve(a[ok], rhs[ok])[:, 0, :]
    return out


def face_samples(
    face: Face, max_edge_m: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Centroids (N, 3) [m], normals (N, 3) and areas (N,) [m²] of the face's triangles,
    each cut in four (midpoints) until no edge is longer than ``max_edge_m``."""
    corners = face.vertices_W[face.triangles]  # (T, 3, 3)
    normals = face.normals_W
    for _ in range(12):
        edges = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2).max(axis=1)
        big = edges > max_edge_m
        if not big.any():
            break
        if len(corners) + 3 * int(big.sum()) > MAX_SAMPLES:
            raise SurveyError(
                f"the face needs more than {MAX_SAMPLES} pieces at {max_edge_m:.2f} m; cut it "
                "with --region or raise the GSD"
            )
        a, b, c = corners[big, 0], corners[big, 1], corners[big, 2]
        ab, bc, ca = 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a)
        split = np.concatenate([np.stack(q, axis=1) for q in
                                ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])  # fmt: skip
        corners = np.concatenate([corners[~big], split])
        normals = np.concatenate([normals[~big], np.tile(normals[big], (4, 1))])
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return corners.mean(axis=1), normals, 0.5 * np.linalg.norm(cross, axis=1)


def _along_direction(normals: NDArray[np.float64], areas: NDArray[np.float64]) -> NDArray:
    """t = ẑ × n̄ for the mean horizontal normal n̄; SurveyError for a face with none."""
    horizontal = normals[:, :2] * areas[:, None]
    mean = horizontal.sum(axis=0)
    spread = float(np.linalg.norm(horizontal, axis=1).sum())
    if spread < 0.5 * float(areas.sum()):
        slope = math.degrees(math.asin(min(1.0, spread / float(areas.sum()))))
        raise SurveyError(
            f"the face is not steep (mean slope about {slope:.0f}°): outcrop survey plans "
            "steep faces; choose one with --min-slope-deg or --region"
        )
    if float(np.linalg.norm(mean)) < 0.2 * spread:
        raise SurveyError(
            "the face turns through more than about 180° in plan (it faces every way): plan "
            "it in parts with --region"
        )
    n = mean / np.linalg.norm(mean)
    return np.array([-n[1], n[0], 0.0])


def _centreline(
    points: NDArray[np.float64], areas: NDArray[np.float64], along: NDArray, bin_m: float
) -> NDArray[np.float64]:
    """(K, 2) polyline in plan: the face's mean position in bins along ``along``, smoothed,
    its ends extended by one bin so that every point projects inside it."""
    a = points[:, :2] @ along[:2]
    k = np.floor((a - a.min()) / bin_m).astype(np.int64)
    n_bins = int(k.max()) + 1
    w = np.bincount(k, areas, n_bins)
    used = w > 0
    line = np.column_stack([np.bincount(k, areas * points[:, c], n_bins)[used] / w[used]
                            for c in (0, 1)])  # fmt: skip
    if len(line) < 2:
        centre = line[0]
        return np.array([centre - bin_m * along[:2], centre + bin_m * along[:2]])
    for _ in range(2):
        line[1:-1] = 0.25 * line[:-2] + 0.5 * line[1:-1] + 0.25 * line[2:]
    first = line[0] - line[1]
    last = line[-1] - line[-2]
    head = line[0] + bin_m * first / max(float(np.linalg.norm(first)), 1e-9)
    tail = line[-1] + bin_m * last / max(float(np.linalg.norm(last)), 1e-9)
    return np.vstack([head, line, tail])


def _arc_length_on(
    line: NDArray[np.float64], xy: NDArray[np.float64], step_m: float
) -> NDArray[np.float64]:
    """(N,) arc length along the polyline ``line`` (K, 2) of each point's nearest point,
    to ``step_m`` (the polyline is sampled that finely and searched with a k-d tree)."""
    seg = np.diff(line, axis=0)
    length = np.linalg.norm(seg, axis=1)
    cum = np.r_[0.0, np.cumsum(length)]
    at = np.linspace(0.0, cum[-1], max(2, int(math.ceil(cum[-1] / step_m)) + 1))
    dense = np.column_stack([np.interp(at, cum, line[:, c]) for c in (0, 1)])
    _, nearest = cKDTree(dense).query(xy)
    return at[nearest]


def _arc_lengths(position: NDArray[np.float64], cell_m: float, axis: int) -> NDArray:
    """Cumulative 3-D length of ``position`` (Ns, Nz, 3) along ``axis`` from its middle
    index; a step into or out of an undefined cell counts one cell."""
    step = np.linalg.norm(np.diff(position, axis=axis), axis=-1)
    step = np.where(np.isfinite(step), np.maximum(step, 1e-6 * cell_m), cell_m)
    shape = list(step.shape)
    shape[axis] = 1
    cum = np.concatenate([np.zeros(shape), np.cumsum(step, axis=axis)], axis=axis)
    middle = np.take(cum, [cum.shape[axis] // 2], axis=axis)
    return cum - middle
