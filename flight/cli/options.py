"""What the subcommands share: checked option values, points given as options, one-line
argument errors, and JSON written where ``--json`` says."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from outcrop import strict_json
from outcrop.output_files import write_file

__all__ = [
    "POINT_OPTIONS",
    "OneLineParser",
    "joined_negative_points",
    "number_in",
    "parse_point",
    "write_json",
]

POINT_OPTIONS = ("--goal", "--start", "--region", "--origin")
"""Options whose value is numbers joined by commas, X,Y,Z (and may start with a minus sign)."""
_NUMBERS = re.compile(r"^-[\d.]")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line naming the command, with a pointer to
    ``--help`` instead of the usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def joined_negative_points(argv: Sequence[str]) -> list[str]:
    """``--goal -1,0,3`` as ``--goal=-1,0,3``: argparse takes a value that starts with
    ``-`` and is not one plain number for an option, and says "expected one argument"."""
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        if args[i] in POINT_OPTIONS and i + 1 < len(args) and _NUMBERS.match(args[i + 1]):
            out.append(f"{args[i]}={args[i + 1]}")
            i += 2
            continue
        out.append(args[i])
        i += 1
    return out


def number_in(
    lo: float, hi: float, *, integer: bool = False, above: bool = False
) -> Callable[[str], float]:
    """An argparse ``type`` for a finite number in [lo, hi] (``above``: in (lo, hi])."""
    low = "(" if above else "["
    kind = "an integer" if integer else "a number"

    def parse(text: str) -> float:
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value) or value > hi or value < lo or (above and value == lo):
            raise argparse.ArgumentTypeError(
                f"expected {kind} in {low}{lo:g}, {hi:g}], got {text!r}"
            )
        return value

    parse.__name__ = kind  # what argparse names in its own messages
    return parse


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
    """Write ``obj`` as strict JSON (non-finite numbers as null) to a file, moved into place
    when complete, or to stdout for ``-``."""
    text = strict_json.dumps(obj, indent=1) + "\n"
    if target == "-":
        sys.stdout.write(text)
        return
    write_file(Path(target), text)
