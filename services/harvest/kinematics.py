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
        self.fixed_rotation = np.array([p.rotation for p in placements])  # (6, 3, 3)
        self.fixed_translation = np.array([p.translation for p in placements])  # (6, 3)
        tool = self.model.frames[self.model.getFrameId(TOOL_FRAME)]
        if tool.parentJoint != 6:
            raise ValueError(f"{TOOL_FRAME} must hang from joint5 in {self.urdf_path.name}")
        self.tool_rotation = np.array(tool.placement.rotation)
        self.tool_translation = np.array(tool.placement.translation)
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

    def chain(self, q: np.ndarray, turn_last: bool = True) -> tuple[list, list, list]:
        """Component-wise FK of the six joints: (axes, origins, rotation of the last frame),
        each axis/origin a list of 3 (N,) arrays, the rotation 3 rows of 3. Entries the URDF
        makes exactly 0 or +-1 stay Python floats and cost nothing. With turn_last False the
        last rotation leaves joint5 out (the tcp position and axis do not depend on it)."""
        rotation: list[list] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        origin: list = [0.0, 0.0, 0.0]
        axes, origins = [], []
        for i in range(6):
            t, fixed = self.fixed_translation[i], self.fixed_rotation[i]
            origin = [_combine([(1.0, origin[r])] + [(t[k], rotation[r][k]) for k in range(3)])
                      for r in range(3)]
            turned = [[_combine([(fixed[k, c], rotation[r][k]) for k in range(3)])
                       for c in range(3)] for r in range(3)]
            axes.append([turned[r][2] for r in range(3)])
            origins.append(origin)
            if i < 5 or turn_last:
                c, s = np.cos(q[:, i]), np.sin(q[:, i])
                turned = [[c * turned[r][0] + s * turned[r][1],
                           c * turned[r][1] - s * turned[r][0], turned[r][2]] for r in range(3)]
            rotation = turned
        return axes, origins, rotation

    def position_axis(self, q: np.ndarray) -> tuple[list, list, list]:
        """(axes, origins, tcp position) in components as in `chain`; the approach axis is
        axes[5]. joint5 is not evaluated."""
        axes, origins, _ = self.chain(q, turn_last=False)
        offset = self.tool_translation[2]
        tool = [origins[5][r] + offset * axes[5][r] for r in range(3)]
        return axes, origins, tool

    def frames(self, q: np.ndarray) -> ArmFrames:
        """Forward kinematics of (N, 6) configurations."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        axes, origins, rotation = self.chain(q)
        tool_rotation = [[_combine([(self.tool_rotation[k, c], rotation[r][k]) for k in range(3)])
                          for c in range(3)] for r in range(3)]
        tool_position = [_combine([(1.0, origins[5][r])]
                                  + [(self.tool_translation[k], rotation[r][k]) for k in range(3)])
                         for r in range(3)]
        return ArmFrames(_array(axes, n), _array(origins, n), _array(tool_rotation, n),
                         _array(tool_position, n))

    def tool_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(positions (N, 3), rotations (N, 3, 3)) of the tcp in link0."""
        frames = self.frames(q)
        return frames.tool_position.T, frames.tool_rotation.transpose(2, 0, 1)


def _combine(terms: list) -> float | np.ndarray:
    """sum(coefficient * value), skipping zero terms and multiplications by +-1."""
    total: float | np.ndarray = 0.0
    for coefficient, value in terms:
        if abs(coefficient) < 1e-12 or (isinstance(value, float) and value == 0.0):
            continue
        if abs(coefficient - 1.0) < 1e-12:
            term = value
        elif abs(coefficient + 1.0) < 1e-12:
            term = -value
        else:
            term = coefficient * value
        total = term if isinstance(total, float) and total == 0.0 else total + term
    return total


def _array(nested: list, n: int) -> np.ndarray:
    """Nested lists of (N,) arrays and float constants -> one array, components first."""
    if isinstance(nested, list):
        return np.stack([_array(item, n) for item in nested])
    return np.broadcast_to(nested, (n,)).astype(float)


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
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotation).as_quat()


def rotation_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(quaternion).as_matrix()


@cache
def arm_kinematics(urdf_path: Path = URDF_PATH) -> ArmKinematics:
    """The kinematics of a URDF, built once per process."""
    return ArmKinematics(urdf_path)
