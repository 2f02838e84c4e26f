"""Shared fixtures: a tiny built-in dataset, made once per test session."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def builtin_dataset(tmp_path_factory):
    """Two houses, four episodes each, in habitat's layout (val split)."""
    from imaginenav.world.dataset import make_dataset

    root = tmp_path_factory.mktemp("builtin")
    make_dataset(root, split="val", num_houses=2, episodes_per_house=4, seed=0, progress=False)
    return root
