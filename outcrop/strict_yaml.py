"""YAML as outcrop reads it: PyYAML's safe loader that also refuses a key given twice (plain
PyYAML keeps the last) and nesting too deep to parse; :class:`YamlInputError` (a
ValueError) with one line.  PyYAML is imported when a file is read."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from outcrop import strict_json

__all__ = ["YamlInputError", "loads", "read_document"]


class YamlInputError(ValueError):
    """A YAML text outcrop refuses; the message is one line."""


def loads(text: str) -> Any:
    """Parse ``text`` strictly (see the module docstring)."""
    import yaml

    try:
        return yaml.load(text, Loader=_strict_loader(yaml))  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as err:
        raise YamlInputError("invalid YAML: " + " ".join(str(err).split())) from None
    except RecursionError:
        raise YamlInputError("nested too deep to read") from None


def read_document(path: str | Path, max_bytes: int, what: str) -> Any:
    """The data of a ``.json`` (strict JSON) or ``.yaml`` / ``.yml`` (strict YAML) file of at
    most ``max_bytes``: ``strict_json.JsonInputError`` or :class:`YamlInputError`, one line
    naming the file, for anything else (``what`` names the kind of file)."""
    p = Path(path)
    try:
        text = strict_json.read_text(p, max_bytes, what)
        suffix = p.suffix.lower()
        if suffix == ".json":
            return strict_json.loads(text)
        if suffix in (".yaml", ".yml"):
            return loads(text)
    except (strict_json.JsonInputError, YamlInputError) as exc:
        if str(p) in str(exc):
            raise
        raise type(exc)(f"{p}: {exc}") from None
    raise YamlInputError(f"{p}: a {what} is .yaml, .yml or .json, got {p.suffix!r}")


def _strict_loader(yaml: Any) -> Any:
    class StrictLoader(yaml.SafeLoader):
        def construct_mapping(self, node: Any, deep: bool = False) -> Any:
            seen: set[Any] = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r}", key_node.start_mark
                    )
                seen.add(key)
            return super().construct_mapping(node, deep=deep)

    return StrictLoader
