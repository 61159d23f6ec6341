"""Each pixel's ray: through the calibrated lens when there is one, else the frame's nominal
pinhole; worked out here from the pinhole's definition."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.sim import CameraIntrinsics
from services.perception.camera_info import CameraInfo
from services.perception.camera_rays import CameraRays, LensMismatch

NOMINAL = CameraIntrinsics(width=64, height=48, fx=50.0, fy=40.0, cx=30.0, cy=20.0)
LENS = CameraInfo("d435i", 64, 48, np.array([[80.0, 0, 33.0], [0, 80.0, 25.0], [0, 0, 1]]),
                  np.zeros(5))


def test_without_a_calibration_the_frames_own_pinhole_gives_the_rays() -> None:
    rays = CameraRays(None).of(NOMINAL)
    assert (rays.width, rays.height) == (64, 48)
    np.testing.assert_allclose(rays.xy[20, 30], [0.0, 0.0], atol=1e-9)  # the principal point
    np.testing.assert_allclose(rays.xy[28, 40], [10 / 50, 8 / 40], atol=1e-9)


def test_a_calibration_overrides_the_nominal_intrinsics() -> None:
    rays = CameraRays(LENS).of(NOMINAL)
    np.testing.assert_allclose(rays.xy[25, 33], [0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(rays.xy[33, 41], [8 / 80, 8 / 80], atol=1e-9)


def test_rays_are_kept_while_the_size_holds_and_rebuilt_when_it_changes() -> None:
    rays = CameraRays(None)
    first = rays.of(NOMINAL)
    assert rays.of(NOMINAL) is first
    larger = rays.of(NOMINAL.model_copy(update={"width": 128, "height": 96}))
    assert (larger.width, larger.height) == (128, 96)


def test_images_of_another_size_than_the_calibration_are_refused() -> None:
    rays = CameraRays(LENS)
    with pytest.raises(LensMismatch, match="sends 128x96 images; the calibration is for 64x48"):
        rays.of(NOMINAL.model_copy(update={"width": 128, "height": 96}))
