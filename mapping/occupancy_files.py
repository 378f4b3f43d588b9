"""OctoMap files of the occupancy map (``outcrop.mapping.occupancy``): part of its OctoMap adapter.

Writing a tree to ``.bt`` (OctoMap binary, opens in octovis) or ``.ot`` (full, with log-odds), and
reading either back with the config it is to be updated with. With ``outcrop.mapping.occupancy`` and
``outcrop.mapping.occupancy_tree``, the only modules of the project that import ``octomap``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import octomap

from outcrop.mapping.occupancy_tree import configure_tree
from outcrop.mapping.occupancy_types import MapFileError, MappingConfig

__all__ = ["read_tree", "write_tree"]


def write_tree(tree: octomap.OcTree, config: MappingConfig, p: Path, suffix: str) -> None:
    """Write a tree to ``p``, ``suffix`` ``.bt`` or ``.ot`` (see ``OccupancyMap.save``)."""
    tree.updateInnerOccupancy()
    if suffix == ".ot":
        ok = tree.write(os.fsencode(p))
    else:
        copy = octomap.OcTree.read(tree.write())
        configure_tree(copy, config)
        ok = copy.writeBinary(os.fsencode(p))
    if not ok:
        raise MapFileError(f"octomap could not write {str(p)!r}")


def read_tree(path: str | os.PathLike[str], config: MappingConfig | None
              ) -> tuple[octomap.OcTree, MappingConfig]:
    """The tree of a ``.bt`` or ``.ot`` file and its config (see ``OccupancyMap.load``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no map file {str(p)!r}")
    suffix = p.suffix.lower()
    if suffix == ".bt":
        tree = octomap.OcTree(0.1)
        if config is not None:
            configure_tree(tree, config)
        if not tree.readBinary(os.fsencode(p)):
            raise MapFileError(f"{str(p)!r} is not a readable OctoMap binary (.bt) file")
    elif suffix == ".ot":
        raw = p.read_bytes()
        if not raw.startswith(b"# Octomap OcTree file") or b"\nid OcTree\n" not in raw[:4096]:
            raise MapFileError(f"{str(p)!r} is not an OctoMap OcTree (.ot) file")
        tree = octomap.OcTree.read(raw)
    else:
        raise ValueError(f"map files end in .bt or .ot, got {str(p)!r}")
    res = float(tree.getResolution())
    if config is None:
        config = MappingConfig(resolution_m=res)
    elif not math.isclose(config.resolution_m, res, rel_tol=1e-9):
        raise ValueError(
            f"{str(p)!r} has resolution {res} m, the config asks for {config.resolution_m} m"
        )
    return tree, config
