"""Tests of outcrop.mapping.occupancy: analytic scenes, fast vs plain OctoMap, files, crop,
config."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from outcrop.flight.bench.fusion_frames import backproject, room_sequence
from outcrop.mapping import packed_keys as pk
from outcrop.mapping.occupancy import OccupancyMap
from outcrop.mapping.occupancy_compare import occupied_iou
from outcrop.mapping.occupancy_types import (
    MapFileError,
    MappingConfig,
    Occupancy,
    coords_to_keys,
    keys_to_coords,
)

RES = 0.1


def _pinhole_rays(width: int, height: int, f: float) -> np.ndarray:
    """Unit-depth ray directions of a camera at the origin looking along world +x."""
    u, v = np.meshgrid(np.arange(width) - (width - 1) / 2, np.arange(height) - (height - 1) / 2)
    # optical (x right, y down, z forward) -> world ENU (x forward, y left, z up)
    return np.stack([np.ones(u.size), -u.ravel() / f, -v.ravel() / f], axis=1)


def _wall_points(x_m: float = 3.0) -> np.ndarray:
    d = _pinhole_rays(160, 120, 146.0)
    return d * x_m  # depth = x for a wall x = const


@pytest.fixture
def cfg() -> MappingConfig:
    return MappingConfig(resolution_m=RES, max_range_m=5.0)


@pytest.fixture
def wall_map(cfg: MappingConfig) -> OccupancyMap:
    m = OccupancyMap(cfg)
    m.insert_points(_wall_points(), np.zeros(3))
    return m


# ------------------------------------------------------------------ analytic scenes


def test_wall_is_occupied_within_one_voxel_of_x3(wall_map: OccupancyMap) -> None:
    centres = keys_to_coords(wall_map.occupied_keys(), RES)
    assert centres.shape[0] > 500
    assert np.all(np.abs(centres[:, 0] - 3.0) <= RES)
    c, s = wall_map.occupied_voxels()
    assert c.shape[0] > 0 and np.all(np.abs(c[:, 0] - 3.0) <= RES + s / 2)


def test_wall_between_is_free_behind_is_unknown(wall_map: OccupancyMap) -> None:
    rng = np.random.default_rng(0)
    d = _pinhole_rays(160, 120, 146.0)[rng.choice(160 * 120, 400, replace=False)]
    s = rng.uniform(0.3, 2.8, (400, 1))  # strictly between origin and wall, x in [0.3, 2.8]
    assert np.all(wall_map.query(d * s) == Occupancy.FREE)
    behind = d * rng.uniform(3.3, 4.5, (400, 1))
    assert np.all(wall_map.query(behind) == Occupancy.UNKNOWN)
    axis = np.array([[1.0, 0.0, 0.0], [2.5, 0.0, 0.0], [3.05, 0.0, 0.0], [4.0, 0.0, 0.0]])
    assert wall_map.query(axis).tolist() == [
        Occupancy.FREE, Occupancy.FREE, Occupancy.OCCUPIED, Occupancy.UNKNOWN,
    ]


def test_sphere_of_radius_r_is_hit_at_r_plus_minus_one_voxel(cfg: MappingConfig) -> None:
    rng = np.random.default_rng(1)
    centre, r = np.array([0.3, -0.2, 0.1]), 2.0
    dirs = rng.normal(size=(20000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    m = OccupancyMap(cfg)
    m.insert_points(centre + r * dirs, centre)
    dist = np.linalg.norm(keys_to_coords(m.occupied_keys(), RES) - centre, axis=1)
    assert dist.size > 1000
    assert np.all(np.abs(dist - r) <= RES)
    inside = centre + 0.5 * r * dirs[:200]
    assert np.all(m.query(inside) == Occupancy.FREE)


def test_beams_beyond_max_range_give_free_space_only() -> None:
    m = OccupancyMap(MappingConfig(resolution_m=RES, max_range_m=2.0))
    rep = m.insert_points(_wall_points(3.0), np.zeros(3))
    assert rep.n_occupied_updates == 0 and m.occupied_keys().shape[0] == 0
    assert m.query(np.array([[1.5, 0.0, 0.0]]))[0] == Occupancy.FREE
    assert m.query(np.array([[2.5, 0.0, 0.0]]))[0] == Occupancy.UNKNOWN


def test_never_observed_space_is_unknown(cfg: MappingConfig, wall_map: OccupancyMap) -> None:
    empty = OccupancyMap(cfg)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-50, 50, (1000, 3))
    assert np.all(empty.query(pts) == Occupancy.UNKNOWN)
    far = np.array([[-20.0, 5.0, 1.0], [np.nan, 0.0, 0.0], [1e9, 0.0, 0.0]])
    assert np.all(wall_map.query(far) == Occupancy.UNKNOWN)


def test_eight_by_eight_frame(cfg: MappingConfig) -> None:
    rays = _pinhole_rays(8, 8, 4 / math.tan(math.radians(7.5)))
    m = OccupancyMap(cfg)
    rep = m.insert_points(rays * 2.0, np.zeros(3))
    assert rep.n_points == 64 and rep.n_occupied_updates == m.occupied_keys().shape[0] > 0
    assert m.query(np.array([[1.0, 0.0, 0.0]]))[0] == Occupancy.FREE


# ------------------------------------------------------------------ fast vs plain


def test_fast_agrees_with_plain_on_a_seeded_sequence(cfg: MappingConfig) -> None:
    frames = room_sequence(5, 160, 120, seed=3)
    fast, plain = OccupancyMap(cfg), OccupancyMap(cfg)
    for pts, origin in frames:
        fast.insert_points(pts, origin)
        plain.insert_points_plain(pts, origin)
    assert fast.occupied_keys().shape[0] > 1000
    assert occupied_iou(fast, plain) >= 0.98
    # the ray-to-voxel-centre variant agrees too
    centre = OccupancyMap(replace(cfg, ray_to_voxel_centre=True))
    for pts, origin in frames:
        centre.insert_points(pts, origin)
    assert occupied_iou(centre, plain) >= 0.98


def test_index_mirrors_the_octree_exactly(cfg: MappingConfig) -> None:
    m = OccupancyMap(cfg)
    for pts, origin in room_sequence(4, 64, 48, seed=4):
        m.insert_points(pts, origin)
    assert m._index_mismatches(sample=3000) == 0
    m.prune()
    assert m._index_mismatches(sample=3000) == 0


def test_deferred_octree_writes_match_writing_every_scan(cfg: MappingConfig) -> None:
    frames = room_sequence(4, 64, 48, seed=9)
    lazy = OccupancyMap(cfg)
    eager = OccupancyMap(replace(cfg, sync_octree_every_scan=True))
    for pts, origin in frames:
        a, b = lazy.insert_points(pts, origin), eager.insert_points(pts, origin)
        assert np.array_equal(a.changed.keys, b.changed.keys)
    assert lazy._index.n_dirty > 0 and eager._index.n_dirty == 0
    assert np.array_equal(lazy.occupied_keys(), eager.occupied_keys())
    lazy.sync_octree()
    assert lazy._index.n_dirty == 0
    assert lazy.stats().n_occupied_leaves == eager.stats().n_occupied_leaves
    assert lazy._index_mismatches(sample=3000) == 0
    assert eager._index_mismatches(sample=3000) == 0
    c1, s1 = lazy.occupied_voxels()
    c2, s2 = eager.occupied_voxels()
    assert np.array_equal(c1, c2) and np.array_equal(s1, s2)


def test_changed_region_is_exact_and_goes_quiet(cfg: MappingConfig) -> None:
    m = OccupancyMap(cfg)
    pts = _wall_points()
    first = m.insert_points(pts, np.zeros(3))
    ch = first.changed
    assert ch.exact and not ch.is_empty
    # first sight of every voxel is a change: all updated voxels are reported
    assert ch.keys.shape[0] == first.n_occupied_updates + first.n_free_updates
    assert np.all(ch.keys >= ch.key_min) and np.all(ch.keys <= ch.key_max)
    blocks = {tuple(b) for b in ch.blocks.tolist()}
    assert {tuple(k) for k in (ch.keys // ch.block_voxels).tolist()} == blocks
    lo, hi = ch.block_boxes_W()
    assert np.all(ch.box_min_W >= lo.min(axis=0)) and np.all(ch.box_max_W <= hi.max(axis=0))
    reports = [m.insert_points(pts, np.zeros(3)) for _ in range(8)]
    assert reports[-1].changed.is_empty
    assert reports[-1].n_skipped_updates == first.n_occupied_updates + first.n_free_updates
    assert reports[-1].n_free_updates == reports[-1].n_occupied_updates == 0


def test_plain_insertion_reports_a_conservative_region(cfg: MappingConfig) -> None:
    m = OccupancyMap(cfg)
    rep = m.insert_points_plain(_wall_points(), np.zeros(3))
    assert not rep.changed.exact
    keys = m.occupied_keys()
    assert np.all(keys >= rep.changed.key_min) and np.all(keys <= rep.changed.key_max)


def test_dedup_plain_variant_keeps_the_occupied_voxels(cfg: MappingConfig) -> None:
    a, b = OccupancyMap(cfg), OccupancyMap(cfg)
    a.insert_points_plain(_wall_points(), np.zeros(3))
    rep = b.insert_points_plain(_wall_points(), np.zeros(3), dedup_endpoints=True,
                                lazy_eval=True)
    assert rep.n_rays < rep.n_points
    assert occupied_iou(a, b) == 1.0


# ------------------------------------------------------------------ keys


def test_keys_and_coordinates_round_trip() -> None:
    rng = np.random.default_rng(5)
    pts = rng.uniform(-100, 100, (1000, 3))
    keys = coords_to_keys(pts, RES)
    assert np.all(np.abs(keys_to_coords(keys, RES) - pts) <= RES / 2 + 1e-6)
    assert np.array_equal(coords_to_keys(keys_to_coords(keys, RES), RES), keys)
    with pytest.raises(ValueError, match="outside the key range"):
        coords_to_keys(np.array([[1e6, 0.0, 0.0]]), RES)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        keys_to_coords(np.zeros((3, 2)), RES)


# ------------------------------------------------------------------ files


def test_real_map_loads(shared_data: Path) -> None:
    m = OccupancyMap.load(shared_data / "octomaps" / "fr_078_tidyup.bt")
    assert m.resolution_m == pytest.approx(0.05)
    st = m.stats()
    assert st.n_occupied_leaves == 234_303
    lo, hi = m.bounds_W()
    np.testing.assert_allclose(lo, [-10.45, -8.35, -1.3], atol=0.06)
    np.testing.assert_allclose(hi, [2.35, 5.65, 3.4], atol=0.06)
    assert m._index_mismatches(sample=500) == 0  # pruned leaves answered through the index
    c, s = m.occupied_voxels()
    assert c.shape[0] == 234_303 and np.all(s >= 0.05 - 1e-9)
    assert m.occupied_keys().shape[0] == int(np.round(np.sum((s / 0.05) ** 3)))


def test_save_load_round_trip_keeps_every_occupied_voxel(
    wall_map: OccupancyMap, tmp_path: Path
) -> None:
    keys = wall_map.occupied_keys()
    wall_map.save(tmp_path / "wall.bt")
    # OctoMap's binary format, as octovis reads it
    assert (tmp_path / "wall.bt").read_bytes().startswith(b"# Octomap OcTree binary file")
    assert np.array_equal(wall_map.occupied_keys(), keys)  # saving leaves the map alone
    assert wall_map._index_mismatches() == 0
    back = OccupancyMap.load(tmp_path / "wall.bt", wall_map.config)
    assert np.array_equal(back.occupied_keys(), keys)
    rng = np.random.default_rng(6)
    probe = rng.uniform([-1, -2, -2], [5, 2, 2], (2000, 3))
    assert np.array_equal(back.query(probe), wall_map.query(probe))
    wall_map.save(tmp_path / "wall.ot")  # full log-odds
    full = OccupancyMap.load(tmp_path / "wall.ot")
    assert np.array_equal(full.occupied_keys(), keys)
    assert full._index_mismatches() == 0


def test_loaded_map_takes_further_scans(wall_map: OccupancyMap, tmp_path: Path) -> None:
    wall_map.save(tmp_path / "w.bt")
    m = OccupancyMap.load(tmp_path / "w.bt")
    m.insert_points(_wall_points(3.5) + [0.0, 0.3, 0.0], np.array([0.0, 0.3, 0.0]))
    assert m._index_mismatches(sample=3000) == 0


def test_file_errors(tmp_path: Path, cfg: MappingConfig) -> None:
    with pytest.raises(FileNotFoundError, match="no map file"):
        OccupancyMap.load(tmp_path / "missing.bt")
    bad = tmp_path / "bad.bt"
    bad.write_bytes(b"not an octomap")
    with pytest.raises(MapFileError, match="not a readable OctoMap"):
        OccupancyMap.load(bad)
    with pytest.raises(ValueError, match=r"\.bt or \.ot"):
        OccupancyMap(cfg).save(tmp_path / "map.png")
    m = OccupancyMap(cfg)
    m.insert_points(_wall_points(), np.zeros(3))
    m.save(tmp_path / "m.bt")
    with pytest.raises(ValueError, match="resolution"):
        OccupancyMap.load(tmp_path / "m.bt", replace(cfg, resolution_m=0.2))


# ------------------------------------------------------------------ crop, prune, memory


def test_crop_drops_voxels_outside_the_box(wall_map: OccupancyMap) -> None:
    before = wall_map.occupied_keys()
    centre, h = np.array([2.0, 0.5, 0.0]), 1.2
    rep = wall_map.crop(centre, h)
    assert rep.n_leaves_after < rep.n_leaves_before
    outside = ~np.all(np.abs(keys_to_coords(before, RES) - centre) <= h, axis=1)
    assert {tuple(b) for b in (before[outside] // 8).tolist()} == {
        tuple(b) for b in rep.forgotten_occupied_blocks.tolist()}
    inside = np.all(np.abs(keys_to_coords(before, RES) - centre) <= h, axis=1)
    assert np.array_equal(wall_map.occupied_keys(), before[inside])
    assert wall_map.query(np.array([[1.0, -1.5, 0.0]]))[0] == Occupancy.UNKNOWN
    assert wall_map.query(np.array([[1.5, 0.5, 0.0]]))[0] == Occupancy.FREE
    assert wall_map._index_mismatches() == 0


def test_crop_splits_pruned_leaves_of_a_real_map(shared_data: Path) -> None:
    m = OccupancyMap.load(shared_data / "octomaps" / "fr_078_tidyup.bt")
    centre, h = np.array([-4.0, -1.0, 1.0]), 1.5
    rng = np.random.default_rng(7)
    probe = centre + rng.uniform(-h + 0.03, h - 0.03, (3000, 3))
    states = m.query(probe)
    before = m.occupied_keys()
    m.crop(centre, h)
    inside = np.all(np.abs(keys_to_coords(before, 0.05) - centre) <= h, axis=1)
    assert np.array_equal(m.occupied_keys(), before[inside])
    assert np.array_equal(m.query(probe), states)
    lo, hi = m.bounds_W()  # voxels whose centre is in the cube: half a voxel more
    assert np.all(lo >= centre - h - 0.025 - 1e-6) and np.all(hi <= centre + h + 0.025 + 1e-6)


def test_keep_region_bounds_the_map() -> None:
    cfg = MappingConfig(resolution_m=0.2, max_range_m=3.0, keep_half_size_m=4.0,
                        recrop_distance_m=1.0)
    m = OccupancyMap(cfg)
    d = _pinhole_rays(32, 24, 29.0)
    for x in np.arange(0.0, 30.0, 2.5):  # fly 30 m along x past walls 2.5 m ahead
        origin = np.array([x, 0.0, 0.0])
        before = m.occupied_keys()
        rep = m.insert_points(origin + d * 2.5, origin)
        assert rep.cropped
        # blocks of occupied voxels the crop forgot are reported as changed
        gone = before[~np.isin(pk.pack_keys(before), pk.pack_keys(m.occupied_keys()))]
        gone_blocks = {tuple(b) for b in (gone // cfg.change_block_voxels).tolist()}
        assert gone_blocks <= {tuple(b) for b in rep.changed.blocks.tolist()}
        lo, hi = m.bounds_W()  # voxels whose centre is in the cube: half a voxel more
        assert np.all(lo >= origin - 4.1 - 1e-6) and np.all(hi <= origin + 4.1 + 1e-6)
    assert m.occupied_keys().shape[0] > 0


def test_prune_keeps_states_and_shrinks_the_tree(cfg: MappingConfig) -> None:
    m = OccupancyMap(cfg)
    for _ in range(6):  # clamp the free space so that siblings become equal
        m.insert_points(_wall_points(), np.zeros(3))
    rng = np.random.default_rng(8)
    probe = rng.uniform([-1, -2, -2], [5, 2, 2], (3000, 3))
    states, keys, n_before = m.query(probe), m.occupied_keys(), m.stats().n_leaves
    assert m.prune() > 0
    st = m.stats()
    assert st.n_leaves < n_before and st.index_entries == st.n_leaves
    assert np.array_equal(m.query(probe), states)
    assert np.array_equal(m.occupied_keys(), keys)
    assert st.memory_bytes == st.octree_bytes + st.index_bytes + st.scratch_bytes > 0


# ------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"resolution_m": 0.0}, "resolution_m"),
        ({"resolution_m": "0.1"}, "resolution_m must be a number"),
        ({"max_range_m": -1.0}, "max_range_m"),
        ({"max_range_m": float("nan")}, "max_range_m must be a number"),
        ({"prob_hit": 0.5}, "prob_hit"),
        ({"prob_miss": 0.6}, "prob_miss"),
        ({"clamping_min": 0.6}, "clamping_min < occupancy_threshold"),
        ({"clamping_max": 1.0}, "clamping_max < 1"),
        ({"occupancy_threshold": 0.05}, "clamping_min < occupancy_threshold"),
        ({"keep_half_size_m": 2.0}, "must be >= max_range_m"),
        ({"keep_half_size_m": -1.0}, "keep_half_size_m must be a finite number"),
        ({"keep_half_size_m": 10.0, "recrop_distance_m": 20.0}, "recrop_distance_m"),
        ({"change_block_voxels": 6}, "power of two"),
        ({"change_block_voxels": True}, "power of two"),
        ({"ray_to_voxel_centre": 1}, "must be a bool"),
        ({"sync_octree_every_scan": "yes"}, "sync_octree_every_scan must be a bool"),
    ],
)
def test_config_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        MappingConfig(**kwargs)  # type: ignore[arg-type]


def test_unlimited_range_is_accepted() -> None:
    m = OccupancyMap(MappingConfig(max_range_m=math.inf))
    m.insert_points(_wall_points(8.0), np.zeros(3))
    assert m.occupied_keys().shape[0] > 0


def test_input_validation(wall_map: OccupancyMap) -> None:
    with pytest.raises(ValueError, match=r"points_W must have shape \(N, 3\), got \(5,\)"):
        wall_map.insert_points(np.zeros(5), np.zeros(3))
    with pytest.raises(ValueError, match=r"origin_W must have shape \(3,\)"):
        wall_map.insert_points(np.zeros((5, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="origin_W must be finite"):
        wall_map.insert_points(np.zeros((5, 3)), np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="outside the map"):
        wall_map.insert_points(np.zeros((5, 3)), np.array([1e5, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"points_W must have shape"):
        wall_map.query(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="half_size_m"):
        wall_map.crop(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="MappingConfig"):
        OccupancyMap({"resolution_m": 0.1})  # type: ignore[arg-type]
    rep = wall_map.insert_points(np.array([[np.nan, 0, 0], [2.0, 0.0, 0.0]]), np.zeros(3))
    assert rep.n_ignored == 1 and rep.n_points == 2


def test_backproject_helper() -> None:
    depth = np.full((4, 6), 2.0)
    depth[0, 0] = 0.0
    pose = np.eye(4)
    pts = backproject(depth, 10.0, 10.0, 2.5, 1.5, pose)
    assert pts.shape == (23, 3) and np.allclose(pts[:, 2], 2.0)
    with pytest.raises(ValueError, match=r"cam2world must have shape \(4, 4\)"):
        backproject(depth, 10.0, 10.0, 2.5, 1.5, np.eye(3))
