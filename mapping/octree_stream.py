"""Numba kernels on OctoMap's full ``.ot`` node stream (no octomap import here).

``OcTree.write()`` serialises the tree depth first in pre-order, one 5-byte record per
node: the float32 log-odds, then one byte whose bit i tells that child i exists (child i
is offset by half the node along x if i & 1, y if i & 2, z if i & 4). Parsing it gives
every node's depth, corner key and subtree extent, from which crops and prunes are
planned without walking the tree from Python.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from outcrop.mapping.packed_keys import TREE_DEPTH, Float32Array, Int64Array


@njit(cache=True)
def parse_tree(masks: npt.NDArray[np.uint8]) -> tuple[npt.NDArray[np.int8], Int64Array, Int64Array]:
    """Depth, minimum corner key and subtree end of every node of an OctoMap ``.ot`` stream.

    Parameters
    ----------
    masks : (M,) uint8
        The child-flag byte of each node record, in stream (pre-order) order.

    Returns
    -------
    depth : (M,) int8, 0 for the root, 16 for a voxel.
    corner : (M, 3) int64, smallest voxel key inside the node.
    end : (M,) int64, index one past the node's last descendant.
    """
    n = masks.size
    depth = np.zeros(n, dtype=np.int8)
    corner = np.zeros((n, 3), dtype=np.int64)
    end = np.zeros(n, dtype=np.int64)
    if n == 0:
        return depth, corner, end
    stack_node = np.zeros(TREE_DEPTH + 2, dtype=np.int64)
    stack_next = np.zeros(TREE_DEPTH + 2, dtype=np.int64)
    top = 0
    stack_node[0] = 0
    stack_next[0] = 0
    pos = 1
    if masks[0] == 0:
        end[0] = 1
        return depth, corner, end
    while top >= 0:
        node = stack_node[top]
        b = stack_next[top]
        m = masks[node]
        while b < 8 and (m & (1 << b)) == 0:
            b += 1
        if b == 8:
            end[node] = pos
            top -= 1
            continue
        stack_next[top] = b + 1
        child = pos
        pos += 1
        d = depth[node] + 1
        depth[child] = d
        half = np.int64(1) << (TREE_DEPTH - d)
        corner[child, 0] = corner[node, 0] + (half if b & 1 else 0)
        corner[child, 1] = corner[node, 1] + (half if b & 2 else 0)
        corner[child, 2] = corner[node, 2] + (half if b & 4 else 0)
        if masks[child] != 0:
            top += 1
            stack_node[top] = child
            stack_next[top] = 0
        else:
            end[child] = child + 1
    return depth, corner, end


@njit(cache=True)
def _classify(c0: int, c1: int, c2: int, side: int, kmin: Int64Array, kmax: Int64Array) -> int:
    """0: the node [c, c + side) lies inside [kmin, kmax]; 1: outside; 2: straddles."""
    h0 = c0 + side - 1
    h1 = c1 + side - 1
    h2 = c2 + side - 1
    if h0 < kmin[0] or h1 < kmin[1] or h2 < kmin[2]:
        return 1
    if c0 > kmax[0] or c1 > kmax[1] or c2 > kmax[2]:
        return 1
    if c0 >= kmin[0] and c1 >= kmin[1] and c2 >= kmin[2]:
        if h0 <= kmax[0] and h1 <= kmax[1] and h2 <= kmax[2]:
            return 0
    return 2


@njit(cache=True)
def _crop_walk(
    depth: npt.NDArray[np.int8], corner: Int64Array, end: Int64Array,
    masks: npt.NDArray[np.uint8], kmin: Int64Array, kmax: Int64Array,
    out_c: Int64Array, out_d: Int64Array, fill: bool,
) -> int:
    n_out = 0
    st_c = np.empty((8 * (TREE_DEPTH + 1) + 8, 3), dtype=np.int64)
    st_d = np.empty(8 * (TREE_DEPTH + 1) + 8, dtype=np.int64)
    i = 0
    while i < masks.size:
        d = np.int64(depth[i])
        cls = _classify(corner[i, 0], corner[i, 1], corner[i, 2],
                        np.int64(1) << (TREE_DEPTH - d), kmin, kmax)
        if cls != 2 or masks[i] != 0:
            if cls == 1:
                if fill:
                    out_c[n_out, 0] = corner[i, 0]
                    out_c[n_out, 1] = corner[i, 1]
                    out_c[n_out, 2] = corner[i, 2]
                    out_d[n_out] = d
                n_out += 1
            # inside or outside: skip the subtree; straddling inner node: descend
            i = end[i] if cls != 2 else i + 1
            continue
        # a pruned leaf straddling the box: split its space down to the voxels
        top = 0
        st_c[0, 0] = corner[i, 0]
        st_c[0, 1] = corner[i, 1]
        st_c[0, 2] = corner[i, 2]
        st_d[0] = d
        while top >= 0:
            c0 = st_c[top, 0]
            c1 = st_c[top, 1]
            c2 = st_c[top, 2]
            dd = st_d[top]
            top -= 1
            side = np.int64(1) << (TREE_DEPTH - dd)
            sub = _classify(c0, c1, c2, side, kmin, kmax)
            if sub == 1:
                if fill:
                    out_c[n_out, 0] = c0
                    out_c[n_out, 1] = c1
                    out_c[n_out, 2] = c2
                    out_d[n_out] = dd
                n_out += 1
            elif sub == 2:
                half = side >> 1
                for b in range(8):
                    top += 1
                    st_c[top, 0] = c0 + (half if b & 1 else 0)
                    st_c[top, 1] = c1 + (half if b & 2 else 0)
                    st_c[top, 2] = c2 + (half if b & 4 else 0)
                    st_d[top] = dd + 1
        i += 1
    return n_out


@njit(cache=True)
def crop_plan(
    depth: npt.NDArray[np.int8], corner: Int64Array, end: Int64Array,
    masks: npt.NDArray[np.uint8], kmin: Int64Array, kmax: Int64Array,
) -> tuple[Int64Array, Int64Array]:
    """The largest nodes to delete so that only voxels with keys in [kmin, kmax] remain.

    Whole subtrees outside the box are deleted at their top node; pruned leaves that
    straddle the box are split down to the voxels outside it.

    Returns
    -------
    corners : (D, 3) int64 minimum corner keys of the nodes to delete.
    depths : (D,) int64 their depths (0 = the root: clear the tree).
    """
    none_c = np.empty((0, 3), dtype=np.int64)
    none_d = np.empty(0, dtype=np.int64)
    n_out = _crop_walk(depth, corner, end, masks, kmin, kmax, none_c, none_d, False)
    out_c = np.empty((n_out, 3), dtype=np.int64)
    out_d = np.empty(n_out, dtype=np.int64)
    _crop_walk(depth, corner, end, masks, kmin, kmax, out_c, out_d, True)
    return out_c, out_d


@njit(cache=True)
def prune_plan(
    depth: npt.NDArray[np.int8], corner: Int64Array, end: Int64Array,
    masks: npt.NDArray[np.uint8], values: Float32Array,
) -> tuple[Int64Array, Int64Array]:
    """Inner nodes OctoMap's ``pruneNode`` would collapse, deepest first.

    A node collapses when it has all 8 children, each a leaf (or collapsing itself) and
    all of exactly equal log-odds (OctoMap's ``isNodeCollapsible``). The root is left.

    Returns
    -------
    corners : (P, 3) int64 minimum corner keys; depths : (P,) int64, non-increasing.
    """
    n = masks.size
    eff = values.copy()
    leafish = masks == 0
    collapse = np.zeros(n, dtype=np.bool_)
    for i in range(n - 1, 0, -1):  # children come after their parent in the stream
        if masks[i] != 0xFF:
            continue
        c = i + 1
        count = 0
        v0 = np.float32(0.0)
        ok = True
        while c < end[i]:
            if not leafish[c]:
                ok = False
                break
            if count == 0:
                v0 = eff[c]
            elif eff[c] != v0:
                ok = False
                break
            count += 1
            c = end[c]
        if ok and count == 8:
            leafish[i] = True
            eff[i] = v0
            collapse[i] = True
    idx = np.flatnonzero(collapse)
    out_c = np.empty((idx.size, 3), dtype=np.int64)
    out_d = np.empty(idx.size, dtype=np.int64)
    r = 0
    for d in range(TREE_DEPTH, 0, -1):  # deepest first: a parent collapses after its children
        for j in range(idx.size):
            k = idx[j]
            if depth[k] == d:
                out_c[r, 0] = corner[k, 0]
                out_c[r, 1] = corner[k, 1]
                out_c[r, 2] = corner[k, 2]
                out_d[r] = d
                r += 1
    return out_c, out_d
