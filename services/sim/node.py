"""The simulator on the fabric: one loop thread steps the world and publishes; Zenoh callbacks
and query handlers only hand work to that loop (PyBullet is not thread-safe)."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import TypeVar

import description
from fabric.action import Aborted, ActionServer, ServerGoal
from fabric.node import Node, Rejected
from schemas.base import Time
from schemas.failure import FailureCode
from schemas.geometry import Pose, Quaternion, Vector3
from schemas.images import encode_depth_png, encode_jpeg
from schemas.sim import (
    ARM_JOINTS,
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    BaseCommand,
    BaseState,
    CalibrationBoardRequest,
    CalibrationBoardResponse,
    CameraFrame,
    CameraIntrinsics,
    CameraRequest,
    CameraTruth,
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
from services.sim.capture import CaptureLimiter, Frame, RateLimited
from services.sim.config import SimConfig
from services.sim.frames import Transform
from services.sim.inbox import Inbox, InboxClosed
from services.sim.lockstep import Lockstep
from services.sim.pacing import Every, LoopStats, Mode, ModeTimes, Pacer
from services.sim.persist import StateFile, mismatch, parent_id, world_id
from services.sim.simulator import Simulator
from services.sim.still_states import StillStates
from services.sim.trajectory import limit_violation, timing_violation

log = logging.getLogger(__name__)
T = TypeVar("T")

FEEDBACK_PERIOD_S = 0.1  # wall seconds between arm feedback messages
# how often a playing motion looks for a cancel: unpaced at ~20x, 0.01 s is ~0.2 s simulated
CANCEL_POLL_S = 0.01
STATS_PERIOD_S = 10.0  # sim seconds between log lines about the loop's speed
HOLD_SLICE_S = 0.002  # how long a loop held for a follower's command waits on the inbox at once


class SimService:
    """The simulator's loop and its queries. It owns the PyBullet world from construction to the
    end of `run`, which closes it."""

    def __init__(self, node: Node, config: SimConfig) -> None:
        self._node, self._config, self._keys = node, config, node.keys
        self._inbox = Inbox()
        self._stats = LoopStats()
        self._still = StillStates(config.still_state_period_s)
        self._lockstep = Lockstep(config.command_latency_s, config.lockstep_timeout_s,
                                  config.cmd_timeout_s)
        self._capture_lock = threading.Lock()  # one capture at a time: a queue of one
        self._limiter = CaptureLimiter(config.camera.frame_interval_s,
                                       config.camera.max_render_share)
        world = load_world(config.world)
        self._sim = Simulator(world, config)
        log.info("world %r: %d trees, %d fruits, %d obstacles", world.name, len(world.trees),
                 len(world.fruits), len(world.obstacles))
        self._world_id, self._parent = world_id(world), parent_id()
        self._store: StateFile | None = None
        try:
            if config.state_file is not None:
                self._store = StateFile.open(config.state_file.replace("{robot}",
                                                                       self._keys.robot))
            if self._store is not None:
                self._restore(self._store)
            self._schedules = {
                "state": Every(1.0 / config.state_rate_hz),
                "scan": Every(1.0 / config.scan_rate_hz),
                "truth": Every(1.0 / config.truth_rate_hz),
                "tf_static": Every(config.tf_static_period_s),
                "stats": Every(STATS_PERIOD_S, first=self._sim.time + STATS_PERIOD_S),
                "persist": Every(config.state_period_s),
            }
            self._cmd_vel = node.subscribe(self._keys.cmd_vel, BaseCommand, self._on_cmd_vel)
            self._capture = node.serve(self._keys.camera_capture, CameraRequest, self._on_capture)
            self._gripper = node.serve(self._keys.gripper, GripperRequest, self._on_gripper)
            self._board = node.serve(self._keys.calibration_board, CalibrationBoardRequest,
                                     self._on_board)
            self._arm = ActionServer(node, self._keys.arm, ArmTrajectoryGoal,
                                     ArmTrajectoryFeedback, ArmTrajectoryResult,
                                     self._execute_arm, self._validate_arm)
        except BaseException:
            # a service that failed to build is never run, so never closed
            if self._store is not None:
                self._store.close(discard=False)
            self._sim.close()
            raise

    # --- the loop
    def run(self) -> None:
        try:
            self._loop()
        finally:
            # a shutdown that was asked for (a signal, `orchard down`, the supervisor gone) is
            # clean: the next start is a fresh one. Anything else is a crash: the state stays
            # for the restart.
            clean = self._node.shutdown.is_set()
            self._inbox.close()
            if self._store is not None:
                self._store.close(discard=clean)
                if clean:
                    log.info("clean shutdown: removed the state file %s", self._store.path)
                else:
                    log.warning("stopping without a shutdown: kept the state file %s for a "
                                "restart", self._store.path)
            self._sim.close()

    def _restore(self, store: StateFile) -> None:
        """Resume from the state file when it is this simulator's, else start fresh."""
        state, why = store.load()
        if state is not None:
            why = mismatch(state, self._keys.robot, self._world_id, self._parent) or ""
        if state is None or why:
            log.info("starting fresh from the world's start pose: %s", why)
            return
        # a crash comes before the next write: the clock goes on from past the crash, never back
        ahead = self._config.state_period_s + self._config.physics_step_s
        try:
            self._sim.restore(state, time_ahead_s=ahead)
        except ValueError as exc:  # refused before anything changed
            log.warning("starting fresh: the state file %s does not fit this world: %s",
                        store.path, exc)
            return
        except Exception:  # half restored: fail this start, and make the next one fresh
            log.exception("restoring from %s failed: removed it", store.path)
            store.path.unlink(missing_ok=True)
            raise
        pose = state.base_pose
        counts: dict[str, int] = {}
        for fruit in state.fruits:
            counts[fruit.state] = counts.get(fruit.state, 0) + 1
        log.info("restored the state saved %.1f s ago in %s: sim time %.2f s, base at (%.3f, "
                 "%.3f, %.3f rad), fruits %s", time.time() - state.saved_at, store.path,
                 self._sim.time, pose.x, pose.y, pose.yaw,
                 ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "none")

    def _save_state(self) -> None:
        """On the loop's thread."""
        if self._store is not None:
            self._store.save(self._sim.snapshot(self._keys.robot, self._world_id, self._parent,
                                                time.time()))

    def _loop(self) -> None:
        config, sim, stats = self._config, self._sim, self._stats
        pacer = Pacer(config.real_time_factor, sim_start=sim.time,
                      idle_factor=config.idle_real_time_factor)
        announced, moved = False, Mode.IDLE  # moved: what moved at the last step
        while not self._node.shutdown.is_set():
            began, mode = time.perf_counter(), self._mode()
            # wait on the inbox until the step is due: a command or a query is served at once,
            # and one that sets something moving ends the wait (unpaced, busy is not waited)
            while (delay := pacer.delay(sim.time, busy=mode is not Mode.IDLE)) > 0:
                if self._inbox.run_pending(wait_s=delay):
                    mode = self._mode()
            self._inbox.run_pending()
            if self._lockstep.holds(sim.time):
                stats.lockstep_waits += 1
                while self._lockstep.holds(sim.time) and not self._node.shutdown.is_set():
                    self._inbox.run_pending(wait_s=HOLD_SLICE_S)
                stats.add(mode, 0.0, time.perf_counter() - began)  # the wait is the drive's
                began = time.perf_counter()
            self._lockstep.apply_due(sim.time)
            started = time.perf_counter()
            sim.step()
            stats.steps += 1
            stats.step_seconds += time.perf_counter() - started
            stats.achieved_factor = pacer.achieved_factor(sim.time)
            after = self._mode()  # what moves after this step: a change sends every state
            self._publish_due(after, changed=after is not moved)
            moved = after
            stats.add(mode, config.physics_step_s, time.perf_counter() - began)
            if not announced:  # only once the first state is out is the simulator serving
                self._node.announce()
                announced = True
        log.info("loop totals: %s; %d steps held for a follower, %d timed out; contact queries: "
                 "%d asked, %d known clear without asking", stats.total.describe(),
                 stats.lockstep_waits, self._lockstep.timeouts, sim.contact_queries,
                 sim.contact_queries_skipped)

    def _mode(self) -> Mode:
        sim = self._sim
        if self._lockstep.driving(sim.time) or sim.drive.moving:
            return Mode.DRIVING
        motion = sim.arm_motion
        return Mode.ARM if motion is not None and not motion.done else Mode.IDLE

    def _publish_due(self, mode: Mode, changed: bool) -> None:
        """`changed`: what moves changed at this step (everything goes out at once then)."""
        t = self._sim.time
        due = {name: s.due(t) for name, s in self._schedules.items()}
        if due["tf_static"]:
            self._node.publish(self._keys.tf_static, FrameTransforms,
                               transforms=messages.static_transforms(Time.now()))
        if due["state"] or changed:
            fast = self._config.real_time_factor <= 0 and mode is not Mode.IDLE
            self._publish_state(thin=fast and not changed)
        if due["scan"]:
            self._node.publish(self._keys.scan, LaserScan,
                               **messages.laser_scan(self._sim, self._sim.scan()))
        if due["truth"]:
            self._node.publish(self._keys.ground_truth, GroundTruth,
                               **messages.ground_truth(self._sim))
        if due["persist"]:
            self._save_state()
        if due["stats"]:
            s = self._stats
            log.info("sim %.1f s: step %.3f ms mean; factor %s; %d renders %.1f ms mean, %d "
                     "captures answered with the last frame, %d rate limited", t,
                     s.mean_step_ms, s.period.describe(), s.renders, s.mean_render_ms,
                     s.captures_reused, s.captures_limited)
            s.period = ModeTimes()

    def _publish_state(self, thin: bool) -> None:
        """`thin`: the loop runs fast; repeats of a still state go out less often."""
        sim, keys, publish, still = self._sim, self._keys, self._node.publish, self._still
        truth, odometry = messages.base_truth(sim), messages.odometry(sim)
        joints = messages.joint_state(sim)
        # odometry first: the localiser's estimate from it is what a follower answers, under
        # way while the rest goes out; a follower waits for every one, moving or not, so it is
        # never thinned while one drives
        if still.send("odom", (odometry["pose"], odometry["twist"]), sim.time,
                      thin and not self._lockstep.engaged):
            publish(keys.odom, Odometry, **odometry)
            self._lockstep.state_published(sim.time)
        if still.send("truth", (truth["pose"], truth["velocity"]), sim.time, thin):
            publish(keys.base_truth, BaseState, express=False, **truth)
        publish(keys.clock, Clock, express=False, sim_time=sim.time,
                real_time_factor=self._stats.achieved_factor)
        if still.send("joints", (joints["position"], joints["velocity"]), sim.time, thin):
            publish(keys.joint_states, JointState, express=False, **joints)
        # tf carries what changed: a transform is the same until its frame moves
        stamp, transforms = Time.now(), []
        if still.send("tf_base", odometry["pose"], sim.time, thin):
            transforms += messages.base_transforms(sim, stamp)
        if still.send("tf_arm", joints["position"], sim.time, thin):
            transforms += messages.arm_transforms(joints["position"], stamp)
        if transforms:
            publish(keys.tf, FrameTransforms, express=False, transforms=transforms)
        contacts = sim.contacts()
        if contacts:  # the judge's; the fleet's are those the bumper felt
            publish(keys.contacts_truth, Contacts, sim_time=sim.time, contacts=contacts)
        sensed = [c for c in contacts if c.blocked]
        if sensed:
            publish(keys.contacts, Contacts, sim_time=sim.time, contacts=sensed)

    def _on_loop(self, work: Callable[[], T]) -> T:
        """Run `work` on the loop's thread; a query that cannot be served gets an error reply."""
        try:
            return self._inbox.call(work, self._config.request_timeout_s)
        except InboxClosed as exc:
            raise Rejected(str(exc)) from exc
        except TimeoutError as exc:
            raise Rejected(f"the simulator did not answer within "
                           f"{self._config.request_timeout_s:.1f} s", FailureCode.TIMEOUT) from exc

    # --- base
    def _on_cmd_vel(self, message: BaseCommand) -> None:
        twist, sim = message.twist, self._sim

        def command() -> None:
            self._lockstep.command(message.state_time,
                                   lambda: sim.command_base(twist.linear, twist.angular),
                                   sim.time)

        self._inbox.post(command)

    # --- camera
    def _on_capture(self, request: CameraRequest) -> CameraFrame:
        with self._capture_lock:  # whatever the transport: one capture at a time
            try:
                last = self._limiter.admit(self._sim.scene_version, self._sim.time)
            except RateLimited as exc:
                self._stats.captures_limited += 1
                raise Rejected(str(exc), exc.code) from exc
            if last is not None:
                self._stats.captures_reused += 1
                if request.include_depth and last.depth_png is None:
                    last.depth_png = encode_depth_png(last.capture.depth_m)
                message = self._camera_frame(last, request.include_depth)
                self._publish_truth(last, message)
                return message
            frame = self._render(request.include_depth)
        message = self._camera_frame(frame, request.include_depth)
        self._publish_truth(frame, message)
        self._publish_image(self._keys.camera_image, message, frame.color_jpeg, "jpeg")
        if message.depth_png is not None:
            self._publish_image(self._keys.camera_depth, message, message.depth_png, "png")
        return message

    def _render(self, include_depth: bool) -> Frame:
        """Under the capture lock: render on the loop, tell the limiter, encode off the loop."""
        took = 0.0

        def render() -> Frame:
            nonlocal took
            started = time.perf_counter()
            version = self._sim.scene_version
            capture, pose = self._sim.capture()
            took = time.perf_counter() - started
            self._stats.renders += 1
            self._stats.render_seconds += took
            return Frame(capture, pose, self._sim.time, version, "", None)

        frame = self._on_loop(render)
        self._limiter.rendered(frame, took)  # the loop is free again: the flood gap starts now
        frame.color_jpeg = encode_jpeg(frame.capture.rgb, self._config.camera.jpeg_quality)
        if include_depth:
            frame.depth_png = encode_depth_png(frame.capture.depth_m)
        return frame

    def _camera_frame(self, frame: Frame, include_depth: bool) -> CameraFrame:
        c = self._config.camera
        return CameraFrame(
            header=self._node.header(self._keys.camera_capture), sim_time=frame.sim_time,
            frame_id=description.CAMERA_OPTICAL_FRAME,
            intrinsics=CameraIntrinsics(width=c.width, height=c.height, fx=c.fx, fy=c.fy,
                                        cx=c.cx, cy=c.cy),
            color_jpeg=frame.color_jpeg, depth_png=frame.depth_png if include_depth else None)

    def _publish_truth(self, frame: Frame, message: CameraFrame) -> None:
        """The true camera behind a capture reply, on the evaluation key."""
        truth, c = self._sim.camera_truth, self._config.camera
        self._node.publish(
            self._keys.camera_truth, CameraTruth, sim_time=frame.sim_time,
            stamp=message.header.stamp, frame_id=message.frame_id,
            camera_pose=_pose(frame.pose), mount_offset=_pose(truth.mount),
            intrinsics=CameraIntrinsics(width=c.width, height=c.height, fx=truth.fx,
                                        fy=truth.fy, cx=truth.cx, cy=truth.cy),
            distortion=list(truth.distortion), depth_noise_per_m2=truth.depth_noise_per_m2)

    def _publish_image(self, key: str, frame: CameraFrame, data: str, fmt: str) -> None:
        self._node.publish(key, CompressedImage, timestamp=frame.header.stamp,
                           frame_id=frame.frame_id, data=data, format=fmt)

    # --- calibration board
    def _on_board(self, request: CalibrationBoardRequest) -> CalibrationBoardResponse:
        header = self._node.header(self._keys.calibration_board)
        if request.remove:
            removed = self._on_loop(self._sim.remove_board)
            return CalibrationBoardResponse(header=header, ok=True, placed=False,
                                            reason="" if removed else "there was no board")
        if request.pose is None:
            raise Rejected("a board needs a pose (or remove: true)")
        p, q = request.pose.position, request.pose.orientation
        board = Transform.from_pose((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        self._on_loop(lambda: self._sim.place_board(board, request.columns, request.rows,
                                                    request.square_m))
        log.info("calibration board %dx%d of %.3f m squares placed", request.columns,
                 request.rows, request.square_m)
        return CalibrationBoardResponse(header=header, ok=True, placed=True)

    # --- gripper
    def _on_gripper(self, request: GripperRequest) -> GripperResponse:
        if request.action is GripperAction.STATUS:
            holding = self._on_loop(lambda: self._sim.fruits.holding is not None)
            return GripperResponse(header=self._node.header(self._keys.gripper), ok=True,
                                   holding=holding, reason="holding" if holding else "empty")
        act = self._sim.grasp if request.action is GripperAction.GRASP else self._sim.release

        def act_and_save():  # a fruit's new state is written at once, not at the next period
            outcome = act()
            if outcome.ok:
                self._save_state()
            return outcome

        outcome = self._on_loop(act_and_save)
        log.info("gripper %s: ok=%s %s", request.action.value, outcome.ok, outcome.reason)
        return GripperResponse(header=self._node.header(self._keys.gripper), ok=outcome.ok,
                               holding=outcome.holding is not None, reason=outcome.public)

    # --- arm
    def _validate_arm(self, goal: ArmTrajectoryGoal) -> str | None:
        return (limit_violation([p.positions for p in goal.points], ARM_JOINTS,
                                description.arm_joint_limits())
                or timing_violation(goal.points, description.arm_max_velocities()))

    def _execute_arm(self, goal: ServerGoal) -> ArmTrajectoryResult:
        points = goal.goal.points
        try:
            motion = self._inbox.call(lambda: self._sim.start_arm(points),
                                      self._config.request_timeout_s)
            next_feedback = time.monotonic() + FEEDBACK_PERIOD_S
            while not motion.finished.wait(CANCEL_POLL_S):
                if self._node.shutdown.is_set():
                    raise Aborted("the simulator is shutting down")
                if goal.cancel_requested.is_set():
                    self._inbox.call(self._sim.stop_arm, self._config.request_timeout_s)
                    break
                if time.monotonic() >= next_feedback:
                    next_feedback += FEEDBACK_PERIOD_S
                    positions, _ = motion.trajectory.sample(motion.elapsed)
                    goal.publish_feedback(ArmTrajectoryFeedback(positions=positions.tolist(),
                                                                progress=motion.progress))
            positions = self._inbox.call(lambda: self._sim.robot.arm_positions().tolist(),
                                         self._config.request_timeout_s)
            goal.publish_feedback(ArmTrajectoryFeedback(positions=positions,
                                                        progress=motion.progress))
        except ValueError as exc:  # timed points that outrun a joint
            raise Aborted(str(exc)) from exc
        except (InboxClosed, TimeoutError) as exc:
            raise Aborted(f"the simulator stopped answering: {exc}") from exc
        return ArmTrajectoryResult(reached=not motion.stopped, positions=positions,
                                   duration_s=motion.elapsed,
                                   reason="stopped before the end" if motion.stopped else "")


def _pose(transform: Transform) -> Pose:
    t, q = transform.translation, transform.quaternion
    return Pose(position=Vector3(x=t[0], y=t[1], z=t[2]),
                orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
