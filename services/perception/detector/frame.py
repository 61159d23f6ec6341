"""The camera frame and the network's input: one scale between them, no padding.

The camera sends 640x480 RGB; the network takes 384x512 (H x W), the frame scaled by exactly
0.8, so a box maps back by dividing by 0.8 on both axes and nothing is letterboxed (padding to
a square costs ONNX Runtime about 1.5x, see MEASURED.md). Training and inference resize through
`to_input` alike, so the network never sees pixels resampled another way.
"""

from __future__ import annotations

import cv2
import numpy as np

CAMERA_WH = (640, 480)
INPUT_HW = (384, 512)


def to_input(rgb: np.ndarray) -> np.ndarray:
    """The image resized to the network's input, uint8 H x W x 3, same channel order."""
    height, width = INPUT_HW
    if rgb.shape[:2] == (height, width):
        return rgb
    return cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)


def input_scale(image_hw: tuple[int, int]) -> tuple[float, float]:
    """(sx, sy): input pixels per image pixel for an image of `image_hw`."""
    return INPUT_HW[1] / image_hw[1], INPUT_HW[0] / image_hw[0]
