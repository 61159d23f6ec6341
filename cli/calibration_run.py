"""What `orchard calibrate camera|hand-eye` runs (cli/calibrate.py): calibrate the wrist camera
against the simulator alone.

Offline and quick: no fleet. A simulator runs in this process on a private Zenoh router on a
free loopback port, without the fleet's credentials or access control (nothing else is on that
router, and it listens on loopback only); the procedure
(`services/perception/calibration_procedure.py`) drives it over Zenoh as the fleet would: the
board queryable, camera captures, the arm action, joint_states. The judge
(`evaluation/calibration.py`) reads the camera as built, only to score the result.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from rich.console import Console

import description
from cli.display import emit
from cli.errors import FleetError, InputError
from evaluation.calibration import CameraReport, CameraTruthWatch, HandEyeReport, Truth
from fabric.action import ActionClient
from fabric.config import ROUTER_CONFIG, free_endpoint, zenoh_config
from fabric.node import Node
from fabric.transport import ZenohTransport
from schemas.action import GoalStatus
from schemas.geometry import Pose, Pose2D, Quaternion, Vector3
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    CalibrationBoardRequest,
    CalibrationBoardResponse,
    CameraFrame,
    CameraRequest,
    JointState,
    Odometry,
    TrajectoryPoint,
)
from schemas.world import Bounds, Canopy, Tree, Trunk, World
from services.perception.calibration_procedure import (
    CAMERA_VIEWS,
    Pinhole,
    calibrate_camera_session,
    calibrate_hand_eye_session,
)
from services.perception.camera_calibration import Checkerboard
from services.perception.camera_info import CameraInfo, read_camera_info, write_camera_info
from services.perception.mount_file import write_mount

ROBOT = "calibration"
CAMERA_NAME = "camera_color"


# --- handlers
def camera(args: argparse.Namespace, console: Console) -> int:
    started, views = time.monotonic(), args.views or CAMERA_VIEWS
    with console.status("simulator starting"), offline_sim(args.seed) as session:
        truth = CameraTruthWatch(session.node)
        ready = time.monotonic() - started
        console.print(f"simulator up in {ready:.1f} s; {views} board poses")
        calibration = calibrate_camera_session(session, views, seed=args.seed)
        report = CameraReport(calibration, _truth(truth), views)
    write_camera_info(args.out, CameraInfo.from_calibration(report.calibration, CAMERA_NAME))
    summary = {**report.summary(), "out": str(args.out), "sim_startup_seconds": round(ready, 2),
               "wall_seconds": round(time.monotonic() - started, 2)}
    errors = report.relative_errors()
    emit(args, console, summary,
         f"RMS {report.calibration.rms_px:.3f} px; fx {summary['fx']:.2f} fy {summary['fy']:.2f}"
         f" cx {summary['cx']:.2f} cy {summary['cy']:.2f}; vs truth "
         + " ".join(f"{k} {v * 100:+.3f}%" for k, v in errors.items())
         + f"; wrote {args.out} in {summary['wall_seconds']:.1f} s")
    return 0


def hand_eye(args: argparse.Namespace, console: Console) -> int:
    matrix = distortion = None
    if args.camera_info is not None:
        try:
            info = read_camera_info(args.camera_info)
        except (OSError, ValueError) as exc:
            raise InputError(f"--camera-info {args.camera_info}: {exc}") from exc
        matrix, distortion = info.camera_matrix, info.distortion
    started = time.monotonic()
    camera = None
    with console.status("simulator starting"), offline_sim(args.seed) as session:
        truth = CameraTruthWatch(session.node)
        ready = time.monotonic() - started
        console.print(f"simulator up in {ready:.1f} s")
        if matrix is None:
            # with the datasheet's pinhole the mount comes out 0.3-0.8 deg and 4-12 mm off
            # (seeds 0-3): the intrinsics come first, from the same camera
            views = args.camera_views or CAMERA_VIEWS
            console.print(f"intrinsics first: {views} board poses")
            calibration = calibrate_camera_session(session, views, seed=args.seed)
            camera = CameraReport(calibration, _truth(truth), views)
            matrix, distortion = calibration.camera_matrix, calibration.distortion
        console.print(f"{args.views} arm poses")
        run = calibrate_hand_eye_session(session, args.views, matrix, distortion,
                                         seed=args.seed)
        report = HandEyeReport.of(run, _truth(truth))
    summary = report.summary()
    if args.method is not None:
        summary["methods"] = {args.method: summary["methods"][args.method]}
    write_mount(args.out, {name: result.camera_in_tcp for name, result in report.results.items()
                           if args.method in (None, name)}, report.views, report.used,
                description.TOOL_FRAME, description.CAMERA_OPTICAL_FRAME)
    summary.update(out=str(args.out), intrinsics="camera_info" if camera is None
                   else "calibrated", sim_startup_seconds=round(ready, 2),
                   wall_seconds=round(time.monotonic() - started, 2))
    if camera is not None:
        summary["camera"] = {key: camera.summary()[key] for key in (
            "views", "used", "reprojection_error_px", "relative_error")}
    emit(args, console, summary,
         "; ".join(f"{name}: {m['rotation_error_deg']:.3f} deg, "
                   f"{m['translation_error_mm']:.2f} mm from the true mount"
                   for name, m in summary["methods"].items())
         + f" ({report.used}/{report.views} views); wrote {args.out} in "
           f"{summary['wall_seconds']:.1f} s")
    return 0


def _truth(watch: CameraTruthWatch, timeout_s: float = 20.0) -> Truth:
    try:
        return watch.latest(timeout_s)
    except TimeoutError as exc:
        raise FleetError(f"no camera truth within {timeout_s:.0f} s: the result cannot be "
                         "scored") from exc


# --- the simulator session
def calibration_world() -> World:
    """An open field: the robot at the origin facing +x, one tree well behind it."""
    tree = Tree(id="tree1", trunk=Trunk(position=(-4.0, 0.0), radius=0.1, height=2.0),
                canopy=Canopy(center=(-4.0, 0.0, 1.6), radii=(0.6, 0.6, 0.5)),
                branches=[], foliage=[], nominal_stop=Pose2D(x=-4.0, y=-1.2, yaw=0.0))
    return World(name="calibration", seed=0,
                 bounds=Bounds(x_min=-6.0, x_max=6.0, y_min=-4.0, y_max=4.0),
                 robot_start=Pose2D(x=0.0, y=0.0, yaw=0.0), trees=[tree])


class SimSession:
    """`CameraSession` over Zenoh: the board queryable, captures, the arm action, joint_states."""

    def __init__(self, node: Node, nominal: Pinhole, timeout_s: float = 20.0) -> None:
        from services.harvest.arm.kinematics import arm_kinematics  # Pinocchio: only here

        self.node, self.nominal, self._timeout = node, nominal, timeout_s
        self._kinematics = arm_kinematics()
        self._lock = threading.Condition()
        self._joints: JointState | None = None
        self._base: Odometry | None = None
        keys = node.keys
        node.subscribe(keys.joint_states, JointState, self._on("_joints"))
        # no localiser runs here: the base starts at the map's origin (calibration_world) and
        # never drives, so its odometry, which starts there, is its pose in map
        node.subscribe(keys.odom, Odometry, self._on("_base"))
        self._arm = ActionClient(node, keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                                 ArmTrajectoryResult)
        mount = description.urdf_joints()["arm_mount"]
        self._link0_in_base = np.eye(4)
        self._link0_in_base[:3, 3] = mount.xyz
        self._wait(lambda: self._joints is not None and self._base is not None)

    def _on(self, name: str):
        def store(message) -> None:
            with self._lock:
                setattr(self, name, message)
                self._lock.notify_all()
        return store

    def _wait(self, ready, what: str = "the simulator's state"):
        deadline = time.monotonic() + self._timeout
        with self._lock:
            while not (value := ready()):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise FleetError(f"no {what} within {self._timeout:.0f} s")
                self._lock.wait(left)
            return value

    def joints(self) -> np.ndarray:
        with self._lock:
            assert self._joints is not None
            return np.array(self._joints.position)

    def move_arm(self, joints: np.ndarray) -> np.ndarray:
        goal = ArmTrajectoryGoal(points=[TrajectoryPoint(positions=[float(q) for q in joints])])
        done = self._arm.send_goal(goal, timeout=self._timeout).result(timeout=self._timeout)
        result = done.result
        if done.status is not GoalStatus.SUCCEEDED or result is None or not result.reached:
            raise FleetError(f"the arm did not reach {np.round(joints, 3).tolist()}: "
                             f"{done.status.value} {done.reason}")
        # the joint_states published after the motion ended
        end = result.positions
        state = self._wait(lambda: self._joints if self._joints is not None and np.allclose(
            self._joints.position, end, atol=1e-9) else None, "joint_states at the goal")
        return np.array(state.position)

    def tcp_in_base(self, joints: np.ndarray) -> np.ndarray:
        positions, rotations = self._kinematics.tool_pose(np.asarray(joints, float)[None])
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotations[0], positions[0]
        return pose

    def base_in_map(self) -> np.ndarray:
        with self._lock:
            assert self._base is not None
            pose = self._base.pose
        base = np.eye(4)
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        base[:2, :2] = [[c, -s], [s, c]]
        base[:3, 3] = (pose.x, pose.y, description.BASE_LINK_HEIGHT)
        return base @ self._link0_in_base

    def place_board(self, board_in_map: np.ndarray, board: Checkerboard) -> None:
        from scipy.spatial.transform import Rotation

        x, y, z = (float(v) for v in board_in_map[:3, 3])
        qx, qy, qz, qw = (float(v) for v in Rotation.from_matrix(board_in_map[:3, :3]).as_quat())
        request = CalibrationBoardRequest(
            pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz,
                                                                              w=qw)),
            columns=board.cols, rows=board.rows, square_m=board.square_m)
        response = self.node.request(self.node.keys.calibration_board, request,
                                      CalibrationBoardResponse, timeout=self._timeout)
        if not response.placed:
            raise FleetError(f"the board was not placed: {response.reason}")

    def capture(self) -> np.ndarray:
        from schemas.images import decode_jpeg

        frame = self.node.request(self.node.keys.camera_capture,
                                   CameraRequest(include_depth=False), CameraFrame,
                                   timeout=self._timeout)
        return decode_jpeg(frame.color_jpeg)


@contextmanager
def offline_sim(seed: int = 0, real_time_factor: float = 10.0) -> Iterator[SimSession]:
    """A simulator on a private loopback router, in this process, and a session on it."""
    from services.sim.config import CameraConfig, SimConfig
    from services.sim.node import SimService

    endpoint = free_endpoint()
    opened: list = []
    with tempfile.TemporaryDirectory(prefix="orchard-calibrate-") as tmp:
        world = Path(tmp) / "world.json"
        world.write_text(calibration_world().model_dump_json())
        config = SimConfig(world=str(world), real_time_factor=real_time_factor, seed=seed,
                           state_file=None,  # captures unlimited: this session is the only asker
                           camera=CameraConfig(frame_interval_s=0.0, max_render_share=1.0))
        router = ZenohTransport(zenoh_config(ROUTER_CONFIG, listen=[endpoint]))
        thread = None
        try:
            for name in ("sim", "cli"):
                transport = ZenohTransport(zenoh_config(connect=[endpoint]))
                opened.append((Node(name, ROBOT, transport), transport))
            sim_node, client = opened[0][0], opened[1][0]
            thread = threading.Thread(target=SimService(sim_node, config).run, name="sim-run",
                                      daemon=True)
            thread.start()
            c = config.camera
            yield SimSession(client, Pinhole(c.width, c.height, c.fx, c.fy, c.cx, c.cy))
        finally:
            if opened:
                opened[0][0].shutdown.set()
            if thread is not None:
                thread.join(10)
            for node, transport in reversed(opened):
                node.close()
                transport.close()
            router.close()
