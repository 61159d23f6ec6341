"""A reduced map (0.16 m voxels, 12 orientations), built once for every reach test."""

from __future__ import annotations

import pytest

from services.harvest.reach.build import build_map
from services.harvest.reach.config import MapConfig

SMALL = MapConfig(resolution=0.16, orientations=12, seed_samples=60_000)


@pytest.fixture(scope="session")
def small_map():
    return build_map(SMALL)


@pytest.fixture(scope="session")
def map_file(small_map, tmp_path_factory):
    return small_map.save(tmp_path_factory.mktemp("maps") / "small.npz")
