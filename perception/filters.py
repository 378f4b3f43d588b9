"""Depth-image clean-up before mapping: edge flyers, range limits, speckles, median.

All filters work on a depth image in metres (camera optical frame, depth along z) where
0 means *no reading*.  They only ever **remove** readings or replace a reading by another
reading of its own neighbourhood: a hole never receives a value.

The stages run in this order (each can be turned off in :class:`DepthFilterConfig`):

1. Sanitise: NaN and ±inf become 0 (no reading); negative depth is an error.
2. Edge flyers: "mixed pixels" at depth discontinuities, which a Kinect, a RealSense or a
   time-of-flight camera reports somewhere between the foreground and the background.
   For every pair of 4-neighbours ``p, q`` with depths ``z_near < z_far``, the *farther*
   pixel is removed when ``z_far - z_near > edge_jump_rel * z_near``.  Only the farther
   side is removed, so a flying pixel between two planes goes (it is farther than the
   foreground edge), the foreground edge stays, and so does a one-pixel-wide obstacle (a
   wire, a branch) in front of a far wall; the background loses a one-pixel rim.  This
   runs before range clipping so that the background still exists for the comparison.
3. Range clipping: readings outside ``[min_range_m, max_range_m]`` become 0.
4. Speckles: ``cv2.filterSpeckles`` on a fixed-point (int16) copy.  A blob is a
   4-connected set of readings whose neighbours differ by at most ``speckle_max_diff_m``;
   blobs of at most ``speckle_max_px`` pixels are removed.
5. Median: each reading becomes the median of the *readings* in its ``k × k`` window
   (holes and the outside of the image do not take part).  With an even number of
   readings the lower middle value (the nearer one) is taken, so the result is always one
   of the readings in the window, never an average across a discontinuity.  The median of
   a plane is the plane itself (depth along a plane is monotone along every line through
   a pixel, so the window's median is the centre), except within ``k // 2`` pixels of a
   hole or the image border where the window is one-sided.

Tiny images: the speckle, edge-flyer and median stages run only on images with at least
``min_image_px`` pixels (10 000 by default).  On the TeraRanger Evo 64px (8 × 8 = 64
pixels over 15°), the Terabee 3Dcam (80 × 60) or the single-beam Evo 60 m (1 × 1) one pixel
may be the whole of an obstacle, and a 100-pixel "speckle" or a 3 × 3 median would erase
it; those images only get sanitising and range clipping.  Lower ``min_image_px`` (and the
speckle size) deliberately to filter them.

Choosing ``edge_jump_rel``: a plane seen at incidence angle θ (0 = head-on) has a depth
step between neighbouring pixels of about ``z · tan θ / f`` (``f`` the focal length in
pixels).  The default 0.04 m per metre of depth therefore leaves planes up to ≈ 87.5°
incidence untouched at f = 585 px (Kinect v1) and ≈ 86.8° at f ≈ 447 px (RealSense D435,
848 × 480); for a coarse camera raise it to ``tan(θ_max) / f``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DepthFilterConfig", "filter_depth"]

_INT16_MAX = 32767


@dataclass(frozen=True)
class DepthFilterConfig:
    """Parameters of :func:`filter_depth`, in physical units; validated on construction.

    Attributes
    ----------
    min_range_m, max_range_m : float
        Readings outside this interval become "no reading" [m].  Defaults 0 and inf: off.
    remove_edge_flyers : bool
        Run the edge-flyer stage.
    edge_jump_rel : float
        Depth jump between 4-neighbours, relative to the nearer depth, above which the
        farther pixel is a flyer [m of jump per m of depth].
    remove_speckles : bool
        Run the speckle stage.
    speckle_max_px : int
        Blobs of at most this many pixels are removed [pixels].
    speckle_max_diff_m : float
        Neighbours whose depths differ by at most this belong to one blob [m].
    median : bool
        Run the valid-pixels-only median.
    median_kernel_px : int
        Window size, 3 or 5 [pixels] (OpenCV's float median supports these two).
    min_image_px : int
        The speckle, edge-flyer and median stages run only on images with at least this
        many pixels [pixels]; see the module docstring.
    """

    min_range_m: float = 0.0
    max_range_m: float = math.inf
    remove_edge_flyers: bool = True
    edge_jump_rel: float = 0.04
    remove_speckles: bool = True
    speckle_max_px: int = 100
    speckle_max_diff_m: float = 0.1
    median: bool = True
    median_kernel_px: int = 3
    min_image_px: int = 10_000

    def __post_init__(self) -> None:
        for name in ("remove_edge_flyers", "remove_speckles", "median"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        for name in ("speckle_max_px", "median_kernel_px", "min_image_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        if not (math.isfinite(self.min_range_m) and self.min_range_m >= 0):
            raise ValueError(f"min_range_m must be finite and >= 0, got {self.min_range_m!r}")
        if math.isnan(self.max_range_m) or not self.max_range_m > self.min_range_m:
            raise ValueError(
                f"max_range_m must be > min_range_m ({self.min_range_m}), got {self.max_range_m!r}"
            )
        if not (math.isfinite(self.edge_jump_rel) and self.edge_jump_rel > 0):
            raise ValueError(f"edge_jump_rel must be finite and > 0, got {self.edge_jump_rel!r}")
        if self.speckle_max_px < 1:
            raise ValueError(f"speckle_max_px must be >= 1, got {self.speckle_max_px!r}")
        if not (math.isfinite(self.speckle_max_diff_m) and self.speckle_max_diff_m > 0):
            raise ValueError(
                f"speckle_max_diff_m must be finite and > 0, got {self.speckle_max_diff_m!r}"
            )
        if self.median_kernel_px not in (3, 5):
            raise ValueError(f"median_kernel_px must be 3 or 5, got {self.median_kernel_px!r}")
        if self.min_image_px < 1:
            raise ValueError(f"min_image_px must be >= 1, got {self.min_image_px!r}")


def filter_depth(depth_m: ArrayLike, config: DepthFilterConfig) -> NDArray[np.float32]:
    """Clean a depth image: edge flyers, range clipping, speckles, median (module docstring).

    Parameters
    ----------
    depth_m : (H, W) float, metres along the optical axis (camera frame); 0, NaN or inf =
        no reading.  Not modified.
    config : DepthFilterConfig

    Returns
    -------
    (H, W) float32, metres; 0 = no reading (NaN and inf of the input come back as 0).
    Every non-zero output pixel had a reading in the input.

    Raises
    ------
    ValueError
        When ``depth_m`` is not a 2-D floating-point image or holds negative depth.
    """
    arr = np.asarray(depth_m)
    if arr.ndim != 2 or arr.size == 0:
        raise ValueError(f"depth_m must be a non-empty 2-D image (H, W), got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.floating):
        raise ValueError(f"depth_m must be floating-point metres, got dtype {arr.dtype}")
    depth = np.where(np.isfinite(arr), arr, 0.0).astype(np.float32)
    if np.any(depth < 0):
        raise ValueError(
            f"depth_m must not be negative, got {int(np.sum(depth < 0))} negative pixels "
            f"(min {float(depth.min())} m)"
        )
    spatial = depth.size >= config.min_image_px
    if spatial and config.remove_edge_flyers:
        depth[_edge_flyers(depth, config.edge_jump_rel)] = 0.0
    if config.min_range_m > 0 or math.isfinite(config.max_range_m):
        depth[(depth < config.min_range_m) | (depth > config.max_range_m)] = 0.0
    if spatial and config.remove_speckles:
        depth = _remove_speckles(depth, config.speckle_max_px, config.speckle_max_diff_m)
    if spatial and config.median:
        depth = _valid_median(depth, config.median_kernel_px)
    return depth


def _edge_flyers(depth: NDArray[np.float32], jump_rel: float) -> NDArray[np.bool_]:
    """True at the farther pixel of every 4-neighbour pair across a depth jump.

    ``z_far - z_near > jump_rel * z_near`` is written ``z_far > (1 + jump_rel) * z_near``;
    holes are NaN so that every comparison with them is False.
    """
    z = np.where(depth > 0, depth, np.float32(np.nan))
    zs = z * np.float32(1.0 + jump_rel)
    flyers = np.zeros(depth.shape, dtype=bool)
    flyers[:, :-1] |= z[:, :-1] > zs[:, 1:]  # farther than the right neighbour
    flyers[:, 1:] |= z[:, 1:] > zs[:, :-1]  # farther than the left neighbour
    flyers[:-1, :] |= z[:-1, :] > zs[1:, :]  # farther than the one below
    flyers[1:, :] |= z[1:, :] > zs[:-1, :]  # farther than the one above
    return flyers


def _remove_speckles(
    depth: NDArray[np.float32], max_px: int, max_diff_m: float
) -> NDArray[np.float32]:
    """Remove blobs of <= max_px readings with cv2.filterSpeckles on an int16 copy."""
    max_depth = float(depth.max())
    if max_depth <= 0:
        return depth
    # Fixed point: millimetres, or coarser when the scene is deeper than 32.767 m.
    units_per_m = min(1000.0, (_INT16_MAX - 1) / max_depth)
    fixed = np.rint(depth * units_per_m).astype(np.int16)
    fixed[(depth > 0) & (fixed == 0)] = 1  # a tiny reading must stay distinct from "none"
    max_diff = max(1, int(round(max_diff_m * units_per_m)))
    cv2.filterSpeckles(fixed, 0, int(max_px), max_diff)
    out = depth.copy()
    out[fixed == 0] = 0.0
    return out


def _valid_median(depth: NDArray[np.float32], k: int) -> NDArray[np.float32]:
    """Median of the readings in each k×k window, at readings only (module docstring).

    Pixels whose whole window holds readings use ``cv2.medianBlur`` (exact there); the
    others — near holes and the border — sort their window's readings explicitly.
    """
    r = k // 2
    valid = depth > 0
    out = np.asarray(cv2.medianBlur(depth, k), dtype=np.float32)
    full = cv2.erode(
        valid.astype(np.uint8),
        np.ones((k, k), np.uint8),
        borderType=cv2.BORDER_CONSTANT,
        borderValue=0,
    ).astype(bool)
    ys, xs = np.nonzero(valid & ~full)
    if ys.size:
        padded = np.pad(
            np.where(valid, depth, np.inf).astype(np.float32), r, constant_values=np.inf
        )
        off = np.arange(k)
        win = padded[ys[:, None, None] + off[None, :, None], xs[:, None, None] + off[None, None, :]]
        win = np.sort(win.reshape(ys.size, k * k), axis=1)
        n_valid = np.isfinite(win).sum(axis=1)  # >= 1: the centre is a reading
        out[ys, xs] = win[np.arange(ys.size), (n_valid - 1) // 2]
    out[~valid] = 0.0
    return out
