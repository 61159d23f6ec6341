"""The per-voxel indices of the map: RI, manipulability, MI, HI and the composite CRS.

RI  = reachable poses / orientations (paper eq. for RI).
w   = sigma1 * sigma2 * sigma3 of the translational Jacobian (Yoshikawa), averaged over the
      voxel's reachable poses; MI = sigma_min / sigma_max, averaged likewise.
HI  = of the approach directions inside the harvesting cone (within `harvest_cone_deg` of the
      horizontal line from the arm's axis out through the voxel: the gripper meets the fruit from
      the robot's side, moving into the canopy), the share whose grasp pose is reachable AND whose
      pre-grasp pose `pregrasp_m` back along the approach axis is reachable on the same joint
      branch (joints within BRANCH_STEP_RAD of the grasp, the straight joint-space move between
      them collision-free at its middle and end). That is what one picking motion needs:
      approach, then a short straight push onto the fruit.
CRS = (w_HI * HI + w_RI * RI + w_MI * MI) / (w_HI + w_RI + w_MI), 0 where nothing is reachable.
"""

from __future__ import annotations

import numpy as np

from services.harvest.arm import ik
from services.harvest.arm.collision import CollisionChecker
from services.harvest.arm.kinematics import ArmKinematics, translational_jacobian
from services.harvest.reach.config import MapConfig
from services.harvest.reach.workspace import PoseTargets

BRANCH_STEP_RAD = 0.5
INTERPOLATION = (0.5, 1.0)


def singular_values(kinematics: ArmKinematics, q: np.ndarray) -> np.ndarray:
    """(N, 3) singular values of the translational Jacobian, largest first."""
    jacobian = translational_jacobian(kinematics.frames(q))  # (3, 6, N)
    gram = np.einsum("icn,jcn->nij", jacobian, jacobian)
    eigen = np.clip(np.linalg.eigvalsh(gram), 0.0, None)
    return np.sqrt(eigen[:, ::-1])


def manipulability_and_isotropy(kinematics: ArmKinematics,
                                q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sigma = singular_values(kinematics, q)
    return np.prod(sigma, axis=1), sigma[:, 2] / np.maximum(sigma[:, 0], 1e-12)


def harvest_cone(targets: PoseTargets, cone_deg: float) -> np.ndarray:
    """(V, K) True where orientation k of voxel v approaches within the cone facing outward."""
    outward = targets.centers * np.array([1.0, 1.0, 0.0])
    norm = np.linalg.norm(outward, axis=1, keepdims=True)
    outward = np.where(norm > 1e-9, outward / np.maximum(norm, 1e-12), [1.0, 0.0, 0.0])
    return outward @ targets.approach.T >= np.cos(np.deg2rad(cone_deg))


def pregrasp_reachable(kinematics: ArmKinematics, checker: CollisionChecker, q: np.ndarray,
                       positions: np.ndarray, rotations: np.ndarray,
                       distance: float) -> np.ndarray:
    """(N,) True where the pose `distance` back along the approach axis is reached from q on the
    same branch by a collision-free straight joint move (q are solved grasp configurations)."""
    axes = rotations[:, :, 2]
    back = positions - distance * axes
    solution = ik.solve(kinematics, q, back, axes, iterations=4)
    pre = solution.q
    pre[:, 5] = ik.roll_joint(kinematics, pre, rotations[:, :, 0], 0.0, near=q[:, 5])
    ok = solution.converged & np.all(np.abs(pre - q) <= BRANCH_STEP_RAD, axis=1)
    for fraction in INTERPOLATION:
        ok[ok] &= checker.collision_free(q[ok] + fraction * (pre[ok] - q[ok]))
    return ok


def compute_indices(kinematics: ArmKinematics, checker: CollisionChecker, targets: PoseTargets,
                    q: np.ndarray, reachable: np.ndarray, rotations: np.ndarray,
                    config: MapConfig) -> dict[str, np.ndarray]:
    """The per-voxel arrays (V,) ri, manipulability, mi, hi, crs and (V, K) harvest_ok."""
    counts = reachable.sum(axis=1)
    ri = counts / reachable.shape[1]
    w_pose, mi_pose = np.zeros(reachable.shape), np.zeros(reachable.shape)
    w_pose[reachable], mi_pose[reachable] = manipulability_and_isotropy(kinematics, q[reachable])
    denominator = np.maximum(counts, 1)
    manipulability, mi = w_pose.sum(axis=1) / denominator, mi_pose.sum(axis=1) / denominator
    cone = harvest_cone(targets, config.harvest_cone_deg)
    harvest_ok = np.zeros(reachable.shape, dtype=bool)
    candidates = reachable & cone
    harvest_ok[candidates] = pregrasp_reachable(kinematics, checker, q[candidates],
                                                targets.positions[candidates],
                                                rotations[candidates], config.pregrasp_m)
    hi = harvest_ok.sum(axis=1) / np.maximum(cone.sum(axis=1), 1)
    weights = np.asarray(config.weights, dtype=float)
    crs = np.where(counts > 0, (weights[0] * hi + weights[1] * ri + weights[2] * mi)
                   / weights.sum(), 0.0)
    return {"ri": ri, "manipulability": manipulability, "mi": mi, "hi": hi, "crs": crs,
            "harvest_ok": harvest_ok}
