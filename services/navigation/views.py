"""What a recording shows of navigation's world in Foxglove's 3D panel: its occupancy grid as a
foxglove.Grid, and the surveyed orchard (trunks, branches, canopies, posts, crates) as a
foxglove.SceneUpdate. Both are sent with every grid, so every recording starts with them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from schemas.base import Time
from schemas.world import World
from worldmap.grid import Grid

_BARK = {"r": 0.45, "g": 0.3, "b": 0.18, "a": 1.0}
_CANOPY = {"r": 0.2, "g": 0.6, "b": 0.2, "a": 0.25}
_OBSTACLE = {"r": 0.6, "g": 0.6, "b": 0.65, "a": 1.0}
_LEVEL = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def grid_view(stamp: Time, grid: Grid) -> dict[str, Any]:
    """foxglove.Grid fields (less our header): one uint8 cell a byte, row-major from the
    origin corner."""
    return {"timestamp": stamp, "frame_id": "map",
            "pose": {"position": {"x": grid.origin_x, "y": grid.origin_y, "z": 0.0},
                     "orientation": _LEVEL},
            "column_count": grid.width,
            "cell_size": {"x": grid.resolution, "y": grid.resolution},
            "row_stride": grid.width, "cell_stride": 1,
            "fields": [{"name": "occupancy", "offset": 0, "type": 1}],
            "data": grid.occupancy_bytes()}


def _pose(position, quaternion_xyzw=(0.0, 0.0, 0.0, 1.0)) -> dict[str, Any]:
    return {"position": dict(zip("xyz", (float(v) for v in position), strict=True)),
            "orientation": dict(zip("xyzw", (float(v) for v in quaternion_xyzw), strict=True))}


def _z_to(direction: np.ndarray) -> np.ndarray:
    rotation, _ = Rotation.align_vectors([direction], [[0.0, 0.0, 1.0]])
    return rotation.as_quat()


def world_scene(stamp: Time, world: World) -> dict[str, Any]:
    """foxglove.SceneUpdate fields: one entity a tree, one an obstacle."""
    entities = []
    for tree in world.trees:
        t = tree.trunk
        cylinders = [{"pose": _pose((*t.position, t.height / 2)),
                      "size": {"x": 2 * t.radius, "y": 2 * t.radius, "z": t.height},
                      "color": _BARK}]
        for b in tree.branches:
            start, end = np.array(b.start), np.array(b.end)
            length = float(np.linalg.norm(end - start))
            if length > 1e-6:
                cylinders.append({"pose": _pose((start + end) / 2, _z_to(end - start)),
                                  "size": {"x": 2 * b.radius, "y": 2 * b.radius, "z": length},
                                  "color": _BARK})
        c = tree.canopy
        entities.append({"timestamp": stamp, "frame_id": "map", "id": f"world/{tree.id}",
                         "cylinders": cylinders,
                         "spheres": [{"pose": _pose(c.center),
                                      "size": dict(zip("xyz", (2 * r for r in c.radii),
                                                       strict=True)), "color": _CANOPY}]})
    for o in world.obstacles:
        half = o.yaw / 2
        entities.append({"timestamp": stamp, "frame_id": "map", "id": f"world/{o.id}",
                         "cubes": [{"pose": _pose(o.center, (0, 0, math.sin(half),
                                                             math.cos(half))),
                                    "size": dict(zip("xyz", o.size, strict=True)),
                                    "color": _OBSTACLE}]})
    return {"entities": entities}
