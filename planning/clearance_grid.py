"""A* on a grid of clearance-checked nodes: a cheap global planner for narrow passages.

Nodes are the points of a uniform grid of spacing s inside the bounds (shrunk by the
required centre distance m, the clearance the field keeps from the bounds); each stores a
lower bound d of its distance to the obstacles.  Edges join the 26 neighbours.  An edge
a → b of length ℓ is taken when

    min(d(a), d(b))² − ℓ² / 4 ≥ m²,

which proves the whole segment keeps m from every obstacle, without sampling it: if q is
the obstacle point nearest to a point p of the segment, a and b both lie at least
min(d(a), d(b)) from q, and a segment whose ends lie outside a ball of radius r passes
at least √(r² − ℓ²/4) from its centre.  Start and goal join nodes within two cells by the
same test.  A passage is found when its band of valid nodes (its width less
2 √(m² + s²/4)) holds a line of nodes: a 1.6 m opening at m = 0.625 m leaves 0.3 m,
more than the finest default s = 0.25 m; a coarser grid is tried first.

The distances come from the caller's 1-Lipschitz function (a true distance, possibly
capped), evaluated coarse to fine: at the centre c of a block of nodes with half-diagonal
h, d(c) − h bounds every node of the block from below and d(c) + h from above, so a block
wholly far from (or wholly inside) the obstacles is settled by one query; a block that is
not splits into eight, so only nodes near the dilated obstacle surfaces are queried one
by one.  Beyond
the obstacles' extent grown by m plus two cells every node is valid, so the grid covers
only that region (and the start and goal) within the bounds: a path around the obstacles
through the free space outside it can be moved onto the region's boundary.

References: Hart, Nilsson & Raphael, "A formal basis for the heuristic determination of
minimum cost paths", IEEE TSSC 1968 (A*); Hart, "Sphere tracing", The Visual Computer
1996 (Lipschitz bounds of a distance).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from outcrop.planning.result import PlanResult, PlanStatus

__all__ = ["GridConfig", "plan_grid"]

DistanceFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""(N, 3) points, metres, world ENU → (N,) distance to the nearest obstacle [m], 1-Lipschitz."""


