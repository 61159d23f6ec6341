"""How far to trust a map: random map poses re-solved by an expensive oracle.

The oracle shares nothing with the map builder but the kinematics (cross-checked against
Pinocchio in the tests) and the collision checker: no seed table, no neighbours, no roll list. It
restarts from uniformly random joint vectors (joint5 too, which in free-roll mode is a random
roll) in rounds until a restart gives a configuration within 1 mm / 0.5 deg, within limits and
collision-free, or `restarts` are spent. Precision = share of the map's reachable poses the
oracle also reaches; recall = share of the oracle's reachable poses the map has.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from description import URDF_PATH
from services.harvest.arm import ik
from services.harvest.arm.collision import CollisionChecker, collision_checker
from services.harvest.arm.kinematics import ArmKinematics, arm_kinematics, rotation_from_quaternion
from services.harvest.reach.build import honest_mask
from services.harvest.reach.map_file import ReachabilityMap
from services.harvest.reach.workspace import fibonacci_sphere, reference_rotations

ORACLE_ITERATIONS = 60
ORACLE_BATCH = 32
EXTRA_ROLLS = 3  # in free mode, each converged restart also tries this many random rolls


def oracle_reachable(kinematics: ArmKinematics, checker: CollisionChecker,
                     positions: np.ndarray, rotations: np.ndarray, roll: str, restarts: int,
                     rng: np.random.Generator) -> np.ndarray:
    """(M,) True where some random restart reaches the pose (its axis; and in fixed mode the
    rotation's roll too)."""
    axes, reference_x = rotations[:, :, 2], rotations[:, :, 0]
    found = np.zeros(len(positions), dtype=bool)
    for _ in range(max(1, restarts // ORACLE_BATCH)):
        rows = np.repeat(np.flatnonzero(~found), ORACLE_BATCH)
        if len(rows) == 0:
            break
        seeds = rng.uniform(kinematics.lower, kinematics.upper, (len(rows), 6))
        solution = ik.solve(kinematics, seeds, positions[rows], axes[rows], ORACLE_ITERATIONS)
        rows, q = rows[solution.converged], solution.q[solution.converged]
        tries = [q] if roll == "free" else []
        if roll == "fixed":
            q = q.copy()
            q[:, 5] = ik.roll_joint(kinematics, q, reference_x[rows], 0.0, near=q[:, 5])
            tries = [q]
        for _ in range(EXTRA_ROLLS if roll == "free" else 0):
            other = q.copy()
            other[:, 5] = rng.uniform(kinematics.lower[5], kinematics.upper[5], len(q))
            tries.append(other)
        for attempt in tries:
            target = rotations[rows] if roll == "fixed" else _with_roll_of(kinematics, attempt,
                                                                          axes[rows])
            ok = honest_mask(kinematics, checker, attempt, positions[rows], target)
            found[rows[ok]] = True
    return found


def _with_roll_of(kinematics: ArmKinematics, q: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """The target rotation for free roll: the wanted axis with q's own roll."""
    _, rotation = kinematics.tool_pose(q)
    x = rotation[:, :, 0] - np.sum(rotation[:, :, 0] * axes, axis=1, keepdims=True) * axes
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    return np.stack((x, np.cross(axes, x), axes), axis=2)


def verify_map(rmap: ReachabilityMap, samples: int, seed: int = 0, restarts: int = 256,
               urdf_path: Path = URDF_PATH) -> dict:
    """Precision and recall of the map's reachable flag on `samples` random poses."""
    started = time.perf_counter()
    kinematics, checker = arm_kinematics(Path(urdf_path)), collision_checker(Path(urdf_path))
    rng = np.random.default_rng(seed)
    reachable = rmap.reachable
    picks = rng.choice(reachable.size, size=min(samples, reachable.size), replace=False)
    voxel, orientation = np.unravel_index(picks, reachable.shape)
    positions = rmap.pose_position[voxel, orientation].astype(float)
    axes = -fibonacci_sphere(reachable.shape[1])[orientation]
    rotations = reference_rotations(axes)
    in_map = reachable[voxel, orientation]
    oracle = oracle_reachable(kinematics, checker, positions, rotations, rmap.meta["roll"],
                              restarts, rng)
    honest = honest_mask(kinematics, checker, rmap.joints[voxel, orientation][in_map],
                         positions[in_map], _stored_rotations(rmap, voxel[in_map],
                                                              orientation[in_map]))
    both = int(np.sum(in_map & oracle))
    return {
        "samples": len(picks), "restarts": restarts, "seed": seed, "roll": rmap.meta["roll"],
        "map_reachable": int(in_map.sum()), "oracle_reachable": int(oracle.sum()),
        "both": both, "map_only": int(np.sum(in_map & ~oracle)),
        "oracle_only": int(np.sum(~in_map & oracle)),
        "precision": both / max(int(in_map.sum()), 1),
        "recall": both / max(int(oracle.sum()), 1),
        "map_solutions_honest": int(honest.sum()),
        "seconds": round(time.perf_counter() - started, 2),
    }


def _stored_rotations(rmap: ReachabilityMap, voxel: np.ndarray,
                      orientation: np.ndarray) -> np.ndarray:
    return rotation_from_quaternion(rmap.pose_quaternion[voxel, orientation].astype(float))
