"""Building the reachability map: every pose of the grid solved at once, then the indices.

Order of work, cheapest first: (1) each pose takes the nearest joint-space sample as its seed
and poses with no sample near them are culled (the workspace's outside); (2) poses that failed
retry from the nearest sample of each other elbow/shoulder/wrist branch, nearest first, where the
branch has a sample near; (3) poses next to a solved pose of the same orientation retry from its
solution (warm starts spread into corners the sample misses). A solve only counts once its roll
is set (fixed roll, or in free mode the first of eight rolls that is collision-free) and Pinocchio
finds no collision. `honest_mask` states that acceptance test on its own: `orchard map verify`
and the tests re-check stored solutions with it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from description import URDF_PATH
from services.harvest.arm import ik
from services.harvest.arm.collision import (
    CollisionChecker,
    collision_checker,
    ground_height_in_arm_base,
)
from services.harvest.arm.kinematics import (
    ArmKinematics,
    arm_kinematics,
    quaternion_xyzw,
    rotation_angle,
)
from services.harvest.reach.config import (
    ACCEPT_ANGLE_TOL_RAD,
    ACCEPT_POSITION_TOL_M,
    MapConfig,
    Progress,
)
from services.harvest.reach.indices import compute_indices
from services.harvest.reach.map_file import ReachabilityMap, map_meta
from services.harvest.reach.workspace import PoseTargets, VoxelGrid, reference_rotations

SEED_DISTANCE_MAX = 0.06  # feature distance (m) beyond which a sample is no seed (see ik)
ITERATIONS = 5
NEIGHBOUR_SWEEPS = 2
BRANCH_RESTARTS = 4  # other branches tried per failed pose, nearest first
FREE_ROLLS = np.pi / 4 * np.array([0, 1, -1, 2, -2, 3, -3, 4])


@dataclass
class _Poses:
    """The flattened (V*K) pose list and what has been solved so far."""

    positions: np.ndarray  # (M, 3)
    axes: np.ndarray  # (M, 3)
    reference_x: np.ndarray  # (M, 3)
    q: np.ndarray = field(init=False)  # (M, 6), NaN until solved
    solved: np.ndarray = field(init=False)  # (M,) bool

    def __post_init__(self) -> None:
        self.q = np.full((len(self.positions), 6), np.nan)
        self.solved = np.zeros(len(self.positions), dtype=bool)


class _Solver:
    def __init__(self, kinematics: ArmKinematics, checker: CollisionChecker, config: MapConfig,
                 poses: _Poses) -> None:
        self.kinematics, self.checker, self.config, self.poses = kinematics, checker, config, poses
        self.rolls = FREE_ROLLS if config.roll == "free" else FREE_ROLLS[:1]

    def attempt(self, rows: np.ndarray, seeds: np.ndarray) -> int:
        """Solve `rows` from `seeds`; store those that converge and find a collision-free roll."""
        p = self.poses
        solution = ik.solve(self.kinematics, seeds, p.positions[rows], p.axes[rows], ITERATIONS)
        rows, q = rows[solution.converged], solution.q[solution.converged]
        q[:, 5] = ik.roll_joint(self.kinematics, q, p.reference_x[rows], self.rolls[0])
        before = int(p.solved.sum())
        clear = self.checker.free_for_any_roll(q)
        p.q[rows[clear]], p.solved[rows[clear]] = q[clear], True
        rows, q = rows[~clear], q[~clear]
        arm_free = self.checker.arm_free(q)
        rows, q = rows[arm_free], q[arm_free]
        for roll in self.rolls:
            if len(rows) == 0:
                break
            q[:, 5] = ik.roll_joint(self.kinematics, q, p.reference_x[rows], roll)
            free = self.checker.hand_free(q)
            p.q[rows[free]] = q[free]
            p.solved[rows[free]] = True
            rows, q = rows[~free], q[~free]
        return int(p.solved.sum()) - before


def _nearest_pass(solver: _Solver, table: ik.SeedTable) -> np.ndarray:
    """Seeds from the nearest sample; returns the rows that had one (the rest are culled)."""
    p = solver.poses
    features, azimuth = table.features(p.positions, p.axes)
    distance, found = table.tree.query(features, distance_upper_bound=SEED_DISTANCE_MAX,
                                       workers=-1)
    rows = np.flatnonzero(np.isfinite(distance))
    solver.attempt(rows, table.placed(found[rows], azimuth[rows]))
    return rows


def _branch_restarts(solver: _Solver, table: ik.SeedTable, rows: np.ndarray) -> None:
    """Failed rows retry from each branch's nearest sample, nearest branch first."""
    p = solver.poses
    rows = rows[~p.solved[rows]]
    seeds, distance = table.by_branch(p.positions[rows], p.axes[rows], SEED_DISTANCE_MAX)
    order = np.argsort(distance, axis=0)
    for rank in range(1, 1 + BRANCH_RESTARTS):  # rank 0 is (nearly) the first pass's seed
        branch = order[rank]
        columns = np.arange(len(rows))
        usable = ~p.solved[rows] & np.isfinite(distance[branch, columns])
        if not usable.any():
            break
        solver.attempt(rows[usable], seeds[branch[usable], columns[usable]])


