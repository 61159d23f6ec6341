"""Camera intrinsics by Zhang's method: checkerboard views in, pinhole + plumb_bob model out.

Fruit positions come from pixels and depth through the camera matrix, so its error becomes a
position error at the gripper; this measures it from views of a known board instead of trusting
a datasheet. Board poses in each view are kept, since the hand-eye calibration needs them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

# cornerSubPix fits each corner from the gradients in a window: the more edge pixels, the less
# the staircase of an aliased edge (the simulator renders without anti-aliasing) or sensor noise
# moves it. So the window reaches half way to the nearest corner, whatever the board's size in
# the image (measured on simulator views: 0.17 px RMS per axis against 0.24 with a fixed 11 px
# window); any wider takes in the neighbouring corner's edges and can jump to it.
_SUBPIX_SHARE_OF_SPACING = 0.5
_SUBPIX_HALF_WINDOW_PX = (3, 25)
# A light blur turns the staircase into a smooth ramp first (0.15 px RMS); being symmetric, it
# does not move a corner.
_SUBPIX_BLUR_SIGMA_PX = 1.0
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 1e-3)
_MIN_VIEWS = 3


@dataclass(frozen=True)
class Checkerboard:
    """A planar board: `cols` x `rows` inner corners, `square_m` apart.

    Board frame: origin on the first inner corner, x along a row of `cols` corners, y across
    rows, z into the board. With `cols + rows` odd the board looks different turned half round,
    and OpenCV then starts on the corner whose outer square is black, so every view agrees on
    the origin (hand-eye needs that); with `cols + rows` even the origin may jump between views.
    """

    cols: int
    rows: int
    square_m: float

    def object_points(self) -> np.ndarray:
        """The inner corners in the board frame, (cols * rows, 3), in OpenCV's detection order."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2)
        points = np.zeros((self.cols * self.rows, 3), np.float32)
        points[:, :2] = grid * self.square_m
        return points


@dataclass(frozen=True)
class CameraCalibration:
    """What `calibrate_camera` measured; poses are board-in-camera, one per view used."""

    camera_matrix: np.ndarray  # 3x3
    distortion: np.ndarray  # plumb_bob (k1, k2, p1, p2, k3)
    image_size: tuple[int, int]  # (width, height)
    rms_px: float
    rvecs: tuple[np.ndarray, ...]
    tvecs: tuple[np.ndarray, ...]
    used: tuple[int, ...]  # indices into the images given
    rejected: tuple[int, ...]


def _gray(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def find_corners(image: np.ndarray, board: Checkerboard) -> np.ndarray | None:
    """The board's inner corners to sub-pixel accuracy, (N, 1, 2) float32, or None if not seen."""
    gray = _gray(image)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, (board.cols, board.rows), flags=flags)
    if not found:
        return None
    half = _subpix_half_window(corners, board)
    smooth = cv2.GaussianBlur(gray, (0, 0), _SUBPIX_BLUR_SIGMA_PX)
    corners = cv2.cornerSubPix(smooth, corners, (half, half), (-1, -1), _SUBPIX_CRITERIA)
    return corners.reshape(-1, 1, 2)


def _subpix_half_window(corners: np.ndarray, board: Checkerboard) -> int:
    """The refinement window's half-width: a share of the least spacing of adjacent corners."""
    grid = corners.reshape(board.rows, board.cols, 2)
    spacing = min(float(np.linalg.norm(np.diff(grid, axis=axis), axis=2).min())
                  for axis in (0, 1))
    low, high = _SUBPIX_HALF_WINDOW_PX
    return int(np.clip(_SUBPIX_SHARE_OF_SPACING * spacing, low, high))


def calibrate_camera(images: Sequence[np.ndarray], board: Checkerboard) -> CameraCalibration:
    """Zhang's method over every image the board is found in; raises if fewer than 3 are."""
    sizes = {_gray(image).shape[::-1] for image in images}
    if len(sizes) != 1:
        raise ValueError(f"images must all have one size, got {sorted(sizes)}")
    size = sizes.pop()
    detections = [find_corners(image, board) for image in images]
    used = tuple(i for i, corners in enumerate(detections) if corners is not None)
    if len(used) < _MIN_VIEWS:
        raise ValueError(f"board found in {len(used)} images, need at least {_MIN_VIEWS}")
    object_points = [board.object_points()] * len(used)
    image_points = [corners for corners in detections if corners is not None]
    rms, matrix, distortion, rvecs, tvecs = cv2.calibrateCamera(
        object_points, image_points, size, None, None)
    return CameraCalibration(
        camera_matrix=matrix, distortion=distortion.ravel()[:5], image_size=(size[0], size[1]),
        rms_px=float(rms), rvecs=tuple(r.ravel() for r in rvecs),
        tvecs=tuple(t.ravel() for t in tvecs), used=used,
        rejected=tuple(i for i in range(len(images)) if i not in used))


def board_in_camera(image: np.ndarray, board: Checkerboard, camera_matrix: np.ndarray,
                    distortion: np.ndarray) -> np.ndarray | None:
    """The board's pose in the camera frame (4x4) by PnP on its corners, or None if not seen."""
    corners = find_corners(image, board)
    if corners is None:
        return None
    ok, rvec, tvec = cv2.solvePnP(board.object_points(), corners, camera_matrix, distortion)
    if not ok:
        return None
    return pose_matrix(rvec, tvec)


def pose_matrix(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """A 4x4 rigid transform from OpenCV's Rodrigues vector and translation."""
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float).reshape(3, 1))[0]
    pose[:3, 3] = np.asarray(tvec, float).ravel()
    return pose
