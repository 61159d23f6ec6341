"""The ROS `camera_info` YAML file: where a calibration is kept and read back from.

The layout is the one `camera_calibration_parsers` writes, so a file from a ROS calibration of
the real D435i loads here and ours load there. It is a fixed layout, read by a small strict
parser rather than PyYAML (which the project does not depend on): anything else in the file is
an error naming the field, since a silently wrong camera matrix misplaces every fruit.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from services.perception.camera_calibration import CameraCalibration

_MATRICES = {  # field: shape
    "camera_matrix": (3, 3),
    "distortion_coefficients": (1, 5),
    "rectification_matrix": (3, 3),
    "projection_matrix": (3, 4),
}
_SCALARS = ("image_width", "image_height", "camera_name", "distortion_model")
_FIELDS = ("image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
           "distortion_coefficients", "rectification_matrix", "projection_matrix")
_NAME = re.compile(r"[A-Za-z0-9_./-]+")


class CameraInfoError(ValueError):
    """A malformed camera_info file; `field` names the offending field."""

    def __init__(self, field: str, why: str) -> None:
        super().__init__(f"camera_info field {field!r}: {why}")
        self.field = field


@dataclass(frozen=True)
class CameraInfo:
    """A monocular camera's model as ROS keeps it (plumb_bob distortion only)."""

    camera_name: str
    width: int
    height: int
    camera_matrix: np.ndarray  # 3x3
    distortion: np.ndarray  # (k1, k2, p1, p2, k3)
    rectification: np.ndarray = field(default_factory=lambda: np.eye(3))
    projection: np.ndarray | None = None  # 3x4; None means [camera_matrix | 0]

    @classmethod
    def from_calibration(cls, calibration: CameraCalibration, camera_name: str) -> CameraInfo:
        width, height = calibration.image_size
        return cls(camera_name, width, height, calibration.camera_matrix,
                   calibration.distortion)

    def projection_matrix(self) -> np.ndarray:
        if self.projection is not None:
            return self.projection
        return np.hstack([self.camera_matrix, np.zeros((3, 1))])


def _flow_list(values: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in np.asarray(values, float).ravel()) + "]"


def dump_camera_info(info: CameraInfo) -> str:
    """The file's text; floats are written with `repr`, so a read gives back the same values."""
    if not _NAME.fullmatch(info.camera_name):
        raise CameraInfoError("camera_name", f"{info.camera_name!r} is not a plain name")
    matrices = {"camera_matrix": info.camera_matrix, "distortion_coefficients": info.distortion,
                "rectification_matrix": info.rectification,
                "projection_matrix": info.projection_matrix()}
    lines = [f"image_width: {info.width}", f"image_height: {info.height}",
             f"camera_name: {info.camera_name}"]
    for name, values in matrices.items():
        if name == "distortion_coefficients":
            lines.append("distortion_model: plumb_bob")
        rows, cols = _MATRICES[name]
        lines += [f"{name}:", f"  rows: {rows}", f"  cols: {cols}", f"  data: {_flow_list(values)}"]
    return "\n".join(lines) + "\n"


def _parse(text: str) -> dict[str, str | dict[str, str]]:
    """Top-level `key: value` and `key:` with indented `sub: value` lines; a `[...]` may wrap."""
    lines = [(n, line.rstrip()) for n, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.lstrip().startswith("#")]
    fields: dict[str, str | dict[str, str]] = {}
    parent: dict[str, str] | None = None
    i = 0
    while i < len(lines):
        number, line = lines[i]
        indented = line[0].isspace()
        key, sep, value = line.strip().partition(":")
        target = parent if indented else fields
        if not sep:
            raise CameraInfoError(line.strip(), f"not a `key: value` line (line {number})")
        if target is None:
            raise CameraInfoError(key, f"indented under no field (line {number})")
        if key in target:
            raise CameraInfoError(key, f"given twice (line {number})")
        value = value.strip()
        while value.startswith("[") and "]" not in value and i + 1 < len(lines):
            i += 1
            value += " " + lines[i][1].strip()
        if not indented and not value:
            parent = fields[key] = {}
        else:
            target[key] = value
            parent = parent if indented else None
        i += 1
    return fields


def _integer(name: str, text: object) -> int:
    if not isinstance(text, str) or not re.fullmatch(r"\d+", text) or int(text) == 0:
        raise CameraInfoError(name, f"expected a positive integer, got {text!r}")
    return int(text)


def _matrix(name: str, node: object) -> np.ndarray:
    rows, cols = _MATRICES[name]
    if not isinstance(node, dict) or set(node) != {"rows", "cols", "data"}:
        raise CameraInfoError(name, "expected exactly rows, cols and data beneath it")
    if (_integer(f"{name}.rows", node["rows"]), _integer(f"{name}.cols", node["cols"])) != (
            rows, cols):
        raise CameraInfoError(name, f"expected rows: {rows} and cols: {cols}")
    data = node["data"]
    if not (data.startswith("[") and data.endswith("]")):
        raise CameraInfoError(f"{name}.data", "expected a [ ... ] list")
    try:
        values = [float(v) for v in data[1:-1].split(",")]
    except ValueError as error:
        raise CameraInfoError(f"{name}.data", f"not a list of numbers: {error}") from None
    if len(values) != rows * cols or not all(math.isfinite(v) for v in values):
        raise CameraInfoError(f"{name}.data", f"expected {rows * cols} finite numbers")
    return np.array(values).reshape(rows, cols)


def load_camera_info(text: str) -> CameraInfo:
    """Parse and check a camera_info file's text; raises `CameraInfoError` naming the field."""
    fields = _parse(text)
    for name in _FIELDS:
        if name not in fields:
            raise CameraInfoError(name, "missing")
    for name in fields:
        if name not in _FIELDS:
            raise CameraInfoError(name, "not a camera_info field")
    for name in _SCALARS:
        if not isinstance(fields[name], str):
            raise CameraInfoError(name, "expected a value on the same line")
    if fields["distortion_model"] != "plumb_bob":
        raise CameraInfoError("distortion_model",
                              f"only plumb_bob is supported, got {fields['distortion_model']!r}")
    name = str(fields["camera_name"]).strip("'\"")
    if not _NAME.fullmatch(name):
        raise CameraInfoError("camera_name", f"{name!r} is not a plain name")
    matrix = _matrix("camera_matrix", fields["camera_matrix"])
    if not (matrix[0, 0] > 0 and matrix[1, 1] > 0 and np.allclose(matrix[2], [0, 0, 1])):
        raise CameraInfoError("camera_matrix", "expected fx > 0, fy > 0 and last row 0 0 1")
    return CameraInfo(
        camera_name=name, width=_integer("image_width", fields["image_width"]),
        height=_integer("image_height", fields["image_height"]), camera_matrix=matrix,
        distortion=_matrix("distortion_coefficients", fields["distortion_coefficients"]).ravel(),
        rectification=_matrix("rectification_matrix", fields["rectification_matrix"]),
        projection=_matrix("projection_matrix", fields["projection_matrix"]))


def write_camera_info(path: Path, info: CameraInfo) -> None:
    path.write_text(dump_camera_info(info))


def read_camera_info(path: Path) -> CameraInfo:
    return load_camera_info(path.read_text())
