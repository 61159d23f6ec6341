"""Collision-free joint-space motions for the arm: RRT-Connect (OMPL), shortcut, then timed.

As the paper does (3.3), OMPL's RRT-Connect plans `candidates` (ten) paths in the 6-D joint space,
each from its own seed, and the shortest in joint space (Euclidean, rad) is kept. RRT-Connect
stops at its first connection, so its paths wander: random shortcutting then replaces stretches
of the path by straight joint moves that are collision-free, and `timing.time_path` times what is
left under the joints' velocity and acceleration limits. Every straight move, OMPL's and ours, is
checked every `check_step_rad` (the arm's far end moves a few cm per step at most, which the
obstacles' padding covers). A fresh OMPL setup per candidate, seeded through OMPL's RNG, and a
seeded shortcut make the same scene, start, goal and seed give the same trajectory.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

import description
from services.harvest.pick.scene import PlanningScene
from services.harvest.pick.timing import TimedPath, TimingError, time_path

ou.setLogLevel(ou.LOG_WARN)



class MotionPlanningError(Exception):
    """No collision-free motion: the message says why."""


@dataclass(frozen=True)
class MotionSettings:
    """How a motion is planned and timed; the limits default to the URDF's velocities and the
    simulator's acceleration."""

    candidates: int = 10
    time_s: float = 1.0  # per candidate
    check_step_rad: float = 0.02
    shortcut_attempts: int = 60
    seed: int = 0
    # A free straight move is what shortcutting would leave of any candidate: plan none then.
    straight_first: bool = True
    max_velocities: tuple[float, ...] = field(default_factory=description.arm_max_velocities)
    max_accel: float = description.ARM_MAX_ACCEL


@dataclass(frozen=True)
class MotionPlan:
    """The kept RRT-Connect path, its shortcut and the timed trajectory along the shortcut."""

    planned: np.ndarray  # (N, 6) waypoints, start first
    path: np.ndarray  # (M, 6) after shortcutting
    trajectory: TimedPath
    candidate_lengths: tuple[float, ...]
    timing_ms: dict[str, float]


def plan_motion(scene: PlanningScene, start: np.ndarray, goal: np.ndarray,
                settings: MotionSettings = MotionSettings(), shortcut: bool = True) -> MotionPlan:
    """Plan, shortcut (unless told not to) and time a motion from start to goal joints;
    MotionPlanningError where there is none."""
    clock = _Stopwatch()
    straight = (shortcut and settings.straight_first and scene.valid(start)
                and scene.motion_valid(start, goal, settings.check_step_rad))
    if straight:
        candidates = [np.array([start, goal], dtype=float)]
        planned = path = candidates[0]
        clock.lap("plan")
        clock.lap("shortcut")
    else:
        candidates = plan_candidates(scene, start, goal, settings)
        planned = min(candidates, key=path_length)
        clock.lap("plan")
        rng = np.random.default_rng(settings.seed)
        path = shortcut_path(scene, planned, settings.shortcut_attempts,
                             settings.check_step_rad, rng) if shortcut else planned
        clock.lap("shortcut")
    try:
        trajectory = time_path(scene, path, np.array(settings.max_velocities),
                               settings.max_accel, settings.check_step_rad)
    except TimingError as exc:
        raise MotionPlanningError(str(exc)) from exc
    clock.lap("timing")
    return MotionPlan(planned, path, trajectory, tuple(path_length(c) for c in candidates),
                      clock.laps)


def plan_candidates(scene: PlanningScene, start: np.ndarray, goal: np.ndarray,
                    settings: MotionSettings) -> list[np.ndarray]:
    """The RRT-Connect paths found from `settings.candidates` seeds (at least one)."""
    for name, q in (("start", start), ("goal", goal)):
        if not scene.valid(q):
            raise MotionPlanningError(f"the {name} configuration is invalid: "
                                      f"{_why(scene, np.asarray(q, float))}")
    seeds = [settings.seed * 1000 + k + 1 for k in range(settings.candidates)]
    paths = [path for seed in seeds
             if (path := rrt_connect(scene, start, goal, settings, seed)) is not None]
    if not paths:
        raise MotionPlanningError(f"RRT-Connect found no path in {settings.candidates} tries of "
                                  f"{settings.time_s} s")
    return paths


