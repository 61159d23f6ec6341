"""The shipped detector and the localisation, scored on a small scene of a world it never
trained on (its training seeds are 1000 and up): a bound on mAP and on the 3D error, and the COCO
files a dump writes re-score to the same figures with faster-coco-eval itself (the scoring on
made-up boxes: tests/unit/evaluation/test_perception_eval.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from faster_coco_eval import COCO, COCOeval_faster

from evaluation.perception_eval import dump, evaluate
from services.perception.camera_info import read_camera_info
from services.perception.config import PerceptionConfig
from services.perception.detector.inference import Detector
from services.perception.mount_file import read_mount
from services.sim.worldgen import generate_world

pytestmark = pytest.mark.integration


def test_the_shipped_model_finds_and_places_the_fruits_of_an_unseen_world(tmp_path) -> None:
    config = PerceptionConfig()
    summary = evaluate(generate_world(7), 10, Detector(Path(config.model), 0.001),
                       read_camera_info(Path(str(config.camera_info))),
                       read_mount(str(config.hand_eye), "tsai"), config.score_threshold)
    assert summary["fruit_boxes"] >= 15
    assert summary["map50"] >= 0.9 and summary["recall"] >= 0.85, summary
    assert summary["loc_error_median_m"] <= 0.015, summary
    dump(tmp_path, summary)
    truth = COCO(json.loads((tmp_path / "ground_truth.json").read_text()))
    results = truth.loadRes(json.loads((tmp_path / "detections.json").read_text()))
    rescored = COCOeval_faster(truth, results, "bbox")
    rescored.run()
    assert abs(rescored.stats[1] - summary["map50"]) < 1e-4
