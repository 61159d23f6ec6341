"""The hand-eye result as `orchard calibrate hand-eye --out F.json` writes it and perception
reads it: per method, the camera's optical frame in the tcp frame, and how many views made it.
Only the calibration goes in; its scores against the simulator's truth stay in the command's
report, so the file the fleet reads holds nothing of the truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

MAX_OFFSET_M = 0.5  # a camera farther than this from the tcp is not on this arm


class MountFileError(ValueError):
    pass


def write_mount(path: str | Path, mounts: dict[str, np.ndarray], views: int, used: int,
                parent: str, child: str) -> None:
    """camera-in-tcp (4x4) per method, with the frames it joins."""
    data = {"parent_frame": parent, "child_frame": child, "views": views, "used": used,
            "methods": {name: {"camera_in_tcp": {
                "translation": [float(v) for v in pose[:3, 3]],
                "quaternion_xyzw": [float(v) for v in Rotation.from_matrix(pose[:3, :3]).as_quat()],
                "matrix": [[float(v) for v in row] for row in pose]}}
                for name, pose in mounts.items()}}
    Path(path).write_text(json.dumps(data, indent=2) + "\n")


def read_mount(path: str | Path, method: str) -> np.ndarray:
    """camera-in-tcp (4x4) by `method`, checked to be a rigid transform near the tcp."""
    try:
        data = json.loads(Path(path).read_text())
        matrix = np.array(data["methods"][method]["camera_in_tcp"]["matrix"], dtype=float)
    except OSError as exc:
        raise MountFileError(f"{path}: cannot read ({exc.strerror})") from exc
    except (ValueError, KeyError, TypeError) as exc:
        raise MountFileError(f"{path}: no methods.{method}.camera_in_tcp.matrix ({exc})") from exc
    if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
        raise MountFileError(f"{path}: methods.{method}.camera_in_tcp.matrix is not 4x4 finite")
    rotation = matrix[:3, :3]
    if (not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)
            or not np.isclose(np.linalg.det(rotation), 1.0, atol=1e-6)
            or not np.allclose(matrix[3], [0, 0, 0, 1])):
        raise MountFileError(f"{path}: methods.{method}.camera_in_tcp is not a rigid transform")
    if np.linalg.norm(matrix[:3, 3]) > MAX_OFFSET_M:
        raise MountFileError(f"{path}: the camera is {np.linalg.norm(matrix[:3, 3]):.2f} m from "
                             f"the tcp (at most {MAX_OFFSET_M} m)")
    return matrix
