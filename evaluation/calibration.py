"""Calibration scored against the camera as built: the simulator's `camera_truth`, which only
the judge reads.

`CameraTruthWatch` follows the evaluation key on a session; the reports put a procedure's result
(`services/perception/calibration_procedure.py`) beside the truth.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from fabric.node import Node
from schemas.sim import CameraTruth
from services.perception.calibration_procedure import HandEyeRun, Pinhole, nominal_camera_in_tcp
from services.perception.camera_calibration import CameraCalibration
from services.perception.hand_eye import HandEyeResult, pose_error


@dataclass(frozen=True)
class Truth:
    """The camera as built (evaluation only): true pinhole, distortion and mount offset (the
    true optical frame in the nominal one, 4x4)."""

    pinhole: Pinhole
    distortion: np.ndarray
    mount_offset: np.ndarray


def pose_from(position: Sequence[float], quaternion_xyzw: Sequence[float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(quaternion_xyzw).as_matrix()
    pose[:3, 3] = position
    return pose


class CameraTruthWatch:
    """The newest `camera_truth` on a session: the simulator publishes one with each capture."""

    def __init__(self, node: Node) -> None:
        self._came = threading.Condition()
        self._truth: CameraTruth | None = None
        node.subscribe(node.keys.camera_truth, CameraTruth, self._on)

    def _on(self, message: CameraTruth) -> None:
        with self._came:
            self._truth = message
            self._came.notify_all()

    def latest(self, timeout: float = 10.0) -> Truth:
        with self._came:
            if not self._came.wait_for(lambda: self._truth is not None, timeout):
                raise TimeoutError(f"no camera truth within {timeout:.0f} s")
            truth = self._truth
        assert truth is not None
        i, p = truth.intrinsics, truth.mount_offset
        mount = pose_from((p.position.x, p.position.y, p.position.z),
                          (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
        return Truth(Pinhole(i.width, i.height, i.fx, i.fy, i.cx, i.cy),
                     np.array(truth.distortion), mount)


@dataclass(frozen=True)
class CameraReport:
    calibration: CameraCalibration
    truth: Truth
    views: int

    def relative_errors(self) -> dict[str, float]:
        """(estimate - truth) / truth of fx, fy, cx, cy."""
        k, t = self.calibration.camera_matrix, self.truth.pinhole
        return {"fx": float(k[0, 0] / t.fx - 1), "fy": float(k[1, 1] / t.fy - 1),
                "cx": float(k[0, 2] / t.cx - 1), "cy": float(k[1, 2] / t.cy - 1)}

    def summary(self) -> dict:
        k = self.calibration.camera_matrix
        return {
            "views": self.views, "used": len(self.calibration.used),
            "rejected": list(self.calibration.rejected),
            "reprojection_error_px": self.calibration.rms_px,
            "fx": float(k[0, 0]), "fy": float(k[1, 1]), "cx": float(k[0, 2]),
            "cy": float(k[1, 2]), "distortion": [float(d) for d in self.calibration.distortion],
            "truth": {"fx": self.truth.pinhole.fx, "fy": self.truth.pinhole.fy,
                      "cx": self.truth.pinhole.cx, "cy": self.truth.pinhole.cy,
                      "distortion": [float(d) for d in self.truth.distortion]},
            "relative_error": self.relative_errors(),
        }


@dataclass(frozen=True)
class HandEyeReport:
    results: dict[str, HandEyeResult]
    truth_camera_in_tcp: np.ndarray
    views: int
    used: int

    @classmethod
    def of(cls, run: HandEyeRun, truth: Truth) -> HandEyeReport:
        return cls(run.results, nominal_camera_in_tcp() @ truth.mount_offset, run.views, run.used)

    def errors(self) -> dict[str, tuple[float, float]]:
        """Per method, (rotation error deg, translation error mm) against the true mount."""
        return {name: pose_error(result.camera_in_tcp, self.truth_camera_in_tcp)
                for name, result in self.results.items()}

    def summary(self) -> dict:
        errors = self.errors()
        return {
            "views": self.views, "used": self.used,
            "true_camera_in_tcp": _pose_json(self.truth_camera_in_tcp),
            "methods": {name: {"camera_in_tcp": _pose_json(result.camera_in_tcp),
                               "rotation_error_deg": errors[name][0],
                               "translation_error_mm": errors[name][1],
                               "spread_deg": result.spread_deg, "spread_mm": result.spread_mm}
                        for name, result in self.results.items()},
        }


def _pose_json(pose: np.ndarray) -> dict:
    return {"translation": [float(v) for v in pose[:3, 3]],
            "quaternion_xyzw": [float(v) for v in Rotation.from_matrix(pose[:3, :3]).as_quat()],
            "matrix": [[float(v) for v in row] for row in pose]}
