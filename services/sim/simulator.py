"""The simulated world, stepped by one thread: base, arm, fruits and the sensors' raw readings.

Not thread-safe, like PyBullet itself: only the sim loop's thread calls it (the node hands
requests from other threads to that loop).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

import description
from schemas.geometry import Pose2D, Vector3, wrap_angle
from schemas.sim import Contact
from schemas.world import World
from services.sim.camera import Capture, render
from services.sim.config import SimConfig
from services.sim.drive import DiffDrive, WheelOdometry
from services.sim.frames import Transform
from services.sim.fruits import Fruits, Outcome
from services.sim.lidar import Scan, cast
from services.sim.robot import Robot
from services.sim.scene import SceneBuilder
from services.sim.trajectory import Trajectory

log = logging.getLogger(__name__)


@dataclass
class ArmMotion:
    """A timed trajectory being played; `finished` is set (from the loop) once it ended or was
    stopped, so the thread that asked for it can wait."""

    trajectory: Trajectory
    elapsed: float = 0.0
    stopped: bool = False
    finished: threading.Event = field(default_factory=threading.Event)

    @property
    def done(self) -> bool:
        return self.finished.is_set()

    @property
    def progress(self) -> float:
        if self.trajectory.duration <= 0:
            return 1.0
        return min(1.0, self.elapsed / self.trajectory.duration)


class Simulator:
    def __init__(self, world: World, config: SimConfig) -> None:
        self.config = config
        self.client = BulletClient(pybullet.GUI if config.gui else pybullet.DIRECT)
        self.scene = SceneBuilder(self.client).build(world)
        self.robot = Robot(self.client, world.robot_start, description.STOW_JOINTS)
        self.drive = DiffDrive(world.robot_start, config.cmd_timeout_s)
        odom_seed, localization_seed = np.random.SeedSequence(config.seed).spawn(2)
        self.odometry = WheelOdometry(config.odom_noise, np.random.default_rng(odom_seed))
        self._localization_rng = np.random.default_rng(localization_seed)
        self.fruits = Fruits(world.fruits, self.scene.fruits)
        self.bin_box = description.bin_box()
        self.time = 0.0
        self.arm_motion: ArmMotion | None = None
        self.arm_velocities = np.zeros(len(self.robot.arm_indices))

    def close(self) -> None:
        self.client.disconnect()

    # --- stepping
    def step(self) -> None:
        dt = self.config.physics_step_s
        self.drive.step(dt, self.time)
        self.odometry.step(*self.drive.wheel_speeds, dt)
        self.robot.set_base(self.drive.pose)
        self._advance_arm(dt)
        self._carry_fruits()
        self.time += dt

    def _advance_arm(self, dt: float) -> None:
        motion = self.arm_motion
        if motion is None or motion.done:
            return
        motion.elapsed += dt
        finished = motion.elapsed >= motion.trajectory.duration
        positions, velocities = motion.trajectory.sample(motion.elapsed)
        self.arm_velocities = np.zeros_like(positions) if finished else velocities
        self.robot.set_arm(positions, self.arm_velocities)
        if finished:
            motion.finished.set()

    def _carry_fruits(self) -> None:
        carriers = self.fruits.carriers()
        if not carriers:
            return
        poses = {name: Transform.from_pose(*self.robot.link_pose(name)) for name in carriers}
        for fruit in self.fruits.follow(poses):
            self.client.resetBasePositionAndOrientation(fruit.body, fruit.position.tolist(),
                                                        [0, 0, 0, 1])

    # --- base
    def command_base(self, linear: float, angular: float) -> None:
        self.drive.command(linear, angular, self.time)

    def localized_pose(self) -> Pose2D:
        """The true pose plus the configured localisation noise."""
        truth = self.drive.pose
        c = self.config
        if c.localization_noise_m == 0 and c.localization_noise_rad == 0:
            return truth
        dx, dy = self._localization_rng.normal(0.0, c.localization_noise_m, 2)
        dyaw = self._localization_rng.normal(0.0, c.localization_noise_rad)
        return Pose2D(x=truth.x + dx, y=truth.y + dy, yaw=wrap_angle(truth.yaw + dyaw))

    # --- arm
    def start_arm(self, waypoints: Sequence[Sequence[float]]) -> ArmMotion:
        """Play waypoints from where the arm is now; replaces any motion in progress."""
        points = np.vstack([self.robot.arm_positions(), np.asarray(waypoints, float)])
        trajectory = Trajectory(points, np.array(description.arm_max_velocities()),
                                self.config.arm_accel_limit)
        self.stop_arm()
        self.arm_motion = ArmMotion(trajectory)
        return self.arm_motion

    def stop_arm(self) -> None:
        """Stop where it is (kinematically: at once)."""
        if self.arm_motion is not None and not self.arm_motion.done:
            self.arm_motion.stopped = True
            self.arm_motion.finished.set()
        self.arm_velocities = np.zeros_like(self.arm_velocities)
        self.robot.set_arm(self.robot.arm_positions())

    # --- sensors
    def scan(self) -> Scan:
        return cast(self.client, self.config.lidar, *self.robot.link_pose(description.LIDAR_FRAME))

    def capture(self) -> tuple[Capture, Transform]:
        """An RGB-D render from the optical frame, and that frame's pose in `map`."""
        position, quaternion = self.robot.link_pose(description.CAMERA_OPTICAL_FRAME)
        capture = render(self.client, self.config.camera, position, quaternion)
        return capture, Transform.from_pose(position, quaternion)

    def contacts(self) -> list[Contact]:
        """Robot links touching trunks, branches or obstacles."""
        self.client.performCollisionDetection()
        found = []
        for point in self.client.getContactPoints(bodyA=self.robot.body):
            other = point[2]
            if other not in self.scene.solids:
                continue
            found.append(Contact(body_a=self.robot.link_names[point[3]],
                                 body_b=self.scene.names[other],
                                 position=Vector3(x=point[6][0], y=point[6][1], z=point[6][2]),
                                 normal_force=point[9], penetration_m=max(0.0, -point[8])))
        return found

    # --- gripper
    def grasp(self) -> Outcome:
        tcp = Transform.from_pose(*self.robot.link_pose(description.TOOL_FRAME))
        return self.fruits.grasp(tcp, description.TOOL_FRAME, self.config.grasp_radius_m)

    def release(self) -> Outcome:
        tcp = Transform.from_pose(*self.robot.link_pose(description.TOOL_FRAME))
        bin_pose = Transform.from_pose(*self.robot.link_pose(description.BIN_LINK))
        outcome = self.fruits.release(tcp, bin_pose, self.bin_box, description.BIN_LINK)
        for fruit in self.fruits.items.values():
            if fruit.state == "dropped":
                self.client.resetBasePositionAndOrientation(fruit.body, fruit.position.tolist(),
                                                            [0, 0, 0, 1])
        self._carry_fruits()
        return outcome
