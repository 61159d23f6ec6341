"""The grasp and pre-grasp poses of a fruit, and the joints that reach them (paper 3.3).

Perception gives a fruit's centre but no orientation, so the tool faces forward, yawed towards
the fruit: the approach axis (tcp z) is horizontal and points from the arm's base axis through
the fruit, at yaw atan2(y, x) of the fruit in link0. The grasp puts the tcp on the fruit's
centre; the pre-grasp stands `offset` (0.05 m) back along the approach axis, where the joint-space
motion ends before the straight approach. Where no joints reach a fruit that way, the axis tilts
up or down (`pitches_deg`, the paper's level approach first).

IK solves the 5 equations of position and approach axis (`arm.ik`) from several seeds: the
current joints and the nearest forward-kinematics sample of each of the 8 shoulder/elbow/wrist
branches. joint5 only rolls the tool about the approach axis, so it is free: it stays where it is
unless that roll collides. A solution counts when its pre-grasp and grasp joints are within the
limits, collision-free, on one branch and joined by a collision-free straight joint move; of
those, the one nearest the current joints (Euclidean joint displacement, the planner's metric)
is chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from services.harvest.arm import ik
from services.harvest.arm.kinematics import ArmKinematics
from services.harvest.pick.scene import PlanningScene

PRE_GRASP_OFFSET_M = 0.05
PITCHES_DEG = (0.0, 20.0, -20.0, 40.0, -40.0)
SEED_SAMPLES = 50_000
SEED_TABLE_SEED = 0
IK_ITERATIONS = 15
ROLL_STEP_RAD = math.pi / 8  # joint5 tried at multiples of this away from where it is
APPROACH_STEP_RAD = 0.01  # collision checks along the pre-grasp -> grasp joint move
SAME_BRANCH_RAD = 0.5  # a grasp solution this close in every joint is the pre-grasp's branch
_SAME_SOLUTION_RAD = 1e-3


@dataclass(frozen=True)
class GraspPose:
    """Where the tcp grasps a fruit in link0: its centre, approached along `approach`."""

    fruit: np.ndarray  # (3,)
    approach: np.ndarray  # (3,) unit
    offset_m: float = PRE_GRASP_OFFSET_M

    @property
    def yaw(self) -> float:
        return math.atan2(self.approach[1], self.approach[0])

    @property
    def pre_grasp(self) -> np.ndarray:
        return self.fruit - self.offset_m * self.approach


@dataclass(frozen=True)
class GraspJoints:
    """The chosen joints for a pick and the other valid pre-grasp solutions."""

    pose: GraspPose
    pre_grasp: np.ndarray  # (6,)
    grasp: np.ndarray  # (6,)
    displacement: float  # |pre_grasp - current|, rad
    alternatives: np.ndarray  # (K, 6) every valid pre-grasp solution, the chosen one first


def grasp_pose(fruit: np.ndarray, pitch_rad: float = 0.0,
               offset_m: float = PRE_GRASP_OFFSET_M) -> GraspPose:
    """The paper's pose: approach level (or tilted up by pitch_rad), yawed towards the fruit."""
    fruit = np.asarray(fruit, dtype=float)
    yaw = math.atan2(fruit[1], fruit[0])
    approach = np.array([math.cos(pitch_rad) * math.cos(yaw), math.cos(pitch_rad) * math.sin(yaw),
                         math.sin(pitch_rad)])
    return GraspPose(fruit, approach, offset_m)


def solve_grasp(scene: PlanningScene, fruit: np.ndarray, current: np.ndarray,
                pitches_deg: tuple[float, ...] = PITCHES_DEG,
                offset_m: float = PRE_GRASP_OFFSET_M) -> GraspJoints | None:
    """The least-displacement valid joints for a fruit centre in link0, trying the pitches in
    order; None where no pitch has any."""
    current = np.asarray(current, dtype=float)
    poses = [grasp_pose(fruit, math.radians(pitch), offset_m) for pitch in pitches_deg]
    for pose, pre in zip(poses, _pre_grasps(scene.kinematics, poses, current), strict=True):
        choice = _choose(scene, pose, pre, current)
        if choice is not None:
            return choice
    return None


