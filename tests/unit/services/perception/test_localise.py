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


def _core_pixels(box: tuple[float, float, float, float], where: np.ndarray | None = None) -> int:
    """The image's pixels whose centre lies in the box's inscribed ellipse shrunk to 0.8 (its
    edge included), counted over the whole image; only those in `where`, if given."""
    x0, y0, x1, y1 = box
    u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    a, b = 0.8 * (x1 - x0) / 2, 0.8 * (y1 - y0) / 2
    inside = ((u - (x0 + x1) / 2) / a) ** 2 + ((v - (y0 + y1) / 2) / b) ** 2 <= 1.0
    return int(np.sum(inside if where is None else inside & where))


def test_the_rays_focal_length_is_the_mean_of_the_lenss_two() -> None:
    assert Rays(K, NO_DISTORTION, W, H).focal == pytest.approx((610.0 + 612.0) / 2)


def test_every_depth_pixel_of_the_core_counts_up_to_the_images_edges() -> None:
    # a wall 1 m away behind a 60 px box over the image's top left corner: the pixels the
    # fit uses are those of the core inside the image
    wall = np.ones((H, W))
    for box in [(-10.3, -7.6, 49.7, 52.4), (300.2, 200.7, 361.4, 249.3)]:
        fruit = localise(box, wall, RAYS, noise_per_m2=0.0)
        assert fruit is not None and fruit.points == _core_pixels(box)


def test_pixels_on_the_cores_edge_count() -> None:
    # the core's half-axes are 8 px and its centre a pixel centre: four pixel centres lie on
    # its edge exactly, at 8 px left, right, above and below
    box = (100.5, 100.5, 120.5, 120.5)
    assert _core_pixels(box) - _core_pixels((100.5, 100.5, 120.49, 120.49)) >= 2
    fruit = localise(box, np.full((H, W), 2.0), RAYS, noise_per_m2=0.0)  # a 3.3 cm fruit
    assert fruit is not None and fruit.points == _core_pixels(box)


def test_eight_depth_pixels_are_enough_and_seven_are_not() -> None:
    box = (300.0, 220.0, 340.0, 260.0)  # 40 px at 1 m: a fruit of 3.3 cm
    depth = np.zeros((H, W))
    depth[240, 316:324] = 1.0  # eight pixels in the core's middle row, the rest without depth
    fruit = localise(box, depth, RAYS, noise_per_m2=0.0)
    assert fruit is not None and fruit.points == 8
    depth[240, 316] = 0.0
    assert localise(box, depth, RAYS, noise_per_m2=0.0) is None


def test_a_box_outside_the_image_is_refused() -> None:
    wall = np.ones((H, W))
    assert localise((700.0, 100.0, 740.0, 140.0), wall, RAYS) is None
    assert localise((100.0, 500.0, 140.0, 540.0), wall, RAYS) is None


def test_a_deeper_surface_just_past_the_band_is_left_out() -> None:
    # 60 px box at 1.5 m: the cap is 1.5 * 30 / 611 = 7.4 cm deep, the band 1.25 of it and
    # three sigmas of the noise at 1.5 m (3 * 0.01 * 1.5^2 = 6.75 cm): 15.95 cm. A surface
    # 17 cm behind the near one, on the box's right 40 %, is outside it
    box = (290.0, 210.0, 350.0, 270.0)
    u = np.arange(W)[None, :] + 0.5 + np.zeros((H, 1))
    near = u < 326.0
    depth = np.where(near, 1.5, 1.67)
    fruit = localise(box, depth, RAYS, noise_per_m2=0.01)
    assert fruit is not None and fruit.points == _core_pixels(box, near)
    within = np.where(near, 1.5, 1.65)  # 15 cm behind: inside the band, both count
    fruit = localise(box, within, RAYS, noise_per_m2=0.01)
    assert fruit is not None and fruit.points == _core_pixels(box)


@pytest.mark.parametrize("noise", [None, 0.5])
def test_the_uncertainty_is_the_noise_at_the_surface_over_the_root_of_the_pixels(noise) -> None:
    # a sphere 4 cm across at 0.6 m: its core's depths lie 0.6 - r .. 0.6 - 0.6 r, their median
    # near 0.6 - 0.85 r; the core 0.8 of the disc's 40.7 px radius; and 2 mm added
    c, r = np.array([0.0, 0.0, 0.6]), 0.04
    per_m2 = 0.01 if noise is None else noise  # the default is a D435i's 1 % per m^2
    kwargs = {} if noise is None else {"noise_per_m2": noise}
    fruit = localise(_box(c, r), _depth([(c, r)]), RAYS, **kwargs)
    assert fruit is not None
    pixels = np.pi * (0.8 * 611.0 * r / 0.6) ** 2
    assert fruit.points == pytest.approx(pixels, rel=0.03)
    expected = per_m2 * (0.6 - 0.85 * r) ** 2 / np.sqrt(pixels) + 0.002
    assert fruit.sigma_m == pytest.approx(expected, rel=0.03)
