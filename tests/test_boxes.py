"""Voxels → merged boxes, whole and incremental per block."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.mapping.boxes import BlockBoxes, ijk_to_boxes, merge_voxels


def rebuild(lo, hi, shape):
    grid = np.zeros(shape, dtype=np.int64)
    for a, b in zip(lo, hi, strict=True):
        grid[a[0] : b[0], a[1] : b[1], a[2] : b[2]] += 1
    return grid


def test_merge_voxels_is_an_exact_disjoint_partition():
    rng = np.random.default_rng(0)
    occ = rng.uniform(size=(12, 9, 7)) < 0.6
    occ[2:9, 1:8, 1:6] = True  # a solid block in the middle
    lo, hi = merge_voxels(occ)
    np.testing.assert_array_equal(rebuild(lo, hi, occ.shape), occ.astype(np.int64))
    assert len(lo) < occ.sum() / 3


def test_merge_voxels_cuboid_is_one_box():
    occ = np.zeros((6, 5, 4), dtype=bool)
    occ[1:5, 2:4, 0:3] = True
    lo, hi = merge_voxels(occ)
    np.testing.assert_array_equal(lo, [[1, 2, 0]])
    np.testing.assert_array_equal(hi, [[5, 4, 3]])


def test_voxel_indices_become_boxes_in_metres_on_the_octomap_grid():
    # a wall one voxel thick at i = 30 (x in [3.0, 3.1) m), negative indices included
    j, k = np.meshgrid(np.arange(-20, 20), np.arange(0, 25), indexing="ij")
    ijk = np.c_[np.full(j.size, 30), j.ravel(), k.ravel()]
    lo, hi = ijk_to_boxes(np.vstack([ijk, ijk[:10]]), 0.1)  # duplicates are fine
    assert len(lo) == 1
    np.testing.assert_allclose(lo[0], [3.0, -2.0, 0.0])
    np.testing.assert_allclose(hi[0], [3.1, 2.0, 2.5])


def paint(lo_m, hi_m, res, offset, size):
    """Dense grid of the voxels the boxes cover (indices shifted by ``offset``)."""
    lo = np.round(lo_m / res).astype(int) + offset
    hi = np.round(hi_m / res).astype(int) + offset
    return rebuild(lo, hi, (size,) * 3)


def test_incremental_blocks_match_a_full_merge_and_select_near_the_vehicle():
    rng = np.random.default_rng(1)
    first = rng.integers(-40, 40, (3000, 3))
    bb = BlockBoxes(0.1, block_voxels=16)
    bb.update(bb.blocks_of(first), first)
    # change one region: its voxels go, new ones come
    region = np.all((first >= 0) & (first < 16), axis=1)
    added = rng.integers(0, 16, (200, 3))
    now = np.unique(np.vstack([first[~region], added]), axis=0)
    changed = np.unique(np.vstack([bb.blocks_of(first[region]), bb.blocks_of(added)]), axis=0)
    changed_set = {tuple(b) for b in changed.tolist()}
    in_changed = np.array([tuple(b) in changed_set for b in (now // 16).tolist()])
    bb.update(changed, now[in_changed])
    lo, hi = bb.boxes()
    expected = np.zeros((96,) * 3, dtype=np.int64)
    expected[tuple((now + 48).T)] = 1
    np.testing.assert_array_equal(paint(lo, hi, 0.1, 48, 96), expected)  # exact, no overlap
    near_lo, _ = bb.boxes(centre_W=[0.8, 0.8, 0.8], radius_m=1.0)
    assert 0 < len(near_lo) < len(lo)
    assert np.all(near_lo > -1.6 - 1e-9) and np.all(near_lo < 3.2 + 1e-9)


def test_bad_voxel_indices_are_refused():
    with pytest.raises(ValueError, match=r"\(M, 3\) integer"):
        ijk_to_boxes(np.zeros((4, 3)), 0.1)
    with pytest.raises(ValueError, match="resolution_m"):
        ijk_to_boxes(np.zeros((4, 3), dtype=int), 0.0)
    with pytest.raises(ValueError, match="block_voxels"):
        BlockBoxes(0.1, 0)
