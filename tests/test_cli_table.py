"""Hostile input, one class of case per row, for every command: a clean exit code and one
line on stderr that names what the user wrote, never a traceback, and nothing lost.

Each row runs ``outcrop`` in-process (``main``) against files made in a temporary folder;
``{tmp}`` in an argument is that folder, ``{scene}`` a small valid scene file in it,
``{bundled}`` the repository's scene folder.  The rows are the classes of case of the
hardening issue: sizes nobody bounded, outputs that would overwrite inputs or results,
options that do not apply, bad numbers, bad JSON, and starts and goals at the edge.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import SCENES

from outcrop import __version__
from outcrop.flight.cli.main import main

SMALL = {
    "bounds": {"min": [-5, -5, 0], "max": [20, 5, 10]},
    "start": [0, 0, 2],
    "goal": [10, 0, 2],
    "obstacles": [{"type": "box", "center": [5, 0, 3], "size": [1, 1, 6]}],
}


def _scene(**edits: object) -> str:
    return json.dumps({**SMALL, **edits})


def _plan(*items: dict) -> str:
    """A QGroundControl plan: a waypoint 5 m north of the simulator's home, then ``items``."""
    waypoint = {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
                "params": [0, 0, 0, None, -25.344355, 131.0369, 2]}  # fmt: skip
    return json.dumps({"fileType": "Plan", "version": 1,
                       "mission": {"version": 2, "items": [waypoint, *items]}})  # fmt: skip


