"""The orchard's surveyed 2D map, shared by navigation and base placement.

`grid`: the occupancy grid built from the world's bounds, trunks and obstacles (never its fruits),
or from lidar returns; `footprint`: whether the Husky's padded footprint is clear at a pose in
the grid; `shapes`: the same footprint tested exactly against circles and boxes (the world file's
check and the simulator's bumper). Each constant both services default to has its one definition
here; the world file's stops and the harvest stations derive their clearance from the margin.
"""

GRID_RESOLUTION_M = 0.05  # cell edge (m) of the occupancy grid
FOOTPRINT_MARGIN_M = 0.10  # padding (m) around the Husky footprint that a pose must keep clear
