"""The map's stored indices recomputed without the project's index code: MI and manipulability
by Pinocchio's own Jacobian and numpy's SVD, HI from its definition with an independent cone
and an independent pre-grasp solve (Pinocchio CLIK on the full 6D pose)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from description import URDF_PATH
from services.harvest.arm.collision import collision_checker

HARVEST_CONE_DEG = 60.0  # the map's default cone (MapConfig.harvest_cone_deg)
PREGRASP_M = 0.05  # the paper's approach offset
BRANCH_STEP_RAD = 0.5  # the pre-grasp stays on the grasp's joint branch
VOXEL_SAMPLES = 60
POSE_SAMPLES = 150


@pytest.fixture(scope="module")
def model():
    model = pin.buildModelFromUrdf(str(URDF_PATH))
    return model, model.createData(), model.getFrameId("tcp"), model.getFrameId("link0")


def sampled_voxels(small_map, count: int) -> np.ndarray:
    reachable = np.flatnonzero(small_map.arrays["ri"] > 0)
    return np.random.default_rng(11).choice(reachable, min(count, len(reachable)), replace=False)


def test_mi_and_manipulability_match_pinocchios_jacobian(small_map, model):
    pin_model, data, tcp, _ = model
    a = small_map.arrays
    for v in sampled_voxels(small_map, VOXEL_SAMPLES):
        sigmas = []
        for q in a["joints"][v][a["reachable"][v]]:
            jacobian = pin.computeFrameJacobian(pin_model, data, q.astype(float), tcp,
                                                pin.LOCAL_WORLD_ALIGNED)[:3]
            sigmas.append(np.linalg.svd(jacobian, compute_uv=False))
        sigma = np.array(sigmas)
        assert a["mi"][v] == pytest.approx(np.mean(sigma.min(axis=1) / sigma.max(axis=1)),
                                           rel=1e-6, abs=1e-9)
        assert a["manipulability"][v] == pytest.approx(np.mean(sigma.prod(axis=1)), rel=1e-6)


def harvest_cone(small_map) -> np.ndarray:
    """(V, K) poses whose approach (from the sampled point to the voxel centre) is within the
    cone about the horizontal direction from the arm's axis out through the voxel."""
    a = small_map.arrays
    centers = a["voxel_centers"].astype(float)
    approach = centers[:, None, :] - a["pose_position"].astype(float)
    approach /= np.linalg.norm(approach, axis=2, keepdims=True)
    outward = centers * [1.0, 1.0, 0.0]
    length = np.linalg.norm(outward, axis=1, keepdims=True)
    outward = np.where(length > 1e-9, outward / np.maximum(length, 1e-12), [1.0, 0.0, 0.0])
    angle = np.degrees(np.arccos(np.clip(np.einsum("vkj,vj->vk", approach, outward), -1, 1)))
    return angle <= HARVEST_CONE_DEG + 1e-6


def test_hi_is_the_share_of_the_cone_whose_pick_is_possible(small_map):
    a = small_map.arrays
    cone = harvest_cone(small_map)
    assert not np.any(a["harvest_ok"] & ~(a["reachable"] & cone))
    expected = a["harvest_ok"].sum(axis=1) / np.maximum(cone.sum(axis=1), 1)
    assert np.allclose(a["hi"], expected)
    assert 0.05 < a["hi"][a["ri"] > 0].mean() < 0.95  # neither everything nor nothing


def pregrasp_oracle(model, checker, q: np.ndarray, grasp: pin.SE3) -> bool:
    """Solve the pose PREGRASP_M back along the approach axis from the grasp joints by CLIK,
    then the same branch, limits and a collision-free straight move at its middle and end."""
    pin_model, data, tcp, link0 = model
    pin.framesForwardKinematics(pin_model, data, q)
    target = data.oMf[link0] * grasp * pin.SE3(np.eye(3), np.array([0.0, 0.0, -PREGRASP_M]))
    pre = q.copy()
    for _ in range(60):
        pin.framesForwardKinematics(pin_model, data, pre)
        error = pin.log6(data.oMf[tcp].actInv(target)).vector
        if np.linalg.norm(error[:3]) < 1e-5 and np.linalg.norm(error[3:]) < 1e-4:
            break
        jacobian = pin.computeFrameJacobian(pin_model, data, pre, tcp, pin.LOCAL)
        pre = pre + jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + 1e-8 * np.eye(6), error)
    else:
        return False
    if np.any(np.abs(pre - q) > BRANCH_STEP_RAD):
        return False
    if np.any(pre < pin_model.lowerPositionLimit) or np.any(pre > pin_model.upperPositionLimit):
        return False
    middle_and_end = np.array([q + 0.5 * (pre - q), pre])
    return bool(checker.collision_free(middle_and_end).all())


def test_harvest_flags_agree_with_an_independent_pregrasp_solve(small_map, model):
    a = small_map.arrays
    checker = collision_checker()
    voxel, orientation = np.nonzero(a["reachable"] & harvest_cone(small_map))
    pick = np.random.default_rng(5).choice(len(voxel), POSE_SAMPLES, replace=False)
    agree = []
    for v, k in zip(voxel[pick], orientation[pick], strict=True):
        x, y, z, w = a["pose_quaternion"][v, k].astype(float)
        grasp = pin.SE3(pin.Quaternion(w, x, y, z).matrix(), a["pose_position"][v, k].astype(float))
        oracle = pregrasp_oracle(model, checker, a["joints"][v, k].astype(float), grasp)
        agree.append(oracle == bool(a["harvest_ok"][v, k]))
    assert np.mean(agree) >= 0.95, f"{np.mean(agree):.3f} of {len(agree)} flags agree"
