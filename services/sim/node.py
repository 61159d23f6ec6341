"""The simulator on the fabric: one loop thread steps the world and publishes; Zenoh callbacks
and query handlers only hand work to that loop (PyBullet is not thread-safe)."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import description
from fabric.action import Aborted, ActionServer, ServerGoal
from fabric.node import Node, Rejected
from schemas.base import Time
from schemas.geometry import Pose, Quaternion, Vector3
from schemas.sim import (
    ARM_JOINTS,
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    BaseCommand,
    BaseState,
    CameraFrame,
    CameraIntrinsics,
    CameraRequest,
    Clock,
    CompressedImage,
    Contacts,
    FrameTransforms,
    GripperAction,
    GripperRequest,
    GripperResponse,
    GroundTruth,
    JointState,
    LaserScan,
    Odometry,
)
from schemas.world import load_world
from services.sim import messages
from services.sim.camera import encode_depth_png, encode_jpeg
from services.sim.config import SimConfig
from services.sim.inbox import Inbox, InboxClosed
from services.sim.pacing import Pacer
from services.sim.simulator import Simulator
from services.sim.trajectory import limit_violation

log = logging.getLogger(__name__)
T = TypeVar("T")

FEEDBACK_PERIOD_S = 0.1  # wall seconds between arm feedback messages
STATS_PERIOD_S = 10.0  # sim seconds between log lines about the loop's speed


class Every:
    """A sim-time schedule: due at first, first + period, ... (late ticks are not made up)."""

    def __init__(self, period: float, first: float = 0.0) -> None:
        self.period = period
        self._next = first

    def due(self, sim_time: float) -> bool:
        if sim_time + 1e-9 < self._next:
            return False
        self._next += self.period
        if self._next <= sim_time:
            self._next = sim_time + self.period
        return True


@dataclass
class LoopStats:
    steps: int = 0
    step_seconds: float = 0.0
    renders: int = 0
    render_seconds: float = 0.0
    achieved_factor: float = 0.0

    @property
    def mean_step_ms(self) -> float:
        return 1000 * self.step_seconds / self.steps if self.steps else 0.0

    @property
    def mean_render_ms(self) -> float:
        return 1000 * self.render_seconds / self.renders if self.renders else 0.0


def main(node: Node, config: SimConfig) -> None:
    world = load_world(config.world)
    sim = Simulator(world, config)
    log.info("world %r: %d trees, %d fruits, %d obstacles", world.name, len(world.trees),
             len(world.fruits), len(world.obstacles))
    try:
        SimService(node, sim).run()
    finally:
        sim.close()


class SimService:
    def __init__(self, node: Node, sim: Simulator) -> None:
        self.node, self.sim, self.config = node, sim, sim.config
        self.keys = node.keys
        self.inbox = Inbox()
        self.stats = LoopStats()
        self._schedules = {
            "state": Every(1.0 / self.config.state_rate_hz),
            "scan": Every(1.0 / self.config.scan_rate_hz),
            "truth": Every(1.0 / self.config.truth_rate_hz),
            "tf_static": Every(self.config.tf_static_period_s),
            "stats": Every(STATS_PERIOD_S, first=STATS_PERIOD_S),
        }
        node.subscribe(self.keys.cmd_vel, BaseCommand, self._on_cmd_vel)
        node.serve(self.keys.camera_capture, CameraRequest, self._on_capture)
        node.serve(self.keys.gripper, GripperRequest, self._on_gripper)
        ActionServer(node, self.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                     ArmTrajectoryResult, self._execute_arm, self._validate_arm)

    # --- the loop
    def run(self) -> None:
        pacer = Pacer(self.config.real_time_factor)
        announced = False
        try:
            while not self.node.shutdown.is_set():
                delay = pacer.delay(self.sim.time)
                if delay > 0 and self.node.shutdown.wait(delay):
                    break
                self.inbox.run_pending()
                started = time.perf_counter()
                self.sim.step()
                self.stats.steps += 1
                self.stats.step_seconds += time.perf_counter() - started
                self.stats.achieved_factor = pacer.achieved_factor(self.sim.time)
                self._publish_due()
                if not announced:
                    self.node.announce()
                    announced = True
        finally:
            self.inbox.close()

    def _publish_due(self) -> None:
        t = self.sim.time
        due = {name: s.due(t) for name, s in self._schedules.items()}
        if due["tf_static"]:
            self.node.publish(self.keys.tf_static, FrameTransforms,
                              transforms=messages.static_transforms(Time.now()))
        if due["state"]:
            self._publish_state()
        if due["scan"]:
            self.node.publish(self.keys.scan, LaserScan,
                              **messages.laser_scan(self.sim, self.sim.scan()))
        if due["truth"]:
            self.node.publish(self.keys.ground_truth, GroundTruth,
                              **messages.ground_truth(self.sim))
        if due["stats"]:
            s = self.stats
            log.info("sim %.1f s: step %.3f ms mean, factor %.2f achieved, %d renders %.1f ms mean",
                     t, s.mean_step_ms, s.achieved_factor, s.renders, s.mean_render_ms)

    def _publish_state(self) -> None:
        sim, keys, publish = self.sim, self.keys, self.node.publish
        localized = sim.localized_pose()
        publish(keys.clock, Clock, sim_time=sim.time, real_time_factor=self.stats.achieved_factor)
        publish(keys.base_state, BaseState, **messages.base_state(sim, localized))
        publish(keys.odom, Odometry, **messages.odometry(sim))
        publish(keys.joint_states, JointState, **messages.joint_state(sim))
        publish(keys.tf, FrameTransforms,
                transforms=messages.dynamic_transforms(sim, localized, Time.now()))
        contacts = sim.contacts()
        if contacts:
            publish(keys.contacts, Contacts, sim_time=sim.time, contacts=contacts)

    def _on_loop(self, work: Callable[[], T]) -> T:
        """Run `work` on the loop's thread; a query that cannot be served gets an error reply."""
        try:
            return self.inbox.call(work, self.config.request_timeout_s)
        except InboxClosed as exc:
            raise Rejected(str(exc)) from exc
        except TimeoutError as exc:
            raise Rejected(f"the simulator did not answer within "
                           f"{self.config.request_timeout_s:.1f} s") from exc

    # --- base
    def _on_cmd_vel(self, message: BaseCommand) -> None:
        twist = message.twist
        self.inbox.post(lambda: self.sim.command_base(twist.linear, twist.angular))

    # --- camera
    def _on_capture(self, request: CameraRequest) -> CameraFrame:
        def render() -> tuple:
            started = time.perf_counter()
            capture, pose = self.sim.capture()
            self.stats.renders += 1
            self.stats.render_seconds += time.perf_counter() - started
            return capture, pose, self.sim.time

        capture, pose, sim_time = self._on_loop(render)
        c = self.config.camera
        color = encode_jpeg(capture.rgb, c.jpeg_quality)
        depth = encode_depth_png(capture.depth_m) if request.include_depth else None
        t, q = pose.translation, pose.quaternion
        frame = CameraFrame(
            header=self.node.header(self.keys.camera_capture), sim_time=sim_time,
            frame_id=description.CAMERA_OPTICAL_FRAME,
            intrinsics=CameraIntrinsics(width=c.width, height=c.height, fx=c.fx, fy=c.fy,
                                        cx=c.cx, cy=c.cy),
            camera_pose=Pose(position=Vector3(x=t[0], y=t[1], z=t[2]),
                             orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])),
            color_jpeg=color, depth_png=depth)
        self._publish_image(self.keys.camera_image, frame, color, "jpeg")
        if depth is not None:
            self._publish_image(self.keys.camera_depth, frame, depth, "png")
        return frame

    def _publish_image(self, key: str, frame: CameraFrame, data: str, fmt: str) -> None:
        self.node.publish(key, CompressedImage, timestamp=frame.header.stamp,
                          frame_id=frame.frame_id, data=data, format=fmt)

    # --- gripper
    def _on_gripper(self, request: GripperRequest) -> GripperResponse:
        act = self.sim.grasp if request.action is GripperAction.GRASP else self.sim.release
        outcome = self._on_loop(act)
        log.info("gripper %s: ok=%s %s", request.action.value, outcome.ok, outcome.reason)
        return GripperResponse(header=self.node.header(self.keys.gripper), ok=outcome.ok,
                               holding=outcome.holding, reason=outcome.reason)

    # --- arm
    def _validate_arm(self, goal: ArmTrajectoryGoal) -> str | None:
        return limit_violation([p.positions for p in goal.points], ARM_JOINTS,
                               description.arm_joint_limits())

    def _execute_arm(self, goal: ServerGoal) -> ArmTrajectoryResult:
        waypoints = [p.positions for p in goal.goal.points]
        try:
            motion = self.inbox.call(lambda: self.sim.start_arm(waypoints),
                                     self.config.request_timeout_s)
            while not motion.finished.wait(FEEDBACK_PERIOD_S):
                if self.node.shutdown.is_set():
                    raise Aborted("the simulator is shutting down")
                if goal.cancel_requested.is_set():
                    self.inbox.call(self.sim.stop_arm, self.config.request_timeout_s)
                    break
                positions, _ = motion.trajectory.sample(motion.elapsed)
                goal.publish_feedback(ArmTrajectoryFeedback(positions=positions.tolist(),
                                                            progress=motion.progress))
            positions = self.inbox.call(lambda: self.sim.robot.arm_positions().tolist(),
                                        self.config.request_timeout_s)
            goal.publish_feedback(ArmTrajectoryFeedback(positions=positions,
                                                        progress=motion.progress))
        except (InboxClosed, TimeoutError) as exc:
            raise Aborted(f"the simulator stopped answering: {exc}") from exc
        return ArmTrajectoryResult(reached=not motion.stopped, positions=positions,
                                   duration_s=motion.elapsed,
                                   reason="stopped before the end" if motion.stopped else "")
