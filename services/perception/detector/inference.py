"""The fruit detector at run time: the exported graph in ONNX Runtime, NMS by OpenCV.

Needs only onnxruntime, OpenCV and numpy (no torch). The graph takes the 384x512 input and
returns every anchor's box (centre, size, in input pixels) and score; here they are
thresholded, suppressed and scaled back to the image given.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import onnxruntime as ort

from services.perception.detector.frame import input_scale, to_input

MODELS = Path(__file__).resolve().parent.parent / "models"
MODEL_PATH = MODELS / "fruit_detector.onnx"
METADATA_PATH = MODELS / "fruit_detector.json"
SCORE_THRESHOLD = 0.25
IOU_THRESHOLD = 0.45
MAX_DETECTIONS = 300


@dataclass(frozen=True)
class Detection:
    """One fruit: box corners x1, y1, x2, y2 in the image's pixels, and a score in 0..1."""

    box: tuple[float, float, float, float]
    score: float


def to_tensor(image: np.ndarray) -> np.ndarray:
    """An input-sized uint8 RGB image as the graph's (1, 3, H, W) float32 in 0..1."""
    return np.ascontiguousarray(image.transpose(2, 0, 1)[None], np.float32) / 255


def postprocess(
    predictions: np.ndarray, score_threshold: float, iou_threshold: float, max_det: int
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 5) centre-x, centre-y, w, h, score to the kept (k, 4) x1, y1, x2, y2 and (k,) scores,
    best first."""
    candidates = predictions[predictions[:, 4] > score_threshold]
    xywh, scores = candidates[:, :4].copy(), candidates[:, 4]
    xywh[:, :2] -= xywh[:, 2:] / 2  # OpenCV's NMS takes top-left corner, width, height
    keep = cv2.dnn.NMSBoxes(xywh.tolist(), scores.tolist(), score_threshold, iou_threshold,
                            top_k=max_det)
    keep = np.asarray(keep, dtype=np.int64).reshape(-1)
    boxes = xywh[keep]
    boxes[:, 2:] += boxes[:, :2]
    return boxes, scores[keep]


class Detector:
    """The exported detector on CPU, two threads (the service's share of this machine)."""

    def __init__(
        self,
        onnx_path: Path = MODEL_PATH,
        score_threshold: float = SCORE_THRESHOLD,
        iou_threshold: float = IOU_THRESHOLD,
        threads: int = 2,
    ):
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        # no spinning between runs: with it, each detection (19 ms) burnt another 35 ms of a
        # core waiting for the next, on a machine the whole fleet shares (24 ms, 40 ms CPU
        # without; measured)
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session = ort.InferenceSession(
            str(onnx_path), options, providers=["CPUExecutionProvider"]
        )
        self.input_name = self.session.get_inputs()[0].name
        self.score_threshold = score_threshold
        self.iou_threshold = iou_threshold

    def predictions(self, rgb: np.ndarray) -> np.ndarray:
        """The graph's raw (N, 5) output for an RGB image of any size (resized to the input)."""
        feed = {self.input_name: to_tensor(to_input(rgb))}
        return self.session.run(None, feed)[0][0]

    def detect(self, rgb: np.ndarray, min_score: float | None = None) -> list[Detection]:
        """Fruits in an RGB uint8 H x W x 3 image, boxes in its own pixels, best first; those
        scoring at least `min_score` (default: the detector's threshold)."""
        threshold = self.score_threshold if min_score is None else min_score
        boxes, scores = postprocess(
            self.predictions(rgb), threshold, self.iou_threshold, MAX_DETECTIONS
        )
        sx, sy = input_scale(rgb.shape[:2])
        boxes = boxes / [sx, sy, sx, sy]
        return [Detection(tuple(float(v) for v in b), float(s))
                for b, s in zip(boxes, scores, strict=True)]
