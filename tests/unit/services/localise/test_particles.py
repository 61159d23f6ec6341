"""The particle filter against a scan cast by hand: two trunks in a small orchard, rays met in
closed form (the ray-circle quadratic), the filter started off by a known offset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas.geometry import Pose2D
from schemas.world import Bounds, World
from services.localise.config import LiDARModel, MotionNoise
from services.localise.field import LikelihoodField
from services.localise.odometry import OdometryTrack
from services.localise.particles import ParticleFilter, compose, relative
from tests.unit.worldmap.test_grid import tree

TRUNKS = ((0.0, 0.0, 0.15), (3.0, 0.5, 0.12))  # x, y, radius
MOUNT = np.array([0.5, 0.0, 0.0])  # the laser ahead of the base, as the Husky's
TRUE = np.array([1.2, -1.5, 0.4])  # the base in map


def two_trunk_world() -> World:
    trees = [tree(f"t{i}", x, radius=r).model_copy(
        update={"trunk": tree(f"t{i}", x, radius=r).trunk.model_copy(update={"position": (x, y)})})
        for i, (x, y, r) in enumerate(TRUNKS)]
    return World(name="two", seed=0, bounds=Bounds(x_min=-2, x_max=5, y_min=-3, y_max=2),
                 robot_start=Pose2D(x=0, y=-1.5, yaw=0), trees=trees)


BEAMS = np.linspace(-3 * math.pi / 4, 3 * math.pi / 4, 271)  # the laser's bearings
MISS = 21.0  # range_max + 1: no return


def cast_ranges(base: np.ndarray) -> np.ndarray:
    """Each beam's range from the base at `base`, by the ray-circle quadratic; MISS for none."""
    laser = compose(base, MOUNT)
    ranges = np.full(len(BEAMS), MISS)
    for i, angle in enumerate(BEAMS):
        ux, uy = math.cos(laser[2] + angle), math.sin(laser[2] + angle)
        for cx, cy, r in TRUNKS:
            fx, fy = laser[0] - cx, laser[1] - cy
            b = fx * ux + fy * uy
            disc = b * b - (fx * fx + fy * fy - r * r)
            if disc >= 0 and -b - math.sqrt(disc) > 0:
                ranges[i] = min(ranges[i], -b - math.sqrt(disc))
    return ranges


def cast(base: np.ndarray) -> np.ndarray:
    """The returns (x, y) in the laser's frame; misses dropped."""
    ranges = cast_ranges(base)
    hit = ranges < MISS
    return np.column_stack([ranges[hit] * np.cos(BEAMS[hit]), ranges[hit] * np.sin(BEAMS[hit])])


@pytest.fixture(scope="module")
def field() -> LikelihoodField:
    return LikelihoodField.of_world(two_trunk_world(), 0.02, 0.5)


def test_the_field_is_the_distance_to_the_nearest_trunk_surface(field) -> None:
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-1, 4, 200), rng.uniform(-1.5, 1.5, 200)
    exact = np.min([np.hypot(x - cx, y - cy) - r for cx, cy, r in TRUNKS], axis=0)
    exact = np.clip(exact, 0, 0.5)
    # occupied cells overlap the trunk: their centres are within a cell of its surface
    assert np.abs(field.at(x, y) - exact).max() < 0.03
    assert field.at(np.array([40.0]), np.array([0.0]))[0] == 0.5  # off the map: the cap


def test_a_known_offset_is_recovered_from_the_scan(field) -> None:
    points = cast(TRUE)
    assert len(points) > 10
    pf = ParticleFilter(field, LiDARModel(), MotionNoise(), np.random.default_rng(7))
    pf.initialise(TRUE + np.array([0.25, -0.15, 0.08]), np.array([0.3, 0.3, 0.1]), 800)
    for _ in range(15):  # standing still: the same scan, resampled with a little jitter
        pf.update(points, MOUNT)
        pf.resample(np.array([0.005, 0.005, 0.003]))
    pf.update(points, MOUNT)
    estimate = pf.estimate()
    assert np.hypot(*(estimate.pose[:2] - TRUE[:2])) < 0.03
    assert abs(estimate.pose[2] - TRUE[2]) < math.radians(1)
    assert np.all(np.linalg.eigvalsh(estimate.covariance) < 0.03 ** 2)


def test_prediction_moves_the_cloud_by_the_odometry(field) -> None:
    exact = MotionNoise(per_metre_m=0, per_radian_rad=0, per_metre_rad=0)
    pf = ParticleFilter(field, LiDARModel(), exact, np.random.default_rng(0))
    pf.initialise(TRUE, np.zeros(3), 5)
    step = relative(np.array([0, 0, 0.0]), np.array([0.3, 0.1, 0.2]))
    pf.predict(step)
    np.testing.assert_allclose(pf.poses, np.tile(compose(TRUE, step), (5, 1)), atol=1e-12)


def test_the_same_seed_draws_the_same_cloud(field) -> None:
    clouds = []
    for _ in range(2):
        pf = ParticleFilter(field, LiDARModel(), MotionNoise(), np.random.default_rng(3))
        pf.initialise(TRUE, np.array([0.1, 0.1, 0.05]), 50)
        pf.predict(np.array([0.2, 0.0, 0.1]))
        clouds.append(pf.poses)
    np.testing.assert_array_equal(*clouds)


def test_odometry_is_interpolated_at_a_scans_time() -> None:
    track = OdometryTrack(10)
    track.put(1.0, np.array([0.0, 0.0, 3.1]))
    track.put(1.04, np.array([0.04, 0.0, -3.1]))
    np.testing.assert_allclose(track.at(1.01), [0.01, 0.0, 3.1 + 0.25 * (2 * math.pi - 6.2)])
    assert track.at(1.05) is None and track.at(0.9) is None
    assert not track.put(0.5, np.zeros(3))  # time went back: a restarted simulator
    assert track.at(1.0) is None
