"""From a base pose to the joints that put the tcp on a fruit, and the quick test planners use.

`ReachTest` answers "can the arm at this base pose harvest this fruit?" from the map alone: the
fruit's voxel in link0 must hold a harvest pose (HI's: in the cone, pre-grasp reached) whose
approach faces the row at this base yaw, and the fruit must lie `min_front_m` ahead. `refine`
then earns the answer: damped Gauss-Newton (ik.solve) from that voxel's stored solutions onto the
fruit's exact position, keeping the pose's approach axis, and a solution counts only if it
converged within the joint limits and Pinocchio finds no self- or Husky collision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from services.harvest.arm import ik
from services.harvest.arm.collision import CollisionChecker
from services.harvest.arm.kinematics import ArmKinematics
from services.harvest.placement.candidates import Mount, wrap_angles, yaw_samples
from services.harvest.placement.config import BasePlanConfig
from services.harvest.reach.map_file import MapFileError, ReachabilityMap
from services.harvest.reach.workspace import fibonacci_sphere

REFINE_ITERATIONS = 15
APPROACH_CHECK_SAMPLES = 2000  # stored poses compared with the rebuilt approach axes


@dataclass(frozen=True)
class ReachTest:
    rmap: ReachabilityMap
    mount: Mount
    config: BasePlanConfig
    cone_cos: float
    approach: np.ndarray  # (K, 3) approach axis of orientation k, link0
    yaws: np.ndarray  # (M,) base yaw samples relative to facing
    facing_ok: np.ndarray  # (V, M) some harvest pose of voxel v faces the row at yaw sample m

    @classmethod
    def build(cls, rmap: ReachabilityMap, mount: Mount, config: BasePlanConfig,
              cone_deg: float) -> ReachTest:
        approach = map_approach_axes(rmap)
        yaws = yaw_samples(config)
        cone_cos = float(np.cos(np.deg2rad(cone_deg)))
        facing = _facing(approach, yaws, cone_cos)  # (M, K)
        facing_ok = rmap.harvest_ok @ facing.T  # bool matmul: any k both harvests and faces
        return cls(rmap, mount, config, cone_cos, approach, yaws, facing_ok)

    def fruit_in_arm(self, base: np.ndarray, fruit: np.ndarray) -> np.ndarray:
        return self.mount.fruit_in_arm(base[:, 0], base[:, 1], base[:, 2], fruit)

    def reachable(self, base: np.ndarray, facing: np.ndarray, fruit: np.ndarray) -> np.ndarray:
        """(N,) for base_link poses (N, 3: x, y, yaw), the yaw that faces the row at each (N,)
        and fruits (N, 3) in the world."""
        local = self.fruit_in_arm(base, fruit)
        voxel = self.rmap.grid.index_of(local)
        m = self.yaw_sample(base[:, 2] - facing)
        ok = (voxel >= 0) & (m >= 0) & (local[:, 0] >= self.config.min_front_m)
        ok[ok] = self.facing_ok[voxel[ok], m[ok]]
        return ok

    def yaw_sample(self, relative_yaw: np.ndarray) -> np.ndarray:
        """Index of the nearest yaw sample, -1 beyond the yaw limit."""
        relative = wrap_angles(relative_yaw)
        step = self.yaws[1] - self.yaws[0] if len(self.yaws) > 1 else 1.0
        m = np.rint((relative - self.yaws[0]) / step).astype(np.int64)
        within = np.abs(relative) <= np.deg2rad(self.config.yaw_limit_deg) + 1e-9
        return np.where(within & (m >= 0) & (m < len(self.yaws)), m, -1)


def map_approach_axes(rmap: ReachabilityMap) -> np.ndarray:
    """(K, 3) approach axis of each map orientation in link0, as the map build made them
    (workspace.PoseTargets: towards the voxel centre from a Fibonacci sphere point). The map
    stores only the solved poses, so their tool z axes must agree: MapFileError if not."""
    count = rmap.reachable.shape[1]
    configured = rmap.meta.get("config", {}).get("orientations", count)
    approach = -fibonacci_sphere(count)
    voxel, k = np.nonzero(rmap.reachable)
    sample = slice(None, None, max(1, len(voxel) // APPROACH_CHECK_SAMPLES))
    stored = Rotation.from_quat(rmap.pose_quaternion[voxel[sample], k[sample]]).as_matrix()
    if configured != count or not np.allclose(stored[:, :, 2], approach[k[sample]], atol=1e-3):
        raise MapFileError(f"the map's {count} orientations are not the Fibonacci sphere of "
                           f"{configured} points its build uses: rebuild the map")
    return approach


def _facing(approach: np.ndarray, yaws: np.ndarray, cone_cos: float) -> np.ndarray:
    """(M, K): approach axis k, with the base turned by yaws[m] from facing, within the cone of
    the direction into the row (x of the facing frame)."""
    x_component = np.cos(yaws)[:, None] * approach[None, :, 0] \
        - np.sin(yaws)[:, None] * approach[None, :, 1]
    return x_component >= cone_cos


def refine(test: ReachTest, kinematics: ArmKinematics, checker: CollisionChecker,
           base: np.ndarray, facing: np.ndarray, fruit: np.ndarray) -> np.ndarray:
    """(N, 6) verified grasp joints for each (base pose, facing yaw, fruit), NaN where the fruit
    is less than min_front_m ahead or none of the voxel's best `grasp_seeds` solutions refines
    to a valid grasp."""
    local = test.fruit_in_arm(base, fruit)
    voxel = np.where(local[:, 0] >= test.config.min_front_m, test.rmap.grid.index_of(local), -1)
    seeds, axes, owner = _seeds(test, voxel, base[:, 2] - facing, local)
    result = np.full((len(base), 6), np.nan)
    if len(owner) == 0:
        return result
    solution = ik.solve(kinematics, seeds, local[owner], axes, REFINE_ITERATIONS)
    good = solution.converged & kinematics.within_limits(solution.q)
    good[good] = checker.collision_free(solution.q[good])
    for row in np.flatnonzero(good)[::-1]:  # reversed: the best seed's solution is kept
        result[owner[row]] = solution.q[row]
    return result


def _seeds(test: ReachTest, voxel: np.ndarray, relative_yaw: np.ndarray,
           local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Up to grasp_seeds stored solutions per pair: harvest poses of the fruit's voxel whose
    approach faces the row at the exact yaw and lies ahead, nearest to the fruit first."""
    rmap, count = test.rmap, test.config.grasp_seeds
    rows = np.flatnonzero(voxel >= 0)
    v = voxel[rows]
    c, s = np.cos(relative_yaw[rows]), np.sin(relative_yaw[rows])
    facing = (c[:, None] * test.approach[None, :, 0] - s[:, None] * test.approach[None, :, 1]
              ) >= test.cone_cos
    usable = rmap.harvest_ok[v] & facing
    gap = np.linalg.norm(rmap.pose_position[v] - local[rows, None, :], axis=2)
    gap = np.where(usable, gap, np.inf)
    order = np.argsort(gap, axis=1)[:, :count]
    picked = np.isfinite(np.take_along_axis(gap, order, axis=1))
    pair, rank = np.nonzero(picked)
    k = order[pair, rank]
    return (rmap.joints[v[pair], k].astype(float), test.approach[k], rows[pair])
