"""DepthFrame: one frame type for every sensor, back-projection, validation."""

from __future__ import annotations

import numpy as np
import pytest

from outcrop.perception.frame import SENSORS, DepthFrame, Intrinsics, radial_to_depth, sensor_model


def test_back_projection_inverts_the_pinhole_projection():
    intr = Intrinsics(640, 480, 585.0, 585.0, 320.0, 240.0)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 3.0, (480, 640)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = 0.0  # holes
    depth[0, 0] = np.nan
    frame = DepthFrame(depth, intr, np.eye(4), 0.0, "kinect")
    pts = frame.points_C()
    assert len(pts) == int(np.sum(np.isfinite(depth) & (depth > 0)))
    u = pts[:, 0] / pts[:, 2] * intr.fx + intr.cx
    v = pts[:, 1] / pts[:, 2] * intr.fy + intr.cy
    mask = frame.valid_mask()
    vv, uu = np.nonzero(mask)
    np.testing.assert_allclose(u, uu, atol=1e-6)
    np.testing.assert_allclose(v, vv, atol=1e-6)
    np.testing.assert_allclose(pts[:, 2], depth[mask], rtol=1e-6)


def test_points_move_with_the_pose_and_ranges_clip():
    intr = Intrinsics.from_fov(8, 8, 15.0, 15.0)
    pose = np.eye(4)
    pose[:3, :3] = [[0, 0, 1], [-1, 0, 0], [0, -1, 0]]  # optical z = world x (looking east)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    depth = np.full((8, 8), 2.0, np.float32)
    depth[0, 0] = 6.0
    frame = DepthFrame(depth, intr, pose, 1.5, "teraranger-evo-64px")
    pts = frame.points_W(max_range_m=5.0)
    assert len(pts) == 63
    np.testing.assert_allclose(pts[:, 0], 3.0)
    np.testing.assert_allclose(frame.origin_W, [1, 2, 3])


def test_radial_distance_becomes_depth_along_the_axis():
    intr = sensor_model("terabee-3dcam").intrinsics
    rng = np.random.default_rng(1)
    r = rng.uniform(0.5, 4, (intr.height, intr.width))
    z = radial_to_depth(r, intr)
    pts = intr.rays_C() * z[..., None]
    np.testing.assert_allclose(np.linalg.norm(pts, axis=-1), r, rtol=1e-6)
    with pytest.raises(ValueError, match=r"shape \(60, 80\)"):
        radial_to_depth(np.ones((8, 8)), intr)


def test_sensor_models_match_their_datasheets():
    evo = SENSORS["teraranger-evo-64px"].intrinsics
    assert (evo.width, evo.height) == (8, 8)
    # the outer pixel edges span 15 degrees
    assert np.degrees(2 * np.arctan(evo.width / 2 / evo.fx)) == pytest.approx(15.0)
    rs = SENSORS["realsense-d435"].intrinsics
    assert (rs.width, rs.height) == (848, 480)
    assert np.degrees(2 * np.arctan(rs.width / 2 / rs.fx)) == pytest.approx(87.0)
    assert SENSORS["teraranger-evo-60m"].intrinsics.width == 1


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"depth_m": np.ones((4, 4), np.float32)}, r"shape \(8, 8\)"),
     ({"depth_m": np.ones((8, 8), np.uint16)}, "floating point"),
     ({"depth_m": -np.ones((8, 8), np.float32)}, "negative"),
     ({"cam2world": np.diag([1.0, 1, -1, 1])}, "rotation"),
     ({"cam2world": np.eye(3)}, r"\(4, 4\)"),
     ({"timestamp_s": float("nan")}, "timestamp")],
)  # fmt: skip
def test_bad_frames_are_refused(kwargs, match):
    args = {"depth_m": np.ones((8, 8), np.float32),
            "intrinsics": Intrinsics.from_fov(8, 8, 15, 15), "cam2world": np.eye(4),
            "timestamp_s": 0.0, "sensor": "x"} | kwargs  # fmt: skip
    with pytest.raises(ValueError, match=match):
        DepthFrame(**args)
