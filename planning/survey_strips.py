"""Strips over a charted face: where on the face each photo looks, strip by strip.

A strip is an iso-line on the smoothed face (:class:`~outcrop.planning.survey_chart.FaceChart`):
a *row* keeps its arc length up the face (``up_m``) and runs along it; a *column* keeps its
arc length along the face (``along_m``) and runs up it.  Strips are spaced evenly across
the face, from one edge to the other, at most ``across_m`` apart; along each strip the
photo targets are spaced evenly by 3-D arc length on the face, at most ``along_m`` apart,
from where the strip enters the face to where it leaves it (the first and last photo look
at the face's edge, so that with 80 % front overlap the edge is still in three photos).
A strip counts as on the face where the face is within half a strip spacing across it: the
face's edge is not a strip, and the first and last strips run along it, on it or just
beyond it.
A strip that leaves the face and comes back within ``merge_gap_m`` (a hole, a gully) runs
on through the gap; a wider gap splits it into runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from outcrop.planning.survey_chart import FaceChart

__all__ = ["STRIP_KINDS", "StripLayout", "lay_out_strips"]

STRIP_KINDS = ("rows", "columns")
_FINE = 0.25  # sampling of a strip's curve [cells]


@dataclass(frozen=True)
class StripLayout:
    """Photo targets on the face, strip by strip, each strip in increasing chart order.

    Attributes
    ----------
    kind : str
        ``"rows"`` (horizontal strips, stacked up the face) or ``"columns"``.
    targets_W : (N, 3) float64 [m]
        Where on the (smoothed) face each photo looks.
    normals_W : (N, 3) float64, unit
        The smoothed normal there, out of the rock.
    strip : (N,) int64
        Strip of each target, 0 at the bottom (rows) or the left (columns, facing the face).
    levels_m : (S,) float64
        Each strip's arc length across the face [m].
    """

    kind: str
    targets_W: NDArray[np.float64]
    normals_W: NDArray[np.float64]
    strip: NDArray[np.int64]
    levels_m: NDArray[np.float64]

    @property
    def n_strips(self) -> int:
        return len(self.levels_m)


def lay_out_strips(
    chart: FaceChart, kind: str, along_m: float, across_m: float, merge_gap_m: float
) -> StripLayout:
    """Strips of ``kind`` over ``chart``: photo targets at most ``along_m`` apart along a
    strip, strips at most ``across_m`` apart [m] (module docstring)."""
    if kind not in STRIP_KINDS:
        raise ValueError(f"kind: expected one of {STRIP_KINDS}, got {kind!r}")
    if not (along_m > 0 and across_m > 0 and merge_gap_m >= 0):
        raise ValueError(f"spacings must be > 0, got {along_m}, {across_m}, {merge_gap_m}")
    position, normal, face = chart.position_W, chart.normal_W, chart.is_face
    level = chart.up_m
    if kind == "columns":  # a column runs up the face: swap the chart's axes
        position, normal, face = position.transpose(1, 0, 2), normal.transpose(1, 0, 2), face.T
        level = chart.along_m.T
    lo, hi = float(level[face].min()), float(level[face].max())
    reach = int(round(0.5 * across_m / chart.cell_m))
    near = ndimage.binary_dilation(face, np.ones((1, 2 * reach + 1), dtype=bool)) if reach else face
    count = max(1, math.ceil((hi - lo) / across_m - 1e-9) + 1) if hi - lo > 1e-9 else 1
    levels = np.linspace(lo, hi, count) if count > 1 else np.array([0.5 * (lo + hi)])
    gap_cells = merge_gap_m / chart.cell_m
    targets, normals, strips = [], [], []
    for k, value in enumerate(levels.tolist()):
        j_at = _crossing(level, value)  # (Ni,) fractional index across, NaN: no crossing
        inside = np.zeros(len(j_at), dtype=bool)
        ok = np.isfinite(j_at)
        rows = np.flatnonzero(ok)
        inside[rows] = near[rows, np.rint(j_at[rows]).astype(np.int64)]
        for first, last in _runs(inside, gap_cells):
            t, n = _targets_on_run(position, normal, j_at, first, last, along_m)
            targets.append(t)
            normals.append(n)
            strips.append(np.full(len(t), k, dtype=np.int64))
    if not targets:
        empty = np.zeros((0, 3))
        return StripLayout(kind, empty, empty.copy(), np.zeros(0, np.int64), levels)
    return StripLayout(kind, np.concatenate(targets), np.concatenate(normals),
                       np.concatenate(strips), levels)  # fmt: skip


def _crossing(level: NDArray[np.float64], value: float) -> NDArray[np.float64]:
    """For each index i, the fractional j where ``level[i, j]`` (increasing in j) equals
    ``value``; NaN where it never does."""
    out = np.full(level.shape[0], np.nan)
    cols = np.arange(level.shape[1], dtype=np.float64)
    for i, row in enumerate(level):
        if row[0] <= value <= row[-1]:
            out[i] = float(np.interp(value, row, cols))
    return out


def _runs(inside: NDArray[np.bool_], gap_cells: float) -> list[tuple[int, int]]:
    """(first, last) index of each run of True, runs closer than ``gap_cells`` joined."""
    idx = np.flatnonzero(inside)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) - 1 > gap_cells)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _targets_on_run(
    position: NDArray[np.float64],
    normal: NDArray[np.float64],
    j_at: NDArray[np.float64],
    first: int,
    last: int,
    spacing_m: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Targets evenly spaced by arc length, at most ``spacing_m`` apart, from half a cell
    before ``first`` to half a cell after ``last`` (the face's edges between cell centres)."""
    n_i = position.shape[0]
    known = np.flatnonzero(np.isfinite(j_at))
    start, stop = max(first - 0.5, 0.0), min(last + 0.5, n_i - 1.0)
    steps = max(2, int(math.ceil((stop - start) / _FINE)) + 1)
    ii = np.linspace(start, stop, steps)
    jj = np.interp(ii, known.astype(np.float64), j_at[known])
    curve = _bilinear(position, ii, jj)
    good = np.all(np.isfinite(curve), axis=1)
    ii, jj, curve = ii[good], jj[good], curve[good]
    if len(ii) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))]
    count = max(1, math.ceil(arc[-1] / spacing_m - 1e-9) + 1) if arc[-1] > 1e-9 else 1
    at = np.linspace(0.0, arc[-1], count) if count > 1 else np.array([0.5 * arc[-1]])
    ti, tj = np.interp(at, arc, ii), np.interp(at, arc, jj)
    n = _bilinear(normal, ti, tj)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return _bilinear(position, ti, tj), n


def _bilinear(
    field: NDArray[np.float64], fi: NDArray[np.float64], fj: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``field`` (Ni, Nj, 3) at fractional indices (M,), undefined (NaN) corners left out
    and the rest re-weighted; NaN where all four are undefined."""
    i0 = np.clip(np.floor(fi).astype(np.int64), 0, field.shape[0] - 2)
    j0 = np.clip(np.floor(fj).astype(np.int64), 0, field.shape[1] - 2)
    di, dj = np.clip(fi - i0, 0.0, 1.0), np.clip(fj - j0, 0.0, 1.0)
    total = np.zeros((len(fi), 3))
    weight = np.zeros(len(fi))
    for a, b, w in ((0, 0, (1 - di) * (1 - dj)), (1, 0, di * (1 - dj)),
                    (0, 1, (1 - di) * dj), (1, 1, di * dj)):  # fmt: skip
        value = field[i0 + a, j0 + b]
        ok = np.all(np.isfinite(value), axis=1) & (w > 0)
        total[ok] += w[ok, None] * value[ok]
        weight[ok] += w[ok]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = total / weight[:, None]
    out[weight <= 0] = np.nan
    return out
