"""A world's visibility ceiling: the share of its fruits that show in some view the arm's camera
can take from some base pose the robot can reach (the label rule of the detector's dataset: at
least 25 px and a quarter of the fruit's disc). No system can harvest what no camera sees, so
this bounds every success rate; it reads the truth (the fruits, segmentation masks) and is for
evaluation only.

The sweep: at each tree, each of its two stops (the lane's and the far lane's) slid along the
row by `offsets_m` and backed off from the canopy by `backoffs_m`, every pose whose footprint is
clear in navigation's grid (its own margin), and from each the harvest service's look poses,
rendered by the simulator's camera as built (the robot moved there, arm and all).

Of the fruits some view shows, `reachable` counts those the pick's own IK (the harvest's
grasp test, with the surveyed trees, posts and crates) finds a collision-free grasp for from some
clear base pose: the sweep's, or one facing the fruit from either lane at 0.35-0.65 m from the
arm base, slid and turned a little (the harvest's own search, placement/ik_search.py, on a finer
grid). A fruit beyond that (the generator's highest hang 1.6-1.75 m
up, a metre above the shoulder at the edge of the arm's reach) no system here can harvest.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from evaluation.labelled_views import LabelRule, label_view
from schemas import footprint
from schemas.footprint import FOOTPRINT_MARGIN_M
from schemas.geometry import Pose2D
from schemas.world import Tree, World
from services.harvest.arm.kinematics import arm_kinematics
from services.harvest.config import LOOK_JOINTS
from services.harvest.pick.station_check import station_grasp_check
from services.harvest.placement.ik_search import IkSearch, facing_poses
from services.sim.config import SimConfig
from services.sim.simulator import Simulator
from worldmap.footprint import Footprint
from worldmap.grid import grid_from_world

OFFSETS_M = (-0.9, -0.6, -0.3, 0.0, 0.3, 0.6, 0.9)
BACKOFFS_M = (0.0, 0.25)
GRID_M = 0.05
REACH_SEARCH = IkSearch(along_m=(0.0, -0.15, 0.15, -0.3, 0.3))  # finer than the harvest's
RULE = LabelRule()  # the detector dataset's


@dataclass(frozen=True)
class Ceiling:
    fruits: int
    visible: int
    reachable: int  # of the visible: with a grasp from some clear base pose
    per_tree: dict[str, tuple[int, int, int]]  # tree id: (visible, reachable, fruits)
    bases: int
    views: int
    # which fruits, sorted: to hold a run's harvest against, fruit by fruit
    visible_ids: tuple[str, ...] = ()
    reachable_ids: tuple[str, ...] = ()

    @property
    def share(self) -> float:
        return self.visible / self.fruits if self.fruits else 1.0

    def as_dict(self) -> dict:
        return {"fruits": self.fruits, "visible": self.visible, "share": round(self.share, 4),
                "reachable": self.reachable,
                "per_tree": {t: {"visible": v, "reachable": r, "fruits": f}
                             for t, (v, r, f) in self.per_tree.items()},
                "bases": self.bases, "views": self.views,
                "visible_ids": list(self.visible_ids), "reachable_ids": list(self.reachable_ids)}


def _footprint(world: World) -> Footprint:
    return Footprint(grid_from_world(world, GRID_M), footprint.FOOTPRINT_LENGTH,
                     footprint.FOOTPRINT_WIDTH, FOOTPRINT_MARGIN_M)


def sweep_bases(world: World, tree: Tree, offsets_m=OFFSETS_M,
                backoffs_m=BACKOFFS_M) -> list[Pose2D]:
    footprint = _footprint(world)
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
    reachable = _reachable(world, [f for f in world.fruits if f.id in seen])
    per_tree = {t.id: tuple(sum(1 for f in world.fruits if f.tree_id == t.id and f.id in ids)
                            for ids in (seen, reachable, {f.id for f in world.fruits}))
                for t in world.trees}
    return Ceiling(len(world.fruits), len(seen), len(reachable), per_tree, bases, views,
                   tuple(sorted(seen)), tuple(sorted(reachable)))


def _reachable(world: World, fruits) -> set[str]:
    """The ids of `fruits` the pick's IK grasps from some clear base pose."""
    check = station_grasp_check(world.trees, world.obstacles)
    footprint = _footprint(world)
    trees = {t.id: t for t in world.trees}
    arm = np.asarray(arm_kinematics().base_in_root.translation, float)[:2]
    out = set()
    for fruit in fruits:
        position = np.array(fruit.position)
        sweep = [(p.x, p.y, p.yaw) for p in sweep_bases(world, trees[fruit.tree_id])]
        tree = trees[fruit.tree_id]
        facing = (b for b in facing_poses(position, (tree.nominal_stop.yaw, tree.far_stop.yaw),
                                          arm, REACH_SEARCH) if not footprint.collides(*b))
        if any(check(b, position) for b in itertools.chain(sweep, facing)):
            out.add(fruit.id)
    return out
