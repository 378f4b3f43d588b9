"""Pictures of paths over obstacles (scenes and maps), from above (x–y) and from the side.

Obstacles are drawn as the boxes the planner's field is built from (they cover the true
geometry within one voxel), shaded by height in the top view.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from outcrop.planning.scene import Scene  # noqa: E402


def draw_boxes(
    ax: Axes, lo: NDArray, hi: NDArray, axes: tuple[int, int], z_range: tuple[float, float]
) -> None:
    """Rectangles of the boxes projected on the plane of ``axes`` (0 = x, 1 = y, 2 = z);
    seen from above they are shaded by the height of their top within ``z_range`` [m]."""
    if len(lo) == 0:
        return
    a, b = axes
    rects = [
        Rectangle((lo[i, a], lo[i, b]), hi[i, a] - lo[i, a], hi[i, b] - lo[i, b])
        for i in range(len(lo))
    ]
    coll = PatchCollection(rects, cmap="Greys", linewidths=0, antialiased=False, alpha=0.8)
    if b != 2:  # top view: shade by the top of each box
        zmin, zmax = z_range
        coll.set_array(np.clip((hi[:, 2] - zmin) / max(zmax - zmin, 1e-9), 0, 1) * 0.7 + 0.3)
        coll.set_clim(0, 1)
    else:
        coll.set_color("0.55")
    ax.add_collection(coll)


def plot_paths(
    scene: Scene,
    boxes: tuple[NDArray, NDArray],
    paths: Sequence[tuple[str, NDArray]],
    out_png: str | Path,
    title: str,
) -> Path:
    """Write a two-panel PNG: paths over obstacles from above and from the side.

    Parameters
    ----------
    scene : Scene
    boxes : (lo (K, 3), hi (K, 3)), metres, world ENU
        Obstacle boxes to draw.
    paths : sequence of (label, (N, 3) path), metres, world ENU
    out_png : path of the PNG to write (folders are created)
    title : str
    """
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    lo, hi = boxes
    bmin, bmax = scene.bounds_min_W, scene.bounds_max_W
    span = bmax - bmin
    fig, (top, side) = plt.subplots(
        2,
        1,
        figsize=(10, 10),
        gridspec_kw={"height_ratios": [max(span[1], 1.0), max(span[2], 1.0)]},
    )
    for ax, axes, ylabel in ((top, (0, 1), "y north [m]"), (side, (0, 2), "z up [m]")):
        draw_boxes(ax, lo, hi, axes, (scene.bounds_min_W[2], scene.bounds_max_W[2]))
        a, b = axes
        colors = plt.get_cmap("tab10")
        for i, (label, path) in enumerate(paths):
            if len(path):
                ax.plot(path[:, a], path[:, b], "-", lw=1.8, color=colors(i % 10), label=label)
        ax.plot(scene.start_W[a], scene.start_W[b], "o", color="tab:green", ms=9, label="start")
        ax.plot(scene.goal_W[a], scene.goal_W[b], "*", color="tab:red", ms=14, label="goal")
        ax.set_xlim(bmin[a], bmax[a])
        ax.set_ylim(bmin[b], bmax[b])
        ax.set_aspect("equal")
        ax.set_xlabel("x east [m]")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    top.set_title(f"{title}\nfrom above")
    side.set_title("from the side (looking north)")
    top.legend(loc="upper left", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_map(
    lo: NDArray, hi: NDArray, poses: NDArray, path: NDArray, out_png: str | Path, title: str
) -> Path:
    """Write a two-panel PNG of a map's obstacle boxes from above and from the side.

    Parameters
    ----------
    lo, hi : (K, 3) box corners, metres, world
    poses : (P, 3) camera positions, metres, world (drawn as a line)
    path : (N, 3) planned path, metres, world (may be empty)
    out_png : path of the PNG to write
    title : str
    """
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(13, 6))
    views = (((0, 1), "from above (x-y)"), ((0, 2), "from the side (x-z)"))
    z_range = (float(lo[:, 2].min()), float(hi[:, 2].max())) if len(lo) else (0.0, 1.0)
    for ax, ((a, b), label) in zip(axes, views, strict=True):
        draw_boxes(ax, lo, hi, (a, b), z_range)
        ax.plot(poses[:, a], poses[:, b], "-", color="tab:blue", lw=2, label="camera")
        if len(path):
            ax.plot(path[:, a], path[:, b], "-", color="tab:red", lw=2, label="plan")
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(f"{title}: occupied voxels {label}")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]" if b == 1 else "z [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
