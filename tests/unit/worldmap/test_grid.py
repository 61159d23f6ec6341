"""The occupancy grid: from the world file (trunks, boxes, the map edge) and from a lidar scan."""

from __future__ import annotations

import base64
import math

import numpy as np

from schemas.base import Header, Time
from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D
from schemas.sim import LaserScan
from schemas.world import Bounds, Canopy, Fruit, Obstacle, Tree, Trunk, World
from worldmap.footprint import Footprint
from worldmap.grid import LIDAR_RETURN, MAP_EDGE, grid_from_scan, grid_from_world

RES = 0.05


def tree(tree_id: str, x: float, radius: float = 0.1) -> Tree:
    return Tree(id=tree_id, trunk=Trunk(position=(x, 0.0), radius=radius, height=1.2),
                canopy=Canopy(center=(x, 0.0, 1.2), radii=(0.7, 0.55, 0.5)),
                nominal_stop=Pose2D(x=x, y=-1.3, yaw=math.pi / 2))


def orchard(obstacles: list[Obstacle] = ()) -> World:
    return World(name="test", seed=0, bounds=Bounds(x_min=-2, x_max=10, y_min=-3.5, y_max=1.5),
                 robot_start=Pose2D(x=-1, y=-1.3, yaw=0),
                 trees=[tree("t1", 0.0), tree("t2", 3.5), tree("t3", 7.0)],
                 fruits=[Fruit(id="f1", tree_id="t2", position=(3.5, -1.0, 0.3), radius=0.04)],
                 obstacles=list(obstacles))


def test_trunk_is_occupied_and_lane_is_free() -> None:
    grid = grid_from_world(orchard(), RES)
    assert grid.occupied_at(np.array([3.5]), np.array([0.0]))[0]
    assert grid.name_at(3.55, 0.05) == "t2's trunk"
    lane_x, lane_y = np.meshgrid(np.arange(-1.5, 9.5, 0.1), np.arange(-3.0, -0.5, 0.1))
    assert not grid.occupied_at(lane_x.ravel(), lane_y.ravel()).any()
    # fruits are ground truth, never obstacles: the one hanging over the lane leaves it free
    assert not grid.occupied_at(np.array([3.5]), np.array([-1.0]))[0]


def test_trunk_cells_cover_the_circle_but_not_much_more() -> None:
    grid = grid_from_world(orchard(), RES)
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    rim_x, rim_y = 3.5 + 0.099 * np.cos(angles), 0.099 * np.sin(angles)
    assert grid.occupied_at(rim_x, rim_y).all()
    far_x, far_y = 3.5 + (0.1 + 1.5 * RES) * np.cos(angles), (0.1 + 1.5 * RES) * np.sin(angles)
    assert not grid.occupied_at(far_x, far_y).any()


def test_rotated_box_and_map_edge() -> None:
    crate = Obstacle(id="crate1", center=(2.0, -2.5, 0.2), size=(1.0, 0.2, 0.4), yaw=math.pi / 4)
    grid = grid_from_world(orchard([crate]), RES)
    along = np.linspace(-0.49, 0.49, 20)
    on_x, on_y = 2.0 + along * math.cos(math.pi / 4), -2.5 + along * math.sin(math.pi / 4)
    assert grid.occupied_at(on_x, on_y).all()
    assert grid.name_at(2.0, -2.5) == "obstacle crate1"
    # a point the unrotated box would cover, well outside the rotated one
    assert not grid.occupied_at(np.array([2.45]), np.array([-2.45 - 0.35]))[0]
    assert grid.name_at(-2.04, 0.0) == MAP_EDGE and grid.name_at(50.0, 0.0) == MAP_EDGE
    assert grid.occupied_at(np.array([10.01, 3.0]), np.array([0.0, 1.51])).all()


def test_clearance_is_the_distance_to_the_nearest_obstacle() -> None:
    grid = grid_from_world(orchard(), RES)
    # straight below t2 the nearest obstacle is its trunk, 1.0 - 0.1 m away (to a cell)
    assert abs(grid.clearance_at(3.5, -1.0) - 0.9) < 2 * RES


def test_footprint_collides_with_trunk_when_facing_it_too_close() -> None:
    grid = grid_from_world(orchard(), RES)
    padded = Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, 0.10)
    assert not padded.collides(3.5, -1.3, math.pi / 2)
    assert padded.collides(3.5, -0.65, math.pi / 2)
    contact = padded.contact(3.5, -0.65, math.pi / 2)
    assert contact is not None and contact.what == "t2's trunk"
    # turned along the lane at the same spot the footprint is narrower in y and clears the trunk
    assert not padded.collides(3.5, -0.8, 0.0)


def test_occupancy_bytes_are_row_major_y_rows() -> None:
    grid = grid_from_world(orchard(), RES)
    cells = np.frombuffer(base64.b64decode(grid.occupancy_bytes()), np.uint8)
    cells = cells.reshape(grid.height, grid.width)
    row, col, _ = grid.cell_of(np.array([7.0]), np.array([0.0]))
    assert cells[row[0], col[0]] == 100 and set(np.unique(cells)) == {0, 100}


def scan_of_wall(wall_x: float, sensor: Pose2D) -> LaserScan:
    """A scan from `sensor` (facing +x) seeing a wall at x = wall_x over +-30 degrees."""
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    ranges = [float((wall_x - sensor.x) / math.cos(a)) if abs(a) <= math.pi / 6 else 31.0
              for a in angles]
    return LaserScan(header=Header(stamp=Time.now(), source="test", sequence=0), sim_time=1.0,
                     frame_id="laser", angle_min=-math.pi / 2, angle_max=math.pi / 2,
                     angle_increment=math.pi / 180, range_min=0.1, range_max=30.0, ranges=ranges)


def test_grid_from_scan_marks_returns_only() -> None:
    sensor = Pose2D(x=0.0, y=-1.0, yaw=0.0)
    grid = grid_from_scan(orchard().bounds, RES, scan_of_wall(4.0, sensor), sensor)
    beams = np.radians([-20, -10, 0, 10, 20])
    assert grid.occupied_at(np.full(beams.size, 4.0), -1.0 + 4.0 * np.tan(beams)).all()
    assert grid.name_at(4.0, -1.0) == LIDAR_RETURN
    assert not grid.occupied_at(np.array([2.0, 4.0]), np.array([-1.0, -3.4])).any()  # beam, miss


def test_scan_update_adds_to_the_world_grid() -> None:
    world_grid = grid_from_world(orchard(), RES)
    sensor = Pose2D(x=1.0, y=-1.5, yaw=0.0)
    updated = world_grid.with_scan(scan_of_wall(2.5, sensor), sensor)
    assert updated.occupied_at(np.array([2.5]), np.array([-1.5]))[0]
    assert not world_grid.occupied_at(np.array([2.5]), np.array([-1.5]))[0]  # a copy
    assert updated.name_at(3.5, 0.0) == "t2's trunk"
