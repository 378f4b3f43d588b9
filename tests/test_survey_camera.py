"""The survey camera: optics to field of view and GSD, the camera file's strictness, and the
camera's axes and look angles."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from outcrop.planning.survey_camera import DEFAULT_CAMERA, Camera, CameraError, load_camera
from outcrop.planning.survey_types import Face, SurveyPhotos, camera_axes, look_angles


def test_the_default_camera_is_a_one_inch_20_mp_camera() -> None:
    c = DEFAULT_CAMERA
    assert (c.width_px, c.height_px) == (5472, 3648)
    assert c.fov_h_deg == pytest.approx(73.74, abs=0.01) and c.fov_v_deg == pytest.approx(
        53.13, abs=0.01
    )
    assert c.focal_px == pytest.approx(3648.0)  # 8.8 mm over 13.2 mm / 5472 px pixels
    assert c.gsd_m(36.48) == pytest.approx(0.01) and c.standoff_for_gsd_m(0.002) == pytest.approx(
        7.296
    )
    assert c.gsd_m(10.0, 60.0) == pytest.approx(2 * c.gsd_m(10.0))  # stretched by 1 / cos
    w, h = c.footprint_m(5.0)
    assert w == pytest.approx(5.0 * 13.2 / 8.8) and h == pytest.approx(5.0)


def test_camera_files_give_optics_or_a_field_of_view(tmp_path: Path) -> None:
    optics = tmp_path / "cam.yaml"
    optics.write_text("image_px: [4000, 3000]\nfocal_mm: 10\nsensor_mm: [10, 7.5]\n")
    c = load_camera(optics)
    assert c.focal_px == pytest.approx(4000.0) and (c.gimbal_min_deg, c.gimbal_max_deg) == (-90, 30)
    fov = tmp_path / "cam.json"
    fov.write_text('{"image_px": [100, 50], "fov_deg": [90, 53.13], "gimbal_pitch_deg": [-60, 20]}')
    c = load_camera(fov)
    assert c.focal_px == pytest.approx(50.0) and c.gimbal_min_deg == -60


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "image_px: [4000, 3000]\nfocal_mm: 10\nsensor_mm: [10, 7.5]\nlens: x\n",
            "unknown key 'lens'",
        ),
        ("focal_mm: 10\nsensor_mm: [10, 7.5]\n", "missing key 'image_px'"),
        ("image_px: [4000, 3000]\n", "give either focal_mm and sensor_mm, or fov_deg"),
        ("image_px: [4000, 3000]\nfocal_mm: 10\n", "focal_mm and sensor_mm go together"),
        ("image_px: [4000.5, 3000]\nfov_deg: [60, 40]\n", "image_px: expected two integers"),
        ("image_px: [4000, 3000]\nfov_deg: [200, 40]\n", "fov_h_deg: expected a field of view"),
        ("image_px: [4000, 3000]\nfov_deg: [60, 40]\ngimbal_pitch_deg: [30, -90]\n", "min < max"),
        (
            "image_px: [4000, 3000]\nfocal_mm: -1\nsensor_mm: [10, 7.5]\n",
            "focal_mm: expected millimetres",
        ),
        ("image_px: [4000, 3000]\nimage_px: [1, 1]\nfov_deg: [60, 40]\n", "image_px"),
    ],
)
def test_bad_camera_files_are_one_line_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    with pytest.raises(CameraError) as info:
        load_camera(path)
    assert (
        message in str(info.value) and "\n" not in str(info.value) and str(path) in str(info.value)
    )
    other = tmp_path / "cam.txt"
    other.write_text(text)
    with pytest.raises(CameraError, match="is .yaml, .yml or .json"):
        load_camera(other)


def test_camera_axes_look_where_the_angles_say() -> None:
    rng = np.random.default_rng(5)
    for _ in range(100):
        yaw, pitch = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5)
        axes = camera_axes(yaw, pitch)
        np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-12)
        assert np.linalg.det(axes) == pytest.approx(1.0) and axes[2, 0] == 0.0  # no roll
        assert np.allclose(look_angles(axes[:, 2]), (yaw, pitch))
        photos = SurveyPhotos(
            np.zeros((1, 3)), np.array([yaw]), np.array([pitch]), np.zeros(1, np.int64)
        )
        np.testing.assert_allclose(photos.directions_W[0], axes[:, 2], atol=1e-12)
    level_east = camera_axes(0.0, 0.0)  # image right is south, image down is down
    np.testing.assert_allclose(level_east, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)
    assert look_angles([0, 0, -1]) == (0.0, pytest.approx(-math.pi / 2))


def test_a_face_knows_its_normals_and_area() -> None:
    face = Face.from_mesh(
        [[0, 0, 0], [0, 2, 0], [0, 0, 3], [0, 2, 3], [0, 2, 3]], [[0, 1, 2], [1, 3, 2], [3, 4, 3]]
    )  # the last one degenerate
    assert len(face.triangles) == 2 and face.area_m2 == pytest.approx(6.0)
    np.testing.assert_allclose(face.normals_W, [[1, 0, 0], [1, 0, 0]])
    np.testing.assert_allclose(face.flipped().normals_W, [[-1, 0, 0], [-1, 0, 0]])
    assert Camera(10, 10, 60.0, 60.0).focal_px == pytest.approx(5 / math.tan(math.radians(30)))
