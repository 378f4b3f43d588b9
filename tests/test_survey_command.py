"""``outcrop survey FACE --out DIR``: what it writes, and its one-line refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from survey_shapes import write_ply

from outcrop.flight.cli.main import main
from outcrop.flight.qgc_plan import read_mission
from outcrop.flight.qgc_survey import IMAGE_START_CAPTURE


@pytest.fixture(scope="module")
def slope(tmp_path_factory) -> Path:
    """A 20 m wide step: ground, a 10 m wall facing −y, a plateau (a slope scan's shape)."""
    xs, ys = np.linspace(0, 20, 21), np.r_[np.linspace(-10, 0, 11), np.zeros(10), np.linspace(
        0, 10, 11)[1:]]  # fmt: skip
    zs = np.r_[np.zeros(11), np.linspace(1, 10, 10), np.full(10, 10.0)]
    v = np.array([[x, y, z] for x in xs for y, z in zip(ys, zs, strict=True)])
    n = len(ys)
    t = [[i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1] for i in range(20) for j in range(n - 1)]
    t += [[i * n + j, (i + 1) * n + j + 1, i * n + j + 1] for i in range(20) for j in range(n - 1)]
    return write_ply(tmp_path_factory.mktemp("face") / "slope.ply", v, np.array(t))


def _run(capsys, *argv: str) -> tuple[int, str, list[str]]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err.strip().splitlines()


def test_a_survey_writes_a_mission_a_plan_pictures_and_a_report(slope, tmp_path, capsys) -> None:
    out = tmp_path / "survey"
    code, stdout, progress = _run(capsys, "survey", str(slope), "--out", str(out),
                                  "--standoff-m", "5")  # fmt: skip
    assert code == 0, progress
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["survey.json", "survey.plan", "survey.png", "survey_report.json"]
    )
    assert all(line.startswith("outcrop survey: ") for line in progress)
    assert "photos on" in stdout and "no --origin given" in stdout
    mission = read_mission(out / "survey.json")  # what outcrop fly --mission reads
    assert mission.survey is not None and len(mission.survey.photos) > 20
    assert mission.survey.standoff_m == pytest.approx(5.0)
    assert mission.min_clearance_m == 0.5
    np.testing.assert_allclose(mission.waypoints_W[mission.survey.waypoint],
                               mission.survey.photos.positions_W, atol=1e-3)  # fmt: skip
    plan = json.loads((out / "survey.plan").read_text())
    captures = [i for i in plan["mission"]["items"] if i["command"] == IMAGE_START_CAPTURE]
    assert len(captures) == len(mission.survey.photos)
    report = json.loads((out / "survey_report.json").read_text())
    assert report["photos"] == len(mission.survey.photos)
    assert report["plan"]["photos"] == len(mission.survey.photos)
    assert 0.5 < report["coverage"] <= 1.0 and report["path_length_m"] > 0
    assert (out / "survey.png").stat().st_size > 10_000


def test_an_origin_places_the_plan_and_existing_output_is_kept(slope, tmp_path, capsys) -> None:
    out = tmp_path / "survey"
    argv = ["survey", str(slope), "--out", str(out), "--gsd-cm", "0.2", "--origin",
            "-25.34436,131.037,520", "--overlap", "70,60"]  # fmt: skip
    code, stdout, _ = _run(capsys, *argv)
    assert code == 0 and "no --origin" not in stdout
    plan = json.loads((out / "survey.plan").read_text())
    assert plan["mission"]["plannedHomePosition"] == [-25.34436, 131.037, 520.0]
    code, _, err = _run(capsys, *argv)
    assert code == 2 and len(err) == 1 and "exists and is not empty" in err[0]
    code, _, _ = _run(capsys, *argv, "--force")
    assert code == 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--region", "100,100,100,110,110,110"], "no surface of .* is in the region"),
        (["--gsd-cm", "5"], r"a GSD of 5 cm needs a stand-off of 129\.0 m"),
        (["--overlap", "80"], "--overlap expects FRONT,SIDE"),
        (["--origin", "91,0,0"], "--origin expects LAT,LON,ALT"),
        (["--region", "1,2,3"], "--region expects xmin,ymin,zmin,xmax,ymax,zmax"),
        (["--min-slope-deg", "100"], "no surface of .* is steeper than 100°"),
    ],
)
def test_a_survey_that_cannot_be_planned_is_one_line(
    slope, tmp_path, capsys, extra: list[str], message: str
) -> None:
    out = tmp_path / "survey"
    code, _, err = _run(capsys, "survey", str(slope), "--out", str(out), *extra)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("outcrop survey: ") and re.search(message, err[0]), err
    assert not out.exists()


def test_faces_and_cameras_that_cannot_be_read_are_one_line(tmp_path, slope, capsys) -> None:
    garbage = tmp_path / "rock.ply"
    garbage.write_text("not a mesh\n")
    camera = tmp_path / "camera.yaml"
    camera.write_text("image_px: [4000, 3000]\nfov_deg: [70, 50]\nlens: wide\n")
    cases = [
        ([str(tmp_path / "missing.obj")], "cannot read the face .*missing.obj.* does not exist"),
        ([str(garbage)], "cannot read the face .*rock.ply.*no triangles"),
        ([str(slope), "--camera", str(camera)], "camera.yaml: unknown key 'lens'"),
        ([str(slope), "--camera", str(tmp_path / "none.yaml")], "none.yaml"),
    ]
    for argv, message in cases:
        code, _, err = _run(capsys, "survey", *argv, "--out", str(tmp_path / "out"))
        assert code == 2 and len(err) == 1 and re.search(message, err[0]), err
        assert "Traceback" not in err[0]


def test_gsd_and_standoff_go_one_at_a_time(slope, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["survey", str(slope), "--out", str(tmp_path / "o"), "--gsd-cm", "1",
              "--standoff-m", "5"])  # fmt: skip
    assert caught.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
