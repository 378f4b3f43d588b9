"""Synthetic depth rendered from scenes: geometry, sensor models, seeded noise."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENES

from outcrop.perception.frame import sensor_model
from outcrop.perception.synthetic import NoiseConfig, SyntheticDepthCamera, look_at
from outcrop.planning.scene import load_scene, scene_from_dict
from outcrop.planning.tessellate import scene_triangles

NO_NOISE = NoiseConfig(kind="none")


def wall_scene(x=3.0):
    return scene_from_dict({
        "bounds": {"min": [-10, -20, -10], "max": [20, 20, 20]}, "start": [0, 0, 0],
        "goal": [1, 0, 0],
        "obstacles": [{"type": "box", "center": [x + 0.5, 0, 0], "size": [1, 40, 40]}],
    })  # fmt: skip


def camera(scene, sensor="realsense-d435", noise=NO_NOISE, seed=0):
    v, t = scene_triangles(scene)
    return SyntheticDepthCamera(v, t, sensor_model(sensor), noise, seed)


def test_a_wall_at_x3_is_seen_at_x3():
    frame = camera(wall_scene()).render(look_at([0, 0, 0], [1, 0, 0]))
    pts = frame.points_W()
    assert len(pts) == frame.depth_m.size  # the wall fills the view
    np.testing.assert_allclose(pts[:, 0], 3.0, atol=1e-5)
    assert frame.depth_m[240, 424] == pytest.approx(3.0, abs=1e-5)


def test_the_top_of_the_image_looks_up():
    frame = camera(wall_scene()).render(look_at([0, 0, 0], [1, 0, 0]))
    rays = frame.intrinsics.rays_C()
    top = (frame.cam2world[:3, :3] @ rays[0, 424])[2]
    bottom = (frame.cam2world[:3, :3] @ rays[-1, 424])[2]
    assert top > 0 > bottom


def test_a_sphere_of_radius_r_is_hit_at_r():
    scene = scene_from_dict({
        "bounds": {"min": [-10, -10, -10], "max": [10, 10, 10]}, "start": [-5, 0, 0],
        "goal": [5, 5, 5], "obstacles": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.5}],
    })  # fmt: skip
    frame = camera(scene).render(look_at([-5, 0, 0], [0, 0, 0]))
    r = np.linalg.norm(frame.points_W(), axis=1)
    assert len(r) > 1000
    np.testing.assert_allclose(r, 1.5, atol=0.01)


def test_every_bundled_scene_tessellates_onto_its_true_surface():
    for path in sorted(SCENES.glob("*.json")):
        scene = load_scene(path)
        verts, tris = scene_triangles(scene)
        assert tris.max() < len(verts)
        assert np.abs(scene.geometry.signed_distance(verts)).max() < 1e-6, path.name


def test_evo64px_sees_8x8_within_its_5m_range():
    near = camera(wall_scene(4.0), "teraranger-evo-64px").render(look_at([0, 0, 0], [1, 0, 0]))
    assert near.depth_m.shape == (8, 8) and np.all(near.depth_m > 0)
    far = camera(wall_scene(6.0), "teraranger-evo-64px").render(look_at([0, 0, 0], [1, 0, 0]))
    assert np.all(far.depth_m == 0)  # beyond 5 m: no reading


def test_tof_noise_is_on_the_distance_along_the_ray():
    cam = camera(wall_scene(3.0), "terabee-3dcam", NoiseConfig(kind="tof", dropout_prob=0.0), 1)
    pose = look_at([0, 0, 0], [1, 0, 0])
    true_range = cam.true_depth(pose) * np.linalg.norm(cam.sensor.intrinsics.rays_C(), axis=-1)
    frame = cam.render(pose)
    err = frame.depth_m * np.linalg.norm(frame.intrinsics.rays_C(), axis=-1) - true_range
    err = err[frame.depth_m > 0]  # the corners lie beyond the 4 m range
    assert len(err) > 2000
    assert np.std(err) == pytest.approx(0.02, rel=0.1)
    assert abs(np.mean(err)) < 0.002


def test_realsense_noise_grows_with_depth_squared_and_is_seeded():
    noise = NoiseConfig(kind="realsense", dropout_prob=0.0, edge_hole_prob=0.0)
    stds = []
    for x in (2.0, 4.0):
        cam = camera(wall_scene(x), noise=noise, seed=3)
        pose = look_at([0, 0, 0], [1, 0, 0])
        stds.append(np.std(cam.render(pose).depth_m - cam.true_depth(pose)))
    assert stds[1] / stds[0] == pytest.approx(4.0, rel=0.1)
    a = camera(wall_scene(), noise=noise, seed=7).render(look_at([0, 0, 0], [1, 0, 0]))
    b = camera(wall_scene(), noise=noise, seed=7).render(look_at([0, 0, 0], [1, 0, 0]))
    c = camera(wall_scene(), noise=noise, seed=8).render(look_at([0, 0, 0], [1, 0, 0]))
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    assert not np.array_equal(a.depth_m, c.depth_m)


def test_realsense_holes_gather_at_depth_edges():
    scene = load_scene(SCENES / "pillars.json")
    noise = NoiseConfig(kind="realsense", dropout_prob=0.0, edge_hole_prob=1.0)
    cam = camera(scene, noise=noise)
    pose = look_at(scene.start_W, scene.goal_W)
    frame = cam.render(pose)
    true = cam.true_depth(pose)
    hit = np.isfinite(true) & (true <= cam.sensor.max_range_m) & (true >= cam.sensor.min_range_m)
    holes = hit & (frame.depth_m == 0)
    jump = np.zeros_like(hit)
    jump[:, 1:] |= np.abs(np.diff(np.where(np.isfinite(true), true, 1e6), axis=1)) > 0.1
    assert holes.sum() > 0
    assert np.mean(jump[holes] | np.roll(jump, -1, axis=1)[holes]) > 0.9


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="kind"):
        NoiseConfig(kind="perlin")
    with pytest.raises(ValueError, match="at least one triangle"):
        SyntheticDepthCamera(np.zeros((3, 3)), np.zeros((0, 3)), sensor_model("realsense-d435"))
    with pytest.raises(ValueError, match="parallel"):
        look_at([0, 0, 0], [0, 0, 5])
    with pytest.raises(ValueError, match="unknown sensor model"):
        sensor_model("kinect")
