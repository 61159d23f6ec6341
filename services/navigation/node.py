"""The navigation service: the navigate action, wiring grid, planner and follower to the fabric.

Base states arrive on a Zenoh thread and are only stored; the goal thread waits for each new one,
computes the follower's command and publishes it, so the command rate follows the simulator's.
Whatever ends a goal (success, abort, cancel, an error), the base is left with a zero command.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque

from description import BASE_FRAME, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from fabric.action import Aborted, ActionServer, ServerGoal
from fabric.node import Node
from schemas.geometry import Pose2D, Twist2D, wrap_angle
from schemas.navigation import (
    NavigateFeedback,
    NavigateGoal,
    NavigateResult,
    OccupancyGrid,
    Path,
)
from schemas.sim import BaseCommand, BaseState, FrameTransforms, LaserScan
from schemas.world import World, load_world
from services.navigation.config import NavigationConfig
from services.navigation.follower import Command, PathFollower, Phase, Tolerances
from services.navigation.planner import Plan, Planner, PlannerSettings, PlanningError
from worldmap.footprint import Footprint
from worldmap.grid import Grid, grid_from_world

log = logging.getLogger(__name__)

_NOMINAL_DT = 0.04  # the simulator's 25 Hz, for a step whose sim time went backwards
_WAIT_SLICE_S = 0.05  # how often a goal waiting for base states looks at its cancel flag
_SCAN_POSE_SKEW_S = 0.05  # a scan is placed with a base state at most this far apart in sim time
_STOP = Twist2D(linear=0.0, angular=0.0)


class BaseStates:
    """The newest base states from the simulator, and a way to wait for the next one."""

    def __init__(self, keep: int = 50) -> None:
        self._changed = threading.Condition()
        self._recent: deque[BaseState] = deque(maxlen=keep)
        self._count = 0

    def put(self, state: BaseState) -> None:
        with self._changed:
            self._recent.append(state)
            self._count += 1
            self._changed.notify_all()

    def latest(self) -> tuple[int, BaseState | None]:
        with self._changed:
            return self._count, self._recent[-1] if self._recent else None

    def wait_after(self, count: int, timeout: float,
                   cancel: threading.Event) -> tuple[int, BaseState] | None:
        """The first state newer than the `count`th; None on timeout or once `cancel` is set."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while self._count <= count:
                left = deadline - time.monotonic()
                if left <= 0 or cancel.is_set():
                    return None
                self._changed.wait(min(left, _WAIT_SLICE_S))
            return self._count, self._recent[-1]

    def nearest(self, sim_time: float) -> BaseState | None:
        with self._changed:
            return min(self._recent, key=lambda s: abs(s.sim_time - sim_time), default=None)


