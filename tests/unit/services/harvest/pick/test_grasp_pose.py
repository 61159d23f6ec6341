"""Grasp poses after the paper (3.3) and the joints chosen for them, checked by Pinocchio's FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.harvest.arm import ik
from services.harvest.pick.grasp_pose import (
    APPROACH_STEP_RAD,
    IK_ITERATIONS,
    SAME_BRANCH_RAD,
    grasp_pose,
    solve_grasp,
)
from tests.unit.services.harvest.pick.conftest import STOW, tcp_in_link0

POSITION_TOL_M = 1e-3
ANGLE_TOL_RAD = math.radians(0.5)


def test_the_tool_faces_forward_yawed_to_the_fruit_and_backs_off_5_cm() -> None:
    pose = grasp_pose(np.array([0.5, -0.3, 0.8]))
    assert pose.yaw == pytest.approx(math.atan2(-0.3, 0.5))
    np.testing.assert_allclose(pose.approach, [math.cos(pose.yaw), math.sin(pose.yaw), 0.0])
    np.testing.assert_allclose(pose.fruit - pose.pre_grasp, 0.05 * pose.approach)
    tilted = grasp_pose(np.array([0.5, -0.3, 0.8]), pitch_rad=math.radians(20))
    assert tilted.yaw == pytest.approx(pose.yaw)
    assert math.degrees(math.asin(tilted.approach[2])) == pytest.approx(20.0)


@pytest.fixture(scope="module")
def choices(orchard):
    return [solve_grasp(orchard.scene, fruit, STOW) for fruit in orchard.fruits]


def test_the_chosen_joints_reach_the_poses_within_limits_and_free(orchard, choices) -> None:
    assert all(c is not None for c in choices)
    kinematics = orchard.scene.kinematics
    for choice in choices:
        for q, target in ((choice.pre_grasp, choice.pose.pre_grasp),
                          (choice.grasp, choice.pose.fruit)):
            position, approach = tcp_in_link0(q)
            assert np.linalg.norm(position - target) < POSITION_TOL_M
            assert math.acos(min(1.0, float(approach @ choice.pose.approach))) < ANGLE_TOL_RAD
            assert kinematics.within_limits(q) and orchard.scene.valid(q)
        assert orchard.scene.motion_valid(choice.pre_grasp, choice.grasp, APPROACH_STEP_RAD)


def test_the_chosen_solution_moves_least_of_the_valid_ones(orchard, choices) -> None:
    assert max(len(c.alternatives) for c in choices) > 1  # there was a choice to make
    for choice in choices:
        moves = np.linalg.norm(choice.alternatives - STOW, axis=1)
        assert choice.displacement == pytest.approx(moves.min())
        np.testing.assert_array_equal(choice.alternatives[0], choice.pre_grasp)
        assert all(orchard.scene.valid(q) for q in choice.alternatives)
        assert choice.pre_grasp[5] == choice.grasp[5]
        if choice.grasp[5] != STOW[5]:  # the roll is free: kept unless it collides
            kept = [np.append(q[:5], STOW[5]) for q in (choice.pre_grasp, choice.grasp)]
            assert not (all(orchard.scene.valid(q) for q in kept)
                        and orchard.scene.motion_valid(*kept, APPROACH_STEP_RAD))


def test_random_restarts_find_no_valid_pick_nearer_than_the_chosen_one(orchard, choices) -> None:
    """An oracle: IK from 300 random seeds, each solution kept with joint5 where it is now when
    its pre-grasp, grasp and the move between are valid; none moves less than the choice."""
    scene, kinematics = orchard.scene, orchard.scene.kinematics
    rng = np.random.default_rng(5)
    for choice in choices:
        pose = choice.pose
        seeds = rng.uniform(kinematics.lower, kinematics.upper, (300, 6))
        seeds[:, 5] = STOW[5]
        pre = ik.solve(kinematics, seeds, np.tile(pose.pre_grasp, (300, 1)),
                       np.tile(pose.approach, (300, 1)), 30)
        rows = pre.converged & kinematics.within_limits(pre.q)
        q_pre = pre.q[rows]
        grasp = ik.solve(kinematics, q_pre, np.tile(pose.fruit, (len(q_pre), 1)),
                         np.tile(pose.approach, (len(q_pre), 1)), IK_ITERATIONS)
        for a, b, ok in zip(q_pre, grasp.q, grasp.converged, strict=True):
            same_branch = np.all(np.abs(a[:5] - b[:5]) <= SAME_BRANCH_RAD)
            if ok and same_branch and scene.valid(a) and scene.motion_valid(a, b,
                                                                             APPROACH_STEP_RAD):
                assert np.linalg.norm(a - STOW) >= choice.displacement - 1e-3
