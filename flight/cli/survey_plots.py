"""The picture of a planned survey, ``survey.png``: the face with its viewpoints and strips.

Two views, equal aspect, world ENU metres:

- from the front — looking at the face along its mean horizontal normal: across the face
  (the face's left-to-right direction t = ẑ × n̄) against height — the face shaded by how
  squarely it faces the viewer, the rock around it in light grey, the photo points
  coloured by strip and the path between them (detours around the rock dashed red);
- from above (x east, y north): the same, with a line from each photo point to the point
  of the face it looks at.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from outcrop.planning.survey_plan import SurveyPlan  # noqa: E402
from outcrop.planning.survey_types import Face  # noqa: E402

__all__ = ["SURVEY_PNG", "plot_survey"]

SURVEY_PNG = "survey.png"
_MAX_TRIANGLES = 60_000  # drawn per view (a sample beyond), so that a big mesh draws fast


def plot_survey(
    face: Face,
    plan: SurveyPlan,
    rock: tuple[NDArray[np.float64], NDArray[np.int64]],
    out_png: str | Path,
    title: str,
) -> Path:
    """Draw ``plan`` over ``face`` and the ``rock`` (vertices (V, 3) [m], triangles (T, 3))
    near it into ``out_png``."""
    n = (face.normals_W * face.areas_m2[:, None]).sum(axis=0)
    n[2] = 0.0
    n = n / max(float(np.linalg.norm(n)), 1e-12)
    along = np.array([-n[1], n[0], 0.0])
    points = np.vstack([face.vertices_W[face.triangles].reshape(-1, 3), plan.photos.positions_W])
    lo, hi = points.min(axis=0) - 2.0, points.max(axis=0) + 2.0
    verts, tris = rock
    centroids = verts[tris].mean(axis=1)
    near = np.all((centroids >= lo) & (centroids <= hi), axis=1)
    fig, (front, top) = plt.subplots(2, 1, figsize=(11, 12))
    views = ((front, lambda p: np.column_stack([p @ along, p[:, 2]]), -n,
              "across the face [m] (left to right, facing it)", "z up [m]"),
             (top, lambda p: p[:, :2], np.array([0.0, 0.0, -1.0]), "x east [m]",
              "y north [m]"))  # fmt: skip
    for ax, project, towards, xlabel, ylabel in views:
        _draw_mesh(ax, project, verts, tris[near & ~_in_face(tris, face)], None)
        _draw_mesh(ax, project, face.vertices_W, face.triangles, face.normals_W @ -towards)
        _draw_plan(ax, project, plan, with_axes=ax is top)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    front.set_title(title, fontsize=10)
    fig.tight_layout()
    out = Path(out_png)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _in_face(tris: NDArray[np.int64], face: Face) -> NDArray[np.bool_]:
    """Which rock triangles are face triangles (same vertex indices)."""
    key = np.sort(tris, axis=1)
    face_key = np.sort(face.triangles, axis=1)
    view = np.dtype((np.void, key.dtype.itemsize * 3))
    return np.isin(np.ascontiguousarray(key).view(view).ravel(),
                   np.ascontiguousarray(face_key).view(view).ravel())  # fmt: skip


def _draw_mesh(ax: Axes, project, verts, tris, facing: NDArray[np.float64] | None) -> None:
    if len(tris) == 0:
        return
    if len(tris) > _MAX_TRIANGLES:
        pick = np.linspace(0, len(tris) - 1, _MAX_TRIANGLES).astype(np.int64)
        tris = tris[pick]
        facing = None if facing is None else facing[pick]
    xy = project(verts)
    if facing is None:
        colours = np.full(len(tris), 0.92)
        ax.tripcolor(xy[:, 0], xy[:, 1], tris, facecolors=colours, cmap="gray", vmin=0, vmax=1,
                     edgecolors="none", rasterized=True)  # fmt: skip
        return
    shade = 0.35 + 0.5 * np.clip(facing, 0.0, 1.0)
    ax.tripcolor(xy[:, 0], xy[:, 1], tris, facecolors=shade, cmap="copper", vmin=0, vmax=1,
                 edgecolors="none", rasterized=True)  # fmt: skip


def _draw_plan(ax: Axes, project, plan: SurveyPlan, with_axes: bool) -> None:
    path = project(plan.waypoints_W)
    ax.plot(path[:, 0], path[:, 1], "-", color="0.2", lw=0.6, label="path")
    detour = np.ones(len(plan.waypoints_W), dtype=bool)
    detour[plan.photo_waypoint] = False
    if detour.any():
        d = project(plan.waypoints_W[detour])
        ax.plot(d[:, 0], d[:, 1], "x", color="red", ms=4, label="detour around the rock")
    p = project(plan.photos.positions_W)
    ax.scatter(p[:, 0], p[:, 1], c=plan.photos.strip, cmap="viridis", s=9, zorder=3,
               label=f"{len(p)} photo points ({plan.strips})")  # fmt: skip
    if with_axes:
        tip = project(plan.targets_W)
        for a, b in zip(p, tip, strict=True):
            ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:blue", lw=0.3, alpha=0.5)
    if len(p):
        ax.plot(p[0, 0], p[0, 1], "o", mfc="none", mec="green", ms=9, label="first photo")
    ax.legend(loc="upper right", fontsize=8)