# (name, files to make {name: text}, argv, exit code, text the one line must hold)
ROWS: list[tuple[str, dict[str, str], list[str], int, str]] = [
    # sizes nobody bounded
    ("huge box", {"s.json": _scene(obstacles=[{"type": "box", "center": [5, 0, 3],
                                                "size": [1e12, 1, 6]}])},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json"], 1, "more than the 2000 m"),
    ("huge bounds", {"s.json": _scene(bounds={"min": [-1e6, -1e6, 0], "max": [1e6, 1e6, 20]})},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json"], 1, "more than the 1000 m"),
    ("fine resolution", {}, ["plan", "{scene}", "--json", "{tmp}/o.json", "--resolution-m",
                             "0.001"], 2, "--resolution-m: expected a number in [0.01, 10]"),
    ("resolution x extent", {"s.json": _scene(bounds={"min": [-1, -500, 0],
                                                      "max": [999, 500, 100]})},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json", "--resolution-m", "0.02"], 1,
     "voxels, more than 1e+09; use 0.465 m or coarser"),
    ("replay resolution", {}, ["replay", "{tmp}", "--out", "{tmp}/r", "--resolution-m",
                               "0.001"], 2, "--resolution-m: expected a number in [0.01, 1]"),
    ("nested JSON", {"s.json": "[" * 100_000 + "]" * 100_000},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json"], 1, "nested 100000 deep"),
    ("many waypoints", {"m.json": json.dumps({"waypoints": [[1, 0, 2]] * 20_000})},
     ["fly", "--lockstep", "--mission", "{tmp}/m.json", "--out", "{tmp}/f"], 1,
     "20000 points, more than the 10000"),
    # outputs: inputs are never outputs, results never overwritten without --force
    ("plan over its input", {}, ["plan", "{scene}", "--json", "{scene}"], 2, "is an input"),
    ("plan over a result", {"o.json": "{}"}, ["plan", "{scene}", "--json", "{tmp}/o.json"], 2,
     "--json {tmp}/o.json: exists; refusing to overwrite it (--force replaces it)"),
    ("plot over its input", {}, ["plan", "{scene}", "--json", "-", "--plot", "{scene}"], 2,
     "--plot {scene}: is an input"),
    ("replay into its dataset", {}, ["replay", "{tmp}", "--out", "{tmp}"], 2, "is an input"),
    ("replay over a folder", {"r/map.bt": "x"}, ["replay", "{tmp}/d", "--out", "{tmp}/r"], 2,
     "--out {tmp}/r: exists and is not empty"),
    ("fly summary over the scene", {}, ["fly", "--lockstep", "--sim", "{scene}", "--json",
                                        "{scene}"], 1, "--json {scene}: is an input"),
    ("fly summary over a result", {"o.json": "{}"},
     ["fly", "--lockstep", "--sim", "{scene}", "--json", "{tmp}/o.json", "--out", "{tmp}/f"], 1,
     "--json {tmp}/o.json: exists"),
    ("bench over a report", {"planners.json": "{}"},
     ["bench", "planners", "--seeds", "1", "--out", "{tmp}"], 2, "planners.json: exists"),
    # options that do not apply
    ("plan scene --goal", {}, ["plan", "{scene}", "--json", "-", "--goal", "1,2,3"], 2,
     "--goal goes with --map"),
    ("plan scene --radius-m", {}, ["plan", "{scene}", "--json", "-", "--radius-m", "0.2"], 2,
     "--radius-m goes with --map"),
    ("connect --lockstep", {}, ["fly", "--connect", "udpin://127.0.0.1:14540",
                                "--synthetic-depth", "{scene}", "--lockstep"], 1,
     "--lockstep goes with --sim"),
    ("connect --gust", {}, ["fly", "--connect", "udpin://127.0.0.1:14540", "--synthetic-depth",
                            "{scene}", "--gust-m-s2", "1"], 1, "--gust-m-s2 goes with --sim"),
    ("depth --lockstep", {}, ["fly", "--lockstep", "--depth", "evo64px:/dev/ttyACM0"], 1,
     "--depth does not apply to --lockstep"),
    ("depth --time-scale", {}, ["fly", "--sim", "{scene}", "--depth", "evo64px:/dev/ttyACM0",
                                "--time-scale", "3"], 1, "--depth needs real time"),
    ("depth and synthetic", {}, ["fly", "--connect", "udpin://127.0.0.1:14540", "--depth",
                                 "evo64px:/dev/ttyACM0", "--synthetic-depth", "{scene}"], 1,
     "--depth and --synthetic-depth exclude each other"),
    ("connect depth no area", {}, ["fly", "--connect", "udpin://127.0.0.1:14540", "--depth",
                                   "evo64px:/dev/ttyACM0"], 1, "--connect --depth needs --area"),
    ("area alone", {}, ["fly", "--sim", "{scene}", "--area", "{scene}"], 1,
     "--area goes with --connect --depth"),
    ("depth unknown", {}, ["fly", "--sim", "{scene}", "--depth", "kinect"], 1,
     "--depth 'kinect': expected realsense[:SERIAL], bag:FILE"),
    ("depth bag missing", {}, ["fly", "--sim", "{scene}", "--depth", "bag:{tmp}/no.bag"], 1,
     "no such file"),
    ("depth vs sensor", {}, ["fly", "--sim", "{scene}", "--depth", "evo60m:/dev/ttyUSB0",
                             "--sensor", "realsense-d435"], 1,
     "--sensor realsense-d435 contradicts --depth evo60m:/dev/ttyUSB0"),
    ("depth port missing", {}, ["fly", "--sim", "{scene}", "--depth",
                                "evo64px:/dev/outcrop-none", "--out", "{tmp}/f"], 1,
     "--depth evo64px:/dev/outcrop-none: cannot open serial port"),
    ("lockstep --time-scale", {}, ["fly", "--lockstep", "--sim", "{scene}", "--time-scale",
                                   "2"], 1, "--time-scale does not apply to --lockstep"),
    ("mission sidestep block", {"m.json": json.dumps({"waypoints": [[5, 0, 2]],
                                                      "sidestep": {"step_m": 2}})},
     ["fly", "--lockstep", "--sim", "{scene}", "--mission", "{tmp}/m.json"], 1,
     "sidestep: applies to the sidestep strategy only"),
    ("plan DO_JUMP", {"m.plan": _plan({"type": "SimpleItem", "command": 177, "frame": 2,
                                        "autoContinue": True, "params": [1, 2, 0, 0, 0, 0, 0]})},
     ["fly", "--lockstep", "--sim", "{scene}", "--mission", "{tmp}/m.plan", "--out", "{tmp}/f"],
     1, "{tmp}/m.plan: item 2 (MAV_CMD_DO_JUMP (177)) cannot be flown by outcrop fly"),
    ("plan survey", {"m.plan": _plan({"type": "ComplexItem", "complexItemType": "survey"})},
     ["fly", "--lockstep", "--sim", "{scene}", "--mission", "{tmp}/m.plan", "--out", "{tmp}/f"],
     1, "item 2: a complex item (survey) cannot be flown"),
    ("plan terrain frame", {"m.plan": _plan({"type": "SimpleItem", "command": 16, "frame": 10,
                                             "autoContinue": True,
                                             "params": [0, 0, 0, None, -25.3443, 131.0369, 2]})},
     ["fly", "--lockstep", "--sim", "{scene}", "--mission", "{tmp}/m.plan", "--out", "{tmp}/f"],
     1, "frame MAV_FRAME_GLOBAL_TERRAIN_ALT (10) cannot be flown"),
    ("replay --clearance-m alone", {}, ["replay", "{tmp}", "--out", "{tmp}/r",
                                        "--clearance-m", "0.3"], 2,
     "--clearance-m goes with --goal"),
    # numbers
    ("fly timeout 0", {}, ["fly", "--lockstep", "--timeout-s", "0"], 2,
     "--timeout-s: expected a number in (0, 86400], got '0'"),
    ("fly timeout -5", {}, ["fly", "--lockstep", "--timeout-s", "-5"], 2,
     "--timeout-s: expected a number in (0, 86400], got '-5'"),
    ("plan seed", {}, ["plan", "{scene}", "--json", "-", "--seed", "-1"], 2,
     "--seed: expected an integer in [0,"),
    ("sim port", {}, ["sim", "{scene}", "--port", "70000"], 2,
     "--port: expected an integer in [1, 65535]"),
    ("bench seeds", {}, ["bench", "flight", "--seeds", "0", "--out", "{tmp}"], 2,
     "--seeds: expected an integer in [1, 1000]"),
    ("bench sensor", {}, ["bench", "flight", "--seeds", "1", "--sensors", "kinect",
                          "--out", "{tmp}"], 2, "unknown sensor 'kinect'"),
    ("connect URL", {}, ["fly", "--connect", "localhost", "--synthetic-depth", "{scene}"], 1,
     "--connect 'localhost': expected a MAVSDK URL"),
    # JSON strictness
    ("Infinity", {"s.json": _scene(goal=[10, 0, 2]).replace("[10, 0, 2]", "[10, Infinity, 2]")},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json"], 1, "Infinity at line 1 column"),
    ("duplicate key", {"s.json": _scene()[:-1] + ', "goal": [11, 0, 2]}'},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json"], 1, "duplicate key 'goal'"),
    # starts and goals at the edge
    ("start on the ground", {"s.json": _scene(start=[0, 0, 0.1])},
     ["plan", "{tmp}/s.json", "--json", "{tmp}/o.json"], 1,
     "start: [0.0, 0.0, 0.1] leaves less than the vehicle's radius"),
    ("fly goal outside", {}, ["fly", "--lockstep", "--sim", "{scene}", "--goal", "-4.9,0,3"], 1,
     "--goal: [-4.9, 0.0, 3.0] leaves less than the vehicle's radius"),
    ("fly start in rock", {"s.json": _scene(start=[5, 0, 2])},
     ["fly", "--lockstep", "--sim", "{tmp}/s.json"], 1, "the vehicle cannot take off there"),
]


def _fill(text: str, tmp: Path, scene: Path) -> str:
    return text.format(tmp=tmp, scene=scene, bundled=SCENES)


@pytest.mark.parametrize(("files", "argv", "code", "message"), [r[1:] for r in ROWS],
                         ids=[r[0] for r in ROWS])  # fmt: skip
def test_hostile_input_gets_one_line_and_loses_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], files, argv, code, message
) -> None:
    scene = tmp_path / "scene.json"
    scene.write_text(_scene())
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    try:
        got = main([_fill(a, tmp_path, scene) for a in argv])
    except SystemExit as exit_:  # argparse's own errors
        got = int(exit_.code or 0)
    err = capsys.readouterr().err.strip().splitlines()
    assert got == code, err
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert _fill(message, tmp_path, scene) in err[0]
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    for path, data in before.items():  # nothing the user had is lost or changed
        if path.name != "o.json" or code != 1:
            assert after.get(path) == data, f"{path} changed"


def test_negative_coordinates_are_points_not_options(tmp_path, capsys) -> None:
    (tmp_path / "s.json").write_text(_scene(start=[-3, -2, 2], goal=[10, -2.5, 2]))
    assert main(["plan", str(tmp_path / "s.json"), "--json", str(tmp_path / "o.json")]) == 0
    code = main(["fly", "--lockstep", "--sim", str(tmp_path / "s.json"), "--goal", "-4.9,0,3",
                 "--out", str(tmp_path / "f")])  # fmt: skip
    assert code == 1
    assert "--goal: [-4.9, 0.0, 3.0]" in capsys.readouterr().err  # parsed as a point


def test_force_replaces_a_result(tmp_path, capsys) -> None:
    scene = tmp_path / "s.json"
    scene.write_text(_scene())
    out = tmp_path / "o.json"
    out.write_text('{"status": "EXACT", "old": true}')
    assert main(["plan", str(scene), "--json", str(out), "--force"]) == 0
    assert "old" not in json.loads(out.read_text())
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name]


def test_version(capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"outcrop {__version__}"


def test_the_table_covers_every_command() -> None:
    assert {r[2][0] for r in ROWS} == {"plan", "replay", "fly", "sim", "bench"}


def test_what_outcrop_writes_is_strict_json(tmp_path, capsys) -> None:
    """Nothing to be near: the plan's clearance is infinite, written as null (it was
    ``Infinity``, which strict parsers refuse)."""
    (tmp_path / "s.json").write_text(_scene(obstacles=[]))
    assert main(["plan", str(tmp_path / "s.json"), "--json", str(tmp_path / "o.json")]) == 0
    text = (tmp_path / "o.json").read_text()
    result = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} written"))
    assert result["status"] == "EXACT" and result["min_clearance_m"] is None
