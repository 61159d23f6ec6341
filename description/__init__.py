"""The robot description: one URDF (Husky base + Indy7 arm + D435i + lidar) and its key figures.

The URDF is the single source of the kinematics; the simulator loads it, and Pinocchio reads the
same file for the reachability map. The figures here are the Husky's published limits
(../shared/ROBOT.md) that no URDF field carries.
"""

from __future__ import annotations

from pathlib import Path

URDF_PATH = Path(__file__).resolve().parent / "indy7_husky.urdf"

BASE_FRAME = "base_link"
ARM_BASE_FRAME = "link0"
TOOL_FRAME = "tcp"
CAMERA_OPTICAL_FRAME = "camera_color_optical_frame"
LIDAR_FRAME = "laser"

# Husky A200 (ROBOT.md)
FOOTPRINT_LENGTH = 0.9874
FOOTPRINT_WIDTH = 0.5709
BASE_LINK_HEIGHT = 0.132
WHEEL_RADIUS = 0.1651
EFFECTIVE_TRACK = 0.555
MAX_LINEAR_SPEED = 1.0
MAX_LINEAR_ACCEL = 3.0
MAX_ANGULAR_SPEED = 2.0
MAX_ANGULAR_ACCEL = 6.0

# Where link0 sits in base_link: on the top plate, 0.39 m forward, 0.38 m above the ground.
ARM_MOUNT_XYZ = (0.39, 0.0, 0.248)

# The arm folded over the base while driving (joint0..joint5, rad).
STOW_JOINTS = (0.0, -0.3, -2.4, 0.0, -0.5, 0.0)
