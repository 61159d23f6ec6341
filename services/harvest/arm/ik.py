"""Batched inverse kinematics for "tcp at p with its approach axis along a" (5 equations).

Why 5 and not 6: the tcp sits on joint5's axis and its z axis is that axis, so joint5 only turns
the tool about its approach axis. Position and approach axis depend on joint0..joint4 alone
(5 unknowns, 5 equations); joint5's range (±3.75 rad) is more than a full turn, so afterwards any
roll is one joint5 value away (`roll_joint`). That makes one solve serve both roll modes.

Seeds come from a forward-kinematics sample of joint1..joint4: everything but joint0 is invariant
under turning about joint0's (vertical) axis, so each sample is described by (radius, height,
approach axis seen from the tcp's azimuth) and placed at any azimuth by choosing joint0. A KD-tree
over those features gives, per target, the nearest sample of each elbow/shoulder/wrist branch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from services.harvest.arm.kinematics import ArmKinematics

CHUNK = 4096  # batch rows per numpy pass: big enough to amortise Python, small enough for cache
AXIS_WEIGHT_M = 0.2  # metres per radian of axis error in the least-squares residual
DAMPING = 1e-6
MAX_STEP_RAD = 0.5
SOLVE_POSITION_TOL_M = 1e-4  # ten times tighter than the acceptance test (1 mm, 0.5 deg)
SOLVE_ANGLE_TOL_RAD = np.deg2rad(0.05)
BRANCHES = 8
# Up to this many systems one LAPACK call each is cheaper than the column-wise Cholesky's fixed
# ~70 numpy calls; beyond it the per-system cost dominates (measured crossover ~300).
LAPACK_BATCH_MAX = 256
PARALLEL_QUERY_MIN = 1000  # KD-tree queries of at least this many targets use every core


@dataclass(frozen=True)
class Solution:
    q: np.ndarray  # (N, 6)
    converged: np.ndarray  # (N,) bool: reached within the solve tolerances and joint limits


def pose_errors(kinematics: ArmKinematics, q: np.ndarray, positions: np.ndarray,
                axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position error m, approach-axis angle rad) of (N, 6) configurations."""
    frames = kinematics.frames(q)
    position_error = np.linalg.norm(frames.tool_position.T - positions, axis=1)
    cosine = np.clip(np.sum(frames.approach.T * axes, axis=1), -1.0, 1.0)
    return position_error, np.arccos(cosine)


def solve(kinematics: ArmKinematics, q: np.ndarray, positions: np.ndarray, axes: np.ndarray,
          iterations: int = 8) -> Solution:
    """Damped Gauss-Newton on joint0..joint4 from seeds q (N, 6); joint5 is carried along."""
    q = np.array(q, dtype=float)
    converged = np.zeros(len(q), dtype=bool)
    for start in range(0, len(q), CHUNK):
        part = slice(start, start + CHUNK)
        q[part], converged[part] = _solve_chunk(kinematics, q[part], positions[part], axes[part],
                                                iterations)
    return Solution(q, converged)


