"""Zhang calibration on rendered checkerboard views from a camera whose model we chose.

Each view is drawn independently of the code under test: the board's squares are projected with
`cv2.projectPoints` through the true camera (edges sampled finely so distortion bends them),
filled at 4x resolution, averaged down, blurred and given sensor noise.
"""

from __future__ import annotations

from itertools import pairwise

import cv2
import numpy as np
import pytest

from services.perception.camera_calibration import (
    Checkerboard,
    board_in_camera,
    calibrate_camera,
    find_corners,
    pose_matrix,
)

BOARD = Checkerboard(cols=9, rows=6, square_m=0.03)
SIZE = (640, 480)
# D435i colour at 640x480 (docs/ROBOT.md), with more distortion than it has so that it shows
TRUE_K = np.array([[610.0, 0.0, 318.0], [0.0, 607.0, 239.0], [0.0, 0.0, 1.0]])
TRUE_DIST = np.array([0.11, -0.24, 0.0012, -0.0008, 0.0])
SCALE = 4
EDGE_SAMPLES = 16


def _outline(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """A rectangle in the board frame, corners in squares, its edges finely sampled, (N, 3)."""
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]) * BOARD.square_m
    t = np.linspace(0.0, 1.0, EDGE_SAMPLES, endpoint=False)[:, None]
    outline = np.vstack([a + t * (b - a) for a, b in pairwise(corners)])
    return np.hstack([outline, np.zeros((len(outline), 1))])


def _margin_outline(margin: float) -> np.ndarray:
    """The white board's outline, `margin` squares beyond the outer squares."""
    return _outline(-1.0 - margin, -1.0 - margin, BOARD.cols + margin, BOARD.rows + margin)


