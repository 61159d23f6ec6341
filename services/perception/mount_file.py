"""The hand-eye result as `orchard calibrate hand-eye --out F.json` writes it: per method, the
camera's optical frame in the tcp frame."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

MAX_OFFSET_M = 0.5  # a camera farther than this from the tcp is not on this arm


class MountFileError(ValueError):
    pass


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
