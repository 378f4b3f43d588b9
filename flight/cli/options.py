"""What the subcommands share: points given as options, JSON written where ``--json`` says."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

__all__ = ["parse_point", "write_json"]


def parse_point(text: str, option: str) -> tuple[float, float, float]:
    """``"X,Y,Z"`` → three finite floats, or ValueError naming the option."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{option} expects X,Y,Z (three numbers in metres), got {text!r}")
    return values[0], values[1], values[2]


def write_json(obj: dict, target: str) -> None:
    """Write ``obj`` as JSON to a file, or to stdout for ``-``."""
    text = json.dumps(obj, indent=1)
    if target == "-":
        sys.stdout.write(text + "\n")
        return
    path = Path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")
