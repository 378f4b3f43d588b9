"""Tests of the face and dense-forest scene families (planning/scenario_faces.py).

The families ``outcrop`` and ``forest`` share code with the new families; their scenes are
pinned by a digest of seeds 0–29 taken before that code was shared, so a refactor that
changes a single number of them fails here.
"""

from __future__ import annotations

import hashlib
import json

import pytest

from outcrop.planning.scenarios import generate

PINNED_SHA256 = {
    "outcrop": "b5af5a5a7728625c720bb0cecf101c5d352155cd95ee3ff174530bdc087867cc",
    "forest": "6398f78bec931e891e516381b02facf1ddd023c086e5820a19769c2b6622936a",
}


def scenes_digest(family: str, seeds: range) -> str:
    """SHA-256 of the JSON of ``family``'s scenes for ``seeds``, keys sorted."""
    digest = hashlib.sha256()
    for seed in seeds:
        digest.update(json.dumps(generate(family, seed), sort_keys=True).encode())
    return digest.hexdigest()


@pytest.mark.parametrize("family", sorted(PINNED_SHA256))
def test_shared_code_leaves_the_older_families_unchanged(family: str) -> None:
    assert scenes_digest(family, range(30)) == PINNED_SHA256[family]


def test_digest_sees_a_change_of_one_seed() -> None:
    assert scenes_digest("outcrop", range(1, 31)) != PINNED_SHA256["outcrop"]