class Navigator:
    def __init__(self, node: Node, config: NavigationConfig, world: World) -> None:
        self._node, self._config = node, config
        self._settings = PlannerSettings(time_s=config.planner_time_s,
                                         attempts=config.planner_attempts, seed=config.seed,
                                         start_escape_m=config.start_escape_m,
                                         max_reverse_m=config.max_reverse_m)
        began = time.perf_counter()
        grid = grid_from_world(world, config.grid_resolution_m)
        log.info("grid %dx%d at %.2f m built in %.1f ms", grid.width, grid.height,
                 grid.resolution, (time.perf_counter() - began) * 1e3)
        self._use_grid(grid)
        self.states = BaseStates()
        self._scan: LaserScan | None = None
        self._laser_mounts: dict[str, Pose2D] = {}
        node.subscribe(node.keys.base_state, BaseState, self.states.put)
        if config.scan_obstacles:
            node.subscribe(node.keys.scan, LaserScan, self._on_scan)
            node.subscribe(node.keys.tf_static, FrameTransforms, self._on_tf_static)
        ActionServer(node, node.keys.navigate, NavigateGoal, NavigateFeedback, NavigateResult,
                     self.execute, validate=self.validate)

    def _use_grid(self, grid: Grid) -> None:
        """Swap in a planner over a new grid; a running goal keeps the planner it took."""
        self._planner = Planner(
            Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, self._config.footprint_margin_m),
            Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, 0.0), self._settings)

    @property
    def grid(self) -> Grid:
        return self._planner.padded.grid

    def refresh_grid(self) -> None:
        """Fold the newest scan in (when configured) and publish the grid."""
        if self._scan is not None:
            self._fold_scan(self._scan)
        grid = self.grid
        self._node.publish(self._node.keys.grid, OccupancyGrid, resolution=grid.resolution,
                           width=grid.width, height=grid.height, origin_x=grid.origin_x,
                           origin_y=grid.origin_y, data=grid.occupancy_bytes())

    def _on_scan(self, scan: LaserScan) -> None:
        self._scan = scan

    def _on_tf_static(self, message: FrameTransforms) -> None:
        for t in message.transforms:
            if t.parent_frame_id == BASE_FRAME:
                self._laser_mounts[t.child_frame_id] = Pose2D(
                    x=t.translation.x, y=t.translation.y, yaw=t.rotation.yaw())

    def _fold_scan(self, scan: LaserScan) -> None:
        mount = self._laser_mounts.get(scan.frame_id)
        base = self.states.nearest(scan.sim_time)
        if mount is None or base is None or abs(base.sim_time - scan.sim_time) > _SCAN_POSE_SKEW_S:
            log.debug("scan from %s not placed: no mount or no base state near its time",
                      scan.frame_id)
            return
        self._use_grid(self.grid.with_scan(scan, compose(base.pose, mount)))

    def validate(self, goal: NavigateGoal) -> str | None:
        if self.states.latest()[1] is None:
            return f"no base state received yet on {self._node.keys.base_state}"
        planner = self._planner
        target, bounds = goal.target, planner.padded.grid.bounds
        if not bounds.contains(target.x, target.y):
            return (f"goal ({target.x:.2f}, {target.y:.2f}) is off the map: bounds are "
                    f"x {bounds.x_min:.2f}..{bounds.x_max:.2f}, "
                    f"y {bounds.y_min:.2f}..{bounds.y_max:.2f}")
        contact = planner.goal_contact(target)
        if contact is not None:
            return (f"goal footprint (with {self._config.footprint_margin_m:.2f} m margin) "
                    f"overlaps {contact.describe()}")
        return None

    def execute(self, goal: ServerGoal[NavigateGoal, NavigateFeedback]) -> NavigateResult:
        count, state = self.states.latest()
        if state is None:
            raise Aborted("no base state")
        target = goal.goal.target
        goal.publish_feedback(NavigateFeedback(
            pose=state.pose, velocity=state.velocity, phase="planning",
            distance_remaining_m=math.hypot(target.x - state.pose.x, target.y - state.pose.y)))
        try:
            plan = self._planner.plan(state.pose, target)
        except PlanningError as exc:
            raise Aborted(str(exc)) from exc
        log.info("goal %s: %d waypoints, %.2f m, planned in %.0f ms (%d attempts)", goal.goal_id,
                 len(plan.waypoints), plan.length_m, plan.seconds * 1e3, plan.attempts)
        self._node.publish(self._node.keys.path, Path, poses=list(plan.waypoints))
        try:
            return self._follow(goal, plan, count, state)
        finally:
            self._command(_STOP)

    def _follow(self, goal: ServerGoal[NavigateGoal, NavigateFeedback], plan: Plan, count: int,
                state: BaseState) -> NavigateResult:
        request, config = goal.goal, self._config
        tolerances = Tolerances(request.position_tolerance_m, request.yaw_tolerance_rad)
        follower = PathFollower(plan.waypoints, tolerances, config.follower, plan.reversing)
        started, previous, next_feedback = state.sim_time, state.sim_time, 0.0
        while True:
            newer = self.states.wait_after(count, config.base_state_timeout_s,
                                           goal.cancel_requested)
            if goal.cancel_requested.is_set():
                log.info("goal %s canceled", goal.goal_id)
                return self._result(request, plan, state, started)
            if newer is None:
                raise Aborted(f"no base state for {config.base_state_timeout_s:.1f} s")
            count, state = newer
            if state.sim_time - started > config.goal_timeout_s:
                left = math.hypot(request.target.x - state.pose.x, request.target.y - state.pose.y)
                raise Aborted(f"timed out after {config.goal_timeout_s:.0f} sim s, "
                              f"{left:.2f} m from the goal")
            dt = state.sim_time - previous
            previous = state.sim_time
            command = follower.update(state.pose, state.velocity,
                                      dt if 0 < dt <= 0.5 else _NOMINAL_DT)
            self._command(command.twist)
            if time.monotonic() >= next_feedback or command.phase is Phase.DONE:
                next_feedback = time.monotonic() + 1 / config.feedback_rate_hz
                goal.publish_feedback(_feedback(state, command))
            if command.phase is Phase.DONE:
                result = self._result(request, plan, state, started)
                if not result.reached:
                    log.warning("goal %s: stopped %.3f m and %.2f deg from the goal", goal.goal_id,
                                result.position_error_m, result.yaw_error_deg)
                return result

    def _result(self, request: NavigateGoal, plan: Plan, state: BaseState,
                started: float) -> NavigateResult:
        target, pose = request.target, state.pose
        position_error = math.hypot(pose.x - target.x, pose.y - target.y)
        yaw_error = abs(wrap_angle(pose.yaw - target.yaw))
        reached = (position_error <= request.position_tolerance_m
                   and yaw_error <= request.yaw_tolerance_rad)
        return NavigateResult(reached=reached, final_pose=pose, position_error_m=position_error,
                              yaw_error_deg=math.degrees(yaw_error), path_length_m=plan.length_m,
                              sim_seconds=state.sim_time - started)

    def _command(self, twist: Twist2D) -> None:
        self._node.publish(self._node.keys.cmd_vel, BaseCommand, twist=twist)


def _feedback(state: BaseState, command: Command) -> NavigateFeedback:
    return NavigateFeedback(pose=state.pose, velocity=state.velocity, phase=command.phase.value,
                            distance_remaining_m=command.distance_remaining_m)


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Pose b, given in frame a, expressed in a's parent frame."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(x=a.x + c * b.x - s * b.y, y=a.y + s * b.x + c * b.y,
                  yaw=wrap_angle(a.yaw + b.yaw))


def main(node: Node, config: NavigationConfig) -> None:
    world = load_world(config.world)
    navigator = Navigator(node, config, world)
    node.announce()
    log.info("navigation ready on %s", node.keys.navigate.base)
    while not node.shutdown.is_set():
        navigator.refresh_grid()
        node.shutdown.wait(config.grid_period_s)
