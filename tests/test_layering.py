"""The project keeps its import rules: layers left to right, the simulator beside the runtime,
no circles, no bare top-level names (``tests/layering.py`` reads the imports with ``ast``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import REPO
from layering import adapter_violations, circles, imports, layer, modules, violations

MAX_LINES = 420


def _tree(root: Path, files: dict[str, str]) -> Path:
    """A synthetic project: the five top-level folders, each a package, plus ``files``."""
    for folder in ("outcrop", "perception", "mapping", "planning", "flight"):
        (root / folder).mkdir(parents=True, exist_ok=True)
        (root / folder / "__init__.py").write_text('"""package"""\n')
    for sub in ("sim", "bench", "cli"):
        (root / "flight" / sub).mkdir(exist_ok=True)
        (root / "flight" / sub / "__init__.py").write_text('"""package"""\n')
    for rel, text in files.items():
        (root / rel).write_text(text)
    return root


CLEAN = {
    "perception/frame.py": "import numpy as np\n",
    "mapping/occupancy.py": "from outcrop.perception.frame import np\n",
    "planning/field.py": "from outcrop.mapping import occupancy\n",
    "flight/vehicle.py": "from outcrop.perception import frame\n",
    "flight/ned.py": "import math\n",
    "flight/runner.py": "from outcrop.flight import vehicle\nfrom outcrop.planning import field\n",
    "flight/sim/vehicle.py": "from outcrop.flight import ned, vehicle\nfrom . import lockstep\n",
    "flight/sim/lockstep.py": "from outcrop.planning import field\n",
    "flight/bench/flights.py": "from outcrop.flight.sim.vehicle import v\nfrom ..runner import r\n",
    "flight/cli/main.py": "def main():\n    from outcrop.flight.bench.flights import run\n",
}


def test_the_project_keeps_its_layers() -> None:
    found = violations(REPO)
    assert not found, "imports against the layering:\n" + "\n".join(found)


def test_the_project_has_no_import_circles() -> None:
    found = circles(REPO)
    assert not found, "import circles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_third_party_libraries_are_imported_in_their_adapters_only() -> None:
    found = adapter_violations(REPO)
    assert not found, "\n".join(found)


def test_an_adapter_library_imported_elsewhere_is_named(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {**CLEAN, "planning/field.py": "def f():\n    import open3d.core as o3c\n"},
    )
    found = adapter_violations(root)
    assert found == [
        "planning/field.py:2: outcrop.planning.field imports open3d, which only its adapter "
        "modules import (outcrop.perception.realsense, outcrop.perception.synthetic, "
        "outcrop.planning.mesh_io, outcrop.planning.mesh_rays)"
    ]


def test_no_module_is_over_about_400_lines() -> None:
    """ARCHITECTURE.md: a module that passes ~400 lines is split along its seams."""
    files = [*modules(REPO).values(), *(REPO / "tests").glob("*.py")]
    long = {
        str(path.relative_to(REPO)): n
        for path in files
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"over {MAX_LINES} lines, split along their seams: {long}"


def test_every_package_module_is_found_under_the_namespace() -> None:
    found = modules(REPO)
    assert "outcrop" in found and "outcrop.flight.cli.main" in found
    assert all(name == "outcrop" or name.startswith("outcrop.") for name in found)
    assert found["outcrop.flight.sim"] == REPO / "flight" / "sim" / "__init__.py"


def test_a_clean_synthetic_tree_passes(tmp_path: Path) -> None:
    root = _tree(tmp_path, CLEAN)
    assert violations(root) == [] and circles(root) == []
    found, _ = imports(root)
    # relative imports resolve to modules; a function-level import counts
    pairs = {(i.importer, i.target) for i in found}
    assert ("outcrop.flight.sim.vehicle", "outcrop.flight.sim.lockstep") in pairs
    assert ("outcrop.flight.bench.flights", "outcrop.flight.runner") in pairs
    assert ("outcrop.flight.cli.main", "outcrop.flight.bench.flights") in pairs
    assert ("outcrop.flight.sim.vehicle", "outcrop.flight.ned") in pairs


@pytest.mark.parametrize(
    ("rel", "text", "message"),
    [
        (
            "perception/frame.py",
            "from outcrop.planning.field import f\n",
            r"perception/frame.py:1: outcrop.perception.frame imports outcrop.planning.field: "
            r"perception may not import planning",
        ),
        (
            "planning/field.py",
            "def f():\n    from outcrop.flight import runner\n",
            r"planning/field.py:2: .* planning may not import the flight runtime",
        ),
        (
            "flight/runner.py",
            "from outcrop.flight.sim.vehicle import SimVehicle\n",
            r"flight/runner.py:1: .* the flight runtime may not import the simulator",
        ),
        (
            "flight/sim/lockstep.py",
            "from outcrop.flight.runner import fly_mission\n",
            r"flight/sim/lockstep.py:1: .* the simulator may import only "
            r"outcrop.flight.vehicle, outcrop.flight.ned, outcrop.flight.depth_sensor of the "
            r"runtime",
        ),
        (
            "flight/vehicle.py",
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
            "    from outcrop.flight.runner import Run\n",
            r"flight/vehicle.py:3: .* shared with the simulator",
        ),
        (
            "flight/__init__.py",
            "from outcrop.flight.runner import fly_mission\n",
            r"flight/__init__.py:1: .* shared with the simulator",
        ),
        (
            "flight/bench/flights.py",
            "from outcrop.flight.cli.main import main\n",
            r"the benchmarks may not import the command line",
        ),
        (
            "flight/sim/vehicle.py",
            "from ..bench import flights\n",
            r"flight/sim/vehicle.py:1: outcrop.flight.sim.vehicle imports "
            r"outcrop.flight.bench.flights: the simulator may not import the benchmarks",
        ),
        (
            "outcrop/__init__.py",
            "from outcrop.perception.frame import np\n",
            r"the outcrop package may not import perception",
        ),
        (
            "mapping/occupancy.py",
            "import perception.frame\n",
            r"mapping/occupancy.py:1: outcrop.mapping.occupancy imports perception.frame "
            r"without the outcrop namespace",
        ),
    ],
)
def test_an_import_against_the_rules_is_named(
    tmp_path: Path, rel: str, text: str, message: str
) -> None:
    root = _tree(tmp_path, {**CLEAN, rel: text})
    found = violations(root)
    assert len(found) == 1, found
    assert re.search(message, found[0]), found[0]


def test_an_import_circle_is_named(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            **CLEAN,
            "planning/scene.py": "from outcrop.planning.geometry import g\n",
            "planning/geometry.py": "def g():\n    from outcrop.planning import mesh_io\n",
            "planning/mesh_io.py": "from outcrop.planning.scene import Scene\n",
        },
    )
    assert violations(root) == []
    assert circles(root) == [
        [
            "outcrop.planning.geometry",
            "outcrop.planning.mesh_io",
            "outcrop.planning.scene",
            "outcrop.planning.geometry",
        ]
    ]


def test_layers_are_decided_by_the_longest_prefix() -> None:
    assert layer("outcrop.flight.sim.vehicle")[2] == "the simulator"
    assert layer("outcrop.flight.simulation")[2] == "the flight runtime"
    assert layer("outcrop.flight")[2] == "the flight runtime"
    assert layer("outcrop")[0] < layer("outcrop.perception.frame")[0]
