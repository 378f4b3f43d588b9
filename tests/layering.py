"""The import rules of ARCHITECTURE.md, checked by reading the code (``ast``), not importing it.

Layers, left to right: perception → mapping → planning → flight runtime → flight benchmarks →
flight command line.  A module may import its own layer and the layers to its left, never
to its right.  The simulated PX4 (``outcrop.flight.sim``) stands beside the runtime:
neither imports the other, except that the simulator may import the shared value types
(:data:`SHARED`), which themselves import nothing of the runtime.  No import circles, and
no bare ``perception`` / ``mapping`` / ``planning`` / ``flight`` imports (the code is the
``outcrop`` namespace).

The heavy third-party libraries are each imported in their adapter modules only
(:data:`ADAPTERS`), so that the rest of the code is plain NumPy.

Every import counts: at module level, inside functions and under ``TYPE_CHECKING``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

# folder at the repository's top level -> the package it is installed as (pyproject.toml)
FOLDERS = {
    "outcrop": "outcrop",
    "perception": "outcrop.perception",
    "mapping": "outcrop.mapping",
    "planning": "outcrop.planning",
    "flight": "outcrop.flight",
}
BARE = ("perception", "mapping", "planning", "flight")
SIM = "outcrop.flight.sim"
SHARED = (
    "outcrop.flight",
    "outcrop.flight.vehicle",
    "outcrop.flight.ned",
    "outcrop.flight.depth_sensor",
)
"""Runtime modules the simulator may import: the flight package itself (its ``__init__``
runs whenever a subpackage is imported), the vehicle's value types, ENU ↔ NED and the
scene-rendering depth sensor (the simulator's sensor emulators render with it)."""
# (package prefix, rank, name); the longest matching prefix decides
LAYERS = (
    ("outcrop", 0, "the outcrop package"),
    ("outcrop.perception", 1, "perception"),
    ("outcrop.mapping", 2, "mapping"),
    ("outcrop.planning", 3, "planning"),
    ("outcrop.flight", 4, "the flight runtime"),
    ("outcrop.flight.sim", 4, "the simulator"),
    ("outcrop.flight.bench", 5, "the benchmarks"),
    ("outcrop.flight.cli", 6, "the command line"),
)

ADAPTERS = {
    "open3d": (
        "outcrop.perception.realsense",
        "outcrop.perception.synthetic",
        "outcrop.planning.mesh_io",
        "outcrop.planning.mesh_rays",
    ),
    "octomap": (
        "outcrop.mapping.occupancy",
        "outcrop.mapping.occupancy_files",
        "outcrop.mapping.occupancy_tree",
    ),
    "ompl": ("outcrop.planning.ompl_planner",),
    "mavsdk": ("outcrop.flight.link", "outcrop.flight.mavsdk_session"),
    "pyrealsense2": ("outcrop.perception.realsense_live",),
    "pymap3d": ("outcrop.flight.geodetic",),
}
"""Third-party library -> the only modules that may import it."""


@dataclass(frozen=True)
class Import:
    """One import statement's target inside the project."""

    importer: str
    target: str
    path: Path
    line: int


def modules(root: Path) -> dict[str, Path]:
    """Every module of the project under ``root``: dotted name → file."""
    found: dict[str, Path] = {}
    for folder, package in FOLDERS.items():
        for path in sorted((root / folder).rglob("*.py")):
            parts = path.relative_to(root / folder).with_suffix("").parts
            name = ".".join((package, *parts))
            found[name.removesuffix(".__init__")] = path
    return found


def _package_of(name: str, path: Path) -> str:
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _statements(root: Path) -> Iterator[tuple[str, Path, int, list[str]]]:
    """Every import statement of every module: (module, file, line, absolute targets).

    ``from A import B`` targets ``A.B`` when that is a module of the project, else ``A``;
    relative imports are resolved against the module's package.
    """
    known = modules(root)
    for name, path in known.items():
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    package = _package_of(name, path).split(".")
                    anchor = package[: len(package) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [
                    f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                    for alias in node.names
                ]
            else:
                continue
            yield name, path, node.lineno, targets


def imports(root: Path) -> tuple[list[Import], list[str]]:
    """The project-internal imports of every module, and the bare-name imports as errors."""
    known = modules(root)
    found: list[Import] = []
    errors: list[str] = []
    for name, path, line, targets in _statements(root):
        for target in targets:
            if target.split(".")[0] in BARE:
                errors.append(
                    f"{_where(root, path, line)}: {name} imports {target} without the "
                    f"outcrop namespace (say outcrop.{target})"
                )
                continue
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.append(Import(name, target, path, line))
    return found, errors


def _where(root: Path, path: Path, line: int) -> str:
    return f"{path.relative_to(root)}:{line}"


def layer(name: str) -> tuple[int, str, str]:
    """(rank, prefix, description) of the layer a module belongs to."""
    best = max(
        (entry for entry in LAYERS if name == entry[0] or name.startswith(entry[0] + ".")),
        key=lambda entry: len(entry[0]),
    )
    return best[1], best[0], best[2]


def violations(root: Path) -> list[str]:
    """One line per import against the layering, naming the file, the line and the rule."""
    found, errors = imports(root)
    for imp in found:
        rank_a, prefix_a, what_a = layer(imp.importer)
        rank_b, prefix_b, what_b = layer(imp.target)
        where = f"{_where(root, imp.path, imp.line)}: {imp.importer} imports {imp.target}"
        if rank_b > rank_a:
            errors.append(f"{where}: {what_a} may not import {what_b} (imports go left to right)")
        elif prefix_a == SIM and prefix_b == "outcrop.flight" and imp.target not in SHARED:
            errors.append(
                f"{where}: the simulator may import only {', '.join(SHARED[1:])} of the runtime"
            )
        elif prefix_a == "outcrop.flight" and prefix_b == SIM:
            errors.append(f"{where}: the flight runtime may not import the simulator")
        elif imp.importer in SHARED and prefix_b == "outcrop.flight" and imp.target not in SHARED:
            errors.append(
                f"{where}: {imp.importer} is shared with the simulator and may import no other "
                "runtime module"
            )
    return errors


def circles(root: Path) -> list[list[str]]:
    """Every import circle (strongly connected set of modules), each as a closed walk."""
    found, _ = imports(root)
    graph: dict[str, set[str]] = {name: set() for name in modules(root)}
    for imp in found:
        graph[imp.importer].add(imp.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(_walk(sorted(component), graph))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return components


def _walk(component: list[str], graph: dict[str, set[str]]) -> list[str]:
    """A closed walk through a strongly connected set, from its first module back to it."""
    members = set(component)
    start = component[0]
    # breadth-first from start back to start, within the component
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    walk = [v]
                    while walk[-1] != start:
                        walk.append(previous[walk[-1]])
                    return [start, *reversed(walk[:-1]), start]
                if w not in previous:
                    previous[w] = v
                    nxt.append(w)
        frontier = nxt
    raise ValueError(f"{component} is not strongly connected")


def adapter_violations(root: Path) -> list[str]:
    """One line per import of an :data:`ADAPTERS` library outside its adapter modules."""
    errors: list[str] = []
    for name, path, line, targets in _statements(root):
        for library in sorted({target.split(".")[0] for target in targets} & set(ADAPTERS)):
            if name not in ADAPTERS[library]:
                allowed = ", ".join(ADAPTERS[library]) or "no module yet"
                errors.append(
                    f"{_where(root, path, line)}: {name} imports {library}, which "
                    f"only its adapter modules import ({allowed})"
                )
    return errors
