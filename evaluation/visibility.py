"""A world's visibility ceiling: the share of its fruits that show in some view the arm's camera
can take from some base pose the robot can reach (the label rule of the detector's dataset: at
least 25 px and a quarter of the fruit's disc). No system can harvest what no camera sees, so
this bounds every success rate; it reads the truth (the fruits, segmentation masks) and is for
evaluation only.

The sweep: at each tree, each of its two stops (the lane's and the far lane's) slid along the
row by `offsets_m` and backed off from the canopy by `backoffs_m`, every pose whose footprint is
clear in navigation's grid (its own margin), and from each the harvest service's look poses,
rendered by the simulator's camera as built (the robot moved there, arm and all).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import description
from evaluation.labelled_views import LabelRule, label_view
from schemas.geometry import Pose2D
from schemas.world import Tree, World
from services.harvest.config import LOOK_JOINTS
from services.sim.config import SimConfig
from services.sim.simulator import Simulator
from worldmap import FOOTPRINT_MARGIN_M
from worldmap.footprint import Footprint
from worldmap.grid import grid_from_world

OFFSETS_M = (-0.9, -0.6, -0.3, 0.0, 0.3, 0.6, 0.9)
BACKOFFS_M = (0.0, 0.25)
GRID_M = 0.05
RULE = LabelRule()  # the detector dataset's


@dataclass(frozen=True)
class Ceiling:
    fruits: int
    visible: int
    per_tree: dict[str, tuple[int, int]]  # tree id: (visible, fruits)
    bases: int
    views: int

    @property
    def share(self) -> float:
        return self.visible / self.fruits if self.fruits else 1.0

    def as_dict(self) -> dict:
        return {"fruits": self.fruits, "visible": self.visible, "share": round(self.share, 4),
                "per_tree": {t: {"visible": v, "fruits": f}
                             for t, (v, f) in self.per_tree.items()},
                "bases": self.bases, "views": self.views}


def sweep_bases(world: World, tree: Tree, offsets_m=OFFSETS_M,
                backoffs_m=BACKOFFS_M) -> list[Pose2D]:
    footprint = Footprint(grid_from_world(world, GRID_M), description.FOOTPRINT_LENGTH,
                          description.FOOTPRINT_WIDTH, FOOTPRINT_MARGIN_M)
    poses = []
    for stop in (tree.nominal_stop, tree.far_stop):
        along = (math.cos(stop.yaw - math.pi / 2), math.sin(stop.yaw - math.pi / 2))
        back = (-math.cos(stop.yaw), -math.sin(stop.yaw))
        for d in offsets_m:
            for b in backoffs_m:
                pose = Pose2D(x=stop.x + d * along[0] + b * back[0],
                              y=stop.y + d * along[1] + b * back[1], yaw=stop.yaw)
                if world.bounds.contains(pose.x, pose.y) and not footprint.collides(
                        pose.x, pose.y, pose.yaw):
                    poses.append(pose)
    return poses


def visibility_ceiling(world: World, sim_seed: int = 0, rule: LabelRule = RULE,
                       look_joints=LOOK_JOINTS, offsets_m=OFFSETS_M,
                       backoffs_m=BACKOFFS_M) -> Ceiling:
    sim = Simulator(world, SimConfig(world=world.name, seed=sim_seed, state_file=None))
    try:
        fruits = {sim.scene.fruits[f.id]: (f.id, np.array(f.position), f.radius)
                  for f in world.fruits}
        seen: set[str] = set()
        bases = views = 0
        for tree in world.trees:
            for base in sweep_bases(world, tree, offsets_m, backoffs_m):
                bases += 1
                sim.robot.set_base(base)
                for joints in look_joints:
                    sim.robot.set_arm(joints)
                    capture, pose = sim.capture(segmentation=True)
                    assert capture.bodies is not None
                    truth = sim.camera_truth
                    views += 1
                    seen |= {label.fruit_id for label in label_view(
                        capture.bodies, pose, truth.fx, truth.fy, fruits, rule)
                        if not label.ignore}
    finally:
        sim.close()
    per_tree = {t.id: (sum(1 for f in world.fruits if f.tree_id == t.id and f.id in seen),
                       sum(1 for f in world.fruits if f.tree_id == t.id)) for t in world.trees}
    return Ceiling(len(world.fruits), len(seen), per_tree, bases, views)
