"""The pick's sequence against a fake arm that only follows orders: it must reach the fruit
with the tcp, close the gripper there, back out, and open it over the bin."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import description
from services.harvest.config import DROP_JOINTS
from services.harvest.pick.scene import PlanningScene
from services.harvest.pick.sequence import ArmFailed, Picker

MODEL = pin.buildModelFromUrdf(str(description.URDF_PATH))
TCP = MODEL.getFrameId(description.TOOL_FRAME)
LINK0 = MODEL.getFrameId(description.ARM_BASE_FRAME)


def _tcp_in_link0(q: np.ndarray) -> np.ndarray:
    data = MODEL.createData()
    pin.framesForwardKinematics(MODEL, data, np.asarray(q, float))
    return (data.oMf[LINK0].inverse() * data.oMf[TCP]).translation


class FakeArm:
    """Jumps to each trajectory's end; holds a fruit if the tcp closes within 1 cm of it."""

    def __init__(self, fruit: np.ndarray, fail_moves: bool = False) -> None:
        self.q = np.array(description.STOW_JOINTS)
        self.fruit, self.fail_moves = fruit, fail_moves
        self.log: list[str] = []
        self.holding = False

    def joints(self) -> np.ndarray:
        return self.q.copy()

    def move(self, trajectory) -> float:
        if self.fail_moves:
            raise ArmFailed("blocked")
        assert np.allclose(trajectory.positions[0], self.q, atol=1e-6)  # starts where it is
        self.q = trajectory.positions[-1].copy()
        self.log.append("move")
        return float(trajectory.duration)

    def grasp(self) -> bool:
        self.holding = np.linalg.norm(_tcp_in_link0(self.q) - self.fruit) < 0.01
        self.log.append("grasp")
        return self.holding

    def release(self) -> bool:
        held, self.holding = self.holding, False
        self.log.append("release")
        return held


@pytest.fixture(scope="module")
def picker() -> Picker:
    return Picker(PlanningScene(), np.array(DROP_JOINTS))


def test_a_fruit_in_reach_is_grasped_at_its_centre_and_dropped_over_the_bin(picker) -> None:
    fruit = np.array([0.55, -0.15, 0.75])
    arm = FakeArm(fruit)
    outcome = picker.pick(arm, fruit)
    assert outcome.harvested, outcome.reason
    assert arm.log == ["move", "move", "grasp", "move", "move", "release"]
    assert outcome.phases == ["plan", "approach", "grasp", "retreat", "drop"]
    assert np.allclose(arm.q, DROP_JOINTS, atol=1e-6) and outcome.motion_s > 0


def test_a_fruit_out_of_reach_fails_without_moving(picker) -> None:
    arm = FakeArm(np.array([2.5, 0.0, 0.8]))
    outcome = picker.pick(arm, arm.fruit)
    assert not outcome.harvested and "IK" in outcome.reason and arm.log == []


def test_a_missed_grasp_backs_out_and_keeps_the_bin_for_fruit(picker) -> None:
    fruit = np.array([0.55, -0.15, 0.75])
    arm = FakeArm(fruit + np.array([0.0, 0.0, 0.2]))  # the fruit is not where perception said
    outcome = picker.pick(arm, fruit)
    assert not outcome.harvested and outcome.reason == "the gripper closed on nothing"
    assert arm.log == ["move", "move", "grasp", "move"]


def test_an_arm_failure_is_a_failed_pick(picker) -> None:
    arm = FakeArm(np.array([0.55, -0.15, 0.75]), fail_moves=True)
    outcome = picker.pick(arm, arm.fruit)
    assert not outcome.harvested and "blocked" in outcome.reason
