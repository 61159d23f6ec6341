"""What the simulator publishes and serves: clock, robot state, sensors, gripper, ground truth."""

from __future__ import annotations

import itertools
from enum import StrEnum
from typing import Annotated, Literal, Self

from pydantic import Field, model_validator

from schemas.base import Message, Strict, Time
from schemas.geometry import FrameTransform, Pose, Pose2D, Twist2D, Vector3

ARM_JOINTS = ("joint0", "joint1", "joint2", "joint3", "joint4", "joint5")


class Clock(Message):
    sim_time: float = Field(ge=0, description="Simulated seconds since the simulator started "
                                               "(a restart that restores its saved state goes on "
                                               "from there)")
    real_time_factor: float = Field(ge=0)


class BaseState(Message):
    """The pose of base_link in `map`, with its velocity in base_link: the localiser's estimate
    (keys.base_state, with its covariance) or the simulator's truth (keys.base_truth, none)."""

    sim_time: float
    pose: Pose2D
    velocity: Twist2D
    covariance: list[float] | None = Field(
        default=None, min_length=9, max_length=9,
        description="Row-major 3x3 covariance of (x, y, yaw) in m^2, m rad, rad^2")


class Odometry(Message):
    """Wheel odometry: base_link in `odom`, which drifts from `map`."""

    sim_time: float
    pose: Pose2D
    twist: Twist2D


class JointState(Message):
    sim_time: float
    name: list[str]
    position: list[float]
    velocity: list[float]


class LaserScan(Message):
    sim_time: float
    frame_id: str
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: list[float] = Field(description="Metres; range_max + 1 where nothing was hit")


class FrameTransforms(Message):
    """Field for field Foxglove's `foxglove.FrameTransforms`, plus our header."""

    transforms: list[FrameTransform]


class BaseCommand(Message):
    """A velocity command for the differential-drive base (the ROS cmd_vel)."""

    twist: Twist2D
    state_time: float | None = Field(
        default=None, ge=0, allow_inf_nan=False,
        description="The sim time of the base state this command answers, set by a closed-loop "
                    "follower: the simulator applies it command_latency_s after that state and "
                    "waits for it there (lockstep); None (a stop, a joystick): at once")


class CameraRequest(Strict):
    include_depth: bool = True


class CameraIntrinsics(Strict):
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float


class CameraFrame(Message):
    """One RGB-D capture from the optical frame `frame_id` (z forward), with the camera's nominal
    intrinsics (what the fleet knows). Where the camera was is for tf (`sim/tf`) to say: the
    true pose is ground truth (`CameraTruth`, evaluation only)."""

    sim_time: float
    frame_id: str
    intrinsics: CameraIntrinsics
    color_jpeg: str = Field(description="base64 JPEG",
                            json_schema_extra={"contentEncoding": "base64"})
    depth_png: str | None = Field(
        default=None,
        description="base64 16-bit PNG, depth in millimetres along the optical axis",
        json_schema_extra={"contentEncoding": "base64"},
    )


class CameraTruth(Message):
    """Evaluation only: the camera as built, for one capture reply (its `stamp` and `sim_time`).
    No planning service may subscribe to this."""

    sim_time: float = Field(description="The capture's sim_time")
    stamp: Time = Field(description="The capture reply's header stamp")
    frame_id: str
    camera_pose: Pose = Field(description="The true optical frame (z forward) in `map`")
    mount_offset: Pose = Field(description="The true optical frame in the URDF's nominal one")
    intrinsics: CameraIntrinsics = Field(description="The true pinhole")
    distortion_model: Literal["plumb_bob"] = "plumb_bob"
    distortion: list[float] = Field(min_length=5, max_length=5,
                                    description="k1, k2, p1, p2, k3 (OpenCV)")
    depth_noise_per_m2: float = Field(ge=0, description="Depth noise 1 sigma / distance^2")


class CalibrationBoardRequest(Strict):
    """Place a checkerboard in the world (replacing any) or remove it: for calibration tests.

    The board's frame is OpenCV's: the origin at the first inner corner, x along a row of
    `columns` corners, y along a column of `rows`, z into the board; the pattern faces -z, so
    corner (i, j) is at (i * square_m, j * square_m, 0). One square more than the corners each
    way, in a white margin of one square."""

    remove: bool = False
    pose: Pose | None = Field(default=None, description="The board's frame in `map`")
    columns: int = Field(default=9, ge=2, le=30, description="Inner corners along x")
    rows: int = Field(default=6, ge=2, le=30, description="Inner corners along y")
    square_m: float = Field(default=0.025, gt=0.002, le=0.2)


