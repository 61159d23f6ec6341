"""The fast paths of the batched IK agree with the plain ones they replace."""

from __future__ import annotations

import numpy as np
import pytest

from services.harvest.arm import ik
from services.harvest.arm.kinematics import arm_kinematics

RNG_SEED = 11


@pytest.fixture(scope="module")
def kinematics():
    return arm_kinematics()


def test_column_wise_cholesky_matches_lapack():
    rng = np.random.default_rng(RNG_SEED)
    factors = rng.normal(size=(40, 6, 5))
    matrix = factors.transpose(0, 2, 1) @ factors + 1e-6 * np.eye(5)
    rhs = rng.normal(size=(40, 5))
    expected = np.linalg.solve(matrix, rhs[:, :, None])[:, :, 0]
    got = ik._cholesky_solve(matrix.transpose(1, 2, 0), rhs.T).T
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_solution_does_not_depend_on_batch_size(kinematics):
    """Small batches take the LAPACK step, big ones the Cholesky step and several chunks."""
    rng = np.random.default_rng(RNG_SEED)
    rows = ik.CHUNK + 100
    position, rotation = kinematics.tool_pose(rng.uniform(kinematics.lower, kinematics.upper,
                                                          (rows, 6)))
    seeds = rng.uniform(kinematics.lower, kinematics.upper, (rows, 6))
    axes = rotation[:, :, 2]
    big = ik.solve(kinematics, seeds, position, axes, iterations=6)
    small = ik.LAPACK_BATCH_MAX // 2
    part = ik.solve(kinematics, seeds[-small:], position[-small:], axes[-small:], iterations=6)
    assert np.array_equal(part.converged, big.converged[-small:])
    assert np.allclose(part.q[part.converged], big.q[-small:][part.converged], atol=1e-9)
