"""Hand-eye calibration, eye-in-hand: where the camera sits on the flange (tcp -> camera).

A fruit seen by the wrist camera is reached through tcp-in-base, camera-in-tcp and
fruit-in-camera; an error in camera-in-tcp moves every grasp by the same amount. It is solved
from views of a fixed board from several arm poses (AX = XB) by two methods that err
differently, Tsai's (rotation first, then translation) and Daniilidis's (both at once, dual
quaternions), so that their disagreement and the board's spread flag a bad data set.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

METHODS = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}
_MIN_POSES = 3


@dataclass(frozen=True)
class HandEyeResult:
    """One method's camera-in-tcp, and the fixed board in the base frame it implies.

    Were the data exact, every view would put the board at the same place in the base frame;
    `spread_deg` and `spread_mm` are the largest departure of one view's board from their mean.
    """

    method: str
    camera_in_tcp: np.ndarray  # 4x4
    board_in_base: np.ndarray  # 4x4, the views' mean
    spread_deg: float
    spread_mm: float


def _checked(poses: Sequence[np.ndarray], name: str) -> list[np.ndarray]:
    checked = [np.asarray(pose, float) for pose in poses]
    for i, pose in enumerate(checked):
        rotation = pose[:3, :3] if pose.shape == (4, 4) else None
        if (rotation is None or not np.allclose(pose[3], [0, 0, 0, 1])
                or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6)
                or np.linalg.det(rotation) < 0):
            raise ValueError(f"{name}[{i}] is not a 4x4 rigid transform")
    return checked


def calibrate_hand_eye(tcp_in_base: Sequence[np.ndarray],
                       board_in_camera: Sequence[np.ndarray]) -> dict[str, HandEyeResult]:
    """Camera-in-tcp by each of `METHODS`, from paired tcp-in-base and board-in-camera poses."""
    grippers = _checked(tcp_in_base, "tcp_in_base")
    boards = _checked(board_in_camera, "board_in_camera")
    if len(grippers) != len(boards) or len(grippers) < _MIN_POSES:
        raise ValueError(f"need at least {_MIN_POSES} pose pairs, got {len(grippers)} tcp and "
                         f"{len(boards)} board poses")
    results = {}
    for method, flag in METHODS.items():
        rotation, translation = cv2.calibrateHandEye(
            [g[:3, :3] for g in grippers], [g[:3, 3] for g in grippers],
            [b[:3, :3] for b in boards], [b[:3, 3] for b in boards], method=flag)
        camera_in_tcp = np.eye(4)
        camera_in_tcp[:3, :3], camera_in_tcp[:3, 3] = rotation, translation.ravel()
        in_base = [g @ camera_in_tcp @ b for g, b in zip(grippers, boards, strict=True)]
        mean = _mean_pose(in_base)
        errors = [pose_error(pose, mean) for pose in in_base]
        results[method] = HandEyeResult(method, camera_in_tcp, mean,
                                        spread_deg=max(e[0] for e in errors),
                                        spread_mm=max(e[1] for e in errors))
    return results


def _mean_pose(poses: Sequence[np.ndarray]) -> np.ndarray:
    """Mean translation, and the rotation nearest the mean rotation matrix (chordal mean)."""
    u, _, vt = np.linalg.svd(sum(pose[:3, :3] for pose in poses))
    mean = np.eye(4)
    mean[:3, :3] = u @ vt
    mean[:3, 3] = np.mean([pose[:3, 3] for pose in poses], axis=0)
    return mean


def pose_error(estimate: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """(rotation error in degrees, translation error in mm) of one 4x4 transform against another."""
    relative = estimate[:3, :3].T @ reference[:3, :3]
    cos = np.clip((np.trace(relative) - 1.0) / 2.0, -1.0, 1.0)
    distance = np.linalg.norm(estimate[:3, 3] - reference[:3, 3])
    return float(np.degrees(np.arccos(cos))), float(distance * 1000.0)