def _neighbour_restarts(solver: _Solver, grid: VoxelGrid, orientations: int) -> None:
    """Unsolved poses next to a solved one (same orientation) retry from its joints."""
    p = solver.poses
    shape = (*grid.shape, orientations)
    for _ in range(NEIGHBOUR_SWEEPS):
        solved = p.solved.reshape(shape)
        gained = 0
        for axis in range(3):
            for shift in (1, -1):
                source = np.roll(solved, shift, axis=axis)
                _clear_wrapped(source, axis, shift)
                target = np.flatnonzero((source & ~p.solved.reshape(shape)).ravel())
                if len(target) == 0:
                    continue
                offset = shift * int(np.prod(shape[axis + 1:]))
                gained += solver.attempt(target, p.q[target - offset])
        if gained == 0:
            break


def _clear_wrapped(shifted: np.ndarray, axis: int, shift: int) -> None:
    """np.roll wraps around; the slab that came from the opposite face has no real neighbour."""
    index: list[slice | int] = [slice(None)] * shifted.ndim
    index[axis] = 0 if shift > 0 else -1
    shifted[tuple(index)] = False


def honest_mask(kinematics: ArmKinematics, checker: CollisionChecker, q: np.ndarray,
                positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
    """(N,) True where q reaches the pose within 1 mm and 0.5 deg, within limits, collision-free."""
    ok = np.all(np.isfinite(q), axis=1)
    q = np.where(ok[:, None], q, 0.0)
    position, rotation = kinematics.tool_pose(q)
    ok &= np.linalg.norm(position - positions, axis=1) <= ACCEPT_POSITION_TOL_M
    ok &= rotation_angle(rotation, rotations) <= ACCEPT_ANGLE_TOL_RAD
    ok &= kinematics.within_limits(q)
    ok[ok] &= checker.collision_free(q[ok])
    return ok


def _solved_rotations(kinematics: ArmKinematics, q: np.ndarray, axes: np.ndarray,
                      solved: np.ndarray) -> np.ndarray:
    """(S, 3, 3) rotations of the solved poses: the target axis with the roll actually solved."""
    _, fk = kinematics.tool_pose(q[solved])
    axes = axes[solved]
    x = fk[:, :, 0] - np.sum(fk[:, :, 0] * axes, axis=1, keepdims=True) * axes
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack((x, np.cross(axes, x), axes), axis=2)


def _pose_rotations(targets: PoseTargets, solved: np.ndarray,
                    solved_rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, K, 3, 3) rotations and (V, K, 4) quaternions of every pose: the solved roll where
    solved, the reference roll elsewhere (converted once per orientation, not per pose)."""
    v, k = solved.shape
    reference = reference_rotations(targets.approach)
    rotations = np.broadcast_to(reference, (v, k, 3, 3)).copy()
    quaternions = np.broadcast_to(quaternion_xyzw(reference), (v, k, 4)).copy()
    rotations[solved] = solved_rotations
    if len(solved_rotations):
        quaternions[solved] = quaternion_xyzw(solved_rotations)
    return rotations, quaternions


def highest_reach(kinematics: ArmKinematics) -> float:
    """The tcp's height in link0 with the arm straight up (q = 0), the top of its workspace."""
    return float(kinematics.tool_pose(np.zeros((1, 6)))[0][0, 2])


def build_map(config: MapConfig | None = None, urdf_path: Path = URDF_PATH,
              progress: Progress | None = None) -> ReachabilityMap:
    """Build the map of `urdf_path` (takes seconds at the default resolution)."""
    config = config or MapConfig()
    report = progress or (lambda stage, fraction: None)
    started = time.perf_counter()
    urdf_path = Path(urdf_path)
    kinematics, checker = arm_kinematics(urdf_path), collision_checker(urdf_path)
    grid = VoxelGrid.around_arm(config.resolution, ground_height_in_arm_base(urdf_path),
                                highest_reach(kinematics))
    targets = PoseTargets.build(grid, config.orientations)
    v, k = targets.positions.shape[:2]
    axes = np.broadcast_to(targets.approach, (v, k, 3)).reshape(-1, 3)
    reference_x = reference_rotations(targets.approach)[:, :, 0]
    poses = _Poses(targets.positions.reshape(-1, 3), axes,
                   np.broadcast_to(reference_x, (v, k, 3)).reshape(-1, 3))
    solver = _Solver(kinematics, checker, config, poses)
    report("seed table", 0.0)
    table = ik.SeedTable(kinematics, config.seed_samples, config.seed)
    report("nearest seeds", 0.1)
    rows = _nearest_pass(solver, table)
    report("branch restarts", 0.45)
    _branch_restarts(solver, table, rows)
    report("neighbour warm starts", 0.65)
    _neighbour_restarts(solver, grid, k)
    report("indices", 0.8)
    shape = (v, k)
    solved = poses.solved.reshape(shape)
    rotations, quaternions = _pose_rotations(
        targets, solved, _solved_rotations(kinematics, poses.q, axes, poses.solved))
    q = poses.q.reshape(v, k, 6)
    indices = compute_indices(kinematics, checker, targets, q, solved, rotations, config)
    report("done", 1.0)
    seconds = time.perf_counter() - started
    return ReachabilityMap.from_build(targets=targets, q=q, reachable=solved,
                                      quaternions=quaternions, indices=indices,
                                      meta=map_meta(config, urdf_path, grid, seconds))
