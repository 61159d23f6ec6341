"""The runtime: NMS, boxes back in the image's pixels, no torch needed."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from evaluation.coco import coco_files, coco_map
from evaluation.detector.train import TrainReport
from services.perception.detector.inference import Detector, postprocess
from tests.unit.evaluation.detector.synthetic import disc_image


def test_nms_keeps_the_best_of_overlapping_boxes_and_the_separate_one() -> None:
    predictions = np.array([
        [100, 100, 40, 40, 0.9],
        [102, 101, 40, 42, 0.8],  # the same fruit, IoU about 0.87 with the first
        [300, 200, 30, 30, 0.7],
        [104, 99, 38, 40, 0.6],
        [300, 100, 30, 30, 0.1],  # under the score threshold
    ], np.float32)
    boxes, scores = postprocess(predictions, 0.25, 0.45, 300)
    assert np.allclose(scores, [0.9, 0.7])
    assert np.allclose(boxes, [[80, 80, 120, 120], [285, 185, 315, 215]])


def test_nothing_above_the_threshold_gives_no_boxes() -> None:
    boxes, scores = postprocess(np.zeros((10, 5), np.float32), 0.25, 0.45, 300)
    assert boxes.shape == (0, 4) and scores.shape == (0,)


def test_detections_are_in_the_frames_pixels(trained: TrainReport) -> None:
    detector = Detector(Path(trained.onnx_path), score_threshold=0.0, iou_threshold=0.45)
    frame, _ = disc_image(np.random.default_rng(5), 3)
    found = detector.detect(frame)
    boxes, scores = postprocess(detector.predictions(frame), 0.0, 0.45, 300)
    assert len(found) == len(boxes) > 0
    assert np.allclose([d.box for d in found], boxes / 0.8, atol=1e-3)
    assert [d.score for d in found] == sorted(scores.tolist(), reverse=True)


def test_the_runtime_imports_without_torch() -> None:
    code = ("import sys; sys.modules['torch'] = None\n"
            "import services.perception.detector.inference")
    root = Path(__file__).resolve().parents[5]
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True, timeout=60)


def test_perfect_detections_score_map_one_and_misplaced_ones_zero() -> None:
    truth, none = [np.array([[10, 10, 50, 50], [100, 100, 140, 160]], float)], [np.zeros((0, 4))]
    scores = [np.array([0.9, 0.8])]
    assert coco_map(*coco_files(truth, none, truth, scores, (512, 384))) == (1.0, 1.0)
    away = [truth[0] + 200]
    assert coco_map(*coco_files(truth, none, away, scores, (512, 384))) == (0.0, 0.0)


def test_the_detector_leaves_the_cores_to_the_fleet_between_images() -> None:
    """ONNX Runtime's threads spin after a run by default, each detection then burning about
    as much CPU again waiting: on a machine the whole fleet shares, off."""
    options = Detector().session.get_session_options()
    assert options.get_session_config_entry("session.intra_op.allow_spinning") == "0"
    assert options.intra_op_num_threads == 2
