"""The reachability map's math against independent computations: Pinocchio, geometry, by hand."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import cKDTree

from description import STOW_JOINTS
from services.harvest.arm import ik
from services.harvest.arm.collision import collision_checker, ground_height_in_arm_base
from services.harvest.arm.kinematics import arm_kinematics, translational_jacobian
from services.harvest.reach.build import highest_reach
from services.harvest.reach.indices import manipulability_and_isotropy, singular_values
from services.harvest.reach.workspace import (
    PoseTargets,
    VoxelGrid,
    fibonacci_sphere,
    reference_rotations,
)

RNG_SEED = 7


@pytest.fixture(scope="module")
def kinematics():
    return arm_kinematics()


@pytest.fixture(scope="module")
def random_q(kinematics):
    return np.random.default_rng(RNG_SEED).uniform(kinematics.lower, kinematics.upper, (40, 6))


def test_batched_fk_and_jacobian_match_pinocchio(kinematics, random_q):
    model, data = kinematics.model, kinematics.model.createData()
    tcp = model.getFrameId("tcp")
    frames = kinematics.frames(random_q)
    jacobians = translational_jacobian(frames)
    base = kinematics.base_in_root.inverse()
    for n, q in enumerate(random_q):
        pin.framesForwardKinematics(model, data, q)
        pose = base * data.oMf[tcp]
        jacobian = pin.computeFrameJacobian(model, data, q, tcp, pin.LOCAL_WORLD_ALIGNED)[:3]
        assert np.allclose(frames.tool_position[:, n], pose.translation, atol=1e-12)
        assert np.allclose(frames.tool_rotation[:, :, n], pose.rotation, atol=1e-12)
        assert np.allclose(jacobians[:, :, n], base.rotation @ jacobian, atol=1e-12)


def test_fk_matches_the_published_checks(kinematics):
    """ROBOT.md: the flange at q = 0 and the tcp of a bent pose."""
    position, _ = kinematics.tool_pose(np.zeros((1, 6)))
    assert np.allclose(position[0], [0.0, -0.1865, 1.2675 + 0.06], atol=1e-6)
    position, _ = kinematics.tool_pose(np.array([[0, 0, -1.57, 0, -1.57, 0]]))
    assert np.allclose(position[0], [0.350, -0.1865, 0.522], atol=2e-3)


def test_joint5_only_rolls_the_tool_about_its_approach_axis(kinematics, random_q):
    """The insight the solver rests on: position and approach axis ignore joint5."""
    turned = random_q.copy()
    turned[:, 5] = np.random.default_rng(1).uniform(-3.7, 3.7, len(turned))
    a, b = kinematics.frames(random_q), kinematics.frames(turned)
    assert np.allclose(a.tool_position, b.tool_position, atol=1e-12)
    assert np.allclose(a.approach, b.approach, atol=1e-12)
    assert np.allclose(a.approach, a.joint_axis[5], atol=1e-12)
    assert kinematics.upper[5] - kinematics.lower[5] > 2 * np.pi  # every roll is reachable


def test_roll_joint_sets_the_requested_roll(kinematics, random_q):
    reference = reference_rotations(kinematics.frames(random_q).approach.T)[:, :, 0]
    for roll in (0.0, 1.0, -2.5, np.pi):
        q = random_q.copy()
        q[:, 5] = ik.roll_joint(kinematics, q, reference, roll)
        got = ik.tool_roll(kinematics, q, reference)
        assert np.allclose(np.angle(np.exp(1j * (got - roll))), 0.0, atol=1e-9)
        assert kinematics.within_limits(q).all()


def test_solver_recovers_poses_from_nearby_seeds(kinematics, random_q):
    position, rotation = kinematics.tool_pose(random_q)
    seeds = random_q + np.random.default_rng(2).normal(scale=0.05, size=random_q.shape)
    seeds = np.clip(seeds, kinematics.lower, kinematics.upper)
    solution = ik.solve(kinematics, seeds, position, rotation[:, :, 2], iterations=10)
    assert solution.converged.mean() > 0.9
    errors = ik.pose_errors(kinematics, solution.q[solution.converged],
                            position[solution.converged], rotation[solution.converged, :, 2])
    assert errors[0].max() < 1e-4 and errors[1].max() < np.deg2rad(0.05)


def test_full_stretch_has_isotropy_near_zero(kinematics):
    """Arm straight up: no joint can move the tcp vertically, so sigma_min = 0."""
    w, mi = manipulability_and_isotropy(kinematics, np.zeros((1, 6)))
    assert mi[0] < 1e-6 and w[0] < 1e-6
    _, bent = manipulability_and_isotropy(kinematics, np.array([[0, 0.3, -1.6, 0, -1.2, 0]]))
    assert bent[0] > 0.1


def test_singular_values_match_numpy_svd(kinematics, random_q):
    frames = kinematics.frames(random_q)
    jacobians = translational_jacobian(frames).transpose(2, 0, 1)
    assert np.allclose(singular_values(kinematics, random_q),
                       np.linalg.svd(jacobians, compute_uv=False), atol=1e-9)


@pytest.mark.parametrize("count", [50, 500])
def test_fibonacci_points_are_uniform(count):
    points = fibonacci_sphere(count)
    assert np.allclose(np.linalg.norm(points, axis=1), 1.0)
    assert np.linalg.norm(points.mean(axis=0)) < 0.02
    spacing = cKDTree(points).query(points, k=2)[0][:, 1]
    assert spacing.std() / spacing.mean() < 0.05  # random points: about 0.6
    assert spacing.min() > 0.85 * spacing.mean()


def test_default_grid_has_the_papers_counts():
    top = highest_reach(arm_kinematics())
    grid = VoxelGrid.around_arm(0.08, ground_height_in_arm_base(), top)
    assert grid.shape == (33, 33, 18) and grid.count == 19_602
    assert top == pytest.approx(1.2675 + 0.06)  # ROBOT.md: flange at 1.2675 m, tcp 0.06 beyond
    targets = PoseTargets.build(grid, 50)
    assert targets.positions.shape == (19_602, 50, 3)
    assert targets.positions.shape[0] * targets.positions.shape[1] == 980_100
    assert np.isclose(grid.origin[2] + 17 * 0.08 + 0.04, top)  # the top face at the reach
    assert grid.origin[2] - 0.04 > ground_height_in_arm_base()
    # every pose points at its voxel centre from the voxel's sphere
    offsets = targets.positions - targets.centers[:, None, :]
    assert np.allclose(np.linalg.norm(offsets, axis=2), 0.04)
    assert np.allclose(offsets / 0.04, -targets.approach[None], atol=1e-12)


def test_voxel_lookup_round_trips():
    grid = VoxelGrid.around_arm(0.08, -0.38, 1.33)
    centers = grid.centers()
    picks = np.random.default_rng(3).choice(len(centers), 100)
    jitter = np.random.default_rng(4).uniform(-0.039, 0.039, (100, 3))
    assert np.array_equal(grid.index_of(centers[picks] + jitter), picks)
    assert grid.index_of([[5.0, 0.0, 0.0]])[0] == -1


def test_reference_rotations_are_proper_and_follow_the_axis():
    axes = -fibonacci_sphere(50)
    rotations = reference_rotations(np.vstack([axes, [[0.0, 0.0, 1.0]]]))
    assert np.allclose(np.linalg.det(rotations), 1.0)
    assert np.allclose(rotations[:-1, :, 2], axes)
    assert np.all(rotations[:-1, 2, 0] <= 1e-12)  # tool x points down as far as it can


def test_collision_checker_sane_poses():
    checker = collision_checker()
    assert checker.colliding_pairs(np.zeros(6)) == []
    assert checker.colliding_pairs(np.array(STOW_JOINTS)) == []
    reached_into_the_husky = np.array([0.0, 1.9, 0.0, 0.0, 0.0, 0.0])  # leaning back on the bin
    assert checker.colliding_pairs(reached_into_the_husky)
    assert not checker.collision_free(reached_into_the_husky[None])[0]


def test_any_roll_check_is_conservative(kinematics):
    checker = collision_checker()
    rng = np.random.default_rng(5)
    q = rng.uniform(kinematics.lower, kinematics.upper, (3000, 6))
    clear = checker.free_for_any_roll(q)
    exact = checker.arm_free(q) & checker.hand_free(q)
    assert not np.any(clear & ~exact)
    rolled = q[clear].copy()
    rolled[:, 5] = rng.uniform(kinematics.lower[5], kinematics.upper[5], len(rolled))
    assert (checker.arm_free(rolled) & checker.hand_free(rolled)).all()
    assert np.array_equal(checker.collision_free(q), exact)


def test_pose_errors_measure_distance_and_axis_angle_by_pinocchio(kinematics, random_q):
    """Errors of configurations against targets moved and turned by known amounts."""
    model, data = kinematics.model, kinematics.model.createData()
    tcp, base = model.getFrameId("tcp"), kinematics.base_in_root.inverse()
    rng = np.random.default_rng(RNG_SEED)
    positions, axes, distances, angles = [], [], [], []
    for q in random_q:
        pin.framesForwardKinematics(model, data, q)
        pose = base * data.oMf[tcp]
        offset, angle = rng.normal(size=3), rng.uniform(0.0, np.pi)
        offset *= rng.uniform(0.0, 0.2) / np.linalg.norm(offset)
        approach = pose.rotation[:, 2]
        turn = pin.exp3(angle * pose.rotation[:, 0])  # about an axis normal to the approach
        positions.append(pose.translation + offset)
        axes.append(turn @ approach)
        distances.append(np.linalg.norm(offset))
        angles.append(angle)
    position_error, angle_error = ik.pose_errors(kinematics, random_q, np.array(positions),
                                                 np.array(axes))
    assert np.allclose(position_error, distances, atol=1e-9)
    assert np.allclose(angle_error, angles, atol=1e-6)
