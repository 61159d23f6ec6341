"""The perception scores: COCO files and mAP where ignore regions neither reward nor punish,
precision and recall (the shipped model scored on an unseen world:
tests/integration/evaluation/test_perception_eval.py)."""

from __future__ import annotations

import numpy as np

from evaluation.coco import coco_map
from evaluation.perception_eval import MAP_SCORE_FLOOR, Scores, precision_recall
from services.perception.detector.inference import Detection


def test_ignore_regions_neither_reward_nor_punish() -> None:
    box = (10.0, 10.0, 30.0, 30.0)
    scores = Scores(truth=[[box]], ignored=[[(100.0, 100.0, 104.0, 104.0)]],
                    detections=[[Detection(box, 0.9), Detection((100.0, 100.0, 104.0, 104.0),
                                                                0.8),
                                 Detection((300.0, 300.0, 330.0, 330.0), MAP_SCORE_FLOOR / 2)]])
    truth, results = scores.coco_files(640, 480)
    assert [a["iscrowd"] for a in truth["annotations"]] == [0, 1]
    assert [r["score"] for r in results] == [0.9, 0.8]  # mAP ranks none below its floor
    assert coco_map(truth, results)[0] == 1.0  # the detection on the ignore region costs nothing
    precision, recall, tp, fp, total = precision_recall(scores, 0.5)
    assert (precision, recall, tp, fp, total) == (1.0, 1.0, 1, 0, 1)
    assert np.isfinite(coco_map(truth, results)[1])
