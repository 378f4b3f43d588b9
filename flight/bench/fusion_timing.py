"""Benchmark of depth-frame fusion: the fast path against OctoMap's ``insertPointCloud``.

Inputs are plain NumPy frames (``outcrop.flight.bench.fusion_frames``): depth images rendered
analytically from a synthetic room (walls 3-5 m away, a boulder, holes and noise) and,
optionally, the real Kinect frames of the 7-Scenes kitchen, back-projected with a small
pinhole helper. Times are wall-clock milliseconds per frame; the fast and plain maps are
fed the same frames alternately in one run, so machine load affects both alike. Numba
compilation is excluded (warm-up call).
"""

from __future__ import annotations

import gc
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from outcrop.flight.bench.fusion_frames import Frame, kitchen_sequence, room_sequence
from outcrop.mapping import voxel_index as vi
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_compare import occupied_iou
from outcrop.mapping.occupancy_types import MappingConfig

# ------------------------------------------------------------------ timing


def _stats_ms(times_s: Sequence[float]) -> dict[str, float]:
    a = np.asarray(times_s) * 1e3
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "min": float(a.min()),
    }


def warm_up(config: MappingConfig) -> None:
    """Run every numba kernel once so that compilation is not timed."""
    m = OccupancyMap(config)
    pts = np.array([[1.0, 0.0, 0.0], [1.0, 0.2, 0.1]])
    m.insert_points(pts, np.zeros(3))
    m.query(pts)
    m.occupied_keys()


def run_pair(
    frames: Sequence[Frame],
    config: MappingConfig,
    fast: Callable[[OccupancyMap, Frame], object],
    plain: Callable[[OccupancyMap, Frame], object],
) -> dict[str, object]:
    """Feed the same frames to two maps alternately; per-frame times and final IoU."""
    a, b = OccupancyMap(config), OccupancyMap(config)
    ta: list[float] = []
    tb: list[float] = []
    for fr in frames:
        t0 = time.perf_counter()
        fast(a, fr)
        t1 = time.perf_counter()
        plain(b, fr)
        t2 = time.perf_counter()
        ta.append(t1 - t0)
        tb.append(t2 - t1)
    t0 = time.perf_counter()
    a.sync_octree()  # the deferred octree writes, counted in the amortised time
    sync_s = time.perf_counter() - t0
    fa, fb = _stats_ms(ta), _stats_ms(tb)
    amortised = (sum(ta) + sync_s) / len(frames) * 1e3
    return {
        "resolution_m": config.resolution_m,
        "n_frames": len(frames),
        "points_per_frame": int(np.median([f[0].shape[0] for f in frames])),
        "fast_ms": fa,
        "plain_ms": fb,
        "fast_final_sync_ms": sync_s * 1e3,
        "fast_ms_amortised_with_sync": amortised,
        "speedup_median": fb["median"] / fa["median"],
        "speedup_amortised": (sum(tb) / len(frames) * 1e3) / amortised,
        "iou_occupied": occupied_iou(a, b),
        "occupied_voxels_fast": int(a.occupied_keys().shape[0]),
        "occupied_voxels_plain": int(b.occupied_keys().shape[0]),
    }


def insert_fast(m: OccupancyMap, fr: Frame) -> object:
    return m.insert_points(fr[0], fr[1])


def insert_plain(m: OccupancyMap, fr: Frame) -> object:
    return m.insert_points_plain(fr[0], fr[1])


def bench_fusion(
    resolutions: Sequence[float] = (0.05, 0.1, 0.2),
    *,
    n_frames: int = 20,
    max_range_m: float = 5.0,
    kitchen_root: Path | None = None,
    seed: int = 0,
) -> dict[str, object]:
    """Milliseconds per frame (median, p95, min), fast vs plain, and occupied-voxel IoU.

    Parameters
    ----------
    resolutions : voxel edges [m] to measure.
    n_frames : frames per sequence.
    max_range_m : beam cut [m].
    kitchen_root : a 7-Scenes kitchen dataset directory to add real frames (optional).
    seed : seed of the synthetic frames (noise, holes).

    Returns
    -------
    dict with ``machine`` (cores, load average), ``vga_synthetic`` (640×480 room),
    ``tiny_8x8`` (an 8×8, 15° sensor like the TeraRanger Evo 64px) and, with
    ``kitchen_root``, ``kitchen_real``: each a list of per-resolution results.
    """
    out: dict[str, object] = {
        "machine": {"cpu_count": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]},
        "max_range_m": max_range_m,
    }
    suites: dict[str, list[Frame]] = {
        "vga_synthetic": room_sequence(n_frames, 640, 480, seed=seed),
        "tiny_8x8": room_sequence(max(n_frames, 50), 8, 8, fov_x_deg=15.0, seed=seed),
    }
    if kitchen_root is not None:
        suites["kitchen_real"] = kitchen_sequence(Path(kitchen_root), n_frames)
    for name, frames in suites.items():
        rows = []
        for res in resolutions:
            cfg = MappingConfig(resolution_m=res, max_range_m=max_range_m)
            warm_up(cfg)
            rows.append(run_pair(frames, cfg, insert_fast, insert_plain))
        out[name] = rows
    out["machine_after"] = {"load_avg_1min": os.getloadavg()[0]}
    return out


