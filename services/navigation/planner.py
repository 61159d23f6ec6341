"""Collision-free paths for the padded Husky footprint, planned with OMPL in SE(2).

OMPL checks the footprint at states along its own straight-line interpolation, but the follower
moves differently: it turns in place at every waypoint, then drives straight along the segment
(backing up a short one when that turns less), and turns to the goal yaw at the end. So each
simplified path is checked again along the motion that will actually be executed, and replanned
with the next seed (a bounded number of times) when that motion would collide. A fresh OMPL setup
per attempt, seeded through OMPL's RNG, makes the same grid, start, goal and seed give the same
path.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import pairwise

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from schemas.geometry import Pose2D, wrap_angle
from worldmap.footprint import Contact, Footprint

log = logging.getLogger(__name__)

Validity = Callable[[float, float, float], bool]
_SAME_POINT_M = 1e-3
BACK_OUT_STEP_M = 0.25

ou.setLogLevel(ou.LOG_WARN)


class PlanningError(Exception):
    """No collision-free path: the message says why."""


@dataclass(frozen=True)
class PlannerSettings:
    time_s: float = 1.0
    attempts: int = 5
    seed: int = 0
    start_escape_m: float = 0.3
    max_reverse_m: float = 1.5


@dataclass(frozen=True)
class Plan:
    """Waypoints from the start pose to the goal pose; in between, yaw is the base's yaw while it
    drove there. `reversing[i]` says whether the segment into waypoint i + 1 is driven backwards."""

    waypoints: tuple[Pose2D, ...]
    reversing: tuple[bool, ...]
    length_m: float
    attempts: int
    seconds: float


class Planner:
    def __init__(self, padded: Footprint, bare: Footprint, settings: PlannerSettings) -> None:
        self.padded, self.bare, self.settings = padded, bare, settings
        self._step_m = padded.grid.resolution / 2
        self._step_rad = padded.grid.resolution / padded.circumradius

    def goal_contact(self, goal: Pose2D) -> Contact | None:
        return self.padded.contact(goal.x, goal.y, goal.yaw)

    def plan(self, start: Pose2D, goal: Pose2D) -> Plan:
        contact = self.goal_contact(goal)
        if contact is not None:
            raise PlanningError(f"goal footprint overlaps {contact.describe()}")
        began = time.perf_counter()
        try:
            return self._plan(start, goal, began)
        except PlanningError:
            backed = self._backed_out(start, goal, began)
            if backed is None:
                raise
            return backed

    def _plan(self, start: Pose2D, goal: Pose2D, began: float) -> Plan:
        valid = self._validity(start)
        for attempt in range(1, self.settings.attempts + 1):
            # OMPL ignores a seed of 0 (it then draws fresh randomness), so count from 1
            points = self._solve(start, goal, valid, self.settings.seed + attempt)
            if points is None:
                log.info("attempt %d: OMPL found no path", attempt)
                continue
            waypoints, reversing = self._route(start, points, goal)
            blocked = first_blocked(executed_poses(waypoints, reversing, self._step_m,
                                                   self._step_rad), valid)
            if blocked is None:
                length = sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in pairwise(waypoints))
                return Plan(tuple(waypoints), tuple(reversing), length, attempt,
                            time.perf_counter() - began)
            log.info("attempt %d: the executed motion would collide at (%.2f, %.2f, %.2f)",
                     attempt, *blocked)
        raise PlanningError(f"no collision-free path from ({start.x:.2f}, {start.y:.2f}) to "
                            f"({goal.x:.2f}, {goal.y:.2f}) in {self.settings.attempts} attempts")

    def _backed_out(self, start: Pose2D, goal: Pose2D, began: float) -> Plan | None:
        """From a start too tight to turn in (a harvest station beside a trunk, say): straight
        back along the heading first, a step further each time up to max_reverse_m, and a plan
        from there. None when backing out does not help."""
        valid = self._validity(start)
        c, s = math.cos(start.yaw), math.sin(start.yaw)
        steps = max(1, math.floor(self.settings.max_reverse_m / BACK_OUT_STEP_M + 1e-9))
        for k in range(1, steps + 1):
            d = k * BACK_OUT_STEP_M
            back = Pose2D(x=start.x - d * c, y=start.y - d * s, yaw=start.yaw)
            if first_blocked(_drive(start.x, start.y, back.x, back.y, start.yaw, self._step_m),
                             valid) is not None:
                return None
            try:
                rest = self._plan(back, goal, began)
            except PlanningError:
                continue
            log.info("backing out %.2f m first", d)
            return Plan((start, *rest.waypoints), (True, *rest.reversing), rest.length_m + d,
                        rest.attempts, time.perf_counter() - began)
        return None

    def _route(self, start: Pose2D, points: list[tuple[float, float]],
               goal: Pose2D) -> tuple[list[Pose2D], list[bool]]:
        """Waypoints through OMPL's points (its first and last are the start and the goal), each
        segment driven forwards, or backwards when it is short and that needs the smaller turn."""
        waypoints, reversing = [start], []
        for px, py in [*points[1:-1], (goal.x, goal.y)]:
            last = waypoints[-1]
            if math.hypot(px - last.x, py - last.y) < _SAME_POINT_M:
                continue
            forwards = math.atan2(py - last.y, px - last.x)
            backwards = wrap_angle(forwards + math.pi)
            short = math.hypot(px - last.x, py - last.y) <= self.settings.max_reverse_m
            reverse = short and _turn_size(last.yaw, backwards) < _turn_size(last.yaw, forwards)
            reversing.append(reverse)
            waypoints.append(Pose2D(x=px, y=py, yaw=backwards if reverse else forwards))
        if len(waypoints) == 1:  # already there: only the final turn
            reversing.append(False)
            waypoints.append(goal)
        waypoints[-1] = goal
        return waypoints, reversing

    def _validity(self, start: Pose2D) -> Validity:
        """Padded footprint everywhere, except near a start that is itself inside the margin."""
        if not self.padded.collides(start.x, start.y, start.yaw):
            return lambda x, y, yaw: not self.padded.collides(x, y, yaw)
        contact = self.bare.contact(start.x, start.y, start.yaw)
        if contact is not None:
            raise PlanningError(f"start footprint overlaps {contact.describe()}")
        escape = self.settings.start_escape_m

        def valid(x: float, y: float, yaw: float) -> bool:
            footprint = self.bare if math.hypot(x - start.x, y - start.y) <= escape else self.padded
            return not footprint.collides(x, y, yaw)

        return valid

    def _solve(self, start: Pose2D, goal: Pose2D, valid: Validity,
               seed: int) -> list[tuple[float, float]] | None:
        _seed_ompl(seed)
        bounds = self.padded.grid.bounds
        space = ob.SE2StateSpace()
        box = ob.RealVectorBounds(2)
        box.setLow(0, bounds.x_min)
        box.setHigh(0, bounds.x_max)
        box.setLow(1, bounds.y_min)
        box.setHigh(1, bounds.y_max)
        space.setBounds(box)
        setup = og.SimpleSetup(space)
        setup.setStateValidityChecker(lambda s: valid(s.getX(), s.getY(), s.getYaw()))
        info = setup.getSpaceInformation()
        info.setStateValidityCheckingResolution(self._step_m / space.getMaximumExtent())
        setup.setStartAndGoalStates(_state(space, start), _state(space, goal))
        setup.setPlanner(og.RRTConnect(info))
        setup.solve(self.settings.time_s)
        if not setup.haveExactSolutionPath():
            return None
        setup.simplifySolution()
        return [(s.getX(), s.getY()) for s in setup.getSolutionPath().getStates()]


def executed_poses(waypoints: list[Pose2D], reversing: list[bool], step_m: float,
                   step_rad: float) -> Iterator[tuple[float, float, float]]:
    """The poses the follower passes through: turn to each segment, drive it, turn to the goal."""
    x, y, yaw = waypoints[0].x, waypoints[0].y, waypoints[0].yaw
    for end, reverse in zip(waypoints[1:], reversing, strict=True):
        if math.hypot(end.x - x, end.y - y) >= _SAME_POINT_M:
            heading = math.atan2(end.y - y, end.x - x)
            facing = wrap_angle(heading + math.pi) if reverse else heading
            yield from _turn(x, y, yaw, facing, step_rad)
            yield from _drive(x, y, end.x, end.y, facing, step_m)
            x, y, yaw = end.x, end.y, facing
    yield from _turn(x, y, yaw, waypoints[-1].yaw, step_rad)


def first_blocked(poses: Iterator[tuple[float, float, float]],
                  valid: Validity) -> tuple[float, float, float] | None:
    return next((pose for pose in poses if not valid(*pose)), None)


def _turn_size(yaw: float, target: float) -> float:
    return abs(wrap_angle(target - yaw))


def _turn(x: float, y: float, yaw: float, target: float,
          step: float) -> Iterator[tuple[float, float, float]]:
    turn = wrap_angle(target - yaw)  # the follower turns the short way, as here
    count = max(1, math.ceil(abs(turn) / step))
    for i in range(count + 1):
        yield x, y, yaw + turn * i / count


def _drive(x: float, y: float, px: float, py: float, heading: float,
           step: float) -> Iterator[tuple[float, float, float]]:
    count = max(1, math.ceil(math.hypot(px - x, py - y) / step))
    for i in range(1, count + 1):
        yield x + (px - x) * i / count, y + (py - y) * i / count, heading


def _state(space: ob.SE2StateSpace, pose: Pose2D) -> ob.SE2StateType:
    state = space.allocState()
    state.setX(pose.x)
    state.setY(pose.y)
    state.setYaw(pose.yaw)
    return state


def _seed_ompl(seed: int) -> None:
    """Seed the generator every new OMPL RNG draws from. OMPL logs an error when RNGs already
    exist; those belong to earlier setups, and this plan's are all made after this call."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    ou.setLogLevel(level)
