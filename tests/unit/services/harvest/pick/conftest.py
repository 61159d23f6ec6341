"""A pick's setting: the first tree of a generated world, the Husky at its nominal stop."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

import description
from services.harvest.pick.scene import PlanningScene, map_to_arm_base, world_obstacles
from services.sim.worldgen import generate_world

STOW = np.array(description.STOW_JOINTS)
DENSE_STEP_RAD = 0.005  # four times finer than the planner's checks


# The generator hangs fruit where trees carry it, not where the arm reaches: a world whose first
# tree has five fruits within an arm's length of the shoulder at its nominal stop (seed 11's has
# none), the closest the pick's poses and motions are tested on.
PICK_WORLD_SEED = 14
ARM_LENGTH_M = 0.8


@dataclass(frozen=True)
class Orchard:
    scene: PlanningScene
    bare: PlanningScene  # the same obstacles without the planner's padding
    fruits: np.ndarray  # (N, 3) the tree's fruits within ARM_LENGTH_M of the shoulder, in link0,
    # the nearest first


@pytest.fixture(scope="package")
def orchard() -> Orchard:
    world = generate_world(PICK_WORLD_SEED)
    tree = world.trees[0]
    obstacles = world_obstacles(world.trees, world.obstacles, tree.nominal_stop)
    local = map_to_arm_base(np.array([f.position for f in world.fruits if f.tree_id == tree.id]),
                            tree.nominal_stop)
    shoulder = np.array([0.0, 0.0, description.SHOULDER_HEIGHT_IN_LINK0])
    reach = np.linalg.norm(local - shoulder, axis=1)
    near = local[np.argsort(reach)][np.sort(reach) <= ARM_LENGTH_M]  # the nearest first
    return Orchard(PlanningScene(obstacles), PlanningScene(obstacles, padding_m=0.0), near)


def tcp_in_link0(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(tcp position, approach axis) in link0 by Pinocchio's own frame kinematics."""
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    base = data.oMf[model.getFrameId(description.ARM_BASE_FRAME)]
    tcp = base.inverse() * data.oMf[model.getFrameId(description.TOOL_FRAME)]
    return np.array(tcp.translation), np.array(tcp.rotation[:, 2])


def densely_valid(scene: PlanningScene, path: np.ndarray, step: float = DENSE_STEP_RAD) -> bool:
    """Every state on the polyline, at least every `step` rad."""
    for a, b in itertools.pairwise(path):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        if not all(scene.valid(a + (b - a) * i / count) for i in range(count + 1)):
            return False
    return True
