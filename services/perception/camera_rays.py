"""Which ray each pixel of the camera's images has: through the calibrated lens where there is a
calibration, else through the nominal intrinsics each frame carries (an ideal pinhole)."""

from __future__ import annotations

import numpy as np

from schemas.sim import CameraIntrinsics
from services.perception.camera_info import CameraInfo
from services.perception.localise import Rays


class LensMismatch(ValueError):
    """The images are not the size the lens was calibrated at: its matrix does not fit them."""


class CameraRays:
    """The rays of the latest image size, computed again only when the size changes:
    undistorting every pixel of a 640x480 image takes about 40 ms."""

    def __init__(self, lens: CameraInfo | None) -> None:
        self._lens = lens
        self._rays: Rays | None = None

    def of(self, intrinsics: CameraIntrinsics) -> Rays:
        size = (intrinsics.width, intrinsics.height)
        if self._rays is None or (self._rays.width, self._rays.height) != size:
            self._rays = Rays(*self._lens_model(intrinsics), *size)
        return self._rays

    def _lens_model(self, intrinsics: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
        """The camera matrix and distortion the rays go through."""
        lens, i = self._lens, intrinsics
        if lens is None:
            matrix = np.array([[i.fx, 0, i.cx], [0, i.fy, i.cy], [0, 0, 1]], float)
            return matrix, np.zeros(5)
        if (lens.width, lens.height) != (i.width, i.height):
            raise LensMismatch(f"the camera sends {i.width}x{i.height} images; the "
                               f"calibration is for {lens.width}x{lens.height}")
        return lens.camera_matrix, lens.distortion
