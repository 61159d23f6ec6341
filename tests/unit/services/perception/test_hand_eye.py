"""Eye-in-hand calibration on synthetic poses: a known camera-in-tcp X and a fixed board.

Arm poses are random; each view's board-in-camera is what X and the board imply, with PnP-sized
noise added, so both methods must give back X.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.perception.hand_eye import calibrate_hand_eye, pose_error


def transform(rotvec_deg, xyz_m) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(rotvec_deg, degrees=True).as_matrix()
    pose[:3, 3] = xyz_m
    return pose


# the D435i on the flange: looking along the tool, a few cm off its axis, turned 90 deg about it
CAMERA_IN_TCP = transform((3.0, -2.0, 90.0), (0.035, -0.06, 0.045))
BOARD_IN_BASE = transform((180.0, 0.0, 20.0), (0.9, 0.1, 0.0))


def views(count: int, rng: np.random.Generator, noise: tuple[float, float] = (0.05, 0.0003)):
    """(tcp_in_base, board_in_camera) lists: the tcp about 0.5 m above the board, tilted."""
    tcp, boards = [], []
    for _ in range(count):
        tilt = rng.uniform(-35.0, 35.0, 3)
        xyz = BOARD_IN_BASE[:3, 3] + rng.uniform(-0.15, 0.15, 3) + (0.0, 0.0, 0.5)
        gripper = transform(tuple(tilt), tuple(xyz)) @ transform((180.0, 0.0, 0.0), (0, 0, 0))
        board = np.linalg.inv(CAMERA_IN_TCP) @ np.linalg.inv(gripper) @ BOARD_IN_BASE
        error = transform(tuple(rng.normal(0.0, noise[0], 3)), tuple(rng.normal(0.0, noise[1], 3)))
        tcp.append(gripper)
        boards.append(board @ error)
    return tcp, boards


def errors(got: np.ndarray, true: np.ndarray) -> tuple[float, float]:
    """Rotation (deg) and translation (mm) errors, by scipy rather than the code under test."""
    turn = Rotation.from_matrix(got[:3, :3] @ true[:3, :3].T).magnitude()
    return float(np.degrees(turn)), float(np.linalg.norm(got[:3, 3] - true[:3, 3]) * 1000)


@pytest.fixture(scope="module")
def results():
    return calibrate_hand_eye(*views(15, np.random.default_rng(8)))


@pytest.mark.parametrize("method", ["tsai", "daniilidis"])
def test_both_methods_recover_the_camera_on_the_flange(results, method: str) -> None:
    degrees, mm = errors(results[method].camera_in_tcp, CAMERA_IN_TCP)
    assert degrees < 0.2 and mm < 2.0, (degrees, mm)


@pytest.mark.parametrize("method", ["tsai", "daniilidis"])
def test_the_board_is_found_where_it_stands_and_views_agree(results, method: str) -> None:
    result = results[method]
    degrees, mm = errors(result.board_in_base, BOARD_IN_BASE)
    assert degrees < 0.2 and mm < 2.0, (degrees, mm)
    tcp, boards = views(15, np.random.default_rng(8))
    worst = np.max([errors(g @ result.camera_in_tcp @ b, result.board_in_base)
                    for g, b in zip(tcp, boards, strict=True)], axis=0)
    assert (result.spread_deg, result.spread_mm) == pytest.approx(tuple(worst), rel=1e-4)
    assert result.spread_deg < 0.5 and result.spread_mm < 3.0


def test_a_mislabelled_view_shows_in_the_spread(results) -> None:
    tcp, boards = views(15, np.random.default_rng(8))
    tcp[3], tcp[4] = tcp[4], tcp[3]  # two arm poses paired with each other's images
    for method, result in calibrate_hand_eye(tcp, boards).items():
        assert result.spread_mm > 10 * results[method].spread_mm


def test_pose_error_measures_the_angle_and_the_distance() -> None:
    reference = transform((10.0, 20.0, 30.0), (0.1, 0.2, 0.3))
    moved = reference @ transform((0.0, 0.0, 1.5), (0.0, 0.0, 0.0))
    moved[:3, 3] += (0.003, -0.004, 0.0)
    degrees, mm = pose_error(moved, reference)
    assert degrees == pytest.approx(1.5, abs=1e-6) and mm == pytest.approx(5.0, abs=1e-9)
    assert pose_error(reference, reference) == pytest.approx((0.0, 0.0), abs=1e-5)


def test_bad_input_is_refused() -> None:
    tcp, boards = views(5, np.random.default_rng(1))
    with pytest.raises(ValueError, match="at least 3"):
        calibrate_hand_eye(tcp[:2], boards[:2])
    with pytest.raises(ValueError, match="at least 3"):
        calibrate_hand_eye(tcp, boards[:4])
    mirrored = boards[2] @ np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match=r"board_in_camera\[2\]"):
        calibrate_hand_eye(tcp, [*boards[:2], mirrored, *boards[3:]])
    with pytest.raises(ValueError, match=r"tcp_in_base\[0\]"):
        calibrate_hand_eye([tcp[0][:3], *tcp[1:]], boards)
