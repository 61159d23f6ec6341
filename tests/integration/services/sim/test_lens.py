"""The camera as built, rendered: the simulator draws the scene through the true camera (its
mount offset and distortion) and a checkerboard to calibrate it against (the truth itself:
tests/unit/services/sim/test_lens.py)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import description
from schemas.world import Fruit
from services.sim.config import CameraConfig
from services.sim.frames import Transform
from services.sim.simulator import Simulator
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration


def test_the_true_camera_renders_where_opencv_projects_with_the_truth(make_sim) -> None:
    probe = make_sim(one_tree_world(fruits=[]))
    nominal = Transform.from_pose(*probe.robot.link_pose(description.CAMERA_OPTICAL_FRAME))
    true_pose = nominal * probe.camera_truth.mount
    in_camera = np.array([0.35, -0.25, 1.5])  # well off axis, where distortion shows
    radius = 0.05
    sim = make_sim(one_tree_world(fruits=[
        Fruit(id="probe", tree_id="tree1", position=tuple(true_pose.apply(in_camera)),
              radius=radius)]), camera=CameraConfig(depth_noise_per_m2=0.0))
    capture, pose = sim.capture()
    np.testing.assert_allclose(pose.translation, true_pose.translation, atol=1e-9)
    assert 0.001 < np.linalg.norm(pose.translation - nominal.translation) < 0.01
    truth = sim.camera_truth
    near = (capture.depth_m > 0) & (capture.depth_m < 2.0)
    rows, cols = np.nonzero(near)
    expected, _ = cv2.projectPoints(in_camera[None], np.zeros(3), np.zeros(3), truth.matrix,
                                    np.array(truth.distortion))
    u, v = expected.ravel()
    assert cols.mean() == pytest.approx(u, abs=1.0) and rows.mean() == pytest.approx(v, abs=1.0)
    c = sim.config.camera  # the nominal pinhole is several pixels off there
    nominal_u = c.fx * in_camera[0] / in_camera[2] + c.cx
    nominal_v = c.fy * in_camera[1] / in_camera[2] + c.cy
    assert np.hypot(nominal_u - u, nominal_v - v) > 2.0


def _board_before_camera(sim: Simulator, square: float, distance: float) -> Transform:
    camera = Transform.from_pose(*sim.robot.link_pose(description.CAMERA_OPTICAL_FRAME))
    # the board's frame as the camera's (z away from it), its corners centred in the view
    return Transform(camera.apply((-4 * square, -2.5 * square, distance)), camera.rotation)


def test_a_placed_checkerboard_is_found_where_the_truth_projects_it(make_sim) -> None:
    sim = make_sim(one_tree_world(fruits=[]))
    square = 0.025
    board = _board_before_camera(sim, square, 0.6)
    version = sim.scene_version
    sim.place_board(board, 9, 6, square)
    assert sim.scene_version > version
    capture, pose = sim.capture()
    gray = cv2.cvtColor(capture.rgb, cv2.COLOR_RGB2GRAY)
    found, corners = cv2.findChessboardCorners(gray, (9, 6))
    assert found
    corners = cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3))
    points = np.array([(i * square, j * square, 0.0) for j in range(6) for i in range(9)])
    board_in_camera = pose.inverse() * board
    truth = sim.camera_truth
    expected, _ = cv2.projectPoints(points, board_in_camera.rotation.as_rotvec(),
                                    board_in_camera.translation, truth.matrix,
                                    np.array(truth.distortion))
    offsets = corners.reshape(-1, 2) - expected.reshape(-1, 2)
    assert np.linalg.norm(offsets, axis=1).max() < 1.0, offsets
    # a pixel convention off by half a pixel, or TinyRenderer's row offset, would move them all
    # alike and bias the principal point: on average they sit where the truth projects them
    assert np.abs(offsets.mean(axis=0)).max() < 0.1, offsets.mean(axis=0)
    assert sim.remove_board() and not sim.remove_board()
    found, _ = cv2.findChessboardCorners(
        cv2.cvtColor(sim.capture()[0].rgb, cv2.COLOR_RGB2GRAY), (9, 6))
    assert not found