@dataclass(frozen=True)
class GridConfig:
    """Parameters of the clearance grid.

    Attributes
    ----------
    cells_m : tuple of float
        Node spacings s tried in turn until one has a path [m]: a coarse grid is cheap
        where passages are wide; a passage is found when its width exceeds
        2 √(m² + s²/4) + s.
    max_nodes : int
        Node budget; a larger region spaces its nodes wider (and may miss a passage).
    levels : int
        The first blocks settled by one distance query are 2**levels nodes on a side; a
        block that is not settled splits into eight, down to single nodes.
    heuristic_weight : float
        ε ≥ 1 of weighted A* (f = g + ε h): the grid path is at most ε times the shortest
        one, and a wall between start and goal is searched along its face rather than
        through the whole half-space before it.
    max_expansions : int
        A* expansions before the search gives up (TIMEOUT).
    """

    cells_m: tuple[float, ...] = (0.5, 0.25)
    max_nodes: int = 2_000_000
    levels: int = 3
    heuristic_weight: float = 2.0
    max_expansions: int = 500_000

    def __post_init__(self) -> None:
        if not self.cells_m or not all(math.isfinite(c) and c > 0 for c in self.cells_m):
            raise ValueError(
                f"GridConfig.cells_m must be spacings that are finite and > 0, got {self.cells_m!r}"
            )
        if not (math.isfinite(self.heuristic_weight) and self.heuristic_weight >= 1):
            raise ValueError(
                "GridConfig.heuristic_weight must be finite and >= 1, "
                f"got {self.heuristic_weight!r}"
            )
        for name in ("max_nodes", "max_expansions"):
            if getattr(self, name) < 1:
                raise ValueError(f"GridConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.levels < 0:
            raise ValueError(f"GridConfig.levels must be >= 0, got {self.levels}")


def plan_grid(
    distance_fn: DistanceFn,
    start_W: ArrayLike,
    goal_W: ArrayLike,
    bounds_min_W: ArrayLike,
    bounds_max_W: ArrayLike,
    min_distance_m: float,
    config: GridConfig | None = None,
    extent_W: tuple[ArrayLike, ArrayLike] | None = None,
) -> PlanResult:
    """The shortest grid path from start to goal that keeps ``min_distance_m``.

    Parameters
    ----------
    distance_fn : callable, (N, 3) float64 -> (N,) float64 [m]
        Distance to the nearest obstacle surface (a 1-Lipschitz lower bound of it).
    start_W, goal_W : array-like, shape (3,), metres, world ENU
        Both at least ``min_distance_m`` from every obstacle.
    bounds_min_W, bounds_max_W : array-like, shape (3,), metres, world ENU
        The nodes keep ``min_distance_m`` from these too.
    min_distance_m : float
        Centre distance m every segment of the path keeps from the obstacles [m].
    config : GridConfig, optional
    extent_W : (lo (3,), hi (3,)), metres, world ENU, optional
        Box around every obstacle; the grid covers it (grown by m plus two cells), the
        start and the goal.  None covers the bounds.

    Returns
    -------
    PlanResult
        EXACT with the path (start, nodes, goal) of the first spacing that has one, every
        segment proven to keep ``min_distance_m``; else LOCAL_MINIMUM when the last grid
        has no path (none may still exist between its nodes), TIMEOUT when its
        ``max_expansions`` ran out.  ``iterations`` counts the expansions of all grids.
    """
    cfg = config or GridConfig()
    t0 = time.perf_counter()
    start = np.asarray(start_W, dtype=np.float64).reshape(3)
    goal = np.asarray(goal_W, dtype=np.float64).reshape(3)
    m = float(min_distance_m)
    ends_d = distance_fn(np.stack([start, goal]))
    expansions = 0
    status, reason = PlanStatus.LOCAL_MINIMUM, "no grid spacing tried"
    for cell_m in cfg.cells_m:
        lo = np.asarray(bounds_min_W, dtype=np.float64) + m
        hi = np.asarray(bounds_max_W, dtype=np.float64) - m
        if extent_W is not None:
            grow = m + 2.0 * cell_m
            ends = np.stack([start, goal])
            lo = np.maximum(lo, np.minimum(np.asarray(extent_W[0]) - grow, ends.min(axis=0)))
            hi = np.minimum(hi, np.maximum(np.asarray(extent_W[1]) + grow, ends.max(axis=0)))
        if np.any(hi < lo):
            reason = "the bounds leave no room for the required clearance"
            break
        cell = max(cell_m, float(np.cbrt(np.prod(hi - lo + cell_m) / cfg.max_nodes)))
        shape = tuple((np.floor((hi - lo) / cell + 1e-9).astype(np.int64) + 1).tolist())
        dist = _node_distances(distance_fn, lo, cell, shape, m, cfg.levels)
        thresholds = np.sqrt(m * m + (cell * np.sqrt([1.0, 2.0, 3.0])) ** 2 / 4.0)
        last, parent, n = _astar(
            dist, lo, cell, start, goal, float(ends_d[0]), float(ends_d[1]), m * m,
            thresholds, cfg.heuristic_weight, cfg.max_expansions,
        )  # fmt: skip
        expansions += n
        if last >= 0:
            nodes = []
            while last >= 0:
                nodes.append(last)
                last = parent[last]
            ijk = np.stack(np.unravel_index(np.array(nodes[::-1]), shape), axis=1)
            # every node, not only the turns: a shortcut may end between two turns
            path = np.vstack([start, lo + ijk * cell, goal])
            ms = (time.perf_counter() - t0) * 1e3
            return PlanResult(PlanStatus.EXACT, "grid", path, None, None, ms, expansions)
        if last == -1:
            status, reason = PlanStatus.LOCAL_MINIMUM, f"no grid path at {cell:.3g} m spacing"
        else:
            status, reason = PlanStatus.TIMEOUT, f"{cfg.max_expansions} grid expansions used up"
    ms = (time.perf_counter() - t0) * 1e3
    return PlanResult(status, "grid", np.stack([start]), reason, None, ms, expansions)


def _node_distances(
    distance_fn: DistanceFn,
    lo: NDArray[np.float64],
    cell: float,
    shape: tuple[int, int, int],
    m: float,
    levels: int,
) -> NDArray[np.float64]:
    """Lower bounds of the nodes' distances, shape ``shape``; −1 where a node is known to
    be too close for any edge.  Blocks of 2**levels nodes on a side are queried at their
    centre; a block the bounds do not settle splits into eight (see the module docstring)."""
    t_min = math.sqrt(m * m + cell * cell / 4.0)
    t_max = math.sqrt(m * m + 3.0 * cell * cell / 4.0)
    dims = np.asarray(shape, dtype=np.int64)
    out = np.empty(shape)
    b = 2**levels
    nb = -(-dims // b)
    blocks = np.stack(np.meshgrid(*[np.arange(n) for n in nb], indexing="ij"), -1).reshape(-1, 3)
    children = np.stack(np.meshgrid(*[np.arange(2)] * 3, indexing="ij"), -1).reshape(-1, 3)
    while len(blocks):
        d = distance_fn(lo + (blocks * b + 0.5 * (b - 1)) * cell)
        half = 0.5 * (b - 1) * cell * math.sqrt(3.0)
        blocked = d + half < t_min
        settled = blocked | (d - half >= t_max) | (b == 1)
        _fill_blocks(out, blocks[settled], b, np.where(blocked, -1.0, d - half)[settled])
        if b == 1:
            break
        split = (blocks[~settled][:, None, :] * 2 + children).reshape(-1, 3)
        b //= 2
        blocks = split[np.all(split * b < dims, axis=1)]
    return out


@numba.njit(cache=True)
def _fill_blocks(out, blocks, b, values):  # pragma: no cover - compiled
    """out[block of b³ nodes at blocks[k] · b] = values[k], clipped to out's shape."""
    nx, ny, nz = out.shape
    for k in range(blocks.shape[0]):
        i0, j0, k0 = blocks[k, 0] * b, blocks[k, 1] * b, blocks[k, 2] * b
        for i in range(i0, min(i0 + b, nx)):
            for j in range(j0, min(j0 + b, ny)):
                for kk in range(k0, min(k0 + b, nz)):
                    out[i, j, kk] = values[k]


@numba.njit(cache=True)
def _push(keys, vals, size, key, val):  # pragma: no cover - compiled
    """Push onto the binary min-heap (keys, vals)[:size]; returns the arrays (doubled when
    full) and the new size."""
    if size == keys.size:
        keys = np.concatenate((keys, np.empty_like(keys)))
        vals = np.concatenate((vals, np.empty_like(vals)))
    i = size
    while i > 0:
        up = (i - 1) // 2
        if keys[up] <= key:
            break
        keys[i], vals[i] = keys[up], vals[up]
        i = up
    keys[i], vals[i] = key, val
    return keys, vals, size + 1


@numba.njit(cache=True)
def _pop(keys, vals, size):  # pragma: no cover - compiled
    """Pop the smallest key; returns (key, value, new size)."""
    key, val = keys[0], vals[0]
    size -= 1
    last_k, last_v = keys[size], vals[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= last_k:
            break
        keys[i], vals[i] = keys[child], vals[child]
        i = child
    if size > 0:
        keys[i], vals[i] = last_k, last_v
    return key, val, size


@numba.njit(cache=True)
def _astar(
    dist, lo, cell, start, goal, d_start, d_goal, m2, thresholds, weight, max_expansions
):  # fmt: skip  # pragma: no cover - compiled
    """Weighted A* (f = g + weight · h) from the nodes the start joins to the goal; returns
    (last node, parents, expansions), last = −1 when there is no path and −2 when the
    budget ran out first."""
    nx, ny, nz = dist.shape
    flat = dist.ravel()
    n = flat.size
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    offsets = np.empty((26, 4), dtype=np.int64)
    k = 0
    for di in range(-1, 2):
        for dj in range(-1, 2):
            for dk in range(-1, 2):
                if di != 0 or dj != 0 or dk != 0:
                    offsets[k, 0], offsets[k, 1], offsets[k, 2] = di, dj, dk
                    offsets[k, 3] = abs(di) + abs(dj) + abs(dk) - 1
                    k += 1
    keys = np.empty(1024)
    vals = np.empty(1024, dtype=np.int64)
    size = 0
    # the start joins the nodes within two cells that pass the chord test
    base = np.floor((start - lo) / cell)
    for di in range(-1, 3):
        for dj in range(-1, 3):
            for dk in range(-1, 3):
                i, j, kk = int(base[0]) + di, int(base[1]) + dj, int(base[2]) + dk
                if i < 0 or j < 0 or kk < 0 or i >= nx or j >= ny or kk >= nz:
                    continue
                u = (i * ny + j) * nz + kk
                px, py, pz = lo[0] + i * cell, lo[1] + j * cell, lo[2] + kk * cell
                ell = math.sqrt((px - start[0]) ** 2 + (py - start[1]) ** 2 + (pz - start[2]) ** 2)
                dm = min(d_start, flat[u])
                if dm >= 0 and dm * dm - 0.25 * ell * ell >= m2 and ell < g[u]:
                    g[u] = ell
                    h = math.sqrt((px - goal[0]) ** 2 + (py - goal[1]) ** 2 + (pz - goal[2]) ** 2)
                    keys, vals, size = _push(keys, vals, size, ell + weight * h, u)
    best = np.inf
    best_node = -1
    reach = 2.0 * math.sqrt(3.0) * cell
    expansions = 0
    while size > 0:
        f, u, size = _pop(keys, vals, size)
        if closed[u]:
            continue
        if f >= best:
            break
        if expansions >= max_expansions:
            return (best_node if best_node >= 0 else -2), parent, expansions
        closed[u] = True
        expansions += 1
        i = u // (ny * nz)
        j = (u // nz) % ny
        kk = u % nz
        px, py, pz = lo[0] + i * cell, lo[1] + j * cell, lo[2] + kk * cell
        du = flat[u]
        ell = math.sqrt((px - goal[0]) ** 2 + (py - goal[1]) ** 2 + (pz - goal[2]) ** 2)
        dm = min(d_goal, du)
        if ell <= reach and dm >= 0 and dm * dm - 0.25 * ell * ell >= m2 and g[u] + ell < best:
            best = g[u] + ell
            best_node = u
        for e in range(26):
            thr = thresholds[offsets[e, 3]]
            if du < thr:
                continue
            a, b, c = i + offsets[e, 0], j + offsets[e, 1], kk + offsets[e, 2]
            if a < 0 or b < 0 or c < 0 or a >= nx or b >= ny or c >= nz:
                continue
            v = (a * ny + b) * nz + c
            if closed[v] or flat[v] < thr:
                continue
            ng = g[u] + cell * math.sqrt(offsets[e, 3] + 1.0)
            if ng < g[v]:
                g[v] = ng
                parent[v] = u
                qx, qy, qz = lo[0] + a * cell, lo[1] + b * cell, lo[2] + c * cell
                h = math.sqrt((qx - goal[0]) ** 2 + (qy - goal[1]) ** 2 + (qz - goal[2]) ** 2)
                keys, vals, size = _push(keys, vals, size, ng + weight * h, v)
    return best_node, parent, expansions
