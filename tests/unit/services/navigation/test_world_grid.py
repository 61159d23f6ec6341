"""The grid navigation starts from: the world file's grid at the configured resolution, and a
log line saying what was built and how fast."""

from __future__ import annotations

import logging

import numpy as np

from services.navigation.world_grid import world_grid
from tests.sim_worlds import one_tree_world
from worldmap.grid import grid_from_world


def test_the_world_becomes_a_grid_at_its_resolution_and_says_so(caplog) -> None:
    world = one_tree_world()  # bounds x -5..8, y -4..3
    with caplog.at_level(logging.INFO, logger="services.navigation.world_grid"):
        grid = world_grid(world, 0.1)
    # 13 m by 7 m at 0.1 m, and the map edge's two cells on each side
    assert (grid.width, grid.height, grid.resolution) == (134, 74, 0.1)
    assert np.array_equal(grid.labels, grid_from_world(world, 0.1).labels)
    assert caplog.messages[-1].startswith("grid 134x74 at 0.10 m built in ")
