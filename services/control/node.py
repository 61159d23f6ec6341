"""The mission executor: runs a tour as an action, driving navigation from stop to stop."""

from __future__ import annotations

import logging
import math
import threading
import time

from fabric.action import ActionClient, ActionServer, ClientGoal, GoalRejected, ServerGoal
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.geometry import Pose2D
from schemas.mission import MissionFeedback, MissionGoal, MissionResult, StopReport
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.sim import BaseState, CameraFrame, CameraRequest, Clock
from schemas.world import load_world
from services.control.config import ControlConfig
from services.control.tour import Stop, plan_tour, stop_errors

log = logging.getLogger(__name__)


class ControlService:
    """Reads the world file once, at start, so a bad one stops the service before it serves."""

    def __init__(self, node: Node, config: ControlConfig) -> None:
        self._node, self._config = node, config
        self._world = load_world(config.world)
        self._lock = threading.Lock()
        self._pose: Pose2D | None = None
        self._sim_time = 0.0
        self._base_states = node.subscribe(node.keys.base_state, BaseState, self._on_base_state)
        self._clock = node.subscribe(node.keys.clock, Clock, self._on_clock)
        self._navigate = ActionClient(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                      NavigateResult)
        self._mission = ActionServer(node, node.keys.mission, MissionGoal, MissionFeedback,
                                     MissionResult, self._execute, validate=self._validate)

    def run(self) -> None:
        self._node.announce()
        self._node.shutdown.wait()

    def _on_base_state(self, message: BaseState) -> None:
        with self._lock:
            self._pose = message.pose

    def _on_clock(self, message: Clock) -> None:
        with self._lock:
            self._sim_time = message.sim_time

    def _validate(self, goal: MissionGoal) -> str | None:
        try:
            plan_tour(self._world, goal.tree_ids)
        except ValueError as exc:
            return str(exc)
        return None if self._pose is not None else "no base state from the simulator yet"

    def _execute(self, goal: ServerGoal[MissionGoal, MissionFeedback]) -> MissionResult:
        stops = plan_tour(self._world, goal.goal.tree_ids)
        started_wall, started_sim = time.monotonic(), self._sim_time
        reports = []
        for index, stop in enumerate(stops):
            if goal.cancel_requested.is_set():
                break
            reports.append(self._visit(goal, index, len(stops), stop))
        return MissionResult(stops=reports, sim_seconds=round(self._sim_time - started_sim, 3),
                             wall_seconds=round(time.monotonic() - started_wall, 3))

    def _visit(self, goal: ServerGoal, index: int, count: int, stop: Stop) -> StopReport:
        def relay(feedback: NavigateFeedback) -> None:
            goal.publish_feedback(MissionFeedback(
                stop_index=index, stop_count=count, tree_id=stop.tree_id, phase=feedback.phase,
                pose=feedback.pose, distance_remaining_m=feedback.distance_remaining_m))

        started = self._sim_time
        log.info("stop %d/%d: %s at %s", index + 1, count, stop.tree_id, stop.target)
        status, reason = self._drive(goal, stop, relay)
        assert self._pose is not None  # the goal was validated only once a pose had come
        position_error, yaw_error = stop_errors(self._pose, stop.target)
        reached = (status is GoalStatus.SUCCEEDED
                   and position_error <= self._config.accept_position_error_m
                   and yaw_error <= self._config.accept_yaw_error_deg)
        looked = reached and self._config.look_at_stops and self._look()
        return StopReport(tree_id=stop.tree_id, target=stop.target, reached=reached,
                          position_error_m=round(position_error, 4),
                          yaw_error_deg=round(yaw_error, 3),
                          sim_seconds=round(self._sim_time - started, 3), camera_frame=looked,
                          reason=reason)

    def _look(self) -> bool:
        """One RGB-D frame of the tree; the simulator also publishes it for the recording."""
        try:
            self._node.request(self._node.keys.camera_capture, CameraRequest(), CameraFrame,
                               timeout=10.0)
        except RequestError as exc:
            log.warning("no camera frame: %s", exc)
            return False
        return True

    def _drive(self, goal: ServerGoal, stop: Stop, relay) -> tuple[GoalStatus, str]:
        request = NavigateGoal(
            target=stop.target,
            position_tolerance_m=self._config.stop_position_tolerance_m,
            yaw_tolerance_rad=math.radians(self._config.stop_yaw_tolerance_deg))
        try:
            handle = self._navigate.send_goal(request, relay)
        except GoalRejected as exc:
            return GoalStatus.ABORTED, f"navigation rejected the goal: {exc}"
        deadline = time.monotonic() + self._config.navigate_timeout_s
        while not handle.wait(0.25):
            if goal.cancel_requested.is_set() or time.monotonic() > deadline:
                _cancel_quietly(handle)
                return GoalStatus.CANCELED, "mission canceled" if goal.cancel_requested.is_set() \
                    else "navigation timed out"
        result = handle.result(timeout=1.0)
        return result.status, result.reason


def _cancel_quietly(handle: ClientGoal) -> None:
    """Cancel, and give it a moment; a navigation that is gone cannot be canceled, nor need be."""
    try:
        handle.cancel()
    except RequestError as exc:
        log.warning("cancel not delivered: %s", exc)
    handle.wait(5.0)
