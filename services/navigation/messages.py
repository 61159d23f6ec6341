"""The navigate action's feedback and result, built from base states without the bus."""

from __future__ import annotations

import math

from schemas.geometry import wrap_angle
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.sim import BaseState
from services.navigation.follower import Command
from services.navigation.planner import Plan


def feedback(state: BaseState, command: Command) -> NavigateFeedback:
    return NavigateFeedback(pose=state.pose, velocity=state.velocity, phase=command.phase.value,
                            distance_remaining_m=command.distance_remaining_m)


def result(request: NavigateGoal, plan: Plan, state: BaseState, started: float,
           planning_s: float) -> NavigateResult:
    """Where the goal ended, against its own tolerances; `started` is its first sim time, and
    `planning_s` of the sim time since passed while the path was planned."""
    target, pose = request.target, state.pose
    position_error = math.hypot(pose.x - target.x, pose.y - target.y)
    yaw_error = abs(wrap_angle(pose.yaw - target.yaw))
    reached = (position_error <= request.position_tolerance_m
               and yaw_error <= request.yaw_tolerance_rad)
    return NavigateResult(reached=reached, final_pose=pose, position_error_m=position_error,
                          yaw_error_deg=math.degrees(yaw_error), path_length_m=plan.length_m,
                          sim_seconds=state.sim_time - started, sim_time=state.sim_time,
                          compute_seconds=round(planning_s, 3))
