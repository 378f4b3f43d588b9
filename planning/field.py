"""The sigmoid box potential field of the thesis (§7.3, SEED.md §1), vectorised.

One obstacle is an axis-aligned box with lower corner ``lo`` and upper corner ``hi``,
dilated by the vehicle radius plus the clearance (thesis §7.4.2: the vehicle becomes a
point).  With σ(t) = 1 / (1 + e^(−t)) its field is

    f_b(x) = β · Π_a σ(γ (x_a − lo_a)) · σ(−γ (x_a − hi_a))

where γ [1/m] is the edge sharpness and β [field units] the scale: f ≈ β inside, ≈ 0 far
away, an edge about 1/γ wide on every face; lo = hi is the thesis's point obstacle.  Its
gradient is closed-form:

    ∂f_b/∂x_a = γ · f_b · (1 − σ(γ (x_a − lo_a)) − σ(γ (x_a − hi_a)))

The scene's field is U(x) = Σ_b f_b(x) over the boxes within the detection radius r of x
(a uniform grid finds them, so a query costs the same however many boxes lie far away).

Clearance and threshold (the one place they are converted): outside a face of a dilated
box, along its normal, f ≈ β σ(−γ d) at distance d, so the safe-zone threshold that sits
a distance ``offset_m`` = d outside the dilated surface is

    U_safe = β / (1 + e^(γ d)),      d = ln(β / U_safe − 1) / γ.

Boxes are dilated by (vehicle radius + clearance − d), so the level set U = U_safe lies at
the requested clearance on faces; at edges and corners it is rounded outward (the product
of two or three sigmoids), which only adds distance as long as the dilation exceeds d.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class FieldConfig:
    """Parameters of the sigmoid field, in physical units.

    Attributes
    ----------
    gamma_per_m : float
        Edge sharpness γ [1/m]; an edge is about 1/γ metres wide.
    beta : float
        Scale β of one box [field units]: the value deep inside it.
    detection_radius_m : float
        Only boxes whose dilated surface lies within this distance of a query count [m].
    offset_m : float
        Distance of the safe-zone boundary outside the dilated boxes [m] (sets U_safe).
    """

    gamma_per_m: float = 8.0
    beta: float = 1.0
    detection_radius_m: float = 1.0
    offset_m: float = 0.15

    def __post_init__(self) -> None:
        for name in ("gamma_per_m", "beta", "detection_radius_m", "offset_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"FieldConfig.{name} must be finite and > 0, got {value!r}")
        if self.detection_radius_m <= self.offset_m + 2.0 / self.gamma_per_m:
            raise ValueError(
                f"FieldConfig.detection_radius_m={self.detection_radius_m} must exceed "
                f"offset_m + 2/gamma_per_m = {self.offset_m + 2.0 / self.gamma_per_m:.3f}"
            )

    @property
    def u_safe(self) -> float:
        """The safe-zone threshold U_safe for ``offset_m`` [field units]."""
        return threshold_for_offset(self.offset_m, self.gamma_per_m, self.beta)


def threshold_for_offset(offset_m: float, gamma_per_m: float, beta: float) -> float:
    """U_safe = β / (1 + e^(γ d)): the threshold whose level set lies ``offset_m`` outside."""
    return beta / (1.0 + math.exp(gamma_per_m * offset_m))


def offset_for_threshold(u_safe: float, gamma_per_m: float, beta: float) -> float:
    """d = ln(β / U_safe − 1) / γ: the distance outside a face where U = ``u_safe`` [m]."""
    if not 0.0 < u_safe < beta / 2.0:
        raise ValueError(f"u_safe must lie in (0, beta/2) = (0, {beta / 2}), got {u_safe!r}")
    return math.log(beta / u_safe - 1.0) / gamma_per_m


def check_points(points: ArrayLike, name: str = "points_W") -> NDArray[np.float64]:
    """Return ``points`` as a C-contiguous (N, 3) float64 array, or raise ValueError."""
    arr = np.ascontiguousarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr.reshape(1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got NaN or inf")
    return arr


class SigmoidField:
    """Sum of sigmoid boxes with a detection radius, over many boxes and many points.

    Parameters
    ----------
    lo_W, hi_W : array-like, shape (K, 3), metres, world ENU
        Lower and upper corners of the obstacle boxes, before dilation.
    dilation_m : float
        Every box grows by this much on every face [m] (vehicle radius + clearance − offset).
    config : FieldConfig
    """

    def __init__(
        self, lo_W: ArrayLike, hi_W: ArrayLike, dilation_m: float, config: FieldConfig
    ) -> None:
        lo = np.ascontiguousarray(lo_W, dtype=np.float64).reshape(-1, 3)
        hi = np.ascontiguousarray(hi_W, dtype=np.float64).reshape(-1, 3)
        if lo.shape != hi.shape:
            raise ValueError(f"lo_W and hi_W must have the same shape, got {lo.shape}, {hi.shape}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("box corners must be finite")
        if np.any(hi < lo):
            raise ValueError("every box needs hi >= lo on each axis")
        if not (math.isfinite(dilation_m) and dilation_m >= 0):
            raise ValueError(f"dilation_m must be finite and >= 0, got {dilation_m!r}")
        self.lo_W = lo
        self.hi_W = hi
        self.dilation_m = float(dilation_m)
        self.config = config
        self.index = BoxIndex(lo, hi, margin_m=self.dilation_m + config.detection_radius_m)

    @property
    def n_boxes(self) -> int:
        return int(self.lo_W.shape[0])

    @property
    def u_safe(self) -> float:
        return self.config.u_safe

    def params(self) -> tuple:
        """The field as one tuple, the last argument of the compiled kernels."""
        c = self.config
        ix = self.index
        return (
            self.lo_W,
            self.hi_W,
            self.dilation_m,
            ix.origin,
            ix.cell_m,
            ix.dims,
            ix.cell_start,
            ix.cell_items,
            c.gamma_per_m,
            c.beta,
            c.detection_radius_m,
        )

    def value_and_gradient(
        self, points_W: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """U at each point, shape (N,), and ∇U, shape (N, 3) [field units / m]."""
        pts = check_points(points_W)
        out = np.empty((pts.shape[0], 4))
        _field_many(pts, out, self.params())
        return out[:, 0], out[:, 1:]

    def value(self, points_W: ArrayLike) -> NDArray[np.float64]:
        """U at each point, shape (N,)."""
        return self.value_and_gradient(points_W)[0]

    def gradient(self, points_W: ArrayLike) -> NDArray[np.float64]:
        """∇U at each point, shape (N, 3)."""
        return self.value_and_gradient(points_W)[1]

    def is_safe(self, points_W: ArrayLike) -> NDArray[np.bool_]:
        """True where a point lies in the safe zone U < U_safe, shape (N,)."""
        return self.value(points_W) < self.u_safe

    def box_distance(self, points_W: ArrayLike) -> NDArray[np.float64]:
        """Euclidean distance to the nearest undilated box, shape (N,) [m].

        Zero inside a box.  Boxes farther than dilation + detection radius are not seen,
        so the result is capped there: it is a lower bound of the true distance.
        """
        pts = check_points(points_W)
        out = np.empty(pts.shape[0])
        _box_distance_many(pts, out, self.params())
        return out


class BoxIndex:
    """Uniform grid over boxes: each cell lists the boxes within ``margin_m`` of it.

    A query point looks at one cell only.  Cells are ``cell_m`` wide (the margin, at
    least 0.5 m); points outside the grid see no box.  Stored in CSR form:
    ``cell_items[cell_start[c]:cell_start[c + 1]]`` are the boxes of cell c.
    """

    def __init__(self, lo: NDArray[np.float64], hi: NDArray[np.float64], margin_m: float):
        self.cell_m = max(float(margin_m) / 2, 0.25)
        if lo.shape[0] == 0:
            self.origin = np.zeros(3)
            self.dims = np.ones(3, dtype=np.int64)
            self.cell_start = np.zeros(2, dtype=np.int64)
            self.cell_items = np.zeros(0, dtype=np.int64)
            return
        self.origin = lo.min(axis=0) - margin_m
        extent = hi.max(axis=0) + margin_m - self.origin
        self.dims = np.maximum(np.ceil(extent / self.cell_m).astype(np.int64), 1)
        first = np.floor((lo - margin_m - self.origin) / self.cell_m).astype(np.int64)
        last = np.floor((hi + margin_m - self.origin) / self.cell_m).astype(np.int64)
        first = np.clip(first, 0, self.dims - 1)
        last = np.clip(last, 0, self.dims - 1)
        n_cells = int(np.prod(self.dims))
        self.cell_start, self.cell_items = _fill_cells(first, last, self.dims, n_cells)


@numba.njit(cache=True, nogil=True)
def _fill_cells(first, last, dims, n_cells):  # pragma: no cover - compiled
    """The CSR lists of the boxes covering each cell, in box order: a counting pass, then
    a filling pass (linear in the entries, no sort)."""
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for b in range(first.shape[0]):
        for i in range(first[b, 0], last[b, 0] + 1):
            for j in range(first[b, 1], last[b, 1] + 1):
                for m in range(first[b, 2], last[b, 2] + 1):
                    start[(i * dims[1] + j) * dims[2] + m + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    items = np.empty(start[n_cells], dtype=np.int64)
    for b in range(first.shape[0]):
        for i in range(first[b, 0], last[b, 0] + 1):
            for j in range(first[b, 1], last[b, 1] + 1):
                for m in range(first[b, 2], last[b, 2] + 1):
                    c = (i * dims[1] + j) * dims[2] + m
                    items[fill[c]] = b
                    fill[c] += 1
    return start, items


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_of(x, y, z, origin, cell_m, dims):  # pragma: no cover - compiled
    i = math.floor((x - origin[0]) / cell_m)
    j = math.floor((y - origin[1]) / cell_m)
    m = math.floor((z - origin[2]) / cell_m)
    if i < 0 or j < 0 or m < 0 or i >= dims[0] or j >= dims[1] or m >= dims[2]:
        return -1
    return (i * dims[1] + j) * dims[2] + m


@numba.njit(cache=True, nogil=True, inline="always")
def _sigmoid(t):  # pragma: no cover - compiled
    if t >= 0:
        return 1.0 / (1.0 + math.exp(-t))
    e = math.exp(t)
    return e / (1.0 + e)


@numba.njit(cache=True, nogil=True, fastmath=True)
def field_at(x, y, z, prm):  # pragma: no cover - compiled
    """U, ∂U/∂x, ∂U/∂y, ∂U/∂z and the distance to the nearest dilated box within r."""
    lo, hi, dil, origin, cell_m, dims, cell_start, cell_items, gamma, beta, radius = prm
    u = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    nearest = radius
    c = _cell_of(x, y, z, origin, cell_m, dims)
    if c < 0:
        return u, gx, gy, gz, nearest
    p = (x, y, z)
    for k in range(cell_start[c], cell_start[c + 1]):
        b = cell_items[k]
        d2 = 0.0
        for a in range(3):
            below = lo[b, a] - dil - p[a]
            above = p[a] - hi[b, a] - dil
            if below > 0:
                d2 += below * below
            elif above > 0:
                d2 += above * above
        if d2 > radius * radius:
            continue
        d = math.sqrt(d2)
        if d < nearest:
            nearest = d
        l0 = _sigmoid(gamma * (x - (lo[b, 0] - dil)))
        l1 = _sigmoid(gamma * (y - (lo[b, 1] - dil)))
        l2 = _sigmoid(gamma * (z - (lo[b, 2] - dil)))
        h0 = _sigmoid(gamma * (x - (hi[b, 0] + dil)))
        h1 = _sigmoid(gamma * (y - (hi[b, 1] + dil)))
        h2 = _sigmoid(gamma * (z - (hi[b, 2] + dil)))
        f = beta * l0 * (1.0 - h0) * l1 * (1.0 - h1) * l2 * (1.0 - h2)
        u += f
        gx += gamma * f * (1.0 - l0 - h0)
        gy += gamma * f * (1.0 - l1 - h1)
        gz += gamma * f * (1.0 - l2 - h2)
    return u, gx, gy, gz, nearest


@numba.njit(cache=True, nogil=True)
def box_distance_at(x, y, z, prm):  # pragma: no cover - compiled
    """Distance to the nearest undilated box, capped at dilation + r (a lower bound)."""
    lo, hi, dil, origin, cell_m, dims, cell_start, cell_items, gamma, beta, radius = prm
    best = dil + radius
    c = _cell_of(x, y, z, origin, cell_m, dims)
    if c < 0:
        return best
    p = (x, y, z)
    best2 = best * best
    for k in range(cell_start[c], cell_start[c + 1]):
        b = cell_items[k]
        d2 = 0.0
        for a in range(3):
            below = lo[b, a] - p[a]
            above = p[a] - hi[b, a]
            if below > 0:
                d2 += below * below
            elif above > 0:
                d2 += above * above
        if d2 < best2:
            best2 = d2
    return math.sqrt(best2)


@numba.njit(cache=True, nogil=True)
def _field_many(pts, out, prm):  # pragma: no cover - compiled
    for i in range(pts.shape[0]):
        u, gx, gy, gz, _ = field_at(pts[i, 0], pts[i, 1], pts[i, 2], prm)
        out[i, 0] = u
        out[i, 1] = gx
        out[i, 2] = gy
        out[i, 3] = gz


@numba.njit(cache=True, nogil=True)
def _box_distance_many(pts, out, prm):  # pragma: no cover - compiled
    for i in range(pts.shape[0]):
        out[i] = box_distance_at(pts[i, 0], pts[i, 1], pts[i, 2], prm)


@numba.njit(cache=True, nogil=True)
def segment_clear(ax, ay, az, bx, by, bz, min_distance, min_step, prm):  # pragma: no cover
    """True when every point of segment a→b is at least ``min_distance`` from every box.

    Sphere tracing on the box distance (a lower bound of the true obstacle distance, the
    boxes covering the obstacles): from each point the segment is free for the distance
    beyond ``min_distance``, so it advances by that much, but at least ``min_step`` [m]
    (a dip between samples is then at most min_step / 2 deep).
    """
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    s = 0.0
    while True:
        f = s / length if length > 0 else 0.0
        d = box_distance_at(ax + f * dx, ay + f * dy, az + f * dz, prm)
        if d < min_distance:
            return False
        if s >= length:
            return True
        s = min(length, s + max(d - min_distance, min_step))


def is_segment_clear(
    field: SigmoidField,
    a_W: ArrayLike,
    b_W: ArrayLike,
    min_distance_m: float,
    min_step_m: float = 0.02,
) -> bool:
    """True when segment a→b keeps ``min_distance_m`` from every undilated box of ``field``."""
    a = np.asarray(a_W, dtype=np.float64)
    b = np.asarray(b_W, dtype=np.float64)
    return bool(
        segment_clear(
            a[0], a[1], a[2], b[0], b[1], b[2], min_distance_m, min_step_m, field.params()
        )
    )


@numba.njit(cache=True, nogil=True)
def _segments_clear(path, min_distance, min_step, prm):  # pragma: no cover - compiled
    out = np.empty(path.shape[0] - 1, dtype=np.bool_)
    for i in range(path.shape[0] - 1):
        a, b = path[i], path[i + 1]
        out[i] = segment_clear(a[0], a[1], a[2], b[0], b[1], b[2], min_distance, min_step, prm)
    return out


def segments_clear(
    field: SigmoidField, path_W: ArrayLike, min_distance_m: float, min_step_m: float = 0.02
) -> NDArray[np.bool_]:
    """For each segment of an (N, 3) path: does it keep ``min_distance_m`` from the boxes?"""
    path = check_points(path_W, "path_W")
    if len(path) < 2:
        return np.zeros(0, dtype=bool)
    return _segments_clear(path, min_distance_m, min_step_m, field.params())