def _pre_grasps(kinematics: ArmKinematics, poses: list[GraspPose],
                current: np.ndarray) -> list[np.ndarray]:
    """Each pose's distinct pre-grasp IK solutions, from the current joints and the nearest
    sample of each branch: every pose in one batched solve (rows are independent), since a
    fruit that no pitch reaches costs all of them and a solve's cost is mostly per call."""
    positions = np.array([pose.pre_grasp for pose in poses])
    axes = np.array([pose.approach for pose in poses])
    seeds, distance = seed_table(kinematics).by_branch(positions, axes, np.inf)
    starts = [np.vstack([current[None], seeds[np.isfinite(distance[:, k]), k]])
              for k in range(len(poses))]
    owner = np.repeat(np.arange(len(poses)), [len(s) for s in starts])
    solution = ik.solve(kinematics, np.vstack(starts), positions[owner], axes[owner],
                        IK_ITERATIONS)
    valid = solution.converged & kinematics.within_limits(solution.q)
    return [_distinct(solution.q[valid & (owner == k)]) for k in range(len(poses))]


def _choose(scene: PlanningScene, pose: GraspPose, pre: np.ndarray,
            current: np.ndarray) -> GraspJoints | None:
    """Of the pre-grasp solutions `pre`, the least-displacement one whose grasp and straight
    approach check out, with the others as alternatives; None where none does."""
    if len(pre) == 0:
        return None
    kinematics = scene.kinematics
    grasp = ik.solve(kinematics, pre, np.repeat(pose.fruit[None], len(pre), 0),
                     np.repeat(pose.approach[None], len(pre), 0), IK_ITERATIONS)
    pairs = []
    near = np.all(np.abs(grasp.q[:, :5] - pre[:, :5]) <= SAME_BRANCH_RAD, axis=1)
    for q_pre, q_grasp, ok in zip(pre, grasp.q, grasp.converged & near, strict=True):
        roll = _free_roll(scene, q_pre, q_grasp, current[5]) if ok else None
        if roll is not None:
            pairs.append((_with_roll(q_pre, roll), _with_roll(q_grasp, roll)))
    if not pairs:
        return None
    displacement = [float(np.linalg.norm(p - current)) for p, _ in pairs]
    order = np.argsort(displacement, kind="stable")
    best = pairs[order[0]]
    return GraspJoints(pose, best[0], best[1], displacement[order[0]],
                       np.array([pairs[i][0] for i in order]))


def _distinct(q: np.ndarray) -> np.ndarray:
    """q without rows that repeat an earlier one in joint0..joint4 (joint5 is set later)."""
    kept: list[np.ndarray] = []
    for row in q:
        if all(np.max(np.abs(row[:5] - k[:5])) > _SAME_SOLUTION_RAD for k in kept):
            kept.append(row)
    return np.array(kept).reshape(-1, 6)


def _free_roll(scene: PlanningScene, q_pre: np.ndarray, q_grasp: np.ndarray,
               near: float) -> float | None:
    """The joint5 value nearest `near` at which the pre-grasp, the grasp and the straight move
    between them are valid, or None."""
    upper = scene.kinematics.upper[5]
    turns = round(2 * math.pi / ROLL_STEP_RAD)
    steps = ROLL_STEP_RAD * np.arange(-turns, turns + 1)  # 0 exactly: joint5 stays put
    for roll in near + steps[np.argsort(np.abs(steps), kind="stable")]:
        if abs(roll) > upper:
            continue
        a, b = _with_roll(q_pre, roll), _with_roll(q_grasp, roll)
        if scene.valid(a) and scene.motion_valid(a, b, APPROACH_STEP_RAD):
            return float(roll)
    return None


def _with_roll(q: np.ndarray, roll: float) -> np.ndarray:
    q = np.array(q, dtype=float)
    q[5] = roll
    return q


@cache
def seed_table(kinematics: ArmKinematics) -> ik.SeedTable:
    """The IK seed table of a kinematics model, built once per process (~0.1 s)."""
    return ik.SeedTable(kinematics, SEED_SAMPLES, SEED_TABLE_SEED)
