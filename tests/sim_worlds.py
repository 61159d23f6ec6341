"""Small hand-built worlds for the simulator's tests (no generator involved)."""

from __future__ import annotations

import math

from schemas.geometry import Pose2D
from schemas.world import Bounds, Branch, Canopy, Fruit, Leaf, Obstacle, Tree, Trunk, World


def one_tree_world(fruits: list[Fruit] | None = None, obstacles: list[Obstacle] | None = None,
                   start: Pose2D | None = None) -> World:
    """A tree at (2, 0) with one branch and two leaves; the robot in the lane at y = -1.5."""
    tree = Tree(
        id="tree1",
        trunk=Trunk(position=(2.0, 0.0), radius=0.1, height=2.0),
        canopy=Canopy(center=(2.0, 0.0, 1.6), radii=(0.8, 0.8, 0.6)),
        branches=[Branch(start=(2.0, 0.0, 1.2), end=(2.0, -0.5, 1.5), radius=0.03)],
        foliage=[Leaf(center=(2.3, 0.0, 1.8), radius=0.25),
                 Leaf(center=(1.7, 0.2, 1.7), radius=0.2)],
        nominal_stop=Pose2D(x=2.0, y=-1.2, yaw=math.pi / 2),
    )
    return World(
        name="one-tree", seed=0,
        bounds=Bounds(x_min=-5.0, x_max=8.0, y_min=-4.0, y_max=3.0),
        robot_start=start or Pose2D(x=0.0, y=-1.5, yaw=0.0),
        trees=[tree],
        fruits=fruits if fruits is not None else [
            Fruit(id="fruit1", tree_id="tree1", position=(2.2, -0.6, 1.3), radius=0.04)],
        obstacles=obstacles or [],
    )