def bench_ideas(
    resolution_m: float = 0.1, *, n_frames: int = 8, max_range_m: float = 5.0, seed: int = 0
) -> dict[str, object]:
    """What each idea buys, on the synthetic VGA sequence at one resolution.

    Variants against plain ``insertPointCloud`` (each with its own map, same frames):
    ``plain_lazy`` (lazy_eval + one updateInnerOccupancy), ``plain_discretize``,
    ``dedup_plain_lazy`` (one point per endpoint voxel, then lazy insertPointCloud),
    ``fast`` (numba DDA + index, deferred octree writes), ``fast_sync_every_scan`` and
    ``fast_ray_to_centre``. For the plain variants "amortised" equals the mean. Also the stage
    times of the fast path and the per-voxel cost of OctoMap's update calls.
    """
    frames = room_sequence(n_frames, 640, 480, seed=seed)
    cfg = MappingConfig(resolution_m=resolution_m, max_range_m=max_range_m)
    warm_up(cfg)
    variants: dict[str, tuple[MappingConfig, Callable[[OccupancyMap, Frame], object]]] = {
        "plain_lazy": (cfg, lambda m, f: m.insert_points_plain(f[0], f[1], lazy_eval=True)),
        "plain_discretize": (cfg, lambda m, f: m.insert_points_plain(f[0], f[1], discretize=True)),
        "dedup_plain_lazy": (
            cfg,
            lambda m, f: m.insert_points_plain(f[0], f[1], lazy_eval=True, dedup_endpoints=True),
        ),
        "fast": (cfg, insert_fast),
        "fast_sync_every_scan": (replace(cfg, sync_octree_every_scan=True), insert_fast),
        "fast_ray_to_centre": (replace(cfg, ray_to_voxel_centre=True), insert_fast),
    }
    out: dict[str, object] = {
        "resolution_m": resolution_m,
        "n_frames": n_frames,
        "load_avg_1min": os.getloadavg()[0],
    }
    for name, (c, fn) in variants.items():
        r = run_pair(frames, c, fn, insert_plain)
        out[name] = {
            "ms": r["fast_ms"],
            "plain_ms": r["plain_ms"],
            "ms_amortised_with_sync": r["fast_ms_amortised_with_sync"],
            "speedup_median": r["speedup_median"],
            "iou_vs_plain": r["iou_occupied"],
        }
    out["fast_stages_ms"] = _fast_stages(frames, cfg)
    out["update_call_us_per_voxel"] = _update_call_costs(cfg)
    return out


def _fast_stages(frames: Sequence[Frame], cfg: MappingConfig) -> dict[str, dict[str, float]]:
    """Ms per frame of the fast path's stages (scan / index / octree sync every scan)."""
    m = OccupancyMap(cfg)  # benchmark-only use of the adapter's internals
    stages: dict[str, list[float]] = {"scan": [], "index": [], "octree_sync": []}
    for pts, origin in frames:
        t0 = time.perf_counter()
        occ, free, _, _ = m._scan(pts, origin)
        t1 = time.perf_counter()
        ix = m._index
        ix.keys, ix.vals, ix.tvals, ix.count, _, _, _, _, n_dirty = vi.apply_scan(
            ix.keys,
            ix.vals,
            ix.tvals,
            ix.count,
            ix.level_mask,
            occ,
            free,
            m._hit,
            m._miss,
            m._cmin,
            m._cmax,
            m._thr,
        )
        ix.n_dirty += int(n_dirty)
        t2 = time.perf_counter()
        m.sync_octree()
        t3 = time.perf_counter()
        for k, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            stages[k].append(dt)
    return {k: _stats_ms(v) for k, v in stages.items()}


def _update_call_costs(cfg: MappingConfig, n: int = 20000, seed: int = 0) -> dict[str, float]:
    """Microseconds per voxel of OctoMap's Python update calls (new voxels, lazy).

    The plain list variant includes whatever cyclic-GC pass its 20 000 lists trigger.
    """
    rng = np.random.default_rng(seed)
    centres = (rng.integers(0, 60, (n, 3)) + 0.5) * cfg.resolution_m
    out: dict[str, float] = {}

    def timed(name: str, fn: Callable[[Any], None]) -> None:
        tree = OccupancyMap(cfg)._tree
        t0 = time.perf_counter()
        fn(tree)
        out[name] = (time.perf_counter() - t0) / n * 1e6

    def loop(tree: Any) -> None:
        for c in centres:
            tree.updateNode(c, False, True)

    timed("updateNode_loop", loop)

    def list_gc_paused(tree: Any) -> None:
        gc.disable()
        try:
            tree.updateNodes(centres.tolist(), False, True)
        finally:
            gc.enable()

    timed("updateNodes_ndarray", lambda t: t.updateNodes(centres, False, True))
    timed("updateNodes_list_incl_tolist", lambda t: t.updateNodes(centres.tolist(), False, True))
    timed("updateNodes_list_incl_tolist_gc_paused", list_gc_paused)
    t0 = time.perf_counter()
    centres.tolist()
    out["tolist_only"] = (time.perf_counter() - t0) / n * 1e6
    return out
