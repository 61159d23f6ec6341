"""The calibration procedures a robot runs: where to hold the board, where to drive the arm,
what to solve.

Pure functions over a small `CameraSession` (the board, the arm, the camera and the robot's
kinematics), so the same procedure runs against the simulator over Zenoh (`orchard calibrate`),
a real robot, or a fake in a test. It plans with the nominal figures the fleet knows (the URDF's
mount, the datasheet pinhole); scoring a result against the camera as built is the judge's
(`evaluation/calibration.py`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

import description
from services.perception.camera_calibration import (
    CameraCalibration,
    Checkerboard,
    board_in_camera,
    calibrate_camera,
)
from services.perception.hand_eye import HandEyeResult, calibrate_hand_eye, pose_error


def nominal_camera_in_tcp() -> np.ndarray:
    """The URDF's optical frame in the tcp frame (description.kinematics): imported
    here, so Pinocchio loads when a calibration runs, not with every `orchard` command."""
    from description import kinematics

    return kinematics.nominal_camera_in_tcp()


BOARD = Checkerboard(cols=9, rows=6, square_m=0.025)
CAMERA_VIEWS = 30  # seeds 0-3: 20 left an intrinsic up to 0.33 % off (0.5 % asked), 30 0.24 %
_EDGE_MARGIN_PX = 15
_DEPTH_STEP_M = 0.005


@dataclass(frozen=True)
class Pinhole:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


class CameraSession(Protocol):
    """What a calibration needs of a robot: poses are 4x4, joints joint0..joint5 in rad."""

    nominal: Pinhole  # what the fleet knows of the camera

    def joints(self) -> np.ndarray: ...

    def move_arm(self, joints: np.ndarray) -> np.ndarray:
        """Drive there and stop; returns the joints reached (as joint_states reports them)."""

    def tcp_in_base(self, joints: np.ndarray) -> np.ndarray:
        """Forward kinematics: the tcp in the arm's base frame (link0)."""

    def base_in_map(self) -> np.ndarray:
        """The arm's base frame (link0) in `map`."""

    def place_board(self, board_in_map: np.ndarray, board: Checkerboard) -> None: ...

    def capture(self) -> np.ndarray:
        """An image (H, W, 3)."""


def _board_outline(board: Checkerboard) -> np.ndarray:
    """The pattern's outer edge in the board frame: one square beyond the outer corners."""
    s = board.square_m
    x0, y0, x1, y1 = -s, -s, board.cols * s, board.rows * s
    return np.array([(x0, y0, 0.0), (x1, y0, 0.0), (x1, y1, 0.0), (x0, y1, 0.0)])


def _board_centre(board: Checkerboard) -> np.ndarray:
    return np.array([(board.cols - 1) * board.square_m / 2, (board.rows - 1) * board.square_m / 2,
                     0.0])


def board_in_view(board_in_cam: np.ndarray, board: Checkerboard, camera: Pinhole,
                  margin_px: float = _EDGE_MARGIN_PX) -> bool:
    """Whether the whole pattern projects inside the image (nominal pinhole), facing the camera."""
    points = _board_outline(board) @ board_in_cam[:3, :3].T + board_in_cam[:3, 3]
    if (points[:, 2] <= 0.05).any() or board_in_cam[2, 2] <= 0.2:  # behind, or seen edge-on
        return False
    u = camera.fx * points[:, 0] / points[:, 2] + camera.cx
    v = camera.fy * points[:, 1] / points[:, 2] + camera.cy
    return bool((u >= margin_px).all() and (u <= camera.width - 1 - margin_px).all()
                and (v >= margin_px).all() and (v <= camera.height - 1 - margin_px).all())


def camera_board_poses(count: int, camera: Pinhole, board: Checkerboard = BOARD,
                       distance_m: tuple[float, float] = (0.25, 0.35), max_tilt_deg: float = 50.0,
                       seed: int = 0) -> list[np.ndarray]:
    """Board-in-camera poses for Zhang's method: tilted 40-100 % of `max_tilt_deg` about an
    axis in the board's plane, turned a little about its normal, centred on the middle half of
    the image, each as near as it fits wholly in view within `distance_m` (else dropped).

    The principal point is what planar views pin down worst (a shift of it looks much like
    tangential distortion, or the board turned a little): it takes steep views that fill the
    frame. Views 0.4-0.9 m away centred over a 3x3 grid of the image, as once planned here, left
    it 1-3 % off on some seeds."""
    rng = np.random.default_rng(seed)
    centre = _board_centre(board)
    poses: list[np.ndarray] = []
    for _ in range(50 * count):
        if len(poses) == count:
            break
        u = camera.cx + camera.width * rng.uniform(-0.25, 0.25)
        v = camera.cy + camera.height * rng.uniform(-0.25, 0.25)
        axis_angle = rng.uniform(0, 2 * np.pi)
        tilt = np.radians(rng.uniform(0.4 * max_tilt_deg, max_tilt_deg))
        axis = np.array([np.cos(axis_angle), np.sin(axis_angle), 0.0])
        rotation = (Rotation.from_euler("z", rng.uniform(-15, 15), degrees=True)
                    * Rotation.from_rotvec(axis * tilt)).as_matrix()
        for depth in np.arange(*distance_m, _DEPTH_STEP_M):
            target = np.array([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0])
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rotation, target * depth - rotation @ centre
            if board_in_view(pose, board, camera):
                poses.append(pose)
                break
    if len(poses) < count:
        raise ValueError(f"found only {len(poses)} of {count} board poses in view")
    return poses


