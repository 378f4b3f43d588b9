"""JSON as outcrop reads and writes it: strict both ways, bounded on the way in.

Reading (:func:`read_json`, :func:`loads`) refuses what strict parsers refuse and what
Python's own parser lets through: ``NaN`` / ``Infinity``, duplicate keys (the last would
silently win), nesting deeper than :data:`MAX_DEPTH` (Python's parser recurses and dies with
RecursionError) and files larger than the caller's limit (read before parsing).  Every refusal
is a :class:`JsonInputError` with a one-line reason naming the file.

Writing (:func:`dumps`): a float that is not finite is written as ``null``; each format that
can hold one says what ``null`` means there (for instance "no obstacle in sight" for a
clearance).  Nothing outcrop writes is JSON that a strict parser refuses.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_DEPTH", "JsonInputError", "dumps", "finite_or_null", "loads", "read_json", "read_text",
]  # fmt: skip

MAX_DEPTH = 32
"""Deepest nesting of arrays and objects read; outcrop's own files need 4."""

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_CONSTANT = re.compile(r'"(?:[^"\\]|\\.)*"|(-?Infinity|NaN)', re.DOTALL)


class JsonInputError(ValueError):
    """A JSON input that outcrop refuses; the message is one line naming the file."""


def read_json(path: str | Path, max_bytes: int, what: str = "file") -> Any:
    """The JSON value in ``path``, checked as :func:`loads` checks it.

    ``max_bytes`` bounds the file's size, checked before it is read; ``what`` names the
    kind of file in messages (``"scene file"``, ``"mission"``).
    """
    text = read_text(path, max_bytes, what)
    try:
        return loads(text)
    except JsonInputError as exc:
        raise JsonInputError(f"{path}: {exc}") from None


def read_text(path: str | Path, max_bytes: int, what: str = "file") -> str:
    """The UTF-8 text of ``path``, refused (JsonInputError naming the file) when it cannot
    be read or is larger than ``max_bytes``, which is checked before reading."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise JsonInputError(
                f"{p}: {what} is {size / 1e6:.1f} MB, more than the {max_bytes / 1e6:g} MB "
                "that outcrop reads"
            )
        return p.read_text(encoding="utf-8")
    except OSError as exc:
        raise JsonInputError(f"{p}: cannot read {what}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise JsonInputError(f"{p}: {what} is not UTF-8 text ({exc.reason})") from None


def loads(text: str) -> Any:
    """Parse ``text`` strictly; JsonInputError (one line, no file name) when refused."""
    depth = _max_depth(text)
    if depth > MAX_DEPTH:
        raise JsonInputError(f"nested {depth} deep, more than the {MAX_DEPTH} levels outcrop reads")
    try:
        return json.loads(
            text,
            object_pairs_hook=_unique_keys,
            parse_constant=_no_constant,
            parse_float=_finite_float,
            parse_int=_bounded_int,
        )
    except _NotJsonConstant as exc:
        line, column = _line_column(text, _first_constant(text))
        raise JsonInputError(
            f"{exc} at line {line} column {column} is not JSON (strict parsers refuse it; "
            "write a number, or null where the format allows it)"
        ) from None
    except json.JSONDecodeError as exc:
        raise JsonInputError(
            f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}"
        ) from None


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of ``obj`` with every non-finite float written as ``null``."""
    return json.dumps(finite_or_null(obj), allow_nan=False, **kwargs)


def finite_or_null(obj: Any) -> Any:
    """``obj`` with every float that is not finite replaced by None (lists, tuples and dict
    values, recursively; NumPy arrays and scalars as Python lists and numbers; other values
    as they are)."""
    if hasattr(obj, "tolist") and type(obj).__module__ == "numpy":
        obj = obj.tolist()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_null(v) for v in obj]
    return obj


def _max_depth(text: str) -> int:
    """Deepest nesting of ``[`` / ``{`` outside strings (an upper bound on what the parser
    would build: unbalanced text fails in the parser, which sees it next)."""
    depth = deepest = 0
    for char in _STRING.sub("", text):
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise JsonInputError(f"duplicate key {key!r} (which one was meant?)")
        out[key] = value
    return out


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise JsonInputError(f"invalid JSON: the number {text[:40]} is too large for a float")
    return value


def _bounded_int(text: str) -> int:
    if len(text) > 4000:  # Python's int() refuses more than 4300 digits
        raise JsonInputError(f"invalid JSON: an integer of {len(text)} digits is too long to read")
    return int(text)


class _NotJsonConstant(Exception):
    pass


def _no_constant(name: str) -> Any:
    raise _NotJsonConstant(name)


def _first_constant(text: str) -> int:
    for match in _CONSTANT.finditer(text):
        if match.group(1):
            return match.start(1)
    return 0


def _line_column(text: str, index: int) -> tuple[int, int]:
    line = text.count("\n", 0, index) + 1
    return line, index - (text.rfind("\n", 0, index) + 1) + 1
