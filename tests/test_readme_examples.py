"""The README's command examples run as written.

Every ``.venv/bin/outcrop ...`` line of the README is parsed by the real argument parser
(its placeholders — SCENE, DATASET, DIR, X,Y,Z — filled in, its ``[...]`` options given);
the ones that finish in seconds (planning a scene, replaying the real kitchen sequence and
planning on its map) are run in a temporary folder, in the order the README gives them.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from conftest import REPO, SHARED_DATA

from outcrop.flight.cli.main import build_parser, main
from outcrop.flight.cli.options import joined_negative_points

PLACEHOLDERS = {
    "SCENE": "datasets/scenes/pillars.json",
    "DATASET": "../shared/data/kitchen_7scenes",
    "DIR": "out/somewhere",
    "X,Y,Z": "1,0,2",
    "M": "0.3",
    "R": "0.3",
}


def _examples() -> list[list[str]]:
    lines = (REPO / "README.md").read_text().splitlines()
    out = []
    for line in lines:
        match = re.match(r"^    \.venv/bin/outcrop(.*)$", line)
        if match:
            words = shlex.split(match.group(1).split("#")[0].replace("[", " ").replace("]", " "))
            out.append([PLACEHOLDERS.get(w, w) for w in words])
    return out


EXAMPLES = _examples()


def test_the_readme_has_examples_of_every_command() -> None:
    assert {argv[0] if argv else "fly" for argv in EXAMPLES} >= {
        "fly", "sim", "plan", "replay", "bench"
    }  # fmt: skip


@pytest.mark.parametrize("argv", EXAMPLES, ids=[" ".join(a) or "fly" for a in EXAMPLES])
def test_every_example_parses(argv: list[str]) -> None:
    args = build_parser().parse_args(joined_negative_points(argv or ["fly"]))
    assert args.command == (argv[0] if argv else "fly")


def _in(tmp: Path, argv: list[str]) -> list[str]:
    """The example's paths as seen from ``tmp``: the repository's own files and the shared
    data where they are, the outputs in ``tmp``."""
    fixed = []
    for word in argv:
        if word.startswith("datasets/"):
            word = str(REPO / word)
        elif word.startswith("../shared/data/"):
            word = str(SHARED_DATA / word.removeprefix("../shared/data/"))
        fixed.append(word)
    return fixed


def test_the_planning_examples_run(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    plans = [a for a in EXAMPLES if a[:1] == ["plan"] and "--map" not in a]
    assert plans
    for argv in plans:
        code = main(_in(tmp_path, argv))
        err = capsys.readouterr().err.strip().splitlines()
        # exit 1 is a planner's honest answer (the thesis's gradient baseline gets stuck in
        # the pillars), said in one line
        assert code == 0 or (code == 1 and len(err) == 1 and "gradient" in argv), err
    assert (tmp_path / "plan.json").is_file() and (tmp_path / "plan.png").is_file()


def test_the_replay_and_map_examples_run_in_order(shared_data, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    replay = [a for a in EXAMPLES if a[:1] == ["replay"] and "out/replay" in a]
    on_map = [a for a in EXAMPLES if a[:1] == ["plan"] and "--map" in a]
    assert replay and on_map
    for argv in replay + on_map:
        assert main(_in(tmp_path, argv)) == 0, capsys.readouterr().err
    assert (tmp_path / "out" / "replay" / "map.bt").is_file()
