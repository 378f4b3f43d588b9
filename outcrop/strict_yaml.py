"""YAML as outcrop reads it: PyYAML's safe loader that also refuses a key given twice (plain
PyYAML keeps the last) and nesting too deep to parse; :class:`YamlInputError` (a
ValueError) with one line.  PyYAML is imported when a file is read."""

from __future__ import annotations

from typing import Any

__all__ = ["YamlInputError", "loads"]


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
