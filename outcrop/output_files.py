"""One output policy for every command: refuse to overwrite, never write over an input,
never leave a half-written result under the final name.

- :func:`claim_file` / :func:`claim_dir` check an output before any work starts: an
  existing file or non-empty folder is refused unless the user passed ``--force`` (then
  it is removed at once, so that the previous run's result never survives under this
  run's name); an output that is, holds or sits in the place of an input is refused.
- :func:`write_file` writes a file under a temporary name and moves it into place.
- :func:`staged_dir` builds a folder under a temporary name and moves it into place when
  complete; a run that fails removes it.

Every refusal is an :class:`OutputError` (a ValueError) whose one-line message names the
option the user wrote.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator, Sequence
from pathlib import Path

__all__ = [
    "OutputError", "claim_dir", "claim_file", "staged_dir", "temporary_sibling", "write_file",
]  # fmt: skip

Inputs = Sequence[str | Path]


class OutputError(ValueError):
    """An output that would lose data; the message is one line naming the option."""


def claim_file(target: str | Path, option: str, force: bool, inputs: Inputs = ()) -> None:
    """Check that ``target`` may be written (``-``, stdout, always may)."""
    if str(target) == "-":
        return
    path = Path(target)
    _check_not_input(path, option, inputs)
    if path.is_dir():
        raise OutputError(f"{option} {target}: is a folder; give a file name")
    _check_writable_parent(path, option)
    if path.exists() or path.is_symlink():
        if not force:
            raise OutputError(
                f"{option} {target}: exists; refusing to overwrite it (--force replaces it)"
            )
        path.unlink()


def claim_dir(target: str | Path, option: str, force: bool, inputs: Inputs = ()) -> None:
    """Check that the folder ``target`` may be written: absent or empty, else ``force``
    (which empties it now)."""
    path = Path(target)
    _check_not_input(path, option, inputs)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {target}: is a file, not a folder")
    _check_writable_parent(path, option)
    if path.is_dir() and any(path.iterdir()):
        if not force:
            raise OutputError(
                f"{option} {target}: exists and is not empty; refusing to overwrite it "
                "(--force replaces it)"
            )
        shutil.rmtree(path)


def write_file(target: str | Path, data: str | bytes) -> None:
    """Write ``data`` to ``target`` through a temporary file in the same folder."""
    path = Path(target)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_sibling(path)
    try:
        if isinstance(data, bytes):
            temporary.write_bytes(data)
        else:
            temporary.write_text(data, encoding="utf-8")
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def temporary_sibling(target: str | Path) -> Path:
    """A name beside ``target`` for building it (same folder, so a rename moves it)."""
    path = Path(target)
    return path.with_name(f".{path.name}.partial-{os.getpid()}{path.suffix}")


@contextlib.contextmanager
def staged_dir(target: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; on success it becomes ``target`` (which
    must be absent or empty: see :func:`claim_dir`); on any exception it is removed."""
    final = Path(target)
    final.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_sibling(final)
    shutil.rmtree(temporary, ignore_errors=True)
    temporary.mkdir()
    try:
        yield temporary
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    if final.is_dir():
        final.rmdir()  # empty (claimed)
    os.replace(temporary, final)


def _check_not_input(path: Path, option: str, inputs: Inputs) -> None:
    out = path.resolve()
    for given in inputs:
        source = Path(given).resolve()
        if out == source:
            raise OutputError(f"{option} {path}: is an input of this command; write elsewhere")
        if source.is_relative_to(out):
            raise OutputError(f"{option} {path}: holds the input {given}; write elsewhere")


def _check_writable_parent(path: Path, option: str) -> None:
    parent = path.resolve().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: cannot write in {parent}")
