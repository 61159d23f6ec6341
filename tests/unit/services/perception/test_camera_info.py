"""The ROS camera_info YAML file: a ROS file loads, ours round-trips, a bad one names its field."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.camera_calibration import CameraCalibration
from services.perception.camera_info import (
    CameraInfo,
    CameraInfoError,
    dump_camera_info,
    load_camera_info,
    read_camera_info,
    write_camera_info,
)

# as camera_calibration_parsers writes it (ROS 2 Humble), with a comment and a wrapped list
ROS_FILE = """\
# written by the ROS camera calibrator
image_width: 640
image_height: 480
camera_name: d435i_color
camera_matrix:
  rows: 3
  cols: 3
  data: [609.8, 0, 318.4, 0, 607.1, 239.2, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.11, -0.24, 0.0012, -0.0008, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [609.8, 0, 318.4, 0,
         0, 607.1, 239.2, 0,
         0, 0, 1, 0]
"""


def test_a_ros_file_loads() -> None:
    info = load_camera_info(ROS_FILE)
    assert (info.camera_name, info.width, info.height) == ("d435i_color", 640, 480)
    assert info.camera_matrix[0, 0] == 609.8 and info.camera_matrix[1, 2] == 239.2
    assert info.camera_matrix[1, 0] == 0.0 and info.camera_matrix[2, 2] == 1.0
    np.testing.assert_array_equal(info.distortion, [0.11, -0.24, 0.0012, -0.0008, 0.0])
    np.testing.assert_array_equal(info.rectification, np.eye(3))
    assert info.projection_matrix().shape == (3, 4) and info.projection_matrix()[1, 2] == 239.2


def test_a_calibration_round_trips_exactly(tmp_path) -> None:
    rng = np.random.default_rng(3)
    matrix = np.array([[610.123456789, 0.0, 318.5], [0.0, 607.0 + 1e-9, 239.25], [0, 0, 1.0]])
    calibration = CameraCalibration(matrix, rng.normal(0, 0.1, 5), (640, 480), 0.1, (), (), (), ())
    info = CameraInfo.from_calibration(calibration, "wrist")
    path = tmp_path / "wrist.yaml"
    write_camera_info(path, info)
    back = read_camera_info(path)
    assert (back.camera_name, back.width, back.height) == ("wrist", 640, 480)
    np.testing.assert_array_equal(back.camera_matrix, matrix)
    np.testing.assert_array_equal(back.distortion, calibration.distortion)
    np.testing.assert_array_equal(back.projection_matrix(), np.hstack([matrix, np.zeros((3, 1))]))
    assert "distortion_model: plumb_bob\n" in path.read_text()
    assert dump_camera_info(back) == path.read_text()


def test_what_we_write_has_the_ros_layout() -> None:
    lines = dump_camera_info(load_camera_info(ROS_FILE)).splitlines()
    top = [line.split(":")[0] for line in lines if not line.startswith(" ")]
    assert top == ["image_width", "image_height", "camera_name", "camera_matrix",
                   "distortion_model", "distortion_coefficients", "rectification_matrix",
                   "projection_matrix"]
    assert lines[3:7] == ["camera_matrix:", "  rows: 3", "  cols: 3",
                          "  data: [609.8, 0.0, 318.4, 0.0, 607.1, 239.2, 0.0, 0.0, 1.0]"]


@pytest.mark.parametrize(("old", "new", "field"), [
    ("image_width: 640\n", "", "image_width"),
    ("image_height: 480", "image_height: -480", "image_height"),
    ("image_width: 640", "image_width: 640.5", "image_width"),
    ("distortion_model: plumb_bob", "distortion_model: equidistant", "distortion_model"),
    ("camera_name: d435i_color", "camera_name: two words", "camera_name"),
    ("  data: [609.8, 0, 318.4, 0, 607.1, 239.2, 0, 0, 1]",
     "  data: [609.8, 0, 318.4, 0, 607.1, 239.2, 0, 0]", "camera_matrix.data"),
    ("  data: [0.11, -0.24, 0.0012, -0.0008, 0]", "  data: [0.11, -0.24, nan, 0, 0]",
     "distortion_coefficients.data"),
    ("  data: [0.11, -0.24, 0.0012, -0.0008, 0]", "  data: [0.11, oops, 0, 0, 0]",
     "distortion_coefficients.data"),
    ("  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]", "  data: 1 0 0 0 1 0 0 0 1",
     "rectification_matrix.data"),
    ("  rows: 1\n  cols: 5", "  rows: 1\n  cols: 4", "distortion_coefficients"),
    ("  rows: 1\n", "", "distortion_coefficients"),
    ("data: [609.8, 0, 318.4, 0, 607.1, 239.2, 0, 0, 1]",
     "data: [609.8, 0, 318.4, 0, 607.1, 239.2, 0, 1, 1]", "camera_matrix"),
    ("data: [609.8, 0, 318.4, 0, 607.1, 239.2, 0, 0, 1]",
     "data: [-609.8, 0, 318.4, 0, 607.1, 239.2, 0, 0, 1]", "camera_matrix"),
    ("         0, 0, 1, 0]", "         0, 0, 1]", "projection_matrix.data"),
    ("image_height: 480\n", "image_height: 480\nimage_height: 480\n", "image_height"),
    ("image_height: 480\n", "image_height: 480\nbinning_x: 0\n", "binning_x"),
    ("camera_name: d435i_color", "camera_name:\n  first: d435i", "camera_name"),
    ("image_width: 640", "image_width 640", "image_width 640"),
    ("image_width: 640\n", "  image_width: 640\n", "image_width"),
])
def test_a_malformed_file_is_refused_naming_the_field(old: str, new: str, field: str) -> None:
    assert old in ROS_FILE
    with pytest.raises(CameraInfoError) as caught:
        load_camera_info(ROS_FILE.replace(old, new, 1))
    assert caught.value.field == field
    assert repr(field) in str(caught.value)
