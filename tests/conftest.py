"""Shared fixtures: the real data recorded by others, which lives in ../shared/data beside the
repo, and a synthetic dataset directory (its frames from ``synthetic_dataset``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from synthetic_dataset import SENSOR, make_frames

from outcrop.perception.dataset_writer import DatasetWriter

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
SCENES = REPO / "datasets" / "scenes"


@pytest.fixture
def shared_data() -> Path:
    """Path of ../shared/data; skips the test when it is absent (a user's fresh clone)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent")
    return SHARED_DATA


@pytest.fixture
def dataset_dir(tmp_path: Path) -> Path:
    root = tmp_path / "seq"
    with DatasetWriter(root, SENSOR) as writer:
        for f in make_frames():
            writer.write(f)
    return root
