"""The built wheel installs the ``outcrop`` namespace and nothing else, and ``outcrop --help``
runs from a fresh venv holding only that wheel (its dependencies are borrowed from the venv
running the tests, so that no network is needed)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from conftest import REPO
from layering import FOLDERS

import outcrop

SOURCES = ("pyproject.toml", "README.md", *FOLDERS)


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{' '.join(args)}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from a copy of the sources (the build leaves nothing in the repo)."""
    root = tmp_path_factory.mktemp("wheel")
    src = root / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", "*.pyc")
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=ignore)
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(REPO / name, src / name)
    dist = root / "dist"
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
         "--wheel-dir", str(dist), str(src)],
        root,
    )  # fmt: skip
    (built,) = dist.glob("outcrop-*.whl")
    return built


def test_every_module_of_the_wheel_lies_under_outcrop(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/")[0] for name in names}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"outcrop"}
    modules = [name for name in names if name.endswith(".py")]
    assert modules and all(name.startswith("outcrop/") for name in modules)
    assert "outcrop/__init__.py" in names and "outcrop/py.typed" in names
    # every module of the source folders made it in, at its namespaced place
    for folder, package in FOLDERS.items():
        for path in (REPO / folder).rglob("*.py"):
            inside = "/".join((*package.split("."), *path.relative_to(REPO / folder).parts))
            assert inside in names, f"{path.relative_to(REPO)} is missing from the wheel"
    entry_points = zipfile.ZipFile(wheel).read(
        next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    )
    assert b"outcrop = outcrop.flight.cli.main:main" in entry_points


def test_outcrop_help_runs_from_a_fresh_venv_with_only_the_wheel(
    wheel: Path, tmp_path: Path
) -> None:
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp_path)
    python = venv / "bin" / "python"
    _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
         "--no-index", "--quiet", str(wheel)],
        tmp_path,
    )  # fmt: skip
    site = Path(
        _run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            tmp_path,
        ).stdout.strip()
    )
    # the dependencies (numpy, open3d, ...) from the test venv: a path, not a site dir, so
    # its .pth files (the editable install of outcrop among them) are not read
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    shown = _run([str(venv / "bin" / "outcrop"), "--help"], tmp_path)
    assert shown.stdout.startswith("usage: outcrop")
    found = _run(
        [str(python), "-c",
         "import outcrop, outcrop.flight.cli.main as m; print(outcrop.__version__, m.__file__)"],
        tmp_path,
    ).stdout.split()  # fmt: skip
    assert found[0] == outcrop.__version__ and Path(found[1]).is_relative_to(site)
    bare = subprocess.run(
        [str(python), "-c", "import perception"], cwd=tmp_path, capture_output=True, text=True
    )
    assert bare.returncode != 0 and "No module named 'perception'" in bare.stderr
