"""`outcrop plan` and `outcrop bench planners` as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import SCENES

from outcrop.flight.cli.main import main

PLAN_KEYS = {
    "status",
    "planner",
    "fallback",
    "path",
    "length_m",
    "min_clearance_m",
    "time_ms",
    "metrics",
}


def test_plan_writes_the_contract_json_and_a_plot(tmp_path, capsys):
    out, png = tmp_path / "plan.json", tmp_path / "plan.png"
    code = main(["plan", str(SCENES / "outcrop_face.json"), "--json", str(out), "--plot", str(png)])
    assert code == 0
    result = json.loads(out.read_text())
    assert set(result) == PLAN_KEYS
    assert result["status"] == "EXACT" and result["planner"] == "safe-zone"
    assert {"max_turn_deg", "turns_over_30deg", "oscillation_regions"} <= set(result["metrics"])
    assert result["min_clearance_m"] >= 0.45
    assert png.stat().st_size > 10_000
    assert "EXACT" in capsys.readouterr().out


def test_plan_to_stdout_prints_only_json(capsys):
    code = main(["plan", str(SCENES / "pillars.json"), "--json", "-", "--planner", "ompl",
                 "--clearance-m", "0.3"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0
    assert json.loads(captured.out)["planner"] == "rrt-connect"
    assert "EXACT" in captured.err


@pytest.mark.parametrize(
    ("edit", "status", "message"),
    [
        (lambda d: d.update(colour="red"), "INVALID_SCENE", "colour"),
        (lambda d: d["obstacles"].append({"type": "cone", "center": [1, 1, 1]}), "INVALID_SCENE",
         "cone"),
        (lambda d: d["obstacles"][0].update(radius=-1.0), "INVALID_SCENE", "radius"),
        (lambda d: d.update(goal=[float("nan"), 0, 2]), "INVALID_SCENE", "NaN at line 1"),
        (lambda d: d.update(goal=[999, 0, 2]), "INVALID_SCENE", "goal"),
        (lambda d: d.update(goal=d["obstacles"][0]["center"]), "GOAL_IN_COLLISION", "goal is"),
        (lambda d: d.update(start=d["obstacles"][0]["center"]), "START_IN_COLLISION", "start is"),
        (lambda d: d["obstacles"].append({"type": "mesh", "path": "nowhere.ply"}),
         "INVALID_SCENE", "nowhere.ply"),
    ],
)  # fmt: skip
def test_bad_scenes_give_a_status_and_one_line(tmp_path, capsys, edit, status, message):
    scene = json.loads((SCENES / "pillars.json").read_text())
    edit(scene)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(scene).replace("NaN", "NaN"))
    out = tmp_path / "out.json"
    assert main(["plan", str(path), "--json", str(out)]) == 1
    assert json.loads(out.read_text())["status"] == status
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err


def test_unreadable_scene_files(tmp_path, capsys):
    out = tmp_path / "out.json"
    assert main(["plan", str(tmp_path / "missing.json"), "--json", str(out)]) == 1
    assert json.loads(out.read_text())["status"] == "INVALID_SCENE"
    broken = tmp_path / "broken.json"
    broken.write_text("{ not json")
    assert main(["plan", str(broken), "--json", str(out), "--force"]) == 1
    assert len(capsys.readouterr().err.strip().splitlines()) == 2


def test_bench_planners_writes_a_report(tmp_path, capsys):
    code = main(
        ["bench", "planners", "--seeds", "1", "--families", "window", "--out", str(tmp_path)]
    )
    assert code == 0
    report = json.loads((tmp_path / "planners.json").read_text())
    assert report["summary"]["window"]["default"]["success_rate"] == 1.0
    assert (tmp_path / "window.png").exists()
    assert "default planner against OMPL" in capsys.readouterr().out
    assert main(["bench", "planners", "--families", "moon"]) == 2


def test_the_console_command_exits_cleanly_without_noise(tmp_path):
    out = tmp_path / "p.json"
    proc = subprocess.run(
        [sys.executable, "-m", "outcrop.flight.cli.main", "plan", str(SCENES / "window_wall.json"),
         "--json", str(out)], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert proc.stdout.startswith("EXACT")
