"""One pick, section 3.3: grasp joints by IK (least displacement), RRT-Connect to the pre-grasp
pose, straight in to grasp, back out along the approach axis, over the bin, release. With an
eye (servo.py), the arm first looks at the fruit from close by and the grasp follows what it
sees: the paper's future work, a closed-loop final approach.

The arm is a small protocol (`Arm`), so the sequence runs against the simulator over the fabric
in the service and against a fake in tests. Every motion is planned from the joints the arm
reports, and the fruit is given in link0 at the base pose the robot actually reached.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from schemas.failure import FailureCode
from services.harvest.pick.grasp_pose import GraspJoints, solve_grasp
from services.harvest.pick.motion import MotionPlanningError, MotionSettings, plan_motion
from services.harvest.pick.scene import PlanningScene
from services.harvest.pick.servo import Eye, Servo, ServoSettings
from services.harvest.pick.timing import TimedPath, TimingError, time_path


class Canceled(Exception):
    """The harvest goal was canceled: the arm was stopped."""


class ArmFailed(Exception):
    """The arm did not get where it was sent; `lost_to` where the service that moves it (or
    sees for it) was lost to a restart, and the pick can be tried again once it is back."""

    def __init__(self, text: str, lost_to: FailureCode | None = None) -> None:
        super().__init__(text)
        self.lost_to = lost_to


class Arm(Protocol):
    def joints(self) -> np.ndarray: ...

    def move(self, trajectory: TimedPath) -> float:
        """Play the trajectory; its simulated duration. Raises Canceled or ArmFailed."""

    def grasp(self) -> bool:
        """Close the gripper; whether it holds something."""

    def release(self) -> bool:
        """Open the gripper over where it is; whether it held something."""


@dataclass
class PickOutcome:
    harvested: bool
    reason: str = ""
    motion_s: float = 0.0  # simulated seconds the arm moved
    compute_s: float = 0.0  # wall seconds spent planning
    grips: int = 0  # gripper actions (each costs grip time)
    captures: int = 0  # images taken on the final approach (each costs capture time)
    correction_m: float | None = None  # how far the servo moved the fruit's estimate
    lost_from_view: bool = False
    lost_to: FailureCode | None = None  # a restart under the pick (ArmFailed.lost_to)
    phases: list[str] = field(default_factory=list)


class Picker:
    def __init__(self, scene: PlanningScene, drop_joints: np.ndarray,
                 settings: MotionSettings | None = None,
                 servo: ServoSettings | None = None) -> None:
        self.scene, self.drop = scene, np.asarray(drop_joints, float)
        self.settings = settings or MotionSettings()
        self.servo = None if servo is None or not servo.enabled else Servo(servo, scene)

    def pick(self, arm: Arm, fruit_link0: np.ndarray,
             on_phase: Callable[[str], None] = lambda phase: None,
             eye: Eye | None = None) -> PickOutcome:
        """With an eye (and servoing on), the final approach is closed-loop."""
        outcome = PickOutcome(False)

        def phase(name: str) -> None:
            outcome.phases.append(name)
            on_phase(name)

        try:
            self._run(arm, np.asarray(fruit_link0, float), outcome, phase, eye)
        except (MotionPlanningError, TimingError) as exc:
            outcome.reason = f"no motion: {exc}"
        except ArmFailed as exc:
            outcome.reason, outcome.lost_to = f"the arm failed: {exc}", exc.lost_to
        return outcome

    def _run(self, arm: Arm, fruit: np.ndarray, outcome: PickOutcome,
             phase: Callable[[str], None], eye: Eye | None) -> None:
        phase("plan")
        started = time.perf_counter()
        joints = solve_grasp(self.scene, fruit, arm.joints())
        if joints is None:
            outcome.compute_s += time.perf_counter() - started
            outcome.reason = "no collision-free IK solution for the grasp"
            return
        outcome.compute_s += time.perf_counter() - started
        if self.servo is not None and eye is not None:
            joints = self._servo(arm, eye, joints, outcome, phase)
            if joints is None:
                return
        started = time.perf_counter()
        current = arm.joints()
        approach = plan_motion(self.scene, current, joints.pre_grasp, self.settings)
        reach_in = self._line(joints.pre_grasp, joints.grasp)
        back_out = self._line(joints.grasp, joints.pre_grasp)
        outcome.compute_s += time.perf_counter() - started
        phase("approach")
        outcome.motion_s += arm.move(approach.trajectory)
        outcome.motion_s += arm.move(reach_in)
        phase("grasp")
        held = arm.grasp()
        outcome.grips += 1
        phase("retreat")
        outcome.motion_s += arm.move(back_out)
        if not held:
            outcome.reason = "the gripper closed on nothing"
            return
        phase("drop")
        started = time.perf_counter()
        to_bin = plan_motion(self.scene, joints.pre_grasp, self.drop, self.settings)
        outcome.compute_s += time.perf_counter() - started
        outcome.motion_s += arm.move(to_bin.trajectory)
        released = arm.release()
        outcome.grips += 1
        outcome.harvested = released
        outcome.reason = "" if released else "the fruit was lost before the bin"

    def _servo(self, arm: Arm, eye: Eye, joints: GraspJoints, outcome: PickOutcome,
               phase: Callable[[str], None]) -> GraspJoints | None:
        """Look from close by and re-solve the grasp for what the camera saw; None (the
        outcome says why) where the fruit was lost from view or the corrected grasp has no
        joints. Where no servo view can be reached, the grasp the fused views gave."""
        assert self.servo is not None
        phase("servo")
        seen = self.servo.run(eye, joints.pose.fruit, joints.pose.approach, joints.pre_grasp,
                              lambda q: self._timed_move(arm, q, outcome))
        if seen is None:
            outcome.phases.append("no servo view")
            return joints
        outcome.captures += seen.images
        outcome.correction_m = seen.correction_m
        if seen.occluded:
            outcome.phases.append("seen behind foliage")
        if seen.lost:
            outcome.lost_from_view = True
            outcome.reason = "the fruit was lost from view on the final approach"
            return None
        replanned = time.perf_counter()
        corrected = solve_grasp(self.scene, seen.estimate, arm.joints())
        outcome.compute_s += time.perf_counter() - replanned
        if corrected is None:
            outcome.reason = "no collision-free IK solution for the grasp the servo corrected"
        return corrected

    def _timed_move(self, arm: Arm, joints: np.ndarray, outcome: PickOutcome) -> float:
        """Plan and go, counted in the outcome; the simulated seconds of the move."""
        planning = time.perf_counter()
        plan = plan_motion(self.scene, arm.joints(), joints, self.settings)
        outcome.compute_s += time.perf_counter() - planning
        seconds = arm.move(plan.trajectory)
        outcome.motion_s += seconds
        return seconds

    def move_to(self, arm: Arm, joints: np.ndarray) -> float:
        """Plan from where the arm is to `joints` and go; the simulated seconds it took.
        Raises MotionPlanningError (no path), ArmFailed or Canceled."""
        plan = plan_motion(self.scene, arm.joints(), joints, self.settings)
        return arm.move(plan.trajectory)

    def _line(self, start: np.ndarray, end: np.ndarray) -> TimedPath:
        """Straight in joint space (the tcp moves along the approach axis, 5 cm), timed."""
        s = self.settings
        return time_path(self.scene, np.array([start, end]), np.array(s.max_velocities),
                         s.max_accel, s.check_step_rad)