def _project(points: np.ndarray, rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    pixels, _ = cv2.projectPoints(points, rvec, tvec, TRUE_K, TRUE_DIST)
    return pixels.reshape(-1, 2)


def render(rvec: np.ndarray, tvec: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A grey image of the board in pose (rvec, tvec): white margin, black squares, noise."""
    big = np.full((SIZE[1] * SCALE, SIZE[0] * SCALE), 90, np.uint8)
    shift = 4

    def fill(outline: np.ndarray, value: int) -> None:
        pixels = (_project(outline, rvec, tvec) + 0.5) * SCALE - 0.5
        polygon = np.round(pixels * (1 << shift)).astype(np.int32)
        cv2.fillPoly(big, [polygon], value, lineType=cv2.LINE_8, shift=shift)

    margin = 1.6
    fill(_margin_outline(margin), 235)
    for i in range(-1, BOARD.cols):
        for j in range(-1, BOARD.rows):
            if (i + j) % 2 == 0:  # square (-1, -1), outside the origin corner, is black
                fill(_outline(i, j, i + 1, j + 1), 25)
    small = cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA).astype(float)
    small = cv2.GaussianBlur(small, (0, 0), 0.6) + rng.normal(0.0, 2.0, small.shape)
    return np.clip(np.round(small), 0, 255).astype(np.uint8)


def _view_poses(count: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses, tilted up to 40 degrees, 0.35-0.65 m away, whole board in the image."""
    centre = np.array([BOARD.cols - 1, BOARD.rows - 1, 0.0]) * BOARD.square_m / 2
    outline = _margin_outline(0.8)
    poses: list[tuple[np.ndarray, np.ndarray]] = []
    while len(poses) < count:
        axis = rng.normal(size=3)
        axis[2] *= 0.3
        tilt = np.radians(rng.uniform(10.0, 40.0)) * axis / np.linalg.norm(axis)
        spin = np.array([0.0, 0.0, rng.uniform(-0.4, 0.4)])
        rotation = cv2.Rodrigues(tilt)[0] @ cv2.Rodrigues(spin)[0]
        offset = np.array([rng.uniform(-0.08, 0.08), rng.uniform(-0.06, 0.06),
                           rng.uniform(0.35, 0.65)])
        tvec = offset - rotation @ centre
        rvec = cv2.Rodrigues(rotation)[0].ravel()
        pixels = _project(outline, rvec, tvec)
        if (pixels.min(axis=0) > 5).all() and (pixels.max(axis=0) < np.array(SIZE) - 5).all():
            poses.append((rvec, tvec))
    return poses


@pytest.fixture(scope="module")
def views() -> tuple[list[np.ndarray], list[tuple[np.ndarray, np.ndarray]]]:
    rng = np.random.default_rng(8)
    poses = _view_poses(14, rng)
    images = [render(rvec, tvec, rng) for rvec, tvec in poses]
    return images, poses


@pytest.fixture(scope="module")
def calibration(views):
    images, _ = views
    blank = np.full((SIZE[1], SIZE[0]), 128, np.uint8)
    colour = cv2.cvtColor(images[0], cv2.COLOR_GRAY2BGR)
    return calibrate_camera([*images[1:5], blank, colour, *images[5:]], BOARD)


def test_corners_are_found_where_the_true_camera_projects_them(views) -> None:
    images, poses = views
    misses = []
    for image, (rvec, tvec) in zip(images, poses, strict=True):
        corners = find_corners(image, BOARD)
        assert corners is not None
        misses.append(corners.reshape(-1, 2) - _project(BOARD.object_points(), rvec, tvec))
        assert np.abs(misses[-1]).max() < 0.3
    # the detector's own corners are about 0.13 px RMS off here, refined ones 0.06 (0.09 with
    # the fixed 11 px window of before)
    assert np.sqrt(np.mean(np.sum(np.vstack(misses) ** 2, axis=1))) < 0.08


def test_intrinsics_are_recovered_within_half_a_percent(calibration) -> None:
    k = calibration.camera_matrix
    for got, true in [(k[0, 0], 610.0), (k[1, 1], 607.0), (k[0, 2], 318.0), (k[1, 2], 239.0)]:
        assert abs(got - true) / true < 0.005, (got, true)
    assert calibration.rms_px < 0.35
    assert calibration.image_size == SIZE


def test_distortion_is_recovered(views, calibration) -> None:
    k1, k2, p1, p2, _ = calibration.distortion
    assert abs(k1 - TRUE_DIST[0]) < 0.02 and abs(k2 - TRUE_DIST[1]) < 0.1
    assert abs(p1 - TRUE_DIST[2]) < 0.001 and abs(p2 - TRUE_DIST[3]) < 0.001
    # the distortion as a whole (k2 and k3 trade off), apart from the camera matrix: on the rays
    # of every pixel where the board's corners were seen it moves them alike, within 0.3 px at
    # fx; beyond them the fit is an extrapolation
    seen = np.vstack([_project(BOARD.object_points(), *pose) for pose in views[1]])
    rays = cv2.undistortPoints(seen.reshape(-1, 1, 2), TRUE_K, TRUE_DIST).reshape(-1, 2)
    rays3 = np.hstack([rays, np.ones((len(rays), 1))])
    moved = [cv2.projectPoints(rays3, np.zeros(3), np.zeros(3), np.eye(3), d)[0].reshape(-1, 2)
             for d in (TRUE_DIST, calibration.distortion)]
    assert np.abs(moved[1] - moved[0]).max() * TRUE_K[0, 0] < 0.3


def test_views_without_the_board_are_rejected_and_colour_images_used(calibration) -> None:
    assert calibration.rejected == (4,)
    assert calibration.used == (0, 1, 2, 3, *range(5, 15))
    assert len(calibration.rvecs) == len(calibration.tvecs) == 14


def test_board_poses_are_the_true_ones(views, calibration) -> None:
    images, poses = views
    order = [*range(1, 5), 0, *range(5, 14)]  # the images as given to calibrate_camera
    for k, view in enumerate(order):
        true = pose_matrix(*poses[view])
        for got in (pose_matrix(calibration.rvecs[k], calibration.tvecs[k]),
                    board_in_camera(images[view], BOARD, TRUE_K, TRUE_DIST)):
            assert got is not None
            cos = (np.trace(got[:3, :3].T @ true[:3, :3]) - 1) / 2
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 0.5
            assert np.linalg.norm(got[:3, 3] - true[:3, 3]) < 0.004


def test_a_board_turned_half_round_keeps_its_origin(views) -> None:
    # the same view with the image turned 180 degrees: the corners' order must turn with it
    images, poses = views
    turned = cv2.rotate(images[0], cv2.ROTATE_180)
    corners = find_corners(turned, BOARD)
    assert corners is not None
    truth = np.array(SIZE) - 1 - _project(BOARD.object_points(), *poses[0])
    assert np.abs(corners.reshape(-1, 2) - truth).max() < 0.3


def test_too_few_views_or_mixed_sizes_are_refused(views) -> None:
    images, _ = views
    with pytest.raises(ValueError, match="at least 3"):
        calibrate_camera(images[:2], BOARD)
    with pytest.raises(ValueError, match="one size"):
        calibrate_camera([images[0], images[1][:, :600]], BOARD)