class CalibrationBoardResponse(Message):
    ok: bool
    placed: bool = Field(description="Whether a board is in the world now")
    reason: str = ""


class CompressedImage(Message):
    """Field for field Foxglove's `foxglove.CompressedImage`, plus our header."""

    timestamp: Time
    frame_id: str
    data: str = Field(json_schema_extra={"contentEncoding": "base64"})
    format: Literal["jpeg", "png"]


class TrajectoryPoint(Strict):
    """A joint waypoint; with `time_from_start_s`, a sample of a timed trajectory."""

    positions: list[float] = Field(min_length=6, max_length=6)
    time_from_start_s: float | None = Field(
        default=None, gt=0, allow_inf_nan=False,
        description="When the arm is there, from the goal's start (where the arm is at t = 0)")
    velocities: list[Annotated[float, Field(allow_inf_nan=False)]] | None = Field(
        default=None, min_length=6, max_length=6,
        description="rad/s at that time (timed points only); left out: estimated from the "
                    "neighbouring points (zero at the last)")

    @model_validator(mode="after")
    def _velocities_need_a_time(self) -> Self:
        if self.velocities is not None and self.time_from_start_s is None:
            raise ValueError("velocities need a time_from_start_s")
        return self


class ArmTrajectoryGoal(Strict):
    """Joint waypoints for joint0..joint5. Untimed, the simulator moves rest to rest through
    each, as fast as the joint limits allow; timed (every point has `time_from_start_s`,
    strictly increasing), it passes through them at those times without stopping, interpolating
    cubically between them, and refuses a goal that would outrun a joint's velocity limit."""

    points: list[TrajectoryPoint] = Field(min_length=1)

    @model_validator(mode="after")
    def _all_or_none_timed(self) -> Self:
        times = [p.time_from_start_s for p in self.points]
        if all(t is None for t in times):
            return self
        if any(t is None for t in times):
            raise ValueError("either every point has a time_from_start_s or none does")
        for i, (earlier, later) in enumerate(itertools.pairwise(times)):
            if later <= earlier:  # type: ignore[operator]
                raise ValueError(f"point {i + 1}: time_from_start_s {later} is not after the "
                                 f"previous point's {earlier}")
        return self


class ArmTrajectoryFeedback(Strict):
    positions: list[float]
    progress: float = Field(ge=0, le=1)


class ArmTrajectoryResult(Strict):
    reached: bool
    positions: list[float]
    duration_s: float
    reason: str = ""


class GripperAction(StrEnum):
    GRASP = "grasp"
    RELEASE = "release"
    STATUS = "status"  # only say whether it holds something (a restarted harvest asks first)


class GripperRequest(Strict):
    action: GripperAction


class GripperResponse(Message):
    """What a gripper's contact sensor tells: whether it holds something, never what or what
    it missed (the simulator's evaluation channel says which fruit went where)."""

    ok: bool
    holding: bool = Field(default=False, description="Whether the gripper holds something")
    reason: str = ""


class Contact(Strict):
    body_a: str
    body_b: str
    position: Vector3
    normal_force: float
    penetration_m: float = Field(default=0.0, ge=0,
                                 description="How deep the bodies overlap (the kinematic "
                                             "simulator computes no forces)")
    blocked: bool = Field(default=False,
                          description="The base was stopped here: the simulator refused its "
                                      "step into body_b (a trunk, an obstacle or the map edge)")
    kind: str = Field(default="", description="What body_b is: wood (a trunk, a branch), an "
                                              "obstacle's kind (post, crate), fruit, foliage, "
                                              "or edge (the map's)")


class Contacts(Message):
    """On `sim/contacts`: what the base's bumper felt (`blocked`), all a robot can sense. On the
    evaluation key `sim/evaluation/contacts`: every contact of the robot's links with wood,
    obstacles, fruit and foliage too, which the robot has no sensor for (for the judge alone)."""

    sim_time: float
    contacts: list[Contact]


class FruitTruth(Strict):
    id: str
    tree_id: str
    position: Vector3
    radius: float
    state: Literal["on_tree", "in_gripper", "harvested", "dropped"]


class GroundTruth(Message):
    """Evaluation only: true fruit positions. No planning service may subscribe to this."""

    sim_time: float
    fruits: list[FruitTruth]
