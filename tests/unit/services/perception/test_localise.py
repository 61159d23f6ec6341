"""Fruit centres from a box and depth, against spheres ray-cast here from their definition."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.perception.localise import Rays, localise

K = np.array([[610.0, 0.0, 320.0], [0.0, 612.0, 240.0], [0.0, 0.0, 1.0]])
NO_DISTORTION = np.zeros(5)
W, H = 640, 480


def _rays_through_pixels() -> np.ndarray:
    """Each pixel's ray (x/z, y/z) of an undistorted pinhole, written out."""
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]], axis=-1)


def _depth(spheres: list[tuple[np.ndarray, float]], background_m: float = 3.0) -> np.ndarray:
    """z of the nearest sphere surface along each pixel's ray; the background elsewhere."""
    rays = _rays_through_pixels()
    a = np.concatenate([rays, np.ones((H, W, 1))], axis=-1)
    depth = np.full((H, W), background_m)
    for centre, radius in spheres:
        aa, ac = (a * a).sum(-1), a @ centre
        disc = ac ** 2 - aa * (centre @ centre - radius ** 2)
        t = np.where(disc >= 0, (ac - np.sqrt(np.maximum(disc, 0))) / aa, np.inf)
        depth = np.minimum(depth, t)
    return depth


def _box(centre: np.ndarray, radius: float) -> tuple[float, float, float, float]:
    """The projected disc's box, in pixel-edge coordinates (pixel i spans [i, i + 1])."""
    u = K[0, 0] * centre[0] / centre[2] + K[0, 2] + 0.5
    v = K[1, 1] * centre[1] / centre[2] + K[1, 2] + 0.5
    ru, rv = K[0, 0] * radius / centre[2], K[1, 1] * radius / centre[2]
    return (u - ru, v - rv, u + ru, v + rv)


RAYS = Rays(K, NO_DISTORTION, W, H)


@pytest.mark.parametrize("centre", [(0.05, -0.02, 0.6), (-0.2, 0.1, 1.2), (0.3, 0.2, 1.9)])
def test_the_centre_of_a_whole_sphere_is_found(centre) -> None:
    c, r = np.array(centre), 0.04
    fruit = localise(_box(c, r), _depth([(c, r)]), RAYS, noise_per_m2=0.0)
    assert fruit is not None
    # the radius is judged at the near surface: 6 % small at 0.6 m, which moves the centre
    # by a fraction of that
    assert np.linalg.norm(fruit.centre - c) < 0.003
    assert fruit.radius_m == pytest.approx(r, rel=0.07)


def test_a_leaf_in_front_and_the_canopy_behind_do_not_pull_the_estimate() -> None:
    c, r = np.array([0.0, 0.0, 1.0]), 0.04
    leaf = (np.array([0.035, 0.0, 0.85]), 0.03)  # covers the fruit's right side, nearer
    canopy = (np.array([0.0, 0.0, 1.3]), 0.2)
    depth = _depth([(c, r), leaf, canopy])
    fruit = localise(_box(c, r), depth, RAYS, noise_per_m2=0.0)
    assert fruit is not None and np.linalg.norm(fruit.centre - c) < 0.004


def test_depth_noise_like_a_d435is_leaves_the_centre_within_millimetres() -> None:
    rng = np.random.default_rng(0)
    errors = []
    for _ in range(20):
        c = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.5, 2.0)])
        r = rng.uniform(0.03, 0.05)
        clean = _depth([(c, r)])
        noisy = clean + rng.standard_normal(clean.shape) * 0.01 * clean ** 2
        fruit = localise(_box(c, r), noisy, RAYS, noise_per_m2=0.01)
        assert fruit is not None
        errors.append(np.linalg.norm(fruit.centre - c))
    # fitting distances to the centre instead of depths along rays gives about 15 mm here
    assert np.median(errors) < 0.006 and max(errors) < 0.02


def test_distorted_rays_undo_opencvs_projection() -> None:
    distortion = np.array([-0.1, 0.05, 0.001, -0.001, 0.01])
    rays = Rays(K, distortion, W, H)
    points = np.array([[0.2, -0.1, 1.0], [-0.3, 0.25, 1.0], [0.0, 0.0, 1.0]])
    pixels, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, distortion)
    for (u, v), point in zip(pixels.reshape(-1, 2), points, strict=True):
        col, row = round(float(u)), round(float(v))
        # the ray of the nearest pixel centre: within a pixel's angle of the point's
        assert np.allclose(rays.xy[row, col], point[:2], atol=1.5 / K[0, 0])


def test_a_box_without_depth_or_of_no_fruit_size_is_refused() -> None:
    c, r = np.array([0.0, 0.0, 1.0]), 0.04
    assert localise(_box(c, r), np.zeros((H, W)), RAYS) is None
    huge = _box(c, 0.3)  # a box 0.6 m wide at 1 m: no fruit
    assert localise(huge, _depth([(c, 0.3)]), RAYS, noise_per_m2=0.0) is None


def test_a_fruit_in_front_of_the_boxed_one_is_not_averaged_with_it() -> None:
    # world 1's tree3-f25 and -f26 from the servo view 0.3 m away: the nearer fruit covers a
    # third of the farther one's box, 9 cm in front of it; one band holding both put the
    # centre between them, 4 cm from either, and the gripper closed on nothing
    front, front_r = np.array([-0.022, 0.013, 0.30]), 0.031
    rear, rear_r = np.array([0.010, 0.012, 0.39]), 0.042
    depth = _depth([(front, front_r), (rear, rear_r)])
    fruit = localise(_box(rear, rear_r), depth, RAYS, noise_per_m2=0.01)
    assert fruit is not None
    assert min(np.linalg.norm(fruit.centre - c) for c in (front, rear)) < 0.01
