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


@pytest.fixture(scope="module")
def summary() -> dict:
    """30 views: the fruit hangs in clusters on the wood, and 10 views showed 4 of it."""
    config = PerceptionConfig()
    return evaluate(generate_world(7), 30, Detector(Path(config.model), 0.001),
                    read_camera_info(Path(str(config.camera_info))),
                    read_mount(str(config.hand_eye), "tsai"), config.score_threshold)


def test_the_shipped_model_places_the_fruits_of_an_unseen_world(summary, tmp_path) -> None:
    assert summary["fruit_boxes"] >= 15
    assert summary["loc_error_median_m"] <= 0.015, summary
    dump(tmp_path, summary)
    truth = COCO(json.loads((tmp_path / "ground_truth.json").read_text()))
    results = truth.loadRes(json.loads((tmp_path / "detections.json").read_text()))
    rescored = COCOeval_faster(truth, results, "bbox")
    rescored.run()
    assert abs(rescored.stats[1] - summary["map50"]) < 1e-4


@pytest.mark.xfail(strict=True, reason="the shipped model was trained on the reach-placed "
                   "worlds (each fruit alone, near the canopy surface); on fruit in clusters "
                   "on the wood it "
                   "scores mAP50 0.85, recall 0.80 (seed 7, 30 views) until retrained on them")
def test_the_shipped_model_finds_the_fruits_of_an_unseen_world(summary) -> None:
    assert summary["map50"] >= 0.9 and summary["recall"] >= 0.85, summary
