"""Batched forward kinematics and Jacobians of the Indy7, in the arm base frame (link0).

The joint origins, limits and the tool offset come from the Pinocchio model of the URDF; here they
are applied to many configurations at once with numpy (Pinocchio's own FK is one configuration per
call). Every arm joint of this URDF turns about its local z axis; a URDF with other axes is refused
rather than silently mis-modelled.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from description import ARM_BASE_FRAME, TOOL_FRAME, URDF_PATH
from schemas.sim import ARM_JOINTS


@dataclass(frozen=True)
class ArmFrames:
    """Joint frames of a batch of N configurations in link0, component-major (last axis is N).

    Component-major arrays keep every arithmetic step a long contiguous numpy operation, which is
    what makes the batched kinematics fast. `joint_axis[i]` / `joint_origin[i]` are joint i's axis
    and origin; `tool_rotation[:, c]` is column c of the tcp rotation, `tool_position` its origin.
    """

    joint_axis: np.ndarray  # (6, 3, N)
    joint_origin: np.ndarray  # (6, 3, N)
    tool_rotation: np.ndarray  # (3, 3, N)
    tool_position: np.ndarray  # (3, N)

    @property
    def approach(self) -> np.ndarray:
        """The tool's approach axis (tcp z), (3, N)."""
        return self.tool_rotation[:, 2]


class ArmKinematics:
    """The six revolute joints link0 -> tcp, evaluated for (N, 6) joint arrays."""

    def __init__(self, urdf_path: Path = URDF_PATH) -> None:
        self.urdf_path = Path(urdf_path)
        self.model = pin.buildModelFromUrdf(str(self.urdf_path))
        self._check_joints()
        base = self.model.frames[self.model.getFrameId(ARM_BASE_FRAME)].placement
        placements = [self.model.jointPlacements[i] for i in range(1, 7)]
        placements[0] = base.inverse() * placements[0]
        tool = self.model.frames[self.model.getFrameId(TOOL_FRAME)]
        if tool.parentJoint != 6:
            raise ValueError(f"{TOOL_FRAME} must hang from joint5 in {self.urdf_path.name}")
        self.tool_rotation = np.array(tool.placement.rotation)
        self.tool_translation = np.array(tool.placement.translation)
        # Transposed 4x4 placements: `placement_t @ frame` right-multiplies every row of a
        # (3, 4, N) [rotation | origin] frame stack in one BLAS call.
        self.joint_placements_t = np.array([p.homogeneous.T for p in placements])  # (6, 4, 4)
        self.tool_placement_t = np.array(tool.placement.homogeneous.T)
        self.base_in_root = base
        self._check_roll_axis()
        self.lower = np.array(self.model.lowerPositionLimit)
        self.upper = np.array(self.model.upperPositionLimit)

    def _check_joints(self) -> None:
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if names != list(ARM_JOINTS):
            raise ValueError(f"{self.urdf_path.name}: expected joints {ARM_JOINTS}, got {names}")
        kinds = {self.model.joints[i].shortname() for i in range(1, self.model.njoints)}
        if kinds != {"JointModelRZ"}:
            raise ValueError(f"{self.urdf_path.name}: arm joints must turn about z, got {kinds}")

    def within_limits(self, q: np.ndarray) -> np.ndarray:
        return np.all((q >= self.lower) & (q <= self.upper), axis=-1)

    def _check_roll_axis(self) -> None:
        """The tcp must lie on joint5's axis with its z along it (what makes roll free: ik)."""
        on_axis = np.allclose(self.tool_translation[:2], 0.0, atol=1e-9)
        along = np.allclose(self.tool_rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-9)
        if not (on_axis and along):
            raise ValueError(f"{self.urdf_path.name}: {TOOL_FRAME} is not on joint5's axis")

    def chain(self, q: np.ndarray, turn_last: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """FK of the six joints: axes (6, 3, N), origins (6, 3, N) and the last frame as
        [rotation | origin] (3, 4, N), batch last so every step is one long numpy operation.
        With turn_last False the last frame leaves joint5 out (tcp position and axis do not
        depend on it)."""
        axes, origins = np.empty((6, 3, len(q))), np.empty((6, 3, len(q)))
        frame = np.repeat(self.joint_placements_t[0].T[:3, :, None], len(q), axis=2)
        for i in range(6):
            if i:
                frame = np.matmul(self.joint_placements_t[i], frame)
            axes[i], origins[i] = frame[:, 2], frame[:, 3]
            if i < 5 or turn_last:
                _turn_about_z(frame, np.cos(q[:, i]), np.sin(q[:, i]))
        return axes, origins, frame

    def position_axis(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(axes, origins, tcp position (3, N)) as in `chain`; the approach axis is axes[5].
        joint5 is not evaluated."""
        axes, origins, _ = self.chain(q, turn_last=False)
        return axes, origins, origins[5] + self.tool_translation[2] * axes[5]

    def frames(self, q: np.ndarray) -> ArmFrames:
        """Forward kinematics of (N, 6) configurations."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        axes, origins, frame = self.chain(q)
        tool = np.matmul(self.tool_placement_t, frame)
        return ArmFrames(axes, origins, np.ascontiguousarray(tool[:, :3]), tool[:, 3].copy())

    def tool_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(positions (N, 3), rotations (N, 3, 3)) of the tcp in link0."""
        frames = self.frames(q)
        return frames.tool_position.T, frames.tool_rotation.transpose(2, 0, 1)


def _turn_about_z(frame: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> None:
    """Right-multiply (3, 4, N) frames by Rz(angle), in place: only the x and y columns move."""
    x, y = frame[:, 0], frame[:, 1]
    sin_x = sin * x
    x *= cos
    x += sin * y
    y *= cos
    y -= sin_x


def translational_jacobian(frames: ArmFrames) -> np.ndarray:
    """d(tcp position)/dq, (3, 6, N): column i is axis_i x (tcp - origin_i)."""
    lever = frames.tool_position[None] - frames.joint_origin
    return np.cross(frames.joint_axis, lever, axis=1).transpose(1, 0, 2)


def approach_jacobian(frames: ArmFrames) -> np.ndarray:
    """d(approach axis)/dq, (3, 6, N): column i is axis_i x approach."""
    return np.cross(frames.joint_axis, frames.approach[None], axis=1).transpose(1, 0, 2)


def rotation_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between (N, 3, 3) rotation matrices a and b."""
    trace = np.einsum("nij,nij->n", a, b)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices -> (N, 4) unit quaternions (x, y, z, w)."""
    return Rotation.from_matrix(rotation).as_quat()


def rotation_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(quaternion).as_matrix()


@cache
def arm_kinematics(urdf_path: Path = URDF_PATH) -> ArmKinematics:
    """The kinematics of a URDF, built once per process."""
    return ArmKinematics(urdf_path)