def _solve_chunk(kinematics: ArmKinematics, q: np.ndarray, positions: np.ndarray,
                 axes: np.ndarray, iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton with the batch on the last axis of every array, so each numpy call works
    on long vectors and the per-iteration Python cost stays a few dozen calls."""
    active = np.arange(len(q))
    converged = np.zeros(len(q), dtype=bool)
    lower, upper = kinematics.lower[:5], kinematics.upper[:5]
    target_position, target_axis = positions.T, axes.T
    cos_tol = np.cos(SOLVE_ANGLE_TOL_RAD)
    for iteration in range(iterations + 1):
        joint_axes, origins, tool = kinematics.position_axis(q[active])
        approach = joint_axes[5]
        wanted_p, wanted_a = target_position[:, active], target_axis[:, active]
        position_error = wanted_p - tool
        cosine = np.sum(approach * wanted_a, axis=0)
        done = (np.sum(position_error**2, axis=0) < SOLVE_POSITION_TOL_M**2) & (cosine > cos_tol)
        converged[active[done]] = True
        if iteration == iterations or done.all():
            break
        error = np.concatenate((position_error, AXIS_WEIGHT_M * (wanted_a - approach)))
        step = _damped_step(_jacobian(joint_axes, origins, tool), error)
        keep = ~done
        active = active[keep]
        q[active, :5] = np.clip(_wrap(q[active, :5] + step[keep]), lower, upper)
    return q, converged


def _jacobian(joint_axes: np.ndarray, origins: np.ndarray, tool: np.ndarray) -> np.ndarray:
    """(5, 6, n): column i of d(tcp position, weighted approach axis)/dq for joint0..joint4."""
    axes = joint_axes[:5]
    jacobian = np.empty((5, 6, axes.shape[-1]))
    _cross_into(axes, tool - origins[:5], jacobian[:, :3])
    _cross_into(axes, joint_axes[5], jacobian[:, 3:])
    jacobian[:, 3:] *= AXIS_WEIGHT_M
    return jacobian


def _cross_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Cross products over axis -2 of (..., 3, n) arrays, written into out (np.cross allocates
    and costs more on small batches)."""
    for r in range(3):
        j, k = (r + 1) % 3, (r + 2) % 3
        np.multiply(a[..., j, :], b[..., k, :], out=out[..., r, :])
        out[..., r, :] -= a[..., k, :] * b[..., j, :]


def _damped_step(jacobian: np.ndarray, error: np.ndarray) -> np.ndarray:
    """(J^T J + lambda I)^-1 J^T e for each of n (6, 5) systems given as jacobian (5, 6, n) and
    error (6, n), each step capped at MAX_STEP_RAD. Returns (n, 5)."""
    normal = np.einsum("ian,jan->ijn", jacobian, jacobian)
    normal += DAMPING * np.eye(len(jacobian))[:, :, None]
    gradient = np.einsum("ian,an->in", jacobian, error)
    if gradient.shape[1] <= LAPACK_BATCH_MAX:
        step = np.linalg.solve(normal.transpose(2, 0, 1), gradient.T[:, :, None])[:, :, 0]
    else:
        step = _cholesky_solve(normal, gradient).T
    largest = np.max(np.abs(step), axis=1, keepdims=True)
    return step * np.minimum(1.0, MAX_STEP_RAD / np.maximum(largest, 1e-12))


def _cholesky_solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """x with matrix x = rhs for n symmetric positive definite systems, batch last: matrix
    (m, m, n), rhs (m, n). Column-wise over the batch: np.linalg.solve pays a LAPACK call per
    system, which dominates for tens of thousands of 5x5 systems."""
    size = len(matrix)
    factor = np.zeros_like(matrix)
    for j in range(size):
        column = matrix[j:, j] - np.sum(factor[j:, :j] * factor[j, :j], axis=1)
        factor[j:, j] = column / np.sqrt(column[0])
    forward = np.empty_like(rhs)
    for i in range(size):
        forward[i] = (rhs[i] - np.sum(factor[i, :i] * forward[:i], axis=0)) / factor[i, i]
    solution = np.empty_like(rhs)
    for i in reversed(range(size)):
        solution[i] = (forward[i] - np.sum(factor[i + 1:, i] * solution[i + 1:], axis=0)
                       ) / factor[i, i]
    return solution


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def tool_roll(kinematics: ArmKinematics, q: np.ndarray, reference_x: np.ndarray) -> np.ndarray:
    """Signed angle about the approach axis from reference_x (N, 3) to the tool's x axis."""
    frames = kinematics.frames(q)
    x, z = frames.tool_rotation[:, 0].T, frames.approach.T
    return np.arctan2(np.sum(np.cross(reference_x, x) * z, axis=1), np.sum(reference_x * x, axis=1))


def roll_joint(kinematics: ArmKinematics, q: np.ndarray, reference_x: np.ndarray,
               roll: np.ndarray | float, near: np.ndarray | float = 0.0) -> np.ndarray:
    """joint5 values that put the tool's roll at `roll` (rad from reference_x): of the values
    2 pi apart, the in-range one nearest `near`. q's joint0..joint4 must already place the axis."""
    current = tool_roll(kinematics, q, reference_x)
    base = q[:, 5] + _wrap(roll - current)
    upper = kinematics.upper[5]
    candidates = base[:, None] + 2.0 * np.pi * np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    distance = np.where(np.abs(candidates) <= upper,
                        np.abs(candidates - np.asarray(near, dtype=float).reshape(-1, 1)), np.inf)
    return candidates[np.arange(len(q)), np.argmin(distance, axis=1)]


class SeedTable:
    """Forward-kinematics samples of joint1..joint4, indexed by their joint0-invariant features."""

    def __init__(self, kinematics: ArmKinematics, samples: int, seed: int) -> None:
        self.kinematics = kinematics
        rng = np.random.default_rng(seed)
        q = rng.uniform(kinematics.lower, kinematics.upper, (samples, 6))
        q[:, 0] = 0.0
        q[:, 5] = 0.0
        frames = kinematics.frames(q)
        features, azimuth = self.features(frames.tool_position.T, frames.approach.T)
        self.q = q
        self.azimuth = azimuth
        self.branch = (q[:, 1] > 0) * 4 + (q[:, 2] > 0) * 2 + (q[:, 4] > 0)
        self.tree = cKDTree(features)
        self.branch_rows = [np.flatnonzero(self.branch == b) for b in range(BRANCHES)]
        self.branch_trees = [cKDTree(features[rows]) for rows in self.branch_rows]

    @staticmethod
    def features(positions: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M, 5) joint0-invariant features and the (M,) azimuth of each tcp position."""
        azimuth = np.arctan2(positions[:, 1], positions[:, 0])
        c, s = np.cos(azimuth), np.sin(azimuth)
        radial = c * axes[:, 0] + s * axes[:, 1]
        tangential = -s * axes[:, 0] + c * axes[:, 1]
        radius = np.hypot(positions[:, 0], positions[:, 1])
        features = np.stack((radius, positions[:, 2], AXIS_WEIGHT_M * radial,
                             AXIS_WEIGHT_M * tangential, AXIS_WEIGHT_M * axes[:, 2]), axis=1)
        return features, azimuth

    def placed(self, rows: np.ndarray, azimuth: np.ndarray) -> np.ndarray:
        """Samples `rows` turned by joint0 so that their tcp azimuth matches the targets'."""
        seeds = self.q[rows].copy()
        seeds[:, 0] = _wrap(azimuth - self.azimuth[rows])
        return np.clip(seeds, self.kinematics.lower, self.kinematics.upper)

    def by_branch(self, positions: np.ndarray, axes: np.ndarray,
                  max_distance: float) -> tuple[np.ndarray, np.ndarray]:
        """Per branch: seeds (B, M, 6) and feature distances (B, M), inf where the branch has no
        sample within max_distance (its seed is then a placeholder)."""
        features, azimuth = self.features(positions, axes)
        # threads pay off for a map's many targets; for a pick's few they cost ~5 ms a call
        workers = -1 if len(features) >= PARALLEL_QUERY_MIN else 1
        seeds, distances = [], []
        for rows, tree in zip(self.branch_rows, self.branch_trees, strict=True):
            distance, found = tree.query(features, distance_upper_bound=max_distance,
                                         workers=workers)
            found = np.where(np.isfinite(distance), found, 0)
            seeds.append(self.placed(rows[found], azimuth))
            distances.append(distance)
        return np.stack(seeds), np.stack(distances)
