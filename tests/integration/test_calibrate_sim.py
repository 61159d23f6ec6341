"""`orchard calibrate` end to end: the procedures against the real SimService over Zenoh, scored
against the simulator's truth by the bounds issue 8 asks for."""

from __future__ import annotations

import pytest

from cli.calibration_run import offline_sim
from evaluation.calibration import CameraReport, CameraTruthWatch, HandEyeReport
from services.perception.calibration_procedure import (
    CAMERA_VIEWS,
    calibrate_camera_session,
    calibrate_hand_eye_session,
)
from services.perception.camera_info import CameraInfo, read_camera_info, write_camera_info

pytestmark = pytest.mark.integration

# Issue 8: fx, fy, cx and cy each within 0.5 % of the truth at an RMS reprojection error of at
# most 0.35 px; the mount within 0.2 deg and 2 mm by either method
INTRINSICS_TOLERANCE = 0.005
MAX_RMS_PX = 0.35
MAX_ROTATION_DEG, MAX_TRANSLATION_MM = 0.2, 2.0


# each seed is another camera as built (intrinsics, distortion, mount) and other poses
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_simulated_camera_then_its_mount_are_calibrated(seed, tmp_path) -> None:
    path = tmp_path / "camera_info.yaml"
    with offline_sim(seed=seed) as session:
        truth = CameraTruthWatch(session.node)
        calibration = calibrate_camera_session(session, views=CAMERA_VIEWS, seed=seed)
        camera = CameraReport(calibration, truth.latest(), CAMERA_VIEWS)
        write_camera_info(path, CameraInfo.from_calibration(calibration, "camera_color"))
        info = read_camera_info(path)  # hand-eye PnPs with the file, as the calibration flow does
        run = calibrate_hand_eye_session(session, 12, info.camera_matrix, info.distortion,
                                         seed=seed)
        hand_eye = HandEyeReport.of(run, truth.latest())
    assert len(camera.calibration.used) >= CAMERA_VIEWS - 1
    assert camera.calibration.rms_px <= MAX_RMS_PX
    for name, error in camera.relative_errors().items():
        assert abs(error) <= INTRINSICS_TOLERANCE, (name, error)
    assert hand_eye.used == hand_eye.views == 12
    for method, (degrees, mm) in hand_eye.errors().items():
        assert degrees <= MAX_ROTATION_DEG and mm <= MAX_TRANSLATION_MM, (method, degrees, mm)
