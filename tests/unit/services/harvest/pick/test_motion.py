"""RRT-Connect, shortcut and timing: collision-free everywhere, around a trunk, reproducible."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.motion import (
    MotionPlanningError,
    MotionSettings,
    path_length,
    plan_motion,
)
from services.harvest.pick.scene import PlanningScene, Rod
from tests.unit.services.harvest.pick.conftest import STOW, densely_valid

SWEEP_START = np.array([1.3, -0.3, -1.8, 0.0, -1.0, 0.0])  # the hand low, to the left front
SWEEP_GOAL = SWEEP_START * [-1, 1, 1, 1, 1, 1]  # the same to the right front
TRUNK = Rod("trunk", np.array([0.55, 0.0, -0.4]), np.array([0.55, 0.0, 1.2]), 0.08, False)


@pytest.fixture(scope="module")
def blocked() -> tuple[PlanningScene, PlanningScene]:
    """A trunk straight ahead (padded, as planned, and bare, as checked)."""
    return PlanningScene([TRUNK]), PlanningScene([TRUNK], padding_m=0.0)


@pytest.fixture(scope="module")
def detour(blocked):
    return plan_motion(blocked[0], SWEEP_START, SWEEP_GOAL)


@pytest.fixture(scope="module")
def to_fruit(orchard):
    """Planned to the first fruit whose pre-grasp a straight move from the stow reaches, so that
    planning's answer can be compared with the straight one."""
    step = MotionSettings().check_step_rad
    goal = next(choice.pre_grasp for choice in (solve_grasp(orchard.scene, fruit, STOW)
                                                  for fruit in orchard.fruits)
                if orchard.scene.motion_valid(STOW, choice.pre_grasp, step))
    return plan_motion(orchard.scene, STOW, goal, MotionSettings(straight_first=False))


def _all_valid(scene: PlanningScene, plan) -> None:
    kinematics = scene.kinematics
    for path in (plan.planned, plan.path, plan.trajectory.positions):
        assert np.all(kinematics.within_limits(path))
        assert densely_valid(scene, path)


def test_a_trunk_between_start_and_goal_forces_a_detour(blocked, detour) -> None:
    planning, bare = blocked
    assert planning.valid(SWEEP_START) and planning.valid(SWEEP_GOAL)
    assert not densely_valid(bare, np.array([SWEEP_START, SWEEP_GOAL]))
    assert len(detour.path) > 2
    _all_valid(bare, detour)


def test_every_state_to_a_fruit_is_free_and_the_ends_are_the_asked_ones(orchard,
                                                                        to_fruit) -> None:
    _all_valid(orchard.bare, to_fruit)
    goal = to_fruit.planned[-1]
    for path in (to_fruit.planned, to_fruit.path, to_fruit.trajectory.positions):
        np.testing.assert_allclose(path[0], STOW, atol=1e-9)
        np.testing.assert_allclose(path[-1], goal, atol=1e-9)


def test_the_shortest_candidate_is_kept_and_shortcutting_shortens_it(detour, to_fruit) -> None:
    for plan in (detour, to_fruit):
        assert len(plan.candidate_lengths) == MotionSettings().candidates
        assert path_length(plan.planned) == pytest.approx(min(plan.candidate_lengths))
        assert path_length(plan.path) <= path_length(plan.planned) + 1e-9


def test_the_same_seed_gives_the_same_motion_and_another_seed_another(blocked, detour) -> None:
    again = plan_motion(blocked[0], SWEEP_START, SWEEP_GOAL)
    for name in ("planned", "path"):
        np.testing.assert_array_equal(getattr(again, name), getattr(detour, name))
    np.testing.assert_array_equal(again.trajectory.positions, detour.trajectory.positions)
    other = plan_motion(blocked[0], SWEEP_START, SWEEP_GOAL,
                        dataclasses.replace(MotionSettings(), seed=7), shortcut=False)
    assert other.candidate_lengths != detour.candidate_lengths


def test_a_free_straight_move_is_taken_without_planning_and_equals_the_shortcut(orchard,
                                                                                to_fruit) -> None:
    goal = to_fruit.planned[-1]
    assert orchard.scene.motion_valid(STOW, goal, MotionSettings().check_step_rad)
    straight = plan_motion(orchard.scene, STOW, goal)
    assert straight.candidate_lengths == (pytest.approx(np.linalg.norm(goal - STOW)),)
    np.testing.assert_allclose(straight.path, to_fruit.path, atol=1e-12)
    np.testing.assert_allclose(straight.trajectory.positions, to_fruit.trajectory.positions,
                               atol=1e-12)


def test_an_invalid_goal_is_refused_with_the_reason(blocked) -> None:
    inside = np.array([0.0, -0.5, -1.5, 0.0, -1.0, 0.0])
    tcp = blocked[0].kinematics.frames(inside[None]).tool_position[:, 0]
    up = np.array([0.0, 0.0, 0.3])
    scene = PlanningScene([Rod("post", tcp - up, tcp + up, 0.05, False)])
    with pytest.raises(MotionPlanningError, match=r"goal .* collides: .*post"):
        plan_motion(scene, STOW, inside)
