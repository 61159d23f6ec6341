"""The hand-eye file perception trusts: read back as written, refused when it is not a mount."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.perception.mount_file import MountFileError, read_mount, write_mount


def _write(path, matrix) -> None:
    matrix = np.asarray(matrix, float)
    path.write_text(json.dumps({"methods": {"tsai": {"camera_in_tcp": {
        "matrix": matrix.tolist()}}}}))


def test_a_written_mount_reads_back_and_holds_nothing_but_the_calibration(tmp_path) -> None:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("xyz", [0.1, -0.2, 0.3]).as_matrix()
    pose[:3, 3] = [0.05, -0.08, 0.02]
    write_mount(tmp_path / "m.json", {"tsai": pose, "daniilidis": pose}, 12, 11, "tcp", "cam")
    np.testing.assert_allclose(read_mount(tmp_path / "m.json", "tsai"), pose)
    data = json.loads((tmp_path / "m.json").read_text())
    assert set(data) == {"parent_frame", "child_frame", "views", "used", "methods"}
    assert set(data["methods"]["tsai"]) == {"camera_in_tcp"}  # no truth, no scores


@pytest.mark.parametrize(("matrix", "why"), [
    (np.diag([1.0, 1.0, 2.0, 1.0]), "not a rigid transform"),
    (np.eye(3), "not 4x4"),
    ([[1, 0, 0, 2.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "from the tcp"),
])
def test_what_is_no_mount_is_refused(tmp_path, matrix, why) -> None:
    _write(tmp_path / "m.json", matrix)
    with pytest.raises(MountFileError, match=why):
        read_mount(tmp_path / "m.json", "tsai")


def test_a_missing_method_or_file_says_so(tmp_path) -> None:
    _write(tmp_path / "m.json", np.eye(4))
    with pytest.raises(MountFileError, match=r"methods\.daniilidis"):
        read_mount(tmp_path / "m.json", "daniilidis")
    with pytest.raises(MountFileError, match="cannot read"):
        read_mount(tmp_path / "none.json", "tsai")