def calibrate_camera_session(session: CameraSession, views: int = CAMERA_VIEWS,
                             board: Checkerboard = BOARD, seed: int = 0) -> CameraCalibration:
    """Hold the board at `views` poses before the still camera, capture each, run Zhang's."""
    camera_in_map = (session.base_in_map() @ session.tcp_in_base(session.joints())
                     @ nominal_camera_in_tcp())
    images = []
    for pose in camera_board_poses(views, session.nominal, board, seed=seed):
        session.place_board(camera_in_map @ pose, board)
        images.append(session.capture())
    return calibrate_camera(images, board)


def hand_eye_joints(session: CameraSession, board_in_map: np.ndarray, count: int,
                    board: Checkerboard = BOARD, seed: int = 0,
                    distance_m: tuple[float, float] = (0.4, 0.6), max_tilt_deg: float = 40.0,
                    max_roll_deg: float = 60.0) -> list[np.ndarray]:
    """Arm configurations whose camera (nominal mount) sees the whole fixed board, from
    `distance_m` away and up to `max_tilt_deg` off its normal, turned about the optical axis:
    each solved by least squares on the forward kinematics, within the joint limits.

    AX = XB finds the translation from the motions' rotations: an error in the board's pose
    reaches it divided by about 2 sin(angle / 2), so the views turn as far as the board stays in
    view (30 deg of tilt and of roll, as once here, left up to 0.17 deg and 1.5 mm on seeds 0-3;
    these, 0.07 deg and 0.8 mm)."""
    rng = np.random.default_rng(seed)
    limits = np.array(description.arm_joint_limits())
    base_in_map, in_tcp = session.base_in_map(), nominal_camera_in_tcp()
    board_in_base = np.linalg.inv(base_in_map) @ board_in_map
    start = np.clip(session.joints(), limits[:, 0] + 1e-6, limits[:, 1] - 1e-6)
    found: list[np.ndarray] = []
    for _ in range(20 * count):
        if len(found) == count:
            break
        tilt, azimuth = np.radians(rng.uniform(5, max_tilt_deg)), rng.uniform(0, 2 * np.pi)
        # the camera's optical axis, in the board's frame: along +z (the pattern faces -z)
        axis = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth),
                         np.cos(tilt)])
        look = Rotation.align_vectors([axis], [[0.0, 0.0, 1.0]])[0]
        roll = Rotation.from_euler("z", rng.uniform(-max_roll_deg, max_roll_deg), degrees=True)
        camera_in_board = np.eye(4)
        camera_in_board[:3, :3] = (look * roll).as_matrix()
        camera_in_board[:3, 3] = _board_centre(board) - axis * rng.uniform(*distance_m)
        camera = np.eye(4)
        camera[:3, :3] = board_in_base[:3, :3] @ camera_in_board[:3, :3]
        camera[:3, 3] = board_in_base[:3, :3] @ camera_in_board[:3, 3] + board_in_base[:3, 3]
        want = camera @ np.linalg.inv(in_tcp)
        q = _solve_ik(session, want, start, limits)
        if q is None:
            continue
        seen = np.linalg.inv(session.tcp_in_base(q) @ in_tcp) @ board_in_base
        if board_in_view(seen, board, session.nominal, margin_px=25):
            found.append(q)
    if len(found) < count:
        raise ValueError(f"found only {len(found)} of {count} arm poses that see the board")
    return found


def _solve_ik(session: CameraSession, want: np.ndarray, start: np.ndarray,
              limits: np.ndarray) -> np.ndarray | None:
    def residual(q: np.ndarray) -> np.ndarray:
        got = session.tcp_in_base(q)
        turn = Rotation.from_matrix(want[:3, :3].T @ got[:3, :3]).as_rotvec()
        return np.concatenate([turn * 0.1, got[:3, 3] - want[:3, 3]])

    solution = least_squares(residual, start, bounds=(limits[:, 0], limits[:, 1]), xtol=1e-12,
                             ftol=1e-12, gtol=1e-12)
    degrees, mm = pose_error(session.tcp_in_base(solution.x), want)
    return solution.x if degrees < 0.05 and mm < 0.5 else None


@dataclass(frozen=True)
class HandEyeRun:
    """Each method's mount estimate, from `used` of `views` arm poses whose board was found."""

    results: dict[str, HandEyeResult]
    views: int
    used: int


def calibrate_hand_eye_session(session: CameraSession, views: int = 12,
                               camera_matrix: np.ndarray | None = None,
                               distortion: np.ndarray | None = None,
                               board: Checkerboard = BOARD, board_distance_m: float = 0.5,
                               seed: int = 0) -> HandEyeRun:
    """Fix the board before the camera where the arm is, view it from `views` arm poses, PnP
    each with the given intrinsics (the nominal pinhole without them), solve AX = XB."""
    matrix = session.nominal.matrix if camera_matrix is None else camera_matrix
    distortion = np.zeros(5) if distortion is None else distortion
    start = session.joints()
    camera_in_map = session.base_in_map() @ session.tcp_in_base(start) @ nominal_camera_in_tcp()
    facing = np.eye(4)
    facing[:3, 3] = np.array([0.0, 0.0, board_distance_m]) - _board_centre(board)
    board_in_map = camera_in_map @ facing
    session.place_board(board_in_map, board)
    tcp, boards = [], []
    for q in hand_eye_joints(session, board_in_map, views, board, seed=seed):
        reached = session.move_arm(q)
        seen = board_in_camera(session.capture(), board, matrix, distortion)
        if seen is not None:
            tcp.append(session.tcp_in_base(reached))
            boards.append(seen)
    session.move_arm(start)
    return HandEyeRun(calibrate_hand_eye(tcp, boards), views, len(tcp))
