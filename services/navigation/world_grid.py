"""The occupancy grid of the world file, the map every plan starts from."""

from __future__ import annotations

import logging
import time

from schemas.world import World
from worldmap.grid import Grid, grid_from_world

log = logging.getLogger(__name__)


def world_grid(world: World, resolution_m: float) -> Grid:
    """The grid, logged with how long it took to build: the slow part of a start."""
    began = time.perf_counter()
    grid = grid_from_world(world, resolution_m)
    log.info("grid %dx%d at %.2f m built in %.1f ms", grid.width, grid.height,
             grid.resolution, (time.perf_counter() - began) * 1e3)
    return grid