def rrt_connect(scene: PlanningScene, start: np.ndarray, goal: np.ndarray,
                settings: MotionSettings, seed: int) -> np.ndarray | None:
    """One RRT-Connect path (N, 6), start first, or None when none was found in time."""
    _seed_ompl(seed)
    space = ob.RealVectorStateSpace(6)
    bounds = ob.RealVectorBounds(6)
    for i, (low, high) in enumerate(zip(scene.kinematics.lower, scene.kinematics.upper,
                                        strict=True)):
        bounds.setLow(i, float(low))
        bounds.setHigh(i, float(high))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: scene.valid(np.array([s[i] for i in range(6)])))
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(settings.check_step_rad / space.getMaximumExtent())
    setup.setStartAndGoalStates(_state(space, start), _state(space, goal))
    setup.setPlanner(og.RRTConnect(info))
    setup.solve(settings.time_s)
    if not setup.haveExactSolutionPath():
        return None
    return np.array([[s[i] for i in range(6)] for s in setup.getSolutionPath().getStates()])


def shortcut_path(scene: PlanningScene, path: np.ndarray, attempts: int, step_rad: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Random shortcutting: join two random points of the path (by arc length) with a straight
    move wherever that move is collision-free, `attempts` times; then drop waypoints that the
    straight line past them makes redundant. The straight move from start to goal is tried
    first: where it is free, nothing is shorter."""
    path = np.asarray(path, dtype=float)
    if scene.motion_valid(path[0], path[-1], step_rad):
        return path[[0, -1]]
    for _ in range(attempts):
        if len(path) < 3:
            break
        low, high = np.sort(rng.uniform(0.0, path_length(path), 2))
        (i, a), (j, b) = _point_at(path, low), _point_at(path, high)
        if j > i and scene.motion_valid(a, b, step_rad):
            path = np.vstack([path[:i + 1], a, b, path[j + 1:]])
            path = _without_repeats(path)
    return _without_collinear(path)


def path_length(path: np.ndarray) -> float:
    """Joint-space length (rad, Euclidean)."""
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def _point_at(path: np.ndarray, distance: float) -> tuple[int, np.ndarray]:
    """(index of the segment's first waypoint, the point) `distance` along the path."""
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    ends = np.cumsum(lengths)
    i = min(int(np.searchsorted(ends, distance)), len(lengths) - 1)
    share = (distance - (ends[i] - lengths[i])) / max(lengths[i], 1e-12)
    return i, path[i] + min(max(share, 0.0), 1.0) * (path[i + 1] - path[i])


def _without_repeats(path: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    keep = np.concatenate(([True], np.linalg.norm(np.diff(path, axis=0), axis=1) > tolerance))
    return path[keep]


def _without_collinear(path: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Waypoints that lie on the straight line between their neighbours add nothing."""
    kept = [path[0]]
    for middle, after in itertools.pairwise(path[1:]):
        before = kept[-1]
        if abs(np.linalg.norm(middle - before) + np.linalg.norm(after - middle)
               - np.linalg.norm(after - before)) > tolerance:
            kept.append(middle)
    return np.array([*kept, path[-1]])


def _why(scene: PlanningScene, q: np.ndarray) -> str:
    if not bool(scene.kinematics.within_limits(q)):
        return "outside the joint limits"
    pairs = scene.colliding_pairs(q)
    return "collides: " + ", ".join(f"{a}/{b}" for a, b in pairs[:4])


def _state(space: ob.RealVectorStateSpace, q: np.ndarray) -> ob.State:
    state = space.allocState()  # copyFromReals crashes in these bindings
    for i, value in enumerate(np.asarray(q, dtype=float)):
        state[i] = float(value)
    return state


def _seed_ompl(seed: int) -> None:
    """Seed the generator every new OMPL RNG draws from (OMPL ignores 0). OMPL logs an error
    when RNGs already exist; those belong to earlier setups, this plan's are made after."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    ou.setLogLevel(level)


class _Stopwatch:
    def __init__(self) -> None:
        self.laps: dict[str, float] = {}
        self._last = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.laps[name] = (now - self._last) * 1e3
        self._last = now

