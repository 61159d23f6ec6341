"""The orchard's surveyed 2D map, shared by navigation and base placement.

`grid`: the occupancy grid built from the world's bounds, trunks and obstacles (never its fruits),
or from lidar returns; `footprint`: whether the Husky's padded footprint is clear at a pose in
the grid. The footprint's outline, its margin and the exact shape tests (the world file's check
and the simulator's bumper) are the contract's (`schemas.footprint`, `schemas.shapes`); the grid's
resolution, which both services default to, has its one definition here.
"""

GRID_RESOLUTION_M = 0.05  # cell edge (m) of the occupancy grid
