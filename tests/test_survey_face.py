"""The survey's face: read from a mesh file, oriented out of the rock, cut to its steep part
or a region; one-line errors for files that cannot be read and cuts that select nothing."""

from __future__ import annotations

import numpy as np
import pytest
from survey_shapes import box, merge, plane, wall, write_ply

from outcrop.planning.survey_face import (
    Region,
    SurveyError,
    load_face,
    orient_mesh,
    select_face,
)
from outcrop.planning.survey_types import Face

WALL = [(-10.0, 0.0), (0.0, 0.0), (0.0, 10.0), (10.0, 10.0)]
"""A section (y, z) [m]: ground at z = 0 for y < 0, a vertical wall at y = 0 facing −y, a
plateau at z = 10 behind it."""
OVERHANG = [(-10.0, 0.0), (0.0, 0.0), (0.0, 6.0), (-3.0, 9.0), (-3.0, 10.0), (10.0, 10.0)]
"""The same with a roof leaning 3 m out over the foot between 6 and 9 m up."""


def _terrain(section=WALL, flip_fraction: float = 0.3):
    """The section swept 20 m along x, 1 m triangles, one connected open surface (a scan of
    a slope), a fraction of its triangles wound the wrong way (seeded)."""
    rng = np.random.default_rng(0)
    xs = np.linspace(0.0, 20.0, 21)
    knots = np.r_[0.0, np.cumsum(np.hypot(*np.diff(np.array(section), axis=0).T))]
    pieces = [np.linspace(a, b, int(np.ceil(b - a - 1e-9)) + 1)
              for a, b in zip(knots[:-1], knots[1:], strict=True)]  # fmt: skip
    ts = np.unique(np.concatenate(pieces))
    yz = np.column_stack([np.interp(ts, knots, [p[k] for p in section]) for k in (0, 1)])
    v = np.array([[x, y, z] for x in xs for y, z in yz])
    n_b = len(ts)
    tris = []
    for i in range(len(xs) - 1):
        for j in range(n_b - 1):
            a, b, c, d = i * n_b + j, (i + 1) * n_b + j, (i + 1) * n_b + j + 1, i * n_b + j + 1
            tris += [[a, b, c], [a, c, d]]  # x̂ × the section's direction: the ground faces up
    t = np.array(tris)
    flipped = rng.random(len(t)) < flip_fraction
    t[flipped] = t[flipped][:, ::-1]
    return v, t, int(flipped.sum())


def test_a_terrain_is_wound_consistently_and_faces_up() -> None:
    v, t, n_flipped = _terrain()
    verts, tris, rule, flipped = orient_mesh(v, t)
    assert rule == "open parts: normals up (terrain)"
    assert flipped in (n_flipped, len(t) - n_flipped)  # one side or the other of the BFS root
    face = Face.from_mesh(verts, tris)
    ground = face.centroids_W[:, 2] < 1e-9
    wall_part = np.abs(face.centroids_W[:, 1]) < 1e-9
    np.testing.assert_allclose(face.normals_W[ground], [[0, 0, 1]] * int(ground.sum()), atol=1e-9)
    np.testing.assert_allclose(face.normals_W[wall_part], [[0, -1, 0]] * int(wall_part.sum()),
                               atol=1e-9)  # fmt: skip


def test_the_steep_part_is_the_face_unless_a_region_says_otherwise() -> None:
    v, t, _ = _terrain()
    selection = select_face(v, t)
    assert selection.face.area_m2 == pytest.approx(20 * 10)  # the wall, 20 m × 10 m
    assert np.allclose(selection.face.normals_W, [0, -1, 0])
    assert selection.mesh_area_m2 == pytest.approx(20 * (10 + 10 + 10))
    region = select_face(v, t, Region.parse("0,-5,-1,20,5,1"))  # ground and the wall's foot
    assert region.face.area_m2 == pytest.approx(20 * 5 + 20 * 1, rel=0.05)
    both = select_face(v, t, Region.parse("0,-5,-1,20,5,1"), min_slope_deg=60.0)
    assert both.face.area_m2 == pytest.approx(20 * 1, rel=0.1)


