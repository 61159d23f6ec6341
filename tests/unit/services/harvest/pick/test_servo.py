"""The closed-loop final approach against a fake camera that sees the fruit where it truly is,
but only from where the real one would (in its field of view, within its depth range): the
servo view must aim the camera at the estimate, and the law must close the error."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import description
from services.harvest.config import DROP_JOINTS
from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.scene import PlanningScene
from services.harvest.pick.sequence import Picker
from services.harvest.pick.servo import (
    Servo,
    ServoSettings,
    Sighting,
    bearing_through,
    nearest_within,
    servo_step,
    servo_view,
)
from tests.unit.services.harvest.pick.test_sequence import FakeArm

MODEL = pin.buildModelFromUrdf(str(description.URDF_PATH))
HALF_FOV = np.arctan(320 / 610)  # the nominal D435i colour stream, across
FRUIT = np.array([0.55, -0.15, 0.75])  # link0
SETTINGS = ServoSettings()


def camera_in_link0(q: np.ndarray) -> np.ndarray:
    """The URDF's optical frame in link0 (4x4), by Pinocchio's frame kinematics."""
    data = MODEL.createData()
    pin.framesForwardKinematics(MODEL, data, np.asarray(q, float))
    base = data.oMf[MODEL.getFrameId(description.ARM_BASE_FRAME)]
    camera = data.oMf[MODEL.getFrameId(description.CAMERA_OPTICAL_FRAME)]
    return np.array((base.inverse() * camera).homogeneous)


class FakeEye:
    """Sees the fruits that are in view and `nearest_m`-1 m in front of the camera, exactly;
    `hidden` ones (behind a leaf) by their bearing alone."""

    def __init__(self, arm: FakeArm, fruits: list[np.ndarray], nearest_m: float = 0.1,
                 hidden: bool = False) -> None:
        self.arm, self.fruits, self.nearest_m, self.hidden = arm, fruits, nearest_m, hidden
        self.images = 0

    def locate(self) -> Sighting:
        self.images += 1
        camera = camera_in_link0(self.arm.q)
        seen = []
        for fruit in self.fruits:
            x, y, z = camera[:3, :3].T @ (fruit - camera[:3, 3])
            if self.nearest_m < z < 1.0 and max(abs(x), abs(y)) / z < HALF_FOV:
                seen.append(fruit)
        origin = camera[:3, 3]
        if self.hidden:
            return Sighting([], [(f - origin) / np.linalg.norm(f - origin) for f in seen], origin)
        return Sighting(seen, [], origin)


@pytest.fixture(scope="module")
def scene() -> PlanningScene:
    return PlanningScene()


def test_the_servo_view_puts_the_camera_on_the_approach_line_at_the_standoff(scene) -> None:
    grasp = solve_grasp(scene, FRUIT, np.array(description.STOW_JOINTS))
    assert grasp is not None
    q = servo_view(scene, FRUIT, grasp.pose.approach, grasp.pre_grasp, SETTINGS.standoffs_m[0])
    assert q is not None
    camera = camera_in_link0(q)
    expected = FRUIT - SETTINGS.standoffs_m[0] * grasp.pose.approach
    assert np.linalg.norm(camera[:3, 3] - expected) < 2e-3
    assert np.degrees(np.arccos(camera[:3, 2] @ grasp.pose.approach)) < 0.5


def test_the_law_moves_the_estimate_by_its_falling_gain_of_the_error() -> None:
    estimate, measured = np.array([0.5, 0.0, 0.7]), np.array([0.54, 0.01, 0.69])
    np.testing.assert_allclose(servo_step(estimate, measured, 0.8, 0),
                               [0.5 + 0.8 * 0.04, 0.8 * 0.01, 0.7 - 0.8 * 0.01])
    np.testing.assert_allclose(servo_step(estimate, measured, 1.0, 2),
                               [0.5 + 0.04 / 3, 0.01 / 3, 0.7 - 0.01 / 3])


def test_with_gain_one_the_estimate_is_the_running_mean_of_the_images() -> None:
    rng = np.random.default_rng(0)
    images = rng.normal([0.5, 0.0, 0.7], 0.02, (5, 3))  # a swaying fruit, seen five times
    estimate = np.array([0.6, 0.1, 0.8])  # the far views' estimate, forgotten at once
    for k, image in enumerate(images):
        estimate = servo_step(estimate, image, 1.0, k)
    np.testing.assert_allclose(estimate, images.mean(axis=0), atol=1e-12)


def test_an_estimate_4_cm_off_converges_on_the_fruit_as_the_law_says(scene) -> None:
    arm = FakeArm(FRUIT)
    eye = FakeEye(arm, [FRUIT])
    start = FRUIT + np.array([0.0, 0.04, 0.0])
    grasp = solve_grasp(scene, start, arm.q)
    assert grasp is not None

    def go_to(q: np.ndarray) -> None:
        arm.q = q

    settings = SETTINGS.model_copy(update={"gain": 0.8})
    result = Servo(settings, scene).run(eye, start, grasp.pose.approach, grasp.pre_grasp, go_to)
    assert result is not None and not result.lost
    # image k removes 0.8 / (k + 1) of what is left: 3.2 of 4 cm, then 0.4 of the 0.8 cm left
    # (3.2 mm: under the tolerance, so the loop ends)
    left, expected = 0.04, []
    while not expected or expected[-1] >= settings.tolerance_m:
        expected.append(left * 0.8 / (len(expected) + 1))
        left -= expected[-1]
    assert len(expected) == 2
    np.testing.assert_allclose(result.steps_m, expected, atol=2e-4)
    assert abs(np.linalg.norm(result.estimate - FRUIT) - left) < 2e-4


def test_the_servoed_pick_takes_a_fruit_the_fused_estimate_misses(scene) -> None:
    offset = np.array([0.0, 0.0, 0.04])
    blind = FakeArm(FRUIT)
    assert Picker(scene, np.array(DROP_JOINTS)).pick(blind, FRUIT + offset).reason == (
        "the gripper closed on nothing")
    arm = FakeArm(FRUIT)
    servoed = Picker(scene, np.array(DROP_JOINTS), servo=SETTINGS)
    outcome = servoed.pick(arm, FRUIT + offset, eye=FakeEye(arm, [FRUIT]))
    assert outcome.harvested, outcome.reason
    assert outcome.phases[:2] == ["plan", "servo"] and outcome.captures >= 1
    assert outcome.correction_m is not None and 0.035 < outcome.correction_m < 0.045


def test_a_fruit_not_seen_from_the_first_standoff_is_looked_for_from_the_next(scene) -> None:
    arm = FakeArm(FRUIT)
    near, far = SETTINGS.standoffs_m[:2]
    eye = FakeEye(arm, [FRUIT], nearest_m=(near + far) / 2)  # it shows only from farther back
    picker = Picker(scene, np.array(DROP_JOINTS), servo=SETTINGS)
    outcome = picker.pick(arm, FRUIT + np.array([0.0, 0.03, 0.0]), eye=eye)
    assert outcome.harvested, outcome.reason
    assert eye.images == outcome.captures >= 2


@pytest.mark.parametrize(("hidden_at", "harvested"), [(np.zeros(3), True),
                                                    (np.array([0.0, 0.1, 0.0]), False)],
                         ids=["where the estimate is", "10 cm away"])
def test_a_fruit_seen_behind_a_leaf_is_grasped_only_where_its_bearing_confirms_it(
        scene, hidden_at, harvested) -> None:
    arm = FakeArm(FRUIT + hidden_at)
    eye = FakeEye(arm, [FRUIT + hidden_at], hidden=True)
    outcome = Picker(scene, np.array(DROP_JOINTS), servo=SETTINGS).pick(arm, FRUIT, eye=eye)
    assert bool(outcome.harvested) is harvested, outcome.reason
    assert ("seen behind foliage" in outcome.phases) is harvested
    assert outcome.lost_from_view is not harvested


@pytest.mark.parametrize("elsewhere", [None, np.array([0.0, 0.1, 0.0])],
                         ids=["gone", "another fruit 10 cm away"])
def test_a_fruit_lost_from_view_ends_the_pick_with_its_reason(scene, elsewhere) -> None:
    arm = FakeArm(FRUIT)
    fruits = [] if elsewhere is None else [FRUIT + elsewhere]
    picker = Picker(scene, np.array(DROP_JOINTS), servo=SETTINGS)
    outcome = picker.pick(arm, FRUIT, eye=FakeEye(arm, fruits))
    assert not outcome.harvested and outcome.lost_from_view
    assert outcome.reason == "the fruit was lost from view on the final approach"
    assert "grasp" not in arm.log  # no blind grasp


def test_the_located_fruit_nearest_the_estimate_within_the_gate_is_the_measurement() -> None:
    estimate = np.array([0.5, 0.0, 0.75])
    far, near = estimate + np.array([0.0, 0.05, 0.0]), estimate + np.array([0.0, 0.0, -0.02])
    assert nearest_within([far, near], estimate, 0.06) is near
    assert nearest_within([far], estimate, 0.04) is None
    assert nearest_within([], estimate, 0.06) is None
    # at the gate exactly (0.0625 m, a binary fraction, so the distance is exact): within it
    edge = estimate + np.array([0.0, 0.0625, 0.0])
    assert nearest_within([edge], estimate, 0.0625) is edge


def test_a_box_confirms_the_estimate_where_its_ray_passes_within_the_gate_ahead() -> None:
    camera, ray = np.zeros(3), np.array([1.0, 0.0, 0.0])
    # 0.0625 m beside the ray, 0.5 m ahead: at the gate (exact in binary), and past it
    assert bearing_through([ray], camera, np.array([0.5, 0.0625, 0.0]), 0.0625)
    assert not bearing_through([ray], camera, np.array([0.5, 0.07, 0.0]), 0.0625)
    # behind the camera, or level with it (however near): not in front, so not seen
    assert not bearing_through([ray], camera, np.array([-0.5, 0.0, 0.0]), 0.0625)
    assert not bearing_through([ray], camera, np.array([0.0, 0.03, 0.0]), 0.0625)
    assert bearing_through([-ray, ray], camera, np.array([0.5, 0.0, 0.0]), 0.0625)


class OnlyRolls:
    """The scene with the wrist free only at `rolls` (at any other, the camera hits a branch)."""

    def __init__(self, scene: PlanningScene, rolls: list[float]) -> None:
        self.kinematics, self.scene, self.rolls = scene.kinematics, scene, rolls

    def valid(self, q: np.ndarray) -> bool:
        return self.scene.valid(q) and any(abs(q[5] - r) < 1e-9 for r in self.rolls)


@pytest.mark.parametrize("eighths", [0, 1, -1, 2, -2, 3, -3, 4])
def test_the_servo_view_turns_the_wrist_in_eighths_of_a_turn_to_a_free_roll(
        scene, eighths) -> None:
    grasp = solve_grasp(scene, FRUIT, np.array(description.STOW_JOINTS))
    assert grasp is not None
    near = grasp.pre_grasp.copy()
    near[5] = -0.5  # every roll -0.5 + k pi/4 for k = -3 .. 4 is within joint5's limits
    free = -0.5 + eighths * np.pi / 4
    q = servo_view(OnlyRolls(scene, [free]), FRUIT, grasp.pose.approach, near, 0.35)
    assert q is not None and q[5] == pytest.approx(free, abs=1e-9)
    camera = camera_in_link0(q)
    np.testing.assert_allclose(camera[:3, 3], FRUIT - 0.35 * grasp.pose.approach, atol=2e-3)


def test_the_servo_view_keeps_the_wrist_within_its_limits(scene) -> None:
    grasp = solve_grasp(scene, FRUIT, np.array(description.STOW_JOINTS))
    assert grasp is not None
    upper = scene.kinematics.upper[5]
    near = grasp.pre_grasp.copy()
    near[5] = upper  # at the limit: that roll may serve
    q = servo_view(scene, FRUIT, grasp.pose.approach, near, 0.35)
    assert q is not None and q[5] == upper
    near[5] = upper - 0.1  # an eighth of a turn on is past the limit: never tried
    beyond = upper - 0.1 + np.pi / 4
    assert servo_view(OnlyRolls(scene, [beyond]), FRUIT, grasp.pose.approach, near, 0.35) is None


def test_no_servo_view_where_no_roll_is_free_or_the_fruit_is_out_of_reach(scene) -> None:
    grasp = solve_grasp(scene, FRUIT, np.array(description.STOW_JOINTS))
    assert grasp is not None
    blocked = OnlyRolls(scene, [])
    assert servo_view(blocked, FRUIT, grasp.pose.approach, grasp.pre_grasp, 0.35) is None
    far = np.array([2.0, 0.0, 0.75])  # 2 m from link0: past the arm's reach
    assert servo_view(scene, far, grasp.pose.approach, grasp.pre_grasp, 0.35) is None


class NearOnly:
    """The scene with a branch behind the servo views: a camera more than `reach_m` from the
    fruit hits it."""

    def __init__(self, scene: PlanningScene, fruit: np.ndarray, reach_m: float) -> None:
        self.kinematics, self.scene, self.fruit, self.reach_m = scene.kinematics, scene, fruit, \
            reach_m

    def valid(self, q: np.ndarray) -> bool:
        camera = camera_in_link0(q)[:3, 3]
        return self.scene.valid(q) and np.linalg.norm(camera - self.fruit) <= self.reach_m


def _servo(scene: PlanningScene, settings: ServoSettings, start: np.ndarray,
           servo_scene=None):
    """Servo on FRUIT from the grasp planned for `start` (in `servo_scene`, if given)."""
    arm = FakeArm(FRUIT)
    eye = FakeEye(arm, [FRUIT])
    grasp = solve_grasp(scene, start, arm.q)
    assert grasp is not None

    def go_to(q: np.ndarray) -> None:
        arm.q = q

    servo = Servo(settings, servo_scene or scene)
    return servo.run(eye, start, grasp.pose.approach, grasp.pre_grasp, go_to), eye, arm


def test_a_servo_view_that_cannot_be_reached_gives_way_to_the_next_standoff(scene) -> None:
    settings = SETTINGS.model_copy(update={"standoffs_m": (0.45, 0.35)})
    result, eye, arm = _servo(scene, settings, FRUIT, NearOnly(scene, FRUIT, 0.4))
    assert result is not None and not result.lost and result.images == eye.images >= 1
    camera = camera_in_link0(arm.q)[:3, 3]
    assert abs(np.linalg.norm(camera - FRUIT) - 0.35) < 2e-3  # it looked from 0.35 m
    assert _servo(scene, settings, FRUIT, NearOnly(scene, FRUIT, 0.3))[0] is None  # neither


def test_the_loop_takes_no_more_images_than_allowed(scene) -> None:
    # one image at gain 0.8 closes 3.2 of the 4 cm; the 0.8 cm left is over the tolerance
    settings = SETTINGS.model_copy(update={"gain": 0.8, "max_images": 1})
    result, eye, _ = _servo(scene, settings, FRUIT + np.array([0.0, 0.04, 0.0]))
    assert result is not None and result.images == eye.images == 1
    assert result.steps_m == pytest.approx([0.032], abs=2e-4)
    assert np.linalg.norm(result.estimate - FRUIT) == pytest.approx(0.008, abs=2e-4)


def test_a_step_as_large_as_the_tolerance_does_not_end_the_loop(scene) -> None:
    # 1/256 m off, in binary fractions: the first step is exactly the tolerance, the second 0
    tolerance = 2.0 ** -8
    settings = SETTINGS.model_copy(update={"tolerance_m": tolerance})
    result, eye, _ = _servo(scene, settings, FRUIT + np.array([0.0, 0.0, tolerance]))
    assert result is not None and result.images == eye.images == 2
    assert result.steps_m == [tolerance, 0.0]


class OnceOnly(FakeEye):
    """Sees the fruit in the first image alone (it then swings behind a branch, or the
    detector scores it under the threshold)."""

    def locate(self) -> Sighting:
        seen = super().locate()
        return seen if self.images == 1 else Sighting([], [], seen.camera)


def test_a_fruit_measured_once_then_missed_is_grasped_at_the_measured_estimate(scene) -> None:
    # at gain 0.8 the first image closes 3.2 of the 4 cm: over the tolerance, so it looks again
    settings = SETTINGS.model_copy(update={"gain": 0.8})
    arm = FakeArm(FRUIT)
    eye = OnceOnly(arm, [FRUIT])
    start = FRUIT + np.array([0.0, 0.04, 0.0])
    grasp = solve_grasp(scene, start, arm.q)
    assert grasp is not None

    def go_to(q: np.ndarray) -> None:
        arm.q = q

    result = Servo(settings, scene).run(eye, start, grasp.pose.approach, grasp.pre_grasp, go_to)
    assert result is not None and not result.lost
    assert result.images == eye.images == 2
    assert result.steps_m == pytest.approx([0.032], abs=2e-4)
    assert np.linalg.norm(result.estimate - FRUIT) == pytest.approx(0.008, abs=2e-4)


def test_the_servoed_pick_grasps_a_fruit_measured_once_then_missed(scene) -> None:
    arm = FakeArm(FRUIT)
    picker = Picker(scene, np.array(DROP_JOINTS), servo=SETTINGS.model_copy(
        update={"gain": 0.8}))
    outcome = picker.pick(arm, FRUIT + np.array([0.0, 0.02, 0.0]), eye=OnceOnly(arm, [FRUIT]))
    assert outcome.harvested, outcome.reason
    assert not outcome.lost_from_view and outcome.captures == 2
