"""The navigation service: the navigate action, wiring grid, planner and follower to the fabric.

Base states arrive on a Zenoh thread and are only stored; the goal thread waits for each new one,
computes the follower's command and publishes it, so the command rate follows the simulator's.
Whatever ends a goal (success, abort, cancel, an error), the base is left with a zero command.
"""

from __future__ import annotations

import logging
import math
import time

from description import BASE_FRAME
from fabric.action import Aborted, ActionServer, ServerGoal
from fabric.node import Node, Rejected
from schemas.base import Time
from schemas.failure import FailureCode
from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D, Twist2D, compose
from schemas.navigation import (
    GridView,
    NavigateFeedback,
    NavigateGoal,
    NavigateResult,
    OccupancyGrid,
    Path,
)
from schemas.perception import SceneUpdate
from schemas.sim import BaseCommand, BaseState, FrameTransforms, LaserScan
from schemas.world import load_world
from services.navigation import messages, views
from services.navigation.base_states import BaseStates
from services.navigation.config import NavigationConfig
from services.navigation.follower import PathFollower, Phase, Tolerances
from services.navigation.planner import Plan, Planner, PlannerSettings, PlanningError
from services.navigation.restarts import SimStarts, restart_reason
from services.navigation.world_grid import world_grid
from worldmap.footprint import Footprint
from worldmap.grid import Grid

log = logging.getLogger(__name__)

_NOMINAL_DT = 0.04  # the simulator's 25 Hz, for a step whose sim time went backwards
_SCAN_POSE_SKEW_S = 0.05  # a scan is placed with a base state at most this far apart in sim time
_STOP = Twist2D(linear=0.0, angular=0.0)


