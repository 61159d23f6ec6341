"""What navigation shows Foxglove: the grid as foxglove.Grid (cells where the grid has them) and
the surveyed orchard as a SceneUpdate (every trunk, branch, canopy and obstacle where the world
file puts it)."""

from __future__ import annotations

import base64

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from schemas.base import Header, Time
from schemas.navigation import GridView
from schemas.perception import SceneUpdate
from services.navigation.views import grid_view, world_scene
from services.sim.worldgen import generate_world
from worldmap.grid import grid_from_world

HEADER = Header(stamp=Time(sec=1, nsec=0), source="test", sequence=0)


def test_the_grid_view_holds_the_grids_cells_row_by_row() -> None:
    world = generate_world(3)
    grid = grid_from_world(world, 0.05)
    view = GridView(header=HEADER, **grid_view(Time(sec=1, nsec=0), grid))
    cells = np.frombuffer(base64.b64decode(view.data), np.uint8)
    assert len(cells) == view.row_stride * grid.height
    rows = cells.reshape(grid.height, view.column_count)
    np.testing.assert_array_equal(rows == 100, grid.occupied)
    assert view.pose.position.x == grid.origin_x and view.cell_size.x == grid.resolution
    # a trunk's centre is an occupied cell at its place in the rows
    x, y = world.trees[0].trunk.position
    row, column = int((y - grid.origin_y) / grid.resolution), int(
        (x - grid.origin_x) / grid.resolution)
    assert rows[row, column] == 100


def test_the_world_scene_has_every_tree_and_obstacle_in_place() -> None:
    world = generate_world(3)
    scene = SceneUpdate(header=HEADER, **world_scene(Time(sec=1, nsec=0), world))
    by_id = {e.id: e for e in scene.entities}
    assert set(by_id) == {f"world/{t.id}" for t in world.trees} | {
        f"world/{o.id}" for o in world.obstacles}
    tree = world.trees[0]
    entity = by_id[f"world/{tree.id}"]
    trunk = entity.cylinders[0]
    assert trunk.size.z == pytest.approx(tree.trunk.height)
    assert trunk.pose.position.z == pytest.approx(tree.trunk.height / 2)
    assert len(entity.cylinders) == 1 + len(tree.branches)
    # a branch's cylinder spans it: its axis (the pose's z) runs from start to end
    if tree.branches:
        branch, cylinder = tree.branches[0], entity.cylinders[1]
        q = cylinder.pose.orientation
        axis = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([0.0, 0.0, 1.0])
        start, end = np.array(branch.start), np.array(branch.end)
        np.testing.assert_allclose(axis, (end - start) / np.linalg.norm(end - start), atol=1e-9)
        centre = cylinder.pose.position
        np.testing.assert_allclose([centre.x, centre.y, centre.z], (start + end) / 2)
    canopy = entity.spheres[0]
    assert canopy.size.x == pytest.approx(2 * tree.canopy.radii[0])