def test_a_closed_rock_faces_outward_whatever_its_winding() -> None:
    v, t = box([0, 0, 0], [2, 3, 4])
    for winding in (t, t[:, ::-1]):
        verts, tris, rule, _ = orient_mesh(v, winding)
        assert rule == "closed parts: outward"
        face = Face.from_mesh(verts, tris)
        outward = np.einsum("ij,ij->i", face.normals_W, face.centroids_W - [1, 1.5, 2])
        assert np.all(outward > 0)


def test_a_wall_alone_keeps_its_winding_and_can_be_flipped() -> None:
    v, t = wall(0.0, 10.0, 0.0, 5.0)
    kept = select_face(v, t)
    assert "the file's winding" in kept.orientation
    assert np.allclose(kept.face.normals_W, [0, -1, 0])
    turned = select_face(v, t, flip=True)
    assert np.allclose(turned.face.normals_W, [0, 1, 0]) and "flipped" in turned.orientation


def test_an_overhang_is_steep_and_faces_down() -> None:
    v, t, _ = _terrain(OVERHANG)
    roof = select_face(v, t, min_slope_deg=120.0).face  # 135° from straight up
    assert roof.area_m2 == pytest.approx(20 * np.hypot(3, 3), rel=1e-6)
    np.testing.assert_allclose(roof.normals_W, [[0, -0.5**0.5, -0.5**0.5]] * len(roof.normals_W),
                               atol=1e-9)  # fmt: skip
    with pytest.raises(SurveyError, match="steeper than 140°"):
        select_face(v, t, min_slope_deg=140.0)


def test_the_largest_steep_part_is_kept_and_the_rest_reported() -> None:
    verts, tris = merge(wall(0.0, 20.0, 0.0, 10.0), wall(40.0, 45.0, 0.0, 4.0))
    selection = select_face(verts, tris)
    assert selection.face.area_m2 == pytest.approx(200.0)
    assert selection.parts_left_out == 1 and selection.left_out_area_m2 == pytest.approx(20.0)
    both = select_face(verts, tris, Region.parse("-1,-1,-1,50,1,11"))
    assert both.face.area_m2 == pytest.approx(220.0) and both.parts_left_out == 0


def test_an_stl_soup_is_welded_before_it_is_oriented() -> None:
    v, t, _ = _terrain()
    soup = v[t].reshape(-1, 3)  # every triangle's corners apart, as an STL stores them
    verts, tris, rule, _ = orient_mesh(soup, np.arange(len(soup)).reshape(-1, 3))
    assert len(verts) == len(v) and rule == "open parts: normals up (terrain)"


def test_a_region_or_slope_that_selects_nothing_is_one_line() -> None:
    v, t, _ = _terrain()
    with pytest.raises(
        SurveyError,
        match=r"no surface of the mesh is in the region 100,.* "
        r"\(the mesh spans x 0\.0\.\.20\.0, y -10\.0\.\.10\.0, z 0\.0\.\.10\.0",
    ):
        select_face(v, t, Region.parse("100,100,100,110,110,110"))
    ground = plane(np.zeros(3), np.array([10.0, 0, 0]), np.array([0.0, 10, 0]))
    with pytest.raises(SurveyError, match="of the mesh is steeper than 60°.*steepest 0°"):
        select_face(*ground)
    for text, message in (("1,2,3", "six numbers"), ("0,0,0,0,1,1", "min must be below max"),
                          ("0,0,0,1,1,nan", "six numbers")):  # fmt: skip
        with pytest.raises(SurveyError, match=message):
            Region.parse(text)


def test_files_that_cannot_be_read_are_one_line(tmp_path) -> None:
    with pytest.raises(SurveyError, match=r"cannot read the face .*missing\.ply.*does not exist"):
        load_face(tmp_path / "missing.ply")
    garbage = tmp_path / "garbage.ply"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(SurveyError, match=r"cannot read the face .*garbage\.ply.*no triangles"):
        load_face(garbage)
    with pytest.raises(SurveyError, match="suffix must be one of") as caught:
        load_face(tmp_path / "face.txt")
    assert "\n" not in str(caught.value)


def test_a_ply_file_is_read_into_its_face(tmp_path) -> None:
    v, t, _ = _terrain()
    path = write_ply(tmp_path / "slope.ply", v, t)
    selection = load_face(path)
    assert selection.face.area_m2 == pytest.approx(200.0, rel=1e-5)
    assert np.allclose(selection.face.normals_W, [0, -1, 0], atol=1e-6)
