"""The camera as built: a seeded truth apart from the nominal figures, its distortion maps and
depth noise (the simulator rendering through it: tests/integration/services/sim/test_lens.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.sim.config import CameraConfig
from services.sim.lens import add_depth_noise, draw_truth, undistorted_pixels


def _truth(seed: int, **camera):
    return draw_truth(CameraConfig(**camera), np.random.default_rng(seed))


def test_the_truth_is_seeded_and_a_little_off_the_nominal() -> None:
    nominal = CameraConfig()
    a, b, other = _truth(7), _truth(7), _truth(8)
    assert (a.fx, a.cy, a.distortion) == (b.fx, b.cy, b.distortion)
    np.testing.assert_array_equal(a.mount.translation, b.mount.translation)
    assert (a.fx, a.distortion) != (other.fx, other.distortion)
    for seed in range(20):
        t = _truth(seed)
        for true, known in ((t.fx, nominal.fx), (t.fy, nominal.fy), (t.cx, nominal.cx),
                            (t.cy, nominal.cy)):
            assert true != known and abs(true / known - 1) <= 0.01
        k1, k2, p1, p2, k3 = t.distortion
        assert abs(k3) <= 0.02
        assert 0.03 <= abs(k1) <= 0.12 and abs(k2) <= 0.08 and max(abs(p1), abs(p2)) <= 0.002
        assert np.abs(t.mount.translation).max() <= 0.005
        assert np.degrees(t.mount.rotation.magnitude()) == pytest.approx(0.75, abs=0.26)
    ideal = _truth(7, ideal=True)
    assert (ideal.fx, ideal.cx, ideal.distortion, ideal.depth_noise_per_m2) == (
        610.0, 320.0, (0.0,) * 5, 0.0)
    assert _truth(7, distortion=False).distortion == (0.0,) * 5


def test_the_distortion_maps_invert_opencvs_projection() -> None:
    truth = _truth(3)
    map_x, map_y = undistorted_pixels(640, 480, truth)
    k = truth.matrix
    rows, cols = np.array([0, 0, 479, 240, 100]), np.array([0, 639, 639, 320, 500])
    ideal = np.stack([map_x[rows, cols], map_y[rows, cols]], axis=1)
    rays = np.hstack([(ideal - k[:2, 2]) / [k[0, 0], k[1, 1]], np.ones((len(ideal), 1))])
    seen, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k, np.array(truth.distortion))
    np.testing.assert_allclose(seen.reshape(-1, 2), np.stack([cols, rows], axis=1), atol=1e-3)


def test_depth_noise_grows_with_the_square_of_distance() -> None:
    rng = np.random.default_rng(0)
    config = CameraConfig()
    for z, sigma in ((1.0, 0.01), (2.0, 0.04), (4.0, 0.16)):
        noisy = add_depth_noise(np.full((200, 200), z), 0.01, config, rng)
        assert noisy.std() == pytest.approx(sigma, rel=0.05)
        assert noisy.mean() == pytest.approx(z, abs=0.01)
    assert (add_depth_noise(np.zeros((4, 4)), 0.01, config, rng) == 0).all()