class NavigationService:
    """The navigate action over a grid built from the world file, republished every period."""

    def __init__(self, node: Node, config: NavigationConfig) -> None:
        self._node, self._config = node, config
        self._settings = PlannerSettings(time_s=config.planner_time_s,
                                         attempts=config.planner_attempts, seed=config.seed,
                                         start_escape_m=config.start_escape_m,
                                         max_reverse_m=config.max_reverse_m)
        self._world = load_world(config.world)
        self._use_grid(world_grid(self._world, config.grid_resolution_m))
        self._states = BaseStates()
        self._scan: LaserScan | None = None
        self._laser_mounts: dict[str, Pose2D] = {}
        self._subscriptions = [node.subscribe(node.keys.base_state, BaseState, self._states.put)]
        if config.scan_obstacles:
            self._subscriptions += [
                node.subscribe(node.keys.scan, LaserScan, self._on_scan),
                node.subscribe(node.keys.tf_static, FrameTransforms, self._on_tf_static)]
        self._sim_starts = SimStarts()  # a simulator token appearing during a goal: a restart
        self._sim_watch = node.watch_liveliness(node.keys.alive("sim"),
                                                self._sim_starts.on_liveliness)
        self._navigate = ActionServer(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                      NavigateResult, self._execute, validate=self._validate)

    def run(self) -> None:
        self._node.announce()
        log.info("navigation ready on %s", self._node.keys.navigate.base)
        while not self._node.shutdown.is_set():
            self._refresh_grid()
            self._node.shutdown.wait(self._config.grid_period_s)

    def _use_grid(self, grid: Grid) -> None:
        """Swap in a planner over a new grid; a running goal keeps the planner it took."""
        self._planner = Planner(
            Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, self._config.footprint_margin_m),
            Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, 0.0), self._settings)

    @property
    def _grid(self) -> Grid:
        return self._planner.padded.grid

    def _refresh_grid(self) -> None:
        """Fold the newest scan in (when configured) and publish the grid."""
        if self._scan is not None:
            self._fold_scan(self._scan)
        grid = self._grid
        self._node.publish(self._node.keys.grid, OccupancyGrid, resolution=grid.resolution,
                           width=grid.width, height=grid.height, origin_x=grid.origin_x,
                           origin_y=grid.origin_y, data=grid.occupancy_bytes())
        stamp = Time.now()
        self._node.publish(self._node.keys.grid_view, GridView, **views.grid_view(stamp, grid))
        self._node.publish(self._node.keys.world_scene, SceneUpdate,
                           **views.world_scene(stamp, self._world))

    def _on_scan(self, scan: LaserScan) -> None:
        self._scan = scan

    def _on_tf_static(self, message: FrameTransforms) -> None:
        for t in message.transforms:
            if t.parent_frame_id == BASE_FRAME:
                self._laser_mounts[t.child_frame_id] = Pose2D(
                    x=t.translation.x, y=t.translation.y, yaw=t.rotation.yaw())

    def _fold_scan(self, scan: LaserScan) -> None:
        mount = self._laser_mounts.get(scan.frame_id)
        base = self._states.nearest(scan.sim_time)
        if mount is None or base is None or abs(base.sim_time - scan.sim_time) > _SCAN_POSE_SKEW_S:
            log.debug("scan from %s not placed: no mount or no base state near its time",
                      scan.frame_id)
            return
        self._use_grid(self._grid.with_scan(scan, compose(base.pose, mount)))

    def _validate(self, goal: NavigateGoal) -> None:
        """Refuse (raise Rejected) a goal navigation cannot take, with the code saying why:
        the mission executor sends it again once a base state has come."""
        if self._states.latest()[1] is None:
            raise Rejected(f"no base state received yet on {self._node.keys.base_state}",
                           FailureCode.NO_BASE_STATE)
        planner = self._planner
        target, bounds = goal.target, planner.padded.grid.bounds
        if not bounds.contains(target.x, target.y):
            raise Rejected(f"goal ({target.x:.2f}, {target.y:.2f}) is off the map: bounds are "
                           f"x {bounds.x_min:.2f}..{bounds.x_max:.2f}, "
                           f"y {bounds.y_min:.2f}..{bounds.y_max:.2f}", FailureCode.NOT_REACHABLE)
        contact = planner.goal_contact(target)
        if contact is not None:
            raise Rejected(f"goal footprint (with {self._config.footprint_margin_m:.2f} m "
                           f"margin) overlaps {contact.describe()}", FailureCode.NOT_REACHABLE)

    def _execute(self, goal: ServerGoal[NavigateGoal, NavigateFeedback]) -> NavigateResult:
        # counted before planning: a simulator started while the plan is made is a restart too
        sim_starts = self._sim_starts.count
        count, state = self._states.latest()
        if state is None:
            raise Aborted("no base state", FailureCode.NO_BASE_STATE)
        target = goal.goal.target
        goal.publish_feedback(NavigateFeedback(
            pose=state.pose, velocity=state.velocity, phase="planning",
            distance_remaining_m=math.hypot(target.x - state.pose.x, target.y - state.pose.y)))
        try:
            plan = self._planner.plan(state.pose, target)
        except PlanningError as exc:
            raise Aborted(str(exc), FailureCode.NOT_REACHABLE) from exc
        log.info("goal %s: %d waypoints, %.2f m, planned in %.0f ms (%d attempts)", goal.goal_id,
                 len(plan.waypoints), plan.length_m, plan.seconds * 1e3, plan.attempts)
        self._node.publish(self._node.keys.path, Path, poses=list(plan.waypoints))
        try:
            return self._follow(goal, plan, count, state, sim_starts, self._waited_since(state))
        finally:
            self._command(_STOP)

    def _waited_since(self, planned_from: BaseState) -> float:
        """The simulated seconds from the state a plan was made from to the newest one: what
        the base stood waiting for the plan (the simulator runs on while a planner computes,
        at its real-time factor; the stamps say how far, at any factor)."""
        _, newest = self._states.latest()
        return 0.0 if newest is None else max(newest.sim_time - planned_from.sim_time, 0.0)

    def _follow(self, goal: ServerGoal[NavigateGoal, NavigateFeedback], plan: Plan, count: int,
                state: BaseState, sim_starts: int, planning_s: float) -> NavigateResult:
        """From the `count`th base state `state`, `sim_starts` simulators having started, the
        plan having taken `planning_s` of sim time."""
        request, config = goal.goal, self._config
        tolerances = Tolerances(request.position_tolerance_m, request.yaw_tolerance_rad)
        follower = PathFollower(plan.waypoints, tolerances, config.follower, plan.reversing)
        started, previous, next_feedback = state.sim_time, state.sim_time, 0.0
        while True:
            newer = self._states.wait_after(count, config.base_state_timeout_s,
                                            goal.cancel_requested)
            if goal.cancel_requested.is_set():
                log.info("goal %s canceled", goal.goal_id)
                return messages.result(request, plan, state, started, planning_s)
            if newer is None:
                raise Aborted(f"no base state for {config.base_state_timeout_s:.1f} s",
                              FailureCode.NO_BASE_STATE)
            count, state = newer
            restarted = restart_reason(previous, state.sim_time,
                                       sim_starts != self._sim_starts.count)
            if restarted is not None:
                raise Aborted(restarted, FailureCode.SIM_RESTARTED)
            if state.sim_time - started > config.goal_timeout_s:
                left = math.hypot(request.target.x - state.pose.x, request.target.y - state.pose.y)
                raise Aborted(f"timed out after {config.goal_timeout_s:.0f} sim s, "
                              f"{left:.2f} m from the goal", FailureCode.TIMEOUT)
            dt = state.sim_time - previous
            previous = state.sim_time
            command = follower.update(state.pose, state.velocity,
                                      dt if 0 < dt <= 0.5 else _NOMINAL_DT)
            self._command(command.twist, answers=state.sim_time)
            if time.monotonic() >= next_feedback or command.phase is Phase.DONE:
                next_feedback = time.monotonic() + 1 / config.feedback_rate_hz
                goal.publish_feedback(messages.feedback(state, command))
            if command.phase is Phase.DONE:
                result = messages.result(request, plan, state, started, planning_s)
                if not result.reached:
                    log.warning("goal %s: stopped %.3f m and %.2f deg from the goal", goal.goal_id,
                                result.position_error_m, result.yaw_error_deg)
                return result

    def _command(self, twist: Twist2D, answers: float | None = None) -> None:
        """`answers`: the sim time of the base state this command was computed from (the
        simulator then keeps the follower in step at any pace); None for a stop."""
        self._node.publish(self._node.keys.cmd_vel, BaseCommand, twist=twist, state_time=answers)
