"""The pick's own grasp test at a candidate station, for base placement to ask: the map's model
of the arm knows no trees, the pick's scene has their trunks and branches and the world's posts
and crates."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

import description
from schemas.geometry import Pose2D
from schemas.world import Obstacle, Tree
from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.scene import PlanningScene, map_to_arm_base, world_obstacles

Base = tuple[float, float, float]  # base_link x, y, yaw in `map`


def station_grasp_check(trees: Sequence[Tree], obstacles: Sequence[Obstacle]
                        ) -> Callable[[Base, np.ndarray], bool]:
    """`check(base, fruit in map)`: whether the pick's IK finds a collision-free grasp from the
    stowed arm on a base at `base`. One scene per base pose, built when first asked: a planning
    call asks about many fruits from each of few poses."""
    scenes: dict[Base, tuple[Pose2D, PlanningScene]] = {}
    stow = np.array(description.STOW_JOINTS)

    def check(base: Base, fruit: np.ndarray) -> bool:
        if base not in scenes:
            pose = Pose2D(x=base[0], y=base[1], yaw=base[2])
            scenes[base] = pose, PlanningScene(world_obstacles(trees, obstacles, pose))
        pose, scene = scenes[base]
        return solve_grasp(scene, map_to_arm_base(fruit[None], pose)[0], stow) is not None

    return check
